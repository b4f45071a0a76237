r"""Typed records of a closed-loop run: why it ended, its camera frames, its result.

:class:`StopKind`
    How a run ended: normally (the duration reached, converged, the goal itself) or by
    one of the stop rules of :mod:`epiopt.simulation`. Callers branch on it, never on
    the human-readable :attr:`ServoResult.reason`.
:class:`Frame`
    One camera frame of the sampled loop: the true pose (radians), the measurement,
    the exact epipoles at that pose, and what the loop did with it.
:class:`ServoResult`
    Everything a run recorded, with :meth:`ServoResult.to_dict` for JSON (strict: NaN
    and infinities become ``null``; angles in degrees where the keys say ``_deg``).
:class:`FrameErrors`
    The errors of a run's per-frame estimates against the exact epipoles its frames
    carry: epipole directions and the measures ``m_s``, ``m_a``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from .geometry import PlanarPose, epipole_direction_deg
from .jsonio import json_float, to_jsonable

__all__ = ["Frame", "FrameErrors", "ServoResult", "StopKind"]


class StopKind(str, Enum):
    """How a closed-loop run ended (:attr:`ServoResult.stop_kind`).

    Normal ends (:attr:`ended_normally`; ``ServoResult.success`` is True):

    * ``COMPLETED``: the duration was reached (converged or not, see
      ``ServoResult.converged``);
    * ``STALLED``: the duration was reached, not converged, with the robot at rest away
      from the goal (zero command, finite measurement; the reason says which case);
    * ``CONVERGED``: within the tolerances with ``stop_on_converged``;
    * ``GOAL_AT_START``: continuous loop, the initial pose is the goal;
    * ``GOAL_REACHED``: continuous loop, the path reached the goal pose exactly (no
      epipoles there).

    Stop rules (``success`` False):

    * ``ALIGNED``: both epipoles at the principal point (Section 5, m_a infinite);
    * ``EPIPOLE_AT_PRINCIPAL_POINT``: one epipole at the principal point (the other
      centre on the optical axis; m_a, m_s infinite), measured or found where the
      integrator failed;
    * ``NAN_MEASUREMENT``: a measurement that claims success but is NaN;
    * ``NOT_VISIBLE``: the objects left the view (continuous loop at once; sampled loop
      after ``max_failed_frames`` consecutive frames, the last failing for it);
    * ``FAILED_FRAMES``: ``max_failed_frames`` consecutive failed frames (other causes);
    * ``DIVERGED``: farther than ``max_distance_m`` from the goal;
    * ``NON_FINITE``: the state became NaN or infinite;
    * ``INTEGRATOR_FAILED``: CVODES failed (no epipole at the principal point found);
    * ``AMBIGUOUS``: the first frame's candidates could not be told apart, not even by the
      probing motion (sampled loop with tracking).
    """

    COMPLETED = "completed"
    STALLED = "stalled"
    CONVERGED = "converged"
    GOAL_AT_START = "goal_at_start"
    GOAL_REACHED = "goal_reached"
    ALIGNED = "aligned"
    EPIPOLE_AT_PRINCIPAL_POINT = "epipole_at_principal_point"
    NAN_MEASUREMENT = "nan_measurement"
    NOT_VISIBLE = "not_visible"
    FAILED_FRAMES = "failed_frames"
    DIVERGED = "diverged"
    NON_FINITE = "non_finite"
    INTEGRATOR_FAILED = "integrator_failed"
    AMBIGUOUS = "ambiguous"

    @property
    def ended_normally(self) -> bool:
        """True for the normal ends, False for the stop rules."""
        return self in _NORMAL_ENDS

    @property
    def at_goal(self) -> bool:
        """The run ended at the goal pose itself (continuous loop)."""
        return self in (StopKind.GOAL_AT_START, StopKind.GOAL_REACHED)


_NORMAL_ENDS = frozenset({StopKind.COMPLETED, StopKind.STALLED, StopKind.CONVERGED,
                          StopKind.GOAL_AT_START, StopKind.GOAL_REACHED})


@dataclass(frozen=True)
class Frame:
    """One camera frame of the sampled loop.

    Attributes
    ----------
    index : int
        Frame number, from 0 at ``t = 0``.
    t : float
        Time of the frame, seconds.
    pose : PlanarPose
        The robot's true pose at the frame (metres, radians; world frame).
    rho_a, rho_d : float
        The measurement, 1/pixel (NaN when it failed).
    success : bool
        The measurement model's verdict.
    reason : str
        Why the measurement failed (empty on success).
    phase : str
        The phase of the command decided at this frame (``"idle"``, ``"translation"``,
        ``"circular"``, ``"circular_unknown"``).
    used : bool
        The measurement drove the command (False for a failed frame, whose command is
        the held or the zero one, and for a frame that stopped the run).
    rho_exact : (float, float)
        The exact ``(rho_a, rho_d)`` at ``pose`` (:func:`epiopt.geometry.inverse_displacements`;
        infinite for an epipole at the principal point, NaN at the goal's position,
        where there is no baseline).
    measure_time_s : float
        Computation time of the measurement, seconds.
    std_deg : (float, float)
        The estimate's first-order standard deviation of the baseline direction in each
        view, degrees (NaN for the ideal measurements, which have none, and for a failed
        frame).
    ambiguous : bool
        The estimate had several candidates.
    track : str
        What the loop's track made of the frame (:class:`epiopt.tracking.Decision`
        ``status``: ``"tracked"``, ``"gated"``, ...); empty without tracking.
    chi2 : float
        The chosen candidate's innovation against the track's prediction (2 dof; NaN
        when not tested).
    frame_time_s : float
        Wall time of the vision pipeline on this frame, seconds: extraction, fit,
        estimate and the control's decision (the rendering and the simulator's visibility
        check, or the exact contours' sampling, which stand in for the camera, excluded);
        for the ideal measurements their computation and the decision.
    """

    index: int
    t: float
    pose: PlanarPose
    rho_a: float
    rho_d: float
    success: bool
    reason: str
    phase: str
    used: bool
    rho_exact: tuple[float, float]
    measure_time_s: float = 0.0
    std_deg: tuple[float, float] = (math.nan, math.nan)
    ambiguous: bool = False
    track: str = ""
    chi2: float = math.nan
    frame_time_s: float = math.nan
    mpc_status: str = ""
    mpc_time_s: float = math.nan
    mpc_iterations: int = 0
    mpc_slack: float = math.nan
    border_px: float = math.nan

    @property
    def rho(self) -> tuple[float, float]:
        """The measured ``(rho_a, rho_d)``, 1/pixel."""
        return (self.rho_a, self.rho_d)

    def to_dict(self) -> dict:
        """JSON-ready (strict): the pose as ``pose_deg = [x m, y m, alpha deg]``."""
        p = self.pose
        out = {
            "index": self.index, "t": self.t,
            "pose_deg": [float(p.x), float(p.y), math.degrees(float(p.alpha))],
            "rho_a": self.rho_a, "rho_d": self.rho_d, "success": self.success,
            "reason": self.reason, "phase": self.phase, "used": self.used,
            "rho_exact": list(self.rho_exact), "measure_time_s": self.measure_time_s,
            "std_deg": list(self.std_deg), "ambiguous": self.ambiguous,
            "track": self.track, "chi2": self.chi2, "frame_time_s": self.frame_time_s}
        if self.mpc_status:  # the MPC's keys only in its runs (the paper loop's unchanged)
            out.update(mpc_status=self.mpc_status, mpc_time_s=self.mpc_time_s,
                       mpc_iterations=self.mpc_iterations, mpc_slack=self.mpc_slack,
                       border_px=self.border_px)
        return to_jsonable(out)


@dataclass
class ServoResult:
    """The outcome of one closed-loop run.

    Attributes
    ----------
    times : ndarray, shape (N,)
        Times of the recorded samples, seconds.
    poses : ndarray, shape (N, 3)
        ``[x m, y m, alpha rad]`` at the samples (world frame).
    phases : list of str
        The phase at each sample.
    controls : ndarray, shape (N, 3)
        Commanded robot velocity ``[u_x m/s, u_y m/s, omega rad/s]``.
    states : ndarray, shape (N, 3)
        Controller states ``[r_hat m, psi rad, integral]``.
    measurement_times : ndarray, shape (M,)
        Times of the measurements, seconds.
    measurements : ndarray, shape (M, 2)
        ``[rho_a, rho_d]`` in 1/pixel as the controller saw them (continuous loop: at
        the samples; sampled loop: at the frames, NaN for a failed frame).
    frames : list of Frame
        One per camera frame of the sampled loop (empty for the continuous loop).
    events : list of dict
        ``{"t": s, "kind": str, "message": str}``.
    loop : {"continuous", "sampled"}
    success : bool
        The run ended normally (``stop_kind.ended_normally``).
    converged : bool
        The final pose is within the tolerances.
    reason : str
        How the run ended (human text; branch on ``stop_kind``).
    stop_kind : StopKind
        How the run ended.
    stop_time_s : float or None
        When a stop rule fired, seconds.
    time_to_converge_s : float or None
        First time after which the error stays within the tolerances, seconds.
    phase_switch_s : float or None
        When the circular phase started, seconds.
    position_error_m, orientation_error_deg : float
        Final errors, metres and degrees.
    desired : ndarray, shape (3,)
        The goal ``[x m, y m, alpha rad]``.
    tolerances : dict
        The convergence tolerances of the run.
    name : str
        Scenario name.
    measurement : str
        The measurement model's name.
    wall_time_s : float
        Computation time of the run, seconds.
    tracked_goal : dict or None
        The track's last estimate of the goal in the odometry frame
        (:meth:`epiopt.tracking.TrackedGoal.to_dict`: ``goal = [X m, Y m, A deg]``, its
        standard deviations, frames used); None without tracking.
    horizon : dict or None
        ``horizon = "estimate"``: the horizon row estimated before the loop
        (:meth:`epiopt.estimation.horizon.PrincipalEstimate.to_dict`); None otherwise.
    column : dict or None
        ``principal_column = "estimate"``: the principal column estimated before the
        loop, the same way; None otherwise.
    """

    times: np.ndarray
    poses: np.ndarray
    phases: list
    controls: np.ndarray
    states: np.ndarray
    measurement_times: np.ndarray
    measurements: np.ndarray
    frames: list[Frame]
    events: list
    loop: str
    success: bool
    converged: bool
    reason: str
    stop_kind: StopKind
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
    tracked_goal: dict | None = None
    horizon: dict | None = None
    column: dict | None = None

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
        """A JSON-ready summary (``trajectory=True`` adds the sampled arrays and the frames)."""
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
            "failed_frames": sum(1 for f in self.frames if not f.success),
            "reason": self.reason,
            "stop_kind": self.stop_kind.value,
            "events": self.events,
            "tolerances": self.tolerances,
            "duration_s": float(self.times[-1]) if len(self.times) else 0.0,
            "wall_time_s": self.wall_time_s,
            "tracked_goal": self.tracked_goal,
        }
        if self.horizon is not None:  # horizon = "estimate" only
            d["horizon"] = self.horizon
        if self.column is not None:  # principal_column = "estimate" only
            d["principal_column"] = self.column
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
            d["frame_log"] = [f.to_dict() for f in self.frames]
        return d


@dataclass(frozen=True)
class FrameErrors:
    """The errors of a run's per-frame estimates against the exact epipoles.

    Made from the run's :class:`Frame` records (:meth:`from_frames`), which carry the
    exact pair of :func:`epiopt.geometry.inverse_displacements` at each frame pose.

    Attributes
    ----------
    t : (n,) float
        Frame times, seconds.
    rho_exact, rho_estimated : (n, 2) float
        Exact and measured ``(rho_a, rho_d)``, 1/pixel (NaN for a failed frame).
    direction_error_deg : (n, 2) float
        Estimated minus exact epipole direction per view
        (:func:`epiopt.geometry.epipole_direction_deg`), degrees.
    m_s_error_deg, m_a_error_deg : (n,) float
        ``fu`` times the errors of ``m_s = rho_a - rho_d`` and ``m_a = rho_a + rho_d``, in
        degrees (near the goal ``fu m_s`` is the heading error in radians: this is the
        heading equivalent of the error the angular laws see).
    """

    t: np.ndarray
    rho_exact: np.ndarray
    rho_estimated: np.ndarray
    direction_error_deg: np.ndarray
    m_s_error_deg: np.ndarray
    m_a_error_deg: np.ndarray

    @classmethod
    def from_frames(cls, frames, fu: float) -> FrameErrors:
        """The errors of ``frames`` (a run's :class:`Frame` list) for focal ``fu`` (pixels)."""
        exact = np.array([f.rho_exact for f in frames], dtype=float).reshape(-1, 2)
        est = np.array([f.rho for f in frames], dtype=float).reshape(-1, 2)
        err = epipole_direction_deg(est, fu) - epipole_direction_deg(exact, fu)
        ms = np.degrees(fu * ((est[:, 0] - est[:, 1]) - (exact[:, 0] - exact[:, 1])))
        ma = np.degrees(fu * ((est[:, 0] + est[:, 1]) - (exact[:, 0] + exact[:, 1])))
        return cls(np.array([f.t for f in frames], dtype=float), exact, est, err, ms, ma)

    def to_dict(self, measures: bool = True) -> dict:
        """Lists of the attributes (non-finite floats kept); ``measures=False`` leaves out
        ``m_s_error_deg`` and ``m_a_error_deg``."""
        out = {"t": self.t.tolist(), "rho_exact": self.rho_exact.tolist(),
               "rho_estimated": self.rho_estimated.tolist(),
               "direction_error_deg": self.direction_error_deg.tolist()}
        if measures:
            out.update(m_s_error_deg=self.m_s_error_deg.tolist(),
                       m_a_error_deg=self.m_a_error_deg.tolist())
        return out
