"""Rigging a library: meshes listed from a folder, a glob, a manifest or an object-storage prefix,
rigged on Ray by workers that load the model once, each output written whole, a Parquet record of
the run that makes it resumable. ``volskel predict SOURCE -o DEST --engine ray``."""
