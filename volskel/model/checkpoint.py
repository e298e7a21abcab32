"""PyTorch checkpoints of a :class:`~volskel.model.hourglass.SkeletonNet`: written by the training
loop, read by it, by the torch backend of prediction and by ``volskel export``. Here, beside the
network, so that prediction never imports the training package."""

from __future__ import annotations

import os
from pathlib import Path

import torch

from ..errors import InputError
from ..util import atomic_path
from .hourglass import NetConfig, SkeletonNet


def save_checkpoint(path: str | os.PathLike, **state) -> None:
    """``torch.save(state)`` atomically: a reader never sees half a checkpoint."""
    with atomic_path(Path(path)) as tmp:
        torch.save(state, tmp)


def load_state(path: str | os.PathLike, device="cpu") -> dict:
    """``{"net": NetConfig fields, "model": state dict}`` of a checkpoint, a ``best.pt``, or an
    exported ``.onnx`` with its ``.json`` beside it (the shipped detail stage has no .pt: its
    weights are the graph's initializers, named ``net.<state-dict key>`` by ``volskel export-onnx``).
    An .onnx whose initializers are not the network's state dict is an InputError."""
    path = Path(path)
    if path.suffix != ".onnx":
        return torch.load(path, map_location=device, weights_only=False)
    import json

    import onnx
    from onnx import numpy_helper

    net = json.loads(path.with_suffix(".json").read_text())["net"]
    weights = {i.name.removeprefix("net."): torch.from_numpy(numpy_helper.to_array(i).copy()).to(device)
               for i in onnx.load(str(path)).graph.initializer}
    expected = SkeletonNet(NetConfig(**net)).state_dict().keys()
    if weights.keys() != expected:
        # the exporter folds norm layers into their convolutions and merges equal tensors (fresh
        # zero-initialised ones): only a trained net without norm layers maps back one to one
        raise InputError(f"{path}: its weights do not map back to the network (folded or merged by "
                         "the export); start from its PyTorch checkpoint")
    return {"net": net, "model": weights}


def load_model(path: str | os.PathLike, device="cpu") -> SkeletonNet:
    """A SkeletonNet in eval mode from a checkpoint, ``best.pt`` or exported ``.onnx`` (see
    :func:`load_state`)."""
    state = load_state(path, device)
    model = SkeletonNet(NetConfig(**state["net"]))
    model.load_state_dict(state["model"])
    return model.eval()
