"""The network's forward pass per backend and thread count: onnxruntime (spinning on, as the
runtime runs it, and off), OpenVINO when installed, torch with ``--torch``.

    python bench/network.py [--weights model.onnx] [--mesh M] [--repeat 7] [--threads 1 2] [--torch]

Prints the median (min–max) seconds of one forward pass on the mesh's features for each
variant, and the largest difference of its maps from onnxruntime's first (0 for the thread and
spinning settings, which change the schedule, not the arithmetic; rounding for OpenVINO, bf16
rounding for torch on an AMX CPU). The variants run interleaved, one pass of each in turn: on a
shared 2-core VM the speed drifts by 20% or more within minutes, so only passes timed side by
side compare.
"""

import argparse
import os
import statistics
import time
from pathlib import Path

import numpy as np
import onnxruntime as ort

from volskel.features import compute_features
from volskel.io.mesh import load_mesh
from volskel.model.inputs import network_input
from volskel.model.runtime import Predictor, openvino_available, shipped_model_path

ROOT = Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--weights", default=str(shipped_model_path()))
    ap.add_argument("--mesh", default=str(ROOT / "examples" / "soup_humanoid.glb"))
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--threads", type=int, nargs="+", default=sorted({1, os.cpu_count() or 1}))
    ap.add_argument("--torch", action="store_true", help="also time the torch backend (its .pt twin)")
    args = ap.parse_args()
    probe = Predictor(args.weights, backend="onnx")
    feats = compute_features(load_mesh(args.mesh), grid=probe.grid)
    feed = {"features": network_input(feats.channels)[None].astype(np.float32),
            "granularity": np.array([0.02], np.float32)}
    print(f"{Path(args.weights).name} at {probe.grid}³ on {Path(args.mesh).name}, {os.cpu_count()} CPUs, "
          f"onnxruntime {ort.__version__}")
    variants = {}
    for threads in args.threads:
        for spinning in (True, False):
            opts = ort.SessionOptions()
            opts.intra_op_num_threads = threads
            opts.add_session_config_entry("session.intra_op.allow_spinning", "1" if spinning else "0")
            session = ort.InferenceSession(args.weights, opts, providers=["CPUExecutionProvider"])
            variants[f"onnxruntime  threads {threads}  spinning {'on ' if spinning else 'off'}"] = (
                lambda s=session: s.run(None, feed))
        if openvino_available():
            p = Predictor(args.weights, backend="openvino", threads=threads)
            variants[f"openvino     threads {threads}"] = lambda p=p: p.predict(feats.channels)
        if args.torch:
            p = Predictor(args.weights, backend="torch", threads=threads)
            variants[f"torch        threads {threads}"] = lambda p=p: p.predict(feats.channels)
    maps = {name: run() for name, run in variants.items()}  # warm-up, and the maps compared
    seconds = {name: [] for name in variants}
    for _ in range(args.repeat):
        for name, run in variants.items():
            t0 = time.perf_counter()
            run()
            seconds[name].append(time.perf_counter() - t0)
    reference = next(iter(maps.values()))
    for name, s in seconds.items():
        diff = max(float(np.abs(np.asarray(a, np.float32).squeeze() - np.asarray(b).squeeze()).max())
                   for a, b in zip(maps[name], reference))
        print(f"  {name:38s} median {statistics.median(s):.3f} s  (min {min(s):.3f}, max {max(s):.3f}, n={len(s)})"
              f"  max |Δ| from onnxruntime {diff:.1e}")


if __name__ == "__main__":
    main()
