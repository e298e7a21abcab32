"""Validation by what users get: the skeleton extracted from the network's maps, scored against
each validation folder's reference joints, folder by folder (0 A.D., STK and synthetic apart).

The shards hold no mesh, so two metrics use the voxels instead: a joint's matching tolerance
is half the local thickness from the signed-distance channel (:func:`local_radius`; the
evaluation takes half the shape diameter measured on the mesh across the bone), and a bone is *bad* when more than a quarter of it lies in voxels outside the shape mask.
``volskel score`` gives the exact figures on a dataset's meshes.
"""

from __future__ import annotations

from dataclasses import replace

from pathlib import Path

import numpy as np
import torch

from ..data.shards import ShardReader
from ..eval.metrics import cd_j2j, hungarian_match, match_rates
from ..features.grid import Grid
from ..model.inputs import network_input
from ..rig import BAD_BONE_OUTSIDE, Skeleton
from ..skeleton import ExtractionSettings, extract_skeleton


def val_settings() -> ExtractionSettings:
    """Extraction for validation: the shipped model's tuned settings (its model.json), without
    symmetry (shards keep no symmetry plane)."""
    from ..model.runtime import model_meta

    tuned = model_meta().get("extraction") or {}
    return ExtractionSettings(**tuned, symmetrize=False)


def local_radius(sdf: np.ndarray, mask: np.ndarray, grid: Grid, points: np.ndarray, reach: int = 2) -> np.ndarray:
    """(P,) half the local thickness at ``points`` (canonical units): the largest distance to
    the surface (the SDF channel, in voxels) within ``reach`` voxels inside the shape, so that a
    joint near the surface of a thin part still gets the part's radius; at least a voxel, which
    the grid cannot resolve below."""
    from scipy.ndimage import maximum_filter

    depth = maximum_filter(np.where(mask, np.abs(sdf), 0.0), size=2 * reach + 1)
    idx = grid.voxel_index(points)
    return np.maximum(depth[idx[:, 0], idx[:, 1], idx[:, 2]], 1.0) * grid.voxel_size


def bad_bone_share(skel: Skeleton, mask: np.ndarray, grid: Grid, samples: int = 16) -> float:
    """Share of ``skel``'s bones with more than a quarter of ``samples`` points outside ``mask``."""
    bones = skel.bones
    if len(bones) == 0:
        return 0.0
    t = (np.arange(samples) + 0.5) / samples
    a, b = skel.positions[bones[:, 0]], skel.positions[bones[:, 1]]
    pts = a[:, None] + t[None, :, None] * (b - a)[:, None]
    idx = grid.voxel_index(pts.reshape(-1, 3))
    outside = ~mask[idx[:, 0], idx[:, 1], idx[:, 2]].reshape(len(bones), samples)
    return float(np.mean(outside.mean(axis=1) > BAD_BONE_OUTSIDE))


@torch.no_grad()
def skeleton_scores(model, folder: str | Path, limit: int, device, channels=None, autocast=None,
                    settings: ExtractionSettings | None = None) -> dict:
    """Mean CD-J2J (% of the model's size), MR-ref, IoU, bad bones (%) and joint count of the
    first ``limit`` samples of a shard folder (originals only: augmented variants are skipped)."""
    settings = settings or val_settings()
    reader = ShardReader(Path(folder))
    if reader.settings.get("detail"):  # a detail build's cubes: a hand may be one joint
        settings = replace(settings, min_joints=0)
    rows = []
    for i in range(len(reader)):
        if len(rows) >= limit:
            break
        s = reader.read(i)
        if s.get("augmented"):
            continue
        x = network_input(s["features"])
        if channels is not None:
            x = x[channels]
        g = s["granularity"] if np.isfinite(s["granularity"]) else 0.02
        xt = torch.from_numpy(np.ascontiguousarray(x))[None].to(device)
        gt = torch.tensor([g], dtype=torch.float32, device=device)
        with autocast() if autocast is not None else torch.autocast("cpu", enabled=False):
            jp, bp = model.predict(xt, gt)
        grid = Grid(x.shape[1], np.asarray(s["origin"], float), float(s["voxel_size"]))
        pred = extract_skeleton(jp[0, 0].float().cpu().numpy(), bp[0, 0].float().cpu().numpy(), s["mask"], grid,
                                None, settings)
        ref = Skeleton([f"j{k}" for k in range(len(s["positions"]))], s["positions"], s["parents"])
        tolerance = local_radius(s["features"][0], s["mask"], grid, ref.positions)
        rows.append([cd_j2j(pred, ref) * 100, match_rates(pred.positions, ref.positions, tolerance)[1] * 100,
                     hungarian_match(pred.positions, ref.positions, tolerance)[3] * 100,
                     bad_bone_share(pred, s["mask"], grid) * 100, len(pred)])
    if not rows:
        return {}
    mean = np.mean(rows, axis=0)
    return {"cd_j2j": float(mean[0]), "mr_ref": float(mean[1]), "iou": float(mean[2]),
            "bad_bones": float(mean[3]), "joints": float(mean[4]), "n": len(rows)}
