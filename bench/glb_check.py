"""Check skinned GLBs as an engine sees them: do the bones point at their children, and is the
skinned mesh at rest the mesh?

    python bench/glb_check.py OUT/*.glb

Per file: joints, joints with children, those whose local +Y axis is within 1° of a child's
direction, and the largest rest-pose skinning error as a fraction of the mesh size. Then totals.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from volskel.io.gltf import skinned_rest_pose  # noqa: E402


def check(path: Path) -> tuple[int, int, int, float]:
    world, _, parents, v, rest = skinned_rest_pose(path)
    inner = aimed = 0
    for j in range(len(world)):
        kids = np.flatnonzero(parents == j)
        if not len(kids):
            continue
        inner += 1
        d = world[kids, :3, 3] - world[j, :3, 3]
        d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)
        aimed += bool((d @ world[j, :3, 1] >= np.cos(np.radians(1.0))).any())
    return len(world), inner, aimed, float(np.abs(rest - v).max() / np.ptp(v, axis=0).max())


def main() -> None:
    totals = np.zeros(3, int)
    worst = 0.0
    for name in sys.argv[1:]:
        n, inner, aimed, err = check(Path(name))
        totals += (n, inner, aimed)
        worst = max(worst, err)
        print(f"{Path(name).name:40s} joints {n:3d}  with children {inner:3d}  aimed ≤1° {aimed:3d}  rest error {err:.1e}")
    print(f"{'all':40s} joints {totals[0]:3d}  with children {totals[1]:3d}  aimed ≤1° {totals[2]:3d} "
          f"({totals[2] / max(totals[1], 1):.1%})  worst rest error {worst:.1e}")


if __name__ == "__main__":
    main()
