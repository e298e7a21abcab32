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

    port = _free_port()
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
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


@pytest.mark.skipif(shutil.which("node") is None or not Path("/usr/bin/chromium").exists(),
                    reason="needs node and Debian's chromium (.ci/run installs them)")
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
        done = {}

        def upload():
            import httpx

            t0 = time.perf_counter()
            httpx.post(f"{base}/api/upload", files={"mesh": ("big.ply", data)}, headers={"X-Volskel-Token": token},
                       timeout=300)
            done["upload"] = time.perf_counter() - t0

        worker = threading.Thread(target=upload)
        worker.start()
        time.sleep(1.0)  # the upload is being analysed now
        t0 = time.perf_counter()
        with urllib.request.urlopen(f"{base}/", timeout=30) as r:
            assert r.status == 200
        page = time.perf_counter() - t0
        worker.join(timeout=300)
        assert done["upload"] > 2.0 and page < 0.5 * done["upload"], (page, done)
