"""The humans dataset (bodies, gear, levels, splits), posed copies of any rigged dataset, and the
shard builder's sharing of one mesh's features between its rigs.

anny (and its 2-minute model build) is not needed: :class:`FakeAnny` answers as an ``anny.Anny``
does (z up, facing −y, metres; bone heads, weights, phenotype parameters) for a capsule humanoid
named as MakeHuman's game-engine rig, with a coarser level that lacks the fingers. The last test
runs the real anny where its model data are already built.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.sparse as sp
import trimesh

torch = pytest.importorskip("torch")

from volskel.data.humans import bodies, build, outfits  # noqa: E402
from volskel.data.posing import limb_chains, pose_dataset, repose  # noqa: E402
from volskel.io.dataset import RigDataset  # noqa: E402
from volskel.rig import Skeleton  # noqa: E402
from volskel.skeleton.aliases import profile_joints  # noqa: E402

# (name, parent, head in anny's frame: x left, y back, z up; metres at height 0.5)
_BONES = [
    ("Root", None, (0, 0, 0.0)), ("pelvis", "Root", (0, 0, 0.95)), ("spine_01", "pelvis", (0, 0, 1.05)),
    ("spine_02", "spine_01", (0, 0, 1.2)), ("spine_03", "spine_02", (0, 0, 1.35)), ("neck_01", "spine_03", (0, 0, 1.5)),
    ("head", "neck_01", (0, 0, 1.6)),
]
for _s, _x in (("l", 1.0), ("r", -1.0)):
    _BONES += [(f"clavicle_{_s}", "spine_03", (0.05 * _x, 0, 1.45)), (f"upperarm_{_s}", f"clavicle_{_s}", (0.2 * _x, 0, 1.45)),
               (f"lowerarm_{_s}", f"upperarm_{_s}", (0.45 * _x, 0, 1.3)), (f"hand_{_s}", f"lowerarm_{_s}", (0.65 * _x, 0, 1.15)),
               (f"index_01_{_s}", f"hand_{_s}", (0.72 * _x, 0, 1.1)), (f"index_02_{_s}", f"index_01_{_s}", (0.76 * _x, 0, 1.07)),
               (f"thigh_{_s}", "pelvis", (0.1 * _x, 0, 0.9)), (f"calf_{_s}", f"thigh_{_s}", (0.11 * _x, 0, 0.5)),
               (f"foot_{_s}", f"calf_{_s}", (0.12 * _x, 0, 0.08)), (f"ball_{_s}", f"foot_{_s}", (0.12 * _x, -0.12, 0.03))]
_RADIUS = {"pelvis": 0.13, "spine_01": 0.13, "spine_02": 0.14, "spine_03": 0.14, "neck_01": 0.05, "head": 0.1,
           "clavicle": 0.05, "upperarm": 0.045, "lowerarm": 0.04, "hand": 0.035, "index_01": 0.012, "index_02": 0.01,
           "thigh": 0.07, "calf": 0.05, "foot": 0.045, "ball": 0.035}


def _capsule_body():
    """(V,3) vertices, (F,3) faces, (V,) owning bone of a capsule per bone (anny's frame)."""
    names = [b[0] for b in _BONES]
    heads = {n: np.array(h, float) for n, _, h in _BONES}
    parts, owner = [], []
    for j, (n, parent, h) in enumerate(_BONES):
        if n == "Root":
            continue
        kids = [c for c, p, _ in _BONES if p == n]
        tail = heads[kids[0]] if kids else heads[n] + (heads[n] - heads[parent]) * 0.6
        if n == "head":
            tail = heads[n] + [0, 0, 0.22]
        r = _RADIUS.get(n, _RADIUS.get(n.rsplit("_", 1)[0], 0.04))
        from volskel.data.primitives import capsule_between

        cap = capsule_between(heads[n], tail, r, sections=12)
        parts.append(cap)
        owner += [j] * len(cap.vertices)
    mesh = trimesh.util.concatenate(parts)
    return np.asarray(mesh.vertices), np.asarray(mesh.faces), np.asarray(owner), names, heads


class FakeAnny:
    """The part of ``anny.Anny`` volskel uses, for a capsule humanoid; ``drop`` names bones the
    level does not have (their vertices go to the parent)."""

    phenotype_labels = list(bodies.PHENOTYPES)
    dtype = torch.float64

    def __init__(self, drop=()):
        V, F, owner, names, heads = _capsule_body()
        keep = [n for n in names if n not in drop]
        parent_of = {n: p for n, p, _ in _BONES}
        to_kept = {}
        for n in names:
            k = n
            while k not in keep:
                k = parent_of[k]
            to_kept[n] = keep.index(k)
        self.bone_labels = keep
        self.bone_parents = [keep.index(parent_of[n]) if parent_of[n] else -1 for n in keep]
        # and, as anny's base mesh has, helper points on no face (a cage past the feet and the head)
        V = np.vstack([V, [[x, y, z] for x in (-0.3, 0.3) for y in (-0.2, 0.2) for z in (-0.05, 1.95)]])
        owner = np.r_[owner, np.full(8, names.index("pelvis"))]
        self._V, self._F, self._heads = V, F, np.array([heads[n] for n in keep])
        idx = np.array([to_kept[names[o]] for o in owner])
        self.vertex_bone_indices = torch.as_tensor(np.stack([idx, np.zeros_like(idx)], 1))
        self.vertex_bone_weights = torch.as_tensor(np.stack([np.ones(len(idx)), np.zeros(len(idx))], 1))

    def get_triangular_faces(self):
        return torch.as_tensor(self._F)

    def __call__(self, phenotype_kwargs):
        h = 1.0 + float(phenotype_kwargs["height"][0])  # taller bodies: a scale about the floor
        w = 0.7 + 0.6 * float(phenotype_kwargs["weight"][0])  # heavier: wider
        s = np.array([w * h, w * h, h])
        return {"rest_vertices": torch.as_tensor(self._V * s)[None], "rest_bone_heads": torch.as_tensor(self._heads * s)[None]}


FINGERS = [n for n, _, _ in _BONES if n.startswith("index")]


@pytest.fixture(scope="module")
def fake_models():
    return {"cmu_mb": FakeAnny(drop=FINGERS), "game_engine": FakeAnny()}


def test_body_in_volskels_frame_with_artist_rules(fake_models):
    body = bodies.make_body(fake_models, {k: 0.5 for k in bodies.PHENOTYPES})
    game = body.rigs["game_engine"]
    j = {n: game.positions[game.index(n)] for n in game.names}
    assert j["head"][1] > j["pelvis"][1] > j["foot_l"][1]          # +y up
    assert j["ball_l"][2] > j["foot_l"][2] + 0.1                    # toes in front: +z
    assert j["hand_l"][0] > 0.5 > -0.5 > j["hand_r"][0]             # the character's left at +x
    assert "Root" not in game.names and game.names[game.root] == "pelvis"  # the weightless floor root goes
    assert len(body.rigs["cmu_mb"]) == len(game) - len(FINGERS)
    np.testing.assert_allclose(np.asarray(game.weights.sum(axis=1)).ravel(), 1.0)
    m = trimesh.Trimesh(body.vertices, body.faces, process=False)
    assert m.volume > 0  # the axis change is a rotation: faces stay outward
    # the helper points are gone, from the mesh and the weights: every vertex lies on a face
    assert len(body.vertices) == len(fake_models["game_engine"]._V) - 8 == len(np.unique(body.faces))
    assert game.weights.shape[0] == len(body.vertices)
    assert np.ptp(body.vertices[:, 1]) == pytest.approx(1.5 * (1.6 + 0.22 + 0.1 + 0.035), rel=0.01)  # not 3.0


def _forced_gear(monkeypatch, **odds):
    monkeypatch.setattr(outfits, "GEAR_ODDS", {k: odds.get(k, 0.0) for k in outfits.GEAR_ODDS})
    monkeypatch.setattr(outfits, "SOUP_ODDS", odds.get("soup", 0.0))
    monkeypatch.setattr(outfits, "DECIMATE_ODDS", odds.get("decimate", 0.0))


def test_gear_moves_with_the_part_it_sits_on(fake_models, monkeypatch):
    from volskel.skin.pose import pose

    _forced_gear(monkeypatch, shirt=1.0, weapon=1.0, helmet=1.0, soup=1.0)
    body = bodies.make_body(fake_models, {k: 0.5 for k in bodies.PHENOTYPES})
    game = body.rigs["game_engine"]
    d = outfits.dress(body.vertices, body.faces, game, np.random.default_rng(3))
    assert {"shirt", "weapon", "helmet", "pieces"} <= set(d.gear)
    rig = d.rig(game)
    np.testing.assert_allclose(np.asarray(rig.weights.sum(axis=1)).ravel(), 1.0, atol=1e-9)
    assert rig.names == game.names  # gear has no joint of its own
    pieces = len(trimesh.Trimesh(d.vertices, d.faces, process=False).split(only_watertight=False))
    assert pieces > len(trimesh.Trimesh(body.vertices, body.faces, process=False).split(only_watertight=False))
    # the weapon (the last vertices but the helmet's...) is rigid in the right hand: turn the hand
    weapon = np.flatnonzero(np.asarray(rig.weights[:, rig.index("hand_r")].todense()).ravel() > 0.999)
    R = np.tile(np.eye(3), (len(rig), 1, 1))
    R[rig.index("hand_r")] = trimesh.transformations.rotation_matrix(0.8, [0, 0, 1])[:3, :3]
    v, _ = pose(d.vertices, rig, R)
    moved = np.linalg.norm(v[weapon] - d.vertices[weapon], axis=1)
    assert moved.max() > 0.05
    a, b = weapon[0], weapon[-1]
    assert np.isclose(np.linalg.norm(v[a] - v[b]), np.linalg.norm(d.vertices[a] - d.vertices[b]))
    # the shirt moves with the torso, not with the hands
    torso = rig.index("spine_02")
    assert np.asarray(rig.weights[len(body.vertices):, torso].sum()) > 0


def test_decimation_keeps_weights_and_game_counts(fake_models, monkeypatch):
    body = bodies.make_body(fake_models, {k: 0.5 for k in bodies.PHENOTYPES})
    d = outfits.Dressed(body.vertices, body.faces, sp.identity(len(body.vertices), format="csr"))
    small = outfits.decimate(d, len(body.faces) // 4)
    assert len(small.faces) < 0.3 * len(body.faces)
    rig = small.rig(body.rigs["game_engine"])
    np.testing.assert_allclose(np.asarray(rig.weights.sum(axis=1)).ravel(), 1.0, atol=1e-9)
    # a decimated vertex near the left hand still follows the left arm
    near = np.argmin(np.linalg.norm(small.vertices - rig.positions[rig.index("hand_l")], axis=1))
    dominant = rig.names[int(rig.weights[near].toarray().argmax())]
    assert dominant in ("hand_l", "lowerarm_l", "index_01_l")


@pytest.fixture(scope="module")
def humans_set(tmp_path_factory, fake_models):
    out = tmp_path_factory.mktemp("humans")
    summary = build.build_humans(out, count=2, seed=5, levels=("cmu_mb", "game_engine"), models=fake_models)
    return out, summary


def test_humans_build_levels_splits_links(humans_set):
    out, summary = humans_set
    assert summary["bodies"] == 2 and summary["models"] == 4
    assert summary["joints_per_level"] == {"cmu_mb": [22, 22, 22], "game_engine": [26, 26, 26]}
    data = RigDataset(out)
    split = data.splits
    assert split["test"] == ["human_5_00000_cmu_mb", "human_5_00000_game_engine"]  # by body: index mod 10
    assert split["val_game_engine"] == ["human_5_00001_game_engine"]
    meta = data.meta
    for b in ("human_5_00000", "human_5_00001"):
        coarse, fine = meta[f"{b}_cmu_mb"], meta[f"{b}_game_engine"]
        assert coarse["granularity"] > fine["granularity"] > 0  # the levels are ordered by the paper's g
        assert coarse["granularity_bare"] > fine["granularity_bare"] > 0
        assert coarse["body"] == fine["body"] == b and coarse["licence"].startswith("anny")
        a, c = data.mesh_path(f"{b}_cmu_mb"), data.mesh_path(f"{b}_game_engine")
        assert a.read_bytes() == c.read_bytes()  # one mesh, two rigs
        mesh, skel = data.load(f"{b}_game_engine")
        assert skel.weights.shape == (len(mesh.vertices), 26)


def test_humans_build_is_deterministic_and_resumable(humans_set, tmp_path, fake_models):
    out, _ = humans_set
    again = tmp_path / "again"
    build.build_humans(again, count=2, seed=5, levels=("cmu_mb", "game_engine"), models=fake_models)
    for sub in ("obj", "rig_info"):
        for p in sorted((out / sub).iterdir()):
            assert (again / sub / p.name).read_bytes() == p.read_bytes(), p.name
    before = (again / "rig_info" / "human_5_00000_cmu_mb.txt").stat().st_mtime_ns
    build.build_humans(again, count=3, seed=5, levels=("cmu_mb", "game_engine"), models=fake_models)
    assert (again / "rig_info" / "human_5_00000_cmu_mb.txt").stat().st_mtime_ns == before
    assert (again / "rig_info" / "human_5_00002_cmu_mb.txt").is_file()


def _bone_lengths(s: Skeleton) -> np.ndarray:
    b = s.bones
    return np.linalg.norm(s.positions[b[:, 1]] - s.positions[b[:, 0]], axis=1)


def test_repose_is_rigid_grounded_deterministic_and_shared_by_levels(humans_set):
    out, _ = humans_set
    data = RigDataset(out)
    upper = {}
    for level in ("cmu_mb", "game_engine"):
        mesh, skel = data.load(f"human_5_00001_{level}")
        V, F = np.asarray(mesh.vertices), np.asarray(mesh.faces)
        v, s, info = repose(V, F, skel, [0, 7, 0])
        assert info["kind"] == "humanoid"
        np.testing.assert_allclose(_bone_lengths(s), _bone_lengths(skel), atol=1e-9)  # joints by FK
        assert np.isclose(v[:, 1].min(), V[:, 1].min())                               # on the ground
        assert np.abs(v - V).max() > 0.05                                             # it did pose
        v2, s2, _ = repose(V, F, skel, [0, 7, 0])
        np.testing.assert_array_equal(v, v2)
        roles = profile_joints(s.names, s.parents)
        upper[level] = s.positions[roles["LeftLowerArm"]] - s.positions[roles["LeftUpperArm"]]
        if level == "game_engine":  # its named fingers curl as the hand's subtree does
            hand, f1, f2 = (skel.index(n) for n in ("hand_l", "index_01_l", "index_02_l"))
            bend = [np.degrees(np.arccos(np.clip(_unit_dot(q[f1] - q[hand], q[f2] - q[f1]), -1, 1)))
                    for q in (skel.positions, s.positions)]
            assert bend[1] > bend[0] + 3.0
    # the same seed poses every level of a body alike (the profile's parts draw the same numbers)
    cos = upper["cmu_mb"] @ upper["game_engine"] / np.linalg.norm(upper["cmu_mb"]) / np.linalg.norm(upper["game_engine"])
    assert cos > 0.999


def test_a_bone_through_another_part_is_seen_and_its_pose_rejected(humans_set):
    from volskel.data.posing import MAX_FAR_BONES, bones_in_far_parts

    data = RigDataset(humans_set[0])
    mesh, skel = data.load("human_5_00001_cmu_mb")
    V, F = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    assert bones_in_far_parts(V, skel) == 0.0  # at rest every bone lies in its own part
    # the left forearm and hand moved into the head (an arm through the head, as a posed copy of
    # an open game mesh had it): the forearm's samples lie nearest the head's vertices
    roles = profile_joints(skel.names, skel.parents)
    p = skel.positions.copy()
    head = p[roles["Head"]]
    p[roles["LeftLowerArm"]], p[roles["LeftHand"]] = head + [0.05, -0.02, 0.0], head + [-0.05, 0.02, 0.0]
    through = bones_in_far_parts(V, Skeleton(skel.names, p, skel.parents, skel.weights))
    assert through > MAX_FAR_BONES, through
    v, s, info = repose(V, F, skel, [0, 7, 0])  # a pose it keeps says how far its bones stray
    assert info["bones_in_far_parts"] <= MAX_FAR_BONES


def _unit_dot(a, b):
    return float(a @ b / np.linalg.norm(a) / np.linalg.norm(b))


def test_pose_dataset_splits_rejections_and_resume(humans_set, fake_models, monkeypatch, tmp_path):
    import shutil

    from volskel.data import posing

    out = tmp_path / "h"
    shutil.copytree(humans_set[0], out)
    report = pose_dataset(out, ["val"], copies=1, seed=0)
    assert report["val"]["posed"] == 2 and report["val"]["rejected"] == 0
    split = json.loads((out / "split.json").read_text())
    assert split["val_posed"] == ["human_5_00001_cmu_mb_posed0", "human_5_00001_game_engine_posed0"]
    assert split["val_cmu_mb_posed"] == ["human_5_00001_cmu_mb_posed0"]
    data = RigDataset(out)
    m = data.meta["human_5_00001_game_engine_posed0"]
    assert m["posed_from"] == "human_5_00001_game_engine" and m["level"] == "game_engine"
    mesh, skel = data.load("human_5_00001_game_engine_posed0")
    assert skel.weights is not None and len(mesh.vertices) == skel.weights.shape[0]
    stamp = data.rig_path("human_5_00001_game_engine_posed0").stat().st_mtime_ns
    pose_dataset(out, ["val"], copies=1, seed=0)
    assert data.rig_path("human_5_00001_game_engine_posed0").stat().st_mtime_ns == stamp  # kept
    monkeypatch.setattr(posing, "MAX_STRETCH", -1.0)  # every pose "tears": all rejected, none written
    report = pose_dataset(out, ["test"], copies=1, seed=0)
    assert report["test"] == {"models": 2, "posed": 0, "rejected": 2, "no_weights": 0, "rejection_rate": 1.0,
                              "mean_tries": None}
    assert "test_posed" not in json.loads((out / "split.json").read_text())
    # a rebuild after posing (more bodies) keeps the posed splits and the rest-pose ones rest
    # (before: the copies, in the meta with their origin's split, joined val and val_cmu_mb)
    build.build_humans(out, count=1, start=1, seed=5, levels=("cmu_mb", "game_engine"), models=fake_models)
    again = json.loads((out / "split.json").read_text())
    assert again["val"] == split["val"] and again["val_cmu_mb"] == split["val_cmu_mb"] == ["human_5_00001_cmu_mb"]
    assert again["val_posed"] == split["val_posed"] and again["val_cmu_mb_posed"] == split["val_cmu_mb_posed"]


def test_limb_chains_of_a_quadruped():
    # spine along z (+z front), four legs down, a tail behind, a neck up and forward
    names, pos, par = ["hips", "chest"], [(0, 1, 0), (0, 1, 1)], [-1, 0]
    for side in (1, -1):
        for base, at in ((0, 0.0), (1, 1.0)):
            k = len(names)
            names += [f"leg{k}a", f"leg{k}b", f"leg{k}c"]
            pos += [(0.2 * side, 0.9, at), (0.2 * side, 0.5, at), (0.2 * side, 0.05, at)]
            par += [base, k, k + 1]
    k = len(names)
    names += ["tail1", "tail2", "tail3", "neck1", "neck2", "head"]
    pos += [(0, 1, -0.2), (0, 1, -0.5), (0, 1, -0.8), (0, 1.2, 1.2), (0, 1.4, 1.4), (0, 1.6, 1.6)]
    par += [0, k, k + 1, 1, k + 3, k + 4]
    kinds = sorted(c.kind for c in limb_chains(Skeleton(names, np.array(pos, float), par)))
    assert kinds == ["leg", "leg", "leg", "leg", "neck", "other", "tail"]  # other: the hips-to-chest segment


def test_makehuman_names_read_as_the_profile():
    names = ["root", "spine05", "spine04", "spine03", "spine02", "spine01", "neck01", "head",
             "upperleg01.L", "upperleg02.L", "lowerleg01.L", "foot.L", "clavicle.L", "upperarm01.L", "upperarm02.L",
             "lowerarm01.L", "wrist.L"]
    parents = [-1, 0, 1, 2, 3, 4, 5, 6, 0, 8, 9, 10, 5, 12, 13, 14, 15]
    f = profile_joints(names, np.array(parents))
    named = {k: names[v] for k, v in f.items()}
    assert named["Hips"] == "root" and named["Head"] == "head" and named["Neck"] == "neck01"
    assert (named["Spine"], named["Chest"], named["UpperChest"]) == ("spine03", "spine02", "spine01")  # up the tree
    assert named["LeftUpperLeg"] == "upperleg01.L" and named["LeftLowerLeg"] == "lowerleg01.L"
    assert named["LeftUpperArm"] == "upperarm01.L" and named["LeftHand"] == "wrist.L"


def test_one_mesh_rigged_twice_has_its_features_computed_and_stored_once(humans_set, tmp_path):
    from volskel.data.shards import ShardReader, build_shards

    out, _ = humans_set
    summary = build_shards(out, tmp_path / "shards", grid=24, split="test", workers=1)
    assert summary["samples"] == 2 and summary["failed"] == 0
    r = ShardReader(tmp_path / "shards")
    a, b = r.read(0), r.read(1)
    assert b["features_key"] == a["key"]
    np.testing.assert_array_equal(a["features"], b["features"])
    assert len(a["positions"]) == 22 and len(b["positions"]) == 26
    assert a["granularity"] > b["granularity"]
    import zipfile

    with zipfile.ZipFile(tmp_path / "shards" / "shard_00000.npz") as z:
        assert sum(n.endswith("_features.npy") for n in z.namelist()) == 1


@pytest.mark.skipif(not bodies.anny_cache().is_dir() or not any(bodies.anny_cache().rglob("*.safetensors")),
                    reason="anny's model data are not built here (volskel data humans builds them once)")
def test_real_anny_body_at_every_level():
    pytest.importorskip("anny")
    models = bodies.load_models()
    body = bodies.make_body(models, {"gender": 0.2, "age": 0.8, "muscle": 0.5, "weight": 0.5, "height": 0.5,
                                     "proportions": 0.5})
    counts = {k: len(r) for k, r in body.rigs.items()}
    # the default level's tongue, root and three "special" joints weight only helper points: gone
    assert counts == {"cmu_mb": 31, "game_engine": 52, "mixamo": 52, "default": 135}
    assert len(body.vertices) == len(np.unique(body.faces)) == 13750  # of the base mesh's 19,158
    height = np.ptp(body.vertices[:, 1])
    assert 1.4 < height < 2.1
    for rig in body.rigs.values():
        roles = profile_joints(rig.names, rig.parents)
        assert rig.positions[roles["Head"], 1] > rig.positions[roles["Hips"], 1] > rig.positions[roles["LeftFoot"], 1]
        assert rig.positions[roles["LeftHand"], 0] > 0 > rig.positions[roles["RightHand"], 0]


def test_cli_errors_are_one_line(run_cli, tmp_path, monkeypatch):
    code, _, err = run_cli("data", "humans", "--out", tmp_path / "h", "--count", "1", "--levels", "rigify")
    assert code == 2 and "unknown level 'rigify'" in err and "Traceback" not in err
    monkeypatch.setitem(__import__("sys").modules, "anny", None)  # anny not installed
    code, _, err = run_cli("data", "humans", "--out", tmp_path / "h", "--count", "1")
    assert code == 2 and "pip install 'volskel[humans]'" in err and len(err.strip().splitlines()) == 1
    code, _, err = run_cli("data", "pose", tmp_path / "nothing")
    assert code == 2 and "no such dataset" in err


def test_a_rig_without_weights_is_counted_not_posed(tmp_path, run_cli):
    from volskel.data.primitives import capsule_between
    from volskel.io.rignet import format_rignet

    (tmp_path / "obj").mkdir()
    (tmp_path / "rig_info").mkdir()
    m = capsule_between([0, 0, 0], [0, 1, 0], 0.1)
    (tmp_path / "obj" / "a.obj").write_text("\n".join([f"v {x} {y} {z}" for x, y, z in m.vertices] +
                                                     [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in m.faces]))
    skel = Skeleton(["a", "b", "c"], np.array([[0, 0, 0], [0, 0.5, 0], [0, 1.0, 0]]), [-1, 0, 1])
    (tmp_path / "rig_info" / "a.txt").write_text(format_rignet(skel))
    (tmp_path / "split.json").write_text(json.dumps({"val": ["a"]}))
    code, out, _ = run_cli("data", "pose", tmp_path)
    assert code == 0 and '"no_weights": 1' in out and '"posed": 0' in out
