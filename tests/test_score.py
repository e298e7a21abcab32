import json

import numpy as np
import pytest
import trimesh

from rigs_util import biped
from volskel.io.rignet import write_rignet


def make_dataset(root, n=3):
    (root / "obj").mkdir(parents=True)
    (root / "rig_info").mkdir()
    m = trimesh.creation.capsule(height=2.0, radius=0.4)
    m.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    m.apply_translation([0, 1.4, 0])
    for i in range(n):
        m.export(root / "obj" / f"m{i}.obj")
        write_rignet(biped(), root / "rig_info" / f"m{i}.txt")
    (root / "split.json").write_text(json.dumps({"train": ["m0"], "test": ["m1", "m2"]}))
    return np.ptp(m.vertices, axis=0).max()


def test_score_command_table_json_and_failures(tmp_path, run_cli):
    scale = make_dataset(tmp_path / "data")
    pred = tmp_path / "pred"
    pred.mkdir()
    ref = biped()
    write_rignet(ref, pred / "m0.txt")
    write_rignet(ref.with_positions(ref.positions + [0, 0, 0.1]), pred / "m1.txt")
    (pred / "m2.txt").write_text("garbage line\n")
    out = tmp_path / "s.json"
    code, stdout, _ = run_cli("score", tmp_path / "data", pred, "--json", out)
    assert code == 0
    assert "m0" in stdout and "mean (3 models)" in stdout and "1 failed: m2" in stdout
    r = json.loads(out.read_text())
    assert set(r["mean"]) == {"cd_j2j", "cd_j2b", "cd_b2b", "mr_pred", "mr_ref", "iou", "prec", "rec", "bone_out",
                              "bad_bones", "detour"}
    assert r["per_model"]["m0"]["cd_j2j"] == 0 and r["per_model"]["m0"]["iou"] == 1
    assert abs(r["per_model"]["m1"]["cd_j2j"] - 0.1 / scale) < 1e-9
    assert r["per_model"]["m2"]["cd_j2j"] == 0.5 and r["per_model"]["m2"]["mr_ref"] == 0
    assert [f["id"] for f in r["failures"]] == ["m2"]
    assert abs(r["mean"]["cd_j2j"] - (0 + 0.1 / scale + 0.5) / 3) < 1e-9

    code, stdout, _ = run_cli("score", tmp_path / "data", pred, "--split", "test", "-q")
    assert code == 0 and "mean (2 models)" in stdout


def test_score_missing_prediction_is_a_failure(tmp_path, run_cli):
    make_dataset(tmp_path / "data", n=1)
    (tmp_path / "pred").mkdir()
    code, stdout, _ = run_cli("score", tmp_path / "data", tmp_path / "pred")
    assert code == 0 and "1 failed: m0" in stdout


def test_score_bad_dataset_exits_2(tmp_path, run_cli):
    code, _, err = run_cli("score", tmp_path, tmp_path)
    assert code == 2 and "not a RigNet-layout dataset" in err


def test_tune_searches_the_given_grid_and_saves_its_best(tmp_path, run_cli):
    import shutil

    from volskel.model.runtime import shipped_model_path

    make_dataset(tmp_path / "data")
    model = tmp_path / "model.onnx"
    shutil.copy(shipped_model_path(), model)
    shutil.copy(shipped_model_path().with_suffix(".json"), model.with_suffix(".json"))
    code, out, err = run_cli("tune", tmp_path / "data", "--split", "test", "--weights", model,
                             "--sigmas", "2.5", "--thresholds", "0.2", "0.5", "--save")
    assert code == 0, err
    rows = [line.split() for line in out.splitlines() if line.startswith("   2.5 ")]
    assert [r[1] for r in rows] == ["0.200", "0.500"] and sum(r[-1] == "*" for r in rows) == 1
    best = next(float(r[1]) for r in rows if r[-1] == "*")
    saved = json.loads(model.with_suffix(".json").read_text())
    assert saved["extraction"] == {"sigma": 2.5, "threshold": best}
    assert saved["extraction_tuning"]["models"] == 2 and saved["net"]  # the network's settings are kept


def test_score_bones_lists_each_bad_bone_and_detour_by_name(tmp_path, run_cli):
    from volskel.rig import Skeleton

    scale = make_dataset(tmp_path / "data", n=2)
    pred = tmp_path / "pred"
    pred.mkdir()
    ref = biped()
    write_rignet(ref, pred / "m0.txt")
    # the right foot hangs from the left foot (a detour) and a joint far outside hangs from the head
    parents = list(ref.parents)
    parents[ref.names.index("r_foot")] = ref.names.index("l_foot")
    bad = Skeleton(ref.names + ["hat"], np.vstack([ref.positions, [[1.5, 2.0, 0.0]]]),
                   parents + [ref.names.index("head")])
    write_rignet(bad, pred / "m1.txt")
    out = tmp_path / "s.json"
    code, stdout, _ = run_cli("score", tmp_path / "data", pred, "--bones", "--json", out)
    assert code == 0
    rows = json.loads(out.read_text())["per_model"]
    assert rows["m0"]["bones"] == []
    flagged = {(f["parent"], f["child"]): f for f in rows["m1"]["bones"]}
    assert set(flagged) == {("l_foot", "r_foot"), ("head", "hat")}
    foot, hat = flagged["l_foot", "r_foot"], flagged["head", "hat"]
    # the feet sit on the capsule's tip: the bone between them is outside as well as a detour
    assert foot["detour"] and foot["bad"] and foot["near"] == ["l_foot", "r_foot"]
    # the reference joins the feet through the hips: each leg 0.5385 + 0.5099 long
    assert foot["reference_path"] == pytest.approx(2 * (np.hypot(0.2, 0.5) + np.hypot(0.5, 0.1)) / scale)
    assert foot["length"] == pytest.approx(0.4 / scale)
    assert hat["bad"] and not hat["detour"] and hat["outside"] > 0.5
    assert "l_foot -> r_foot" in stdout and "head -> hat" in stdout
    code, stdout, _ = run_cli("score", tmp_path / "data", pred)
    assert "detours (the reference tree" not in stdout  # only with --bones
