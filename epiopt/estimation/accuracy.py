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
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ..errors import EpioptError
from ..geometry import baseline_angle_error

__all__ = [
    "FAILURE_DEG",
    "GROSS_DEG",
    "Score",
    "error_summary",
    "failed_score",
    "row_summary",
    "score",
    "scored_row",
    "timed_score",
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

    Parameters
    ----------
    result : EstimationResult
    truth : (float, float)
        True ``(rho_a, rho_d)``, 1/pixel.
    fu : float
        Focal length, pixels.
    time_s : float
        Wall time of the solve, seconds.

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
