"""Kinematics of epiopt.robots against closed forms."""

import math

import casadi as ca
import numpy as np
import pytest

from epiopt.control import translation_velocity
from epiopt.errors import ScenarioError
from epiopt.robots import ROBOTS, command_size, world_velocity


def test_holonomic_is_eq1():
    assert world_velocity("holonomic", 0.7, (0.1, -0.2, 0.3)) == (0.1, -0.2, 0.3)


@pytest.mark.parametrize("alpha", [0.0, 0.4, 2.0, -2.9])
def test_unicycle_moves_along_the_optical_axis(alpha):
    # the optical axis direction of epiopt.geometry (translation_velocity, Eq. (13)'s motion)
    xd, yd, wd = world_velocity("unicycle", alpha, (0.3, -0.1))
    tx, ty, _ = translation_velocity(alpha, 0.3)
    assert (xd, yd, wd) == pytest.approx((tx, ty, -0.1), abs=1e-15)


def test_unicycle_circle_closed_form():
    # constant (v, omega): a circle of radius v / omega; integrate and compare
    v, w, T = 0.2, 0.5, 3.0
    s = ca.SX.sym("s", 3)
    ode = ca.vertcat(*world_velocity("unicycle", s[2], (v, w)))
    F = ca.integrator("F", "cvodes", {"x": s, "ode": ode}, 0.0, T,
                      {"abstol": 1e-12, "reltol": 1e-12})
    x, y, a = np.array(F(x0=[0, 0, 0])["xf"]).ravel()
    r = v / w
    assert (x, y, a) == pytest.approx((r * math.sin(w * T), r * (1 - math.cos(w * T)), w * T),
                                      abs=1e-9)


def test_bad_robot_and_command():
    assert [command_size(r) for r in ROBOTS] == [3, 2]
    with pytest.raises(ScenarioError, match="unknown robot"):
        world_velocity("tank", 0.0, (1, 2))
    with pytest.raises(ScenarioError, match="2 components"):
        world_velocity("unicycle", 0.0, (1, 2, 3))
