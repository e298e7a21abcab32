"""One character rigged at three granularities, side by side (the README's picture).

    python bench/granularity_picture.py MESH OUT.png [--g 0.01 0.03 0.08] [--weights W]

Features and symmetry are computed once; the network and the extraction run once per value.
"""

import argparse

import numpy as np

from volskel.io.mesh import load_mesh
from volskel.model.runtime import Predictor
from volskel.pipeline import analyse, run_network_and_extract
from volskel.viz import _draw_mesh, _draw_skeleton, _pyplot


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("mesh")
    ap.add_argument("out")
    ap.add_argument("--g", type=float, nargs="+", default=[0.01, 0.03, 0.08])
    ap.add_argument("--weights")
    args = ap.parse_args()
    predictor = Predictor(args.weights)
    mesh = load_mesh(args.mesh)
    feats, plane = analyse(mesh, predictor.grid)
    v = feats.normalization.to_canonical(np.asarray(mesh.vertices, dtype=np.float64))  # +y up, +z front
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(args.g), figsize=(4 * len(args.g), 4.6), constrained_layout=True)
    for ax, g in zip(np.atleast_1d(axes), args.g):
        skel = run_network_and_extract(feats, plane, predictor, g).canonical
        _draw_mesh(ax, v[:, [0, 1]], np.asarray(mesh.faces))
        _draw_skeleton(ax, skel.positions[:, [0, 1]], skel.parents, "tab:blue", 18, None)
        ax.set_title(f"granularity {g}: {len(skel)} joints")
        ax.set_aspect("equal")
        ax.axis("off")
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
