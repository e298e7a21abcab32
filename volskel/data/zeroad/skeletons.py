"""0 A.D. standard skeletons (``art/skeletons/*.xml``)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class StandardSkeleton:
    """A ``<standard_skeleton>``: bone names in depth-first document order (PMD bone i is
    names[i]) and each bone's parent index (-1 for the top-level bones; there may be several)."""

    file: str
    id: str
    names: tuple[str, ...]
    parents: np.ndarray

    def __len__(self) -> int:
        return len(self.names)

    def is_leaf(self) -> np.ndarray:
        """(B,) bool: bones without children in the XML."""
        leaf = np.ones(len(self), bool)
        leaf[self.parents[self.parents >= 0]] = False
        return leaf


def parse_skeleton_xml(data: bytes, file: str) -> list[StandardSkeleton]:
    """Every ``<standard_skeleton>`` of one XML file."""
    root = ET.fromstring(data)
    out = []
    for std in root.iter("standard_skeleton"):
        names, parents = [], []

        def walk(elem, parent):
            for b in elem.findall("bone"):
                names.append(b.get("name"))
                parents.append(parent)
                walk(b, len(names) - 1)

        walk(std, -1)
        out.append(StandardSkeleton(file, std.get("id") or "", tuple(names), np.array(parents, dtype=np.int64)))
    return out
