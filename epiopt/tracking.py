r"""Tracking the goal from the epipoles and the robot's own motion.

The sampled loop knows the velocities it commands, hence (for a robot that does what it
is told) its own pose in the odometry frame, ``P_k = (x_k, y_k, alpha_k)`` at frame
``k``. The goal, the pose where the desired image was taken, is one fixed unknown pose
``g = (X, Y, A)`` in that frame. Each frame's epipoles are two measured line directions:

* the actual epipole: the line from ``P_k`` to the goal's centre, in the actual camera
  frame, at the angle ``beta_a = atan(fu rho_a)`` from image right
  (:func:`epiopt.geometry.baseline_angle`);
* the desired epipole: the line from the goal to ``P_k``, in the desired camera frame,
  ``beta_d = atan(fu rho_d)``.

Both are lines, not rays (an unoriented epipole does not say in front or behind), and
both are independent of scale: one frame fixes the relative rotation (up to the half
turn, which no epipole can tell: the goal's heading is taken within 90 degrees of the
robot's when the track starts, the two views seeing the same objects) and the baseline
direction, not its length. The motion between frames gives the length (parallax:
bearing-only triangulation), so after the robot has moved across the baseline the goal
is fixed in the odometry frame.

:class:`GoalTracker` estimates ``g`` by weighted least squares over the frames it was
given (Gauss-Newton with scipy's ``least_squares``, warm-started from the last
estimate, both signs of the baseline tried while the length is loosely known), with a
weak prior on the length (``prior_distance_m``, in log scale) that only matters before
there is parallax. The residuals are the angles between measured and predicted lines
(each divided by its standard deviation: the estimator's ``std_deg``, floored). The
covariance of ``g`` is the Gauss-Newton one. What the loop uses:

* :meth:`GoalTracker.predict`: the epipoles ``(rho_a, rho_d)`` the tracked goal implies
  at any pose, so that the laws can act between frames on the epipoles predicted from
  the commanded motion (:mod:`epiopt.simulation`, ``tracking = "predict"``);
* :meth:`GoalTracker.innovation`: the chi-square of a measurement against the
  prediction (2 degrees of freedom), to choose among an ambiguous estimate's candidates
  and to reject a frame inconsistent with the track (the innovation gate);
* :meth:`GoalTracker.goal`: the tracked goal and its covariance (an output of a run).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize

from . import tables
from .errors import ScenarioError
from .estimation.uncertainty import chi2_quantile

__all__ = ["Decision", "GoalTracker", "Track", "TrackedGoal", "TrackerOptions", "candidates_of",
           "line_residual", "predicted_angles", "worst_std"]


#: Share of the oriented frames' votes that fixes the half turn of the goal's heading
#: (:meth:`GoalTracker.update`, ``front_d``).
FRONT_VOTE = 0.9


def line_residual(a, b):
    """Signed angle from line ``b`` to line ``a`` (radians), wrapped to [-pi/2, pi/2).

    Lines are directions modulo pi (an epipole gives a line, not a ray). Vectorised.
    """
    return np.mod(np.asarray(a) - np.asarray(b) + 0.5 * math.pi, math.pi) - 0.5 * math.pi


def predicted_angles(goal, poses):
    """Line angles ``(beta_a, beta_d)`` (radians) of the epipoles at ``poses``.

    Parameters
    ----------
    goal : (3,) array
        ``(X, Y, A)``: the goal's position (metres) and heading (radians).
    poses : (n, 3) array
        Robot poses ``(x, y, alpha)``.

    Returns
    -------
    beta_a, beta_d : (n,) arrays
        ``atan2(z, x)`` of the baseline in each camera's frame (image right ``x``,
        optical axis ``z``; :func:`epiopt.geometry.baseline_in_camera`), so that
        ``tan(beta) = fu rho``. NaN where the centres coincide.
    """
    P = np.atleast_2d(np.asarray(poses, dtype=float))
    X, Y, A = (float(v) for v in goal)
    dx, dy = X - P[:, 0], Y - P[:, 1]
    ca, sa = np.cos(P[:, 2]), np.sin(P[:, 2])
    xa, za = dx * sa - dy * ca, dx * ca + dy * sa  # the goal in the actual camera
    cd, sd = math.cos(A), math.sin(A)
    xd, zd = -dx * sd + dy * cd, -dx * cd - dy * sd  # the robot in the desired camera
    with np.errstate(invalid="ignore"):
        ba = np.where((xa == 0) & (za == 0), np.nan, np.arctan2(za, xa))
        bd = np.where((xd == 0) & (zd == 0), np.nan, np.arctan2(zd, xd))
    return ba, bd


def angle_derivatives(goal, poses):
    """Derivatives of :func:`predicted_angles` with respect to ``(X, Y, A)``.

    Returns ``(Ja, Jd)``, each ``(n, 3)``: ``d atan2(z, x) = (x dz - z dx) / (x^2 + z^2)``
    of the baseline in the actual and the desired camera.
    """
    P = np.atleast_2d(np.asarray(poses, dtype=float))
    g = np.asarray(goal, dtype=float)
    dx, dy = g[0] - P[:, 0], g[1] - P[:, 1]
    ca, sa = np.cos(P[:, 2]), np.sin(P[:, 2])
    xa, za = dx * sa - dy * ca, dx * ca + dy * sa
    cd, sd = math.cos(g[2]), math.sin(g[2])
    xd, zd = -dx * sd + dy * cd, -dx * cd - dy * sd
    na = np.maximum(xa * xa + za * za, 1e-300)
    nd = np.maximum(xd * xd + zd * zd, 1e-300)
    Ja = np.stack([(xa * ca - za * sa) / na, (xa * sa + za * ca) / na,
                   np.zeros_like(xa)], axis=1)
    Jd = np.stack([(-xd * cd + zd * sd) / nd, (-xd * sd - zd * cd) / nd,
                   -(xd * xd + zd * zd) / nd], axis=1)
    return Ja, Jd


def _rho(beta, fu: float) -> float:
    """``rho = tan(beta) / fu`` (1/pixel); infinite at beta = +-90 deg."""
    c = math.cos(beta)
    if abs(c) < 1e-300:
        return math.copysign(math.inf, math.sin(beta))
    return math.tan(beta) / fu


@dataclass(frozen=True)
class TrackerOptions:
    """Settings of :class:`GoalTracker`.

    Attributes
    ----------
    prior_distance_m : float
        Distance to the goal assumed before the motion gives parallax, metres. It sets
        only the scale of the first predictions.
    prior_log_std : float
        Standard deviation of ``log(distance)`` in that prior (1: a factor of e).
    std_floor_deg : float
        Smallest standard deviation of a measured epipole direction, degrees (an exact
        measurement gets this one).
    gate_probability : float
        A measurement whose chi-square against the prediction (2 dof) is above this
        quantile is rejected by the gate.
    window : int
        Frames kept in the least-squares fit (the most recent ones).
    correlation_frames : int
        The errors of consecutive estimates are not independent (the contours change
        little from frame to frame, and so does the estimator's bias): the covariance
        of the fit, which assumes independent frames, is multiplied by
        ``min(frames, correlation_frames)`` and by ``chi2 / dof`` when above 1.
    """

    prior_distance_m: float = tables.param(
        1.0, doc="distance to the goal assumed before there is parallax, m",
        check=tables.real(positive=True))
    prior_log_std: float = tables.param(
        1.0, doc="std of log(distance) in the prior", check=tables.real(positive=True))
    std_floor_deg: float = tables.param(
        0.01, doc="smallest std of a measured epipole direction, deg",
        check=tables.real(positive=True))
    gate_probability: float = tables.param(
        0.9999, doc="gate quantile of the chi-square (2 dof) of a frame's innovation",
        check=tables.real(positive=True, hint=" (a probability in (0, 1))"))
    window: int = tables.param(400, doc="frames kept in the fit", check=tables.integer(2))
    correlation_frames: int = tables.param(
        10, doc="frames over which estimation errors are taken as correlated (the "
        "covariance is inflated by up to this factor)", check=tables.integer(1))

    def __post_init__(self) -> None:
        tables.check_fields(self, ScenarioError)
        if not 0.0 < self.gate_probability < 1.0:
            raise ScenarioError(f"gate_probability must be in (0, 1), got "
                                f"{self.gate_probability}")

    @property
    def gate_chi2(self) -> float:
        """The gate's threshold on the innovation's chi-square (2 dof)."""
        return chi2_quantile(self.gate_probability, 2)


@dataclass
class TrackedGoal:
    """The tracked goal: pose in the odometry frame and its covariance.

    ``goal = (X m, Y m, A rad)``; ``cov`` (3, 3) in those units; ``frames`` used;
    ``distance_std_m``: the standard deviation of the goal's position along the line of
    sight from the last pose (the part parallax must fix).
    """

    goal: np.ndarray
    cov: np.ndarray
    frames: int
    distance_std_m: float

    @property
    def position_std_m(self) -> float:
        """The largest standard deviation of the goal's position, metres."""
        return float(math.sqrt(max(0.0, float(np.linalg.eigvalsh(self.cov[:2, :2])[-1]))))

    def to_dict(self) -> dict:
        X, Y, A = (float(v) for v in self.goal)
        std = np.sqrt(np.clip(np.diag(self.cov), 0.0, None))
        return {"goal": [X, Y, math.degrees(A)],
                "std": [float(std[0]), float(std[1]), math.degrees(float(std[2]))],
                "frames": self.frames, "distance_std_m": float(self.distance_std_m)}


@dataclass
class GoalTracker:
    """Weighted least squares of the goal pose over the frames (module docstring).

    Parameters
    ----------
    fu : float
        The camera's horizontal focal length, pixels (``tan(beta) = fu rho``).
    options : TrackerOptions
    """

    fu: float
    options: TrackerOptions = field(default_factory=TrackerOptions)
    _poses: list = field(default_factory=list, repr=False)
    _beta: list = field(default_factory=list, repr=False)
    _std: list = field(default_factory=list, repr=False)
    _front: list = field(default_factory=list, repr=False)
    _g: np.ndarray | None = field(default=None, repr=False)
    _cov: np.ndarray | None = field(default=None, repr=False)
    _anchor: np.ndarray | None = field(default=None, repr=False)
    _last: tuple | None = field(default=None, repr=False)
    #: The goal located from the objects (:meth:`locate`): ``(pose (3,), whitening (3, 3))``.
    _located: tuple | None = field(default=None, repr=False)
    #: Chi-square of the last fit (the weighted squared residuals and the prior's).
    chi2: float = field(default=math.nan, repr=False)

    # ---------------------------------------------------------------- state
    @property
    def started(self) -> bool:
        return self._g is not None

    @property
    def established(self) -> bool:
        """The motion has fixed the distance to the goal (its std below a quarter of it):
        only then is the prediction good enough to gate on."""
        return self._g is not None and self._distance_std() <= 0.25 * self._distance()

    @property
    def located(self) -> bool:
        """The goal has been located from the objects (:meth:`locate`)."""
        return self._located is not None

    def goal(self) -> TrackedGoal:
        """The current estimate (raises before the first frame)."""
        if self._g is None:
            raise RuntimeError("the tracker has no frame yet")
        return TrackedGoal(self._g.copy(), self._cov.copy(), len(self._poses),
                           self._distance_std())

    def _distance_std(self) -> float:
        if self._g is None or self._last is None:
            return math.inf
        d = self._g[:2] - np.asarray(self._last[:2])
        n = float(np.hypot(*d))
        if n == 0.0:
            return 0.0
        u = d / n
        return float(math.sqrt(max(0.0, u @ self._cov[:2, :2] @ u)))

    def reset(self) -> None:
        """Forget every frame (track lost)."""
        self._poses.clear()
        self._beta.clear()
        self._std.clear()
        self._front.clear()
        self._g = self._cov = self._anchor = self._last = self._located = None

    # ---------------------------------------------------------------- measurements
    def angles(self, rho_a: float, rho_d: float) -> tuple[float, float]:
        """The measured line angles ``atan(fu rho)`` (radians)."""
        return math.atan(self.fu * rho_a), math.atan(self.fu * rho_d)

    def _sigma(self, std_deg) -> tuple[float, float]:
        floor = self.options.std_floor_deg
        out = []
        for v in (std_deg if std_deg is not None else (None, None)):
            v = floor if v is None or not math.isfinite(v) else max(float(v), floor)
            out.append(math.radians(v))
        return out[0], out[1]

    def predict(self, pose) -> tuple[float, float]:
        """The epipoles ``(rho_a, rho_d)`` (1/pixel) the tracked goal implies at ``pose``."""
        ba, bd = predicted_angles(self._g, np.array([pose], dtype=float))
        return _rho(float(ba[0]), self.fu), _rho(float(bd[0]), self.fu)

    def innovation(self, pose, rho_a: float, rho_d: float, std_deg=None) -> float:
        """Chi-square (2 dof) of a measurement at ``pose`` against the prediction."""
        pose = np.asarray(pose, dtype=float)
        beta = np.array(self.angles(rho_a, rho_d))
        pred = np.array(predicted_angles(self._g, pose[None, :])).ravel()
        if not np.all(np.isfinite(pred)):
            return math.inf
        nu = line_residual(beta, pred)
        Ja, Jd = angle_derivatives(self._g, pose[None, :])
        H = np.vstack([Ja, Jd])
        sa, sd = self._sigma(std_deg)
        S = H @ self._cov @ H.T + np.diag([sa * sa, sd * sd])
        try:
            return float(nu @ np.linalg.solve(S, nu))
        except np.linalg.LinAlgError:
            return math.inf

    def gate(self, pose, rho_a: float, rho_d: float, std_deg=None) -> bool:
        """True when the measurement passes the innovation gate."""
        return self.innovation(pose, rho_a, rho_d, std_deg) <= self.options.gate_chi2

    # ---------------------------------------------------------------- the fit
    def update(self, pose, rho_a: float, rho_d: float, std_deg=None,
               front_d: int = 0) -> TrackedGoal:
        """Add a frame (pose in the odometry frame, measured epipoles) and re-fit.

        ``front_d``: +1 or -1 when the frame's estimate is oriented (the robot's centre in
        front of or behind the desired camera, ``Measurement.details["front"][1]``), 0
        when not known; the oriented frames fix the half turn of the goal's heading.
        """
        pose = tuple(float(v) for v in pose)
        beta = self.angles(rho_a, rho_d)
        if not all(math.isfinite(v) for v in beta + pose):
            raise ScenarioError("a tracked frame needs a finite pose and epipoles that are "
                                "numbers")
        self._poses.append(pose)
        self._beta.append(beta)
        self._std.append(self._sigma(std_deg))
        self._front.append(int(front_d) if front_d in (1, -1) else 0)
        if len(self._poses) > self.options.window:
            del self._poses[0], self._beta[0], self._std[0], self._front[0]
        self._last = pose
        if self._g is None:
            self._anchor = np.array(pose)
            starts = [self._initial(pose, beta, s) for s in (1.0, -1.0)]
        else:
            starts = [self._g]
            if self._distance_std() > 0.25 * self._distance():
                starts.append(self._mirrored())
        return self._fit(starts, pose)

    def locate(self, pose, goal, cov) -> TrackedGoal:
        """The goal located from the objects (:func:`epiopt.landmarks.resect` of the
        desired view on the objects located from the robot's frames): a measurement of
        the whole pose ``goal = (X m, Y m, A rad)`` with covariance ``cov`` (3, 3), which
        replaces the previous one (it is recomputed from all the frames each time) and
        fixes the distance and the half turn the epipoles leave open. Starts the track
        when it has no frame yet; ``pose`` is the robot's at that time."""
        goal = np.asarray(goal, dtype=float).reshape(3)
        cov = np.asarray(cov, dtype=float).reshape(3, 3)
        if not (np.all(np.isfinite(goal)) and np.all(np.isfinite(cov))):
            raise ScenarioError("a located goal needs a finite pose and covariance")
        try:
            W = np.linalg.inv(np.linalg.cholesky(0.5 * (cov + cov.T)))
        except np.linalg.LinAlgError:
            raise ScenarioError("a located goal's covariance is not positive definite") \
                from None
        pose = tuple(float(v) for v in pose)
        self._located = (goal.copy(), W)
        self._last = pose
        if self._g is None:
            self._anchor = np.array(pose)
        return self._fit([goal.copy()] if self._g is None else [self._g, goal.copy()], pose)

    def _fit(self, starts, pose) -> TrackedGoal:
        best = None
        for g0 in starts:
            sol = optimize.least_squares(self._residuals, g0, jac=self._jacobian, method="lm",
                                         xtol=1e-13, ftol=1e-13, gtol=1e-13, max_nfev=100)
            if best is None or sol.cost < best.cost - 1e-12:
                best = sol
        self._g = best.x.copy()
        self.chi2 = 2.0 * float(best.cost)
        if self._located is not None:  # the objects fix the heading, half turn included
            self._g[2] = math.remainder(self._g[2], 2.0 * math.pi)
        else:
            # the half turn of the goal's heading is not observable from the epipoles
            # (lines): the oriented frames decide it when they agree (FRONT_VOTE), else
            # keep the heading within 90 deg of the robot's, which the laws bring to the
            # goal's
            self._g[2] = math.remainder(
                pose[2] + math.remainder(self._g[2] - pose[2], math.pi), 2.0 * math.pi)
            if self._front_vote() < 0:
                self._g[2] = math.remainder(self._g[2] + math.pi, 2.0 * math.pi)
        n = len(self._poses)
        J = best.jac
        dof = max(1, len(J) - 3)
        # the frames' errors are correlated (TrackerOptions.correlation_frames): the
        # covariance of independent frames is inflated by up to that many (and by chi2 per
        # dof); a located goal's information is not divided so
        frames = min(max(n, 1), self.options.correlation_frames)
        scale = max(1.0, self.chi2 / dof)
        H = J.T @ J
        if self._located is not None:
            H = H + (frames * scale - 1.0) * (J[-3:].T @ J[-3:])
        try:
            cov = np.linalg.inv(H)
        except np.linalg.LinAlgError:
            cov = np.linalg.pinv(H)
        self._cov = cov * frames * scale
        return self.goal()

    def _distance(self) -> float:
        return float(np.hypot(*(self._g[:2] - np.asarray(self._last[:2]))))

    def _front_vote(self) -> int:
        """+1 when the oriented frames agree with the fitted goal's heading, -1 when they
        agree with its half turn, 0 when they do not decide: the frames whose centre is
        off the goal camera's side by more than a tenth of its distance vote, and one
        side needs FRONT_VOTE of the votes."""
        zc = np.array([math.cos(self._g[2]), math.sin(self._g[2])])
        votes = []
        for p, f in zip(self._poses, self._front, strict=True):
            if f == 0:
                continue
            r = np.asarray(p[:2]) - self._g[:2]
            z = float(r @ zc)
            if abs(z) > 0.1 * float(np.hypot(*r)):
                votes.append(f * (1 if z > 0 else -1))
        if not votes:
            return 0
        agree = sum(v > 0 for v in votes) / len(votes)
        return 1 if agree >= FRONT_VOTE else -1 if 1 - agree >= FRONT_VOTE else 0

    def _initial(self, pose, beta, sign: float, distance: float | None = None) -> np.ndarray:
        """The goal on the measured line at ``distance`` (the prior's by default) on the
        side ``sign`` of the robot, its heading from the desired epipole."""
        x, y, a = pose
        ba, bd = beta
        xc, zc = np.array([math.sin(a), -math.cos(a)]), np.array([math.cos(a), math.sin(a)])
        u = xc * math.cos(ba) + zc * math.sin(ba)
        d = self.options.prior_distance_m if distance is None else distance
        g = np.array([x, y]) + sign * d * u
        phi = math.atan2(-sign * u[1], -sign * u[0])  # from the goal to the robot
        A = phi + 0.5 * math.pi - bd
        # the half turn is not observable: the goal's heading within 90 deg of the robot's
        A = a + math.remainder(A - a, math.pi)
        return np.array([g[0], g[1], A])

    def _mirrored(self) -> np.ndarray:
        """The start on the other side of the last pose (the other sign of the baseline)."""
        p = self._poses[-1]
        ba = self._beta[-1][0]
        u = (np.array([math.sin(p[2]), -math.cos(p[2])]) * math.cos(ba)
             + np.array([math.cos(p[2]), math.sin(p[2])]) * math.sin(ba))
        side = 1.0 if float((self._g[:2] - np.asarray(p[:2])) @ u) >= 0 else -1.0
        return self._initial(p, self._beta[-1], -side, self._distance())

    def _jacobian(self, g: np.ndarray) -> np.ndarray:
        """Derivatives of :meth:`_residuals` with respect to ``(X, Y, A)``."""
        if self._poses:
            std = np.asarray(self._std)
            Ja, Jd = angle_derivatives(g, np.asarray(self._poses))
            Ja, Jd = Ja / std[:, :1], Jd / std[:, 1:]
        else:  # a located goal only
            Ja = Jd = np.zeros((0, 3))
        ex, ey = g[0] - self._anchor[0], g[1] - self._anchor[1]
        d2 = max(ex * ex + ey * ey, 1e-24)
        prior = np.array([[ex / d2, ey / d2, 0.0]]) / self.options.prior_log_std
        rows = [Ja, Jd, prior]
        if self._located is not None:
            rows.append(self._located[1])
        return np.vstack(rows)

    def _residuals(self, g: np.ndarray) -> np.ndarray:
        if self._poses:
            beta = np.asarray(self._beta)
            std = np.asarray(self._std)
            pa, pd = predicted_angles(g, np.asarray(self._poses))
            ra = line_residual(pa, beta[:, 0]) / std[:, 0]
            rd = line_residual(pd, beta[:, 1]) / std[:, 1]
        else:  # a located goal only
            ra = rd = np.zeros(0)
        d = math.hypot(g[0] - self._anchor[0], g[1] - self._anchor[1])
        prior = (math.log(max(d, 1e-12)) - math.log(self.options.prior_distance_m)) \
            / self.options.prior_log_std
        parts = [ra, rd, [prior]]
        if self._located is not None:
            m, W = self._located
            e = np.array([g[0] - m[0], g[1] - m[1], math.remainder(g[2] - m[2], 2 * math.pi)])
            parts.append(W @ e)
        out = np.concatenate(parts)
        return np.nan_to_num(out, nan=1e6)


# ---------------------------------------------------------------- the loop's track

def candidates_of(measurement) -> list[tuple[float, float, tuple]]:
    """``(rho_a, rho_d, std_deg)`` of each candidate a measurement offers.

    An estimate that could not decide between minima lists them in
    ``details["candidates"]`` (:class:`epiopt.measurement.ContourMeasurement`); any other
    measurement offers itself.
    """
    listed = measurement.details.get("candidates") if measurement.details else None
    if listed:
        return [(float(c[0]), float(c[1]), (c[2], c[3]) if len(c) >= 4 else (None, None))
                for c in listed]
    std = measurement.details.get("std_deg") if measurement.details else None
    return [(float(measurement.rho_a), float(measurement.rho_d),
             tuple(std) if std else (None, None))]


def _front_d(measurement, cands) -> int:
    """The frame's orientation of the desired view (``details["front"][1]``) when it
    offers one estimate (the candidates of an ambiguous one are not oriented), else 0."""
    front = measurement.details.get("front") if measurement.details else None
    return int(front[1]) if front and len(cands) == 1 else 0


def worst_std(std) -> float:
    """The larger of an estimate's two stds, degrees (inf when either is unknown)."""
    vals = [float(v) for v in (std or ()) if v is not None]
    return max(vals) if vals and all(math.isfinite(v) for v in vals) else math.inf


@dataclass
class Decision:
    """What the track makes of one frame.

    ``status``: ``"initialised"``, ``"tracked"``, ``"gated"`` (rejected by the innovation
    gate), ``"lost"`` (too many gated frames: the track restarts), ``"ambiguous"`` (a
    first frame with several candidates; probing starts when enabled), ``"uncertain"`` (a
    poorly determined frame before the track is established, or at any time on a track
    located from the objects, which then uses its prediction), ``"probing"``
    (several hypotheses still consistent), ``"resolved"`` (probing left one), ``"failed"``
    (the measurement failed). ``use``: the loop may act on it; ``rho_a``, ``rho_d``: the
    chosen candidate (NaN when none); ``chi2``: its innovation (NaN when not gated).
    """

    status: str
    use: bool
    rho_a: float = math.nan
    rho_d: float = math.nan
    std_deg: tuple = (None, None)
    chi2: float = math.nan
    message: str = ""


class Track:
    """The sampled loop's use of :class:`GoalTracker`: choose, gate, probe, lose.

    Parameters
    ----------
    fu : float
        The camera's focal length, pixels.
    options : TrackerOptions
    max_gated : int
        Consecutive gated frames after which the track is lost.
    probe : bool
        An ambiguous first frame starts one hypothesis per candidate (probing); without
        it the frame is only reported ambiguous.
    max_std_deg : float
        Until the track is established, a frame whose candidates all have a larger std
        above this (degrees) is not used (``"uncertain"``): a poorly determined estimate
        may be a wrong minimum, and the track's first frames fix its distance.
    """

    def __init__(self, fu: float, options: TrackerOptions | None = None, *,
                 max_gated: int = 3, probe: bool = True,
                 max_std_deg: float = math.inf) -> None:
        self.fu = float(fu)
        self.max_std_deg = float(max_std_deg)
        self.was_established = False  # the track has been established since it started
        self.options = options or TrackerOptions()
        self.max_gated = int(max_gated)
        self.probe = bool(probe)
        self.tracker: GoalTracker | None = None
        self.hypotheses: list[GoalTracker] = []
        self.gated = 0

    @property
    def started(self) -> bool:
        return self.tracker is not None

    @property
    def probing(self) -> bool:
        return bool(self.hypotheses)

    def _new(self) -> GoalTracker:
        return GoalTracker(self.fu, self.options)

    def _best(self, tracker: GoalTracker, pose, cands) -> tuple[int, float]:
        chi = [tracker.innovation(pose, ra, rd, std) for ra, rd, std in cands]
        i = int(np.argmin(chi))
        return i, float(chi[i])

    def step(self, pose, measurement) -> Decision:
        """Use one frame (``pose``: the odometry pose ``(x, y, alpha)`` at the frame)."""
        pose = tuple(float(v) for v in pose)
        # an infinite rho is a line like any other (the epipole at the principal point)
        ok = measurement.success and not (math.isnan(measurement.rho_a)
                                          or math.isnan(measurement.rho_d))
        if not ok:
            return Decision("failed", False, message=measurement.reason or "failed")
        cands = [c for c in candidates_of(measurement)
                 if not (math.isnan(c[0]) or math.isnan(c[1]))]
        if not cands:
            return Decision("failed", False, message="no candidate that is a number")
        gate = self.options.gate_chi2
        if self.tracker is not None and self.tracker.established:
            self.was_established = True  # (near the goal the relative criterion fails)
        located = self.tracker is not None and self.tracker.located
        if not self.hypotheses and (located or not (self.tracker is not None
                                                    and self.was_established)):
            sure = [c for c in cands if worst_std(c[2]) <= self.max_std_deg]
            if not sure and located and self.was_established:
                # the goal located from the objects carries the track: the prediction
                ra, rd = self.tracker.predict(pose)
                return Decision("uncertain", True, ra, rd, message=(
                    f"the estimate's std {worst_std(cands[0][2]):.3g} deg is above "
                    f"{self.max_std_deg:g} deg: the located track's prediction"))
            if not sure:
                return Decision("uncertain", False, *cands[0][:3], message=(
                    f"the estimate's std {worst_std(cands[0][2]):.3g} deg is above "
                    f"{self.max_std_deg:g} deg before the track is established"))
            cands = sure
        if self.hypotheses:
            kept = []
            for h in self.hypotheses:
                i, chi = self._best(h, pose, cands)
                if chi <= gate:
                    h.update(pose, cands[i][0], cands[i][1], cands[i][2])
                    kept.append((h, i, chi))
            n_before = len(self.hypotheses)
            if kept:  # a hypothesis that explains the motion far worse than another goes
                best = min(h.chi2 for h, _, _ in kept)
                kept = [k for k in kept if k[0].chi2 <= best + gate]
            self.hypotheses = [h for h, _, _ in kept]
            if not kept:
                return Decision("lost", False, message=f"none of the {n_before} hypotheses "
                                "of the first frame is consistent with the probing motion")
            if len(kept) == 1:
                h, i, chi = kept[0]
                self.tracker, self.hypotheses, self.gated = h, [], 0
                return Decision("resolved", True, *cands[i][:3], chi,
                                f"probing left one of {n_before} hypotheses")
            return Decision("probing", False, message=f"{len(kept)} hypotheses consistent")
        if self.tracker is None:
            if len(cands) == 1:
                self.tracker = self._new()
                self.tracker.update(pose, *cands[0], front_d=_front_d(measurement, cands))
                self.gated = 0
                return Decision("initialised", True, *cands[0][:3])
            if self.probe:
                self.hypotheses = []
                for c in cands:
                    h = self._new()
                    h.update(pose, *c)
                    self.hypotheses.append(h)
            return Decision("ambiguous", False,
                            message=f"{len(cands)} candidates on the first frame"
                            + ("; probing" if self.probe else ""))
        i, chi = self._best(self.tracker, pose, cands)
        if chi <= gate or not self.tracker.established:
            self.tracker.update(pose, *cands[i], front_d=_front_d(measurement, cands))
            self.gated = 0
            msg = f"candidate {i + 1} of {len(cands)} chosen" if len(cands) > 1 else ""
            return Decision("tracked", True, *cands[i][:3], chi, msg)
        self.gated += 1
        if self.gated >= self.max_gated:
            self.tracker, self.gated, self.was_established = None, 0, False
            return Decision("lost", False, *cands[i][:3], chi,
                            f"{self.max_gated} consecutive frames inconsistent with the track")
        return Decision("gated", False, *cands[i][:3], chi,
                        f"innovation chi2 {chi:.3g} above the gate {gate:.3g}")

    def locate(self, pose, goal, cov) -> None:
        """The goal located from the objects (:meth:`GoalTracker.locate`), given to the
        track and to every hypothesis of a first frame's candidates; it starts the track
        when nothing has."""
        if self.hypotheses:
            for h in self.hypotheses:
                h.locate(pose, goal, cov)
            return
        if self.tracker is None:
            self.tracker = self._new()
            self.gated = 0
        self.tracker.locate(pose, goal, cov)

    def probe_direction(self, pose) -> float:
        """+1 (forward) or -1: along the optical axis towards the hypotheses' goals."""
        if not self.hypotheses:
            return 1.0
        zc = np.array([math.cos(pose[2]), math.sin(pose[2])])
        z = [float((h.goal().goal[:2] - np.asarray(pose[:2])) @ zc) for h in self.hypotheses]
        return 1.0 if float(np.mean(z)) >= 0 else -1.0
