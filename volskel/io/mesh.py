"""Loading polygon meshes of any format into one triangle soup, with strict input checks.

Every loader returns a :class:`TriangleMesh` (two arrays, as trimesh reads them with
``process=False``): vertex order is the file's (skin weights and RigNet ``skin`` lines index it),
duplicates and degenerate faces are kept for output, and :func:`clean_soup` gives the arrays the
feature stages compute on.
"""

from __future__ import annotations

import contextlib
import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..arrays import referenced
from ..defaults import DEFAULT_MAX_FACES
from ..errors import InputError, MissingDependencyError
from ..util import quiet_stderr
from .gltf_files import GltfFile, open_gltf

#: Formats trimesh reads natively (scene formats are flattened with node transforms applied).
TRIMESH_FORMATS = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")
#: Formats read through the assimp C library (Debian package ``libassimp5``), see ``io/assimp.py``.
ASSIMP_FORMATS = (".fbx", ".dae", ".x", ".b3d", ".3ds", ".blend", ".lwo", ".ms3d", ".ase", ".ac", ".md5mesh", ".smd", ".x3d")
MESH_FORMATS = TRIMESH_FORMATS + ASSIMP_FORMATS

#: Accepted coordinates: within ±MAX_COORDINATE (glTF stores float32, whose range ends at 3.4e38)
#: and a bounding box whose longest side is at least MIN_EXTENT (float32 keeps 7 digits of it).
#: Everything in between works: geometry is normalized in float64 before any squaring.
MAX_COORDINATE = 1e38
MIN_EXTENT = 1e-30


@dataclass
class TriangleMesh:
    """A triangle soup: vertices (V,3) float64 in the file's frame and order, faces (F,3) int64.

    Every stage needs only these two arrays, and ``import trimesh`` alone costs 0.4-0.5 s of a
    ``volskel predict`` (it imports networkx and scipy.optimize), so meshes are not Trimesh
    objects; ``trimesh.Trimesh(m.vertices, m.faces, process=False)`` makes one when needed."""

    vertices: np.ndarray
    faces: np.ndarray


def load_mesh(path: str | os.PathLike, max_faces: int = DEFAULT_MAX_FACES, external_files: bool = True) -> TriangleMesh:
    """Read every triangle of a mesh file into one :class:`TriangleMesh` in the file's own frame.

    Raises :class:`InputError` (one-line message) for: missing file, unknown format, unreadable or
    corrupted data, no faces, only degenerate faces, NaN/Inf coordinates, more than ``max_faces``.
    ``external_files``: whether a glTF may read buffers from files beside it (in its folder or
    below, see :mod:`volskel.io.gltf_files`); False for an upload, which is one file.
    """
    path = Path(path)
    if not path.exists():
        raise InputError(f"no such file: {path}")
    if not path.is_file():
        raise InputError(f"not a file: {path}")
    ext = path.suffix.lower()
    if ext not in MESH_FORMATS:
        raise InputError(
            f"unknown mesh format '{ext or path.name}' for {path.name} (supported: {' '.join(f[1:] for f in MESH_FORMATS)})"
        )
    if path.stat().st_size == 0:
        raise InputError(f"empty file: {path}")
    try:
        if ext in TRIMESH_FORMATS:
            source = prepared_source(path, max_faces, external_files)
            vertices, faces = _load_without_trimesh(path, source) or _load_trimesh(path, source)
        else:
            vertices, faces = _load_assimp(path)
    except (InputError, MissingDependencyError):
        raise
    except Exception as exc:  # any parser failure means the file is corrupt or not what it claims
        detail = str(exc).splitlines()[0][:120] if str(exc) else type(exc).__name__
        raise InputError(f"could not read {path.name}: corrupted or unsupported file ({detail})") from exc
    return validated_mesh(vertices, faces, name=path.name, max_faces=max_faces)


def validated_mesh(vertices, faces, name: str = "mesh", max_faces: int = DEFAULT_MAX_FACES) -> TriangleMesh:
    """Check raw arrays and wrap them, unprocessed, in a TriangleMesh. See :func:`load_mesh` for the checks."""
    vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(faces) == 0:
        raise InputError(f"{name}: the mesh has no faces")
    if len(faces) > max_faces:
        raise InputError(f"{name}: {len(faces)} faces is more than --max-faces {max_faces}")
    if not np.isfinite(vertices).all():
        raise InputError(f"{name}: vertex coordinates contain NaN or Inf")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise InputError(f"{name}: face indices out of range (corrupted file)")
    used = vertices[referenced(faces, len(vertices))]
    reach = float(np.abs(used).max())
    if reach > MAX_COORDINATE:
        raise InputError(f"{name}: coordinates reach {reach:.3g}; volskel accepts up to ±{MAX_COORDINATE:.0e} "
                         "(rescale the mesh)")
    extent = float(np.ptp(used, axis=0).max())
    if not extent > 0:
        raise InputError(f"{name}: the mesh has zero size")
    if extent < MIN_EXTENT:
        raise InputError(f"{name}: the mesh is {extent:.3g} units across; volskel accepts {MIN_EXTENT:.0e} and more "
                         "(rescale the mesh)")
    if not (relative_areas(vertices, faces) > 0).any():
        raise InputError(f"{name}: every face is degenerate (zero area)")
    return TriangleMesh(vertices, faces)


def format_obj(vertices: np.ndarray, faces: np.ndarray, digits: int = 5, comment: str | None = None) -> str:
    """Wavefront OBJ text of (V,3) vertices and (F,3) 0-based faces, coordinates with ``digits``
    decimals, after a ``# comment`` line when given: what the dataset builders write."""
    lines = [f"v {x:.{digits}f} {y:.{digits}f} {z:.{digits}f}" for x, y, z in np.asarray(vertices)]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in np.asarray(faces)]
    return (f"# {comment}\n" if comment is not None else "") + "\n".join(lines) + "\n"


def triangle_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F,) float64 area of each triangle."""
    tri = vertices[faces]
    return 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)


def relative_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F,) triangle areas / the squared longest side of the bounding box: computed on scaled
    coordinates, so they neither overflow nor underflow at any accepted scale."""
    v = np.asarray(vertices, dtype=np.float64)
    used = v[referenced(faces, len(v))] if len(faces) else v
    lo = used.min(axis=0)
    extent = max(float(np.ptp(used, axis=0).max()), 1e-300)
    return triangle_areas((v - lo) / extent, faces)


def clean_soup(mesh, return_source: bool = False):
    """Arrays for geometry processing: non-degenerate faces only, unreferenced vertices dropped.

    Duplicate vertices, inconsistent winding, holes and overlapping shells are left as they are:
    every feature stage is written to be robust to them.
    Returns vertices (V,3) float64 and faces (F,3) int64; with ``return_source`` also (V,) int64,
    the index of each vertex in ``mesh.vertices``.
    """
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    # relative threshold: slivers below 1e-12 of the bounding box area carry no surface
    f = f[relative_areas(v, f) > 1e-12]
    if not len(f):
        raise InputError("every face is degenerate at the scale of the whole mesh (is a vertex far from the rest?)")
    used, inverse = referenced(f, len(v), return_inverse=True)  # int64; inverse (F,3) like f
    out = v[used], inverse
    return out + (used,) if return_source else out


def _check_stl(path: Path) -> None:
    """A binary STL states its triangle count; text that is not ASCII STL and whose size does
    not match that count is corrupt (trimesh would otherwise read it as an empty ASCII file)."""
    size = path.stat().st_size
    with open(path, "rb") as fh:
        head = fh.read(84)
    binary_ok = len(head) == 84 and size == 84 + 50 * int.from_bytes(head[80:84], "little")
    if not binary_ok and not head.lstrip().lower().startswith(b"solid"):
        raise InputError(f"could not read {path.name}: corrupted binary STL (size does not match its triangle count)")


def prepared_source(path: Path, max_faces: int = DEFAULT_MAX_FACES, external_files: bool = True):
    """What the loaders read, checked before either allocates a mesh: a glTF's
    :class:`~volskel.io.gltf_files.GltfFile`, an OBJ's normalized text (:func:`obj_text`), or
    None for a file read from its path (PLY, OFF and STL, whose stated counts are checked here).
    Refuses more faces than ``max_faces`` from what the file states, before parsing it."""
    ext = path.suffix.lower()
    if ext in (".glb", ".gltf"):
        return open_gltf(path, external_files, max_faces)
    if ext == ".obj":
        return obj_text(path.read_bytes(), path.name, max_faces)
    with open(path, "rb") as fh:
        head = fh.read(1 << 16)
    stated = _stated_counts(ext, head, path)
    if stated is not None:
        _check_counts(*stated, path.name, max_faces)
    return None


def _check_counts(n_vertices: int, n_faces: int, name: str, max_faces: int) -> None:
    if n_faces > max_faces:
        raise InputError(f"{name}: {n_faces} faces is more than --max-faces {max_faces}")
    if n_vertices > 3 * max_faces:  # more than a soup of max_faces separate triangles has
        raise InputError(f"{name}: {n_vertices} vertices is more than 3 x --max-faces {max_faces}")


def _stated_counts(ext: str, head: bytes, path: Path) -> tuple[int, int] | None:
    """(vertices, faces) as a PLY, OFF or STL file's header states them, or None."""
    if ext == ".ply":
        header = head.split(b"end_header", 1)[0]
        found = {k: int(n) for k, n in re.findall(rb"(?m)^element[ \t]+(vertex|face)[ \t]+(\d+)", header)}
        return found.get(b"vertex", 0), found.get(b"face", 0)
    if ext == ".off":
        words = re.sub(rb"#[^\n]*", b"", head).split(None, 4)
        if len(words) >= 3 and words[0].endswith(b"OFF") and words[1].isdigit() and words[2].isdigit():
            return int(words[1]), int(words[2])
        return None
    if ext == ".stl":
        if len(head) >= 84 and path.stat().st_size == 84 + 50 * int.from_bytes(head[80:84], "little"):
            return 0, int.from_bytes(head[80:84], "little")
        with open(path, "rb") as fh:  # ASCII: one 'endfacet' per triangle
            return 0, sum(chunk.count(b"endfacet") for chunk in iter(lambda: fh.read(1 << 24), b""))
    return None


#: A face statement with an index of ten digits or more: 1e9 and up is out of range of any mesh
#: volskel accepts, and libigl and trimesh wrap such an index into a valid one (2**32 + 3 is 3).
_OBJ_HUGE_INDEX = re.compile(rb"(?m)^[ \t\x0b\x0c]*f[ \t\x0b\x0c][^\n]*[0-9]{10}")


@dataclass
class ObjText:
    """An OBJ file's text as both loaders read it the same way (:func:`obj_text`), with its
    statement counts. ``simple``: no ``o`` or ``g`` statement and no relative index (the files
    libigl reads as trimesh does); ``as_read``: the text is the file's own bytes."""

    text: bytes
    vertices: int
    faces: int
    simple: bool
    as_read: bool


def obj_text(data: bytes, name: str = "mesh.obj", max_faces: int = DEFAULT_MAX_FACES) -> ObjText:
    """An OBJ file's bytes with a UTF-8 byte-order mark dropped and every line ending (\\r\\n, a
    lone \\r) made \\n. Refuses, before any parsing, more face statements than ``max_faces``,
    more vertices than 3 x ``max_faces``, and face indices of 1e9 or more."""
    text = data[3:] if data.startswith(b"\xef\xbb\xbf") else data
    if b"\r" in text:
        text = text.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
    n_v, n_f, simple = _obj_statements(text)
    _check_counts(n_v, n_f, name, max_faces)
    if _OBJ_HUGE_INDEX.search(text):
        raise InputError(f"{name}: face indices out of range (corrupted file)")
    return ObjText(text, n_v, n_f, simple, text is data)


def _load_trimesh(path: Path, source=None) -> tuple[np.ndarray, np.ndarray]:
    """trimesh's reading of :func:`prepared_source`'s ``source``: a glTF from its checked bytes and
    buffers, an OBJ from its normalized text (never from a path), other formats from the file."""
    import io

    import trimesh

    ext = path.suffix.lower()
    if ext == ".stl":
        _check_stl(path)
    kwargs = {"process": False, "force": "scene"}
    if ext == ".obj":
        kwargs.update(maintain_order=True, group_material=False, skip_materials=True)
    if isinstance(source, GltfFile):
        loaded = trimesh.load(io.BytesIO(source.data), file_type=ext[1:], resolver=source.resolver(),
                              skip_materials=True, **kwargs)
    elif isinstance(source, ObjText):
        loaded = trimesh.load(io.BytesIO(source.text), file_type="obj", resolver={}, **kwargs)
    else:
        loaded = trimesh.load(str(path), **kwargs)
    meshes = _scene_meshes(loaded)
    if not meshes:
        raise InputError(f"{path.name}: the mesh has no faces")
    if len(meshes) == 1:
        return np.asarray(meshes[0].vertices), np.asarray(meshes[0].faces)
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    return (np.concatenate([m.vertices for m in meshes]),
            np.concatenate([np.asarray(m.faces) + o for m, o in zip(meshes, offsets)]))


def _scene_meshes(scene) -> list:
    """Every triangle mesh instance of a trimesh Scene, with its node transform applied, in graph order."""
    import trimesh

    out = []
    for node in scene.graph.nodes_geometry:
        transform, geom_name = scene.graph[node]
        geom = scene.geometry[geom_name]
        if isinstance(geom, trimesh.Trimesh) and len(geom.faces):
            v = trimesh.transform_points(np.asarray(geom.vertices, dtype=np.float64), transform)
            out.append(trimesh.Trimesh(v, np.asarray(geom.faces), process=False, validate=False))
    return out


def _load_without_trimesh(path: Path, source=None) -> tuple[np.ndarray, np.ndarray] | None:
    """The arrays trimesh's loader gives, read by libigl (OBJ, OFF) or pygltflib (glTF, GLB)
    without importing trimesh, for the files where the two agree exactly: OBJ and OFF files of
    triangles only, with no groups or objects; glTF scenes of triangle primitives under nodes
    without transforms. None for every other file (and on any error), which trimesh then reads.
    ``source``: :func:`prepared_source`'s."""
    try:
        if isinstance(source, GltfFile):
            return _untransformed_gltf(source)
        if path.suffix.lower() in (".obj", ".off"):
            return _triangles_by_igl(path, source)
    except Exception:  # trimesh reads it, and says what is wrong if it cannot
        return None
    return None


#: The keyword of an OBJ statement (a line's first word) among those that matter here, and an
#: ``f`` statement with a minus sign (a relative index), in text whose line breaks are all \n.
_OBJ_KEYWORD = re.compile(rb"(?m)^[ \t\x0b\x0c]*([vfog])(?=[ \t\x0b\x0c\n]|\Z)")
_OBJ_RELATIVE_FACE = re.compile(rb"(?m)^[ \t\x0b\x0c]*f[ \t\x0b\x0c][^\n]*-")


def _obj_statements(text: bytes) -> tuple[int, int, bool]:
    """(vertex statements, face statements, simple) of an OBJ text whose line breaks are all \\n;
    ``simple``: no ``o`` or ``g`` statement and no face with a relative (negative) index."""
    keywords = _OBJ_KEYWORD.findall(text)
    simple = b"o" not in keywords and b"g" not in keywords and not _OBJ_RELATIVE_FACE.search(text)
    return keywords.count(b"v"), keywords.count(b"f"), simple


def obj_statement_counts(text: bytes) -> tuple[int, int] | None:
    """(vertex, face) statement counts of an OBJ file's text, or None when it has ``o`` or ``g``
    statements or a face with a relative (negative) index: the files libigl may not read as
    trimesh does. Lines and words as ``bytes.splitlines`` and ``bytes.split`` cut them, by regular
    expressions over the whole text (10-20 ms for a 21k-vertex file, against 60-100 ms for a
    Python loop over its lines)."""
    n_v, n_f, simple = _obj_statements(text.replace(b"\r", b"\n"))  # \r\n and a lone \r end a line too
    return (n_v, n_f) if simple else None


def _triangles_by_igl(path: Path, obj: ObjText | None = None) -> tuple[np.ndarray, np.ndarray] | None:
    """libigl's reading of an OFF file, or of an OBJ's checked text (:func:`obj_text`). libigl's
    own warnings on stderr (a line per line it skips) are silenced: trimesh then reads the file,
    and volskel says in one line what is wrong with it."""
    import igl

    if obj is not None:
        if not obj.simple:
            return None  # objects or groups (trimesh splits them) or relative indices
        n_v, n_f = obj.vertices, obj.faces
    else:
        head = path.read_bytes().split(None, 4)  # OFF V F E
        if len(head) < 4 or head[0] != b"OFF":
            return None
        n_v, n_f = int(head[1]), int(head[2])
    with contextlib.ExitStack() as stack:
        stack.enter_context(quiet_stderr())
        if obj is not None and not obj.as_read:  # libigl reads only a path
            path = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="volskel-obj-"))) / "mesh.obj"
            path.write_bytes(obj.text)
        V, F = igl.read_triangle_mesh(str(path))
    if len(V) != n_v or len(F) != n_f or not n_f:  # a polygon igl split, a vertex it dropped
        return None
    return np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64)


def _untransformed_gltf(gltf: GltfFile) -> tuple[np.ndarray, np.ndarray] | None:
    import pygltflib as gl

    from .gltf import _accessor

    doc = gltf.doc
    if doc.extensionsRequired or not doc.scenes or any(node.camera is not None for node in doc.nodes):
        return None  # (trimesh leaves a camera node out of its scene graph)
    identity = (None, [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1], [0, 0, 0], [0, 0, 0, 1], [1, 1, 1])
    buffers, verts, faces, count = gltf.buffers, [], [], 0
    # trimesh walks the node tree depth first from the last root and last child (a stack),
    # each parent->child edge once; its meshes are in that order, a mesh's primitives in theirs
    stack, seen = [(-1, r, True) for r in doc.scenes[doc.scene or 0].nodes or []], set()
    while stack:
        parent, child, placed = stack.pop()  # placed: no transform from the scene root to parent
        if (parent, child) in seen:
            continue
        seen.add((parent, child))
        node = doc.nodes[child]
        placed = placed and all(getattr(node, k) in identity for k in ("matrix", "translation", "rotation", "scale"))
        stack.extend((child, c, placed) for c in node.children or [])
        if node.mesh is not None and not placed:
            return None
        for prim in doc.meshes[node.mesh].primitives if node.mesh is not None else []:
            pos = doc.accessors[prim.attributes.POSITION]
            if prim.mode not in (None, gl.TRIANGLES) or pos.sparse or pos.componentType != gl.FLOAT:
                return None
            v = _accessor(doc, buffers, prim.attributes.POSITION).astype(np.float64)
            if prim.indices is None:
                f = np.arange(len(v), dtype=np.int64).reshape(-1, 3)
            elif doc.accessors[prim.indices].sparse:
                return None
            else:
                f = _accessor(doc, buffers, prim.indices).astype(np.int64).reshape(-1, 3)
            if len(f):
                verts.append(v)
                faces.append(f + count)
                count += len(v)
    if not faces:
        return None
    return np.concatenate(verts), np.concatenate(faces)


def _load_assimp(path: Path) -> tuple[np.ndarray, np.ndarray]:
    from . import assimp

    scene = assimp.import_scene(str(path), assimp.TRIANGULATE | assimp.PRE_TRANSFORM_VERTICES)
    meshes = [m for m in scene.meshes if len(m.faces)]
    if not meshes:
        raise InputError(f"{path.name}: the mesh has no faces")
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    return (np.concatenate([m.vertices for m in meshes]),
            np.concatenate([m.faces + o for m, o in zip(meshes, offsets)]))
