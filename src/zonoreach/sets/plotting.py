"""Matplotlib drawing of 2-D sets (matplotlib is the optional extra ``plot``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from zonoreach._validation import FloatArray


def _pyplot() -> Any:
    try:
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("plotting needs matplotlib: pip install 'zonoreach[plot]'") from exc
    return plt


def plot_polygon(vertices: FloatArray, ax: Any = None, **kwargs: Any) -> Any:
    """Draw a convex polygon given by CCW vertices (q, 2) and return the matplotlib artist.

    One vertex is drawn as a point, two as a segment, more as a filled polygon. Keyword
    arguments go to matplotlib (defaults: ``alpha=0.4``, ``edgecolor`` = face colour).
    """
    plt = _pyplot()
    if ax is None:
        ax = plt.gca()
    v = np.asarray(vertices, dtype=float)
    if v.shape[0] <= 2:
        style = {k: kwargs[k] for k in ("color", "label", "zorder") if k in kwargs}
        (artist,) = ax.plot(v[:, 0], v[:, 1], marker="o" if v.shape[0] == 1 else None, **style)
    else:
        from matplotlib.patches import Polygon

        kwargs.setdefault("alpha", 0.4)
        artist = Polygon(v, closed=True, **kwargs)
        ax.add_patch(artist)
    ax.update_datalim(v)
    ax.autoscale_view()
    return artist


def polygon_svg(vertices: FloatArray, size: int = 160) -> str:
    """Return a small standalone SVG drawing of a polygon (for Jupyter's ``_repr_svg_``)."""
    v = np.asarray(vertices, dtype=float)
    lo, hi = v.min(axis=0), v.max(axis=0)
    span = float(max(np.max(hi - lo), 1e-12))
    pad = 0.05 * span
    scale = (size - 2) / (span + 2 * pad)
    pts = (v - lo + pad) * scale
    pts[:, 1] = size - pts[:, 1]  # SVG's y axis points down
    path = " ".join(f"{x:.2f},{y:.2f}" for x, y in pts)
    return (
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{size}" height="{size}">'
        f'<polygon points="{path}" fill="#4c72b0" fill-opacity="0.4" stroke="#4c72b0"/></svg>'
    )
