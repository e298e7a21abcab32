"""One SuperTuxKart ``.spm`` -> a clean character rig: the driver without its kart, the game's
left-handed frame made right-handed, joints that deform the character."""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ...rig import Skeleton
from ..rig_cleanup import MIN_WEIGHT_SHARE, finish_rig
from .spm import SPMesh

#: Bones that move the kart, its parts or a prop, not the character (checked on STK 1.4).
KART_BONE = re.compile(r"^(car|kart|steer|steerwheel|wheel.*|.*light.*|exhaust.*|spoiler.*|tablet|pen|remote|flute|"
                       r"carpet.*|antenna.*|engine.*|chassis.*|body_kart.*)$", re.IGNORECASE)


@dataclass
class STKRig:
    """vertices (V,3), faces (F,3) of the character alone, right-handed (+y up, facing +z, its
    left at +x), game units; skeleton with (V,J) weights; what was dropped and why."""

    vertices: np.ndarray
    faces: np.ndarray
    skeleton: Skeleton
    dropped_bones: list[str] = field(default_factory=list)
    dropped_faces: int = 0
    flipped: bool = False


def joint_arrays(mesh: SPMesh) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray]:
    """All armatures as one forest at the bind frame: names, (J,) parents, (J,3) positions (the
    joints' heads in the mesh's frame), and (D,) the joint index of each deforming joint, in the
    order the vertices' joint indices count them."""
    names, parents, positions, deform = [], [], [], []
    for a in mesh.armatures:
        base = len(names)
        names += a.names
        parents.append(np.where(a.parents >= 0, a.parents + base, -1))
        positions.append(a.world(mesh.bind_frame)[:, :3, 3])
        deform += list(range(base, base + a.used))
    return names, np.concatenate(parents), np.concatenate(positions), np.array(deform, np.int64)


def vertex_weights(mesh: SPMesh, deform: np.ndarray, n_joints: int) -> sp.csr_matrix:
    """(V,J) skin weights from the vertices' 4 (joint, weight) slots."""
    ok = (mesh.joints >= 0) & (mesh.joints < len(deform)) & (mesh.weights > 0)
    rows = np.nonzero(ok)[0]
    cols = deform[mesh.joints[ok]]
    return sp.csr_matrix((mesh.weights[ok], (rows, cols)), shape=(len(mesh.vertices), n_joints))


def convert_spm(mesh: SPMesh) -> STKRig | str:
    """The character rig of an animated .spm, or the reason it cannot be one."""
    if not mesh.armatures:
        return "no armature"
    names, parents, positions, deform = joint_arrays(mesh)
    W = vertex_weights(mesh, deform, len(names))
    kart = np.array([bool(KART_BONE.match(n)) for n in names])
    character = ~kart
    # a vertex belongs to the character when most of its weight is on character bones
    total = np.asarray(W.sum(axis=1)).ravel()
    on_character = np.asarray(W[:, character].sum(axis=1)).ravel()
    keep_vertex = (total > 0) & (on_character > 0.5 * total)
    keep_face = keep_vertex[mesh.faces].all(axis=1)
    if keep_face.sum() < 20:
        return f"only {int(keep_face.sum())} faces are weighted to character bones"
    used = np.unique(mesh.faces[keep_face])
    remap = -np.ones(len(mesh.vertices), np.int64)
    remap[used] = np.arange(len(used))
    faces = remap[mesh.faces[keep_face]]
    weights = W[used].toarray()
    weights[:, kart] = 0.0  # what the kart's bones moved of a character vertex is not the character's
    share = weights.sum(axis=0) / max(weights.sum(), 1e-300)
    keep = share >= MIN_WEIGHT_SHARE
    if keep.sum() < 2:
        return f"{int(keep.sum())} character bone(s) deform the mesh"
    # left-handed (x right) -> right-handed with the character's left at +x: mirror x, which
    # also turns the faces' winding, so each face's order is reversed
    mirror = np.array([-1.0, 1.0, 1.0])
    verts = mesh.vertices[used] * mirror
    faces = faces[:, ::-1]
    finished = finish_rig(verts, faces, positions * mirror, parents, weights, names, keep)
    if finished is None:
        return "every character joint lies outside the character's mesh"
    faces, skel, dropped, flipped = finished
    return STKRig(verts, faces, skel, dropped, int((~keep_face).sum()), flipped)
