import json

import numpy as np
import pytest

from volskel.eval.baselines import curve_to_skeleton

torch = pytest.importorskip("torch")


def test_curve_to_skeleton_keeps_branches_ends_and_spacing():
    # a "T": a 1.0-long trunk along y and two 0.5-long arms along x, densely sampled
    t = np.linspace(0, 1, 101)
    trunk = np.stack([0 * t, t, 0 * t], 1)
    arm_l = np.stack([t[1:51], np.ones(50), np.zeros(50)], 1)  # x from 0.01 to 0.5
    arm_r = arm_l * [-1, 1, 1]
    nodes = np.concatenate([trunk, arm_l, arm_r])
    edges = [(i, i + 1) for i in range(100)] + [(100, 101)] + [(101 + i, 102 + i) for i in range(49)] + \
            [(100, 151)] + [(151 + i, 152 + i) for i in range(49)]
    s = curve_to_skeleton(nodes, np.array(edges), size=1.0, spacing=0.25)
    s.validate()
    pos = s.positions
    # the branch point, the three ends, and intermediate joints every ~0.25
    for p in ([0, 1, 0], [0, 0, 0], [0.5, 1, 0], [-0.5, 1, 0]):
        assert np.min(np.linalg.norm(pos - p, axis=1)) < 1e-9
    assert 9 <= len(s) <= 11
    assert len(s.bones) == len(s) - 1


def test_eval_writes_results_pictures_and_handles_failures(tmp_path, run_cli, monkeypatch):
    from test_score import make_dataset

    from volskel.eval import baselines

    make_dataset(tmp_path / "data", n=3)
    calls = []

    def flaky(v, f):  # fails on the first model: a failure is listed and scored as the worst
        calls.append(1)
        if len(calls) == 1:
            raise RuntimeError("no skeleton")
        return baselines.thinning_skeleton(v, f)

    monkeypatch.setattr(baselines, "mcf_skeleton", flaky)
    from volskel.model.export import export_onnx
    from volskel.model.hourglass import NetConfig, SkeletonNet

    torch.manual_seed(0)
    model = tmp_path / "tiny.onnx"
    export_onnx(SkeletonNet(NetConfig(grid=24, modules=1)).eval(), model, meta={"extraction": {"sigma": 18.0, "threshold": 0.3}})
    out = tmp_path / "ev"
    code, stdout, err = run_cli("eval", tmp_path / "data", "--split", "test", "--method", "volskel,thinning,mcf,volskel-euclidean",
                                "--out", out, "--weights", model, "--timeout", "120")
    assert code == 0, err
    r = json.loads((out / "results.json").read_text())
    assert set(r["methods"]) == {"volskel", "thinning", "mcf", "volskel-euclidean"}
    for name, m in r["methods"].items():
        assert set(m) >= {"mean", "median", "per_category", "failures", "seconds_per_model"}
        assert m["count"] == 2
    assert [x["id"] for x in r["methods"]["mcf"]["failures"]] == ["m1"]
    assert r["methods"]["mcf"]["per_model"]["m1"]["cd_j2j"] == 0.5
    assert r["methods"]["thinning"]["failures"] == []
    assert (out / "thinning" / "png").is_dir() and len(list((out / "thinning" / "png").glob("*.png"))) == 2
    assert "| thinning |" in (out / "results.md").read_text()
    code, stdout, _ = run_cli("eval", "--compare", out / "results.json", out / "results.json")
    assert code == 0 and stdout.count("thinning") == 2


def test_tuning_weighs_each_dataset_the_same_and_picks_iou_near_the_lowest_cd():
    from volskel.eval.tune import mean_over_datasets, pick_best

    # dataset 0 has one model, dataset 1 three: per-model averaging would give 2.5, per-dataset 2.0
    scores = [{"cd_j2j": 1.0}, {"cd_j2j": 3.0}, {"cd_j2j": 3.0}, {"cd_j2j": 3.0}]
    assert mean_over_datasets(scores, [0, 1, 1, 1]) == {"cd_j2j": 2.0}
    table = [{"cd_j2j": 2.00, "iou": 0.5}, {"cd_j2j": 2.09, "iou": 0.7}, {"cd_j2j": 2.20, "iou": 0.9}]
    assert pick_best(table) == table[1]  # 2.20 is more than 5% above the lowest


def test_tuning_never_picks_more_bad_bones_than_the_reference_rigs_have():
    from volskel.eval.tune import pick_best

    table = [{"cd_j2j": 2.00, "iou": 0.7, "bad_bones": 0.010}, {"cd_j2j": 2.05, "iou": 0.6, "bad_bones": 0.0},
             {"cd_j2j": 2.5, "iou": 0.9, "bad_bones": 0.0}]
    assert pick_best(table) == table[0]
    assert pick_best(table, max_bad_bones=0.002) == table[1]
    assert pick_best(table, max_bad_bones=-1.0) == table[0]  # nothing qualifies: every row is considered


def test_tuning_keeps_the_joint_count_near_the_references():
    from volskel.eval.tune import joint_count_ratio, pick_best

    def row(cd, iou, joints_a, joints_b):
        return {"cd_j2j": cd, "iou": iou, "per_dataset": {"a": {"joints": joints_a, "ref_joints": 20.0},
                                                          "b": {"joints": joints_b, "ref_joints": 10.0}}}

    # the lowest CD comes with 2.5x the reference's joints, as on STK's seated drivers at t 0.1
    table = [row(2.0, 0.5, 50, 25), row(2.6, 0.6, 18, 11), row(2.7, 0.7, 24, 12), row(3.5, 0.9, 20, 10)]
    assert abs(joint_count_ratio(table[0]) - 2.5) < 1e-12 and abs(joint_count_ratio(table[2]) - 1.2) < 1e-12
    assert abs(joint_count_ratio(row(1, 1, 10, 20)) - 1.0) < 1e-12  # half on one, twice on the other: balanced
    assert pick_best(table) == table[2]  # within 5% of 2.6, the better IoU
    assert pick_best(table, joint_ratio=None) == table[0]
    # none within 25%: the nearest count is kept
    far = [row(2.0, 0.5, 60, 30), row(2.5, 0.4, 40, 20)]
    assert pick_best(far) == far[1]


def test_eval_and_tune_run_the_backend_asked_for(tmp_path, run_cli, monkeypatch):
    """--backend reaches the predictor (so figures can be reproduced across CPUs: `auto` may pick
    torch's bf16 on one and an fp32 runtime on another); a bad one is an argument error."""
    from test_score import make_dataset

    import volskel.model.runtime as runtime
    from volskel.errors import InputError

    make_dataset(tmp_path / "data", n=2)
    asked = []

    def predictor(weights=None, backend="auto", **kwargs):
        asked.append(backend)
        raise InputError("stop here")

    monkeypatch.setattr(runtime, "Predictor", predictor)
    for command in (["eval", tmp_path / "data", "--out", tmp_path / "ev"], ["tune", tmp_path / "data"]):
        for backend in ("onnx", "openvino"):
            code, _, err = run_cli(*command, "--split", "test", "--backend", backend)
            assert code == 2 and "stop here" in err
        with pytest.raises(SystemExit) as stop:  # argparse's exit, as a process gets it
            run_cli(*command, "--backend", "tensorflow")
        assert stop.value.code == 2
    assert asked == ["onnx", "openvino"] * 2
