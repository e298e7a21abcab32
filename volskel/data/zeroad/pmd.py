"""The PMD v4 model format of 0 A.D.'s engine (little-endian).

    "PSMD", u32 version, u32 data_size (= file size - 12)
    u32 nVerts, u32 nUVsets; per vertex: f32 pos[3], f32 normal[3], f32 uv[nUVsets][2],
                                           u8 bone[4] (0xFF = none), f32 weight[4]
    u32 nFaces; per face: u16 index[3]
    u32 nBones; per bone: f32 translation[3], f32 quaternion[4] (x y z w), model space, bind pose
    u32 nProps; per prop: u32 name length, name, f32 translation[3], f32 quaternion[4], u8 bone
Parsing must end exactly at the end of the data.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

from ...errors import InputError


@dataclass
class PMD:
    """positions (V,3), normals (V,3), uvs (V,U,2) float32; bone_index (V,4) int (-1 = none);
    bone_weight (V,4) float32; faces (F,3) int64; bone_translation (B,3) and bone_rotation (B,4)
    (quaternion x y z w) float64 in model space; props: list of (name, translation, rotation, bone)."""

    version: int
    positions: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray
    bone_index: np.ndarray
    bone_weight: np.ndarray
    faces: np.ndarray
    bone_translation: np.ndarray
    bone_rotation: np.ndarray
    props: list


def parse_pmd(data: bytes, source: str = "pmd") -> PMD:
    """Parse PMD bytes; raises InputError on a bad header, a short file or trailing bytes."""
    if len(data) < 12 or data[:4] != b"PSMD":
        raise InputError(f"{source}: not a PMD file")
    version, size = struct.unpack_from("<II", data, 4)
    if version != 4:
        raise InputError(f"{source}: PMD version {version} is not supported (only 4)")
    if size != len(data) - 12:
        raise InputError(f"{source}: PMD data size {size} does not match the file ({len(data) - 12})")
    try:
        off = 12
        n_verts, n_uv = struct.unpack_from("<II", data, off)
        off += 8
        vdt = np.dtype([("pos", "<f4", 3), ("nrm", "<f4", 3), ("uv", "<f4", (n_uv, 2)) if n_uv else ("uv", "<f4", (0, 2)),
                        ("bone", "u1", 4), ("w", "<f4", 4)])
        verts = np.frombuffer(data, vdt, n_verts, off)
        off += vdt.itemsize * n_verts
        (n_faces,) = struct.unpack_from("<I", data, off)
        off += 4
        faces = np.frombuffer(data, "<u2", 3 * n_faces, off).reshape(-1, 3).astype(np.int64)
        off += 6 * n_faces
        (n_bones,) = struct.unpack_from("<I", data, off)
        off += 4
        bones = np.frombuffer(data, "<f4", 7 * n_bones, off).reshape(-1, 7).astype(np.float64)
        off += 28 * n_bones
        (n_props,) = struct.unpack_from("<I", data, off)
        off += 4
        props = []
        for _ in range(n_props):
            (n,) = struct.unpack_from("<I", data, off)
            name = data[off + 4: off + 4 + n].decode("latin-1")
            off += 4 + n
            vals = struct.unpack_from("<7fB", data, off)
            off += 29
            props.append((name, np.array(vals[:3]), np.array(vals[3:7]), vals[7]))
    except struct.error:
        raise InputError(f"{source}: truncated PMD file") from None
    except ValueError:
        raise InputError(f"{source}: truncated PMD file") from None
    if off != len(data):
        raise InputError(f"{source}: PMD parsing ended at byte {off}, not at the end ({len(data)})")
    bone = verts["bone"].astype(np.int64)
    bone[bone == 0xFF] = -1
    if len(faces) and faces.max() >= n_verts:
        raise InputError(f"{source}: face index out of range")
    return PMD(version, verts["pos"].astype(np.float64), verts["nrm"].astype(np.float64), verts["uv"].copy(),
               bone, verts["w"].copy(), faces, bones[:, :3], bones[:, 3:], props)


def write_pmd(pmd: PMD) -> bytes:
    """Serialize a PMD (used by tests to build fixtures from known values)."""
    n_uv = pmd.uvs.shape[1] if pmd.uvs.ndim == 3 else 0
    body = bytearray(struct.pack("<II", len(pmd.positions), n_uv))
    bone = np.where(pmd.bone_index < 0, 0xFF, pmd.bone_index).astype(np.uint8)
    for v in range(len(pmd.positions)):
        body += struct.pack("<6f", *pmd.positions[v], *pmd.normals[v])
        body += pmd.uvs[v].astype("<f4").tobytes() if n_uv else b""
        body += bytes(bone[v]) + struct.pack("<4f", *pmd.bone_weight[v])
    body += struct.pack("<I", len(pmd.faces)) + pmd.faces.astype("<u2").tobytes()
    body += struct.pack("<I", len(pmd.bone_translation))
    for t, q in zip(pmd.bone_translation, pmd.bone_rotation):
        body += struct.pack("<7f", *t, *q)
    body += struct.pack("<I", len(pmd.props))
    for name, t, q, b in pmd.props:
        raw = name.encode("latin-1")
        body += struct.pack("<I", len(raw)) + raw + struct.pack("<7fB", *t, *q, b)
    return b"PSMD" + struct.pack("<II", pmd.version, len(body)) + bytes(body)
