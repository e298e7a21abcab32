"""OpenClonk import: the group format, welding OGRE's split vertices, the rig clean-up, the build's
outputs, and (when the package is in the cache) the real creatures."""

import json
import os
import shutil
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
import trimesh

from volskel.data.openclonk import build as oc_build
from volskel.data.openclonk.c4group import format_group, read_group
from volskel.errors import InputError
from volskel.rig import Skeleton

CACHE = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "volskel" / "openclonk"


def test_group_files_read_back_with_nested_groups():
    files = {"Clonk.ocd/Graphics.mesh": b"\x00\x10mesh" * 50, "Clonk.ocd/Clonk.skeleton": b"skel",
             "Animals.ocd/Fish.ocd/Graphics.mesh": b"fish", "Animals.ocd/Fish.ocd/Empty": b"", "Title.txt": b"Objects"}
    assert read_group(format_group(files)) == files


def _corrupt_entry(files):
    """A group whose first entry claims more bytes than the group holds."""
    raw = bytearray(zlib.decompress(b"\x1f\x8b" + format_group(files)[2:], wbits=31))
    struct.pack_into("<i", raw, 204 + 268, 10**6)
    return b"\x1e\x8c" + zlib.compress(bytes(raw), wbits=31)[2:]


@pytest.mark.parametrize("data, message", [
    (b"PK\x03\x04" + b"\0" * 300, "no group magic"),
    (format_group({"a": b"x" * 1000})[:40], "corrupted group"),
    (b"\x1e\x8c" + zlib.compress(b"\0" * 300, wbits=31)[2:], "bad header"),
    (_corrupt_entry({"a": b"x", "b": b"y"}), "entry 0"),
])
def test_a_bad_group_is_one_clear_error(data, message):
    with pytest.raises(InputError, match=message):
        read_group(data, "Objects.ocd")


def loose_box_rig():
    """A 1×2×1 box (48 triangles) standing on y=0 as OGRE stores it: every triangle with its own three vertices.
    Joints: root at the bottom, `root_twin` at the root's head (no length: the same joint), `top`
    at y 1.1, `unused` (no weight), the vertices from mid-height up weighted to `top`, and a loose triangle
    inside with no weight."""
    box = trimesh.creation.box(extents=[1, 2, 1]).subdivide()
    box.apply_translation([0, 1, 0])
    chip = [[0.1, 1.5, 0.1], [0.3, 1.5, 0.1], [0.1, 1.7, 0.1]]  # a loose triangle inside, unweighted
    v = np.vstack([box.vertices[box.faces].reshape(-1, 3), chip])
    f = np.arange(len(v)).reshape(-1, 3)
    names = ["root", "root_twin", "top", "unused"]
    positions = np.array([[0, 0.05, 0], [0, 0.05, 0], [0, 1.1, 0], [0, 0.5, 0]])
    parents = np.array([-1, 0, 1, 0])
    w = np.zeros((len(v), 4))
    upper = v[:, 1] > 0.9
    w[upper, 2] = 1.0
    w[~upper, 0] = 0.5
    w[~upper, 1] = 0.5
    w[-3:] = 0.0
    return v, f, Skeleton(names, positions, parents, sp.csr_matrix(w)).validate()


def test_weld_merges_a_vertex_split_per_triangle():
    v, f, s = loose_box_rig()
    wv, wf, ww = oc_build.weld(v, f, s.weights.tocsr())
    assert len(v) == 147 and len(wv) == 29 and len(wf) == 49 and ww.shape == (29, 4)
    assert trimesh.Trimesh(wv, wf[:48], process=False).is_watertight
    np.testing.assert_allclose(ww.toarray()[wv[:, 1] > 1.9, 2], 1.0)


def test_convert_merges_lengthless_bones_drops_unused_ones_and_adds_leaf_ends():
    rig = oc_build.convert_ogre(*loose_box_rig())
    assert not isinstance(rig, str), rig
    s = rig.skeleton
    assert set(rig.dropped_bones) == {"root_twin", "unused"}
    assert s.names == ["root", "top", "top_end"]
    assert s.parents.tolist() == [-1, 0, 1]
    # the twin's half of the lower vertices went to the root, the end carries nothing, and the
    # unweighted vertices follow the root (as the game draws them: in the model's frame)
    W = s.weights.toarray()
    np.testing.assert_allclose(W.sum(axis=1), 1.0)
    chip = np.abs(rig.vertices[:, 2] - 0.1) < 1e-9
    assert chip.sum() == 3
    np.testing.assert_allclose(W[chip, 0], 1.0)
    np.testing.assert_allclose(W[rig.vertices[:, 1] < 0.5, 0], 1.0)
    assert W[:, 2].max() == 0 and 1.5 < s.positions[2, 1] < 2.0  # inside the box, above `top`
    assert len(rig.vertices) == 29 and not rig.flipped


def test_a_mesh_with_too_few_faces_is_skipped_with_its_reason():
    v, f, s = loose_box_rig()
    keep = f[:4].ravel()
    small = Skeleton(s.names, s.positions, s.parents, s.weights.tocsr()[keep]).validate()
    assert oc_build.convert_ogre(v[keep], np.arange(12).reshape(4, 3), small) == "only 4 faces"


def test_build_writes_the_dataset_with_every_model_in_test(tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    cache.mkdir()
    (cache / "Objects.ocd").write_bytes(format_group({"Box.ocd/Graphics.mesh": b"mesh", "Box.ocd/Box.skeleton": b"s",
                                                      "Small.ocd/Graphics.mesh": b"mesh"}))
    monkeypatch.setattr(oc_build, "CHARACTERS", {"Box.ocd/Graphics.mesh": ("box", "box", "other"),
                                                 "Small.ocd/Graphics.mesh": ("small", "small", "other")})
    monkeypatch.setattr(oc_build, "NOT_USED", {"Bat.ocd/Graphics.mesh": "format 1.41"})
    seen = []

    def fake_read(files, rel):
        seen.append((rel, sorted(files)))
        v, f, s = loose_box_rig()
        return (v, f, s) if rel.startswith("Box") else (v[:9], f[:3], Skeleton(
            s.names, s.positions, s.parents, s.weights.tocsr()[:9]).validate())

    monkeypatch.setattr(oc_build, "read_ogre_rig", fake_read)
    summary = oc_build.build_openclonk(tmp_path / "out", cache)
    assert summary["models"] == 1 and summary["skipped"] == 2
    meta = json.loads((tmp_path / "out" / "meta.json").read_text())
    assert meta["skipped"] == {"Bat.ocd/Graphics.mesh": "format 1.41", "Small.ocd/Graphics.mesh": "only 3 faces"}
    assert meta["models"]["box"]["split"] == "test" and "CC BY 3.0" in meta["models"]["box"]["licence"]
    assert json.loads((tmp_path / "out" / "split.json").read_text()) == {"test": ["box"]}
    assert (tmp_path / "out" / "check" / "box.png").stat().st_size > 5000
    from volskel.io.dataset import RigDataset

    d = RigDataset(tmp_path / "out")
    mesh, ref = d.load("box")
    assert len(mesh.vertices) == 29 and ref.names == ["root", "top", "top_end"] and d.category("box") == "other"


def test_build_says_which_listed_meshes_the_package_lacks(tmp_path):
    cache = tmp_path / "cache"
    cache.mkdir()
    (cache / "Objects.ocd").write_bytes(format_group({"Other.ocd/Graphics.mesh": b"mesh"}))
    with pytest.raises(InputError, match="not the OpenClonk 8.1 data"):
        oc_build.build_openclonk(tmp_path / "out", cache)


def test_every_listed_mesh_has_one_decision():
    assert not set(oc_build.CHARACTERS) & set(oc_build.NOT_USED)
    ids = [v[0] for v in oc_build.CHARACTERS.values()]
    assert len(set(ids)) == len(ids)


@pytest.mark.skipif(not (CACHE / "Objects.ocd").is_file(), reason="run `volskel data openclonk --out data/openclonk` first")
def test_real_creatures_face_front_with_their_joints_inside():
    import igl

    files = read_group((CACHE / "Objects.ocd").read_bytes())
    for rel, (mid, _, category) in oc_build.CHARACTERS.items():
        rig = oc_build.convert_ogre(*oc_build.read_ogre_rig(files, rel))
        assert not isinstance(rig, str), (mid, rig)
        s = rig.skeleton
        w = igl.winding_number(rig.vertices, rig.faces, s.positions)
        assert (w > 0.5).mean() >= 0.75, (mid, (w > 0.5).mean())
        np.testing.assert_allclose(np.asarray(s.weights.sum(axis=1)).ravel(), 1.0, atol=1e-6)
        if category == "human":  # +y up, the left hand at +x, the toes at +z
            assert s.positions[s.index("skeleton_arm_hand.L"), 0] > 0.3 * np.ptp(rig.vertices[:, 0]) / 2
            assert s.positions[s.index("skeleton_foot_tip.L"), 2] > s.positions[s.index("skeleton_foot_ball.L"), 2]
            assert s.positions[s.index("skeleton_head"), 1] > 0.6 * rig.vertices[:, 1].max()


@pytest.mark.skipif(shutil.which("dpkg-deb") is None, reason="needs dpkg-deb")
def test_a_file_that_is_not_a_debian_package_is_one_clear_error_and_leaves_nothing(tmp_path):
    fake = tmp_path / "openclonk-data_8.1-3_all.deb"
    fake.write_text("not a package")
    with pytest.raises(InputError, match="cannot open openclonk-data_8.1-3_all.deb"):
        oc_build.build_openclonk(tmp_path / "out", tmp_path / "cache", fake)
    assert list((tmp_path / "cache").iterdir()) == []
