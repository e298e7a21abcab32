"""Rigging a library on Ray: a local cluster of this machine's cores, good and bad meshes mixed,
a worker and the driver killed mid-run, object storage through a real S3 protocol server."""

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ray = pytest.importorskip("ray")
pq = pytest.importorskip("pyarrow.parquet")

from volskel.io.gltf import read_gltf_rig  # noqa: E402
from volskel.library.sources import _ids, list_source  # noqa: E402

GOOD, BAD = 18, 4


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    """A folder of GOOD distinct small humanoids (turned, scaled, moved, in two subfolders) and
    BAD broken files: garbage, an empty OBJ, a NaN vertex, a mesh over --max-faces."""
    import trimesh

    from volskel.data.primitives import soup_humanoid

    root = tmp_path_factory.mktemp("library")
    rng = np.random.default_rng(0)
    base = soup_humanoid(8)
    for i in range(GOOD):
        m = base.copy()
        m.apply_transform(trimesh.transformations.rotation_matrix(rng.uniform(-0.3, 0.3), [0, 1, 0]))
        m.apply_scale(rng.uniform(0.5, 2.0))
        m.apply_translation(rng.normal(size=3))
        (root / ("a" if i % 2 else "b")).mkdir(exist_ok=True)
        m.export(root / ("a" if i % 2 else "b") / f"hero_{i:02d}.obj")
    (root / "a" / "garbage.obj").write_bytes(os.urandom(300))
    (root / "a" / "empty.obj").write_text("")
    (root / "b" / "nan.obj").write_text("v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n")
    big = trimesh.creation.icosphere(subdivisions=6)  # 81,920 faces
    big.export(root / "b" / "big.obj")
    return root


def volskel(*args, timeout=600, **kw):
    return subprocess.run([sys.executable, "-m", "volskel", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, **kw)


def rows(dest: Path) -> list[dict]:
    return pq.read_table(dest / "results.parquet").to_pylist()


def check_record(dest: Path, fresh: bool = True) -> dict:
    """Every good mesh rigged (one "ok" row, its GLB whole), every bad one failed with its line."""
    table = rows(dest)
    ids = [r["id"] for r in table]
    assert len(ids) == len(set(ids)) == GOOD + BAD
    by = {r["id"]: r for r in table}
    for i in range(GOOD):
        r = by[f"{'a' if i % 2 else 'b'}/hero_{i:02d}"]
        assert r["status"] == "ok" and r["outputs"] == [f"{r['id']}.glb"] and r["joints"] > 10, r
        _, _, skel = read_gltf_rig(dest / r["outputs"][0])  # whole: it parses, with its skin
        assert skel.weights is not None and len(skel) == r["joints"]
        assert r["seconds"] > 0 and r["seconds_network"] > 0
    for name in ("a/garbage", "a/empty", "b/nan", "b/big"):
        assert by[name]["status"] == "failed" and by[name]["error"] and "\n" not in by[name]["error"], by[name]
    assert "81920 faces is more than --max-faces 50000" in by["b/big"]["error"]
    assert not list(dest.rglob("*.tmp*")) and not (dest / "_volskel").exists()
    return by


def test_sources_name_their_meshes_from_folders_globs_and_manifests(library, tmp_path):
    items = list_source(str(library))
    assert len(items) == GOOD + BAD and items[0].id == "a/empty"
    assert [i.id for i in list_source(str(library / "a" / "*.obj"))][:2] == ["empty", "garbage"]
    (tmp_path / "list.txt").write_text(f"# two meshes\n{library}/a/hero_01.obj\n\n{library}/b/hero_00.obj\n")
    assert [i.id for i in list_source(str(tmp_path / "list.txt"))] == ["a/hero_01", "b/hero_00"]
    (tmp_path / "list.csv").write_text(f"name,path\nx,{library}/a/hero_03.obj\n")
    assert [i.uri for i in list_source(str(tmp_path / "list.csv"))] == [f"{library}/a/hero_03.obj"]
    assert _ids(["/x/a.obj", "/x/a.ply", "/x/b.obj"]) == ["a_obj", "a_ply", "b"]
    assert list_source(f"file://{library}/b")[0].id == "big"


def test_a_library_run_rigs_each_good_mesh_once_records_each_bad_one_and_resumes(library, tmp_path):
    dest = tmp_path / "rigs"
    r = volskel("predict", library, "-o", dest, "--engine", "ray", "--jobs", 2, "--max-faces", 50000, "--backend", "onnx")
    assert r.returncode == 1, r.stderr[-2000:]  # 4 meshes failed: exit 1, after rigging the rest
    assert f"rigged {GOOD}/{GOOD + BAD} meshes" in r.stdout
    by = check_record(dest)
    # the same files, byte for byte, as `volskel predict` on one mesh with the same backend
    for name in ("a/hero_01", "b/hero_04"):
        single = tmp_path / "single" / f"{Path(name).name}.glb"
        assert volskel("predict", library / f"{name}.obj", "-o", single, "--backend", "onnx").returncode == 0
        assert single.read_bytes() == (dest / f"{name}.glb").read_bytes()
    # again on the same DEST: only the failed ones are tried again, nothing good is redone
    stamps = {p: p.stat().st_mtime_ns for p in dest.rglob("*.glb")}
    r = volskel("predict", library, "-o", dest, "--engine", "ray", "--jobs", 2, "--max-faces", 50000)
    assert f"({GOOD} done before, {BAD} failed)" in r.stdout, r.stdout + r.stderr[-2000:]
    assert stamps == {p: p.stat().st_mtime_ns for p in dest.rglob("*.glb")}
    assert check_record(dest)["a/hero_01"]["finished"] == by["a/hero_01"]["finished"]


def _ray_workers(parent_session: int) -> list[int]:
    """Pids of the Rigger actors' processes in a process session."""
    found = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            cmd = (proc / "cmdline").read_bytes().replace(b"\0", b" ")
            if b"ray::Rigger" in cmd and os.getsid(int(proc.name)) == parent_session:
                found.append(int(proc.name))
        except (OSError, ProcessLookupError):
            continue
    return found


def _start(library, dest, *extra):
    return subprocess.Popen([sys.executable, "-m", "volskel", "predict", str(library), "-o", str(dest), "--engine", "ray",
                             "--jobs", "2", "--max-faces", "50000", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


def _wait_for(predicate, seconds=300):
    t0 = time.monotonic()
    while not predicate():
        assert time.monotonic() - t0 < seconds, "timed out"
        time.sleep(0.2)


def test_a_worker_killed_mid_run_costs_nothing_but_a_retry(library, tmp_path):
    dest = tmp_path / "rigs"
    proc = _start(library, dest)
    try:
        _wait_for(lambda: len(list(dest.rglob("*.glb"))) >= 3)
        workers = _ray_workers(os.getsid(proc.pid))
        assert workers, "no Rigger process found"
        os.kill(workers[0], signal.SIGKILL)
        out, err = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 1 and f"rigged {GOOD}/{GOOD + BAD}" in out, err[-2000:]
    by = check_record(dest)
    assert max(r["attempt"] for r in by.values()) >= 1


def test_the_driver_killed_mid_run_resumes_with_every_mesh_done_exactly_once(library, tmp_path):
    from volskel.library.records import read_rows
    from volskel.library.sources import filesystem

    dest = tmp_path / "rigs"
    fs, root = filesystem(str(dest))

    def recorded_ok():
        return {k: v for k, v in read_rows(fs, root).items() if v["status"] == "ok"} if dest.exists() else {}

    proc = _start(library, dest)
    try:
        _wait_for(lambda: len(recorded_ok()) >= 2)
        os.killpg(proc.pid, signal.SIGKILL)  # the driver and the local cluster it started
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    before = recorded_ok()
    assert 2 <= len(before) < GOOD
    stamps = {k: (dest / f"{k}.glb").stat().st_mtime_ns for k in before}
    # what a worker killed while writing leaves (it may or may not have happened above): it goes
    left = next(f"{d}/hero_{i:02d}" for i in range(GOOD) for d in "ab" if f"{d}/hero_{i:02d}" not in before
                and (library / d / f"hero_{i:02d}.obj").is_file())
    (dest / left).parent.mkdir(parents=True, exist_ok=True)
    (dest / left).with_name(f".{Path(left).name}.glb.k1ll3d.tmp.glb").write_bytes(b"half a glTF")
    r = volskel("predict", library, "-o", dest, "--engine", "ray", "--jobs", 2, "--max-faces", 50000)
    assert f"({len(before)} done before" in r.stdout, r.stdout + r.stderr[-2000:]
    assert stamps == {k: (dest / f"{k}.glb").stat().st_mtime_ns for k in before}  # not redone
    check_record(dest)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_source_and_dest_on_s3_through_a_real_protocol_server(library, tmp_path):
    s3fs = pytest.importorskip("s3fs")
    from moto.server import ThreadedMotoServer

    port = _free_port()
    server = ThreadedMotoServer(ip_address="127.0.0.1", port=port, verbose=False)
    server.start()
    try:
        env = {**os.environ, "AWS_ACCESS_KEY_ID": "test", "AWS_SECRET_ACCESS_KEY": "test", "AWS_DEFAULT_REGION": "us-east-1",
               "FSSPEC_S3_ENDPOINT_URL": f"http://127.0.0.1:{port}"}
        fs = s3fs.S3FileSystem(key="test", secret="test", endpoint_url=f"http://127.0.0.1:{port}")
        fs.mkdir("lib")
        for p in sorted(library.rglob("*.obj"))[:6]:  # 4 good, 2 bad (a/empty, a/garbage)
            fs.put_file(str(p), f"lib/meshes/{p.relative_to(library)}")
        r = volskel("predict", "s3://lib/meshes/", "-o", "s3://lib/rigs", "--engine", "ray", "--jobs", 2,
                    "--format", "all", env=env)
        assert r.returncode == 1 and "rigged 4/6 meshes" in r.stdout, r.stdout + r.stderr[-3000:]
        with fs.open("lib/rigs/results.parquet", "rb") as fh:
            table = {row["id"]: row for row in pq.read_table(fh).to_pylist()}
        ok = [k for k, v in table.items() if v["status"] == "ok"]
        assert len(table) == 6 and len(ok) == 4
        for k in ok:
            assert sorted(table[k]["outputs"]) == [f"{k}.bvh", f"{k}.glb", f"{k}.txt"]
            local = tmp_path / f"{Path(k).name}.glb"
            fs.get_file(f"lib/rigs/{k}.glb", str(local))
            assert read_gltf_rig(local)[2].weights is not None
        assert not [p for p in fs.find("lib/rigs") if ".tmp" in p or "/_volskel/" in p]
        r = volskel("predict", "s3://lib/meshes/", "-o", "s3://lib/rigs", "--engine", "ray", "--jobs", 2,
                    "--format", "all", env=env)
        assert "(4 done before, 2 failed)" in r.stdout, r.stdout + r.stderr[-2000:]
    finally:
        server.stop()


def test_a_mesh_past_its_timeout_is_recorded_and_its_worker_replaced(library, tmp_path):
    few = tmp_path / "few"
    few.mkdir()
    for name in ("hero_01", "hero_03", "hero_05"):
        (few / f"{name}.obj").write_bytes((library / "a" / f"{name}.obj").read_bytes())
    dest = tmp_path / "rigs"
    r = volskel("predict", few, "-o", dest, "--engine", "ray", "--jobs", 2, "--timeout", 0.2)
    assert r.returncode == 1 and "rigged 0/3 meshes" in r.stdout, r.stdout + r.stderr[-2000:]
    assert [row["error"] for row in rows(dest)] == ["timed out after 0.2 s"] * 3
    assert not [p for p in dest.rglob("*") if p.name != "results.parquet"]  # nothing half-written


def test_without_an_engine_nothing_imports_ray(tmp_path):
    code = ("import sys; from volskel.cli import main; main(['predict', sys.argv[1], '-o', sys.argv[2]]); "
            "print(json.dumps(['ray' in sys.modules, 'pyarrow' in sys.modules]))")
    r = subprocess.run([sys.executable, "-c", "import json; " + code, str(Path(__file__).parents[1] / "examples" / "soup_humanoid.glb"),
                        str(tmp_path / "x.glb")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout.strip().splitlines()[-1]) == [False, False]


@pytest.mark.parametrize("args,message", [
    (["--engine", "ray"], "--engine needs -o DEST"),
    (["-o", "x", "--timeout", "5"], "--timeout and --address go with --engine ray"),
    (["-o", "out", "--engine", "ray", "--timeout", "0"], "must be a number in (0, 86400]"),
    (["-o", "{file}", "--engine", "ray"], "is a file: DEST is a folder or a URL prefix"),
    (["-o", "out", "--engine", "ray", "--source-is", "missing"], "no such file, folder or prefix"),
])
def test_library_options_are_checked_on_one_line(library, tmp_path, args, message):
    (tmp_path / "file").write_text("x")
    source = library / "a"
    if "--source-is" in args:
        args, source = args[:-2], tmp_path / "nothing"
    r = volskel("predict", source, *[a.format(file=tmp_path / "file") for a in args], cwd=tmp_path)
    assert r.returncode == 2 and message in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
