"""Scoring estimates (epiopt.estimation.accuracy) against an angle computed here."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from epiopt.errors import EstimationError
from epiopt.estimation.accuracy import (
    FAILURE_DEG,
    GROSS_DEG,
    error_summary,
    failed_score,
    score,
    timed_score,
)

FU = 400.0


def angle_deg(rho, rho_true):
    """Angle between the baseline lines of two epipoles (independent of epiopt)."""
    d = abs(math.atan2(1.0, FU * rho) - math.atan2(1.0, FU * rho_true)) % math.pi
    return math.degrees(min(d, math.pi - d))


def result(rho_a, rho_d, success=True, minima=()):
    return SimpleNamespace(rho_a=rho_a, rho_d=rho_d, success=success, reason="r",
                           ambiguous=False, warm=True, n_starts_run=3, minima=list(minima))


def test_score_is_the_larger_camera_error():
    truth = (1e-3, -2e-3)
    other = SimpleNamespace(rho_a=1.01e-3, rho_d=-2.0e-3)
    s = score(result(1.2e-3, -2.1e-3, minima=[other]), truth, FU, time_s=0.5)
    assert s.err_a == pytest.approx(angle_deg(1.2e-3, 1e-3))
    assert s.err_d == pytest.approx(angle_deg(-2.1e-3, -2e-3))
    assert s.err == max(s.err_a, s.err_d) and s.success and s.warm and s.time_s == 0.5
    assert s.truth_in_minima and s.n_minima == 1 and s.n_starts == 3
    assert "result" not in s.record() and s.record()["err"] == s.err


def test_failures_count_as_ninety_degrees():
    s = score(result(1.2e-3, -2.1e-3, success=False), (1e-3, -2e-3), FU)
    assert s.err == FAILURE_DEG == 90.0 and not s.success
    f = failed_score("contours: none")
    assert f.err == FAILURE_DEG and math.isnan(f.err_a) and f.reason == "contours: none"

    def raises():
        raise EstimationError("ill-posed")

    t = timed_score(raises, (1e-3, -2e-3), FU)
    assert t.err == FAILURE_DEG and t.reason == "error: ill-posed" and t.time_s >= 0


def test_error_summary():
    errs = [0.1, 0.2, None, 7.0, float("nan"), 0.3]
    s = error_summary(errs, times=[0.01, 0.02, None, 0.03, 0.04, 0.05],
                      ambiguous=[1, 0, 0, 0, 0, 1], success=[1, 1, 0, 1, 0, 1],
                      truth_in_minima=[0, 0, 1, 1, 0, 0])
    e = np.array([0.1, 0.2, 90.0, 7.0, 90.0, 0.3])
    assert s["n"] == 6 and s["median_deg"] == pytest.approx(np.median(e))
    assert s["p95_deg"] == pytest.approx(np.percentile(e, 95))
    assert s["gross_frac"] == pytest.approx(np.mean(e > GROSS_DEG)) == pytest.approx(0.5)
    assert s["median_time_ms"] == pytest.approx(30.0)
    assert s["ambiguous"] == 2 and s["failed"] == 2 and s["gross_truth_in_minima"] == 2
