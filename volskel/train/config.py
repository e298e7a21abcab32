"""Training configs (TOML). See ``configs/*.toml`` for the shipped ones."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import InputError
from ..model.hourglass import NetConfig

CONFIG_DIR = Path(__file__).with_name("configs")


@dataclass
class TrainConfig:
    """[data] train: shard folders; repeat: times each is seen per epoch; val: shard folders;
    channels: input channels (None = all 5). [model]: NetConfig fields. [train]: the rest."""

    name: str
    out: str
    train: list
    val: list
    repeat: list | None = None
    channels: list | None = None
    net: NetConfig = field(default_factory=NetConfig)
    lr: float = 1e-3
    weight_decay: float = 0.0
    batch_size: int = 1
    steps: int = 10_000
    warmup_steps: int = 200
    lr_min_fraction: float = 0.05
    checkpoint_minutes: float = 5.0
    val_every: int = 500
    val_limit: int = 64
    val_metrics_limit: int = 8  # per val folder: characters whose extracted skeleton is scored (0: none)
    seed: int = 0
    workers: int = 1
    amp: str = "auto"       # auto: bf16 on a CPU with AMX-BF16 or AVX512-BF16 (fp32 without), fp16/bf16 AMP on CUDA; "bf16"; "off": fp32
    compile: bool = False
    channels_last: bool = True
    # decoupled L2-SP (Li et al. 2018, in AdamW's decoupled form): after each step every weight
    # moves lr·anchor of the way back to init's, so a fine-tune's random walk stays near its start
    # while a consistent gradient still moves it (0: off; needs init)
    anchor: float = 0.0
    init: str | None = None  # weights to start from (a best.pt, a checkpoint, an exported .onnx; "shipped": the packaged model, "shipped-detail": its detail stage)


def load_config(path_or_name: str) -> TrainConfig:
    """A config by path, or by the name of a shipped config (``paper-88``, ``cpu-48``, ...)."""
    p = Path(path_or_name)
    if not p.is_file():
        p = CONFIG_DIR / f"{path_or_name}.toml"
    if not p.is_file():
        have = ", ".join(sorted(q.stem for q in CONFIG_DIR.glob("*.toml")))
        raise InputError(f"no such config: {path_or_name} (shipped: {have})")
    try:
        raw = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{p.name}: {exc}") from None
    data, model, train = raw.get("data", {}), raw.get("model", {}), raw.get("train", {})
    unknown = set(train) - set(TrainConfig.__dataclass_fields__)
    if unknown:
        raise InputError(f"{p.name}: unknown [train] keys {sorted(unknown)}")
    try:
        net = NetConfig(**model)
    except TypeError as exc:
        raise InputError(f"{p.name}: [model] {exc}") from None
    if "train" not in data or "val" not in data:
        raise InputError(f"{p.name}: [data] needs train and val shard folders")
    # relative paths are relative to the working directory, like every other path volskel takes
    # (data/… and runs/… to $VOLSKEL_HOME when it is set)
    from ..paths import resolve

    return TrainConfig(name=raw.get("name", p.stem), out=str(resolve(raw.get("out", f"runs/{p.stem}"))),
                       train=[str(resolve(d)) for d in data["train"]], val=[str(resolve(d)) for d in data["val"]],
                       repeat=data.get("repeat"),
                       channels=data.get("channels"), net=net,
                       **train | ({"init": init_path(train["init"])} if train.get("init") else {}))


def init_path(init: str) -> str:
    """The file of a config's ``init``: "shipped" is the packaged model, "shipped-detail" its detail
    stage, any other path resolves like every path volskel takes (runs/... under $VOLSKEL_HOME)."""
    from ..paths import resolve

    shipped = {"shipped": "model.pt", "shipped-detail": "detail.onnx"}
    if init in shipped:
        return str(Path(__file__).resolve().parents[1] / "weights" / shipped[init])
    return str(resolve(init))
