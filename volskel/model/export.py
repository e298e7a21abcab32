"""ONNX export of a trained SkeletonNet: inputs ``features`` (B,C,N,N,N) float32 (network input,
see ``model.inputs``) and ``granularity`` (B,) float32; outputs ``joints`` and ``bones``
(B,1,N,N,N) probabilities of the last module."""

from __future__ import annotations

import json
from pathlib import Path

import torch
from torch import nn

from ..util import atomic_path


class _Last(nn.Module):
    def __init__(self, net):
        super().__init__()
        self.net = net

    def forward(self, features, granularity):
        j, b = self.net(features, granularity)[-1]
        return torch.sigmoid(j), torch.sigmoid(b)


def export_onnx(model, path: str | Path, meta: dict | None = None, opset: int = 17) -> None:
    """Write ``path`` (.onnx) and ``path``.json (the net config and ``meta``) atomically."""
    cfg = model.cfg
    model = model.float().eval().to(memory_format=torch.contiguous_format)
    n = cfg.grid
    x = torch.zeros(1, cfg.in_channels, n, n, n)
    g = torch.full((1,), 0.02)
    path = Path(path)
    with atomic_path(path) as tmp:
        torch.onnx.export(_Last(model), (x, g), str(tmp), input_names=["features", "granularity"],
                          output_names=["joints", "bones"], opset_version=opset, dynamo=False,
                          dynamic_axes={"features": {0: "batch"}, "granularity": {0: "batch"},
                                        "joints": {0: "batch"}, "bones": {0: "batch"}})
    with atomic_path(path.with_suffix(".json")) as tmp:
        tmp.write_text(json.dumps({"net": cfg.to_dict()} | (meta or {}), indent=1))
