"""``volskel data zeroad``: a RigNet-layout dataset from Debian's ``0ad-data`` package."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

from ...errors import InputError
from ...io.mesh import format_obj
from ...io.rignet import format_rignet
from ...util import progress, write_text_atomic
from ..debian import cached_member
from .convert import convert_pmd
from .pmd import parse_pmd
from .skeletons import parse_skeleton_xml

PUBLIC_ZIP_IN_DEB = "./usr/share/games/0ad/mods/public/public.zip"
PMD_PREFIX = "art/meshes/skeletal/"
PMD_SUFFIX = ".dae.cached.pmd"
LICENSE = "0 A.D. art by Wildfire Games, CC BY-SA 3.0 (https://play0ad.com)"
#: Rigged, but wrong for training (checked by eye on 0.0.26).
UNUSABLE = {
    "auroch_a": "bull mesh scaled x1.37 against unscaled bones",
    "auroch_b": "bull mesh scaled x1.37 against unscaled bones",
    "elephant_asian_male_b": "half rig",
    "seagull": "its skeleton is the hawk's, not fitted",
    "fish_generic": "a shoal on a 7-bone motion rig",
}
CATEGORY_OF_SKELETON = {
    "biped.xml": "human",
    "hawk.xml": "bird", "chicken.xml": "bird", "peacock.xml": "bird",
    "tuna.xml": "fish", "shark.xml": "fish", "fish_single.xml": "fish", "fish.xml": "fish", "whale.xml": "fish",
    "crocodile.xml": "other",
}
SPLIT_FILE = Path(__file__).with_name("split.json")
SPLIT_FRACTIONS = {"train": 0.7, "val": 0.1, "test": 0.2}
#: Average-linkage Chamfer distance (normalized units) under which two models are one cluster.
CLUSTER_DISTANCE = 0.015


def locate_public_zip(cache: Path, deb: Path | None = None) -> Path:
    """``public.zip`` of 0 A.D.: in ``cache``, else taken out of ``deb`` (or of a .deb fetched
    with ``apt-get download 0ad-data`` into ``cache``)."""
    return cached_member(cache, "0ad-data", "1.4 GB", PUBLIC_ZIP_IN_DEB, deb)


def model_id(member: str) -> str:
    return member[len(PMD_PREFIX):-len(PMD_SUFFIX)].replace("/", "_")


def convert_all(zf: zipfile.ZipFile) -> tuple[dict, dict]:
    """Every usable rig of the zip -> ({id: ZeroADRig}, {id: reason skipped})."""
    skeletons = []
    for name in sorted(zf.namelist()):
        if name.startswith("art/skeletons/") and name.endswith(".xml"):
            skeletons += parse_skeleton_xml(zf.read(name), name.rsplit("/", 1)[-1])
    members = sorted(n for n in zf.namelist() if n.startswith(PMD_PREFIX) and n.endswith(PMD_SUFFIX))
    rigs, skipped = {}, {}
    for member in progress(members, desc="0 A.D. rigs", unit="model"):
        mid = model_id(member)
        if mid in UNUSABLE:
            skipped[mid] = UNUSABLE[mid]
            continue
        pmd = parse_pmd(zf.read(member), member)
        if len(pmd.positions) < 10:
            skipped[mid] = f"placeholder ({len(pmd.positions)} vertices)"
            continue
        if len(pmd.bone_translation) == 0:
            skipped[mid] = "no bones"
            continue
        rig = convert_pmd(pmd, member[len(PMD_PREFIX):-len(PMD_SUFFIX)], skeletons)
        if rig is None:
            skipped[mid] = "no creature skeleton fits (marker, vehicle or prop)"
            continue
        rigs[mid] = rig
    return rigs, skipped


def shape_clusters(rigs: dict, threshold: float = CLUSTER_DISTANCE, seed: int = 0) -> dict[str, int]:
    """Cluster models by scale-normalized geometry: average-linkage over the symmetric Chamfer
    distance of 2,000 surface samples each (normalized frame); models on the same skeleton file
    with the same vertex and face counts (re-posed or re-textured copies) are joined too.
    Returns {id: cluster index}, indices 0..K-1 in order of first appearance."""
    import trimesh
    from scipy.cluster.hierarchy import fcluster, linkage
    from scipy.spatial import cKDTree
    from scipy.spatial.distance import squareform

    from ...io.normalize import fit_normalization

    ids = sorted(rigs)
    clouds = []
    for i in ids:
        r = rigs[i]
        n = fit_normalization(r.vertices, r.faces)
        m = trimesh.Trimesh(n.to_canonical(r.vertices), r.faces, process=False)
        clouds.append(trimesh.sample.sample_surface(m, 2000, seed=seed)[0])
    trees = [cKDTree(c) for c in clouds]
    D = np.zeros((len(ids), len(ids)))
    for a in range(len(ids)):
        for b in range(a + 1, len(ids)):
            D[a, b] = D[b, a] = 0.5 * (trees[b].query(clouds[a])[0].mean() + trees[a].query(clouds[b])[0].mean())
    labels = list(fcluster(linkage(squareform(D), "average"), threshold, criterion="distance"))
    signature = {}
    for k, i in enumerate(ids):
        r = rigs[i]
        key = (r.skeleton_file, len(r.vertices), len(r.faces))
        if key in signature:  # join the whole cluster of this copy to the earlier one's
            old, new = labels[k], labels[signature[key]]
            labels = [new if lab == old else lab for lab in labels]
        else:
            signature[key] = k
    first = {}
    for lab in labels:
        first.setdefault(lab, len(first))
    return {i: first[lab] for i, lab in zip(ids, labels)}


def split_by_cluster(categories: dict[str, str], clusters: dict[str, int], seed: int = 0) -> dict[str, list[str]]:
    """~70/10/20 train/val/test by cluster (a cluster never straddles splits), stratified by
    category: within each category, clusters in a seeded random order go to the split that is
    furthest below its share of that category's models."""
    rng = np.random.default_rng(seed)
    out = {k: [] for k in SPLIT_FRACTIONS}
    for cat in sorted(set(categories.values())):
        members = {}
        for i, c in clusters.items():
            if categories[i] == cat:
                members.setdefault(c, []).append(i)
        order = sorted(members)
        rng.shuffle(order)
        total = sum(len(v) for v in members.values())
        have = {k: 0 for k in SPLIT_FRACTIONS}
        for c in order:
            # the split with the largest deficit against its target share (train first on ties)
            k = max(SPLIT_FRACTIONS, key=lambda s: SPLIT_FRACTIONS[s] * total - have[s])
            out[k] += members[c]
            have[k] += len(members[c])
    return {k: sorted(v) for k, v in out.items()}


def build_zeroad(out: Path, cache: Path, deb: Path | None = None, resplit: bool = False) -> dict:
    """Write ``out/obj``, ``out/rig_info``, ``out/meta.json``, ``out/split.json``; returns a summary."""
    zf = zipfile.ZipFile(locate_public_zip(cache, deb))
    rigs, skipped = convert_all(zf)
    (out / "obj").mkdir(parents=True, exist_ok=True)
    (out / "rig_info").mkdir(parents=True, exist_ok=True)
    categories = {i: CATEGORY_OF_SKELETON.get(r.skeleton_file, "quadruped") for i, r in rigs.items()}
    clusters = shape_clusters(rigs)
    if SPLIT_FILE.is_file() and not resplit:
        split = json.loads(SPLIT_FILE.read_text())
        missing = set(rigs) - {i for v in split.values() for i in v}
        if missing:
            raise InputError(f"the committed split lacks {sorted(missing)[:5]}: rerun with --resplit")
    else:
        split = split_by_cluster(categories, clusters)
    for i, r in progress(rigs.items(), desc="writing", unit="model"):
        write_text_atomic(out / "obj" / f"{i}.obj", format_obj(r.vertices, r.faces, 6, LICENSE))
        write_text_atomic(out / "rig_info" / f"{i}.txt", format_rignet(r.skeleton))
    meta = {"source": "Debian 0ad-data, " + LICENSE, "frame": "+y up, +z front, right-handed, game units",
            "models": {i: {"category": categories[i], "cluster": clusters[i],
                           "split": next(k for k, v in split.items() if i in v),
                           "member": f"{PMD_PREFIX}{i}{PMD_SUFFIX}", "skeleton_file": r.skeleton_file,
                           "turned_180": r.turned, "swapped_sides": r.swapped_sides, "bone_fit": round(r.fit, 4),
                           "vertices": len(r.vertices), "faces": len(r.faces), "joints": len(r.skeleton)}
                       for i, r in rigs.items()},
            "skipped": skipped}
    write_text_atomic(out / "meta.json", json.dumps(meta, indent=1))
    write_text_atomic(out / "split.json", json.dumps(split, indent=1))
    summary = {"models": len(rigs), "clusters": len(set(clusters.values())), "skipped": len(skipped),
               "per_category": {c: sum(1 for v in categories.values() if v == c) for c in sorted(set(categories.values()))},
               "per_split": {k: len(v) for k, v in split.items()}}
    return summary
