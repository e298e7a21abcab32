"""``volskel predict INPUT [-o OUT]``: rig one mesh or a folder of meshes."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from ..rigging import output_files, rig_file

FORMATS = ("glb", "txt", "bvh")


def _targets(src: Path, out: str | None, fmt: str | None, batch: bool, stem: str | None = None) -> list[Path]:
    """The files to write for one input mesh (``stem``: the batch's name for it). ``fmt``: the
    --format given, or None (the extension of ``out`` picks it, else glb)."""
    from ..errors import InputError
    from ..util import shown

    suffix = Path(out).suffix.lower() if out else ""
    single_file = bool(out) and not batch and not Path(out).is_dir() and bool(suffix)
    if single_file and suffix not in tuple(f".{f}" for f in FORMATS):
        raise InputError(f"cannot write a rig as '{suffix}' ({shown(out)}): use .glb, .txt or .bvh, or a folder")
    if single_file and fmt not in (None, "all", suffix[1:]):
        raise InputError(f"{shown(out)} is a {suffix} file but --format is {fmt}: give one or the other")
    fmt = fmt or (suffix[1:] if single_file else "glb")
    formats = FORMATS if fmt == "all" else (fmt,)
    if single_file:
        targets = [Path(out).with_suffix(f".{f}") for f in formats] if fmt == "all" else [Path(out)]
        if any(t.resolve() == src.resolve() for t in targets):
            raise InputError(f"{shown(out)} is the input mesh: choose another output")
        return targets
    folder = Path(out) if out else src.parent
    # a batch writes OUT/<stem>.<ext> (RigNet layout: `volskel score` reads it as is); a single mesh,
    # or a batch target that would overwrite its own input, gets <stem>_rig.<ext>
    stem = stem or src.stem
    names = [folder / f"{stem if batch else stem + '_rig'}.{f}" for f in formats]
    if any(t.resolve() == src.resolve() for t in names):
        names = [folder / f"{stem}_rig.{f}" for f in formats]
    return names


def written_by_volskel(path: Path) -> bool:
    """True for a glTF/GLB whose asset says volskel wrote it (a batch never rigs its own outputs)."""
    import json
    import struct

    ext = path.suffix.lower()
    if ext not in (".glb", ".gltf"):
        return False
    try:
        with open(path, "rb") as fh:
            if ext == ".glb":
                head = fh.read(20)
                if len(head) < 20 or head[:4] != b"glTF":
                    return False
                doc = json.loads(fh.read(struct.unpack_from("<I", head, 12)[0]))
            else:
                doc = json.load(fh)
        return str(doc.get("asset", {}).get("generator", "")).startswith("volskel")
    except (OSError, ValueError, AttributeError):
        return False  # not ours to judge: the loader reports what is wrong with it


def batch_stems(meshes: list[Path]) -> dict[Path, str]:
    """Each mesh's output stem: its own, or ``<stem>_<ext>`` where two inputs share a stem
    (``same.obj`` and ``same.ply`` would otherwise write one ``same.glb``)."""
    count: dict[str, int] = {}
    for m in meshes:
        count[m.stem] = count.get(m.stem, 0) + 1
    return {m: m.stem if count[m.stem] == 1 else f"{m.stem}_{m.suffix[1:].lower()}" for m in meshes}


_PREDICTOR = None  # one per process: the batch's worker state
_ARGS = None


#: the thread-count settings a --jobs worker's libraries read at import (OpenMP, MKL, OpenBLAS)
THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


def _start_worker(args, meshes: int, threads: int | None) -> None:
    """Load the model once in this process (the batch, or one of its --jobs workers, which first
    takes its share of the cores: ``threads``, before numpy, onnxruntime or torch is imported)."""
    if threads is not None:
        import signal

        # Ctrl-C reaches the whole process group: the batch's process answers it (it kills its
        # workers at once), so a worker neither prints a traceback nor finishes its mesh
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        # set here, not in the parent around the pool's creation: ProcessPoolExecutor starts its
        # processes at the first submit, when the parent's variables would be back as they were
        os.environ.update({k: str(threads) for k in THREAD_VARIABLES})
    from ..model.runtime import Predictor

    global _PREDICTOR, _ARGS
    _ARGS = args
    _PREDICTOR = Predictor(args.weights, backend=args.backend, device=args.device, threads=threads, meshes=meshes)


def _rig_one(item) -> tuple[str, str | None, str | None]:
    """(mesh name, None or the one-line reason it failed, None or a note): one broken file never
    stops a batch."""
    from ..errors import VolskelError

    from ..util import check_interrupted

    src, targets = item
    check_interrupted()
    try:
        return src.name, None, rig_file(src, targets, _PREDICTOR, _ARGS)["note"]
    except VolskelError as exc:
        return src.name, str(exc), None
    except Exception as exc:
        return src.name, f"internal error: {type(exc).__name__}: {exc}", None


def worker_pool(args, jobs: int, meshes: int):
    """``jobs`` spawned processes that each load the model once, for ``meshes`` meshes in all,
    with this process's cores shared out among them (numpy, onnxruntime and torch threads), so a
    folder uses every core without oversubscribing them."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    from ..parallel import cores_per_job

    return ProcessPoolExecutor(jobs, mp_context=mp.get_context("spawn"), initializer=_start_worker,
                               initargs=(args, -(-meshes // jobs), cores_per_job(jobs)))


def _in_processes(work: list, args, jobs: int):
    """Rig ``work`` in :func:`worker_pool`'s processes; results in input order. On Ctrl-C (or any
    exit before the end) the workers are killed at once, and the temporary files of the rigs
    they were writing removed: no rig appears after the interrupt."""
    import multiprocessing as mp

    from ..util import leftover_temporaries

    pool = worker_pool(args, jobs, len(work))
    try:
        yield from pool.map(_rig_one, work)
    except BaseException:
        for child in mp.active_children():
            child.kill()
        pool.shutdown(wait=True, cancel_futures=True)
        for _, targets in work:
            for t in targets + [targets[0].with_suffix(".png")]:
                for tmp in leftover_temporaries(t):
                    tmp.unlink(missing_ok=True)
        raise
    pool.shutdown()


def _library(args) -> int:
    """``--engine ray``: a library from a folder, glob, manifest or URL prefix into DEST."""
    from ..errors import InputError
    from ..library.engine import run_library

    if not args.output:
        raise InputError("--engine needs -o DEST: a folder or a URL prefix (s3://bucket/rigs/)")
    fmt = args.format or "glb"
    args.formats = FORMATS if fmt == "all" else (fmt,)
    s = run_library(args.input, args.output, args, address=args.address, jobs=args.jobs, timeout=args.timeout)
    print(f"rigged {s.ok}/{s.total - s.skipped} meshes into {args.output} in {s.seconds:.1f} s "
          f"({s.skipped} done before, {s.failed} failed); the record: {args.output.rstrip('/')}/results.parquet")
    return 1 if s.failed else 0


def cmd_predict(args) -> int:
    from ..errors import InputError
    from ..io.mesh import MESH_FORMATS
    from ..model.runtime import Predictor
    from ..parallel import batch_jobs
    from ..paths import resolve
    from ..util import Timer, progress, shown

    args.motion_data = None
    if args.motion:
        from ..motion import load_motion

        args.motion_data = load_motion(args.motion)  # a bad motion: one line, before any work
    if args.detail:
        from ..model.runtime import detail_model_path, resolve_backend

        args.detail = detail_model_path(args.detail)
        resolve_backend(args.detail)  # a missing detail model: one line, before any work
    if args.engine:
        return _library(args)
    if args.timeout is not None or args.address is not None:
        raise InputError("--timeout and --address go with --engine ray")
    src = resolve(args.input)
    if not src.exists():
        raise InputError(f"no such file or folder: {shown(src)}")
    if not (src.is_file() or src.is_dir()):  # /dev/null, a FIFO, a socket
        raise InputError(f"{shown(src)} is neither a mesh file nor a folder")
    if src.is_file():
        from concurrent.futures import ThreadPoolExecutor
        from functools import partial

        from ..model.runtime import resolve_backend

        timer = Timer()
        targets = _targets(src, args.output, args.format, batch=False)
        output_files(src, targets, args.preview)
        load = partial(Predictor, args.weights, backend=args.backend, device=args.device)
        if resolve_backend(args.weights, args.backend, args.device)[1] in ("onnx", "openvino"):
            # onnxruntime's or OpenVINO's import and model while the mesh loads: their imports
            # share no package with the pipeline's (a test). Two threads importing one package, a
            # submodule on one and its parent on the other, can fail with importlib's
            # _DeadlockError (as the glTF writer's scipy.spatial.transform did), so torch, which
            # imports much of what the pipeline does, loads here, first
            with ThreadPoolExecutor(1, thread_name_prefix="volskel-model") as pool:
                info = rig_file(src, targets, pool.submit(load), args, timer)
        else:
            with timer("model"):
                predictor = load()
            info = rig_file(src, targets, predictor, args, timer)
        print(f"{src.name}: {info['joints']} joints -> " + ", ".join(str(t) for t in targets)
              + (f" (+ {targets[0].with_suffix('.png')})" if args.preview else ""))
        if info["note"]:
            print(f"note: {info['note']}", file=sys.stderr)
        if args.verbose:
            timer.report()
        return 0
    meshes = sorted(p for p in src.iterdir() if p.is_file() and p.suffix.lower() in MESH_FORMATS
                    and not written_by_volskel(p))
    if not meshes:
        raise InputError(f"{shown(src)}: no mesh files ({' '.join(MESH_FORMATS)})")
    out = Path(args.output) if args.output else src.resolve().parent / f"{src.resolve().name}_rigs"
    if out.exists() and not out.is_dir():
        raise InputError(f"{out} exists and is not a folder")
    stems = batch_stems(meshes)
    jobs = batch_jobs(len(meshes)) if args.jobs is None else max(1, min(args.jobs, len(meshes)))
    work = [(m, _targets(m, str(out), args.format, batch=True, stem=stems[m])) for m in meshes]
    for m, targets in work:
        output_files(m, targets, args.preview)
    failed, t0 = [], time.perf_counter()
    if jobs == 1:
        _start_worker(args, len(meshes), None)
        results = map(_rig_one, work)
    else:
        Predictor(args.weights, backend=args.backend, device=args.device)  # a bad model: one line, here
        results = _in_processes(work, args, jobs)
    notes = []
    for name, error, note in progress(results, total=len(work), desc="rigging", unit="mesh"):
        if error:
            failed.append((name, error))
        elif note:
            notes.append((name, note))
    done = len(meshes) - len(failed)
    print(f"rigged {done}/{len(meshes)} meshes into {out} in {time.perf_counter() - t0:.1f} s")
    for name, note in notes:
        print(f"  note: {name}: {note}", file=sys.stderr)
    for name, why in failed:
        print(f"  failed: {name}: {why}", file=sys.stderr)
    return 1 if failed else 0


def register(sub, common) -> None:
    from ..defaults import BACKEND_HELP, BACKENDS, DEFAULT_GRANULARITY
    from ..util import int_at_least, number_in
    from .features import add_mesh_options

    p = sub.add_parser("predict", parents=[common], help="predict the skeleton of a mesh (or a folder of meshes)",
                       description="Predict an animation skeleton and write it as a rig in the input's own frame: "
                                   "skinned GLB (Blender, three.js, Unity, Godot), RigNet text, or BVH.")
    p.add_argument("input", help="a mesh file, or a folder of meshes (batch); with --engine also a glob, a manifest "
                                 "(.txt/.csv/.parquet of paths or URLs) or a URL prefix (s3://, gs://, file://)")
    p.add_argument("-o", "--output", help="a .glb/.txt/.bvh file, or a folder (default: beside the input); with "
                                          "--engine a folder or a URL prefix")
    p.add_argument("--format", choices=FORMATS + ("all",),
                   help="rig format(s) (default: the extension of -o, else glb)")
    p.add_argument("--granularity", type=number_in(0.0, 1.0, lo_open=False), default=DEFAULT_GRANULARITY,
                   help=f"skeleton detail, 0..1: smaller gives more joints in thin parts (default {DEFAULT_GRANULARITY})")
    p.add_argument("--preview", action="store_true", help="also write a PNG of the rig (front and side)")
    p.add_argument("--weights", help="a model (.onnx, or .pt with torch); default: the shipped model")
    p.add_argument("--detail", metavar="MODEL", nargs="?", const="shipped",
                   help="experimental: add the detail stage, a second network that looks 4x closer at the ends of "
                        "the limbs (hands, feet, head) and puts their joints there: fingers at a fine --granularity "
                        "(docs/method.md); MODEL: another detail model (.onnx, or .pt with torch)")
    p.add_argument("--backend", choices=BACKENDS, default="auto", help=BACKEND_HELP)
    p.add_argument("--device", choices=["cpu", "cuda"], default="cpu")
    p.add_argument("--no-skin", dest="skin", action="store_false", help="write the GLB without skin weights")
    p.add_argument("--motion", metavar="BVH",
                   help="retarget a motion onto a humanoid rig: a .bvh file or 'walk' (volskel's own); the .glb "
                        "gets it as a clip, the .bvh as frames (see volskel retarget)")
    p.add_argument("--jobs", type=int_at_least(1),
                   help="for a folder: meshes rigged at once in separate processes, the cores shared among them "
                        "(default: one per core, with at least 2 meshes each)")
    p.add_argument("--sigma", type=number_in(0.0, 1e3), help="override the soft-NMS width (voxels at 88³)")
    p.add_argument("--threshold", type=number_in(0.0, 1.0, hi_open=True), help="override the soft-NMS stop threshold")
    p.add_argument("--names", choices=["humanoid", "generic"], default="humanoid",
                   help="joint names: 'humanoid' (default) gives a humanoid rig Godot/Unity humanoid bone names "
                        "(Hips, Spine, LeftUpperArm, ...) and any other rig generic ones; 'generic' always "
                        "generic ones (root, spine_2, l_arm_3, r_leg_front_1, tail_4, neutral chain2_1)")
    lib = p.add_argument_group("a library on a distributed engine (pip install 'volskel[library]')")
    lib.add_argument("--engine", choices=["ray"], help="rig SOURCE on Ray: one worker per CPU, resumable, a results "
                                                       "table DEST/results.parquet (see README, Rigging a library)")
    lib.add_argument("--address", help="the Ray cluster: auto, ray://HOST:PORT (default: a local one of this "
                                       "machine's cores)")
    lib.add_argument("--timeout", type=number_in(0.0, 86400.0), metavar="SECONDS",
                     help="a mesh taking longer is recorded as failed and its worker replaced")
    add_mesh_options(p)
    p.set_defaults(func=cmd_predict)
