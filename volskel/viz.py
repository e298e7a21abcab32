"""Pictures for people: feature cross-sections and rig previews (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .util import atomic_path


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_feature_slices(features, path: str | Path) -> None:
    """PNG of each channel's mid cross-sections (rows: channels; columns: x, y, z mid planes)."""
    from .features.volume import CHANNELS

    plt = _pyplot()
    ch = features.channels
    mid = np.argwhere(features.mask).mean(axis=0).round().astype(int) if features.mask.any() else [ch.shape[1] // 2] * 3
    fig, axes = plt.subplots(len(CHANNELS), 3, figsize=(8, 2.6 * len(CHANNELS)), constrained_layout=True)
    titles = ("x = mid (side)", "y = mid (top)", "z = mid (front)")
    for c, name in enumerate(CHANNELS):
        vol = ch[c]
        if name == "sdf":
            lim = max(float(np.abs(vol).max()), 1e-6)
            kw = dict(cmap="RdBu", vmin=-lim, vmax=lim)
        elif name in ("k1", "k2"):
            surf = vol[features.surface]
            lim = float(np.percentile(np.abs(surf), 95)) if surf.size else 1.0
            kw = dict(cmap="coolwarm", vmin=-lim, vmax=lim)
        else:
            kw = dict(cmap="viridis")
        for a in range(3):
            sl = np.take(vol, mid[a], axis=a)
            # side and front views with +y up; the top view with +z up
            img = sl if a == 0 else sl.T
            im = axes[c, a].imshow(img, origin="lower", **kw)
            axes[c, a].set_title(f"{name}: {titles[a]}", fontsize=9)
            axes[c, a].set_xticks([])
            axes[c, a].set_yticks([])
        fig.colorbar(im, ax=axes[c, :].tolist(), shrink=0.8)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=80, format="png")
    plt.close(fig)
