"""The viewer's web app (Starlette), bound to 127.0.0.1 by ``volskel view`` / ``volskel serve``.

Features are computed once per uploaded mesh and cached, so moving the granularity slider re-runs
only the network and the extraction. Uploads are limited in size and to mesh formats; every error
reaches the page as a JSON message, never a stack trace.
"""

from __future__ import annotations

import tempfile
import threading
import uuid
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response
from starlette.routing import Mount, Route
from starlette.staticfiles import StaticFiles

from ..errors import VolskelError
from ..io.mesh import MESH_FORMATS, load_mesh

STATIC = Path(__file__).with_name("static")
MAX_UPLOAD_BYTES = 64 * 1024 * 1024
MAX_SESSIONS = 8


@dataclass
class Session:
    name: str
    mesh: object
    features: object
    plane: object
    predictions: dict = field(default_factory=dict)   # granularity -> Prediction
    skins: dict = field(default_factory=dict)         # granularity -> skinned Skeleton


class Viewer:
    def __init__(self, predictor):
        self.predictor = predictor
        self.sessions: OrderedDict[str, Session] = OrderedDict()
        self.lock = threading.Lock()  # one computation at a time: the CPU is the bottleneck
        self.initial: str | None = None

    # ------------------------------------------------------------------ model side
    def open_mesh(self, path: Path, name: str) -> str:
        from ..pipeline import analyse

        mesh = load_mesh(path)
        with self.lock:
            feats, plane = analyse(mesh, self.predictor.grid)
        sid = uuid.uuid4().hex[:12]
        self.sessions[sid] = Session(name, mesh, feats, plane)
        while len(self.sessions) > MAX_SESSIONS:
            self.sessions.popitem(last=False)
        return sid

    def session(self, sid: str) -> Session:
        if sid not in self.sessions:
            raise VolskelError("unknown or expired model: upload it again")
        return self.sessions[sid]

    def prediction(self, sid: str, g: float):
        from ..pipeline import run_network_and_extract

        s = self.session(sid)
        key = round(g, 5)
        if key not in s.predictions:
            with self.lock:
                s.predictions[key] = run_network_and_extract(s.features, s.plane, self.predictor, key)
        return s.predictions[key]

    def skinned(self, sid: str, g: float):
        from ..skin import skin_mesh

        s = self.session(sid)
        key = round(g, 5)
        if key not in s.skins:
            pred = self.prediction(sid, g)
            with self.lock:
                s.skins[key] = skin_mesh(s.mesh, pred.skeleton, s.features)
        return s.skins[key]


def _granularity(request: Request) -> float:
    try:
        g = float(request.query_params.get("g", "0.02"))
    except ValueError:
        raise VolskelError("granularity must be a number") from None
    if not 0.0 <= g <= 1.0:
        raise VolskelError("granularity must be between 0 and 1")
    return g


def create_app(predictor, initial: Path | None = None) -> Starlette:
    viewer = Viewer(predictor)
    if initial is not None:
        viewer.initial = viewer.open_mesh(initial, initial.name)

    def guarded(handler):
        async def endpoint(request: Request):
            try:
                return await handler(request)
            except VolskelError as exc:
                return JSONResponse({"error": str(exc)}, status_code=400)
            except Exception as exc:  # never a stack trace in the page
                return JSONResponse({"error": f"internal error: {type(exc).__name__}: {str(exc)[:200]}"}, status_code=500)
        return endpoint

    async def index(request):
        return FileResponse(STATIC / "index.html")

    async def config(request):
        return JSONResponse({"initial": viewer.initial, "grid": predictor.grid, "max_upload_mb": MAX_UPLOAD_BYTES // 2**20,
                             "formats": [f[1:] for f in MESH_FORMATS]})

    async def model(request):
        sid = request.query_params.get("id", "")
        s = viewer.session(sid)
        v = s.features.normalization.to_canonical(np.asarray(s.mesh.vertices))
        return JSONResponse({"id": sid, "name": s.name, "positions": np.round(v, 5).ravel().tolist(),
                             "indices": np.asarray(s.mesh.faces).ravel().tolist(),
                             "symmetric": bool(s.plane.symmetric)})

    async def upload(request):
        size = int(request.headers.get("content-length") or 0)
        if size > MAX_UPLOAD_BYTES + 4096:
            raise VolskelError(f"file too large (limit {MAX_UPLOAD_BYTES // 2**20} MB)")
        form = await request.form(max_files=1, max_fields=4)
        item = form.get("mesh")
        if item is None or not hasattr(item, "read"):
            raise VolskelError("no file in the upload (field 'mesh')")
        name = Path(item.filename or "mesh").name
        ext = Path(name).suffix.lower()
        if ext not in MESH_FORMATS:
            raise VolskelError(f"unsupported file type '{ext}' (use {' '.join(f[1:] for f in MESH_FORMATS)})")
        data = await item.read()
        if len(data) > MAX_UPLOAD_BYTES:
            raise VolskelError(f"file too large (limit {MAX_UPLOAD_BYTES // 2**20} MB)")
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / f"upload{ext}"
            path.write_bytes(data)
            sid = viewer.open_mesh(path, name)
        return JSONResponse({"id": sid, "name": name})

    async def predict(request):
        sid = request.query_params.get("id", "")
        pred = viewer.prediction(sid, _granularity(request))
        c = pred.canonical
        return JSONResponse({"names": c.names, "positions": np.round(c.positions, 5).ravel().tolist(),
                             "parents": c.parents.tolist(), "count": len(c),
                             "seconds": {k: round(v, 3) for k, v in pred.seconds.items() if k in ("network", "extraction")}})

    async def skin(request):
        from ..io.gltf import top_influences

        sid = request.query_params.get("id", "")
        skel = viewer.skinned(sid, _granularity(request))
        idx, w = top_influences(skel.weights)
        return JSONResponse({"skin_index": idx.ravel().tolist(), "skin_weight": np.round(w, 4).ravel().tolist()})

    async def glb(request):
        from ..io.gltf import gltf_document

        sid = request.query_params.get("id", "")
        s = viewer.session(sid)
        skel = viewer.skinned(sid, _granularity(request))
        doc = gltf_document(s.mesh.vertices, s.mesh.faces, skel, name=Path(s.name).stem)
        data = b"".join(doc.save_to_bytes())
        return Response(data, media_type="model/gltf-binary",
                        headers={"Content-Disposition": f'attachment; filename="{Path(s.name).stem}_rig.glb"'})

    routes = [Route("/", index), Route("/api/config", guarded(config)), Route("/api/model", guarded(model)),
              Route("/api/upload", guarded(upload), methods=["POST"]), Route("/api/predict", guarded(predict)),
              Route("/api/skin", guarded(skin)), Route("/api/glb", guarded(glb)),
              Mount("/static", StaticFiles(directory=STATIC), name="static")]
    return Starlette(routes=routes)


def serve(predictor, initial: Path | None = None, port: int = 8765, open_browser: bool = True) -> None:
    import uvicorn

    app = create_app(predictor, initial)
    url = f"http://127.0.0.1:{port}/"
    print(f"volskel viewer at {url} (Ctrl-C to stop)", flush=True)
    if open_browser:
        import webbrowser

        threading.Timer(1.0, lambda: webbrowser.open(url)).start()
    uvicorn.run(app, host="127.0.0.1", port=port, log_level="warning")


__all__ = ["create_app", "serve"]
