"""``volskel tune DATA --weights model.onnx``: tune the extraction settings on validation data."""

from __future__ import annotations

from pathlib import Path


def cmd_tune(args) -> int:
    from ..eval.tune import SIGMAS, THRESHOLDS, joint_count_ratio, save_tuned, tune_extraction
    from ..io.dataset import RigDataset
    from ..model.runtime import MANY_PASSES, Predictor

    predictor = Predictor(args.weights, backend=args.backend, meshes=MANY_PASSES)
    result = tune_extraction([RigDataset(d) for d in args.data], args.split, predictor, args.granularity, args.limit,
                             sigmas=args.sigmas or SIGMAS, thresholds=args.thresholds or THRESHOLDS)
    table, best = result["table"], result["best"]
    print(f"{'sigma':>6s} {'t':>7s} {'CD-J2J':>8s} {'MR-ref':>7s} {'IoU':>6s} {'bad bones':>9s} {'joints':>7s} "
          f"{'× ref':>6s}")
    for row in sorted(table, key=lambda r: (r["sigma"], r["threshold"])):
        mark = " *" if row is best else ""
        print(f"{row['sigma']:6.1f} {row['threshold']:7.3f} {100 * row['cd_j2j']:8.2f} {100 * row['mr_ref']:7.1f} "
              f"{100 * row['iou']:6.1f} {100 * row['bad_bones']:9.2f} {row['joints']:7.1f} "
              f"{joint_count_ratio(row):6.2f}{mark}")
    print(f"reference rigs' bad bones: {100 * result['reference_bad_bones']:.2f}% (the most a setting may have)")
    print(f"best (sigma {best['sigma']}, t {best['threshold']}) per dataset:")
    for name, r in best["per_dataset"].items():
        print(f"  {name}: CD-J2J {100 * r['cd_j2j']:.2f}%, MR-ref {100 * r['mr_ref']:.1f}%, IoU {100 * r['iou']:.1f}%, "
              f"bad bones {100 * r['bad_bones']:.2f}%, {r['joints']:.1f} joints "
              f"(reference {r['ref_joints']:.1f})")
    if args.save:
        save_tuned(Path(predictor.path), result)
        print(f"saved sigma={best['sigma']} threshold={best['threshold']} in {Path(predictor.path).with_suffix('.json')}")
    return 0


def register(sub, common) -> None:
    from ..defaults import BACKEND_HELP, BACKENDS, DEFAULT_GRANULARITY
    from ..util import number_in

    p = sub.add_parser("tune", parents=[common], help="tune the extraction settings of a model on validation data",
                       description="Grid-search the soft-NMS width and stop threshold on a dataset split "
                                   "(default val): among the settings whose joint count is within 25% of the "
                                   "reference rigs' (geometric mean over datasets) and with no more bad bones than "
                                   "they have, the best joint IoU within 5% of the lowest mean CD-J2J, each dataset "
                                   "weighing the same; --save records them in the model's JSON.")
    p.add_argument("data", nargs="+", help="RigNet-layout dataset folder(s)")
    p.add_argument("--split", default="val")
    p.add_argument("--weights", help="model (.onnx with a .json beside it); default: the shipped one")
    p.add_argument("--backend", choices=BACKENDS, default="auto", help=BACKEND_HELP)
    p.add_argument("--granularity", type=number_in(0.0, 1.0, lo_open=False), default=DEFAULT_GRANULARITY)
    p.add_argument("--limit", type=int, help="at most N models per dataset")
    p.add_argument("--sigmas", nargs="+", type=number_in(0.0, 100.0), metavar="S",
                   help="soft-NMS widths to try, in voxels (default: 1.5 to 7, 7 values)")
    p.add_argument("--thresholds", nargs="+", type=number_in(0.0, 1.0, hi_open=True), metavar="T",
                   help="stop thresholds to try (default: 0.005 to 0.65, 9 values); a narrower grid is faster: "
                        "the network runs once, each setting re-runs the extraction on every model")
    p.add_argument("--save", action="store_true", help="write the best settings into the model's JSON")
    p.set_defaults(func=cmd_tune)
