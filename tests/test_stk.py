"""SuperTuxKart import: the .spm format, the driver/kart separation, licences, the build's
skips, and (when built) the real dataset's orientation."""

import json
from pathlib import Path

import igl
import numpy as np
import pytest
import trimesh

from volskel.data.stk import build as stk_build
from volskel.data.stk.convert import convert_spm
from volskel.data.stk.spm import format_spm, parse_spm
from volskel.errors import InputError

DATASET = Path(__file__).resolve().parents[1] / "data" / "stk"


def lrs(loc, quat=(0, 0, 0, 1), scale=(1, 1, 1)):
    return np.array([*loc, *quat, *scale], float)


def driver_in_kart():
    """A kart box (bone Car) with a driver on it: a body capsule (bone Body), a head sphere
    (bone Head) and a right arm (bone Arm.R, at +x: the game's frame is left-handed, x to the
    character's right). Faces wound outward as the file reads in right-handed coordinates.
    Frame 0 is the rest pose; frame 10 lifts the head by 0.25."""
    kart = trimesh.creation.box(extents=[1.2, 0.3, 1.6])
    kart.apply_translation([0, 0.15, 0])
    body = trimesh.creation.capsule(height=0.6, radius=0.25, count=[12, 12])
    body.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    body.apply_translation([0, 0.8, 0])
    head = trimesh.creation.icosphere(2, radius=0.2)
    head.apply_translation([0, 1.35, 0])
    arm = trimesh.creation.capsule(height=0.4, radius=0.07, count=[8, 8])
    arm.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    arm.apply_translation([0.5, 1.0, 0])
    parts = [kart, body, head, arm]
    v = np.vstack([p.vertices for p in parts])
    offsets = np.cumsum([0] + [len(p.vertices) for p in parts])
    f = np.vstack([p.faces + o for p, o in zip(parts, offsets)])
    owner = np.repeat([0, 1, 2, 3], [len(p.vertices) for p in parts])
    joints = np.full((len(v), 4), -1)
    joints[:, 0] = owner
    weights = np.zeros((len(v), 4))
    weights[:, 0] = 1.0
    names = ["Car", "Body", "Head", "Arm.R"]
    parents = np.array([-1, -1, 1, 1])
    world = np.array([[0, 0.15, 0], [0, 0.6, 0], [0, 1.2, 0], [0.3, 1.0, 0]])
    local = world - np.where(parents[:, None] >= 0, world[np.maximum(parents, 0)], 0)
    rest = np.array([lrs(x) for x in local])
    lifted = rest.copy()
    lifted[2, 1] += 0.25
    inverse_bind = np.array([lrs(-x) for x in world])
    return v, f, joints, weights, names, parents, inverse_bind, np.stack([rest, lifted]), [0, 10], len(kart.faces)


def test_spm_written_from_known_values_reads_back_exactly():
    v, f, j, w, names, parents, ibm, poses, frames, _ = driver_in_kart()
    data = format_spm(v, f, j, w, names, parents, ibm, poses, frames)
    m = parse_spm(data)
    np.testing.assert_allclose(m.vertices, v.astype(np.float32))
    np.testing.assert_array_equal(m.faces, f)
    np.testing.assert_array_equal(m.joints, j)
    np.testing.assert_array_equal(m.weights, w)  # 0 and 1 are exact in half floats
    a = m.armatures[0]
    assert a.names == names and a.used == 4 and a.frames.tolist() == [0, 10]
    np.testing.assert_array_equal(a.parents, parents)
    np.testing.assert_allclose(a.world(0)[:, :3, 3], [[0, 0.15, 0], [0, 0.6, 0], [0, 1.2, 0], [0.3, 1.0, 0]], atol=1e-6)
    np.testing.assert_allclose(a.world(10)[2, :3, 3], [0, 1.45, 0], atol=1e-6)  # the lifted head
    np.testing.assert_allclose(a.inverse_bind[3, :3, 3], [-0.3, -1.0, 0], atol=1e-6)


@pytest.mark.parametrize("broken, message", [(b"XX", "not an .spm"), (b"SP\x10\x00", "unsupported .spm version"),
                                             (b"SP\x08\x00", "space-partitioned")])
def test_spm_errors(broken, message):
    with pytest.raises(InputError, match=message):
        parse_spm(broken + b"\x00" * 64)


def test_truncated_spm_is_one_clear_error():
    data = format_spm(*driver_in_kart()[:9])
    with pytest.raises(InputError, match="truncated"):
        parse_spm(data[: len(data) // 2])


def test_the_driver_is_kept_without_its_kart_in_a_right_handed_frame():
    v, f, j, w, names, parents, ibm, poses, frames, kart_faces = driver_in_kart()
    rig = convert_spm(parse_spm(format_spm(v, f, j, w, names, parents, ibm, poses, frames)))
    assert not isinstance(rig, str), rig
    assert rig.dropped_faces == kart_faces and "Car" in rig.dropped_bones
    assert len(rig.faces) == len(f) - kart_faces
    assert np.abs(rig.vertices[:, 2]).max() < 0.3  # nothing of the kart box (z to ±0.8) is left
    s = rig.skeleton
    assert {"Body", "Head", "Arm.R"} <= set(s.names) and "Car" not in s.names
    # mirrored x: the character's right arm is at -x, its left would be at +x
    assert s.positions[s.index("Arm.R"), 0] < -0.2 and rig.vertices[:, 0].min() < -0.5
    assert trimesh.Trimesh(rig.vertices, rig.faces, process=False).volume > 0 and not rig.flipped
    w_at_joints = igl.winding_number(rig.vertices, rig.faces, s.positions)
    assert np.all(w_at_joints > 0.5)
    # the leaf bones' ends (head top, hand) are added inside the mesh, carrying no weight
    assert "Head_end" in s.names and s.positions[s.index("Head_end"), 1] > 1.3
    assert s.weights[:, s.index("Head_end")].nnz == 0
    np.testing.assert_allclose(np.asarray(s.weights.sum(axis=1)).ravel(), 1.0, atol=1e-9)
    assert s.parents[s.index("Head")] == s.index("Body")


def test_a_file_with_no_character_bones_is_skipped_with_its_reason():
    v, f, j, w, names, parents, ibm, poses, frames, _ = driver_in_kart()
    j = np.where(j >= 0, 0, -1)  # everything weighted to the kart
    assert "faces are weighted to character bones" in convert_spm(parse_spm(format_spm(v, f, j, w, names, parents, ibm, poses, frames)))


COPYRIGHT = """Format: https://www.debian.org/doc/packaging-manuals/copyright-format/1.0/

Files: *
Copyright: 2006-2022 SuperTuxKart-Team
License: GPL-3+

Files: data/karts/tux/*
Copyright: 2010 Some Artist
 2012 Another
License: CC-BY-SA-3.0
 The text of the licence.

Files: data/karts/tux/tux_icon.png
Copyright: 2015 Icon Maker
License: CC0-1.0
"""


def test_licence_of_a_file_is_the_last_matching_paragraph():
    paragraphs = stk_build.licences(COPYRIGHT)
    assert stk_build.licence_of("data/karts/tux/tux.spm", paragraphs) == ("CC-BY-SA-3.0", "2010 Some Artist")
    assert stk_build.licence_of("data/karts/tux/tux_icon.png", paragraphs)[0] == "CC0-1.0"
    assert stk_build.licence_of("data/models/flag.spm", paragraphs)[0] == "GPL-3+"


def test_build_writes_the_dataset_and_says_why_it_skipped_each_file(tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    root = cache / "unpacked"
    data = root / stk_build.DATA_IN_DEB
    (data / "karts" / "tux").mkdir(parents=True)
    (data / "models").mkdir(parents=True)
    fixture = driver_in_kart()[:9]
    (data / "karts" / "tux" / "tux.spm").write_bytes(format_spm(*fixture))
    (data / "models" / "flag.spm").write_bytes(format_spm(*fixture))
    (data / "models" / "new_thing.spm").write_bytes(format_spm(*fixture))
    copyright_file = root / stk_build.COPYRIGHT_IN_DEB
    copyright_file.parent.mkdir(parents=True)
    copyright_file.write_text(COPYRIGHT)
    (root / ".complete").write_text("fixture")
    monkeypatch.setattr(stk_build, "CHARACTERS", {"karts/tux/tux.spm": ("tux", "tux", "human")})
    monkeypatch.setattr(stk_build, "NOT_USED", {"models/flag.spm": "a flag"})
    split = tmp_path / "split.json"
    split.write_text(json.dumps({"val_characters": ["tux"]}))
    monkeypatch.setattr(stk_build, "SPLIT_FILE", split)
    summary = stk_build.build_stk(tmp_path / "out", cache)
    assert summary["models"] == 1 and summary["per_split"] == {"train": 0, "val": 1}
    meta = json.loads((tmp_path / "out" / "meta.json").read_text())
    assert meta["models"]["tux"]["licence"] == "CC-BY-SA-3.0" and meta["models"]["tux"]["character"] == "tux"
    assert meta["skipped"] == {"models/flag.spm": "a flag", "models/new_thing.spm": "not in the list of characters checked by eye"}
    assert (tmp_path / "out" / "check" / "tux.png").stat().st_size > 5000
    from volskel.io.dataset import RigDataset

    d = RigDataset(tmp_path / "out")
    assert d.ids("val") == ["tux"] and d.category("tux") == "human"


def test_every_listed_file_has_one_decision():
    assert not set(stk_build.CHARACTERS) & set(stk_build.NOT_USED)
    ids = [v[0] for v in stk_build.CHARACTERS.values()]
    assert len(set(ids)) == len(ids)
    val = set(json.loads(stk_build.SPLIT_FILE.read_text())["val_characters"])
    characters = {v[1] for v in stk_build.CHARACTERS.values()}
    assert val <= characters and characters - val


@pytest.mark.skipif(not (DATASET / "meta.json").is_file(), reason="run `volskel data stk --out data/stk` first")
def test_real_stk_meshes_are_outward_with_their_joints_inside():
    from volskel.io.dataset import RigDataset
    from volskel.io.mesh import load_mesh
    from volskel.io.rignet import read_rignet

    d = RigDataset(DATASET)
    for i in d.ids():
        m = load_mesh(d.mesh_path(i))
        s = read_rignet(d.rig_path(i))
        v, f = np.asarray(m.vertices), np.asarray(m.faces)
        tri = v[f]
        assert np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() > 0, i
        w = igl.winding_number(v, f, s.positions)
        assert np.median(w) > 0.9 and (w > 0.5).mean() >= 0.75, (i, np.median(w), (w > 0.5).mean())
