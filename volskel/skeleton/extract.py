"""``extract_skeleton``: symmetrize, soft-NMS the joints, MST the bones, clean and refine with the
mesh, name the joints."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..features.grid import Grid
from ..features.symmetry import SymmetryPlane
from ..rig import Skeleton
from .bones import bone_tree, prim_tree, symmetric_tree
from .naming import name_joints
from .nms import soft_nms
from .refine import centre_joints, in_gaps, in_open_part, pull_tips_inside, seat_head_joint, seat_toes
from .reroute import bend_outside_bones
from .shape import ShapeQuery
from .symmetry import mirror_joints, symmetric_soft_nms, symmetrize_volumes


@dataclass
class ExtractionSettings:
    """sigma: soft-NMS Gaussian width in voxels at an 88³ grid (scaled by N/88); threshold: stop
    when no voxel of the joint map exceeds it; symmetrize: use the detected plane when the shape
    is symmetric; mst: 'bone' (the paper) or 'euclidean' (the joints-only ablation). With the mesh
    at hand: refine centres joints in their part's cross-section (moving each at most
    refine_shift voxels per step); joints closer than merge_distance voxels are one joint; a leaf
    whose bone is shorter than short_leaf voxels and whose joint probability is below
    short_leaf_prob (× the most probable joint's) is dropped. drop_outside: 'gaps' drops the
    joints outside the mesh that have surface on both sides within gap_width voxels (in the air
    between two parts the grid cannot tell apart, e.g. between the legs), 'all' every joint
    outside the mesh, 'none' none. open_parts: a joint the rays see inside a part whose surface
    is open (a foot in an open shoe: the winding number says outside) counts as inside.
    pull_tips: a leaf joint that would be dropped (an ear, finger or tail tip the map puts just
    past the end of its part) is moved back along its bone to just inside the surface instead,
    when that leaves it at least max(merge_distance, 1) voxels from its parent.
    bend: a bone more than a quarter outside the mesh gets joints where the body's path between
    its ends turns (:mod:`.reroute`). min_joints: where the soft NMS stops at fewer joints (a
    body the network is unsure of), the threshold comes down by :data:`THRESHOLD_STEP` at a
    time, to :data:`MIN_THRESHOLD` at least, until it finds as many (0: never; a detail cube,
    whose hand may be one joint, uses 0)."""

    sigma: float = 4.5
    threshold: float = 0.013
    symmetrize: bool = True
    mst: str = "bone"
    max_joints: int = 200
    refine: bool = False
    drop_outside: str = "gaps"
    refine_shift: float = 1.0
    merge_distance: float = 1.0
    short_leaf: float = 2.0
    short_leaf_prob: float = 0.5
    gap_width: float = 2.0
    bend: bool = True
    open_parts: bool = True
    pull_tips: bool = True
    fold_width: float = 1.0
    names: str = "humanoid"
    min_joints: int = 3


def extract_skeleton(joint_prob: np.ndarray, bone_prob: np.ndarray, mask: np.ndarray, grid: Grid,
                     plane: SymmetryPlane | None = None, settings: ExtractionSettings | None = None,
                     shape: ShapeQuery | None = None, surface: np.ndarray | None = None) -> Skeleton:
    """A Skeleton in canonical coordinates from (N,N,N) joint and bone probabilities.

    Maps are zeroed outside ``mask`` (the network is not trained there). With a symmetric
    ``plane`` the maps are averaged with their mirror images, mirrored joint pairs are made
    exactly mirrored and the tree is its own mirror image. ``shape`` (the mesh in canonical
    coordinates) decides which bones leave the body, at sub-voxel resolution in the ``surface``
    voxels (N,N,N bool; all mask voxels when None), and refines the joints; without it, the
    mask alone. The root is the joint nearest the centroid of the shape's voxels (on the plane
    when there is one).
    """
    s = settings or ExtractionSettings()
    jp = np.where(mask, joint_prob, 0.0)
    bp = np.where(mask, bone_prob, 0.0)
    symmetric = s.symmetrize and plane is not None and plane.symmetric
    if symmetric:
        jp, bp = symmetrize_volumes(grid, plane, jp, bp)
    sigma = s.sigma * grid.size / 88.0
    snap = max(0.5 * sigma, 1.0)  # voxels: a joint this near the plane is one joint on it
    threshold = s.threshold
    while True:
        if symmetric:
            vox = symmetric_soft_nms(jp, grid, plane, sigma, threshold, (s.max_joints + 1) // 2, snap)
        else:
            vox = soft_nms(jp, sigma, threshold, s.max_joints)
        # a body the network is unsure of (a round fish) peaks below the tuned threshold but for
        # one or two joints: a rig of two joints moves nothing, so the threshold comes down
        if len(vox) >= s.min_joints or threshold * THRESHOLD_STEP < MIN_THRESHOLD:
            break
        threshold *= THRESHOLD_STEP
    if len(vox) == 0:  # nothing above threshold: one joint at the most probable voxel
        vox = np.array(np.unravel_index(int(np.argmax(jp)), jp.shape), dtype=np.float64)[None]
    vox = merge_close(vox, s.merge_distance)
    pos = grid.to_canonical(vox)
    mirror = np.arange(len(pos))
    if symmetric:
        pos, mirror = mirror_joints(pos, plane, tolerance=snap * grid.voxel_size)
        vox = grid.to_voxel(pos)
        if mirrored_into_air(vox, mirror, mask):  # the plane holds for most of the surface, not for this tree
            return extract_skeleton(joint_prob, bone_prob, mask, grid, plane, replace(s, symmetrize=False), shape,
                                    surface)
    side = plane.side(pos) if symmetric else np.zeros(len(pos))
    centroid = grid.to_canonical(np.argwhere(mask).mean(axis=0)[None])[0] if mask.any() else pos.mean(0)

    def tree(pos, vox, mirror, side, exact=True):
        """(J,) parents and the (J,J) outside lengths (None for the Euclidean MST); ``exact``
        False: the mask's costs alone."""
        on_plane = mirror == np.arange(len(pos))
        dist = np.linalg.norm(pos - centroid, axis=1)
        root = int(np.argmin(np.where(on_plane, dist, np.inf) if symmetric and on_plane.any() else dist))

        def grow(w):
            return symmetric_tree(w, root, mirror, side) if symmetric else prim_tree(w, root)

        if s.mst == "euclidean":
            return grow(np.linalg.norm(pos[:, None] - pos[None], axis=-1)), None
        return bone_tree(vox, bp, mask, grow, surface, shape.inside if shape is not None and exact else None,
                         grid.to_canonical, mirror)

    if shape is not None and s.drop_outside != "none" and len(pos) > 1:
        keep = shape.inside(pos)
        if s.open_parts:
            out = np.flatnonzero(~keep)
            keep[out] = in_open_part(pos[out], shape)
        if s.drop_outside == "gaps":
            out = np.flatnonzero(~keep)
            keep[out] = ~in_gaps(pos[out], shape, s.gap_width * grid.voxel_size)
        keep &= keep[mirror]
        if s.pull_tips and not keep.all() and keep.any():
            parents, _ = tree(pos, vox, mirror, side, exact=False)  # which are leaves: the mask's tree tells
            pos, pulled = pull_tips_inside(pos, parents, ~keep, shape, 0.5 * grid.voxel_size,
                                           max(s.merge_distance, 1.0) * grid.voxel_size, SNAP_TIPS * grid.voxel_size)
            if pulled.any():
                if symmetric:  # the moved twins only: the others keep their positions bit for bit
                    pos = np.where(pulled[:, None], _resymmetrize(pos, mirror, plane), pos)
                keep |= pulled & pulled[mirror]
                vox = np.where(pulled[:, None], grid.to_voxel(pos), vox)
        if keep.any():
            pos, _, mirror, side = _subset(keep, pos, np.full(len(pos), -1), mirror, side)
            vox = vox[keep]
    # outside: (J,J) voxels of each bone's length outside the shape, exact for the tree's bones
    parents, outside = tree(pos, vox, mirror, side)
    prob = _sample(jp, grid.to_voxel(pos))
    keep = ~short_leaves(pos, parents, prob, s.short_leaf * grid.voxel_size, s.short_leaf_prob * prob.max())
    keep &= keep[mirror]  # twins go together
    if not keep.all():  # leaves only: the other joints keep their parents, so the tree's bones stay
        pos, parents, mirror, side = _subset(keep, pos, parents, mirror, side)
        outside = outside[np.ix_(keep, keep)] if outside is not None else None
    if s.fold_width > 0:
        folded = fold_forks(pos, parents, s.fold_width * grid.voxel_size, mirror)
        if outside is not None:  # a piece of a tree bone is outside at most as much as the bone
            moved = np.flatnonzero(folded != parents)
            outside = outside.copy()
            outside[folded[moved], moved] = outside[moved, folded[moved]] = outside[parents[moved], moved]
        parents = folded
    if shape is not None and s.bend and outside is not None:
        pos, parents, mirror = bend_outside_bones(pos, parents, mirror, outside, bp, mask, grid, surface,
                                                  shape.inside, plane if symmetric else None)
    if shape is not None and s.refine:
        pos = centre_joints(pos, parents, shape, s.refine_shift * grid.voxel_size)
        if symmetric:
            pos = _resymmetrize(pos, mirror, plane)
    names, parents, pos = name_joints(pos, parents, plane.side(pos) if plane is not None else pos[:, 0],
                                      mirror if symmetric else None, side_tolerance=0.5 * grid.voxel_size,
                                      scheme=s.names, depth=shape.distance if shape is not None else None)
    if shape is not None and "LeftFoot" in names:
        names, pos, parents = seat_toes(names, pos, parents, shape, plane if symmetric else None)
    if shape is not None and "Head" in names:  # the humanoid's; a quadruped's head gained nothing measurable
        names, pos, parents = seat_head_joint(names, pos, parents, shape)
        if symmetric:  # the seat is centred by rays; on a mirror-symmetric rig the head stays on the plane
            head = names.index("Head")
            pos[head] -= plane.side(pos[head][None])[0] * plane.normal
    return depth_first_order(Skeleton(names, pos, parents)).validate()


#: A leaf the map puts outside the mesh within this many voxels of its surface, which its bone's
#: ray does not bring in, is moved to just inside the nearest surface rather than dropped (a
#: striding dress's back foot: the peak beside its thin sole, the bone to the knee behind the heel).
SNAP_TIPS = 1.0

#: The factor by which the soft NMS's threshold comes down when it stops at fewer joints than
#: ``ExtractionSettings.min_joints``, and the threshold it does not go below.
THRESHOLD_STEP = 0.7
MIN_THRESHOLD = 0.05


#: A symmetric extraction's joint lying this many voxels further outside the shape than its
#: mirror twin says the shape is not symmetric where the tree is (a posed character whose legs
#: and torso match their mirror image, one arm raised and the other forward: the raised hand's
#: twin hangs in the air, 2 to 11 voxels out at 48³). On the characters standing at rest, in
#: every set, the difference stays under 0.3 voxel.
AIR_VOXELS = 1.0


def mirrored_into_air(vox: np.ndarray, mirror: np.ndarray, mask: np.ndarray) -> bool:
    """Whether any of the (J,3) joints (voxel coordinates; ``mirror`` (J,) their twins) lies
    :data:`AIR_VOXELS` further outside ``mask`` (N,N,N bool) than its twin."""
    from scipy import ndimage

    idx = np.clip(np.rint(vox).astype(np.int64), 0, np.array(mask.shape) - 1)
    if mask[tuple(idx.T)].all():  # every joint inside: no distance to compute
        return False
    air = ndimage.distance_transform_edt(~mask)  # voxels to the nearest voxel of the shape
    d = ndimage.map_coordinates(air, vox.T, order=1, mode="nearest")
    return bool((d - d[mirror] > AIR_VOXELS).any())


def merge_close(vox: np.ndarray, distance: float) -> np.ndarray:
    """(K,3) joints in soft-NMS order with every joint closer than ``distance`` (voxels) to an
    earlier, more probable one dropped."""
    if len(vox) < 2 or distance <= 0:
        return vox
    d = np.linalg.norm(vox[:, None] - vox[None], axis=-1)
    keep = np.ones(len(vox), bool)
    for k in range(1, len(vox)):
        keep[k] = not np.any(d[k, :k][keep[:k]] < distance)
    return vox[keep]


def short_leaves(pos: np.ndarray, parents: np.ndarray, prob: np.ndarray, length: float, min_prob: float) -> np.ndarray:
    """(J,) bool: leaf joints whose bone is shorter than ``length`` and whose joint probability is
    below ``min_prob``: a spur of the soft-NMS, not a part of the body."""
    J = len(pos)
    leaf = np.bincount(parents[parents >= 0], minlength=J) == 0
    leaf &= parents >= 0
    bone = np.linalg.norm(pos - pos[np.maximum(parents, 0)], axis=1)
    return leaf & (bone < length) & (prob < min_prob)


def fold_forks(pos: np.ndarray, parents: np.ndarray, width: float, mirror: np.ndarray | None = None) -> np.ndarray:
    """(J,) parents where every leaf L lying on the bone from its parent P to a sibling S (within
    ``width`` of the segment, strictly between its ends) has become S's parent: P -> {L, S}
    becomes the chain P -> L -> S. Two peaks of the joint map along one limb otherwise give a
    fork of two bones on one line (a spur the naming takes for fingers). With ``mirror`` (J,)
    twin indices, a leaf folds only when its twin does, so a symmetric tree stays symmetric."""
    J = len(pos)
    has_kids = np.bincount(parents[parents >= 0], minlength=J) > 0
    leaves = np.flatnonzero((parents >= 0) & ~has_kids)
    target, offset = np.full(J, -1), np.full(J, np.inf)
    for leaf in leaves:  # a few leaves, each with a few siblings
        p = parents[leaf]
        sibs = np.flatnonzero(parents == p)
        sibs = sibs[sibs != leaf]
        if not len(sibs):
            continue
        d = pos[sibs] - pos[p]
        t = (d @ (pos[leaf] - pos[p])) / np.maximum((d * d).sum(axis=1), 1e-300)
        off = np.linalg.norm(pos[p] + t[:, None] * d - pos[leaf], axis=1)
        ok = (t > 0) & (t < 1) & (off < width)
        if ok.any():
            best = np.flatnonzero(ok)[np.argmin(off[ok])]
            target[leaf], offset[leaf] = sibs[best], off[best]
    if mirror is not None:
        folds = target >= 0
        target[folds & (target[mirror] != mirror[np.maximum(target, 0)])] = -1
    out = parents.copy()
    taken = set()
    for leaf in sorted(np.flatnonzero(target >= 0), key=lambda k: offset[k]):  # a bone takes its nearest leaf
        if target[leaf] not in taken:
            out[target[leaf]] = leaf
            taken.add(int(target[leaf]))
    return out


def _sample(volume: np.ndarray, vox: np.ndarray) -> np.ndarray:
    idx = np.clip(np.rint(vox).astype(np.int64), 0, np.array(volume.shape) - 1)
    return volume[idx[:, 0], idx[:, 1], idx[:, 2]]


def _subset(keep: np.ndarray, pos, parents, mirror, side):
    """The joints where ``keep``; parents re-linked to the nearest kept ancestor, mirror indices
    renumbered (a dropped joint's twin is dropped with it: both are short leaves alike)."""
    new = np.cumsum(keep) - 1
    par = parents.copy()
    for j in np.flatnonzero(keep):
        a = par[j]
        while a >= 0 and not keep[a]:
            a = parents[a]
        par[j] = a
    idx = np.flatnonzero(keep)
    mir = np.where(keep[mirror], mirror, np.arange(len(mirror)))
    return pos[idx], np.where(par[idx] >= 0, new[np.maximum(par[idx], 0)], -1), new[mir[idx]], side[idx]


def _resymmetrize(pos: np.ndarray, mirror: np.ndarray, plane: SymmetryPlane) -> np.ndarray:
    """Exactly mirrored joints again after a per-joint move: each pair takes the mean of one and
    the other's reflection; joints on the plane are projected onto it."""
    out = pos.copy()
    twin = plane.reflect(pos[mirror])
    mean = 0.5 * (pos + twin)
    on = mirror == np.arange(len(pos))
    out[on] = pos[on] - plane.side(pos[on])[:, None] * plane.normal
    left = ~on & (plane.side(pos) > 0)
    out[left] = mean[left]
    right = np.flatnonzero(~on & ~left)
    out[right] = plane.reflect(out[mirror[right]])
    return out


def depth_first_order(skel: Skeleton) -> Skeleton:
    """The same skeleton with joints renumbered depth-first from the root, children by name."""
    kids = [sorted(np.flatnonzero(skel.parents == j), key=lambda c: skel.names[c]) for j in range(len(skel))]
    order, stack = [], [skel.root]
    while stack:
        j = stack.pop()
        order.append(j)
        stack.extend(reversed(kids[j]))
    new = np.empty(len(skel), dtype=np.int64)
    new[order] = np.arange(len(order))
    parents = np.array([new[skel.parents[j]] if skel.parents[j] >= 0 else -1 for j in order])
    return Skeleton([skel.names[j] for j in order], skel.positions[order], parents,
                    skel.weights[:, order] if skel.weights is not None else None)
