r"""Drawings of a closed-loop run (:class:`epiopt.records.ServoResult`).

:func:`plot_trajectory`
    The run seen from above: the path coloured by phase, the camera heading at the
    frames coloured by time (with a colour bar), start, goal and end (with its time),
    the scene's objects as outlines (:meth:`epiopt.scene.Sphere.footprint`).
:func:`animate_result`
    An animated GIF: the robot from above beside both camera views (the exact apparent
    contours, the horizon and the epipole, an arrow when it is outside the image).
:func:`draw_pose`, :func:`draw_headings`, :func:`draw_circle`
    The pieces of such drawings for a given Axes: a camera pose as a dot and an arrow,
    the headings at a run's frames, the circle of a circular motion.
:func:`draw_distances`, :func:`runs_figure`
    Runs read back from JSON (:func:`epiopt.simulation.simulate_scenario`) from above
    beside their distance to the goal (Figs. 11 and 12).

matplotlib is imported inside the functions: importing this module does not need it.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import DegenerateGeometryError, SceneError
from ..geometry import Camera, PlanarPose, inverse_displacements
from ..records import ServoResult
from ..scenario import NORMALISED_CAMERA, Scenario
from .lines import draw_footprint

__all__ = ["animate_result", "draw_circle", "draw_distances", "draw_headings", "draw_pose",
           "plot_trajectory", "runs_figure"]

#: Colour map of the time along a run (the heading arrows and their colour bar).
TIME_CMAP = "viridis"

_PHASE_COLOURS = {"idle": "0.6", "translation": "#0072B2", "circular": "#D55E00",
                  "circular_unknown": "#009E73"}


def _arrow(ax, x, y, a, length, **kw):
    ax.annotate("", xy=(x + length * math.cos(a), y + length * math.sin(a)), xytext=(x, y),
                arrowprops={"arrowstyle": "->", **kw})


def draw_pose(ax, pose_deg, color, label=None, length: float = 0.15, **kw) -> None:
    """A camera pose ``[x m, y m, alpha deg]`` as a dot and an arrow along its axis."""
    x, y, a = pose_deg
    ax.plot(x, y, "o", color=color, ms=6, zorder=5, label=label, **kw)
    ax.annotate("", xy=(x + length * math.cos(math.radians(a)),
                        y + length * math.sin(math.radians(a))),
                xytext=(x, y), arrowprops={"arrowstyle": "->", "color": color, "lw": 1.4},
                zorder=5)


def draw_headings(ax, poses_deg, color, *, length: float = 0.12, dots: bool = False) -> None:
    """Thin arrows of ``length`` (m) along the headings of poses ``[x m, y m, alpha deg]``.

    With ``dots``, each pose also gets a small dot (drawn before its arrow).
    """
    for x, y, a in poses_deg:
        if dots:
            ax.plot(x, y, "o", color=color, ms=2.5)
        ax.annotate("", xy=(x + length * math.cos(math.radians(a)),
                            y + length * math.sin(math.radians(a))), xytext=(x, y),
                    arrowprops={"arrowstyle": "->", "color": color, "lw": 0.7})


def draw_circle(ax, radius: float, centre=(0.0, 0.0), label: str | None = None) -> None:
    """The circle of ``radius`` (m) about ``centre`` that the circular motions follow."""
    phi = np.linspace(0, 2 * math.pi, 361)
    ax.plot(centre[0] + radius * np.cos(phi), centre[1] + radius * np.sin(phi), color="0.75",
            lw=0.8, ls="--", label=label)


def _floats(values) -> np.ndarray:
    """``values`` as a float array (``None`` from JSON becomes NaN)."""
    return np.array([np.nan if v is None else v for v in np.ravel(values)], dtype=float)


def runs_figure(data: dict, styles, tol_position_m: float, *, figsize, width_ratio: float,
                circle_label: str, centre: bool = False, xlabel: str = "t (s)"):
    """Figs. 11, 12: the runs from above beside their distance to the goal.

    The circle of ``data["radius"]`` (and its centre marked, with ``centre``), then
    :func:`draw_distances` of ``data["runs"]``; returns ``(fig, ax, ax_err, lines)``.
    """
    import matplotlib.pyplot as plt

    fig, (ax, ax_err) = plt.subplots(1, 2, figsize=figsize, constrained_layout=True,
                                     gridspec_kw={"width_ratios": [width_ratio, 1]})
    draw_circle(ax, data["radius"], label=circle_label)
    if centre:
        ax.plot(*data["centre"], "+", color="0.4", ms=8)
    lines = draw_distances(ax, ax_err, data["runs"], styles, data["radius"], tol_position_m,
                           xlabel)
    return fig, ax, ax_err, lines


def draw_distances(ax, ax_err, runs: list[dict], styles, radius: float,
                   tol_position_m: float, xlabel: str = "t (s)") -> list:
    """Trajectories in ``ax`` (X, Y in m) and their distance to the goal in ``ax_err``.

    ``runs`` are :func:`epiopt.simulation.simulate_scenario` results (read back from
    JSON), labelled by their ``r_hat0`` in units of ``radius``, one line style each; the
    distance (log scale, against time) has the position tolerance dotted. Returns the
    lines.
    """
    lines = []
    for run_, ls in zip(runs, styles, strict=False):
        tr, goal = run_["trajectory"], run_["scenario"]["desired"]
        label = rf"$\hat r_0 = {run_['scenario']['control']['r_hat0'] / radius:g}\,r$"
        (line,) = ax.plot(tr["x"], tr["y"], ls=ls, label=label)
        err = np.hypot(_floats(tr["x"]) - goal[0], _floats(tr["y"]) - goal[1])
        ax_err.semilogy(_floats(tr["t"]), np.maximum(err, 1e-12), ls=ls,
                        color=line.get_color(), label=label)
        lines.append(line)
    ax.set_aspect("equal")
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Y (m)")
    ax_err.axhline(tol_position_m, color="0.5", lw=0.8, ls=":")
    ax_err.set_xlabel(xlabel)
    ax_err.set_ylabel("distance to the goal (m)")
    ax_err.set_title("Position error")
    ax_err.legend()
    return lines


def plot_trajectory(result: ServoResult, ax=None, *, scene=None, arrows: int = 30,
                    title: str | None = None):
    """Draw a run seen from above: the path by phase, the heading at the frames by time.

    Parameters
    ----------
    result : ServoResult
    ax : matplotlib Axes, optional (a new figure when None)
    scene : epiopt.scene.Scene, optional; its objects are drawn as outlines.
    arrows : int
        At most this many heading arrows (at the camera frames of the sampled loop, at
        evenly spaced samples of the continuous loop).
    title : str, optional

    Returns
    -------
    matplotlib Axes
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 5.5), constrained_layout=True)
    P = result.poses
    span = max(np.ptp(P[:, 0]), np.ptp(P[:, 1]), abs(result.desired[0] - P[0, 0]),
               abs(result.desired[1] - P[0, 1]), 0.2)
    L = 0.08 * span
    phases = np.array(result.phases)
    start = 0
    seen = set()
    for i in range(1, len(phases) + 1):
        if i == len(phases) or phases[i] != phases[start]:
            ph = phases[start]
            seg = P[max(0, start - 1):i]
            ax.plot(seg[:, 0], seg[:, 1], color=_PHASE_COLOURS.get(ph, "k"), lw=1.6,
                    label=None if ph in seen else ph.replace("_", " "))
            seen.add(ph)
            start = i
    if result.loop == "sampled" and result.frames:
        idx = [np.searchsorted(result.times, f.t) for f in result.frames]
    else:
        idx = list(range(len(result.times)))
    idx = sorted(set(idx))
    if len(idx) > arrows:
        idx = [idx[int(k)] for k in np.linspace(0, len(idx) - 1, arrows)]
    if idx:  # the heading arrows coloured by time, with their colour bar
        _time_arrows(ax, result, [min(i, len(P) - 1) for i in idx], L)
    for obj in scene.objects if scene is not None else ():
        draw_footprint(ax, obj.footprint(), obj.name or type(obj).__name__.lower(),
                       color="0.85", ec="0.5")
    ax.plot(P[0, 0], P[0, 1], "ko", ms=5, label="start")
    _arrow(ax, P[0, 0], P[0, 1], P[0, 2], 2 * L, color="k", lw=1.4)
    d = result.desired
    ax.plot(d[0], d[1], "o", color="#CC79A7", ms=6, label="goal")
    _arrow(ax, d[0], d[1], d[2], 2 * L, color="#CC79A7", lw=1.4)
    ax.plot(P[-1, 0], P[-1, 1], "x", color="k", ms=6,
            label=f"end (t = {result.times[-1]:.4g} s)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Y (m)")
    ax.legend(loc="best", fontsize=8)
    status = "converged" if result.converged else ("stopped" if not result.success
                                                   else "not converged")
    ax.set_title(title or f"{result.name or 'run'} ({result.measurement}, {status})",
                 fontsize=10)
    return ax


def _time_arrows(ax, result: ServoResult, idx: list[int], length: float) -> None:
    """Heading arrows at the samples ``idx``, coloured by time, a legend entry and a
    colour bar of the time (s)."""
    import matplotlib as mpl

    t = np.asarray(result.times, dtype=float)
    norm = mpl.colors.Normalize(t[0], max(t[-1], t[0] + 1e-9))
    cmap = mpl.colormaps[TIME_CMAP]
    P = result.poses
    for i in idx:
        _arrow(ax, P[i, 0], P[i, 1], P[i, 2], length, color=cmap(norm(t[i])), lw=0.8)
    where = "frames" if result.loop == "sampled" and result.frames else "samples"
    ax.plot([], [], ls="none", marker=r"$\rightarrow$", ms=9, color=cmap(0.5),
            label=f"camera heading (at the {where})")
    bar = ax.figure.colorbar(mpl.cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax,
                             shrink=0.8, pad=0.02)
    bar.set_label("t (s) of the heading arrows")


def _draw_view(ax, camera: Camera, scene, pose: PlanarPose, rho: float, title: str):
    """One camera view: the exact apparent contours, the horizon and the epipole."""
    ax.clear()
    W, H = camera.width, camera.height
    ax.set_xlim(-0.5, W - 0.5)
    ax.set_ylim(H - 0.5, -0.5)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(title, fontsize=8)
    ax.axhline(camera.v0, color="0.7", lw=0.6)
    if scene is not None:
        try:
            conics = scene.apparent_contours(pose)
        except SceneError:
            conics = []
        for c in conics:
            pts = c.sample(120)
            ax.fill(pts[:, 0], pts[:, 1], color="0.3")
    if math.isfinite(rho) and rho != 0.0:
        u = camera.u0 + 1.0 / rho
        if -0.5 <= u <= W - 0.5:
            ax.plot(u, camera.v0, "o", color="#D55E00", ms=5)
        else:
            edge = W - 3 if u > W else 2
            ax.annotate("", xy=(edge, camera.v0), xytext=(W / 2 + (edge - W / 2) * 0.8,
                                                         camera.v0),
                        arrowprops={"arrowstyle": "->", "color": "#D55E00"})
    ax.text(2, H - 4, "e at infinity" if rho == 0 else f"1/de = {rho:.3g} /px",
            fontsize=7, color="#D55E00")


def animate_result(result: ServoResult, path, *, scenario: Scenario | None = None,
                   fps: int = 8, max_frames: int = 120, dpi: int = 80) -> Path:
    """Write an animated GIF of a run: the robot from above and both camera views.

    The views are drawn from the exact apparent contours of the scenario's scene
    (conics), with the horizon and the epipole (an arrow when it is outside the
    image); without a scene only the horizon and the epipoles are drawn.

    Parameters
    ----------
    result : ServoResult
    path : str or Path, the ``.gif`` to write (matplotlib's Pillow writer).
    scenario : Scenario, optional; camera and scene of the views.
    fps, max_frames, dpi : animation settings.
    """
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    camera = scenario.camera if scenario is not None else NORMALISED_CAMERA
    scene = scenario.scene if scenario is not None else None
    desired = PlanarPose(*result.desired)
    idx = np.unique(np.linspace(0, len(result.times) - 1,
                                min(max_frames, len(result.times))).astype(int))
    fig = plt.figure(figsize=(9, 4.6), dpi=dpi)
    gs = fig.add_gridspec(2, 2, width_ratios=[1.3, 1])
    ax_top = fig.add_subplot(gs[:, 0])
    ax_a = fig.add_subplot(gs[0, 1])
    ax_d = fig.add_subplot(gs[1, 1])
    plot_trajectory(result, ax_top, scene=scene, arrows=0)
    (robot,) = ax_top.plot([], [], "s", color="k", ms=7)
    heading = ax_top.annotate("", xy=(0, 0), xytext=(0, 0),
                              arrowprops={"arrowstyle": "->", "color": "k", "lw": 1.6})
    clock = ax_top.text(0.02, 0.02, "", transform=ax_top.transAxes, fontsize=8)
    P = result.poses
    L = 0.15 * max(np.ptp(P[:, 0]), np.ptp(P[:, 1]), 0.2)

    def rho_pair(pose):
        try:
            return inverse_displacements(camera, pose, desired)
        except DegenerateGeometryError:
            return (0.0, 0.0)

    def update(k):
        i = idx[k]
        x, y, a = P[i]
        robot.set_data([x], [y])
        heading.xy = (x + L * math.cos(a), y + L * math.sin(a))
        heading.set_position((x, y))
        clock.set_text(f"t = {result.times[i]:.1f} s  ({result.phases[i].replace('_', ' ')})")
        pose = PlanarPose(x, y, a)
        ra, rd = rho_pair(pose)
        _draw_view(ax_a, camera, scene, pose, ra, "actual view")
        _draw_view(ax_d, camera, scene, desired, rd, "desired view")
        return (robot, heading, clock)

    anim = FuncAnimation(fig, update, frames=len(idx), blit=False)
    path = Path(path)
    anim.save(str(path), writer=PillowWriter(fps=fps))
    plt.close(fig)
    return path
