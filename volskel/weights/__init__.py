"""The shipped model (model.onnx + model.json); see MODEL.md."""
