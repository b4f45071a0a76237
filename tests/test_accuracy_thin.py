"""Rows and summaries of scored estimates (epiopt.estimation.accuracy), against angles here."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from epiopt.estimation.accuracy import row_summary, scored_row

FU = 900.0


def angle_deg(rho, rho_true):
    """Angle between the baseline lines of two epipoles (independent of epiopt)."""
    d = abs(math.atan2(1.0, FU * rho) - math.atan2(1.0, FU * rho_true)) % math.pi
    return math.degrees(min(d, math.pi - d))


def result(rho_a, rho_d, success=True, ambiguous=False):
    m = SimpleNamespace(rho_a=rho_a, rho_d=rho_d, objective=1e-9)
    return SimpleNamespace(rho_a=rho_a, rho_d=rho_d, success=success, reason="why",
                           ambiguous=ambiguous, warm=False, n_starts_run=4, minima=[m])


def test_scored_row_has_the_errors_of_both_cameras():
    row = scored_row(result(1.1e-3, -2.3e-3), (1e-3, -2e-3), FU, 0.25)
    assert row["err_a_deg"] == pytest.approx(angle_deg(1.1e-3, 1e-3))
    assert row["err_d_deg"] == pytest.approx(angle_deg(-2.3e-3, -2e-3))
    assert row["err_deg"] == max(row["err_a_deg"], row["err_d_deg"])
    assert (row["true_rho_a"], row["true_rho_d"], row["time_s"]) == (1e-3, -2e-3, 0.25)
    assert row["minima"] == [{"rho_a": 1.1e-3, "rho_d": -2.3e-3, "objective": 1e-9}]
    assert row["success"] and row["n_minima"] == 1 and row["reason"] == "why"
    failed = scored_row(result(1.1e-3, -2.3e-3, success=False), (1e-3, -2e-3), FU)
    assert failed["err_deg"] is None and failed["err_a_deg"] is None
    assert math.isnan(failed["time_s"])


def test_row_summary_counts_a_failure_as_ninety_degrees():
    truth = (1e-3, -2e-3)
    rows = [scored_row(result(1e-3 * (1 + k / 10), -2e-3, ambiguous=k == 1), truth, FU,
                       time_s=k) for k in range(4)]
    rows.append(scored_row(result(0.0, 0.0, success=False), truth, FU, time_s=9.0))
    errs = [angle_deg(1e-3 * (1 + k / 10), 1e-3) for k in range(4)]
    s = row_summary(rows)
    assert s["n_pairs"] == 5 and s["n_failed"] == 1 and s["n_ambiguous"] == 1
    assert s["median_deg"] == pytest.approx(np.median(errs + [90.0]))
    assert s["median_successful_deg"] == pytest.approx(np.median(errs))
    assert s["max_deg"] == 90.0 and s["median_time_s"] == 2.0
    assert s["p75_deg"] == pytest.approx(np.percentile(errs + [90.0], 75))
    assert s["n_within_2deg"] == sum(e <= 2.0 for e in errs)
    assert row_summary(rows, within_deg=1.0)["n_within_1deg"] == sum(e <= 1.0 for e in errs)
