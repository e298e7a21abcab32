"""Soft non-maximum suppression of the joint map (Bodla et al. 2017, Gaussian decay)."""

from __future__ import annotations

import numpy as np


def soft_nms(prob: np.ndarray, sigma: float, threshold: float, max_joints: int = 256) -> np.ndarray:
    """Joint positions (K,3) in continuous voxel coordinates from a (N,N,N) probability map.

    Repeatedly take the most probable voxel; if it is below ``threshold`` stop; place a joint at
    the probability-weighted mean of its 3×3×3 neighbourhood (sub-voxel); multiply the map by
    1 − exp(−d²/2σ²) around it (d in voxels). Only a window of ±3.5σ is touched per joint.
    """
    p = np.array(prob, dtype=np.float64, copy=True)
    n = np.array(p.shape)
    r = int(np.ceil(3.5 * sigma))
    offs = np.arange(-r, r + 1)
    g1 = np.exp(-0.5 * (offs / sigma) ** 2)
    joints = []
    for _ in range(max_joints):
        flat = int(np.argmax(p))
        if p.flat[flat] < threshold:
            break
        c = np.array(np.unravel_index(flat, p.shape))
        lo3, hi3 = np.maximum(c - 1, 0), np.minimum(c + 2, n)
        w = prob[lo3[0]:hi3[0], lo3[1]:hi3[1], lo3[2]:hi3[2]]
        ii = np.stack(np.meshgrid(*[np.arange(lo3[d], hi3[d]) for d in range(3)], indexing="ij"), -1)
        joints.append((ii * w[..., None]).reshape(-1, 3).sum(0) / max(w.sum(), 1e-12))
        lo, hi = np.maximum(c - r, 0), np.minimum(c + r + 1, n)
        gx, gy, gz = (g1[lo[d] - c[d] + r: hi[d] - c[d] + r] for d in range(3))
        p[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]] *= 1.0 - gx[:, None, None] * gy[None, :, None] * gz[None, None, :]
    return np.array(joints, dtype=np.float64).reshape(-1, 3)
