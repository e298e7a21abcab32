"""``volskel data {zeroad,stk,synth,build}``: training and evaluation datasets."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

from ..paths import resolve


def _default_cache() -> Path:
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "volskel"


def cmd_zeroad(args) -> int:
    from ..data.zeroad.build import build_zeroad

    t0 = time.perf_counter()
    summary = build_zeroad(resolve(args.out), Path(args.cache), Path(args.deb) if args.deb else None, args.resplit)
    print(json.dumps(summary, indent=1))
    print(f"wrote {summary['models']} rigs to {args.out} in {time.perf_counter() - t0:.1f} s")
    return 0


def cmd_stk(args) -> int:
    from ..data.stk.build import build_stk

    t0 = time.perf_counter()
    summary = build_stk(resolve(args.out), Path(args.cache), Path(args.deb) if args.deb else None,
                        previews=not args.no_previews)
    print(json.dumps(summary, indent=1))
    print(f"wrote {summary['models']} rigs of {summary['characters']} characters to {args.out} "
          f"in {time.perf_counter() - t0:.1f} s (check pictures in {args.out}/check)")
    return 0


def cmd_synth(args) -> int:
    from ..data.synth.generate import generate_dataset

    t0 = time.perf_counter()
    summary = generate_dataset(resolve(args.out), args.count, args.seed, workers=args.workers, start=args.start)
    dt = time.perf_counter() - t0
    print(json.dumps(summary["per_body_plan"], indent=1))
    print(f"wrote {summary['written']} characters ({summary['skipped']} already there) to {args.out} "
          f"in {dt:.1f} s ({summary['written'] / max(dt, 1e-9):.2f} characters/s)")
    return 0


def cmd_build(args) -> int:
    from ..data.shards import build_shards

    t0 = time.perf_counter()
    summary = build_shards(resolve(args.source), resolve(args.out), grid=args.grid, augment=args.augment,
                           split=args.split, workers=args.workers, seed=args.seed, shard_size=args.shard_size,
                           limit=args.limit, levels=args.levels)
    dt = time.perf_counter() - t0
    print(f"{summary['samples']} samples ({summary['new']} new) from {summary['characters']} characters in "
          f"{summary['shards']} shards, {summary['failed']} failed; {dt:.1f} s "
          f"({summary['new'] / max(dt, 1e-9):.2f} new samples/s)")
    return 0


def register(sub, common) -> None:
    p = sub.add_parser("data", help="build datasets: 0 A.D. and SuperTuxKart rigs, procedural creatures, training shards",
                       description="Build datasets in the RigNet layout and training shards from them.")
    dsub = p.add_subparsers(dest="data_command", metavar="SOURCE", required=True)

    z = dsub.add_parser("zeroad", parents=[common], help="real artist rigs from 0 A.D. (Debian 0ad-data)",
                        description="Build a RigNet-layout dataset (obj/, rig_info/, meta.json, split.json) from "
                                    "0 A.D.'s rigged meshes (CC BY-SA 3.0). Fetches Debian's 0ad-data (1.4 GB) "
                                    "with apt-get download when it is not in the cache.")
    z.add_argument("--out", required=True, help="output dataset folder")
    z.add_argument("--cache", default=str(_default_cache() / "0ad"), help="where the .deb and public.zip live")
    z.add_argument("--deb", help="an already downloaded 0ad-data_*.deb")
    z.add_argument("--resplit", action="store_true", help="recompute the split instead of using the committed one")
    z.set_defaults(func=cmd_zeroad)

    t = dsub.add_parser("stk", parents=[common], help="real artist rigs from SuperTuxKart (Debian supertuxkart-data)",
                        description="Build a RigNet-layout dataset (obj/, rig_info/, meta.json with each model's "
                                    "licence, split.json by character, check/ pictures) from SuperTuxKart's rigged "
                                    "characters: kart drivers without their karts, and the figures of its library "
                                    "and cut-scenes. Fetches Debian's supertuxkart-data (630 MB) with apt-get "
                                    "when it is not in the cache.")
    t.add_argument("--out", required=True, help="output dataset folder")
    t.add_argument("--cache", default=str(_default_cache() / "stk"), help="where the .deb and its unpacked .spm files live")
    t.add_argument("--deb", help="an already downloaded supertuxkart-data_*.deb")
    t.add_argument("--no-previews", action="store_true", help="skip the check pictures")
    t.set_defaults(func=cmd_stk)

    s = dsub.add_parser("synth", parents=[common], help="procedurally generated rigged creatures",
                        description="Write COUNT rigged characters (mesh, skeleton, skin weights) in the RigNet "
                                    "layout, with meta.json giving each body plan and its parameters. "
                                    "Deterministic from --seed; resumable (existing characters are kept).")
    s.add_argument("--count", type=int, required=True)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--out", required=True)
    s.add_argument("--start", type=int, default=0, help="index of the first character (to extend a set)")
    s.add_argument("--workers", type=int, default=os.cpu_count(), help="processes (default: all cores)")
    s.set_defaults(func=cmd_synth)

    b = dsub.add_parser("build", parents=[common], help="training shards (features, targets) from a dataset",
                        description="Compute features, mask, joint and bone target maps and the granularity "
                                    "of every character of a RigNet-layout dataset, with up to K augmented "
                                    "variants each, into compressed shards with a manifest. Resumable.")
    b.add_argument("source", help="RigNet-layout dataset folder")
    b.add_argument("--out", required=True, help="shard folder")
    b.add_argument("--grid", type=int, default=88)
    b.add_argument("--augment", type=int, default=0, metavar="K", help="augmented variants per character (paper: 5)")
    b.add_argument("--split", help="only this split of the dataset")
    b.add_argument("--limit", type=int, help="only the first N characters")
    b.add_argument("--workers", type=int, default=os.cpu_count())
    b.add_argument("--seed", type=int, default=0)
    b.add_argument("--shard-size", type=int, default=64, help="samples per shard file")
    b.add_argument("--levels", action="store_true",
                   help="also rig each character at coarser levels of detail, each with its own granularity "
                        "(thin tips cut by measured thickness; see volskel.data.synth.levels)")
    b.set_defaults(func=cmd_build)
