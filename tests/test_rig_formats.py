"""Round trips through every rig format keep names, positions (1e-6) and the tree."""

import numpy as np
import pytest
import trimesh

from rigs_util import biped, validate_gltf, with_weights
from volskel.errors import InputError
from volskel.io.bvh import format_bvh, parse_bvh, read_bvh, write_bvh
from volskel.io.gltf import read_gltf_rig, skinned_rest_pose, top_influences, write_glb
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


def check_bones_point_and_rest_is_unchanged(path, skel):
    """Every bone's +Y aims at a child within 1° (a leaf continues its parent's bone); the skinned
    mesh at rest equals the mesh within 1e-5 of its size; every frame is a proper rotation."""
    world, _, _, v, rest = skinned_rest_pose(path)
    rot = world[:, :3, :3]
    np.testing.assert_allclose(rot @ rot.transpose(0, 2, 1), np.tile(np.eye(3), (len(rot), 1, 1)), atol=1e-6)
    assert np.all(np.linalg.det(rot) > 0.999)
    np.testing.assert_allclose(world[:, :3, 3], skel.positions, atol=1e-6 * np.ptp(skel.positions))
    for j in range(len(skel)):
        kids = skel.children(j)
        p = skel.parents[j]
        target = skel.positions[kids] - skel.positions[j] if len(kids) else (skel.positions[j] - skel.positions[p])[None]
        target = target / np.linalg.norm(target, axis=1, keepdims=True)
        angle = np.degrees(np.arccos(np.clip(target @ rot[j][:, 1], -1, 1))).min()
        assert angle < 1.0, (skel.names[j], angle)
    assert np.abs(rest - v).max() <= 1e-5 * np.ptp(v, axis=0).max()


def test_glb_bones_point_at_their_children_and_the_rest_pose_is_the_mesh(tmp_path, body):
    v, f = body
    s = with_weights(biped(), v)
    write_glb(tmp_path / "rig.glb", v, f, s)
    check_bones_point_and_rest_is_unchanged(tmp_path / "rig.glb", s)
    same_tree(s, read_gltf_rig(tmp_path / "rig.glb")[2])
    world = skinned_rest_pose(tmp_path / "rig.glb")[0]
    # the spine (the biggest subtree), not a leg, is what the hips point at; the roll keeps X left
    hips = s.index("hips")
    np.testing.assert_allclose(world[hips, :3, 1], [0, 1, 0], atol=1e-9)
    np.testing.assert_allclose(world[s.index("l_leg"), :3, 0] @ [1, 0, 0], 1.0, atol=0.05)
    summary = validate_gltf(tmp_path / "rig.glb")
    assert summary["numErrors"] == 0, summary


def test_glb_roll_follows_the_characters_frame(tmp_path, body):
    v, f = body
    s = with_weights(biped(), v)
    # the same character lying along z with its left at -y: X of the vertical-in-character bones must follow
    turn = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # rig frame -> rotated frame
    rotated = type(s)(s.names, s.positions @ turn.T, s.parents, s.weights)
    character = np.eye(3) @ turn.T  # rows: the character's left, up, front in the rotated frame
    write_glb(tmp_path / "r.glb", v @ turn.T, f, rotated, character=character)
    check_bones_point_and_rest_is_unchanged(tmp_path / "r.glb", rotated)
    world = skinned_rest_pose(tmp_path / "r.glb")[0]
    np.testing.assert_allclose(world[s.index("spine"), :3, 0], character[0], atol=1e-9)


def test_glb_tolerates_a_zero_length_bone(tmp_path, body):
    v, f = body
    s = biped()
    pos = s.positions.copy()
    pos[s.index("spine")] = pos[s.index("hips")]  # the generator's hips/spine_01 case
    s = with_weights(type(s)(s.names, pos, s.parents), v)
    write_glb(tmp_path / "z.glb", v, f, s)
    world, ibm, *_ = skinned_rest_pose(tmp_path / "z.glb")
    assert np.isfinite(world).all() and np.isfinite(ibm).all()


def test_bvh_plays_back_as_the_rest_pose_with_the_root_in_place(tmp_path):
    from volskel.io.bvh import read_bvh_motion

    s = biped()
    s = type(s)(s.names, s.positions + [3.0, 0.5, -2.0], s.parents)
    write_bvh(s, tmp_path / "rig.bvh")
    motion = read_bvh_motion(tmp_path / "rig.bvh")
    assert motion.motion.shape == (1, 6 + 3 * (len(s) - 1))
    np.testing.assert_allclose(motion.motion[0, :3], s.positions[s.root])  # the root stays where it is
    np.testing.assert_allclose(motion.joint_positions()[0], s.positions, atol=1e-9)


def test_bvh_motion_applies_rotations_in_channel_order():
    from volskel.io.bvh import parse_bvh_motion

    text = format_bvh(biped()).split("MOTION")[0] + "MOTION\nFrames: 2\nFrame Time: 0.1\n"
    n = 6 + 3 * 6
    still = [0.0, 1.0, 0.0] + [0.0] * (n - 3)
    turned = list(still)
    turned[3] = 90.0  # the root's Zrotation: +90° about z takes +y to -x
    text += " ".join(map(str, still)) + "\n" + " ".join(map(str, turned)) + "\n"
    m = parse_bvh_motion(text)
    pos = m.joint_positions()
    np.testing.assert_allclose(pos[0], biped().positions, atol=1e-9)
    head = m.skeleton.index("head")
    np.testing.assert_allclose(pos[1, head], [-1.0, 1.0, 0.0], atol=1e-9)  # 1 above the hips -> 1 to -x
    with pytest.raises(InputError, match="truncated BVH motion"):
        parse_bvh_motion(text.rsplit("\n", 2)[0])
