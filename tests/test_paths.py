"""Where data and runs live: the clone's data/ and runs/, or $VOLSKEL_HOME's."""

from pathlib import Path

from volskel.paths import resolve


def test_data_and_runs_follow_volskel_home(monkeypatch, tmp_path):
    monkeypatch.delenv("VOLSKEL_HOME", raising=False)
    assert resolve("data/zeroad") == Path("data/zeroad")
    monkeypatch.setenv("VOLSKEL_HOME", str(tmp_path))
    assert resolve("data/zeroad") == tmp_path / "data" / "zeroad"
    assert resolve("runs/cpu-48/best.pt") == tmp_path / "runs" / "cpu-48" / "best.pt"
    assert resolve("meshes/hero.obj") == Path("meshes/hero.obj")  # only data/ and runs/
    assert resolve("/abs/data/x") == Path("/abs/data/x")


def test_training_config_paths_follow_volskel_home(monkeypatch, tmp_path):
    from volskel.train.config import load_config

    monkeypatch.setenv("VOLSKEL_HOME", str(tmp_path))
    cfg = load_config("cpu-48")
    assert cfg.out == str(tmp_path / "runs" / "cpu-48")
    assert cfg.train[0] == str(tmp_path / "data" / "shards" / "zeroad-48-train")


def test_the_repository_has_no_links_out_of_it():
    root = Path(__file__).resolve().parents[1]
    import subprocess

    tracked = subprocess.run(["git", "ls-files", "-s"], cwd=root, capture_output=True, text=True).stdout
    if not tracked:  # not a git checkout (an sdist): nothing to check
        return
    links = [line.split("\t")[1] for line in tracked.splitlines() if line.startswith("120000")]
    assert links == [], f"committed symlinks: {links}"


def test_missing_inputs_name_the_command_that_makes_them(run_cli, tmp_path, monkeypatch):
    monkeypatch.setenv("VOLSKEL_HOME", str(tmp_path))
    code, _, err = run_cli("tune", "data/zeroad", "--split", "val")
    assert code == 2 and "volskel data" in err
    code, _, err = run_cli("export-onnx", "runs/cpu-48/best.pt", "-o", tmp_path / "m.onnx")
    assert code == 2 and "volskel train" in err


def test_an_exported_model_lands_where_tune_and_eval_look_for_it(run_cli, tmp_path, monkeypatch):
    """`export-onnx runs/X/best.pt -o runs/X/model.onnx` writes under $VOLSKEL_HOME, like the
    checkpoint it reads (before: into the working directory, where `--weights runs/X/model.onnx`
    of tune and eval did not look)."""
    import pytest

    torch = pytest.importorskip("torch")
    pytest.importorskip("onnx")
    from volskel.model.hourglass import NetConfig, SkeletonNet

    monkeypatch.setenv("VOLSKEL_HOME", str(tmp_path / "home"))
    monkeypatch.chdir(tmp_path)
    run = tmp_path / "home" / "runs" / "x"
    run.mkdir(parents=True)
    net = SkeletonNet(NetConfig(grid=16, modules=1))
    torch.save({"model": net.state_dict(), "net": net.cfg.to_dict()}, run / "best.pt")
    code, _, err = run_cli("export-onnx", "runs/x/best.pt", "-o", "runs/x/model.onnx")
    assert code == 0, err
    assert (run / "model.onnx").is_file() and (run / "model.json").is_file()
    assert not (tmp_path / "runs").exists()


def test_train_without_shards_names_the_build_command(run_cli, tmp_path, monkeypatch):
    monkeypatch.setenv("VOLSKEL_HOME", str(tmp_path))
    code, _, err = run_cli("train", "cpu-48", "--steps", "1")
    assert code == 2 and "volskel data build" in err and len(err.strip().splitlines()) == 1


def test_synth_writes_its_split(tmp_path):
    import json

    from volskel.data.synth.generate import VAL_START, generate_dataset

    generate_dataset(tmp_path / "synth", count=2, start=VAL_START - 1, workers=1)
    split = json.loads((tmp_path / "synth" / "split.json").read_text())
    assert split["train"] == [f"synth_0_{VAL_START - 1:06d}"] and split["val"] == [f"synth_0_{VAL_START:06d}"]
