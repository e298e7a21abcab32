"""Procedural creatures: every body plan builds a valid, deterministic rig."""

import igl
import numpy as np
import pytest

from volskel.data.synth.generate import PLAN_NAMES, generate_character, generate_dataset
from volskel.io.dataset import RigDataset


def test_at_least_20_body_plans():
    assert len(PLAN_NAMES) >= 20


@pytest.mark.parametrize("plan", PLAN_NAMES)
def test_every_plan_is_a_valid_rig(plan):
    V, F, S, meta = generate_character(3, 11, plan=plan)
    S.validate()  # one root, a tree, finite, unique names
    assert meta["body_plan"] == plan and len(S) >= 8
    wn = igl.fast_winding_number(V, np.ascontiguousarray(F, np.int64), S.positions)
    assert (wn > 0.5).all(), [S.names[j] for j in np.flatnonzero(wn <= 0.5)]
    W = S.weights.toarray()
    np.testing.assert_allclose(W.sum(axis=1), 1.0, atol=1e-6)
    assert (np.count_nonzero(W, axis=1) <= 4).all()
    assert V[:, 1].min() == pytest.approx(0.0, abs=1e-9)
    # as in artists' rigs, only a tip marker is weightless, and it says so in its name
    leaf = ~np.isin(np.arange(len(S)), S.parents)
    weightless = W.sum(axis=0) <= 0
    assert all(leaf[weightless]), [n for n, w, l in zip(S.names, weightless, leaf) if w and not l]
    assert all(S.names[j].endswith("_end") for j in np.flatnonzero(weightless))


def test_deterministic_from_seed():
    a = generate_character(5, 7)
    b = generate_character(5, 7)
    c = generate_character(6, 7)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert a[2].names == b[2].names and a[3] == b[3]
    assert not (len(a[0]) == len(c[0]) and np.array_equal(a[0], c[0]))


def test_dataset_layout_resumable(tmp_path):
    s = generate_dataset(tmp_path, 4, seed=3, workers=1)
    assert s["written"] == 4 and s["total"] == 4
    s = generate_dataset(tmp_path, 6, seed=3, workers=2)
    assert s["written"] == 2 and s["skipped"] == 4 and s["total"] == 6
    data = RigDataset(tmp_path)
    assert len(data.ids()) == 6
    mesh, skel = data.load(data.ids()[0])
    assert skel.weights.shape[0] == len(mesh.vertices)
    assert set(data.meta[data.ids()[0]]) >= {"body_plan", "params", "category"}


@pytest.mark.parametrize("plan", ["humanoid_fingers", "biped_tail", "octopus", "insect", "dragon", "fish"])
def test_levels_of_detail_drop_thin_tips_and_raise_granularity(plan):
    """Each coarser level rigs the same mesh with fewer joints, dropping only tip-ward runs of
    thin bones, and its granularity (the paper's rule, measured on the mesh) never falls and ends
    at least 1.5x the full rig's (1.9-3x on these six plans): the control must see the level."""
    from volskel.data.shards import make_samples
    from volskel.data.synth.levels import MIN_KEPT, detail_levels
    from volskel.data.targets import granularity
    from volskel.features import compute_features
    from volskel.io.mesh import validated_mesh

    V, F, S, _ = generate_character(3, 11, plan=plan)
    feats = compute_features(validated_mesh(V, F), grid=32)
    canon = S.with_positions(feats.normalization.to_canonical(S.positions))
    step = 0.5 * feats.grid.voxel_size
    masks = detail_levels(canon, feats.diameter_points, feats.diameter_values, step)
    assert 2 <= len(masks) <= 3 and not masks[0].any()
    counts = [int(m.sum()) for m in masks]
    assert counts == sorted(set(counts)) and len(S) - counts[-1] >= MIN_KEPT * len(S)
    assert all((a <= b).all() for a, b in zip(masks, masks[1:]))  # and everything the finer one dropped
    has_parent = S.parents >= 0
    kids = np.bincount(S.parents[has_parent], minlength=len(S))
    gs = []
    for m in masks:
        dropped_kids = np.bincount(S.parents[has_parent & m], minlength=len(S))
        assert not (m & (dropped_kids < kids)).any()  # a dropped joint's children are all dropped: tips only
        level = canon.without(m).validate()
        np.testing.assert_allclose(level.weights.sum(axis=1), 1.0, atol=1e-6)
        gs.append(granularity(level, feats.diameter_points, feats.diameter_values, step))
    assert all(b >= a for a, b in zip(gs, gs[1:])) and gs[-1] >= 1.5 * gs[0], gs
    samples = make_samples(V, F, S, 32, levels=True)  # the shard builder's levels are these
    assert [len(s["parents"]) for s in samples] == [len(S) - c for c in counts]
    np.testing.assert_allclose([s["granularity"] for s in samples], gs)
    if plan == "humanoid_fingers":
        assert sum("finger" in S.names[j] for j in np.flatnonzero(masks[1])) >= 10, "fingers are the thinnest tips"


def test_thin_tips_keeps_thin_bones_that_lead_to_thick_parts():
    """A hand-made tree: root 0 - neck 1 (thin) - head 2 (thick); root - arm 3 (thin) - hand 4
    (thin). The arm and hand go; the neck stays, because the head beyond it stays."""
    from volskel.data.synth.levels import thin_tips

    parents = np.array([-1, 0, 1, 0, 3])
    thin = np.array([False, True, False, True, True])
    assert thin_tips(parents, thin).tolist() == [False, False, False, True, True]
    assert not thin_tips(parents, np.ones(5, bool))[0]  # never the root
