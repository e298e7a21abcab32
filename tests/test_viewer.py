"""The viewer: its API (in process) and the page end to end in headless Chromium."""

import json
import shutil
import socket
import subprocess
import sys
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


@pytest.fixture(scope="module")
def responsive_model(tmp_path_factory, example):
    """An untrained 32³ model with an extraction threshold chosen so that the joint count differs
    between the slider's ends (granularity 0.002 and 0.63): enough to test that the page follows."""
    from volskel.io.mesh import load_mesh
    from volskel.model.export import export_onnx
    from volskel.model.hourglass import NetConfig, SkeletonNet
    from volskel.model.runtime import Predictor
    from volskel.pipeline import analyse, run_network_and_extract
    from volskel.skeleton import ExtractionSettings

    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("model") / "m.onnx"
    net = SkeletonNet(NetConfig(grid=32, modules=1)).eval()
    export_onnx(net, path)
    pred = Predictor(path)
    feats, plane = analyse(load_mesh(example), 32)
    lo, _ = pred.predict(feats.channels, 0.002)
    hi, _ = pred.predict(feats.channels, 0.63)
    inside = feats.mask
    for t in np.quantile(np.r_[lo[inside], hi[inside]], [0.999, 0.995, 0.99, 0.98, 0.95, 0.9]):
        s = ExtractionSettings(sigma=8.0, threshold=float(t))
        a = len(run_network_and_extract(feats, plane, pred, 0.002, s).canonical)
        b = len(run_network_and_extract(feats, plane, pred, 0.63, s).canonical)
        if a != b and max(a, b) < 60:
            export_onnx(net, path, meta={"extraction": {"sigma": 8.0, "threshold": float(t)}})
            return path
    pytest.fail("no threshold separates the slider's ends for this model")


def test_api_roundtrip_and_errors(responsive_model, example):
    from starlette.testclient import TestClient

    from volskel.model.runtime import Predictor
    from volskel.viewer.app import create_app

    client = TestClient(create_app(Predictor(responsive_model), example))
    cfg = client.get("/api/config").json()
    sid = cfg["initial"]
    model = client.get(f"/api/model?id={sid}").json()
    assert len(model["positions"]) % 3 == 0 and len(model["indices"]) % 3 == 0
    a = client.get(f"/api/predict?id={sid}&g=0.002").json()
    b = client.get(f"/api/predict?id={sid}&g=0.63").json()
    assert a["count"] != b["count"] and len(a["names"]) == a["count"]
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


@pytest.mark.skipif(shutil.which("node") is None or not Path("/usr/bin/chromium").exists(),
                    reason="needs node and Debian's chromium (.ci/run installs them)")
def test_page_end_to_end_in_headless_chromium(responsive_model, example, tmp_path):
    if not (BROWSER_TOOL / "node_modules" / "playwright-core").is_dir():
        pytest.fail("playwright-core is not installed: npm ci --prefix tools/browser-test (make test does)")
    port = _free_port()
    server = subprocess.Popen([sys.executable, "-m", "volskel", "view", str(example), "--no-browser", "--port", str(port),
                               "--weights", str(responsive_model)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        for _ in range(600):
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
                break
            except OSError:
                time.sleep(0.1)
        r = subprocess.run(["node", str(BROWSER_TOOL / "viewer.mjs"), f"http://127.0.0.1:{port}/", str(tmp_path)],
                           capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr[-3000:]
        out = json.loads(r.stdout.strip().splitlines()[-1])
    finally:
        server.terminate()
        server.wait(timeout=10)
    assert len(set(out["counts"])) > 1, out  # moving the slider changed the joint count
    assert out["pageError"] == "" and not out["errors"], out
    assert out["glbBytes"] > 1000
    assert validate_gltf(out["glb"])["numErrors"] == 0
    assert (tmp_path / "viewer.png").stat().st_size > 10_000
