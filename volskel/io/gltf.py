"""Skinned glTF 2.0 / GLB rigs: write (pygltflib) and read.

Written files hold the mesh, the joint node hierarchy and, when the skeleton has skin weights, a
skin with inverse bind matrices and JOINTS_0 / WEIGHTS_0 (at most 4 influences per vertex,
normalized). Each joint node is rotated so that its local +Y axis points at its child
(:func:`volskel.rig.bone_frames`): Blender draws every bone from its joint to its child, and an
animator's rotation about a bone's X bends the limb in the character's sagittal plane. They pass the Khronos glTF validator with no errors
and open in Blender, three.js, Unity (glTFast) and Godot.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pygltflib as gl
import scipy.sparse as sp
from scipy.spatial.transform import Rotation

from ..errors import InputError, NoSkinError
from ..rig import Animation, Skeleton, bone_frames, reroot_forest, unique_names
from ..util import write_bytes_atomic
from .gltf_files import COMPONENTS, open_gltf

MAX_INFLUENCES = 4


def top_influences(weights: sp.csr_matrix, k: int = MAX_INFLUENCES) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` largest weights per vertex of (V,J) ``weights``, renormalized.

    Returns joints (V,k) int64 and weights (V,k) float32 rows summing to 1 (vertices with no
    weight at all go wholly to joint 0, the caller's fallback). Unused slots: joint 0, weight 0.
    """
    dense = np.asarray(weights.todense()) if sp.issparse(weights) else np.asarray(weights)
    k = min(k, dense.shape[1])
    idx = np.argsort(-dense, axis=1, kind="stable")[:, :k]
    w = np.take_along_axis(dense, idx, axis=1)
    w = np.where(w > 1e-6, w, 0.0)
    total = w.sum(axis=1, keepdims=True)
    none = total[:, 0] <= 0
    w[none] = 0.0
    w[none, 0] = 1.0
    idx[none, 0] = 0
    total[none] = 1.0
    w = (w / total).astype(np.float32)
    idx = np.where(w > 0, idx, 0)
    # make each row sum to 1 in float32 exactly enough for validators: fix the largest slot
    w[:, 0] += np.float32(1.0) - w.sum(axis=1, dtype=np.float32)
    pad = MAX_INFLUENCES - k
    if pad:
        idx = np.pad(idx, ((0, 0), (0, pad)))
        w = np.pad(w, ((0, 0), (0, pad)))
    return idx.astype(np.int64), w


def _vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    tri = vertices[faces]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # area-weighted
    vn = np.zeros_like(vertices)
    for i in range(3):
        np.add.at(vn, faces[:, i], fn)
    length = np.linalg.norm(vn, axis=1, keepdims=True)
    vn = np.where(length > 1e-20, vn / np.maximum(length, 1e-300), [[0.0, 1.0, 0.0]])
    return vn.astype(np.float32)


class _Builder:
    """Accumulates one binary buffer with aligned buffer views and accessors."""

    def __init__(self, doc: gl.GLTF2):
        self.doc, self.blob = doc, bytearray()

    def add(self, array: np.ndarray, component: int, kind: str, target: int | None = None, minmax: bool = False) -> int:
        data = np.ascontiguousarray(array)
        while len(self.blob) % 4:
            self.blob.append(0)
        offset = len(self.blob)
        self.blob.extend(data.tobytes())
        self.doc.bufferViews.append(gl.BufferView(buffer=0, byteOffset=offset, byteLength=data.nbytes, target=target))
        acc = gl.Accessor(bufferView=len(self.doc.bufferViews) - 1, componentType=component,
                          count=len(data), type=kind)
        if minmax:
            flat = data.reshape(len(data), -1)
            acc.min, acc.max = flat.min(axis=0).tolist(), flat.max(axis=0).tolist()
        self.doc.accessors.append(acc)
        return len(self.doc.accessors) - 1


def _quaternions(rotations: np.ndarray) -> np.ndarray:
    """(F,...,4) x, y, z, w of (F,...,3,3) rotations, each track's sign kept continuous from frame
    to frame (q and -q are one rotation; a flip between keys would make an engine's slerp spin)."""
    q = Rotation.from_matrix(rotations.reshape(-1, 3, 3)).as_quat().reshape(rotations.shape[:-2] + (4,))
    flip = np.cumsum(np.r_[np.zeros((1,) + q.shape[1:-1]), (q[1:] * q[:-1]).sum(-1) < 0], axis=0) % 2
    return np.where(flip[..., None] == 1, -q, q)


def _add_animation(doc: gl.GLTF2, b: "_Builder", skeleton: Skeleton, frames: np.ndarray, base: int,
                   animation: Animation) -> None:
    """One clip: every joint node's rotation and the root's translation, a key per frame (LINEAR).
    A node's local rotation is its parent's rest frame⁻¹ · the joint's local rotation · its own rest
    frame (:func:`volskel.skin.pose.forward_kinematics`'s rotations are in the rig's axes)."""
    R = np.asarray(animation.local_rotations, dtype=np.float64)
    parents = skeleton.parents
    parent_frames = np.where((parents >= 0)[:, None, None], frames[np.maximum(parents, 0)], np.eye(3))
    local = np.swapaxes(parent_frames, -1, -2)[None] @ R @ frames[None]  # (F,J,3,3)
    quats = _quaternions(local).astype(np.float32)
    times = (np.arange(len(R)) * animation.frame_time).astype(np.float32)
    t_acc = b.add(times, gl.FLOAT, gl.SCALAR, minmax=True)
    samplers, channels = [], []
    for j in range(len(skeleton)):
        samplers.append(gl.AnimationSampler(input=t_acc, output=b.add(quats[:, j], gl.FLOAT, gl.VEC4),
                                            interpolation="LINEAR"))
        channels.append(gl.AnimationChannel(sampler=len(samplers) - 1,
                                            target=gl.AnimationChannelTarget(node=base + j, path="rotation")))
    root = skeleton.root
    moved = (skeleton.positions[root] + np.asarray(animation.root_translation)).astype(np.float32)
    samplers.append(gl.AnimationSampler(input=t_acc, output=b.add(moved, gl.FLOAT, gl.VEC3), interpolation="LINEAR"))
    channels.append(gl.AnimationChannel(sampler=len(samplers) - 1,
                                        target=gl.AnimationChannelTarget(node=base + root, path="translation")))
    doc.animations.append(gl.Animation(name=animation.name, samplers=samplers, channels=channels))


def gltf_document(vertices: np.ndarray, faces: np.ndarray, skeleton: Skeleton | None, name: str = "character",
                  character: np.ndarray | None = None, animation: Animation | None = None) -> gl.GLTF2:
    """A glTF document (with its binary blob set) of a mesh (V,3)/(F,3) and its skeleton, both in
    the same frame. The skin is written only when the skeleton has weights. ``character`` (3,3):
    rows are the character's left, up and front axes in that frame (default +x, +y, +z), for
    the bones' roll. ``animation``: a clip of the skeleton's joints, written with it."""
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    doc = gl.GLTF2(asset=gl.Asset(version="2.0", generator="volskel"))
    doc.scene = 0
    b = _Builder(doc)
    attrs = gl.Attributes(POSITION=b.add(vertices.astype(np.float32), gl.FLOAT, gl.VEC3, gl.ARRAY_BUFFER, minmax=True),
                          NORMAL=b.add(_vertex_normals(vertices, faces), gl.FLOAT, gl.VEC3, gl.ARRAY_BUFFER))
    skinned = skeleton is not None and skeleton.weights is not None
    if skinned:
        W = skeleton.weights
        if W.shape[0] < len(vertices):
            W = sp.vstack([W, sp.csr_matrix((len(vertices) - W.shape[0], W.shape[1]))]).tocsr()
        # vertices that no joint moves follow the root
        idx, w = top_influences(W[: len(vertices)])
        idx[np.asarray(W[: len(vertices)].sum(axis=1)).ravel() <= 0, 0] = skeleton.root
        jtype = gl.UNSIGNED_BYTE if len(skeleton) <= 255 else gl.UNSIGNED_SHORT
        attrs.JOINTS_0 = b.add(idx.astype(np.uint8 if jtype == gl.UNSIGNED_BYTE else np.uint16), jtype, gl.VEC4, gl.ARRAY_BUFFER)
        attrs.WEIGHTS_0 = b.add(w, gl.FLOAT, gl.VEC4, gl.ARRAY_BUFFER)
    index_type = (np.uint16, gl.UNSIGNED_SHORT) if len(vertices) < 65535 else (np.uint32, gl.UNSIGNED_INT)
    indices = b.add(faces.astype(index_type[0]).reshape(-1), index_type[1], gl.SCALAR, gl.ELEMENT_ARRAY_BUFFER, minmax=True)
    doc.meshes.append(gl.Mesh(name=name, primitives=[gl.Primitive(attributes=attrs, indices=indices, mode=gl.TRIANGLES)]))
    mesh_node = gl.Node(name=name, mesh=0)
    doc.nodes.append(mesh_node)
    roots = [0]
    if skeleton is not None:
        skeleton.validate()
        base = len(doc.nodes)
        frames = bone_frames(skeleton, character)
        for j in range(len(skeleton)):
            p = skeleton.parents[j]
            # local = parent's world frame⁻¹ · own world frame
            rot = frames[p].T @ frames[j] if p >= 0 else frames[j]
            t = frames[p].T @ (skeleton.positions[j] - skeleton.positions[p]) if p >= 0 else skeleton.positions[j]
            quat = Rotation.from_matrix(rot).as_quat()  # x, y, z, w as glTF stores it
            kids = [base + int(c) for c in skeleton.children(j)]
            doc.nodes.append(gl.Node(name=skeleton.names[j], translation=t.tolist(), rotation=quat.tolist(),
                                     children=kids or None))
        roots.append(base + skeleton.root)
        if skinned:
            inverse_bind = np.tile(np.eye(4), (len(skeleton), 1, 1))  # [R | p]⁻¹ = [Rᵀ | -Rᵀp]
            inverse_bind[:, :3, :3] = frames.transpose(0, 2, 1)
            inverse_bind[:, :3, 3] = -np.einsum("jba,jb->ja", frames, skeleton.positions)
            ibm = inverse_bind.transpose(0, 2, 1).astype(np.float32)  # glTF stores column-major
            acc = b.add(ibm.reshape(len(skeleton), 16), gl.FLOAT, gl.MAT4)
            doc.skins.append(gl.Skin(name=f"{name}_skin", joints=list(range(base, base + len(skeleton))),
                                     skeleton=base + skeleton.root, inverseBindMatrices=acc))
            mesh_node.skin = 0
        if animation is not None:
            _add_animation(doc, b, skeleton, frames, base, animation)
    doc.scenes.append(gl.Scene(name=name, nodes=roots))
    doc.buffers.append(gl.Buffer(byteLength=len(b.blob)))
    doc.set_binary_blob(bytes(b.blob))
    return doc


def write_glb(path: str | os.PathLike, vertices: np.ndarray, faces: np.ndarray, skeleton: Skeleton | None,
              name: str = "character", character: np.ndarray | None = None, animation: Animation | None = None) -> None:
    """Write a GLB (binary glTF) atomically; see :func:`gltf_document`."""
    doc = gltf_document(vertices, faces, skeleton, name, character, animation)
    write_bytes_atomic(path, b"".join(doc.save_to_bytes()))


# ----------------------------------------------------------------------------- reading
_DTYPES = {gl.BYTE: np.int8, gl.UNSIGNED_BYTE: np.uint8, gl.SHORT: np.int16, gl.UNSIGNED_SHORT: np.uint16,
           gl.UNSIGNED_INT: np.uint32, gl.FLOAT: np.float32}


def _accessor(doc: gl.GLTF2, buffers: list[bytes], index: int) -> np.ndarray:
    acc = doc.accessors[index]
    dtype = np.dtype(_DTYPES[acc.componentType])
    width = COMPONENTS[acc.type]
    if acc.bufferView is None:
        return np.zeros((acc.count, width), dtype)
    view = doc.bufferViews[acc.bufferView]
    data = buffers[view.buffer]
    start = (view.byteOffset or 0) + (acc.byteOffset or 0)
    stride = view.byteStride or dtype.itemsize * width
    raw = np.frombuffer(data, dtype=np.uint8, count=stride * (acc.count - 1) + dtype.itemsize * width, offset=start)
    rows = np.lib.stride_tricks.as_strided(raw, shape=(acc.count, dtype.itemsize * width), strides=(stride, 1))
    out = np.ascontiguousarray(rows).view(dtype).reshape(acc.count, width)
    if acc.normalized and dtype.kind in "iu":
        out = out.astype(np.float64) / np.iinfo(dtype).max
    return out


def _local_matrix(node: gl.Node) -> np.ndarray:
    if node.matrix is not None:
        return np.asarray(node.matrix, dtype=np.float64).reshape(4, 4).T
    m = np.eye(4)
    if node.rotation is not None:
        x, y, z, w = node.rotation
        m[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    if node.scale is not None:
        m[:3, :3] = m[:3, :3] * np.asarray(node.scale)
    if node.translation is not None:
        m[:3, 3] = node.translation
    return m


def _global_matrices(doc: gl.GLTF2) -> tuple[np.ndarray, np.ndarray]:
    """(nodes,4,4) world matrices and (nodes,) parent node index (-1 at scene roots)."""
    n = len(doc.nodes)
    parent = np.full(n, -1)
    for i, node in enumerate(doc.nodes):
        for c in node.children or []:
            parent[c] = i
    world = np.zeros((n, 4, 4))
    done = np.zeros(n, bool)

    def resolve(i):
        if not done[i]:
            world[i] = (resolve(parent[i]) if parent[i] >= 0 else np.eye(4)) @ _local_matrix(doc.nodes[i])
            done[i] = True
        return world[i]

    for i in range(n):
        resolve(i)
    return world, parent


def skinned_rest_pose(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """What an engine computes at rest from a skinned glTF/GLB's first skin and primitive: the
    joints' (J,4,4) world matrices from the node tree, their (J,4,4) inverse binds, (J,) parents
    (the nearest ancestor that is a joint, -1 at roots), the (V,3) vertices and the (V,3)
    vertices skinned with their JOINTS_0/WEIGHTS_0 (the mesh itself when the rig is consistent)."""
    gltf = open_gltf(path)
    doc, buffers = gltf.doc, gltf.buffers
    world, node_parent = _global_matrices(doc)
    joints = list(doc.skins[0].joints)
    where = {n: j for j, n in enumerate(joints)}
    parents = np.array([where.get(int(node_parent[n]), -1) for n in joints], dtype=np.int64)
    ibm = _accessor(doc, buffers, doc.skins[0].inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1).astype(np.float64)
    prim = doc.meshes[0].primitives[0]
    v = _accessor(doc, buffers, prim.attributes.POSITION).astype(np.float64)
    ji = _accessor(doc, buffers, prim.attributes.JOINTS_0).astype(np.int64)
    wi = _accessor(doc, buffers, prim.attributes.WEIGHTS_0).astype(np.float64)
    skinning = np.einsum("vk,vkab->vab", wi, (world[joints] @ ibm)[ji])
    rest = np.einsum("vab,vb->va", skinning, np.c_[v, np.ones(len(v))])[:, :3]
    return world[joints], ibm, parents, v, rest


def read_gltf_rig(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, Skeleton]:
    """Read a skinned glTF/GLB: the first skinned mesh (all its primitives) and its skin.

    Returns vertices (V,3) and faces (F,3) in the mesh's bind space and the Skeleton in the same
    space: joint positions from the inverse bind matrices (the bind pose), parents from the node
    tree (nearest ancestor that is a joint; several roots are joined into one tree), and (V,J)
    weights from JOINTS_0/WEIGHTS_0.
    """
    path = Path(path)
    try:
        gltf = open_gltf(path)
    except OSError as exc:
        raise InputError(f"could not read {path.name}: {exc.strerror or exc}") from None
    doc, buffers = gltf.doc, gltf.buffers
    if not doc.skins:
        raise NoSkinError(f"{path.name}: the glTF file has no skin")
    world, node_parent = _global_matrices(doc)
    skin_index = next((n.skin for n in doc.nodes if n.skin is not None and n.mesh is not None), 0)
    skin = doc.skins[skin_index]
    joints = list(skin.joints)
    if skin.inverseBindMatrices is not None:
        ibm = _accessor(doc, buffers, skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
        bind = np.linalg.inv(ibm.astype(np.float64))
    else:
        bind = world[joints]
    positions = bind[:, :3, 3]
    where = {node: j for j, node in enumerate(joints)}
    parents = np.full(len(joints), -1, dtype=np.int64)
    for j, node in enumerate(joints):
        a = node_parent[node]
        while a >= 0 and a not in where:
            a = node_parent[a]
        parents[j] = where[a] if a >= 0 else -1
    parents = reroot_forest(parents, positions)
    names = unique_names([doc.nodes[n].name or f"joint_{j}" for j, n in enumerate(joints)])
    mesh_node = next((n for n in doc.nodes if n.skin == skin_index and n.mesh is not None), None)
    verts, faces, rows, cols, vals = [], [], [], [], []
    offset = 0
    for prim in doc.meshes[mesh_node.mesh].primitives if mesh_node is not None else []:
        v = _accessor(doc, buffers, prim.attributes.POSITION).astype(np.float64)
        if prim.indices is not None:
            f = _accessor(doc, buffers, prim.indices).reshape(-1, 3).astype(np.int64)
        else:
            f = np.arange(len(v)).reshape(-1, 3)
        if prim.attributes.JOINTS_0 is not None and prim.attributes.WEIGHTS_0 is not None:
            ji = _accessor(doc, buffers, prim.attributes.JOINTS_0).astype(np.int64)
            wi = _accessor(doc, buffers, prim.attributes.WEIGHTS_0).astype(np.float64)
            nz = wi > 0
            rows.append(np.nonzero(nz)[0] + offset)
            cols.append(ji[nz])
            vals.append(wi[nz])
        verts.append(v)
        faces.append(f + offset)
        offset += len(v)
    if not verts:
        raise InputError(f"{path.name}: the skinned mesh has no triangles")
    weights = None
    if rows:
        W = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(offset, len(joints)))
        weights = W.tocsr()  # duplicates (same joint twice in a vertex) are summed
    skel = Skeleton(names, positions, parents, weights).validate()
    return np.concatenate(verts), np.concatenate(faces), skel
