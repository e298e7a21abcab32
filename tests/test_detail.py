"""The detail stage's cubes: features cut finer than the whole grid, where they sit, their samples."""

import json

import numpy as np
import pytest
import trimesh

from volskel.data.crops import inside_cube
from volskel.features import compute_features
from volskel.features.crop import crop_features, crop_grid
from volskel.io.mesh import TriangleMesh
from volskel.rig import Skeleton
from volskel.skeleton.detail import detail_centers


@pytest.fixture(scope="module")
def capsule_features():
    m = trimesh.creation.capsule(height=1.0, radius=0.15, count=[32, 32])
    return compute_features(TriangleMesh(np.asarray(m.vertices), np.asarray(m.faces)), grid=88)


def test_a_cube_at_the_whole_grids_voxel_size_repeats_its_features(capsule_features):
    big = capsule_features
    start = np.array([30, 10, 30])  # a 32³ block of the 88³ grid, through the surface and the inside
    center = big.grid.to_canonical((start + 15.5)[None])[0]
    cube = crop_features(big, center, 32 * big.grid.voxel_size, 32)
    np.testing.assert_allclose(cube.grid.origin, big.grid.to_canonical(start[None])[0], atol=1e-12)
    block = big.channels[:, 30:62, 10:42, 30:62]
    np.testing.assert_array_equal(cube.mask, big.mask[30:62, 10:42, 30:62])
    assert 0 < cube.mask.sum() < cube.mask.size
    # signed distance, voxels: exact near the surface; marched farther off, from the cube's surface only
    err = np.abs(cube.channels[0] - block[0])
    # (the exact part is the distance to random surface samples, ~0.3 voxel apart in a cube)
    near = np.abs(block[0]) < 3
    assert err[near].max() < 0.4 and np.median(err) < 0.05 and (err / np.abs(block[0]))[~near].max() < 0.03
    surface = (block[3] > 0) & (cube.channels[3] > 0)
    assert surface.sum() > 500
    rel = np.abs(cube.channels[3] - block[3])[surface] / block[3][surface]
    assert np.median(rel) < 0.02  # shape diameter (the same rays, other random twists)
    assert np.median(np.abs(cube.channels[1] - block[1])[surface]) < 0.1 * np.median(np.abs(block[1][surface]))
    # density counts the vertices outside the cube: no vertex lies in this block of the capsule's side
    assert block[4].min() > 0.1
    np.testing.assert_allclose(cube.channels[4], block[4], rtol=0.02)


def test_a_finer_cube_sees_the_same_surface(capsule_features):
    big = capsule_features
    # the capsule lies along z (its length 1.3 scaled to 1, radius 0.15 / 1.3), on y = 0
    r = 0.15 / 1.3
    cube = crop_features(big, np.array([0.0, r, 0.0]), 0.4, 32)  # 4.7x finer than the 88³ voxel
    assert cube.grid.voxel_size == pytest.approx(0.4 / 32)
    sdf_centre = cube.channels[0, 15:17, 15:17, 15:17].mean() * cube.grid.voxel_size
    assert sdf_centre == pytest.approx(-r, abs=0.015)  # the 8 voxels round the centre, marched
    assert cube.channels[3][cube.channels[3] > 0].mean() == pytest.approx(2 * r, rel=0.1)
    assert cube.samples is not None and np.all(np.abs(cube.grid.to_voxel(cube.samples.points) - 15.5) <= 16)


def test_a_cube_away_from_the_mesh_is_empty_outside(capsule_features):
    cube = crop_features(capsule_features, np.array([2.0, 2.0, 2.0]), 0.2, 16)
    assert not cube.mask.any() and (cube.channels[0] == 16).all() and not cube.channels[1:].any()
    with pytest.raises(ValueError):
        crop_features(type(capsule_features)(capsule_features.channels, capsule_features.mask,
                                             capsule_features.grid, capsule_features.normalization),
                      np.zeros(3), 0.2, 16)


def test_crop_grid_is_centred_and_fine():
    g = crop_grid(np.array([1.0, 2.0, 3.0]), 0.2, 32)
    np.testing.assert_allclose(g.to_canonical(np.array([[15.5, 15.5, 15.5]]))[0], [1, 2, 3])
    assert g.voxel_size == pytest.approx(0.00625)


def hand_and_foot() -> Skeleton:
    """A wrist with five straight fingers of three joints along +x, and a separate ankle-toe leg."""
    pos, par = [[0.0, 0.5, 0.0], [0.3, 0.5, 0.0]], [-1, 0]  # 0 chest, 1 wrist
    for f in range(5):
        z = -0.04 + 0.02 * f
        for k in range(3):
            pos.append([0.33 + 0.025 * k, 0.5, z])
            par.append(1 if k == 0 else len(pos) - 2)
    pos += [[0.05, 0.1, 0.0], [0.05, 0.0, 0.1]]  # knee, toe
    par += [0, len(pos) - 2]
    return Skeleton([f"j{k}" for k in range(len(pos))], np.array(pos), np.array(par))


def test_the_five_fingertips_share_one_cube_past_the_hand():
    s = hand_and_foot()
    centers = detail_centers(s.positions, s.parents, side=0.2)
    assert len(centers) == 2
    hand, toe = centers
    # the fingertips at x 0.38, their cube a quarter edge further on, away from the chest (the
    # wrist is nearer than half an edge): +x, the outer fingers' a little fanned
    np.testing.assert_allclose(hand, [0.38 + 0.05, 0.5, 0.0], atol=2e-4)
    np.testing.assert_allclose(toe, [0.05, 0.0, 0.1] + 0.05 * np.array([0, -1, 1]) / np.sqrt(2), atol=1e-9)
    one = detail_centers(s.positions, s.parents, side=0.2, max_cubes=1)
    far = np.argmax(np.linalg.norm(centers - s.positions.mean(axis=0), axis=1))
    assert far == 1  # the joints' centroid is among the fingers
    np.testing.assert_allclose(one, centers[far:far + 1])  # the cube furthest from it stays
    assert detail_centers(np.zeros((1, 3)), np.array([-1])).shape == (0, 3)


def test_inside_cube_parents_each_joint_to_its_nearest_ancestor_inside():
    s = hand_and_foot()
    g = crop_grid(np.array([0.36, 0.5, 0.0]), 0.1, 16)  # fingers inside, wrist (0.30) just outside
    inner = inside_cube(s, g)
    assert len(inner) == 15 and inner.names[0] == "j2"
    assert (inner.parents == -1).sum() == 5  # each finger's base lost its parent, the wrist
    assert all(inner.parents[k] == k - 1 for k in range(15) if k % 3)


def test_detail_shards_hold_cubes_past_each_rigs_leaves(tmp_path):
    from volskel.data.shards import ShardReader, build_shards
    from volskel.data.synth.generate import generate_dataset

    generate_dataset(tmp_path / "synth", 2, seed=1, workers=1)
    out = tmp_path / "detail"
    s = build_shards(tmp_path / "synth", out, grid=16, workers=1, detail=True)
    r = ShardReader(out)
    assert s["failed"] == 0 and len(r) == s["samples"] >= 4
    settings = json.loads((out / "manifest.json").read_text())["settings"]
    assert settings["detail"] == {"side": 0.2, "size": 16, "coarse_grid": 48}
    for i in range(len(r)):
        x = r.read(i)
        assert x["features"].shape == (5, 16, 16, 16) and x["voxel_size"] == pytest.approx(0.2 / 16)
        assert x["mask"].any()  # a cube is past a leaf: the limb's end is inside it
        g = crop_grid(np.asarray(x["origin"]) + 7.5 * x["voxel_size"], 0.2, 16)
        vox = g.to_voxel(x["positions"])
        assert np.all((vox >= -0.5) & (vox <= 15.5))
        if len(x["positions"]):
            assert (x["joints"][tuple(g.voxel_index(x["positions"]).T)] > 0.5).all()


def test_graft_puts_the_cubes_fingers_on_the_coarse_wrist():
    from volskel.skeleton.detail import graft, subtree_inside

    fine = hand_and_foot()
    # the coarse tree: chest, wrist, one leaf in the middle of the hand, knee, toe
    coarse_pos = np.array([[0.0, 0.5, 0.0], [0.3, 0.5, 0.0], [0.36, 0.5, 0.0], [0.05, 0.1, 0.0], [0.05, 0.0, 0.1]])
    coarse_par = np.array([-1, 0, 1, 0, 3])
    center = detail_centers(coarse_pos, coarse_par, side=0.2)[0]
    np.testing.assert_allclose(center, [0.41, 0.5, 0.0])
    grid = crop_grid(center, 0.2, 32)
    # the cube's tree: a palm joint with the five fingers (the fine rig's joints 2..16) under it
    palm = np.array([[0.325, 0.49, 0.0]])  # just inside the inner box (x >= 0.41 - 0.1 + 2 voxels)
    cube_pos = np.concatenate([palm, fine.positions[2:17]])
    cube_par = np.concatenate([[-1], np.where(fine.parents[2:17] == 1, 0, fine.parents[2:17] - 1)])
    pos, par = graft(coarse_pos, coarse_par, grid, cube_pos, cube_par, merge=0.02)
    assert len(pos) == 4 + 16  # the coarse hand leaf went, the palm and 15 finger joints came
    np.testing.assert_allclose(pos[:4], coarse_pos[[0, 1, 3, 4]])
    assert par[4] == 1  # the palm hangs from the wrist
    assert list(par[:4]) == [-1, 0, 0, 2]
    for k in range(15):  # fingers as in the fine rig, under the palm
        want = 4 if fine.parents[2 + k] == 1 else 4 + (fine.parents[2 + k] - 1)
        assert par[5 + k] == want
    # a piece whose root is not nearest the wrist is re-hung from its joint nearest it
    flipped = np.concatenate([[-1], np.arange(15)])  # one chain, from the last fingertip to the palm
    pos2, par2 = graft(coarse_pos, coarse_par, grid, cube_pos[::-1], flipped, merge=0.02)
    assert par2[-1] == 1 and np.allclose(pos2[-1], palm[0])
    # nothing to replace in the cube, or no cube joint in its inner box: the coarse tree as it was
    far = crop_grid(np.array([2.0, 2.0, 2.0]), 0.2, 32)
    same = graft(coarse_pos, coarse_par, far, cube_pos, cube_par, merge=0.02)
    assert np.array_equal(same[0], coarse_pos) and np.array_equal(same[1], coarse_par)
    edge = graft(coarse_pos, coarse_par, grid, np.array([[0.31, 0.5, 0.0]]), np.array([-1]), merge=0.02)
    assert np.array_equal(edge[1], coarse_par)
    # a cube that finds fewer joints than the coarse tree has there takes nothing away
    two = np.array([[0.36, 0.5, 0.0], [0.38, 0.5, 0.0], [0.40, 0.5, 0.0]])  # the coarse hand: 3 joints
    many = (np.concatenate([coarse_pos[:2], two, coarse_pos[3:]]), np.array([-1, 0, 1, 2, 3, 0, 5]))
    fewer = graft(*many, grid, np.array([[0.37, 0.5, 0.0], [0.39, 0.5, 0.0]]), np.array([-1, 0]), merge=0.005)
    assert np.array_equal(fewer[0], many[0])
    inside = np.array([False, True, True, False, True])
    assert list(subtree_inside(np.array([-1, 0, 1, 0, 3]), inside)) == [False, True, True, False, True]
    assert list(subtree_inside(np.array([-1, 0, 1, 2, 3]), inside)) == [False, False, False, False, True]


def test_graft_takes_a_cube_joint_on_a_coarse_joint_that_stays_for_it():
    from volskel.skeleton.detail import graft

    # the coarse root lies in the cube (it never goes): the cube's joint on it is the root
    pos = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0]])
    par = np.array([-1, 0])
    grid = crop_grid(np.zeros(3), 0.2, 32)
    cube = np.array([[0.001, 0.0, 0.0], [0.03, 0.0, 0.0], [0.06, 0.0, 0.0]])
    out_pos, out_par = graft(pos, par, grid, cube, np.array([-1, 0, 1]), merge=0.01)
    np.testing.assert_allclose(out_pos, [[0, 0, 0], [0.03, 0, 0], [0.06, 0, 0]])
    assert list(out_par) == [-1, 0, 1]


def _fingered_humanoid():
    """A T-posed capsule humanoid (+y up, +z front, metres) with three fingers of three joints on
    each hand: its mesh, its rig with the fingers, and a coarse rig with one joint mid-hand instead."""
    from volskel.data.primitives import capsule_between

    names, pos, par, radius = [], [], [], []

    def joint(name, p, parent, r):
        names.append(name), pos.append(p), par.append(names.index(parent) if parent else -1), radius.append(r)

    joint("hips", (0, 0.95, 0), None, 0.13)
    joint("spine", (0, 1.2, 0), "hips", 0.14)
    joint("neck", (0, 1.5, 0), "spine", 0.05)
    joint("head", (0, 1.6, 0), "neck", 0.1)
    joint("head_end", (0, 1.8, 0), "head", 0)
    for s, x in (("l", 1), ("r", -1)):
        joint(f"shoulder_{s}", (0.2 * x, 1.45, 0), "spine", 0.045)
        joint(f"elbow_{s}", (0.45 * x, 1.45, 0), f"shoulder_{s}", 0.04)
        joint(f"wrist_{s}", (0.65 * x, 1.45, 0), f"elbow_{s}", 0.035)
        for f, z in enumerate((-0.04, 0.0, 0.04)):
            for k in range(3):
                joint(f"finger{f}{k}_{s}", (0.72 * x + 0.04 * k * x, 1.45, z),
                      f"wrist_{s}" if k == 0 else f"finger{f}{k - 1}_{s}", 0.012 if k < 2 else 0)
        joint(f"hip_{s}", (0.1 * x, 0.9, 0), "hips", 0.07)
        joint(f"knee_{s}", (0.11 * x, 0.5, 0), f"hip_{s}", 0.05)
        joint(f"ankle_{s}", (0.12 * x, 0.08, 0), f"knee_{s}", 0.045)
        joint(f"toe_{s}", (0.12 * x, 0.03, 0.12), f"ankle_{s}", 0)
    pos, par = np.array(pos, float), np.array(par)
    parts = [capsule_between(pos[par[j]], pos[j], radius[par[j]], sections=16) for j in range(len(pos)) if par[j] >= 0]
    parts.append(capsule_between(pos[0], pos[1], 0.13, sections=16))
    mesh = trimesh.util.concatenate(parts)
    fine = Skeleton(names, pos, par)
    fingers = [j for j, n in enumerate(names) if n.startswith("finger")]
    coarse = fine.without(np.isin(np.arange(len(names)), fingers))
    hands = [coarse.index(f"wrist_{s}") for s in "lr"]
    mid = np.array([[0.74, 1.45, 0.0], [-0.74, 1.45, 0.0]])
    coarse = Skeleton(coarse.names + ["hand_l", "hand_r"], np.concatenate([coarse.positions, mid]),
                      np.concatenate([coarse.parents, hands]))
    return TriangleMesh(np.asarray(mesh.vertices), np.asarray(mesh.faces)), fine, coarse


def test_the_detail_stage_puts_fingers_on_a_coarse_tree():
    """Oracle maps (the rigs' own targets) through the whole prediction: the coarse tree has one
    joint per hand, the cubes give each hand its three fingers, mirrored, named, hung from the wrist."""
    from volskel.eval.oracle import OracleNet
    from volskel.pipeline import analyse, run_network_and_extract

    mesh, fine, coarse = _fingered_humanoid()
    feats, plane = analyse(mesh, 48)
    assert plane.symmetric
    to_canon = feats.normalization.to_canonical
    coarse_net = OracleNet(coarse.with_positions(to_canon(coarse.positions)), feats.grid, {"sigma": 2.5, "threshold": 0.35})
    detail_net = OracleNet(fine.with_positions(to_canon(fine.positions)), None, size=32)
    alone = run_network_and_extract(feats, plane, coarse_net).skeleton
    both = run_network_and_extract(feats, plane, coarse_net, detail=detail_net).skeleton
    fingers = fine.positions[[j for j, n in enumerate(fine.names) if n.startswith("finger")]]
    near = lambda skel: np.linalg.norm(fingers[:, None] - skel.positions[None], axis=-1).min(axis=1)  # noqa: E731
    assert near(alone).max() > 0.03  # the coarse tree alone: one joint in the hand
    assert near(both).max() < 0.012  # every finger joint found, within about 1.5 cube voxels (1.2 cm)
    # mirrored across the detected plane: every joint has a twin
    canon = to_canon(both.positions)
    assert np.linalg.norm(plane.reflect(canon)[:, None] - canon[None], axis=-1).min(axis=1).max() < 1e-9
    # each finger is a chain from the joint at the wrist
    wrist = np.argmin(np.linalg.norm(both.positions - [0.65, 1.45, 0], axis=1))
    assert np.linalg.norm(both.positions[wrist] - [0.65, 1.45, 0]) < 0.03
    bases = [np.argmin(np.linalg.norm(both.positions - fingers[3 * f], axis=1)) for f in range(3)]
    tips = [np.argmin(np.linalg.norm(both.positions - fingers[3 * f + 2], axis=1)) for f in range(3)]
    for b, t in zip(bases, tips):
        chain, j = [], t
        while j >= 0 and j != b:
            chain.append(j)
            j = both.parents[j]
        assert j == b and len(chain) == 2  # tip -> middle -> base
        k = both.parents[b]
        while k >= 0 and k != wrist:
            k = both.parents[k]
        assert k == wrist
    assert {"LeftUpperArm", "LeftHand", "LeftThumbDistal", "RightMiddleDistal"} <= set(both.names)


def test_the_fingers_get_the_profiles_names():
    from volskel.skeleton.naming import name_joints

    _, fine, _ = _fingered_humanoid()
    pos = fine.positions / 1.8  # canonical: the longest side 1
    names, parents, _ = name_joints(pos, fine.parents, pos[:, 0], None)
    by = dict(zip(names, range(len(names))))
    for side, s in (("Left", "l"), ("Right", "r")):  # the finger most to the front (+z) is the thumb
        for f, finger in ((2, "Thumb"), (1, "Index"), (0, "Middle")):
            got = [names[fine.index(f"finger{f}{k}_{s}")] for k in range(3)]
            want = [f"{side}{finger}{p}" for p in (("Metacarpal", "Proximal", "Distal") if finger == "Thumb"
                                                   else ("Proximal", "Intermediate", "Distal"))]
            assert got == want, (side, finger, got)
        assert names[fine.index(f"wrist_{s}")] == f"{side}Hand"
    assert parents[by["LeftIndexProximal"]] == by["LeftHand"]


def test_a_cube_stops_at_the_floor():
    from volskel.skeleton.detail import OVERHANG, within

    s = hand_and_foot()
    bounds = np.array([[-0.6, 0.0, -0.5], [0.6, 1.0, 0.5]])
    free = detail_centers(s.positions, s.parents, side=0.2)
    held = detail_centers(s.positions, s.parents, side=0.2, bounds=bounds)
    assert free[1, 1] < 0.0  # the toe's cube, pushed on down the leg, below the floor
    assert held[1, 1] == pytest.approx(0.1 - OVERHANG * 0.2)
    np.testing.assert_allclose(held[0], free[0])  # the hand's is inside the box
    # a box thinner than the cube on an axis: centred there
    flat = within(np.array([[0.3, 0.2, 0.05]]), np.array([[0, 0, 0], [1, 1, 0.02]]), 0.2)
    np.testing.assert_allclose(flat, [[0.3, 0.2, 0.01]])


def test_predict_with_a_detail_model(run_cli, tmp_path):
    """``volskel predict --detail MODEL``: a detail network (here the shipped model's first
    module at 32³) adds its cubes' joints to the rig; a missing one is one line and code 2."""
    torch = pytest.importorskip("torch")
    from pathlib import Path

    from volskel.model.export import export_onnx
    from volskel.model.hourglass import NetConfig, SkeletonNet

    state = torch.load(Path(__file__).resolve().parents[1] / "volskel" / "weights" / "model.pt", weights_only=False)
    net = SkeletonNet(NetConfig(**(state["net"] | {"grid": 32, "modules": 1})))
    net.load_state_dict({k: v for k, v in state["model"].items() if not k.startswith("hourglasses.")
                         or k.startswith("hourglasses.0.")})
    export_onnx(net, tmp_path / "detail.onnx", {"detail": {"side": 0.2}})
    example = Path(__file__).resolve().parents[1] / "examples" / "soup_humanoid.glb"
    code, out, err = run_cli("predict", example, "-o", tmp_path / "plain.txt")
    assert code == 0, err
    code, out, err = run_cli("predict", example, "-o", tmp_path / "detail.txt", "--detail", tmp_path / "detail.onnx")
    assert code == 0, err
    joints = [(tmp_path / f"{k}.txt").read_text().count("joints ") for k in ("plain", "detail")]
    assert joints[1] != joints[0] and min(joints) >= 10
    # the packaged detail model (experimental, opt-in) moves the joints of its cubes; the example's
    # hands are mittens and its feet plain, so it finds as many joints there as the coarse tree
    code, out, err = run_cli("predict", example, "-o", tmp_path / "shipped.txt", "--detail")
    assert code == 0, err
    shipped = (tmp_path / "shipped.txt").read_text()
    assert shipped != (tmp_path / "plain.txt").read_text() and "LeftHand " in shipped and "LeftToes " in shipped
    assert abs(shipped.count("joints ") - joints[0]) <= 2
    code, out, err = run_cli("predict", example, "-o", tmp_path / "x.txt", "--detail", tmp_path / "none.onnx")
    assert code == 2 and err.strip().startswith("volskel: error: no such model") and not (tmp_path / "x.txt").exists()


def test_cubes_computed_beside_each_other_are_those_computed_one_by_one(capsule_features):
    from volskel.features.crop import cube_features

    centers = np.array([[0.0, 0.11, -0.3], [0.0, 0.11, 0.0], [0.0, 0.11, 0.3]])
    together = cube_features(capsule_features, centers, 0.2, 16)
    for cube, c in zip(together, centers):
        alone = crop_features(capsule_features, c, 0.2, 16)
        np.testing.assert_array_equal(cube.channels, alone.channels)
        np.testing.assert_array_equal(cube.mask, alone.mask)
        assert cube.grid.voxel_size == alone.grid.voxel_size and np.allclose(cube.grid.origin, alone.grid.origin)
