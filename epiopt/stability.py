r"""Numerical stability study of the servoing laws: relations (12) and (17), equilibria, basins.

Three compute functions, each returning a result object with ``to_dict()`` (drawing is
left to the experiment scripts):

:func:`relation_maps`
    Where the sign relations of Eq. (12) (``m_a r_tilde <= 0``) and Eq. (17)
    (``m_s (phi_a - phi_d) >= 0``) hold over the configuration plane ``(theta, p)``,
    as printed and in the corrected form used by :mod:`epiopt.control`, and the
    largest neighbourhood of the goal (``theta = 0``, ``p = 1``) where each holds.
:func:`equilibria`
    The equilibria of the unknown-radius loop Eq. (18)-(19) in its controller states
    ``(r_hat, psi)`` (the pose is a function of them), found with a CasADi
    ``rootfinder`` from many starts, with the eigenvalues of the linearisation
    (``casadi.jacobian``) for each law variant.
:func:`basin_map`
    Which initial angles and radius estimates reach the goal: a grid of closed-loop
    runs (ideal continuous loop, or the sampled loop at a frame rate), with a tqdm
    progress bar and an optional executor (:mod:`epiopt.parallel`).

And the analysis of their results: :func:`equilibrium_study` checks the equilibria of
one ``Delta`` against their closed form (:func:`spurious_closed_form`), their
linearisation against simulated growth rates (:func:`growth_rates`) and the full
simulator started on them (:func:`rest_at`); :func:`classify` and
:func:`summarise_basin` turn a basin map's runs into outcome classes
(:data:`CELL_CLASSES`) and the converged neighbourhood of the goal. :func:`pi_gain`
chooses the integral gain of the PI variant from the loop linearised near the goal.

Configurations
--------------
The desired camera is on the circle of radius ``r`` about the origin at polar angle
``phi_d``, looking at the centre; the actual camera at polar angle ``phi_d - theta``
and signed distance ``p r`` (``p < 0``: on the other side, with the centre behind
it), also with its optical axis through the centre. This realises every relative
configuration ``(theta, p)`` of :func:`epiopt.geometry.relative_configuration`.

The equilibria of (18)-(19)
---------------------------
Both gains are nonzero, so an equilibrium has ``m_a = m_s = 0``, that is
``rho_a = rho_d = 0``: both epipoles at infinity, the baseline perpendicular to both
optical axes. Writing ``rho = z / (fu x)`` with the baseline components ``(x, z)``,
the root finder solves the smooth equations ``z_a = z_d = 0``; besides the goal
(baseline 0) they have, for a start ``c_i`` on the circle at ``Delta = phi_d - phi_i``,
one root with the camera facing away from the goal (``theta = pi``) at
``r_hat = -r tan^2(Delta / 2)`` (``-r/3`` for ``Delta = 60 deg``: the spurious
equilibrium of ``figures/stability``, README "Paper vs reproduction", Section 5). At the
goal itself the field is not
differentiable: ``m_a`` tends to a limit that depends on the direction of approach
(``2 cot`` of the baseline's angle to the image axis), so no Jacobian exists there;
:class:`Equilibrium` reports this instead of eigenvalues, plus the decay rate along
the circle ``r_hat = r``.
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from . import geometry as geo
from .control import LAWS, ControlParams, unknown_radius_pose, unknown_radius_rates
from .errors import EpioptError
from .geometry import Camera, PlanarPose
from .jsonio import to_jsonable
from .records import StopKind

__all__ = [
    "CELL_CLASSES",
    "LAW_VARIANTS",
    "STOPPED_CLASSES",
    "BasinMap",
    "Equilibrium",
    "RelationMaps",
    "basin_map",
    "class_differences",
    "classify",
    "closed_loop_field",
    "equilibria",
    "equilibrium_study",
    "growth_rates",
    "pi_gain",
    "relation_maps",
    "rest_at",
    "spurious_closed_form",
    "summarise_basin",
]

_UNIT = Camera(1.0, 1.0, 0.0, 0.0)

#: Roots closer than ``GOAL_TOL * r`` to the goal are the goal (where the equations
#: have a degenerate root); no other equilibrium lies near it (module docstring).
GOAL_TOL = 1e-4


# ---------------------------------------------------------------- (12) and (17)

@functools.cache
def _measures_function() -> ca.Function:
    """``(theta, p, fu) -> (m_a, m_s)`` from the exact geometry (symbolic path)."""
    theta, p, fu = ca.SX.sym("theta"), ca.SX.sym("p"), ca.SX.sym("fu")
    desired = geo.circular_pose(0.0, 1.0)
    actual = geo.circular_pose(-theta, p)
    rho_a, rho_d = geo.inverse_displacements(_UNIT, actual, desired)
    m_a, m_s = geo.symmetry_measures(rho_a / fu, rho_d / fu)
    return ca.Function("measures_theta_p", [theta, p, fu], [m_a, m_s],
                       ["theta", "p", "fu"], ["m_a", "m_s"])


@dataclass
class RelationMaps:
    """Where relations (12) and (17) hold over ``(theta, p)``.

    Attributes
    ----------
    theta : (n,) radians; p : (m,) distance ratios ``r_act / r_des``.
    m_a, m_s : (m, n) symmetry measures (1/pixel, for focal ``fu``).
    holds : dict of (m, n) bool arrays, keys
        ``"eq12_printed"``: ``m_a r_tilde <= 0``;
        ``"eq12_corrected"``: ``sign(m_s) m_a r_tilde >= 0`` (the law of Eq. (13) used
        here moves ``r_tilde`` toward 0);
        ``"eq17_printed"``: ``m_s (phi_a - phi_d) >= 0``;
        ``"eq17_corrected"``: ``m_s theta >= 0`` (``psi_dot = lambda_a m_s`` turns the
        camera toward the goal).
    neighbourhood : dict
        Per relation: ``radius``, the largest ``a`` such that the relation holds at
        every grid point with ``|theta| < a`` (radians) and ``|ln p| < a`` (p > 0; at
        most the largest such box inside the grid, ``whole_grid`` then True), with
        ``theta_max_deg`` and ``p_range``; and ``fraction_p_positive``,
        ``fraction_p_negative``, the share of the grid where it holds.
    """

    theta: np.ndarray
    p: np.ndarray
    m_a: np.ndarray
    m_s: np.ndarray
    holds: dict
    neighbourhood: dict
    fu: float = 1.0

    def to_dict(self) -> dict:
        return to_jsonable({"theta": self.theta, "p": self.p, "fu": self.fu,
                          "m_a": self.m_a, "m_s": self.m_s,
                          "holds": self.holds, "neighbourhood": self.neighbourhood})


def relation_maps(theta=None, p=None, *, fu: float = 1.0) -> RelationMaps:
    """Map relations (12) and (17) over the configuration plane.

    Parameters
    ----------
    theta : array, optional
        Angles ``theta = alpha_d - alpha_a`` in radians (default: 181 values in
        ``(-pi, pi)``, excluding the ends).
    p : array, optional
        Distance ratios (default: 241 values in ``[-3, 3]``, without 0).
    fu : float
        Focal length in pixels (the signs do not depend on it).

    Returns
    -------
    RelationMaps
    """
    if theta is None:
        theta = np.linspace(-math.pi, math.pi, 183)[1:-1]
    if p is None:
        p = np.linspace(-3.0, 3.0, 241)
        p = p[np.abs(p) > 1e-9]
    theta = np.asarray(theta, dtype=float)
    p = np.asarray(p, dtype=float)
    if theta.ndim != 1 or p.ndim != 1 or theta.size == 0 or p.size == 0:
        raise EpioptError("theta and p must be non-empty 1-D arrays")
    if np.any(p == 0) or not (np.all(np.isfinite(theta)) and np.all(np.isfinite(p))):
        raise EpioptError("p must be finite and nonzero, theta finite")
    TT, PP = np.meshgrid(theta, p)
    f = _measures_function().map(TT.size)
    m_a, m_s = f(TT.ravel()[None, :], PP.ravel()[None, :], float(fu))
    m_a = np.array(m_a).reshape(TT.shape)
    m_s = np.array(m_s).reshape(TT.shape)
    r_tilde = PP - 1.0  # r_act - r_des with r_des = 1
    with np.errstate(invalid="ignore"):
        holds = {
            "eq12_printed": m_a * r_tilde <= 0,
            "eq12_corrected": np.sign(m_s) * m_a * r_tilde >= 0,
            "eq17_printed": m_s * (-TT) >= 0,  # phi_a - phi_d = -theta
            "eq17_corrected": m_s * TT >= 0,
        }
    for k in holds:  # undefined (non-finite) measures: relation not established
        holds[k] = holds[k] & np.isfinite(m_a) & np.isfinite(m_s)
    neighbourhood = {}
    pos = PP > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        dist = np.where(pos, np.maximum(np.abs(TT), np.abs(np.log(np.abs(PP)))), np.inf)
    trivial = (TT == 0) | (PP == 1)
    # the largest box |theta| <= a, |ln p| <= a inside the grid (p > 0)
    lnp = np.log(p[p > 0]) if np.any(p > 0) else np.array([0.0])
    box = min(float(np.max(np.abs(theta))), float(np.max(lnp)), float(-np.min(lnp)))
    for k, h in holds.items():
        bad = ~h & ~trivial & pos
        radius = min(float(np.min(dist[bad])), box) if np.any(bad) else box
        neighbourhood[k] = {
            "radius": radius,
            "theta_max_deg": math.degrees(radius),
            "p_range": [math.exp(-radius), math.exp(radius)],
            "whole_grid": not np.any(bad),
            "fraction_p_positive": float(np.mean(h[pos])) if np.any(pos) else None,
            "fraction_p_negative": float(np.mean(h[~pos])) if np.any(~pos) else None,
        }
    return RelationMaps(theta, p, m_a, m_s, holds, neighbourhood, float(fu))


# ---------------------------------------------------------------- equilibria of (19)

def _loop_expressions(delta: float, r: float, law: str, side: float, lambda_r: float,
                      lambda_a: float, fu: float):
    """Symbols ``z = (r_hat, psi)`` and the closed-loop field, baseline and measures."""
    z = ca.SX.sym("z", 2)
    r_hat, psi = z[0], z[1]
    phi_d = 0.0
    phi_i = phi_d - delta
    ci = geo.circular_pose(phi_i, r)
    desired = geo.circular_pose(phi_d, r)
    x, y, a = unknown_radius_pose(phi_i, (ci.x, ci.y), r_hat, psi)
    actual = PlanarPose(x, y, a)
    (xa, za), (xd, zd) = geo.baseline_in_camera(actual, desired)
    rho_a, rho_d = geo.inverse_displacements(_UNIT, actual, desired)
    m_a, m_s = geo.symmetry_measures(rho_a / fu, rho_d / fu)
    rates = unknown_radius_rates(m_a, m_s, lambda_r, lambda_a, law, side)
    field_ = ca.vertcat(*rates)
    return z, field_, ca.vertcat(za, zd), ca.vertcat(xa, xd), ca.vertcat(m_a, m_s), actual


def closed_loop_field(delta: float, *, r: float = 1.0, law: str = "side", side: float = 1.0,
                      lambda_r: float = 1.0, lambda_a: float = 0.1, fu: float = 1.0,
                      ) -> ca.Function:
    """The unknown-radius loop (18)-(19) as a CasADi Function of its controller states.

    ``F(z) -> (r_hat_dot, psi_dot, jacobian)`` with ``z = (r_hat, psi)``, for a start
    ``c_i`` on the circle of radius ``r`` at ``Delta = phi_d - phi_i = delta`` radians
    before the goal (``phi_d = 0``), ideal measurements.
    """
    if law not in LAWS:
        raise EpioptError(f"law must be one of {LAWS}, got {law!r}")
    z, f, *_ = _loop_expressions(delta, r, law, side, lambda_r, lambda_a, fu)
    return ca.Function("unknown_radius_field", [z], [f, ca.jacobian(f, z)], ["z"],
                       ["f", "jac"])


@dataclass
class Equilibrium:
    """One equilibrium of the unknown-radius loop.

    Attributes
    ----------
    r_hat : m; psi : rad (wrapped to (-pi, pi]); pose : ``[x m, y m, alpha deg]``.
    kind : ``"goal"`` or ``"spurious"``.
    facing_away : bool, the camera's heading differs from the goal's by more than 90 deg.
    m_a, m_s : measures there (None at the goal, where they are 0/0).
    eigenvalues : dict law-name -> list of complex eigenvalues of the Jacobian of
        ``(r_hat_dot, psi_dot)``; ``None`` at the goal (not differentiable).
    stable : dict law-name -> bool (all eigenvalues with negative real part).
    note : str
    """

    r_hat: float
    psi: float
    pose: list
    kind: str
    facing_away: bool
    m_a: float | None = None
    m_s: float | None = None
    eigenvalues: dict | None = None
    stable: dict | None = None
    note: str = ""

    def to_dict(self) -> dict:
        eig = None if self.eigenvalues is None else {
            k: [[complex(e).real, complex(e).imag] for e in v] for k, v in self.eigenvalues.items()}
        return to_jsonable({"r_hat": self.r_hat, "psi": self.psi, "pose": self.pose,
                          "kind": self.kind, "facing_away": self.facing_away,
                          "m_a": self.m_a, "m_s": self.m_s, "eigenvalues": eig,
                          "stable": self.stable, "note": self.note})


def equilibria(delta: float, *, r: float = 1.0, lambda_r: float = 1.0, lambda_a: float = 0.1,
               fu: float = 1.0, r_hat_starts=None, psi_starts=None, tol: float = 1e-10,
               ) -> list[Equilibrium]:
    """Equilibria of the unknown-radius loop (18)-(19), with their linearisations.

    Parameters
    ----------
    delta : float
        ``phi_d - phi_i``, radians: how far before the goal the circular phase starts
        (``c_i`` on the circle of radius ``r``).
    r, lambda_r, lambda_a, fu : radius (m), gains, focal (pixels).
    r_hat_starts, psi_starts : arrays, optional
        Starting points of the root finder (defaults: 9 values of ``r_hat`` in
        ``[-3 r, 3 r]`` times 12 of ``psi`` around the circle).
    tol : float
        Residual below which a root is accepted (metres).

    Returns
    -------
    list of Equilibrium
        The goal first, then the spurious equilibria (distinct modulo ``2 pi`` in psi).
        Eigenvalues are given for ``law="side"`` with ``side = +1`` and ``-1`` (the
        smooth laws that ``law="sign"`` equals on either side of ``m_s = 0``) and for
        ``law="paper"``.
    """
    if r_hat_starts is None:
        r_hat_starts = np.linspace(-3.0 * r, 3.0 * r, 9)
    if psi_starts is None:
        psi_starts = np.linspace(-math.pi, math.pi, 12, endpoint=False)
    z, _, zeros, xs, meas, actual = _loop_expressions(delta, r, "paper", 1.0, lambda_r,
                                                     lambda_a, fu)
    g = ca.Function("equilibrium_residual", [z], [zeros])
    solver = ca.rootfinder("equilibria", "newton", g,
                           {"error_on_fail": False, "abstol": 1e-13, "max_iter": 100,
                            "show_eval_warnings": False})
    aux = ca.Function("equilibrium_aux", [z], [zeros, xs, meas,
                                               ca.vertcat(actual.x, actual.y, actual.alpha)])
    laws = {"side+1": ("side", 1.0), "side-1": ("side", -1.0), "paper": ("paper", 1.0)}
    fields_ = {k: closed_loop_field(delta, r=r, law=law, side=side, lambda_r=lambda_r,
                                    lambda_a=lambda_a, fu=fu) for k, (law, side) in laws.items()}
    desired = geo.circular_pose(0.0, r)
    found: list[Equilibrium] = []
    goal_hits = 0
    for r0 in r_hat_starts:
        for p0 in psi_starts:
            sol = np.array(solver(ca.DM([r0, p0]))).ravel()
            if not np.all(np.isfinite(sol)):
                continue
            res, _, m, pose = (np.array(v).ravel() for v in aux(sol))
            if np.max(np.abs(res)) > tol:
                continue
            # the goal is a degenerate (double) root: Newton approaches it only linearly
            if math.hypot(pose[0] - desired.x, pose[1] - desired.y) < GOAL_TOL * r:
                goal_hits += 1
                continue
            psi = float(geo.wrap_angle(sol[1]))
            if any(abs(e.r_hat - sol[0]) < 1e-7 and abs(geo.wrap_angle(e.psi - psi)) < 1e-7
                   for e in found):
                continue
            heading_gap = abs(geo.wrap_angle(pose[2] - desired.alpha))
            eq = Equilibrium(float(sol[0]), psi, [float(pose[0]), float(pose[1]),
                                                  math.degrees(float(geo.wrap_angle(pose[2])))],
                             "spurious", heading_gap > math.pi / 2,
                             m_a=float(m[0]), m_s=float(m[1]), eigenvalues={}, stable={})
            for k, F in fields_.items():
                ev = np.linalg.eigvals(np.array(F(sol)[1]))
                eq.eigenvalues[k] = [complex(e) for e in ev]
                eq.stable[k] = bool(np.all(ev.real < 0))
            eq.note = ("both epipoles at infinity (baseline perpendicular to both optical "
                       "axes)" + (", camera facing away from the goal" if eq.facing_away
                                  else ""))
            found.append(eq)
    goal = Equilibrium(float(r), float(geo.wrap_angle(delta)),
                       [float(desired.x), float(desired.y), math.degrees(desired.alpha)],
                       "goal", False)
    goal.note = (f"the goal (r_hat = r, psi = Delta; {goal_hits} root-finder starts ended "
                 "there); m_a and m_s are 0/0 at it (m_a tends to a limit that depends on "
                 "the direction of approach), so the field has no Jacobian; decay rate of "
                 f"psi along the circle r_hat = r: {-lambda_a / fu:.6g} 1/s "
                 "(from m_s = 2 tan(theta/2) / fu)")
    return [goal] + sorted(found, key=lambda e: (e.r_hat, e.psi))


# ---------------------------------------------------------------- basins

@dataclass
class BasinMap:
    """Outcome of closed-loop runs over initial angle and initial radius estimate.

    Attributes
    ----------
    angles_deg : (n,) ``Delta = phi_d - phi_i`` of the start on the circle, degrees.
    r_hat0 : (m,) initial radius estimates, metres.
    converged : (m, n) bool.
    position_error_m, orientation_error_deg, time_to_converge_s : (m, n) float (NaN:
        not converged / not available).
    outcome : (m, n) str: ``"converged"``, ``"not converged"``, ``"stopped"``.
    reasons : (m, n) str, the runs' reasons (human text).
    stop_kinds : (m, n) str, the runs' :class:`~epiopt.records.StopKind` values (what
        a caller branches on).
    settings : dict, the parameters shared by every run.
    """

    angles_deg: np.ndarray
    r_hat0: np.ndarray
    converged: np.ndarray
    position_error_m: np.ndarray
    orientation_error_deg: np.ndarray
    time_to_converge_s: np.ndarray
    outcome: np.ndarray
    reasons: np.ndarray
    stop_kinds: np.ndarray
    settings: dict = field(default_factory=dict)

    @property
    def fraction_converged(self) -> float:
        return float(np.mean(self.converged))

    def to_dict(self) -> dict:
        return to_jsonable({
            "angles_deg": self.angles_deg, "r_hat0": self.r_hat0,
            "converged": self.converged, "position_error_m": self.position_error_m,
            "orientation_error_deg": self.orientation_error_deg,
            "time_to_converge_s": self.time_to_converge_s, "outcome": self.outcome,
            "reasons": self.reasons, "stop_kinds": self.stop_kinds,
            "settings": self.settings,
            "fraction_converged": self.fraction_converged})

    def save(self, path) -> Path:
        """Write :meth:`to_dict` as JSON (``path``, e.g. ``basin.json``)."""
        path = Path(path)
        path.write_text(json.dumps(self.to_dict(), indent=1))
        return path


def _basin_run(item: dict) -> dict:
    """One run of a basin map (module level: picklable for process pools)."""
    from .scenario import PAPER_LOOP, Scenario, ServoParams, load_scenario
    from .simulation import simulate

    r, delta = item["r"], math.radians(item["angle_deg"])
    run_opts = {k: item[k] for k in ("measurement", "frame_rate_hz", "duration_s",
                                     "output_rate_hz", "tol_position_m", "tol_heading_deg",
                                     "max_distance_m")}
    # the law's basin, not the safety rules: no velocity limit, no leash, held commands
    run_opts.update(PAPER_LOOP, tracking=item.get("tracking", "off"))
    if item.get("scenario"):
        # the scenario's camera, scene and gains; the start on the circle of radius r
        # about the point r ahead of its goal, Delta before the goal
        base = load_scenario(item["scenario"])
        d = base.params.desired
        centre = (d.x + r * math.cos(d.alpha), d.y + r * math.sin(d.alpha))
        phi_d = d.alpha - math.pi
        scenario = base.replace(initial=geo.circular_pose(phi_d - delta, r, centre),
                                r_hat0=item["r_hat0"], skip_translation=True, **run_opts)
    else:
        ctrl = ControlParams(**item["control"], r_hat0=item["r_hat0"], skip_translation=True)
        params = ServoParams(initial=geo.circular_pose(-delta, r),
                             desired=geo.circular_pose(0.0, r), control=ctrl).replace(**run_opts)
        scenario = Scenario(params, Camera(item["fu"], item["fu"], 0.0, 0.0))
    res = simulate(scenario, stop_on_converged=item["stop_on_converged"])
    outcome = "converged" if res.converged else ("stopped" if not res.success
                                                 else "not converged")
    return {"converged": res.converged, "position_error_m": res.position_error_m,
            "orientation_error_deg": res.orientation_error_deg,
            "time_to_converge_s": res.time_to_converge_s, "outcome": outcome,
            "reason": res.reason, "stop_kind": res.stop_kind.value}


def basin_map(angles_deg, r_hat0, *, r: float = 1.0, lambda_r: float = 1.0,
              lambda_a: float = 0.1, law: str = "sign", sign_eps: float | None = None,
              measurement: str = "ideal", frame_rate_hz: float = 2.5,
              duration_s: float = 150.0, fu: float = 1.0, tol_position_m: float = 1e-3,
              tol_heading_deg: float = 0.1, stop_on_converged: bool = True,
              max_distance_m: float = 50.0, scenario: str | None = None, executor=None,
              quiet: bool = True, tracking: str = "off") -> BasinMap:
    """Basin of attraction of the unknown-radius loop over ``(Delta, r_hat0)``.

    Each run starts on the circle of radius ``r`` at ``Delta = phi_d - phi_i`` before
    the goal (translation skipped), with the camera ``K = diag(fu, fu, 1)``.

    Parameters
    ----------
    angles_deg : array
        Initial angles ``Delta``, degrees (both signs: both sides of the goal).
    r_hat0 : array
        Initial radius estimates, metres.
    law, sign_eps, lambda_r, lambda_a : the control law (:class:`ControlParams`).
    measurement : str
        ``"ideal"`` (continuous loop), ``"ideal-sampled"`` (at ``frame_rate_hz``), or,
        with a ``scenario`` that has a scene, ``"contours"`` / ``"image"`` (the vision
        loop).
    scenario : str, optional
        A shipped scenario name or a file (picklable: a string). Its camera, scene and
        gains are used (``lambda_r``, ``lambda_a``, ``law``, ``sign_eps``, ``fu`` are then
        ignored); each run starts on the circle of radius ``r`` about the point ``r``
        ahead of the scenario's goal, ``Delta`` before it.
    duration_s, tol_position_m, tol_heading_deg : run length and convergence test.
    tracking : str
        The sampled loops' tracking (:data:`epiopt.scenario.TRACKING`): ``"off"`` (the
        paper's loop, measurements held between frames) or ``"predict"`` (the laws on the
        epipoles predicted from the tracked goal). Either way the map has no velocity
        limit and no leash (:data:`epiopt.scenario.PAPER_LOOP`): it maps the laws.
    stop_on_converged : bool
        End each run once within the tolerances (faster maps).
    executor : concurrent.futures.Executor, optional
        From :func:`epiopt.parallel.get_executor`; serial when None.
    quiet : bool
        No progress bar when True.

    Returns
    -------
    BasinMap
    """
    from .parallel import parallel_map

    angles = np.atleast_1d(np.asarray(angles_deg, dtype=float))
    r0s = np.atleast_1d(np.asarray(r_hat0, dtype=float))
    if angles.ndim != 1 or r0s.ndim != 1 or angles.size == 0 or r0s.size == 0:
        raise EpioptError("angles_deg and r_hat0 must be non-empty 1-D arrays")
    control = {"lambda_r": lambda_r, "lambda_a": lambda_a, "law": law, "sign_eps": sign_eps}
    ControlParams(**control)  # validate once, before any run
    shared = {"r": r, "control": control, "measurement": measurement, "scenario": scenario,
              "frame_rate_hz": frame_rate_hz, "duration_s": duration_s, "fu": fu,
              "output_rate_hz": 5.0, "tol_position_m": tol_position_m,
              "tol_heading_deg": tol_heading_deg, "stop_on_converged": stop_on_converged,
              "max_distance_m": max_distance_m, "tracking": tracking}
    items = [dict(shared, angle_deg=float(a), r_hat0=float(r0)) for r0 in r0s for a in angles]
    out = parallel_map(_basin_run, items, executor=executor, progress=not quiet,
                       desc=f"basin ({measurement})")
    shape = (r0s.size, angles.size)

    def grid(key, dtype=float):
        vals = [o[key] for o in out]
        if dtype is float:
            vals = [math.nan if v is None else v for v in vals]
        return np.array(vals, dtype=dtype).reshape(shape)

    return BasinMap(angles, r0s, grid("converged", bool), grid("position_error_m"),
                    grid("orientation_error_deg"), grid("time_to_converge_s"),
                    grid("outcome", object), grid("reason", object),
                    grid("stop_kind", object), shared)


# ---------------------------------------------------------------- cells of a basin map

#: Classes of a basin map's cells, key -> legend label, in legend order (:func:`classify`).
CELL_CLASSES = {
    "converged": "converged",
    "translation_left": "not converged: goal heading, position off",
    "facing_away": "not converged: facing away",
    "stalled": "not converged: stopped elsewhere",
    "slow": "not converged: still moving",
    "principal_point": "stopped: goal centre on the optical axis",
    "aligned": "stopped: aligned case",
    "diverged": "stopped: diverged",
    "not_visible": "stopped: objects left the image",
    "measurement": "stopped: failed measurements",
    "integrator": "stopped: integrator failed",
    "other": "stopped: other",
}


#: The class of a run stopped by a rule, by its stop kind (any other rule: "other").
STOPPED_CLASSES = {
    StopKind.DIVERGED: "diverged",
    StopKind.ALIGNED: "aligned",
    StopKind.EPIPOLE_AT_PRINCIPAL_POINT: "principal_point",
    StopKind.NOT_VISIBLE: "not_visible",
    StopKind.FAILED_FRAMES: "measurement",
    StopKind.INTEGRATOR_FAILED: "integrator",
}


def classify(outcome: str, stop_kind, orientation_error_deg: float | None,
             tol_heading_deg: float) -> str:
    """The class (a key of :data:`CELL_CLASSES`) of one run, from its outcome and stop kind.

    Parameters
    ----------
    outcome : str
        ``"converged"``, ``"not converged"`` or ``"stopped"`` (:attr:`BasinMap.outcome`).
    stop_kind : StopKind or str
        :class:`epiopt.records.StopKind`, or its value.
    orientation_error_deg : float or None
        Final heading error, degrees (None: not available).
    tol_heading_deg : float
        Heading tolerance of the run, degrees.

    Returns
    -------
    str
        Not converged: ``"translation_left"`` when the heading is the goal's (within the
        tolerance) but not the position (the limit of Eq. (19) on ``theta = 0`` stated in
        :mod:`epiopt.control`), ``"facing_away"`` for a heading error above 90 deg,
        ``"stalled"`` when the simulator reports the robot at rest elsewhere
        (``StopKind.STALLED``), else ``"slow"``. Stopped: by the rule that fired
        (``"diverged"``, ``"aligned"``, ``"principal_point"``, ``"not_visible"``,
        ``"measurement"``, ``"integrator"``; any other rule ``"other"``).
    """
    kind = StopKind(stop_kind)
    if outcome == "converged":
        return "converged"
    if outcome == "not converged":
        err = math.inf if orientation_error_deg is None else orientation_error_deg
        if err <= tol_heading_deg:
            return "translation_left"
        if err > 90.0:
            return "facing_away"
        return "stalled" if kind is StopKind.STALLED else "slow"
    return STOPPED_CLASSES.get(kind, "other")


def _floats(values) -> np.ndarray:
    return np.array([math.nan if v is None else v for v in np.ravel(values)], dtype=float)


def summarise_basin(basin, *, r: float = 1.0, claim_angle_deg: float = 60.0,
                    claim_r_hat0=(0.1, 3.0)) -> dict:
    """Cell classes, their counts and the converged neighbourhood of the goal of one map.

    Parameters
    ----------
    basin : BasinMap or dict
        A map, or its :meth:`BasinMap.to_dict` (as read back from JSON).
    r : float
        Radius of the circle, metres (``r_hat0`` is summarised in units of ``r``).
    claim_angle_deg : float
        The angle ``a`` of the claimed neighbourhood ``|Delta| <= a``, degrees.
    claim_r_hat0 : (float, float)
        The claimed range of ``r_hat0``, units of ``r``.

    Returns
    -------
    dict
        ``classes``: (m, n) class keys (:func:`classify`); ``counts``: cells per class
        present; ``fraction_converged``; ``max_abs_angle_all_converged_deg``: the largest
        grid angle ``a`` such that every cell with ``|Delta| <= a`` and ``r_hat0`` in the
        claimed range converged (0 when none); ``r_hat0_range_all_converged_within_<a>deg``:
        the contiguous block of ``r_hat0`` (units of ``r``) around ``r`` whose cells with
        ``|Delta| <= claim_angle_deg`` all converged, or None.
    """
    if isinstance(basin, BasinMap):
        basin = basin.to_dict()
    angles = _floats(basin["angles_deg"])
    r0 = _floats(basin["r_hat0"]) / r
    tol = basin["settings"]["tol_heading_deg"]
    classes = [[classify(o, k, None if e is None else float(e), tol)
                for o, k, e in zip(orow, krow, erow, strict=True)]
               for orow, krow, erow in zip(basin["outcome"], basin["stop_kinds"],
                                           basin["orientation_error_deg"], strict=True)]
    conv = np.array(basin["converged"], dtype=bool)
    in_r = (r0 >= claim_r_hat0[0] - 1e-12) & (r0 <= claim_r_hat0[1] + 1e-12)
    a_max = 0.0
    for a in sorted(set(np.abs(angles))):
        if conv[np.ix_(in_r, np.abs(angles) <= a)].all():
            a_max = float(a)
        else:
            break
    cols = np.abs(angles) <= claim_angle_deg
    ok_rows = conv[:, cols].all(axis=1) if cols.any() else np.zeros(r0.size, bool)
    i0 = int(np.argmin(np.abs(r0 - 1.0)))
    lo = hi = None
    if ok_rows[i0]:
        lo = hi = i0
        while lo > 0 and ok_rows[lo - 1]:
            lo -= 1
        while hi < r0.size - 1 and ok_rows[hi + 1]:
            hi += 1
    flat = [c for row in classes for c in row]
    return {
        "classes": classes,
        "counts": {k: flat.count(k) for k in CELL_CLASSES if flat.count(k)},
        "fraction_converged": float(conv.mean()),
        "max_abs_angle_all_converged_deg": a_max,
        f"r_hat0_range_all_converged_within_{claim_angle_deg:g}deg": (
            None if lo is None else [float(r0[lo]), float(r0[hi])]),
    }


def class_differences(basin: dict, other: dict) -> list[dict]:
    """The cells whose class differs between two summarised maps on the same grid.

    ``basin`` and ``other`` are :meth:`BasinMap.to_dict` results with a ``"summary"``
    from :func:`summarise_basin`; each difference is ``{"delta_deg", "r_hat0", <class in
    basin> as "vision", <class in other> as "exact", "reason"}`` (the reason of ``basin``'s
    run), named for the comparison of a vision map with its exact-epipole twin.
    """
    cls_a = np.array(basin["summary"]["classes"])
    cls_b = np.array(other["summary"]["classes"])
    return [{"delta_deg": basin["angles_deg"][j], "r_hat0": basin["r_hat0"][i],
             "vision": cls_a[i, j], "exact": cls_b[i, j], "reason": basin["reasons"][i][j]}
            for i, j in np.argwhere(cls_a != cls_b)]


# ---------------------------------------------------------------- equilibria, checked

#: The law variants whose linearisations are reported: key -> (law, side).
LAW_VARIANTS = {"side+1": ("side", 1.0), "side-1": ("side", -1.0), "paper": ("paper", 1.0)}


def growth_rates(delta: float, z_eq, *, law: str, side: float, r: float = 1.0,
                 lambda_r: float = 1.0, lambda_a: float = 0.1, fu: float = 1.0,
                 eps: float = 1e-5) -> list[dict]:
    """The linearisation at an equilibrium, checked by simulating the reduced loop.

    For each real eigenpair ``(lam, v)`` of the Jacobian of :func:`closed_loop_field` at
    ``z_eq = (r_hat, psi)``: start at ``z_eq + eps v`` and integrate (CVODES) for
    ``T = min(3 / |lam|, 60)`` s, forward in time for the larger eigenvalue and backward
    for the smaller one, so that the mode studied dominates the other (rounding errors
    along a faster unstable direction would otherwise swamp a decaying mode).

    Parameters
    ----------
    delta : float
        ``phi_d - phi_i``, radians.
    z_eq : (2,) array
        The equilibrium ``(r_hat m, psi rad)``.
    law, side, r, lambda_r, lambda_a, fu :
        As :func:`closed_loop_field`.
    eps : float
        Size of the perturbation along the unit eigenvector.

    Returns
    -------
    list of dict
        Per real eigenvalue: ``eigenvalue`` (1/s), ``duration_s`` (signed ``T``),
        ``measured_rate`` ``+-ln(|z(+-T) - z_eq| / eps) / T`` (1/s) and
        ``stays_on_eigenvector``, the cosine between the final deviation and ``v``.
    """
    F = closed_loop_field(delta, r=r, law=law, side=side, lambda_r=lambda_r,
                          lambda_a=lambda_a, fu=fu)
    z, h = ca.SX.sym("z", 2), ca.SX.sym("h")
    # time scaled to [0, 1]: one integrator serves every duration and direction
    integ = ca.integrator("reduced_loop", "cvodes", {"x": z, "p": h, "ode": h * F(z)[0]},
                          0.0, 1.0, {"abstol": 1e-14, "reltol": 1e-12,
                                     "max_num_steps": 100000,
                                     "disable_internal_warnings": True})
    z_eq = np.asarray(z_eq, dtype=float)
    lam, vecs = np.linalg.eig(np.array(F(z_eq)[1]))
    out = []
    for k in range(lam.size):
        if abs(lam[k].imag) > 1e-12:
            continue
        v = np.real(vecs[:, k])
        v = v / np.linalg.norm(v)
        T = min(3.0 / abs(lam[k].real), 60.0)
        direction = 1.0 if lam[k].real >= np.max(lam.real) else -1.0
        dev = np.array(integ(x0=z_eq + eps * v, p=direction * T)["xf"]).ravel() - z_eq
        out.append({"eigenvalue": float(lam[k].real), "duration_s": direction * T,
                    "measured_rate": direction * math.log(np.linalg.norm(dev) / eps) / T,
                    "stays_on_eigenvector": float(abs(dev @ v) / np.linalg.norm(dev))})
    return out


def rest_at(pose_deg, r_hat0: float, *, r: float = 1.0, lambda_r: float = 1.0,
            lambda_a: float = 0.1, fu: float = 1.0, duration_s: float = 150.0) -> dict:
    """How far :func:`epiopt.simulation.simulate` moves from a pose (law "sign").

    The unknown-radius phase (translation skipped) towards the goal on the circle of
    radius ``r`` at polar angle 0, camera ``K = diag(fu, fu, 1)``, ideal continuous
    loop, started at ``pose_deg`` ``[x m, y m, alpha deg]`` with ``r_hat0`` (m).

    Returns
    -------
    dict
        ``max_displacement_m``, ``max_rotation_deg`` (from the start, over the run),
        ``converged``, ``reason`` and ``duration_s``.
    """
    from .scenario import Scenario, ServoParams
    from .simulation import simulate

    start = PlanarPose.from_degrees(*pose_deg)
    ctrl = ControlParams(lambda_r=lambda_r, lambda_a=lambda_a, r_hat0=r_hat0,
                         skip_translation=True)
    params = ServoParams(initial=start, desired=geo.circular_pose(0.0, r), control=ctrl,
                         duration_s=duration_s, output_rate_hz=1.0)
    res = simulate(Scenario(params, Camera(fu, fu, 0.0, 0.0)))
    moved = np.hypot(res.poses[:, 0] - start.x, res.poses[:, 1] - start.y)
    turned = np.abs(np.degrees(geo.wrap_angle(res.poses[:, 2] - start.alpha)))
    return {"max_displacement_m": float(moved.max()), "max_rotation_deg": float(turned.max()),
            "converged": bool(res.converged), "reason": res.reason,
            "duration_s": float(res.times[-1])}


def spurious_closed_form(delta: float, r: float = 1.0) -> dict:
    """The spurious equilibrium of (18)-(19) in closed form (module docstring).

    For a start ``Delta = delta`` radians before the goal on the circle of radius ``r``:
    ``r_hat = -r tan^2(Delta/2)`` (m), ``psi = Delta - pi`` (rad, wrapped) and the pose
    ``[r, -2 r tan(Delta/2), 0]`` (m, m, deg), facing away from the goal.
    """
    t = math.tan(delta / 2)
    return {"r_hat": -r * t ** 2, "psi": float(geo.wrap_angle(delta - math.pi)),
            "pose": [r, -2.0 * r * t, 0.0]}


def equilibrium_study(delta_deg: float, *, r: float = 1.0, lambda_r: float = 1.0,
                      lambda_a: float = 0.1, fu: float = 1.0, duration_s: float = 150.0,
                      eps: float = 1e-5) -> dict:
    """The equilibria for one ``Delta``, with the checks of their linearisation.

    Parameters
    ----------
    delta_deg : float
        ``phi_d - phi_i``, degrees.
    r, lambda_r, lambda_a, fu : radius (m), gains, focal (pixels), as :func:`equilibria`.
    duration_s : float
        Length of the :func:`rest_at` run from the spurious pose, seconds.
    eps : float
        Perturbation of :func:`growth_rates`.

    Returns
    -------
    dict
        ``delta_deg``; ``goal`` and ``spurious`` (:meth:`Equilibrium.to_dict`);
        ``closed_form`` (:func:`spurious_closed_form`); with a spurious equilibrium also
        ``growth`` (per key of :data:`LAW_VARIANTS`, :func:`growth_rates` at the first
        one) and ``simulate_from_spurious_pose`` (:func:`rest_at` there).
    """
    delta = math.radians(delta_deg)
    gains = {"r": r, "lambda_r": lambda_r, "lambda_a": lambda_a, "fu": fu}
    eqs = equilibria(delta, **gains)
    goal, spurious = eqs[0], eqs[1:]
    row = {"delta_deg": delta_deg, "goal": goal.to_dict(),
           "spurious": [e.to_dict() for e in spurious],
           "closed_form": spurious_closed_form(delta, r)}
    if spurious:
        e = spurious[0]
        z_eq = np.array([e.r_hat, e.psi])
        row["growth"] = {key: growth_rates(delta, z_eq, law=law, side=side, eps=eps, **gains)
                         for key, (law, side) in LAW_VARIANTS.items()}
        row["simulate_from_spurious_pose"] = rest_at(e.pose, e.r_hat, duration_s=duration_s,
                                                     **gains)
    return row


# ---------------------------------------------------------------- the PI variant near the goal

def pi_gain(scenario) -> float:
    r"""The integral gain ``lambda_i`` of the PI variant of a scenario's angular law.

    Near the goal both angular laws are first order in ``theta``: with a known radius,
    Eq. (16) on the circle (``rho_a = tan(theta/2) / fu``) gives ``theta_dot = -a theta``
    with ``a = lambda / (2 fu)``; with an unknown radius, the ``psi`` law of Eq. (19)
    (``m_s ~ theta / fu``) gives ``a = lambda_a / fu``. The integral action adds
    ``-b int theta``, ``b = lambda_i / (2 fu)`` resp. ``lambda_i / fu``: the poles of
    ``s^2 + a s + b``. The plant integrates, so the P law has no steady-state error and
    any ``b > 0`` makes ``theta`` overshoot (``int theta dt`` must return to 0). The rule:
    the largest ``b`` whose linearised overshoot from the start ``theta_0`` is the heading
    tolerance, ``b = k a^2`` with ``k`` from the closed-form step response (critical
    damping, ``k = 1/4``, would overshoot 13 %).

    Parameters
    ----------
    scenario : epiopt.scenario.Scenario
        Its start and goal headings, ``tol_heading_deg``, gains and focal length ``fu``
        (pixels).

    Returns
    -------
    float
        ``lambda_i``, in the units of the scenario's angular gain per second.
    """
    from scipy.optimize import brentq

    p, c, fu = scenario.params, scenario.params.control, scenario.camera.fu
    theta0 = abs(math.remainder(p.initial.alpha - p.desired.alpha, 2.0 * math.pi))
    ratio = math.radians(p.tol_heading_deg) / theta0

    def overshoot(k: float) -> float:  # -min_t theta(t) / theta_0 for a = 1, b = k
        d = math.sqrt(1.0 - 4.0 * k)
        r1, r2 = (-1.0 + d) / 2.0, (-1.0 - d) / 2.0  # slow, fast
        t = math.log(r2 * r2 / (r1 * r1)) / (r1 - r2)
        return -(r1 * math.exp(r1 * t) - r2 * math.exp(r2 * t)) / (r1 - r2)

    k = brentq(lambda k: overshoot(k) - ratio, 1e-9, 0.2499)
    if c.radius is not None:
        a, scale = c.lambda_ / (2.0 * fu), 2.0 * fu
    else:
        a, scale = c.lambda_a / fu, fu
    return k * a * a * scale
