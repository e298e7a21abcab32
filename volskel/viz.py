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


def _draw_mesh(ax, pts2d, faces, max_faces=60_000, color="0.78"):
    from matplotlib.collections import PolyCollection

    if len(faces) > max_faces:
        faces = faces[np.random.default_rng(0).choice(len(faces), max_faces, replace=False)]
    ax.add_collection(PolyCollection(pts2d[faces], facecolors=color, edgecolors="none", alpha=0.55, zorder=1))


def _draw_skeleton(ax, pts2d, parents, color, size=14, label=None):
    for j, p in enumerate(parents):
        if p >= 0:
            ax.plot(pts2d[[p, j], 0], pts2d[[p, j], 1], "-", color=color, lw=1.6, zorder=3)
    ax.scatter(pts2d[:, 0], pts2d[:, 1], s=size, c=color, zorder=4, edgecolors="white", linewidths=0.5, label=label)


VIEW_AXES = {"front": (0, 1), "side": (2, 1), "top": (0, 2)}


def frame_view(ax, view: str, *points2d: np.ndarray, pad: float = 0.05) -> None:
    """Fit ``ax`` to every point of ``points2d`` ((n, 2) arrays in ``view``'s axes) with equal
    aspect and no ticks; a joint in the air is framed with the mesh, not cropped. The side view
    has +z (front) on the left: the character looks left."""
    pts = np.concatenate([np.asarray(p, dtype=np.float64).reshape(-1, 2) for p in points2d])
    lo, hi = pts.min(0), pts.max(0)
    centre, half = (lo + hi) / 2, max(float((hi - lo).max()), 1e-9) * (0.5 + pad)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    if view == "side":
        ax.invert_xaxis()
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def save_rig_preview(path, vertices: np.ndarray, faces: np.ndarray, skeleton, reference=None,
                     title: str | None = None, views=("front", "side")) -> None:
    """PNG of the mesh (grey) with the skeleton (blue) and optionally a reference skeleton
    (green), in ``views`` of "front" (x-y, as seen from the front: the character's left on the right),
    "side" (z-y, facing left) and "top" (x-z, front up). Points
    must be in a +y-up, +z-front frame."""
    plt = _pyplot()
    v = np.asarray(vertices, dtype=np.float64)
    fig, axes = plt.subplots(1, len(views), figsize=(4 * len(views), 4.4), constrained_layout=True)
    axes = np.atleast_1d(axes)
    for ax, name in zip(axes, views):
        a, b = VIEW_AXES[name]
        _draw_mesh(ax, v[:, [a, b]], np.asarray(faces))
        if reference is not None:
            _draw_skeleton(ax, reference.positions[:, [a, b]], reference.parents, "tab:green", 18, "reference")
        if skeleton is not None:
            _draw_skeleton(ax, skeleton.positions[:, [a, b]], skeleton.parents, "tab:blue", 14, "prediction" if reference is not None else None)
        shown = [v[:, [a, b]]] + [s.positions[:, [a, b]] for s in (reference, skeleton) if s is not None]
        frame_view(ax, name, *shown)
        ax.set_title(name, fontsize=9)
    if reference is not None:
        axes[0].legend(loc="lower left", fontsize=7, frameon=False)
    if title:
        fig.suptitle(title, fontsize=10)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=90, format="png")
    plt.close(fig)
