r"""Animations of a servo run: the robot from above with its field of view, and its image.

:func:`fov_wedge`
    The camera's horizontal field of view from a pose as a triangle on the floor (world
    frame, metres): the rays through the left and right image borders.
:func:`animate_run`
    An animated GIF (matplotlib's Pillow writer): at each of a few poses of a recorded
    path, the top view (the path so far, the robot, its field-of-view wedge, the
    objects' footprints, the goal) beside the camera image rendered at that pose
    (:func:`epiopt.rendering.render`).

The poses come as arrays (``[x m, y m, alpha deg]`` rows, as
:func:`epiopt.servo_study.run_start` records them with ``trajectory``), so that a figure
script can draw them from its saved numbers. matplotlib is imported inside the functions.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import EpioptError, SceneError
from ..geometry import PlanarPose
from ..rendering import render
from .lines import draw_footprint

__all__ = ["animate_run", "fov_wedge"]


def fov_wedge(camera, pose_deg, length_m: float) -> np.ndarray:
    """The horizontal field of view from ``pose_deg`` as a triangle, shape ``(3, 2)`` (m).

    The camera centre and the points ``length_m`` along the optical axis's direction
    ``z = (cos alpha, sin alpha)`` of the rays through the image's left and right
    borders, ``z + (u - u0) / fu * r`` with ``u = -0.5`` and ``width - 0.5`` pixels and
    ``r = (sin alpha, -cos alpha)`` the image-right axis (:mod:`epiopt.geometry`).
    """
    x, y, a = pose_deg
    a = math.radians(a)
    z = np.array([math.cos(a), math.sin(a)])
    right = np.array([math.sin(a), -math.cos(a)])
    c = np.array([x, y], dtype=float)
    pts = [c]
    for u in (-0.5, camera.width - 0.5):
        ray = z + (u - camera.u0) / camera.fu * right
        pts.append(c + length_m * ray / np.linalg.norm(ray))
    return np.array(pts)


def _frame_indices(t: np.ndarray, max_frames: int) -> np.ndarray:
    """At most ``max_frames`` sample indices evenly spread in time, the last included."""
    if len(t) <= max_frames:
        return np.arange(len(t))
    times = np.linspace(t[0], t[-1], max_frames)
    return np.unique(np.minimum(np.searchsorted(t, times), len(t) - 1))


def animate_run(path, scene, times, poses_deg, desired_deg, *, title: str = "",
                max_frames: int = 40, fps: int = 5, dpi: int = 72,
                supersample: int = 2) -> Path:
    """Write an animated GIF of a recorded path: top view with the FOV, and the image.

    Parameters
    ----------
    path : str or Path
        The ``.gif`` to write.
    scene : epiopt.scene.Scene
        The objects (their footprints on the top view; the rendered images).
    times : (N,) array_like
        Times of the recorded poses, seconds.
    poses_deg : (N, 3) array_like
        ``[x m, y m, alpha deg]`` (world frame).
    desired_deg : (3,) array_like
        The goal ``[x m, y m, alpha deg]``.
    title : str
        Shown above the top view (with the time of each frame).
    max_frames : int
        At most this many animation frames (evenly spread in time, the last pose
        included), 1-200.
    fps, dpi : int
        Frames per second of the GIF, resolution of its frames.
    supersample : int
        Of the rendered images (:func:`epiopt.rendering.render`).

    Returns
    -------
    Path
        ``path``.
    """
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    t = np.asarray(times, dtype=float)
    P = np.asarray(poses_deg, dtype=float).reshape(-1, 3)
    if len(t) != len(P) or len(t) == 0:
        raise EpioptError(f"animate_run needs one time per pose, got {len(t)} times and "
                          f"{len(P)} poses")
    if not 1 <= int(max_frames) <= 200:
        raise EpioptError(f"max_frames must be 1-200, got {max_frames}")
    idx = _frame_indices(t, int(max_frames))
    cam = scene.camera
    d = np.asarray(desired_deg, dtype=float)
    xy = np.vstack([P[:, :2], d[None, :2], [o.center[:2] for o in scene.objects]])
    lo, hi = xy.min(axis=0) - 0.25, xy.max(axis=0) + 0.25
    length = 0.6 * float(np.max(hi - lo))

    fig, (ax, ax_im) = plt.subplots(1, 2, figsize=(8.4, 3.6), dpi=dpi,
                                    gridspec_kw={"width_ratios": [1.1, 1]})
    for obj in scene.objects:
        draw_footprint(ax, obj.footprint(), None, color="0.8", ec="0.4")
    ax.plot(P[:, 0], P[:, 1], color="0.8", lw=0.8)
    ax.plot(*d[:2], "*", color="#CC79A7", ms=10, label="goal")
    (done,) = ax.plot([], [], color="#0072B2", lw=1.4, label="path")
    (robot,) = ax.plot([], [], "ko", ms=4)
    wedge = plt.Polygon(fov_wedge(cam, P[0], length), closed=True, fc="#E69F00",
                        ec="#D55E00", alpha=0.25, label="field of view")
    ax.add_patch(wedge)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Y (m)")
    ax.legend(loc="upper right", fontsize=7)
    head = ax.set_title(title, fontsize=8)
    blank = np.full((cam.height, cam.width), scene.background)
    image = ax_im.imshow(blank, cmap="gray", vmin=0.0, vmax=1.0, interpolation="nearest")
    ax_im.set_xticks([])
    ax_im.set_yticks([])
    caption = ax_im.set_title("camera image", fontsize=8)
    fig.tight_layout()

    def update(k):
        i = idx[k]
        pose = PlanarPose(P[i, 0], P[i, 1], math.radians(P[i, 2]))
        done.set_data(P[:i + 1, 0], P[:i + 1, 1])
        robot.set_data([P[i, 0]], [P[i, 1]])
        wedge.set_xy(fov_wedge(cam, P[i], length))
        head.set_text(f"{title}  t = {t[i]:.1f} s" if title else f"t = {t[i]:.1f} s")
        try:
            image.set_data(render(scene, pose, supersample=supersample))
            caption.set_text("camera image")
        except SceneError:  # an object behind the camera or around it: no image
            image.set_data(blank)
            caption.set_text("camera image (an object is not in front of the camera)")
        return done, robot, wedge, image

    anim = FuncAnimation(fig, update, frames=len(idx), blit=False)
    path = Path(path)
    anim.save(str(path), writer=PillowWriter(fps=fps), dpi=dpi)
    plt.close(fig)
    return path
