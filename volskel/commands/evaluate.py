"""``volskel eval DATA``: methods on a dataset, scored, with pictures and a report."""

from __future__ import annotations

from pathlib import Path


def cmd_eval(args) -> int:
    from ..errors import InputError

    if args.compare:
        from ..eval.runner import compare_table

        print(compare_table(args.compare))
        return 0
    if not args.data:
        raise InputError("give a dataset folder (or --compare A.json B.json)")
    from ..eval.runner import BASELINES, REFERENCE, evaluate, markdown_table, write_report
    from ..eval.skinning import SKIN_METHODS, evaluate_skinning, skin_table
    from ..io.dataset import RigDataset

    data = RigDataset(args.data)
    methods = [] if args.method == "none" else ["volskel", *BASELINES, REFERENCE] if args.method == "all" \
        else args.method.split(",")
    skin_methods = [] if args.skin == "none" else list(SKIN_METHODS) if args.skin == "all" else args.skin.split(",")
    unknown = sorted(set(skin_methods) - set(SKIN_METHODS))
    if unknown:
        raise InputError(f"unknown skinning method {unknown[0]!r} (have: {', '.join(SKIN_METHODS)}, all, none)")
    predictor = None
    if any(m.startswith("volskel") for m in methods):
        from ..model.runtime import MANY_PASSES, Predictor

        predictor = Predictor(args.weights, backend=args.backend, meshes=MANY_PASSES)
    names = {"volskel": args.name} if args.name else {}
    out = Path(args.out)
    results = evaluate(data, args.split, methods, out, predictor, args.granularity, args.timeout,
                       pictures=not args.no_pictures, names=names)
    if skin_methods:
        results["skinning"] = evaluate_skinning(data, args.split, skin_methods)
    write_report(results, out)
    if methods:
        print(markdown_table(results))
    if skin_methods:
        print(skin_table(results["skinning"]))
    print(f"wrote {out / 'results.json'}, {out / 'results.md'}, the rigs in {out}/<method>/pred"
          + ("" if args.no_pictures else f" and pictures in {out}/<method>/png"))
    return 0


def register(sub, common) -> None:
    from ..defaults import BACKEND_HELP, BACKENDS, DEFAULT_GRANULARITY
    from ..util import number_in

    p = sub.add_parser("eval", parents=[common], help="evaluate volskel and baselines on a dataset",
                       description="Run methods (volskel, mcf, thinning, volskel-euclidean, reference) on every model "
                                   "of a RigNet-layout dataset, score them (joint metrics and the topology metrics "
                                   "bone out, bad bones, detour), score skin weights on the reference skeleton "
                                   "against the artists' (--skin), write results.json, results.md and pictures.")
    p.add_argument("data", nargs="?", help="dataset folder (obj/, rig_info/)")
    p.add_argument("--split", default="test", help="split to evaluate (default test; 'all' for every model)")
    p.add_argument("--method", default="volskel",
                   help="volskel, mcf, thinning, volskel-euclidean, reference (the reference rig itself: its own "
                        "bone out and bad bones), a comma list, all, or none")
    p.add_argument("--skin", default="volskel,bone-heat",
                   help="skinning methods scored on the reference skeleton: volskel, bone-heat (Blender's automatic "
                        "weights; skipped with a note when blender is not installed), reference (the artists' own "
                        "weights), a comma list, all, or none (default volskel,bone-heat)")
    p.add_argument("--out", default="eval_out", help="output folder")
    p.add_argument("--weights", help="model for the volskel methods (default: the shipped one)")
    p.add_argument("--backend", choices=BACKENDS, default="auto", help=BACKEND_HELP)
    p.add_argument("--name", help="report the volskel method under this name (e.g. an ablation)")
    p.add_argument("--granularity", type=number_in(0.0, 1.0, lo_open=False), default=DEFAULT_GRANULARITY)
    p.add_argument("--timeout", type=float, default=300.0, help="seconds per model and method")
    p.add_argument("--no-pictures", action="store_true")
    p.add_argument("--compare", nargs="+", metavar="RESULTS_JSON", help="print a side-by-side table of results files")
    p.set_defaults(func=cmd_eval)
