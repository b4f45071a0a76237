r"""The closed loop's ODE, its integrators, and the state and stop rules of one run.

The building blocks of :mod:`epiopt.simulation` (which runs the loops; read its
docstring first): the symbolic closed loop of each phase (robot, Eq. (1); laws of
:mod:`epiopt.control`; in the continuous loop, and between frames with ``tracking =
"predict"``, the ideal measurement of the (tracked) goal inside the ODE), CasADi
integrators built once per structure, and ``_Run``, the state one run shares between
its loops: parameters, the supervisor, the track, the recorder and the stop rules.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from . import geometry as geo
from . import unicycle as uni
from .control import (
    SAMPLED_LIMITS,
    ControlParams,
    Supervisor,
    circular_rate,
    circular_velocity,
    is_aligned,
    saturation_scale,
    translation_speed,
    translation_velocity,
    unknown_radius_rates,
    unknown_radius_velocity,
)
from .errors import DegenerateGeometryError, SceneError
from .geometry import PlanarPose
from .measurement import WARM_STD_DEG
from .mpc import ImageObjects, MpcController, MpcOptions, object_circles
from .records import Frame, StopKind
from .robots import command_size, world_velocity
from .scenario import Scenario, ServoParams
from .tracking import Track, TrackerOptions
from .unicycle import UNICYCLE_PHASES, UnicycleParams, UnicycleSupervisor

__all__ = ["COMMAND_PHASES", "GOAL_REGULARISATION_M", "SAMPLED_SIGN_EPS", "STATE_NAMES",
           "MARGIN_NEAR_M", "SURVEY_STD_DEG", "IntegratorOptions"]

#: ``controller = "mpc"`` with objects located from the images: within this distance of
#: the tracked goal (m) the field-of-view margin is at most half the desired image's own
#: least border distance (the goal inside the constraints), farther the wider
#: ``located_margin_deg``.
MARGIN_NEAR_M = 0.3

#: ``controller = "mpc"`` with contours or images: until the track is
#: established, a frame whose larger std is above this (degrees) is not used by the track
#: and does not steer the survey before it (:func:`epiopt.decide._survey`).
SURVEY_STD_DEG = 3.0

#: The phase of a command held over a frame (parameters ``u1..u3``), per robot.
COMMAND_PHASES = {"holonomic": "command", "unicycle": "uni_command"}

#: Names of the ODE state components.
STATE_NAMES = ("x", "y", "alpha", "r_hat", "psi", "integral")

_P_NAMES = ("h", "xd", "yd", "ad", "fu", "rho_a", "rho_d", "lambda_t", "lambda_", "lambda_r",
            "lambda_a", "lambda_i", "radius", "phi_i", "side", "v_max", "omega_max", "sign_eps",
            "probe_v", "approach_gain", "u1", "u2", "u3")
# the unicycle (epiopt.unicycle): its gains, and the command held since the last frame
_P_NAMES = _P_NAMES + ("uni_k_rotate", "uni_k_align", "uni_k_translate", "uni_distance",
                       "uni_k_symmetric", "uni_v", "uni_w")
_P = {n: i for i, n in enumerate(_P_NAMES)}

#: Length (metres) below which the continuous loop's ideal measurement is regularised:
#: ``rho = z x / (fu (x^2 + eps^2))`` instead of ``z / (fu x)``; it only matters within
#: nanometres of the goal or of the singular line ``x = 0``.
GOAL_REGULARISATION_M = 1e-9

#: Default smoothing of ``sign(m_s)`` in the sampled loop, in units of 1/fu (see
#: :class:`~epiopt.control.ControlParams`, ``sign_eps``).
SAMPLED_SIGN_EPS = 0.5


@dataclass(frozen=True)
class IntegratorOptions:
    """Settings of the CVODES integrators.

    Attributes
    ----------
    plugin : str
        CasADi integrator plugin (``"cvodes"``: variable-order BDF, suited to the
        stiff dynamics near the goal).
    abstol, reltol : float
        Absolute and relative tolerances of the integrator.
    max_num_steps : int
        Step limit per call; a call that needs more fails (reported, not hidden).
    chunk : int
        Output samples per integrator call in the continuous loop.
    substeps : int
        Recorded samples per frame interval in the sampled loop.
    """

    plugin: str = "cvodes"
    abstol: float = 1e-11
    reltol: float = 1e-10
    max_num_steps: int = 5000
    chunk: int = 25
    substeps: int = 4

    def casadi_options(self) -> dict:
        opts = {"abstol": self.abstol, "reltol": self.reltol,
                "max_num_steps": self.max_num_steps}
        if self.plugin in ("cvodes", "idas"):
            # failures are reported through the result; SUNDIALS would print to stdout
            opts["disable_internal_warnings"] = True
        return opts


# ---------------------------------------------------------------- the ODE

def _closed_loop(phase: str, law: str, continuous: bool, sat_v: bool, sat_w: bool,
                 smooth: bool = False):
    """Symbolic state, parameters, scaled ODE and recorded outputs of one phase.

    ``smooth``: the smoothed sign of ``law="sign"`` (parameter ``sign_eps``).
    """
    s = ca.SX.sym("s", len(STATE_NAMES))
    p = ca.SX.sym("p", len(_P_NAMES))
    x, y, a, r_hat, psi, integral = ca.vertsplit(s)
    P = {n: p[i] for n, i in _P.items()}
    if phase in UNICYCLE_PHASES:
        return _unicycle_loop(phase, continuous, sat_v, sat_w, s, p, P)
    eps = P["sign_eps"] if smooth else 0.0
    if continuous:
        # ideal measurement inside the ODE: rho = z / (fu x), Eq. (8), with the baseline
        # components (x, z) of epiopt.geometry; regularised as z x / (fu (x^2 + eps^2)) so
        # that a path through the goal itself (x = z = 0, where z / x is 0/0) stays defined
        (xa, za), (xd, zd) = geo.baseline_in_camera(
            PlanarPose(x, y, a), PlanarPose(P["xd"], P["yd"], P["ad"]))
        reg = GOAL_REGULARISATION_M
        rho_a = geo.inverse_displacement(xa, za, P["fu"], regularisation=reg)
        rho_d = geo.inverse_displacement(xd, zd, P["fu"], regularisation=reg)
    else:
        rho_a, rho_d = P["rho_a"], P["rho_d"]  # held since the last frame
    m_a, m_s = geo.symmetry_measures(rho_a, rho_d)
    zero = ca.SX(0)
    if phase == "translation":
        v = translation_speed(m_a, m_s, P["lambda_t"], law, P["side"], eps)  # Eq. (13)
        ux, uy, w = translation_velocity(a, v)
        rates = (zero, zero, zero)
    elif phase == "circular":
        phi_dot = circular_rate(rho_a, P["lambda_"], integral, P["lambda_i"])  # Eq. (16)
        ux, uy, w = circular_velocity(a, P["radius"], phi_dot)  # Eq. (15)
        rates = (zero, phi_dot, rho_a)
    elif phase == "circular_unknown":
        r_dot, psi_dot = unknown_radius_rates(m_a, m_s, P["lambda_r"], P["lambda_a"], law,
                                              P["side"], integral, P["lambda_i"],
                                              eps)  # Eq. (19)
        ux, uy, w = unknown_radius_velocity(P["phi_i"], r_hat, psi, r_dot, psi_dot)  # (18)
        rates = (r_dot, psi_dot, m_s)
    elif phase == "probe":  # a bounded motion along the optical axis (tracking)
        ux, uy, w = translation_velocity(a, P["probe_v"])
        rates = (zero, zero, zero)
    elif phase == "approach":  # the final approach: straight to the (tracked) goal
        k_p = P["approach_gain"]
        ux, uy = -k_p * (x - P["xd"]), -k_p * (y - P["yd"])
        w = -k_p * ca.atan2(ca.sin(a - P["ad"]), ca.cos(a - P["ad"]))
        rates = (zero, zero, zero)
    elif phase in COMMAND_PHASES.values():  # a command held over the frame (the MPC's)
        robot = next(r for r, ph in COMMAND_PHASES.items() if ph == phase)
        u = [P["u1"], P["u2"], P["u3"]][:command_size(robot)]
        ux, uy, w = world_velocity(robot, a, u)
        rates = (zero, zero, zero)
    else:  # "idle": the robot stands still (before the first command, or halted)
        ux = uy = w = zero
        rates = (zero, zero, zero)
    k = saturation_scale(ux, uy, w, P["v_max"] if sat_v else None,
                         P["omega_max"] if sat_w else None)
    rhs = ca.vertcat(k * ux, k * uy, k * w, k * rates[0], k * rates[1], rates[2])
    outputs = ca.vertcat(k * ux, k * uy, k * w, rho_a, rho_d)
    return s, p, P["h"] * rhs, outputs


def _unicycle_loop(phase: str, continuous: bool, sat_v: bool, sat_w: bool, s, p, P):
    """:func:`_closed_loop` of the unicycle's steps (epiopt.unicycle, robots.world_velocity).

    Continuous (and predicted): the law on the exact bearings of the (tracked) goal;
    sampled: the command ``(uni_v, uni_w)`` held since the last frame.
    """
    x, y, a = s[0], s[1], s[2]
    goal = PlanarPose(P["xd"], P["yd"], P["ad"])
    (xa, za), (xd, zd) = geo.baseline_in_camera(PlanarPose(x, y, a), goal)
    if continuous:
        phi_a, phi_d = uni.bearings(xa, za, xd, zd)
        if phase == "uni_rotate":
            v, w = ca.SX(0), uni.rotation_rate(phi_a, phi_d, P["uni_k_rotate"])
        elif phase == "uni_align":
            v, w = uni.alignment_command(phi_a, phi_d, P["uni_k_align"], P["uni_distance"],
                                         P["uni_k_symmetric"])
        else:
            v, w = uni.translation_command(za, a - P["ad"], P["uni_k_translate"])
    else:
        v, w = P["uni_v"], P["uni_w"]
    k = saturation_scale(v, 0.0, w, P["v_max"] if sat_v else None,
                         P["omega_max"] if sat_w else None)
    ux, uy, wz = world_velocity("unicycle", a, (k * v, k * w))
    zero = ca.SX(0)
    rhs = ca.vertcat(ux, uy, wz, zero, zero, zero)
    reg = GOAL_REGULARISATION_M
    rho_a = geo.inverse_displacement(xa, za, P["fu"], regularisation=reg)
    rho_d = geo.inverse_displacement(xd, zd, P["fu"], regularisation=reg)
    return s, p, P["h"] * rhs, ca.vertcat(ux, uy, wz, rho_a, rho_d)


@functools.cache
def _integrator(phase: str, law: str, continuous: bool, sat_v: bool, sat_w: bool,
                smooth: bool, n_out: int, options: IntegratorOptions) -> ca.Function:
    """One integrator per (phase, structure, output grid); built once per process."""
    s, p, ode, _ = _closed_loop(phase, law, continuous, sat_v, sat_w, smooth)
    tgrid = np.linspace(0.0, 1.0, n_out + 1)[1:]
    name = f"servo_{phase}_{law}_{'c' if continuous else 's'}_{n_out}"
    return ca.integrator(name, options.plugin, {"x": s, "p": p, "ode": ode}, 0.0,
                         list(tgrid), options.casadi_options())


@functools.cache
def _outputs_function(phase: str, law: str, continuous: bool, sat_v: bool,
                      sat_w: bool, smooth: bool) -> ca.Function:
    """``(s, p) -> (u_x, u_y, omega, rho_a, rho_d)`` of one phase (for the record)."""
    s, p, _, out = _closed_loop(phase, law, continuous, sat_v, sat_w, smooth)
    return ca.Function(f"servo_out_{phase}_{law}_{int(continuous)}", [s, p], [out],
                       ["s", "p"], ["out"])


# ---------------------------------------------------------------- the runner

class _Recorder:
    def __init__(self) -> None:
        self.t: list[float] = []
        self.s: list[np.ndarray] = []
        self.phase: list[str] = []
        self.u: list[np.ndarray] = []
        self.mt: list[float] = []
        self.m: list[tuple[float, float]] = []
        self.frames: list[Frame] = []
        self.events: list[dict] = []

    def sample(self, t: float, s: np.ndarray, phase: str, u) -> None:
        self.t.append(float(t))
        self.s.append(np.array(s, dtype=float))
        self.phase.append(phase)
        self.u.append(np.array(u, dtype=float))

    def measurement(self, t: float, rho_a: float, rho_d: float) -> None:
        self.mt.append(float(t))
        self.m.append((float(rho_a), float(rho_d)))

    def event(self, t: float, kind: str, message: str) -> None:
        self.events.append({"t": float(t), "kind": kind, "message": message})


class _Stop(Exception):
    """Internal: a run ended early (``state``: the last good state, if known)."""

    def __init__(self, t: float, kind: StopKind, message: str,
                 state: np.ndarray | None = None) -> None:
        super().__init__(message)
        self.t = t
        self.kind = kind
        self.message = message
        self.state = state


class _Run:
    """State shared by the two loops of one run."""

    def __init__(self, scenario: Scenario, options: IntegratorOptions, sampled: bool) -> None:
        self.scenario = scenario
        self.p: ServoParams = scenario.params
        self.c: ControlParams = scenario.params.control
        #: the camera the robot's computations assume (the tracker, the predicted epipoles,
        #: the laws' constants, the MPC): the scenario's, its focal lengths scaled by
        #: ``1 + focal_error`` for the vision pipelines; :attr:`true_camera` is the
        #: scenario's (the geometry, the exact epipoles of the records)
        self.true_camera = scenario.camera
        self.camera = scenario.camera
        if self.p.focal_error and self.p.measurement in ("contours", "image"):
            k = 1.0 + self.p.focal_error
            self.camera = dataclasses.replace(scenario.camera, fu=scenario.camera.fu * k,
                                              fv=scenario.camera.fv * k)
        self.options = options
        self.aligned_tol = (self.c.aligned_tol_px if self.c.aligned_tol_px is not None
                            else 1e-3 * self.camera.fu)
        self.tracking = self.p.tracking if sampled else "off"
        v_max, w_max = (lim if lim is not None else (default if sampled else math.inf)
                        for lim, default in zip((self.c.v_max, self.c.omega_max),
                                                SAMPLED_LIMITS))
        self.v_max, self.omega_max = v_max, w_max
        self.sat_v, self.sat_w = math.isfinite(v_max), math.isfinite(w_max)
        self.sign_eps = self.c.sign_eps
        if self.sign_eps is None:  # a held measurement needs the smoothed sign
            self.sign_eps = SAMPLED_SIGN_EPS / self.camera.fu if sampled else 0.0
        # the MPC's survey (epiopt.decide) starts the track on well-determined frames only
        survey = self.p.controller == "mpc" and self.p.measurement in ("contours", "image")
        self.track = (Track(self.camera.fu, TrackerOptions(**self.p.tracker),
                            max_gated=self.p.max_gated_frames,
                            probe=self.p.probe_distance_m > 0,
                            max_std_deg=SURVEY_STD_DEG if survey else math.inf)
                      if self.tracking != "off" else None)
        self.approach = None  # the final approach's command, once it is on odometry
        self.approaching = False  # the final approach has started
        self.probe_travelled = 0.0  # the probing motion's (or the MPC's survey's) length, m
        self.survey_side = 0.0  # the MPC's survey: +1 right, -1 left (0: not started)
        self.survey_gap = math.inf  # ... the least gap between objects' images there, px
        self.survey_dir: tuple | None = None  # ... (lateral, ahead) across the goal's line
        self.survey_turned = False  # ... it has turned back once
        start = math.hypot(self.p.initial.x - self.p.desired.x,
                           self.p.initial.y - self.p.desired.y)
        self.leash = (start + self.p.max_excursion_m
                      if sampled and self.p.max_excursion_m is not None else math.inf)
        self.smooth = self.c.law == "sign" and self.sign_eps > 0
        # the epipoles predicted between frames vary continuously: the exact sign, as in
        # the continuous loop, unless a sign_eps is given
        self.smooth_predicted = self.smooth and self.c.sign_eps is not None
        self.supervisor = Supervisor(self.c)
        self.robot = self.p.robot
        self.uni = UnicycleParams.from_table(self.p.unicycle)
        self.uni_supervisor = UnicycleSupervisor(self.uni)
        self.rec = _Recorder()
        self.pvec = np.zeros(len(_P_NAMES))
        d = self.p.desired
        for name, value in (("xd", d.x), ("yd", d.y), ("ad", d.alpha),
                            ("fu", self.camera.fu), ("lambda_t", self.c.lambda_t),
                            ("lambda_", self.c.lambda_), ("lambda_r", self.c.lambda_r),
                            ("lambda_a", self.c.lambda_a), ("lambda_i", self.c.lambda_i),
                            ("radius", self.c.radius or 0.0), ("side", 1.0),
                            ("v_max", v_max if self.sat_v else 0.0),
                            ("omega_max", w_max if self.sat_w else 0.0),
                            ("sign_eps", self.sign_eps),
                            ("approach_gain", self.c.approach_gain),
                            ("uni_k_rotate", self.uni.k_rotate),
                            ("uni_k_align", self.uni.k_align),
                            ("uni_k_translate", self.uni.k_translate),
                            ("uni_distance", self.uni.distance_m),
                            ("uni_k_symmetric", self.uni.k_symmetric)):
            self.pvec[_P[name]] = value
        i = self.p.initial
        self.s0 = np.array([i.x, i.y, i.alpha, self.c.r_hat0, 0.0, 0.0])
        self.phase_switch: float | None = None
        self.mpc = _mpc_controller(self) if self.p.controller == "mpc" \
            else None
        self.mpc_engaged = False  # the tracked goal was established: the MPC decides
        self.objects: ImageObjects | None = None  # the MPC's objects from the images
        self.locate_views: list = []  # ... the views that locate the goal (epiopt.decide)
        self.located = False  # ... the goal has been located from them
        self.located_rows: np.ndarray | None = None  # ... the objects located from them
        self.mpc_margins: tuple | None = None  # their margins (far, near the goal), deg
        self.horizon: dict | None = None  # horizon = "estimate": the estimate's to_dict
        self.column: dict | None = None  # principal_column = "estimate": the same

    # integrators and outputs ----------------------------------------
    def _smooth(self, continuous: bool) -> bool:
        return self.smooth_predicted if continuous and self.tracking == "predict" \
            else self.smooth

    def integrator(self, phase: str, continuous: bool, n_out: int) -> ca.Function:
        return _integrator(phase, self.c.law, continuous, self.sat_v, self.sat_w,
                           self._smooth(continuous), n_out, self.options)

    def outputs(self, phase: str, continuous: bool, s, pvec) -> np.ndarray:
        f = _outputs_function(phase, self.c.law, continuous, self.sat_v, self.sat_w,
                              self._smooth(continuous))
        return np.array(f(s, pvec)).ravel()

    def integrate(self, phase: str, continuous: bool, s, pvec, h: float, n_out: int,
                  t0: float) -> np.ndarray:
        """States at ``t0 + h k / n_out``, k = 1..n_out (columns); raises _Stop on failure."""
        pv = np.array(pvec, dtype=float)
        pv[_P["h"]] = h
        F = self.integrator(phase, continuous, n_out)
        try:
            out = np.array(F(x0=s, p=pv)["xf"])
        except RuntimeError as exc:
            first = str(exc).strip().splitlines()
            msg = next((ln for ln in first if "CV_" in ln or "failed" in ln.lower()),
                       first[-1] if first else "")
            raise _Stop(t0, StopKind.INTEGRATOR_FAILED,
                        f"the integrator failed between t = {t0:.4g} s and {t0 + h:.4g} s "
                        f"({phase} phase): {msg.strip()[:160]}") from None
        return out.reshape(len(STATE_NAMES), n_out)

    # phase changes -----------------------------------------------------
    def start_phase(self, phase: str, s: np.ndarray, t: float, side: float) -> np.ndarray:
        """Initialise the controller states when ``phase`` starts at time ``t``."""
        s = np.array(s, dtype=float)
        self.pvec[_P["side"]] = side
        if phase in ("circular", "circular_unknown"):
            self.pvec[_P["phi_i"]] = s[2] - math.pi  # c_i: the phase's first pose
            s[3], s[4], s[5] = self.c.r_hat0, 0.0, 0.0
            if self.phase_switch is None:
                self.phase_switch = t
                self.rec.event(t, "phase", f"{phase} phase starts (m_a condition met)")
        return s

    # checks --------------------------------------------------------------
    def check_state(self, t: float, s: np.ndarray) -> None:
        if not np.all(np.isfinite(s)):
            raise _Stop(t, StopKind.NON_FINITE, f"the state became non-finite at t = {t:.4g} s")
        dist = math.hypot(s[0] - self.p.desired.x, s[1] - self.p.desired.y)
        if dist > self.p.max_distance_m:
            raise _Stop(t, StopKind.DIVERGED, f"diverged: {dist:.3g} m from the goal at "
                        f"t = {t:.4g} s (max_distance_m = {self.p.max_distance_m})")
        if dist > self.leash:
            raise _Stop(t, StopKind.DIVERGED, f"moved away: {dist:.3g} m from the goal at "
                        f"t = {t:.4g} s, farther than the start plus max_excursion_m = "
                        f"{self.p.max_excursion_m:g} m ({self.leash:.3g} m)")

    def ideal_measure(self, s: np.ndarray) -> tuple[float, float] | None:
        """Exact ``(rho_a, rho_d)`` at a state (None at the goal itself): the true camera's."""
        try:
            return geo.inverse_displacements(self.true_camera, PlanarPose(*s[:3]),
                                             self.p.desired)
        except DegenerateGeometryError:
            return None

    def check_measures(self, t: float, rho_a: float, rho_d: float) -> None:
        if not (math.isfinite(rho_a) and math.isfinite(rho_d)):
            if math.isnan(rho_a) or math.isnan(rho_d):
                raise _Stop(t, StopKind.NAN_MEASUREMENT,
                            f"the measurement is NaN at t = {t:.4g} s")
            if is_aligned(rho_a, rho_d, self.aligned_tol):
                raise _Stop(t, StopKind.ALIGNED, self._aligned_message(t))
            raise _Stop(t, StopKind.EPIPOLE_AT_PRINCIPAL_POINT,
                        f"an epipole is at the principal point at t = {t:.4g} s (the other "
                        "centre on this camera's optical axis): m_a and m_s are infinite "
                        "and the laws undefined")
        if is_aligned(rho_a, rho_d, self.aligned_tol):
            raise _Stop(t, StopKind.ALIGNED, self._aligned_message(t))

    def _aligned_message(self, t: float) -> str:
        return (f"aligned case at t = {t:.4g} s: both epipoles within {self.aligned_tol:.3g} px "
                "of the principal point (m_a -> infinity, Section 5); the epipole laws are "
                "undefined and the paper's fallback (contour areas, epipolar bi-tangents) "
                "is not part of this package: stopped")

    def check_visible(self, t: float, s: np.ndarray) -> None:
        scene = self.scenario.scene
        if scene is None or not self.p.check_visibility:
            return
        try:
            vis = scene.visibility(PlanarPose(*s[:3]))
        except SceneError as exc:
            raise _Stop(t, StopKind.NOT_VISIBLE,
                        f"objects left the field of view at t = {t:.4g} s: {exc}") from None
        if not vis.ok:
            raise _Stop(t, StopKind.NOT_VISIBLE, f"objects left the field of view at "
                        f"t = {t:.4g} s: " + "; ".join(vis.problems))

    def errors(self, s) -> tuple[float, float]:
        d = self.p.desired
        pos = math.hypot(s[0] - d.x, s[1] - d.y)
        head = abs(math.degrees(geo.wrap_angle(s[2] - d.alpha)))
        return pos, head

    def within_tolerance(self, s) -> bool:
        pos, head = self.errors(s)
        return pos <= self.p.tol_position_m and head <= self.p.tol_heading_deg




def _mpc_controller(run: _Run) -> MpcController:
    """The run's receding-horizon controller: one stage per frame, the loop's limits, the
    scene's objects (none without a scene: no visibility constraint)."""
    scene = run.scenario.scene
    circles = object_circles(scene) if scene is not None else np.zeros((0, 9))
    return MpcController(run.robot, run.camera, 1.0 / run.p.frame_rate_hz,
                         (run.v_max, run.omega_max), circles,
                         MpcOptions.from_dict(run.p.mpc))


def _mpc_objects(run: _Run, model) -> None:
    """The objects of the run's MPC (:mod:`epiopt.mpc`, "The objects"): located from the
    images (:class:`~epiopt.mpc.ImageObjects`) when the measurement gives silhouette
    edges (``desired_edges``: contours, images), the scene's otherwise (ideal). Records
    which in the event ``"mpc_objects"`` (message ``"estimated: ..."`` or ``"scene: ..."``)."""
    if run.mpc is None:
        return
    edges = getattr(model, "desired_edges", None)
    if edges is None:
        run.rec.event(0.0, "mpc_objects", "scene: the MPC's field-of-view constraints use "
                      "the scene's true objects (ideal measurement)")
        return
    cam = run.camera
    if hasattr(model, "warm_std_deg"):  # no warm start from a poorly determined estimate
        model.warm_std_deg = WARM_STD_DEG
    run.objects = ImageObjects(edges, getattr(model, "principal_point", cam.principal_point),
                               (cam.fu, cam.fv))
    if len(run.objects) != run.mpc.problem.n_obj:  # the desired image's objects decide
        run.mpc = MpcController(run.robot, cam, run.mpc.period, run.mpc.limits,
                                np.tile([0, 0, 0, 1, 0, 1, 0, 0, 1.0], (len(run.objects), 1)),
                                run.mpc.options)
    # the wider margin of estimated objects, but never more than half the desired image's
    # own least distance to a border: the goal must stay inside the constraints
    e = np.asarray(edges, dtype=float).reshape(-1, 4)
    room = np.concatenate([e[:, 0] + 0.5, cam.width - 0.5 - e[:, 1], e[:, 2] + 0.5,
                           cam.height - 0.5 - e[:, 3]])
    goal_deg = math.degrees(math.atan(max(0.0, float(room.min())) / max(cam.fu, cam.fv)))
    opt = run.mpc.options
    margin = min(opt.located_margin_deg, max(opt.margin_deg, 0.5 * goal_deg))
    run.mpc_margins = (opt.located_margin_deg, margin)
    run.mpc.set_margin(opt.located_margin_deg)
    run.rec.event(0.0, "mpc_objects", f"estimated: the MPC's field-of-view constraints use "
                  f"{len(run.objects)} objects located from the images (silhouette edges, "
                  f"odometry, tracked goal), with a margin of {opt.located_margin_deg:g} deg, "
                  f"{margin:.3g} deg within {MARGIN_NEAR_M:g} m of the tracked goal (half "
                  f"the desired image's least border distance {0.5 * goal_deg:.3g} deg)")
