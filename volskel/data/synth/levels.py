"""Coarser rigs of one creature: the same mesh rigged at fewer levels of detail.

The paper's granularity (``data.targets.granularity``) belongs to a rig on its mesh: the 5th
percentile of the shape diameter where its bones run. A network can only learn it as a control
if it sees one shape rigged at several levels, each with its own value. So each creature gets,
besides its full rig, coarser rigs that leave out its thinnest parts, the way an artist rigs a
background character: level 1 drops the digits (fingers, toe ends) and the tip joint of every
thin chain (tail, trunk, antenna, tentacle, fin, wing, claw); level 2 also keeps only the first
half of the tapering chains (tail, trunk, antenna, tentacle). Each level removes bones from
thinner parts than those it keeps, so its granularity rises, but often little: on 1,191 shard
variants of 600 creatures level 1 raised it by a median 7% (fingers: up to 2×) and lowered it
slightly on 15%, because the 5th percentile also moves with which surface points are nearest to
the remaining bones (the tests allow 3% down). Chains of even thickness (spine, neck, legs, a
serpent's body) are never thinned: granularity cannot see their joint spacing (dropping a
snake's tip lowered its value), and a joint count the control cannot see is only noise to it.
"""

from __future__ import annotations

import re

import numpy as np

#: Chains whose tip joint level 1 drops (the stem of a joint name: ``l_tail_03`` -> ``tail``).
TIP_CHAINS = re.compile(r"(^|_)(tail|trunk|antenna|fin|wing|claw|arm\d+)$")
#: Chains of which level 2 keeps only the first half.
TAPERING_CHAINS = re.compile(r"(^|_)(tail|trunk|antenna|arm\d+)$")
#: Joints level 1 drops wherever they are.
DIGITS = re.compile(r"finger|toe_end$")
#: The number of levels ``detail_levels`` returns at most: the full rig and two coarser ones.
LEVELS = 3


def _chains(names: list[str], parents: np.ndarray) -> list[list[int]]:
    """Leaf-ending chains of joints that share a name stem (``tail_01`` ... ``tail_08``), root
    side first; only stems of ``TIP_CHAINS``."""
    stems = [re.sub(r"_?\d+$", "", n) for n in names]
    is_leaf = ~np.isin(np.arange(len(names)), parents[parents >= 0])
    out = []
    for leaf in np.flatnonzero(is_leaf):
        stem = stems[leaf]
        if not TIP_CHAINS.search(stem) or not re.search(r"\d+$", names[leaf]):
            continue
        chain, j = [int(leaf)], int(parents[leaf])
        while j >= 0 and stems[j] == stem and (parents == j).sum() == 1:
            chain.append(j)
            j = int(parents[j])
        out.append(chain[::-1])
    return out


def detail_levels(names: list[str], parents: np.ndarray) -> list[np.ndarray]:
    """(J,) bool masks of the joints to drop, one per level from the full rig (all False) to the
    coarsest; a level that would drop nothing more than the one before is left out, so the list
    has 1 to ``LEVELS`` masks, each dropping strictly more joints than the last."""
    parents = np.asarray(parents)
    J = len(names)
    level1 = np.array([bool(DIGITS.search(n)) for n in names])
    level2 = level1.copy()
    for chain in _chains(names, parents):
        if len(chain) >= 2:  # a one-joint chain is all tip: keep it
            level1[chain[-1]] = level2[chain[-1]] = True
        stem = re.sub(r"_?\d+$", "", names[chain[0]])
        if TAPERING_CHAINS.search(stem) and len(chain) >= 4:
            level2[chain[(len(chain) + 1) // 2:]] = True
    masks = [np.zeros(J, dtype=bool)]
    for m in (level1, level2):
        if m.sum() > masks[-1].sum():
            masks.append(m)
    return masks
