"""``volskel data {zeroad,stk,openclonk,synth,humans,pose,build}``: training and evaluation datasets."""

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


def _game_rigs(build, args) -> int:
    """A game's artist rigs: ``build(out, cache, deb, previews=...)`` and its summary."""
    t0 = time.perf_counter()
    summary = build(resolve(args.out), Path(args.cache), Path(args.deb) if args.deb else None,
                    previews=not args.no_previews)
    print(json.dumps(summary, indent=1))
    print(f"wrote {summary['models']} rigs of {summary['characters']} characters to {args.out} "
          f"in {time.perf_counter() - t0:.1f} s (check pictures in {args.out}/check)")
    return 0


def cmd_stk(args) -> int:
    from ..data.stk.build import build_stk

    return _game_rigs(build_stk, args)


def cmd_openclonk(args) -> int:
    from ..data.openclonk.build import build_openclonk

    return _game_rigs(build_openclonk, args)


def cmd_synth(args) -> int:
    from ..data.synth.generate import generate_dataset

    t0 = time.perf_counter()
    summary = generate_dataset(resolve(args.out), args.count, args.seed, workers=args.workers, start=args.start)
    dt = time.perf_counter() - t0
    print(json.dumps(summary["per_body_plan"], indent=1))
    print(f"wrote {summary['written']} characters ({summary['skipped']} already there) to {args.out} "
          f"in {dt:.1f} s ({summary['written'] / max(dt, 1e-9):.2f} characters/s)")
    return 0


def cmd_humans(args) -> int:
    from ..data.humans.bodies import LEVELS
    from ..data.humans.build import build_humans
    from ..errors import InputError

    levels = tuple(args.levels.split(",")) if args.levels else tuple(LEVELS)
    unknown = [lv for lv in levels if lv not in LEVELS]
    if unknown:
        raise InputError(f"unknown level {unknown[0]!r} (have: {', '.join(LEVELS)})")
    summary = build_humans(resolve(args.out), args.count, args.seed, start=args.start, workers=args.workers,
                           levels=levels)
    print(json.dumps(summary, indent=1))
    print(f"wrote {summary['bodies']} bodies ({summary['models']} rigs) to {args.out} in {summary['seconds']} s, "
          f"{summary['disk_mb']} MB")
    return 0


def cmd_pose(args) -> int:
    from ..data.posing import pose_dataset

    t0 = time.perf_counter()
    splits = args.splits.split(",") if args.splits else None
    report = pose_dataset(resolve(args.data), splits, args.copies, args.seed, replace=args.replace)
    print(json.dumps(report, indent=1))
    print(f"posed {sum(r['posed'] for r in report.values())} copies in {time.perf_counter() - t0:.1f} s "
          f"(splits {', '.join(s + '_posed' for s in report)})")
    return 0


def cmd_build(args) -> int:
    from ..data.shards import build_shards

    t0 = time.perf_counter()
    summary = build_shards(resolve(args.source), resolve(args.out), grid=args.grid, augment=args.augment,
                           split=args.split, workers=args.workers, seed=args.seed, shard_size=args.shard_size,
                           limit=args.limit, levels=args.levels, detail=args.detail)
    dt = time.perf_counter() - t0
    print(f"{summary['samples']} samples ({summary['new']} new) from {summary['characters']} characters in "
          f"{summary['shards']} shards, {summary['failed']} failed; {dt:.1f} s "
          f"({summary['new'] / max(dt, 1e-9):.2f} new samples/s)")
    return 0


def register(sub, common) -> None:
    p = sub.add_parser("data", help="build datasets: 0 A.D., SuperTuxKart and OpenClonk rigs, human bodies, procedural creatures, posed copies, training shards",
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

    c = dsub.add_parser("openclonk", parents=[common], help="real artist rigs from OpenClonk (Debian openclonk-data)",
                        description="Build a RigNet-layout dataset (obj/, rig_info/, meta.json, split.json, check/ "
                                    "pictures) from OpenClonk's rigged creatures: the Clonk in four outfits (a "
                                    "humanoid with five fingers), two four-legged animals, three fish, a squid "
                                    "and a beetle. A held-out source: every model is in the test split. Fetches "
                                    "Debian's openclonk-data (112 MB) with apt-get when it is not in the cache.")
    c.add_argument("--out", required=True, help="output dataset folder")
    c.add_argument("--cache", default=str(_default_cache() / "openclonk"), help="where the .deb and Objects.ocd live")
    c.add_argument("--deb", help="an already downloaded openclonk-data_*.deb")
    c.add_argument("--no-previews", action="store_true", help="skip the check pictures")
    c.set_defaults(func=cmd_openclonk)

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

    h = dsub.add_parser("humans", parents=[common], help="human bodies rigged at several artist levels (anny)",
                        description="Write COUNT human bodies sampled over anny's whole phenotype space (infants "
                                    "to elders, every build), three in four dressed as game characters (clothing "
                                    "and armour shells, hair, hats, helmets, backpacks, belts, a weapon, a shield, "
                                    "separate pieces, game polygon counts), each rigged at MakeHuman's artist "
                                    "levels (cmu_mb 31 joints, game_engine and mixamo 52 with fingers, default "
                                    "139 with toes and face) with its skin weights. RigNet layout; meta.json gives "
                                    "each rig's body, level and granularity; split.json splits by body (also "
                                    "per level: val_mixamo, ...). Needs the humans extra (anny, torch); the first "
                                    "run builds anny's model data (about 2 minutes per level, 0.9 GB each, in "
                                    "$VOLSKEL_ANNY_CACHE or ~/.cache/volskel/anny). Deterministic from --seed; "
                                    "resumable.")
    h.add_argument("--out", required=True, help="output dataset folder")
    h.add_argument("--count", type=int, required=True, help="bodies")
    h.add_argument("--seed", type=int, default=0)
    h.add_argument("--start", type=int, default=0, help="index of the first body (to extend a set)")
    h.add_argument("--levels", help="comma-separated levels (default: all)")
    h.add_argument("--workers", type=int, default=os.cpu_count(), help="processes (default: all cores)")
    h.set_defaults(func=cmd_humans)

    o = dsub.add_parser("pose", parents=[common], help="posed copies of a dataset's rigs",
                        description="Pose every model of the given splits of a RigNet-layout dataset by its own "
                                    "skin weights into plausible poses drawn per body part within joint limits "
                                    "(humanoids: arms down, A-pose, forward or raised, elbows and knees bent, a "
                                    "stride, a crouch, a knee raised, spine and head turned, fingers curled; "
                                    "others: legs in gait phases, wings and side limbs raised or folded, tails "
                                    "and necks bent). Poses that pass the surface through itself or push bones "
                                    "out of the body are drawn again (up to 4 times) and then rejected. Writes "
                                    "<id>_posed<k> beside each model and a <split>_posed split per posed split; "
                                    "prints the rejection rate per split. Deterministic from --seed; resumable.")
    o.add_argument("data", help="RigNet-layout dataset folder (with skin weights)")
    o.add_argument("--splits", help="comma-separated splits to pose (default: val and test, those it has)")
    o.add_argument("--copies", type=int, default=1, help="posed copies per model")
    o.add_argument("--seed", type=int, default=0)
    o.add_argument("--replace", action="store_true", help="pose the splits again instead of keeping their copies")
    o.set_defaults(func=cmd_pose)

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
    b.add_argument("--detail", action="store_true",
                   help="the detail stage's samples instead: GRID³ cubes around the ends of each rig's limbs "
                        "(hands, feet, head, tail tips; see volskel.data.crops)")
    b.set_defaults(func=cmd_build)
