"""The fixed transform from physical feature channels to network input (numpy, shared by every
runtime so torch and onnxruntime see the same numbers)."""

from __future__ import annotations

import numpy as np


def network_input(channels: np.ndarray) -> np.ndarray:
    """(5,N,N,N) features (see ``volskel.features.Features``) -> (5,N,N,N) float32, each channel
    brought to roughly [-1, 1]:

    sdf       voxels / (N/8): ±1 at an eighth of the grid, clipped to ±4;
    k1, k2    asinh(k / 10) (1/canonical units): linear for gentle bends, logarithmic for creases;
    diameter  × 10 (canonical units; a limb of diameter 0.1 gives 1);
    density   log1p(density) / 3.
    """
    c = np.asarray(channels, dtype=np.float32)
    n = c.shape[1]
    out = np.empty_like(c)
    out[0] = np.clip(c[0] / (n / 8.0), -4.0, 4.0)
    out[1:3] = np.arcsinh(c[1:3] / 10.0)
    out[3] = c[3] * 10.0
    out[4] = np.log1p(np.maximum(c[4], 0.0)) / 3.0
    return out
