"""A minimal ctypes binding to the assimp C library (libassimp 4.x, 5.x and 6.x).

Why hand-written: pyassimp 5.2.5's ``aiBone`` lacks the ``mArmature``/``mNode`` fields that
assimp 5 builds have, so every skinned file crashes it (NULL pointer access), and impasse targets
the 5.4 layout and segfaults on Debian's 5.2. Only the few structs volskel reads are declared
here, field by field from assimp's ``mesh.h`` / ``scene.h``; nothing past the last field used.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
from ctypes import POINTER, Structure, c_char, c_char_p, c_float, c_uint, c_void_p
from dataclasses import dataclass, field

import numpy as np

from ..errors import MissingDependencyError

# postprocess.h
TRIANGULATE = 0x8
JOIN_IDENTICAL_VERTICES = 0x2
LIMIT_BONE_WEIGHTS = 0x200
PRE_TRANSFORM_VERTICES = 0x100
SORT_BY_PTYPE = 0x8000


class _String(Structure):
    _fields_ = [("length", c_uint), ("data", c_char * 1024)]

    def text(self) -> str:
        return self.data[: self.length].decode("utf-8", "replace")


class _Matrix4(Structure):
    _fields_ = [("m", c_float * 16)]  # row-major a1..a4, b1..b4, ...


class _Vec3(Structure):
    _fields_ = [("x", c_float), ("y", c_float), ("z", c_float)]


class _Face(Structure):
    _fields_ = [("mNumIndices", c_uint), ("mIndices", POINTER(c_uint))]


class _VertexWeight(Structure):
    _fields_ = [("mVertexId", c_uint), ("mWeight", c_float)]


class _Bone5(Structure):
    _fields_ = [("mName", _String), ("mNumWeights", c_uint), ("mArmature", c_void_p), ("mNode", c_void_p),
                ("mWeights", POINTER(_VertexWeight)), ("mOffsetMatrix", _Matrix4)]


class _Bone4(Structure):
    _fields_ = [("mName", _String), ("mNumWeights", c_uint), ("mWeights", POINTER(_VertexWeight)),
                ("mOffsetMatrix", _Matrix4)]


class _Mesh(Structure):
    _fields_ = [("mPrimitiveTypes", c_uint), ("mNumVertices", c_uint), ("mNumFaces", c_uint),
                ("mVertices", POINTER(_Vec3)), ("mNormals", c_void_p), ("mTangents", c_void_p),
                ("mBitangents", c_void_p), ("mColors", c_void_p * 8), ("mTextureCoords", c_void_p * 8),
                ("mNumUVComponents", c_uint * 8), ("mFaces", POINTER(_Face)), ("mNumBones", c_uint),
                ("mBones", POINTER(c_void_p)), ("mMaterialIndex", c_uint), ("mName", _String)]


class _Node(Structure):
    pass


_Node._fields_ = [("mName", _String), ("mTransformation", _Matrix4), ("mParent", POINTER(_Node)),
                  ("mNumChildren", c_uint), ("mChildren", POINTER(POINTER(_Node))),
                  ("mNumMeshes", c_uint), ("mMeshes", POINTER(c_uint))]


class _Scene(Structure):
    _fields_ = [("mFlags", c_uint), ("mRootNode", POINTER(_Node)), ("mNumMeshes", c_uint),
                ("mMeshes", POINTER(POINTER(_Mesh)))]


_LIB = None


def _wheel_libraries() -> list[str]:
    """libassimp from PyPI's ``cmeel-assimp`` wheel (a dependency of volskel): it installs under
    ``<site-packages>/cmeel.prefix/lib``. The system library is the fallback."""
    import sys
    from pathlib import Path

    out = []
    for entry in sys.path:
        lib = Path(entry or ".") / "cmeel.prefix" / "lib"
        for name in ("libassimp.so", "libassimp.dylib"):
            if (lib / name).exists():
                out.append(str(lib / name))
    return out


def library():
    """The loaded libassimp (``$VOLSKEL_ASSIMP_LIB`` overrides the search); raises
    MissingDependencyError naming the package to install when it is absent."""
    global _LIB
    if _LIB is not None:
        return _LIB
    names = [os.environ.get("VOLSKEL_ASSIMP_LIB"), *_wheel_libraries(), ctypes.util.find_library("assimp"),
             "libassimp.so.5", "libassimp.so", "libassimp.dylib", "assimp-vc143-mt.dll"]
    for name in filter(None, names):
        try:
            lib = ctypes.CDLL(name)
            break
        except OSError:
            continue
    else:
        raise MissingDependencyError(
            "this format is read through the assimp library, which is not installed "
            "(pip install cmeel-assimp, or Debian/Ubuntu: apt-get install libassimp5)")
    lib.aiImportFile.restype = POINTER(_Scene)
    lib.aiImportFile.argtypes = [c_char_p, c_uint]
    lib.aiReleaseImport.argtypes = [POINTER(_Scene)]
    lib.aiGetErrorString.restype = c_char_p
    lib.aiGetVersionMajor.restype = c_uint
    lib.aiExportScene.argtypes = [POINTER(_Scene), c_char_p, c_char_p, c_uint]
    lib.aiExportScene.restype = ctypes.c_int
    _LIB = lib
    return lib


@dataclass
class AssimpBone:
    name: str
    offset: np.ndarray          # (4,4) mesh space -> bone space in the bind pose
    vertex_ids: np.ndarray      # (W,) int64
    weights: np.ndarray         # (W,) float64


@dataclass
class AssimpMesh:
    vertices: np.ndarray        # (V,3) float64, mesh space
    faces: np.ndarray           # (F,3) int64 (non-triangles dropped)
    bones: list[AssimpBone] = field(default_factory=list)


@dataclass
class AssimpNode:
    name: str
    transform: np.ndarray       # (4,4) local
    parent: int                 # index into the node list, -1 at the root
    meshes: list[int]


@dataclass
class AssimpScene:
    meshes: list[AssimpMesh]
    nodes: list[AssimpNode]     # depth-first, parents before children

    def world(self) -> list[np.ndarray]:
        out: list[np.ndarray] = []
        for n in self.nodes:
            out.append((out[n.parent] if n.parent >= 0 else np.eye(4)) @ n.transform)
        return out


def _matrix(m: _Matrix4) -> np.ndarray:
    return np.array(m.m[:], dtype=np.float64).reshape(4, 4)


def import_scene(path: str, flags: int = TRIANGULATE) -> AssimpScene:
    """Read a file with assimp into plain numpy arrays; raises ValueError with assimp's message."""
    lib = library()
    bone_type = _Bone5 if lib.aiGetVersionMajor() >= 5 else _Bone4
    ptr = lib.aiImportFile(os.fsencode(path), flags)
    if not ptr:
        raise ValueError((lib.aiGetErrorString() or b"assimp could not read the file").decode("utf-8", "replace"))
    try:
        sc = ptr.contents
        meshes = []
        for i in range(sc.mNumMeshes):
            m = sc.mMeshes[i].contents
            nv = m.mNumVertices
            v = np.ctypeslib.as_array(ctypes.cast(m.mVertices, POINTER(c_float)), shape=(nv * 3,)).reshape(nv, 3).astype(np.float64) if nv else np.zeros((0, 3))
            tris = [m.mFaces[k] for k in range(m.mNumFaces)]
            f = np.array([[t.mIndices[0], t.mIndices[1], t.mIndices[2]] for t in tris if t.mNumIndices == 3], dtype=np.int64).reshape(-1, 3)
            bones = []
            for b in range(m.mNumBones):
                bone = ctypes.cast(m.mBones[b], POINTER(bone_type)).contents
                nw = bone.mNumWeights
                if nw:
                    raw = np.ctypeslib.as_array(ctypes.cast(bone.mWeights, POINTER(c_uint)), shape=(nw * 2,))
                    ids = raw[0::2].astype(np.int64)
                    ws = raw[1::2].copy().view(np.float32).astype(np.float64)
                else:
                    ids, ws = np.zeros(0, np.int64), np.zeros(0)
                bones.append(AssimpBone(bone.mName.text(), _matrix(bone.mOffsetMatrix), ids, ws))
            meshes.append(AssimpMesh(v, f, bones))
        nodes: list[AssimpNode] = []
        stack = [(sc.mRootNode, -1)]
        while stack:
            nptr, parent = stack.pop()
            n = nptr.contents
            nodes.append(AssimpNode(n.mName.text(), _matrix(n.mTransformation), parent,
                                    [n.mMeshes[k] for k in range(n.mNumMeshes)]))
            me = len(nodes) - 1
            for c in reversed(range(n.mNumChildren)):
                stack.append((n.mChildren[c], me))
        return AssimpScene(meshes, nodes)
    finally:
        lib.aiReleaseImport(ptr)


def convert(src: str, dst: str, format_id: str, flags: int = 0) -> None:
    """Convert a file with assimp's exporters (e.g. 'collada', 'x', 'fbx'); used by tests to make
    skinned fixtures of formats volskel only reads."""
    lib = library()
    ptr = lib.aiImportFile(os.fsencode(src), flags)
    if not ptr:
        raise ValueError(lib.aiGetErrorString().decode())
    try:
        if lib.aiExportScene(ptr, format_id.encode(), os.fsencode(dst), 0) != 0:
            raise ValueError(f"assimp could not export {format_id}: {lib.aiGetErrorString().decode()}")
    finally:
        lib.aiReleaseImport(ptr)
