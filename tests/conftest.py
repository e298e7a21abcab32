import numpy as np
import pytest
import trimesh

from volskel.io.mesh import validated_mesh


def as_mesh(m: trimesh.Trimesh) -> trimesh.Trimesh:
    return validated_mesh(m.vertices, m.faces)


@pytest.fixture(scope="session")
def sphere_features():
    """Features of a unit sphere (canonical radius 0.5) at 88³."""
    from volskel.features import compute_features

    m = as_mesh(trimesh.creation.icosphere(5, radius=1.0))
    return compute_features(m, grid=88)


@pytest.fixture(scope="session")
def capsule_features():
    """Features of a capsule along x: radius 0.1, total length 1 (canonical = input, shifted)."""
    from volskel.features import compute_features

    cap = trimesh.creation.capsule(height=0.8, radius=0.1, count=[96, 96])
    cap.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    return compute_features(as_mesh(cap), grid=88)


@pytest.fixture
def run_cli(capsys):
    """Run ``volskel ARGS`` in-process; returns (exit code, stdout, stderr)."""
    from volskel.cli import main

    def run(*args):
        code = main([str(a) for a in args])
        out, err = capsys.readouterr()
        return code, out, err

    return run
