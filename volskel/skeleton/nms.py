"""Soft non-maximum suppression of the joint map (Bodla et al. 2017, Gaussian decay)."""

from __future__ import annotations

from typing import Callable

import numpy as np


def soft_nms(prob: np.ndarray, sigma: float, threshold: float, max_joints: int = 256,
             allowed: np.ndarray | None = None, mirror: Callable[[np.ndarray], np.ndarray] | None = None,
             on_plane: float = 1.0) -> np.ndarray:
    """Joint positions (K,3) in continuous voxel coordinates from a (N,N,N) probability map.

    Repeatedly take the most probable voxel; if it is below ``threshold`` stop; place a joint at
    the probability-weighted mean of its 3×3×3 neighbourhood (sub-voxel); multiply the map by
    1 − exp(−d²/2σ²) around it (d in voxels). Only a window of ±3.5σ is touched per joint.
    ``allowed`` (N,N,N) bool: the voxels that may be taken (all when None); the sub-voxel mean
    still weighs ``prob`` in the others, so a joint beside an excluded voxel is not pushed away.

    ``mirror`` ((P,3) voxel coordinates -> their mirror images across a bilateral plane) is for a
    map searched on one half of the plane (:func:`.symmetry.symmetric_soft_nms`): a joint within
    ``on_plane`` voxels of the plane is one joint on it, and the map decays around its voxel
    projected onto the plane, alike on both sides. Around the voxel itself, up to half a voxel off
    the plane, the map decayed less on the plane's other side and often gave a second joint there.
    """
    p = np.array(prob, dtype=np.float64, copy=True)
    if allowed is not None:
        p[~allowed] = 0.0
    n = np.array(p.shape)
    r = int(np.ceil(3.5 * sigma))

    def decay(centre: np.ndarray) -> None:
        lo = np.maximum(np.ceil(centre - r).astype(np.int64), 0)
        hi = np.minimum(np.floor(centre + r).astype(np.int64) + 1, n)
        if np.any(hi <= lo):
            return
        gx, gy, gz = (np.exp(-0.5 * ((np.arange(lo[d], hi[d]) - centre[d]) / sigma) ** 2) for d in range(3))
        p[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]] *= 1.0 - gx[:, None, None] * gy[None, :, None] * gz[None, None, :]

    joints = []
    for _ in range(max_joints):
        flat = int(np.argmax(p))
        if p.flat[flat] < threshold:
            break
        c = np.array(np.unravel_index(flat, p.shape))
        lo3, hi3 = np.maximum(c - 1, 0), np.minimum(c + 2, n)
        w = prob[lo3[0]:hi3[0], lo3[1]:hi3[1], lo3[2]:hi3[2]]
        ii = np.stack(np.meshgrid(*[np.arange(lo3[d], hi3[d]) for d in range(3)], indexing="ij"), -1)
        joint = (ii * w[..., None]).reshape(-1, 3).sum(0) / max(w.sum(), 1e-12)
        joints.append(joint)
        centre = c.astype(np.float64)
        if mirror is not None:
            twin_joint, twin = mirror(np.stack([joint, centre]))
            if np.linalg.norm(twin_joint - joint) < 2.0 * on_plane:
                centre = 0.5 * (centre + twin)
        decay(centre)
    return np.array(joints, dtype=np.float64).reshape(-1, 3)
