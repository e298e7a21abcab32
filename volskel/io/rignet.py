"""The RigNet text rig format (Xu et al. 2020), one statement per line:

    joints NAME x y z
    root NAME
    hier PARENT CHILD
    skin VERTEX_INDEX NAME W NAME W ...      (0-based vertex index into the rig's mesh)
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from ..rig import Skeleton
from ..util import write_text_atomic


def parse_rignet(text: str, source: str = "rig", n_vertices: int | None = None) -> Skeleton:
    """Parse RigNet text into a validated Skeleton. Skin rows beyond the largest vertex index
    seen (or ``n_vertices``) are empty."""
    names, pos, root, hier, skin = [], [], None, [], []
    for lineno, line in enumerate(text.splitlines(), 1):
        tok = line.split()
        if not tok or tok[0].startswith("#"):
            continue
        try:
            if tok[0] == "joints":
                names.append(tok[1])
                pos.append([float(t) for t in tok[2:5]])
                if len(tok) != 5 or not np.isfinite(pos[-1]).all():
                    raise ValueError
            elif tok[0] == "root":
                root = tok[1]
            elif tok[0] == "hier":
                hier.append((tok[1], tok[2]))
            elif tok[0] == "skin":
                vals = tok[2:]
                if len(vals) % 2:
                    raise ValueError
                skin.append((int(tok[1]), vals[0::2], [float(w) for w in vals[1::2]]))
                if skin[-1][0] < 0 or not all(np.isfinite(w) and w >= 0 for w in skin[-1][2]):
                    raise ValueError
            else:
                raise ValueError
        except (ValueError, IndexError):
            raise InputError(f"{source}:{lineno}: cannot parse {line.strip()[:60]!r}") from None
    if not names:
        raise InputError(f"{source}: no joints")
    index = {n: i for i, n in enumerate(names)}
    if len(index) != len(names):
        raise InputError(f"{source}: a joint name is used twice")
    parents = np.full(len(names), -1, dtype=np.int64)
    for p, c in hier:
        if p not in index or c not in index:
            raise InputError(f"{source}: hier names an unknown joint ({p} -> {c})")
        if parents[index[c]] >= 0:
            raise InputError(f"{source}: joint {c} has two parents")
        parents[index[c]] = index[p]
    if root is not None and root not in index:
        raise InputError(f"{source}: root names an unknown joint ({root})")
    if root is not None and parents[index[root]] >= 0:
        raise InputError(f"{source}: the root {root} has a parent")
    weights = None
    if skin:
        rows, cols, vals = [], [], []
        for v, ns, ws in skin:
            for n, w in zip(ns, ws):
                if n not in index:
                    raise InputError(f"{source}: skin line for vertex {v} names an unknown joint {n}")
                rows.append(v)
                cols.append(index[n])
                vals.append(w)
        if n_vertices is not None and max(rows) >= n_vertices:
            raise InputError(f"{source}: skin line for vertex {max(rows)}, but the mesh has {n_vertices} vertices")
        nv = max(n_vertices or 0, max(rows) + 1)
        weights = sp.csr_matrix((vals, (rows, cols)), shape=(nv, len(names)))
    skel = Skeleton(names, np.array(pos), parents, weights)
    return skel.validate()


def read_rignet(path: str | os.PathLike, n_vertices: int | None = None) -> Skeleton:
    path = Path(path)
    if not path.is_file():
        raise InputError(f"no such file: {path}")
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise InputError(f"{path.name}: not a RigNet text file") from None
    return parse_rignet(text, path.name, n_vertices)


def format_rignet(skel: Skeleton, precision: int = 12) -> str:
    """RigNet text for a skeleton: joints, root, hier in depth-first order, then skin lines.
    Coordinates keep ``precision`` significant digits, so a mesh of any scale keeps its joints."""
    skel.validate()
    lines = []
    for j in range(len(skel)):
        x, y, z = skel.positions[j]
        lines.append(f"joints {skel.names[j]} {x:.{precision}g} {y:.{precision}g} {z:.{precision}g}")
    lines.append(f"root {skel.names[skel.root]}")
    for j in skel.depth_first():
        if skel.parents[j] >= 0:
            lines.append(f"hier {skel.names[skel.parents[j]]} {skel.names[j]}")
    if skel.weights is not None:
        w = skel.weights.tocsr()
        for v in range(w.shape[0]):
            lo, hi = w.indptr[v], w.indptr[v + 1]
            if hi > lo:
                pairs = " ".join(f"{skel.names[c]} {x:.6f}" for c, x in zip(w.indices[lo:hi], w.data[lo:hi]))
                lines.append(f"skin {v} {pairs}")
    return "\n".join(lines) + "\n"


def write_rignet(skel: Skeleton, path: str | os.PathLike) -> None:
    write_text_atomic(path, format_rignet(skel))
