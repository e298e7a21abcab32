"""Skinned FBX / DAE / X (any format assimp reads with bones)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from ..errors import InputError, NoSkinError
from ..rig import Skeleton, reroot_forest, unique_names
from . import assimp


def read_assimp_rig(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, Skeleton]:
    """Read every mesh and its bones, in world space (each mesh's node transform applied).

    The bind pose comes from the bone offset matrices (inverse bind matrices):
    joint = mesh_node_world @ inverse(offset) applied to the origin. Parents follow the node tree
    (nearest ancestor node that is a bone; several roots are joined into one tree). Returns
    vertices (V,3), faces (F,3) and the Skeleton with (V,J) weights.
    """
    path = Path(path)
    try:
        scene = assimp.import_scene(str(path), assimp.TRIANGULATE | assimp.LIMIT_BONE_WEIGHTS)
    except ValueError as exc:
        raise InputError(f"could not read {path.name}: corrupted or unsupported file ({exc})") from None
    world = scene.world()
    mesh_world = {}
    for i, node in enumerate(scene.nodes):
        for m in node.meshes:
            mesh_world.setdefault(m, world[i])
    bone_index: dict[str, int] = {}
    bind: list[np.ndarray] = []
    verts, faces, rows, cols, vals = [], [], [], [], []
    offset = 0
    for mi, mesh in enumerate(scene.meshes):
        if not len(mesh.faces):
            continue
        W = mesh_world.get(mi, np.eye(4))
        verts.append(mesh.vertices @ W[:3, :3].T + W[:3, 3])
        faces.append(mesh.faces + offset)
        for bone in mesh.bones:
            if bone.name not in bone_index:
                bone_index[bone.name] = len(bind)
                bind.append(W @ np.linalg.inv(bone.offset))
            rows.append(bone.vertex_ids + offset)
            cols.append(np.full(len(bone.vertex_ids), bone_index[bone.name]))
            vals.append(bone.weights)
        offset += len(mesh.vertices)
    if not verts:
        raise InputError(f"{path.name}: the mesh has no faces")
    if not bind:
        raise NoSkinError(f"{path.name}: the file has no bones")
    names = list(bone_index)
    positions = np.array([b[:3, 3] for b in bind])
    node_of = {n.name: i for i, n in enumerate(scene.nodes)}
    parents = np.full(len(names), -1, dtype=np.int64)
    for j, name in enumerate(names):
        a = scene.nodes[node_of[name]].parent if name in node_of else -1
        while a >= 0 and scene.nodes[a].name not in bone_index:
            a = scene.nodes[a].parent
        parents[j] = bone_index[scene.nodes[a].name] if a >= 0 else -1
    parents = reroot_forest(parents, positions)
    weights = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                            shape=(offset, len(names))).tocsr()
    skel = Skeleton(unique_names(names), positions, parents, weights).validate()
    return np.concatenate(verts), np.concatenate(faces), skel
