"""Run the network on CPU (or CUDA): onnxruntime by default (no torch needed), torch optionally."""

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


def model_meta(path: str | os.PathLike | None = None) -> dict:
    """The JSON beside a model (``model.json`` for ``model.onnx``: network and extraction settings);
    the shipped model's when ``path`` is None, {} when there is none."""
    meta_path = Path(path or shipped_model_path()).with_suffix(".json")
    return json.loads(meta_path.read_text()) if meta_path.is_file() else {}


def torch_available() -> bool:
    """Whether torch is installed, without importing it (importing costs ~1.6 s)."""
    import importlib.util

    return importlib.util.find_spec("torch") is not None


@functools.cache  # the CPU does not change; the training loop asks every step
def cpu_has_amx_bf16() -> bool:
    """Whether this CPU multiplies bf16 in hardware (Linux /proc/cpuinfo flag ``amx_bf16``)."""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("flags"):
                    return "amx_bf16" in line.split()
    except OSError:
        pass
    return False


#: Measured at 48³ (bench/backends.py, bench/process.py; AMX-BF16 Xeon, 2 cores, 2026-12-18):
#: importing torch and loading its model costs ~1.6 s more than onnxruntime's; with AMX-BF16,
#: torch's bf16 forward pass saves ~0.58 core-seconds a mesh over onnxruntime's fp32 (1 thread:
#: 0.14 s against 0.71 s; 2 threads: 0.08 s against 0.37 s). Without AMX, bf16 torch is slower
#: than onnxruntime, so onnxruntime is never worse.
TORCH_IMPORT_EXTRA_S = 1.6
TORCH_BF16_SAVING_CORE_S = 0.58
#: What a dataset evaluation or the viewer's slider asks of one process: many forward passes.
MANY_PASSES = 1000


def auto_backend(meshes: int = 1, torch_installed: bool | None = None, amx: bool | None = None,
                 cores: int | None = None) -> str:
    """The backend with the lower total cost for ``meshes`` meshes in one process with ``cores``
    threads (default: ``cpu_budget()``): torch only when it is installed, the CPU has AMX-BF16,
    and the forward passes it saves pay for its import (meshes × 0.58 s / cores > 1.6 s: from 3
    meshes on with one core, 6 with two); onnxruntime otherwise."""
    from ..parallel import cpu_budget

    torch_installed = torch_available() if torch_installed is None else torch_installed
    amx = cpu_has_amx_bf16() if amx is None else amx
    cores = cpu_budget() if cores is None else cores
    if torch_installed and amx and meshes * TORCH_BF16_SAVING_CORE_S / max(cores, 1) > TORCH_IMPORT_EXTRA_S:
        return "torch"
    return "onnx"


class Predictor:
    """predict(channels (5,N,N,N), granularity) -> joint (N,N,N), bone (N,N,N) float32 probabilities.

    ``weights``: an .onnx file (onnxruntime) or a .pt checkpoint (torch); None = the shipped model.
    ``backend``: 'onnx' | 'torch' | 'auto'. With 'auto', a .pt runs on torch, and an .onnx with a
    .pt twin beside it runs on the backend of lower total cost for ``meshes`` meshes
    (:func:`auto_backend`): onnxruntime for a single mesh, torch for a batch on a CPU with
    AMX-BF16. The base install (no torch) predicts with onnxruntime alone. ``device``: 'cpu' |
    'cuda' (torch when installed: onnxruntime builds rarely have CUDA).
    """

    def __init__(self, weights: str | os.PathLike | None = None, backend: str = "auto", device: str = "cpu",
                 threads: int | None = None, meshes: int = 1):
        from ..paths import resolve

        path = resolve(weights) if weights else shipped_model_path()
        if not path.is_file():
            raise InputError(f"no such model: {path}" + ("" if weights else " (the package ships without weights)"))
        if backend == "auto":
            twin = path.with_suffix(".pt")
            if path.suffix in (".pt", ".pth"):
                backend = "torch"
            elif twin.is_file() and (auto_backend(meshes, cores=threads) == "torch"
                                     or (device == "cuda" and torch_available())):
                backend, path = "torch", twin
            else:
                backend = "onnx"
        elif backend == "torch" and path.suffix == ".onnx":
            if not path.with_suffix(".pt").is_file():
                raise InputError(f"{path.name} has no torch twin ({path.with_suffix('.pt').name}); use --backend onnx")
            path = path.with_suffix(".pt")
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
        if self.backend == "onnx":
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
            meta = model_meta(path)
            self.net = meta.get("net", {})
            self.extraction = meta.get("extraction")
            self.grid = int(self.session.get_inputs()[0].shape[2])
            self.in_channels = int(self.session.get_inputs()[0].shape[1])
        else:
            try:
                import torch
            except ImportError as exc:
                raise MissingDependencyError("the torch backend needs PyTorch: pip install 'volskel[train]'") from exc
            from ..train.loop import load_model

            if threads:
                torch.set_num_threads(threads)
            self.torch = torch
            self.model = load_model(path, device).to(memory_format=torch.channels_last_3d)
            self.grid = self.model.cfg.grid
            self.in_channels = self.model.cfg.in_channels
            self.net = self.model.cfg.to_dict()
            # the tuned extraction settings live in the .json beside the model (or in the checkpoint)
            self.extraction = (model_meta(path).get("extraction") if path.with_suffix(".json").is_file()
                               else torch.load(path, map_location="cpu", weights_only=False).get("extraction"))

    def predict(self, channels: np.ndarray, granularity: float = 0.02, channel_index=None) -> tuple[np.ndarray, np.ndarray]:
        if channels.shape[1] != self.grid:
            raise InputError(f"features are {channels.shape[1]}³ but the model expects {self.grid}³ (use --grid {self.grid})")
        x = network_input(channels)
        if channel_index is not None or self.in_channels != x.shape[0]:
            x = x[channel_index if channel_index is not None else slice(0, self.in_channels)]
        x = x[None].astype(np.float32)
        g = np.array([granularity], dtype=np.float32)
        if self.backend == "onnx":
            j, b = self.session.run(["joints", "bones"], {"features": x, "granularity": g})
            return j[0, 0], b[0, 0]
        torch = self.torch
        with torch.no_grad(), torch.autocast(self.device, dtype=torch.bfloat16, enabled=self.device == "cpu"):
            xt = torch.from_numpy(x).to(self.device).contiguous(memory_format=torch.channels_last_3d)
            j, b = self.model.predict(xt, torch.from_numpy(g).to(self.device))
        return j[0, 0].float().cpu().numpy(), b[0, 0].float().cpu().numpy()
