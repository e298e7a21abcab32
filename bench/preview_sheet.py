"""Previews of validation characters beside their references: each model's rig (blue) over the
artist's (green), front and side, one row per character and a pair of columns per model. The
picture to look at before and after a change: a bone through the air or a leg hung from the
other leg shows here at a glance and hides in a mean.

    python bench/preview_sheet.py data/zeroad:val data/stk:val:4 data/humans:val_posed:4 --out sheet.png
    python bench/preview_sheet.py data/zeroad:val_posed --weights shipped --weights new.onnx --out before_after.png

A set is PATH:SPLIT[:FIRST] (FIRST: only the split's first characters) or PATH:SPLIT:NAME,NAME
(those characters of the split). Each cell's title holds
the model, its joint count (the artist's in brackets), CD-J2J and IoU in %. The features are
computed once per character and grid; each model's network and extraction run on them at the
default granularity.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from volskel.eval.metrics import score_rig  # noqa: E402
from volskel.io.dataset import RigDataset  # noqa: E402
from volskel.model.runtime import Predictor  # noqa: E402
from volskel.pipeline import analyse, run_network_and_extract  # noqa: E402
from volskel.util import atomic_path  # noqa: E402
from volskel.viz import VIEW_AXES, _draw_mesh, _draw_skeleton, _pyplot, frame_view  # noqa: E402


def draw(ax, vertices: np.ndarray, faces: np.ndarray, pred, ref, view: str, title: str) -> None:
    """One view of the mesh with the reference (green) and the prediction (blue); the frame
    holds the mesh and every joint, so a joint in the air shows."""
    a, b = VIEW_AXES[view]
    _draw_mesh(ax, vertices[:, [a, b]], faces, max_faces=20_000)
    _draw_skeleton(ax, ref.positions[:, [a, b]], ref.parents, "tab:green", 6)
    _draw_skeleton(ax, pred.positions[:, [a, b]], pred.parents, "tab:blue", 5)
    frame_view(ax, view, vertices[:, [a, b]], pred.positions[:, [a, b]], ref.positions[:, [a, b]], pad=0.02)
    ax.set_title(title, fontsize=6)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sets", nargs="+", help="PATH:SPLIT[:FIRST or NAME,NAME]")
    ap.add_argument("--weights", action="append", help="a model (.onnx/.pt, or 'shipped'); repeat to compare")
    ap.add_argument("--dpi", type=int, default=100)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    names = args.weights or ["shipped"]
    models = [Predictor(None if w == "shipped" else w) for w in names]
    rows = []
    for spec in args.sets:
        path, split, *pick = spec.split(":")
        data = RigDataset(path)
        ids = data.ids(split)
        if pick and not pick[0].isdigit():
            ids = [mid for mid in pick[0].split(",") if mid in ids]
        elif pick:
            ids = ids[: int(pick[0])]
        rows += [(data, mid) for mid in ids]
    if not rows:
        raise SystemExit("no characters in " + ", ".join(args.sets))
    plt = _pyplot()
    cols = 2 * len(models)
    fig, axes = plt.subplots(len(rows), cols, figsize=(cols * 1.8, len(rows) * 2.0), constrained_layout=True,
                             squeeze=False)
    for r, (data, mid) in enumerate(rows):
        mesh, ref = data.load(mid)
        v, f = np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces)
        analysed = {}
        for k, (name, model) in enumerate(zip(names, models)):
            if model.grid not in analysed:
                analysed[model.grid] = analyse(mesh, model.grid)
            feats, plane = analysed[model.grid]
            pred = run_network_and_extract(feats, plane, model).skeleton
            s = score_rig(pred, ref, v, f)
            label = f"{mid}\n{Path(name).stem}: {len(pred)} ({len(ref)}), CD {100 * s.cd_j2j:.1f}, IoU {100 * s.iou:.0f}"
            for c, view in enumerate(("front", "side")):
                draw(axes[r, 2 * k + c], v, f, pred, ref, view, label if c == 0 else view)
        print(mid, flush=True)
    with atomic_path(Path(args.out)) as tmp:
        fig.savefig(tmp, dpi=args.dpi, format="png")
    print(f"wrote {args.out}: {len(rows)} characters, {len(models)} model(s)")


if __name__ == "__main__":
    main()
