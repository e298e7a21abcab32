"""Does a checkpoint hear g? The sum of its joint map over the mask at a sweep of granularity
values, on every 7th of the first 40 samples of validation shards: no features, no extraction,
seconds per sample, so it can watch a run while it trains.

    python bench/joint_mass.py CHECKPOINT.pt [SHARD_DIR ...]
"""

import sys

import torch

from volskel.model.hourglass import NetConfig, SkeletonNet
from volskel.train.data import ShardDataset

SWEEP = (0.005, 0.01, 0.02, 0.04, 0.08)


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    torch.set_num_threads(1)  # beside a training run
    state = torch.load(sys.argv[1], map_location="cpu", weights_only=False)
    net = SkeletonNet(NetConfig(**state["net"])).eval()
    net.load_state_dict(state["model"])
    print("shard sample own-g " + " ".join(f"{g:>7}" for g in SWEEP) + "  fall")
    for root in sys.argv[2:] or ["data/shards/zeroad-48-val", "data/shards/synth-48-val"]:
        ds = ShardDataset([root], None)
        for i in range(0, min(len(ds), 40), 7):
            b = ds[i]
            mass = [float((net.predict(b["x"][None], torch.tensor([g]))[0] * b["mask"][None]).sum()) for g in SWEEP]
            print(f"{root.rstrip('/').split('/')[-1]} {i} {float(b['g']):.3f} " + " ".join(f"{m:7.1f}" for m in mass)
                  + f"  {1 - mass[-1] / mass[0]:.0%}", flush=True)


if __name__ == "__main__":
    main()
