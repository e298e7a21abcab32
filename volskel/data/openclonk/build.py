"""``volskel data openclonk``: a RigNet-layout dataset of the rigged creatures in Debian's
``openclonk-data`` (OGRE meshes and skeletons inside the game's group files), a third game's
artists: a held-out source for evaluation (every model is in the ``test`` split)."""

from __future__ import annotations

import json
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from ...arrays import unique_rows
from ...errors import InputError
from ...io.assimp_rig import read_assimp_rig
from ...io.mesh import format_obj
from ...io.rignet import format_rignet
from ...rig import Skeleton
from ...util import progress, write_text_atomic
from ..debian import cached_member
from ..rig_cleanup import MIN_WEIGHT_SHARE, finish_rig
from .c4group import read_group

PACKAGE = "openclonk-data"
OBJECTS_IN_DEB = "./usr/share/games/openclonk/Objects.ocd"
LICENSE = ("OpenClonk content by the OpenClonk Team and contributors, ISC, CC BY 3.0 or CC0 "
           "(https://www.openclonk.org, Debian openclonk-data's copyright)")

#: The creature rigs of OpenClonk 8.1, each checked by eye on its three-view picture:
#: mesh in Objects.ocd -> (id, character, category). The Clonk's outfits share its skeleton.
CHARACTERS = {
    "Clonk.ocd/Graphics.mesh": ("clonk", "clonk", "human"),
    "Clonk.ocd/GraphicsAlchemist.mesh": ("clonk_alchemist", "clonk", "human"),
    "Clonk.ocd/GraphicsFarmer.mesh": ("clonk_farmer", "clonk", "human"),
    "Clonk.ocd/GraphicsSteampunk.mesh": ("clonk_steampunk", "clonk", "human"),
    "Animals.ocd/Wipf.ocd/Graphics.mesh": ("wipf", "wipf", "quadruped"),
    "Animals.ocd/Puka.ocd/Graphics.mesh": ("puka", "puka", "quadruped"),
    "Animals.ocd/Chippie.ocd/Graphics.mesh": ("chippie", "chippie", "other"),
    "Animals.ocd/Squid.ocd/Graphics.mesh": ("squid", "squid", "other"),
    "Animals.ocd/Fish.ocd/Graphics.mesh": ("fish", "fish", "fish"),
    "Animals.ocd/Piranha.ocd/Graphics.mesh": ("piranha", "piranha", "fish"),
    "Animals.ocd/Shark.ocd/Graphics.mesh": ("shark", "shark", "fish"),
}
#: Rigged creatures not used, and why (OpenClonk 8.1).
NOT_USED = {
    "Animals.ocd/Bat.ocd/Graphics.mesh": "OGRE mesh format 1.41, which assimp does not read",
    "Animals.ocd/Mooq.ocd/Graphics.mesh": "OGRE mesh format 1.41, which assimp does not read",
    "Animals.ocd/Butterfly.ocd/Graphics.mesh": "four triangles: no body to rig",
}
#: A joint this close (× the character's size) to its parent is the same joint (OGRE stores each
#: bone's head only, and a bone parented at its parent's head has a head but no length).
SAME_JOINT = 1e-3


@dataclass
class OpenClonkRig:
    """vertices (V,3) and faces (F,3), welded, +y up, facing +z, its left at +x (OpenClonk's own
    frame), game units; skeleton with (V,J) weights; the bones dropped."""

    vertices: np.ndarray
    faces: np.ndarray
    skeleton: Skeleton
    dropped_bones: list[str]
    flipped: bool


def locate_objects(cache: Path, deb: Path | None = None) -> Path:
    """``Objects.ocd`` of OpenClonk: in ``cache``, else taken out of ``deb`` (or of a .deb fetched
    with ``apt-get download openclonk-data`` into ``cache``)."""
    return cached_member(cache, PACKAGE, "112 MB", OBJECTS_IN_DEB, deb)


def read_ogre_rig(files: dict[str, bytes], mesh_path: str) -> tuple[np.ndarray, np.ndarray, Skeleton]:
    """The skinned mesh at ``mesh_path`` of a group's ``files``, read by assimp with the
    skeletons of its folder beside it (a mesh names its skeleton file)."""
    folder = mesh_path.rpartition("/")[0]
    with tempfile.TemporaryDirectory(prefix="volskel-ogre-") as tmp:
        for path, data in files.items():
            if path.rpartition("/")[0] == folder and path.endswith((".skeleton", ".mesh")):
                (Path(tmp) / path.rpartition("/")[2]).write_bytes(data)
        return read_assimp_rig(Path(tmp) / mesh_path.rpartition("/")[2])


def weld(vertices: np.ndarray, faces: np.ndarray, weights: sp.csr_matrix):
    """Merge vertices at one position (OGRE splits a vertex per UV seam and normal, so a mesh
    reads as loose triangles): (U,3) vertices, (F,3) faces, (U,J) weights of each position's
    first vertex, and the faces that do not collapse."""
    key = np.round(vertices / max(float(np.ptp(vertices, axis=0).max()), 1e-12), 7)
    _, first, inverse = unique_rows(key, return_index=True, return_inverse=True)
    faces = inverse[faces]
    ok = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    return vertices[first], faces[ok], weights[first]


def convert_ogre(vertices: np.ndarray, faces: np.ndarray, skeleton: Skeleton) -> OpenClonkRig | str:
    """A clean character rig from an OGRE rig as assimp reads it, or the reason it cannot be one:
    vertices welded, those without weight given to the root; bones that move no skin, bones at
    their parent's head and bones far outside the mesh dropped (their skin and children go to the
    nearest kept ancestor); each leaf bone's end added where it lies inside the mesh
    (:func:`~volskel.data.rig_cleanup.finish_rig`)."""
    verts, faces, W = weld(np.asarray(vertices, np.float64), np.asarray(faces), skeleton.weights.tocsr())
    if len(faces) < 20:
        return f"only {len(faces)} faces"
    weights = W.toarray()
    # a vertex without weight is drawn in the model's frame by the game: it follows the root
    weights[weights.sum(axis=1) <= 0, np.flatnonzero(skeleton.parents < 0)[0]] = 1.0
    size = float(np.ptp(verts, axis=0).max())
    names = list(skeleton.names)
    joints, parents = skeleton.positions.astype(np.float64), skeleton.parents
    share = weights.sum(axis=0) / max(weights.sum(), 1e-300)
    same = (parents >= 0) & (np.linalg.norm(joints - joints[np.maximum(parents, 0)], axis=1) < SAME_JOINT * size)
    keep = (share >= MIN_WEIGHT_SHARE) & ~same
    if keep.sum() < 2:
        return f"{int(keep.sum())} bone(s) deform the mesh"
    finished = finish_rig(verts, faces, joints, parents, weights, names, keep)
    if finished is None:
        return "every joint lies outside the mesh"
    faces, skel, dropped, flipped = finished
    return OpenClonkRig(verts, faces, skel, dropped, flipped)


def build_openclonk(out: Path, cache: Path, deb: Path | None = None, previews: bool = True) -> dict:
    """Write ``out/obj``, ``out/rig_info``, ``out/meta.json``, ``out/split.json`` (every model in
    ``test``) and one ``out/check/<id>.png`` per rig; returns a summary."""
    objects = locate_objects(cache, deb)
    files = read_group(objects.read_bytes(), objects.name)
    missing = sorted(set(CHARACTERS) - set(files))
    if missing:
        raise InputError(f"{objects.name} lacks {missing[:3]}: not the OpenClonk 8.1 data this importer was checked on")
    (out / "obj").mkdir(parents=True, exist_ok=True)
    (out / "rig_info").mkdir(parents=True, exist_ok=True)
    if previews:
        (out / "check").mkdir(parents=True, exist_ok=True)
    models, skipped = {}, dict(NOT_USED)
    for rel, (mid, character, category) in progress(CHARACTERS.items(), desc="OpenClonk rigs", unit="model"):
        rig = convert_ogre(*read_ogre_rig(files, rel))
        if isinstance(rig, str):
            skipped[rel] = rig
            continue
        write_text_atomic(out / "obj" / f"{mid}.obj",
                          format_obj(rig.vertices, rig.faces, 6, f"OpenClonk Objects.ocd/{rel}: {LICENSE}"))
        write_text_atomic(out / "rig_info" / f"{mid}.txt", format_rignet(rig.skeleton))
        if previews:
            from ...viz import save_rig_preview

            save_rig_preview(out / "check" / f"{mid}.png", rig.vertices, rig.faces, rig.skeleton,
                             title=f"{mid} ({rel}): {len(rig.skeleton)} joints", views=("front", "side", "top"))
        models[mid] = {"category": category, "character": character, "file": f"Objects.ocd/{rel}",
                       "licence": LICENSE, "split": "test", "vertices": len(rig.vertices), "faces": len(rig.faces),
                       "joints": len(rig.skeleton), "dropped_bones": rig.dropped_bones, "faces_flipped": rig.flipped}
    split = {"test": sorted(models)}
    meta = {"source": f"Debian {PACKAGE}, {LICENSE}", "frame": "+y up, +z front, right-handed, game units",
            "models": models, "skipped": skipped}
    write_text_atomic(out / "meta.json", json.dumps(meta, indent=1))
    write_text_atomic(out / "split.json", json.dumps(split, indent=1))
    return {"models": len(models), "characters": len({m["character"] for m in models.values()}),
            "skipped": len(skipped),
            "per_category": {c: sum(1 for m in models.values() if m["category"] == c)
                             for c in sorted({m["category"] for m in models.values()})},
            "joints": [min(m["joints"] for m in models.values()), max(m["joints"] for m in models.values())]}
