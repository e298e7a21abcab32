"""Joints per mesh piece, the artist's rig against each model's, on some characters of a dataset.

Tells where a model puts fewer joints than another: in the body, or in the separate pieces
(a head, a beard, gear). Each joint counts for the piece of the mesh nearest it; pieces are the
connected components after merging coincident vertices.

    python bench/joints_by_piece.py data/stk gnu,gnu_meditation volskel/weights/model.onnx runs/x.onnx
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from volskel.io.dataset import RigDataset  # noqa: E402
from volskel.paths import resolve  # noqa: E402


def pieces(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V,) piece label of each vertex: the components of the skinning's own adjacency
    (coincident vertices merged), the pieces ``rigid_pieces`` binds whole."""
    from volskel.skin.geodesic import _vertex_adjacency, mesh_pieces

    _, to_unique, edges, unique = _vertex_adjacency(vertices, faces)
    return mesh_pieces(edges, len(unique))[to_unique.indices]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dataset")
    ap.add_argument("names", help="comma-separated model names of the dataset")
    ap.add_argument("weights", nargs="+", help="models (.onnx) to compare")
    ap.add_argument("--granularity", type=float, default=None, help="default: the shipped default")
    ap.add_argument("--top", type=int, default=8, help="the largest pieces listed one by one")
    args = ap.parse_args()
    from scipy.spatial import cKDTree

    from volskel.defaults import DEFAULT_GRANULARITY
    from volskel.model.runtime import Predictor
    from volskel.pipeline import analyse, run_network_and_extract

    data = RigDataset(resolve(args.dataset))
    models = {w: Predictor(w) for w in args.weights}
    g = DEFAULT_GRANULARITY if args.granularity is None else args.granularity
    for name in args.names.split(","):
        mesh, ref = data.load(name)
        label = pieces(np.asarray(mesh.vertices), np.asarray(mesh.faces))
        size = np.bincount(label)
        big = np.argsort(-size)[:args.top]
        nearest = cKDTree(mesh.vertices)

        def per_piece(points):
            c = np.bincount(label[nearest.query(points)[1]], minlength=len(size))
            return c[big].tolist(), int(c.sum() - c[big].sum())

        counts, rest = per_piece(ref.positions)
        print(f"{name}: {len(size)} pieces, the largest {size[big].tolist()} vertices")
        print(f"  {'artist':24s} {len(ref):3d} joints: {counts} + {rest} in the others")
        feats, plane = analyse(mesh, next(iter(models.values())).grid)
        for w, predictor in models.items():
            skel = run_network_and_extract(feats, plane, predictor, g).skeleton
            counts, rest = per_piece(skel.positions)
            print(f"  {Path(w).name:24s} {len(skel):3d} joints: {counts} + {rest} in the others")


if __name__ == "__main__":
    main()
