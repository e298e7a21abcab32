"""The viewer: its API (in process) and the page end to end in headless Chromium."""

import contextlib
import json
import shutil
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from rigs_util import validate_gltf

torch = pytest.importorskip("torch")
ROOT = Path(__file__).resolve().parents[1]
BROWSER_TOOL = ROOT / "tools" / "browser-test"
EXAMPLE_GLB = ROOT / "examples" / "soup_humanoid.glb"
NEEDS_CHROMIUM = pytest.mark.skipif(shutil.which("node") is None or not Path("/usr/bin/chromium").exists(),
                                    reason="needs node and Debian's chromium (.ci/run installs them)")


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    from volskel.data.primitives import soup_humanoid

    p = tmp_path_factory.mktemp("viewer") / "hero.obj"
    soup_humanoid(12).export(p)
    return p


class SlidingPredictor:
    """A stand-in for the network whose joint count is a known function of the granularity:
    blobs at k(g) farthest-point-sampled interior voxels, k from 8 (g = 0) down to 2 (g >= 0.2),
    and bone probability 0.9 inside the shape. Lets the tests check that the API and the page
    follow the slider without depending on what a trained model happens to do."""

    grid = 32
    extraction = {"sigma": 2.0, "threshold": 0.5, "symmetrize": False}
    backend = "stub"

    def predict(self, channels, granularity=0.02, channel_index=None):
        inside = channels[0] < -0.5
        idx = np.argwhere(inside).astype(np.float32)
        k = 2 + int(round(6 * (1 - min(granularity / 0.2, 1.0))))
        chosen = [idx[np.argmin(idx[:, 1])]]
        d2 = ((idx - chosen[0]) ** 2).sum(1)
        for _ in range(k - 1):
            chosen.append(idx[np.argmax(d2)])
            d2 = np.minimum(d2, ((idx - chosen[-1]) ** 2).sum(1))
        ijk = np.stack(np.meshgrid(*[np.arange(self.grid)] * 3, indexing="ij"), -1).reshape(-1, 1, 3)
        dist2 = ((ijk - np.array(chosen)[None]) ** 2).sum(-1).min(1).reshape((self.grid,) * 3)
        joint = np.exp(-dist2 / 2.0).astype(np.float32)
        bone = np.where(channels[0] <= 0.5, 0.9, 1e-4).astype(np.float32)
        return joint, bone


@pytest.fixture(scope="module")
def stub_predictor():
    return SlidingPredictor()


def test_api_roundtrip_and_errors(stub_predictor, example):
    from starlette.testclient import TestClient

    from volskel.viewer.app import create_app

    client = TestClient(create_app(stub_predictor, example), base_url="http://127.0.0.1:8765")
    cfg = client.get("/api/config").json()
    client.headers["X-Volskel-Token"] = cfg["token"]
    sid = cfg["initial"]
    model = client.get(f"/api/model?id={sid}").json()
    assert len(model["positions"]) % 3 == 0 and len(model["indices"]) % 3 == 0
    a = client.get(f"/api/predict?id={sid}&g=0.002").json()
    b = client.get(f"/api/predict?id={sid}&g=0.63").json()
    assert a["count"] == 8 and b["count"] == 2 and len(a["names"]) == a["count"]
    skin = client.get(f"/api/skin?id={sid}&g=0.02").json()
    w = np.array(skin["skin_weight"]).reshape(-1, 4)
    assert np.allclose(w.sum(axis=1), 1, atol=1e-3)
    r = client.get(f"/api/glb?id={sid}&g=0.02")
    assert r.status_code == 200 and r.content[:4] == b"glTF"
    assert "attachment" in r.headers["content-disposition"]
    # errors are JSON messages, never stack traces
    bad = client.post("/api/upload", files={"mesh": ("x.exe", b"MZ...", "application/octet-stream")})
    assert bad.status_code == 400 and "unsupported file type" in bad.json()["error"]
    broken = client.post("/api/upload", files={"mesh": ("x.obj", b"v 0 0 0\n", "text/plain")})
    assert broken.status_code == 400 and "no faces" in broken.json()["error"]
    assert client.get("/api/predict?id=nope&g=0.02").json()["error"].startswith("unknown")
    assert client.get(f"/api/predict?id={sid}&g=7").status_code == 400
    up = client.post("/api/upload", files={"mesh": ("again.obj", example.read_bytes(), "text/plain")}).json()
    assert client.get(f"/api/predict?id={up['id']}&g=0.02").json()["count"] >= 1


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def serving(app):
    """The app on a real uvicorn server in a thread; yields its base URL."""
    import uvicorn

    from volskel.viewer.app import server_config

    port = _free_port()
    server = uvicorn.Server(server_config(app, port))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    try:
        for _ in range(600):
            if server.started:
                break
            time.sleep(0.1)
        yield f"http://127.0.0.1:{port}"
    finally:
        server.should_exit = True
        thread.join(timeout=10)


@contextlib.contextmanager
def uploading(base: str, token: str, data: bytes):
    """Upload ``data`` as big.ply on a thread; the block runs while the server analyses it.
    Yields a dict whose "start" is the upload's start (``time.perf_counter``) and whose "upload"
    is its seconds once the block has ended."""
    done = {"start": time.perf_counter()}

    def upload():
        import httpx

        httpx.post(f"{base}/api/upload", files={"mesh": ("big.ply", data)}, headers={"X-Volskel-Token": token},
                   timeout=300)
        done["upload"] = time.perf_counter() - done["start"]

    worker = threading.Thread(target=upload)
    worker.start()
    time.sleep(1.0)  # the upload is being analysed now
    try:
        yield done
    finally:
        worker.join(timeout=300)


@NEEDS_CHROMIUM
def test_page_end_to_end_in_headless_chromium(stub_predictor, example, tmp_path):
    from volskel.viewer.app import create_app

    if not (BROWSER_TOOL / "node_modules" / "playwright-core").is_dir():
        pytest.fail("playwright-core is not installed: npm ci --prefix tools/browser-test (make test does)")
    with serving(create_app(stub_predictor, example)) as base:
        r = subprocess.run(["node", str(BROWSER_TOOL / "viewer.mjs"), f"{base}/", str(tmp_path)],
                           capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr[-3000:]
        out = json.loads(r.stdout.strip().splitlines()[-1])
    # initial g = 0.02, then the slider at 0 (g = 0), 100 (g = 0.63), 70 (g = 0.11): k(g) joints
    assert out["counts"] == [7, 8, 2, 5], out
    assert out["pageError"] == "" and not out["errors"], out
    assert out["glbBytes"] > 1000
    assert validate_gltf(out["glb"])["numErrors"] == 0
    assert (tmp_path / "viewer.png").stat().st_size > 10_000


def test_view_command_serves_the_shipped_model(example):
    """`volskel view` starts a server on the shipped model that answers the page and its config."""
    import urllib.request

    port = _free_port()
    proc = subprocess.Popen([sys.executable, "-m", "volskel", "view", str(example), "--no-browser", "--port", str(port)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        for _ in range(600):
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/config", timeout=1) as r:
                    cfg = json.loads(r.read())
                break
            except OSError:
                time.sleep(0.2)
        else:
            pytest.fail("the viewer did not start")
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=5) as r:
            assert b"granularity" in r.read()
    finally:
        proc.terminate()
        proc.wait(timeout=10)
    from volskel.model.runtime import model_meta

    assert cfg["grid"] == model_meta()["net"]["grid"]
    assert cfg["initial"]


@pytest.fixture
def client(stub_predictor, example):
    from starlette.testclient import TestClient

    from volskel.viewer.app import create_app

    c = TestClient(create_app(stub_predictor, example), base_url="http://127.0.0.1:8765")
    c.token = c.get("/api/config").json()["token"]
    return c


def test_only_loopback_hosts_and_the_page_token_are_served(client):
    """DNS rebinding (a foreign Host) and cross-site requests (no token, a foreign Origin) get nothing."""
    sid = client.get("/api/config").json()["initial"]
    assert client.get("/api/config", headers={"Host": "evil.example"}).status_code == 400
    assert client.get(f"/api/model?id={sid}", headers={"Host": "evil.example:8765"}).status_code == 400
    assert client.get(f"/api/model?id={sid}").status_code == 403  # no token
    ok = {"X-Volskel-Token": client.token}
    assert client.get(f"/api/model?id={sid}", headers=ok).status_code == 200
    assert client.get(f"/api/model?id={sid}", headers={"Host": "localhost:8765"} | ok).status_code == 200
    mesh = ("a.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "text/plain")
    assert client.post("/api/upload", files={"mesh": mesh}, headers={"Origin": "http://evil.example"} | ok
                       ).status_code == 403
    assert client.post("/api/upload", files={"mesh": mesh}).status_code == 403
    assert client.post("/api/upload", files={"mesh": mesh}, headers={"Origin": "http://127.0.0.1:8765"} | ok
                       ).status_code == 200


def test_the_model_opened_with_view_is_never_evicted_and_caches_are_bounded(client):
    from volskel.viewer.app import MAX_CACHED_PREDICTIONS, MAX_SESSIONS

    ok = {"X-Volskel-Token": client.token}
    sid = client.get("/api/config").json()["initial"]
    mesh = ("a.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n", "text/plain")
    for _ in range(MAX_SESSIONS + 4):
        assert client.post("/api/upload", files={"mesh": mesh}, headers=ok).status_code == 200
    assert client.get(f"/api/model?id={sid}", headers=ok).status_code == 200
    for k in range(3 * MAX_CACHED_PREDICTIONS):
        assert client.get(f"/api/predict?id={sid}&g={0.001 * (k + 1):.3f}", headers=ok).status_code == 200
    sessions = client.app.state.viewer.sessions
    assert max(len(s.predictions) for s in sessions.values()) <= MAX_CACHED_PREDICTIONS
    assert len(sessions) <= MAX_SESSIONS


def test_upload_limit_is_enforced_while_streaming(client, monkeypatch):
    """A chunked upload (no Content-Length) is refused once it passes the limit: the server stops
    reading instead of buffering the whole body first."""
    import asyncio

    from volskel.viewer import app as viewer_app

    monkeypatch.setattr(viewer_app, "MAX_UPLOAD_BYTES", 1 << 20)
    pulled, sent = [], []

    async def receive():
        pulled.append(1)
        return {"type": "http.request", "body": b"x" * 65536, "more_body": len(pulled) < 1000}

    async def send(message):
        sent.append(message)

    scope = {"type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1", "method": "POST", "scheme": "http",
             "path": "/api/upload", "raw_path": b"/api/upload", "query_string": b"", "root_path": "",
             "server": ("127.0.0.1", 8765), "client": ("127.0.0.1", 5000),
             "headers": [(b"host", b"127.0.0.1:8765"), (b"x-volskel-token", client.token.encode()),
                         (b"content-type", b"multipart/form-data; boundary=b"), (b"transfer-encoding", b"chunked")]}
    asyncio.run(client.app(scope, receive, send))
    assert sent[0]["status"] == 400 and b"too large" in sent[1]["body"]
    assert len(pulled) < 30  # ~1 MB read, not 65 MB


def test_upload_and_download_edge_cases(client):
    ok = {"X-Volskel-Token": client.token}
    mesh = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n"
    two = client.post("/api/upload", files=[("mesh", ("a.obj", mesh, "text/plain")), ("mesh", ("b.obj", mesh, "text/plain"))],
                      headers=ok)
    assert two.status_code == 400 and "error" in two.json()
    empty = client.post("/api/upload", files={"mesh": ("empty.obj", b"", "text/plain")}, headers=ok)
    assert empty.status_code == 400
    msg = empty.json()["error"]
    assert "empty.obj" in msg and "/tmp" not in msg and "upload.obj" not in msg
    up = client.post("/api/upload", files={"mesh": ("Élan vital 鳥.obj", mesh, "text/plain")}, headers=ok).json()
    r = client.get(f"/api/glb?id={up['id']}&g=0.02&token={client.token}")
    assert r.status_code == 200 and r.content[:4] == b"glTF"
    assert "filename*=UTF-8''%C3%89lan%20vital%20%E9%B3%A5_rig.glb" in r.headers["content-disposition"]


def test_heavy_work_does_not_block_the_page(stub_predictor, example):
    """While a large mesh is being analysed, GET / still answers at once."""
    import urllib.request

    import trimesh

    from volskel.viewer.app import create_app

    big = trimesh.creation.icosphere(subdivisions=7)  # 328k faces: seconds of features
    data = big.export(file_type="ply")
    with serving(create_app(stub_predictor, example)) as base:
        with urllib.request.urlopen(f"{base}/api/config", timeout=10) as r:
            token = json.loads(r.read())["token"]
        with uploading(base, token, data) as done:
            t0 = time.perf_counter()
            with urllib.request.urlopen(f"{base}/", timeout=30) as r:
                assert r.status == 200
            page = time.perf_counter() - t0
            answered = time.perf_counter() - done["start"]
        # the page came back while the analysis still ran (seconds of it here: 1.5 s on a fast
        # 2-core EPYC, 3 s on a slow one), and at once
        assert answered < done["upload"] - 0.1 and page < 0.25, (page, answered, done)


def test_an_analysis_that_dies_is_a_one_line_error_and_the_next_upload_works(stub_predictor, example, tmp_path):
    """The analysis process killed mid-upload (as the kernel's OOM killer would): the upload gets a
    one-line VolskelError, and the next one a new process."""
    import os
    import signal

    import trimesh

    from volskel.errors import VolskelError
    from volskel.viewer import app as viewer_app

    big = tmp_path / "big.ply"
    trimesh.creation.icosphere(subdivisions=7).export(big)
    viewer = viewer_app.Viewer(stub_predictor)
    failed = []

    def upload():
        try:
            viewer.open_mesh(big, "big.ply")
        except VolskelError as exc:
            failed.append(str(exc))

    worker = threading.Thread(target=upload)
    worker.start()
    time.sleep(0.3)  # loading or analysing it now (seconds of work); killed before it is sent: the same error
    for pid in list(viewer_app.analysis_process()._processes):
        os.kill(pid, signal.SIGKILL)
    worker.join(timeout=120)
    assert failed == ["the analysis of big.ply stopped (out of memory?)"]
    sid = viewer.open_mesh(example, example.name)
    assert viewer.prediction(sid, 0.02).skeleton.positions.shape[1] == 3


def _gltf_upload(buffer_uri: str | None, image_uri: str | None = None, glb: bool = False) -> bytes:
    """A box as a .gltf (or .glb) whose buffer is ``buffer_uri`` (None: embedded as a data: URI,
    or the GLB's chunk), plus a second external buffer or an image where asked."""
    import base64
    import struct

    import trimesh

    from volskel.io.gltf import gltf_document

    box = trimesh.creation.box()
    doc = gltf_document(box.vertices, box.faces, None)
    blob = doc.binary_blob()
    tree = json.loads(doc.to_json())
    if glb:  # the box in the binary chunk, and an external second buffer or an image
        tree["buffers"] = [{"byteLength": len(blob)}] + ([{"byteLength": 16, "uri": buffer_uri}] if buffer_uri else [])
    else:
        embedded = "data:application/octet-stream;base64," + base64.b64encode(blob).decode()
        tree["buffers"] = [{"byteLength": len(blob), "uri": buffer_uri or embedded}]
    if image_uri is not None:
        tree["images"] = [{"uri": image_uri}]
    text = json.dumps(tree).encode()
    if not glb:
        return text
    text += b" " * (-len(text) % 4)
    chunks = struct.pack("<I", len(text)) + b"JSON" + text + struct.pack("<I", len(blob)) + b"BIN\0" + blob
    return b"glTF" + struct.pack("<II", 2, 12 + len(chunks)) + chunks


def test_an_upload_reads_no_other_file(client, tmp_path):
    """Before: a .gltf upload whose buffer URI was /etc/passwd gave its bytes back from /api/glb, and
    the error for a missing URI named the server's temp folder (and so whether a path exists)."""
    ok = {"X-Volskel-Token": client.token}
    secret = tmp_path / "secret.bin"
    secret.write_bytes(b"\0" * 4096)
    embedded = client.post("/api/upload", files={"mesh": ("box.gltf", _gltf_upload(None), "model/gltf+json")}, headers=ok)
    assert embedded.status_code == 200, embedded.json()
    assert client.post("/api/upload", files={"mesh": ("box.glb", _gltf_upload(None, glb=True))}, headers=ok).status_code == 200
    errors = set()
    for uri in ["/etc/passwd", "../../../../etc/passwd", "/proc/self/environ", str(secret), "model.bin",
                "file:///etc/passwd", "%2e%2e/%2e%2e/etc/passwd", str(tmp_path / "missing.bin")]:
        for kind, data in [("gltf", _gltf_upload(uri)), ("glb", _gltf_upload(uri, glb=True)),
                           ("gltf", _gltf_upload(None, image_uri=uri)), ("glb", _gltf_upload(None, image_uri=uri, glb=True))]:
            r = client.post("/api/upload", files={"mesh": (f"evil.{kind}", data)}, headers=ok)
            assert r.status_code == 400, (uri, kind, r.json())
            msg = r.json()["error"]
            assert msg.startswith(f"evil.{kind}:") and "upload one file" in msg, msg
            assert "/tmp" not in msg.replace(uri, "") and "upload." not in msg, msg
            errors.add(msg.replace(repr(uri), "URI").replace("buffer 1", "buffer 0").replace("image 0", "buffer 0")
                       .replace(".glb", ".gltf"))
    assert len(errors) == 1, errors  # an existing file, a missing one, a folder: the same answer


def test_the_token_is_not_readable_cross_origin(client):
    """A page on another origin cannot read /api/config: refused outright, and no CORS header would
    let a browser hand it the answer; a rebinding Host gets nothing either."""
    for headers in ({"Origin": "http://evil.example"}, {"Origin": "null"}, {"Origin": "http://127.0.0.1.evil.example"}):
        r = client.get("/api/config", headers=headers)
        assert r.status_code == 403 and client.token not in r.text, headers
        assert not any(h.lower().startswith("access-control-") for h in r.headers)
    r = client.options("/api/config", headers={"Origin": "http://evil.example", "Access-Control-Request-Method": "GET"})
    assert client.token not in r.text and "access-control-allow-origin" not in r.headers
    r = client.get("/api/config", headers={"Host": "evil.example"})
    assert r.status_code == 400 and client.token not in r.text
    same = client.get("/api/config", headers={"Origin": "http://127.0.0.1:8765"})
    assert same.status_code == 200 and same.json()["token"] == client.token
    assert "access-control-allow-origin" not in same.headers


def test_slow_and_half_sent_requests_are_not_held_open(stub_predictor, example, monkeypatch):
    """Before: a connection that sent half its headers, or an upload that trickled, was held forever."""
    from volskel.viewer import app as viewer_app

    monkeypatch.setattr(viewer_app, "HEADER_SECONDS", 1.0)
    monkeypatch.setattr(viewer_app, "UPLOAD_SECONDS", 1.5)
    with serving(viewer_app.create_app(stub_predictor, example)) as base:
        port = int(base.rsplit(":", 1)[1])
        token = json.loads(__import__("urllib.request").request.urlopen(f"{base}/api/config", timeout=10).read())["token"]

        def closed_within(payload: bytes, seconds: float) -> tuple[bool, bytes]:
            with socket.create_connection(("127.0.0.1", port), timeout=seconds + 5) as sock:
                sock.sendall(payload)
                t0, got = time.perf_counter(), b""
                while True:
                    part = sock.recv(65536)
                    if not part:
                        return time.perf_counter() - t0 < seconds, got
                    got += part

        assert closed_within(b"", 4.0)[0]  # nothing sent at all
        assert closed_within(b"GET /api/config HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ", 4.0)[0]  # half the headers
        body = (f"POST /api/upload HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Volskel-Token: {token}\r\n"
                "Content-Type: multipart/form-data; boundary=b\r\nContent-Length: 100000\r\n\r\n--b\r\n").encode()
        fast, answer = closed_within(body, 8.0)  # a body that stops: answered, then closed
        assert fast and b"too slow" in answer, answer
        # a request that completes in time is served, and a kept-alive connection answers twice
        with socket.create_connection(("127.0.0.1", port), timeout=10) as sock:
            stream = sock.makefile("rb")
            for _ in range(2):
                sock.sendall(b"GET /api/config HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
                assert b"200 OK" in stream.readline()
                head = b"".join(iter(stream.readline, b"\r\n"))  # the rest of the headers
                length = int(next(ln.split(b":")[1] for ln in head.splitlines() if ln.lower().startswith(b"content-length")))
                assert token.encode() in stream.read(length)  # the whole body, before the next request


def test_open_models_are_bounded_in_memory_and_released(client, monkeypatch):
    """Before: six parallel 500k-face uploads left the server at 2.5 GB: the number of models was
    bounded, not the memory they hold."""
    import trimesh

    from volskel.viewer import app as viewer_app

    viewer = client.app.state.viewer
    ok = {"X-Volskel-Token": client.token}
    one = trimesh.creation.icosphere(4).export(file_type="ply")
    first = client.post("/api/upload", files={"mesh": ("a.ply", one)}, headers=ok).json()["id"]
    per_model = viewer_app.footprint(viewer.sessions[first])
    assert per_model > 1_000_000  # the features' arrays are counted
    monkeypatch.setattr(viewer_app, "MAX_SESSION_BYTES", viewer.held_bytes() + per_model // 2)
    ids = [client.post("/api/upload", files={"mesh": (f"m{i}.ply", one)}, headers=ok).json()["id"] for i in range(4)]
    assert viewer.held_bytes() <= viewer_app.MAX_SESSION_BYTES + per_model
    assert viewer.initial in viewer.sessions and ids[-1] in viewer.sessions and first not in viewer.sessions
    assert client.get(f"/api/model?id={first}", headers=ok).json()["error"].startswith("unknown or expired")


def test_an_analysis_does_not_hold_up_predictions_on_other_models(stub_predictor, example):
    """Before: one lock for everything: /api/predict on an open model waited 14 s for an upload's analysis."""
    import urllib.request

    import trimesh

    from volskel.viewer.app import create_app

    data = trimesh.creation.icosphere(subdivisions=7).export(file_type="ply")
    app = create_app(stub_predictor, example)
    with serving(app) as base:
        with urllib.request.urlopen(f"{base}/api/config", timeout=10) as r:
            cfg = json.loads(r.read())
        with uploading(base, cfg["token"], data) as done:
            t0 = time.perf_counter()
            url = f"{base}/api/predict?id={cfg['initial']}&g=0.031&token={cfg['token']}"
            with urllib.request.urlopen(url, timeout=60) as r:
                assert json.loads(r.read())["count"] >= 2
            waited = time.perf_counter() - t0
            answered = time.perf_counter() - done["start"]
        assert answered < done["upload"] - 0.1 and waited < 0.5 * (done["upload"] - 1.0), (waited, answered, done)


@NEEDS_CHROMIUM
def test_the_page_plays_the_walk_on_a_predicted_humanoid(example, tmp_path):
    """The shipped model rigs the humanoid; "play walk" retargets volskel's walk onto it and the
    skinned mesh walks: the elbow bends and straightens as the source's does (122-168°)."""
    from volskel.model.runtime import Predictor
    from volskel.viewer.app import create_app

    if not (BROWSER_TOOL / "node_modules" / "playwright-core").is_dir():
        pytest.fail("playwright-core is not installed: npm ci --prefix tools/browser-test (make test does)")
    with serving(create_app(Predictor(None), EXAMPLE_GLB)) as base:
        r = subprocess.run(["node", str(BROWSER_TOOL / "viewer.mjs"), f"{base}/", str(tmp_path), "walk"],
                           capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr[-3000:]
        out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["pageError"] == "" and not out["errors"], out
    elbow = [s["elbow"] for s in out["samples"]]
    assert 115 < min(elbow) and max(elbow) < 175 and max(elbow) - min(elbow) > 15, elbow
    assert len({round(s["hips"], 4) for s in out["samples"]}) > 3  # the hips bob
    assert (tmp_path / "walk.png").stat().st_size > 10_000


def test_the_motion_api_refuses_a_rig_without_the_profile(client):
    sid = client.get("/api/config").json()["initial"]
    r = client.get(f"/api/motion?id={sid}&g=0.02", headers={"X-Volskel-Token": client.token})
    assert r.status_code == 400 and "no humanoid profile" in r.json()["error"]
