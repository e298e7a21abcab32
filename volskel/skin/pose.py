"""Posing a skinned character: forward kinematics and linear blend skinning, over arrays.

Convention (glTF's, RigNet's and the datasets'): a joint's skin weight moves with that joint's
transform, and a joint rotates its whole subtree about its own rest position. The rest pose is
the bind pose, so a joint's world transform is also its skinning matrix.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.spatial.transform import Rotation

from ..rig import Skeleton


def forward_kinematics(skel: Skeleton, local_rotations: np.ndarray, root_translation=None) -> np.ndarray:
    """(J,4,4) world transforms (rest → posed): joint j turns its subtree about its rest position
    by ``local_rotations[j]`` ((J,3,3), in the rest frame's axes), composed down the tree; the
    root also moves by ``root_translation`` ((3,) or None). With (F,J,3,3) rotations and (F,3)
    translations, (F,J,4,4): F frames at once."""
    J = len(skel)
    R = np.asarray(local_rotations, dtype=np.float64)
    single = R.ndim == 3
    R = R.reshape(-1, J, 3, 3)
    L = np.tile(np.eye(4), (len(R), J, 1, 1))
    L[..., :3, :3] = R
    L[..., :3, 3] = skel.positions - np.einsum("fjab,jb->fja", R, skel.positions)
    if root_translation is not None:
        L[:, skel.root, :3, 3] += np.asarray(root_translation, dtype=np.float64).reshape(-1, 3)
    G = np.empty_like(L)
    for j in skel.depth_first():  # J small matrix products over all frames: the tree order is the loop
        p = skel.parents[j]
        G[:, j] = G[:, p] @ L[:, j] if p >= 0 else L[:, j]
    return G[0] if single else G


def posed_joints(skel: Skeleton, transforms: np.ndarray) -> np.ndarray:
    """(J,3) joint positions under (J,4,4) ``transforms`` (a joint moves with its own transform,
    which leaves its rest position where its parent's puts it); (F,J,3) under (F,J,4,4)."""
    return np.einsum("...jab,jb->...ja", transforms[..., :3, :3], skel.positions) + transforms[..., :3, 3]


def linear_blend(vertices: np.ndarray, weights, transforms: np.ndarray, fallback: int = 0) -> np.ndarray:
    """(V,3) posed vertices: Σ_j w_vj G_j v over (V,J) ``weights`` (sparse or dense, rows
    normalized here) and (J,4,4) ``transforms``; a vertex without weight follows joint
    ``fallback`` (the root). ``transforms`` may also be (P,J,4,4): then (P,V,3), P poses at once."""
    v = np.asarray(vertices, dtype=np.float64)
    W = sp.csr_matrix(weights, dtype=np.float64)
    total = np.asarray(W.sum(axis=1)).ravel()
    free = total <= 0
    W = sp.diags(np.where(free, 0.0, 1.0 / np.where(free, 1.0, total))) @ W
    if free.any():
        W = (W + sp.csr_matrix((np.ones(free.sum()), (np.flatnonzero(free), np.full(free.sum(), fallback))),
                               shape=W.shape)).tocsr()
    G = np.asarray(transforms, dtype=np.float64)
    single = G.ndim == 3
    G = G[None] if single else G
    P, J = G.shape[:2]
    # blend the 3x4 matrices per vertex, then apply: (V, P*12) = W (V,J) @ (J, P*12)
    M = W @ G[:, :, :3, :].transpose(1, 0, 2, 3).reshape(J, P * 12)
    M = M.reshape(len(v), P, 3, 4)
    out = np.einsum("vpab,vb->pva", M[..., :3], v) + M[..., 3].transpose(1, 0, 2)
    return out[0] if single else out


def random_local_rotations(n_joints: int, n_poses: int, max_degrees: float, seed: int = 0) -> np.ndarray:
    """(P,J,3,3) rotations about uniformly random axes by angles uniform in [0, max_degrees],
    from a fixed seed: the random poses the skinning metrics deform characters with."""
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=(n_poses, n_joints, 3))
    axis /= np.maximum(np.linalg.norm(axis, axis=-1, keepdims=True), 1e-12)
    angle = np.radians(rng.uniform(0.0, max_degrees, size=(n_poses, n_joints, 1)))
    return Rotation.from_rotvec((axis * angle).reshape(-1, 3)).as_matrix().reshape(n_poses, n_joints, 3, 3)


def pose(vertices: np.ndarray, skel: Skeleton, local_rotations: np.ndarray, root_translation=None
         ) -> tuple[np.ndarray, Skeleton]:
    """Linear blend skinning with the skeleton's own weights: posed (V,3) vertices and the posed
    skeleton (joints by forward kinematics, same weights). Vertices beyond the weights' rows, or
    without weight, follow the root."""
    if skel.weights is None:
        raise ValueError("posing needs skin weights")
    W = sp.csr_matrix(skel.weights)[: len(vertices)]
    if W.shape[0] < len(vertices):
        W = sp.vstack([W, sp.csr_matrix((len(vertices) - W.shape[0], len(skel)))]).tocsr()
    G = forward_kinematics(skel, local_rotations, root_translation)
    return linear_blend(vertices, W, G, fallback=skel.root), Skeleton(skel.names, posed_joints(skel, G),
                                                                     skel.parents, skel.weights)
