"""Run the network on CPU (or CUDA): onnxruntime by default (no torch needed), OpenVINO or torch
when installed."""

from __future__ import annotations

import functools
import json
import os
from importlib import resources
from pathlib import Path

import numpy as np

from ..errors import InputError, MissingDependencyError
from .inputs import network_input

SHIPPED = "volskel.weights"


def shipped_model_path() -> Path:
    """The model inside the package (``volskel/weights/model.onnx``; ``model.pt`` beside it)."""
    return Path(str(resources.files(SHIPPED) / "model.onnx"))


def shipped_detail_path() -> Path:
    """The detail stage's model inside the package (``volskel/weights/detail.onnx``; experimental, opt-in)."""
    return Path(str(resources.files(SHIPPED) / "detail.onnx"))


def detail_model_path(name: str) -> str:
    """The detail model a ``--detail`` option names: "shipped" is the packaged one."""
    return str(shipped_detail_path()) if name == "shipped" else name


def model_meta(path: str | os.PathLike | None = None) -> dict:
    """The JSON beside a model (``model.json`` for ``model.onnx``: network and extraction settings);
    the shipped model's when ``path`` is None, {} when there is none."""
    meta_path = Path(path or shipped_model_path()).with_suffix(".json")
    return json.loads(meta_path.read_text()) if meta_path.is_file() else {}


def _installed(module: str) -> bool:
    """Whether a top-level module is installed, without importing it."""
    import importlib.util

    return importlib.util.find_spec(module) is not None


def torch_available() -> bool:
    """Whether torch is installed, without importing it (importing costs ~1.6 s)."""
    return _installed("torch")


def openvino_available() -> bool:
    """Whether OpenVINO is installed (``pip install 'volskel[openvino]'``), without importing it."""
    return _installed("openvino")


@functools.cache  # the CPU does not change; the training loop asks every step
def cpu_flags(cpuinfo: str = "/proc/cpuinfo") -> frozenset:
    """The CPU's feature flags (Linux ``cpuinfo``; empty elsewhere)."""
    try:
        with open(cpuinfo) as fh:
            for line in fh:
                if line.startswith("flags"):
                    return frozenset(line.split(":", 1)[-1].split())
    except OSError:
        pass
    return frozenset()


def cpu_has_bf16(cpuinfo: str = "/proc/cpuinfo") -> bool:
    """Whether this CPU multiplies bf16 in hardware: flag ``amx_bf16`` (Intel's AMX tiles) or
    ``avx512_bf16`` (AVX-512 dot products: AMD Zen 4, Intel Cooper Lake on). Training's
    ``amp = "auto"`` takes bf16 there."""
    return bool({"amx_bf16", "avx512_bf16"} & cpu_flags(cpuinfo))


def cpu_has_amx_bf16(cpuinfo: str = "/proc/cpuinfo") -> bool:
    """Whether this CPU has AMX-BF16, where prediction on torch runs in bf16. Not AVX512-BF16:
    there torch's bf16 pass is 2.3× faster than onnxruntime's fp32 (0.32 against 0.73 s, a 2-core
    AMD EPYC) but its maps give the example a joint more than the fp32 runtimes (a peak either
    side of the soft-NMS threshold), where AMX's give the same tree (tests/test_contract.py)."""
    return "amx_bf16" in cpu_flags(cpuinfo)


#: Measured at 48³ (bench/backends.py, bench/process.py; AMX-BF16 Xeon, 2 cores, 2026-12-18):
#: importing torch and loading its model costs ~1.6 s more than onnxruntime's; with AMX-BF16,
#: torch's bf16 forward pass saves ~0.58 core-seconds a mesh over onnxruntime's fp32 (1 thread:
#: 0.14 s against 0.71 s; 2 threads: 0.08 s against 0.37 s). Without AMX, torch runs fp32
#: (:func:`cpu_has_amx_bf16`), slower than onnxruntime (0.99 s against 0.73 s on an AVX512-BF16
#: EPYC; bf16 emulated on an AVX2 EPYC: 35 s against 0.5 s), so it is never chosen there.
TORCH_IMPORT_EXTRA_S = 1.6
TORCH_BF16_SAVING_CORE_S = 0.58
#: OpenVINO's fp32 forward pass takes half of onnxruntime's on an AVX2 AMD EPYC (bench/network.py,
#: interleaved: 0.37 against 0.77 s on one thread, 0.20 against 0.45 s on two: it saves 0.4-0.5
#: core-seconds a pass), but importing it, reading the model and compiling it take 0.36-0.65 s
#: against onnxruntime's 0.07-0.12 s: a single mesh was no faster start to exit (1.94 against
#: 1.79 s to .txt, 2.06 against 2.02 s to .glb, alternating runs); a folder of 12 with --jobs 2
#: was (1.42 against 1.78 s a mesh, and 1.08 against 1.18 s in another sitting). Since
#: :func:`import_openvino_runtime` and the load on the model thread (2026-12-21, AVX-512 EPYC):
#: import 0.055 s, read 0.03 s, compile 0.28-0.38 s (outside Python's lock); one mesh to .txt
#: 1.84-1.90 s against onnxruntime's 1.87-1.95 s, 0.36 s less CPU: still no clear gain for one.
OPENVINO_LOAD_EXTRA_S = 0.45
OPENVINO_SAVING_CORE_S = 0.40
#: What a dataset evaluation or the viewer's slider asks of one process: many forward passes.
MANY_PASSES = 1000


def import_openvino_runtime():
    """``import openvino``, without its model converter: the package's ``__init__`` ends with
    ``from openvino.tools.ovc import convert_model`` inside ``try/except ImportError``, and that
    import (the converter, its telemetry, urllib, email, numpy.ma) is 0.10-0.15 s of the 0.15-0.2 s
    the package takes; running a model needs none of it. A ``None`` in ``sys.modules`` makes that
    one import raise ImportError (the language's way to block a module), and it is taken out
    again at once, so a later ``import openvino.tools.ovc`` works as usual."""
    import sys

    blocked = "openvino.tools.ovc" not in sys.modules
    if blocked:
        sys.modules["openvino.tools.ovc"] = None
    try:
        import openvino
    finally:
        if blocked and sys.modules.get("openvino.tools.ovc", 0) is None:
            del sys.modules["openvino.tools.ovc"]
    return openvino


def auto_backend(meshes: int = 1, torch_installed: bool | None = None, amx: bool | None = None,
                 cores: int | None = None, openvino_installed: bool | None = None) -> str:
    """The backend with the lower total cost for ``meshes`` meshes (forward passes) in one process
    with ``cores`` threads (default: ``cpu_budget()``): torch only when it is installed, the CPU
    has AMX-BF16 (:func:`cpu_has_amx_bf16`), and the forward passes it saves pay for its import
    (meshes × 0.58 s / cores > 1.6 s: from 3 meshes on with one core, 6 with two); else OpenVINO
    when it is installed and its faster passes pay for its slower start (meshes × 0.40 s / cores >
    0.45 s: from 2 meshes with one core, 3 with two); else onnxruntime."""
    from ..parallel import cpu_budget

    torch_installed = torch_available() if torch_installed is None else torch_installed
    amx = cpu_has_amx_bf16() if amx is None else amx
    cores = cpu_budget() if cores is None else cores
    if torch_installed and amx and meshes * TORCH_BF16_SAVING_CORE_S / max(cores, 1) > TORCH_IMPORT_EXTRA_S:
        return "torch"
    openvino_installed = openvino_available() if openvino_installed is None else openvino_installed
    if openvino_installed and meshes * OPENVINO_SAVING_CORE_S / max(cores, 1) > OPENVINO_LOAD_EXTRA_S:
        return "openvino"
    return "onnx"


def resolve_backend(weights: str | os.PathLike | None = None, backend: str = "auto", device: str = "cpu",
                    threads: int | None = None, meshes: int = 1) -> tuple[Path, str]:
    """The model file and the backend a :class:`Predictor` of these arguments loads (see there), or
    the one-line error it would raise, without importing any runtime."""
    from ..paths import resolve

    path = resolve(weights) if weights else shipped_model_path()
    if not path.is_file():
        raise InputError(f"no such model: {path}" + ("" if weights else " (the package ships without weights)"))
    if backend == "auto":
        twin = path.with_suffix(".pt")
        # torch counts only with a twin to load
        choice = auto_backend(meshes, torch_installed=twin.is_file() and torch_available(), cores=threads)
        if path.suffix in (".pt", ".pth"):
            backend = "torch"
        elif choice == "torch" or (device == "cuda" and twin.is_file() and torch_available()):
            backend, path = "torch", twin
        elif device == "cpu" and choice == "openvino":
            backend = "openvino"
        else:
            backend = "onnx"
    elif backend == "openvino":
        if not openvino_available():
            raise MissingDependencyError("the openvino backend needs OpenVINO: pip install 'volskel[openvino]'")
        if device != "cpu":
            raise InputError("--backend openvino runs on the CPU here (use --device cpu)")
        if path.suffix != ".onnx":
            raise InputError(f"--backend openvino reads .onnx models, not {path.name}")
    elif backend == "torch" and path.suffix == ".onnx":
        if not path.with_suffix(".pt").is_file():
            raise InputError(f"{path.name} has no torch twin ({path.with_suffix('.pt').name}); use --backend onnx")
        path = path.with_suffix(".pt")
    return path, backend


class Predictor:
    """predict(channels (5,N,N,N), granularity) -> joint (N,N,N), bone (N,N,N) float32 probabilities.

    ``weights``: an .onnx file (onnxruntime or OpenVINO) or a .pt checkpoint (torch); None = the
    shipped model. ``backend``: 'onnx' | 'openvino' | 'torch' | 'auto'. With 'auto', a .pt runs on
    torch, and an .onnx runs on the backend of lower total cost for ``meshes`` meshes
    (:func:`auto_backend`): torch (its .pt twin beside it) for a batch on a CPU with AMX-BF16,
    OpenVINO, when installed, for a batch or the viewer, onnxruntime (the base install) for a
    single mesh. ``device``: 'cpu' | 'cuda' (torch when installed: onnxruntime builds rarely have
    CUDA; OpenVINO runs on the CPU here). ``meta``: the JSON beside the model (network, extraction
    settings, a detail model's cube edge; {} when there is none).
    """

    def __init__(self, weights: str | os.PathLike | None = None, backend: str = "auto", device: str = "cpu",
                 threads: int | None = None, meshes: int = 1):
        path, backend = resolve_backend(weights, backend, device, threads, meshes)
        self.path = path
        self.backend = backend
        self.device = device
        try:
            self._load(path, threads)
        except (InputError, MissingDependencyError):
            raise
        except Exception as exc:  # onnxruntime / torch reject the file: say which file, on one line
            detail = str(exc).strip().splitlines()[0][:160] if str(exc).strip() else type(exc).__name__
            raise InputError(f"cannot load the model {path}: {detail}") from None

    def _load(self, path: Path, threads: int | None) -> None:
        device = self.device
        if device == "cuda" and self.backend == "torch":
            import torch

            if not torch.cuda.is_available():
                raise InputError("--device cuda: no CUDA GPU is available to torch (use --device cpu)")
        if self.backend == "openvino":
            ov = import_openvino_runtime()
            from openvino.frontend import FrontEndManager

            from ..parallel import cpu_budget

            # the ONNX reader alone: given a path, OpenVINO tries every format's reader on a broken
            # file, and TensorFlow's logs pages to stderr
            onnx_reader = FrontEndManager().load_by_framework("onnx")
            model = onnx_reader.convert(onnx_reader.load(str(path)))
            # no CPU pinning: two --jobs workers would pin their threads to the same cores, and the
            # features' helper thread and forked marches share them; fp32 like onnxruntime (the
            # default hint would take bf16 on a CPU that has it, and other maps)
            self.compiled = ov.Core().compile_model(model, "CPU", {
                "INFERENCE_NUM_THREADS": threads or cpu_budget(), "INFERENCE_PRECISION_HINT": "f32",
                "PERFORMANCE_HINT": "LATENCY", "ENABLE_CPU_PINNING": False})
            self.request = self.compiled.create_infer_request()
            shape = self.compiled.input("features").get_partial_shape()
            self.grid = int(shape[2].get_length())
            self.in_channels = int(shape[1].get_length())
        elif self.backend == "onnx":
            import onnxruntime as ort

            from ..parallel import cpu_budget

            opts = ort.SessionOptions()
            # this process's cores (a --jobs worker's share, a container's CPU set), not the
            # machine's: the maps do not depend on the count (bench/network.py)
            opts.intra_op_num_threads = threads or cpu_budget()
            if device == "cuda" and "CUDAExecutionProvider" not in ort.get_available_providers():
                raise InputError("--device cuda: this onnxruntime has no CUDA provider (use --device cpu)")
            providers = ["CUDAExecutionProvider", "CPUExecutionProvider"] if device == "cuda" else ["CPUExecutionProvider"]
            self.session = ort.InferenceSession(str(path), opts, providers=providers)
            self.grid = int(self.session.get_inputs()[0].shape[2])
            self.in_channels = int(self.session.get_inputs()[0].shape[1])
        else:
            try:
                import torch
            except ImportError as exc:
                raise MissingDependencyError("the torch backend needs PyTorch: pip install 'volskel[train]'") from exc
            from .checkpoint import load_model

            if threads:
                torch.set_num_threads(threads)
            self.torch = torch
            self.model = load_model(path, device).to(memory_format=torch.channels_last_3d)
            self.grid = self.model.cfg.grid
            self.in_channels = self.model.cfg.in_channels
            self.net = self.model.cfg.to_dict()
            # the tuned extraction settings live in the .json beside the model (or in the checkpoint)
            self.meta = model_meta(path)
            self.extraction = (self.meta.get("extraction") if path.with_suffix(".json").is_file()
                               else torch.load(path, map_location="cpu", weights_only=False).get("extraction"))
        if self.backend != "torch":  # the ONNX runtimes: network and extraction settings from the .json
            self.meta = model_meta(path)
            self.net = self.meta.get("net", {})
            self.extraction = self.meta.get("extraction")

    def predict(self, channels: np.ndarray, granularity: float = 0.02, channel_index=None) -> tuple[np.ndarray, np.ndarray]:
        """(5,N,N,N) features -> (N,N,N) joint and bone probabilities."""
        j, b = self.predict_batch(channels[None], granularity, channel_index)
        return j[0], b[0]

    def cube_maps(self, cubes: list, granularity: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
        """The maps of a character's detail cubes (``features.Features`` of each), in one pass."""
        return self.predict_batch(np.stack([c.channels for c in cubes]), granularity)

    def predict_batch(self, channels: np.ndarray, granularity: float = 0.02, channel_index=None
                      ) -> tuple[np.ndarray, np.ndarray]:
        """(B,5,N,N,N) features of B grids (a character's detail cubes) -> (B,N,N,N) joint and
        bone probabilities, in one pass."""
        if channels.shape[2] != self.grid:
            raise InputError(f"features are {channels.shape[2]}³ but the model expects {self.grid}³ (use --grid {self.grid})")
        x = np.stack([network_input(c) for c in channels])
        if channel_index is not None or self.in_channels != x.shape[1]:
            x = x[:, channel_index if channel_index is not None else slice(0, self.in_channels)]
        x = np.ascontiguousarray(x, dtype=np.float32)
        g = np.full(len(x), granularity, dtype=np.float32)
        if self.backend == "openvino":
            out = self.request.infer({"features": x, "granularity": g})
            return (np.array(out[self.compiled.output("joints")][:, 0]),
                    np.array(out[self.compiled.output("bones")][:, 0]))
        if self.backend == "onnx":
            j, b = self.session.run(["joints", "bones"], {"features": x, "granularity": g})
            return j[:, 0], b[:, 0]
        torch = self.torch
        # bf16 only where the CPU multiplies it in hardware: elsewhere it is emulated, ~8x slower than fp32
        bf16 = self.device == "cpu" and cpu_has_amx_bf16()
        with torch.no_grad(), torch.autocast(self.device, dtype=torch.bfloat16, enabled=bf16):
            xt = torch.from_numpy(x).to(self.device).contiguous(memory_format=torch.channels_last_3d)
            j, b = self.model.predict(xt, torch.from_numpy(g).to(self.device))
        return j[:, 0].float().cpu().numpy(), b[:, 0].float().cpu().numpy()
