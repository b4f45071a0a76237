r"""Control laws of the paper's Section 5 and the phase supervisor.

Every law here is a plain function that accepts numbers *or* CasADi ``SX``/``MX``
expressions, so the same code drives the symbolic closed loop (ideal measurements
inside one ODE) and the sampled-data loop (measurements held between camera frames);
see :mod:`epiopt.simulation`.

Phases
------
``"translation"``
    Eq. (13): the robot moves along its optical axis until the two views are
    symmetric (``m_a = 0``, i.e. ``r_act = r_des``).
``"circular"``
    Eq. (15)-(16), radius known: the robot turns about the point at distance ``r``
    ahead on its optical axis, ``phi_dot = lambda / w = lambda rho_a``.
``"circular_unknown"``
    Eq. (18)-(19), radius unknown: the estimate ``r_hat`` and the angle ``psi`` are
    controller states; the camera sits at distance ``r_hat`` from the centre estimate
    ``o_hat`` (on the optical axis of the phase's first pose ``c_i``) and looks at it.

Signs in this package's convention (README, "Errata and readings")
------------------------------------------------------------------
With ``theta = alpha_d - alpha_a`` and ``p = r_act / r_des`` (``epiopt.geometry``),

.. math::

    m_a = \frac{p - 1/p}{f_u \sin\theta}, \qquad
    m_s = \frac{p + 1/p - 2\cos\theta}{f_u \sin\theta}.

For ``p > 0`` the numerator of ``m_s`` is positive, so ``sign(m_s) = sign(sin theta)``
tells on which side of the goal the camera is, and ``sign(m_s) m_a`` has the sign of
``r_tilde = r_act - r_des`` on *both* sides. The paper's printed relations fix one side:

* Eq. (12) ``m_a r_tilde <= 0`` holds only for ``sin theta < 0``; its law (13)
  ``r_tilde_dot = lambda m_a`` converges only there. Moving forward by ``v`` along the
  optical axis gives ``r_tilde_dot = -v``; this package uses (``law="sign"``)

  ``v = lambda_t sign(m_s) m_a``   so that   ``r_tilde_dot = -lambda_t sign(m_s) m_a``,

  which equals the printed law for ``sin theta < 0`` and flips it for ``sin theta > 0``.
* Eq. (16) ``phi_dot = lambda / w`` (``w = de_a``, so ``1/w = rho_a = tan(theta/2)/fu``
  on the circle) converges as printed from both sides.
* Eq. (17) ``m_s (phi_a - phi_d) >= 0`` is reversed (``m_s theta >= 0``), and on the
  circle ``m_s = 2 / w``: the printed Eq. (19) ``psi_dot = -lambda_a m_s`` has the
  opposite sign of Eq. (16) and diverges from both sides. This package uses

  ``r_hat_dot = -lambda_r sign(m_s) m_a``,   ``psi_dot = +lambda_a m_s``,

  i.e. both printed signs flipped for ``theta > 0``, only the ``psi`` sign flipped for
  ``theta < 0`` (README, "Errata and readings", Eq. (13) and (19)).

Law variants (``law=``): ``"sign"`` (default, the sign of ``m_s`` measured at every
instant), ``"side"`` (the sign of ``m_s`` measured once, when the phase starts, and
kept: smooth, so the closed loop can be linearised), ``"paper"`` (the printed signs,
to reproduce their failure).

Known limits, found numerically (tests and :mod:`epiopt.stability`)
-------------------------------------------------------------------
* A residual ``r_tilde`` left by the translation is not corrected: the poses Eq. (18)
  reaches from ``c_i`` contain the goal only if ``c_i`` is on the circle, so the final
  error is of the order of the residual (``switch_tol``).
* Near the goal ``m_a`` does not vanish: it tends to ``2 cot(beta) / fu``, ``beta`` the
  angle of the baseline to the image axis, a limit that depends on the direction of
  approach; the field is not differentiable at the goal.
* On ``theta = 0`` (same heading as the goal, a translation left) the two epipoles
  coincide and cannot tell the sign of the remaining baseline: the radius law must
  converge before the angle does. With ``lambda_a = 1`` (Fig. 13) and
  ``r_hat0 = 3 r`` this needs ``lambda_r >~ 5``; the printed ``lambda_r`` of 0.5 to 2
  drive the camera into the configuration where the desired centre is on its optical
  axis (``rho_a`` infinite), and the run stops there.
* With the exact ``sign(m_s)`` the radius law's effective gain grows without bound
  near the goal: fine in continuous time, unstable under a zero-order hold; the
  sampled loop uses the smoothed sign (``ControlParams.sign_eps``).

The aligned case (Section 5)
----------------------------
When each camera centre lies on the other's optical axis both epipoles sit at the
principal point and ``m_a -> infinity``; the paper points to contour areas and
epipolar bi-tangents, which an epipole measurement does not provide. This package
detects the case (:func:`is_aligned`) and stops the run with a clear reason
(:class:`Supervisor`); it does not move the robot on an undefined law.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from . import tables
from .backend import array_lib, is_symbolic
from .errors import ScenarioError

__all__ = [
    "LAWS",
    "PHASES",
    "SAMPLED_LIMITS",
    "ControlParams",
    "Supervisor",
    "circular_rate",
    "circular_velocity",
    "is_aligned",
    "saturation_scale",
    "translation_speed",
    "translation_velocity",
    "unknown_radius_pose",
    "unknown_radius_rates",
    "unknown_radius_velocity",
]

#: Control-law sign variants, see the module docstring.
LAWS = ("sign", "side", "paper")

#: Phases of the supervisor, in the order they run.
PHASES = ("translation", "circular", "circular_unknown")


def _sign(value, law: str, side, eps=0.0):
    """``sign(m_s)`` as the law variant reads it (``side`` for ``law="side"``).

    With ``eps > 0`` the sign is smoothed, ``m_s / (|m_s| + eps)`` (``eps`` in
    1/pixel): equal to the sign for ``|m_s| >> eps`` and linear near ``m_s = 0``.
    """
    if law == "side":
        return side
    if law == "sign":
        if is_symbolic(value, eps):
            if isinstance(eps, (int, float)) and eps == 0:
                return ca.sign(value)
            return value / (ca.fabs(value) + eps)
        if eps > 0:
            return float(value / (abs(value) + eps))
        return float(np.sign(value))
    raise ScenarioError(f"unknown control law {law!r}; expected one of {LAWS}")


# ---------------------------------------------------------------- phase 1, Eq. (13)

def translation_speed(m_a, m_s, lambda_t, law: str = "sign", side=1.0, sign_eps=0.0):
    """Speed along the optical axis of the translation phase, Eq. (13).

    Parameters
    ----------
    m_a, m_s : float or casadi.SX
        Symmetry measures, 1/pixel.
    lambda_t : float
        Positive gain, pixel m/s.
    law : {"sign", "side", "paper"}
        ``"sign"``/``"side"``: ``v = lambda_t sign(m_s) m_a`` (converges from both
        sides of the goal); ``"paper"``: the printed ``r_tilde_dot = lambda m_a``,
        i.e. ``v = -lambda_t m_a``.
    side : float
        ``sign(m_s)`` measured when the phase started (``law="side"`` only).
    sign_eps : float
        Smoothing of ``sign(m_s)`` (``law="sign"``), 1/pixel; 0 for the exact sign.

    Returns
    -------
    v : float or casadi.SX
        Forward speed along the optical axis, m/s; ``r_tilde_dot = -v``.
    """
    if law == "paper":
        return -lambda_t * m_a  # Eq. (13) as printed: r_tilde_dot = lambda m_a
    return lambda_t * _sign(m_s, law, side, sign_eps) * m_a  # Eq. (13), sign handled


def translation_velocity(alpha, v):
    """Robot velocity ``(u_x, u_y, omega)`` of Eq. (1) for a motion along the optical axis.

    ``alpha`` in radians, ``v`` in m/s; world-frame velocity in m/s, ``omega = 0``.
    """
    lib = array_lib(alpha, v)
    return v * lib.cos(alpha), v * lib.sin(alpha), 0.0 * v


# ---------------------------------------------------------------- phase 2, known radius

def circular_rate(rho_a, lam, integral=0.0, lambda_i=0.0):
    """Angular rate of the circular phase with known radius, Eq. (16).

    ``phi_dot = lambda / w`` with ``w = de_a`` (the actual epipole's displacement), that
    is ``lambda * rho_a``; the optional integral term (Section 6.1.1 suggests a
    proportional-integral action) adds ``lambda_i * integral`` where
    ``integral = int rho_a dt``.

    Parameters
    ----------
    rho_a : float or casadi.SX
        Inverse epipole displacement of the actual view, 1/pixel.
    lam : float
        Proportional gain, pixel rad/s.
    integral : float or casadi.SX
        ``int rho_a dt``, s/pixel.
    lambda_i : float
        Integral gain, pixel rad/s^2.

    Returns
    -------
    phi_dot : rad/s (positive: counter-clockwise about the centre).
    """
    return lam * rho_a + lambda_i * integral  # Eq. (16) (+ integral action)


def circular_velocity(alpha, radius, phi_dot):
    """Robot velocity on the circle of Eq. (15), about the point ``radius`` ahead.

    Eq. (15) is written for a circle centred on the world origin; in a form that holds
    for any centre (the point at distance ``radius`` on the current optical axis), the
    camera moves along its image-right axis ``x_c = (sin alpha, -cos alpha)``:
    ``(u_x, u_y) = radius * phi_dot * x_c``, ``omega = phi_dot``. On the circle
    ``alpha = phi + pi`` this is exactly ``(-Y phi_dot, X phi_dot, phi_dot)``.
    """
    lib = array_lib(alpha, radius, phi_dot)
    return (radius * phi_dot * lib.sin(alpha), -radius * phi_dot * lib.cos(alpha), phi_dot)


# ---------------------------------------------------------------- phase 2, unknown radius

def unknown_radius_rates(m_a, m_s, lambda_r, lambda_a, law: str = "sign", side=1.0,
                         integral=0.0, lambda_i=0.0, sign_eps=0.0):
    """Rates of the radius estimate and of the angle, Eq. (19).

    Parameters
    ----------
    m_a, m_s : float or casadi.SX
        Symmetry measures, 1/pixel.
    lambda_r, lambda_a : float
        Positive gains, pixel m/s and pixel rad/s.
    law : {"sign", "side", "paper"}
        ``"sign"``: ``r_hat_dot = -lambda_r sign(m_s) m_a``, ``psi_dot = lambda_a m_s``;
        ``"side"``: the same with ``sign(m_s)`` replaced by ``side``; ``"paper"``: the
        printed ``r_hat_dot = lambda_r m_a``, ``psi_dot = -lambda_a m_s``.
    side : float
        ``sign(m_s)`` when the phase started (``law="side"``).
    integral, lambda_i : optional integral action on the angle, ``integral = int m_s dt``
        (s/pixel) and gain pixel rad/s^2 (added with the proportional term's sign).
    sign_eps : float
        Smoothing of ``sign(m_s)`` (``law="sign"``), 1/pixel; 0 for the exact sign.

    Returns
    -------
    r_hat_dot, psi_dot : m/s, rad/s
    """
    if law == "paper":
        return lambda_r * m_a, -lambda_a * m_s - lambda_i * integral  # Eq. (19) as printed
    s = _sign(m_s, law, side, sign_eps)
    return -lambda_r * s * m_a, lambda_a * m_s + lambda_i * integral  # Eq. (19), signs fixed


def unknown_radius_pose(phi_i, xy_i, r_hat, psi):
    """Pose reached by the unknown-radius phase (the displayed relation above Eq. (18)).

    ``X = X_i + r_hat (c(phi_i + psi) - c(phi_i))``, ``alpha = phi_i + psi + pi``,
    with ``c(phi) = (cos phi, sin phi)``; the centre estimate is
    ``o_hat = X_i - r_hat c(phi_i)``, at distance ``r_hat`` ahead of ``c_i``.

    Parameters
    ----------
    phi_i : float
        Polar angle of ``c_i`` about the centre (``alpha_i - pi``), radians.
    xy_i : (2,) position of ``c_i``, metres.
    r_hat, psi : radius estimate (m) and angle turned (rad).

    Returns
    -------
    (x, y, alpha)
    """
    lib = array_lib(phi_i, r_hat, psi)
    x = xy_i[0] + r_hat * (lib.cos(phi_i + psi) - lib.cos(phi_i))
    y = xy_i[1] + r_hat * (lib.sin(phi_i + psi) - lib.sin(phi_i))
    return x, y, phi_i + psi + math.pi


def unknown_radius_velocity(phi_i, r_hat, psi, r_hat_dot, psi_dot):
    """Robot velocity ``(u_x, u_y, omega)`` from the differential kinematics Eq. (18)."""
    lib = array_lib(phi_i, r_hat, psi, r_hat_dot, psi_dot)
    c, s = lib.cos(phi_i + psi), lib.sin(phi_i + psi)
    ux = r_hat_dot * (c - lib.cos(phi_i)) - r_hat * psi_dot * s  # Eq. (18)
    uy = r_hat_dot * (s - lib.sin(phi_i)) + r_hat * psi_dot * c  # Eq. (18)
    return ux, uy, psi_dot  # Eq. (18): alpha_dot = psi_dot


# ---------------------------------------------------------------- saturation

def saturation_scale(ux, uy, omega, v_max=None, omega_max=None):
    """Factor in (0, 1] that brings a commanded velocity within the robot's limits.

    The whole command (linear and angular velocity, and the controller's own rates
    with it) is scaled by one factor, so the robot stays on the path the law plans
    (for Eq. (18), the pose stays the function of ``(r_hat, psi)``) and only slows
    down. ``v_max`` (m/s) bounds ``|(u_x, u_y)|``, ``omega_max`` (rad/s) bounds
    ``|omega|``; ``None`` means no limit.
    """
    lib = array_lib(ux, uy, omega, v_max, omega_max)
    scale = 1.0
    if lib is ca:
        if v_max is not None:
            speed = ca.sqrt(ux * ux + uy * uy)
            scale = ca.fmin(scale, v_max / ca.fmax(speed, 1e-300))
        if omega_max is not None:
            scale = ca.fmin(scale, omega_max / ca.fmax(ca.fabs(omega), 1e-300))
        return scale
    if v_max is not None:
        speed = math.hypot(float(ux), float(uy))
        if speed > v_max:
            scale = min(scale, v_max / speed)
    if omega_max is not None and abs(float(omega)) > omega_max:
        scale = min(scale, omega_max / abs(float(omega)))
    return scale


# ---------------------------------------------------------------- parameters

_GAIN_HINT = (" (gains are positive in every law of this package; the sign convention is "
              "handled by the law itself, see epiopt.control)")
_GAIN = tables.real(positive=True, hint=_GAIN_HINT)
_OPTIONAL_POSITIVE = tables.optional(tables.real(positive=True))


def _limit(value):
    """A velocity limit: None (the loop's default), a positive number, or inf (none)."""
    if value is None or (isinstance(value, float) and value == math.inf):
        return value
    return tables.real(positive=True)(value)


_LIMIT_READ = tables.word_or("none", math.inf, _limit, 'a positive number (or "none")')

#: Velocity limits of the sampled loops when a scenario sets none (``v_max``, m/s, and
#: ``omega_max``, rad/s): a small indoor holonomic base. At 2.5 frames/s they are 0.1 m and
#: 11.5 deg between frames, a tenth of the 1 m scenes and a quarter of the 320 px / 400 px
#: camera's 44 deg field of view, so one wrong frame cannot carry the robot far or turn
#: the objects out of the image before the next frame is seen.
SAMPLED_LIMITS = (0.25, 0.5)


@dataclass(frozen=True)
class ControlParams:
    """Gains and options of the two-phase controller (Section 5).

    Gains are in the paper's units: with pixel-valued measures (1/pixel) a gain in
    pixel m/s gives m/s. The Section 6 simulations use normalised units (``K = I``,
    ``fu = 1``), where the same numbers act on normalised measures.

    Attributes
    ----------
    radius : float or None
        ``r_des`` in metres when known (Eq. (15)-(16)); ``None`` when unknown
        (Eq. (18)-(19)).
    lambda_t : float
        Translation gain of Eq. (13), pixel m/s.
    lambda_ : float
        Gain of Eq. (16), pixel rad/s (known radius).
    lambda_r, lambda_a : float
        Gains of Eq. (19), pixel m/s and pixel rad/s (unknown radius).
    lambda_i : float
        Integral gain of the angular law (Eq. (16) or the ``psi`` law of Eq. (19)),
        pixel rad/s^2; 0 gives the paper's proportional laws.
    r_hat0 : float
        Initial radius estimate of Eq. (19), metres (``psi_0 = 0``).
    law : str
        Sign variant, one of :data:`LAWS` (module docstring).
    sign_eps : float or None
        ``law="sign"`` replaces ``sign(m_s)`` by ``m_s / (|m_s| + sign_eps)``
        (1/pixel; 0 is the exact sign). Near the goal ``m_a`` tends to a
        direction-dependent limit instead of 0, so with the exact sign the effective
        gain of the radius law grows without bound as ``theta -> 0``: harmless in
        continuous time, unstable under a zero-order hold (at 2.5 frames/s the
        Fig. 11 runs diverge). A positive ``sign_eps`` bounds it. ``None`` (default)
        lets the simulator choose: 0 in the continuous loop, ``0.5 / fu`` in the
        sampled loop.
    switch_tol : float
        The supervisor leaves the translation phase at the first measurement with
        ``|m_a| <= switch_tol * |m_s|``. The test is dimensionless and independent of
        the focal length: ``m_a / m_s = (p - 1/p) / (p + 1/p - 2 cos theta)``, about
        ``2 (p - 1)`` at ``theta = 60 deg``. A residual ``r_tilde`` left by the
        translation is not corrected later: the poses that Eq. (18) can reach from
        ``c_i`` contain the goal only when ``c_i`` is on the circle, so the final error
        of the unknown-radius phase is of the order of the residual.
    skip_translation : bool
        Start directly with the circular phase.
    v_max, omega_max : float or None
        Velocity limits of the robot, m/s and rad/s (:func:`saturation_scale`); ``inf``
        (``"none"`` in a file) for no limit; ``None`` lets the simulator choose: no
        limit in the continuous loop, :data:`SAMPLED_LIMITS` in the sampled loops.
    approach_gain : float
        Gain of the final approach (``tracking = "predict"``, :mod:`epiopt.simulation`):
        the robot's pose tends to the tracked goal as ``exp(-approach_gain t)``, 1/s.
    aligned_tol_px : float or None
        The aligned case is declared when both ``|de_a|`` and ``|de_d|`` are at most
        this many pixels (``None``: ``1e-3 fu``, chosen by the simulator).
    """

    radius: float | None = tables.param(
        None, doc='"unknown" (None, Eq. (18)-(19)) or r_des in metres (Eq. (15)-(16))',
        check=_OPTIONAL_POSITIVE,
        read=tables.word_or("unknown", None, tables.real(positive=True), "metres"))
    lambda_t: float = tables.param(1.0, doc="Eq. (13) gain, pixel m/s", check=_GAIN)
    lambda_: float = tables.param(1.0, doc="Eq. (16) gain, pixel rad/s", check=_GAIN,
                                  key="lambda")
    lambda_r: float = tables.param(1.0, doc="Eq. (19) radius gain, pixel m/s", check=_GAIN)
    lambda_a: float = tables.param(0.1, doc="Eq. (19) angle gain, pixel rad/s", check=_GAIN)
    lambda_i: float = tables.param(
        0.0, doc="integral gain of the angular law (Section 6.1.1), pixel rad/s^2",
        check=tables.real(nonneg=True, hint=_GAIN_HINT))
    r_hat0: float = tables.param(  # files: >= 0; a record may start at the spurious rest
        1.0, doc="initial radius estimate of Eq. (19), m", check=tables.real(),
        read=tables.real(nonneg=True, hint=" (a radius, metres)"))
    law: str = tables.param("sign", doc=f"sign variant of the laws, one of {LAWS}",
                            check=tables.choice(LAWS))
    sign_eps: float | None = tables.param(
        None, doc="smoothing of sign(m_s), 1/pixel (default: 0 continuous, 0.5/fu sampled)",
        check=tables.optional(tables.real(nonneg=True)))
    switch_tol: float = tables.param(
        1e-3, doc="leave the translation when |m_a| <= switch_tol |m_s|",
        check=tables.real(positive=True))
    skip_translation: bool = tables.param(False, doc="start with the circular phase",
                                          check=tables.boolean())
    v_max: float | None = tables.param(
        None, doc='linear velocity limit, m/s ("none"; default: none continuous, 0.25 '
        'sampled)', check=_limit, read=_LIMIT_READ)
    omega_max: float | None = tables.param(
        None, doc='angular velocity limit, rad/s ("none"; default: none continuous, 0.5 '
        'sampled)', check=_limit, read=_LIMIT_READ)
    approach_gain: float = tables.param(
        0.5, doc="gain of the final approach to the tracked goal, 1/s", check=_GAIN)
    aligned_tol_px: float | None = tables.param(
        None, doc="aligned case when both |de| <= this, px (default 1e-3 fu)",
        check=_OPTIONAL_POSITIVE)
    extra: dict = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        tables.check_fields(self, ScenarioError)

    @property
    def circular_phase(self) -> str:
        """``"circular"`` (known radius) or ``"circular_unknown"``."""
        return "circular" if self.radius is not None else "circular_unknown"

    def replace(self, **changes) -> ControlParams:
        return replace(self, **changes)


# ---------------------------------------------------------------- supervisor

def is_aligned(rho_a: float, rho_d: float, tol_px: float) -> bool:
    """The aligned case of Section 5: both epipoles within ``tol_px`` of the principal point.

    ``|de| <= tol_px`` is ``|rho| >= 1 / tol_px``; infinite ``rho`` (an epipole exactly
    at the principal point) always counts.
    """
    limit = 1.0 / tol_px
    return abs(rho_a) >= limit and abs(rho_d) >= limit


@dataclass
class Supervisor:
    """The phase logic of Section 5: translation (13), then the circular law.

    The supervisor sees only measurements. It starts in ``"translation"`` (unless
    ``params.skip_translation``) and switches once, at the first measurement with
    ``|m_a| <= switch_tol |m_s|``, to ``params.circular_phase``; it never switches
    back. :meth:`update` returns the phase to use from this measurement on.

    Attributes
    ----------
    params : ControlParams
    phase : str
        The current phase.
    switch_time : float or None
        Time of the switch, seconds.
    side : float
        ``sign(m_s)`` at the start of the current phase (used by ``law="side"``).
    """

    params: ControlParams
    phase: str = "translation"
    switch_time: float | None = None
    side: float = 1.0
    _started: bool = False

    def __post_init__(self) -> None:
        if self.params.skip_translation:
            self.phase = self.params.circular_phase

    def switch_condition(self, m_a: float, m_s: float) -> bool:
        """The stated switching rule: ``|m_a| <= switch_tol * |m_s|``."""
        return abs(m_a) <= self.params.switch_tol * abs(m_s)

    def update(self, t: float, m_a: float, m_s: float) -> str:
        """Advance the phase logic with a measurement taken at time ``t`` (seconds)."""
        if not self._started:
            self._started = True
            self.side = 1.0 if m_s >= 0 else -1.0
            if self.phase == self.params.circular_phase:
                self.switch_time = t
        if self.phase == "translation" and self.switch_condition(m_a, m_s):
            self.phase = self.params.circular_phase
            self.switch_time = t
            self.side = 1.0 if m_s >= 0 else -1.0
        return self.phase
