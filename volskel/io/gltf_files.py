"""Opening a glTF or GLB file safely: its container, the files its URIs name, and bounds on what
its accessors would allocate, all checked before any array is made.

A glTF is a JSON document whose buffers (and images) may live in other files named by URIs. A
downloaded or uploaded file must not make volskel read what its author chose (``/etc/passwd``,
``../../secret``, ``/proc/self/environ``) and hand it back as vertex data, nor make it allocate
gigabytes from a few hundred bytes (an accessor's ``count`` is only a number in the JSON).

- :func:`read_uri` reads ``data:`` URIs, and files only in the glTF's own folder or below (no
  scheme, no absolute path, no ``..`` or symlink out of it, regular files only); the viewer
  allows no external file at all.
- :func:`check_accessors` bounds every accessor by its buffer view and every buffer view by its
  buffer, a zero-filled (bufferless) accessor by the longest stored one, and the triangles of
  every mesh instance in the scene by ``max_faces``.

pygltflib's own loader and trimesh's are used only after these checks, on the buffers read here
(trimesh gets them as its resolver and the file's bytes as a stream: it never opens a path).
pygltflib has no URI policy and checks no accessor bound, hence this module.
"""

from __future__ import annotations

import base64
import binascii
import json
import os
import re
import stat
import struct
import warnings
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import unquote, unquote_to_bytes

from ..defaults import DEFAULT_MAX_FACES
from ..errors import InputError

_ITEMSIZE = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}
#: Components of each accessor type (a MAT4 is 16 numbers).
COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.\-]*:")
_GLB_MAGIC, _JSON_CHUNK, _BIN_CHUNK = b"glTF", 0x4E4F534A, 0x004E4942
#: Mesh primitive modes and the triangles a primitive of n indices (or vertices) makes.
_TRIANGLES_OF_MODE = {None: lambda n: n // 3, 4: lambda n: n // 3, 5: lambda n: max(n - 2, 0),
                      6: lambda n: max(n - 2, 0)}


@dataclass
class GltfFile:
    """A checked glTF: ``doc`` (pygltflib.GLTF2), ``tree`` (the same JSON as plain dicts),
    ``buffers`` (the bytes of each ``doc.buffers[i]``) and ``data`` (the file's own bytes)."""

    doc: object
    tree: dict
    buffers: list[bytes]
    data: bytes

    def resolver(self) -> dict[str, bytes]:
        """The external buffers by the URI the JSON gives them: trimesh's resolver, so that it
        reads what was checked here and nothing else (an image it asks for is not there)."""
        return {b["uri"]: data for b, data in zip(self.tree.get("buffers", []), self.buffers)
                if isinstance(b.get("uri"), str) and not b["uri"].startswith("data:")}


def _shown(uri: str) -> str:
    """A URI as written, quoted and cut, on one line whatever it holds."""
    text = uri if len(uri) <= 200 else uri[:197] + "..."
    return repr(text)


def read_uri(uri, folder: Path | None, name: str, what: str, length: int | None = None) -> bytes:
    """The bytes a buffer's URI names: a ``data:`` URI's, or a file's in ``folder`` or below.

    ``folder``: the glTF's own folder (its real path), or None where no external file may be read
    (an upload). ``what``: 'buffer 0' (for messages). ``length``: the most bytes read (the
    buffer's ``byteLength``). Messages name the URI as written, never a resolved path.
    """
    if not isinstance(uri, str) or not uri:
        raise InputError(f"{name}: {what} has an empty or non-text URI")
    if uri.startswith("data:"):
        return _data_uri(uri, name, what)
    if folder is None:
        raise InputError(f"{name}: {what} refers to another file ({_shown(uri)}); upload one file: a .glb, "
                         "or a .gltf whose buffers are embedded (data: URIs)")
    path = _inside(uri, folder, name, what)
    try:
        info = os.stat(path)
    except OSError:
        raise InputError(f"{name}: {what}'s file {_shown(uri)} is missing beside the glTF") from None
    if not stat.S_ISREG(info.st_mode):
        raise InputError(f"{name}: {what}'s file {_shown(uri)} is not a regular file")
    try:
        with open(path, "rb") as fh:
            return fh.read(-1 if length is None else max(int(length), 0))
    except OSError as exc:
        raise InputError(f"{name}: cannot read {what}'s file {_shown(uri)}: {exc.strerror or 'unreadable'}") from None


def _inside(uri: str, folder: Path, name: str, what: str) -> Path:
    """The file a relative URI names, refused unless it is in ``folder`` or below once every
    symlink is followed."""
    outside = InputError(f"{name}: {what}'s URI {_shown(uri)} is not a file in the glTF's folder (volskel reads "
                         "data: URIs and files beside or below the .gltf only)")
    if _SCHEME.match(uri):  # file://, http://, C:\ ...
        raise outside
    relative = unquote(uri)  # RFC 3986: %2e%2e%2f is ../
    if "\x00" in relative or relative.startswith(("/", "\\")):
        raise outside
    relative = relative.replace("\\", "/")  # a Windows exporter's separators
    resolved = (folder / relative).resolve()
    if not resolved.is_relative_to(folder) or resolved == folder or resolved.parts[1:2] in (("proc",), ("sys",), ("dev",)):
        raise outside
    return resolved


def _data_uri(uri: str, name: str, what: str) -> bytes:
    head, comma, body = uri.partition(",")
    if not comma:
        raise InputError(f"{name}: {what} has a malformed data: URI")
    try:
        if head.endswith(";base64"):
            return base64.b64decode(body, validate=True)
        return unquote_to_bytes(body)
    except (binascii.Error, ValueError):
        raise InputError(f"{name}: {what} has a data: URI that is not valid base64") from None


def _glb_chunks(data: bytes, name: str) -> tuple[bytes, bytes | None]:
    """The JSON and BIN chunks of a GLB, every length checked against the file's."""
    corrupt = f"could not read {name}: corrupted GLB"
    if len(data) < 20 or data[:4] != _GLB_MAGIC:
        raise InputError(f"could not read {name}: not a GLB file (no glTF header)")
    version, total = struct.unpack_from("<II", data, 4)
    if version != 2:
        raise InputError(f"could not read {name}: GLB version {version} (volskel reads glTF 2.0)")
    if total > len(data):
        raise InputError(f"{corrupt} (it says {total} bytes, the file has {len(data)})")
    chunks, at = [], 12
    while at + 8 <= total:
        size, kind = struct.unpack_from("<II", data, at)
        if at + 8 + size > total:
            raise InputError(f"{corrupt} (chunk {len(chunks)} runs past the end of the file)")
        chunks.append((kind, data[at + 8: at + 8 + size]))
        at += 8 + size
    if not chunks or chunks[0][0] != _JSON_CHUNK:
        raise InputError(f"{corrupt} (its first chunk is not JSON)")
    blob = next((c for k, c in chunks[1:] if k == _BIN_CHUNK), None)
    return chunks[0][1], blob


def open_gltf(path: str | os.PathLike, external_files: bool = True, max_faces: int = DEFAULT_MAX_FACES) -> GltfFile:
    """Read and check a .gltf or .glb (see the module's docstring); raises :class:`InputError`.

    ``external_files``: False refuses every URI but ``data:`` (the viewer: an upload is one file).
    """
    import pygltflib as gl

    path = Path(path)
    name = path.name
    data = path.read_bytes()
    if path.suffix.lower() == ".glb" or data[:4] == _GLB_MAGIC:
        text, blob = _glb_chunks(data, name)
    else:
        text, blob = data, None
    try:
        tree = json.loads(text.decode("utf-8-sig"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise InputError(f"could not read {name}: corrupted glTF JSON ({str(exc).splitlines()[0][:80]})") from None
    if not isinstance(tree, dict):
        raise InputError(f"could not read {name}: the glTF JSON is not an object")
    folder = path.resolve().parent if external_files else None
    buffers = []
    for i, buf in enumerate(_list(tree, "buffers", name)):
        length = buf.get("byteLength") if isinstance(buf, dict) else None
        if not isinstance(length, int) or length < 0:
            raise InputError(f"{name}: buffer {i} has no valid byteLength")
        uri = buf.get("uri")
        if uri is None:
            if i != 0 or blob is None:
                raise InputError(f"{name}: buffer {i} has no data (no URI and no GLB binary chunk)")
            content = blob
        else:
            content = read_uri(uri, folder, name, f"buffer {i}", length)
        if len(content) < length:
            raise InputError(f"{name}: buffer {i} holds {len(content)} bytes, fewer than its byteLength {length}")
        buffers.append(content[:length])
    for i, image in enumerate(_list(tree, "images", name)):
        # never read (geometry needs no texture), but held to the buffers' rule: an upload is one
        # file, and a file's images may not point out of its folder
        uri = image.get("uri") if isinstance(image, dict) else None
        if uri is None or (isinstance(uri, str) and uri.startswith("data:")):
            continue
        if folder is None or not isinstance(uri, str):
            read_uri(uri, None, name, f"image {i}")
        _inside(uri, folder, name, f"image {i}")
    check_accessors(tree, [len(b) for b in buffers], name, max_faces)
    with warnings.catch_warnings():  # dataclasses-json's notes on fields it does not know
        warnings.simplefilter("ignore")
        try:
            doc = gl.GLTF2.from_dict(tree, infer_missing=True)
            for mesh in doc.meshes:  # as GLTF2.from_json does: Attributes is no dataclass-json class
                for prim in mesh.primitives:
                    if isinstance(prim.attributes, dict):
                        prim.attributes = gl.Attributes(**prim.attributes)
        except Exception as exc:
            raise InputError(f"could not read {name}: malformed glTF ({type(exc).__name__})") from None
    return GltfFile(doc, tree, buffers, data)


def _list(tree: dict, key: str, name: str) -> list:
    items = tree.get(key, [])
    if not isinstance(items, list):
        raise InputError(f"{name}: the glTF's '{key}' is not a list")
    return items


def _index(value, items: list, name: str, what: str) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value < len(items):
        raise InputError(f"{name}: {what} is out of range (corrupted glTF)")
    return value


def _int(value, name: str, what: str, default: int | None = None) -> int:
    value = default if value is None else value
    if not isinstance(value, int) or isinstance(value, bool) or value < 0:
        raise InputError(f"{name}: {what} is not a non-negative integer (corrupted glTF)")
    return value


def check_accessors(tree: dict, buffer_lengths: list[int], name: str, max_faces: int = DEFAULT_MAX_FACES) -> None:
    """Refuse (InputError) a glTF whose arrays would not fit their buffers, or whose scene has more
    than ``max_faces`` triangles, before anything is allocated. ``buffer_lengths``: bytes of each
    buffer as read."""
    views = _list(tree, "bufferViews", name)
    for i, view in enumerate(views):
        if not isinstance(view, dict):
            raise InputError(f"{name}: buffer view {i} is not an object (corrupted glTF)")
        b = _index(view.get("buffer"), buffer_lengths, name, f"buffer view {i}'s buffer")
        end = _int(view.get("byteOffset"), name, f"buffer view {i}'s byteOffset", 0) + \
            _int(view.get("byteLength"), name, f"buffer view {i}'s byteLength")
        if end > buffer_lengths[b]:
            raise InputError(f"{name}: buffer view {i} ends at byte {end}, past its buffer's {buffer_lengths[b]}")
    accessors = _list(tree, "accessors", name)
    stored, bufferless = 0, []
    for i, acc in enumerate(accessors):
        what = f"accessor {i}"
        if not isinstance(acc, dict) or acc.get("componentType") not in _ITEMSIZE or acc.get("type") not in COMPONENTS:
            raise InputError(f"{name}: {what} has an unknown component type or type (corrupted glTF)")
        count = _int(acc.get("count"), name, f"{what}'s count")
        row = _ITEMSIZE[acc["componentType"]] * COMPONENTS[acc["type"]]
        if acc.get("bufferView") is None:
            bufferless.append((i, count))
        else:
            view = views[_index(acc["bufferView"], views, name, f"{what}'s bufferView")]
            stride = _int(view.get("byteStride"), name, f"buffer view {acc['bufferView']}'s byteStride", 0) or row
            end = _int(acc.get("byteOffset"), name, f"{what}'s byteOffset", 0) + (stride * (count - 1) + row if count else 0)
            if end > view["byteLength"]:
                raise InputError(f"{name}: {what} needs {end} bytes of a buffer view of {view['byteLength']} "
                                 "(its count does not fit its data: corrupted glTF)")
            stored = max(stored, count)
        sparse = acc.get("sparse")
        if sparse is not None:
            if not isinstance(sparse, dict) or _int(sparse.get("count"), name, f"{what}'s sparse count") > count:
                raise InputError(f"{name}: {what}'s sparse part is malformed (corrupted glTF)")
            for part in ("indices", "values"):
                p = sparse.get(part)
                if not isinstance(p, dict):
                    raise InputError(f"{name}: {what}'s sparse {part} are missing (corrupted glTF)")
                _index(p.get("bufferView"), views, name, f"{what}'s sparse {part}")
    for i, count in bufferless:  # zeros (a sparse base): no longer than the file's real arrays
        if count > stored:
            raise InputError(f"{name}: accessor {i} has no data but a count of {count}, more than any stored "
                             f"array ({stored}): corrupted glTF")
    faces = scene_triangles(tree, name)
    if faces > max_faces:
        raise InputError(f"{name}: {faces} faces is more than --max-faces {max_faces}")


def scene_triangles(tree: dict, name: str) -> int:
    """Triangles of every mesh instance the node tree places (a mesh under several nodes counts
    once per path to it, as a loader that flattens the scene makes them). Refuses cycles."""
    nodes, meshes, accessors = _list(tree, "nodes", name), _list(tree, "meshes", name), _list(tree, "accessors", name)
    per_mesh = []
    for m, mesh in enumerate(meshes):
        total = 0
        for prim in mesh.get("primitives", []) if isinstance(mesh, dict) else []:
            if not isinstance(prim, dict) or prim.get("mode") not in _TRIANGLES_OF_MODE:
                continue  # points and lines: no faces
            source = prim.get("indices")
            if source is None:
                source = (prim.get("attributes") or {}).get("POSITION") if isinstance(prim.get("attributes"), dict) else None
            if source is None:
                continue
            total += _TRIANGLES_OF_MODE[prim.get("mode")](accessors[_index(source, accessors, name, f"mesh {m}'s accessor")]["count"])
        per_mesh.append(total)
    children = []
    for i, node in enumerate(nodes):
        kids = node.get("children") or [] if isinstance(node, dict) else []
        if not isinstance(kids, list):
            raise InputError(f"{name}: node {i}'s children are not a list (corrupted glTF)")
        children.append([_index(c, nodes, name, f"node {i}'s child") for c in kids])
    # paths to each node from the scenes' roots (and parentless nodes), in topological order
    has_parent = {c for kids in children for c in kids}
    paths = [0] * len(nodes)
    for scene in _list(tree, "scenes", name):
        for r in (scene.get("nodes") or []) if isinstance(scene, dict) else []:
            paths[_index(r, nodes, name, "a scene's node")] += 1
    for i in range(len(nodes)):
        if i not in has_parent and not paths[i]:
            paths[i] = 1
    incoming = [0] * len(nodes)
    for kids in children:
        for c in kids:
            incoming[c] += 1
    ready = [i for i in range(len(nodes)) if not incoming[i]]
    visited, faces = 0, 0
    while ready:
        i = ready.pop()
        visited += 1
        mesh = nodes[i].get("mesh") if isinstance(nodes[i], dict) else None
        if mesh is not None:
            faces += paths[i] * per_mesh[_index(mesh, per_mesh, name, f"node {i}'s mesh")]
        for c in children[i]:
            paths[c] += paths[i]
            incoming[c] -= 1
            if not incoming[c]:
                ready.append(c)
    if visited < len(nodes):
        raise InputError(f"{name}: the glTF's node tree has a cycle (corrupted glTF)")
    return faces
