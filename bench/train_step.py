"""What a training step costs on this machine, as samples per hour.

    python bench/train_step.py [--grids 48 64 88] [--batch 2] [--steps 6] [--threads N] [--shards DIR ...]
                               [--layouts channels_last contiguous] [--compile]

For each grid: the raw step (the loop's own ``optimizer_step``: forward, masked BCE, backward,
clipping, Adam) on one batch held in memory,
the same with validation-free ``Trainer`` steps that read their batches from shards (data
loading and batching included), and their ratio. The shipped model's architecture
(``volskel/weights/model.json``) at each grid, in the precision ``volskel train`` would use here
(``amp = "auto"``). A grid is timed through the
trainer only where a shard folder of that grid is given (in the first layout), and the raw step
in each memory layout (``--layouts``; ``--compile``: also under torch.compile). Prints one row
per grid and variant.
"""

import argparse
import csv
import statistics
import sys
import tempfile
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from volskel.model.hourglass import NetConfig, SkeletonNet  # noqa: E402
from volskel.model.runtime import model_meta  # noqa: E402
from volskel.train.config import TrainConfig  # noqa: E402
from volskel.train.data import ShardDataset  # noqa: E402
from volskel.train.loop import Trainer, optimizer_step  # noqa: E402

NET = {k: v for k, v in model_meta()["net"].items() if k != "grid"}


def raw_step_seconds(grid: int, batch: int, steps: int, layout: str = "channels_last", compile: bool = False) -> float:
    """Median seconds of one optimizer step on a fixed random batch (after two warm-up steps)."""
    fmt = torch.channels_last_3d if layout == "channels_last" else torch.contiguous_format
    net = SkeletonNet(NetConfig(grid=grid, **NET)).to(memory_format=fmt)
    opt = torch.optim.Adam(net.parameters(), lr=1e-4)
    forward = torch.compile(net, dynamic=False) if compile else net  # one grid per graph
    x = torch.randn(batch, 5, grid, grid, grid).contiguous(memory_format=fmt)
    g = torch.full((batch,), 0.02)
    mask = (torch.rand(batch, 1, grid, grid, grid) < 0.3).float()
    joints, bones = torch.rand_like(mask) * 0.1, torch.rand_like(mask) * 0.1
    times = []
    for _ in range(steps + 2):
        t0 = time.perf_counter()
        optimizer_step(net, forward, opt, (x, g, mask, joints, bones), torch.device("cpu"), "auto")
        times.append(time.perf_counter() - t0)
    return statistics.median(times[2:])


def loop_step_seconds(shards: str, grid: int, batch: int, steps: int, layout: str = "channels_last") -> float:
    """Seconds per step of ``Trainer`` in its steady state: from its 10th logged step to its last."""
    with tempfile.TemporaryDirectory() as tmp:
        cfg = TrainConfig(name="bench", out=tmp, train=[shards], val=[shards], net=NetConfig(grid=grid, **NET),
                          batch_size=batch, steps=10 + 10 * steps, warmup_steps=1, val_every=10**9,
                          val_limit=1, val_metrics_limit=0, checkpoint_minutes=10**6,
                          channels_last=layout == "channels_last")
        Trainer(cfg, quiet=True).train()
        t = {int(r["step"]): float(r["time"]) for r in csv.DictReader(open(Path(tmp) / "log.csv"))}
    return (t[cfg.steps] - t[10]) / (cfg.steps - 10)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--grids", type=int, nargs="+", default=[48, 64, 88])
    ap.add_argument("--batch", type=int, default=2)
    ap.add_argument("--steps", type=int, default=6, help="timed raw steps (the trainer runs 10x as many)")
    ap.add_argument("--threads", type=int, default=None, help="torch threads (default: every core)")
    ap.add_argument("--shards", nargs="*", default=[], help="shard folders to time the trainer on")
    ap.add_argument("--layouts", nargs="+", default=["channels_last"], choices=["channels_last", "contiguous"])
    ap.add_argument("--compile", action="store_true", help="also time the raw step under torch.compile")
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    by_grid = {ShardDataset([s]).grid: s for s in args.shards}
    print(f"{torch.get_num_threads()} threads, batch {args.batch}")
    print(f"{'grid':>5} {'variant':>22} {'raw s/step':>11} {'raw samples/h':>14} {'loop s/step':>12} "
          f"{'loop samples/h':>15} {'loop/raw':>9}")
    variants = [(layout, False) for layout in args.layouts] + ([(args.layouts[0], True)] if args.compile else [])
    for grid in args.grids:
        for k, (layout, comp) in enumerate(variants):
            raw = raw_step_seconds(grid, args.batch, args.steps, layout, comp)
            name = layout + (" + compile" if comp else "")
            line = f"{grid:>4}³ {name:>22} {raw:11.2f} {3600 * args.batch / raw:14.0f}"
            if grid in by_grid and k == 0:
                loop = loop_step_seconds(by_grid[grid], grid, args.batch, args.steps, layout)
                line += f" {loop:12.2f} {3600 * args.batch / loop:15.0f} {loop / raw:9.2f}"
            print(line, flush=True)


if __name__ == "__main__":
    main()
