"""Time each feature channel for a ~21k-vertex / 42k-face, 18-component character at 88³.

    python bench/features.py [--grid 88] [--repeat 3]

Prints the best-of-N seconds per stage, the total, and the process's peak resident memory.
"""

import argparse
import resource
import time

from volskel.data.primitives import soup_humanoid
from volskel.features import compute_features
from volskel.io.mesh import validated_mesh


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--grid", type=int, default=88)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    raw = soup_humanoid()
    mesh = validated_mesh(raw.vertices, raw.faces)
    print(f"mesh: {len(mesh.vertices)} vertices, {len(mesh.faces)} faces, {len(raw.split(only_watertight=False))} components; grid {args.grid}³")
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    best, totals = {}, []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        f = compute_features(mesh, grid=args.grid)
        totals.append(time.perf_counter() - t0)
        for k, v in f.seconds.items():
            best[k] = min(best.get(k, 1e9), v)
    for k, v in best.items():
        print(f"  {k:<24s} {v:6.3f} s")
    print(f"  {'total (best run)':<24s} {min(totals):6.3f} s   (runs: {' '.join(f'{t:.2f}' for t in totals)})")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(f"  peak RSS {rss / 1024:.0f} MB (process; {(rss - rss0) / 1024:.0f} MB above the state before the first run)")
    print(f"  surface voxels {int(f.surface.sum())}, samples {len(f.samples.points)} "
          f"({len(f.samples.points) / f.surface.sum():.1f} per surface voxel)")


if __name__ == "__main__":
    main()
