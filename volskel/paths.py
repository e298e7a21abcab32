"""Where datasets and training runs live: ``data/`` and ``runs/`` of the working directory (the
clone; both are gitignored and created on demand), or of ``$VOLSKEL_HOME`` when it is set.

With ``VOLSKEL_HOME=/big/disk/volskel``, every relative path that starts with ``data/`` or
``runs/`` — on the command line or in a training config — means that folder under it, so a work
tree that gets recreated keeps its datasets and checkpoints elsewhere, without a link.
"""

from __future__ import annotations

import os
from pathlib import Path

HOME_VARIABLE = "VOLSKEL_HOME"
_MANAGED = ("data", "runs")


def home() -> Path:
    """The folder that holds ``data/`` and ``runs/``: ``$VOLSKEL_HOME``, else the working directory."""
    value = os.environ.get(HOME_VARIABLE)
    return Path(value).expanduser() if value else Path(".")


def resolve(path: str | os.PathLike) -> Path:
    """``path`` itself, or under :func:`home` when it is relative and starts with data/ or runs/."""
    p = Path(path)
    if not p.is_absolute() and p.parts and p.parts[0] in _MANAGED and os.environ.get(HOME_VARIABLE):
        return home() / p
    return p
