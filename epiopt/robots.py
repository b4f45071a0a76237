r"""Robot kinematics: the holonomic robot of Eq. (1) and a unicycle, numbers or CasADi.

Both robots carry the camera fixed and upright, its optical axis along the heading
``alpha`` (world frame of :mod:`epiopt.geometry`: the optical axis points along
``(cos alpha, sin alpha)``, the image-right axis along ``(sin alpha, -cos alpha)``).

``"holonomic"``
    Eq. (1): the command is the world-frame velocity ``u = (u_x, u_y, omega)``; the
    position and the heading move independently.
``"unicycle"``
    A differential-drive robot: the command is ``u = (v, omega)``, the forward speed
    along the optical axis (m/s) and the turn rate (rad/s); it cannot move sideways,

    .. math:: \dot x = v \cos\alpha, \quad \dot y = v \sin\alpha, \quad \dot\alpha = \omega.

Every function accepts numbers or CasADi ``SX``/``MX`` expressions (one formula for the
simulation's ODE, the controllers and the optimal-control problems).
"""

from __future__ import annotations

from .backend import array_lib
from .errors import ScenarioError

__all__ = ["COMMAND_NAMES", "ROBOTS", "check_robot", "command_size", "world_velocity"]

#: Robot models, ``[servo] robot``.
ROBOTS = ("holonomic", "unicycle")

#: Names (and units) of each robot's command components.
COMMAND_NAMES = {
    "holonomic": ("u_x m/s", "u_y m/s", "omega rad/s"),
    "unicycle": ("v m/s", "omega rad/s"),
}


def check_robot(robot: str) -> str:
    """``robot`` if it is a known model, else :class:`~epiopt.errors.ScenarioError`."""
    if robot not in ROBOTS:
        raise ScenarioError(f"unknown robot {robot!r}: one of {ROBOTS}")
    return robot


def command_size(robot: str) -> int:
    """Number of command components of ``robot`` (3 holonomic, 2 unicycle)."""
    return len(COMMAND_NAMES[check_robot(robot)])


def world_velocity(robot: str, alpha, u):
    """World-frame velocity ``(x_dot, y_dot, alpha_dot)`` of ``robot`` under command ``u``.

    Parameters
    ----------
    robot : {"holonomic", "unicycle"}
    alpha : float or casadi.SX
        Heading (the optical axis's direction), radians.
    u : sequence
        The command: ``(u_x, u_y, omega)`` (holonomic, m/s and rad/s, world frame) or
        ``(v, omega)`` (unicycle, forward speed m/s and turn rate rad/s).

    Returns
    -------
    (x_dot, y_dot, alpha_dot) : m/s, m/s, rad/s
    """
    n = command_size(robot)
    if len(u) != n:
        raise ScenarioError(f"a {robot} command has {n} components, got {len(u)}")
    if robot == "holonomic":
        return u[0], u[1], u[2]  # Eq. (1)
    lib = array_lib(alpha, *u)
    return u[0] * lib.cos(alpha), u[0] * lib.sin(alpha), u[1]
