"""What a library run rigs: the meshes a SOURCE names, each with the id its outputs are named by.

SOURCE is a folder, a glob, a manifest of paths or URLs (``.txt``: one a line; ``.csv``: a
``path``, ``source`` or ``uri`` column, or the first one; ``.parquet``: the same), or an fsspec
URL prefix (``s3://bucket/meshes/``, ``gs://…``, ``file:///…``). Listing goes through fsspec, so
a prefix with a million objects is listed page by page by its own filesystem, once, by the driver.
"""

from __future__ import annotations

import csv
import io
import posixpath
from dataclasses import dataclass

from ..errors import InputError
from ..io.mesh import MESH_FORMATS
from ..util import shown

MANIFESTS = (".txt", ".csv", ".parquet")


@dataclass(frozen=True)
class Item:
    """One mesh: ``id`` (its path under the source's common folder, without the extension, '/'
    separated: the outputs' names) and ``uri`` (what fsspec opens)."""

    id: str
    uri: str


def filesystem(url: str):
    """(fsspec filesystem, path within it) of a local path or URL; one line when the protocol's
    package is missing (``s3fs`` for s3://, ``gcsfs`` for gs://)."""
    import fsspec
    from fsspec.core import url_to_fs

    try:
        return url_to_fs(url)
    except (ImportError, ValueError) as exc:
        protocol = url.split("://", 1)[0] if "://" in url else "file"
        known = fsspec.registry.known_implementations.get(protocol, {})
        hint = known.get("err") or f"install the fsspec package for {protocol}://"
        raise InputError(f"cannot open {shown(url)}: {hint} ({exc})") from None


def is_local(fs) -> bool:
    """Whether an fsspec filesystem is this machine's own disk."""
    protocols = fs.protocol if isinstance(fs.protocol, tuple) else (fs.protocol,)
    return bool({"file", "local"} & set(protocols))


def _manifest_lines(fs, path: str) -> list[str]:
    ext = posixpath.splitext(path)[1].lower()
    if ext == ".parquet":
        import pyarrow.parquet as pq

        with fs.open(path, "rb") as fh:
            table = pq.read_table(fh)
        column = next((c for c in ("path", "source", "uri") if c in table.column_names), table.column_names[0])
        return [str(v) for v in table.column(column).to_pylist() if v]
    text = fs.cat_file(path).decode("utf-8-sig", errors="replace")
    if ext == ".csv":
        rows = list(csv.reader(io.StringIO(text)))
        if not rows:
            return []
        head = [h.strip().lower() for h in rows[0]]
        column = next((head.index(c) for c in ("path", "source", "uri") if c in head), None)
        body = rows[1:] if column is not None else rows
        return [r[column or 0].strip() for r in body if r and r[column or 0].strip()]
    return [line.strip() for line in text.splitlines() if line.strip() and not line.lstrip().startswith("#")]


def _ids(paths: list[str]) -> list[str]:
    """Each path relative to the paths' common folder, without its extension; the extension kept
    (``hero_obj``) where two differ only by it."""
    stripped = [p.split("://", 1)[-1] for p in paths]
    base = posixpath.commonpath(stripped) if len(stripped) > 1 else posixpath.dirname(stripped[0])
    if base in stripped:  # a single file, or one path a prefix of all: its folder
        base = posixpath.dirname(base)
    rel = [posixpath.relpath(p, base) if base else p.lstrip("/") for p in stripped]
    stems = [posixpath.splitext(r)[0] for r in rel]
    count: dict[str, int] = {}
    for s in stems:
        count[s] = count.get(s, 0) + 1
    return [s if count[s] == 1 else f"{s}_{posixpath.splitext(r)[1][1:].lower()}" for s, r in zip(stems, rel)]


def list_source(source: str) -> list[Item]:
    """The meshes of ``source`` (see the module's docstring), sorted by id; InputError when it
    names nothing to rig."""
    fs, path = filesystem(source)
    protocol = fs.protocol if isinstance(fs.protocol, str) else fs.protocol[0]

    def url(p: str) -> str:
        return p if is_local(fs) else f"{protocol}://{p}"

    if any(ch in path for ch in "*?["):
        found = [p for p in fs.glob(path) if posixpath.splitext(p)[1].lower() in MESH_FORMATS]
    elif fs.isdir(path):
        found = [p for p in fs.find(path) if posixpath.splitext(p)[1].lower() in MESH_FORMATS
                 and not posixpath.basename(p).startswith(".")]
    elif fs.isfile(path) and posixpath.splitext(path)[1].lower() in MANIFESTS:
        found = _manifest_lines(fs, path)
        parent = posixpath.dirname(path)
        found = [f if "://" in f or f.startswith("/") else posixpath.join(parent, f) for f in found]
        uris = [f if "://" in f else url(f) for f in found]
        if not uris:
            raise InputError(f"{shown(source)}: the manifest lists no meshes")
        return sorted((Item(i, u) for i, u in zip(_ids(uris), uris)), key=lambda it: it.id)
    elif fs.isfile(path):
        found = [path]
    else:
        raise InputError(f"no such file, folder or prefix: {shown(source)}")
    if not found:
        raise InputError(f"{shown(source)}: no mesh files ({' '.join(MESH_FORMATS)})")
    uris = [url(p) for p in found]
    return sorted((Item(i, u) for i, u in zip(_ids(uris), uris)), key=lambda it: it.id)
