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


def gltf_posed_vertices(path, time: float) -> np.ndarray:
    """(V,3) the first skinned primitive of a glTF/GLB at ``time`` seconds of its first animation,
    computed as an engine does, from the file alone (a second implementation to check the writer
    against): each channel's key at ``time`` (linear in translation, spherical in rotation, as
    the spec says), node matrices down the tree, joint world · inverse bind, the vertices blended."""
    import pygltflib as gl
    from scipy.spatial.transform import Rotation, Slerp

    from volskel.io.gltf import _accessor, _local_matrix
    from volskel.io.gltf_files import open_gltf

    g = open_gltf(path)
    doc, buffers = g.doc, g.buffers
    nodes = [gl.Node(**{k: getattr(n, k) for k in ("translation", "rotation", "scale", "matrix", "children")})
             for n in doc.nodes]
    anim = doc.animations[0]
    for ch in anim.channels:
        smp = anim.samplers[ch.sampler]
        t = _accessor(doc, buffers, smp.input)[:, 0].astype(np.float64)
        out = _accessor(doc, buffers, smp.output).astype(np.float64)
        if ch.target.path == "rotation":
            value = Slerp(t, Rotation.from_quat(out))([np.clip(time, t[0], t[-1])]).as_quat()[0]
        else:
            value = np.array([np.interp(time, t, out[:, k]) for k in range(out.shape[1])])
        setattr(nodes[ch.target.node], ch.target.path, value.tolist())
    parent = np.full(len(nodes), -1)
    for i, n in enumerate(nodes):
        for c in n.children or []:
            parent[c] = i
    world = [None] * len(nodes)

    def resolve(i):
        if world[i] is None:
            world[i] = (resolve(parent[i]) if parent[i] >= 0 else np.eye(4)) @ _local_matrix(nodes[i])
        return world[i]

    skin = doc.skins[0]
    ibm = _accessor(doc, buffers, skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1).astype(np.float64)
    joint = np.stack([resolve(n) for n in skin.joints]) @ ibm
    prim = doc.meshes[0].primitives[0]
    v = _accessor(doc, buffers, prim.attributes.POSITION).astype(np.float64)
    ji = _accessor(doc, buffers, prim.attributes.JOINTS_0).astype(np.int64)
    wi = _accessor(doc, buffers, prim.attributes.WEIGHTS_0).astype(np.float64)
    M = np.einsum("vk,vkab->vab", wi, joint[ji])
    return np.einsum("vab,vb->va", M, np.c_[v, np.ones(len(v))])[:, :3]
