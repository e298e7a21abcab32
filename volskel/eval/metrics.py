"""The field's skeleton metrics (Xu et al. 2019; RigNet, Xu et al. 2020).

Every distance is divided by ``scale``, the longest side of the reference mesh's bounding box,
so a value of 0.01 means 1% of the character's size. Rates are fractions in [0, 1].
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import igl
import numpy as np
from scipy.spatial import cKDTree

from ..arrays import normalized_rows, referenced
from ..features.sdf import inside_mesh
from ..rig import BAD_BONE_OUTSIDE, BONE_OUT_SAMPLES, Skeleton, segment_samples

#: Bone sampling step of CD-B2B, as a fraction of ``scale``.
BONE_SAMPLE_STEP = 0.005
#: Tolerance of MR and IoU: this fraction of the local shape diameter at the reference joint.
TOLERANCE_FRACTION = 0.5
#: Rays around the bone axis for the local shape diameter (7 opposite pairs).
DIAMETER_RAYS = 14
#: A predicted bone is a detour when the reference tree joins its ends by a path longer than
#: DETOUR_FACTOR × its length + DETOUR_SLACK × scale.
DETOUR_FACTOR = 2.0
DETOUR_SLACK = 0.05
#: A joint projects onto every reference bone within this × scale of its nearest one (one
#: voxel at 48³): inside one body part the nearest of two nearly parallel bones (chest->neck and
#: chest->shoulder, a spine and a belly helper) is a coin toss, and the path between the two
#: picks is not the bone's detour.
DETOUR_AMBIGUITY = 0.025
WORST = {"cd_j2j": 0.5, "cd_j2b": 0.5, "cd_b2b": 0.5, "mr_pred": 0.0, "mr_ref": 0.0, "iou": 0.0, "prec": 0.0, "rec": 0.0,
         "bone_out": 1.0, "bad_bones": 1.0, "detour": 1.0}
METRICS = tuple(WORST)


def segments(skel: Skeleton) -> tuple[np.ndarray, np.ndarray]:
    """(S,3) start and end points of the bones; a lone joint is one zero-length segment."""
    if len(skel) == 1:
        return skel.positions[:1], skel.positions[:1]
    b = skel.bones
    return skel.positions[b[:, 0]], skel.positions[b[:, 1]]


def _closest_on_segments(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(P,S) parameter t in [0, 1] of the closest point of each segment a→b to each point, and
    (P,S) the distance to it."""
    ab = b - a
    denom = np.maximum(np.einsum("sd,sd->s", ab, ab), 1e-300)
    t = np.clip(np.einsum("psd,sd->ps", points[:, None, :] - a[None], ab) / denom, 0.0, 1.0)
    return t, np.linalg.norm(a[None] + t[..., None] * ab[None] - points[:, None, :], axis=-1)


def point_segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(P,) distance from each of (P,3) points to the nearest of the (S,3)-(S,3) segments a→b."""
    return _closest_on_segments(points, a, b)[1].min(axis=1)


def chamfer(x: np.ndarray, y: np.ndarray) -> float:
    """Symmetric Chamfer distance of point sets (P,3), (Q,3): half the sum of the two
    directional mean nearest-neighbour distances."""
    return 0.5 * (cKDTree(y).query(x)[0].mean() + cKDTree(x).query(y)[0].mean())


def cd_j2j(pred: Skeleton, ref: Skeleton, scale: float = 1.0) -> float:
    """CD-J2J: Chamfer distance between the two joint sets, / scale."""
    return chamfer(pred.positions, ref.positions) / scale


def cd_j2b(pred: Skeleton, ref: Skeleton, scale: float = 1.0) -> float:
    """CD-J2B: mean distance of predicted joints to the nearest reference bone and of reference
    joints to the nearest predicted bone, the two means averaged, / scale."""
    d_pred = point_segment_distance(pred.positions, *segments(ref)).mean()
    d_ref = point_segment_distance(ref.positions, *segments(pred)).mean()
    return 0.5 * (d_pred + d_ref) / scale


def sample_bones(skel: Skeleton, step: float) -> np.ndarray:
    """(P,3) points every ``step`` along every bone, both joints included."""
    a, b = segments(skel)
    length = np.linalg.norm(b - a, axis=1)
    n = np.maximum(np.ceil(length / step).astype(int), 1)
    t = np.concatenate([np.linspace(0.0, 1.0, k + 1) for k in n])
    seg = np.repeat(np.arange(len(a)), n + 1)
    return a[seg] + t[:, None] * (b - a)[seg]


def cd_b2b(pred: Skeleton, ref: Skeleton, scale: float = 1.0) -> float:
    """CD-B2B: Chamfer distance between the bones sampled every 0.005 × scale (joints included), / scale."""
    step = BONE_SAMPLE_STEP * scale
    return chamfer(sample_bones(pred, step), sample_bones(ref, step)) / scale


def bone_directions(skel: Skeleton) -> np.ndarray:
    """(J,3) unit direction of each joint's bone: to its parent, for the root to its first child
    (a lone joint: +y)."""
    d = np.zeros_like(skel.positions)
    has_parent = skel.parents >= 0
    d[has_parent] = skel.positions[skel.parents[has_parent]] - skel.positions[has_parent]
    kids = skel.children(skel.root)
    if len(kids):
        d[skel.root] = skel.positions[kids[0]] - skel.positions[skel.root]
    length = np.linalg.norm(d, axis=1, keepdims=True)
    return np.where(length > 1e-12, d / np.maximum(length, 1e-300), [[0.0, 1.0, 0.0]])


def local_shape_diameter(points: np.ndarray, axes: np.ndarray, vertices: np.ndarray, faces: np.ndarray,
                         n_rays: int = DIAMETER_RAYS) -> np.ndarray:
    """(P,) local shape diameter of the mesh at (P,3) interior points around (P,3) unit axes.

    ``n_rays`` rays leave each point perpendicular to its axis; the diameter is the mean over
    opposite pairs that both hit of the sum of the two first-hit distances. A point outside the
    mesh (:func:`inside_mesh` false), or one where no pair hits, gets twice its distance to the surface.
    """
    from ..features.diameter import first_hits, ray_scene
    from ..features.surface import local_frames

    points = np.asarray(points, dtype=np.float64)
    t1, t2 = local_frames(axes)
    ang = np.arange(n_rays) * 2 * np.pi / n_rays
    dirs = np.cos(ang)[None, :, None] * t1[:, None] + np.sin(ang)[None, :, None] * t2[:, None]
    scene = ray_scene(vertices, faces)
    hits = first_hits(scene, np.repeat(points, n_rays, axis=0), dirs.reshape(-1, 3)).reshape(len(points), n_rays)
    half = n_rays // 2
    pair = hits[:, :half] + hits[:, half:2 * half]
    ok = np.isfinite(pair)
    diam = np.where(ok.any(axis=1), np.where(ok, pair, 0).sum(axis=1) / np.maximum(ok.sum(axis=1), 1), np.nan)
    inside = inside_mesh(points, vertices, faces)
    fallback = ~inside | ~np.isfinite(diam)
    if fallback.any():
        sq, _, _ = igl.point_mesh_squared_distance(points[fallback], np.ascontiguousarray(vertices, np.float64),
                                                    np.ascontiguousarray(faces, np.int64))
        diam[fallback] = 2.0 * np.sqrt(sq)
    return diam


def joint_tolerances(ref: Skeleton, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(J,) matching tolerance of each reference joint: 0.5 × its local shape diameter."""
    return TOLERANCE_FRACTION * local_shape_diameter(ref.positions, bone_directions(ref), vertices, faces)


def match_rates(pred: np.ndarray, ref: np.ndarray, tolerance: np.ndarray) -> tuple[float, float]:
    """(MR-pred, MR-ref) for (P,3) predicted and (R,3) reference joints with (R,) tolerances.

    MR-pred: fraction of predicted joints within the tolerance of their nearest reference joint.
    MR-ref: fraction of reference joints within their own tolerance of the nearest predicted joint.
    """
    d_pred, nearest_ref = cKDTree(ref).query(pred)
    d_ref, _ = cKDTree(pred).query(ref)
    return float(np.mean(d_pred <= tolerance[nearest_ref])), float(np.mean(d_ref <= tolerance))


def hungarian_match(pred: np.ndarray, ref: np.ndarray, tolerance: np.ndarray) -> tuple[int, float, float, float]:
    """One-to-one matching of (P,3) predicted to (R,3) reference joints minimizing the total
    distance (Hungarian); a pair is matched when its distance is below the reference joint's
    tolerance. Returns (matched, precision = m/P, recall = m/R, IoU = 2m/(P+R))."""
    # here, not at the top: scipy.optimize is 0.17 s of import that skinning (which imports this
    # module for sample_bones) and every predict would pay
    from scipy.optimize import linear_sum_assignment

    d = np.linalg.norm(pred[:, None] - ref[None], axis=-1)
    rows, cols = linear_sum_assignment(d)
    m = int(np.sum(d[rows, cols] < tolerance[cols]))
    return m, m / len(pred), m / len(ref), 2.0 * m / (len(pred) + len(ref))


def bones_outside(skel: Skeleton, vertices: np.ndarray, faces: np.ndarray,
                  samples: int = BONE_OUT_SAMPLES) -> tuple[float, float]:
    """(bone_out, bad_bones) of a rig in its mesh's frame, from :func:`bone_outside_fractions`.

    bone_out: the outside share of the total bone length (each bone's outside fraction weighted
    by its length); bad_bones: the share of bones with more than BAD_BONE_OUTSIDE of their samples
    outside. A rig without bones scores (0, 0).
    """
    if len(skel) < 2:
        return 0.0, 0.0
    frac = bone_outside_fractions(skel, vertices, faces, samples)
    a, b = segments(skel)
    length = np.linalg.norm(b - a, axis=1)
    bone_out = float((frac * length).sum() / length.sum()) if length.sum() > 0 else float(frac.mean())
    return bone_out, float(np.mean(frac > BAD_BONE_OUTSIDE))


def bone_outside_fractions(skel: Skeleton, vertices: np.ndarray, faces: np.ndarray,
                           samples: int = BONE_OUT_SAMPLES) -> np.ndarray:
    """(B,) over ``skel.bones``: the share of each bone's ``samples`` evenly spaced points (joints
    included) outside the mesh (:func:`inside_mesh` false)."""
    if len(skel) < 2:
        return np.zeros(0)
    pts = segment_samples(*segments(skel), samples)
    return (~inside_mesh(pts.reshape(-1, 3), vertices, faces).reshape(len(pts), samples)).mean(axis=1)


def nearest_on_bones(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For (P,3) points and (S,3)-(S,3) segments: (P,) index of the nearest segment and (P,)
    parameter t in [0, 1] of the closest point on it."""
    t, d = _closest_on_segments(points, a, b)
    s = np.argmin(d, axis=1)
    return s, t[np.arange(len(points)), s]


def tree_distances(skel: Skeleton) -> np.ndarray:
    """(J,J) distance between joints along the bones of the tree."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import shortest_path

    b = skel.bones
    length = np.linalg.norm(skel.positions[b[:, 0]] - skel.positions[b[:, 1]], axis=1)
    # a zero-length bone must still connect: csgraph drops explicit zeros
    g = coo_matrix((np.maximum(length, 1e-12), (b[:, 0], b[:, 1])), shape=(len(skel),) * 2)
    return shortest_path(g.tocsr(), directed=False)


def detour_rate(pred: Skeleton, ref: Skeleton, scale: float = 1.0, ambiguity: float = DETOUR_AMBIGUITY) -> float:
    """``detour``: the share of predicted bones that are detours (:func:`detour_bones`); 0 when
    either rig has no bones."""
    flags = detour_bones(pred, ref, scale, ambiguity)
    return float(flags.mean()) if len(flags) else 0.0


def detour_bones(pred: Skeleton, ref: Skeleton, scale: float = 1.0, ambiguity: float = DETOUR_AMBIGUITY) -> np.ndarray:
    """(B,) bool over ``pred.bones``: the bones whose :func:`reference_paths` is longer than their
    :func:`detour_limit` (a foot-to-foot or hand-to-hip bone)."""
    length = np.linalg.norm(pred.positions[pred.bones[:, 0]] - pred.positions[pred.bones[:, 1]], axis=1)
    return reference_paths(pred, ref, scale, ambiguity) > detour_limit(length, scale)


def detour_limit(length: np.ndarray, scale: float = 1.0) -> np.ndarray:
    """The longest reference path a bone of ``length`` may stand for: DETOUR_FACTOR × its length +
    DETOUR_SLACK × scale."""
    return DETOUR_FACTOR * np.asarray(length) + DETOUR_SLACK * scale


def reference_paths(pred: Skeleton, ref: Skeleton, scale: float = 1.0,
                    ambiguity: float = DETOUR_AMBIGUITY) -> np.ndarray:
    """(B,) over ``pred.bones``: the length of the path along the reference tree between the
    projections of each bone's two joints onto their nearest reference bones. A joint may project
    onto any reference bone within ``ambiguity`` × scale of its nearest one; the shortest of those
    paths counts (``ambiguity`` 0: the nearest only). 0 where the reference has no bones."""
    if len(pred) < 2 or len(ref) < 2:
        return np.zeros(len(pred.bones))
    ra, rb = segments(ref)
    t, dist = _closest_on_segments(pred.positions, ra, rb)  # (P,S)
    near = dist <= dist.min(axis=1, keepdims=True) + ambiguity * scale  # (P,S) the candidate projections
    L = np.linalg.norm(rb - ra, axis=1)
    off = np.stack([t * L, (1.0 - t) * L], axis=-1)  # (P,S,2) along each bone to its parent and child joint
    ends = ref.bones
    D = tree_distances(ref)[ends[:, None, :, None], ends[None, :, None, :]]  # (S,S,2,2) between bone ends
    S = len(ends)
    path = np.empty(len(pred.bones))
    for k in range(0, len(path), 32):  # (32,S,S,2,2) at a time: bounded memory on big rigs
        i, j = pred.bones[k:k + 32, 0], pred.bones[k:k + 32, 1]
        # through the ends of the two bones: min over the four combinations (exact on a tree)
        via = (off[i][:, :, None, :, None] + D[None] + off[j][:, None, :, None, :]).min(axis=(3, 4))
        via[:, np.arange(S), np.arange(S)] = np.abs(t[i] - t[j]) * L  # both on one bone: along it
        via[~(near[i][:, :, None] & near[j][:, None, :])] = np.inf
        path[k:k + 32] = via.min(axis=(1, 2))
    return path


@dataclass
class RigScore:
    """All metrics of one predicted rig against its reference (distances / scale)."""

    cd_j2j: float
    cd_j2b: float
    cd_b2b: float
    mr_pred: float
    mr_ref: float
    iou: float
    prec: float
    rec: float
    bone_out: float
    bad_bones: float
    detour: float

    def to_dict(self) -> dict:
        return {k: float(v) for k, v in asdict(self).items()}

    @classmethod
    def worst(cls) -> "RigScore":
        return cls(**WORST)


def model_scale(vertices: np.ndarray, faces: np.ndarray) -> float:
    """The longest bounding-box side of the mesh's used vertices: what distances are divided by."""
    return float(np.ptp(np.asarray(vertices)[np.unique(faces)], axis=0).max())


def score_rig(pred: Skeleton, ref: Skeleton, ref_vertices: np.ndarray, ref_faces: np.ndarray,
              tolerance: np.ndarray | None = None) -> RigScore:
    """Score ``pred`` against ``ref``, both in the reference mesh's frame. ``tolerance`` (R,)
    may be passed to reuse :func:`joint_tolerances` across predictions of the same model."""
    v = np.asarray(ref_vertices, dtype=np.float64)
    scale = model_scale(v, ref_faces)
    tol = joint_tolerances(ref, v, ref_faces) if tolerance is None else tolerance
    mr_pred, mr_ref = match_rates(pred.positions, ref.positions, tol)
    _, prec, rec, iou = hungarian_match(pred.positions, ref.positions, tol)
    bone_out, bad_bones = bones_outside(pred, v, ref_faces)
    return RigScore(cd_j2j(pred, ref, scale), cd_j2b(pred, ref, scale), cd_b2b(pred, ref, scale),
                    mr_pred, mr_ref, iou, prec, rec, bone_out, bad_bones, detour_rate(pred, ref, scale))


# ---- skin weights: the reference skeleton as input, so only the weights differ ----

#: An influence counts when its weight exceeds this (precision and recall of influences).
INFLUENCE_WEIGHT = 0.01
#: Random poses of the deformation error and the stretch share: every joint turned about a random
#: axis by up to this many degrees, ``SKIN_POSES`` of them from ``SKIN_POSE_SEED``.
SKIN_POSE_DEGREES = 30.0
SKIN_POSES = 10
SKIN_POSE_SEED = 0
#: An edge is stretched when a pose makes it longer than this many times its rest length.
STRETCH_FACTOR = 2.0
#: Bleed: weight above BLEED_WEIGHT on a joint BLEED_HOPS or more tree hops from every joint
#: the reference weights the vertex to.
BLEED_WEIGHT = 0.1
BLEED_HOPS = 3
#: Limb bleed: a vertex the reference puts mostly on an arm (> 0.5) with more than HAND_LEG
#: weight on a leg; a vertex with no reference arm weight (< 0.05, i.e. not the armpit's blend)
#: with more than TORSO_ARM weight on an arm.
HAND_LEG = 0.1
TORSO_ARM = 0.2
SKIN_METRICS = ("skin_prec", "skin_rec", "skin_l1", "deform_mean", "deform_max", "stretch", "bleed",
                "hand_leg", "torso_arm", "unweighted", "influences", "top_weight")
SKIN_WORST = {"skin_prec": 0.0, "skin_rec": 0.0, "skin_l1": 2.0, "deform_mean": 1.0, "deform_max": 1.0, "stretch": 1.0,
              "bleed": 1.0, "hand_leg": 1.0, "torso_arm": 1.0, "unweighted": 1.0, "influences": 0.0, "top_weight": 0.0}


def tree_hops(skel: Skeleton) -> np.ndarray:
    """(J,J) number of bones between every two joints."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import shortest_path

    b = skel.bones
    g = coo_matrix((np.ones(len(b)), (b[:, 0], b[:, 1])), shape=(len(skel),) * 2)
    return shortest_path(g.tocsr(), directed=False, unweighted=True)


def _rows(weights, n_vertices: int) -> np.ndarray:
    """(V,J) dense weights normalized per row (rows without weight stay zero)."""
    return normalized_rows(np.asarray(weights.todense() if hasattr(weights, "todense") else weights,
                                      dtype=np.float64)[:n_vertices])


def rest_edges(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(E,2) the mesh's unique edges of non-zero length and (E,) their lengths."""
    f = np.asarray(faces, dtype=np.int64)
    e = np.unique(np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1), axis=0)
    rest = np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1)
    return e[rest > 0], rest[rest > 0]


def edge_stretch(vertices: np.ndarray, faces: np.ndarray, posed: np.ndarray, factor: float = STRETCH_FACTOR,
                 edges: tuple[np.ndarray, np.ndarray] | None = None) -> float:
    """Share of the mesh's edges (of non-zero rest length) that (P,V,3) ``posed`` copies make
    longer than ``factor`` × their rest length, over all poses together. ``edges``: the mesh's
    :func:`rest_edges`, when the caller has them."""
    e, rest = rest_edges(vertices, faces) if edges is None else edges
    if not len(e):
        return 0.0
    now = np.linalg.norm(posed[:, e[:, 0]] - posed[:, e[:, 1]], axis=-1)
    return float(np.mean(now > factor * rest))


def random_pose_transforms(skel: Skeleton, n_poses: int = SKIN_POSES, degrees: float = SKIN_POSE_DEGREES,
                           seed: int = SKIN_POSE_SEED) -> np.ndarray:
    """(P,J,4,4) world transforms of the skinning metrics' fixed random poses."""
    from ..skin.pose import forward_kinematics, random_local_rotations

    R = random_local_rotations(len(skel), n_poses, degrees, seed)
    return forward_kinematics(skel, R)


def own_stretch(skel: Skeleton, vertices: np.ndarray, faces: np.ndarray) -> float:
    """:func:`edge_stretch` of a rig's own weights (``skel.weights``, e.g. a prediction's, with no
    reference to compare) under the skinning metrics' random poses."""
    from ..skin.pose import linear_blend

    v = np.asarray(vertices, dtype=np.float64)
    return edge_stretch(v, faces, linear_blend(v, skel.weights, random_pose_transforms(skel), fallback=skel.root))


def limb_joints(skel: Skeleton) -> tuple[np.ndarray, np.ndarray]:
    """(J,) bool masks of the arm and leg joints of a rig: the subtrees of its upper arms and
    upper legs where its names give all four (:func:`volskel.skeleton.aliases.profile_joints`:
    an artist's rig in any pose), else by :func:`volskel.skeleton.naming.label_joints` in the
    canonical frame (+y up, +x the character's left) with the joints' mirror pairs; all False
    where neither finds arms and legs. The arm starts at the upper arm: a clavicle (by name, or
    the first joint of an arm of four or more) is the torso's, as artists weight it."""
    from ..data.augment import mirror_pairs
    from ..skeleton.aliases import profile_joints
    from ..skeleton.naming import label_joints

    roles = profile_joints(skel.names, skel.parents)
    limbs = ("LeftUpperArm", "RightUpperArm", "LeftUpperLeg", "RightUpperLeg")
    if all(r in roles for r in limbs):
        masks = []
        for pair in (limbs[:2], limbs[2:]):
            mask = np.zeros(len(skel), dtype=bool)
            mask[[roles[r] for r in pair]] = True
            for j in skel.depth_first():  # parents come first
                mask[j] |= skel.parents[j] >= 0 and mask[skel.parents[j]]
            masks.append(mask)
        return masks[0], masks[1]
    p = skel.positions
    mid = 0.5 * (p[:, 0].min() + p[:, 0].max())
    mirror = mirror_pairs(skel.with_positions(p - [mid, 0.0, 0.0]), tolerance=0.03)  # across the rig's middle
    parts = label_joints(p, skel.parents, p[:, 0] - mid, mirror)
    label = np.asarray(parts.label)
    arm = label == "arm"
    for first, _, members in parts.limbs:  # a clavicle (an arm of 4+ joints' first) belongs to the torso
        if label[first] == "arm" and len(members) >= 4:
            arm[first] = False
    return arm, label == "leg"


def skin_scores(weights, ref_weights, skel: Skeleton, vertices: np.ndarray, faces: np.ndarray,
                transforms: np.ndarray | None = None) -> dict:
    """Skin weights against the reference's on one skeleton: (V,J) ``weights`` (a method's, sparse
    or dense; an all-zero row is an unweighted vertex) and ``ref_weights`` (the artist's), the
    skeleton in the mesh's frame, (V,3) vertices and (F,3) faces. Every figure is over the vertices
    on faces: a loose vertex (a body model's helper point) is never drawn and nothing stretches it.

    Returns {skin_prec, skin_rec (influences above INFLUENCE_WEIGHT, per vertex, averaged over
    weighted vertices), skin_l1 (mean per-vertex L1 of the weight rows, 0..2), deform_mean,
    deform_max (vertex distance between the two skinnings under the fixed random poses, / the
    longest bbox side), stretch and stretch_ref (edges stretched > 2x under those poses, by the
    method's and by the reference weights), bleed, hand_leg, torso_arm (shares of vertices, see
    the constants; hand_leg and torso_arm None on a rig without arms and legs), unweighted (share
    of vertices), influences (mean count), top_weight (mean largest weight)}."""
    from ..skin.pose import linear_blend

    v = np.asarray(vertices, dtype=np.float64)
    W, R = _rows(weights, len(v)), _rows(ref_weights, len(v))
    used, on_faces = referenced(faces, len(v), return_inverse=True)
    if 0 < len(used) < len(v):  # a loose vertex (on no face: a body model's helper point) is never seen
        v, W, R, faces = v[used], W[used], R[used], on_faces
    V = len(v)
    scale = max(model_scale(v, faces), 1e-300)
    on, ref_on = W > INFLUENCE_WEIGHT, R > INFLUENCE_WEIGHT
    both = (on & ref_on).sum(axis=1)
    weighted, ref_weighted = on.any(axis=1), ref_on.any(axis=1)
    prec = float(np.mean(both[weighted] / on[weighted].sum(axis=1))) if weighted.any() else 0.0
    rec = float(np.mean(both[ref_weighted] / ref_on[ref_weighted].sum(axis=1))) if ref_weighted.any() else 0.0
    G = random_pose_transforms(skel) if transforms is None else transforms
    posed = linear_blend(v, W, G, fallback=skel.root)
    posed_ref = linear_blend(v, R, G, fallback=skel.root)
    gap = np.linalg.norm(posed - posed_ref, axis=-1) / scale
    edges = rest_edges(v, faces)
    hops = tree_hops(skel)
    # hops from each vertex's nearest reference influence to every joint: min over its influences
    near = np.full((V, len(skel)), np.inf)
    rows, cols = np.nonzero(ref_on)
    np.minimum.at(near, rows, hops[cols])
    bleed = ((W > BLEED_WEIGHT) & (near >= BLEED_HOPS)).any(axis=1) & ref_weighted
    arm, leg = limb_joints(skel)
    hand_leg = torso_arm = None
    if arm.any() and leg.any():
        ref_arm = R[:, arm].sum(axis=1)
        hand_leg = float(np.mean((ref_arm > 0.5) & (W[:, leg].sum(axis=1) > HAND_LEG)))
        torso_arm = float(np.mean((ref_arm < 0.05) & ref_weighted & (W[:, arm].sum(axis=1) > TORSO_ARM)))
    return {"skin_prec": prec, "skin_rec": rec, "skin_l1": float(np.abs(W - R).sum(axis=1).mean()),
            "deform_mean": float(gap.mean()), "deform_max": float(gap.max()),
            "stretch": edge_stretch(v, faces, posed, edges=edges), "stretch_ref": edge_stretch(v, faces, posed_ref, edges=edges),
            "bleed": float(bleed.mean()), "hand_leg": hand_leg, "torso_arm": torso_arm,
            "unweighted": float(np.mean(~W.any(axis=1))), "influences": float(on.sum(axis=1).mean()),
            "top_weight": float(W.max(axis=1).mean())}


# ----------------------------------------------------------------------------- retargeting
#: The hinge joints whose angle a retargeted motion must keep: (joint, the joint above, below).
HINGES = tuple((f"{s}Lower{p}", f"{s}Upper{p}", f"{s}{end}") for s in ("Left", "Right")
               for p, end in (("Arm", "Hand"), ("Leg", "Foot")))


def hinge_angles(positions: np.ndarray, joints: dict[str, int]) -> np.ndarray:
    """(F,4) degrees at the elbows and knees (:data:`HINGES`) of (F,J,3) joint positions; 180 is
    a straight limb. ``joints``: {profile joint: index}."""
    def at(role):
        return positions[:, joints[role]]

    out = []
    for mid, above, below in HINGES:
        u, w = at(above) - at(mid), at(below) - at(mid)
        cos = (u * w).sum(-1) / np.maximum(np.linalg.norm(u, axis=-1) * np.linalg.norm(w, axis=-1), 1e-300)
        out.append(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
    return np.stack(out, axis=1)


def stance_runs(feet: np.ndarray, frame_time: float, leg: float) -> list[np.ndarray]:
    """Frame index runs (2+ frames) in which a foot of (F,3) positions stays put (see
    :func:`volskel.motion.retarget.stance`)."""
    from ..motion.retarget import stance

    still = stance(feet, frame_time, leg)
    runs, start = [], None
    for f, s in enumerate(still):  # F booleans: a loop over frames, not over vertices
        if s and start is None:
            start = f
        elif not s and start is not None:
            runs.append(np.arange(start, f + 1))
            start = None
    return runs


def retarget_scores(source, target: Skeleton, animation, vertices: np.ndarray | None = None,
                    faces: np.ndarray | None = None) -> dict:
    """How faithfully ``animation`` (:class:`volskel.rig.Animation`, a retargeting of the
    :class:`volskel.io.bvh.BVHMotion` ``source`` onto ``target``) plays the source.

    Returns {hinge_error (the largest per-frame difference of an elbow or knee angle, degrees),
    foot_slide (the largest horizontal drift of a target foot while the source's foot is in
    stance, in target leg lengths), stretch (share of edges stretched > 2x over all frames, by
    the target's skin weights; None without a skinned mesh)}."""
    from ..motion.retarget import character_axes, humanoid_joints, leg_length
    from ..skin.pose import forward_kinematics, linear_blend, posed_joints

    t_joints, s_joints = humanoid_joints(target), humanoid_joints(source.skeleton, "motion")
    G = forward_kinematics(target, animation.local_rotations, animation.root_translation)
    P_t = posed_joints(target, G)
    P_s = source.joint_positions()
    hinge = float(np.abs(hinge_angles(P_t, t_joints) - hinge_angles(P_s, s_joints)).max())
    up = character_axes(target.positions, t_joints)[1]
    leg_t, leg_s = leg_length(target.positions, t_joints), leg_length(source.skeleton.positions, s_joints)
    slide = 0.0
    for side in ("Left", "Right"):
        foot_t = P_t[:, t_joints[f"{side}Foot"]]
        for run in stance_runs(P_s[:, s_joints[f"{side}Foot"]], animation.frame_time, leg_s):
            drift = foot_t[run] - foot_t[run[0]]
            drift -= np.outer(drift @ up, up)
            slide = max(slide, float(np.linalg.norm(drift, axis=1).max()) / leg_t)
    stretch = None
    if vertices is not None and target.weights is not None:
        posed = linear_blend(vertices, target.weights[: len(vertices)], G, fallback=target.root)
        stretch = edge_stretch(np.asarray(vertices, dtype=np.float64), faces, posed)
    return {"hinge_error": hinge, "foot_slide": slide, "stretch": stretch}


# ----------------------------------------------------------------------------- humanoid profile
def profile_distances(pred: Skeleton, ref: Skeleton, height: float) -> dict[str, float]:
    """{profile joint: distance from the predicted joint of that name to the reference's joint of
    the same role, / ``height``} for the profile joints (not end markers) both rigs name
    (:func:`volskel.skeleton.aliases.profile_joints` reads the reference's own names)."""
    from ..skeleton.aliases import profile_joints

    mine, theirs = profile_joints(pred.names, pred.parents), profile_joints(ref.names, ref.parents)
    return {role: float(np.linalg.norm(pred.positions[j] - ref.positions[theirs[role]]) / height)
            for role, j in mine.items() if role in theirs and not role.endswith("_end")}
