"""``volskel train CONFIG [--resume]`` and ``volskel export-onnx CHECKPOINT -o model.onnx``."""

from __future__ import annotations

from pathlib import Path


def cmd_train(args) -> int:
    from ..errors import MissingDependencyError

    try:
        import torch  # noqa: F401
    except ImportError as exc:
        raise MissingDependencyError("training needs PyTorch: pip install 'volskel[train]'") from exc
    from ..train.config import load_config
    from ..train.loop import Trainer

    cfg = load_config(args.config)
    if args.init:
        from ..train.config import init_path

        cfg.init = init_path(args.init)
    if args.steps:
        cfg.steps = args.steps
    if args.out:
        from ..paths import resolve

        cfg.out = str(resolve(args.out))
    trainer = Trainer(cfg, resume=args.resume, device=args.device)
    if trainer.rank == 0:
        print(f"training {cfg.name}: {len(trainer.train_set)} samples, {len(trainer.val_set)} validation, "
              f"{cfg.net.grid}³, step {trainer.step}/{cfg.steps} -> {cfg.out}")
    trainer.train(max_steps=max(0, args.stop_at - trainer.step) if args.stop_at else None)
    if trainer.rank == 0:
        print(f"done at step {trainer.step}; best validation loss {trainer.best_val:.5f} ({cfg.out}/best.pt)")
    return 0


def cmd_export(args) -> int:
    from ..errors import InputError, MissingDependencyError
    from ..paths import resolve

    try:
        import torch
    except ImportError as exc:
        raise MissingDependencyError("exporting a checkpoint needs PyTorch: pip install 'volskel[train]'") from exc
    from ..model.export import export_onnx
    from ..model.checkpoint import load_model

    ckpt = resolve(args.checkpoint)
    if not ckpt.is_file():
        raise InputError(f"no such checkpoint: {ckpt} (volskel train writes OUT/best.pt)")
    try:
        model = load_model(ckpt)
        state = torch.load(ckpt, map_location="cpu", weights_only=False)
    except Exception as exc:  # not a checkpoint of ours: one line naming the file
        detail = str(exc).strip().splitlines()[0][:160] if str(exc).strip() else type(exc).__name__
        raise InputError(f"cannot load the checkpoint {ckpt}: {detail}") from None
    from ..model.runtime import model_meta

    output = resolve(args.output)  # runs/... under $VOLSKEL_HOME, where tune and eval will look for it
    # the extraction its validation chose best.pt with (the shipped model's tuned settings); without
    # them predict would use ExtractionSettings' defaults, tuned for no model. `volskel tune` replaces them
    export_onnx(model, output, meta={"step": state.get("step"), "val_loss": state.get("val_loss"),
                                     "config": state.get("config"), "channels": state.get("channels"),
                                     "extraction": model_meta().get("extraction")})
    print(f"wrote {output} and {output.with_suffix('.json')} (extraction: the shipped model's; "
          f"volskel tune picks this model's own)")
    return 0


def register(sub, common) -> None:
    p = sub.add_parser("train", parents=[common], help="train the network from a config",
                       description="Train the stacked hourglass network (configs: paper-88, cpu-48, ... or a TOML "
                                   "path). Checkpoints every few minutes; --resume continues exactly.")
    p.add_argument("config", help="config name or TOML file")
    p.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.pt")
    p.add_argument("--steps", type=int, help="override the number of steps (the learning-rate schedule follows)")
    p.add_argument("--stop-at", type=int, metavar="STEP",
                   help="stop at this step, keeping the schedule of the full run (for ablations at equal steps)")
    p.add_argument("--out", help="override the run folder")
    p.add_argument("--init", metavar="WEIGHTS",
                   help="start from these weights instead of the config's init ('shipped': the packaged model; "
                        "a checkpoint or best.pt); --resume continues from the run's checkpoint instead")
    p.add_argument("--device", choices=["cpu", "cuda"], help="default: cuda when available")
    p.set_defaults(func=cmd_train)
    e = sub.add_parser("export-onnx", parents=[common], help="export a checkpoint to ONNX",
                       description="Export best.pt (or a checkpoint) to ONNX for onnxruntime inference.")
    e.add_argument("checkpoint")
    e.add_argument("-o", "--output", required=True)
    e.set_defaults(func=cmd_export)
