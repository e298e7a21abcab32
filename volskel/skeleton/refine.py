"""Sub-voxel joint placement with the exact mesh: each joint centred in its part's cross-section.

Artists put a joint in the middle of the limb, on the line of its bone. The soft-NMS peak is only
good to about a voxel (2.5% of the model at 48³), so each joint is moved to the centre of the
mesh's cross-section perpendicular to its bone: rays leave the joint in opposite pairs around
the bone axis, and each pair's first hits say how far the joint is off the middle along that
direction. A joint where bones branch (hips, shoulders, the root) has no single axis and is
centred along pairs of directions spread over the sphere. Leaf joints (head top, toes, tail tip)
are only centred across their bone, never moved along it, so they stay at the end of their part.
A move that would leave the mesh, or one with too few pairs hitting (an open sheet), is not made.

The same rays judge the joints the map puts outside the mesh: in a gap between two parts
(:func:`in_gaps`), inside a part whose surface is open (:func:`in_open_part`), or just past the
end of a part (:func:`pull_tips_inside` moves such a tip back in). And the humanoid's head joint,
which the map puts near the crown, is seated where the skull turns on the neck
(:func:`seat_head`), and its toes at the ball of the foot (:func:`seat_toes`).
"""

from __future__ import annotations

import numpy as np

from ..arrays import unit_vectors
from ..features.surface import local_frames
from ..features.symmetry import SymmetryPlane
from ..rig import BAD_BONE_OUTSIDE, BONE_OUT_SAMPLES, segment_samples
from .shape import ShapeQuery

#: Opposite ray pairs around a bone axis.
AXIS_PAIRS = 8
#: Pair directions for branching joints: the 3 axes, 6 face diagonals and 4 body diagonals.
_SPHERE_PAIRS = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [1, -1, 0], [1, 0, 1], [1, 0, -1], [0, 1, 1],
                          [0, 1, -1], [1, 1, 1], [1, 1, -1], [1, -1, 1], [-1, 1, 1]], float)
_SPHERE_PAIRS /= np.linalg.norm(_SPHERE_PAIRS, axis=1, keepdims=True)


def joint_axes(positions: np.ndarray, parents: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(J,3) unit bone axis at each joint and (J,) bool 'branching' (two or more children, or a
    root with other than one child: no single axis). The axis of a chain joint bisects its two
    bones; a leaf's is its bone's."""
    J = len(positions)
    n_child = np.bincount(parents[parents >= 0], minlength=J)
    axes = np.zeros((J, 3))
    has_parent = parents >= 0
    axes[has_parent] = unit_vectors(positions[has_parent] - positions[parents[has_parent]])
    # add the direction to the (only) child
    only = np.flatnonzero(has_parent & (n_child == 1)) if J else np.zeros(0, int)
    child_of = np.full(J, -1)
    kids = np.flatnonzero(has_parent)
    child_of[parents[kids]] = kids
    axes[only] = unit_vectors(axes[only] + unit_vectors(positions[child_of[only]] - positions[only]))
    root_one = np.flatnonzero(~has_parent & (n_child == 1))
    axes[root_one] = unit_vectors(positions[child_of[root_one]] - positions[root_one])
    branching = (n_child >= 2) | (~has_parent & (n_child != 1))
    bad = np.linalg.norm(axes, axis=1) < 0.5
    return np.where(bad[:, None], [[0.0, 1.0, 0.0]], axes), branching | bad


def centre_joints(positions: np.ndarray, parents: np.ndarray, shape: ShapeQuery, max_shift: float,
                  off_centre: float = 0.0, iterations: int = 2) -> np.ndarray:
    """(J,3) joints moved towards the centre of their part's cross-section (canonical units).

    Along each opposite ray pair that both hit, the joint is off centre by half the difference of
    the two hit distances, out of a half-width of half their sum; it may stay up to
    ``off_centre`` × that half-width off centre (0: centred exactly). The move is the least-squares
    shift that removes each pair's excess, clamped to ``max_shift``. The move is kept only when the joint is
    inside the mesh before and after it and at least half the pairs hit.
    """
    pos = np.array(positions, dtype=np.float64, copy=True)
    J = len(pos)
    if J == 0:
        return pos
    axes, branching = joint_axes(pos, parents)
    t1, t2 = local_frames(axes)
    ang = np.arange(AXIS_PAIRS) * np.pi / AXIS_PAIRS
    dirs = np.cos(ang)[None, :, None] * t1[:, None] + np.sin(ang)[None, :, None] * t2[:, None]  # (J,K,3)
    K = max(AXIS_PAIRS, len(_SPHERE_PAIRS))
    pad = np.zeros((J, K, 3))
    pad[:, :AXIS_PAIRS] = dirs
    pad[branching] = 0.0
    pad[branching, :len(_SPHERE_PAIRS)] = _SPHERE_PAIRS
    used = np.linalg.norm(pad, axis=2) > 0.5  # (J,K) real directions
    for _ in range(iterations):
        o = np.repeat(pos, 2 * K, axis=0)
        d = np.concatenate([pad, -pad], axis=1).reshape(-1, 3)
        d = np.where(np.linalg.norm(d, axis=1, keepdims=True) > 0.5, d, [[0.0, 1.0, 0.0]])
        h = shape.hits(o, d).reshape(J, 2, K)
        ok = used & np.isfinite(h[:, 0]) & np.isfinite(h[:, 1])
        hp, hm = np.where(ok, h[:, 0], 0.0), np.where(ok, h[:, 1], 0.0)
        excess = np.maximum(np.abs(0.5 * (hp - hm)) - off_centre * 0.5 * (hp + hm), 0.0) * np.sign(hp - hm)
        # least squares over the pairs: the shift whose component along each pair's direction is
        # that pair's excess (in the bone's cross-section plane, or in 3D at a branch)
        dk = pad * ok[..., None]
        A = np.einsum("jki,jkl->jil", dk, dk)
        shift = np.einsum("jil,jl->ji", np.linalg.pinv(A, hermitian=True), np.einsum("jk,jki->ji", excess, dk))
        norm = np.linalg.norm(shift, axis=1, keepdims=True)
        shift *= np.minimum(1.0, max_shift / np.maximum(norm, 1e-300))
        new = pos + shift
        accept = (ok.sum(axis=1) >= 0.5 * used.sum(axis=1)) & shape.inside(pos) & shape.inside(new)
        pos[accept] = new[accept]
    return pos


def in_gaps(points: np.ndarray, shape: ShapeQuery, width: float) -> np.ndarray:
    """(P,) bool: points with surface on both sides within ``width`` along some direction pair
    (13 pairs over the sphere): in the air between two parts, like the gap between two legs that
    the grid cannot resolve — not just off the surface of one part."""
    P = len(points)
    if P == 0:
        return np.zeros(0, bool)
    d = np.concatenate([_SPHERE_PAIRS, -_SPHERE_PAIRS])
    h = shape.hits(np.repeat(points, len(d), axis=0), np.tile(d, (P, 1))).reshape(P, 2, len(_SPHERE_PAIRS))
    return ((h[:, 0] < width) & (h[:, 1] < width)).any(axis=1)


def in_open_part(points: np.ndarray, shape: ShapeQuery) -> np.ndarray:
    """(P,) bool: points that the rays see inside a part whose surface is open (a shoe, a sleeve,
    a layered dress), where the winding number falls below 0.5: at least half of the 26 rays
    (13 opposite pairs) that hit leave the surface they meet (its outward normal points along
    the ray). Needs ``shape.faces`` wound outward, as the features orient them."""
    P = len(points)
    if P == 0:
        return np.zeros(0, bool)
    d = np.tile(np.concatenate([_SPHERE_PAIRS, -_SPHERE_PAIRS]), (P, 1))
    prim = shape.first_faces(np.repeat(points, 2 * len(_SPHERE_PAIRS), axis=0), d)
    hit = prim >= 0
    tri = shape.vertices[shape.faces[np.where(hit, prim, 0)]]
    leaves = hit & (np.einsum("ij,ij->i", np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), d) > 0)
    hits = hit.reshape(P, -1).sum(axis=1)
    return (hits > 0) & (2 * leaves.reshape(P, -1).sum(axis=1) >= hits)


def pull_tips_inside(positions: np.ndarray, parents: np.ndarray, outside: np.ndarray, shape: ShapeQuery,
                     inset: float, min_bone: float, snap: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Leaf joints past the end of their part (an ear tip, a finger tip, a tail tip the coarse
    map puts in the air beyond the mesh) moved back along their bone to just inside the surface.

    ``outside`` (J,) bool: the joints to move. Each leaf among them goes from its position towards
    its parent to where that ray meets the surface, then ``inset`` further; a leaf whose bone
    would then be shorter than ``min_bone`` stays (there it would duplicate its parent). A leaf
    that ray does not bring in but that lies within ``snap`` of the surface (the peak of a thin
    foot's map just beside its sole, its bone to the knee running behind the heel) goes to the
    nearest point of the surface and ``inset`` (or half of it, in a part thinner than that) on
    along the same line, if no more than :data:`SNAP_OUTSIDE` of its bone is then outside.
    Returns the (J,3) positions and (J,) bool the joints moved, inside the mesh after the move;
    the others are unchanged."""
    pos = np.array(positions, dtype=np.float64, copy=True)
    J = len(pos)
    n_child = np.bincount(parents[parents >= 0], minlength=J)
    tips = np.flatnonzero(outside & (parents >= 0) & (n_child == 0))
    moved = np.zeros(J, bool)
    if not len(tips):
        return pos, moved
    to_parent = pos[parents[tips]] - pos[tips]
    length = np.linalg.norm(to_parent, axis=1)
    d = to_parent / np.maximum(length, 1e-300)[:, None]
    step = shape.hits(pos[tips], d) + inset  # inf where the ray meets no surface: the bone is all in the air
    ok = length - step >= min_bone
    new = pos[tips] + np.where(ok, step, 0.0)[:, None] * d
    ok &= shape.inside(new)
    pos[tips[ok]] = new[ok]
    moved[tips[ok]] = True
    rest = tips[~ok]
    if snap > 0 and len(rest):
        surface, gap = shape.closest(pos[rest], snap)
        way = (surface - pos[rest]) / np.maximum(gap, 1e-300)[:, None]
        for depth in (inset, 0.5 * inset):
            new = surface + depth * way
            try_ = np.flatnonzero((gap <= snap) & ~moved[rest] & (gap > 0)
                                  & (np.linalg.norm(pos[parents[rest]] - new, axis=1) >= min_bone))
            good = try_[shape.inside(new[try_])]
            good = good[bones_outside(shape, pos[parents[rest[good]]], new[good]) <= SNAP_OUTSIDE]
            pos[rest[good]] = new[good]
            moved[rest[good]] = True
    return pos, moved


#: A tip snapped in keeps at most this share of its bone outside the mesh (the evaluation's bad
#: bone is more than a quarter outside): a hand's peak beside the fingers, whose bone from the
#: wrist runs through the air between them, is dropped as before.
SNAP_OUTSIDE = BAD_BONE_OUTSIDE


def bones_outside(shape: ShapeQuery, a: np.ndarray, b: np.ndarray, samples: int = BONE_OUT_SAMPLES) -> np.ndarray:
    """(B,) the share of each segment from (B,3) ``a`` to (B,3) ``b`` outside the mesh: of
    ``samples`` evenly spaced points, its ends included (as the evaluation's bad bones count)."""
    pts = segment_samples(a, b, samples).reshape(-1, 3)
    return 1.0 - shape.inside(pts).reshape(len(a), samples).mean(axis=1)


#: Samples along the bone into the head, and the stretch of it (shares from the parent) where the
#: neck is looked for: not at the parent itself (a bone of no length), nor in the head's own top.
HEAD_SAMPLES = 21
NECK_SEARCH = (0.15, 0.85)
#: The head above the neck must be this much wider than the neck's narrowest cross-section.
HEAD_WIDER = 1.3
#: The most of a bone at the moved head that may lie outside the mesh (where it was inside).
HEAD_OUTSIDE = 0.1


def seat_head(positions: np.ndarray, parents: np.ndarray, head: int, shape: ShapeQuery
              ) -> tuple[np.ndarray, np.ndarray | None]:
    """(J,3) joints with the head joint moved down its parent's bone to the neck's narrowest
    cross-section, where the skull turns on the neck (Mixamo's and the artists' ``Head``), when
    the coarse map put it high in the head (on a full head it peaks near the crown: the bone
    from the neck then runs through the whole head and the head joint moves only its top).

    Along the bone parent → head, :data:`HEAD_SAMPLES` points each cast :data:`AXIS_PAIRS` × 2
    rays across the bone; the median first-hit distance is the part's half-width there. The
    head moves to the narrowest sample within :data:`NECK_SEARCH` of the bone when the part
    is at least :data:`HEAD_WIDER` times as wide somewhere above it: a head on a neck. A body
    whose head is a separate prop (0 A.D.'s) narrows all the way up and keeps its joint.

    Returns ((J,3) joints, None), or, where the move would take a bone from the head joint out
    of the body (to a hat's brim, a ponytail, an earring), (the joints unchanged, (3,) the seat):
    a joint to insert there between the head joint and its parent, the head joint's bones kept."""
    pos = np.array(positions, dtype=np.float64, copy=True)
    parent = int(parents[head])
    if parent < 0:
        return pos, None
    a, b = pos[parent], pos[head]
    axis = b - a
    if np.linalg.norm(axis) <= 0:
        return pos, None
    t1, t2 = local_frames(unit_vectors(axis[None]))
    ang = np.arange(2 * AXIS_PAIRS) * np.pi / AXIS_PAIRS
    dirs = np.cos(ang)[:, None] * t1 + np.sin(ang)[:, None] * t2
    t = np.linspace(0.0, 1.0, HEAD_SAMPLES)
    pts = a + t[:, None] * axis
    h = shape.hits(np.repeat(pts, len(dirs), axis=0), np.tile(dirs, (len(pts), 1))).reshape(len(pts), -1)
    width = np.median(h, axis=1)
    width[~shape.inside(pts) | ~np.isfinite(width)] = np.nan
    search = np.flatnonzero((t >= NECK_SEARCH[0]) & (t <= NECK_SEARCH[1]) & np.isfinite(width))
    if not len(search):
        return pos, None
    neck = search[np.argmin(width[search])]
    if not np.any(width[neck + 1:] >= HEAD_WIDER * width[neck]):
        return pos, None
    # centred in the neck's cross-section (the bone is not the neck's axis: the neck leans)
    hp, hm = h[neck, :AXIS_PAIRS], h[neck, AXIS_PAIRS:]
    ok = np.isfinite(hp) & np.isfinite(hm)
    off = np.where(ok, 0.5 * (hp - hm), 0.0)
    seat = pts[neck] + (2.0 / max(ok.sum(), 1)) * (off[:, None] * dirs[:AXIS_PAIRS]).sum(axis=0)
    if not shape.inside(seat[None])[0]:
        seat = pts[neck]
    # kept only if no bone at the head leaves the body more than before (a bone from the neck to
    # a hat or a ponytail, or one in front of a concave face)
    bones = np.array([(parent, head)] + [(head, k) for k in np.flatnonzero(parents == head)])
    moved = pos.copy()
    moved[head] = seat
    s = np.linspace(0.0, 1.0, 9)[None, :, None]
    share = [(~shape.inside((p[bones[:, :1]] + s * (p[bones[:, 1:]] - p[bones[:, :1]])).reshape(-1, 3))
              ).reshape(len(bones), -1).mean(axis=1) for p in (pos, moved)]
    return (pos, seat) if np.any(share[1] > np.maximum(share[0], HEAD_OUTSIDE)) else (moved, None)


#: A humanoid's head joint left at the top of the head, where the tree's bones to a hat or hair
#: leave it, when the head joint proper is inserted at the neck (:func:`seat_head_joint`).
HEAD_TOP = "head_crown"


def seat_head_joint(names: list[str], positions: np.ndarray, parents: np.ndarray, shape: ShapeQuery
                    ) -> tuple[list[str], np.ndarray, np.ndarray]:
    """(names, (J',3) positions, (J',) parents) with the humanoid's ``Head`` seated at the neck
    (:func:`seat_head`): moved there, or, where its bones would leave the body, a new ``Head``
    inserted there and the old joint kept as :data:`HEAD_TOP`, which goes on carrying the hat or
    the hair (J' = J + 1); where its only bone is to ``Head_end`` (which would cross the air
    from the neck), the marker moves to the old joint's place, the top of the head (J' = J).
    Where the head joint's own bone has no neck and its parent is a joint of the chain (one
    child), the parent's bone is searched: seated there, the parent becomes ``Head`` and the old
    head joint :data:`HEAD_TOP` (J' = J)."""
    head = names.index("Head")
    pos, seat = seat_head(positions, parents, head, shape)
    below = int(parents[head])
    if seat is None and np.array_equal(pos, positions) and below >= 0 and (np.asarray(parents) == below).sum() == 1:
        # no neck on the head joint's bone, which lies in the head: the tree may run two joints up
        # through a big head (OpenClonk's Clonk: chin, mid-head, crown), so the neck is on the
        # bone below; the joint below, seated there, is the head joint, the old one its crown
        lower, seat_below = seat_head(positions, parents, below, shape)
        if seat_below is None and not np.array_equal(lower, positions):
            names = ["Head" if i == below else HEAD_TOP if i == head else n for i, n in enumerate(names)]
            return names, lower, np.asarray(parents)
    if seat is None:
        return list(names), pos, np.asarray(parents)
    kids = np.flatnonzero(np.asarray(parents) == head)
    if len(kids) == 1 and names[kids[0]] == "Head_end":  # only the tip marker leaves the crown: it moves there
        pos[kids[0]] = pos[head]  # seat_head's own copy of the joints
        pos[head] = seat
        return list(names), pos, np.asarray(parents)
    names = [HEAD_TOP if i == head else n for i, n in enumerate(names)] + ["Head"]
    parents = np.append(parents, parents[head])
    parents[head] = len(parents) - 1
    return names, np.vstack([pos, seat]), parents


#: The ball of the foot lies this share of the way from the ankle to the toe tip (the artists'
#: rigs of the MakeHuman bodies: 8.3 of 12.3% of the height ahead of the ankle).
BALL_AT = 0.67
#: The toe tip marker sits this share of the way back from the foremost point of the toes to the
#: foot chain's last joint: inside the toes.
TIP_INSET = 0.1
#: Points this share of the foot's length behind the foremost one count as the tip too.
TIP_TIE = 0.05


def _foot_seat(names: list[str], pos: np.ndarray, parents: np.ndarray, side: str, shape: ShapeQuery):
    """(the foot's chain of joints, (C-1,) each later joint's distance to the ball, (3,) the tip
    marker's place), or None where the foot keeps its names (:func:`seat_toes`)."""
    if side + "Foot" not in names or side + "Toes" not in names:
        return None
    chain = [names.index(side + "Foot")]
    while len(kids := np.flatnonzero(parents == chain[-1])) == 1:
        chain.append(int(kids[0]))
    if len(chain) < 2 or len(kids) or not shape.inside(pos[chain[-1]][None])[0]:
        return None
    leaf, ankle = chain[-1], pos[chain[0]]
    forward = pos[leaf] - ankle
    length = np.linalg.norm(forward)  # the foot's, ankle to the chain's last joint
    forward[1] = 0.0  # the canonical frame is y-up: the toes reach forward over the ground
    if np.linalg.norm(forward) < 1e-9:
        return None
    # the toe tip: the surface point furthest forward within the foot's length of its last joint
    # (a ray from that joint leaves through the tapering top of the toes, short of the tip)
    near = shape.vertices[np.linalg.norm(shape.vertices - pos[leaf], axis=1) <= length]
    if not len(near):
        return None
    ahead = (near - ankle) @ unit_vectors(forward)
    # the centre of the foremost points (a square toe's corners tie)
    front = near[ahead >= ahead.max() - TIP_TIE * length].mean(axis=0)
    ball = ankle + BALL_AT * (front - ankle)
    return chain, np.linalg.norm(pos[chain[1:]] - ball, axis=1), front + TIP_INSET * (pos[leaf] - front)


def seat_toes(names: list[str], positions: np.ndarray, parents: np.ndarray, shape: ShapeQuery,
              plane: SymmetryPlane | None = None) -> tuple[list[str], np.ndarray, np.ndarray]:
    """(names, (J',3) positions, (J',) parents) with each humanoid foot's ``Toes`` at the ball of
    the foot and its ``Toes_end`` at the toe tip. The network's foot chains stop short of the
    tip (their last joint ~7% of the height ahead of the ankle where a human's toes end at ~12%),
    so the naming's first joint past the ankle is mid-foot and the marker at the ball. The
    surface point furthest forward near the chain's end is the tip; the chain's joint nearest
    :data:`BALL_AT` of the way there from the ankle is named ``Toes``, the joints before it
    ``MidFoot`` and any between it and the leaf ``ToesMid`` (they move geometry: generic
    joints), and the marker is the chain's leaf where that lies past the toes, else a joint
    added at the tip (J' = J + 1). A foot that branches,
    or whose last joint lies outside the mesh, keeps its names. The frame is canonical (y up).
    With a symmetry ``plane`` (a mirror-symmetric rig) two mirrored feet choose alike and their
    tips are mirror images."""
    names, pos, parents = list(names), np.array(positions, dtype=np.float64), np.asarray(parents).copy()
    seats = {side: _foot_seat(names, pos, parents, side, shape) for side in ("Left", "Right")}
    left, right = seats["Left"], seats["Right"]
    if plane is not None and left is not None and right is not None and len(left[0]) == len(right[0]):
        both = left[1] + right[1]
        tip = 0.5 * (left[2] + plane.reflect(right[2][None])[0])
        seats = {"Left": (left[0], both, tip), "Right": (right[0], both, plane.reflect(tip[None])[0])}
    for side, seat in seats.items():
        if seat is None:
            continue
        chain, to_ball, tip = seat
        toes = 1 + int(np.argmin(to_ball))
        for k, j in enumerate(chain[1:toes]):
            names[j] = side + "MidFoot" + (str(k + 1) if k else "")
        names[chain[toes]] = side + "Toes"
        for k, j in enumerate(chain[toes + 1:-1]):
            names[j] = side + "ToesMid" + (str(k + 1) if k else "")
        if toes < len(chain) - 1:
            names[chain[-1]] = side + "Toes_end"
        else:
            names.append(side + "Toes_end")
            pos = np.vstack([pos, tip])
            parents = np.append(parents, chain[-1])
    return names, pos, parents
