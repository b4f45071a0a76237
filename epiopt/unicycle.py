r"""An epipole-based law for the unicycle: three sequential steps, numbers or CasADi.

The scheme follows

    G. L. Mariottini, D. Prattichizzo and G. Oriolo, "Epipole-based visual servoing for
    nonholonomic mobile robots", Proc. IEEE International Conference on Robotics and
    Automation (ICRA), New Orleans, 2004, pp. 497-503,

whose abstract states its structure: three independent, sequential steps using the
estimated epipoles and (in the last step) image features, with an input-output feedback
linearising law in the second step. Only that abstract was available to this package
(no full text), so its equation numbers are not quoted here: each law below is tagged
with the step it implements (``MOP04 step n``) and derived in this docstring from the
epipole kinematics of :mod:`epiopt.geometry`; the first step's target (the symmetric
configuration) and the constant distance of the second step are this package's choices.
The epipoles' dynamics below are checked against the geometry in
``tests/test_unicycle.py``, not taken on trust.

Robot and conventions
---------------------
The unicycle of :mod:`epiopt.robots` (command ``(v, omega)``: forward speed along the
optical axis, m/s, and turn rate, rad/s). With the camera frames of
:mod:`epiopt.geometry`, ``(x_a, z_a)`` is the desired centre in the actual camera's frame
and ``(x_d, z_d)`` the actual centre in the desired camera's frame
(:func:`epiopt.geometry.baseline_in_camera`); the epipoles are ``e_a = fu x_a / z_a``,
``e_d = fu x_d / z_d`` (pixels from the principal point, Eq. (8)), and
``rho = 1 / e``. The *oriented bearings*

.. math:: \phi_a = \operatorname{atan2}(x_a, z_a), \qquad
          \phi_d = \operatorname{atan2}(x_d, z_d)

(radians, positive to the image right) give the epipoles, ``e = fu tan(phi)``, and say
which side of each camera the other centre is on (an unoriented epipole gives
``phi`` modulo pi only). With ``theta = alpha_d - alpha_a`` (epiopt's) and ``d`` the
distance between the centres, ``phi_a = phi_d - theta + pi``, and the unicycle gives

.. math::

    \dot\phi_a = \omega + \frac{v}{d}\sin\phi_a, \qquad
    \dot\phi_d = \frac{v}{d}\sin\phi_a, \qquad \dot d = -v\cos\phi_a,

so a pure rotation moves ``e_a`` only (``e_d`` is constant) and a pure forward motion
moves both as ``e_a = fu x_a / (z_a - s)``, ``e_d = fu (x_d + s sin theta) /
(z_d + s cos theta)`` after ``s`` metres (``tests/test_unicycle.py``).

The three steps
---------------
1. ``"uni_rotate"`` (epipoles only): a rotation on the spot to the symmetric
   configuration ``phi_a + phi_d = pi`` (``e_a = -e_d``, that is ``m_a = 0`` of the
   paper this package reproduces, with the centres on opposite sides: the branch that
   leaves the goal's heading reachable). :func:`rotation_rate`,
   ``omega = -k_rotate wrap(phi_a + phi_d - pi)``: the error decays as
   ``exp(-k_rotate t)``, exactly.
2. ``"uni_align"`` (epipoles only): input-output linearisation of ``(e_a, e_d)``.
   From the rates above, ``de_d/dt = fu sec^2(phi_d) sin(phi_a) v / d`` and
   ``de_a/dt = fu sec^2(phi_a) (omega + sin(phi_a) v / d)``; asking
   ``de/dt = -k_align e`` for both gives :func:`alignment_command`,

   .. math::

       v = -k\,\hat d\,\frac{\sin\phi_d\cos\phi_d}{\sin\phi_a}, \qquad
       \omega = k\,(\sin\phi_d\cos\phi_d - \sin\phi_a\cos\phi_a),

   exact when ``d_hat = d`` (both epipoles then decay as ``exp(-k t)``); the distance is
   unknown to the epipoles, so the law uses a constant ``d_hat`` (``distance_m``): the
   desired epipole then decays at the rate ``k d_hat / d``, and ``omega`` does not depend
   on ``d_hat``. The law is singular where ``sin phi_a = 0`` with ``sin phi_d != 0``;
   step 1 leaves ``sin phi_a = sin phi_d``, which the exact linearisation keeps (both
   tangents decay at one rate). With ``d_hat != d`` it does not: from starts near the
   side of the desired camera (``phi_d`` near +-90 deg) ``phi_a`` then crosses +-90 deg
   and the robot ends on the axis with the opposite heading (with ``d_hat = 1`` m; a
   one-off study while writing this found 8 of 100 random starts 0.4-1.5 m from the goal;
   ``tests/test_simulation_unicycle.py`` keeps one such start). This package adds a term
   that holds step 1's target, ``omega -= k_symmetric wrap(phi_a + phi_d - pi)``: zero on
   the symmetric configuration, where the law is the linearisation above (that one-off
   study: 100 of 100 such starts converge, and 100 of 100 at 0.1-0.4 m and at 1.5-4 m).
   It ends with both epipoles at the principal point (``|sin phi| <= align_tol``): the
   robot on the desired optical axis with the goal's heading.
3. ``"uni_translate"``: a translation along the optical axis to the goal. The paper's
   step uses image features, which this package does not have; it uses what it has
   instead, the goal's depth ``z_a`` along the robot's optical axis (and its heading
   error, kept at zero): the exact geometry in the continuous loop, the goal tracked in
   the odometry frame (:mod:`epiopt.tracking`) in the sampled loops.
   :func:`translation_command`, ``v = k_translate z_a``,
   ``omega = -k_translate wrap(alpha - alpha_d)``.

:class:`UnicycleSupervisor` switches once from each step to the next.

What is checked, and where (``tests/test_unicycle.py``, ``tests/test_simulation_unicycle.py``)
-----------------------------------------------------------------------------------------------
* the epipole kinematics above against the geometry (pure rotation: ``e_d`` constant,
  ``e_a = fu tan(phi_a0 + omega t)``; pure forward motion: the closed forms above);
* step 1's exponential rate (``exp(-k_rotate t)`` along an integrated rotation);
* step 2's linearisation: with ``d_hat = d`` both epipoles decay at ``k_align``;
* the scheme's convergence (to 1 cm and 0.5 deg, continuous ideal loop) from seeded
  starts in :func:`claimed_start`, and the sampled loops with exact epipoles at the
  frames (tracking "predict" and "gate") on the shipped scenario's start and (bench_mpc's
  loop) from two starts behind the goal near its optical axis, where step 3 once lost
  the tracked goal 1-4 cm short of it (:attr:`UnicycleSupervisor.goal_tracked`). The vision
  pipeline in the loop does not converge from the starts tried (README, "A unicycle").

The paper's convergence claim is taken as "from every start off the singular set";
:func:`claimed_start` is that set as this implementation has it. Keeping the objects in
view is not claimed (the rotation of step 1 may turn them out of the image).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca

from . import tables
from .backend import array_lib
from .errors import ScenarioError
from .geometry import baseline_in_camera

__all__ = [
    "UNICYCLE_PHASES",
    "UnicycleParams",
    "UnicycleSupervisor",
    "alignment_command",
    "bearings",
    "claimed_start",
    "oriented_bearing",
    "rotation_error",
    "rotation_rate",
    "translation_command",
]

#: The steps of the scheme, in the order they run (phase names of the closed loop).
UNICYCLE_PHASES = ("uni_rotate", "uni_align", "uni_translate")

#: ``sin(phi_a)`` below which step 2's forward speed is regularised (``v`` finite at the
#: singular set; far below any value the supervisor lets step 2 start with).
SINGULAR_EPS = 1e-9

_RATE = tables.real(positive=True)


@dataclass(frozen=True)
class UnicycleParams:
    """Gains and switching tolerances of the unicycle's three steps (``[servo] unicycle``).

    Attributes
    ----------
    k_rotate : float
        Step 1 gain, 1/s: the bearing error decays as ``exp(-k_rotate t)``.
    k_align : float
        Step 2 gain, 1/s: with ``distance_m`` the true distance, both epipoles decay as
        ``exp(-k_align t)``.
    k_translate : float
        Step 3 gain, 1/s: the depth of the goal decays as ``exp(-k_translate t)``.
    distance_m : float
        The constant distance ``d_hat`` of step 2's linearisation, m.
    k_symmetric : float
        Step 2's gain holding step 1's target (module docstring), 1/s.
    rotate_tol_deg : float
        Step 1 ends when ``|phi_a + phi_d - pi|`` is at most this, degrees.
    align_tol_deg : float
        Step 2 ends when both epipoles are within this angle of the principal point
        (``|sin phi| <= sin(align_tol)``), degrees.
    """

    k_rotate: float = tables.param(0.5, doc="step 1 gain, 1/s", check=_RATE)
    k_align: float = tables.param(0.3, doc="step 2 gain, 1/s", check=_RATE)
    k_translate: float = tables.param(0.5, doc="step 3 gain, 1/s", check=_RATE)
    distance_m: float = tables.param(1.0, doc="step 2's constant distance d_hat, m",
                                     check=_RATE)
    k_symmetric: float = tables.param(
        1.0, doc="step 2: gain holding step 1's target, 1/s (0: the plain linearisation)",
        check=tables.real(nonneg=True))
    rotate_tol_deg: float = tables.param(0.05, doc="end of step 1, deg", check=_RATE)
    align_tol_deg: float = tables.param(0.02, doc="end of step 2, deg", check=_RATE)

    def __post_init__(self) -> None:
        tables.check_fields(self, ScenarioError)
        for name in ("rotate_tol_deg", "align_tol_deg"):
            if getattr(self, name) >= 45.0:
                raise ScenarioError(f"[servo] unicycle {name} must be below 45 deg, got "
                                    f"{getattr(self, name)}")

    @classmethod
    def from_table(cls, table: dict) -> UnicycleParams:
        """The parameters of a ``[servo] unicycle`` table (unknown keys refused)."""
        tables.Table(table, "[servo] unicycle", ScenarioError).check_keys(
            optional=cls.__dataclass_fields__)
        return cls(**table)


# ---------------------------------------------------------------- bearings

def _wrap(angle):
    """``angle`` wrapped to (-pi, pi] (numbers) or ``atan2(sin, cos)`` (CasADi)."""
    lib = array_lib(angle)
    if lib is ca:
        return ca.atan2(ca.sin(angle), ca.cos(angle))
    return math.remainder(float(angle), 2 * math.pi)


def bearings(xa, za, xd, zd):
    """Oriented bearings ``(phi_a, phi_d)`` of the baseline in each camera, radians.

    ``(xa, za)``, ``(xd, zd)``: :func:`epiopt.geometry.baseline_in_camera`; ``phi =
    atan2(x, z)``, positive to the image right, 0 straight ahead; ``e = fu tan(phi)``.
    """
    lib = array_lib(xa, za, xd, zd)
    atan2 = ca.atan2 if lib is ca else math.atan2
    return atan2(xa, za), atan2(xd, zd)


def oriented_bearing(rho: float, front: int, fu: float) -> float:
    """The oriented bearing of an epipole ``rho`` (1/pixel) whose side is known.

    ``front``: +1 when the other centre is in front of the camera (``z > 0``), -1
    behind. An unoriented epipole gives the bearing modulo pi only; ``front`` picks it.
    Raises :class:`~epiopt.errors.ScenarioError` for ``front`` not +-1 or a NaN ``rho``.
    """
    if front not in (1, -1) or math.isnan(rho):
        raise ScenarioError(f"an oriented bearing needs front = +-1 and a number, got "
                            f"front = {front!r}, rho = {rho!r}")
    if math.isinf(rho):  # epipole at the principal point: the centre straight ahead or behind
        return 0.0 if front > 0 else math.pi
    # direction (x, z) ~ (1, fu rho) up to sign; the sign that gives z the side `front`
    base = math.atan2(1.0, fu * rho)  # in (0, pi): z = cos, x = sin > 0
    return base if (math.cos(base) > 0) == (front > 0) else _wrap(base - math.pi)


def rotation_error(phi_a, phi_d):
    """Step 1's error ``wrap(phi_a + phi_d - pi)``, radians (0: symmetric, ``e_a = -e_d``)."""
    return _wrap(phi_a + phi_d - math.pi)


# ---------------------------------------------------------------- the three steps

def rotation_rate(phi_a, phi_d, k_rotate):
    """Step 1 (MOP04 step 1, rotation on the epipoles): the turn rate, rad/s (``v = 0``).

    ``omega = -k_rotate wrap(phi_a + phi_d - pi)``; under a pure rotation
    ``phi_a_dot = omega`` and ``phi_d`` is constant, so the error decays as
    ``exp(-k_rotate t)``.
    """
    return -k_rotate * rotation_error(phi_a, phi_d)  # MOP04 step 1


def alignment_command(phi_a, phi_d, k_align, distance_m, k_symmetric=0.0):
    """Step 2 (MOP04 step 2, input-output linearisation of the epipoles): ``(v, omega)``.

    Parameters
    ----------
    phi_a, phi_d : float or casadi.SX
        Oriented bearings, radians (:func:`bearings`).
    k_align : float
        Gain, 1/s.
    distance_m : float or casadi.SX
        The distance ``d_hat`` the linearisation assumes, m.
    k_symmetric : float
        Gain of the term that holds step 1's target, 1/s (0: the plain linearisation).

    Returns
    -------
    v, omega : m/s, rad/s
        ``v = -k d_hat sin(phi_d) cos(phi_d) / sin(phi_a)`` (regularised within
        :data:`SINGULAR_EPS` of ``sin phi_a = 0``),
        ``omega = k (sin(phi_d) cos(phi_d) - sin(phi_a) cos(phi_a))
        - k_symmetric wrap(phi_a + phi_d - pi)``.
    """
    lib = array_lib(phi_a, phi_d, distance_m)
    sa, ca_, sd, cd = lib.sin(phi_a), lib.cos(phi_a), lib.sin(phi_d), lib.cos(phi_d)
    v = -k_align * distance_m * sd * cd * sa / (sa * sa + SINGULAR_EPS ** 2)  # MOP04 step 2
    omega = k_align * (sd * cd - sa * ca_)  # MOP04 step 2
    if not (isinstance(k_symmetric, (int, float)) and k_symmetric == 0):
        omega = omega - k_symmetric * rotation_error(phi_a, phi_d)  # keeps step 1's target
    return v, omega


def translation_command(depth_m, heading_error, k_translate):
    """Step 3 (MOP04 step 3, translation; depth instead of the paper's image features).

    ``depth_m``: the goal's depth ``z_a`` along the robot's optical axis (m, positive
    ahead); ``heading_error``: ``alpha - alpha_d`` (rad). Returns ``(v, omega) =
    (k z_a, -k wrap(alpha - alpha_d))``, m/s and rad/s.
    """
    return k_translate * depth_m, -k_translate * _wrap(heading_error)  # MOP04 step 3


# ---------------------------------------------------------------- supervisor

@dataclass
class UnicycleSupervisor:
    """The step logic: rotate, align, translate; each switch happens once.

    :meth:`update` takes the oriented bearings of a measurement and returns the step to
    use from it on. A start already symmetric begins with step 2, one already aligned
    with step 3.

    Attributes
    ----------
    params : UnicycleParams
    phase : str
        The current step, one of :data:`UNICYCLE_PHASES`.
    switch_times : dict
        Time each step started, seconds.
    goal_tracked : bool
        The sampled loops' tracked goal (:mod:`epiopt.tracking`) was established once:
        the steps use it from then on (its criterion, a distance known to a quarter of
        itself, fails again near the goal, where the distance tends to 0; a step 3 left
        without it stopped 1-4 cm short of the goal).
    """

    params: UnicycleParams
    phase: str = "uni_rotate"
    switch_times: dict | None = None
    goal_tracked: bool = False

    def aligned(self, phi_a: float, phi_d: float) -> bool:
        """Both epipoles within ``align_tol_deg`` of the principal point."""
        tol = math.sin(math.radians(self.params.align_tol_deg))
        return abs(math.sin(phi_a)) <= tol and abs(math.sin(phi_d)) <= tol

    def symmetric(self, phi_a: float, phi_d: float) -> bool:
        """Step 1's target reached (``|phi_a + phi_d - pi| <= rotate_tol_deg``)."""
        return abs(rotation_error(phi_a, phi_d)) <= math.radians(self.params.rotate_tol_deg)

    def update(self, t: float, phi_a: float, phi_d: float) -> str:
        if self.switch_times is None:
            self.switch_times = {self.phase: float(t)}
        if self.phase == "uni_rotate" and (self.symmetric(phi_a, phi_d)
                                           or self.aligned(phi_a, phi_d)):
            self.phase = "uni_align"
            self.switch_times[self.phase] = float(t)
        if self.phase == "uni_align" and self.aligned(phi_a, phi_d):
            self.phase = "uni_translate"
            self.switch_times[self.phase] = float(t)
        return self.phase


def claimed_start(initial, desired, min_angle_deg: float = 1.0) -> bool:
    """True for a start from which the scheme converges (ideal epipoles, no view limit).

    The convergence claim of the cited scheme, as this implementation has it: from every
    start off the singular set. Step 1 reaches the symmetric configuration from any
    heading; step 2 converges unless the robot is beside the desired camera
    (``cos phi_d = 0``: ``e_d`` at infinity, an unstable rest of step 2); step 3
    always. ``min_angle_deg`` is the margin kept from that set (starts within it converge
    slowly, or not within a finite run). Checked in the continuous ideal loop without a
    view limit on seeded starts in ``tests/test_simulation_unicycle.py`` (a one-off study
    while writing it: 300 of 300 starts 0.1-4 m, 1 deg margin, within 150 s), and in the
    sampled loop on the claimed starts of ``experiments/bench_mpc.py`` (row
    ``unicycle/paper/claim``).

    Parameters
    ----------
    initial, desired : PlanarPose
    min_angle_deg : float
        Degrees.
    """
    (xa, za), (xd, zd) = baseline_in_camera(initial, desired)
    _, phi_d = bearings(xa, za, xd, zd)
    return abs(abs(_wrap(phi_d)) - math.pi / 2) > math.radians(min_angle_deg)
