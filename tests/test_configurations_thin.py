"""epiopt.configurations.mirrored_start against the relative configuration of the poses."""

from __future__ import annotations

import math

import pytest

from epiopt import PlanarPose
from epiopt.configurations import mirrored_start
from epiopt.geometry import relative_configuration


@pytest.mark.parametrize("goal, angle", [((0.5, -0.866, 120.0), 60.0),
                                         ((1.0, 0.0, 180.0), 30.0),
                                         ((-0.3, 2.0, 10.0), 45.0)])
def test_mirrored_start_is_on_the_goal_circle_on_the_other_side(goal, angle):
    start = PlanarPose.from_degrees(*mirrored_start(goal, angle))
    desired = PlanarPose.from_degrees(*goal)
    rc = relative_configuration(start, desired)
    assert math.degrees(rc["theta"]) == pytest.approx(-angle, abs=1e-9)
    assert rc["p"] == pytest.approx(1.0, abs=1e-12)
    # the centre o: on the goal's optical axis at the goal's distance from the origin
    r = math.hypot(goal[0], goal[1])
    ox = goal[0] + r * math.cos(math.radians(goal[2]))
    oy = goal[1] + r * math.sin(math.radians(goal[2]))
    assert math.hypot(start.x - ox, start.y - oy) == pytest.approx(r)
    # looking at o
    assert math.cos(start.alpha) * (ox - start.x) + math.sin(start.alpha) * (oy - start.y) \
        == pytest.approx(r)


def test_the_printed_goal_mirrors_the_printed_start():
    x, y, a = mirrored_start()
    # goal at polar angle -60 deg on the unit circle, start at -120 deg: mirrored at 0 deg
    assert (x, y, a % 360.0) == pytest.approx((1.0, 0.0, 180.0), abs=2e-3)
