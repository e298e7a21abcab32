"""The network's forward pass under onnxruntime's thread settings: intra-op threads × spinning.

    python bench/network.py [--weights model.onnx] [--mesh M] [--repeat 7] [--threads 1 2]

Prints the median (min–max) seconds of one forward pass on the mesh's features for each
setting, and whether the maps are bit-identical to the first setting's (they should be: the
settings change the schedule, not the arithmetic). The runtime keeps onnxruntime's spinning
and sets the intra-op threads to this process's cores (``volskel/model/runtime.py``). On a
shared 2-core VM the spinning setting won or lost by up to 0.2 s from one minute to the next,
so compare settings within one run of this script, never across runs.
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
from volskel.model.runtime import shipped_model_path

ROOT = Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--weights", default=str(shipped_model_path()))
    ap.add_argument("--mesh", default=str(ROOT / "examples" / "soup_humanoid.glb"))
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--threads", type=int, nargs="+", default=sorted({1, os.cpu_count() or 1}))
    args = ap.parse_args()
    probe = ort.InferenceSession(args.weights, providers=["CPUExecutionProvider"])
    grid = int(probe.get_inputs()[0].shape[2])
    feats = compute_features(load_mesh(args.mesh), grid=grid)
    feed = {"features": network_input(feats.channels)[None].astype(np.float32),
            "granularity": np.array([0.02], np.float32)}
    print(f"{Path(args.weights).name} at {grid}³ on {Path(args.mesh).name}, {os.cpu_count()} CPUs, "
          f"onnxruntime {ort.__version__}")
    reference = None
    for threads in args.threads:
        for spinning in (True, False):
            opts = ort.SessionOptions()
            opts.intra_op_num_threads = threads
            opts.add_session_config_entry("session.intra_op.allow_spinning", "1" if spinning else "0")
            session = ort.InferenceSession(args.weights, opts, providers=["CPUExecutionProvider"])
            maps = session.run(None, feed)  # warm-up
            seconds = []
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                session.run(None, feed)
                seconds.append(time.perf_counter() - t0)
            reference = maps if reference is None else reference
            same = all(np.array_equal(a, b) for a, b in zip(reference, maps))
            print(f"  threads {threads}  spinning {'on ' if spinning else 'off'}  median {statistics.median(seconds):.3f} s"
                  f"  (min {min(seconds):.3f}, max {max(seconds):.3f}, n={len(seconds)})  same maps: {same}")


if __name__ == "__main__":
    main()
