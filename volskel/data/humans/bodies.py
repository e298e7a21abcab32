"""Human bodies from PyPI's ``anny`` (Apache-2.0 code, CC0 MakeHuman/MPFB2 data): one mesh per
phenotype, rigged at several levels of detail by MakeHuman's artists.

Every level shares the same mesh (MakeHuman's base mesh with eyes and tongue, 19,158 vertices):
only the joints and the skin weights differ, so a body gives paired samples of one shape rigged
coarse to fine. Anny's frame is z up, facing −y, metres; volskel's is +y up, +z front, the
character's left at +x: (x, y, z) → (x, z, −y), a rotation, so triangles keep their winding.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from ...arrays import referenced
from ...errors import MissingDependencyError
from ...rig import Skeleton

#: Level of detail -> anny's rig: MakeHuman's artist rigs, coarse to fine (bone counts as shipped;
#: weightless joints are dropped, as for every real rig).
LEVELS = {
    "cmu_mb": "cmu_mb",            # 31 bones: a thumb and one finger chain per hand
    "game_engine": "game_engine",  # 53: five fingers of three joints, Unreal-style names
    "mixamo": "mixamo",            # 52: the same body parts with Mixamo's names
    "default": "makehuman",        # 163: MakeHuman's full rig, toes, face and tongue
}
#: Anny's phenotype parameters, each sampled uniformly in [0, 1]: age 0 is a baby (about a year),
#: 1/3 a child, 2/3 a young adult, 1 an elder; gender 0 male, 1 female.
PHENOTYPES = ("gender", "age", "muscle", "weight", "height", "proportions")
#: Anny's axes in volskel's frame: new = old @ ANNY_TO_VOLSKEL.
ANNY_TO_VOLSKEL = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])


@dataclass
class Body:
    """vertices (V,3) float64 and faces (F,3) int64 in volskel's frame (metres); ``rigs``: level
    -> Skeleton with (V,J) weights; ``phenotype``: the anny parameters it was made from."""

    vertices: np.ndarray
    faces: np.ndarray
    rigs: dict[str, Skeleton]
    phenotype: dict[str, float]


def anny_cache() -> Path:
    """Where anny keeps the model data it builds (about 2 minutes and 0.9 GB per rig, once):
    ``$VOLSKEL_ANNY_CACHE``, else ``volskel/anny`` in the user's cache folder."""
    if os.environ.get("VOLSKEL_ANNY_CACHE"):
        return Path(os.environ["VOLSKEL_ANNY_CACHE"])
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "volskel" / "anny"


def load_models(levels=tuple(LEVELS)) -> dict:
    """{level: anny.Anny} on the CPU, built once into :func:`anny_cache` then loaded in < 1 s."""
    try:
        import anny
        import torch  # noqa: F401  (anny runs on torch)
        from anny.paths import set_anny_cache_path
    except ImportError as exc:
        raise MissingDependencyError("human bodies need anny and torch: pip install 'volskel[humans]'") from exc
    set_anny_cache_path(str(anny_cache()))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return {level: anny.Anny(rig=LEVELS[level], topology="makehuman") for level in levels}


def sample_phenotype(rng: np.random.Generator) -> dict[str, float]:
    """Uniform over anny's whole phenotype box (infants to elders, every build)."""
    return {k: round(float(rng.uniform(0.0, 1.0)), 4) for k in PHENOTYPES}


def _weights(model, n_vertices: int) -> sp.csr_matrix:
    idx = model.vertex_bone_indices.numpy()
    w = model.vertex_bone_weights.double().numpy()
    rows = np.repeat(np.arange(n_vertices), idx.shape[1])
    W = sp.csr_matrix((w.ravel(), (rows, idx.ravel())), shape=(n_vertices, len(model.bone_labels)))
    W.eliminate_zeros()
    return W


def artist_skeleton(names: list[str], heads: np.ndarray, parents: np.ndarray, weights: sp.csr_matrix) -> Skeleton:
    """The rig as volskel's datasets hold real rigs: a joint at each bone's head, weightless
    joints dropped (their children hang from the nearest kept ancestor; a weightless root with
    one kept child hands the root to it)."""
    skel = Skeleton(names, heads, parents, weights)
    mass = np.asarray(weights.sum(axis=0)).ravel()
    drop = mass <= 0
    while drop[skel.root]:
        kids = skel.children(skel.root)
        if len(kids) != 1:
            drop[skel.root] = False  # a branching helper root stays: the tree needs one root
            break
        r, k = skel.root, int(kids[0])
        parents = skel.parents.copy()
        parents[k] = -1
        parents[r] = k  # the helper hangs from its child for a moment, then goes like any other
        skel = Skeleton(skel.names, skel.positions, parents, skel.weights)
    return skel.without(np.flatnonzero(drop)) if drop.any() else skel


def make_body(models: dict, phenotype: dict[str, float]) -> Body:
    """The body of ``phenotype`` rigged at every level of ``models``."""
    import torch

    vertices = faces = None
    rigs = {}
    with torch.no_grad():
        for level, m in models.items():
            out = m(phenotype_kwargs={k: torch.tensor([v], dtype=m.dtype) for k, v in phenotype.items()})
            v = out["rest_vertices"][0].double().numpy() @ ANNY_TO_VOLSKEL
            if vertices is None:
                # the base mesh's helper geometry (5,408 of its 19,158 points: clothes and hair
                # proxies' cages) lies on no face: dropped, or it would count in every skin figure
                # and in the body's height
                used, faces = referenced(m.get_triangular_faces().numpy(), len(v), return_inverse=True)
                vertices = v[used]
            heads = out["rest_bone_heads"][0].double().numpy() @ ANNY_TO_VOLSKEL
            rigs[level] = artist_skeleton(list(m.bone_labels), heads, np.asarray(m.bone_parents),
                                          _weights(m, len(v))[used]).validate()
    return Body(vertices, faces, rigs, dict(phenotype))
