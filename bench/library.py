"""Rigging a library on Ray against the local process pool, on this machine's cores.

    python bench/library.py [--meshes 40]

Prints, on the same ``--meshes`` distinct small humanoids (the bundled example turned, scaled
and moved): the wall time and meshes per second of ``volskel predict DIR`` (the local pool) with
1 and 2 processes and of ``--engine ray`` with 1 and 2 workers (a local cluster started by the
run: its start-up is printed apart); the engine's overhead per mesh (wall time per mesh after
start-up, less the workers' own seconds per mesh from the record, divided by the workers); Ray's
cost of 10,000 trivial tasks and 10,000 actor calls; the record's write cost (a 1,000-row part, a
10,000-row table); and from these what 1,000,000 meshes cost on N nodes.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def meshes(folder: Path, n: int) -> None:
    import numpy as np
    import trimesh

    from volskel.data.primitives import soup_humanoid

    rng = np.random.default_rng(0)
    base = soup_humanoid()
    for i in range(n):
        m = base.copy()
        m.apply_transform(trimesh.transformations.rotation_matrix(rng.uniform(-0.3, 0.3), [0, 1, 0]))
        m.apply_scale(rng.uniform(0.5, 2.0))
        m.export(folder / f"hero_{i:03d}.obj")


def timed(*args) -> tuple[float, str]:
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "volskel", *map(str, args)], capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"failed: {' '.join(map(str, args))}\n{r.stderr[-2000:]}")
    return time.perf_counter() - t0, r.stdout


def ray_costs() -> dict:
    import logging

    import ray

    t0 = time.perf_counter()
    ray.init(num_cpus=2, include_dashboard=False, logging_level=logging.ERROR, log_to_driver=False)
    start = time.perf_counter() - t0

    @ray.remote
    def noop(i):
        return i

    @ray.remote
    class Echo:
        def call(self, i):
            return i

    ray.get([noop.remote(i) for i in range(100)])  # workers warm
    t0 = time.perf_counter()
    ray.get([noop.remote(i) for i in range(10_000)])
    tasks = (time.perf_counter() - t0) / 10_000
    actors = [Echo.remote() for _ in range(2)]
    ray.get([a.call.remote(0) for a in actors])
    t0 = time.perf_counter()
    ray.get([actors[i % 2].call.remote(i) for i in range(10_000)])
    calls = (time.perf_counter() - t0) / 10_000
    ray.shutdown()
    return {"start": start, "task": tasks, "call": calls}


def record_costs(folder: Path) -> dict:
    from volskel.library.records import Record, consolidate, write_part
    from volskel.library.sources import filesystem

    fs, root = filesystem(str(folder))
    rows = [Record(f"m/{i:06d}", f"s3://bucket/m/{i:06d}.obj", "ok", [f"m/{i:06d}.glb"], 35,
                   stages={"network": 0.3}) for i in range(10_000)]
    t0 = time.perf_counter()
    for k in range(0, 10_000, 1000):
        write_part(fs, root, rows[k:k + 1000])
    part = (time.perf_counter() - t0) / 10
    t0 = time.perf_counter()
    consolidate(fs, root)
    return {"part": part, "table": time.perf_counter() - t0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--meshes", type=int, default=40)
    args = ap.parse_args()
    import pyarrow.parquet as pq

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "src").mkdir()
        meshes(tmp / "src", args.meshes)
        n = args.meshes
        print(f"{n} meshes; wall time, meshes/s, s/mesh")
        pool = {}
        for jobs in (1, 2):
            wall, _ = timed("predict", tmp / "src", "-o", tmp / f"pool{jobs}", "--jobs", jobs)
            pool[jobs] = wall
            print(f"  local pool, {jobs} process(es): {wall:6.1f} s  {n / wall:5.2f}/s  {wall / n:5.2f}")
        costs = ray_costs()
        for jobs in (1, 2):
            wall, _ = timed("predict", tmp / "src", "-o", tmp / f"ray{jobs}", "--engine", "ray", "--jobs", jobs)
            rows = pq.read_table(tmp / f"ray{jobs}" / "results.parquet").to_pylist()
            work = sum(r["seconds"] for r in rows)
            steady = (wall - costs["start"]) / n
            overhead = steady - work / n / jobs
            print(f"  Ray, {jobs} worker(s):          {wall:6.1f} s  {n / wall:5.2f}/s  {wall / n:5.2f}  "
                  f"(after start-up {steady:.2f} s/mesh; in the workers {work / n:.2f} s/mesh; "
                  f"engine overhead {1000 * overhead:.0f} ms/mesh, {100 * overhead / (pool[jobs] / n):.0f}% "
                  f"of the pool's time per mesh)")
        print(f"  Ray start-up (a local cluster): {costs['start']:.1f} s; a trivial task {1e6 * costs['task']:.0f} µs, "
              f"an actor call {1e6 * costs['call']:.0f} µs (10,000 of each)")
        rec = record_costs(tmp / "record")
        print(f"  record: a 1,000-row part {1000 * rec['part']:.0f} ms; merging 10,000 rows into results.parquet "
              f"{rec['table']:.2f} s")
        per_mesh = pool[2] / n * 2  # core-seconds a mesh, from the 2-process pool
        for nodes in (1, 10, 100):
            cores = 16 * nodes
            hours = 1_000_000 * per_mesh / cores / 3600
            print(f"  1,000,000 meshes on {nodes:3d} node(s) of 16 cores: {hours:7.1f} h "
                  f"(driver: {1_000_000 * costs['call'] / 3600:.2f} h of actor calls, "
                  f"{1_000_000 / 1000 * rec['part'] / 3600:.3f} h of record parts)")


if __name__ == "__main__":
    main()
