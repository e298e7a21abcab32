"""Rig one mesh file into rig files: load, predict, skin, retarget a motion, write every file or
none. What ``volskel predict`` does per mesh, on one machine or as a library run's worker."""

from __future__ import annotations

import functools
from pathlib import Path


@functools.cache
def detail_model(path: str):
    """The detail stage's Predictor, loaded once per process (a batch worker, a library worker)."""
    from .model.runtime import Predictor

    return Predictor(path)


def output_files(src: Path, targets: list[Path], preview: bool) -> list[Path]:
    """Every file a mesh's rig writes (its formats, then the preview), checked before any work."""
    from .util import check_targets

    return check_targets(targets + ([targets[0].with_suffix(".png")] if preview else []), inputs=[src])


def rig_file(src: Path, targets: list[Path], predictor, args, timer=None) -> dict:
    """Rig the mesh ``src`` into ``targets`` (.glb/.txt/.bvh paths; the preview PNG beside the
    first with ``args.preview``) with the predict command's options ``args``. ``predictor``: a
    Predictor, or a future of one (a model still loading). Returns {joints, seconds per stage,
    note (why a motion was not written, or None)}."""
    from .io.mesh import load_mesh
    from .io.rigs import write_rig
    from .pipeline import predict_skeleton, settings_for
    from .util import Timer, atomic_paths, check_interrupted

    timer = timer or Timer()
    with timer("load"):
        mesh = load_mesh(src, max_faces=args.max_faces)
    if hasattr(predictor, "result"):
        with timer("model"):
            predictor = predictor.result()
    settings = settings_for(predictor, sigma=args.sigma, threshold=args.threshold, names=args.names)
    detail = detail_model(args.detail) if getattr(args, "detail", None) else None
    pred = predict_skeleton(mesh, predictor, args.granularity, settings, args.up, args.front, timer, detail=detail)
    skel = pred.skeleton
    if getattr(args, "skin", True) and any(t.suffix == ".glb" for t in targets):
        from .skin import skin_available, skin_mesh

        if skin_available():
            with timer("skinning"):
                skel = skin_mesh(mesh, skel, pred.features)
    animation, note = None, None
    if getattr(args, "motion_data", None) is not None:
        from .errors import InputError
        from .motion.retarget import retarget

        with timer("retarget"):
            try:
                animation = retarget(skel, args.motion_data)
            except InputError as exc:  # a creature: its rig, without the motion
                note = str(exc).split(":")[0] + ": written without the motion"
    check_interrupted()  # a swallowed Ctrl-C: write nothing more
    with timer("write"), atomic_paths(output_files(src, targets, args.preview)) as temporary:
        # every file or none: a failure or Ctrl-C while writing leaves no rig without its preview
        for t in temporary[:len(targets)]:
            write_rig(t, skel, mesh.vertices, mesh.faces, name=src.stem,
                      character=pred.features.normalization.rotation, animation=animation)
        if args.preview:
            from .viz import save_rig_preview

            canon_v = pred.features.normalization.to_canonical(mesh.vertices)
            save_rig_preview(temporary[-1], canon_v, mesh.faces, pred.canonical,
                             title=f"{src.name}: {len(skel)} joints (g = {args.granularity:g})")
    return {"joints": len(skel), "seconds": dict(timer.seconds), "note": note}
