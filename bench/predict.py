"""End-to-end prediction time for a ~21k-vertex, 19-component character on this machine.

    python bench/predict.py [--weights model.onnx|best.pt] [--grid 88 [--norm none|group]] [--repeat 3] [--backend onnx|torch]

Without --weights: the shipped model. With --grid and no weights: an untrained model of that grid
(exported to ONNX on the fly; needs torch) — the network's speed does not depend on its weights.
Prints the best-of-N seconds per stage (load, features, symmetry, network, extraction, skinning,
write) and the total.
"""

import argparse
import tempfile
import time
from pathlib import Path

from volskel.data.primitives import soup_humanoid
from volskel.io.mesh import load_mesh
from volskel.io.rigs import write_rig
from volskel.model.runtime import Predictor
from volskel.pipeline import predict_skeleton
from volskel.util import Timer


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--weights")
    ap.add_argument("--grid", type=int)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--backend", default="auto")
    ap.add_argument("--no-skin", action="store_true")
    ap.add_argument("--norm", default="none", help="with --grid: the untrained model's normalization (group|none)")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
    weights = args.weights
    if weights is None and args.grid:
        import torch

        from volskel.model.export import export_onnx
        from volskel.model.hourglass import NetConfig, SkeletonNet

        torch.manual_seed(0)
        net = SkeletonNet(NetConfig(grid=args.grid, norm=args.norm)).eval()
        weights = tmp / f"untrained{args.grid}.onnx"
        export_onnx(net, weights, meta={"extraction": {"threshold": 0.9}})
        torch.save({"model": net.state_dict(), "net": net.cfg.to_dict()}, weights.with_suffix(".pt"))  # torch twin
    predictor = Predictor(weights, backend=args.backend)
    src = tmp / "character.obj"
    soup_humanoid().export(src)
    best = {}
    totals = []
    for _ in range(args.repeat):
        timer = Timer()
        t0 = time.perf_counter()
        with timer("load"):
            mesh = load_mesh(src)
        pred = predict_skeleton(mesh, predictor, timer=timer)
        skel = pred.skeleton
        if not args.no_skin:
            from volskel.skin import skin_mesh

            with timer("skinning"):
                skel = skin_mesh(mesh, skel, pred.features)
        with timer("write"):
            write_rig(tmp / "out.glb", skel, mesh.vertices, mesh.faces)
        totals.append(time.perf_counter() - t0)
        for k, v in timer.seconds.items():
            best[k] = min(best.get(k, 1e9), v)
    print(f"mesh: {len(mesh.vertices)} vertices, {len(mesh.faces)} faces; model {predictor.path.name} "
          f"({predictor.backend}, {predictor.grid}³); {len(skel)} joints")
    for k, v in best.items():
        print(f"  {k:<14s} {v:6.3f} s")
    print(f"  {'total (best)':<14s} {min(totals):6.3f} s   (runs: {' '.join(f'{t:.2f}' for t in totals)})")


if __name__ == "__main__":
    main()
