"""``generate_character``: one deterministic rigged creature; ``generate_dataset``: many, in parallel."""

from __future__ import annotations

import json
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import igl
import numpy as np
import scipy.sparse as sp
import trimesh

from ...errors import MissingDependencyError
from ...io.mesh import format_obj
from ...io.rignet import format_rignet
from ...rig import Skeleton
from ...util import progress, write_text_atomic
from .creature import Creature
from .plans import PLANS, accessories
from .sdf import smooth_union_grid

PLAN_NAMES = tuple(sorted(PLANS))
#: Characters from this index on are the validation split (the shipped model trained on 0..3999).
VAL_START = 9800
#: Fraction of characters posed asymmetrically (random joint rotations through their skin).
ASYMMETRIC_FRACTION = 0.2


def _need(module: str):
    try:
        return __import__(module, fromlist=["_"])
    except ImportError as exc:
        raise MissingDependencyError(f"procedural creatures need {module}: pip install 'volskel[train]'") from exc


def skin_surface(c: Creature, rng: np.random.Generator, decimate: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Smooth union of the creature's primitives -> marching cubes -> optional decimation.
    Returns vertices (V,3), faces (F,3) outward."""
    measure = _need("skimage.measure")
    lo = np.min([p.bounds()[0] for p in c.prims], axis=0)
    hi = np.max([p.bounds()[1] for p in c.prims], axis=0)
    extent = float((hi - lo).max())
    res = int(rng.integers(56, 105))
    h = extent / res
    k = float(rng.uniform(0.004, 0.012)) * extent
    origin = lo - 4 * h
    shape = tuple(np.ceil((hi - lo) / h).astype(int) + 9)
    # parts thinner than the grid would vanish (and leave their joints outside): thicken them
    prims = [p.thickened(1.0 * h) for p in c.prims]
    c.prims[:] = prims
    field = smooth_union_grid(prims, origin, h, shape, k)
    v, f, _, _ = measure.marching_cubes(field, 0.0, spacing=(h, h, h))
    v = v + origin
    f = np.ascontiguousarray(f, dtype=np.int64)
    m = trimesh.Trimesh(v, f, process=False)
    if m.volume < 0:
        f = f[:, ::-1]
    if rng.random() < 0.6 and decimate:
        fs = _need("fast_simplification")
        v, f = fs.simplify(v.astype(np.float32), f.astype(np.int32), target_reduction=float(rng.uniform(0.3, 0.85)))
        v, f = v.astype(np.float64), np.ascontiguousarray(f, dtype=np.int64)
    return v, f


def _densify_near_joints(v, f, joints, non_leaf, rng):
    """Split faces near non-leaf joints 1 -> 4, as artists add edge loops where a mesh bends."""
    centroids = v[f].mean(axis=1)
    d = np.linalg.norm(centroids[:, None] - joints[non_leaf][None], axis=-1)
    # a joint's neighbourhood: the distance to its nearest surface point, times U(1.2, 2.0)
    local = d.min(axis=0) * rng.uniform(1.2, 2.0)
    near = np.flatnonzero((d < local[None]).any(axis=1))
    if len(near) == 0:
        return v, f
    return trimesh.remesh.subdivide(v, f, face_index=near)


def _cut_hole(v, f, rng, extent):
    center = v[rng.integers(len(v))]
    radius = rng.uniform(0.015, 0.04) * extent
    keep = np.linalg.norm(v[f].mean(axis=1) - center, axis=1) > radius
    return f[keep]


def skin_weights(c: Creature, v: np.ndarray, n_joints: int, extent: float) -> sp.csr_matrix:
    """(V,J) weights from the generating primitives: a soft-min over each primitive's signed
    distance (temperature 1% of the size), summed per owning joint, top 4, normalized."""
    d = np.stack([p.distance(v) for p in c.prims], axis=1)
    owners = np.array([p.owner for p in c.prims])
    tau = 0.01 * extent
    w = np.exp(-(d - d.min(axis=1, keepdims=True)) / tau)
    W = np.zeros((len(v), n_joints))
    np.add.at(W.T, owners, w.T)
    top = np.argsort(-W, axis=1)[:, 4:]
    np.put_along_axis(W, top, 0.0, axis=1)
    W[W < 1e-3 * W.max(axis=1, keepdims=True)] = 0.0  # relative to the row's largest weight
    W /= W.sum(axis=1, keepdims=True)
    return sp.csr_matrix(W)


def drop_outside_leaves(skel: Skeleton, V: np.ndarray, F: np.ndarray) -> Skeleton:
    """Remove end joints that the meshing left outside the surface (a tip thinner than the grid),
    as the 0 A.D. rules keep only end joints inside; their weight, if any, goes to the parent."""
    while True:
        leaf = ~np.isin(np.arange(len(skel)), skel.parents[skel.parents >= 0]) & (skel.parents >= 0)
        wn = igl.fast_winding_number(np.ascontiguousarray(V, np.float64), np.ascontiguousarray(F, np.int64), skel.positions)
        drop = np.flatnonzero(leaf & (wn < 0.5))
        if not len(drop):
            return skel
        skel = skel.without(drop)


def _joint_mass(skel: Skeleton) -> np.ndarray:
    """(J,) the skin weight each joint carries over all vertices (zeros without weights)."""
    return np.asarray(skel.weights.sum(axis=0)).ravel() if skel.weights is not None else np.zeros(len(skel))


def drop_coincident_joints(skel: Skeleton) -> Skeleton:
    """Remove weightless joints that sit on a child (a neck's last joint where the head starts: a
    bone of length zero that no animator could rotate and no binding could give geometry)."""
    mass = _joint_mass(skel)
    child = np.flatnonzero(skel.parents >= 0)
    parent = skel.parents[child]
    length = np.linalg.norm(skel.positions[child] - skel.positions[parent], axis=1)
    extent = float(np.ptp(skel.positions, axis=0).max()) or 1.0
    drop = np.unique(parent[(length < 1e-6 * extent) & (mass[parent] <= 0)])
    return skel.without(drop[drop != skel.root]) if len(drop) else skel


def name_weightless_tips(skel: Skeleton) -> Skeleton:
    """A copy where every leaf joint with no skin weight is named ``<name>_end``: a tip marker
    (a wing's or a tail's last joint beyond its last primitive) says so in its name, as the
    artists' conventions and volskel's own rigs do, so a binding that gives every other joint
    geometry is scored against a reference that follows the same rule."""
    leaf = ~np.isin(np.arange(len(skel)), skel.parents[skel.parents >= 0])
    mass = _joint_mass(skel)
    names = [f"{n}_end" if leaf[j] and mass[j] <= 0 and not n.endswith("_end") else n for j, n in enumerate(skel.names)]
    return Skeleton(names, skel.positions, skel.parents, skel.weights)


def generate_character(index: int, seed: int = 0, plan: str | None = None):
    """Character ``index`` of the set drawn with ``seed``: (vertices (V,3), faces (F,3),
    Skeleton with (V,J) weights, meta dict). Deterministic in (seed, index)."""
    from ...skin.pose import pose
    from ..augment import random_rotations

    rng = np.random.default_rng([seed, index])
    plan = plan or PLAN_NAMES[int(rng.integers(len(PLAN_NAMES)))]
    c = Creature(rng)
    PLANS[plan](c)
    if not c.hard:
        accessories(c)
    names, positions, parents = c.skeleton_arrays()
    J = len(names)
    extent = float(np.ptp(positions, axis=0).max())
    verts, faces, rows, owner_parts = [], [], [], []
    offset = 0
    body_weights = None
    if c.prims:
        v, f = skin_surface(c, rng)
        inside = igl.fast_winding_number(v, f, positions) > 0.5
        leaf = ~np.isin(np.arange(J), parents[parents >= 0])
        if not inside[~leaf].all():  # decimation thinned a limb off an inner joint: mesh again, finer
            v, f = skin_surface(c, rng, decimate=False)
        extent = float(np.ptp(v, axis=0).max())
        non_leaf = np.isin(np.arange(J), parents[parents >= 0])
        if rng.random() < 0.6:
            v, f = _densify_near_joints(v, f, positions, non_leaf, rng)
        if rng.random() < 0.15:
            for _ in range(3):  # a hole may not open the skin around a joint
                cut = _cut_hole(v, f, rng, extent)
                if (igl.fast_winding_number(v, cut, positions) > 0.5).all():
                    f = cut
                    break
        body_weights = skin_weights(c, v, J, extent)
        verts.append(v)
        faces.append(f)
        offset = len(v)
    for part in c.parts:
        pv, pf = np.asarray(part.mesh.vertices), np.asarray(part.mesh.faces)
        verts.append(pv)
        faces.append(pf + offset)
        owner_parts.append((offset, len(pv), part.owner))
        offset += len(pv)
    V = np.concatenate(verts)
    F = np.ascontiguousarray(np.concatenate(faces), dtype=np.int64)
    W = sp.lil_matrix((len(V), J))
    if body_weights is not None:
        W[: body_weights.shape[0]] = body_weights
    for start, n, owner in owner_parts:
        W[start:start + n, owner] = 1.0
    skel = name_weightless_tips(drop_coincident_joints(drop_outside_leaves(Skeleton(names, positions, parents, W.tocsr()), V, F))).validate()
    posed = bool(rng.random() < ASYMMETRIC_FRACTION)
    if posed:
        R = random_rotations(skel, rng, fraction=0.3, angles=(10.0, 35.0), symmetric=False)
        V_posed, skel_posed = pose(V, skel, R)
        inside = igl.fast_winding_number(V_posed, F, skel_posed.positions) > 0.5
        if inside.all():  # a pose that folds a thin part off its joint is not kept
            V, skel = V_posed, skel_posed
        else:
            posed = False
    # lift onto the ground and put the x-z centre at the origin
    shift = np.array([-(V[:, 0].max() + V[:, 0].min()) / 2, -V[:, 1].min(), -(V[:, 2].max() + V[:, 2].min()) / 2])
    V = V + shift
    skel = skel.with_positions(skel.positions + shift)
    meta = {"body_plan": plan, "params": c.params, "asymmetric_pose": posed, "hard_surface": c.hard,
            "vertices": len(V), "faces": len(F), "joints": len(skel), "components": 1 + len(c.parts) if c.prims else len(c.parts),
            "category": plan_category(plan)}
    return V, F, skel, meta


def plan_category(plan: str) -> str:
    if plan in ("bird", "ground_bird"):
        return "bird"
    if plan in ("fish", "sea_mammal"):
        return "fish"
    if plan.startswith(("humanoid", "ape", "biped", "multi_armed", "multi_headed_biped", "winged", "robot_humanoid")):
        return "human"
    if plan.startswith(("quadruped", "long_neck", "trunk", "horned", "antlered", "multi_headed_quadruped", "dragon",
                        "centaur", "robot_quadruped", "frog")):
        return "quadruped"
    return "other"


def _write_one(args):
    out, index, seed = args
    model_id = f"synth_{seed}_{index:06d}"
    obj, rig = out / "obj" / f"{model_id}.obj", out / "rig_info" / f"{model_id}.txt"
    meta_path = out / "meta" / f"{model_id}.json"
    if obj.exists() and rig.exists() and meta_path.exists():
        return model_id, json.loads(meta_path.read_text()), False
    V, F, skel, meta = generate_character(index, seed)
    write_text_atomic(obj, format_obj(V, F))
    write_text_atomic(rig, format_rignet(skel))
    write_text_atomic(meta_path, json.dumps(meta))
    return model_id, meta, True


def generate_dataset(out: Path, count: int, seed: int = 0, workers: int | None = None, start: int = 0) -> dict:
    """Write characters start..start+count-1 in the RigNet layout plus ``meta.json`` (all models,
    merged with what is already there) and ``split.json`` (index >= VAL_START: val, the rest:
    train). Existing characters are kept (resumable)."""
    for sub in ("obj", "rig_info", "meta"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    jobs = [(out, i, seed) for i in range(start, start + count)]
    results = []
    workers = max(1, workers or os.cpu_count() or 1)
    if workers == 1:
        results = [_write_one(j) for j in progress(jobs, desc="creatures", unit="char")]
    else:
        with ProcessPoolExecutor(workers) as pool:
            results = list(progress(pool.map(_write_one, jobs, chunksize=4), total=len(jobs), desc="creatures", unit="char"))
    meta_file = out / "meta.json"
    meta = json.loads(meta_file.read_text()) if meta_file.exists() else {"source": "volskel procedural creatures", "models": {}}
    for model_id, m, _ in results:
        meta["models"][model_id] = m
    write_text_atomic(meta_file, json.dumps(meta, indent=0))
    index = {m: int(m.rsplit("_", 1)[1]) for m in meta["models"]}
    split = {"train": sorted(m for m, i in index.items() if i < VAL_START),
             "val": sorted(m for m, i in index.items() if i >= VAL_START), "test": []}
    write_text_atomic(out / "split.json", json.dumps(split, indent=0))
    per_plan = {}
    for m in meta["models"].values():
        per_plan[m["body_plan"]] = per_plan.get(m["body_plan"], 0) + 1
    return {"written": sum(1 for r in results if r[2]), "skipped": sum(1 for r in results if not r[2]),
            "per_body_plan": dict(sorted(per_plan.items())), "total": len(meta["models"])}
