"""Drawings of a closed-loop run (epiopt.plotting.servo): the path from above, the GIF.

References: the objects' footprints (:meth:`epiopt.scene.Sphere.footprint`, checked in
test_scene.py against their shadows) and the run's own end pose.
"""

from __future__ import annotations

import math

import matplotlib.pyplot as plt
import numpy as np
import pytest

from epiopt.contours import fit_closed_bspline
from epiopt.plotting.lines import draw_footprint, image_box, tangent_segments
from epiopt.plotting.servo import (
    animate_result,
    draw_circle,
    draw_headings,
    draw_pose,
    plot_trajectory,
    runs_figure,
)
from epiopt.scenario import load_scenario
from epiopt.scene import Conic
from epiopt.simulation import simulate
from epiopt.tangents import tangent_parameters


def test_plot_trajectory_draws_the_path_and_the_objects():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenario = load_scenario("exp_general_motion")
    res = simulate(scenario, measurement="ideal", duration_s=3.0)
    ax = plot_trajectory(res, scene=scenario.scene)
    try:
        fills = [p for p in ax.patches if hasattr(p, "get_xy")]
        assert len(fills) == len(scenario.scene.objects)
        for patch, obj in zip(fills, scenario.scene.objects, strict=True):
            np.testing.assert_allclose(patch.get_xy()[:-1], obj.footprint()[:-1], atol=1e-12)
        path = np.vstack([ln.get_xydata() for ln in ax.lines if len(ln.get_xydata()) > 1])
        assert np.isin(res.poses[-1, :2], path).all()  # the path runs to the end pose
        draw_footprint(ax, scenario.scene.objects[0].footprint(), "again")
        assert len([p for p in ax.patches if hasattr(p, "get_xy")]) == len(fills) + 1
    finally:
        plt.close(ax.figure)


@pytest.mark.slow
def test_animation_writes_a_gif(tmp_path):
    scenario = load_scenario("exp_general_motion").replace(duration_s=2.0)
    res = simulate(scenario)
    path = animate_result(res, tmp_path / "a.gif", scenario=scenario, max_frames=4)
    from PIL import Image

    with Image.open(path) as im:
        assert im.format == "GIF" and im.n_frames == 4


# ------------------------------------------------------------
# Drawing helpers added to epiopt.plotting (tangent segments, poses, headings, circles).

PP = (160.0, 120.0)


def test_tangent_segments_join_the_tangency_point_and_the_epipole():
    spline = fit_closed_bspline(Conic.from_ellipse(150.0, 130.0, 30.0, 18.0, 0.4).sample(400))
    box = image_box(320, 240)
    for rho in (1 / 700.0, -1 / 250.0, 0.0):
        t = tangent_parameters(spline, rho, PP)
        segs = tangent_segments(spline, t.outer, rho, PP, box)
        assert len(segs) == 2
        for seg, x in zip(segs, t.outer_points, strict=True):
            assert seg[4:] == pytest.approx(list(x), abs=1e-9)
            e = np.array([1.0, 0.0, rho])  # the epipole, centred homogeneous
            for end in (seg[0:2], seg[2:4]):
                m = np.array([e, [x[0] - PP[0], x[1] - PP[1], 1.0],
                              [end[0] - PP[0], end[1] - PP[1], 1.0]])
                assert abs(np.linalg.det(m)) < 1e-6 * (1 + abs(rho) * 1e3)
            u0, u1 = sorted([seg[0], seg[2]])
            assert u0 == pytest.approx(-0.5) and u1 == pytest.approx(319.5)  # across


def test_a_tangent_that_misses_the_image_has_nan_ends():
    spline = fit_closed_bspline(Conic.from_ellipse(150.0, 130.0, 30.0, 18.0, 0.4).sample(400))
    t = tangent_parameters(spline, 0.0, PP)
    (seg, _) = tangent_segments(spline, t.outer, 0.0, PP, image_box(20, 20))
    assert all(math.isnan(v) for v in seg[:4])


def test_pose_headings_and_circle():
    fig, ax = plt.subplots()
    draw_pose(ax, [1.0, 2.0, 90.0], "k", "start", length=0.5)
    (dot,) = ax.lines
    assert dot.get_label() == "start" and list(dot.get_xydata()[0]) == [1.0, 2.0]
    (arrow,) = ax.texts
    assert arrow.xy == pytest.approx((1.0, 2.5))
    draw_headings(ax, [[0.0, 0.0, 0.0], [1.0, 1.0, 180.0]], "r", length=0.2, dots=True)
    assert len(ax.lines) == 3 and ax.texts[-1].xy == pytest.approx((0.8, 1.0))
    draw_circle(ax, 2.0, centre=(1.0, -1.0))
    xy = ax.lines[-1].get_xydata()
    np.testing.assert_allclose(np.hypot(xy[:, 0] - 1.0, xy[:, 1] + 1.0), 2.0)
    plt.close(fig)


def test_runs_figure_draws_each_run_and_its_distance_to_the_goal():
    """Runs as read back from JSON (None for NaN): the path and hypot(x - xg, y - yg)."""
    runs = [{"trajectory": {"t": [0.0, 1.0, 2.0], "x": [3.0, 1.0, 1.0], "y": [4.0, 0.0, None]},
             "scenario": {"desired": [1.0, 0.0, 180.0], "control": {"r_hat0": 3.0}}},
            {"trajectory": {"t": [0.0, 1.0], "x": [0.0, 1.0], "y": [1.0, 0.0]},
             "scenario": {"desired": [1.0, 0.0, 180.0], "control": {"r_hat0": 0.0}}}]
    data = {"radius": 1.5, "centre": [0.0, 0.0], "runs": runs}
    fig, ax, ax_err, lines = runs_figure(data, ["-", "--"], 0.01, figsize=(6, 3),
                                         width_ratio=1.5, circle_label="circle", centre=True)
    try:
        assert len(lines) == 2 and lines[0].get_label() == r"$\hat r_0 = 2\,r$"
        np.testing.assert_allclose(lines[1].get_xydata(), [[0.0, 1.0], [1.0, 0.0]])
        err = [ln for ln in ax_err.lines if ln.get_label().startswith("$")]
        np.testing.assert_allclose(err[0].get_ydata()[:2], [math.hypot(2.0, 4.0), 1e-12])
        assert math.isnan(err[0].get_ydata()[2])
        assert err[1].get_linestyle() == "--" and err[1].get_color() == lines[1].get_color()
        tol = [ln for ln in ax_err.lines if list(ln.get_ydata()) == [0.01, 0.01]]
        assert len(tol) == 1
        circle = [ln for ln in ax.lines if ln.get_label() == "circle"][0].get_xydata()
        np.testing.assert_allclose(np.hypot(circle[:, 0], circle[:, 1]), 1.5)
    finally:
        plt.close(fig)


def test_plot_trajectory_shows_the_time_and_names_the_heading_arrows():
    scenario = load_scenario("exp_general_motion")
    res = simulate(scenario, measurement="ideal", duration_s=3.0)
    ax = plot_trajectory(res, scene=scenario.scene, arrows=5)
    try:
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        where = "frames" if res.loop == "sampled" else "samples"
        assert f"camera heading (at the {where})" in labels
        assert f"end (t = {res.times[-1]:.4g} s)" in labels
        bars = [a for a in ax.figure.axes if a is not ax]
        assert len(bars) == 1 and bars[0].get_ylabel().startswith("t (s)")
        lo, hi = bars[0].get_ylim()
        assert lo == pytest.approx(res.times[0]) and hi == pytest.approx(res.times[-1])
        # the arrows' colours change with time: the first and the last differ
        arrows = [a for a in ax.texts if getattr(a, "arrow_patch", None) is not None]
        cols = [a.arrow_patch.get_edgecolor() for a in arrows[:5]]
        assert len(cols) == 5 and not np.allclose(cols[0], cols[-1])
    finally:
        plt.close(ax.figure)
    ax = plot_trajectory(res, arrows=0)  # no arrows (the animation): no colour bar
    assert len(ax.figure.axes) == 1
    plt.close(ax.figure)
