"""Small known skeletons and a GLB validator helper for the tests."""

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

from volskel.rig import Skeleton

VALIDATOR = Path(__file__).resolve().parents[1] / "tools" / "gltf-validator" / "validate.mjs"


def chain_skeleton(n=4, step=1.0, axis=0, names=None):
    pos = np.zeros((n, 3))
    pos[:, axis] = np.arange(n) * step
    return Skeleton(names or [f"j{i}" for i in range(n)], pos, np.arange(n) - 1)


def biped():
    names = ["hips", "spine", "head", "l_leg", "l_foot", "r_leg", "r_foot"]
    pos = [[0, 1, 0], [0, 1.5, 0], [0, 2, 0], [0.2, 0.5, 0], [0.2, 0, 0.1], [-0.2, 0.5, 0], [-0.2, 0, 0.1]]
    return Skeleton(names, np.array(pos, float), [-1, 0, 1, 0, 3, 0, 5])


def with_weights(skel, vertices):
    d = np.linalg.norm(vertices[:, None] - skel.positions[None], axis=-1)
    w = np.exp(-4 * d)
    w[w < 0.05 * w.max(axis=1, keepdims=True)] = 0
    w /= w.sum(axis=1, keepdims=True)
    return Skeleton(skel.names, skel.positions, skel.parents, sp.csr_matrix(w))


def validate_gltf(path) -> dict:
    """The Khronos validator's issue summary (numErrors, numWarnings, messages)."""
    if shutil.which("node") is None:
        pytest.skip("node is not installed")
    if not (VALIDATOR.parent / "node_modules" / "gltf-validator").is_dir():
        pytest.fail("gltf-validator is not installed: run `npm ci --prefix tools/gltf-validator` (make test does)")
    r = subprocess.run(["node", str(VALIDATOR), str(path)], capture_output=True, text=True, check=True)
    return json.loads(r.stdout)["issues"]
