"""A picture sheet of a dataset: random samples with their rigs, at rest and in their posed copy.

    python bench/dataset_sheet.py data/humans --split val --count 24 --out docs/img/humans_sheet.png
    python bench/dataset_sheet.py data/zeroad --split test --count 12 --out docs/img/zeroad_posed.png

Each cell is a front view of the mesh (grey) with the artist's joints and bones (blue), the rest
pose on the left and its ``<id>_posed0`` copy (``volskel data pose``) on the right when there is one.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from volskel.io.dataset import RigDataset  # noqa: E402
from volskel.util import atomic_path  # noqa: E402
from volskel.viz import _draw_mesh, _draw_skeleton, _pyplot  # noqa: E402


def _cell(ax, data: RigDataset, model_id: str, title: str) -> None:
    """Draw ``model_id`` into ``ax``; ``title`` may hold ``{joints}``."""
    mesh, skel = data.load(model_id)
    v = np.asarray(mesh.vertices)
    _draw_mesh(ax, v[:, :2], np.asarray(mesh.faces), max_faces=20_000)
    _draw_skeleton(ax, skel.positions[:, :2], skel.parents, "tab:blue", 5)
    lo, hi = v[:, :2].min(0), v[:, :2].max(0)
    pad = 0.04 * (hi - lo).max()
    c, half = (lo + hi) / 2, (hi - lo).max() / 2 + pad
    ax.set_xlim(c[0] - half, c[0] + half)
    ax.set_ylim(c[1] - half, c[1] + half)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(title.format(joints=len(skel)), fontsize=6)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("data")
    ap.add_argument("--split", default="val")
    ap.add_argument("--count", type=int, default=24)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--columns", type=int, default=4, help="samples per row (each sample takes two cells)")
    ap.add_argument("--dpi", type=int, default=110)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    data = RigDataset(args.data)
    ids = [i for i in data.ids(args.split) if "_posed" not in i]
    pick = sorted(np.random.default_rng(args.seed).choice(ids, min(args.count, len(ids)), replace=False))
    rows = -(-len(pick) // args.columns)
    plt = _pyplot()
    fig, axes = plt.subplots(rows, 2 * args.columns, figsize=(2 * args.columns * 1.6, rows * 1.9), constrained_layout=True)
    axes = np.atleast_2d(axes)
    for ax in axes.ravel():
        ax.axis("off")
    for k, mid in enumerate(pick):
        r, c = divmod(k, args.columns)
        m = data.meta.get(mid, {})
        label = mid.replace("human_0_", "") + (f" g={m['granularity']:.3f}" if "granularity" in m else "")
        axes[r, 2 * c].axis("on")
        _cell(axes[r, 2 * c], data, mid, label + "\n{joints} joints, rest")
        posed = f"{mid}_posed0"
        if data.mesh_path(posed).is_file() and data.rig_path(posed).is_file():
            pm = data.meta.get(posed, {}).get("pose", {})
            what = pm.get("legs", pm.get("kind", "posed"))
            arms = pm.get("arms", {})
            axes[r, 2 * c + 1].axis("on")
            _cell(axes[r, 2 * c + 1], data, posed, f"posed: {what}" + (f", arms {'/'.join(arms.values())}" if arms else ""))
    with atomic_path(Path(args.out)) as tmp:
        fig.savefig(tmp, dpi=args.dpi, format="png")
    print(f"wrote {args.out}: {len(pick)} samples of {args.data} {args.split}")


if __name__ == "__main__":
    main()
