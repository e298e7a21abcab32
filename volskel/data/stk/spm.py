"""SuperTuxKart's binary mesh format (``.spm``, version 1): read, and write for test fixtures.

The layout follows the game's loader (``SPMeshLoader`` and ``GE::Armature`` in SuperTuxKart's
source); no library reads it, so it is parsed here with numpy. Little-endian throughout:

- ``"SP"``, a byte (version << 3 | kind: 0 space-partitioned, 1 animated "SPMA", 2 static), a
  byte of flags (normals, vertex colours, tangents), a 24-byte bounding box;
- materials: u16 count, each two u8-length-prefixed texture names;
- sectors: u16 count, each a u16 buffer count; a buffer is u32 vertices, u32 indices, u16
  material, then per vertex 3 float32 position, [u32 packed normal], [u8 colour id (+3 bytes
  unless 128)], [2 half-float uv, [2 more if the material has a second texture], [u32 tangent]],
  [skinned: 4 int16 joint indices, 4 half-float weights]; then u8 (≤ 255 vertices) or u16 indices;
- animated files end with u8 armature count, u16 bind frame and the armatures: u16 joints that
  deform, u16 joints, their u8-length-prefixed names, per joint a LocRotScale (10 float32:
  location, quaternion x y z w, scale) whose matrix is its inverse bind matrix, int16 parents,
  u16 frame count and per frame a u16 index and a LocRotScale per joint (its local pose).

Positions are in the game's left-handed frame (+y up, the kart facing +z); the vertices are the
mesh posed at the bind frame, the frame the loader skins from.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from ...errors import InputError


@dataclass
class SPMArmature:
    """names: J joint names; parents: (J,) int64, -1 for roots; inverse_bind: (J,4,4) the
    LocRotScale matrices of the file; frames: (F,) frame numbers; poses: (F,J,10) each joint's
    local location (3), quaternion x y z w (4) and scale (3) per frame; used: how many of the
    first joints deform the mesh."""

    names: list[str]
    parents: np.ndarray
    inverse_bind: np.ndarray
    frames: np.ndarray
    poses: np.ndarray
    used: int

    def world(self, frame: int) -> np.ndarray:
        """(J,4,4) every joint's world matrix at ``frame`` (the nearest stored frame at or before it)."""
        k = int(np.searchsorted(self.frames, frame, side="right") - 1) if len(self.frames) else -1
        local = locrotscale_matrices(self.poses[max(k, 0)])
        out = np.zeros_like(local)
        done = np.zeros(len(local), bool)

        def resolve(j: int) -> np.ndarray:
            if not done[j]:
                p = self.parents[j]
                out[j] = (resolve(p) if p >= 0 else np.eye(4)) @ local[j]
                done[j] = True
            return out[j]

        for j in range(len(local)):
            resolve(j)
        return out


@dataclass
class SPMesh:
    """vertices: (V,3) float64 (game frame, posed at the bind frame); faces: (F,3) int64;
    buffers: (V,) which mesh buffer (material) each vertex belongs to; textures: per buffer
    its first texture name; joints: (V,4) int64 indices into the deforming joints of all
    armatures in order (-1 none); weights: (V,4) float64; armatures; bind_frame."""

    vertices: np.ndarray
    faces: np.ndarray
    buffers: np.ndarray
    textures: list[str]
    joints: np.ndarray | None = None
    weights: np.ndarray | None = None
    armatures: list[SPMArmature] = field(default_factory=list)
    bind_frame: int = 0


def locrotscale_matrices(lrs: np.ndarray) -> np.ndarray:
    """(...,4,4) matrices T·R·S of (...,10) location, quaternion (x y z w), scale."""
    lrs = np.asarray(lrs, dtype=np.float64)
    shape = lrs.shape[:-1]
    flat = lrs.reshape(-1, 10)
    q = flat[:, 3:7]
    norm = np.linalg.norm(q, axis=1, keepdims=True)
    q = np.where(norm > 0, q / np.maximum(norm, 1e-300), [0.0, 0.0, 0.0, 1.0])
    m = np.tile(np.eye(4), (len(flat), 1, 1))
    m[:, :3, :3] = Rotation.from_quat(q).as_matrix() * flat[:, None, 7:10]
    m[:, :3, 3] = flat[:, :3]
    return m.reshape(*shape, 4, 4)


class _Reader:
    def __init__(self, data: bytes, source: str):
        self.data, self.at, self.source = data, 0, source

    def take(self, n: int) -> bytes:
        if self.at + n > len(self.data):
            raise InputError(f"{self.source}: truncated .spm file")
        out = self.data[self.at:self.at + n]
        self.at += n
        return out

    def unpack(self, fmt: str):
        values = struct.unpack("<" + fmt, self.take(struct.calcsize("<" + fmt)))
        return values[0] if len(values) == 1 else values

    def array(self, dtype, count: int) -> np.ndarray:
        dtype = np.dtype(dtype).newbyteorder("<")
        return np.frombuffer(self.take(dtype.itemsize * count), dtype=dtype).copy()

    def name(self) -> str:
        return self.take(self.unpack("B")).decode("latin-1")


def _read_coloured(r: _Reader, count: int, head: np.dtype, tail: np.dtype | None) -> dict:
    """Vertices with a colour: each record holds a colour id byte followed by 3 colour bytes
    unless the id is 128 (white), so records differ in length and must be walked one by one."""
    starts = np.zeros(count, np.int64)
    at = r.at
    for i in range(count):
        starts[i] = at
        at += head.itemsize
        at += 1 if r.data[at] == 128 else 4
        at += tail.itemsize if tail is not None else 0
    if at > len(r.data):
        raise InputError(f"{r.source}: truncated .spm file")
    raw = np.frombuffer(r.data, np.uint8)
    out = {name: None for name in head.names + (tail.names if tail is not None else ())}
    heads = raw[starts[:, None] + np.arange(head.itemsize)].copy().view(head).reshape(count)
    for name in head.names:
        out[name] = heads[name]
    if tail is not None:
        colour = np.where(raw[starts + head.itemsize] == 128, 1, 4)
        t0 = starts + head.itemsize + colour
        tails = raw[t0[:, None] + np.arange(tail.itemsize)].copy().view(tail).reshape(count)
        for name in tail.names:
            out[name] = tails[name]
    r.at = at
    return out


def parse_spm(data: bytes, source: str = "spm") -> SPMesh:
    r = _Reader(data, source)
    if r.take(2) != b"SP":
        raise InputError(f"{source}: not an .spm file")
    byte = r.unpack("B")
    if byte >> 3 != 1:
        raise InputError(f"{source}: unsupported .spm version {byte >> 3}")
    kind = byte & ~0x08
    if kind == 0:
        raise InputError(f"{source}: space-partitioned .spm (a track) is not a character")
    flags = r.unpack("B")
    normals, colours, tangents = bool(flags & 1), bool(flags >> 1 & 1), bool(flags >> 2 & 1)
    skinned = kind == 1
    r.take(24)
    textures = [(r.name(), r.name()) for _ in range(r.unpack("H"))]
    verts, faces, buffer_of, joints, weights, buffer_textures = [], [], [], [], [], []
    offset = 0
    for _ in range(r.unpack("H")):
        for _ in range(r.unpack("H")):
            n_vert, n_index, material = r.unpack("IIH")
            if material >= len(textures):
                raise InputError(f"{source}: material {material} of {len(textures)}")
            uv_one, uv_two = bool(textures[material][0]), bool(textures[material][1])
            head = [("pos", "<f4", 3)] + ([("normal", "<u4")] if normals else [])
            tail = []
            if uv_one:
                tail.append(("uv", "<u2", 2))
                if uv_two:
                    tail.append(("uv2", "<u2", 2))
                if tangents:
                    tail.append(("tangent", "<u4"))
            if skinned:
                tail += [("joint", "<i2", 4), ("weight", "<f2", 4)]
            if colours:
                rec = _read_coloured(r, n_vert, np.dtype(head), np.dtype(tail) if tail else None)
            else:
                rec = np.frombuffer(r.take(np.dtype(head + tail).itemsize * n_vert), dtype=np.dtype(head + tail))
            index = r.array(np.uint8 if n_vert <= 255 else np.uint16, n_index).astype(np.int64)
            if n_index % 3 or (index.size and index.max() >= n_vert):
                raise InputError(f"{source}: bad index buffer")
            verts.append(rec["pos"].astype(np.float64))
            faces.append(index.reshape(-1, 3) + offset)
            buffer_of.append(np.full(n_vert, len(buffer_textures)))
            buffer_textures.append(textures[material][0])
            if skinned:
                joints.append(rec["joint"].astype(np.int64))
                weights.append(rec["weight"].astype(np.float64))
            offset += n_vert
    mesh = SPMesh(np.concatenate(verts) if verts else np.zeros((0, 3)),
                  np.concatenate(faces) if faces else np.zeros((0, 3), np.int64),
                  np.concatenate(buffer_of) if buffer_of else np.zeros(0, np.int64), buffer_textures)
    if skinned:
        mesh.joints, mesh.weights = np.concatenate(joints), np.concatenate(weights)
        count = r.unpack("B")
        mesh.bind_frame = r.unpack("H")
        for _ in range(count):
            used, total = r.unpack("HH")
            names = [r.name() for _ in range(total)]
            inverse_bind = locrotscale_matrices(r.array(np.float32, 10 * total).reshape(total, 10))
            parents = r.array(np.int16, total).astype(np.int64)
            if (parents >= total).any() or (parents < -1).any() or not (parents == -1).any():
                raise InputError(f"{source}: bad armature parents")
            frames, poses = [], []
            for _ in range(r.unpack("H")):
                frames.append(r.unpack("H"))
                poses.append(r.array(np.float32, 10 * total).reshape(total, 10))
            mesh.armatures.append(SPMArmature(names, parents, inverse_bind, np.array(frames, np.int64),
                                              np.array(poses, np.float64).reshape(-1, total, 10), used))
    return mesh


def format_spm(vertices: np.ndarray, faces: np.ndarray, joints: np.ndarray, weights: np.ndarray,
               names: list[str], parents: np.ndarray, inverse_bind_lrs: np.ndarray, poses: np.ndarray,
               frames: list[int], bind_frame: int = 0, texture: str = "skin.png") -> bytes:
    """An animated .spm of one buffer and one armature (all joints deform): the inverse of
    :func:`parse_spm` for the fields it reads, to write test fixtures from known values.
    ``inverse_bind_lrs`` (J,10) and ``poses`` (F,J,10) are LocRotScale rows."""
    out = bytearray(b"SP")
    out += struct.pack("<BB", 1 << 3 | 1, 0)
    out += np.zeros(6, "<f4").tobytes()
    tex = texture.encode()
    out += struct.pack("<H", 1) + struct.pack("<B", len(tex)) + tex + struct.pack("<B", 0)
    out += struct.pack("<HH", 1, 1) + struct.pack("<IIH", len(vertices), 3 * len(faces), 0)
    rec = np.zeros(len(vertices), dtype=[("pos", "<f4", 3), ("uv", "<u2", 2), ("joint", "<i2", 4), ("weight", "<f2", 4)])
    rec["pos"], rec["joint"], rec["weight"] = vertices, joints, weights
    out += rec.tobytes()
    out += np.asarray(faces, "<u1" if len(vertices) <= 255 else "<u2").reshape(-1).tobytes()
    out += struct.pack("<BH", 1, bind_frame) + struct.pack("<HH", len(names), len(names))
    for n in names:
        out += struct.pack("<B", len(n)) + n.encode()
    out += np.asarray(inverse_bind_lrs, "<f4").tobytes() + np.asarray(parents, "<i2").tobytes()
    out += struct.pack("<H", len(frames))
    for f, pose in zip(frames, poses):
        out += struct.pack("<H", f) + np.asarray(pose, "<f4").tobytes()
    return bytes(out)
