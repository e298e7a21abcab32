"""A picture of detail-stage samples: the same cube of a body (a hand, a foot, the head) at each of
its rigs' levels, the mask seen through (grey) with the joint targets (front view, max over depth).

    python bench/cube_sheet.py data/shards/detail-humans-val docs/img/detail_cubes.png [--cubes 6]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from volskel.data.shards import ShardReader  # noqa: E402
from volskel.paths import resolve  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("shards")
    ap.add_argument("out")
    ap.add_argument("--cubes", type=int, default=6, help="cubes shown (rows)")
    args = ap.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    r = ShardReader(resolve(args.shards))
    by_cube: dict[str, list[int]] = {}
    for i, s in enumerate(r.samples):  # the rigs of one mesh share a cube's features
        by_cube.setdefault(s["features_key"] + s["shard"], []).append(i)
    rows = [v for v in by_cube.values() if len(v) > 1][: args.cubes]
    cols = max(len(v) for v in rows)
    fig, ax = plt.subplots(len(rows), cols, figsize=(2.0 * cols, 2.0 * len(rows)), squeeze=False)
    for row, members in enumerate(rows):
        for col in range(cols):
            a = ax[row, col]
            a.axis("off")
            if col >= len(members):
                continue
            s = r.read(members[col])
            a.imshow(s["mask"].any(axis=2).T, origin="lower", cmap="gray", vmax=2.5)
            a.imshow(np.ma.masked_less(s["joints"].max(axis=2).T, 0.05), origin="lower", cmap="autumn", alpha=0.9)
            a.set_title(f"{s['id'].split('_')[-1] if 'human' in s['id'] else s['id'][:12]} "
                        f"g {s['granularity']:.3f}, {len(s['positions'])} j", fontsize=7)
    plt.tight_layout()
    plt.savefig(args.out, dpi=80)
    print(f"wrote {args.out}: {len(rows)} cubes")


if __name__ == "__main__":
    main()
