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


def sphere_with_a_far_vertex(path: Path, distance: float, subdivisions: int) -> Path:
    """An icosphere OBJ (radius 1) whose first vertex is moved to x = ``distance``."""
    s = trimesh.creation.icosphere(subdivisions)
    v = np.array(s.vertices)
    v[0] = [distance, 0, 0]
    return write_obj(path, v, s.faces)


def test_a_vertex_far_from_the_rest_is_refused(tmp_path, tiny_model):
    code, _, err = volskel("predict", sphere_with_a_far_vertex(tmp_path / "far.obj", 1e30, 2), "-o", tmp_path / "o.glb",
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


# ----------------------------------------------------------------------------- glTF URIs
def gltf_pointing_at(folder: Path, uri: str, image_uri: str | None = None) -> tuple[Path, bytes]:
    """A .gltf in ``folder`` whose only buffer's URI is ``uri``, and the bytes that buffer must
    hold to make a valid tetrahedron: whatever file the URI names, if read, gives a rig."""
    from volskel.io.gltf import gltf_document

    tet = trimesh.creation.box()
    doc = gltf_document(tet.vertices, tet.faces, None)
    blob = doc.binary_blob()
    tree = json.loads(doc.to_json())
    tree["buffers"] = [{"byteLength": len(blob), "uri": uri}]
    if image_uri is not None:
        tree["images"] = [{"uri": image_uri}]
    path = folder / "downloaded.gltf"
    path.write_text(json.dumps(tree))
    return path, blob


def test_a_gltf_reads_buffers_beside_it_and_below(tmp_path, tiny_model):
    for uri, where in (("model.bin", "model.bin"), ("sub/dir/model%20data.bin", "sub/dir/model data.bin"),
                       ("sub/../model.bin", "model.bin"), ("textures\\..\\model.bin", "model.bin")):
        path, blob = gltf_pointing_at(tmp_path, uri, image_uri="textures/skin.png")
        (tmp_path / where).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / where).write_bytes(blob)
        code, _, err = volskel("predict", path, "-o", tmp_path / "rig.glb", "--weights", tiny_model)
        assert code == 0 and (tmp_path / "rig.glb").is_file(), (uri, err)
        (tmp_path / "rig.glb").unlink()
    inside = tmp_path / "inside"
    inside.mkdir()
    (inside / "real.bin").write_bytes(blob)
    (tmp_path / "link.bin").symlink_to(inside / "real.bin")  # a symlink that stays in the folder
    path, _ = gltf_pointing_at(tmp_path, "link.bin")
    code, _, err = volskel("predict", path, "-o", tmp_path / "rig.glb", "--weights", tiny_model)
    assert code == 0, err


@pytest.mark.parametrize("variant", ["absolute", "dotdot", "percent-dotdot", "file-scheme", "proc", "private",
                                     "symlink-out", "folder", "fifo", "image-absolute", "image-dotdot", "missing"])
def test_a_gltf_cannot_read_files_outside_its_folder(tmp_path, tiny_model, variant):
    """Before: the named file's bytes became the rig's vertices (108 bytes of /etc/passwd, a
    mode-600 secret). Every target here holds exactly the bytes of a valid mesh, so reading it
    would give a rig: refusing is the only way to exit 2."""
    import os

    home = tmp_path / "downloads"
    home.mkdir()
    _, blob = gltf_pointing_at(home, "x")
    secret = tmp_path / "secret.bin"
    secret.write_bytes(blob)
    secret.chmod(0o600)
    depth = len(home.resolve().parts) - 1
    uri, image = {
        "absolute": (str(secret), None),
        "dotdot": ("../secret.bin", None),
        "percent-dotdot": ("%2e%2e/secret.bin", None),
        "file-scheme": (secret.resolve().as_uri(), None),
        "proc": ("../" * depth + "proc/self/environ", None),
        "private": ("../" * depth + str(secret.resolve())[1:], None),
        "symlink-out": ("alias.bin", None),
        "folder": ("sub", None),
        "fifo": ("pipe.bin", None),
        "image-absolute": ("model.bin", "/etc/passwd"),
        "image-dotdot": ("model.bin", "../../../../etc/passwd"),
        "missing": ("nowhere/model.bin", None),
    }[variant]
    path, _ = gltf_pointing_at(home, uri, image)
    (home / "model.bin").write_bytes(blob)
    (home / "alias.bin").symlink_to(secret)
    (home / "sub").mkdir()
    os.mkfifo(home / "pipe.bin")
    out = tmp_path / "rig.glb"
    code, _, err = volskel("predict", path, "-o", out, "--weights", tiny_model)
    assert_one_line_error(code, err, "downloaded.gltf")
    assert repr(image or uri) in err  # the URI as written...
    if str(tmp_path) not in (image or uri):
        assert str(tmp_path) not in err  # ...never a resolved path
    assert not out.exists()
    # the same rule where a glTF is read as a rig (`volskel skin`, references)
    rig = tmp_path / "r.txt"
    rig.write_text("joints a 0 0 0\njoints b 0 1 0\nroot a\nhier a b\n")
    code, _, err = volskel("skin", path, rig, "-o", tmp_path / "s.glb")
    assert_one_line_error(code, err, "downloaded.gltf")
    assert not (tmp_path / "s.glb").exists()


# ----------------------------------------------------------------------------- the review's table
BOX_OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n"


def test_special_files_as_input_are_one_line(tmp_path, tiny_model):
    import os

    os.mkfifo(tmp_path / "pipe.obj")
    for src in ("/dev/null", tmp_path / "pipe.obj"):
        code, _, err = volskel("predict", src, "--weights", tiny_model)
        assert_one_line_error(code, err, "neither a mesh file nor a folder")
    code, _, err = volskel("predict", tmp_path / "no\nsuch.obj", "--weights", tiny_model)
    assert_one_line_error(code, err, "'")  # quoted, its newline escaped: still one line
    assert "\\n" in err


@pytest.mark.parametrize("name,content", [
    ("garbage", bytes(np.random.default_rng(0).integers(0, 256, 20000, dtype=np.uint8))),
    ("html", b"<html><body>" + b"<p>hello</p>\n" * 300 + b"</body></html>"),
    ("lines", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2\nl 2 3\n"),
    ("cr-garbage", b"\r".join([b"hello world"] * 500)),
    ("non-numeric", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf a b c\n"),
    ("nan", BOX_OBJ.replace("v 0 0 1", "v nan 0 1").encode()),
    ("wrap-20-digits", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999999999\n"),
    ("wrap-2**32+3", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4294967299\n"),
])
def test_bad_obj_text_is_one_line_of_volskel(tmp_path, tiny_model, name, content):
    """Before: up to 1,434 lines of libigl's readOBJ() warnings, its text glued to volskel's line,
    or an index wrapped into a valid triangle (exit 0)."""
    path = tmp_path / f"{name}.obj"
    path.write_bytes(content)
    code, _, err = volskel("predict", path, "-o", tmp_path / "r.glb", "--weights", tiny_model)
    assert_one_line_error(code, err, f"{name}.obj")
    assert "readOBJ" not in err and not (tmp_path / "r.glb").exists()


def test_obj_with_a_byte_order_mark_or_cr_line_ends_is_read(tmp_path, tiny_model):
    from volskel.io.mesh import load_mesh

    plain = load_mesh(write_obj(tmp_path / "plain.obj", *(lambda b: (b.vertices, b.faces))(trimesh.creation.box())))
    text = (tmp_path / "plain.obj").read_bytes()
    for name, data in (("bom", b"\xef\xbb\xbf" + text), ("cr", text.replace(b"\n", b"\r")),
                       ("bom-crlf", b"\xef\xbb\xbf" + text.replace(b"\n", b"\r\n"))):
        (tmp_path / f"{name}.obj").write_bytes(data)
        m = load_mesh(tmp_path / f"{name}.obj")
        np.testing.assert_array_equal(m.vertices, plain.vertices)
        np.testing.assert_array_equal(m.faces, plain.faces)
    code, _, err = volskel("predict", tmp_path / "cr.obj", "-o", tmp_path / "r.glb", "--weights", tiny_model)
    assert code == 0 and not err.strip(), err


def test_a_vertex_far_but_finite_gives_a_rig(tmp_path, tiny_model):
    """Before: an internal ValueError (the curvature patches' thinning kept no point)."""
    code, _, err = volskel("predict", sphere_with_a_far_vertex(tmp_path / "far.obj", 1e5, 3), "-o", tmp_path / "o.glb",
                           "--weights", tiny_model)
    assert code == 0 and (tmp_path / "o.glb").is_file(), err


@pytest.mark.parametrize("args,words", [
    (("--grid", "0"), "--grid"), (("--grid", "-8"), "--grid"), (("--grid", "1"), "--grid"), (("--grid", "7"), "--grid"),
    (("--falloff", "nan"), "--falloff"), (("--falloff", "inf"), "--falloff"), (("--falloff", "-1"), "--falloff"),
])
def test_skin_options_are_range_checked(tmp_path, args, words):
    mesh = cube(tmp_path, 1.0)
    rig = tmp_path / "r.txt"
    rig.write_text("joints a 0.5 0.2 0.5\njoints b 0.5 0.8 0.5\nroot a\nhier a b\n")
    code, _, err = volskel("skin", mesh, rig, "-o", tmp_path / "s.glb", *args)
    assert_one_line_error(code, err, words)
    assert not (tmp_path / "s.glb").exists()


def test_skin_with_a_joint_far_away_and_a_grid_beyond_memory(tmp_path):
    mesh = cube(tmp_path, 1.0)
    rig = tmp_path / "r.txt"
    rig.write_text("joints a 0.5 0.2 0.5\njoints b 0 1e308 0\nroot a\nhier a b\n")
    code, _, err = volskel("skin", mesh, rig, "-o", tmp_path / "s.glb")
    assert_one_line_error(code, err, "joint 'b'", "mesh's own frame")
    code, _, err = volskel("features", mesh, "-o", tmp_path / "f.npz", "--grid", "10000")
    assert_one_line_error(code, err, "--grid 10000 needs about")
    assert not list(tmp_path.glob("*.glb")) and not list(tmp_path.glob("*.npz"))


def test_no_output_is_written_unless_every_one_can_be(tmp_path, tiny_model):
    """Before: `--format all` with r.txt a folder left r.glb behind; so did a --preview whose
    PNG was a folder, and `features --png` under a file left the .npz."""
    mesh = cube(tmp_path, 1.0)
    (tmp_path / "r.txt").mkdir()
    (tmp_path / "q.png").mkdir()
    for args in (("-o", tmp_path / "r.glb", "--format", "all"), ("-o", tmp_path / "q.glb", "--preview")):
        code, _, err = volskel("predict", mesh, *args, "--weights", tiny_model)
        assert_one_line_error(code, err, "is a folder")
    code, _, err = volskel("features", mesh, "-o", tmp_path / "f.npz", "--png", mesh / "s.png", "--grid", "24")
    assert_one_line_error(code, err, "is a file, not a folder")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cube.obj", "q.png", "r.txt"]


def test_outputs_never_overwrite_inputs_nor_change_format_silently(tmp_path, tiny_model):
    mesh = cube(tmp_path, 1.0)
    rig = tmp_path / "rig.txt"
    rig.write_text("joints a 0.5 0.2 0.5\njoints b 0.5 0.8 0.5\nroot a\nhier a b\n")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    code, _, err = volskel("skin", mesh, rig, "-o", rig)
    assert_one_line_error(code, err, "is an input")
    glb = tmp_path / "m.glb"
    code, _, err = volskel("skin", mesh, rig, "-o", tmp_path / "s.obj")
    assert_one_line_error(code, err, ".glb", ".txt")
    code, _, err = volskel("features", mesh, "-o", mesh)
    assert_one_line_error(code, err, ".npz")
    code, _, err = volskel("features", mesh, "-o", tmp_path / "f.txt")
    assert_one_line_error(code, err, ".npz")
    code, _, err = volskel("predict", mesh, "-o", tmp_path / "r.txt", "--format", "bvh", "--weights", tiny_model)
    assert_one_line_error(code, err, "--format is bvh")
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before
    # a skinned GLB in, the same GLB out: refused too
    code, _, err = volskel("skin", mesh, rig, "-o", glb)
    assert code == 0, err
    data = glb.read_bytes()
    code, _, err = volskel("skin", glb, rig, "-o", glb)
    assert_one_line_error(code, err, "is an input")
    assert glb.read_bytes() == data
    code, _, err = volskel("predict", mesh, "-o", tmp_path / "r.txt", "--format", "txt", "--weights", tiny_model)
    assert code == 0 and (tmp_path / "r.txt").is_file(), err


def test_a_privileged_port_says_not_permitted(tmp_path):
    """Before: "in use". Run as an unprivileged user (root may bind port 80)."""
    import os
    import shutil

    cmd = [sys.executable, "-c", "from volskel.viewer.app import check_port\ncheck_port(80)"]
    if os.geteuid() == 0:
        if shutil.which("setpriv") is None:
            pytest.skip("root without setpriv: no unprivileged user to run as")
        cmd = ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups", *cmd]
        probe = subprocess.run([*cmd[:4], sys.executable, "-c", "import volskel.viewer.app"], capture_output=True,
                               timeout=60, cwd="/")
        if probe.returncode != 0:
            pytest.skip("the unprivileged user cannot read this checkout or its environment")
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=60, cwd="/")
    assert r.returncode != 0 and "not permitted" in r.stderr and "in use" not in r.stderr, r.stderr


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_ctrl_c_stops_a_batch_at_once_and_writes_nothing_after(tmp_path, tiny_model, jobs):
    """Before: 1 try in 14 exited 0 with a KeyboardInterrupt trace and wrote 3 more rigs; with 2
    workers 2-5 rigs were written 1.7-4.6 s after the interrupt. Ctrl-C reaches the whole
    process group, as a terminal sends it."""
    import os
    import signal
    import time

    from volskel.data.primitives import soup_humanoid

    src = tmp_path / "in"
    src.mkdir()
    soup_humanoid(12).export(src / "m00.obj")
    for i in range(1, 12):
        (src / f"m{i:02d}.obj").write_bytes((src / "m00.obj").read_bytes())
    for attempt, delay in enumerate((0.0, 0.15, 0.4)):
        out = tmp_path / f"out{attempt}"
        p = subprocess.Popen([sys.executable, "-m", "volskel", "predict", src, "-o", out, "--jobs", jobs,
                              "--weights", tiny_model], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             start_new_session=True, text=True)
        deadline = time.time() + 240
        while not (out.is_dir() and [f for f in out.iterdir() if not f.name.startswith(".")]):
            assert p.poll() is None and time.time() < deadline, p.communicate()
            time.sleep(0.02)
        time.sleep(delay)
        interrupted = time.time()
        os.killpg(p.pid, signal.SIGINT)
        _, err = p.communicate(timeout=30)
        took = time.time() - interrupted
        assert p.returncode == 130 and took < 3.0, (p.returncode, took, err)
        assert err.strip() == "volskel: interrupted", err
        time.sleep(1.0)  # a worker left running would write now
        ps = subprocess.run(["ps", "-o", "stat=,cmd=", "-g", str(p.pid)], capture_output=True, text=True).stdout
        assert not [ln for ln in ps.splitlines() if not ln.lstrip().startswith("Z")], ps  # none left running
        late = [f.name for f in out.iterdir() if f.stat().st_mtime > interrupted + 0.05]
        assert not late and not [f for f in out.iterdir() if f.name.startswith(".")], late
        assert len(list(out.iterdir())) < 12


# ----------------------------------------------------------------------------- memory from a small file
def peak_rss_mb(*args) -> tuple[int, str, float]:
    """(exit code, stderr, peak resident MB) of `volskel ARGS` in a fresh wrapper process, whose
    only child is that command (RUSAGE_CHILDREN is then that command's peak)."""
    probe = ("import resource, subprocess, sys\n"
             "r = subprocess.run([sys.executable, '-m', 'volskel', *sys.argv[1:]], capture_output=True, text=True)\n"
             "sys.stderr.write(r.stderr)\n"
             "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024)\n"
             "sys.exit(r.returncode)")
    r = subprocess.run([sys.executable, "-c", probe, *map(str, args)], capture_output=True, text=True, timeout=300)
    return r.returncode, r.stderr, float(r.stdout.split()[-1])


@pytest.mark.parametrize("count", [10_000_000, 300_000_000])
def test_an_accessor_count_is_checked_before_anything_is_allocated(tmp_path, tiny_model, count):
    """Before: a 582-byte glTF with an accessor count of 1e7 and no buffer made the CLI allocate
    416 MB (3e8: refused only after 2.4 GB)."""
    import base64

    from volskel.io.gltf import gltf_document

    box = trimesh.creation.box()
    doc = gltf_document(box.vertices, box.faces, None)
    tree = json.loads(doc.to_json())
    blob = doc.binary_blob()
    tree["buffers"] = [{"byteLength": len(blob), "uri": "data:;base64," + base64.b64encode(blob).decode()}]
    for variant in ("no-buffer", "too-long"):
        t = json.loads(json.dumps(tree))
        acc = t["accessors"][t["meshes"][0]["primitives"][0]["attributes"]["POSITION"]]
        acc["count"] = count
        if variant == "no-buffer":
            del acc["bufferView"]
        path = tmp_path / f"{variant}.gltf"
        path.write_text(json.dumps(t))
        code, err, mb = peak_rss_mb("predict", path, "-o", tmp_path / "r.glb", "--weights", tiny_model)
        assert_one_line_error(code, err, f"{variant}.gltf")
        assert mb < 300, mb  # the interpreter and its imports, no array of `count` rows
    assert not (tmp_path / "r.glb").exists()


def test_a_short_glb_binary_chunk_is_one_line(tmp_path, tiny_model):
    """Before: 7 lines of pygltflib warnings."""
    from volskel.io.gltf import write_glb

    box = trimesh.creation.box()
    write_glb(tmp_path / "whole.glb", box.vertices, box.faces, None)
    data = bytearray((tmp_path / "whole.glb").read_bytes())
    short = tmp_path / "short.glb"
    short.write_bytes(bytes(data[:-40]))  # the binary chunk cut, its header unchanged
    shrunk = bytearray(data[:-40])
    json_len = int.from_bytes(shrunk[12:16], "little")
    bin_at = 20 + json_len
    shrunk[bin_at:bin_at + 4] = (int.from_bytes(shrunk[bin_at:bin_at + 4], "little") - 40).to_bytes(4, "little")
    shrunk[8:12] = len(shrunk).to_bytes(4, "little")
    (tmp_path / "consistent.glb").write_bytes(bytes(shrunk))  # lengths agree, the buffer is short
    for name in ("short.glb", "consistent.glb"):
        code, _, err = volskel("predict", tmp_path / name, "-o", tmp_path / "r.glb", "--weights", tiny_model)
        assert_one_line_error(code, err, name)
        assert "pygltflib" not in err and "Warning" not in err


def test_faces_are_counted_before_an_obj_is_parsed(tmp_path, tiny_model):
    """Before: a 2M-face OBJ was parsed whole (8 s, 534 MB) before --max-faces refused it."""
    import time

    path = tmp_path / "big.obj"
    path.write_bytes(b"v 0 0 0\nv 1 0 0\nv 0 1 0\n" + b"f 1 2 3\n" * 2_000_000)
    t0 = time.perf_counter()
    code, err, mb = peak_rss_mb("predict", path, "-o", tmp_path / "r.glb", "--max-faces", 100_000, "--weights", tiny_model)
    took = time.perf_counter() - t0
    assert_one_line_error(code, err, "2000000 faces is more than --max-faces 100000")
    assert mb < 300 and took < 8, (mb, took)
    ply = tmp_path / "big.ply"
    ply.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                    b"property float z\nelement face 900000000\nproperty list uchar int vertex_indices\nend_header\n")
    code, _, err = volskel("predict", ply, "-o", tmp_path / "r.glb", "--weights", tiny_model)
    assert_one_line_error(code, err, "900000000 faces is more than --max-faces")


def test_an_interrupt_python_cannot_raise_prints_no_traceback(monkeypatch, capsys):
    """Ctrl-C landing in a fork hook or a finalizer ("Exception ignored in ...") is remembered
    for check_interrupted and prints nothing; other unraisable errors still print."""
    import signal
    import types

    from volskel import util

    previous = signal.getsignal(signal.SIGINT)
    monkeypatch.setattr(sys, "unraisablehook", lambda u: print(f"printed {type(u.exc_value).__name__}", file=sys.stderr))
    monkeypatch.setattr(util, "_INTERRUPTED", [])
    try:
        util.install_interrupt_handler()
        for exc in (KeyboardInterrupt(), ValueError("x")):
            sys.unraisablehook(types.SimpleNamespace(exc_type=type(exc), exc_value=exc, exc_traceback=None,
                                                     err_msg=None, object=None))
    finally:
        signal.signal(signal.SIGINT, previous)
    assert capsys.readouterr().err.strip().splitlines() == ["printed ValueError"]


def test_leftover_temporaries_finds_a_killed_writers_files_at_any_depth_and_nothing_else(tmp_path):
    """A worker killed while writing leaves a temporary of the output, or a temporary of that
    temporary (the format's own atomic writer inside the predict command's); both go, another
    output's temporaries and the output itself stay."""
    from volskel.util import atomic_path, leftover_temporaries

    out = tmp_path / "hero.glb"
    with atomic_path(out) as tmp, atomic_path(tmp) as inner:
        left = {tmp.name, inner.name}
        assert inner.name.startswith("..hero.glb.")
        keep = [tmp_path / "hero.glb.bak", tmp_path / ".x.hero.glb.a.tmp.glb", tmp_path / ".hero.glb2.a.tmp.glb"]
        for p in keep:
            p.write_bytes(b"")
        assert {p.name for p in leftover_temporaries(out)} == left
