"""Turn one 0 A.D. PMD (and the standard skeleton it was skinned to) into a clean rig.

Rules (checked on the 0.0.26 data):
- PMD bone i is bone i of a ``<standard_skeleton>`` in depth-first order; the file is chosen by
  bone count, then by how closely the weighted vertices sit on the bone segments, then by name.
- Bones a rig lacks are stored as identity transforms: dropped.
- Kept: joints carrying skin weight, plus leaf end-joints of the XML lying inside the mesh
  (generalized winding number > 0.5). Dropped always: helper / IK / prop bones by name.
- Dropped joints' children are re-parented to the nearest kept ancestor; several roots are joined
  (the biggest tree keeps the root, the others hang from their nearest joint).
- Frame: the game is left-handed, y-up, facing -z, and PMD triangles wind clockwise seen from
  outside (Direct3D's convention: in right-handed coordinates the raw mesh has negative signed
  volume). Mirroring z gives right-handed, facing +z, and the mirror alone turns that winding
  counter-clockwise (outward, positive volume): the index order is kept. Rigs authored facing the other way (hawk, crow, sheep, hippo, ...) are
  detected from the head (or, for upright bipeds, the toes) and turned 180° about y. Left/right
  names are checked against the geometry (left = +x) and swapped where a rig names them the
  other way (the bovidae rigs).
"""

from __future__ import annotations

import difflib
import re
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ...arrays import normalized_rows
from ...features.sdf import inside_mesh
from ...rig import Skeleton, reroot_forest, unique_names
from .pmd import PMD
from .skeletons import StandardSkeleton

#: Helper, IK and prop bones: never animation joints of the body.
HELPER_BONE = re.compile(
    r"weapon|shield|helmet|neck_guard|ammo|projectile|quiver|sheath|prop|^ik|_ik|ik_|target|pole|ctrl|control|"
    r"helper|^knee_[LR]$|^elbow_[LR]$|rein|saddle|rider|banner|flag|arrow|spear|sword|torch|ground|bow$|cape",
    re.I)
#: A side word delimited by '_', '.' or the ends of the name.
_SIDE_WORD = re.compile(r"(?:(?<=_)|(?<=\.)|^)(L|R|l|r|left|right|Left|Right|LEFT|RIGHT)(?=$|_|\.)")
_SIDE_SWAP = {"L": "R", "R": "L", "l": "r", "r": "l", "left": "right", "right": "left", "Left": "Right",
              "Right": "Left", "LEFT": "RIGHT", "RIGHT": "LEFT"}
_HEAD = re.compile(r"head|skull", re.I)


@dataclass
class ZeroADRig:
    """vertices (V,3) float64 and faces (F,3) in volskel's frame (+y up, +z front, game units),
    the skeleton with (V,J) weights, and what was decided on the way."""

    vertices: np.ndarray
    faces: np.ndarray
    skeleton: Skeleton
    skeleton_file: str
    turned: bool = False
    swapped_sides: bool = False
    fit: float = 0.0
    dropped: list[str] = field(default_factory=list)


def bone_fit(pmd: PMD, std: StandardSkeleton) -> float:
    """Mean distance (/ mesh size) from each weighted vertex to the nearest bone segment incident
    to its strongest bone, with the hierarchy of ``std``: small when the XML matches the rig."""
    t = pmd.bone_translation
    child = np.flatnonzero(std.parents >= 0)
    a, b = t[std.parents[child]], t[child]
    strongest = pmd.bone_index[np.arange(len(pmd.bone_index)), np.argmax(pmd.bone_weight, axis=1)]
    ok = strongest >= 0
    if not ok.any() or not len(child):
        return np.inf
    q = pmd.positions[ok]
    ab = b - a
    tt = np.clip(np.einsum("vsd,sd->vs", q[:, None] - a[None], ab) / np.maximum(np.einsum("sd,sd->s", ab, ab), 1e-12), 0, 1)
    d = np.linalg.norm(a[None] + tt[..., None] * ab[None] - q[:, None], axis=-1)
    incident = (std.parents[child][None] == strongest[ok][:, None]) | (child[None] == strongest[ok][:, None])
    d = np.where(incident, d, np.inf).min(axis=1)
    d = d[np.isfinite(d)]
    return float(d.mean() / np.ptp(pmd.positions, axis=0).max()) if len(d) else np.inf


#: Skeleton files of machines and props (siege engines, ships, carts, markers): never a creature's.
MACHINE_SKELETON = re.compile(
    r"ballista|bow|sail|chariot|rein|net|marker|barrels|gastraphetes|gate|han_|lithobolos|maur_ch|oxybeles|"
    r"ram\.|polybolos|bridge|mill|boat|scorpio|ship|onager|sling|vehicle|aspron", re.I)


def choose_skeleton(pmd: PMD, name: str, skeletons: list[StandardSkeleton]) -> tuple[StandardSkeleton | None, float]:
    """The creature standard skeleton with the PMD's bone count that fits best; near-ties
    (within 1%) go to the file whose name is closest to the model's."""
    cands = [s for s in skeletons if len(s) == len(pmd.bone_translation) and not MACHINE_SKELETON.search(s.file)]
    if not cands:
        return None, np.inf
    fits = [bone_fit(pmd, s) for s in cands]
    best = min(fits)
    if not np.isfinite(best):
        return None, np.inf
    close = [s for s, f in zip(cands, fits) if f <= best * 1.01 + 1e-9]
    stem = name.lower().split("/")[-1]
    pick = max(close, key=lambda s: difflib.SequenceMatcher(None, stem, s.file.lower()).ratio())
    return pick, fits[cands.index(pick)]


def _identity_bones(pmd: PMD) -> np.ndarray:
    q = pmd.bone_rotation
    ident_rot = np.all(np.abs(np.abs(q) - [0, 0, 0, 1]) < 1e-5, axis=1)
    return ident_rot & (np.linalg.norm(pmd.bone_translation, axis=1) < 1e-5)


def convert_pmd(pmd: PMD, name: str, skeletons: list[StandardSkeleton]) -> ZeroADRig | None:
    """The clean rig of a PMD, or None when no standard skeleton fits or nothing is kept."""
    std, fit = choose_skeleton(pmd, name, skeletons)
    if std is None:
        return None
    # the game frame -> right-handed, facing +z: mirroring z also makes the clockwise PMD winding
    # counter-clockwise, so the faces keep their index order
    mirror = np.array([1.0, 1.0, -1.0])
    verts = pmd.positions * mirror
    faces = pmd.faces.copy()
    joints = pmd.bone_translation * mirror
    B = len(std)
    weights = np.zeros((len(verts), B))
    vi, slot = np.nonzero(pmd.bone_index >= 0)
    np.add.at(weights, (vi, pmd.bone_index[vi, slot]), pmd.bone_weight[vi, slot])
    weighted = weights.sum(axis=0) > 1e-6
    present = ~_identity_bones(pmd)
    helper = np.array([bool(HELPER_BONE.search(n)) for n in std.names])
    leaf_inside = std.is_leaf() & present
    if leaf_inside.any():
        leaf_inside[np.flatnonzero(leaf_inside)] = inside_mesh(joints[leaf_inside], verts, faces)
    keep = present & ~helper & (weighted | leaf_inside)
    if keep.sum() < 2:
        return None
    # nearest kept ancestor
    parents = np.full(B, -1, dtype=np.int64)
    for j in np.flatnonzero(keep):
        a = std.parents[j]
        while a >= 0 and not keep[a]:
            a = std.parents[a]
        parents[j] = a
    idx = np.flatnonzero(keep)
    remap = -np.ones(B, dtype=np.int64)
    remap[idx] = np.arange(len(idx))
    new_parents = np.where(parents[idx] >= 0, remap[np.maximum(parents[idx], 0)], -1)
    new_parents = reroot_forest(new_parents, joints[idx])
    # skin weight of dropped bones goes to their nearest kept ancestor (or the root)
    target = np.where(keep, remap, -1)
    for j in np.flatnonzero(~keep):
        a = std.parents[j]
        while a >= 0 and not keep[a]:
            a = std.parents[a]
        target[j] = remap[a] if a >= 0 else -1
    target[target < 0] = int(np.flatnonzero(new_parents < 0)[0])
    W = np.zeros((len(verts), len(idx)))
    np.add.at(W.T, target, weights.T)
    W = normalized_rows(W)
    names = [std.names[j] for j in idx]
    positions = joints[idx]
    turned = _faces_backwards(verts, positions, names)
    if turned:
        turn = np.array([-1.0, 1.0, -1.0])
        verts, positions = verts * turn, positions * turn
    swapped = _sides_swapped(positions, names)
    if swapped:
        names = [_swap_side(n) for n in names]
    skel = Skeleton(unique_names(names), positions, new_parents, sp.csr_matrix(W)).validate()
    dropped = [n for n, k in zip(std.names, keep) if not k and present[std.names.index(n)]]
    return ZeroADRig(verts, faces, skel, std.file, bool(turned), bool(swapped), float(fit), dropped)


def _faces_backwards(verts: np.ndarray, joints: np.ndarray, names: list[str]) -> bool:
    """True when the model faces -z: its head lies behind the joints' centre, or, for upright
    bodies whose head says little, its toes point backwards from the ankles."""
    depth = max(float(np.ptp(verts[:, 2])), 1e-9)
    head = [i for i, n in enumerate(names) if _HEAD.search(n)]
    if head:
        signal = (joints[head, 2].mean() - joints[:, 2].mean()) / depth
        if abs(signal) > 0.15:
            return signal < 0
    # toes: the lowest vertices reach further forward than the lowest joints
    y0, h = verts[:, 1].min(), np.ptp(verts[:, 1])
    low_v = verts[verts[:, 1] < y0 + 0.05 * h]
    low_j = joints[joints[:, 1] < y0 + 0.15 * h]
    if len(low_v) and len(low_j):
        return low_v[:, 2].mean() < low_j[:, 2].mean()
    return False


def _sides_swapped(joints: np.ndarray, names: list[str]) -> bool:
    """True when joints named left sit mostly at -x (volskel's left is +x, facing +z)."""
    side = [{m.group(1).lower()[0] for m in _SIDE_WORD.finditer(n)} for n in names]
    left = [i for i, s in enumerate(side) if s == {"l"}]
    right = [i for i, s in enumerate(side) if s == {"r"}]
    if len(left) < 2 or len(right) < 2:  # one feather or fin named 'left' says little
        return False
    return joints[left, 0].mean() < joints[right, 0].mean()


def _swap_side(name: str) -> str:
    """'arm_L' <-> 'arm_R', 'l_ear' <-> 'r_ear', 'fin_left' <-> 'fin_right'."""
    return _SIDE_WORD.sub(lambda m: _SIDE_SWAP[m.group(1)], name)
