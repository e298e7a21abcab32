"""Round trips through every rig format keep names, positions (1e-6) and the tree."""

import numpy as np
import pytest
import trimesh

from rigs_util import biped, validate_gltf, with_weights
from volskel.errors import InputError
from volskel.io.bvh import format_bvh, parse_bvh, read_bvh, write_bvh
from volskel.io.gltf import read_gltf_rig, top_influences, write_glb
from volskel.io.rignet import parse_rignet, read_rignet, write_rignet
from volskel.io.rigs import read_skeleton, write_rig


def same_tree(a, b, atol=1e-6):
    assert a.names == b.names
    np.testing.assert_allclose(a.positions, b.positions, atol=atol)
    np.testing.assert_array_equal(a.parents, b.parents)


@pytest.fixture
def body():
    m = trimesh.creation.capsule(height=1.6, radius=0.3)
    m.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    m.apply_translation([0, 1.0, 0])
    return np.asarray(m.vertices), np.asarray(m.faces)


def test_rignet_roundtrip_with_skin(tmp_path, body):
    v, f = body
    s = with_weights(biped(), v)
    p = tmp_path / "rig.txt"
    write_rignet(s, p)
    t = read_rignet(p, n_vertices=len(v))
    same_tree(s, t)
    np.testing.assert_allclose(t.weights.toarray(), s.weights.toarray(), atol=1e-6)
    text = p.read_text().splitlines()
    assert text[0].startswith("joints hips ") and "root hips" in text and "hier hips spine" in text
    assert any(line.startswith("skin 0 ") for line in text)


def test_rignet_parse_errors():
    with pytest.raises(InputError, match="unknown joint"):
        parse_rignet("joints a 0 0 0\nroot a\nhier a b\n")
    with pytest.raises(InputError, match="cannot parse"):
        parse_rignet("joints a 0 0\n")
    with pytest.raises(InputError, match="exactly one root"):
        parse_rignet("joints a 0 0 0\njoints b 1 0 0\nroot a\n")


def test_bvh_roundtrip(tmp_path):
    s = biped()
    p = tmp_path / "rig.bvh"
    write_bvh(s, p)
    same_tree(s, read_bvh(p))
    text = p.read_text()
    assert text.startswith("HIERARCHY\nROOT hips") and "End Site" in text and "MOTION\nFrames: 1" in text


def test_bvh_end_site_with_length_becomes_a_joint():
    text = format_bvh(biped()).replace("OFFSET 0.0 0.0 0.0", "OFFSET 0.0 0.25 0.0", 1)
    s = parse_bvh(text)
    assert "head_end" in s.names
    np.testing.assert_allclose(s.positions[s.index("head_end")], [0, 2.25, 0])


def test_glb_roundtrip_skinned_and_valid(tmp_path, body):
    v, f = body
    s = with_weights(biped(), v)
    p = tmp_path / "rig.glb"
    write_glb(p, v, f, s)
    issues = validate_gltf(p)
    assert issues["numErrors"] == 0, issues["messages"]
    assert issues["numWarnings"] == 0, issues["messages"]
    v2, f2, t = read_gltf_rig(p)
    same_tree(s, t)
    np.testing.assert_allclose(v2, v, atol=1e-6)
    np.testing.assert_array_equal(f2, f)
    ref_idx, ref_w = top_influences(s.weights)
    dense = np.zeros_like(s.weights.toarray())
    np.add.at(dense, (np.arange(len(dense))[:, None], ref_idx), ref_w)  # unused slots: joint 0, weight 0
    np.testing.assert_allclose(t.weights.toarray(), dense, atol=1e-6)
    assert np.allclose(t.weights.sum(axis=1), 1, atol=1e-6)
    assert (t.weights.getnnz(axis=1) <= 4).all()


def test_glb_loadable_by_trimesh_and_pygltflib(tmp_path, body):
    import pygltflib

    v, f = body
    p = tmp_path / "rig.glb"
    write_glb(p, v, f, with_weights(biped(), v))
    scene = trimesh.load(p)
    assert sum(len(g.faces) for g in scene.geometry.values()) == len(f)
    doc = pygltflib.GLTF2().load(str(p))
    assert len(doc.skins) == 1 and len(doc.skins[0].joints) == 7
    assert [doc.nodes[j].name for j in doc.skins[0].joints] == biped().names


def test_glb_without_weights_is_a_node_hierarchy_beside_the_mesh(tmp_path, body):
    import pygltflib

    v, f = body
    p = tmp_path / "bare.glb"
    write_glb(p, v, f, biped())
    assert validate_gltf(p)["numErrors"] == 0
    doc = pygltflib.GLTF2().load(str(p))
    assert not doc.skins and len(doc.nodes) == 8 and len(doc.scenes[0].nodes) == 2


def test_write_rig_dispatch_and_read_skeleton(tmp_path, body):
    v, f = body
    s = with_weights(biped(), v)
    for ext in ("txt", "bvh", "glb"):
        p = tmp_path / f"r.{ext}"
        write_rig(p, s, v, f)
        same_tree(s, read_skeleton(p))
    with pytest.raises(InputError, match="unknown rig format"):
        write_rig(tmp_path / "r.fbx", s, v, f)


def test_top_influences_keeps_four_largest_normalized():
    import scipy.sparse as sp

    w = sp.csr_matrix(np.array([[0.1, 0.2, 0.3, 0.15, 0.25], [0, 0, 0, 0, 0], [0, 1.0, 0, 0, 0]]))
    idx, ww = top_influences(w)
    assert sorted(idx[0]) == [1, 2, 3, 4]
    np.testing.assert_allclose(ww.sum(axis=1), 1, atol=1e-7)
    np.testing.assert_allclose(ww[0], np.array([0.3, 0.25, 0.2, 0.15]) / 0.9, atol=1e-6)
    assert ww[1, 0] == 1.0 and idx[2, 0] == 1


def test_skinned_dae_through_assimp(tmp_path, body):
    """Skinned COLLADA (converted from our GLB by assimp itself) reads back the same rig."""
    from volskel.io import assimp
    from volskel.io.assimp_rig import read_assimp_rig

    v, f = body
    s = with_weights(biped(), v)
    glb = tmp_path / "rig.glb"
    write_glb(glb, v, f, s)
    for fmt, ext in (("collada", "dae"), ("fbxa", "fbx")):
        out = tmp_path / f"rig.{ext}"
        assimp.convert(str(glb), str(out), fmt)
        v2, f2, t = read_assimp_rig(out)
        order = [t.names.index(n) for n in s.names]
        np.testing.assert_allclose(t.positions[order], s.positions, atol=1e-5)
        # parents agree up to the joint order assimp chose
        assert [t.names[p] if p >= 0 else None for p in t.parents[order]] == \
               [s.names[p] if p >= 0 else None for p in s.parents]
        assert np.allclose(t.weights.sum(axis=1), 1, atol=1e-5)
        assert np.ptp(v2, axis=0) == pytest.approx(np.ptp(v, axis=0), abs=1e-5)
