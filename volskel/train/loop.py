"""The training loop: ``volskel train CONFIG [--resume]``.

Adam with warmup + cosine decay; bf16 autocast and channels_last_3d on CPU, AMP on CUDA;
DistributedDataParallel + DistributedSampler under torchrun. Checkpoints (atomic) every few
minutes and at the end; ``--resume`` continues exactly (model, optimizer, step, data order);
``best.pt`` keeps the weights with the lowest validation loss; ``log.csv`` has one row per
logged step with the loss of every module.
"""

from __future__ import annotations

import csv
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np
import torch
import torch.distributed as dist
from torch.nn.parallel import DistributedDataParallel
from torch.utils.data import DataLoader, DistributedSampler

from ..errors import InputError
from ..model.checkpoint import load_state, save_checkpoint
from ..model.hourglass import NetConfig, SkeletonNet, masked_bce, parameter_count
from ..paths import HOME_VARIABLE
from ..util import progress
from .config import TrainConfig
from .data import ShardDataset


class ResumableSampler(DistributedSampler):
    """DistributedSampler that can start an epoch part-way (after ``skip`` of its indices)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.skip = 0

    def __iter__(self):
        it = list(super().__iter__())
        return iter(it[self.skip:])

    def __len__(self):
        return super().__len__() - self.skip


def _autocast(device: torch.device, amp: str):
    if amp == "off":
        return torch.autocast(device.type, enabled=False)
    if device.type == "cpu":
        # bf16 pays only where the CPU multiplies it in hardware: with AMX-BF16 a 48³ step is 3-5×
        # faster than fp32, with AVX512-BF16 1.4-1.8× (a 2-core AMD EPYC, batch 2: 48³ 1.44 against
        # 2.60 s, 64³ 3.80 against 6.08 s; 1.4× at both in a sitting where the VM ran at half
        # speed, steps interleaved); on an AVX2-only CPU (an AMD EPYC) over 5× slower
        from ..model.runtime import cpu_has_bf16

        return torch.autocast("cpu", dtype=torch.bfloat16, enabled=amp == "bf16" or cpu_has_bf16())
    dtype = torch.bfloat16 if torch.cuda.is_bf16_supported() else torch.float16
    return torch.autocast("cuda", dtype=dtype)


def lr_at(step: int, cfg: TrainConfig) -> float:
    if step < cfg.warmup_steps:
        return cfg.lr * (step + 1) / cfg.warmup_steps
    t = (step - cfg.warmup_steps) / max(1, cfg.steps - cfg.warmup_steps)
    return cfg.lr * (cfg.lr_min_fraction + (1 - cfg.lr_min_fraction) * 0.5 * (1 + math.cos(math.pi * min(t, 1.0))))


def optimizer_step(model, forward, opt, batch: tuple, device: torch.device, amp: str) -> tuple:
    """One training step on ``batch`` = (x, g, mask, joints, bones) tensors: forward (through
    ``forward``, the model or its compiled / distributed wrapper), masked BCE, backward, gradient
    clipping, Adam. Returns (loss, per-module losses)."""
    x, g, m, j, bo = batch
    with _autocast(device, amp):
        outs = forward(x, g)
    loss, per = masked_bce(outs, j, bo, m)
    opt.zero_grad(set_to_none=True)
    loss.backward()
    torch.nn.utils.clip_grad_norm_(model.parameters(), 5.0)
    opt.step()
    return loss, per


@torch.no_grad()
def pull_toward(model, anchor: dict, rate: float) -> None:
    """Move every parameter of ``model`` named in ``anchor`` (name -> tensor) ``rate`` of the way to it."""
    for name, p in model.named_parameters():
        if name in anchor:
            p.lerp_(anchor[name], rate)


class Trainer:
    def __init__(self, cfg: TrainConfig, resume: bool = False, device: str | None = None, quiet: bool = False):
        self.cfg = cfg
        self.distributed = int(os.environ.get("WORLD_SIZE", "1")) > 1
        if self.distributed and not dist.is_initialized():
            dist.init_process_group("nccl" if torch.cuda.is_available() and device != "cpu" else "gloo")
        self.rank = dist.get_rank() if self.distributed else 0
        self.world = dist.get_world_size() if self.distributed else 1
        if device is None:
            device = "cuda" if torch.cuda.is_available() else "cpu"
        if device == "cuda" and self.distributed:
            torch.cuda.set_device(int(os.environ.get("LOCAL_RANK", 0)))
        self.device = torch.device(device if device != "cuda" else f"cuda:{torch.cuda.current_device()}")
        self.quiet = quiet or self.rank != 0
        self.out = Path(cfg.out)
        self.out.mkdir(parents=True, exist_ok=True)
        torch.manual_seed(cfg.seed)
        np.random.seed(cfg.seed)
        self.train_set = ShardDataset(cfg.train, cfg.channels, cfg.repeat)
        self.val_set = ShardDataset(cfg.val, cfg.channels)
        if self.train_set.grid != cfg.net.grid:
            raise ValueError(f"shards are {self.train_set.grid}³ but the model is {cfg.net.grid}³")
        net_cfg = NetConfig(**(cfg.net.to_dict() | {"in_channels": len(cfg.channels) if cfg.channels else 5}))
        self.net_cfg = net_cfg
        self.model = SkeletonNet(net_cfg).to(self.device)
        if cfg.channels_last:
            self.model = self.model.to(memory_format=torch.channels_last_3d)
        self.opt = torch.optim.Adam(self.model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
        self.step, self.epoch, self.pos, self.best_val = 0, 0, 0, float("inf")
        self.ckpt = self.out / "checkpoint.pt"
        if resume and self.ckpt.is_file():
            state = torch.load(self.ckpt, map_location=self.device, weights_only=False)
            self.model.load_state_dict(state["model"])
            self.opt.load_state_dict(state["optimizer"])
            self.step, self.epoch, self.pos, self.best_val = state["step"], state["epoch"], state["pos"], state["best_val"]
            torch.set_rng_state(state["torch_rng"])
        elif cfg.init:
            self._init_from(cfg.init)
        if cfg.anchor > 0 and not cfg.init:
            raise InputError(f"{cfg.name}: [train] anchor pulls toward init's weights, and there is no init")
        self.anchor = None  # the weights as init gave them (kept in the checkpoint: a resume needs them)
        if cfg.anchor > 0:
            self.anchor = state.get("anchor") if resume and self.ckpt.is_file() else \
                {k: p.detach().clone() for k, p in self.model.named_parameters()}
            if self.anchor is None:
                raise InputError(f"{self.ckpt} was written without an anchor: resume it with anchor = 0")
        self.forward_model = self.model
        if cfg.compile:
            self.forward_model = torch.compile(self.model)
        if self.distributed:
            self.forward_model = DistributedDataParallel(self.forward_model)

    def _init_from(self, path: str) -> None:
        """Start from another run's weights (fine-tuning): the model only, not its optimizer or step."""
        if not Path(path).is_file():
            raise InputError(f"no such model to start from: {path} ([train] init; data/ and runs/ paths "
                             f"are under ${HOME_VARIABLE} when it is set)")
        state = load_state(path, self.device)
        net = state.get("net")
        theirs = NetConfig(**net).to_dict() if isinstance(net, dict) else None
        ours = self.net_cfg.to_dict()
        key = "granularity_encoding"
        # the net is fully convolutional, so its weights fit any grid: a 48³ model can start a 64³ run;
        # a shorter stack starts from the other's first modules (each reads the stem and the maps before it)
        free = {key: None, "grid": None, "modules": None}
        if theirs is None or theirs | free != ours | free or ours["modules"] > theirs["modules"]:
            raise ValueError(f"{path} is a {net} network, this config trains {ours}")
        kept = {k: v for k, v in state["model"].items()
                if not k.startswith("hourglasses.") or int(k.split(".")[1]) < ours["modules"]}
        self.model.load_state_dict(kept)
        if theirs[key] != ours[key]:
            # a new encoding of g: its bottleneck weights start at zero, so training starts from the
            # other model as it is at g = 0 (its raw-g offsets were ~0.02 x weights: negligible)
            with torch.no_grad():
                for hg in self.model.hourglasses:
                    hg.bottleneck[0].weight[:, -hg.g_ch:] = 0.0

    # ------------------------------------------------------------------ pieces
    def _batch_to(self, batch):
        x = batch["x"].to(self.device, non_blocking=True)
        if self.cfg.channels_last:
            x = x.contiguous(memory_format=torch.channels_last_3d)
        return x, batch["g"].to(self.device), batch["mask"].to(self.device), batch["joints"].to(self.device), \
            batch["bones"].to(self.device)

    def _loader(self):
        sampler = ResumableSampler(self.train_set, num_replicas=self.world, rank=self.rank, shuffle=True,
                                   seed=self.cfg.seed, drop_last=True)
        sampler.set_epoch(self.epoch)
        sampler.skip = self.pos * self.cfg.batch_size
        return DataLoader(self.train_set, batch_size=self.cfg.batch_size, sampler=sampler,
                          num_workers=self.cfg.workers, persistent_workers=False, drop_last=True,
                          pin_memory=self.device.type == "cuda")

    @torch.no_grad()
    def validate(self) -> tuple[float, list[float]]:
        """Mean validation loss (and per module) over the first ``val_limit`` samples, in batches of
        the training batch size (at least 2: see ``SkeletonNet.inference_forward``)."""
        self.model.eval()
        n = min(len(self.val_set), self.cfg.val_limit)
        size = max(2, self.cfg.batch_size)
        totals, per = 0.0, None
        for start in range(0, n, size):
            items = [self.val_set[i] for i in range(start, min(start + size, n))]
            x, g, m, j, bo = self._batch_to({k: torch.stack([it[k] for it in items]) for k in items[0]})
            with _autocast(self.device, self.cfg.amp):
                outs = self.model.inference_forward(x, g)
            loss, p = masked_bce(outs, j, bo, m)  # the batch's mean: weighted by its size
            totals += float(loss) * len(items)
            p = [v * len(items) for v in p]
            per = p if per is None else [a + c for a, c in zip(per, p)]
        self.model.train()
        return totals / max(n, 1), [v / max(n, 1) for v in (per or [])]

    def checkpoint(self) -> None:
        if self.rank:
            return
        save_checkpoint(self.ckpt, model=self.model.state_dict(), optimizer=self.opt.state_dict(), step=self.step,
                        epoch=self.epoch, pos=self.pos, best_val=self.best_val, torch_rng=torch.get_rng_state(),
                        net=self.net_cfg.to_dict(), config=self.cfg.name, anchor=self.anchor)

    def save_best(self, val: float) -> None:
        if self.rank:
            return
        save_checkpoint(self.out / "best.pt", model=self.model.state_dict(), net=self.net_cfg.to_dict(),
                        step=self.step, val_loss=val, config=self.cfg.name, channels=self.cfg.channels)

    def _log(self, row: dict) -> None:
        if self.rank:
            return
        path = self.out / "log.csv"
        new = not path.exists()
        M = self.net_cfg.modules
        fields = ["step", "epoch", "time", "lr", "loss"] + [f"loss_m{i + 1}" for i in range(M)] + \
            ["val_loss"] + [f"val_m{i + 1}" for i in range(M)] + self._metric_fields()
        with open(path, "a", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=fields, restval="")
            if new:
                w.writeheader()
            w.writerow(row)

    def _metric_fields(self) -> list[str]:
        if self.cfg.val_metrics_limit <= 0:
            return []
        return [f"{Path(f).name}_{m}" for f in self.cfg.val for m in ("cd_j2j", "mr_ref", "iou", "bad_bones", "joints")]

    def validate_skeletons(self) -> dict:
        """Per val folder: the extracted skeletons' CD-J2J, MR-ref, IoU, bad bones and joints
        (see :mod:`volskel.train.validate`), as log columns; also printed."""
        from .validate import skeleton_scores

        if self.cfg.val_metrics_limit <= 0:
            return {}
        self.model.eval()
        row, lines = {}, []
        for folder in self.cfg.val:
            tag = Path(folder).name
            sc = skeleton_scores(self.model, folder, self.cfg.val_metrics_limit, self.device, self.cfg.channels,
                                 lambda: _autocast(self.device, self.cfg.amp))
            row |= {f"{tag}_{k}": round(v, 3) for k, v in sc.items() if k != "n"}
            if sc:
                lines.append(f"{tag}: CD-J2J {sc['cd_j2j']:.2f}%, MR-ref {sc['mr_ref']:.1f}%, IoU {sc['iou']:.1f}%, "
                             f"bad bones {sc['bad_bones']:.1f}%, {sc['joints']:.1f} joints ({sc['n']} characters)")
        self.model.train()
        if lines and not self.quiet:
            from tqdm.auto import tqdm  # writes above the progress bar

            tqdm.write(f"step {self.step}: " + "; ".join(lines), file=sys.stderr)
        return row

    # ------------------------------------------------------------------ loop
    def train(self, max_steps: int | None = None, checkpoint_at: set | None = None) -> list[float]:
        """Run until ``cfg.steps`` (or ``max_steps`` more steps); returns the loss of each step run."""
        cfg = self.cfg
        end = cfg.steps if max_steps is None else min(cfg.steps, self.step + max_steps)
        if self.rank == 0:
            (self.out / "config.json").write_text(json.dumps({"name": cfg.name, "net": self.net_cfg.to_dict(),
                                                              "params": parameter_count(self.model),
                                                              "train": cfg.train, "val": cfg.val}, indent=1))
        losses = []
        bar = progress(total=cfg.steps, initial=self.step, desc=cfg.name, unit="step", disable=self.quiet or None)
        self.model.train()
        try:
            self._run(end, bar, losses, checkpoint_at)
        except KeyboardInterrupt:  # Ctrl-C keeps the work: checkpoint, then stop
            self.checkpoint()
            raise
        bar.close()
        self.checkpoint()
        if self.distributed:
            dist.barrier()
        return losses

    def _run(self, end: int, bar, losses: list, checkpoint_at) -> None:
        cfg = self.cfg
        last_ckpt = time.monotonic()
        t_log, n_log = time.monotonic(), 0
        while self.step < end:
            for batch in self._loader():
                if self.step >= end:
                    break
                lr = lr_at(self.step, cfg)
                for group in self.opt.param_groups:
                    group["lr"] = lr
                loss, per = optimizer_step(self.model, self.forward_model, self.opt, self._batch_to(batch),
                                           self.device, cfg.amp)
                if self.anchor is not None:
                    pull_toward(self.model, self.anchor, lr * cfg.anchor)
                self.step += 1
                self.pos += 1
                losses.append(float(loss.detach()))
                n_log += cfg.batch_size * self.world
                bar.update(1)
                rate = n_log / max(time.monotonic() - t_log, 1e-9)
                bar.set_postfix(loss=f"{losses[-1]:.4f}", samples_s=f"{rate:.2f}")
                row = {"step": self.step, "epoch": self.epoch, "time": round(time.time(), 1), "lr": lr,
                       "loss": losses[-1]} | {f"loss_m{i + 1}": v for i, v in enumerate(per)}
                if self.step % cfg.val_every == 0 or self.step == cfg.steps:
                    val, vper = self.validate() if self.rank == 0 else (float("nan"), [])
                    row |= {"val_loss": val} | {f"val_m{i + 1}": v for i, v in enumerate(vper)}
                    if self.rank == 0:
                        row |= self.validate_skeletons()
                    if val < self.best_val:
                        self.best_val = val
                        self.save_best(val)
                    t_log, n_log = time.monotonic(), 0
                if self.step % 10 == 0 or "val_loss" in row:
                    self._log(row)
                if (checkpoint_at and self.step in checkpoint_at) or \
                        time.monotonic() - last_ckpt > cfg.checkpoint_minutes * 60:
                    self.checkpoint()
                    last_ckpt = time.monotonic()
            else:
                self.epoch += 1
                self.pos = 0
