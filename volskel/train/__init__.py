"""Training: configs, the data pipeline over shards, and a loop you can read in one sitting."""
