"""Torch datasets over shard folders (see ``volskel.data.shards``)."""

from __future__ import annotations

import numpy as np
import torch
from torch.utils.data import Dataset

from ..data.shards import ShardReader
from ..model.inputs import network_input


class ShardDataset(Dataset):
    """Samples of one or more shard folders as tensors:
    x (C,N,N,N) network input, g () granularity, mask/joints/bones (1,N,N,N).
    ``channels`` selects input channels (e.g. [0] for the SDF-only ablation)."""

    def __init__(self, folders, channels=None, repeat=None):
        self.readers = [ShardReader(f) for f in folders]
        grids = {r.settings["grid"] for r in self.readers}
        if len(grids) != 1:
            raise ValueError(f"shard folders mix grid sizes {sorted(grids)}")
        self.grid = grids.pop()
        self.channels = channels
        repeat = repeat or [1] * len(self.readers)
        # (reader, sample) pairs; a folder listed with repeat k is seen k times per epoch
        self.index = [(r, i) for r, k in zip(range(len(self.readers)), repeat) for _ in range(int(k))
                      for i in range(len(self.readers[r]))]

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, i: int) -> dict:
        r, k = self.index[i]
        s = self.readers[r].read(k)
        x = network_input(s["features"])
        if self.channels is not None:
            x = x[self.channels]
        g = s["granularity"]
        return {"x": torch.from_numpy(np.ascontiguousarray(x)),
                "g": torch.tensor(0.02 if not np.isfinite(g) else g, dtype=torch.float32),
                "mask": torch.from_numpy(s["mask"][None].astype(np.float32)),
                "joints": torch.from_numpy(s["joints"][None]),
                "bones": torch.from_numpy(s["bones"][None])}
