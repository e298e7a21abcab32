"""0 A.D. import: PMD parsing, the frame conversion and the joint rules, on hand-made fixtures."""

from pathlib import Path

import igl
import numpy as np
import pytest
import trimesh

from volskel.data.zeroad.convert import HELPER_BONE, _swap_side, convert_pmd
from volskel.data.zeroad.pmd import PMD, parse_pmd, write_pmd
from volskel.data.zeroad.skeletons import parse_skeleton_xml
from volskel.errors import InputError

DATASET = Path(__file__).resolve().parents[1] / "data" / "zeroad"

XML = b"""<skeletons><standard_skeleton id="Test" title="Test">
  <bone name="root">
    <bone name="body">
      <bone name="head"><bone name="head_tip"/></bone>
      <bone name="tail"><bone name="tail_tip"/></bone>
      <bone name="weapon_R"/>
    </bone>
  </bone>
  <bone name="missing_bone"/>
</standard_skeleton></skeletons>"""


def fixture_pmd(face_game_front=True):
    """A capsule 'animal' along z in the game frame (facing -z), with 8 standard bones:
    root (ground helper, no weight), body, head, head_tip (leaf, inside), tail, tail_tip (leaf,
    outside the mesh), weapon_R (prop), missing_bone (identity)."""
    cap = trimesh.creation.capsule(height=2.0, radius=0.4, count=[16, 16])  # along z
    cap.apply_translation([0, 1.0, 0])
    v = np.asarray(cap.vertices)
    s = -1.0 if face_game_front else 1.0  # the head is at s*z
    bones_t = np.array([[0, 0, 0], [0, 1, 0], [0, 1, s * 0.8], [0, 1, s * 1.3], [0, 1, -s * 0.8], [0, 1, -s * 2.5],
                        [0.5, 1, 0], [0, 0, 0]], float)
    q = np.tile([0, 0, 0, 1.0], (8, 1))
    q[0] = [0, 0, 0.3826834, 0.9238795]  # the ground root is rotated: present, but carries no weight
    q[6] = [0, 0.7071068, 0, 0.7071068]
    q[7] = [0, 0, 0, -1.0]  # identity stored with w = -1
    bi = np.full((len(v), 4), -1)
    bw = np.zeros((len(v), 4), np.float32)
    head = v[:, 2] * s > 1.05  # the caps; the ring at |z| = 1 belongs to the body
    bi[:, 0] = np.where(head, 2, np.where(v[:, 2] * s < -1.05, 4, 1))
    bw[:, 0] = 1.0
    # PMD's real winding: clockwise seen from outside in these (left-handed game) coordinates,
    # i.e. negative signed volume when read as right-handed, as every 0 A.D. mesh has
    faces = np.asarray(cap.faces)[:, ::-1]
    assert trimesh.Trimesh(v, faces, process=False).volume < 0
    return PMD(4, v, np.asarray(cap.vertex_normals), np.zeros((len(v), 1, 2), np.float32), bi, bw,
               faces, bones_t, q, [("prop_head", np.zeros(3), np.array([0, 0, 0, 1.0]), 2)])


def test_pmd_roundtrip_and_exact_end():
    p = fixture_pmd()
    data = write_pmd(p)
    q = parse_pmd(data)
    np.testing.assert_allclose(q.positions, p.positions, atol=1e-6)
    np.testing.assert_array_equal(q.faces, p.faces)
    np.testing.assert_array_equal(q.bone_index, p.bone_index)
    np.testing.assert_allclose(q.bone_translation, p.bone_translation, atol=1e-6)
    assert q.props[0][0] == "prop_head" and q.props[0][3] == 2
    assert q.uvs.shape == (len(p.positions), 1, 2)
    with pytest.raises(InputError, match="data size"):
        parse_pmd(data + b"\0")
    with pytest.raises(InputError, match="not a PMD"):
        parse_pmd(b"PSMX" + data[4:])
    bad = bytearray(data)
    bad[8:12] = (len(data) - 12 + 4).to_bytes(4, "little")
    with pytest.raises(InputError):
        parse_pmd(bytes(bad) + b"\0\0\0\0\0")


def test_standard_skeleton_depth_first_order():
    (s,) = parse_skeleton_xml(XML, "test.xml")
    assert s.names == ("root", "body", "head", "head_tip", "tail", "tail_tip", "weapon_R", "missing_bone")
    assert list(s.parents) == [-1, 0, 1, 2, 1, 4, 1, -1]
    assert list(np.flatnonzero(s.is_leaf())) == [3, 5, 6, 7]


def test_joint_rules_and_frame():
    (s,) = parse_skeleton_xml(XML, "test.xml")
    rig = convert_pmd(fixture_pmd(), "animal", [s])
    names = rig.skeleton.names
    # weighted: body, head, tail; leaf inside: head_tip; dropped: root (no weight), tail_tip
    # (outside), weapon_R (prop), missing_bone (identity)
    assert names == ["body", "head", "head_tip", "tail"]
    assert rig.skeleton.root == 0 and list(rig.skeleton.parents) == [-1, 0, 1, 0]
    # game faces -z: after conversion the head is at +z, and no turn was needed
    assert not rig.turned
    assert rig.skeleton.positions[1, 2] > 0.5
    # faces come out outward: positive signed volume, winding number +1 at the joints
    assert trimesh.Trimesh(rig.vertices, rig.faces, process=False).volume > 0
    w = igl.fast_winding_number(rig.vertices, rig.faces.astype(np.int64), rig.skeleton.positions)
    np.testing.assert_allclose(w, 1.0, atol=0.05)
    # weights rows sum to 1 and follow the body parts
    W = rig.skeleton.weights.toarray()
    np.testing.assert_allclose(W.sum(axis=1), 1)
    assert W[rig.vertices[:, 2] > 1.05, 1].min() == 1.0


def test_model_authored_facing_the_other_way_is_turned():
    (s,) = parse_skeleton_xml(XML, "test.xml")
    rig = convert_pmd(fixture_pmd(face_game_front=False), "animal", [s])
    assert rig.turned
    assert rig.skeleton.positions[rig.skeleton.index("head"), 2] > 0.5
    assert trimesh.Trimesh(rig.vertices, rig.faces, process=False).volume > 0


def test_side_names_and_helpers():
    assert _swap_side("Bovidae_FrontCalf_left") == "Bovidae_FrontCalf_right"
    assert _swap_side("leg_L") == "leg_R" and _swap_side("r_ear") == "l_ear" and _swap_side("Lion") == "Lion"
    for n in ("weapon_R", "shield", "helmet", "neck_guard", "ammo", "knee_L", "Elephantidae_HandIK_R"):
        assert HELPER_BONE.search(n), n
    for n in ("hip", "spine1", "head", "forearm_L", "tail_tip"):
        assert not HELPER_BONE.search(n), n


@pytest.mark.skipif(not (DATASET / "meta.json").is_file(), reason="needs data/zeroad (volskel data zeroad)")
def test_real_package_output_is_outward():
    """Every converted 0 A.D. mesh has positive signed volume and w = +1 at most of its joints
    (game meshes are open and layered, so a few joints sit in gaps)."""
    from volskel.io.dataset import RigDataset

    ds = RigDataset(DATASET)
    for mid in ds.ids():
        mesh, rig = ds.load(mid)
        v, f = np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64)
        assert trimesh.Trimesh(v, f, process=False).volume > 0, mid
        w = igl.fast_winding_number(v, f, rig.positions)
        assert np.median(w) > 0.5, mid
