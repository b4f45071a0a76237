r"""Closed-loop visual servoing of the holonomic robot of Eq. (1), with CasADi integrators.

Two loops share the control laws of :mod:`epiopt.control` and one ODE builder:

Continuous loop (``measurement = "ideal"``)
    The epipoles come from the exact geometry (:mod:`epiopt.geometry` on CasADi
    symbols), so robot, measurement and controller form one symbolic ODE, integrated
    by CVODES. The supervisor's switch (``|m_a| <= switch_tol |m_s|``) is located by
    bisection between output samples.
Sampled-data loop (every other measurement)
    At each camera frame (``frame_rate_hz``) a :class:`MeasurementModel` returns
    ``(rho_a, rho_d)`` from the current pose; the controller's commands are held until
    the next frame (zero-order hold) while the kinematics (Eq. (1), (15), (18)) run
    continuously. The held measurement enters the one integrator as a parameter.
    Optional: pixel noise, principal-point error (:class:`IdealSampledMeasurement`)
    and latency (a frame's command is applied ``latency_s`` after the frame).

The continuous loop's measurement is ``rho = z x / (fu (x^2 + eps^2))`` with the
baseline components ``(x, z)`` of :func:`epiopt.geometry.baseline_in_camera` and
``eps = GOAL_REGULARISATION_M = 1e-9`` m (``z / (fu x)`` up to nanometres from the goal,
defined on a path through the goal itself). In the sampled loop ``law="sign"`` uses
the smoothed sign ``m_s / (|m_s| + sign_eps)``, ``sign_eps = 0.5 / fu`` unless set
(:class:`~epiopt.control.ControlParams`).

State of the ODE: ``(x, y, alpha, r_hat, psi, integral)``: the planar pose (metres,
radians; world frame of :mod:`epiopt.geometry`) and the controller states (radius
estimate of Eq. (19) in metres, angle ``psi`` turned in the circular phase in
radians, and the integral of the angular error for the PI variant). Time is scaled:
every integrator runs over ``[0, 1]`` with the interval length ``h`` as a parameter,
so one integrator per phase serves every step of every run (integrators are built
once per process and cached, never inside the time loop).

Rules for bad situations (each ends in :attr:`ServoResult.reason` with the time)
---------------------------------------------------------------------------------
* A failed frame (estimator failure, object out of the image, measurement error):
  ``on_failure = "hold"`` keeps the last command (the zero-order hold goes on),
  ``"stop"`` halts the robot until a good frame; after ``max_failed_frames``
  consecutive failures the run stops. Every failure is listed in
  :attr:`ServoResult.events`.
* Continuous loop: objects leaving the image (when a scene is given and
  ``check_visibility``) stop the run.
* The aligned case (both epipoles at the principal point, Section 5) and an infinite
  or NaN measurement stop the run (no law is defined there).
* An integrator failure, a non-finite state or a distance to the goal above
  ``max_distance_m`` stop the run ("diverged").
* The goal not reached within ``duration_s``: the run completes with
  ``converged = False`` and the final errors in the reason.
* Malformed parameters, gains of the wrong sign: :class:`~epiopt.errors.ScenarioError`
  before the run starts.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

import casadi as ca
import numpy as np

from . import geometry as geo
from .control import (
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
from .errors import DegenerateGeometryError, EpioptError, ScenarioError, SceneError
from .geometry import Camera, PlanarPose
from .jsonio import json_float
from .scenario import NORMALISED_CAMERA, Scenario, ServoParams, load_scenario

__all__ = [
    "STATE_NAMES",
    "IdealSampledMeasurement",
    "ContourMeasurement",
    "ImageMeasurement",
    "IntegratorOptions",
    "Measurement",
    "MeasurementModel",
    "ServoResult",
    "animate_result",
    "make_measurement",
    "plot_trajectory",
    "simulate",
]

#: Names of the ODE state components.
STATE_NAMES = ("x", "y", "alpha", "r_hat", "psi", "integral")

_P_NAMES = ("h", "xd", "yd", "ad", "fu", "rho_a", "rho_d", "lambda_t", "lambda_", "lambda_r",
            "lambda_a", "lambda_i", "radius", "phi_i", "side", "v_max", "omega_max", "sign_eps")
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
    else:  # "idle": the robot stands still (before the first command, or halted)
        ux = uy = w = zero
        rates = (zero, zero, zero)
    k = saturation_scale(ux, uy, w, P["v_max"] if sat_v else None,
                         P["omega_max"] if sat_w else None)
    rhs = ca.vertcat(k * ux, k * uy, k * w, k * rates[0], k * rates[1], rates[2])
    outputs = ca.vertcat(k * ux, k * uy, k * w, rho_a, rho_d)
    return s, p, P["h"] * rhs, outputs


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


# ---------------------------------------------------------------- measurements

@dataclass
class Measurement:
    """One measurement of the inverse epipole displacements.

    Attributes
    ----------
    rho_a, rho_d : float
        ``1/de_a``, ``1/de_d`` in 1/pixel (0: epipole at infinity; infinite: epipole at
        the principal point). NaN when ``success`` is False.
    success : bool
    reason : str
        Why the measurement failed (empty on success).
    time_s : float
        Computation time, seconds.
    details : dict
        Model-specific information (JSON-ready).
    """

    rho_a: float
    rho_d: float
    success: bool = True
    reason: str = ""
    time_s: float = 0.0
    details: dict = field(default_factory=dict)

    @property
    def m_a(self) -> float:
        return self.rho_a + self.rho_d

    @property
    def m_s(self) -> float:
        return self.rho_a - self.rho_d

    @classmethod
    def failure(cls, reason: str, **details) -> Measurement:
        return cls(math.nan, math.nan, False, reason, details=details)

    def to_dict(self) -> dict:
        return {"rho_a": json_float(self.rho_a), "rho_d": json_float(self.rho_d),
                "success": self.success, "reason": self.reason, "time_s": self.time_s,
                "details": self.details}


@runtime_checkable
class MeasurementModel(Protocol):
    """What the sampled loop needs from a measurement: ``measure(pose) -> Measurement``.

    The desired view is fixed when the model is made; ``measure`` is called once per
    camera frame with the robot's true pose (``PlanarPose``, numeric) and must not
    raise for a bad view: it returns ``Measurement.failure(reason)``.
    """

    def measure(self, pose: PlanarPose) -> Measurement: ...


class IdealSampledMeasurement:
    """Exact epipoles at the frames, with optional noise and principal-point error.

    Parameters
    ----------
    camera : Camera
    desired : PlanarPose
    pixel_noise_px : float
        Standard deviation of the error of each epipole's *direction*, expressed in
        pixels at the principal point: the direction of the other centre seen from
        the camera is turned by ``N(0, (sigma / fu)^2)`` radians. (Additive noise on
        ``de`` itself would vanish at the goal, where ``de`` is infinite; a direction
        error of this size is what a contour-based estimate near the image centre has.)
    principal_point_error_px : float
        The controller assumes ``u0 + error``: ``de_measured = de - error``, so
        ``rho_measured = rho / (1 - error rho)``. (It does not move the goal, where
        both ``rho`` are 0.)
    seed : int or None
        Seed of the noise generator.
    scene : epiopt.scene.Scene, optional
        With ``check_visibility``, a frame fails when an object is not fully in the
        image (or is behind the camera, or objects overlap).
    """

    name = "ideal-sampled"

    def __init__(self, camera: Camera, desired: PlanarPose, *, pixel_noise_px: float = 0.0,
                 principal_point_error_px: float = 0.0, seed: int | None = 0, scene=None,
                 check_visibility: bool = True, margin_px: float = 1.0) -> None:
        self.camera = camera
        self.desired = desired
        self.sigma = float(pixel_noise_px) / camera.fu
        self.du0 = float(principal_point_error_px)
        self.rng = np.random.default_rng(seed)
        self.scene = scene
        self.check_visibility = bool(check_visibility) and scene is not None
        self.margin_px = margin_px

    def _rho(self, x: float, z: float) -> float:
        if self.sigma > 0:
            eps = self.rng.normal(0.0, self.sigma)
            x, z = x * math.cos(eps) + z * math.sin(eps), z * math.cos(eps) - x * math.sin(eps)
        # de_measured = fu x / z - du0
        return geo.inverse_displacement(x, z, self.camera.fu, u0_error=self.du0)

    def measure(self, pose: PlanarPose) -> Measurement:
        t0 = time.perf_counter()
        if self.check_visibility:
            try:
                vis = self.scene.visibility(pose, margin=self.margin_px)
            except SceneError as exc:
                return Measurement.failure(f"object not visible: {exc}")
            if not vis.ok:
                return Measurement.failure("object not visible: " + "; ".join(vis.problems))
        try:
            (xa, za), (xd, zd) = geo.baseline_in_camera(pose, self.desired)
        except DegenerateGeometryError:
            # at the goal's position: no baseline, no epipoles; report both at infinity
            # (rho = 0, the limit of the goal), so that the commands vanish
            return Measurement(0.0, 0.0, True, "", time.perf_counter() - t0,
                               {"coincident_centres": True})
        ra, rd = self._rho(xa, za), self._rho(xd, zd)
        return Measurement(ra, rd, True, "", time.perf_counter() - t0)


def _missing(what: str, exc: Exception) -> ScenarioError:
    return ScenarioError(
        f"measurement needs {what}, which is not available yet ({type(exc).__name__}: {exc}); "
        "use measurement = 'ideal' or 'ideal-sampled'")


class ContourMeasurement:
    """Vision pipeline on exact contours: conics -> points -> B-splines -> estimator.

    The desired view's splines are fitted once; each frame samples the exact apparent
    contours (:meth:`epiopt.scene.Scene.apparent_contours`), fits closed B-splines
    (:func:`epiopt.contours.fit_closed_bspline`) and solves the epipole NLP
    (:class:`epiopt.estimation.EpipoleEstimator`, built once), warm-started from the
    previous frame.

    Raises
    ------
    ScenarioError
        if the contour or estimation modules are not available, naming what is
        missing.
    """

    name = "contours"

    def __init__(self, scene, desired: PlanarPose, *, n_ctrl: int | None = None,
                 n_points: int = 256, check_visibility: bool = True,
                 estimator_kwargs: dict | None = None,
                 principal_point_error_px: float = 0.0) -> None:
        try:
            from .contours import fit_closed_bspline
        except ImportError as exc:
            raise _missing("epiopt.contours.fit_closed_bspline", exc) from None
        try:
            from .estimation import EpipoleEstimator
        except ImportError as exc:
            raise _missing("epiopt.estimation.EpipoleEstimator", exc) from None
        if scene is None:
            raise ScenarioError("the contours measurement needs a scene with objects")
        self.scene = scene
        self.fit = fit_closed_bspline
        self.n_ctrl = n_ctrl
        self.n_points = n_points
        self.check_visibility = check_visibility
        # the principal point the robot assumes: off by principal_point_error_px in u0
        u0, v0 = scene.camera.principal_point
        self.principal_point = (u0 + float(principal_point_error_px), v0)
        try:
            self.splines_d = self._splines(desired)
        except EpioptError as exc:
            raise ScenarioError(f"the desired view cannot be used: {exc}") from None
        kwargs = dict(estimator_kwargs or {})
        if n_ctrl is not None:
            kwargs.setdefault("n_ctrl", n_ctrl)
        self.estimator = EpipoleEstimator(len(scene.objects), **kwargs)
        self.previous = None

    def _conics(self, pose: PlanarPose):
        if self.check_visibility:
            return self.scene.check_visible(pose)
        return self.scene.apparent_contours(pose)

    def _splines(self, pose: PlanarPose):
        conics = self._conics(pose)
        return [self.fit(c.sample(self.n_points), n_ctrl=self.n_ctrl) for c in conics]

    def _estimate(self, splines_a) -> Measurement:
        t0 = time.perf_counter()
        res = self.estimator.solve(splines_a, self.splines_d, self.principal_point,
                                   warm_start=self.previous)
        dt = time.perf_counter() - t0
        if not res.success:
            return Measurement(math.nan, math.nan, False,
                               f"estimator failed: {res.reason}", dt)
        self.previous = res
        details = {"objective": json_float(getattr(res, "objective", math.nan)),
                   "ambiguous": bool(getattr(res, "ambiguous", False))}
        return Measurement(float(res.rho_a), float(res.rho_d), True, "", dt, details)

    def measure(self, pose: PlanarPose) -> Measurement:
        try:
            splines_a = self._splines(pose)
        except EpioptError as exc:
            return Measurement.failure(f"contours: {exc}")
        try:
            return self._estimate(splines_a)
        except EpioptError as exc:
            return Measurement.failure(f"estimator: {exc}")


class ImageMeasurement(ContourMeasurement):
    """Vision pipeline on rendered images: render -> extract -> match -> fit -> estimate.

    Uses :func:`epiopt.imaging.render`, :func:`epiopt.imaging.extract_contours` and
    :func:`epiopt.imaging.match_contours` for both views (the desired image once).
    """

    name = "image"

    def __init__(self, scene, desired: PlanarPose, *, supersample: int = 4,
                 noise_sigma: float = 0.0, seed: int | None = 0, **kwargs) -> None:
        try:
            from .imaging import extract_contours, match_contours, render
        except ImportError as exc:
            raise _missing("epiopt.imaging (render, extract_contours, match_contours)",
                           exc) from None
        self.render, self.extract, self.match = render, extract_contours, match_contours
        self.supersample, self.noise_sigma = supersample, noise_sigma
        self.rng = np.random.default_rng(seed)
        self.contours_d = None
        super().__init__(scene, desired, **kwargs)

    def _contours(self, pose: PlanarPose):
        if self.check_visibility:
            self.scene.check_visible(pose)
        seed = int(self.rng.integers(2**31))
        image = self.render(self.scene, pose, supersample=self.supersample,
                            noise_sigma=self.noise_sigma, seed=seed)
        return self.extract(image)

    def _splines(self, pose: PlanarPose):
        contours = self._contours(pose)
        if self.contours_d is None:  # the desired view (first call)
            self.contours_d = contours
            return [self.fit(c, n_ctrl=self.n_ctrl) for c in contours]
        pairs = self.match(contours, self.contours_d)
        if len(pairs) != len(self.contours_d):
            raise EpioptError(f"matched {len(pairs)} of {len(self.contours_d)} contours")
        by_d = {j: i for i, j in pairs}
        return [self.fit(contours[by_d[j]], n_ctrl=self.n_ctrl)
                for j in range(len(self.contours_d))]


def make_measurement(name: str, scenario: Scenario) -> MeasurementModel:
    """The measurement model a scenario names (``"ideal-sampled"``, ``"contours"``, ``"image"``)."""
    p = scenario.params
    if name in ("ideal", "ideal-sampled"):
        return IdealSampledMeasurement(
            scenario.camera, p.desired, pixel_noise_px=p.pixel_noise_px,
            principal_point_error_px=p.principal_point_error_px, seed=p.seed,
            scene=scenario.scene, check_visibility=p.check_visibility)
    if name == "contours":
        return ContourMeasurement(scenario.scene, p.desired, n_ctrl=p.n_ctrl,
                                  check_visibility=p.check_visibility,
                                  estimator_kwargs=p.estimator,
                                  principal_point_error_px=p.principal_point_error_px)
    if name == "image":
        return ImageMeasurement(scenario.scene, p.desired, n_ctrl=p.n_ctrl,
                                check_visibility=p.check_visibility,
                                supersample=p.render_supersample,
                                noise_sigma=p.render_noise_sigma, seed=p.seed,
                                estimator_kwargs=p.estimator,
                                principal_point_error_px=p.principal_point_error_px)
    raise ScenarioError(f"unknown measurement {name!r}")


# ---------------------------------------------------------------- results

@dataclass
class ServoResult:
    """The outcome of one closed-loop run.

    Attributes
    ----------
    times : (N,) seconds of the recorded samples.
    poses : (N, 3) ``[x m, y m, alpha rad]`` at the samples (world frame).
    phases : list of str, the phase at each sample.
    controls : (N, 3) commanded robot velocity ``[u_x m/s, u_y m/s, omega rad/s]``.
    states : (N, 3) controller states ``[r_hat m, psi rad, integral]``.
    measurement_times : (M,) seconds; measurements : (M, 2) ``[rho_a, rho_d]`` in 1/pixel
        as the controller saw them (continuous loop: at the samples; sampled loop: at
        the frames, NaN for a failed frame).
    frames : list of dict, one per camera frame of the sampled loop (time, pose,
        measurement, phase, whether it was used).
    events : list of dict ``{"t": s, "kind": str, "message": str}``.
    loop : ``"continuous"`` or ``"sampled"``.
    success : bool, the run ended normally (False: stopped by a rule, see ``reason``).
    converged : bool, the final pose is within the tolerances.
    reason : str, how the run ended.
    stop_time_s : float or None, when a stop rule fired.
    time_to_converge_s : float or None, first time after which the error stays within
        the tolerances.
    phase_switch_s : float or None, when the circular phase started.
    position_error_m, orientation_error_deg : final errors.
    desired : ``[x, y, alpha rad]``; name : scenario name; wall_time_s : float.
    """

    times: np.ndarray
    poses: np.ndarray
    phases: list
    controls: np.ndarray
    states: np.ndarray
    measurement_times: np.ndarray
    measurements: np.ndarray
    frames: list
    events: list
    loop: str
    success: bool
    converged: bool
    reason: str
    stop_time_s: float | None
    time_to_converge_s: float | None
    phase_switch_s: float | None
    position_error_m: float
    orientation_error_deg: float
    desired: np.ndarray
    tolerances: dict
    name: str = ""
    measurement: str = ""
    wall_time_s: float = 0.0

    @property
    def final_pose(self) -> np.ndarray:
        """``[x m, y m, alpha rad]`` at the end of the run."""
        return self.poses[-1]

    @property
    def position_errors(self) -> np.ndarray:
        return np.hypot(self.poses[:, 0] - self.desired[0], self.poses[:, 1] - self.desired[1])

    @property
    def orientation_errors_deg(self) -> np.ndarray:
        return np.degrees(np.abs(np.angle(np.exp(1j * (self.poses[:, 2] - self.desired[2])))))

    def to_dict(self, trajectory: bool = False) -> dict:
        """A JSON-ready summary (``trajectory=True`` adds the sampled arrays)."""
        fp = self.final_pose
        d = {
            "name": self.name,
            "measurement": self.measurement,
            "loop": self.loop,
            "final_pose": [float(fp[0]), float(fp[1]), math.degrees(float(fp[2]))],
            "desired_pose": [float(self.desired[0]), float(self.desired[1]),
                             math.degrees(float(self.desired[2]))],
            "position_error_m": json_float(self.position_error_m),
            "orientation_error_deg": json_float(self.orientation_error_deg),
            "converged": bool(self.converged),
            "success": bool(self.success),
            "time_to_converge_s": json_float(self.time_to_converge_s),
            "phase_switch_s": json_float(self.phase_switch_s),
            "stop_time_s": json_float(self.stop_time_s),
            "frames": len(self.frames) if self.loop == "sampled" else 0,
            "samples": int(len(self.times)),
            "failed_frames": sum(1 for f in self.frames if not f["success"]),
            "reason": self.reason,
            "events": self.events,
            "tolerances": self.tolerances,
            "duration_s": float(self.times[-1]) if len(self.times) else 0.0,
            "wall_time_s": self.wall_time_s,
        }
        if trajectory:
            d["trajectory"] = {
                "t": self.times.tolist(),
                "x": self.poses[:, 0].tolist(), "y": self.poses[:, 1].tolist(),
                "alpha_deg": np.degrees(self.poses[:, 2]).tolist(),
                "phase": list(self.phases),
                "u_x": self.controls[:, 0].tolist(), "u_y": self.controls[:, 1].tolist(),
                "omega": self.controls[:, 2].tolist(),
                "r_hat": self.states[:, 0].tolist(), "psi": self.states[:, 1].tolist(),
            }
            d["measurements"] = {
                "t": self.measurement_times.tolist(),
                "rho_a": [json_float(v) for v in self.measurements[:, 0]],
                "rho_d": [json_float(v) for v in self.measurements[:, 1]],
            }
            d["frame_log"] = self.frames
        return d


# ---------------------------------------------------------------- the runner

class _Recorder:
    def __init__(self) -> None:
        self.t: list[float] = []
        self.s: list[np.ndarray] = []
        self.phase: list[str] = []
        self.u: list[np.ndarray] = []
        self.mt: list[float] = []
        self.m: list[tuple[float, float]] = []
        self.frames: list[dict] = []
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
    """Internal: a stop rule fired (``state``: the last good state, if known)."""

    def __init__(self, t: float, message: str, state: np.ndarray | None = None) -> None:
        super().__init__(message)
        self.t = t
        self.message = message
        self.state = state


class _Run:
    """State shared by the two loops of one run."""

    def __init__(self, scenario: Scenario, options: IntegratorOptions, sampled: bool) -> None:
        self.scenario = scenario
        self.p: ServoParams = scenario.params
        self.c: ControlParams = scenario.params.control
        self.camera = scenario.camera
        self.options = options
        self.aligned_tol = (self.c.aligned_tol_px if self.c.aligned_tol_px is not None
                            else 1e-3 * self.camera.fu)
        self.sat_v = self.c.v_max is not None
        self.sat_w = self.c.omega_max is not None
        self.sign_eps = self.c.sign_eps
        if self.sign_eps is None:
            self.sign_eps = SAMPLED_SIGN_EPS / self.camera.fu if sampled else 0.0
        self.smooth = self.c.law == "sign" and self.sign_eps > 0
        self.supervisor = Supervisor(self.c)
        self.rec = _Recorder()
        self.pvec = np.zeros(len(_P_NAMES))
        d = self.p.desired
        for name, value in (("xd", d.x), ("yd", d.y), ("ad", d.alpha),
                            ("fu", self.camera.fu), ("lambda_t", self.c.lambda_t),
                            ("lambda_", self.c.lambda_), ("lambda_r", self.c.lambda_r),
                            ("lambda_a", self.c.lambda_a), ("lambda_i", self.c.lambda_i),
                            ("radius", self.c.radius or 0.0), ("side", 1.0),
                            ("v_max", self.c.v_max or 0.0),
                            ("omega_max", self.c.omega_max or 0.0),
                            ("sign_eps", self.sign_eps)):
            self.pvec[_P[name]] = value
        i = self.p.initial
        self.s0 = np.array([i.x, i.y, i.alpha, self.c.r_hat0, 0.0, 0.0])
        self.phase_switch: float | None = None

    # integrators and outputs ----------------------------------------
    def integrator(self, phase: str, continuous: bool, n_out: int) -> ca.Function:
        return _integrator(phase, self.c.law, continuous, self.sat_v, self.sat_w,
                           self.smooth, n_out, self.options)

    def outputs(self, phase: str, continuous: bool, s, pvec) -> np.ndarray:
        f = _outputs_function(phase, self.c.law, continuous, self.sat_v, self.sat_w,
                              self.smooth)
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
            raise _Stop(t0, f"the integrator failed between t = {t0:.4g} s and "
                        f"{t0 + h:.4g} s ({phase} phase): {msg.strip()[:160]}") from None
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
            raise _Stop(t, f"the state became non-finite at t = {t:.4g} s")
        dist = math.hypot(s[0] - self.p.desired.x, s[1] - self.p.desired.y)
        if dist > self.p.max_distance_m:
            raise _Stop(t, f"diverged: {dist:.3g} m from the goal at t = {t:.4g} s "
                        f"(max_distance_m = {self.p.max_distance_m})")

    def ideal_measure(self, s: np.ndarray) -> tuple[float, float] | None:
        """Exact ``(rho_a, rho_d)`` at a state (None at the goal itself)."""
        try:
            return geo.inverse_displacements(self.camera, PlanarPose(*s[:3]), self.p.desired)
        except DegenerateGeometryError:
            return None

    def check_measures(self, t: float, rho_a: float, rho_d: float) -> None:
        if not (math.isfinite(rho_a) and math.isfinite(rho_d)):
            if math.isnan(rho_a) or math.isnan(rho_d):
                raise _Stop(t, f"the measurement is NaN at t = {t:.4g} s")
            if is_aligned(rho_a, rho_d, self.aligned_tol):
                raise _Stop(t, self._aligned_message(t))
            raise _Stop(t, f"an epipole is at the principal point at t = {t:.4g} s "
                        "(the other centre on this camera's optical axis): m_a and m_s are "
                        "infinite and the laws undefined")
        if is_aligned(rho_a, rho_d, self.aligned_tol):
            raise _Stop(t, self._aligned_message(t))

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
            raise _Stop(t, f"objects left the field of view at t = {t:.4g} s: {exc}") from None
        if not vis.ok:
            raise _Stop(t, f"objects left the field of view at t = {t:.4g} s: "
                        + "; ".join(vis.problems))

    def errors(self, s) -> tuple[float, float]:
        d = self.p.desired
        pos = math.hypot(s[0] - d.x, s[1] - d.y)
        head = abs(math.degrees(geo.wrap_angle(s[2] - d.alpha)))
        return pos, head

    def within_tolerance(self, s) -> bool:
        pos, head = self.errors(s)
        return pos <= self.p.tol_position_m and head <= self.p.tol_heading_deg


def _continuous_loop(run: _Run, bar) -> None:
    """Ideal measurements inside the ODE; switch located by bisection."""
    p, rec, opt = run.p, run.rec, run.options
    T = p.duration_s
    dt = T / max(1, math.ceil(T * p.output_rate_hz - 1e-9))
    t, s = 0.0, run.s0.copy()
    rec.sample(t, s, "idle", (0.0, 0.0, 0.0))  # replaced below once the phase is known
    m = run.ideal_measure(s)
    if m is None:
        raise _Stop(0.0, "the initial pose is the goal")
    rec.measurement(t, *m)
    run.check_measures(0.0, *m)
    run.check_visible(0.0, s)
    m_a, m_s = m[0] + m[1], m[0] - m[1]
    phase = run.supervisor.update(0.0, m_a, m_s)
    s = run.start_phase(phase, s, 0.0, run.supervisor.side)
    rec.s[-1], rec.phase[-1] = np.array(s), phase
    rec.u[-1] = run.outputs(phase, True, s, run.pvec)[:3]
    while t < T - 1e-9:
        n = max(1, min(opt.chunk, math.ceil((T - t) / dt - 1e-9)))
        h = min(n * dt, T - t)
        pending: _Stop | None = None
        try:
            out = run.integrate(phase, True, s, run.pvec, h, n, t)
        except _Stop:  # redo step by step, to keep what was good and say where it failed
            cols, sj, tj = [], s, t
            for _ in range(n):
                try:
                    col = run.integrate(phase, True, sj, run.pvec, h / n, 1, tj)
                except _Stop as exc:
                    pending = _locate_failure(run, phase, sj, tj, h / n, exc)
                    break
                cols.append(col)
                sj, tj = col[:, 0], tj + h / n
            out = np.hstack(cols) if cols else np.empty((len(STATE_NAMES), 0))
        t_prev, s_prev = t, s
        for j in range(out.shape[1]):
            tj = t_prev + (j + 1) * h / n
            sj = out[:, j]
            run.check_state(tj, sj)
            m = run.ideal_measure(sj)
            if m is None:
                raise _Stop(tj, "reached the goal exactly")
            run.check_measures(tj, *m)
            run.check_visible(tj, sj)
            m_a, m_s = m[0] + m[1], m[0] - m[1]
            if phase == "translation" and run.supervisor.switch_condition(m_a, m_s):
                base_t = t_prev + j * h / n
                base_s = out[:, j - 1] if j > 0 else s_prev
                t_sw, s_sw = _locate_switch(run, base_t, base_s, h / n)
                m = run.ideal_measure(s_sw)
                phase = run.supervisor.update(t_sw, m[0] + m[1], m[0] - m[1])
                if phase == "translation":  # pragma: no cover - bisection keeps the condition
                    phase = run.c.circular_phase
                s_sw = run.start_phase(phase, s_sw, t_sw, run.supervisor.side)
                rec.sample(t_sw, s_sw, phase, run.outputs(phase, True, s_sw, run.pvec)[:3])
                rec.measurement(t_sw, *m)
                t, s = t_sw, s_sw
                pending = None  # the failure (if any) was after the switch: retry
                break
            rec.sample(tj, sj, phase, run.outputs(phase, True, sj, run.pvec)[:3])
            rec.measurement(tj, *m)
            t, s = tj, sj
            if p.stop_on_converged and run.within_tolerance(sj):
                bar.update(bar.total - bar.n)
                return
        bar.update(min(bar.total, t) - bar.n)
        if pending is not None:
            if pending.state is not None and pending.t > t:
                rec.sample(pending.t, pending.state, phase,
                           run.outputs(phase, True, pending.state, run.pvec)[:3])
                m_fail = run.ideal_measure(pending.state)
                if m_fail is not None:
                    rec.measurement(pending.t, *m_fail)
            raise pending


def _locate_failure(run: _Run, phase: str, s0: np.ndarray, t0: float, dt: float,
                    exc: _Stop) -> _Stop:
    """Bisect a failed step for the last time the integrator still reaches (to dt / 4096)."""
    lo, s_lo = 0.0, None
    hi = 1.0
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        try:
            s_mid = run.integrate(phase, True, s0, run.pvec, mid * dt, 1, t0)[:, 0]
        except _Stop:
            hi = mid
            continue
        lo, s_lo = mid, s_mid
    if s_lo is None:
        return exc
    t_fail = t0 + lo * dt
    hint = ""
    m = run.ideal_measure(s_lo)
    if m is not None and not any(math.isnan(v) for v in m):
        de = [1.0 / v if v != 0 else math.inf for v in m]
        hint = (f"; last reached t = {t_fail:.6g} s with de_a = {de[0]:.3g} px, "
                f"de_d = {de[1]:.3g} px")
        if min(abs(d) for d in de) < 0.05 * run.camera.fu:
            hint += (" (an epipole at the principal point: the other centre is on this "
                     "camera's optical axis, where m_a and m_s are infinite)")
    return _Stop(t_fail, f"the integrator failed at t = {t_fail:.6g} s ({phase} phase){hint}",
                 s_lo)


def _locate_switch(run: _Run, t0: float, s0: np.ndarray, dt: float) -> tuple[float, np.ndarray]:
    """Bisect ``[t0, t0 + dt]`` for the first time the switch condition holds."""
    lo, hi = 0.0, 1.0
    s_hi = run.integrate("translation", True, s0, run.pvec, dt, 1, t0)[:, 0]
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        s_mid = run.integrate("translation", True, s0, run.pvec, mid * dt, 1, t0)[:, 0]
        m = run.ideal_measure(s_mid)
        if m is not None and run.supervisor.switch_condition(m[0] + m[1], m[0] - m[1]):
            hi, s_hi = mid, s_mid
        else:
            lo = mid
        if (hi - lo) * dt < 1e-9:
            break
    return t0 + hi * dt, s_hi


def _sampled_loop(run: _Run, model: MeasurementModel, bar) -> None:
    """Measurements at the frames, commands held (zero-order hold), optional latency."""
    p, rec, opt = run.p, run.rec, run.options
    T, L = p.duration_s, p.latency_s
    period = 1.0 / p.frame_rate_hz
    n_frames = int(math.floor(T / period + 1e-9)) + 1
    # events: (time, order, kind, frame index); a frame's command is applied L later
    events = []
    for k in range(n_frames):
        tk = k * period
        events.append((tk, 1, "frame", k))
        if tk + L <= T + 1e-12:
            events.append((tk + L, 2, "apply", k))
    events.append((T, 3, "end", -1))
    events.sort()
    s = run.s0.copy()
    active = ("idle", 0.0, 0.0)  # (phase, rho_a, rho_d) of the command in force
    commands: dict[int, tuple[str, float, float] | None] = {}
    last_good = None
    failures = 0
    phase_now = "idle"
    t = 0.0
    rec.sample(0.0, s, "idle", (0.0, 0.0, 0.0))
    for te, _, kind, k in events:
        if te > t + 1e-12:  # integrate [t, te] under the active command
            phase_now = active[0]
            pv = run.pvec.copy()
            pv[_P["rho_a"]], pv[_P["rho_d"]] = active[1], active[2]
            if phase_now == "idle":
                for j in range(1, opt.substeps + 1):
                    rec.sample(t + (te - t) * j / opt.substeps, s, "idle", (0.0, 0.0, 0.0))
            else:
                out = run.integrate(phase_now, False, s, pv, te - t, opt.substeps, t)
                for j in range(opt.substeps):
                    tj = t + (te - t) * (j + 1) / opt.substeps
                    run.check_state(tj, out[:, j])
                    rec.sample(tj, out[:, j], phase_now, run.outputs(phase_now, False,
                                                                      out[:, j], pv)[:3])
                s = out[:, -1]
            t = te
            bar.update(min(bar.total, round(t, 6)) - bar.n)
        if kind == "end":
            break
        if kind == "frame":
            pose = PlanarPose(*s[:3])
            try:
                meas = model.measure(pose)
            except EpioptError as exc:  # a model that raises is treated as a failed frame
                meas = Measurement.failure(f"{type(exc).__name__}: {exc}")
            rec.measurement(t, meas.rho_a, meas.rho_d)
            frame = {"k": k, "t": float(t), "pose": [float(s[0]), float(s[1]),
                                                     math.degrees(float(s[2]))],
                     "rho_a": json_float(meas.rho_a), "rho_d": json_float(meas.rho_d),
                     "success": bool(meas.success), "reason": meas.reason,
                     "time_s": float(meas.time_s)}
            ok = meas.success and not (math.isnan(meas.rho_a) or math.isnan(meas.rho_d))
            if ok:
                try:
                    run.check_measures(t, meas.rho_a, meas.rho_d)
                except _Stop:
                    rec.frames.append(frame | {"phase": run.supervisor.phase})
                    raise
                failures = 0
                new_phase = run.supervisor.update(t, meas.m_a, meas.m_s)
                command = (new_phase, meas.rho_a, meas.rho_d)
                last_good = command
            else:
                failures += 1
                reason = meas.reason or "measurement failed"
                rec.event(t, "frame_failed", f"frame {k}: {reason}")
                if failures >= p.max_failed_frames:
                    rec.frames.append(frame | {"phase": run.supervisor.phase})
                    raise _Stop(t, f"{failures} consecutive failed frames (last at t = "
                                f"{t:.4g} s: {reason})")
                if p.on_failure == "hold":
                    command = last_good if last_good is not None else ("idle", 0.0, 0.0)
                else:
                    command = ("idle", 0.0, 0.0)
            frame["phase"] = command[0]
            rec.frames.append(frame)
            commands[k] = command
            if L == 0.0:
                kind = "apply"
        if kind == "apply":
            command = commands.pop(k, None)
            if command is None:
                continue
            new_phase = command[0]
            if new_phase in ("circular", "circular_unknown") and run.phase_switch is None:
                s = run.start_phase(new_phase, s, t, run.supervisor.side)
            elif new_phase == "translation":
                run.pvec[_P["side"]] = run.supervisor.side
            active = command
            if rec.t and rec.t[-1] == t and rec.phase[-1] == "idle":
                rec.phase[-1] = active[0]  # the sample at this instant starts the command
            if p.stop_on_converged and run.within_tolerance(s):
                return


def _as_scenario(obj) -> Scenario:
    if isinstance(obj, Scenario):
        return obj
    if isinstance(obj, ServoParams):
        return Scenario(params=obj, camera=NORMALISED_CAMERA)
    if isinstance(obj, (str, Path)):
        return load_scenario(obj)
    if isinstance(obj, dict):
        from .scenario import scenario_from_dict

        return scenario_from_dict(obj if "servo" in obj else {"servo": obj})
    raise ScenarioError(f"simulate needs a Scenario, ServoParams, a file or a dict, "
                        f"got {type(obj).__name__}")


def simulate(scenario_or_params, measurement: str | MeasurementModel | None = None, *,
             quiet: bool = True, options: IntegratorOptions | None = None,
             **overrides) -> ServoResult:
    """Run one closed-loop servoing scenario.

    Parameters
    ----------
    scenario_or_params : Scenario, ServoParams, str, Path or dict
        The run: a scenario, bare parameters (normalised camera ``K = I``, no scene),
        a scenario file or shipped scenario name, or a ``[servo]``-like dict.
    measurement : str or MeasurementModel, optional
        Overrides the scenario's measurement: a name (``"ideal"``: continuous loop;
        ``"ideal-sampled"``, ``"contours"``, ``"image"``: sampled loop) or any object
        with ``measure(pose) -> Measurement`` (sampled loop).
    quiet : bool
        No progress bar when True (default).
    options : IntegratorOptions, optional
    **overrides
        Servo or control parameters to change (``duration_s=30``, ``lambda_a=1.0``).

    Returns
    -------
    ServoResult
        Never raises for what happens during the run (see the module docstring for
        the rules); raises :class:`~epiopt.errors.ScenarioError` for malformed input.
    """
    scenario = _as_scenario(scenario_or_params)
    if overrides:
        try:
            scenario = scenario.replace(**overrides)
        except TypeError as exc:
            raise ScenarioError(f"unknown parameter in {sorted(overrides)}: {exc}") from None
    model = None
    if isinstance(measurement, str):
        scenario = scenario.replace(measurement=measurement)
    elif measurement is not None:
        if not isinstance(measurement, MeasurementModel):
            raise ScenarioError("measurement must be a name or have measure(pose)")
        model = measurement
    p = scenario.params
    sampled = model is not None or p.sampled
    if sampled and model is None:
        model = make_measurement(p.measurement, scenario)
    run = _Run(scenario, options or IntegratorOptions(), sampled)
    from tqdm.auto import tqdm

    t0 = time.perf_counter()
    stop: _Stop | None = None
    with tqdm(total=p.duration_s, disable=quiet, unit="s", leave=False,
              desc=scenario.name or "simulate", bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} s"
              ) as bar:
        try:
            if sampled:
                _sampled_loop(run, model, bar)
            else:
                _continuous_loop(run, bar)
        except _Stop as exc:
            stop = exc
            run.rec.event(exc.t, "stop", exc.message)
    return _finish(run, stop, "sampled" if sampled else "continuous",
                   getattr(model, "name", p.measurement if not sampled else "custom"),
                   time.perf_counter() - t0)


def _finish(run: _Run, stop: _Stop | None, loop: str, measurement: str,
            wall: float) -> ServoResult:
    rec, p = run.rec, run.p
    times = np.array(rec.t)
    S = np.array(rec.s).reshape(-1, len(STATE_NAMES))
    poses = S[:, :3]
    d = p.desired
    desired = np.array([d.x, d.y, d.alpha])
    pos_err = np.hypot(poses[:, 0] - d.x, poses[:, 1] - d.y)
    head_err = np.degrees(np.abs(np.angle(np.exp(1j * (poses[:, 2] - d.alpha)))))
    within = (pos_err <= p.tol_position_m) & (head_err <= p.tol_heading_deg)
    at_goal_exactly = stop is not None and stop.message in (
        "the initial pose is the goal", "reached the goal exactly")
    converged = bool(within[-1]) or at_goal_exactly
    t_conv = None
    if converged:
        outside = np.nonzero(~within)[0]
        t_conv = float(times[0]) if outside.size == 0 else (
            float(times[outside[-1] + 1]) if outside[-1] + 1 < len(times) else float(times[-1]))
    success = stop is None or at_goal_exactly
    tol = {"position_m": p.tol_position_m, "heading_deg": p.tol_heading_deg}
    final = f"final error {pos_err[-1]:.3g} m, {head_err[-1]:.3g} deg"
    if stop is not None and not at_goal_exactly:
        reason = f"stopped at t = {stop.t:.4g} s: {stop.message}; {final}"
    elif at_goal_exactly:
        reason = f"converged: {stop.message} (t = {stop.t:.4g} s); {final}"
    elif converged:
        reason = (f"converged: within {p.tol_position_m:g} m and {p.tol_heading_deg:g} deg "
                  f"from t = {t_conv:.4g} s; {final}")
    else:
        reason = f"not converged within the duration ({p.duration_s:g} s): {final}"
        u = np.array(rec.u[-1]) if rec.u else np.zeros(3)
        if np.all(np.abs(u) < 1e-9) and rec.m and all(math.isfinite(v) for v in rec.m[-1]):
            ra, rd = rec.m[-1]
            scale = max(abs(ra), abs(rd), 1e-300)
            same_heading = head_err[-1] <= p.tol_heading_deg
            if abs(ra - rd) <= 1e-9 * scale and abs(ra + rd) > 1e-9 * scale and same_heading:
                reason += ("; the robot has stopped with the goal's heading but not its "
                           "position (m_s = 0, m_a != 0: a pure translation is left, whose "
                           "sign the epipoles cannot tell; the radius law is frozen)")
            elif abs(ra - rd) <= 1e-9 * scale and abs(ra + rd) > 1e-9 * scale:
                reason += ("; the robot has stopped where the measured m_s is 0 but the "
                           "heading is not the goal's (a wrong measurement or a camera "
                           "facing away)")
            else:
                reason += ("; the robot has stopped away from the goal (a spurious "
                           "equilibrium with m_a = m_s = 0, or a held zero command)")
    controls = np.array(rec.u).reshape(-1, 3)
    m = np.array(rec.m, dtype=float).reshape(-1, 2)
    return ServoResult(
        times=times, poses=poses, phases=list(rec.phase), controls=controls,
        states=S[:, 3:], measurement_times=np.array(rec.mt), measurements=m,
        frames=rec.frames, events=rec.events, loop=loop, success=success,
        converged=converged, reason=reason,
        stop_time_s=None if stop is None else float(stop.t),
        time_to_converge_s=t_conv, phase_switch_s=run.phase_switch,
        position_error_m=float(pos_err[-1]), orientation_error_deg=float(head_err[-1]),
        desired=desired, tolerances=tol, name=run.scenario.name, measurement=measurement,
        wall_time_s=wall)


# ---------------------------------------------------------------- drawing (separate from compute)

_PHASE_COLOURS = {"idle": "0.6", "translation": "#0072B2", "circular": "#D55E00",
                  "circular_unknown": "#009E73"}


def _footprints(scene):
    """``(xy (n, 2) polygon)`` of each object's outline seen from above (world metres)."""
    out = []
    if scene is None:
        return out
    t = np.linspace(0.0, 2.0 * math.pi, 73)
    for obj in scene.objects:
        # outline from above: the 2x2 block of the shape matrix A (x^T A^-1 x = 1)
        L = np.linalg.cholesky(np.asarray(obj.shape_matrix())[:2, :2])
        pts = np.asarray(obj.center)[:2, None] + L @ np.vstack([np.cos(t), np.sin(t)])
        out.append((pts.T, getattr(obj, "name", "") or type(obj).__name__.lower()))
    return out


def _arrow(ax, x, y, a, length, **kw):
    ax.annotate("", xy=(x + length * math.cos(a), y + length * math.sin(a)), xytext=(x, y),
                arrowprops={"arrowstyle": "->", **kw})


def plot_trajectory(result: ServoResult, ax=None, *, scene=None, arrows: int = 30,
                    title: str | None = None):
    """Draw a run seen from above: the path by phase, the camera heading at the frames.

    Parameters
    ----------
    result : ServoResult
    ax : matplotlib Axes, optional (a new figure when None)
    scene : epiopt.scene.Scene, optional; its objects are drawn as outlines.
    arrows : int
        At most this many heading arrows (at the camera frames of the sampled loop, at
        evenly spaced samples of the continuous loop).
    title : str, optional

    Returns
    -------
    matplotlib Axes
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 5.5), constrained_layout=True)
    P = result.poses
    span = max(np.ptp(P[:, 0]), np.ptp(P[:, 1]), abs(result.desired[0] - P[0, 0]),
               abs(result.desired[1] - P[0, 1]), 0.2)
    L = 0.08 * span
    phases = np.array(result.phases)
    start = 0
    seen = set()
    for i in range(1, len(phases) + 1):
        if i == len(phases) or phases[i] != phases[start]:
            ph = phases[start]
            seg = P[max(0, start - 1):i]
            ax.plot(seg[:, 0], seg[:, 1], color=_PHASE_COLOURS.get(ph, "k"), lw=1.6,
                    label=None if ph in seen else ph.replace("_", " "))
            seen.add(ph)
            start = i
    if result.loop == "sampled" and result.frames:
        idx = [np.searchsorted(result.times, f["t"]) for f in result.frames]
    else:
        idx = list(range(len(result.times)))
    idx = sorted(set(idx))
    if len(idx) > arrows:
        idx = [idx[int(k)] for k in np.linspace(0, len(idx) - 1, arrows)]
    for i in idx:
        i = min(i, len(P) - 1)
        _arrow(ax, P[i, 0], P[i, 1], P[i, 2], L, color="0.35", lw=0.8)
    for xy, name in _footprints(scene):
        ax.fill(xy[:, 0], xy[:, 1], color="0.85", ec="0.5", lw=0.8)
        ax.annotate(name, xy.mean(axis=0), ha="center", va="center", fontsize=7)
    ax.plot(P[0, 0], P[0, 1], "ko", ms=5, label="start")
    _arrow(ax, P[0, 0], P[0, 1], P[0, 2], 2 * L, color="k", lw=1.4)
    d = result.desired
    ax.plot(d[0], d[1], "o", color="#CC79A7", ms=6, label="goal")
    _arrow(ax, d[0], d[1], d[2], 2 * L, color="#CC79A7", lw=1.4)
    ax.plot(P[-1, 0], P[-1, 1], "x", color="k", ms=6, label="end")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Y (m)")
    ax.legend(loc="best", fontsize=8)
    status = "converged" if result.converged else ("stopped" if not result.success
                                                   else "not converged")
    ax.set_title(title or f"{result.name or 'run'} ({result.measurement}, {status})",
                 fontsize=10)
    return ax


def _draw_view(ax, camera: Camera, scene, pose: PlanarPose, rho: float, title: str):
    """One camera view: the exact apparent contours, the horizon and the epipole."""
    ax.clear()
    W, H = camera.width, camera.height
    ax.set_xlim(-0.5, W - 0.5)
    ax.set_ylim(H - 0.5, -0.5)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(title, fontsize=8)
    ax.axhline(camera.v0, color="0.7", lw=0.6)
    if scene is not None:
        try:
            conics = scene.apparent_contours(pose)
        except SceneError:
            conics = []
        for c in conics:
            pts = c.sample(120)
            ax.fill(pts[:, 0], pts[:, 1], color="0.3")
    if math.isfinite(rho) and rho != 0.0:
        u = camera.u0 + 1.0 / rho
        if -0.5 <= u <= W - 0.5:
            ax.plot(u, camera.v0, "o", color="#D55E00", ms=5)
        else:
            edge = W - 3 if u > W else 2
            ax.annotate("", xy=(edge, camera.v0), xytext=(W / 2 + (edge - W / 2) * 0.8,
                                                         camera.v0),
                        arrowprops={"arrowstyle": "->", "color": "#D55E00"})
    ax.text(2, H - 4, "e at infinity" if rho == 0 else f"1/de = {rho:.3g} /px",
            fontsize=7, color="#D55E00")


def animate_result(result: ServoResult, path, *, scenario: Scenario | None = None,
                   fps: int = 8, max_frames: int = 120, dpi: int = 80) -> Path:
    """Write an animated GIF of a run: the robot from above and both camera views.

    The views are drawn from the exact apparent contours of the scenario's scene
    (conics), with the horizon and the epipole (an arrow when it is outside the
    image); without a scene only the horizon and the epipoles are drawn.

    Parameters
    ----------
    result : ServoResult
    path : str or Path, the ``.gif`` to write (matplotlib's Pillow writer).
    scenario : Scenario, optional; camera and scene of the views.
    fps, max_frames, dpi : animation settings.
    """
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    camera = scenario.camera if scenario is not None else NORMALISED_CAMERA
    scene = scenario.scene if scenario is not None else None
    desired = PlanarPose(*result.desired)
    idx = np.unique(np.linspace(0, len(result.times) - 1,
                                min(max_frames, len(result.times))).astype(int))
    fig = plt.figure(figsize=(9, 4.6), dpi=dpi)
    gs = fig.add_gridspec(2, 2, width_ratios=[1.3, 1])
    ax_top = fig.add_subplot(gs[:, 0])
    ax_a = fig.add_subplot(gs[0, 1])
    ax_d = fig.add_subplot(gs[1, 1])
    plot_trajectory(result, ax_top, scene=scene, arrows=0)
    (robot,) = ax_top.plot([], [], "s", color="k", ms=7)
    heading = ax_top.annotate("", xy=(0, 0), xytext=(0, 0),
                              arrowprops={"arrowstyle": "->", "color": "k", "lw": 1.6})
    clock = ax_top.text(0.02, 0.02, "", transform=ax_top.transAxes, fontsize=8)
    P = result.poses
    L = 0.15 * max(np.ptp(P[:, 0]), np.ptp(P[:, 1]), 0.2)

    def rho_pair(pose):
        try:
            return geo.inverse_displacements(camera, pose, desired)
        except DegenerateGeometryError:
            return (0.0, 0.0)

    def update(k):
        i = idx[k]
        x, y, a = P[i]
        robot.set_data([x], [y])
        heading.xy = (x + L * math.cos(a), y + L * math.sin(a))
        heading.set_position((x, y))
        clock.set_text(f"t = {result.times[i]:.1f} s  ({result.phases[i].replace('_', ' ')})")
        pose = PlanarPose(x, y, a)
        ra, rd = rho_pair(pose)
        _draw_view(ax_a, camera, scene, pose, ra, "actual view")
        _draw_view(ax_d, camera, scene, desired, rd, "desired view")
        return (robot, heading, clock)

    anim = FuncAnimation(fig, update, frames=len(idx), blit=False)
    path = Path(path)
    anim.save(str(path), writer=PillowWriter(fps=fps))
    plt.close(fig)
    return path
