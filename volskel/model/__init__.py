"""The stacked 3D hourglass network (torch, for training) and its runtimes (onnxruntime or torch)."""
