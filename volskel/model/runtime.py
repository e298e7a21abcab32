"""Run the network on CPU (or CUDA): onnxruntime by default (no torch needed), torch optionally."""

from __future__ import annotations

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


def torch_available() -> bool:
    try:
        import torch  # noqa: F401
    except ImportError:
        return False
    return True


class Predictor:
    """predict(channels (5,N,N,N), granularity) -> joint (N,N,N), bone (N,N,N) float32 probabilities.

    ``weights``: an .onnx file (onnxruntime) or a .pt checkpoint (torch); None = the shipped model.
    ``backend``: 'onnx' | 'torch' | 'auto'. With 'auto', a .pt runs on torch, and an .onnx with a
    .pt twin beside it runs on torch when torch is installed — bf16 torch was measured 4.7x faster
    than onnxruntime at 48³ on this CPU (0.077 s vs 0.365 s) — and on onnxruntime otherwise, so
    the base install (no torch) predicts with onnxruntime alone. ``device``: 'cpu' | 'cuda'.
    """

    def __init__(self, weights: str | os.PathLike | None = None, backend: str = "auto", device: str = "cpu",
                 threads: int | None = None):
        from ..paths import resolve

        path = resolve(weights) if weights else shipped_model_path()
        if not path.is_file():
            raise InputError(f"no such model: {path}" + ("" if weights else " (the package ships without weights)"))
        if backend == "auto":
            twin = path.with_suffix(".pt")
            if path.suffix in (".pt", ".pth"):
                backend = "torch"
            elif twin.is_file() and torch_available():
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

            opts = ort.SessionOptions()
            if threads:
                opts.intra_op_num_threads = threads
            if device == "cuda" and "CUDAExecutionProvider" not in ort.get_available_providers():
                raise InputError("--device cuda: this onnxruntime has no CUDA provider (use --device cpu)")
            providers = ["CUDAExecutionProvider", "CPUExecutionProvider"] if device == "cuda" else ["CPUExecutionProvider"]
            self.session = ort.InferenceSession(str(path), opts, providers=providers)
            meta_path = path.with_suffix(".json")
            meta = json.loads(meta_path.read_text()) if meta_path.is_file() else {}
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

            self.torch = torch
            self.model = load_model(path, device).to(memory_format=torch.channels_last_3d)
            self.grid = self.model.cfg.grid
            self.in_channels = self.model.cfg.in_channels
            self.net = self.model.cfg.to_dict()
            # the tuned extraction settings live in the .json beside the model (or in the checkpoint)
            meta_path = path.with_suffix(".json")
            self.extraction = (json.loads(meta_path.read_text()).get("extraction") if meta_path.is_file()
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
