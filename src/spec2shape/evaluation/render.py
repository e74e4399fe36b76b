"""Headless figures of shapes and spectra: shape panels with per-vertex error, spectrum plots.

The one renderer of the applications (``src/apply.py``) and of the evaluation's TensorBoard
figures (:class:`~spec2shape.evaluation.callbacks.HeadlineBaselines`); it lives in
``evaluation`` so that both layers can use it.

Rendering is matplotlib's Agg backend (no display, no GPU, already a dependency; see
docs/dependencies.md). A mesh is drawn as an orthographic projection with the painter's
algorithm: triangles are sorted by depth and filled by a ``PolyCollection`` in 2D, each
coloured by its colour-map value (the mean of its vertices' values, e.g. the distance to the
ground truth, as in the paper's figures) or a neutral grey, times Lambert shading
``0.35 + 0.65 |n · l|``. This is exact for the visible surface of convex-ish shapes and close
enough for faces and tubes; it costs O(m log m) per panel, milliseconds for 10⁴ triangles,
where mplot3d re-sorts and re-projects every artist and slows to seconds.

The camera is shared by all panels of a figure (so shapes are comparable): principal axes
of the first panel's vertices, the view along the axis of least variance; its sign is chosen
so that the area-weighted mean normal faces the camera (an open face surface is seen from
the front). With ``up`` (a world direction, e.g. +y for ICT faces) the screen's y axis is
``up`` projected onto the image plane, so faces are drawn upright. Point clouds are
scatter plots in the same projection, sorted by depth.
"""

from __future__ import annotations

import logging
import textwrap
from dataclasses import dataclass
from pathlib import Path

import matplotlib

from spec2shape.errors import InputError

matplotlib.use("Agg")  # headless: no display needed (must precede pyplot)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402

log = logging.getLogger(__name__)

__all__ = ["Panel", "camera_frame", "panel_figure", "plot_curves", "plot_spectra", "render_panels"]

_GREY = np.array([0.75, 0.76, 0.78])
_LIGHT = np.array([0.3, 0.4, 1.0]) / np.linalg.norm([0.3, 0.4, 1.0])


@dataclass
class Panel:
    """One shape of a figure.

    Attributes
    ----------
    title : str
    vertices : (n, 3) float array (mesh vertices or points)
    faces : (m, 3) int array, or None for a point cloud
    values : (n,) float array, optional
        Per-vertex scalar (e.g. error to the ground truth) mapped by the figure's colour map;
        None draws the shape grey.
    colors : (n, 3) float array in [0, 1], optional
        Explicit per-vertex colours (label / texture transfer); overrides ``values``.
    """

    title: str
    vertices: np.ndarray
    faces: np.ndarray | None = None
    values: np.ndarray | None = None
    colors: np.ndarray | None = None


def _normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    return np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])


def camera_frame(vertices: np.ndarray, faces: np.ndarray | None = None, up=None) -> np.ndarray:
    """(3, 3) rotation whose rows are the screen x, screen y and depth axes (see docstring)."""
    v = np.asarray(vertices, dtype=np.float64)
    _, _, vt = np.linalg.svd(v - v.mean(axis=0), full_matrices=False)
    frame = vt.copy()
    if faces is not None and len(faces):
        if _normals(v, np.asarray(faces)).sum(axis=0) @ frame[2] < 0:
            frame[2] *= -1
    if up is not None:
        y = np.asarray(up, dtype=np.float64) - (np.asarray(up) @ frame[2]) * frame[2]
        if np.linalg.norm(y) > 1e-6 * np.linalg.norm(up):  # up not along the view direction
            frame[1] = y / np.linalg.norm(y)
            frame[0] = np.cross(frame[1], frame[2])
    if np.linalg.det(frame) < 0:  # keep a right-handed frame (no mirror image)
        frame[0] *= -1
    return frame


def _draw(ax, panel: Panel, frame: np.ndarray, cmap, vmax: float) -> None:
    v = (np.asarray(panel.vertices, dtype=np.float64) - panel.vertices.mean(axis=0)) @ frame.T
    if panel.colors is not None:
        vertex_rgb = np.clip(np.asarray(panel.colors, dtype=np.float64)[:, :3], 0, 1)
    elif panel.values is not None:
        vertex_rgb = cmap(np.clip(np.asarray(panel.values) / vmax, 0, 1))[:, :3]
    else:
        vertex_rgb = np.broadcast_to(_GREY, v.shape)
    if panel.faces is None:
        order = np.argsort(v[:, 2])
        ax.scatter(v[order, 0], v[order, 1], s=6, c=vertex_rgb[order], linewidths=0)
    else:
        f = np.asarray(panel.faces, dtype=np.int64)
        n = _normals(v, f)
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
        shade = 0.35 + 0.65 * np.abs(n @ _LIGHT)
        rgb = np.clip(vertex_rgb[f].mean(axis=1) * shade[:, None], 0, 1)
        order = np.argsort(v[f, 2].mean(axis=1))
        polys = v[f[order]][:, :, :2]
        ax.add_collection(PolyCollection(polys, facecolors=rgb[order], edgecolors="none"))
        ax.autoscale_view()
    ax.set_aspect("equal")
    ax.set_axis_off()
    ax.set_title(textwrap.fill(panel.title, 30), fontsize=7)


def panel_figure(
    panels: list[Panel],
    ncols: int | None = None,
    title: str | None = None,
    value_label: str = "distance to ground truth",
    cmap: str = "inferno_r",
    vmax: float | None = None,
    panel_size: float = 2.4,
    up=None,
):
    """Shapes side by side (or in a grid of ``ncols``) as a matplotlib ``Figure``.

    All panels share one camera (:func:`camera_frame` of the first, ``up`` its screen-up
    world direction) and, where values are
    given, one colour scale ``[0, vmax]`` (default: the largest value), shown as a colour bar.
    The caller owns the figure (``plt.close(fig)``, or TensorBoard's ``add_figure``, which
    closes it); :func:`render_panels` writes it to a PNG.
    """
    if not panels:
        raise InputError("render_panels: no panels to draw.")
    ncols = ncols or len(panels)
    nrows = -(-len(panels) // ncols)
    frame = camera_frame(panels[0].vertices, panels[0].faces, up)
    values = [p.values for p in panels if p.values is not None and p.colors is None]
    vmax = vmax or (max(float(np.max(x)) for x in values) if values else 1.0) or 1.0
    colormap = plt.get_cmap(cmap)
    fig, axes = plt.subplots(
        nrows, ncols, figsize=(panel_size * ncols, panel_size * nrows + 0.4), squeeze=False
    )
    for ax, panel in zip(axes.ravel(), panels, strict=False):
        _draw(ax, panel, frame, colormap, vmax)
    for ax in axes.ravel()[len(panels) :]:
        ax.set_axis_off()
    if values:
        mappable = plt.cm.ScalarMappable(cmap=colormap, norm=plt.Normalize(0, vmax))
        fig.colorbar(mappable, ax=axes.ravel().tolist(), shrink=0.6, label=value_label)
    if title:  # wrapped to the figure's width (about 11 characters per inch at 9 pt)
        fig.suptitle(textwrap.fill(title, int(11 * panel_size * ncols)), fontsize=9)
    return fig


def render_panels(path: str | Path, panels: list[Panel], **options) -> Path:
    """:func:`panel_figure` of ``panels`` (``options``: its keywords) written to a PNG."""
    path = Path(path)
    fig = panel_figure(panels, **options)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_curves(
    path: str | Path,
    curves: dict[str, tuple[np.ndarray, np.ndarray]],
    xlabel: str,
    ylabel: str,
    title: str | None = None,
    logy: bool = False,
    logx: bool = False,
) -> Path:
    """Line plot of named ``(x, y)`` curves into a PNG (``logx``: symmetric log, so x = 0
    stays on the axis, linear below the smallest positive x)."""
    path = Path(path)
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for label, (x, y) in curves.items():
        ax.plot(x, y, marker="o" if len(x) <= 60 else None, ms=3, lw=1.2, label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if logy:
        ax.set_yscale("log")
    if logx:
        xs = np.concatenate([np.asarray(x, dtype=np.float64) for x, _ in curves.values()])
        positive = xs[xs > 0]
        ax.set_xscale("symlog", linthresh=float(positive.min()) if positive.size else 1.0)
        if xs.min() >= 0:
            ax.set_xlim(left=0)
    if title:
        ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_spectra(
    path: str | Path, spectra: dict[str, np.ndarray], title: str | None = None
) -> Path:
    """λ_i against i for named spectra (input, ρ of the result, FEM of the decoded mesh, …)."""
    curves = {
        name: (np.arange(1, len(ev) + 1), np.asarray(ev, dtype=np.float64))
        for name, ev in spectra.items()
        if ev is not None
    }
    return plot_curves(path, curves, "eigenvalue index i", "λ_i", title=title)
