"""Input and output: meshes, the normalization frame, rig formats."""
