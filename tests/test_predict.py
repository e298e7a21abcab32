"""``volskel predict`` end to end: formats, batch, bad inputs."""

import numpy as np
import pytest
import trimesh

from rigs_util import validate_gltf
from volskel.model.runtime import openvino_available

torch = pytest.importorskip("torch")


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory):
    """An untrained 24³ model: its maps are arbitrary, enough to drive the whole pipeline (its peaks
    are as often just outside the surface as inside, so they are kept: these tests are about the
    files, not the joints)."""
    from volskel.model.export import export_onnx
    from volskel.model.hourglass import NetConfig, SkeletonNet

    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("model") / "tiny.onnx"
    export_onnx(SkeletonNet(NetConfig(grid=24, modules=1)).eval(), path,
                meta={"extraction": {"sigma": 18.0, "threshold": 0.3, "drop_outside": "none"}})
    return path


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    from volskel.data.primitives import soup_humanoid

    p = tmp_path_factory.mktemp("mesh") / "hero.obj"
    m = soup_humanoid(12)
    m.apply_scale(50.0)  # an input in its own units: outputs must come back in them
    m.export(p)
    return p


def test_predict_writes_every_format_in_the_input_frame(tmp_path, run_cli, tiny_model, example):
    from volskel.io.bvh import read_bvh
    from volskel.io.rignet import read_rignet

    code, out, err = run_cli("predict", example, "-o", tmp_path, "--format", "all", "--weights", tiny_model, "--preview")
    assert code == 0, err
    glb, txt, bvh = (tmp_path / f"hero_rig.{e}" for e in ("glb", "txt", "bvh"))
    assert glb.is_file() and txt.is_file() and bvh.is_file() and (tmp_path / "hero_rig.png").is_file()
    a = read_rignet(txt)
    assert len(a) >= 2 and "joints ->" in out
    b = read_bvh(bvh)
    np.testing.assert_allclose(b.positions, a.positions, atol=1e-6)
    assert validate_gltf(glb)["numErrors"] == 0
    mesh = trimesh.load(example, force="mesh")
    lo, hi = mesh.bounds
    assert (a.positions >= lo - 1e-6).all() and (a.positions <= hi + 1e-6).all()  # in the input's own units
    assert np.ptp(a.positions, axis=0).max() > 10


def test_output_extension_picks_the_format(tmp_path, run_cli, tiny_model, example):
    code, _, err = run_cli("predict", example, "-o", tmp_path / "x.bvh", "--weights", tiny_model)
    assert code == 0, err
    assert (tmp_path / "x.bvh").read_text().startswith("HIERARCHY")


def test_batch_with_a_broken_file_finishes_the_rest(tmp_path, run_cli, tiny_model, example):
    folder = tmp_path / "in"
    folder.mkdir()
    (folder / "a.obj").write_bytes(example.read_bytes())
    (folder / "b.obj").write_bytes(example.read_bytes())
    (folder / "broken.stl").write_bytes(b"\x00" * 123)
    code, out, err = run_cli("predict", folder, "-o", tmp_path / "out", "--weights", tiny_model, "--format", "txt")
    assert code == 1
    assert "rigged 2/3" in out and "broken.stl" in err
    # a batch writes the RigNet layout <stem>.txt that `volskel score` reads
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["a.txt", "b.txt"]


def test_batch_output_never_overwrites_its_input(tmp_path):
    from volskel.commands.predict import _targets

    src = tmp_path / "hero.glb"
    assert _targets(src, str(tmp_path), "glb", batch=True) == [tmp_path / "hero_rig.glb"]
    assert _targets(src, str(tmp_path / "out"), "all", batch=True) == [tmp_path / "out" / f"hero.{e}"
                                                                       for e in ("glb", "txt", "bvh")]
    assert _targets(src, None, "txt", batch=False) == [tmp_path / "hero_rig.txt"]


@pytest.mark.parametrize("content,message", [(None, "no such file"), (b"v 0 0 0\n", "no faces"),
                                             (b"v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "NaN")])
def test_bad_inputs_exit_2_with_one_line(tmp_path, run_cli, tiny_model, content, message):
    p = tmp_path / "bad.obj"
    if content is not None:
        p.write_bytes(content)
    code, _, err = run_cli("predict", p, "-o", tmp_path / "o.glb", "--weights", tiny_model)
    assert code == 2 and len(err.strip().splitlines()) == 1 and message in err
    assert not (tmp_path / "o.glb").exists()


def test_missing_model_is_a_clean_error(tmp_path, run_cli, example):
    code, _, err = run_cli("predict", example, "--weights", tmp_path / "none.onnx")
    assert code == 2 and "no such model" in err


def test_names_option_and_bones_of_the_shipped_models_rig(tmp_path, run_cli, capsys):
    """The example through the shipped model: humanoid names by default, generic ones on request,
    and a GLB whose bones point at their children with the skinned mesh at rest unchanged."""
    from pathlib import Path

    from test_rig_formats import check_bones_point_and_rest_is_unchanged
    from volskel.io.gltf import read_gltf_rig
    from volskel.io.rignet import read_rignet
    from volskel.skeleton.naming import HUMANOID_BONES

    example = Path(__file__).resolve().parents[1] / "examples" / "soup_humanoid.glb"
    code, _, err = run_cli("predict", example, "-o", tmp_path / "h.glb")
    assert code == 0, err
    skel = read_gltf_rig(tmp_path / "h.glb")[2]
    assert {"Hips", "LeftUpperArm", "RightUpperLeg", "Head"} <= set(skel.names)
    check_bones_point_and_rest_is_unchanged(tmp_path / "h.glb", skel)
    code, _, err = run_cli("predict", example, "-o", tmp_path / "g.txt", "--names", "generic")
    assert code == 0, err
    generic = read_rignet(tmp_path / "g.txt")
    assert not set(generic.names) & set(HUMANOID_BONES) and "root" in generic.names
    # the same joints, but for the clavicles and toes the humanoid profile inserts where a tree
    # lacks them, and the head seated at the neck (its tip marker takes the head joint's place)
    gap = np.linalg.norm(skel.positions[:, None] - generic.positions[None], axis=-1).min(axis=1)
    added = {skel.names[j] for j in np.flatnonzero(gap > 1e-4)}
    assert added <= {"LeftShoulder", "RightShoulder", "LeftToes", "RightToes", "Head", "LeftToes_end", "RightToes_end"}
    assert len(skel) == len(generic) + len(added - {"Head"})
    head_end = skel.positions[skel.names.index("Head_end")]
    np.testing.assert_allclose(head_end, generic.positions[generic.names.index("head")], atol=1e-4)
    with pytest.raises(SystemExit) as stop:  # argparse's exit, as a process gets it
        run_cli("predict", example, "-o", tmp_path / "x.txt", "--names", "latin")
    err = capsys.readouterr().err
    assert stop.value.code == 2 and "--names" in err and len(err.strip().splitlines()) == 1


def test_jobs_workers_take_their_share_of_the_cores(monkeypatch, tiny_model):
    """Each of 2 workers gets half of a 4-core budget, in the variables its libraries read (not the
    whole machine each, as when the share was set around the pool's creation, before
    ProcessPoolExecutor had started its processes)."""
    import argparse
    import os

    from volskel.commands.predict import worker_pool
    from volskel.parallel import cpu_budget

    monkeypatch.setenv("OMP_NUM_THREADS", "4")
    args = argparse.Namespace(weights=str(tiny_model), backend="onnx", device="cpu")
    with worker_pool(args, jobs=2, meshes=4) as pool:
        seen = [pool.submit(os.getenv, "OMP_NUM_THREADS").result() for _ in range(4)]
        budget = pool.submit(cpu_budget).result()
        threads = pool.submit(torch.get_num_threads).result()  # torch's first import there
    assert seen == ["2"] * 4 and budget == 2 and threads == 2


def test_batch_in_processes_writes_the_same_files(tmp_path, run_cli, tiny_model, example):
    folder = tmp_path / "in"
    folder.mkdir()
    for name in ("a.obj", "b.obj", "c.obj"):
        (folder / name).write_bytes(example.read_bytes())
    (folder / "broken.stl").write_bytes(b"\x00" * 123)
    outs = {}
    for jobs in (1, 2):
        code, out, err = run_cli("predict", folder, "-o", tmp_path / f"out{jobs}", "--weights", tiny_model,
                                 "--format", "all", "--jobs", jobs)
        assert code == 1 and "rigged 3/4" in out and "broken.stl" in err
        outs[jobs] = {p.name: p.read_bytes() for p in sorted((tmp_path / f"out{jobs}").iterdir())}
    assert len(outs[1]) == 9 and outs[1] == outs[2]  # byte for byte, whatever the process count


def _modules_added(code: str) -> set:
    """The modules ``code`` imports in a fresh interpreter after what ``volskel predict`` has
    imported when it starts the model thread (cmd_predict's imports)."""
    import subprocess
    import sys

    pre = ("import sys, volskel.cli, volskel.commands.predict, volskel.errors, volskel.io.mesh, volskel.model.runtime, "
           "volskel.util, volskel.paths, volskel.parallel, concurrent.futures.thread; before = set(sys.modules); {}; "
           "print(' '.join(sorted(set(sys.modules) - before)))")
    out = subprocess.run([sys.executable, "-c", pre.format(code)], capture_output=True, text=True, check=True)
    return set(out.stdout.split())


@pytest.mark.parametrize("backend", ["onnx", "openvino"])
def test_the_model_thread_imports_no_package_the_main_thread_imports(backend):
    # a single mesh loads onnxruntime (or OpenVINO) on a thread while the main thread reads the
    # mesh and imports the pipeline; two threads importing one package (a submodule on one, its
    # parent on the other) can fail with importlib's _DeadlockError, so they may share no package
    if backend == "openvino" and not openvino_available():
        pytest.skip("OpenVINO is not installed")
    thread = _modules_added(f"from volskel.model.runtime import Predictor; Predictor(backend='{backend}')")
    main = _modules_added("import volskel.pipeline, volskel.io.rigs, volskel.io.gltf, volskel.skin, volskel.viz, "
                          "volskel.io.assimp, igl, pygltflib, trimesh")
    assert any(m.startswith("onnxruntime" if backend == "onnx" else "openvino") for m in thread)
    assert "scipy.spatial" in main

    def shared_packages(a, b):
        return sorted(m for m in a & b if any(x.startswith(m + ".") for x in a | b))

    assert shared_packages(thread, main) == []
    # the check sees such a clash: the glTF writer on the thread (as once tried) shares scipy's
    assert "scipy.spatial.transform" in shared_packages(_modules_added("import volskel.io.gltf"), main - {"volskel.io.gltf"})


def test_only_the_onnx_runtimes_load_on_the_model_thread(monkeypatch, run_cli, tmp_path, example):
    import threading

    from volskel.model import runtime

    where = {}

    def fake_predictor(weights=None, backend="auto", device="cpu", **kw):
        where[backend] = threading.current_thread().name
        raise runtime.InputError("stop here")

    monkeypatch.setattr(runtime, "Predictor", fake_predictor)
    for backend in ("auto", "onnx", "torch", "openvino"):
        if backend == "openvino" and not runtime.openvino_available():
            continue
        code, _, err = run_cli("predict", example, "-o", tmp_path / "x.txt", "--backend", backend)
        assert code == 2 and "stop here" in err
    assert where["auto"].startswith("volskel-model") and where["onnx"].startswith("volskel-model")
    assert where["torch"] == threading.main_thread().name
    assert where.get("openvino", "volskel-model").startswith("volskel-model")


@pytest.mark.skipif(not openvino_available(), reason="OpenVINO is not installed")
def test_openvino_runs_without_importing_its_model_converter():
    import subprocess
    import sys

    code = ("import sys\nfrom volskel.model.runtime import Predictor\n"
            "p = Predictor(backend='openvino')\n"
            "print(sorted(m for m in ('openvino.tools.ovc', 'openvino_telemetry') if m in sys.modules), "
            "'openvino.tools.ovc' in sys.modules, p.grid)\n"
            "from openvino.tools.ovc import convert_model\n"  # still importable afterwards
            "print(callable(convert_model))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split("\n")[:2] == ["[] False 48", "True"], out.stdout
