"""Training samples in compressed shards: ``volskel data build``.

A shard is a zip (``shard_00012.npz``) holding, per sample ``s{k}``:
    s{k}_features  (5,N,N,N) float16   the volumetric features
    s{k}_mask      packed bits of the (N,N,N) interior+surface mask
    s{k}_joints    (N,N,N) uint8       joint target ×255
    s{k}_bones     (N,N,N) uint8       bone target ×255
    s{k}_positions (J,3) float32       the character's joints, canonical frame
    s{k}_parents   (J,) int32          their parents (root -1)
and a JSON of its samples beside it; ``manifest.json`` lists every sample (shard, key, model id,
variant, granularity) and the settings. A detail build's samples are cubes of a character (its
``origin`` and ``voxel_size`` the cube's grid), their joints the rig's inside the cube. Members
are read one by one, so any sample is random access without decompressing its shard.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import zipfile
import zlib
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

from ..util import atomic_path, progress, write_text_atomic
from .synth.levels import LEVELS, detail_levels
from .targets import TARGET_SIGMA, bone_map, granularity, joint_map


#: The whole grid a detail build measures granularity and places cubes on (the shipped model's).
DETAIL_COARSE_GRID = 48


def mesh_features(vertices: np.ndarray, faces: np.ndarray, grid: int):
    """The ``features.Features`` of a character's mesh (input frame arrays) at ``grid``³."""
    from ..features import compute_features
    from ..io.mesh import validated_mesh

    return compute_features(validated_mesh(vertices, faces), grid=grid)


def make_samples(vertices: np.ndarray, faces: np.ndarray, skel, grid: int, sigma: float = TARGET_SIGMA,
                 levels: bool = False, feats=None) -> list[dict]:
    """Features, mask, targets and granularity of one character (input frame arrays): one sample,
    or with ``levels`` one per level of detail of its rig (``synth.levels``), the features computed
    once and shared. ``feats``: the mesh's :func:`mesh_features`, when already computed (another
    rig of the same mesh)."""
    feats = feats if feats is not None else mesh_features(vertices, faces, grid)
    shared = {"features": feats.channels.astype(np.float16), "mask": np.packbits(feats.mask.ravel()),
              "normalization": feats.normalization.matrix().tolist(), "origin": feats.grid.origin.tolist(),
              "voxel_size": feats.grid.voxel_size, "mesh_features": feats}
    canon = skel.with_positions(feats.normalization.to_canonical(skel.positions))
    step = 0.5 * feats.grid.voxel_size
    masks = detail_levels(canon, feats.diameter_points, feats.diameter_values, step) if levels else [None]
    out = []
    for drop in masks:
        rig = canon if drop is None else canon.without(drop)
        g = granularity(rig, feats.diameter_points, feats.diameter_values, step)
        out.append(shared | {"joints": np.round(joint_map(feats.grid, rig, sigma) * 255).astype(np.uint8),
                             "bones": np.round(bone_map(feats.grid, rig, sigma) * 255).astype(np.uint8),
                             "positions": rig.positions.astype(np.float32), "parents": rig.parents.astype(np.int32),
                             "granularity": g})
    return out


def make_sample(vertices: np.ndarray, faces: np.ndarray, skel, grid: int, sigma: float = TARGET_SIGMA) -> dict:
    """Features, mask, targets and granularity of one character (input frame arrays)."""
    return make_samples(vertices, faces, skel, grid, sigma)[0]


def _write_array(zf: zipfile.ZipFile, name: str, array: np.ndarray) -> None:
    buf = io.BytesIO()
    np.lib.format.write_array(buf, np.ascontiguousarray(array), allow_pickle=False)
    zf.writestr(name + ".npy", buf.getvalue())


def _build_shard(task) -> dict:
    """Compute and write one shard; returns its sample list (and failures)."""
    from ..io.dataset import RigDataset
    from .augment import augment

    root, out, shard_name, ids, grid, n_aug, seed, sigma, levels, detail = task
    data = RigDataset(root)
    samples, failed = [], []
    path = out / f"{shard_name}.npz"
    # the rest-pose features of the last mesh: the next model may be the same mesh rigged at
    # another level of detail (a human body's rigs), whose features are then computed and stored once
    last_mesh, last_feats, last_key = None, None, None
    with atomic_path(path) as tmp:
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=3) as zf:
            for model_id in ids:
                try:
                    digest = hashlib.sha1(data.mesh_path(model_id).read_bytes()).hexdigest()
                    mesh, skel = data.load(model_id)
                    V, F = np.asarray(mesh.vertices), np.asarray(mesh.faces)
                    rng = np.random.default_rng([seed, zlib.crc32(model_id.encode())])
                    variants = [(V, skel, {"augmented": False})]
                    for _ in range(n_aug):
                        a = augment(V, F, skel, rng)
                        if a is not None:
                            variants.append((a[0], a[1], {"augmented": True} | a[2]))
                    for v_idx, (vv, ss, info) in enumerate(variants):
                        if detail is not None:
                            reuse = v_idx == 0 and digest == last_mesh
                            if not reuse:
                                last_feats = _detail_basis(vv, F, ss, detail, rng)
                            last_mesh = digest if v_idx == 0 else None
                            samples += _write_cubes(zf, len(samples), last_feats, ss, sigma,
                                                    {"shard": shard_name, "id": model_id, "variant": v_idx,
                                                     "category": data.category(model_id)} | info)
                            continue
                        first = f"s{len(samples)}"
                        reuse = v_idx == 0 and digest == last_mesh
                        made = make_samples(vv, F, ss, grid, sigma, levels, feats=last_feats if reuse else None)
                        if v_idx == 0:
                            last_mesh, last_feats = digest, made[0]["mesh_features"]
                            last_key = last_key if reuse else first
                        for level, s in enumerate(made):
                            key = f"s{len(samples)}"
                            # coarser levels, and another rig of the same mesh, read the first's features
                            shared = ("features", "mask") if level == 0 and not reuse else ()
                            for name in shared + ("joints", "bones", "positions", "parents"):
                                _write_array(zf, f"{key}_{name}", s[name])
                            features_key = last_key if reuse else first
                            samples.append({"shard": shard_name, "key": key, "id": model_id, "variant": v_idx,
                                            "granularity": s["granularity"], "normalization": s["normalization"],
                                            "origin": s["origin"], "voxel_size": s["voxel_size"],
                                            "category": data.category(model_id)} | info
                                           | ({"level": level} if levels else {})
                                           | ({"features_key": features_key} if levels or reuse else {}))
                except Exception as exc:  # one bad character never stops a build
                    last_mesh = None  # its features may be half written: the next mesh computes its own
                    failed.append({"id": model_id, "reason": f"{type(exc).__name__}: {str(exc)[:200]}"})
    result = {"samples": samples, "failed": failed}
    write_text_atomic(out / f"{shard_name}.json", json.dumps(result))
    return result


def _detail_basis(vertices: np.ndarray, faces: np.ndarray, skel, detail: dict, rng: np.random.Generator) -> dict:
    """The whole mesh's features and the detail cubes of one mesh (``detail``: side, coarse grid),
    centred on its rig's leaves, jittered: shared by every rig of that mesh (a body's levels)."""
    from ..features.crop import cube_features
    from .crops import jittered_centers

    feats = mesh_features(vertices, faces, detail["coarse_grid"])
    canon = skel.with_positions(feats.normalization.to_canonical(skel.positions))
    bounds = np.stack([feats.vertices.min(axis=0), feats.vertices.max(axis=0)])
    centers = jittered_centers(canon, rng, detail["side"], bounds=bounds)
    return {"feats": feats, "cubes": cube_features(feats, centers, detail["side"], detail["size"]), "keys": {}}


def _write_cubes(zf: zipfile.ZipFile, start: int, basis: dict, skel, sigma: float, meta: dict) -> list:
    """Write one rig's detail-cube samples (the cubes' features once per mesh); their manifest rows."""
    from .crops import cube_sample

    feats = basis["feats"]
    canon = skel.with_positions(feats.normalization.to_canonical(skel.positions))
    g = granularity(canon, feats.diameter_points, feats.diameter_values, 0.5 * feats.grid.voxel_size)
    rows = []
    for c, cube in enumerate(basis["cubes"]):
        key = f"s{start + len(rows)}"
        arrays = cube_sample(cube, canon, sigma)
        if c not in basis["keys"]:
            basis["keys"][c] = key
            arrays |= {"features": cube.channels.astype(np.float16), "mask": np.packbits(cube.mask.ravel())}
        for name, a in arrays.items():
            _write_array(zf, f"{key}_{name}", a)
        rows.append(meta | {"key": key, "features_key": basis["keys"][c], "cube": c, "granularity": g,
                            "normalization": feats.normalization.matrix().tolist(),
                            "origin": cube.grid.origin.tolist(), "voxel_size": cube.grid.voxel_size})
    return rows


def build_shards(source: Path, out: Path, grid: int = 88, augment: int = 0, split: str | None = None,
                 workers: int | None = None, seed: int = 0, shard_size: int = 64, limit: int | None = None,
                 sigma: float = TARGET_SIGMA, levels: bool = False, detail: bool = False) -> dict:
    """Build (or resume) the shards of a RigNet-layout dataset; returns a summary. ``levels``: also
    a sample per coarser level of detail of each rig (``synth.levels``; procedural creatures).
    ``detail``: the detail stage's samples instead, ``grid``³ cubes of edge
    ``skeleton.detail.DETAIL_SIDE`` around each rig's leaves (``data.crops``); the rigs of one mesh
    share its cubes."""
    from ..io.dataset import RigDataset

    data = RigDataset(source)
    ids = data.ids(split)[:limit]
    out.mkdir(parents=True, exist_ok=True)
    settings = {"source": str(Path(source).resolve()), "split": split, "grid": grid, "augment": augment, "seed": seed,
                "sigma_voxels": sigma, "format": 1} | ({"levels": "thickness"} if levels else {})
    if detail:
        if levels:
            from ..errors import InputError

            raise InputError("--detail and --levels do not combine (the detail cubes follow each rig as it is)")
        from ..skeleton.detail import DETAIL_SIDE

        settings["detail"] = {"side": DETAIL_SIDE, "size": grid, "coarse_grid": DETAIL_COARSE_GRID}
    old = out / "settings.json"
    if old.is_file() and json.loads(old.read_text()) != settings:
        from ..errors import InputError

        raise InputError(f"{out} holds shards built with other settings ({old}); use another --out")
    write_text_atomic(old, json.dumps(settings, indent=1))
    per_shard = max(1, shard_size // ((1 + augment) * (LEVELS if levels else 1) * (5 if detail else 1)))  # ~5 cubes a rig
    tasks, results = [], {}
    for k in range(0, len(ids), per_shard):
        name = f"shard_{k // per_shard:05d}"
        done = out / f"{name}.json"
        if done.is_file() and (out / f"{name}.npz").is_file():
            results[name] = json.loads(done.read_text())
        else:
            tasks.append((Path(source), out, name, ids[k:k + per_shard], grid, augment, seed, sigma, levels,
                          settings.get("detail")))
    new = 0
    workers = max(1, workers or os.cpu_count() or 1)
    bar = progress(total=len(ids), desc="samples", unit="char", initial=len(ids) - sum(len(t[3]) for t in tasks))
    if workers == 1 or len(tasks) <= 1:
        for t in tasks:
            results[t[2]] = _build_shard(t)
            new += len(results[t[2]]["samples"])
            bar.update(len(t[3]))
    else:
        with ProcessPoolExecutor(workers) as pool:
            futures = {pool.submit(_build_shard, t): t for t in tasks}
            for fut in as_completed(futures):
                t = futures[fut]
                results[t[2]] = fut.result()
                new += len(results[t[2]]["samples"])
                bar.update(len(t[3]))
    bar.close()
    samples = [s for name in sorted(results) for s in results[name]["samples"]]
    failed = [f for name in sorted(results) for f in results[name]["failed"]]
    write_text_atomic(out / "manifest.json", json.dumps({"settings": settings, "samples": samples, "failed": failed}))
    return {"samples": len(samples), "new": new, "characters": len(ids), "shards": len(results), "failed": len(failed)}


class ShardReader:
    """Random access to the samples of a shard folder (keeps shard zips open, per process)."""

    def __init__(self, folder: str | os.PathLike):
        self.folder = Path(folder)
        if not (self.folder / "manifest.json").is_file():
            from ..errors import InputError

            raise InputError(f"no training shards in {self.folder}: build them with `volskel data build` "
                             "(bench/build_training_data.sh builds every folder the shipped configs use)")
        manifest = json.loads((self.folder / "manifest.json").read_text())
        self.settings = manifest["settings"]
        self.samples = manifest["samples"]
        self._open: dict[str, np.lib.npyio.NpzFile] = {}

    def __len__(self) -> int:
        return len(self.samples)

    def read(self, i: int) -> dict:
        """{"features": (5,N,N,N) float32, "mask": (N,N,N) bool, "joints", "bones": (N,N,N) float32,
        "positions": (J,3) canonical joints, "parents": (J,), "granularity": float, ...meta}."""
        s = self.samples[i]
        z = self._open.get(s["shard"])
        if z is None:
            z = self._open[s["shard"]] = np.load(self.folder / f"{s['shard']}.npz")
        n = self.settings["grid"]
        k, f = s["key"], s.get("features_key", s["key"])
        return {"features": z[f"{f}_features"].astype(np.float32),
                "mask": np.unpackbits(z[f"{f}_mask"])[: n**3].reshape(n, n, n).astype(bool),
                "joints": z[f"{k}_joints"].astype(np.float32) / 255.0,
                "bones": z[f"{k}_bones"].astype(np.float32) / 255.0,
                "positions": z[f"{k}_positions"].astype(np.float64), "parents": z[f"{k}_parents"].astype(np.int64)} | s

    def __getstate__(self):  # picklable for DataLoader workers: reopen zips in each process
        d = self.__dict__.copy()
        d["_open"] = {}
        return d
