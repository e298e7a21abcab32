"""The whole prediction: mesh -> features -> network -> skeleton, in the mesh's own frame."""

from __future__ import annotations

from dataclasses import dataclass, field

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
    return ShapeQuery(feats.vertices, feats.faces, feats.scene, feats.winding) if feats.vertices is not None else None


def analyse(mesh: TriangleMesh, grid: int, up: str = "+y", front: str = "+z", timer: Timer | None = None
            ) -> tuple[Features, SymmetryPlane]:
    """Features and symmetry plane of a mesh (the part of prediction that does not depend on g)."""
    timer = timer or Timer()
    with timer("features"):
        feats = compute_features(mesh, grid=grid, up=up, front=front, symmetry=True)
    return feats, feats.plane


def run_network_and_extract(feats: Features, plane: SymmetryPlane, predictor, granularity: float = DEFAULT_GRANULARITY,
                            settings: ExtractionSettings | None = None, timer: Timer | None = None,
                            channel_index=None) -> Prediction:
    """Network + extraction on cached features (what the viewer's granularity slider re-runs)."""
    timer = timer or Timer()
    with timer("network"):
        jp, bp = predictor.predict(feats.channels, granularity, channel_index)
    with timer("extraction"):
        canon = extract_skeleton(jp, bp, feats.mask, feats.grid, plane, settings or settings_for(predictor),
                                 shape_query(feats), feats.surface)
    skel = canon.with_positions(feats.normalization.to_input(canon.positions))
    return Prediction(skel, canon, feats, plane, jp, bp, timer.seconds)


def predict_skeleton(mesh: TriangleMesh, predictor, granularity: float = DEFAULT_GRANULARITY,
                     settings: ExtractionSettings | None = None, up: str = "+y", front: str = "+z",
                     timer: Timer | None = None) -> Prediction:
    timer = timer or Timer()
    feats, plane = analyse(mesh, predictor.grid, up, front, timer)
    return run_network_and_extract(feats, plane, predictor, granularity, settings, timer)
