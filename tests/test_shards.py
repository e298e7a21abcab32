import json

import numpy as np

from volskel.data.shards import ShardReader, build_shards
from volskel.data.synth.generate import generate_dataset


def test_build_resume_and_read(tmp_path):
    generate_dataset(tmp_path / "synth", 3, seed=1, workers=1)
    out = tmp_path / "shards"
    s = build_shards(tmp_path / "synth", out, grid=32, augment=1, workers=1, shard_size=4)
    assert s["failed"] == 0 and s["samples"] >= 3 and s["new"] == s["samples"]
    again = build_shards(tmp_path / "synth", out, grid=32, augment=1, workers=1, shard_size=4)
    assert again["new"] == 0 and again["samples"] == s["samples"]
    r = ShardReader(out)
    x = r.read(0)
    assert x["features"].shape == (5, 32, 32, 32) and x["mask"].dtype == bool
    assert 0 < x["granularity"] < 0.5
    assert x["joints"].max() > 0.7 and x["bones"].max() > 0.7
    # every joint sits in (or next to) the mask, on a high target value
    from scipy import ndimage

    from volskel.features.grid import Grid

    g = Grid(32, np.asarray(x["origin"]), x["voxel_size"])
    assert x["positions"].shape == (len(x["parents"]), 3) and (x["parents"] < 0).sum() == 1
    idx = tuple(g.voxel_index(x["positions"]).T)
    assert ndimage.binary_dilation(x["mask"])[idx].all()
    assert (x["joints"][idx] > 0.5).all()
    m = json.loads((out / "manifest.json").read_text())
    assert m["settings"]["grid"] == 32 and len(m["samples"]) == len(r)


def test_levels_share_features_and_carry_their_own_granularity(tmp_path):
    generate_dataset(tmp_path / "synth", 2, seed=4, workers=1)
    out = tmp_path / "shards"
    s = build_shards(tmp_path / "synth", out, grid=32, workers=1, levels=True)
    r = ShardReader(out)
    assert s["failed"] == 0 and s["samples"] == len(r) > 2
    by_id = {}
    for i in range(len(r)):
        by_id.setdefault(r.samples[i]["id"], []).append(r.read(i))
    for samples in by_id.values():
        levels = [x["level"] for x in samples]
        assert levels == list(range(len(samples))) and len(samples) >= 2
        counts = [len(x["positions"]) for x in samples]
        assert counts == sorted(counts, reverse=True) and len(set(counts)) == len(counts)
        for x in samples[1:]:  # one mesh: the same features and mask, other targets
            np.testing.assert_array_equal(x["features"], samples[0]["features"])
            np.testing.assert_array_equal(x["mask"], samples[0]["mask"])
            assert x["features_key"] == samples[0]["key"] != x["key"]
            assert not np.array_equal(x["joints"], samples[0]["joints"])
    assert json.loads((out / "manifest.json").read_text())["settings"]["levels"] == "thickness"
