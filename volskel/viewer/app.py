"""The viewer's web app (Starlette), bound to 127.0.0.1 by ``volskel view`` / ``volskel serve``.

Features are computed once per uploaded mesh and cached, so moving the granularity slider re-runs
only the network and the extraction. Uploads are limited in size (counted while they stream) and
to mesh formats; every error reaches the page as a JSON message, never a stack trace.

Safe to leave running: only loopback Host headers are served (a DNS-rebinding page cannot read
it), every API call but ``/api/config`` needs the per-server token the page reads from there (a
cross-site page cannot send it), requests from another Origin are refused, an upload is analysed
in a process of its own and predictions run on a worker thread (the page stays responsive), the
caches are bounded, and the model the server was started with is never evicted.
"""

from __future__ import annotations

import secrets
import tempfile
import threading
import uuid
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.exceptions import HTTPException
from starlette.formparsers import MultiPartException
from starlette.middleware import Middleware
from starlette.middleware.trustedhost import TrustedHostMiddleware
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response
from starlette.routing import Mount, Route
from starlette.staticfiles import StaticFiles

from ..errors import VolskelError
from ..io.mesh import MESH_FORMATS, load_mesh

STATIC = Path(__file__).with_name("static")
MAX_UPLOAD_BYTES = 64 * 1024 * 1024
MAX_SESSIONS = 8
#: Memory the open models may hold together (meshes, features, cached rigs and skins): the
#: least recently used are closed beyond it, and their memory given back to the system.
MAX_SESSION_BYTES = 1 << 30
#: A request's headers must arrive within this many seconds of the connection (or of the last
#: response on a kept-alive one), and an upload's body within UPLOAD_SECONDS: a half-sent or
#: trickling request is not held open forever.
HEADER_SECONDS = 10.0
UPLOAD_SECONDS = 120.0
#: Granularity values whose prediction (and skin) each model keeps: the slider's recent positions.
MAX_CACHED_PREDICTIONS = 16
MAX_CACHED_SKINS = 4
LOOPBACK_HOSTS = ["127.0.0.1", "localhost"]


@dataclass
class Session:
    name: str
    mesh: object
    features: object
    plane: object
    predictions: OrderedDict = field(default_factory=OrderedDict)   # granularity -> Prediction, LRU
    skins: OrderedDict = field(default_factory=OrderedDict)         # granularity -> skinned Skeleton, LRU


def footprint(obj, seen: set | None = None, depth: int = 0) -> int:
    """Bytes of the numpy arrays and sparse matrices ``obj`` holds (dataclasses, dicts, lists,
    tuples, at any depth; an array shared twice counted once), plus 128 bytes per face of a
    features' mesh for the ray-casting and winding-number trees built over it, which numpy does
    not see."""
    import dataclasses

    import scipy.sparse as sp

    from ..features.volume import Features

    seen = set() if seen is None else seen
    if id(obj) in seen or depth > 8:
        return 0
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        base = obj if obj.base is None or not isinstance(obj.base, np.ndarray) else obj.base
        if base is not obj and id(base) in seen:
            return 0
        seen.add(id(base))
        return int(base.nbytes)
    if sp.issparse(obj):
        return sum(footprint(getattr(obj, k, None), seen, depth + 1) for k in ("data", "indices", "indptr", "row", "col"))
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        total = sum(footprint(getattr(obj, f.name), seen, depth + 1) for f in dataclasses.fields(obj))
        if isinstance(obj, Features) and obj.faces is not None:
            total += 128 * len(obj.faces)
        return total
    if isinstance(obj, dict):
        return sum(footprint(v, seen, depth + 1) for v in obj.values())
    if isinstance(obj, (list, tuple)):
        return sum(footprint(v, seen, depth + 1) for v in obj)
    return 0


def release_memory() -> None:
    """Give freed memory back to the system: Python frees the arrays, but glibc keeps the pages
    of a freed heap unless asked (``malloc_trim``)."""
    import ctypes
    import gc

    gc.collect()
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):  # not glibc: nothing to ask
        pass


def _analysed(path: Path, grid: int):
    """The mesh at ``path`` and its features (what :func:`analyse_apart` runs in its process)."""
    from ..pipeline import analyse

    try:
        mesh = load_mesh(path, external_files=False)  # an upload is one file: no URI may name another
        return mesh, analyse(mesh, grid)[0]
    finally:
        release_memory()  # the process stays for the next upload: give this one's peak back


def _worker_start() -> None:
    """The analysis process leaves Ctrl-C to the server (no traceback of its own), and leaves when
    the server has gone, however it went (the console command exits at once after Ctrl-C)."""
    import os
    import signal
    import time

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    server = os.getppid()

    def watch():
        while os.getppid() == server:
            time.sleep(0.5)
        os._exit(0)

    threading.Thread(target=watch, daemon=True).start()


def _imports() -> None:
    import volskel.pipeline  # noqa: F401


_analysis: dict = {}


def analysis_process():
    """The process that analyses uploads (started on first use, importing what it needs at once)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    if "pool" not in _analysis:
        _analysis["pool"] = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"),
                                                initializer=_worker_start)
        _analysis["pool"].submit(_imports)
    return _analysis["pool"]


def close_analysis() -> None:
    """Stop the analysis process (an analysis in flight is thrown away) and free its queues."""
    pool = _analysis.pop("pool", None)
    if pool is not None:
        for process in list((pool._processes or {}).values()):  # no public way to stop a busy worker before 3.14
            process.terminate()
        pool.shutdown(wait=True, cancel_futures=True)


def analyse_apart(path: Path, grid: int):
    """(mesh, features) of the mesh file at ``path``, computed in a process of its own.

    In a thread, the features' C libraries held the GIL for up to 0.65 s at a time on a 328k-face
    upload (libigl's tree build, Embree's scene), and the page waited that long. One process
    serves every upload (a fresh process per upload took 1.4-2 s to start beside the server);
    it sends the features without their trees, which the first prediction builds again
    (``Features.trees``). A process that dies (out of memory) is a one-line error, and the next
    upload gets a new one."""
    from concurrent.futures.process import BrokenProcessPool

    try:
        return analysis_process().submit(_analysed, path, grid).result()
    except BrokenProcessPool:
        close_analysis()
        raise VolskelError(f"the analysis of {path.name} stopped (out of memory?)") from None


def _remember(cache: OrderedDict, key, value, limit: int):
    cache[key] = value
    cache.move_to_end(key)
    while len(cache) > limit:
        cache.popitem(last=False)
    return value


class Viewer:
    def __init__(self, predictor, detail=None):
        self.predictor, self.detail = predictor, detail
        self.sessions: OrderedDict[str, Session] = OrderedDict()
        # The network (and skinning) runs one call at a time: the CPU is the bottleneck. An upload's
        # analysis takes its own lock, so a prediction on an open model never waits for one, and
        # two analyses never hold two large meshes' intermediates at once.
        self.lock = threading.Lock()
        self.analysis_lock = threading.Lock()
        self.sessions_lock = threading.Lock()
        self.initial: str | None = None

    # ------------------------------------------------------------------ model side
    def open_mesh(self, path: Path, name: str) -> str:
        with self.analysis_lock:
            mesh, feats = analyse_apart(path, self.predictor.grid)
        sid = uuid.uuid4().hex[:12]
        with self.sessions_lock:
            self.sessions[sid] = Session(name, mesh, feats, feats.plane)
        self.evict()
        return sid

    def evict(self) -> None:
        """Close the least recently used models beyond MAX_SESSIONS or MAX_SESSION_BYTES (never
        the one opened with `view FILE`, nor the newest), and give their memory back."""
        closed = False
        with self.sessions_lock:
            while True:
                evictable = [k for k in list(self.sessions)[:-1] if k != self.initial]
                if not evictable or (len(self.sessions) <= MAX_SESSIONS and self.held_bytes() <= MAX_SESSION_BYTES):
                    break
                del self.sessions[evictable[0]]
                closed = True
        if closed:
            release_memory()

    def held_bytes(self) -> int:
        """The memory the open models hold (:func:`footprint`)."""
        return sum(footprint(s) for s in list(self.sessions.values()))

    def session(self, sid: str) -> Session:
        with self.sessions_lock:
            if sid not in self.sessions:
                raise VolskelError("unknown or expired model: upload it again")
            self.sessions.move_to_end(sid)
            return self.sessions[sid]

    def prediction(self, sid: str, g: float):
        from ..pipeline import run_network_and_extract

        s = self.session(sid)
        key = round(g, 5)
        with self.lock:
            if key in s.predictions:
                s.predictions.move_to_end(key)
                return s.predictions[key]
            pred = run_network_and_extract(s.features, s.plane, self.predictor, key, detail=self.detail)
            return _remember(s.predictions, key, pred, MAX_CACHED_PREDICTIONS)

    def skinned(self, sid: str, g: float):
        from ..skin import skin_mesh

        s = self.session(sid)
        key = round(g, 5)
        if key in s.skins:
            return s.skins[key]
        pred = self.prediction(sid, g)
        with self.lock:
            skinned = _remember(s.skins, key, skin_mesh(s.mesh, pred.skeleton, s.features), MAX_CACHED_SKINS)
        self.evict()  # a skin adds (V,J) weights to what the models hold
        return skinned


async def _within(stream, seconds: float):
    """The chunks of an async iterator, refused (VolskelError) once ``seconds`` have passed."""
    import asyncio
    import time

    end = time.monotonic() + seconds
    iterator = stream.__aiter__()
    while True:
        try:
            chunk = await asyncio.wait_for(iterator.__anext__(), max(end - time.monotonic(), 0.0))
        except StopAsyncIteration:
            return
        except asyncio.TimeoutError:
            raise VolskelError(f"upload too slow: the file did not arrive within {seconds:g} s") from None
        yield chunk


def _granularity(request: Request) -> float:
    try:
        g = float(request.query_params.get("g", "0.02"))
    except ValueError:
        raise VolskelError("granularity must be a number") from None
    if not 0.0 <= g <= 1.0:  # also false for NaN
        raise VolskelError("granularity must be a number in [0, 1]")
    return g


def _loopback_origin(origin: str) -> bool:
    from urllib.parse import urlsplit

    try:
        return urlsplit(origin).hostname in ("127.0.0.1", "localhost", "::1")
    except ValueError:
        return False


def _attachment(filename: str) -> str:
    """A Content-Disposition value for any file name: an ASCII fallback plus the UTF-8 name (RFC 6266)."""
    from urllib.parse import quote

    fallback = "".join(c if c.isascii() and c.isprintable() and c not in '"\\' else "_" for c in filename)
    return f"attachment; filename=\"{fallback}\"; filename*=UTF-8''{quote(filename)}"


def create_app(predictor, initial: Path | None = None, detail=None) -> Starlette:
    analysis_process()  # starting while the page loads, not at the first upload
    viewer = Viewer(predictor, detail)
    if initial is not None:
        viewer.initial = viewer.open_mesh(initial, initial.name)
    token = secrets.token_urlsafe(24)

    def guarded(handler, needs_token: bool = True):
        async def endpoint(request: Request):
            origin = request.headers.get("origin")
            if origin is not None and not _loopback_origin(origin):
                return JSONResponse({"error": "cross-origin request refused"}, status_code=403)
            given = request.headers.get("x-volskel-token") or request.query_params.get("token")
            if needs_token and not secrets.compare_digest(given or "", token):
                return JSONResponse({"error": "missing or wrong token: reload the page"}, status_code=403)
            try:
                return await handler(request)
            except MultiPartException as exc:
                return JSONResponse({"error": f"bad upload: {exc.message}"}, status_code=400)
            except HTTPException as exc:  # what Starlette's form parser raises for too many files or fields
                return JSONResponse({"error": f"bad upload: {exc.detail}"}, status_code=exc.status_code)
            except VolskelError as exc:
                return JSONResponse({"error": str(exc)}, status_code=400)
            except Exception as exc:  # never a stack trace in the page
                return JSONResponse({"error": f"internal error: {type(exc).__name__}: {str(exc)[:200]}"}, status_code=500)
        return endpoint

    async def index(request):
        return FileResponse(STATIC / "index.html")

    async def config(request):
        return JSONResponse({"initial": viewer.initial, "grid": predictor.grid, "max_upload_mb": MAX_UPLOAD_BYTES // 2**20,
                             "formats": [f[1:] for f in MESH_FORMATS], "token": token})

    async def model(request):
        sid = request.query_params.get("id", "")
        s = viewer.session(sid)
        v = s.features.normalization.to_canonical(np.asarray(s.mesh.vertices))
        return JSONResponse({"id": sid, "name": s.name, "positions": np.round(v, 5).ravel().tolist(),
                             "indices": np.asarray(s.mesh.faces).ravel().tolist(),
                             "symmetric": bool(s.plane.symmetric)})

    async def upload(request):
        too_large = VolskelError(f"file too large (limit {MAX_UPLOAD_BYTES // 2**20} MB)")
        try:
            declared = int(request.headers.get("content-length") or 0)
        except ValueError:
            raise VolskelError("bad Content-Length") from None
        if declared > MAX_UPLOAD_BYTES + 65536:
            raise too_large
        # count while streaming: a chunked upload has no Content-Length to trust
        chunks, total = [], 0
        async for chunk in _within(request.stream(), UPLOAD_SECONDS):
            total += len(chunk)
            if total > MAX_UPLOAD_BYTES + 65536:
                raise too_large
            chunks.append(chunk)
        request._body = b"".join(chunks)  # Starlette parses the form from the cached body
        form = await request.form(max_files=1, max_fields=4)
        if len(form.getlist("mesh")) > 1 or sum(hasattr(v, "read") for _, v in form.multi_items()) > 1:
            raise VolskelError("one file per upload")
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
            try:
                sid = await run_in_threadpool(viewer.open_mesh, path, name)
            except VolskelError as exc:  # speak of the user's file, never of the server's temp path
                raise VolskelError(str(exc).replace(str(path), name).replace(path.name, name)) from None
        return JSONResponse({"id": sid, "name": name})

    async def predict(request):
        sid = request.query_params.get("id", "")
        pred = await run_in_threadpool(viewer.prediction, sid, _granularity(request))
        c = pred.canonical
        return JSONResponse({"names": c.names, "positions": np.round(c.positions, 5).ravel().tolist(),
                             "parents": c.parents.tolist(), "count": len(c),
                             "seconds": {k: round(v, 3) for k, v in pred.seconds.items() if k in ("network", "extraction")}})

    async def skin(request):
        from ..io.gltf import top_influences

        sid = request.query_params.get("id", "")
        skel = await run_in_threadpool(viewer.skinned, sid, _granularity(request))
        idx, w = top_influences(skel.weights)
        return JSONResponse({"skin_index": idx.ravel().tolist(), "skin_weight": np.round(w, 4).ravel().tolist()})

    async def motion(request):
        sid = request.query_params.get("id", "")
        pred = await run_in_threadpool(viewer.prediction, sid, _granularity(request))
        return JSONResponse(await run_in_threadpool(walk_clip, pred.canonical))

    async def glb(request):
        from ..io.gltf import gltf_document

        sid = request.query_params.get("id", "")
        s = viewer.session(sid)
        skel = await run_in_threadpool(viewer.skinned, sid, _granularity(request))
        doc = gltf_document(s.mesh.vertices, s.mesh.faces, skel, name=Path(s.name).stem,
                            character=s.features.normalization.rotation)
        data = b"".join(doc.save_to_bytes())
        return Response(data, media_type="model/gltf-binary",
                        headers={"Content-Disposition": _attachment(f"{Path(s.name).stem}_rig.glb")})

    routes = [Route("/", index), Route("/api/config", guarded(config, needs_token=False)),
              Route("/api/model", guarded(model)),
              Route("/api/upload", guarded(upload), methods=["POST"]), Route("/api/predict", guarded(predict)),
              Route("/api/skin", guarded(skin)), Route("/api/glb", guarded(glb)), Route("/api/motion", guarded(motion)),
              Mount("/static", StaticFiles(directory=STATIC), name="static")]
    app = Starlette(routes=routes, middleware=[Middleware(TrustedHostMiddleware, allowed_hosts=LOOPBACK_HOSTS)])
    app.state.viewer = viewer  # for tests and debugging
    return app


def walk_clip(canonical) -> dict:
    """volskel's walk retargeted onto a predicted skeleton in the viewer's (canonical) frame, as
    three.js keyframes: per frame and joint the bone's local quaternion (x, y, z, w; the viewer's
    bones rest unrotated, so a joint's local rotation in the rig's axes is its bone's) and the
    root's position. A rig without the humanoid profile: VolskelError (one line)."""
    from scipy.spatial.transform import Rotation

    from ..motion.retarget import retarget
    from ..motion.walk import walk

    clip = retarget(canonical, walk())
    F, J = clip.local_rotations.shape[:2]
    quats = Rotation.from_matrix(clip.local_rotations.reshape(-1, 3, 3)).as_quat().reshape(F, J, 4)
    root = canonical.positions[canonical.root] + clip.root_translation
    return {"frame_time": clip.frame_time, "frames": F, "names": canonical.names, "root": canonical.root,
            "quaternions": np.round(quats, 6).ravel().tolist(), "root_positions": np.round(root, 5).ravel().tolist()}


def check_port(port: int) -> None:
    """Refuse (VolskelError) a port this process cannot listen on at 127.0.0.1, saying why: in use,
    or not permitted (a port below 1024 without the privilege)."""
    import errno
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        try:
            sock.bind(("127.0.0.1", port))
        except PermissionError:
            raise VolskelError(f"port {port} is not permitted for this user (ports below 1024 need privileges): "
                               "pick another with --port") from None
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise VolskelError(f"port {port} on 127.0.0.1 is in use: pick another with --port") from None
            raise VolskelError(f"cannot listen on port {port} of 127.0.0.1: {exc.strerror or exc}") from None


def timed_protocol():
    """uvicorn's h11 protocol, closing a connection whose request headers have not all arrived
    HEADER_SECONDS after it opened or after its last response (uvicorn has no such timeout: its
    keep-alive timer stops at the first byte of the next request)."""
    from uvicorn.protocols.http.h11_impl import H11Protocol

    class TimedH11Protocol(H11Protocol):
        def connection_made(self, transport):
            super().connection_made(transport)
            self._arm_header_timer()

        def on_response_complete(self):
            super().on_response_complete()
            self._arm_header_timer()

        def connection_lost(self, exc):
            if getattr(self, "_header_timer", None) is not None:
                self._header_timer.cancel()
            super().connection_lost(exc)

        def _arm_header_timer(self):
            if getattr(self, "_header_timer", None) is not None:
                self._header_timer.cancel()
            waiting_for = self.cycle  # the request answered last (None: none yet)
            self._header_timer = self.loop.call_later(HEADER_SECONDS, self._headers_late, waiting_for)

        def _headers_late(self, answered):
            if self.cycle is answered and not self.transport.is_closing():  # no new request's headers came
                self.transport.close()

    return TimedH11Protocol


def server_config(app, port: int):
    """The uvicorn configuration the viewer runs under: loopback only, header and keep-alive timeouts."""
    import uvicorn

    return uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning", http=timed_protocol(),
                          timeout_keep_alive=5)


def serve(predictor, initial: Path | None = None, port: int = 8765, open_browser: bool = True, detail=None) -> None:
    import uvicorn

    check_port(port)
    app = create_app(predictor, initial, detail)
    url = f"http://127.0.0.1:{port}/"
    print(f"volskel viewer at {url} (Ctrl-C to stop)", flush=True)
    if open_browser:
        import webbrowser

        threading.Timer(1.0, lambda: webbrowser.open(url)).start()
    try:
        uvicorn.Server(server_config(app, port)).run()
    finally:
        close_analysis()


__all__ = ["create_app", "serve", "server_config"]
