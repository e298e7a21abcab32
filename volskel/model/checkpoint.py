"""PyTorch checkpoints of a :class:`~volskel.model.hourglass.SkeletonNet`: written by the training
loop, read by it, by the torch backend of prediction and by ``volskel export``. Here, beside the
network, so that prediction never imports the training package."""

from __future__ import annotations

import os
from pathlib import Path

import torch

from ..util import atomic_path
from .hourglass import NetConfig, SkeletonNet


def save_checkpoint(path: str | os.PathLike, **state) -> None:
    """``torch.save(state)`` atomically: a reader never sees half a checkpoint."""
    with atomic_path(Path(path)) as tmp:
        torch.save(state, tmp)


def load_model(path: str | os.PathLike, device="cpu") -> SkeletonNet:
    """A SkeletonNet in eval mode from a checkpoint or ``best.pt`` (a dict with ``net``, the
    :class:`NetConfig` fields, and ``model``, the state dict)."""
    state = torch.load(path, map_location=device, weights_only=False)
    model = SkeletonNet(NetConfig(**state["net"]))
    model.load_state_dict(state["model"])
    return model.eval()
