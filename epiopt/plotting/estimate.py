r"""Drawings of an epipole estimate: both views with contours, tangents and epipoles.

The figure is the paper's Fig. 6, 7 and 19 style: the actual view (a) and the desired
view (d) side by side, each with its apparent contours, the two outer epipolar
tangents of every contour drawn through the estimated epipole, their tangency points
and the epipole itself (or, when it is far outside the image or at infinity, an arrow
at the image border pointing to it). A known true epipole can be drawn too.

Computing is separate from drawing:

:func:`estimate_overlay`
    Everything the figure shows, as numbers (pixels, OpenCV image coordinates ``(u,
    v)``, u right, v down, origin top-left): an :class:`EstimateOverlay` of two
    :class:`ViewOverlay`. No matplotlib.
:func:`plot_estimate`
    Draws an overlay into a new (or given) matplotlib figure and returns it.
:func:`save_estimate_plot`
    :func:`plot_estimate` and ``savefig``.

The tangent lines are the lines through the horizon epipole ``e = (1, 0, rho)``
(centred homogeneous coordinates, ``rho = 1 / de`` in 1/pixel) and the tangency
points ``x`` (:func:`epiopt.plotting.lines.epipolar_line`), clipped to the axes by
:func:`epiopt.plotting.lines.clip_line`. The tangency points are the estimator's own
(``result.tangents``, the B-spline parameters at the optimum) when it gives them for
both views, otherwise the outer tangents of :func:`epiopt.tangents.tangent_parameters`
at the estimated epipole.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..contours import ClosedBSpline
from ..errors import ContourError, EstimationError
from ..estimation.result import EstimationResult
from ..tangents import tangent_parameters
from .lines import clip_line, epipolar_line

__all__ = [
    "EstimateOverlay",
    "ViewOverlay",
    "estimate_overlay",
    "plot_estimate",
    "save_estimate_plot",
]

#: An epipole within this many image widths (heights) of the image is drawn inside
#: the (enlarged) axes; farther ones get an arrow at the border.
NEAR_FACTOR = 0.75

#: Points per drawn contour.
CONTOUR_SAMPLES = 256

#: Size of the figure, inches.
FIGSIZE = (10.0, 4.2)

#: Colour and text box of a view's notes (problems met while computing): dark red on
#: an almost opaque white box, readable on the dark background of a camera image.
NOTE_COLOR = "#8B0000"
NOTE_BOX = {"boxstyle": "round,pad=0.3", "facecolor": "white", "edgecolor": NOTE_COLOR,
            "alpha": 0.9}


@dataclass
class ViewOverlay:
    """What one view of the figure shows (pixels; OpenCV image coordinates).

    Attributes
    ----------
    view : str
        ``"a"`` (actual) or ``"d"`` (desired).
    image_size : (int, int)
        ``(width, height)`` of the image, pixels.
    principal_point : (float, float)
        ``(u0, v0)``, pixels.
    contours : list of ndarray
        One ``(n, 2)`` polygon per object (samples of the spline).
    rho : float
        Estimated inverse displacement ``1 / de``, 1/pixel (nan when unknown).
    epipole : (float, float) or None
        Estimated epipole, pixels; None at infinity or when unknown.
    tangent_points : ndarray, shape (K, 2, 2)
        The two tangency points of each object, pixels (nan where none).
    lines : ndarray, shape (K, 2, 3)
        The tangent lines, homogeneous pixel coordinates ``l . (u, v, 1) = 0``.
    true_rho : float or None
        The true ``1 / de`` when known.
    true_epipole : (float, float) or None
        The true epipole, pixels (None at infinity or unknown).
    image : ndarray or None
        The camera image to draw under the contours (grey levels), if any.
    notes : list of str
        Problems met while computing (for example an epipole inside a contour).
    """

    view: str
    image_size: tuple[int, int]
    principal_point: tuple[float, float]
    contours: list[np.ndarray]
    rho: float
    epipole: tuple[float, float] | None
    tangent_points: np.ndarray
    lines: np.ndarray
    true_rho: float | None = None
    true_epipole: tuple[float, float] | None = None
    image: np.ndarray | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def name(self) -> str:
        return "actual" if self.view == "a" else "desired"

    def bounds(self) -> tuple[float, float, float, float]:
        """Axes limits ``(u_min, u_max, v_min, v_max)``: the image, enlarged to show a
        near epipole (estimated or true)."""
        w, h = self.image_size
        u_lo, u_hi, v_lo, v_hi = -0.5, w - 0.5, -0.5, h - 0.5
        for e in (self.epipole, self.true_epipole):
            if e is None:
                continue
            if (-NEAR_FACTOR * w <= e[0] <= (1 + NEAR_FACTOR) * w
                    and -NEAR_FACTOR * h <= e[1] <= (1 + NEAR_FACTOR) * h):
                pad = 0.04 * w
                u_lo, u_hi = min(u_lo, e[0] - pad), max(u_hi, e[0] + pad)
                v_lo, v_hi = min(v_lo, e[1] - pad), max(v_hi, e[1] + pad)
        return u_lo, u_hi, v_lo, v_hi


@dataclass
class EstimateOverlay:
    """Both views of an estimate, ready to draw (see :func:`plot_estimate`).

    Attributes
    ----------
    actual, desired : ViewOverlay
    title : str
        A one-line description (method, variant, success).
    success : bool
        The estimate's ``success``.
    """

    actual: ViewOverlay
    desired: ViewOverlay
    title: str
    success: bool

    @property
    def views(self) -> tuple[ViewOverlay, ViewOverlay]:
        return (self.actual, self.desired)


# --------------------------------------------------------------------------- compute
def _epipole_px(rho: float, pp) -> tuple[float, float] | None:
    if rho is None or not math.isfinite(rho) or rho == 0.0:
        return None
    return (pp[0] + 1.0 / rho, pp[1])


def _tangency_points(result: EstimationResult, view: str, splines, rho, pp, notes):
    """(K, 2, 2) tangency points: the estimator's own, else recomputed at rho."""
    k = len(splines)
    pts = np.full((k, 2, 2), np.nan)
    if not math.isfinite(rho):
        return pts
    s = result.tangents.get(view) if result.method != "grid" else None
    if s is not None and np.shape(s) == (k, 2):
        s = np.asarray(s, dtype=float)
        for i, spl in enumerate(splines):
            pts[i] = spl.evaluate(s[i])
        return pts
    for i, spl in enumerate(splines):
        try:
            ts = tangent_parameters(spl, rho, pp)
        except ContourError as exc:
            notes.append(f"contour {i}: {exc}")
            continue
        pts[i] = ts.outer_points
    return pts


def _as_splines(splines, view: str) -> list[ClosedBSpline]:
    if isinstance(splines, ClosedBSpline) or not isinstance(splines, (list, tuple)):
        raise EstimationError(f"the contours of view {view} must be a list of ClosedBSpline")
    for i, s in enumerate(splines):
        if not isinstance(s, ClosedBSpline):
            raise EstimationError(f"contour {i} of view {view} must be a ClosedBSpline, got "
                                  f"{type(s).__name__}")
    return list(splines)


def _image_size(size, images, view_index: int) -> tuple[int, int]:
    if size is not None:
        try:
            w, h = (int(x) for x in size)
        except (TypeError, ValueError) as exc:
            raise EstimationError(f"image_size must be (width, height), got {size!r}") from exc
        if w <= 0 or h <= 0:
            raise EstimationError(f"image_size must be positive, got {size!r}")
        return w, h
    if images is not None and images[view_index] is not None:
        shape = np.shape(images[view_index])
        return int(shape[1]), int(shape[0])
    raise EstimationError("estimate_overlay needs image_size=(width, height) or the images")


def estimate_overlay(result: EstimationResult, splines_a, splines_d, *,
                     image_size=None, images=None, truth=None,
                     samples: int = CONTOUR_SAMPLES) -> EstimateOverlay:
    """Compute what the estimate figure shows.

    Parameters
    ----------
    result : EstimationResult
        The estimate (any method; a failed one is drawn with what it has).
    splines_a, splines_d : list of ClosedBSpline
        The contours the estimate was made from, pixels, in corresponding order.
    image_size : (width, height), optional
        Image size in pixels; taken from ``images`` when not given.
    images : (image_a, image_d), optional
        Grey images drawn under the contours.
    truth : (rho_a, rho_d), optional
        True inverse displacements (1/pixel), drawn as a second epipole marker.
    samples : int
        Points per drawn contour.

    Returns
    -------
    EstimateOverlay

    Raises
    ------
    EstimationError
        for contours that are not lists of splines, lists of different lengths, or no
        image size.
    """
    if not isinstance(result, EstimationResult):
        raise EstimationError(f"result must be an EstimationResult, got "
                              f"{type(result).__name__}")
    sa, sd = _as_splines(splines_a, "a"), _as_splines(splines_d, "d")
    if len(sa) != len(sd):
        raise EstimationError(f"the views have different numbers of contours ({len(sa)} and "
                              f"{len(sd)})")
    if images is not None and len(images) != 2:
        raise EstimationError("images must be a pair (image_a, image_d)")
    pp = (float(result.principal_point[0]), float(result.principal_point[1]))
    true = (None, None)
    if truth is not None:
        true = tuple(float(t) for t in truth)
        if len(true) != 2:
            raise EstimationError("truth must be a pair (rho_a, rho_d)")
    views = []
    for i, (view, splines, rho) in enumerate((("a", sa, result.rho_a),
                                              ("d", sd, result.rho_d))):
        rho = float(rho)
        notes: list[str] = []
        pts = _tangency_points(result, view, splines, rho, pp, notes)
        lines = np.full((len(splines), 2, 3), np.nan)
        for k in range(len(splines)):
            for j in range(2):
                if np.all(np.isfinite(pts[k, j])):
                    lines[k, j] = epipolar_line(rho, pts[k, j], pp)
        trho = true[i]
        views.append(ViewOverlay(
            view=view, image_size=_image_size(image_size, images, i), principal_point=pp,
            contours=[s.sample(int(samples)) for s in splines], rho=rho,
            epipole=_epipole_px(rho, pp), tangent_points=pts, lines=lines,
            true_rho=trho, true_epipole=_epipole_px(trho, pp) if trho is not None else None,
            image=None if images is None else (None if images[i] is None
                                               else np.asarray(images[i])),
            notes=notes))
    status = "success" if result.success else "FAILED"
    method = result.method if result.method != "paper" else (
        "paper Eq. (9)" if result.variant == "symmetric" else "paper Eq. (11)")
    title = f"epipole estimate: {method}, {result.variant} variant, {status}"
    return EstimateOverlay(views[0], views[1], title, bool(result.success))


# --------------------------------------------------------------------------- drawing
def _describe_epipole(name: str, e, rho: float) -> str:
    if rho is None or not math.isfinite(rho):
        return f"{name}: unknown"
    if e is None:
        return f"{name} at infinity"
    return f"{name} = ({_fmt_u(e[0])}, {e[1]:.1f}) px"


def _fmt_u(u: float) -> str:
    return f"{u:.1f}" if abs(u) < 1e4 else f"{u:.3g}"


def _border_arrow(ax, v: ViewOverlay, e, rho, color, label, below: bool):
    """An arrow at the image border pointing along the horizon to a far epipole."""
    u_lo, u_hi, v_lo, v_hi = v.bounds()
    y = v.principal_point[1]
    right = (rho >= 0) if e is None else (e[0] > 0.5 * (u_lo + u_hi))
    x_tip = u_hi - 2 if right else u_lo + 2
    x_tail = x_tip - 0.12 * (u_hi - u_lo) * (1 if right else -1)
    where = "at infinity" if e is None else f"at u = {_fmt_u(e[0])} px"
    dy = 0.03 * (v_hi - v_lo)
    y_arrow = y + (0.5 * dy if below else -0.5 * dy)
    ax.annotate("", xy=(x_tip, y_arrow), xytext=(x_tail, y_arrow),
                arrowprops={"arrowstyle": "->", "color": color, "lw": 1.5})
    ax.text(x_tail, y + (dy if below else -dy), f"{label} {where}", color=color,
            ha="right" if right else "left", va="top" if below else "bottom", fontsize=7,
            bbox={**NOTE_BOX, "edgecolor": color}, zorder=6)  # readable on a dark image


def _draw_view(ax, v: ViewOverlay, letter: str) -> None:
    import matplotlib as mpl
    from matplotlib.patches import Rectangle

    w, h = v.image_size
    box = v.bounds()
    if v.image is not None:
        img = np.asarray(v.image)
        top = 255.0 if img.dtype == np.uint8 else (65535.0 if img.dtype == np.uint16
                                                   else max(1.0, float(np.max(img))))
        ax.imshow(img, cmap="gray", vmin=0.0, vmax=top, extent=(-0.5, w - 0.5, h - 0.5, -0.5),
                  interpolation="nearest", zorder=0)
    ax.add_patch(Rectangle((-0.5, -0.5), w, h, fill=False, ec="0.4", lw=0.8, zorder=1))
    ax.axhline(v.principal_point[1], color="0.6", lw=0.6, ls=":", zorder=1,
               label="horizon v = v0")
    colors = mpl.rcParams["axes.prop_cycle"].by_key().get("color", ["C0", "C1", "C2"])
    for k, c in enumerate(v.contours):
        col = colors[k % len(colors)]
        closed = np.vstack([c, c[:1]])
        ax.plot(closed[:, 0], closed[:, 1], color=col, lw=1.4, zorder=3,
                label=f"contour {k}")
        for j in range(2):
            seg = clip_line(v.lines[k, j], box)
            if seg is not None:
                ax.plot(seg[:, 0], seg[:, 1], color=col, lw=0.9, ls="--", zorder=2)
        p = v.tangent_points[k]
        ok = np.all(np.isfinite(p), axis=1)
        if np.any(ok):
            ax.plot(p[ok, 0], p[ok, 1], "o", ms=4, mfc="white", mec=col, zorder=4)
    if np.any(np.isfinite(v.lines)):  # one legend entry for every tangent and its points
        ax.plot([], [], color="0.35", lw=0.9, ls="--", marker="o", ms=4, mfc="white",
                mec="0.35", label="epipolar tangents, tangency points")
    sub = "a" if v.view == "a" else "d"
    name = f"e_{sub}"
    if math.isfinite(v.rho):
        e = v.epipole
        inside = e is not None and box[0] <= e[0] <= box[1]
        if inside:
            ax.plot(e[0], e[1], "x", color="#D00000", ms=9, mew=2, zorder=5,
                    label=f"estimated {name}")
        else:
            _border_arrow(ax, v, e, v.rho, "#D00000", f"estimated {name}", below=False)
    if v.true_rho is not None:
        e = v.true_epipole
        if e is not None and box[0] <= e[0] <= box[1]:
            ax.plot(e[0], e[1], "o", ms=10, mfc="none", mec="#009E73", mew=1.5, zorder=5,
                    label=f"true {name}")
        else:
            _border_arrow(ax, v, e, v.true_rho, "#009E73", f"true {name}", below=True)
    ax.set_xlim(box[0], box[1])
    ax.set_ylim(box[3], box[2])  # v down
    ax.set_aspect("equal")
    ax.set_xlabel("u (px)")
    ax.set_ylabel("v (px)")
    ax.set_title(f"({letter}) {v.name} view: {_describe_epipole(name, v.epipole, v.rho)}")
    if v.notes:  # dark text on a light box: readable over a dark image
        ax.text(0.01, 0.01, "\n".join(v.notes), transform=ax.transAxes, fontsize=6,
                color=NOTE_COLOR, va="bottom", zorder=6, bbox=NOTE_BOX)
    ax.legend(loc="upper right", fontsize=6, framealpha=0.8)


def plot_estimate(overlay: EstimateOverlay, fig: Any = None):
    """Draw both views of an estimate (the paper's Fig. 6, 7, 19 style).

    Parameters
    ----------
    overlay : EstimateOverlay
        From :func:`estimate_overlay`.
    fig : matplotlib.figure.Figure, optional
        A figure to draw into (cleared); a new one when None.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if not isinstance(overlay, EstimateOverlay):
        raise EstimationError("plot_estimate needs an EstimateOverlay (estimate_overlay())")
    if fig is None:
        import matplotlib.pyplot as plt

        fig = plt.figure(figsize=FIGSIZE)
    else:
        fig.clear()
    axes = fig.subplots(1, 2)
    for ax, v, letter in zip(axes, overlay.views, "ab"):
        _draw_view(ax, v, letter)
    fig.suptitle(overlay.title, fontsize=9)
    return fig


def save_estimate_plot(overlay: EstimateOverlay, path, *, dpi: int = 150) -> Path:
    """Draw an overlay with :func:`plot_estimate` and save it (format from the suffix).

    Raises
    ------
    EstimationError
        when the file cannot be written.
    """
    from matplotlib.figure import Figure

    path = Path(path)
    fig = plot_estimate(overlay, fig=Figure(figsize=FIGSIZE))  # no pyplot state
    try:
        fig.savefig(path, dpi=dpi, bbox_inches="tight")
    except (OSError, ValueError) as exc:
        raise EstimationError(f"cannot write the plot {str(path)!r}: {exc}") from None
    return path
