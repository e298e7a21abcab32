"""The error contract on hostile inputs, as whole processes: one line on stderr, exit code 2, no
traceback, no warning, nothing half-written; and the same input gives the same rig."""

import json
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from volskel.model.runtime import openvino_available

torch = pytest.importorskip("torch")


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory):
    from volskel.model.export import export_onnx
    from volskel.model.hourglass import NetConfig, SkeletonNet

    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("model") / "tiny.onnx"
    export_onnx(SkeletonNet(NetConfig(grid=24, modules=1)).eval(), path,
                meta={"extraction": {"sigma": 18.0, "threshold": 0.3}})
    return path


def volskel(*args, cwd=None):
    r = subprocess.run([sys.executable, "-m", "volskel", *map(str, args)], capture_output=True, text=True, cwd=cwd,
                       timeout=300)
    return r.returncode, r.stdout, r.stderr


def assert_one_line_error(code, err, *words):
    lines = err.strip().splitlines()
    assert code == 2, (code, err)
    assert len(lines) == 1 and lines[0].startswith("volskel"), err
    for w in words:
        assert w in lines[0], (w, err)


def write_obj(path: Path, v, f) -> Path:
    lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in v] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in f]
    path.write_text("\n".join(lines) + "\n")
    return path


def cube(tmp_path, scale, name="cube.obj"):
    b = trimesh.creation.box()
    return write_obj(tmp_path / name, b.vertices * scale, b.faces)


@pytest.mark.parametrize("scale", [1e39, 1e100, 1e200])
def test_huge_coordinates_are_refused_in_one_line(tmp_path, tiny_model, scale):
    """Before: a segfault in libigl (1e39) or an internal error after RuntimeWarnings."""
    mesh = cube(tmp_path, scale)
    code, _, err = volskel("predict", mesh, "-o", tmp_path / "o.glb", "--weights", tiny_model)
    assert_one_line_error(code, err, "accepts up to")
    rig = tmp_path / "r.txt"
    rig.write_text("joints a 0 0 0\njoints b 0 1 0\nroot a\nhier a b\n")
    code, _, err = volskel("skin", mesh, rig, "-o", tmp_path / "s.glb")
    assert_one_line_error(code, err, "accepts up to")
    assert not list(tmp_path.glob("*.glb"))


def test_a_vertex_far_from_the_rest_is_refused(tmp_path, tiny_model):
    s = trimesh.creation.icosphere(2)
    v = np.array(s.vertices)
    v[0] = [1e30, 0, 0]
    code, _, err = volskel("predict", write_obj(tmp_path / "far.obj", v, s.faces), "-o", tmp_path / "o.glb",
                           "--weights", tiny_model)
    assert_one_line_error(code, err, "far from the rest")


def test_the_largest_accepted_scale_works(tmp_path, tiny_model):
    from volskel.io.rignet import read_rignet

    code, _, err = volskel("predict", cube(tmp_path, 1e37), "-o", tmp_path / "o.glb", "--weights", tiny_model,
                           "--format", "all")
    assert code == 0 and not err.strip(), err
    assert np.abs(read_rignet(tmp_path / "o.txt").positions).max() > 1e35


def test_a_tiny_mesh_keeps_its_joints_in_text_outputs(tmp_path, tiny_model):
    """Before: every joint written as 0.00000000 at 1e-30 scale."""
    from volskel.io.bvh import read_bvh
    from volskel.io.rignet import read_rignet

    code, _, err = volskel("predict", cube(tmp_path, 1e-30), "-o", tmp_path / "o.txt", "--weights", tiny_model,
                           "--format", "all")
    assert code == 0, err
    txt, bvh = read_rignet(tmp_path / "o.txt"), read_bvh(tmp_path / "o.bvh")
    assert 1e-31 < np.abs(txt.positions).max() < 1e-30  # the cube spans ±0.5e-30 (before: every joint 0.0)
    np.testing.assert_allclose(bvh.positions, txt.positions, rtol=1e-9, atol=1e-45)


def test_a_single_triangle_is_rigged_everywhere(tmp_path, tiny_model):
    """Before: ValueError / IndexError internal errors."""
    tri = write_obj(tmp_path / "tri.obj", [[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    for args in (("-o", tmp_path / "a.glb"), ("-o", tmp_path / "all", "--format", "all"),
                 ("-o", tmp_path / "g.glb", "--granularity", "1")):
        code, _, err = volskel("predict", tri, *args, "--weights", tiny_model)
        assert code == 0 and not err.strip(), err
    code, _, err = volskel("features", tri, "-o", tmp_path / "tri.npz", "--grid", "24")
    assert code == 0, err
    rig = tmp_path / "one.txt"
    rig.write_text("joints a 0.3 0.3 0\nroot a\n")
    code, _, err = volskel("skin", tri, rig, "-o", tmp_path / "s.glb")
    assert code == 0 and (tmp_path / "s.glb").is_file(), err


@pytest.mark.parametrize("value", ["nan", "inf", "-1", "5", "abc"])
def test_bad_granularity_is_one_line(tmp_path, tiny_model, value):
    tri = write_obj(tmp_path / "tri.obj", [[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    code, _, err = volskel("predict", tri, "--granularity", value, "--weights", tiny_model)
    assert_one_line_error(code, err, "--granularity")


def test_outputs_that_cannot_be_written(tmp_path, tiny_model):
    mesh = cube(tmp_path, 1.0)
    read_only = tmp_path / "ro"
    read_only.mkdir()
    read_only.chmod(0o555)
    cases = [(tmp_path / "ro" / "x.glb", "cannot write"), (mesh / "x.glb", "is a file"),
             (mesh, "cannot write a rig as '.obj'"), (tmp_path / "rig.fbx", "'.fbx'")]
    try:
        for out, words in cases:
            if out.parent == read_only and subprocess.run(["id", "-u"], capture_output=True, text=True).stdout.strip() == "0":
                # root writes anywhere: a read-only location for root is /proc
                out = Path("/proc/volskel-test/x.glb")
            code, _, err = volskel("predict", mesh, "-o", out, "--weights", tiny_model)
            assert_one_line_error(code, err)
            assert words in err or "cannot write" in err, err
            assert ".tmp" not in err
    finally:
        read_only.chmod(0o755)
    assert not (tmp_path / "rig.fbx").exists()  # before: created a folder
    assert mesh.read_text().startswith("v ")


def test_batch_never_lets_two_inputs_share_an_output_nor_rigs_its_own(tmp_path, tiny_model):
    folder = tmp_path / "in"
    folder.mkdir()
    tri = trimesh.creation.icosphere(1)
    tri.export(folder / "same.obj")
    tri.export(folder / "same.ply")
    code, out, err = volskel("predict", folder, "-o", folder, "--weights", tiny_model)
    assert code == 0 and "rigged 2/2" in out, err
    assert {p.name for p in folder.glob("*.glb")} == {"same_obj.glb", "same_ply.glb"}
    code, out, err = volskel("predict", folder, "-o", folder, "--weights", tiny_model)
    assert code == 0 and "rigged 2/2" in out, (out, err)  # before: rigged its own outputs too
    code, out, err = volskel("predict", ".", "--weights", tiny_model, cwd=folder)
    assert code == 0 and "rigged 2/2" in out and (tmp_path / "in_rigs").is_dir(), (out, err)


@pytest.mark.parametrize("rig,words", [
    ("joints a 0 0 0\njoints b 0 1 0\nroot a\nhier a b\nskin -1 a 1.0\n", "cannot parse"),
    ("joints a 0 0 0\njoints b 0 1 0\nroot ghost\nhier a b\n", "unknown joint"),
    ("joints a nan 0 0\njoints b 0 1 0\nroot a\nhier a b\n", "cannot parse"),
])
def test_bad_rigs_for_skin(tmp_path, rig, words):
    mesh = cube(tmp_path, 1.0)
    (tmp_path / "r.txt").write_text(rig)
    code, _, err = volskel("skin", mesh, tmp_path / "r.txt", "-o", tmp_path / "s.glb")
    assert_one_line_error(code, err, words)
    assert not (tmp_path / "s.glb").exists()


def test_truncated_bvh_for_skin(tmp_path):
    from volskel.io.bvh import format_bvh
    from volskel.rig import Skeleton

    text = format_bvh(Skeleton(["a", "b", "c"], [[0, 0, 0], [0, 1, 0], [0, 2, 0]], [-1, 0, 1]))
    (tmp_path / "t.bvh").write_text(text[: len(text) // 3])
    code, _, err = volskel("skin", cube(tmp_path, 1.0), tmp_path / "t.bvh", "-o", tmp_path / "s.glb")
    assert_one_line_error(code, err, "truncated")


def small_dataset(root: Path, n: int = 2) -> Path:
    (root / "obj").mkdir(parents=True)
    (root / "rig_info").mkdir()
    for i in range(n):
        box = trimesh.creation.box(extents=[0.3, 1.0, 0.3])
        write_obj(root / "obj" / f"m{i}.obj", box.vertices, box.faces)
        (root / "rig_info" / f"m{i}.txt").write_text("joints a 0 -0.4 0\njoints b 0 0.4 0\nroot a\nhier a b\n")
    return root


@pytest.mark.parametrize("name,content", [("meta.json", "[1, 2]"), ("meta.json", '{"models": [1]}'),
                                          ("meta.json", '{"models": {"m0": null}}'), ("meta.json", "{not json"),
                                          ("meta.json", b"\xff\xfe\x00binary"), ("split.json", "[1]"),
                                          ("split.json", "{nope")])
def test_score_on_malformed_dataset_files(tmp_path, name, content):
    data = small_dataset(tmp_path / "d")
    (data / name).write_bytes(content if isinstance(content, bytes) else content.encode())
    pred = tmp_path / "pred"
    pred.mkdir()
    code, out, err = volskel("score", data, pred, "--split", "test" if name == "split.json" else "all")
    if name == "meta.json" and content == '{"models": {"m0": null}}':
        assert code == 0, err  # a null entry is only a model without metadata
        return
    assert_one_line_error(code, err, name)


def test_score_on_an_empty_dataset_writes_valid_json(tmp_path):
    data = tmp_path / "d"
    (data / "obj").mkdir(parents=True)
    (data / "rig_info").mkdir()
    (tmp_path / "p").mkdir()
    code, out, err = volskel("score", data, tmp_path / "p", "--json", tmp_path / "s.json")
    assert code == 0, err
    doc = json.loads((tmp_path / "s.json").read_text(), parse_constant=lambda c: pytest.fail(f"{c} in JSON"))
    assert doc["count"] == 0 and doc["mean"]["cd_j2j"] is None


def test_eval_scores_the_rest_when_one_reference_is_broken(tmp_path):
    data = small_dataset(tmp_path / "d", n=3)
    (data / "rig_info" / "m1.txt").write_text("joints a 0 0 0\nhier a ghost\n")
    out = tmp_path / "e"
    code, stdout, err = volskel("eval", data, "--split", "all", "--method", "thinning,reference", "--out", out,
                                "--no-pictures")
    assert code == 0, err
    res = json.loads((out / "results.json").read_text())
    assert res["methods"]["thinning"]["count"] == 2
    assert [b["id"] for b in res["broken_references"]] == ["m1"]
    assert "m1" in (out / "results.md").read_text()
    assert res["methods"]["reference"]["mean"]["cd_j2j"] == 0.0


def test_bad_models_devices_and_ports(tmp_path):
    tri = write_obj(tmp_path / "tri.obj", [[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    (tmp_path / "garbage.onnx").write_bytes(b"\x08\x01garbage" * 100)
    code, _, err = volskel("predict", tri, "--weights", tmp_path / "garbage.onnx")
    assert_one_line_error(code, err, "cannot load the model")
    code, _, err = volskel("predict", tri, "--device", "cuda", "--backend", "onnx")
    assert_one_line_error(code, err, "cuda")
    if openvino_available():
        code, _, err = volskel("predict", tri, "--weights", tmp_path / "garbage.onnx", "--backend", "openvino")
        assert_one_line_error(code, err, "cannot load the model")
        code, _, err = volskel("predict", tri, "--device", "cuda", "--backend", "openvino")
        assert_one_line_error(code, err, "cpu")
    code, _, err = volskel("serve", "--port", "99999", "--no-browser")
    assert_one_line_error(code, err, "--port")
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        code, out, err = volskel("serve", "--port", busy.getsockname()[1], "--no-browser")
    assert_one_line_error(code, err, "in use")
    assert "http://" not in out  # before: printed the URL, then a uvicorn error


def test_export_onnx_without_torch_says_what_to_install(run_cli, monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "torch", None)  # import torch now raises ImportError
    code, _, err = run_cli("export-onnx", tmp_path / "best.pt", "-o", tmp_path / "m.onnx")
    assert code == 2 and "pip install 'volskel[train]'" in err


def test_the_same_input_gives_the_same_rig_and_the_backends_agree(tmp_path):
    """Two runs write identical files (before: 38, 38 and 36 joints); the shipped model on torch
    and on onnxruntime gives the same tree, joints within a tenth of a voxel; on OpenVINO (fp32
    like onnxruntime) within a thousandth."""
    from volskel.io.rignet import read_rignet

    example = Path(__file__).resolve().parents[1] / "examples" / "soup_humanoid.glb"
    for k in (1, 2):
        code, _, err = volskel("predict", example, "-o", tmp_path / f"t{k}.txt", "--backend", "torch")
        assert code == 0, err
    assert (tmp_path / "t1.txt").read_bytes() == (tmp_path / "t2.txt").read_bytes()
    code, _, err = volskel("predict", example, "-o", tmp_path / "o.txt", "--backend", "onnx")
    assert code == 0, err
    a, b = read_rignet(tmp_path / "t1.txt"), read_rignet(tmp_path / "o.txt")
    assert a.names == b.names and list(a.parents) == list(b.parents)
    from volskel.features.grid import GRID_MARGIN
    from volskel.model.runtime import model_meta

    grid = model_meta()["net"]["grid"]
    voxel = np.ptp(a.positions, axis=0).max() / (grid - 2 * GRID_MARGIN)  # the model spans this many voxels
    assert np.abs(a.positions - b.positions).max() < 0.1 * voxel
    if openvino_available():
        code, _, err = volskel("predict", example, "-o", tmp_path / "v.txt", "--backend", "openvino")
        assert code == 0, err
        c = read_rignet(tmp_path / "v.txt")
        assert c.names == b.names and list(c.parents) == list(b.parents)
        assert np.abs(c.positions - b.positions).max() < 1e-3 * voxel


def test_help_and_argument_errors_load_no_heavy_library():
    """`volskel --help` and a bad option answer without numpy, trimesh, torch or onnxruntime."""
    code = ("import sys\nfrom volskel.cli import main\n"
            "for argv in (['--help'], ['predict', '--help'], ['predict', 'x.obj', '--granularity', 'nan']):\n"
            "    try:\n        main(argv)\n    except SystemExit:\n        pass\n"
            "heavy = [m for m in ('numpy', 'trimesh', 'torch', 'onnxruntime', 'scipy', 'igl') if m in sys.modules]\n"
            "print(heavy)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.stdout.strip().splitlines()[-1] == "[]", r.stdout + r.stderr


def test_rigging_a_mesh_imports_no_scoring_or_training_library(tmp_path):
    """What `volskel predict -o X.glb` runs does not import scipy.optimize (scoring's Hungarian
    match, 0.17 s of import) or torch (the onnxruntime backend needs neither)."""
    example = Path(__file__).resolve().parents[1] / "examples" / "soup_humanoid.glb"
    code = ("import sys\nfrom volskel.cli import main\n"
            "assert main(['predict', sys.argv[1], '-o', sys.argv[2], '--backend', 'onnx']) == 0\n"
            "print([m for m in ('scipy.optimize', 'torch') if m in sys.modules])\n")
    out = tmp_path / "x.glb"
    r = subprocess.run([sys.executable, "-c", code, str(example), str(out)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and out.is_file(), r.stderr
    assert r.stdout.strip().splitlines()[-1] == "[]", r.stdout + r.stderr
