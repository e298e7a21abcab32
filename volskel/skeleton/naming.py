"""Readable, stable, side-aware joint names for an extracted tree.

The tree is cut into chains (runs of joints between branch points). Each chain is named from
its side of the symmetry plane (``l_``, ``r_`` or none) and its main direction from where it
starts: side chains going down are legs, other side chains arms; centre chains going up are the
spine (the highest one ending in a leaf: the head), forward the neck, back the tail, down the
pelvis (a leaf chain: a centre leg). Joints are numbered along their chain
(``spine_01``, ``l_arm_02``); several chains of one kind on a side get letters in front-to-back
order (``l_leg_a_01``, ``l_leg_b_01``). Mirrored joints get mirrored names.
"""

from __future__ import annotations

import numpy as np


def _chains(parents: np.ndarray, root: int) -> list[list[int]]:
    children = [[] for _ in range(len(parents))]
    for j, p in enumerate(parents):
        if p >= 0:
            children[p].append(j)
    chains, stack = [], [(c, [c]) for c in children[root]]
    while stack:
        j, chain = stack.pop()
        while len(children[j]) == 1:
            j = children[j][0]
            chain.append(j)
        chains.append(chain)
        for c in children[j]:
            stack.append((c, [c]))
    return chains


def name_joints(positions: np.ndarray, parents: np.ndarray, side: np.ndarray, mirror: np.ndarray | None = None,
                side_tolerance: float = 0.0) -> list[str]:
    """(J,) names for joints at (J,3) canonical positions (+y up, +z front) with (J,) parents;
    ``side`` (J,) is each joint's signed distance to the symmetry plane (+ = left), ``mirror``
    (J,) each joint's mirror index."""
    J = len(positions)
    root = int(np.flatnonzero(parents < 0)[0])
    names = [""] * J
    names[root] = "root"
    groups: dict[tuple[str, str], list[list[int]]] = {}
    has_child = np.zeros(J, bool)
    has_child[parents[parents >= 0]] = True
    chains = _chains(parents, root)
    center_up_leaves = [ch for ch in chains if not has_child[ch[-1]]]
    for chain in chains:
        start = positions[parents[chain[0]]]
        vec = positions[chain[-1]] - start
        s = float(np.mean(side[chain]))
        prefix = "l" if s > side_tolerance else ("r" if s < -side_tolerance else "")
        if prefix:
            kind = "leg" if vec[1] < -0.5 * np.linalg.norm(vec[[0, 2]]) else "arm"
        else:
            ax = int(np.argmax(np.abs(vec[1:]))) + 1
            leaf = not has_child[chain[-1]]
            if ax == 1:
                kind = ("spine" if vec[1] > 0 else ("center_leg" if leaf else "pelvis"))
            else:
                kind = "neck" if vec[2] > 0 else "tail"
        groups.setdefault((prefix, kind), []).append(chain)
    # the highest upward centre chain that ends in a leaf is the head
    spines = [ch for ch in groups.get(("", "spine"), []) if ch in center_up_leaves]
    if spines:
        top = max(spines, key=lambda ch: positions[ch[-1], 1])
        groups[("", "spine")].remove(top)
        if not groups[("", "spine")]:
            del groups[("", "spine")]
        groups[("", "head")] = [top]
    for (prefix, kind), chains in groups.items():
        chains.sort(key=lambda ch: (-positions[ch[0], 2], -positions[ch[0], 1]))
        for i, chain in enumerate(chains):
            tag = f"_{chr(ord('a') + i)}" if len(chains) > 1 and i < 26 else (f"_{i + 1}" if len(chains) > 1 else "")
            base = f"{prefix}_{kind}{tag}" if prefix else f"{kind}{tag}"
            for k, j in enumerate(chain):
                names[j] = f"{base}_{k + 1:02d}"
    if mirror is not None:  # a right joint takes its left twin's name, so pairs always match
        for j in range(J):
            k = mirror[j]
            if k != j and names[k].startswith("l_") and side[j] < 0:
                names[j] = "r_" + names[k][2:]
    # guarantee uniqueness whatever happened above
    seen: dict[str, int] = {}
    for j, n in enumerate(names):
        if n in seen:
            seen[n] += 1
            names[j] = f"{n}_{seen[n]}"
        else:
            seen[n] = 1
    return names
