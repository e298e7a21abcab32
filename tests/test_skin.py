import numpy as np
import pytest
import trimesh

from rigs_util import validate_gltf
from volskel.skin.pose import pose
from volskel.data.synth.generate import generate_character
from volskel.rig import Skeleton
from volskel.skin import geodesic_weights, skin_mesh


@pytest.fixture(scope="module")
def humanoid():
    V, F, S, _ = generate_character(3, 0, plan="humanoid")
    bare = Skeleton(S.names, S.positions, S.parents)
    W = geodesic_weights(V, F, bare)
    return V, F, Skeleton(S.names, S.positions, S.parents, W)


def test_weights_sum_to_one_with_at_most_four(humanoid):
    V, F, S = humanoid
    W = S.weights.toarray()
    np.testing.assert_allclose(W.sum(axis=1), 1.0, atol=1e-9)
    assert (np.count_nonzero(W, axis=1) <= 4).all() and W.min() >= 0


def test_rotating_one_joint_moves_its_bone_and_nothing_far(humanoid):
    V, F, S = humanoid
    j = S.index("l_forearm")  # the elbow: rotates the forearm and hand
    R = np.tile(np.eye(3), (len(S), 1, 1))
    R[j] = trimesh.transformations.rotation_matrix(np.radians(45), [0, 0, 1])[:3, :3]
    posed, _ = pose(V, S, R)
    moved = np.linalg.norm(posed - V, axis=1)
    nearest = np.linalg.norm(V[:, None] - S.positions[None], axis=-1).argmin(axis=1)
    hand = np.isin(nearest, [S.index("l_hand"), S.index("l_hand_end")])
    assert hand.sum() > 10
    # the hand swings about the elbow (forearm ~0.15 long: a 45° turn moves it ~0.1)
    assert moved[hand].min() > 0.03 and np.median(moved[hand]) > 0.08
    far = (V[:, 0] < 0.05)  # the right half of the body and the midline
    assert moved[far].max() < 1e-4
    W = S.weights.toarray()
    assert (W[far, j] == 0).all()


def test_disconnected_parts_bind_to_the_nearest_bone():
    V, F, S, _ = generate_character(3, 0, plan="humanoid")
    hat = trimesh.creation.box([0.05, 0.02, 0.05])
    head_top = S.positions[S.index("head")] + [0, 0.35, 0]  # floating above the head
    hat.apply_translation(head_top)
    V2 = np.concatenate([V, hat.vertices])
    F2 = np.concatenate([F, np.asarray(hat.faces) + len(V)])
    W = geodesic_weights(V2, F2, Skeleton(S.names, S.positions, S.parents)).toarray()
    hat_w = W[len(V):]
    np.testing.assert_allclose(hat_w.sum(axis=1), 1.0)
    top = hat_w.sum(axis=0).argmax()
    assert S.names[top].startswith(("head", "neck"))


def test_skinned_glb_is_valid(tmp_path, humanoid):
    from volskel.io.gltf import write_glb

    V, F, S = humanoid
    p = tmp_path / "skinned.glb"
    write_glb(p, V, F, S)
    assert validate_gltf(p)["numErrors"] == 0


def test_skin_command(tmp_path, run_cli, humanoid):
    from volskel.io.gltf import read_gltf_rig
    from volskel.io.rignet import write_rignet

    V, F, S = humanoid
    mesh = tmp_path / "m.obj"
    trimesh.Trimesh(V, F, process=False).export(mesh)
    rig = tmp_path / "m.txt"
    write_rignet(Skeleton(S.names, S.positions, S.parents), rig)
    code, out, err = run_cli("skin", mesh, rig, "-o", tmp_path / "out.glb")
    assert code == 0, err
    _, _, T = read_gltf_rig(tmp_path / "out.glb")
    assert T.names == S.names and np.allclose(T.weights.sum(axis=1), 1, atol=1e-6)


def test_features_lend_their_orientation_to_skinning(humanoid):
    """skin_mesh re-uses the features' outward winding instead of orienting the faces again: the
    same weights, on a copy whose faces are randomly flipped too (a wrong winding would make the
    winding-number solid hollow and the weights follow the surface, not the body)."""
    from conftest import as_mesh
    from volskel.features import compute_features

    V, F, S = humanoid
    bare = Skeleton(S.names, S.positions, S.parents)
    flip = np.random.default_rng(0).random(len(F)) < 0.5
    F_soup = np.where(flip[:, None], F[:, ::-1], F)
    mesh = as_mesh(trimesh.Trimesh(V, F_soup, process=False))
    feats = compute_features(mesh, grid=32)
    assert feats.source_vertex is not None and len(feats.faces) == len(F)
    outward = feats.source_vertex[feats.faces]
    np.testing.assert_array_equal(np.sort(outward, axis=1), np.sort(F, axis=1))  # the same triangles
    W_lent = skin_mesh(mesh, bare, feats).weights.toarray()
    np.testing.assert_allclose(W_lent, skin_mesh(mesh, bare).weights.toarray(), atol=1e-12)
    # and with the winding wrong on purpose the weights do change: the orientation is used
    W_wrong = geodesic_weights(V, F_soup, bare, outward_faces=F_soup).toarray()
    assert np.abs(W_wrong - W_lent).max() > 0.05


def test_the_marches_on_their_box_give_the_whole_grids_weights(monkeypatch):
    """Each fast march runs on the box the band can reach (the solid voxels and the seeds, plus
    the empty voxels the band crosses), not the whole grid: the weights are the same bit for bit,
    also with a bone through the air beyond the body, and the box is smaller than the grid."""
    import volskel.skin.geodesic as geodesic
    from volskel.io.mesh import TriangleMesh
    from volskel.parallel import Forked

    V, F, S, _ = generate_character(5, 0, plan="humanoid")
    # a chain far above the head: its seeds lie in empty space, outside the body's box
    top = S.positions[S.index("head")]
    names = S.names + ["antenna", "antenna_tip"]
    positions = np.vstack([S.positions, top + [0.0, 0.4, 0.0], top + [0.0, 0.6, 0.1]])
    parents = np.r_[S.parents, S.index("head"), len(S.names)]
    bare = Skeleton(names, positions, parents)
    boxes = []
    march_box = geodesic.march_box

    def spy(shape, *args):
        boxes.append((shape, march_box(shape, *args)))
        return boxes[-1][1]

    monkeypatch.setattr(geodesic, "march_box", spy)
    on_boxes = geodesic_weights(V, F, bare, processes=1).toarray()
    monkeypatch.setattr(geodesic, "march_box", lambda shape, *args: tuple(slice(0, n) for n in shape))
    whole = geodesic_weights(V, F, bare, processes=1).toarray()
    np.testing.assert_array_equal(on_boxes, whole)
    voxels = [np.prod([b.stop - b.start for b in box]) / np.prod(shape) for shape, box in boxes]
    assert len(voxels) == 1 + len(np.unique(parents[parents >= 0]))  # the march from every seed, one per joint
    # the antenna's box reaches up to its seeds, the others end a few voxels above the head
    assert max(voxels) < 0.9 and min(voxels) < max(voxels) - 0.05


def test_the_marches_stop_where_no_weight_is_left_with_the_same_weights(monkeypatch):
    """A joint further than reach × a vertex's nearest travel time gets none of its weight, so the
    marches stop at reach × the largest nearest time (from one march from every seed at once),
    on boxes a fraction of the body's: the weights equal the full band's bit for bit, also when
    that first estimate is too low on purpose and the marches run again; a loose vertex (on no
    face) takes the weights of the surface vertex nearest it and changes no other vertex's."""
    import volskel.skin.geodesic as geodesic
    from volskel.io.mesh import TriangleMesh
    from volskel.parallel import Forked

    V, F, S, _ = generate_character(5, 0, plan="humanoid")
    bare = Skeleton(S.names, S.positions, S.parents)
    boxes = []
    march_box = geodesic.march_box
    monkeypatch.setattr(geodesic, "march_box", lambda shape, *a: boxes.append(march_box(shape, *a)) or boxes[-1])
    tight = geodesic_weights(V, F, bare, processes=1).toarray()
    size = [np.prod([b.stop - b.start for b in box]) for box in boxes]
    union, marches = size[0], size[1:]
    monkeypatch.setattr(geodesic, "BAND_MARGIN", 1e9)  # the band of the whole grid
    boxes.clear()
    full = geodesic_weights(V, F, bare, processes=1).toarray()
    np.testing.assert_array_equal(tight, full)
    assert np.median(marches) < 0.5 * np.median([np.prod([b.stop - b.start for b in box]) for box in boxes])
    monkeypatch.setattr(geodesic, "BAND_MARGIN", 0.5)  # too low: the marches run again
    boxes.clear()
    np.testing.assert_array_equal(geodesic_weights(V, F, bare, processes=1).toarray(), full)
    assert len(boxes) > 1 + len(marches) and union == np.prod([b.stop - b.start for b in boxes[0]])
    # loose points: one beside the left hand's outermost point, one far out in the air
    hand = V[np.argmax(V[:, 0])]
    loose = np.array([hand + [0.003, 0.0, 0.0], V.mean(axis=0) + [0.0, 0.0, 5.0]])
    monkeypatch.setattr(geodesic, "BAND_MARGIN", 1.1)
    with_loose = geodesic_weights(np.vstack([V, loose]), F, bare, processes=1).toarray()
    np.testing.assert_array_equal(with_loose[: len(V)], full)
    nearest = np.linalg.norm(V[:, None] - loose[None], axis=-1).argmin(axis=0)
    np.testing.assert_array_equal(with_loose[len(V):], full[nearest])


def test_a_march_on_its_box_gives_the_whole_grids_travel_times():
    """march_box's bound is exact and nearly tight: on a ball of speed 1 in empty space of speed
    0.1, with seeds inside and in the air beside it, the times on the box equal the whole grid's
    bit for bit; a box 3 voxels narrower loses times the band reached (the bound is 2 voxels
    loose at most: half a voxel's start at the seeds, and a ring of points touched, not reached)."""
    import skfmm

    from volskel.skin.geodesic import march_box

    n, band, air = 48, 30.0, 0.1
    x = np.indices((n, n, n)).transpose(1, 2, 3, 0) - [20, 24, 24]
    solid = np.linalg.norm(x, axis=-1) < 9
    speed = np.where(solid, 1.0, air)
    seeds = np.array([[20, 24, 24], [21, 24, 25], [20, 36, 24], [20, 37, 24]])  # centre, air 3 voxels off
    phi = np.ones((n, n, n))
    phi[tuple(seeds.T)] = -1
    idx = np.argwhere(solid)

    def times(box):
        t = np.full(phi.shape, np.inf)
        tb = skfmm.travel_time(np.ascontiguousarray(phi[box]), np.ascontiguousarray(speed[box]), order=1, narrow=band)
        t[box] = np.ma.filled(tb, np.inf)
        return t

    whole = times(tuple(slice(0, n) for _ in range(3)))
    box = march_box(phi.shape, seeds, np.stack([idx.min(0), idx.max(0)]), band, air)
    assert np.prod([b.stop - b.start for b in box]) < 0.2 * n**3
    np.testing.assert_array_equal(times(box), whole)
    narrower = tuple(slice(b.start + 3, b.stop - 3) for b in box)
    assert np.isfinite(whole).sum() > np.isfinite(times(narrower)).sum()


def test_limit_influences_keeps_k_and_is_continuous():
    from volskel.skin.geodesic import limit_influences

    rng = np.random.default_rng(0)
    w = rng.random((200, 9)) ** 4
    out = limit_influences(w, k=4, min_weight=0.03)
    assert ((out > 0).sum(axis=1) <= 4).all()
    np.testing.assert_allclose(out.sum(axis=1), 1.0)
    # the largest weights keep their order and the small ones vanish
    assert (out.argmax(axis=1) == w.argmax(axis=1)).all()
    assert (out[w / w.sum(axis=1, keepdims=True) < 0.03] == 0).all()
    # a small change of the input changes the output about as little (a hard top-k cut jumps
    # by a whole weight where the 4th and 5th joints swap)
    eps = 1e-6 * rng.standard_normal(w.shape)
    assert np.abs(limit_influences(np.abs(w + eps), 4, 0.03) - out).max() < 1e-3
    swap = np.array([[0.4, 0.3, 0.15, 0.0751, 0.0749], [0.4, 0.3, 0.15, 0.0749, 0.0751]])
    a, b = limit_influences(swap, 4, 0.03)
    assert np.abs(a - b).max() < 1e-3
    # ties beyond k keep the largest rather than losing every weight
    tied = limit_influences(np.ones((1, 6)), k=4, min_weight=0.03)
    assert tied.sum() == pytest.approx(1.0) and (tied > 0).sum() == 1


def test_a_piece_touching_a_far_part_follows_it():
    from volskel.skin.geodesic import follow_contacts

    # a strip of 10 vertices: 0..7 on joint 0, 8..9 (a small piece glued to the strip's end)
    # on joint 2, which is not near joint 0 in the tree
    u = np.zeros((10, 3))
    u[:8, 0], u[7] = 1.0, [0.8, 0.2, 0.0]
    u[8:, 2] = 1.0
    edges = np.array([[i, i + 1] for i in range(9)])
    near = np.array([[1, 1, 0], [1, 1, 1], [0, 1, 1]], bool)
    out = follow_contacts(u, edges, near, max_share=0.5)
    np.testing.assert_allclose(out[8:], np.tile(u[7], (2, 1)))
    np.testing.assert_allclose(out[:8], u[:8])
    # a piece larger than the share keeps its own weights
    np.testing.assert_allclose(follow_contacts(u, edges, near, max_share=0.1), u)


def test_a_piece_that_holds_no_joint_moves_with_one_joint():
    from volskel.skin.geodesic import SkinSettings

    V, F, S, _ = generate_character(3, 0, plan="humanoid")
    bare = Skeleton(S.names, S.positions, S.parents)
    shoulder, elbow, hand = (S.positions[S.index(f"l_{n}")] for n in ("upperarm", "forearm", "hand"))
    band = trimesh.creation.box([0.03, 0.12, 0.12])  # an armband around the upper arm, on no joint
    band.apply_translation(0.6 * shoulder + 0.4 * elbow)
    glove = trimesh.creation.box([0.08, 0.08, 0.08])  # around the wrist joint: a part, not a prop
    glove.apply_translation(hand)
    pieces = [V, band.vertices, glove.vertices]
    starts = np.cumsum([0] + [len(p) for p in pieces])
    V2 = np.concatenate(pieces)
    F2 = np.concatenate([F, np.asarray(band.faces) + starts[1], np.asarray(glove.faces) + starts[2]])
    W = geodesic_weights(V2, F2, bare).toarray()
    c, g = W[starts[1]:starts[2]], W[starts[2]:]
    assert (np.count_nonzero(c, axis=1) == 1).all() and (c == c[0]).all()  # rigid, on one joint
    assert S.names[c[0].argmax()] == "l_upperarm"
    assert len(np.unique(g.round(6), axis=0)) > 1  # the glove holds the wrist: it bends with it
    free = geodesic_weights(V2, F2, bare, SkinSettings(rigid_share=0.0)).toarray()[starts[1]:starts[2]]
    assert len(np.unique(free.round(6), axis=0)) > 1  # bound vertex by vertex, the band blends


def test_rigid_pieces_one_joint_or_the_pieces_mean_and_never_a_piece_with_a_joint():
    import scipy.sparse as sp
    from volskel.skin.geodesic import _vertex_adjacency, rigid_pieces

    # the body (the largest piece), a prop with no dominant joint, a prop on one joint, and a
    # piece that holds joint 2: 3 joints, one unique position per vertex
    boxes = [trimesh.creation.box([2.0, 2.0, 2.0]).subdivide(), trimesh.creation.box([0.2] * 3),
             trimesh.creation.box([0.2] * 3), trimesh.creation.box([0.2] * 3)]
    for b, x in zip(boxes[1:], (3.0, 5.0, 7.0)):
        b.apply_translation([x, 0, 0])
    pieces = trimesh.util.concatenate(boxes)
    V, F = np.asarray(pieces.vertices), np.asarray(pieces.faces)
    joints = np.array([[0.0, 0, 0], [0.0, 0.5, 0], [7.0, 0, 0]])
    rng = np.random.default_rng(0)
    u = rng.dirichlet([1, 1, 1], size=len(V))
    ends = np.cumsum([len(b.vertices) for b in boxes])
    body, mixed, one, holder = (slice(a, b) for a, b in zip(np.r_[0, ends[:-1]], ends))
    u[mixed] = rng.dirichlet([4, 4, 3], size=8)  # the first prop: no joint near half its weight
    x = rng.uniform(0, 0.3, 8)
    u[one] = np.c_[np.full(8, 0.7), x, 0.3 - x]  # the second: joint 0 carries 70%
    P = sp.identity(len(V), format="csr")
    edges = _vertex_adjacency(V, F)[2]  # every box's corners are distinct: unique positions = vertices
    out = rigid_pieces(u, P, F, V, edges, joints, 0.5)
    np.testing.assert_allclose(out[body], u[body])  # the body as it was
    np.testing.assert_allclose(out[mixed], np.tile(u[mixed].mean(axis=0), (8, 1)))  # its mean, rigid
    np.testing.assert_allclose(out[one], np.tile([1.0, 0, 0], (8, 1)))  # its one joint
    np.testing.assert_allclose(out[holder], u[holder])  # it holds joint 2: it bends with it
    np.testing.assert_allclose(rigid_pieces(u, P, F, V, edges, joints, 0.5, blend=False)[mixed], u[mixed])


def test_a_soups_limb_piece_slides_in_the_torso_and_a_sleeve_follows_its_arm():
    """A torso box that the shoulder joint sits 8 cm inside, the arm a separate box: the torso's
    side takes no upper-arm weight (it took more than 0.2 bound through the volume alone), the arm
    keeps it. A short open sleeve keeps its weights, round an arm that is one piece with the
    body (which holds the arm's bone and the clavicle's both) or round the gap between a torso
    and its separate arm (the bone leaves every closed piece there)."""
    from volskel.skin.geodesic import SkinSettings

    names = ["hips", "chest", "l_shoulder", "l_upperarm", "l_forearm", "l_hand"]
    joints = np.array([[0, -0.4, 0], [0, 0.2, 0], [0.02, 0.35, 0], [0.12, 0.35, 0], [0.45, 0.35, 0], [0.72, 0.35, 0]])
    skel = Skeleton(names, joints, np.array([-1, 0, 1, 2, 3, 4]))
    torso = trimesh.creation.box([0.4, 1.0, 0.3]).subdivide().subdivide()
    arm = trimesh.creation.box([0.6, 0.12, 0.12]).subdivide().subdivide()
    arm.apply_translation([0.45, 0.35, 0])
    soup = trimesh.util.concatenate([torso, arm])
    V, F = np.asarray(soup.vertices), np.asarray(soup.faces)
    on_torso = np.arange(len(V)) < len(torso.vertices)
    ua = names.index("l_upperarm")
    W = geodesic_weights(V, F, skel).toarray()
    volume = geodesic_weights(V, F, skel, SkinSettings(limb_pieces=False)).toarray()
    assert (volume[on_torso, ua] > 0.2).sum() >= 10  # what the rule undoes
    assert W[on_torso, ua].max() <= 0.05
    assert (W[~on_torso, ua] > 0.5).sum() >= 20  # the arm's own piece keeps its upper arm
    # one body holding both bones, and an open sleeve round the upper arm's start
    body = trimesh.creation.box([1.5, 0.3, 0.3]).subdivide().subdivide()
    body.apply_translation([0.0, 0.35, 0])
    sleeve = trimesh.creation.cylinder(radius=0.17, height=0.1, sections=24, transform=trimesh.transformations.rotation_matrix(
        np.pi / 2, [0, 1, 0], [0, 0, 0]))
    sleeve.apply_translation([0.2, 0.35, 0])
    caps = np.abs(np.asarray(sleeve.face_normals)[:, 0]) > 0.9
    sleeve.update_faces(~caps)
    clothed = trimesh.util.concatenate([body, sleeve])
    V2, F2 = np.asarray(clothed.vertices), np.asarray(clothed.faces)
    on_sleeve = np.arange(len(V2)) >= len(body.vertices)
    W2 = geodesic_weights(V2, F2, skel).toarray()
    np.testing.assert_allclose(W2, geodesic_weights(V2, F2, skel, SkinSettings(limb_pieces=False)).toarray())
    assert W2[on_sleeve, ua].max() > 0.3  # the sleeve turns with its arm
    # the torso of the soup with an open sleeve round a gap before its arm (0 A.D.'s tunics)
    arm_out = trimesh.creation.box([0.5, 0.12, 0.12]).subdivide().subdivide()
    arm_out.apply_translation([0.5, 0.35, 0])
    cuff = sleeve.copy()
    cuff.apply_translation([0.02, 0, 0])
    tunic = trimesh.util.concatenate([torso, cuff, arm_out])
    V3, F3 = np.asarray(tunic.vertices), np.asarray(tunic.faces)
    np.testing.assert_allclose(geodesic_weights(V3, F3, skel).toarray(),
                               geodesic_weights(V3, F3, skel, SkinSettings(limb_pieces=False)).toarray())


def test_the_probe_aims_past_the_first_quarter_of_a_bone():
    from volskel.features.grid import grid_for_bounds
    from volskel.features.sdf import solid_voxels
    from volskel.skin.geodesic import bone_seeds, probe_targets

    tube = trimesh.creation.cylinder(radius=0.1, height=2.0, sections=16)
    tube.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 0, 1]))  # along x
    V, F = np.asarray(tube.vertices), np.asarray(tube.faces)
    skel = Skeleton(["a", "b", "c"], [[-0.9, 0, 0], [0.1, 0, 0], [0.9, 0, 0]], [-1, 0, 1])
    grid = grid_for_bounds(np.stack([V.min(0), V.max(0)]), 40, margin=2)
    seeds = bone_seeds(skel, grid, solid_voxels(V, F, grid))
    aimed = probe_targets(skel, grid, seeds)
    x = grid.to_canonical(aimed[0].astype(np.float64))[:, 0]
    assert x.min() >= -0.9 + 0.25 * 1.0 - grid.voxel_size and x.max() == pytest.approx(0.1, abs=grid.voxel_size)
    assert len(aimed[0]) < len(seeds[0]) and np.array_equal(aimed[2], seeds[2])  # the leaf's as they are


def test_a_joint_that_owns_little_does_not_part_its_neighbours():
    from volskel.skin.geodesic import near_through_owners

    # pelvis 0 - hip helper 1 - thigh 2 - shin 3, and a spine 4 on the pelvis: the helper is the
    # strongest joint on one vertex, the leg's joints on 80 each, the others on 40
    skel = Skeleton(["pelvis", "helper", "thigh", "shin", "spine"], np.zeros((5, 3)), [-1, 0, 1, 2, 0])
    top = np.r_[np.repeat([0, 2, 3, 4], [40, 80, 80, 40]), 1]
    near = near_through_owners(skel, top, max_hops=2)
    assert near[2, 4] and near[3, 0]  # through the helper: one bone, not two
    assert not near[3, 4]
    busy = near_through_owners(skel, np.r_[top, np.full(40, 1)], max_hops=2)  # the helper owns its share
    assert not busy[2, 4] and busy[2, 0]
    # a finger's knuckle owns little too, but what hangs from it is no large part: two bones
    finger = near_through_owners(skel, np.r_[np.repeat([0, 2, 3, 4], [40, 20, 20, 40]), 1], max_hops=2)
    assert not finger[2, 4]


def test_a_bone_in_front_of_the_surface_loses_its_weight():
    from volskel.features.grid import grid_for_bounds
    from volskel.features.sdf import WindingNumber
    from volskel.skin.geodesic import outside_first

    # two boxes a small gap apart, a bone along each: seen from box A's face towards B, B's bone
    # lies outside A first; from A's far side, A's own bone lies behind the surface
    a = trimesh.creation.box([1.0, 1.0, 1.0])
    b = trimesh.creation.box([1.0, 1.0, 1.0])
    b.apply_translation([1.05, 0, 0])
    mesh = trimesh.util.concatenate([a, b])
    V, F = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    grid = grid_for_bounds(np.stack([V.min(0), V.max(0)]), 32, margin=2)
    seeds = [grid.voxel_index(np.c_[np.zeros(9), np.linspace(-0.4, 0.4, 9), np.zeros(9)]),
             grid.voxel_index(np.c_[np.full(9, 1.05), np.linspace(-0.4, 0.4, 9), np.zeros(9)])]
    pts = np.array([[0.5, 0.0, 0.0], [-0.5, 0.0, 0.0]])  # A's face towards B, A's far face
    w = np.array([[0.5, 0.5], [0.9, 0.1]])
    f = outside_first(pts, w, seeds, grid, WindingNumber(V, F), probe=0.5, floor=0.3)
    assert f[0, 0] == 1.0 and f[0, 1] == pytest.approx(0.3)  # B's bone is across the gap
    np.testing.assert_allclose(f[1], 1.0)  # both bones behind A's far face (B's through A)


def test_a_mesh_without_area_is_refused_not_crashed_on():
    from volskel.errors import InputError

    # three collinear vertices: no face of non-zero area (libigl's winding tree segfaults on none)
    V = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]])
    skel = Skeleton(["a", "b"], [[0, 0, 0], [1, 0, 0]], [-1, 0])
    with pytest.raises(InputError, match="no faces of non-zero area"):
        geodesic_weights(V, np.array([[0, 1, 2]]), skel)


def _arm_with_fingers():
    """A 1.6 m body bar along x with a palm and four fingers (1 cm wide, 6 mm apart: a fifth of
    the whole body's binding voxel) at its end; one box per part, a polygon soup like a game's."""
    from volskel.io.mesh import TriangleMesh

    parts = [trimesh.creation.box(extents=(1.5, 0.12, 0.12)).apply_translation((0.75, 0, 0)),  # the body to the wrist
             trimesh.creation.box(extents=(0.08, 0.02, 0.062)).apply_translation((1.54, 0, 0))]  # the palm
    zs = (-0.024, -0.008, 0.008, 0.024)
    for z in zs:
        parts.append(trimesh.creation.box(extents=(0.08, 0.014, 0.01)).apply_translation((1.62, 0, z)))
    soup = trimesh.util.concatenate(parts)
    finger_of = np.full(len(soup.vertices), -1)  # the finger each vertex belongs to (boxes have 8)
    finger_of[16:] = np.repeat(np.arange(4), 8)
    names = ["Hips", "LeftLowerArm", "LeftHand"]
    pos = [(0.1, 0, 0), (1.2, 0, 0), (1.5, 0, 0)]
    parents = [-1, 0, 1]
    for f, z in zip(("Index", "Middle", "Ring", "Little"), zs):
        for k, (p, x) in enumerate((("Proximal", 1.585), ("Intermediate", 1.615), ("Distal", 1.64), ("_end", 1.66))):
            names.append(f"Left{f}{p}")
            pos.append((x, 0, z))
            parents.append(2 if k == 0 else len(names) - 2)
    return TriangleMesh(np.asarray(soup.vertices), np.asarray(soup.faces)), Skeleton(names, np.array(pos), np.array(parents)), finger_of


def test_a_hand_with_fingers_is_bound_again_on_its_own_grid():
    """At the whole body's grid the four fingers are one solid and share their joints; bound again
    on the hand's own grid, each finger's vertices go to its own joints, and the hand's share of
    every vertex (its blend into the forearm) is the whole body's binding's."""
    from volskel.skin.geodesic import SkinSettings

    mesh, skel, finger_of = _arm_with_fingers()
    fine = skin_mesh(mesh, skel).weights.toarray()
    coarse = skin_mesh(mesh, skel, settings=SkinSettings(hands=False)).weights.toarray()
    fingers = np.array([[skel.index(f"Left{f}{p}") for p in ("Proximal", "Intermediate", "Distal")]
                        for f in ("Index", "Middle", "Ring", "Little")])
    own = lambda w: np.array([w[finger_of == k][:, fingers[k]].sum(axis=1).mean() for k in range(4)])  # noqa: E731
    assert own(coarse).min() < 0.75  # the body's grid lends a finger's vertices its neighbours' joints
    assert own(fine).min() > 0.9, own(fine)
    hand = [skel.index("LeftHand")] + fingers.ravel().tolist() + [skel.index(f"Left{f}_end") for f in ("Index", "Middle", "Ring", "Little")]
    # (the influence limit, applied again to the rows bound again, moves a share by a few %)
    np.testing.assert_allclose(fine[:, hand].sum(axis=1), coarse[:, hand].sum(axis=1), atol=0.05)
    np.testing.assert_allclose(fine.sum(axis=1), 1.0)
    assert ((fine > 0).sum(axis=1) <= 4).all()


def test_two_fingered_hands_bind_at_once_with_the_weights_of_one_after_the_other(monkeypatch):
    """Both arms of the fingered test arm (the right one its mirror image): with two cores the
    second hand binds in a forked child while the first binds here; the weights are those of one
    process binding both in turn, to rounding."""
    import volskel.skin.geodesic as geodesic
    from volskel.io.mesh import TriangleMesh
    from volskel.parallel import Forked

    mesh, skel, _ = _arm_with_fingers()
    V, J = len(mesh.vertices), len(skel)
    both = TriangleMesh(np.concatenate([mesh.vertices, mesh.vertices * [-1, 1, 1]]),
                        np.concatenate([mesh.faces, mesh.faces[:, ::-1] + V]))
    names = skel.names + [n.replace("Left", "Right") for n in skel.names[1:]]
    parents = np.concatenate([skel.parents, np.where(skel.parents[1:] == 0, 0, skel.parents[1:] + J - 1)])
    two = Skeleton(names, np.concatenate([skel.positions, skel.positions[1:] * [-1, 1, 1]]), parents)
    forks = []
    monkeypatch.setattr(geodesic, "Forked", lambda *a, **k: forks.append(1) or Forked(*a, **k))
    monkeypatch.setenv("OMP_NUM_THREADS", "2")
    apart = skin_mesh(both, two).weights.toarray()
    assert len(forks) == 1
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    in_turn = skin_mesh(both, two).weights.toarray()
    assert len(forks) == 1  # one core: no child
    np.testing.assert_allclose(apart, in_turn, atol=1e-12)
    right = [two.index(n) for n in names if n.startswith("Right")]
    assert apart[V:, right].sum(axis=1).mean() > 0.9  # the mirrored arm is bound to its own joints


def test_a_joint_left_without_weight_takes_its_own_share_back_where_it_pulls_hardest():
    """A short bone between two long ones has a small share everywhere, under the influences'
    floor, and ends with none (a donkey's pastern, 0 A.D.): its share before the limit comes back
    where it is at least half its largest, ramped from a quarter, the others scaled down; a row
    that would hold more than k joints drops its smallest, but never a joint's strongest vertex
    (which would kill that one); a live joint is left alone."""
    from volskel.skin.geodesic import revive

    w = np.array([[0.5, 0.0, 0.5, 0.0, 0.0],
                  [0.7, 0.0, 0.3, 0.0, 0.0],
                  [0.4, 0.0, 0.3, 0.2, 0.1],
                  [1.0, 0.0, 0.0, 0.0, 0.0]])
    natural = np.array([[0.475, 0.05, 0.475, 0.0, 0.0],    # a quarter of the largest: the ramp's foot
                        [0.50, 0.20, 0.30, 0.0, 0.0],      # half of it: full
                        [0.30, 0.20, 0.25, 0.15, 0.10],
                        [0.90, 0.075, 0.025, 0.0, 0.0]])   # 3/8: half-way up the ramp
    out = revive(w, natural, np.array([0, 1, 2, 3, 4]), k=4)
    np.testing.assert_allclose(out[0], w[0])
    np.testing.assert_allclose(out[1], [0.7 * 0.8, 0.2, 0.3 * 0.8, 0, 0])
    take = 0.2  # row 2: full share; the fifth joint dropped, renormalized: the smallest of those not
    # at their strongest here (joints 3 and 4 have their only weight here, so joint 2 goes)
    kept = np.array([0.4, 0.0, 0.0, 0.2, 0.1]) * (1 - take) + np.array([0, take, 0, 0, 0])
    np.testing.assert_allclose(out[2], kept / kept.sum())
    np.testing.assert_allclose(out[3], [1 - 0.0375, 0.0375, 0, 0, 0])
    np.testing.assert_allclose(out.sum(axis=1), 1.0)
    assert ((out > 0).sum(axis=1) <= 4).all()
    np.testing.assert_array_equal(revive(out, natural, np.array([1])), out)  # alive now: untouched


def test_a_joint_reaching_a_vertex_only_the_long_way_round_the_surface_loses_its_weight_there():
    """A U of surface (an arm hanging against the flank, joined at the armpit): joint 0 carries
    the left leg, joint 1 the right one, and the right leg's top, 0.2 from the left leg's top in
    a straight line but 2 round the bend, took 30% of joint 0 through the volume. There the
    surface path is 10x the straight one: the weight goes; at the bend, where the two paths are
    alike, it stays; a vertex on a piece of its own keeps its weights; a joint without weight
    before them changes nothing, with the marches in one process or two."""
    from volskel.skin.geodesic import surface_cut

    down = np.linspace(1.0, 0.0, 11)
    pts = np.r_[np.c_[np.zeros(11), down], np.c_[[0.1], [0.0]], np.c_[np.full(11, 0.2), down[::-1]]]
    pts = np.r_[np.c_[pts, np.zeros(len(pts))], [[0.2, 1.05, 0.0], [0.2, 1.1, 0.0]]]  # + a loose pair
    n = len(pts)
    edges = np.array([(i, i + 1) for i in range(22)] + [(23, 24)])
    u = np.zeros((n, 2))
    u[:11, 0] = 1.0
    u[11:23, 1] = 1.0
    u[22] = [0.3, 0.7]  # the right leg's top: joint 0 through the volume
    u[12] = [0.3, 0.7]  # the right leg's foot, by the bend
    u[23:] = [0.3, 0.7]  # a separate piece
    out = surface_cut(u, pts, edges, (2.0, 4.0), 0.5)
    np.testing.assert_allclose(out[22], [0.0, 1.0])
    np.testing.assert_allclose(out[12], [0.3, 0.7])  # 0.1 straight, 0.2 round: a ratio of 2
    np.testing.assert_allclose(out[23:], u[23:])
    np.testing.assert_allclose(out[:11], u[:11])
    # the same behind a joint with no weight (an end marker), its marches shared by two processes
    for processes in (1, 2):
        behind = surface_cut(np.c_[np.zeros(n), u], pts, edges, (2.0, 4.0), 0.5, processes=processes)
        np.testing.assert_array_equal(behind, np.c_[np.zeros(n), out])


def _strip(step_at: float, y: float):
    """A line of vertices along +x at height y, 0.05 apart, over a root at 0 and its child at x = 1;
    the child's weight steps from 0 to 1 at x = ``step_at``."""
    x = np.arange(0.0, 4.0001, 0.05)
    pos = np.stack([x, np.full_like(x, y), np.zeros_like(x)], axis=1)
    edges = np.stack([np.arange(len(x) - 1), np.arange(1, len(x))], axis=1)
    w1 = (x > step_at).astype(float)
    u = np.stack([1 - w1, w1], axis=1)
    skel = Skeleton(["root", "child"], [[0, 0, 0], [1, 0, 0]], [-1, 0])
    return pos, edges, u, skel


def _worst_stretch(pos, edges, u, degrees=30.0):
    """Largest edge length ratio when the child turns about the z axis by ``degrees``."""
    t = np.radians(degrees)
    R = np.array([[np.cos(t), -np.sin(t), 0], [np.sin(t), np.cos(t), 0], [0, 0, 1]])
    turned = (pos - [1, 0, 0]) @ R.T + [1, 0, 0]
    posed = u[:, :1] * pos + u[:, 1:] * turned
    rest = np.linalg.norm(pos[edges[:, 0]] - pos[edges[:, 1]], axis=1)
    return float((np.linalg.norm(posed[edges[:, 0]] - posed[edges[:, 1]], axis=1) / rest).max())


def test_ease_levers_spreads_a_step_far_from_its_joint_and_keeps_one_at_it():
    from volskel.skin.geodesic import ease_levers

    near = np.ones((2, 2), bool)
    # 1.5 from the joint it turns about, the step parts its edge ~15x under a 30° turn
    pos, edges, u, skel = _strip(2.5, 0.02)
    eased = ease_levers(u, pos, edges, skel, near, 10)
    np.testing.assert_allclose(eased.sum(axis=1), 1.0)
    before, after = _worst_stretch(pos, edges, u), _worst_stretch(pos, edges, eased)
    assert before > 12 and after < before / 3, (before, after)
    assert np.abs(eased - u)[np.abs(pos[:, 0] - 2.5) > 1.0].max() < 1e-9  # only around the step
    # at the joint (the child's weight starts at its own position) the same step parts nothing: kept
    pos, edges, u, skel = _strip(1.0, 0.02)
    assert _worst_stretch(pos, edges, u) < 1.5
    np.testing.assert_array_equal(ease_levers(u, pos, edges, skel, near, 10), u)
    # joints not near each other in the tree (a contact between far parts) exchange nothing
    pos, edges, u, skel = _strip(2.5, 0.02)
    np.testing.assert_array_equal(ease_levers(u, pos, edges, skel, np.eye(2, dtype=bool), 10), u)


def test_a_joint_far_in_the_tree_from_a_vertexs_weight_keeps_little_of_it():
    from volskel.skin.geodesic import near_weights

    # head, neck, clavicle: the neck is near both, the head and the clavicle are not near each other
    near = np.array([[1, 1, 0], [1, 1, 1], [0, 1, 1]], float)
    chin = np.array([[0.5, 0.2, 0.3]])  # a chin bowed onto the clavicle
    # the clavicle's near joints hold 0.5 of the chin's weight, the head's 0.7, the neck's all of it
    np.testing.assert_allclose(near_weights(chin, near, 1.0), [[0.35, 0.2, 0.15]] / np.float64(0.7))
    cubed = np.array([0.5 * 0.7**3, 0.2, 0.3 * 0.5**3])
    np.testing.assert_allclose(near_weights(chin, near), [cubed / cubed.sum()])  # the clavicle 0.21 -> 0.09
    # a vertex between two joints near each other keeps its weights, at any power
    elbow = np.array([[0.0, 0.6, 0.4], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(near_weights(elbow, near), elbow)


def test_the_easing_tail_spreads_a_step_that_still_tears_and_tests_only_the_last_pass_edges(monkeypatch):
    import volskel.skin.geodesic as geodesic

    near = np.ones((2, 2), bool)
    pos, edges, u, skel = _strip(2.5, 0.02)
    ten = geodesic.ease_levers(u, pos, edges, skel, near, 10)
    tailed = geodesic.ease_levers(u, pos, edges, skel, near, 10, tail=30)
    np.testing.assert_allclose(tailed.sum(axis=1), 1.0)
    assert _worst_stretch(pos, edges, tailed) < 0.75 * _worst_stretch(pos, edges, ten)  # 2.14 against 3.12
    assert np.abs(tailed - u)[np.abs(pos[:, 0] - 2.5) > 1.0].max() < 1e-9  # still only around the step
    # the tail tests the edges beside the last pass's changes alone: the same weights as a second
    # easing of every edge at the tail's lever and rate
    monkeypatch.setattr(geodesic, "EASE_RATE", geodesic.EASE_TAIL_RATE)
    again = geodesic.ease_levers(ten, pos, edges, skel, near, 30, lever=geodesic.EASE_TAIL_LEVER)
    np.testing.assert_array_equal(tailed, again)


def _bent_arm(forearm_turn_degrees: float):
    """A shoulder block with an upper arm along +x (0.5 long) and a forearm (0.5) turned by the
    given angle towards +z at the elbow, two overlapping capsules; and a rig whose forearm joint is a leaf at the
    elbow (as STK's artists export their arms): shoulder 0, elbow 1; and a point near the
    forearm's far end."""
    a = np.radians(forearm_turn_degrees)
    direction = np.array([np.cos(a), 0.0, np.sin(a)])
    upper = trimesh.creation.cylinder(radius=0.06, segment=[[0.0, 0, 0], [0.55, 0, 0]], sections=16)
    elbow = np.array([0.5, 0.0, 0.0])
    fore = trimesh.creation.cylinder(radius=0.06, segment=[elbow - 0.05 * direction, elbow + 0.5 * direction],
                                     sections=16)
    arm = trimesh.util.concatenate([upper, fore]).subdivide().subdivide()  # a soup: the two overlap
    skel = Skeleton(["upper_arm", "forearm"], [[0.02, 0, 0], elbow], [-1, 0])
    tip = elbow + 0.45 * direction
    return np.asarray(arm.vertices), np.asarray(arm.faces), skel, tip


@pytest.mark.parametrize("turn", [0.0, 45.0])
def test_a_leaf_at_a_bent_elbow_owns_its_forearm(turn):
    V, F, skel, tip = _bent_arm(turn)
    W = geodesic_weights(V, F, skel).toarray()
    hand = np.linalg.norm(V - tip, axis=1) < 0.08
    assert hand.sum() > 20
    # the forearm's far end follows the forearm joint whichever way the elbow bends
    assert W[hand, 1].min() > 0.95, W[hand, 1].min()
    shoulder = V[:, 0] < 0.2
    assert W[shoulder, 0].min() > 0.95
