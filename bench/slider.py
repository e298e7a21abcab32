"""What one move of the viewer's granularity slider costs: the network and the extraction on
cached features (``run_network_and_extract``, what the viewer reruns), per backend, interleaved.

    python bench/slider.py [--mesh M] [--moves 8] [--backends onnx openvino]

Each move takes the next granularity of a sweep (0.01 … 0.08) on each backend in turn; prints the
median (min–max) seconds of a move and the joint counts each backend gave (the same, given the
same maps to rounding).
"""

import argparse
import statistics
import time
from pathlib import Path

from volskel.io.mesh import load_mesh
from volskel.model.runtime import Predictor, openvino_available
from volskel.pipeline import analyse, run_network_and_extract

ROOT = Path(__file__).resolve().parents[1]
SWEEP = (0.01, 0.02, 0.04, 0.08)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--mesh", default=str(ROOT / "examples" / "soup_humanoid.glb"))
    ap.add_argument("--moves", type=int, default=8)
    ap.add_argument("--backends", nargs="+", default=["onnx"] + (["openvino"] if openvino_available() else []))
    args = ap.parse_args()
    predictors = {b: Predictor(backend=b) for b in args.backends}
    feats, plane = analyse(load_mesh(args.mesh), next(iter(predictors.values())).grid)
    for p in predictors.values():  # warm-up
        run_network_and_extract(feats, plane, p)
    seconds = {b: [] for b in predictors}
    joints = {b: [] for b in predictors}
    for k in range(args.moves):
        g = SWEEP[k % len(SWEEP)]
        for b, p in predictors.items():
            t0 = time.perf_counter()
            pred = run_network_and_extract(feats, plane, p, g)
            seconds[b].append(time.perf_counter() - t0)
            joints[b].append(len(pred.skeleton))
    print(f"{Path(args.mesh).name}: a slider move (network + extraction), {args.moves} moves over g = {SWEEP}")
    for b, s in seconds.items():
        print(f"  {b:9s} median {statistics.median(s):.3f} s  (min {min(s):.3f}, max {max(s):.3f})  "
              f"joints {joints[b][:len(SWEEP)]}")


if __name__ == "__main__":
    main()
