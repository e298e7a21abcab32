"""Characters assembled from overlapping primitives: a quick, licence-free stand-in for an
artist's polygon soup (many components, overlapping shells), used by benchmarks and tests."""

from __future__ import annotations

import numpy as np
import trimesh


def capsule_between(a, b, radius: float, sections: int = 32) -> trimesh.Trimesh:
    """A capsule of ``radius`` whose axis runs from point ``a`` to point ``b`` (3,)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    length = float(np.linalg.norm(b - a))
    cap = trimesh.creation.capsule(height=max(length, 1e-6), radius=radius, count=[sections, sections])
    # trimesh's capsule runs along +z, centred at the origin
    T = trimesh.geometry.align_vectors([0, 0, 1], (b - a) / max(length, 1e-12))
    T[:3, 3] = (a + b) / 2
    cap.apply_transform(T)
    return cap


#: (name, parent, position) of the soup humanoid's reference skeleton, in its own units (height ~1.8).
SOUP_HUMANOID_JOINTS = [
    ("hips", None, (0.0, 0.95, 0.0)),
    ("spine", "hips", (0.0, 1.2, 0.0)),
    ("chest", "spine", (0.0, 1.4, 0.0)),
    ("head", "chest", (0.0, 1.62, 0.0)),
    ("l_shoulder", "chest", (0.2, 1.42, 0.0)),
    ("l_elbow", "l_shoulder", (0.45, 1.42, 0.0)),
    ("l_hand", "l_elbow", (0.7, 1.42, 0.0)),
    ("r_shoulder", "chest", (-0.2, 1.42, 0.0)),
    ("r_elbow", "r_shoulder", (-0.45, 1.42, 0.0)),
    ("r_hand", "r_elbow", (-0.7, 1.42, 0.0)),
    ("l_hip", "hips", (0.1, 0.9, 0.0)),
    ("l_knee", "l_hip", (0.1, 0.5, 0.02)),
    ("l_foot", "l_knee", (0.1, 0.1, 0.0)),
    ("r_hip", "hips", (-0.1, 0.9, 0.0)),
    ("r_knee", "r_hip", (-0.1, 0.5, 0.02)),
    ("r_foot", "r_knee", (-0.1, 0.1, 0.0)),
]


def soup_humanoid(sections: int = 36) -> trimesh.Trimesh:
    """A T-posed humanoid, ~1.8 units tall, facing +z, made of 18 separate, overlapping, closed
    shells (capsule limbs, sphere head, eyes, feet). ``sections=36`` gives ~21k vertices / 42k faces."""
    pos = {n: np.array(p) for n, _, p in SOUP_HUMANOID_JOINTS}
    parts = []
    radius = {"spine": 0.14, "chest": 0.16, "l_elbow": 0.05, "r_elbow": 0.05, "l_hand": 0.04, "r_hand": 0.04,
              "l_shoulder": 0.06, "r_shoulder": 0.06, "l_knee": 0.08, "r_knee": 0.08, "l_foot": 0.06,
              "r_foot": 0.06, "l_hip": 0.09, "r_hip": 0.09}
    for name, parent, _ in SOUP_HUMANOID_JOINTS:
        if parent is None or name == "head":
            continue
        parts.append(capsule_between(pos[parent], pos[name], radius[name], sections))
    head = trimesh.creation.icosphere(4, radius=0.12)
    head.apply_translation(pos["head"] + [0, 0.06, 0])
    parts.append(head)
    for side in (-1, 1):
        eye = trimesh.creation.icosphere(2, radius=0.02)
        eye.apply_translation(pos["head"] + [side * 0.045, 0.09, 0.105])
        parts.append(eye)
        foot = trimesh.creation.box([0.1, 0.06, 0.22])
        foot.apply_translation(pos["l_foot" if side > 0 else "r_foot"] + [0, -0.05, 0.06])
        parts.append(foot)
    return trimesh.util.concatenate(parts)
