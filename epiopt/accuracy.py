"""Scoring epipole estimates against the true epipoles (the benchmarks' error measure).

Error measure
    The angle between the estimated and the true baseline in each camera, degrees
    (:func:`epiopt.geometry.baseline_angle_error`: the baseline through the camera centre
    and the epipole ``u0 + 1 / rho`` has the direction ``atan2(1, fu rho)`` from the
    optical axis, a line, modulo 180 deg). A configuration's error is the larger of its
    two cameras'. A failed estimate (``success = False``, or a non-finite error) counts
    as :data:`FAILURE_DEG`, the largest possible error; a *gross* error is one above
    :data:`GROSS_DEG`.

Example::

    s = timed_score(lambda: estimator.solve(sa, sd, pp), truth=(rho_a, rho_d), fu=400.0)
    s.err, s.time_s, s.success
    error_summary([s.err for s in scores])   # median, 95th percentile, gross fraction

Rows and summaries
    :func:`scored_row` (an estimate and its errors as a JSON row) and
    :func:`row_summary` (over view pairs, failures counted as :data:`FAILURE_DEG`).
Studies over configurations
    Named estimator variants (:data:`METHODS`, :func:`study_estimators`,
    :func:`method_solver`) run on sets of
    :func:`epiopt.configurations.make_configurations`: :func:`accuracy_study` (exact
    and rendered contours), :func:`grid_study` with :func:`grid_vs_nlp` (the grid search
    at growing resolution against the NLP), :func:`noise_study` with
    :func:`noise_growth` (contour-point noise), :func:`warm_start_study` (along a path)
    and :func:`approach_study` (towards the goal, where the epipoles go to infinity).
The estimation benchmark (``experiments/bench_estimation.py``)
    Its targets (:data:`ESTIMATION_TARGETS`, :func:`missed_targets`) and its summary.md
    (:func:`summary_table`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from .configurations import accepts
from .errors import EpioptError
from .estimation.estimator import EpipoleEstimator
from .estimation.grid import grid_search
from .estimation.options import EstimatorOptions
from .estimation.sensitivity import first_order_error, label_jacobian, label_sensitivity
from .geometry import baseline_angle_error, circular_pose, inverse_displacements
from .pipeline import contour_errors, exact_points, fit_splines, two_view_contours
from .scene import default_scene, paper_poses

__all__ = [
    "APPROACH_METHODS",
    "ESTIMATION_TARGETS",
    "EXACT_N_CTRL",
    "FAILURE_DEG",
    "GRID_RESOLUTION_DEG",
    "GROSS_DEG",
    "METHODS",
    "NOISE_CURVES",
    "TARGETS_AT_LEAST",
    "TARGETS_QUICK",
    "Score",
    "accuracy_study",
    "approach_study",
    "error_summary",
    "exact_splines",
    "failed_score",
    "grid_study",
    "grid_vs_nlp",
    "method_solver",
    "missed_targets",
    "noise_growth",
    "noise_study",
    "percentiles",
    "row_summary",
    "score",
    "score_columns",
    "scored_row",
    "study_estimators",
    "summary_table",
    "timed_score",
    "warm_start_study",
    "warm_up",
]

#: The error a failed estimate counts as, degrees (the largest angle between two lines).
FAILURE_DEG = 90.0

#: Errors above this are gross failures, degrees.
GROSS_DEG = 5.0


@dataclass
class Score:
    """One estimate scored against the truth.

    Attributes
    ----------
    err_a, err_d : float
        Baseline-angle errors of the two cameras, degrees (NaN when not estimated).
    err : float
        The larger of the two, or :data:`FAILURE_DEG` for a failed estimate.
    success : bool
        The estimator's verdict.
    time_s : float
        Wall time of the solve, seconds (NaN when not timed).
    reason : str
        The estimator's reason (or the error raised).
    ambiguous, warm : bool
        The result's flags (several near-equal minima; warm-started).
    n_starts, n_minima : int
        Starts run and distinct minima found.
    truth_in_minima : bool
        Whether one of the returned minima is within :data:`GROSS_DEG` of the truth.
    result : EstimationResult or None
        The result itself (not part of :meth:`record`).
    """

    err_a: float
    err_d: float
    err: float
    success: bool
    time_s: float
    reason: str
    ambiguous: bool
    warm: bool
    n_starts: int
    n_minima: int
    truth_in_minima: bool
    result: Any = None

    def record(self) -> dict:
        """The fields as a dict, without :attr:`result` (JSON-ready numbers)."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "result"}


def score(result, truth, fu: float, time_s: float = math.nan) -> Score:
    """Score an :class:`~epiopt.estimation.EstimationResult` against the truth.

    Parameters
    ----------
    result : EstimationResult
    truth : (float, float)
        True ``(rho_a, rho_d)``, 1/pixel.
    fu : float
        Focal length, pixels (for the baseline directions).
    time_s : float
        Wall time to record, seconds.
    """
    ea = baseline_angle_error(result.rho_a, truth[0], fu)
    ed = baseline_angle_error(result.rho_d, truth[1], fu)
    ok = result.success and math.isfinite(ea) and math.isfinite(ed)
    near = [max(baseline_angle_error(m.rho_a, truth[0], fu),
                baseline_angle_error(m.rho_d, truth[1], fu)) for m in result.minima]
    return Score(ea, ed, max(ea, ed) if ok else FAILURE_DEG, bool(result.success), time_s,
                 result.reason, bool(result.ambiguous), bool(result.warm),
                 result.n_starts_run, len(result.minima),
                 any(x <= GROSS_DEG for x in near), result)


def failed_score(reason: str, time_s: float = math.nan) -> Score:
    """The score of an estimate that could not be made (error :data:`FAILURE_DEG`)."""
    return Score(math.nan, math.nan, FAILURE_DEG, False, time_s, reason, False, False, 0, 0,
                 False)


def timed_score(solve: Callable[[], Any], truth, fu: float) -> Score:
    """Run ``solve()`` (returning an EstimationResult), time it and score it.

    An :class:`~epiopt.errors.EpioptError` raised by ``solve`` gives a failed score with
    the reason ``"error: <message>"``.
    """
    t0 = time.perf_counter()
    try:
        res = solve()
    except EpioptError as exc:
        return failed_score(f"error: {exc}", time.perf_counter() - t0)
    return score(res, truth, fu, time.perf_counter() - t0)


def _floats(values) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in np.ravel(values)], dtype=float)


def error_summary(errors, times=None, ambiguous=None, truth_in_minima=None,
                  success=None) -> dict:
    """Statistics of a set of errors (degrees; ``None`` or NaN count as failures).

    Returns
    -------
    dict
        ``n``, ``median_deg``, ``p95_deg`` and ``gross_frac`` (above :data:`GROSS_DEG`),
        failures counted as :data:`FAILURE_DEG`; with the optional inputs also
        ``median_time_ms``, the numbers of ``ambiguous`` and ``failed`` results, and
        ``gross_truth_in_minima``: gross errors where a returned minimum other than the
        chosen one is within :data:`GROSS_DEG` of the truth.
    """
    e = _floats(errors)
    e = np.where(np.isnan(e), FAILURE_DEG, e)
    out = {"n": int(e.size), "median_deg": float(np.median(e)) if e.size else math.nan,
           "p95_deg": float(np.percentile(e, 95)) if e.size else math.nan,
           "gross_frac": float(np.mean(e > GROSS_DEG)) if e.size else math.nan}
    if times is not None:
        t = _floats(times)
        out["median_time_ms"] = (float(np.nanmedian(t) * 1e3) if np.any(np.isfinite(t))
                                 else math.nan)
    if ambiguous is not None:
        out["ambiguous"] = int(np.sum(ambiguous))
    if success is not None:
        out["failed"] = int(np.sum(~np.asarray(success, bool)))
    if truth_in_minima is not None:
        out["gross_truth_in_minima"] = int(np.sum((e > GROSS_DEG)
                                                  & np.asarray(truth_in_minima, bool)))
    return out


def scored_row(result, truth, fu: float, time_s: float = math.nan) -> dict:
    """An estimate and its errors against the truth, as a JSON-ready row.

    The parameters are those of :func:`score` (``truth`` the true ``(rho_a, rho_d)`` in
    1/pixel, ``fu`` in pixels, ``time_s`` the solve's wall time in seconds).

    Returns
    -------
    dict
        The result's ``success``, ``ambiguous``, ``reason``, ``n_minima``, ``rho_a``,
        ``rho_d`` and ``minima`` (``rho_a``, ``rho_d``, ``objective`` each), the truth
        (``true_rho_a``, ``true_rho_d``), ``time_s``, and the errors of :func:`score`
        (degrees): ``err_a_deg``, ``err_d_deg`` and their maximum ``err_deg``, all None
        for a failed estimate.
    """
    s = score(result, truth, fu, time_s)
    row = {"success": bool(result.success), "ambiguous": bool(result.ambiguous),
           "reason": result.reason, "time_s": time_s, "n_minima": len(result.minima),
           "rho_a": result.rho_a, "rho_d": result.rho_d,
           "true_rho_a": truth[0], "true_rho_d": truth[1],
           "minima": [{"rho_a": m.rho_a, "rho_d": m.rho_d, "objective": m.objective}
                      for m in result.minima]}
    if result.success:
        row.update(err_a_deg=s.err_a, err_d_deg=s.err_d, err_deg=max(s.err_a, s.err_d))
    else:
        row.update(err_a_deg=None, err_d_deg=None, err_deg=None)
    return row


def row_summary(rows, within_deg: float = 2.0) -> dict:
    """Statistics of :func:`scored_row` rows (view pairs), failures counted as 90 deg.

    Returns
    -------
    dict
        ``n_pairs``, ``n_failed``, ``n_ambiguous``; ``median_deg``, ``p75_deg`` and
        ``max_deg`` over every row, a failed one counting as :data:`FAILURE_DEG`;
        ``median_successful_deg`` over the successful ones; ``n_within_<within_deg>deg``
        (``n_within_2deg`` by default), the successful rows within ``within_deg``;
        ``median_time_s``. The statistics are None without rows.
    """
    err = np.array([r["err_deg"] for r in rows if r["err_deg"] is not None])
    failed = sum(not r["success"] for r in rows)
    err_all = np.concatenate([err, np.full(failed, FAILURE_DEG)])
    return {"n_pairs": len(rows), "n_failed": failed,
            "n_ambiguous": sum(r["ambiguous"] for r in rows),
            "median_deg": float(np.median(err_all)) if len(err_all) else None,
            "median_successful_deg": float(np.median(err)) if len(err) else None,
            "p75_deg": float(np.percentile(err_all, 75)) if len(err_all) else None,
            "max_deg": float(np.max(err_all)) if len(err_all) else None,
            f"n_within_{within_deg:g}deg": int(np.sum(err <= within_deg)),
            "median_time_s": float(np.median([r["time_s"] for r in rows]))}


# ---------------------------------------------------------------- studies over configurations
#
# The benchmark of the estimators (experiments/bench_estimation.py) is made of these: each
# runs named methods (:data:`METHODS`) on configurations of
# :func:`epiopt.configurations.make_configurations` and scores every estimate (:func:`score`).

#: The estimator variants of the studies: name -> ``EpipoleEstimator`` keyword arguments
#: (``"nlp-cal"`` is solved with the focal length known; ``"grid"``, not listed, is
#: :func:`epiopt.estimation.grid_search`).
METHODS = {"nlp": {}, "nlp-cal": {"calibrated": True}, "paper-eq11": {"method": "paper"},
           "nlp-sym": {"symmetric": True}, "paper-eq9": {"method": "paper", "symmetric": True}}
#: Control points of the B-splines fitted to the exact conics (residual about 1e-5 px).
EXACT_N_CTRL = 48
#: Resolution of the ``"grid"`` method, degrees.
GRID_RESOLUTION_DEG = 0.25
#: The (contours, method) curves of :func:`noise_study`.
NOISE_CURVES = (("image", "nlp"), ("image", "nlp-cal"), ("exact", "nlp"))
#: The methods of :func:`approach_study`.
APPROACH_METHODS = ("nlp", "nlp-sym", "paper-eq9", "paper-eq11")


#: The accuracy studies score the estimate itself (the best candidate, even when the
#: estimator would not vouch for it); the estimator's verdict is scored apart
#: (``experiments/bench_trust.py``).
BEST_CANDIDATE = EstimatorOptions(accept_ambiguous=True, max_std_deg=180.0)


def study_estimators(n_objects: int = 2) -> dict:
    """One :class:`~epiopt.estimation.EpipoleEstimator` per entry of :data:`METHODS`.

    Each returns its best candidate (:data:`BEST_CANDIDATE`): the studies measure how
    accurate the estimate is, as before the estimator judged its own trust.
    """
    return {name: EpipoleEstimator(n_objects, options=BEST_CANDIDATE, **kw)
            for name, kw in METHODS.items()}


def method_solver(estimators: dict, method: str, splines_a, splines_d, camera,
                  grid_resolution: float = GRID_RESOLUTION_DEG) -> Callable[[], Any]:
    """A no-argument call that runs ``method`` on the contours (for :func:`timed_score`).

    ``method`` is a key of ``estimators`` (:func:`study_estimators`) or ``"grid"``;
    ``"nlp-cal"`` is given the camera's focal length.
    """
    pp = camera.principal_point
    if method == "grid":
        return lambda: grid_search(splines_a, splines_d, pp, resolution=grid_resolution)
    if method == "nlp-cal":
        return lambda: estimators["nlp-cal"].solve(splines_a, splines_d, pp, focal=camera.fu)
    return lambda: estimators[method].solve(splines_a, splines_d, pp)


def exact_splines(scene, pose, n_ctrl: int = EXACT_N_CTRL) -> list:
    """The B-splines with ``n_ctrl`` control points fitted to one exact view's conics."""
    return fit_splines(exact_points(scene, pose), n_ctrl)


def warm_up(estimators: dict, configuration) -> None:
    """One untimed solve per method (and a warm start of ``"nlp"``), so that no timed
    solve includes building an NLP."""
    cam = configuration.scene.camera
    sa = exact_splines(configuration.scene, configuration.actual)
    sd = exact_splines(configuration.scene, configuration.desired)
    for m in (*estimators, "grid"):
        try:
            res = method_solver(estimators, m, sa, sd, cam)()
            if m == "nlp" and res.success:
                estimators[m].solve(sa, sd, cam.principal_point, warm_start=res)
        except EpioptError:
            pass


def score_columns(scores: list[Score]) -> dict:
    """The scores as columns: ``err_a``, ``err_d``, ``err``, ``success``, ``time_s``,
    ``ambiguous``, ``reason``, ``n_starts``, ``n_minima``, ``truth_in_minima`` lists."""
    keys = ("err_a", "err_d", "err", "success", "time_s", "ambiguous", "reason", "n_starts",
            "n_minima", "truth_in_minima")
    return {k: [getattr(r, k) for r in scores] for k in keys}


def _tick(progress) -> None:
    if progress is not None:
        progress()


def accuracy_study(configs, methods, estimators: dict, *, sensitivity: bool = False,
                   progress: Callable[[], None] | None = None) -> dict:
    """Every method on the exact and the rendered contours of every configuration.

    Exact: :func:`exact_splines`. Image: :func:`epiopt.pipeline.two_view_contours` with
    ``source="image"``, paired with the objects through the scene (the study measures
    the estimate, not the matching), fitted with the automatic number of control points.

    Parameters
    ----------
    configs : list of Configuration
    methods : sequence of str
        Keys of ``estimators`` or ``"grid"`` (:func:`method_solver`).
    estimators : dict
        :func:`study_estimators`.
    sensitivity : bool
        Also the label sensitivity of each configuration and the first-order error of
        its rendered contours (:mod:`epiopt.estimation.sensitivity`), uncalibrated
        (``"nlp"``) and calibrated (``"nlp-cal"``).
    progress : callable, optional
        Called once per configuration.

    Returns
    -------
    dict
        ``exact``, ``image``: per method :func:`score_columns`; per configuration
        ``image_contour_error_px`` (:func:`epiopt.pipeline.contour_errors` of both views),
        ``image_n_ctrl`` and ``order_rule_ok`` (whether the left-to-right rule pairs the
        contours as the scene does), None when the image contours failed; with
        ``sensitivity`` also ``sensitivity_deg_per_px`` and ``first_order_deg`` (NaN when
        the image contours failed).
    """
    res = {"exact": {m: [] for m in methods}, "image": {m: [] for m in methods},
           "image_contour_error_px": [], "image_n_ctrl": [], "order_rule_ok": []}
    if sensitivity:
        res["sensitivity_deg_per_px"] = {"nlp": [], "nlp-cal": []}
        res["first_order_deg"] = {"nlp": [], "nlp-cal": []}
    for c in configs:
        cam = c.scene.camera
        truth = inverse_displacements(cam, c.actual, c.desired)
        jac = {}
        if sensitivity:
            for m in ("nlp", "nlp-cal"):
                jac[m] = label_jacobian(c.scene, c.actual, c.desired,
                                        calibrated=m == "nlp-cal")
                res["sensitivity_deg_per_px"][m].append(label_sensitivity(jac[m]))
        sa = exact_splines(c.scene, c.actual)
        sd = exact_splines(c.scene, c.desired)
        for m in methods:
            res["exact"][m].append(timed_score(method_solver(estimators, m, sa, sd, cam),
                                               truth, cam.fu))
        try:
            views = two_view_contours(c.scene, c.actual, c.desired, "image", order="scene")
            fitted = views.fit()
            ia, id_ = fitted.splines_a, fitted.splines_d
        except EpioptError as exc:
            for key in ("image_contour_error_px", "image_n_ctrl", "order_rule_ok"):
                res[key].append(None)
            if sensitivity:
                for m in ("nlp", "nlp-cal"):
                    res["first_order_deg"][m].append(math.nan)
            for m in methods:
                res["image"][m].append(failed_score(f"contours: {exc}"))
        else:
            res["image_contour_error_px"].append(
                contour_errors(c.scene, c.actual, views.points_a)
                + contour_errors(c.scene, c.desired, views.points_d))
            res["image_n_ctrl"].append([s.n_ctrl for s in ia + id_])
            res["order_rule_ok"].append(views.info["rule_agrees"])
            if sensitivity:
                for m in ("nlp", "nlp-cal"):
                    res["first_order_deg"][m].append(first_order_error(jac[m], ia, id_))
            for m in methods:
                res["image"][m].append(timed_score(method_solver(estimators, m, ia, id_, cam),
                                                   truth, cam.fu))
        _tick(progress)
    for src in ("exact", "image"):
        res[src] = {m: score_columns(v) for m, v in res[src].items()}
    return res


def grid_study(configs, resolutions, nlp_exact: dict, *,
               progress: Callable[[], None] | None = None) -> dict:
    """The grid search at each resolution (degrees) on the exact contours, beside the NLP.

    ``nlp_exact`` is the ``"exact"`` ``"nlp"`` block of :func:`accuracy_study` on the
    same configurations (its first ``len(configs)`` entries are used). Returns
    ``resolutions_deg``, (n, k) arrays ``err`` (degrees) and ``time_s``, and the NLP's
    ``nlp_err`` and ``nlp_time_s``; :func:`grid_vs_nlp` reads the ratios off them.
    """
    err = np.full((len(configs), len(resolutions)), np.nan)
    tim = np.full_like(err, np.nan)
    for i, c in enumerate(configs):
        cam = c.scene.camera
        truth = inverse_displacements(cam, c.actual, c.desired)
        sa = exact_splines(c.scene, c.actual)
        sd = exact_splines(c.scene, c.desired)
        for j, res in enumerate(resolutions):
            def solve(res=res, sa=sa, sd=sd, pp=cam.principal_point):
                return grid_search(sa, sd, pp, resolution=res)
            r = timed_score(solve, truth, cam.fu)
            err[i, j], tim[i, j] = r.err, r.time_s
        _tick(progress)
    n = len(configs)
    return {"resolutions_deg": list(resolutions), "err": err, "time_s": tim,
            "nlp_err": np.array(nlp_exact["err"][:n], float),
            "nlp_time_s": np.array(nlp_exact["time_s"][:n], float)}


def noise_study(configs, sigmas, estimators: dict, seed, *,
                progress: Callable[[], None] | None = None) -> dict:
    """The error against Gaussian contour-point noise (pixels) added before the fit.

    For each curve of :data:`NOISE_CURVES`: the rendered contours (paired through the
    scene) or the dense exact samples of each configuration, with noise of standard
    deviation ``sigma`` from ``numpy.random.default_rng([seed, i, j, k])``, fitted and
    estimated. Returns ``sigmas_px`` and per curve ``"<contours>/<method>"`` an (n, k)
    array of errors (degrees; :data:`FAILURE_DEG` where the contours or the fit failed).
    """
    out = {"sigmas_px": list(sigmas)}
    for src, m in NOISE_CURVES:
        out[f"{src}/{m}"] = np.full((len(configs), len(sigmas)), FAILURE_DEG)
    for i, c in enumerate(configs):
        cam = c.scene.camera
        truth = inverse_displacements(cam, c.actual, c.desired)
        pts = {"exact": two_view_contours(c.scene, c.actual, c.desired, "exact")}
        try:
            pts["image"] = two_view_contours(c.scene, c.actual, c.desired, "image",
                                             order="scene")
        except EpioptError:
            pts["image"] = None
        for j, s in enumerate(sigmas):
            for k, src in enumerate(("image", "exact")):
                if pts[src] is None:
                    continue
                rng = np.random.default_rng([seed, i, j, k])
                try:
                    fitted = pts[src].fit(noise_px=s, rng=rng)
                except EpioptError:
                    continue
                for src2, m in NOISE_CURVES:
                    if src2 == src:
                        r = timed_score(method_solver(estimators, m, fitted.splines_a,
                                                      fitted.splines_d, cam), truth, cam.fu)
                        out[f"{src}/{m}"][i, j] = r.err
        _tick(progress)
    return out


def warm_start_study(estimator, poses, *, frame_rate_hz: float, scene=None, desired=None,
                     progress: Callable[[], None] | None = None) -> dict:
    """Warm-started solves along a path of poses, and cold solves of the same frames.

    The exact contours (:func:`exact_splines`) of ``scene`` (default: the package's
    default scene) at each pose against the ``desired`` view (default: the paper's
    goal); every frame warm-started from the previous estimate when that succeeded.
    Returns per frame ``warm_time_s``, ``warm_err``, ``warm_used``, ``warm_success``,
    ``cold_time_s``, ``cold_err``, ``cold_success``, ``cold_ambiguous`` and
    ``dist_to_goal_m``, with ``frame_rate_hz`` and ``n_frames``.
    """
    scene = default_scene() if scene is None else scene
    desired = paper_poses()["desired"] if desired is None else desired
    cam = scene.camera
    pp = cam.principal_point
    sd = exact_splines(scene, desired)
    frames = [exact_splines(scene, p) for p in poses]
    r0 = estimator.solve(frames[0], sd, pp)  # warm-up, untimed: builds the warm solver
    estimator.solve(frames[0], sd, pp, warm_start=r0)
    rec = {k: [] for k in ("warm_time_s", "warm_err", "warm_used", "warm_success",
                           "cold_time_s", "cold_err", "cold_success", "cold_ambiguous",
                           "dist_to_goal_m")}
    prev = None
    for pose, sa in zip(poses, frames):
        truth = inverse_displacements(cam, pose, desired)
        if prev is not None and prev.success:
            def solve(sa=sa, prev=prev):
                return estimator.solve(sa, sd, pp, warm_start=prev)
        else:
            def solve(sa=sa):
                return estimator.solve(sa, sd, pp)
        r = timed_score(solve, truth, cam.fu)
        prev = r.result
        rec["warm_time_s"].append(r.time_s)
        rec["warm_err"].append(r.err)
        rec["warm_used"].append(r.warm)
        rec["warm_success"].append(r.success)
        c = timed_score(lambda sa=sa: estimator.solve(sa, sd, pp), truth, cam.fu)
        rec["cold_time_s"].append(c.time_s)
        rec["cold_err"].append(c.err)
        rec["cold_success"].append(c.success)
        rec["cold_ambiguous"].append(c.ambiguous)
        rec["dist_to_goal_m"].append(math.hypot(pose.x - desired.x, pose.y - desired.y))
        _tick(progress)
    rec["frame_rate_hz"] = frame_rate_hz
    rec["n_frames"] = len(poses)
    return rec


def approach_study(configs, thetas_deg, estimators: dict, *,
                   progress: Callable[[], None] | None = None) -> dict:
    """Errors as the actual camera approaches the desired one along its circle (p = 1).

    For symmetric configurations (:func:`epiopt.configurations.make_configurations` with
    ``symmetric=True``): the actual camera at ``theta`` degrees before the desired one
    on the circle (on the configuration's side), where every object is usable
    (:func:`epiopt.configurations.accepts`); exact contours; the methods of
    :data:`APPROACH_METHODS`. Returns ``theta_deg``, (n, k) ``dist_m`` and
    ``de_true_px`` (NaN where not usable), and per method (n, k) ``err``, ``success``,
    ``time_s`` and ``reason``.
    """
    shape = (len(configs), len(thetas_deg))
    out = {"theta_deg": list(thetas_deg), "dist_m": np.full(shape, np.nan),
           "de_true_px": np.full(shape, np.nan)}
    for m in APPROACH_METHODS:
        out[m] = {"err": np.full(shape, np.nan), "success": np.zeros(shape, bool),
                  "time_s": np.full(shape, np.nan), "reason": [[""] * len(thetas_deg)
                                                              for _ in configs]}
    for i, c in enumerate(configs):
        cam = c.scene.camera
        sd = exact_splines(c.scene, c.desired)
        sgn = math.copysign(1.0, c.theta_deg)
        for j, th in enumerate(thetas_deg):
            actual = circular_pose(math.radians(c.phi_d_deg - sgn * th), c.r_des)
            if not accepts(c.scene, actual):
                continue
            truth = inverse_displacements(cam, actual, c.desired)
            out["dist_m"][i, j] = math.hypot(actual.x - c.desired.x, actual.y - c.desired.y)
            out["de_true_px"][i, j] = abs(1.0 / truth[0]) if truth[0] != 0 else math.inf
            sa = exact_splines(c.scene, actual)
            for m in APPROACH_METHODS:
                r = timed_score(method_solver(estimators, m, sa, sd, cam), truth, cam.fu)
                out[m]["err"][i, j] = r.err
                out[m]["success"][i, j] = r.success
                out[m]["time_s"][i, j] = r.time_s
                out[m]["reason"][i][j] = r.reason
        _tick(progress)
    return out


def grid_vs_nlp(g: dict) -> dict:
    """The two grid-vs-NLP ratios of a :func:`grid_study`, read off its median curve.

    The grid's median error and wall time per resolution form a curve; on it (log-log
    interpolation) are read the grid's error at the NLP's median wall time and the time
    the grid needs to reach the NLP's median error (a bound, named in the ``*_kind``
    entries, when the curve does not reach it; then also a power-law extrapolation of
    its last three points when it falls).

    Returns
    -------
    dict
        ``grid_median_err_deg``, ``grid_median_time_s``, ``nlp_median_err_deg``,
        ``nlp_median_time_s``, ``grid_err_at_nlp_time_deg`` (and ``_kind``),
        ``error_ratio_at_equal_time``, ``grid_time_to_nlp_err_s`` (and ``_kind``),
        ``time_ratio_to_nlp_accuracy``, and possibly ``grid_error_time_slope``,
        ``grid_time_to_nlp_err_extrapolated_s``.
    """
    med_e = np.median(np.where(np.isnan(g["err"]), FAILURE_DEG, g["err"]), axis=0)
    med_t = np.nanmedian(g["time_s"], axis=0)
    nlp_e = float(np.median(g["nlp_err"]))
    nlp_t = float(np.nanmedian(g["nlp_time_s"]))
    order = np.argsort(med_t)
    t_s, e_s = med_t[order], np.maximum(med_e[order], 1e-12)
    out = {"grid_median_err_deg": med_e, "grid_median_time_s": med_t,
           "nlp_median_err_deg": nlp_e, "nlp_median_time_s": nlp_t}
    # 1. the grid's median error at the NLP's wall time
    if nlp_t <= t_s[0]:
        e_at = float(e_s[0])
        out["grid_err_at_nlp_time_kind"] = ("lower bound: the coarsest grid tried is already "
                                            "slower than the NLP")
    elif nlp_t >= t_s[-1]:
        e_at = float(e_s[-1])
        out["grid_err_at_nlp_time_kind"] = "upper bound: the finest grid is faster than the NLP"
    else:
        e_at = float(np.exp(np.interp(math.log(nlp_t), np.log(t_s), np.log(e_s))))
        out["grid_err_at_nlp_time_kind"] = "interpolated"
    out["grid_err_at_nlp_time_deg"] = e_at
    out["error_ratio_at_equal_time"] = e_at / max(nlp_e, 1e-12)
    # 2. the grid's time to reach the NLP's median error
    reached = np.flatnonzero(e_s <= nlp_e)
    if reached.size and reached[0] == 0:
        t_reach = float(t_s[0])
        out["grid_time_to_nlp_err_kind"] = "upper bound: the coarsest grid already reaches it"
    elif reached.size:
        j = int(reached[0])
        le, lt = np.log(e_s[j - 1:j + 1]), np.log(t_s[j - 1:j + 1])
        frac = (math.log(max(nlp_e, 1e-12)) - le[0]) / (le[1] - le[0])
        t_reach = float(np.exp(lt[0] + frac * (lt[1] - lt[0])))
        out["grid_time_to_nlp_err_kind"] = "interpolated"
    else:
        t_reach = float(t_s[-1])
        out["grid_time_to_nlp_err_kind"] = ("lower bound: the finest grid tried is still less "
                                            "accurate than the NLP")
        tail = slice(max(len(t_s) - 3, 0), len(t_s))
        if len(t_s) >= 2:
            slope, icpt = np.polyfit(np.log(t_s[tail]), np.log(e_s[tail]), 1)
            out["grid_error_time_slope"] = float(slope)
            if slope < 0:
                out["grid_time_to_nlp_err_extrapolated_s"] = float(
                    math.exp((math.log(max(nlp_e, 1e-12)) - icpt) / slope))
    out["grid_time_to_nlp_err_s"] = t_reach
    out["time_ratio_to_nlp_accuracy"] = t_reach / nlp_t
    return out


def noise_growth(sigmas, errors) -> dict:
    """Median errors per noise level and their growth per pixel of noise.

    ``errors`` is (n, k) for the ``k`` values of ``sigmas`` (pixels). ``deg_per_px``: the
    least-squares slope through the origin of the median's excess over the noise-free
    median (when ``sigmas[0] == 0``) against ``sigma > 0``.
    """
    s = np.asarray(sigmas, float)
    med = np.median(np.asarray(errors, float), axis=0)
    sel = s > 0
    base = med[0] if s[0] == 0 else 0.0
    slope = float(np.sum(s[sel] * (med[sel] - base)) / np.sum(s[sel] ** 2)) \
        if sel.any() else math.nan
    return {"median_deg": med, "deg_per_px": slope}


def percentiles(values) -> dict:
    """``median``, ``p10`` and ``p90`` of the finite values (``None`` counts as missing)."""
    v = _floats(values)
    v = v[np.isfinite(v)]
    if not v.size:
        return {"median": math.nan, "p10": math.nan, "p90": math.nan}
    return {"median": float(np.median(v)), "p10": float(np.percentile(v, 10)),
            "p90": float(np.percentile(v, 90))}


# ------------------------------------------------------------ the estimation benchmark: targets
#: The targets of the estimation benchmark (``experiments/bench_estimation.py``), checked
#: on the values of its target method and set (``data["values"]``); upper bounds except
#: :data:`TARGETS_AT_LEAST`.
ESTIMATION_TARGETS = {
    "exact_median_deg": 0.01, "exact_gross_frac": 0.01,
    "image_median_deg": 0.3, "image_p95_deg": 2.0, "image_gross_frac": 0.02,
    "grid_error_ratio_at_equal_time": 10.0, "grid_time_ratio_to_nlp_accuracy": 30.0,
    "warm_median_ms": 5.0, "cold_median_ms": 50.0,
}
#: Targets that are lower bounds (the others are upper bounds).
TARGETS_AT_LEAST = ("grid_error_ratio_at_equal_time", "grid_time_ratio_to_nlp_accuracy")
#: Targets checked in --quick mode (the others need the full run, see the script).
# --quick (4 configurations, run by the test suite) checks what 4 configurations can
# show, and no timing (the suite runs on loaded machines; speed targets belong to the full
# run): the image-contour targets are statistics over the full 200-configuration set and
# are checked in full mode only (where, uncalibrated, they are not met: see the README).
TARGETS_QUICK = ("exact_median_deg",)


def _float_array(x) -> np.ndarray:
    """A JSON list (of lists) as a float array, None as nan."""
    a = np.array(x, dtype=object)
    return np.where(a == None, np.nan, a).astype(float)  # noqa: E711


def _fmt(x, fmt=".3g") -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "n/a"
    if isinstance(x, float) and math.isinf(x):
        return "inf"
    return format(x, fmt)


def _met(key: str, value, limit) -> bool:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return False
    return value >= limit if key in TARGETS_AT_LEAST else value <= limit


def _spread(p: dict) -> str:
    """``median (p10-p90)`` of a :func:`percentiles` record."""
    return f"{_fmt(p['median'])} ({_fmt(p['p10'])}-{_fmt(p['p90'])})"


def missed_targets(data: dict) -> list[str]:
    """The estimation benchmark's checked targets (``data["checked"]``) that its values miss."""
    v, t = data["values"], data["targets"]
    return [f"{k} = {_fmt(v[k])} (target {'>=' if k in TARGETS_AT_LEAST else '<='} {t[k]:g})"
            for k in data["checked"] if not _met(k, v[k], t[k])]


def summary_table(data: dict) -> str:
    """summary.md of the estimation benchmark: its sets, studies and targets, as text."""
    lines = ["# bench_estimation" + (" (quick)" if data.get("quick") else ""), "",
             f"Error: {data['settings']['error']}; a failed estimate counts as "
             f"{FAILURE_DEG:g} deg; gross = above {GROSS_DEG:g} deg.", "",
             "| set | contours / method | n | median (deg) | p95 (deg) | gross | failed | "
             "gross, truth among the minima | ambiguous | median time (ms) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for name in ("near", "general", "paper-objects", "symmetric"):
        for key, s in data["summary"].get(name, {}).items():
            lines.append(f"| {name} | {key} | {s['n']} | {_fmt(s['median_deg'])} | "
                         f"{_fmt(s['p95_deg'])} | {100 * s['gross_frac']:.1f} % | "
                         f"{s['failed']} | {s['gross_truth_in_minima']} | {s['ambiguous']} | "
                         f"{_fmt(s['median_time_ms'])} |")
    rule = [x for x in data["general"]["order_rule_ok"] if x is not None]
    lines += ["", f"Image contours are paired with the objects through the scene (known "
              f"correspondence); the left-to-right rule of epiopt.imaging.match_contours "
              f"would have paired them wrongly in {sum(1 for x in rule if not x)} of "
              f"{len(rule)} general configurations (objects swapping sides between views)."]
    sens = data["sensitivity_deg_per_px"]
    ce = data["image_contour_error_px"]
    lines += ["", "Conditioning (general set, exact tangents): epipole-direction error per "
              "pixel of tangent-label error, median (10th-90th percentile): uncalibrated "
              f"{_spread(sens['nlp'])} deg/px, calibrated {_spread(sens['nlp-cal'])} deg/px. "
              "Extracted image contours vs the exact "
              f"conics: RMS distance {_fmt(ce['rms_median'])} px (median; max "
              f"{_fmt(ce['rms_max'])}), mean signed {_fmt(ce['mean_signed_median'])} px."]
    sn = data.get("sensitivity_deg_per_px_near")
    if sn:
        lines += ["", "Conditioning of the 'near' set (objects within "
                  f"{data['settings']['near_radius_m']:g} m of the point both optical axes "
                  f"meet): uncalibrated {_spread(sn['nlp'])} deg/px, calibrated "
                  f"{_spread(sn['nlp-cal'])} deg/px."]
    fo = data.get("first_order_deg")
    if fo:
        lines += ["", "What the contours allow (first order): the label errors of the "
                  "rendered contours' outer tangents from the TRUE epipoles, propagated "
                  "through the linearised label equations (any estimator that finds the "
                  "minimum nearest the truth has this error). Median (10th-90th "
                  "percentile), and the fraction above 5 deg, vs what the NLP got:"]
        for name in ("near", "general"):
            for m in ("nlp", "nlp-cal"):
                f, got = fo[name][m], data["summary"][name][f"image/{m}"]
                lines.append(f"  {name:8s} {m:8s}: predicted {_spread(f)} deg, "
                             f"{100 * f['gross_frac']:.1f} % above 5 deg; NLP median "
                             f"{_fmt(got['median_deg'])} deg, {100 * got['gross_frac']:.1f} "
                             "% gross")
    sp = data.get("sensitivity_deg_per_px_paper_objects")
    if sp:
        lines += ["", "Sets: 'near' (the accuracy targets are checked here) and 'general' "
                  "(reported; the exact and timing figures of the grid, warm-start and "
                  "noise studies come from it): two rugby-ball-like prolate spheroids, "
                  "'near' within "
                  f"{data['settings']['near_radius_m']:g} m of the point both optical axes "
                  "meet, 'general' at 0.8-3 m along the desired camera's view (the paper's "
                  "own objects, 0.8 m from the centre of its 1 m circle, are at about 1.7 "
                  "m); 'symmetric': drawn like 'general' with p = 1; 'paper-objects' "
                  "(reported, not checked): the paper's football + sphere, just determined "
                  "uncalibrated (a sphere gives one condition on the epipoles, see "
                  "data.json settings.object_sets_why). Its conditioning: uncalibrated "
                  f"{_spread(sp['nlp'])} deg/px, calibrated "
                  f"{_fmt(sp['nlp-cal']['median'])} deg/px."]
    r = data["grid"]["ratios"]
    extra = ""
    if "grid_time_to_nlp_err_extrapolated_s" in r:
        extra = (f"; power-law extrapolation of the last points: "
                 f"{_fmt(r['grid_time_to_nlp_err_extrapolated_s'])} s")
    lines += ["", f"Grid search vs NLP (exact contours, the same {len(data['grid']['err'])} "
              f"configurations): NLP median {_fmt(r['nlp_median_err_deg'])} deg in "
              f"{_fmt(1e3 * r['nlp_median_time_s'])} ms; the grid at that time "
              f"{_fmt(r['grid_err_at_nlp_time_deg'])} deg ({r['grid_err_at_nlp_time_kind']}), "
              f"ratio {_fmt(r['error_ratio_at_equal_time'])}; the grid's time to the NLP's "
              f"error {_fmt(r['grid_time_to_nlp_err_s'])} s ({r['grid_time_to_nlp_err_kind']}"
              f"{extra}), ratio {_fmt(r['time_ratio_to_nlp_accuracy'])}."]
    n = data["noise"]
    lines += ["", "Error vs contour-point noise (median deg) at sigma = "
              + ", ".join(_fmt(s) for s in n["sigmas_px"]) + " px:"]
    for k, f in n["fits"].items():
        lines.append(f"  {k:14s}: " + ", ".join(_fmt(x) for x in _floats(f["median_deg"]))
                     + f"   ({_fmt(f['deg_per_px'])} deg per px)")
    w = data["warm"]
    wt, ct = _floats(w["warm_time_s"]) * 1e3, _floats(w["cold_time_s"]) * 1e3
    used = np.array(w["warm_used"], bool)
    lines += ["", f"Trajectory ({w['n_frames']} frames at {w['frame_rate_hz']:g} frames/s, "
              f"exact contours): warm-started median "
              f"{_fmt(float(np.median(wt[used])) if used.any() else math.nan)} ms "
              f"({int(used.sum())} warm frames), cold median {_fmt(float(np.median(ct)))} "
              f"ms; largest error warm {_fmt(float(np.nanmax(_floats(w['warm_err']))))} deg, "
              f"cold {_fmt(float(np.nanmax(_floats(w['cold_err']))))} deg "
              f"({int(np.sum(_floats(w['cold_err']) > GROSS_DEG))} cold frames gross)."]
    a = data["approach"]
    lines += ["", "Approach to the goal (symmetric set, exact contours, p = 1), median error "
              "(deg) / successes at theta = " + ", ".join(_fmt(t) for t in a["theta_deg"])
              + " deg:"]
    for m in APPROACH_METHODS:
        e = _float_array(a[m]["err"])
        meds = [_fmt(float(np.median(col[~np.isnan(col)]))) if np.any(~np.isnan(col))
                else "n/a" for col in e.T]
        ok = np.array(a[m]["success"], bool)
        lines.append(f"  {m:10s}: " + ", ".join(meds) + f"   (successes {int(ok.sum())} of "
                     f"{int(np.sum(~np.isnan(e)))})")
    vc = data["values_calibrated"]
    vg, vgc = data.get("values_general", {}), data.get("values_general_calibrated", {})
    tset = data["settings"].get("target_set", "general")
    lines += ["", f"| target ({data['settings']['target_method']}, set '{tset}') | value | "
              "limit | checked | met | nlp-cal | 'general': nlp (met) | 'general': nlp-cal |",
              "|---|---|---|---|---|---|---|---|"]
    for k, lim in data["targets"].items():
        v = data["values"][k]
        cal = _fmt(vc[k]) if k in vc else ""
        gen = (f"{_fmt(vg[k])} ({'yes' if _met(k, vg[k], lim) else 'no'})" if k in vg else "")
        genc = _fmt(vgc[k]) if k in vgc else ""
        lines.append(f"| {k} | {_fmt(v)} | {'>=' if k in TARGETS_AT_LEAST else '<='} {lim:g} | "
                     f"{'yes' if k in data['checked'] else 'full run only'} | "
                     f"{'yes' if _met(k, v, lim) else 'NO'} | {cal} | {gen} | {genc} |")
    lines.append(f"\nwall time {data['wall_time_s']:.0f} s")
    return "\n".join(lines)
