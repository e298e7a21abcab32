"""Do the two backends give the same rig? torch (bf16) against onnxruntime (fp32) on the validation
characters: joint count, tree, largest joint offset in voxels.

    python bench/backends.py data/zeroad data/synth [--split val] [--limit 10]
"""

import argparse

import numpy as np

from volskel.io.dataset import RigDataset
from volskel.model.runtime import Predictor
from volskel.pipeline import analyse, run_network_and_extract


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("data", nargs="+")
    ap.add_argument("--split", default="val")
    ap.add_argument("--limit", type=int, default=10)
    args = ap.parse_args()
    torch_p, onnx_p = Predictor(backend="torch"), Predictor(backend="onnx")
    rows = []
    for root in args.data:
        data = RigDataset(root)
        for mid in data.ids(args.split)[: args.limit]:
            mesh, _ = data.load(mid)
            feats, plane = analyse(mesh, onnx_p.grid)
            a = run_network_and_extract(feats, plane, torch_p).canonical
            b = run_network_and_extract(feats, plane, onnx_p).canonical
            same_tree = len(a) == len(b) and list(a.parents) == list(b.parents)
            shift = np.abs(a.positions - b.positions).max() / feats.grid.voxel_size if len(a) == len(b) else np.inf
            rows.append((root, mid, len(a), len(b), same_tree, shift))
            print(f"{mid:<36s} joints torch {len(a):3d} onnx {len(b):3d}  same tree {same_tree!s:5s}  "
                  f"max offset {shift:.3f} voxel")
    same = [r for r in rows if r[4]]
    print(f"same tree on {len(same)}/{len(rows)}; max offset where the trees agree: "
          f"{max((r[5] for r in same), default=0):.3f} voxel")


if __name__ == "__main__":
    main()
