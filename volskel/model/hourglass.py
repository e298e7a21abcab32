"""The paper's network: a stack of 3D hourglass modules predicting joint and bone probability maps.

    stem      5³ conv (5 -> 8) + residual block               -> S1, 8 ch, N³
    module    encoder: [res block, stride-2 conv] x 3          N -> N/2 -> N/4 -> N/8, 8 -> 16 -> 24 -> 36 ch
              granularity g (raw or log2(g/0.02)) tiled to 4 ch, concatenated at N/8 (40 ch) -> 1³ conv -> 36 ch
              decoder: [res block, x2 transpose conv] x 3, each level + res block(encoder map)
              heads: res block, conv 8 -> 4 -> 1, sigmoid       joint map, bone map
    stacking  module m > 1 reads concat(S1, joints_{m-1}, bones_{m-1}) (10 ch)
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import torch
from torch import nn


GRANULARITY_ENCODINGS = ("raw", "log")
#: The granularity the 'log' encoding maps to 0: the middle of the control's range (0.005-0.08).
GRANULARITY_CENTRE = 0.02


def encode_granularity(g: torch.Tensor, encoding: str) -> torch.Tensor:
    """(B,) granularity in units of the model's longest side -> (B,) what the bottleneck reads.
    'log' gives each doubling of g the same unit step: raw g spans only 0.005-0.08, so its
    bottleneck weights get gradients ~g and the shipped 'raw' model learned to ignore it."""
    if encoding == "log":
        return torch.log2(g.clamp_min(1e-4) / GRANULARITY_CENTRE)
    return g


@dataclass
class NetConfig:
    """grid: N (divisible by 8); modules: stacked hourglasses; widths: channels at N, N/2, N/4,
    N/8; granularity_channels: copies of g at the bottleneck; norm: 'group' | 'batch' | 'none'
    (on CPU in bf16 'none' trains 3.5x faster than 'group' at 48³; blocks then start as identities);
    in_channels: feature channels (5, or 1 for the SDF-only ablation); use_granularity: False for
    the no-granularity ablation (the bottleneck then gets zeros); granularity_encoding: what the
    bottleneck reads, 'raw' (g itself, about 0.005-0.08: the cpu-48 model of 2026) or 'log'
    (log2(g / 0.02), about -2..2; see ``encode_granularity``)."""

    grid: int = 88
    modules: int = 4
    widths: list = field(default_factory=lambda: [8, 16, 24, 36])
    granularity_channels: int = 4
    norm: str = "group"
    in_channels: int = 5
    use_granularity: bool = True
    granularity_encoding: str = "raw"

    def __post_init__(self):
        if self.granularity_encoding not in GRANULARITY_ENCODINGS:
            raise ValueError(f"granularity_encoding {self.granularity_encoding!r} is not one of {GRANULARITY_ENCODINGS}")

    def to_dict(self) -> dict:
        return asdict(self)


def _norm(kind: str, ch: int) -> nn.Module:
    if kind == "batch":
        return nn.BatchNorm3d(ch)
    if kind == "group":
        return nn.GroupNorm(min(4, ch), ch)
    return nn.Identity()


class ResBlock(nn.Module):
    """Two 3³ convs with normalization, plus the identity (or a 1³ projection)."""

    def __init__(self, cin: int, cout: int, norm: str = "group"):
        super().__init__()
        self.body = nn.Sequential(
            nn.Conv3d(cin, cout, 3, padding=1, bias=False), _norm(norm, cout), nn.ReLU(inplace=True),
            nn.Conv3d(cout, cout, 3, padding=1, bias=False), _norm(norm, cout))
        self.skip = nn.Identity() if cin == cout else nn.Conv3d(cin, cout, 1, bias=False)
        self.act = nn.ReLU(inplace=True)
        if norm == "none":  # without normalization, start each block as the identity (Fixup-style)
            nn.init.zeros_(self.body[3].weight)

    def forward(self, x):
        return self.act(self.body(x) + self.skip(x))


class Head(nn.Module):
    def __init__(self, ch: int, norm: str):
        super().__init__()
        self.net = nn.Sequential(ResBlock(ch, ch, norm), nn.Conv3d(ch, 4, 3, padding=1), nn.ReLU(inplace=True),
                                 nn.Conv3d(4, 1, 1))

    def forward(self, x):
        return self.net(x)  # logits


class Hourglass(nn.Module):
    def __init__(self, cin: int, cfg: NetConfig):
        super().__init__()
        w, nm = cfg.widths, cfg.norm
        self.enc = nn.ModuleList()
        self.down = nn.ModuleList()
        self.skips = nn.ModuleList()
        prev = cin
        for i in range(3):
            self.enc.append(ResBlock(prev, w[i], nm))
            self.skips.append(ResBlock(w[i], w[i], nm))
            self.down.append(nn.Sequential(nn.Conv3d(w[i], w[i + 1], 3, stride=2, padding=1, bias=False),
                                           _norm(nm, w[i + 1]), nn.ReLU(inplace=True)))
            prev = w[i + 1]
        self.g_ch = cfg.granularity_channels
        # a 1³ conv injects g; the first decoder block mixes it spatially
        self.bottleneck = nn.Sequential(nn.Conv3d(w[3] + self.g_ch, w[3], 1, bias=False), _norm(nm, w[3]),
                                        nn.ReLU(inplace=True))
        self.dec = nn.ModuleList()
        self.up = nn.ModuleList()
        for i in reversed(range(3)):
            self.dec.append(ResBlock(w[i + 1], w[i + 1], nm))
            self.up.append(nn.Sequential(nn.ConvTranspose3d(w[i + 1], w[i], 2, stride=2, bias=False),
                                         _norm(nm, w[i]), nn.ReLU(inplace=True)))
        self.joint_head = Head(w[0], nm)
        self.bone_head = Head(w[0], nm)

    def forward(self, x, g):
        skips = []
        for enc, skip, down in zip(self.enc, self.skips, self.down):
            x = enc(x)
            skips.append(skip(x))
            x = down(x)
        gmap = g.view(-1, 1, 1, 1, 1).to(x.dtype).expand(-1, self.g_ch, *x.shape[2:])
        x = self.bottleneck(torch.cat([x, gmap], dim=1))
        for dec, up, skip in zip(self.dec, self.up, reversed(skips)):
            x = up(dec(x)) + skip
        return self.joint_head(x), self.bone_head(x)


class SkeletonNet(nn.Module):
    """forward(features (B,C,N,N,N), granularity (B,)) -> list over modules of (joint logits,
    bone logits), each (B,1,N,N,N). ``predict`` returns the last module's sigmoid maps."""

    def __init__(self, cfg: NetConfig | None = None):
        super().__init__()
        self.cfg = cfg = cfg or NetConfig()
        if cfg.grid % 8:
            raise ValueError(f"grid {cfg.grid} is not divisible by 8")
        w0 = cfg.widths[0]
        self.stem = nn.Sequential(nn.Conv3d(cfg.in_channels, w0, 5, padding=2, bias=False), _norm(cfg.norm, w0),
                                  nn.ReLU(inplace=True), ResBlock(w0, w0, cfg.norm))
        self.hourglasses = nn.ModuleList(Hourglass(w0 if m == 0 else w0 + 2, cfg) for m in range(cfg.modules))

    def forward(self, x, g):
        if not self.cfg.use_granularity:
            g = torch.zeros_like(g)
        else:
            g = encode_granularity(g, self.cfg.granularity_encoding)
        s1 = self.stem(x)
        outs, h = [], s1
        for m, hg in enumerate(self.hourglasses):
            if m:
                h = torch.cat([s1, torch.sigmoid(outs[-1][0]), torch.sigmoid(outs[-1][1])], dim=1)
            outs.append(hg(h, g))
        return outs

    def inference_forward(self, x, g):
        """``forward(x, g)`` for inference (no gradients asked). A single fp32 sample on the CPU runs
        as a batch of two, itself twice: torch's convolution heuristic sends a batch-1 3D
        convolution with few channels to its reference kernel (``aten::slow_conv3d``) and a batch
        of two to oneDNN, which was 15× faster on an AVX2 EPYC at 48³ (4.2 s against 0.27 s a
        sample). bf16 (autocast) and GPU convolutions take oneDNN or cuDNN at any batch."""
        if x.shape[0] == 1 and x.device.type == "cpu" and not torch.is_autocast_enabled("cpu"):
            outs = self.forward(torch.cat([x, x]), torch.cat([g, g]))
            return [(j[:1], b[:1]) for j, b in outs]
        return self.forward(x, g)

    @torch.no_grad()
    def predict(self, x, g):
        j, b = self.inference_forward(x, g)[-1]
        return torch.sigmoid(j.float()), torch.sigmoid(b.float())


def masked_bce(outputs, joint_target, bone_target, mask) -> tuple[torch.Tensor, list[float]]:
    """The training loss: soft-target binary cross-entropy of joints plus bones over the mask,
    normalized per shape by its mask's voxel count, averaged over the batch, summed over modules.
    Targets and mask (B,1,N,N,N). Returns (loss, per-module loss values)."""
    m = mask.float()
    count = m.flatten(1).sum(1).clamp_min(1.0)
    total, per = 0.0, []
    for jl, bl in outputs:
        lj = nn.functional.binary_cross_entropy_with_logits(jl.float(), joint_target, reduction="none")
        lb = nn.functional.binary_cross_entropy_with_logits(bl.float(), bone_target, reduction="none")
        loss = (((lj + lb) * m).flatten(1).sum(1) / count).mean()
        total = total + loss
        per.append(float(loss.detach()))
    return total, per


def parameter_count(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())
