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
def test_levels_of_detail_drop_thin_parts_and_raise_granularity(plan):
    """Each coarser level rigs the same mesh with fewer joints, and its granularity (the paper's
    rule, measured on the mesh) is not lower: it leaves out the thinnest parts."""
    from volskel.data.synth.levels import detail_levels
    from volskel.data.targets import rig_granularity
    from volskel.features import compute_features
    from volskel.io.mesh import validated_mesh

    V, F, S, _ = generate_character(3, 11, plan=plan)
    masks = detail_levels(S.names, S.parents)
    assert 2 <= len(masks) <= 3 and not masks[0].any()
    counts = [int(m.sum()) for m in masks]
    assert counts == sorted(set(counts))  # each level drops strictly more
    assert all((a <= b).all() for a, b in zip(masks, masks[1:]))  # and everything the finer one dropped
    feats = compute_features(validated_mesh(V, F), grid=32)
    gs = []
    for m in masks:
        level = S.without(m).validate()
        np.testing.assert_allclose(level.weights.sum(axis=1), 1.0, atol=1e-6)
        gs.append(rig_granularity(feats, level))
    assert all(b >= 0.97 * a for a, b in zip(gs, gs[1:])), gs
    if plan == "humanoid_fingers":
        assert not any("finger" in S.names[j] for j in np.flatnonzero(~masks[1]))
        assert gs[1] > 1.2 * gs[0], gs
