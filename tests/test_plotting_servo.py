"""Drawings of a closed-loop run (epiopt.plotting.servo): the path from above, the GIF.

References: the objects' footprints (:meth:`epiopt.scene.Sphere.footprint`, checked in
test_scene.py against their shadows) and the run's own end pose.
"""

from __future__ import annotations

import numpy as np
import pytest

from epiopt.plotting.lines import draw_footprint
from epiopt.plotting.servo import animate_result, plot_trajectory
from epiopt.scenario import load_scenario
from epiopt.simulation import simulate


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
