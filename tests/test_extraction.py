"""Extraction from maps rendered from known skeletons."""

from dataclasses import replace

import numpy as np
import pytest

from conftest import as_mesh
from volskel.data.primitives import SOUP_HUMANOID_JOINTS, soup_humanoid
from volskel.data.targets import bone_map, joint_map
from volskel.features import compute_features, detect_symmetry
from volskel.features.grid import grid_for_bounds
from volskel.rig import Skeleton
from volskel.skeleton import ExtractionSettings, extract_skeleton
from volskel.skeleton.bones import OUTSIDE_COST_PER_VOXEL, edge_cost_matrix, prim_tree, segment_costs, voxel_costs
from volskel.skeleton.nms import soft_nms

GT_SETTINGS = ExtractionSettings(sigma=4.5, threshold=0.1)  # rendered targets are sharper than network maps
GT48 = ExtractionSettings(sigma=8.0, threshold=0.2)  # the same targets (1.5 voxels wide) at 48³


@pytest.fixture(scope="module")
def humanoid():
    m = soup_humanoid()
    feats = compute_features(as_mesh(m), grid=88)
    names = [n for n, _, _ in SOUP_HUMANOID_JOINTS]
    parents = [-1 if p is None else names.index(p) for _, p, _ in SOUP_HUMANOID_JOINTS]
    ref = Skeleton(names, np.array([p for *_, p in SOUP_HUMANOID_JOINTS], float), parents)
    canon = ref.with_positions(feats.normalization.to_canonical(ref.positions))
    return feats, canon


def undirected_edges(skel, mapping=None):
    m = mapping if mapping is not None else np.arange(len(skel))
    return {frozenset((int(m[c]), int(m[p]))) for p, c in skel.bones}


def test_recovers_known_skeleton_within_one_voxel(humanoid):
    feats, ref = humanoid
    jm, bm = joint_map(feats.grid, ref), bone_map(feats.grid, ref)
    plane = detect_symmetry(feats.samples.points)
    got = extract_skeleton(jm, bm, feats.mask, feats.grid, plane, GT_SETTINGS)
    # naming inserts the clavicles this humanoid's tree lacks (between the chest and each upper arm)
    clavicles = [got.index("LeftShoulder"), got.index("RightShoulder")]
    assert all(got.parents[got.children(j)].size == 1 for j in clavicles)
    got = got.without(clavicles)
    assert len(got) == len(ref)
    d = np.linalg.norm(got.positions[:, None] - ref.positions[None], axis=-1) / feats.grid.voxel_size
    match = d.argmin(axis=1)
    assert len(set(match)) == len(ref) and d.min(axis=1).max() < 1.0
    assert undirected_edges(got, match) == undirected_edges(ref)


def test_symmetric_input_gives_a_mirrored_rig(humanoid):
    feats, ref = humanoid
    rng = np.random.default_rng(0)
    jm = joint_map(feats.grid, ref) * rng.uniform(0.8, 1.0, feats.grid.shape)  # noisy, asymmetric maps
    bm = bone_map(feats.grid, ref) * rng.uniform(0.8, 1.0, feats.grid.shape)
    plane = detect_symmetry(feats.samples.points)
    assert plane.symmetric
    got = extract_skeleton(jm, bm, feats.mask, feats.grid, plane, GT_SETTINGS)
    mirrored = plane.reflect(got.positions)
    swaps = (("l_", "r_"), ("r_", "l_"), ("Left", "Right"), ("Right", "Left"))
    for j, name in enumerate(got.names):
        a, b = next(((a, b) for a, b in swaps if name.startswith(a)), ("", ""))
        if a:
            twin = got.names.index(b + name[len(a):])
            np.testing.assert_allclose(mirrored[j], got.positions[twin], atol=1e-9)
        else:
            assert abs(plane.side(got.positions[j:j + 1])[0]) < 1e-9
    assert sum(n.startswith("Left") for n in got.names) == sum(n.startswith("Right") for n in got.names) == 7


def test_a_tree_that_breaks_the_plane_is_extracted_without_it():
    """A character whose legs and torso match their mirror image but whose arms do not (the left
    raised, the right held out sideways: the detector's score passes on a posed character like
    it) is extracted without the plane: mirrored, the raised hand's twin would hang in the air
    beside the head. The same maps of the mirror-symmetric character keep their twins."""
    import trimesh

    from volskel.skeleton.symmetry import is_mirror_image

    def box(lo, hi):
        lo, hi = np.array(lo, float), np.array(hi, float)
        return trimesh.creation.box(extents=hi - lo).apply_translation((lo + hi) / 2)

    legs_torso_head = [box([-0.25, 0.0, -0.1], [-0.05, 0.9, 0.1]), box([0.05, 0.0, -0.1], [0.25, 0.9, 0.1]),
                       box([-0.3, 0.9, -0.12], [0.3, 1.5, 0.12]), box([-0.1, 1.5, -0.1], [0.1, 1.8, 0.1])]
    right_out = box([-1.0, 1.35, -0.06], [-0.3, 1.47, 0.06])
    joints = {"chest": ([0, 1.3, 0], None), "head": ([0, 1.75, 0], "chest"),
              "l_hip": ([0.15, 0.9, 0], "chest"), "l_foot": ([0.15, 0.05, 0], "l_hip"),
              "r_hip": ([-0.15, 0.9, 0], "chest"), "r_foot": ([-0.15, 0.05, 0], "r_hip"),
              "r_arm": ([-0.35, 1.41, 0], "chest"), "r_hand": ([-0.95, 1.41, 0], "r_arm")}
    raised = {"l_arm": ([0.35, 1.41, 0], "chest"), "l_hand": ([0.36, 2.05, 0], "l_arm")}
    mirrored = {"l_arm": ([0.35, 1.41, 0], "chest"), "l_hand": ([0.95, 1.41, 0], "l_arm")}
    for left_arm, rig, symmetric in ((box([0.3, 1.35, -0.06], [0.42, 2.1, 0.06]), raised, False),
                                     (box([0.3, 1.35, -0.06], [1.0, 1.47, 0.06]), mirrored, True)):
        mesh = trimesh.util.concatenate(legs_torso_head + [right_out, left_arm])
        feats = compute_features(as_mesh(mesh), grid=48)
        names = list(joints) + list(rig)
        spec = {**joints, **rig}
        ref = Skeleton(names, feats.normalization.to_canonical(np.array([spec[n][0] for n in names], float)),
                       [-1 if spec[n][1] is None else names.index(spec[n][1]) for n in names])
        plane = detect_symmetry(feats.samples.points)
        assert plane.symmetric == symmetric  # the raised arm fails the detector here; posed game characters pass it
        plane = replace(plane, symmetric=True)
        got = extract_skeleton(joint_map(feats.grid, ref), bone_map(feats.grid, ref), feats.mask, feats.grid, plane,
                               GT48)
        assert len(got) == len(ref)
        d = np.linalg.norm(got.positions[:, None] - ref.positions[None], axis=-1).min(axis=1)
        assert d.max() < 1.5 * feats.grid.voxel_size  # each joint found where it is, none in the air
        assert is_mirror_symmetric(got, plane) == symmetric
        assert is_mirror_image(got.positions, plane, 1e-9) == symmetric  # what the detail stage asks before mirroring


HUMANOID_TRUTH = {"hips": "Hips", "spine": "Spine", "chest": "Chest", "head": "Head", "l_shoulder": "LeftUpperArm",
                  "l_elbow": "LeftLowerArm", "l_hand": "LeftHand", "r_shoulder": "RightUpperArm",
                  "r_elbow": "RightLowerArm", "r_hand": "RightHand", "l_hip": "LeftUpperLeg", "l_knee": "LeftLowerLeg",
                  "l_foot": "LeftFoot", "r_hip": "RightUpperLeg", "r_knee": "RightLowerLeg", "r_foot": "RightFoot"}


def test_a_humanoid_gets_the_humanoid_profile_names_rooted_at_its_hips(humanoid):
    feats, ref = humanoid
    got = extract_skeleton(joint_map(feats.grid, ref), bone_map(feats.grid, ref), feats.mask, feats.grid,
                           detect_symmetry(feats.samples.points), GT_SETTINGS)
    parent = {got.names[c]: got.names[p] for p, c in got.bones}
    # the tree has no clavicles: one is inserted between the chest and each upper arm
    assert parent["LeftUpperArm"] == "LeftShoulder" and parent["LeftShoulder"] == "Chest"
    found = got.without([got.index("LeftShoulder"), got.index("RightShoulder")])
    match = np.linalg.norm(found.positions[:, None] - ref.positions[None], axis=-1).argmin(axis=1)
    assert found.names == [HUMANOID_TRUTH[ref.names[m]] for m in match]
    assert got.names[got.root] == "Hips"
    assert got.positions[got.index("LeftHand"), 0] > 0.3  # the character's left is +x
    assert parent["Spine"] == "Hips" and parent["LeftUpperLeg"] == "Hips"


def test_generic_names_are_readable_unique_and_side_aware(humanoid):
    feats, ref = humanoid
    got = extract_skeleton(joint_map(feats.grid, ref), bone_map(feats.grid, ref), feats.mask, feats.grid,
                           detect_symmetry(feats.samples.points), ExtractionSettings(**{**GT_SETTINGS.__dict__, "names": "generic"}))
    assert len(set(got.names)) == len(got.names)
    assert got.names[got.root] == "root"
    assert {"l_arm_1", "l_arm_2", "l_arm_end", "r_arm_1", "l_leg_1", "r_leg_end", "head"} <= set(got.names), got.names
    assert got.positions[got.index("l_arm_end"), 0] > 0.3  # left is +x
    assert not any("_0" in n for n in got.names)  # no zero padding for importers to rewrite


def test_segment_through_zero_probability_costs_more_than_any_inside_path():
    prob = np.full((20, 20, 20), 0.9)
    mask = np.ones((20, 20, 20), bool)
    prob[10, 5:15, 10] = 0.0  # a dead voxel line
    cost = voxel_costs(prob, mask)
    a, b = np.array([[10.0, 2, 10]]), np.array([[10.0, 18, 10]])
    through = segment_costs(a, b, cost)[0]
    around = segment_costs(np.array([[10.0, 2, 10], [14, 10, 10]]), np.array([[14.0, 10, 10], [10, 18, 10]]), cost).sum()
    assert through > around
    mask[:, :, :] = True
    mask[5, 5, 5] = False
    w, out = edge_cost_matrix(np.array([[5.0, 0, 5], [5.0, 10, 5]]), prob, mask)
    assert out[0, 1] == pytest.approx(1.0)  # one voxel of its length is outside
    assert w[0, 1] >= OUTSIDE_COST_PER_VOXEL


def test_exact_grid_traversal_counts_every_crossed_voxel():
    cost = np.ones((10, 10, 10))
    # along an axis from centre 1 to centre 6: voxels 1..6
    assert segment_costs(np.array([[1.0, 2, 2]]), np.array([[6.0, 2, 2]]), cost)[0] == 6
    # a diagonal in a plane through voxel corners' interiors: each step crosses into 2 new voxels
    c = segment_costs(np.array([[0.0, 0.2, 3]]), np.array([[3.0, 3.2, 3]]), cost)[0]
    assert c == 7


def test_prim_tree_is_the_minimum_spanning_tree():
    from scipy.sparse.csgraph import minimum_spanning_tree

    rng = np.random.default_rng(1)
    w = rng.random((12, 12))
    w = w + w.T
    np.fill_diagonal(w, 0)
    parent = prim_tree(w, root=3)
    assert parent[3] == -1 and (parent >= 0).sum() == 11
    total = sum(w[j, p] for j, p in enumerate(parent) if p >= 0)
    assert total == pytest.approx(minimum_spanning_tree(w).sum())


def test_soft_nms_finds_separated_peaks_subvoxel():
    from volskel.data.targets import _gaussian_of_distance

    g = grid_for_bounds(np.array([[0, 0, 0], [1, 1, 1.0]]), 40)
    pts = np.array([[0.2, 0.2, 0.2], [0.7, 0.3, 0.5], [0.5, 0.8, 0.8]])
    vol = _gaussian_of_distance(g, pts, 1.5)
    got = soft_nms(vol, sigma=3.0, threshold=0.2)
    assert len(got) == 3
    d = np.linalg.norm(g.to_canonical(got)[:, None] - pts[None], axis=-1).min(axis=1) / g.voxel_size
    assert d.max() < 0.5


def test_symmetric_soft_nms_finds_no_midline_joint_between_close_twins():
    """Two mirrored joints 3.8 voxels apart at 48³ (a quadruped's front-leg tops) and a joint on
    the plane, which passes between voxel centres. The twins' maps meet on the plane at 0.45: the
    plain soft-NMS of the half map, which finds one twin only, leaves a midline joint there, and
    a second joint a voxel beside the plane joint."""
    from volskel.data.targets import _gaussian_of_distance
    from volskel.features.symmetry import SymmetryPlane
    from volskel.skeleton.symmetry import symmetric_soft_nms, valley_across_plane

    g = grid_for_bounds(np.array([[0, 0, 0], [1, 1, 1.0]]), 48)
    v, c = g.voxel_size, g.to_canonical(np.array([[24.5, 24.0, 24.0]]))[0]
    plane = SymmetryPlane(np.array([1.0, 0, 0]), float(c[0]), 1.0, True)
    pts = c + v * np.array([[1.9, 0, 0], [-1.9, 0, 0], [0, 0, 10]])  # the twins, a joint on the plane
    vol = _gaussian_of_distance(g, pts, 1.5)
    sigma, snap = 2.5 * 48 / 88, 1.0  # the shipped settings at 48³

    def near(found, p):  # joints within 1.5 voxels of p
        return int(np.sum(np.linalg.norm(g.to_canonical(found) - p, axis=1) < 1.5 * v))

    half = np.where(plane.side(g.centers()).reshape(g.shape) >= -0.75 * v, vol, 0.0)
    old = soft_nms(half, sigma, 0.35)
    assert near(old, c) == 1 and near(old, pts[2]) == 2
    got = symmetric_soft_nms(vol, g, plane, sigma, 0.35, 100, snap)
    assert near(got, c) == 0 and near(got, pts[2]) == 1
    d = np.linalg.norm(g.to_canonical(got)[:, None] - pts[None, [0, 2]], axis=-1).min(axis=0) / v
    assert d.max() < 0.75  # the twin on the searched side and the plane joint are found
    valley = valley_across_plane(vol, g, plane, plane.side(g.centers()).reshape(g.shape), snap * v)
    assert valley[24, 24, 24] and valley[25, 24, 24] and not valley[24, 24, 34] and not valley[26, 24, 24]


def test_euclidean_mst_ablation(humanoid):
    feats, ref = humanoid
    got = extract_skeleton(joint_map(feats.grid, ref), bone_map(feats.grid, ref), feats.mask, feats.grid, None,
                           ExtractionSettings(sigma=4.5, threshold=0.1, mst="euclidean"))
    assert len(got) == len(ref)


def bone_set(skel):
    return {frozenset((int(p), int(c))) for p, c in skel.bones}


def is_mirror_symmetric(skel, plane, atol=1e-6):
    """Every joint has a mirror twin and every bone's mirror image is a bone."""
    twin = plane.reflect(skel.positions)
    d = np.linalg.norm(twin[:, None] - skel.positions[None], axis=-1)
    m = d.argmin(axis=1)
    if d.min(axis=1).max() > atol:
        return False
    return {frozenset((int(m[p]), int(m[c]))) for p, c in skel.bones} == bone_set(skel)


def test_symmetric_tree_is_its_own_mirror_image():
    from volskel.skeleton.bones import symmetric_tree

    rng = np.random.default_rng(4)
    for trial in range(40):
        nc = 4 if trial < 20 else 0  # then no joint on the plane: the root is a side joint
        centre = np.c_[np.zeros(nc), rng.random((nc, 2))]
        left = np.c_[rng.uniform(0.05, 1, 6), rng.random((6, 2))]
        pos = np.concatenate([centre, left, left * [-1, 1, 1]])
        J = len(pos)
        mirror = np.r_[np.arange(nc), np.arange(nc + 6, J), np.arange(nc, nc + 6)]
        noise = rng.random((J, J))
        noise = noise + noise.T + (noise + noise.T)[np.ix_(mirror, mirror)]  # symmetric under the mirror
        w = np.linalg.norm(pos[:, None] - pos[None], axis=-1) + 0.3 * noise
        root = 0 if nc else nc + 6 + int(rng.integers(6))  # a right-side root without plane joints
        parents = symmetric_tree(w, root, mirror, pos[:, 0])
        assert (parents < 0).sum() == 1 and parents[root] == -1
        bones = {frozenset((j, int(p))) for j, p in enumerate(parents) if p >= 0}
        assert {frozenset((int(mirror[a]), int(mirror[b]))) for a, b in map(tuple, bones)} == bones
        assert len(bones) == J - 1
        # connected: every joint reaches the root
        for j in range(J):
            k, steps = j, 0
            while parents[k] >= 0 and steps < 20:
                k, steps = parents[k], steps + 1
            assert k == root


def two_legs(gap_voxels: float, grid: int = 48):
    """A pelvis block on two vertical legs whose inner surfaces are ``gap_voxels`` apart at
    ``grid``³, with its reference skeleton (canonical frame = this frame: height 1, centred)."""
    import trimesh

    r = 0.06
    height = 1.0
    voxel = height / (grid - 8)
    half = r + 0.5 * gap_voxels * voxel  # leg axis at +-half
    parts = [trimesh.creation.box(extents=[2 * half + 2 * r, 0.2, 2 * r]).apply_translation([0, 0.9, 0])]
    for x in (-half, half):
        parts.append(trimesh.creation.cylinder(radius=r, height=0.8, sections=48).apply_transform(
            trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0])).apply_translation([x, 0.4, 0]))
    mesh = trimesh.util.concatenate(parts)
    names = ["hips", "l_hip", "l_knee", "l_foot", "r_hip", "r_knee", "r_foot"]
    pos = [[0, 0.9, 0], [half, 0.82, 0], [half, 0.45, 0], [half, 0.05, 0], [-half, 0.82, 0], [-half, 0.45, 0],
           [-half, 0.05, 0]]
    return mesh, Skeleton(names, pos, [-1, 0, 1, 2, 0, 4, 5])


def test_bone_across_touching_legs_costs_more_than_any_inside_path():
    from volskel.pipeline import shape_query

    mesh, ref = two_legs(gap_voxels=0.4)
    feats = compute_features(as_mesh(mesh), grid=48)
    canon = ref.with_positions(feats.normalization.to_canonical(ref.positions))
    vox = feats.grid.to_voxel(canon.positions)
    knees = vox[[2, 5]]
    mid = feats.grid.voxel_index(canon.positions[[2]] * [0, 1, 1])[0]
    assert feats.mask[tuple(mid)]  # the grid sees the gap between the knees as solid
    bm = bone_map(feats.grid, canon)
    w, out = edge_cost_matrix(vox, bm, feats.mask, feats.surface, shape_query(feats).inside, feats.grid.to_canonical)
    assert out[2, 5] > 0.2  # the mesh does not: the knee-to-knee bone is partly in the air
    inside_tree = sum(w[j, p] for j, p in enumerate(ref.parents) if p >= 0)
    assert w[2, 5] > inside_tree
    _, mask_only = edge_cost_matrix(vox, bm, feats.mask)
    assert mask_only[2, 5] == 0.0
    # and the extracted rig has no left-right bone
    plane = detect_symmetry(feats.samples.points)
    got = extract_skeleton(joint_map(feats.grid, canon), bm, feats.mask, feats.grid, plane, GT48,
                           shape_query(feats), feats.surface)
    side = plane.side(got.positions)
    side = np.where(np.abs(side) < 1e-6, 0.0, np.sign(side))
    assert (side > 0).sum() == (side < 0).sum() == 3
    assert all(side[p] * side[c] >= 0 for p, c in got.bones)


def test_separate_part_hangs_on_by_the_least_length_outside():
    import trimesh

    from volskel.pipeline import shape_query

    body = trimesh.creation.capsule(height=0.6, radius=0.12).apply_transform(
        trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0])).apply_translation([0, 0.45, 0])
    hat = trimesh.creation.icosphere(3, radius=0.08).apply_translation([0.05, 1.0, 0])
    mesh = trimesh.util.concatenate([body, hat])
    ref = Skeleton(["root", "chest", "head", "hat"], [[0, 0.2, 0], [0, 0.45, 0], [0, 0.72, 0], [0.05, 1.0, 0]],
                   [-1, 0, 1, 2])
    feats = compute_features(as_mesh(mesh), grid=48)
    canon = ref.with_positions(feats.normalization.to_canonical(ref.positions))
    got = extract_skeleton(joint_map(feats.grid, canon), bone_map(feats.grid, canon), feats.mask, feats.grid, None,
                           GT48, shape_query(feats), feats.surface)
    assert len(got) == 4 and (got.parents < 0).sum() == 1
    hat_j = int(np.argmax(got.positions[:, 1]))
    head_j = int(np.argsort(got.positions[:, 1])[-2])
    assert got.parents[hat_j] == head_j


def test_symmetric_synthetic_characters_get_symmetric_trees():
    from volskel.data.synth.generate import generate_character
    from volskel.pipeline import shape_query

    done = 0
    for index in range(40):
        v, f, skel, meta = generate_character(index, seed=7)
        if meta["asymmetric_pose"]:
            continue
        import trimesh

        feats = compute_features(as_mesh(trimesh.Trimesh(v, f, process=False)), grid=48)
        plane = detect_symmetry(feats.samples.points)
        if not plane.symmetric:
            continue
        canon = skel.with_positions(feats.normalization.to_canonical(skel.positions))
        got = extract_skeleton(joint_map(feats.grid, canon), bone_map(feats.grid, canon), feats.mask, feats.grid,
                               plane, GT48, shape_query(feats), feats.surface)
        assert is_mirror_symmetric(got, plane), (index, meta["body_plan"])
        done += 1
        if done == 4:
            break
    assert done == 4


def test_centring_moves_an_off_axis_joint_onto_the_axis_but_not_a_leaf_along_it():
    import trimesh

    from volskel.skeleton.refine import centre_joints
    from volskel.skeleton.shape import ShapeQuery

    cyl = trimesh.creation.cylinder(radius=0.1, height=1.0, sections=64)  # along z, z in [-0.5, 0.5]
    shape = ShapeQuery(cyl.vertices, cyl.faces)
    pos = np.array([[0.0, 0.0, -0.4], [0.03, -0.02, 0.0], [0.02, 0.0, 0.3]])
    got = centre_joints(pos, np.array([-1, 0, 1]), shape, max_shift=0.05, iterations=3)
    np.testing.assert_allclose(got[1, :2], 0.0, atol=2e-3)  # the middle joint is centred
    assert got[1, 2] == pytest.approx(0.0, abs=2e-3)  # along its bone it stays
    # the leaf is centred across its bone, never moved along it: it stays at the end of its part
    bone = (pos[2] - pos[1]) / np.linalg.norm(pos[2] - pos[1])
    assert abs((got[2] - pos[2]) @ bone) < 1e-9
    assert np.linalg.norm(got[2, :2]) < 0.1 * np.linalg.norm(pos[2, :2])
    # allowed to stay half-way off centre: a joint at 30% of the radius is left alone
    same = centre_joints(np.array([[0, 0, -0.4], [0.03, 0, 0], [0, 0, 0.3]]), np.array([-1, 0, 1]), shape, 0.05,
                         off_centre=0.5)
    assert same[1, 0] == pytest.approx(0.03, abs=1e-6)


def test_closest_surface_point_is_libigls_within_reach_and_inf_beyond():
    import igl
    import trimesh

    from volskel.skeleton.shape import ShapeQuery

    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.5)
    shape = ShapeQuery(ball.vertices, ball.faces)
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(40, 3))
    pts *= (rng.uniform(0.3, 0.7, 40) / np.linalg.norm(pts, axis=1))[:, None]  # within 0.2 of the sphere
    near, dist = shape.closest(pts, 0.25)
    # the same as libigl over every triangle (the filter drops only triangles out of reach) ...
    sq, _, want = igl.point_mesh_squared_distance(pts, ball.vertices, np.asarray(ball.faces, np.int64))
    np.testing.assert_allclose(near, want, atol=1e-12)
    np.testing.assert_allclose(dist, np.sqrt(sq), atol=1e-12)
    # ... and as the sphere's own distance, to the facets' sag (0.5 * (1 - cos 10 deg) < 0.01)
    np.testing.assert_allclose(dist, np.abs(np.linalg.norm(pts, axis=1) - 0.5), atol=0.01)
    far = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])  # 0.5 from the surface, both
    near, dist = shape.closest(far, 0.3)
    assert np.isinf(dist).all() and (near == far).all()  # no surface within reach: the point itself
    assert shape.closest(far, 0.6)[1] == pytest.approx([0.5, 0.5], abs=0.02)
    assert shape.closest(np.zeros((0, 3)), 0.1)[0].shape == (0, 3)


def test_close_joints_merge_and_short_low_probability_leaves_go():
    from volskel.skeleton.extract import merge_close, short_leaves

    vox = np.array([[0.0, 0, 0], [0.6, 0, 0], [3.0, 0, 0], [3.0, 0.9, 0.0]])
    np.testing.assert_array_equal(merge_close(vox, 1.0), vox[[0, 2]])
    np.testing.assert_array_equal(merge_close(vox, 0.0), vox)
    # root - chest (5) - head (5) with two leaves on the head: a 1-voxel weak spur, a 1-voxel strong one
    pos = np.array([[0.0, 0, 0], [0, 5, 0], [0, 10, 0], [1, 10, 0], [-1, 10, 0]])
    parents = np.array([-1, 0, 1, 2, 2])
    prob = np.array([0.9, 0.9, 0.9, 0.1, 0.8])
    np.testing.assert_array_equal(short_leaves(pos, parents, prob, length=2.0, min_prob=0.45),
                                  [False, False, False, True, False])
    assert not short_leaves(pos, parents, prob, length=0.5, min_prob=0.45).any()  # long enough


def test_the_shipped_model_rigs_the_example_symmetrically_without_cross_bones():
    """The bundled example with the shipped model: no knee-to-knee or foot-to-foot bone (no bone
    joins the two sides) and every bone has its mirror image."""
    from pathlib import Path

    from volskel.io.mesh import load_mesh
    from volskel.model.runtime import Predictor
    from volskel.pipeline import predict_skeleton

    mesh = load_mesh(Path(__file__).resolve().parents[1] / "examples" / "soup_humanoid.glb")
    pred = predict_skeleton(mesh, Predictor(backend="onnx"))
    assert pred.plane.symmetric
    c = pred.canonical
    side = pred.plane.side(c.positions)
    side = np.where(np.abs(side) < 1e-6, 0.0, np.sign(side))
    assert all(side[p] * side[k] >= 0 for p, k in c.bones)
    assert is_mirror_symmetric(c, pred.plane)
    assert (side > 0).sum() >= 6  # two arms and a leg on each side
    # and names that say the truth: the example is a humanoid, named with the humanoid profile
    names = set(c.names)
    assert {"Hips", "Spine", "Head", "LeftUpperArm", "LeftLowerArm", "LeftHand", "RightUpperArm",
            "LeftUpperLeg", "LeftLowerLeg", "LeftFoot", "RightFoot"} <= names, c.names
    assert c.names[c.root] == "Hips"
    at = {n: c.positions[i] for i, n in enumerate(c.names)}
    assert at["LeftHand"][0] > 0.25 > -0.25 > at["RightHand"][0]  # the character's own left is +x
    assert at["LeftFoot"][1] < 0.1 < at["LeftLowerLeg"][1] < at["LeftUpperLeg"][1] < at["Spine"][1] < at["Head"][1]
    assert at["LeftHand"][0] > at["LeftLowerArm"][0] > at["LeftUpperArm"][0]


def test_bone_tree_asks_the_mesh_less_and_gives_the_fully_costed_tree(humanoid):
    """The lazy costing (mask-only lower bounds, the mesh asked only about competitive bones)
    grows the same tree as costing every pair against the mesh, symmetric or not."""
    from volskel.pipeline import shape_query
    from volskel.skeleton.bones import bone_tree, symmetric_tree
    from volskel.skeleton.symmetry import mirror_joints

    feats, canon = humanoid
    plane = detect_symmetry(feats.samples.points)
    rng = np.random.default_rng(0)
    # the reference joints jittered by a voxel, so that some candidate bones graze the surface
    pos = canon.positions + rng.normal(0, feats.grid.voxel_size, canon.positions.shape)
    pos, mirror = mirror_joints(pos, plane, tolerance=2 * feats.grid.voxel_size)
    vox = feats.grid.to_voxel(pos)
    bm = bone_map(feats.grid, canon)
    query = shape_query(feats)
    asked = []

    def inside(points):
        asked.append(len(points))
        return query.inside(points)

    side = plane.side(pos)
    root = int(np.argmin(np.where(mirror == np.arange(len(pos)), np.linalg.norm(pos - pos.mean(0), axis=1), np.inf)))
    for grow in (lambda w: prim_tree(w, root), lambda w: symmetric_tree(w, root, mirror, side)):
        w, _ = edge_cost_matrix(vox, bm, feats.mask, feats.surface, query.inside, feats.grid.to_canonical)
        full = grow(w + 1e-6 * np.linalg.norm(vox[:, None] - vox[None], axis=-1))
        asked.clear()
        lazy, out = bone_tree(vox, bm, feats.mask, grow, feats.surface, inside, feats.grid.to_canonical, mirror)
        np.testing.assert_array_equal(lazy, full)
        bones = lazy >= 0  # the outside lengths of the tree's bones are the exact ones
        _, exact_out = edge_cost_matrix(vox, bm, feats.mask, feats.surface, query.inside, feats.grid.to_canonical)
        np.testing.assert_array_equal(out[bones, lazy[bones]], exact_out[bones, lazy[bones]])
        everything = []
        edge_cost_matrix(vox, bm, feats.mask, feats.surface, lambda p: everything.append(len(p)) or query.inside(p),
                         feats.grid.to_canonical)
        assert 0 < sum(asked) < 0.5 * sum(everything)
    # without the mesh: the mask-only tree
    w_mask, _ = edge_cost_matrix(vox, bm, feats.mask)
    np.testing.assert_array_equal(bone_tree(vox, bm, feats.mask, lambda w: prim_tree(w, root))[0],
                                  prim_tree(w_mask + 1e-6 * np.linalg.norm(vox[:, None] - vox[None], axis=-1), root))


def test_a_bone_through_the_air_is_bent_back_into_the_body():
    """An L of two boxes (a body and a leg sticking out in front at its foot) with joints only at
    its two ends: the straight bone cuts the corner through the air; bending inserts a joint at
    the corner of the bone map's path, on the symmetry plane, and every bone lies inside."""
    import trimesh

    from volskel.eval.metrics import bones_outside
    from volskel.features.symmetry import SymmetryPlane
    from volskel.pipeline import shape_query
    from volskel.skeleton.reroute import OUTSIDE_SHARE, bend_outside_bones

    body = trimesh.creation.box(extents=[0.2, 1.0, 0.2]).apply_translation([0, 0.5, 0])
    leg = trimesh.creation.box(extents=[0.2, 0.2, 0.9]).apply_translation([0, 0.1, 0.55])
    mesh = trimesh.util.concatenate([body, leg])
    feats = compute_features(as_mesh(mesh), grid=48)
    to_c = feats.normalization.to_canonical
    pos = to_c(np.array([[0, 0.9, 0], [0, 0.1, 0.95]]))
    parents = np.array([-1, 0])
    query = shape_query(feats)
    before = Skeleton(["a", "b"], pos, parents)
    assert bones_outside(before, feats.vertices, feats.faces)[1] == 1.0  # the one bone is bad
    plane = SymmetryPlane(np.array([1.0, 0, 0]), float(to_c(np.zeros((1, 3)))[0, 0]), 1.0, True)
    # the bone map of the L's axis (what a good network predicts), without the corner's joint
    corner = to_c(np.array([[0, 0.1, 0]]))[0]
    bp = bone_map(feats.grid, Skeleton(["a", "corner", "b"], np.vstack([pos[0], corner, pos[1]]), [-1, 0, 1]))
    _, outside = edge_cost_matrix(feats.grid.to_voxel(pos), bp, feats.mask, feats.surface, query.inside,
                                  feats.grid.to_canonical)
    new_pos, new_parents, mirror = bend_outside_bones(pos, parents, np.arange(2), outside, bp, feats.mask,
                                                     feats.grid, feats.surface, query.inside, plane)
    assert len(new_pos) > 2 and new_parents[1] >= 2 and (new_parents[2:] >= 0).all()
    np.testing.assert_array_equal(mirror, np.arange(len(new_pos)))  # all on the plane
    np.testing.assert_allclose(plane.side(new_pos), 0, atol=1e-9)
    assert np.linalg.norm(new_pos[2:] - corner, axis=1).min() < 3 * feats.grid.voxel_size
    after = Skeleton([f"j{k}" for k in range(len(new_pos))], new_pos, new_parents)
    bone_out, bad = bones_outside(after, feats.vertices, feats.faces)
    assert bad == 0.0 and bone_out < OUTSIDE_SHARE / 2
    # a bone inside is left alone
    inside_pos = to_c(np.array([[0, 0.9, 0], [0, 0.3, 0]]))
    _, outside = edge_cost_matrix(feats.grid.to_voxel(inside_pos), bp, feats.mask, feats.surface, query.inside,
                                  feats.grid.to_canonical)
    assert outside[0, 1] == 0.0
    same = bend_outside_bones(inside_pos, parents, np.arange(2), outside, bp, feats.mask, feats.grid, feats.surface,
                              query.inside, plane)
    np.testing.assert_array_equal(same[0], inside_pos)


def test_a_leaf_on_its_siblings_bone_becomes_that_bones_joint():
    """P -> {L, S} with L on the segment P-S is the chain P -> L -> S; a leaf off the line, or past
    the sibling's end, stays a leaf; a leaf folds only with its mirror twin."""
    from volskel.skeleton.extract import fold_forks

    pos = np.array([[0, 0, 0], [1, 0, 0], [0.4, 0.01, 0], [0, 1, 0], [0, 0.5, 0.3], [1.5, 0, 0]], float)
    parents = np.array([-1, 0, 0, 0, 0, 1])  # 1 has a child, 2 lies on 0-1, 4 is off 0-3
    np.testing.assert_array_equal(fold_forks(pos, parents, 0.05), [-1, 2, 0, 0, 0, 1])
    np.testing.assert_array_equal(fold_forks(pos, parents, 0.001), parents)  # 0.01 off the line
    past = pos.copy()
    past[2] = [1.2, 0, 0]  # beyond the sibling's end: a real branch
    np.testing.assert_array_equal(fold_forks(past, parents, 0.05), parents)
    # mirrored pair: 1 <-> 3 and 2 <-> 4; 2 folds into 0-1 but its twin 4 lies off 0-3, so neither folds
    mirror = np.array([0, 3, 4, 1, 2, 5])
    np.testing.assert_array_equal(fold_forks(pos, parents, 0.05, mirror), parents)
    sym = pos.copy()
    sym[3], sym[4] = [-1, 0, 0], [-0.4, 0.01, 0]
    np.testing.assert_array_equal(fold_forks(sym, parents, 0.05, mirror), [-1, 2, 0, 4, 0, 1])


def test_a_joint_in_an_open_part_is_told_from_one_between_two_parts():
    import trimesh

    from volskel.skeleton.refine import in_gaps, in_open_part
    from volskel.skeleton.shape import ShapeQuery

    # a short wide sleeve, open at both ends: from its centre the winding number is ~0.45
    tube = trimesh.creation.cylinder(radius=0.2, height=0.2, sections=64)
    walls = tube.faces[np.abs(tube.face_normals[:, 2]) < 0.5]
    sleeve = ShapeQuery(tube.vertices, walls)
    centre = np.zeros((1, 3))
    assert not sleeve.inside(centre)[0]
    assert in_open_part(centre, sleeve)[0]
    # two closed boxes 0.02 apart: the point between them is in the air, and so is one off a box
    a = trimesh.creation.box([0.2, 0.2, 0.2]).apply_translation([-0.11, 0, 0])
    b = trimesh.creation.box([0.2, 0.2, 0.2]).apply_translation([0.11, 0, 0])
    both = trimesh.util.concatenate([a, b])
    pair = ShapeQuery(both.vertices, both.faces)
    pts = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.15], [-0.11, 0.0, 0.0]])
    np.testing.assert_array_equal(pair.inside(pts), [False, False, True])
    np.testing.assert_array_equal(in_open_part(pts[:2], pair), [False, False])
    assert in_gaps(pts[:1], pair, 0.05)[0]  # the gap rule alone would drop both kinds
    assert in_gaps(centre, sleeve, 0.25)[0]
    # faces wound inward read as inside-out: the test needs them outward, as the features orient them
    assert in_open_part(pts[:1], ShapeQuery(both.vertices, both.faces[:, ::-1]))[0]


def test_pull_tips_inside_moves_a_leaf_past_its_end_back_along_its_bone():
    from volskel.data.primitives import capsule_between
    from volskel.skeleton.refine import pull_tips_inside
    from volskel.skeleton.shape import ShapeQuery

    arm = capsule_between([0, 0, 0], [1.0, 0, 0], 0.1, sections=64)  # ends at x = -0.1 and 1.1
    shape = ShapeQuery(arm.vertices, arm.faces)
    # root, elbow, a tip 0.1 past the end, a joint past the other end that has a child, and a
    # floating leaf whose bone never enters the mesh
    pos = np.array([[0.1, 0, 0], [0.6, 0, 0], [1.2, 0.0, 0], [-0.15, 0, 0], [-0.15, 0.4, 0], [-0.15, 0.6, 0]])
    parents = np.array([-1, 0, 1, 0, 3, 4])
    outside = ~shape.inside(pos)
    np.testing.assert_array_equal(outside, [False, False, True, True, True, True])
    got, moved = pull_tips_inside(pos, parents, outside, shape, inset=0.02, min_bone=0.05)
    np.testing.assert_array_equal(moved, [False, False, True, False, False, False])
    np.testing.assert_allclose(got[2], [1.1 - 0.02, 0, 0], atol=2e-3)  # on its bone, just inside the end
    np.testing.assert_array_equal(got[~moved], pos[~moved])
    assert shape.inside(got[2:3])[0]
    # a tip that would end up on top of its parent stays where it is (to be dropped)
    pair = (np.array([[1.05, 0, 0], [1.14, 0, 0]]), np.array([-1, 0]), np.array([False, True]), shape)
    near, moved = pull_tips_inside(*pair, inset=0.02, min_bone=0.05)  # 0.03 of bone would be left
    assert not moved.any() and near[1, 0] == 1.14
    near, moved = pull_tips_inside(*pair, inset=0.02, min_bone=0.02)
    assert moved[1] and near[1, 0] == pytest.approx(1.08, abs=2e-3)


def test_a_tip_just_outside_a_thin_part_is_snapped_in_when_its_bone_stays_inside():
    """A thin sole (0.012 thick, thinner than the inset) under a shin, and a tip 0.005 below the
    sole in front of the shin: back along its bone the ray crosses the sole and ends in the air
    above it, so the bone's ray cannot bring it in; the nearest surface can, half the inset on
    (the whole inset leaves the sole), within ``snap``. A tip further than ``snap``, or one whose
    bone would then run mostly outside (from a knee in the air), stays (to be dropped)."""
    import trimesh

    from volskel.skeleton.refine import pull_tips_inside
    from volskel.skeleton.shape import ShapeQuery

    sole = trimesh.creation.box(bounds=[[-0.05, 0.0, -0.15], [0.05, 0.012, 0.15]])
    shin = trimesh.creation.box(bounds=[[-0.04, 0.006, -0.15], [0.04, 0.5, -0.055]])
    foot = trimesh.util.concatenate([sole, shin])
    shape = ShapeQuery(foot.vertices, foot.faces)
    pos = np.array([[0.0, 0.45, -0.11], [0.0, -0.005, -0.05]])  # the knee in the shin; the tip under the sole
    parents = np.array([-1, 0])
    outside = ~shape.inside(pos)
    assert outside.tolist() == [False, True]
    _, moved = pull_tips_inside(pos, parents, outside, shape, inset=0.02, min_bone=0.05)
    assert not moved.any()  # the bone's ray alone: no way in
    got, moved = pull_tips_inside(pos, parents, outside, shape, inset=0.02, min_bone=0.05, snap=0.02)
    assert moved.tolist() == [False, True] and shape.inside(got[1:])[0]
    np.testing.assert_allclose(got[1], [0.0, 0.01, -0.05], atol=1e-9)  # the nearest point, half the inset on
    far = pos.copy()
    far[1] = [0.0, -0.03, 0.05]  # 0.03 below the sole, well in front of the shin
    _, moved = pull_tips_inside(far, parents, ~shape.inside(far), shape, inset=0.02, min_bone=0.05, snap=0.02)
    assert not moved.any()
    airy = pos.copy()
    airy[0] = [0.0, 0.45, 0.1]  # a knee in front of the shin, in the air: the bone would be outside
    _, moved = pull_tips_inside(airy, parents, ~shape.inside(airy), shape, inset=0.02, min_bone=0.05, snap=0.02)
    assert not moved.any()

def test_a_tip_past_the_end_of_its_part_is_pulled_in_not_dropped():
    import trimesh

    from volskel.data.primitives import capsule_between
    from volskel.pipeline import shape_query

    # an arm whose hand ends just before a shield: the map's tip peak lies in the air between
    # them, a voxel past the end (as ear and finger tips do on real characters)
    arm = capsule_between([0, 0, 0], [1.0, 0, 0], 0.1)
    shield = trimesh.creation.box([0.06, 0.5, 0.5]).apply_translation([1.17, 0, 0])  # its face at x = 1.14
    mesh = trimesh.util.concatenate([arm, shield])
    ref = Skeleton(["root", "elbow", "tip"], [[0.1, 0, 0], [0.55, 0, 0], [1.12, 0, 0]], [-1, 0, 1])
    feats = compute_features(as_mesh(mesh), grid=48)
    g = feats.grid
    canon = ref.with_positions(feats.normalization.to_canonical(ref.positions))
    vox = g.to_voxel(canon.positions)
    centres = np.stack(np.meshgrid(*[np.arange(g.size)] * 3, indexing="ij"), -1).astype(float)
    jp = np.max([np.exp(-((centres - v) ** 2).sum(-1) / 2) for v in vox], axis=0)
    mask = feats.mask.copy()
    i = np.rint(vox[2]).astype(int)
    mask[i[0] - 1:i[0] + 2, i[1] - 1:i[1] + 2, i[2] - 1:i[2] + 2] = True  # the grid counts the gap as shape
    shape = shape_query(feats)
    assert not shape.inside(canon.positions[2:])[0]
    s = ExtractionSettings(sigma=4.5, threshold=0.3)
    got = extract_skeleton(jp, bone_map(g, canon), mask, g, None, s, shape, feats.surface)
    assert len(got) == 3 and shape.inside(got.positions).all()
    tip = feats.normalization.to_input(got.positions)[np.argmax(got.positions[:, 0])]
    voxel = g.voxel_size / feats.normalization.scale
    assert 1.1 - voxel < tip[0] < 1.1 and np.linalg.norm(tip[1:]) < 0.5 * voxel
    # every joint in a gap dropped, as before: the tip goes
    old = extract_skeleton(jp, bone_map(g, canon), mask, g, None, replace(s, pull_tips=False), shape, feats.surface)
    assert len(old) == 2


def _neck_and_head(head: bool, earring: bool = False):
    """A neck narrowing upwards (radius 0.45 at y = 0 to 0.3 at y = 1) and, with ``head``, a
    ball of radius 0.8 on it (centre y = 1.6), one mesh of overlapping closed pieces (without,
    the neck goes on narrowing up to y = 2.4, radius 0.09, as a body whose head is a prop); with
    ``earring`` a small ball hanging beside the neck, from the head (centre (0.6, 0.95, 0))."""
    import trimesh

    from volskel.skeleton.shape import ShapeQuery

    neck = trimesh.creation.cylinder(radius=1.0, height=1.0, sections=48)  # z in [-0.5, 0.5]
    v = neck.vertices[:, [0, 2, 1]] * [1, 1, -1] + [0, 0.5, 0]  # the axis along +y, still wound outward
    v[:, 1] *= 1.0 if head else 2.4
    v[:, [0, 2]] *= (0.45 - 0.15 * v[:, 1])[:, None]
    parts = [trimesh.Trimesh(v, neck.faces)]
    if head:
        parts.append(trimesh.creation.icosphere(subdivisions=3, radius=0.8).apply_translation([0, 1.6, 0]))
    if earring:
        parts.append(trimesh.creation.icosphere(subdivisions=2, radius=0.15).apply_translation([0.6, 0.95, 0]))
    mesh = trimesh.util.concatenate(parts)
    assert mesh.volume > 0
    return ShapeQuery(mesh.vertices, mesh.faces)


def test_a_head_joint_high_in_the_head_moves_down_to_the_neck():
    from volskel.skeleton.refine import HEAD_TOP, seat_head, seat_head_joint

    parents = np.array([-1, 0, 1])
    pos = np.array([[0.0, 0.05, 0.0], [0.05, 2.2, 0.0], [0.05, 2.25, 0.5]])  # chest, head at the crown, its tip
    got, seat = seat_head(pos, parents, 1, _neck_and_head(head=True))
    # to the narrowest cross-section below the ball (the neck's top, y 0.8-1.0), centred in it
    assert seat is None and 0.8 <= got[1, 1] <= 1.0
    np.testing.assert_allclose(got[1, [0, 2]], 0.0, atol=0.02)
    np.testing.assert_array_equal(got[[0, 2]], pos[[0, 2]])
    # a body without a head (a prop's seat) narrows all the way up: its joint stays
    same, seat = seat_head(pos, parents, 1, _neck_and_head(head=False))
    np.testing.assert_array_equal(same, pos)
    assert seat is None
    # a bone the move would take out of the body keeps the joint where it is: from the crown down
    # through the head to an earring is inside; from the neck across to it, through the air. A
    # new Head goes to the neck instead, the old joint carrying the earring as the head's top
    ring = pos.copy()
    ring[2] = [0.6, 0.95, 0.0]
    shape = _neck_and_head(head=True, earring=True)
    same, seat = seat_head(ring, parents, 1, shape)
    np.testing.assert_array_equal(same, ring)
    assert 0.8 <= seat[1] <= 1.0
    names, new_pos, new_parents = seat_head_joint(["Chest", "Head", "earring"], ring, parents, shape)
    assert names == ["Chest", HEAD_TOP, "earring", "Head"]
    np.testing.assert_array_equal(new_parents, [-1, 3, 1, 0])
    np.testing.assert_array_equal(new_pos[:3], ring)
    np.testing.assert_allclose(new_pos[3], seat)
    # where the head's only bone is to its tip marker, the marker takes the crown's place instead
    names, new_pos, new_parents = seat_head_joint(["Chest", "Head", "Head_end"], ring, parents, shape)
    assert names == ["Chest", "Head", "Head_end"]
    np.testing.assert_array_equal(new_parents, parents)
    np.testing.assert_allclose(new_pos[1], seat)
    np.testing.assert_array_equal(new_pos[[0, 2]], ring[[0, 1]])



def test_a_head_chain_of_two_joints_in_a_big_head_seats_the_lower_one_at_the_neck():
    """OpenClonk's Clonk: the tree runs chest → mid-head → crown, so the head joint's own bone lies
    in the ball (no neck on it); the joint below, on the bone across the neck, becomes Head."""
    from volskel.skeleton.refine import HEAD_TOP, seat_head_joint

    shape = _neck_and_head(head=True)
    parents = np.array([-1, 0, 1, 2])
    pos = np.array([[0.0, 0.05, 0.0], [0.0, 1.7, 0.0], [0.0, 2.2, 0.0], [0.0, 2.35, 0.0]])  # chest, mid-head, crown, tip
    names, new_pos, new_parents = seat_head_joint(["Chest", "neck_2", "Head", "Head_end"], pos, parents, shape)
    assert names == ["Chest", "Head", HEAD_TOP, "Head_end"]
    np.testing.assert_array_equal(new_parents, parents)
    assert 0.8 <= new_pos[1, 1] <= 1.0  # the neck's top, below the ball
    np.testing.assert_array_equal(new_pos[[0, 2, 3]], pos[[0, 2, 3]])
    # a joint below that carries more than the head (shoulders off it) is not a neck: nothing moves
    branched = np.vstack([pos, [[0.4, 1.7, 0.0]]])
    names, new_pos, _ = seat_head_joint(["Chest", "neck_2", "Head", "Head_end", "LeftShoulder"], branched,
                                        np.array([-1, 0, 1, 2, 1]), shape)
    assert names[1:3] == ["neck_2", "Head"]
    np.testing.assert_array_equal(new_pos, branched)


def test_maps_the_network_is_unsure_of_still_give_a_rig_of_several_joints(humanoid):
    """A round fish's joint map peaks below the tuned threshold but for one or two joints: the
    threshold comes down until the soft NMS finds three or more (the same maps scaled to 0.3 of
    their height keep all their joints then); maps with enough joints are untouched."""
    feats, ref = humanoid
    jm, bm = joint_map(feats.grid, ref), bone_map(feats.grid, ref)
    settings = replace(GT_SETTINGS, threshold=0.5, symmetrize=False)
    full = extract_skeleton(jm, bm, feats.mask, feats.grid, None, settings)
    faint = jm * 0.3
    faint[tuple(np.argwhere(jm == jm.max())[0])] = 1.0  # one peak above the threshold
    got = extract_skeleton(faint, bm, feats.mask, feats.grid, None, settings)
    assert len(full) >= 12 and len(got) >= 0.8 * len(full)
    # floored: a map with nothing above MIN_THRESHOLD anywhere but its one peak stays one joint;
    # without the rule (a detail cube's), the faint maps give their one peak
    assert len(extract_skeleton(faint, bm, feats.mask, feats.grid, None, replace(settings, min_joints=0))) == 1
    single = np.zeros_like(jm)
    single[tuple(np.argwhere(jm == jm.max())[0])] = 1.0
    assert len(extract_skeleton(single, bm, feats.mask, feats.grid, None, settings)) == 1


def _foot():
    """A box foot, 0.12 tall, 0.08 wide, from the heel at z = -0.05 to the toe tip at z = 0.19,
    the ankle above it at (0, 0.1, 0)."""
    import trimesh

    from volskel.skeleton.shape import ShapeQuery

    box = trimesh.creation.box(extents=[0.08, 0.12, 0.24]).apply_translation([0, 0.06, 0.07])
    return ShapeQuery(box.vertices, box.faces)


def test_a_foot_chain_short_of_the_toe_tip_gets_its_toes_at_the_ball_and_a_tip_marker():
    """The network's foot chain stops short of the tip: named as a chain (first joint past the
    ankle Toes, the last its marker), the marker sits where the ball is (0.67 of the way to the
    tip at z = 0.19: z 0.127) and mid-foot carries the toes' name; seated, the last joint is Toes,
    the one before it mid-foot, and a marker is added inside the tip."""
    from volskel.skeleton.refine import seat_toes

    parents = np.array([-1, 0, 1])
    pos = np.array([[0.0, 0.1, 0.0], [0.0, 0.05, 0.06], [0.0, 0.04, 0.12]])
    names, new_pos, new_parents = seat_toes(["LeftFoot", "LeftToes", "LeftToes_end"], pos, parents, _foot())
    assert names == ["LeftFoot", "LeftMidFoot", "LeftToes", "LeftToes_end"]
    np.testing.assert_array_equal(new_parents, [-1, 0, 1, 2])
    np.testing.assert_array_equal(new_pos[:3], pos)
    assert 0.17 < new_pos[3, 2] < 0.19 and _foot().inside(new_pos[3][None])[0]  # inside the tip
    # a chain whose last joint is at the tip already keeps its names and joints
    at_tip = np.array([[0.0, 0.1, 0.0], [0.0, 0.04, 0.12], [0.0, 0.04, 0.18]])
    names, new_pos, new_parents = seat_toes(["LeftFoot", "LeftToes", "LeftToes_end"], at_tip, parents, _foot())
    assert names == ["LeftFoot", "LeftToes", "LeftToes_end"]
    np.testing.assert_array_equal(new_pos, at_tip)
    # a last joint outside the mesh, or a foot that branches, is left as it is
    outside = pos.copy()
    outside[2] = [0.0, 0.3, 0.12]
    assert seat_toes(["LeftFoot", "LeftToes", "LeftToes_end"], outside, parents, _foot())[0][1] == "LeftToes"
    branching = np.array([-1, 0, 0])
    assert seat_toes(["LeftFoot", "LeftToes", "l_heel"], pos, branching, _foot())[0] == ["LeftFoot", "LeftToes", "l_heel"]
