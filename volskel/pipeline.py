"""The whole prediction: mesh -> features -> network -> skeleton, in the mesh's own frame."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .features import Features, SymmetryPlane, compute_features, detect_symmetry
from .io.mesh import TriangleMesh
from .parallel import Beside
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
    return ShapeQuery(feats.vertices, feats.faces, feats.scene, feats.winding) if feats.vertices is not None else None


def analyse(mesh: TriangleMesh, grid: int, up: str = "+y", front: str = "+z", timer: Timer | None = None
            ) -> tuple[Features, SymmetryPlane]:
    """Features and symmetry plane of a mesh (the part of prediction that does not depend on g)."""
    timer = timer or Timer()
    with timer("features"):
        feats = compute_features(mesh, grid=grid, up=up, front=front)
    with timer("symmetry"):
        plane = detect_symmetry(feats.samples.points)
    return feats, plane


def run_network_and_extract(feats: Features, plane: SymmetryPlane, predictor, granularity: float = DEFAULT_GRANULARITY,
                            settings: ExtractionSettings | None = None, timer: Timer | None = None,
                            channel_index=None) -> Prediction:
    """Network + extraction on cached features (what the viewer's granularity slider re-runs)."""
    timer = timer or Timer()
    with timer("network"):
        jp, bp = predictor.predict(feats.channels, granularity, channel_index)
    return extract(feats, plane, jp, bp, predictor, settings, timer)


def extract(feats: Features, plane: SymmetryPlane, jp: np.ndarray, bp: np.ndarray, predictor,
            settings: ExtractionSettings | None = None, timer: Timer | None = None) -> Prediction:
    """The skeleton of (N,N,N) joint and bone maps ``jp``, ``bp`` of a mesh's features."""
    timer = timer or Timer()
    with timer("extraction"):
        canon = extract_skeleton(jp, bp, feats.mask, feats.grid, plane, settings or settings_for(predictor),
                                 shape_query(feats), feats.surface)
    skel = canon.with_positions(feats.normalization.to_input(canon.positions))
    return Prediction(skel, canon, feats, plane, jp, bp, timer.seconds)


def predict_skeleton(mesh: TriangleMesh, predictor, granularity: float = DEFAULT_GRANULARITY,
                     settings: ExtractionSettings | None = None, up: str = "+y", front: str = "+z",
                     timer: Timer | None = None) -> Prediction:
    """The skeleton of a mesh. The same as :func:`analyse` then :func:`run_network_and_extract`,
    with the symmetry plane found while the network runs when this process has two cores or
    more (:func:`volskel.parallel.cpu_budget`): the network does not need the plane, and
    onnxruntime and torch release the GIL."""
    timer = timer or Timer()
    with timer("features"):
        feats = compute_features(mesh, grid=predictor.grid, up=up, front=front)

    with Beside() as beside:
        maps = beside.submit(timer.call, "network", predictor.predict, feats.channels, granularity)
        with timer("symmetry", beside="network" if beside.pool else None):
            plane = detect_symmetry(feats.samples.points)
        jp, bp = maps.result()
    return extract(feats, plane, jp, bp, predictor, settings, timer)
