"""epiopt.commands.poses: the X Y ALPHA_DEG options, checked where they are parsed.

References: the bounds stated by the module (1e6 m, 1e6 deg) and the pose built by hand
from the same numbers.
"""

from __future__ import annotations

import math

import pytest

from epiopt.commands.poses import pose_option
from epiopt.errors import EpioptError


def test_a_pose_in_range_is_the_planar_pose_in_radians():
    p = pose_option([1.5, -2.0, 90.0], "--pose")
    assert (p.x, p.y) == (1.5, -2.0) and p.alpha == pytest.approx(math.pi / 2)
    edge = pose_option([-1e6, 1e6, -1e6], "--pose")
    assert edge.x == -1e6


@pytest.mark.parametrize("values, what", [
    ((1e300, 0, 180), "pose out of range: X = 1e+300 m"),
    ((0, -1.000001e6, 180), "pose out of range: Y"),
    ((0, 0, 2e6), "pose out of range: ALPHA_DEG"),
    ((float("nan"), 0, 0), "X must be a finite number of m"),
    ((0, 0, float("inf")), "ALPHA_DEG must be a finite number of deg"),
])
def test_out_of_range_or_non_finite_values_are_refused(values, what):
    with pytest.raises(EpioptError, match="--actual") as info:
        pose_option(values, "--actual")
    assert what in str(info.value)
