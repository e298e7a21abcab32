"""The whole prediction: mesh -> features -> network -> skeleton, in the mesh's own frame."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .features import Features, SymmetryPlane, compute_features
from .io.mesh import TriangleMesh
from .rig import Skeleton
from .skeleton import ExtractionSettings, extract_skeleton
from .skeleton.shape import ShapeQuery
from .util import Timer

from .defaults import DEFAULT_GRANULARITY  # noqa: F401  (re-exported)


@dataclass
class Prediction:
    """skeleton: in the input mesh's frame; canonical: the same in the normalized frame;
    joint_prob, bone_prob: (N,N,N) network outputs; features and plane as computed."""

    skeleton: Skeleton
    canonical: Skeleton
    features: Features
    plane: SymmetryPlane
    joint_prob: np.ndarray
    bone_prob: np.ndarray
    seconds: dict = field(default_factory=dict)


def settings_for(predictor, **overrides) -> ExtractionSettings:
    """Extraction settings tuned for a model (its JSON's ``extraction``), with overrides."""
    tuned = dict(getattr(predictor, "extraction", None) or {})
    tuned.update({k: v for k, v in overrides.items() if v is not None})
    return ExtractionSettings(**tuned)


def shape_query(feats: Features) -> ShapeQuery | None:
    """The exact mesh of the features, for extraction (None for features loaded from a file)."""
    return ShapeQuery(feats.vertices, feats.faces, *feats.trees()) if feats.vertices is not None else None


def analyse(mesh: TriangleMesh, grid: int, up: str = "+y", front: str = "+z", timer: Timer | None = None
            ) -> tuple[Features, SymmetryPlane]:
    """Features and symmetry plane of a mesh (the part of prediction that does not depend on g)."""
    timer = timer or Timer()
    with timer("features"):
        feats = compute_features(mesh, grid=grid, up=up, front=front, symmetry=True)
    return feats, feats.plane


def run_network_and_extract(feats: Features, plane: SymmetryPlane, predictor, granularity: float = DEFAULT_GRANULARITY,
                            settings: ExtractionSettings | None = None, timer: Timer | None = None,
                            channel_index=None, detail=None) -> Prediction:
    """Network + extraction on cached features (what the viewer's granularity slider re-runs).
    ``detail``: the detail stage's predictor (:func:`add_detail`), or None for the coarse tree alone."""
    timer = timer or Timer()
    with timer("network"):
        jp, bp = predictor.predict(feats.channels, granularity, channel_index)
    settings = settings or settings_for(predictor)
    with timer("extraction"):
        canon = extract_skeleton(jp, bp, feats.mask, feats.grid, plane, settings, shape_query(feats), feats.surface)
    if detail is not None and feats.vertices is not None:
        canon = add_detail(canon, feats, plane, detail, granularity, settings, timer)
    skel = canon.with_positions(feats.normalization.to_input(canon.positions))
    return Prediction(skel, canon, feats, plane, jp, bp, timer.seconds)


def predict_skeleton(mesh: TriangleMesh, predictor, granularity: float = DEFAULT_GRANULARITY,
                     settings: ExtractionSettings | None = None, up: str = "+y", front: str = "+z",
                     timer: Timer | None = None, detail=None) -> Prediction:
    timer = timer or Timer()
    feats, plane = analyse(mesh, predictor.grid, up, front, timer)
    return run_network_and_extract(feats, plane, predictor, granularity, settings, timer, detail=detail)


def add_detail(canon: Skeleton, feats: Features, plane: SymmetryPlane | None, detail, granularity: float,
               settings: ExtractionSettings, timer: Timer | None = None) -> Skeleton:
    """The coarse skeleton ``canon`` (canonical) with the detail stage's joints in place of its
    own in a cube past each leaf (``skeleton.detail``): the cubes' features at the detail
    network's grid, one batched pass of it, each cube's maps extracted like the whole grid's and
    grafted; then the joints are named again. On a symmetric shape a cube with a mirror twin is
    computed on one side only and its tree serves both, mirrored."""
    from .features.crop import crop_grid, cube_features
    from .skeleton.detail import DETAIL_SIDE, PREDICT_CUBES, detail_centers, graft, mirror_index
    from .skeleton.extract import depth_first_order
    from .skeleton.naming import name_joints
    from .skeleton.refine import seat_toes
    from .skeleton.symmetry import is_mirror_image

    timer = timer or Timer()
    side = float(getattr(detail, "meta", {}).get("detail", {}).get("side", DETAIL_SIDE))
    centers = detail_centers(canon.positions, canon.parents, side, max_cubes=PREDICT_CUBES,
                             bounds=np.stack([feats.vertices.min(axis=0), feats.vertices.max(axis=0)]))
    if not len(centers):
        return canon
    coarse_voxel = feats.grid.voxel_size
    symmetric = settings.symmetrize and plane is not None and plane.symmetric
    if symmetric:  # the coarse extraction gives the plane up where its tree breaks it (a posed character)
        symmetric = is_mirror_image(canon.positions, plane, 1e-3 * coarse_voxel)
    twin = mirror_index(centers, plane, coarse_voxel) if symmetric else np.arange(len(centers))
    # a cube with a mirror twin on the other side is not computed: its twin's tree, reflected,
    # serves it (half the stage's time on hands and feet; computing both and averaging their
    # maps, or the twin's maps on its reflected features, was no better: volskel/weights/MODEL.md)
    mirrored = (twin != np.arange(len(centers))) & (plane.side(centers) < 0 if symmetric else False)
    own = np.flatnonzero(~mirrored)
    with timer("detail features"):
        cubes = cube_features(feats, centers[own], side, detail.grid)
    with timer("detail network"):
        jps, bps = detail.cube_maps(cubes, granularity)
    if getattr(detail, "extraction", None):
        cube_settings = settings_for(detail, symmetrize=symmetric)
    else:  # untuned: the whole grid's settings, the soft-NMS as wide in voxels as there
        cube_settings = replace(settings, sigma=settings.sigma * feats.grid.size / detail.grid, symmetrize=symmetric,
                                min_joints=0)  # a cube's hand may be one joint (a mitten)
    pos, par = canon.positions, canon.parents
    shape = shape_query(feats)
    with timer("detail extraction"):
        for cube, jp, bp, i in zip(cubes, jps, bps, own):
            paired = twin[i] != i
            sub = extract_skeleton(jp, bp, cube.mask, cube.grid, plane if symmetric and not paired else None,
                                   cube_settings, shape, cube.surface)
            pos, par = graft(pos, par, cube.grid, sub.positions, sub.parents, coarse_voxel)
            if paired:  # the twin's cube, where the reflected tree goes
                twin_grid = crop_grid(centers[twin[i]], side, detail.grid)
                pos, par = graft(pos, par, twin_grid, plane.reflect(sub.positions), sub.parents, coarse_voxel)
    if len(pos) == len(canon) and np.array_equal(pos, canon.positions):
        return canon
    mirror = mirror_index(pos, plane, 0.5 * cubes[0].grid.voxel_size) if symmetric else None
    names, par, pos = name_joints(pos, par, plane.side(pos) if plane is not None else pos[:, 0], mirror,
                                  side_tolerance=0.5 * coarse_voxel, scheme=settings.names,
                                  depth=shape.distance if shape is not None else None)
    if "LeftFoot" in names:  # named again: the toes seated again (the tip marker added before is the leaf now)
        names, pos, par = seat_toes(names, pos, par, shape, plane if symmetric else None)
    return depth_first_order(Skeleton(names, pos, par)).validate()
