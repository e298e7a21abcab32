"""Geodesic voxel binding: weights fall off with the distance from each joint's bones measured
through the character's interior voxels, so an arm never pulls the torso beside it.

Every joint owns geometry as artists weight it (:func:`bone_seeds`): its bones to its children,
or for a leaf what lies beyond it (the hand at the wrist, the head); end markers own nothing.
Those voxels seed a fast marching travel-time field (scikit-fmm): speed 1 inside the shape,
``outside_speed`` outside, so parts disconnected from the body still bind to their nearest bone,
at a penalty. Weights fall off as (distance / the nearest joint's)^-falloff, to zero at ``reach``
times the nearest distance, and go to joints near the vertex's strongest ones in the tree, at most
4 per vertex; they are smoothed over the surface and renormalized, and a weight step that a turn
of the joints would tear is spread out (:func:`ease_levers`). Every step is continuous in the
distances, so two vertices a sliver apart get almost the same weights and their edge does not
tear when posed; a joint whose bone lies outside the surface first, seen from the vertex (an arm
against the flank: the voxels join them, the mesh does not), keeps only part of its weight
(:func:`outside_first`); a small piece that touches a far part of the tree (one hand of a clasp, a
paw on a paw) follows the part it touches, as artists weight it (:func:`follow_contacts`); a
separate piece that holds no joint (teeth, a prop) moves rigidly, with one joint or its mean
weights (:func:`rigid_pieces`). A hand with fingers is bound again on a grid of its own, finer
than the gaps between the fingers (:func:`refine_hands`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp
import skfmm

from ..arrays import normalized_rows, referenced, unique_rows
from ..errors import InputError
from ..eval.metrics import tree_hops
from ..features.grid import grid_for_bounds, trilinear_stencil
from ..features.sdf import WindingNumber, orient_faces, solid_voxels
from ..io.mesh import TriangleMesh, triangle_areas
from ..parallel import Forked, cpu_budget, forked_rows
from ..rig import Skeleton, joint_lca

#: Largest grid the binding runs on (a finer feature grid is resampled down to it).
MAX_GRID = 64


@dataclass
class SkinSettings:
    """falloff: exponent of the distance ratio to the nearest joint; reach: a joint this many times as far
    as the nearest one gets no weight; max_influences: joints per vertex; smooth_iterations and
    smooth_amount: Laplacian smoothing over the surface; max_hops: a vertex's joints lie at most
    this many bones from its strongest ones (touching parts, crossed hands, do not share it), each
    keeping its weight times the share of the vertex's weight on joints near it to the power
    near_power (:func:`near_weights`); outside_speed: travel speed through empty space (1/penalty);
    min_weight: the weight a vertex's joints lose (then renormalized), so smaller ones vanish; grid:
    the voxel grid; contact_share: a piece that touches a far part of the tree follows that part
    when it holds at most this share of its connected mesh (0: never); probe, probe_floor: a joint
    whose bone lies outside the surface first, seen from the vertex (the arm beside a flank it
    touches), keeps down to probe_floor of its weight, tested this many voxels off the vertex (0:
    never); hands, hand_grid: a hand with fingers is bound again on a grid of its own, of this many
    voxels across (:func:`refine_hands`); rigid_share, rigid_blend: a separate piece that holds no
    joint moves with the one joint that carries this share of its weight or more (0: never), and
    where none does, with its mean weights (rigid_blend; :func:`rigid_pieces`); limb_pieces: a
    soup's limb that is a piece of its own slides in the torso piece its joint sits in
    (:func:`limb_pieces`); surface_ratio, surface_core: a joint's weight fades where the surface
    path from its core (the vertices it carries surface_core of) is this many times longer than the
    straight line, from the first to the second ((0, 0): never; :func:`surface_cut`);
    ease_iterations: passes of :func:`ease_levers` over the edges whose weight step would stretch
    them under a turn of every joint (0: never); ease_tail: passes after those over the edges that
    still tear (:data:`EASE_TAIL_LEVER`)."""

    falloff: float = 6.0
    reach: float = 2.0
    max_influences: int = 4
    smooth_iterations: int = 1
    smooth_amount: float = 0.5
    outside_speed: float = 0.1
    min_weight: float = 0.03
    grid: int = 56
    hands: bool = True
    hand_grid: int = 40
    max_hops: int = 2
    contact_share: float = 0.5
    probe: float = 0.5
    probe_floor: float = 0.3
    rigid_share: float = 0.5
    rigid_blend: bool = True
    limb_pieces: bool = True
    surface_ratio: tuple[float, float] = (2.0, 4.0)
    surface_core: float = 0.5
    ease_iterations: int = 10
    ease_tail: int = 30
    near_power: float = 3.0


def skin_available() -> bool:
    return True


def _vertex_adjacency(vertices: np.ndarray, faces: np.ndarray
                      ) -> tuple[sp.csr_matrix, sp.csr_matrix, np.ndarray, np.ndarray]:
    """(U,U) row-normalized adjacency over the unique vertex positions (coincident vertices of UV
    seams and soups joined), each neighbour weighted by the inverse of its edge's length (so the
    two ends of a sliver average mostly with each other and keep equal weights); (V,U) the map
    from vertices to unique positions; (E,2) the unique edges in unique indices; (U,3) the unique
    positions."""
    key = np.round(vertices / max(np.ptp(vertices, axis=0).max(), 1e-300), 6)
    _, inverse = unique_rows(key, return_inverse=True)
    inverse = inverse.reshape(-1)
    V, U = len(vertices), int(inverse.max()) + 1
    f = inverse[faces]
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    key = np.unique(e[:, 0] * U + e[:, 1])  # one integer per edge: numpy's row-wise unique is ~25x slower
    e = np.stack([key // U, key % U], axis=1)
    e = e[e[:, 0] != e[:, 1]]
    pos = np.zeros((U, 3))
    pos[inverse] = vertices
    length = np.linalg.norm(pos[e[:, 0]] - pos[e[:, 1]], axis=1)
    closeness = 1.0 / (length / max(float(np.median(length)), 1e-300) + 1e-3) if len(e) else length
    A = sp.coo_matrix((np.r_[closeness, closeness], (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])),
                      shape=(U, U)).tocsr()
    deg = np.asarray(A.sum(axis=1)).ravel()
    A = sp.diags(1.0 / np.where(deg > 0, deg, 1.0)) @ A
    P = sp.coo_matrix((np.ones(V), (np.arange(V), inverse)), shape=(V, U)).tocsr()  # vertex -> unique
    return A, P, e, pos


def mesh_pieces(edges: np.ndarray, n: int) -> np.ndarray:
    """(n,) the connected piece of each of ``n`` unique positions joined by (E,2) ``edges``."""
    from scipy.sparse.csgraph import connected_components

    return connected_components(sp.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n)),
                                directed=False)[1]


def geodesic_weights(vertices: np.ndarray, faces: np.ndarray, skel: Skeleton, settings: SkinSettings | None = None,
                     outward_faces: np.ndarray | None = None, processes: int | None = None,
                     winding=None) -> sp.csr_matrix:
    """(V,J) skin weights for (V,3)/(F,3) and a skeleton in the same (any) frame.

    ``outward_faces`` (F',3): the non-degenerate faces wound outward (the features' orientation,
    in the same vertex indexing) for the winding number, which saves orienting them again.
    ``processes``: how many processes share the fast marches (default: this process's cores,
    :func:`volskel.parallel.cpu_budget`); the weights do not depend on it. ``winding``: (P,3)
    points of this frame -> (P,) winding numbers of the outward faces, to reuse a tree built
    already (the features', through their normalization: a similarity leaves winding numbers
    unchanged up to rounding), which saves building another."""
    processes = cpu_budget() if processes is None else processes
    s = settings or SkinSettings()
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    used, f_used = referenced(f, len(v), return_inverse=True)
    if 0 < len(used) < len(v):
        # a loose vertex (on no face: a helper point of a body model, a leftover of an edit) has no
        # surface to bind through and nothing to stretch: it moves with the surface vertex nearest
        # it, and the surface is bound without it (its travel through the air would widen every
        # march's band)
        from scipy.spatial import cKDTree

        row = -np.ones(len(v), np.int64)  # each vertex's row among the surface's
        row[used] = np.arange(len(used))
        if outward_faces is not None:
            outward_faces = row[outward_faces] if (row[outward_faces] >= 0).all() else None
        W = geodesic_weights(v[used], f_used, skel, s, outward_faces, processes, winding)
        loose = np.flatnonzero(row < 0)
        row[loose] = cKDTree(v[used]).query(v[loose])[1]
        return W[row]
    # weights do not depend on the frame: compute them in a unit box, so that the winding numbers
    # and ray casts (float32 inside libigl and Embree) see no huge or tiny coordinates
    pts = np.concatenate([v, skel.positions])
    lo, size = pts.min(axis=0), max(float(np.ptp(pts, axis=0).max()), 1e-300)
    v = (v - lo) / size
    skel = skel.with_positions((skel.positions - lo) / size)
    f_ok = f[triangle_areas(v, f) > 0]
    if not len(f_ok):  # no surface to bind to (and libigl's winding tree crashes on none)
        raise InputError("the mesh has no faces of non-zero area to skin")
    pts = np.concatenate([v, skel.positions])
    grid = grid_for_bounds(np.stack([pts.min(0), pts.max(0)]), s.grid, margin=3)
    if winding is None:  # one tree for the solid voxels and the probes
        outward_faces = orient_faces(v, f_ok) if outward_faces is None else outward_faces
        unit_winding = WindingNumber(v, outward_faces)
    else:
        unit_winding = lambda q: winding(q * size + lo)  # noqa: E731
    solid = solid_voxels(v, f_ok, grid, outward=outward_faces, winding=unit_winding)
    speed = np.where(solid, 1.0, s.outside_speed)
    J = len(skel)
    seeds_of = bone_seeds(skel, grid, solid)
    owners = np.flatnonzero([len(x) > 0 for x in seeds_of])
    if not len(owners):  # only end markers: the root carries every vertex
        return sp.csr_matrix((np.ones(len(v)), (np.arange(len(v)), np.full(len(v), skel.root))), shape=(len(v), J))
    dist = np.full((len(v), J), np.inf)
    vox_v = grid.to_voxel(v)
    # a vertex reads the travel time of the solid voxels around it only: an empty voxel beside the
    # surface is 1/outside_speed voxels "further", so plain trilinear interpolation would make
    # the weights of two vertices a sliver apart differ (and short edges stretch when posed)
    corner, corner_w = trilinear_stencil(grid.shape, vox_v)  # every march is read at these points
    solid_w = corner_w * solid.ravel()[corner]
    solid_share = solid_w.sum(axis=1)
    in_solid = solid_share > 1e-6
    # where a vertex has solid corners it reads them alone (their share normalized), else all
    read_w = np.where(in_solid[:, None], solid_w / np.where(in_solid, solid_share, 1.0)[:, None], corner_w)
    band = 0.8 * s.grid
    solid_idx = np.argwhere(solid)
    solid_box = np.stack([solid_idx.min(0), solid_idx.max(0)]) if len(solid_idx) else None

    def travel_time(seeds: np.ndarray, band: float) -> np.ndarray:
        """(V,) travel time in voxels from (S,3) seed voxels to every vertex, within ``band``."""
        box = march_box(grid.shape, seeds, solid_box, band, s.outside_speed)
        lo = np.array([b.start for b in box])
        phi = np.ones([b.stop - b.start for b in box])  # the march's box alone; beyond it, 1e6
        phi[tuple((seeds - lo).T)] = -1.0
        try:
            # a band of 0.8 × the grid at most: weights further away are negligible, and the band makes
            # scikit-fmm ~3.5x faster here (identical weights on the test characters); the speeds as
            # a C-contiguous copy: scikit-fmm gave other times on the strided views of the slices
            tb = skfmm.travel_time(phi, np.ascontiguousarray(speed[box]), dx=1.0, order=1, narrow=band)
            tb = np.ma.filled(tb, np.inf) if np.ma.isMaskedArray(tb) else tb
        except ValueError:  # the seeds cover the whole box
            tb = np.zeros_like(phi)
        t = np.full(grid.shape, 1e6)
        t[box] = np.minimum(np.where(phi < 0, 0.0, tb), 1e6)
        return np.einsum("ij,ij->i", t.ravel()[corner], read_w)

    def marches(band: float) -> np.ndarray:
        """(V, owners) travel times; scikit-fmm holds the GIL for a whole march, so the marches
        share the cores as processes."""
        return forked_rows(lambda m: travel_time(seeds_of[owners[m]], band), len(owners), len(v), processes).T

    # a joint further than reach × the nearest one's travel time gets no weight, so each joint's
    # march may stop at reach × the largest nearest time of any vertex, on a box much smaller
    # than the body's, with the same weights (tests/test_skin.py). The nearest times come
    # from one march from every joint's seeds at once, whose times lie at or a little below each
    # vertex's nearest joint's (where two fronts meet): hence the margin, and the check after it
    full_band = band
    if s.reach > 1:
        union = travel_time(unique_rows(np.concatenate([seeds_of[j] for j in owners])), band)
        reached = union < 1e5
        if reached.any():
            band = min(band, s.reach * float(union[reached].max()) * BAND_MARGIN + 2.0)
    dist[:, owners] = marches(band)
    if band < full_band:
        # each vertex's nearest time is exact now (it lies well inside the band): where the
        # union's was too low, the marches run again to the band it asks for
        needed = s.reach * float(dist[reached][:, owners].min(axis=1).max()) + 2.0
        if needed > band:
            band = min(full_band, needed)
            dist[:, owners] = marches(band)
    lost = ~np.isfinite(dist[:, owners]).any(axis=1) | (dist[:, owners].min(axis=1) >= 1e5)
    if lost.any():  # beyond the band (a part floating far from the body): straight through the air
        from scipy.spatial import cKDTree

        for j in owners:
            seeds = cKDTree(grid.to_canonical(seeds_of[j].astype(np.float64)))
            dist[lost, j] = seeds.query(v[lost])[0] / grid.voxel_size / s.outside_speed
    w = np.zeros((len(v), J))
    d = np.maximum(dist[:, owners], 0.5)  # voxels: a vertex on a bone is half a voxel from it
    w[:, owners] = ratio_falloff(d, s.falloff, s.reach)
    if s.probe > 0:
        w = w * outside_first(v, w, probe_targets(skel, grid, seeds_of), grid, unit_winding, s.probe,
                              s.probe_floor, s.max_influences)
    near = (tree_hops(skel) <= s.max_hops).astype(np.float64)  # (J,J): joints that may share a vertex
    natural = near_weights(w, near, s.near_power)
    w = limit_influences(natural, s.max_influences, s.min_weight)
    A, P, edges, upos = _vertex_adjacency(v, f)
    # smooth on unique positions (so seams and soups move together), then back to vertices
    counts = np.asarray(P.sum(axis=0)).ravel()
    u = (P.T @ w) / np.maximum(counts, 1)[:, None]
    pieces = mesh_pieces(edges, len(u))  # the contacts, the surface cut and the rigid pieces share them
    if s.limb_pieces:
        u = limb_pieces(u, P, f, v, pieces, skel)
    for _ in range(s.smooth_iterations):
        u = (1 - s.smooth_amount) * u + s.smooth_amount * (A @ u)
    if s.contact_share > 0:
        u = follow_contacts(u, edges, near_through_owners(skel, u.argmax(axis=1), s.max_hops), s.contact_share,
                            pieces)
    if s.surface_ratio[1] > 0:
        u = surface_cut(u, upos, edges, s.surface_ratio, s.surface_core, pieces, processes)
    if s.ease_iterations + s.ease_tail > 0:
        u = ease_levers(u, upos, edges, skel, near.astype(bool), s.ease_iterations, tail=s.ease_tail)
    if s.rigid_share > 0:
        u = rigid_pieces(u, P, f, v, edges, skel.positions, s.rigid_share, s.rigid_blend, pieces)
    w = limit_influences(P @ u, s.max_influences, s.min_weight)
    return sp.csr_matrix(revive(w, natural, owners, s.max_influences))


def near_weights(w: np.ndarray, near: np.ndarray, power: float = 3.0) -> np.ndarray:
    """(V,J) weights (rows summing to 1, or zero) where each joint keeps its weight times the share
    of the vertex's weight on the joints ``near`` it in the tree ((J,J) 0/1), to the ``power``: a
    continuous form of "only joints near the strongest one". Where parts touch in a pose (a chin
    bowed onto the clavicle, whose near joints hold half the chin's weight) the far joint keeps an
    eighth of it at the cube, not a half; on a joint's boundary every joint is near all the weight
    and keeps it. The cube, not the plain share (2026-12-25): posed humans' stretch 0.176 ->
    0.142%, 0 A.D. val's bleed 5.4 -> 4.2% (docs/evaluation.md)."""
    return normalized_rows(w * (normalized_rows(w) @ near) ** power)


#: A joint left with no weight takes its own share back where it pulls hardest, ramped from this
#: share of its largest to full at the second (no edge jumps from its weight to none).
REVIVE_RAMP = (0.25, 0.5)


def revive(w: np.ndarray, natural: np.ndarray, joints: np.ndarray, k: int = 4) -> np.ndarray:
    """(V,J) weights (rows summing to 1) where each of ``joints`` that carries none anywhere gets
    its share of ``natural`` (V,J), the weights before influences were limited, back on the
    vertices where that share is largest (:data:`REVIVE_RAMP`), the others scaled down (and the
    smallest dropped where a row would hold more than ``k`` joints). A short bone between two
    long ones (a donkey's pastern) has a small share everywhere, under the influences' floor,
    and a joint's region may be a piece moved rigidly with its neighbour; an artist's joint
    moves geometry unless it is an end marker, and so does volskel's."""
    w = np.array(w, dtype=np.float64)
    lo, hi = REVIVE_RAMP
    dead = [j for j in joints if not w[:, j].any() and natural[:, j].any()]
    for j in dead:  # the few dead joints; each a vectorized pass over the vertices
        share = natural[:, j]
        take = share * np.clip((share / share.max() - lo) / (hi - lo), 0.0, 1.0)
        w = w * (1.0 - take)[:, None]
        w[:, j] += take
        over = np.flatnonzero((w > 0).sum(axis=1) > k)
        if len(over):
            rows = w[over]
            # never dropped: the revived joint, and each joint on the vertex where it is strongest
            kept = (np.arange(w.shape[1]) == j) | ((rows > 0) & (rows >= w.max(axis=0)))
            rank = np.where(kept, np.inf, rows)
            kth = -np.partition(-rank, k - 1, axis=1)[:, k - 1]
            w[over] = normalized_rows(np.where(rank >= kth[:, None], rows, 0.0))
    return w


#: The outside-first probe aims past this share of each of a joint's bones: near the joint the
#: bone is still inside the parent's part (the shoulder), and from there the straight line to it
#: runs inside the body even from the flank beneath the arm.
PROBE_SKIP = 0.25


def probe_targets(skel: Skeleton, grid, seeds_of: list) -> list[np.ndarray]:
    """Per joint, the (S',3) seed voxels (of :func:`bone_seeds`) that :func:`outside_first` aims
    at: a joint's bones past :data:`PROBE_SKIP` of their length (all its seeds where none lie
    there, and a leaf's as they are)."""
    out = []
    p = skel.positions
    for j, seeds in enumerate(seeds_of):
        kids = skel.children(j)
        if not len(kids) or not len(seeds):
            out.append(seeds)
            continue
        at = grid.to_canonical(seeds.astype(np.float64))
        past = np.zeros(len(seeds), bool)
        for k in kids:
            bone = p[k] - p[j]
            past |= (at - p[j]) @ bone >= PROBE_SKIP * max(bone @ bone, 1e-300)
        out.append(seeds[past] if past.any() else seeds)
    return out


def outside_first(vertices: np.ndarray, w: np.ndarray, seeds_of: list, grid, winding, probe: float, floor: float,
                  k: int = 4, share: float = 0.1) -> np.ndarray:
    """(V,J) factors on (V,J) weights: for each vertex's ``k`` strongest joints with more than
    ``share`` of its weight (where it has two or more: one alone is all the weight anyway), the
    winding number ``probe`` voxels (at most half the way) from the vertex towards the joint's
    nearest voxel of ``seeds_of`` (:func:`probe_targets`) says whether the bone lies behind the
    surface (inside: factor 1) or in front of it (outside: down to ``floor``, linearly between
    winding 0.5 and 0.1). Where voxels
    join parts that touch (an arm hanging against the flank), the interior distance cannot tell
    them apart; the mesh can, one step off its surface. Only a vertex with at least one joint
    behind it is changed, so inside-out pieces and open sheets (whose winding is ~0.5 or wrong)
    keep their weights; the test is local, so shells layered over the body do not hide its bones
    (as a ray from the bone would: tried, docs/evaluation.md). The vertex normals' side of the
    bone instead of the winding number: worse on 0 A.D. (stretch 0.18 → 0.27%)."""
    from scipy.spatial import cKDTree

    V, J = w.shape
    ranked = np.argsort(-w, axis=1)[:, : min(k, J)]
    strong = np.zeros((V, J), bool)
    np.put_along_axis(strong, ranked, True, axis=1)
    strong &= normalized_rows(w) > share
    strong &= (strong.sum(axis=1) >= 2)[:, None]
    rows, cols, probes = [], [], []
    for j in range(J):  # a loop over joints, each over its vertices at once
        r = np.flatnonzero(strong[:, j])
        if not len(r) or not len(seeds_of[j]):
            continue
        tree = cKDTree(grid.to_canonical(seeds_of[j].astype(np.float64)))
        dist, i = tree.query(vertices[r])
        step = np.minimum(probe * grid.voxel_size, 0.5 * dist) / np.maximum(dist, 1e-300)
        rows.append(r)
        cols.append(np.full(len(r), j))
        probes.append(vertices[r] + step[:, None] * (tree.data[i] - vertices[r]))
    out = np.ones((V, J))
    if not rows:
        return out
    r, c = np.concatenate(rows), np.concatenate(cols)
    wn = np.abs(winding(np.concatenate(probes)))
    behind_one = np.zeros(V, bool)
    np.logical_or.at(behind_one, r, wn > 0.5)
    keep = behind_one[r]
    out[r[keep], c[keep]] = floor + (1 - floor) * np.clip((wn[keep] - 0.1) / 0.4, 0.0, 1.0)
    return out


def ratio_falloff(distance: np.ndarray, falloff: float, reach: float) -> np.ndarray:
    """(V,K) unnormalized weights of (V,K) distances (> 0): ρ^-falloff · (1 - ((ρ-1)/(reach-1))²)²
    of the ratio ρ to each row's nearest distance, zero from ρ = reach on. The blend between two
    joints is as wide as (1/d)^falloff's, but a joint twice as far as the nearest gets nothing
    instead of a long tail of small weights (which is what makes low falloffs blurry)."""
    rho = distance / distance.min(axis=1, keepdims=True)
    if reach <= 1:
        return rho ** (-falloff)
    return rho ** (-falloff) * np.maximum(0.0, 1.0 - ((rho - 1.0) / (reach - 1.0)) ** 2) ** 2


#: A joint that is the strongest on fewer vertices than this share of the median joint's count,
#: with at least HELPED times that count below it, is a helper that owns too little to stand
#: between two parts (:func:`near_through_owners`).
FEW_OWNED = 0.25
HELPED = 3.0


def near_through_owners(skel: Skeleton, top: np.ndarray, max_hops: int) -> np.ndarray:
    """(J,J) bool: joints at most ``max_hops`` bones apart, given (U,) each vertex's strongest
    joint ``top``; a bone to or from a helper joint, one that owns little above a large part
    (:data:`FEW_OWNED`, :data:`HELPED`: an artist's joint between the pelvis and a leg), counts
    half. Without this, a leg whose hip helper owns nothing is three bones from the pelvis, cut
    off from it where the weights change hands, and :func:`follow_contacts` hands the whole leg
    to the other side (a giraffe's right hind leg to the left one: 0 A.D.'s training characters,
    L1 0.618 -> 0.598)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import shortest_path

    owned = np.bincount(top, minlength=len(skel))
    if not (owned > 0).any():
        return tree_hops(skel) <= max_hops
    median = float(np.median(owned[owned > 0]))
    below = owned.copy()  # what each joint's subtree owns
    for j in reversed(skel.depth_first()):
        if skel.parents[j] >= 0:
            below[skel.parents[j]] += below[j]
    # a helper: it owns little, and what hangs from it is a large part (a leg, not a finger)
    helper = (owned < FEW_OWNED * median) & (below - owned >= HELPED * median)
    b = skel.bones
    length = np.where(helper[b[:, 0]] | helper[b[:, 1]], 0.5, 1.0)
    g = coo_matrix((length, (b[:, 0], b[:, 1])), shape=(len(skel),) * 2)
    return shortest_path(g.tocsr(), directed=False) <= max_hops + 1e-6


def follow_contacts(u: np.ndarray, edges: np.ndarray, near: np.ndarray, max_share: float,
                    whole: np.ndarray | None = None) -> np.ndarray:
    """(U,J) weights where a piece of the mesh touches a far part of the tree: cut the (E,2) edges
    whose ends' strongest joints are not ``near`` ((J,J) bool); a piece this leaves of at most
    ``max_share`` of its connected mesh (one hand of a clasp, a paw pressed on the other) takes
    the mean weights of the vertices it touches across the cut, as artists give a joined region to
    one side. Otherwise such an edge joins two independently moving parts and tears in any pose.
    ``whole``: (U,) :func:`mesh_pieces` of the edges, when the caller has them."""
    if not len(edges):
        return u
    top = u.argmax(axis=1)
    far = ~near[top[edges[:, 0]], top[edges[:, 1]]]
    if not far.any():
        return u
    whole = mesh_pieces(edges, len(u)) if whole is None else whole
    piece = mesh_pieces(edges[~far], len(u))
    whole_size, piece_size = np.bincount(whole), np.bincount(piece)
    cut = edges[far]
    u = u.copy()
    for p in np.unique(piece[cut.ravel()]):  # a loop over pieces at a contact: a handful
        members = piece == p
        if piece_size[p] > max_share * whole_size[whole[np.argmax(members)]]:
            continue
        across = members[cut[:, 0]] ^ members[cut[:, 1]]
        touched = np.where(members[cut[across, 0]], cut[across, 1], cut[across, 0])
        if len(touched):
            u[members] = u[touched].mean(axis=0)
    return u


def surface_cut(u: np.ndarray, positions: np.ndarray, edges: np.ndarray, ratio: tuple[float, float],
                core_weight: float, pieces: np.ndarray | None = None, processes: int | None = None) -> np.ndarray:
    """(U,J) weights on unique positions (rows summing to 1) where each joint's weight on a vertex
    it does not carry most fades as the shortest path over the surface from the joint's core (the
    vertices it carries ``core_weight`` of) grows from ``ratio[0]`` to ``ratio[1]`` times the
    straight distance. The binding's travel times run through the volume, where an arm lying on
    the chest or a hand on the thigh joins the parts; over the surface the flank under the arm is
    reached only round the armpit. A vertex on a piece of the mesh that holds none of the joint's
    core keeps its weight (pieces are bound through the volume). (U,3) ``positions``, (E,2)
    ``edges`` (:func:`_vertex_adjacency`'s), (U,) their :func:`mesh_pieces` when the caller has them.
    ``processes``: how many share the marches (default :func:`volskel.parallel.cpu_budget`)."""
    from scipy.sparse.csgraph import dijkstra
    from scipy.spatial import cKDTree

    if not len(edges):
        return u
    n = len(u)
    length = np.linalg.norm(positions[edges[:, 0]] - positions[edges[:, 1]], axis=1)
    graph = sp.coo_matrix((np.r_[length, length], (np.r_[edges[:, 0], edges[:, 1]], np.r_[edges[:, 1], edges[:, 0]])),
                          shape=(n, n)).tocsr()
    piece = mesh_pieces(edges, n) if pieces is None else pieces
    top = u.argmax(axis=1)
    lo, hi = ratio

    def factor(j: int) -> np.ndarray:
        """(U,) factors on joint j's weights: one multi-source march over the surface."""
        out = np.ones(n)
        core = np.flatnonzero(u[:, j] >= core_weight)
        shared = np.flatnonzero((u[:, j] > 0) & (top != j))
        if not len(core) or not len(shared):
            return out
        straight = cKDTree(positions[core]).query(positions[shared])[0]
        along = dijkstra(graph, indices=core, min_only=True, limit=hi * straight.max() + 1e-12)[shared]
        fade = np.clip((hi - along / np.maximum(straight, 1e-12)) / max(hi - lo, 1e-12), 0.0, 1.0)
        out[shared] = np.where(np.isin(piece[shared], piece[core]), fade, 1.0)
        return out

    # scipy's Dijkstra holds the GIL: the joints' marches share the cores as processes
    joints = np.flatnonzero(u.any(axis=0))
    out = u.copy()
    out[:, joints] *= forked_rows(lambda i: factor(joints[i]), len(joints), n,
                                  cpu_budget() if processes is None else processes).T
    return normalized_rows(out)


#: The turn (radians) each joint's bone may make against its parent's that the weights must
#: follow without tearing: the skinning metrics' random poses turn every joint up to 30°.
EASE_TURN = 0.5
#: An edge is eased when its ends' weights, under that turn, would move them apart by more than
#: this many times its length (a lever of 1 doubles an edge whose ends part along it).
EASE_LEVER = 1.0
#: Share of the way to its neighbours' weights a vertex moves each pass.
EASE_RATE = 0.5
#: The tail of passes after those (``SkinSettings.ease_tail``): only the edges that would still
#: part by this many times their length, each vertex moved this share of the way (over-relaxed:
#: the step spreads over many edges, and at half the way it took twice the passes for the same
#: stretch, 60 against 30 on the synthetic val).
EASE_TAIL_LEVER = 1.6
EASE_TAIL_RATE = 1.0


def ease_levers(u: np.ndarray, positions: np.ndarray, edges: np.ndarray, skel: Skeleton, near: np.ndarray,
                iterations: int, turn: float = EASE_TURN, lever: float = EASE_LEVER, tail: int = 0) -> np.ndarray:
    """(U,J) weights on unique positions (rows summing to 1), eased across the (E,2) ``edges``
    that a turn of the joints would stretch. Under linear blend skinning the ends of an edge part
    by about Σ_j |Δw_j| · turn · r_j, where r_j sums the distances from the edge to the joints
    whose rotations differ between joint j and the edge's strongest joint (those on the tree path
    between them, their common ancestor excluded): a weight step is harmless at the joint it
    turns about and tears the skin far from it, where artists spread it out. An edge whose parting
    exceeds ``lever`` times its length exchanges weight with its neighbours (each end pulled
    toward the other in proportion to the excess and the inverse edge length, damped by all its
    edges, so the two ends of a sliver meet first), ``iterations`` passes. Only joints within
    ``near`` (J,J bool) of both ends' strongest joints flow: the step across a contact between far
    parts (an arm on the flank) stays, as in artists' weights, rather than bleed. Then ``tail``
    passes at :data:`EASE_TAIL_LEVER` and :data:`EASE_TAIL_RATE`: the steps that still tear
    spread further (the passes above leave a step over a few edges, the tail over more), on the
    edges of the last pass alone (an edge that parted by less than ``lever`` parts by less than the
    tail's higher lever while its ends keep their weights)."""
    from scipy.spatial.distance import cdist

    if not len(edges) or iterations + tail <= 0:
        return u
    a, b = edges[:, 0], edges[:, 1]
    E, n = len(edges), len(u)
    length = np.maximum(np.linalg.norm(positions[a] - positions[b], axis=1), 1e-12)
    anc, lca = joint_lca(skel.parents)
    # above[e, j]: the summed distances from edge e to j and every joint above it, a column per
    # joint from its parent's (parents first), cheaper than the product with the (J,J) ancestors
    above = np.asfortranarray(cdist((positions[a] + positions[b]) / 2, skel.positions))
    for j in np.argsort(anc.sum(axis=1), kind="stable"):
        if skel.parents[j] >= 0:
            above[:, j] += above[:, skel.parents[j]]
    above = above.ravel(order="F")  # read at e + E * j: half the time of a 2-D gather
    damp = np.bincount(np.r_[a, b], weights=np.r_[1 / length, 1 / length], minlength=n)
    incident = sp.csr_matrix((np.ones(2 * E), (np.r_[a, b], np.r_[np.arange(E), np.arange(E)])), shape=(n, E))
    u = u.copy()
    top = u.argmax(axis=1)  # kept up to date on the vertices that change
    active = np.arange(E)  # an edge none of whose ends changed keeps its parting: only these are tested
    for i in range(iterations + tail):
        lever, rate = (lever, EASE_RATE) if i < iterations else (max(lever, EASE_TAIL_LEVER), EASE_TAIL_RATE)
        ea, eb = a[active], b[active]
        ta, tb = top[ea], top[eb]  # the edge's strongest joint: the stronger of its ends' strongest
        strongest = np.where(u[ea, ta] + u[eb, ta] >= u[ea, tb] + u[eb, tb], ta, tb)
        # the parting on the few joints of each edge (most rows hold one or two joints); rows by
        # take (twice as fast as fancy indexing), the nonzeros by flat index of a bool array (a
        # third of np.nonzero's 2-D gather, a sixth of the float array's flatnonzero)
        diff = u.take(ea, axis=0) - u.take(eb, axis=0)
        flat = np.flatnonzero(diff != 0)
        row, col = np.divmod(flat, diff.shape[1])
        e, c = active[row], strongest[row]
        arm = above[e + E * col] + above[e + E * c] - 2 * above[e + E * lca[col, c]]
        parting = turn * np.bincount(row, np.abs(diff.ravel()[flat]) * arm, minlength=len(active)) / length[active]
        hot = parting > lever
        if not hot.any():
            break
        ah, bh, H = ea[hot], eb[hot], int(hot.sum())
        free = near[top[ah]] & near[top[bh]]
        ua, ub = u.take(ah, axis=0), u.take(bh, axis=0)
        flow = (ub - ua) * free
        # a joint not free to flow keeps its step; what the free ones carry across sums to zero
        # (taken back in proportion to their weight), so the free ones' share stays as it is
        held = free * (ua + ub)
        flow -= held * (flow.sum(axis=1) / np.maximum(held.sum(axis=1), 1e-300))[:, None]
        flow *= ((1 - lever / parting[hot]) / length[active[hot]])[:, None]
        changed, side = referenced(np.r_[ah, bh], n, return_inverse=True)
        gather = sp.csr_matrix((np.r_[np.ones(H), -np.ones(H)], (side, np.r_[np.arange(H), np.arange(H)])),
                               shape=(len(changed), H))
        pull = (gather @ flow) / np.maximum(damp[changed], 1e-300)[:, None]
        u[changed] = normalized_rows(np.maximum(u[changed] + rate * pull, 0.0))
        top[changed] = u[changed].argmax(axis=1)
        active = referenced(incident[changed].indices, E)
    return u


#: Points along each bone (joint to child) tested inside each piece of a soup, and the share of
#: them a piece must hold to count as holding the bone (:func:`limb_pieces`).
BONE_SAMPLES = 8
HOLDS_BONE = 0.5


def inside_pieces(points: np.ndarray, positions: np.ndarray, faces: np.ndarray, piece_of_face: np.ndarray,
                  pieces: int, among: np.ndarray | None = None) -> np.ndarray:
    """(P, pieces) bool: each of (P,3) ``points`` lies inside that closed piece of the mesh
    (|winding number| > 0.5 over the piece's faces alone, either way wound). (F,3) ``faces`` into
    (U,3) ``positions``, (F,) ``piece_of_face``; ``among``: (pieces,) bool, the only pieces to test.
    Only pieces with faces whose bounding box holds a point are tested (a body's loose vertices
    are pieces too: thousands on MakeHuman's)."""
    import igl

    inside = np.zeros((len(points), pieces), dtype=bool)
    with_faces, face_piece = np.unique(piece_of_face, return_inverse=True)
    if not len(points) or not len(with_faces):
        return inside
    corner = positions[faces]
    lo = np.full((len(with_faces), 3), np.inf)
    hi = np.full((len(with_faces), 3), -np.inf)
    np.minimum.at(lo, face_piece, corner.min(axis=1))
    np.maximum.at(hi, face_piece, corner.max(axis=1))
    boxed = ((points[:, None] >= lo[None]) & (points[:, None] <= hi[None])).all(axis=2)  # (points, pieces)
    if among is not None:
        boxed &= among[with_faces][None]
    for k in np.flatnonzero(boxed.any(axis=0)):  # the few pieces round the points
        near = np.flatnonzero(boxed[:, k])
        wn = igl.fast_winding_number(positions, np.ascontiguousarray(faces[face_piece == k], np.int64), points[near])
        inside[near, with_faces[k]] = np.abs(wn) > 0.5
    return inside


def bone_points(skel: Skeleton) -> tuple[np.ndarray, np.ndarray]:
    """(S,3) points along the bones, :data:`BONE_SAMPLES` per segment from a joint to each child
    at the segments' midpoints (the joints themselves sit where pieces meet), and (S,) the joint
    each belongs to (none for a leaf)."""
    kids = [skel.children(j) for j in range(len(skel))]
    t = (np.arange(BONE_SAMPLES) + 0.5) / BONE_SAMPLES
    owner = np.concatenate([np.full(len(k) * BONE_SAMPLES, j) for j, k in enumerate(kids)]).astype(np.int64)
    pts = np.concatenate([skel.positions[j] + t[:, None] * (skel.positions[c] - skel.positions[j])
                          for j, k in enumerate(kids) for c in k] or [np.zeros((0, 3))])
    return pts, owner


def limb_pieces(u: np.ndarray, P: sp.csr_matrix, faces: np.ndarray, vertices: np.ndarray, pieces: np.ndarray,
                skel: Skeleton) -> np.ndarray:
    """(U,J) weights on unique positions where a soup's limb is a piece of its own: a piece that
    holds a joint's parent bone but only the start of the joint's own bone, which lies mostly in
    another piece that holds the limb on from it and not the parent's bone (a torso capsule that
    the shoulder joint sits just inside, the arm a separate capsule), gives that joint's weight
    to the parent, where the limb's piece does not reach into it. Bound through the volume, the
    torso's side took the upper arm's weight and crumpled when the arm turned down; the arm's
    piece slides inside the torso instead, as in the artists' rigs of such soups. A sleeve keeps
    its weight: an open one leaves the bone outside every closed piece along it (0 A.D.'s tunics
    with short sleeves over bare arms), a closed one has the arm's piece run on under it, and a
    body that holds the arm's bone holds the clavicle's too."""
    count = int(pieces.max()) + 1 if len(pieces) else 0
    if count < 2:
        return u
    pos = np.zeros((len(u), 3))
    pos[P.indices] = vertices
    fu = P.indices[faces]
    pts, owner = bone_points(skel)
    inside = inside_pieces(pts, pos, fu, pieces[fu[:, 0]], count)
    share = np.stack([inside[owner == j].mean(axis=0) if (owner == j).any() else np.zeros(count)
                      for j in range(len(skel))], axis=1)  # (pieces, J)
    holds = share >= HOLDS_BONE
    u = u.copy()
    for j in np.flatnonzero(skel.parents >= 0):
        parent, kids = skel.parents[j], skel.children(j)
        # pieces that hold the bone and the limb on from it, not the parent's bone: a limb of its
        # own (a piece that ends part way down the bone, a thigh's shorts, is flesh of the body)
        limb = holds[:, j] & ~holds[:, parent] & holds[:, kids].any(axis=1)
        if not limb.any():
            continue
        mine = inside[owner == j]
        if not mine.any(axis=1).all():  # the bone crosses a gap, an open sleeve round it: left alone
            continue
        under = mine[:, limb].any(axis=1)  # the bone's points inside the limb's piece
        torso = [p for p in np.flatnonzero(holds[:, parent] & ~holds[:, j] & (share[:, j] > 0))
                 if not (mine[:, p] & under).sum() * 2 > mine[:, p].sum()]  # the limb runs on under a sleeve
        rows = np.flatnonzero(np.isin(pieces, torso) & (u[:, j] > 0))
        u[rows, parent] += u[rows, j]
        u[rows, j] = 0.0
    return u


def rigid_pieces(u: np.ndarray, P: sp.csr_matrix, faces: np.ndarray, vertices: np.ndarray, edges: np.ndarray,
                 joints: np.ndarray, min_share: float, blend: bool = True, pieces: np.ndarray | None = None
                 ) -> np.ndarray:
    """(U,J) weights on unique positions where a separate piece of the mesh holds no joint (teeth,
    a lamp's shade, a brooch, a staff held in both hands: what artists weight to one joint): the
    piece moves rigidly, with the joint that carries at least ``min_share`` of its weight, or
    (``blend``) where none does, with the piece's mean weights. Bound vertex by vertex, such a
    piece takes blends that differ across it and stretches in any pose. ``P``: (V,U) vertices to
    unique positions; (F,3) ``faces`` and (V,3) ``vertices``; (E,2) ``edges`` between unique
    positions (:func:`_vertex_adjacency`'s) and (U,) their :func:`mesh_pieces` when the caller has
    them; (J,3) joints."""
    n = len(u)
    inverse = P.indices  # one unique position per vertex row
    fu = inverse[faces]
    piece = mesh_pieces(edges, n) if pieces is None else pieces
    count = int(piece.max()) + 1 if n else 0
    if count < 2:
        return u
    sizes = np.bincount(piece, minlength=count)
    pos = np.zeros((n, 3))
    pos[inverse] = vertices
    mass = np.zeros((count, u.shape[1]))
    np.add.at(mass, piece, u)
    mean = mass / np.maximum(mass.sum(axis=1, keepdims=True), 1e-300)
    free = sizes < sizes.max()  # pieces that hold no joint (never the largest, the body)
    free &= ~inside_pieces(joints, pos, fu, piece[fu[:, 0]], count, among=free).any(axis=0)
    one = free & (mean.max(axis=1) >= min_share)
    u = u.copy()
    if blend:
        mixed = (free & ~one)[piece]
        u[mixed] = mean[piece[mixed]]
    moved = one[piece]
    u[moved] = 0.0
    u[moved, mean.argmax(axis=1)[piece[moved]]] = 1.0
    return u


#: A leaf's part ends where the body is this many times as thick as at the joint.
LEAF_THICKER = 1.5
#: Joint names that mark the end of a part (artists' and volskel's own): they own no geometry.
END_NAME = re.compile(r"(?i)(^|[^a-z])(end|nub|tip)$|nub$")


def _segment_points(a: np.ndarray, b: np.ndarray, step: float) -> np.ndarray:
    """(P,3) points every ``step`` (or closer) from a to b, both included."""
    n = max(int(np.ceil(np.linalg.norm(b - a) / step)), 1)
    return a + np.linspace(0.0, 1.0, n + 1)[:, None] * (b - a)


def _fibonacci_cone(count: int, degrees: float) -> np.ndarray:
    """(K,3) unit directions spread evenly over the cap of ``degrees`` round +z (the first, +z)."""
    k = np.arange(count) + 0.5
    z = 1.0 - k / count * (1.0 - np.cos(np.radians(degrees)))
    phi = k * np.pi * (3.0 - np.sqrt(5.0))
    r = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


#: A leaf whose part leaves its parent bone's line within half its reach looks for it in a cone of
#: LEAF_CONE degrees round that line (an artist's leaf forearm joint at a bent elbow), and takes
#: the longest run there if that goes at least half the reach and twice as far as the line's;
#: only where the parent bone is LEAF_TURN_VOXELS voxels long or more (a fingertip's bend is
#: below the grid's resolution).
LEAF_CONE = 60.0
LEAF_TURN_VOXELS = 5.0
LEAF_CONE_DIRECTIONS = _fibonacci_cone(96, LEAF_CONE)


def _frame(axis: np.ndarray) -> np.ndarray:
    """(3,3) rows: an orthonormal frame whose third row is ``axis``'s direction (so that a
    direction d of :data:`LEAF_CONE_DIRECTIONS` about +z becomes d @ frame about ``axis``)."""
    z = axis / max(np.linalg.norm(axis), 1e-300)
    x = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z])


def _leaf_run(start: np.ndarray, direction: np.ndarray, reach: float, grid, solid: np.ndarray,
              depth: np.ndarray, at: float, step: float) -> tuple[np.ndarray, int]:
    """(R,3) points every ``step`` from ``start`` along ``direction`` for ``reach``, and how many
    of them from the first lie in the part beyond a leaf: the solid, no more than LEAF_THICKER
    times as deep as at the joint (``at``, voxels: a hand resting on a thigh joins its voxels,
    the thigh is no hand's)."""
    ray = _segment_points(start, start + reach * direction / max(np.linalg.norm(direction), 1e-300), step)
    idx = grid.voxel_index(ray)
    inside = solid[tuple(idx.T)] & (depth[tuple(idx.T)] <= LEAF_THICKER * at + 1)
    return ray, len(ray) if inside.all() else int(np.argmin(inside))


def bone_seeds(skel: Skeleton, grid, solid: np.ndarray) -> list[np.ndarray]:
    """Per joint, the (S,3) voxel indices of the geometry it owns the start of, as artists weight:
    a joint owns its bones to its children; a leaf owns what lies beyond it, along its parent
    bone's direction (where the part bends away at the joint, along the direction near it that
    runs furthest in the part: :data:`LEAF_CONE`), as far as the parent bone is long (or three
    times the body's depth at the joint, if more) or until the path leaves the solid (a hand
    joint at the wrist owns the hand, a head joint the head). End markers own nothing (empty): a
    leaf named as one (``*_end``, ``*nub``, ``*_tip``). A leaf with less solid beyond it than
    between it and the surface (a joint at the very tip of a part, not named as its marker: a
    fingertip branch of the detail stage, an artist's last tail joint) owns the voxel it lies in:
    a joint that is not an end marker moves what lies around it."""
    from scipy import ndimage

    depth = ndimage.distance_transform_edt(solid)  # voxels to the nearest empty voxel
    step = 0.5 * grid.voxel_size
    p = skel.positions
    out = []
    for j in range(len(skel)):
        kids, parent = skel.children(j), skel.parents[j]
        if len(kids):
            pts = np.concatenate([_segment_points(p[j], p[c], step) for c in kids])
        elif parent < 0:  # a lone joint
            pts = p[j][None]
        elif END_NAME.search(skel.names[j]):
            pts = np.zeros((0, 3))
        else:
            bone = p[j] - p[parent]
            at = depth[tuple(grid.voxel_index(p[j][None])[0])]
            # as far as the parent bone is long, and through the part's thickness at least (a head
            # joint on a short neck bone still reaches the top of the head)
            reach = max(np.linalg.norm(bone), 3 * at * grid.voxel_size)
            ray, run = _leaf_run(p[j], bone, reach, grid, solid, depth, at, step)
            long_bone = np.linalg.norm(bone) >= LEAF_TURN_VOXELS * grid.voxel_size
            if 2 * run < len(ray) and long_bone and len(skel.children(parent)) == 1:
                # the part bends away from the parent bone's line at the joint (an artist's forearm
                # joint at the elbow, a leaf, with the hand held in front of the body): the longest
                # solid run in a cone round that line, if it goes half the reach and twice as far
                # as the line's (not a foot's corner: the sole's diagonal). Not for a leaf with
                # siblings, which share their parent's part (a face's joints in the head: their
                # rays run along its skin)
                turned = max((_leaf_run(p[j], d, reach, grid, solid, depth, at, step)
                              for d in LEAF_CONE_DIRECTIONS @ _frame(bone)), key=lambda r: r[1])
                if 2 * turned[1] >= len(turned[0]) and turned[1] >= 2 * run:
                    ray, run = turned
            beyond = run * reach / max(len(ray) - 1, 1) / grid.voxel_size
            own = beyond >= at
            pts = ray[: max(run, 1)] if own else p[j][None]
        out.append(unique_rows(grid.voxel_index(pts)) if len(pts) else np.zeros((0, 3), np.int64))
    return out


#: How far above reach × the nearest travel time (from one march from every seed) each joint's
#: march runs (:func:`geodesic_weights`).
BAND_MARGIN = 1.1


def march_box(shape: tuple, seeds: np.ndarray, solid_box: np.ndarray | None, band: float, outside_speed: float
              ) -> tuple[slice, ...]:
    """The part of a grid of ``shape`` that a first-order fast march from ``seeds`` ((S,3) voxel
    indices) within a travel-time ``band`` can touch, as slices: the box around the solid voxels
    (``solid_box``: (2,3) first and last solid index, or None) and the seeds, widened by the most
    voxels of empty space (speed ``outside_speed`` < 1, in voxels per unit time) the band crosses.

    scikit-fmm's time grows with the whole grid, whatever the band (~60 ns a voxel here), so the
    march runs on this box alone, with the same values bit for bit. Beyond the box's face on any
    side there is only empty space, where the planar field u = (distance past the face) /
    outside_speed solves the upwind scheme exactly and lies below the march's values at the face;
    by the scheme's comparison principle the march's times there are ≥ u, so it accepts no point
    more than ``band · outside_speed`` voxels past the face and touches one more. The face lies one
    voxel beyond the seeds (their neighbours start at half a voxel's time). Points never touched
    do not change the march, which visits the others in the same order (tests/test_skin.py)."""
    lo, hi = seeds.min(axis=0) - 1, seeds.max(axis=0) + 1
    if solid_box is not None:
        lo, hi = np.minimum(lo, solid_box[0]), np.maximum(hi, solid_box[1])
    margin = int(np.floor(band * outside_speed)) + 1 if outside_speed < 1 else max(shape)
    # and no speed exceeds 1: the band reaches no point more than band + 1/2 voxels from a seed
    near = int(np.floor(band)) + 2
    lo = np.maximum(lo - margin, seeds.min(axis=0) - near)
    hi = np.minimum(hi + margin, seeds.max(axis=0) + near)
    return tuple(slice(max(int(a), 0), min(int(b) + 1, n)) for a, b, n in zip(lo, hi, shape))


def limit_influences(w: np.ndarray, k: int = 4, min_weight: float = 0.01) -> np.ndarray:
    """(V,J) dense weights normalized per row with at most ``k`` joints per row: each weight
    loses the row's (k+1)-th largest or ``min_weight``, whichever is more, and the rest is
    renormalized; rows with no weight stay zero, and a row that would lose every weight (more
    than k joints tied) keeps its largest. Continuous in ``w`` (unlike keeping the top k and
    dropping the small ones), so that nearby vertices keep nearby weights."""
    w = normalized_rows(np.array(w, dtype=np.float64))
    floor = np.full(len(w), float(min_weight))
    if w.shape[1] > k:
        floor = np.maximum(floor, -np.partition(-w, k, axis=1)[:, k])
    out = np.maximum(w - floor[:, None], 0.0)
    lost = ~out.any(axis=1) & w.any(axis=1)
    out[lost, w[lost].argmax(axis=1)] = 1.0
    return normalized_rows(out)


def check_joints_near(vertices: np.ndarray, skeleton: Skeleton, reach: float = 2.0) -> None:
    """Refuse (InputError) a skeleton with a joint more than ``reach`` times the mesh's size away
    from the mesh's bounding box: a rig in another frame than the mesh (or a joint at 1e308),
    whose binding grid would hold the whole mesh in a voxel or two."""
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    size = float((hi - lo).max())
    with np.errstate(over="ignore", invalid="ignore"):
        outside = np.linalg.norm(np.maximum(lo - skeleton.positions, 0) + np.maximum(skeleton.positions - hi, 0), axis=1)
    far = ~(outside <= reach * size)  # NaN and Inf are far too
    if far.any():
        j = int(np.flatnonzero(far)[0])
        away = f"{outside[j]:.3g} units" if np.isfinite(outside[j]) else "more than 1e308 units"
        raise InputError(f"joint '{skeleton.names[j]}' is {away} from the mesh, which is {size:.3g} across: "
                         "give the rig in the mesh's own frame")


#: A hand is bound again on its own grid when this many fingers (chains of two joints or more)
#: leave it: fewer are a mitten or a thumb, which the whole body's grid resolves.
HAND_FINGERS = 3


def refine_hands(vertices: np.ndarray, faces: np.ndarray, skel: Skeleton, W: sp.csr_matrix,
                 settings: SkinSettings | None = None, winding=None) -> sp.csr_matrix:
    """(V,J) weights ``W`` with each hand's share of them bound again on a grid of the hand's own.

    The whole body's binding grid (56³: a voxel about 2 cm on a 1.2 m body) is coarser than the
    gaps between fingers, so the fingers are one solid there and a fingertip shares its
    neighbours' joints (a fist crumples). For each joint the profile reads as a hand
    (``LeftHand``, ``mixamorig:RightHand``, ...; :func:`volskel.skeleton.aliases.profile_joints`)
    with :data:`HAND_FINGERS` fingers or more, the vertices that carry its subtree's weight are
    bound again to that subtree alone on a grid fitted to them (``hand_grid`` voxels across, the
    mesh's faces among them: a voxel of 5 mm on that body): each vertex keeps the hand's share
    of its weight from the whole body's binding (the wrist's blend into the forearm) and takes
    how it splits among the hand and the fingers from the hand's own. ``winding``: (P,3) points
    -> (P,) winding numbers of the whole mesh wound outward (:func:`outward_winding`): the hand's
    inside as the whole body tells it (the hand's faces alone are open at the wrist), one tree."""
    from ..skeleton.aliases import profile_joints

    roles = profile_joints(skel.names, skel.parents)
    hands = [roles[r] for r in ("LeftHand", "RightHand") if r in roles]
    fingered = [h for h in hands if sum(len(skel.children(c)) > 0 for c in skel.children(h)) >= HAND_FINGERS]
    if not fingered:
        return W
    w = W.toarray()
    s = settings or SkinSettings()
    touched = np.zeros(len(vertices), dtype=bool)
    jobs = []  # (members, share, verts, the hand's binding: processes -> (len(verts), len(members)))
    for h in fingered:
        members = [h]  # the hand's subtree, the hand first (it is the local tree's root)
        for j in members:
            members.extend(int(c) for c in skel.children(j))
        share = w[:, members].sum(axis=1)
        verts = np.flatnonzero(share > s.min_weight)
        local = -np.ones(len(vertices), np.int64)
        local[verts] = np.arange(len(verts))
        sub_faces = local[faces[(local[faces] >= 0).all(axis=1)]]
        if len(verts) < 4 or not len(sub_faces):
            continue
        column = {j: i for i, j in enumerate(members)}
        hand_tree = Skeleton([skel.names[j] for j in members], skel.positions[members],
                             np.array([-1] + [column[int(skel.parents[j])] for j in members[1:]]))

        def bind(p: int | None = None, v=vertices[verts], f=sub_faces, t=hand_tree) -> np.ndarray:
            return geodesic_weights(v, f, t, replace(s, grid=s.hand_grid), processes=p, winding=winding).toarray()

        jobs.append((members, share, verts, bind))
    # two hands bind at once, a process each (most of a hand's binding is not its marches, which
    # are all that one binding shares among processes); the weights do not depend on it
    apart = len(jobs) > 1 and cpu_budget() > 1
    later = [Forked(lambda bind=bind: bind(p=1), (len(verts), len(members)))
             for members, _, verts, bind in jobs[1:]] if apart else []
    for i, (members, share, verts, bind) in enumerate(jobs):
        try:
            mine = later[i - 1].result() if i and apart else bind(p=1 if apart else None)
        except InputError:  # no face of the hand with area: the body's binding stands
            continue
        bound = mine.sum(axis=1) > 0
        rows = verts[bound]
        w[np.ix_(rows, members)] = share[rows, None] * normalized_rows(mine[bound])
        touched[rows] = True
    # the rows bound again may hold more joints than allowed (the forearm's and the hand's); both
    # parts lost their small weights already, so only the count is limited
    w[touched] = limit_influences(w[touched], s.max_influences, 0.0)
    return sp.csr_matrix(w)


def outward_winding(vertices: np.ndarray, faces: np.ndarray):
    """(P,3) points of the frame of (V,3) ``vertices`` -> (P,) generalized winding numbers of
    (F,3) ``faces`` (those with area) wound outward, the tree built in a unit box (libigl's
    tree computes in float32); None when no face has area."""
    v = np.asarray(vertices, dtype=np.float64)
    lo, size = v.min(axis=0), max(float(np.ptp(v, axis=0).max()), 1e-300)
    v = (v - lo) / size
    f = np.asarray(faces, dtype=np.int64)
    f = f[triangle_areas(v, f) > 0]
    if not len(f):
        return None
    tree = WindingNumber(v, orient_faces(v, f))
    return lambda p: tree((np.asarray(p, dtype=np.float64) - lo) / size)


def skin_mesh(mesh: TriangleMesh, skeleton: Skeleton, features=None, settings: SkinSettings | None = None) -> Skeleton:
    """The skeleton with geodesic weights for ``mesh`` (both in the mesh's frame). ``features``
    of that mesh lend their face orientation and winding tree; without them one tree serves the
    body's binding and the hands'."""
    vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    check_joints_near(vertices, skeleton)
    outward = None
    if features is not None and features.faces is not None and features.source_vertex is not None:
        outward = features.source_vertex[features.faces]
        _, tree = features.trees()
        winding = lambda p: tree(features.normalization.to_canonical(p))  # noqa: E731
    else:
        winding = outward_winding(vertices, faces) if len(faces) else None
    W = geodesic_weights(vertices, faces, skeleton, settings, outward, winding=winding)
    if (settings or SkinSettings()).hands:
        W = refine_hands(vertices, faces, skeleton, W, settings, winding)
    empty = np.asarray(W.sum(axis=1)).ravel() <= 0
    if empty.any():
        W = W.tolil()
        W[np.flatnonzero(empty), skeleton.root] = 1.0
        W = W.tocsr()
    return Skeleton(skeleton.names, skeleton.positions, skeleton.parents, W)
