"""Perfect maps: a stand-in for a network whose joint and bone maps are the training targets of a
known rig, to measure what the extraction (and the detail stage's cubes and graft) can reach."""

from __future__ import annotations

import numpy as np

from ..data.targets import bone_map, joint_map
from ..rig import Skeleton


class OracleNet:
    """Answers as a ``model.runtime.Predictor`` does, with the targets of ``rig`` (canonical
    frame): ``predict`` on ``grid`` (the whole grid of the features it is asked about; its
    ``size`` is the predictor's ``grid``), ``cube_maps`` on each detail cube's own grid.
    ``extraction``: the settings a tuned model's JSON would carry (None: the caller's)."""

    path = None

    def __init__(self, rig: Skeleton, grid, extraction: dict | None = None, size: int | None = None):
        self.rig, self.whole, self.extraction = rig, grid, extraction
        self.grid = size or (grid.size if grid is not None else None)

    def predict(self, channels, granularity=0.02, channel_index=None):
        return joint_map(self.whole, self.rig), bone_map(self.whole, self.rig)

    def cube_maps(self, cubes: list, granularity=0.02) -> tuple[np.ndarray, np.ndarray]:
        return (np.stack([joint_map(c.grid, self.rig) for c in cubes]),
                np.stack([bone_map(c.grid, self.rig) for c in cubes]))
