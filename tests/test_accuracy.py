"""Scoring estimates (epiopt.accuracy) against an angle computed here."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from epiopt.accuracy import (
    ESTIMATION_TARGETS,
    FAILURE_DEG,
    GROSS_DEG,
    TARGETS_AT_LEAST,
    TARGETS_QUICK,
    accuracy_study,
    approach_study,
    error_summary,
    failed_score,
    grid_study,
    grid_vs_nlp,
    missed_targets,
    noise_growth,
    percentiles,
    row_summary,
    score,
    scored_row,
    study_estimators,
    timed_score,
    warm_start_study,
)
from epiopt.configurations import general_motion_poses, make_configurations
from epiopt.errors import EstimationError
from epiopt.scene import default_scene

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


# ------------------------------------------------------------
# Rows, summaries and studies of scored estimates (epiopt.accuracy).

FU_RING = 900.0


def ring_angle_deg(rho, rho_true):
    """Angle between the baseline lines of two epipoles (independent of epiopt)."""
    d = abs(math.atan2(1.0, FU_RING * rho) - math.atan2(1.0, FU_RING * rho_true)) % math.pi
    return math.degrees(min(d, math.pi - d))


def row_result(rho_a, rho_d, success=True, ambiguous=False):
    m = SimpleNamespace(rho_a=rho_a, rho_d=rho_d, objective=1e-9)
    return SimpleNamespace(rho_a=rho_a, rho_d=rho_d, success=success, reason="why",
                           ambiguous=ambiguous, warm=False, n_starts_run=4, minima=[m])


def test_scored_row_has_the_errors_of_both_cameras():
    row = scored_row(row_result(1.1e-3, -2.3e-3), (1e-3, -2e-3), FU_RING, 0.25)
    assert row["err_a_deg"] == pytest.approx(ring_angle_deg(1.1e-3, 1e-3))
    assert row["err_d_deg"] == pytest.approx(ring_angle_deg(-2.3e-3, -2e-3))
    assert row["err_deg"] == max(row["err_a_deg"], row["err_d_deg"])
    assert (row["true_rho_a"], row["true_rho_d"], row["time_s"]) == (1e-3, -2e-3, 0.25)
    assert row["minima"] == [{"rho_a": 1.1e-3, "rho_d": -2.3e-3, "objective": 1e-9}]
    assert row["success"] and row["n_minima"] == 1 and row["reason"] == "why"
    failed = scored_row(row_result(1.1e-3, -2.3e-3, success=False), (1e-3, -2e-3), FU_RING)
    assert failed["err_deg"] is None and failed["err_a_deg"] is None
    assert math.isnan(failed["time_s"])


def test_row_summary_counts_a_failure_as_ninety_degrees():
    truth = (1e-3, -2e-3)
    rows = [scored_row(row_result(1e-3 * (1 + k / 10), -2e-3, ambiguous=k == 1), truth, FU_RING,
                       time_s=k) for k in range(4)]
    rows.append(scored_row(row_result(0.0, 0.0, success=False), truth, FU_RING, time_s=9.0))
    errs = [ring_angle_deg(1e-3 * (1 + k / 10), 1e-3) for k in range(4)]
    s = row_summary(rows)
    assert s["n_pairs"] == 5 and s["n_failed"] == 1 and s["n_ambiguous"] == 1
    assert s["median_deg"] == pytest.approx(np.median(errs + [90.0]))
    assert s["median_successful_deg"] == pytest.approx(np.median(errs))
    assert s["max_deg"] == 90.0 and s["median_time_s"] == 2.0
    assert s["p75_deg"] == pytest.approx(np.percentile(errs + [90.0], 75))
    assert s["n_within_2deg"] == sum(e <= 2.0 for e in errs)
    assert row_summary(rows, within_deg=1.0)["n_within_1deg"] == sum(e <= 1.0 for e in errs)


# ---------------------------------------------------------------- the studies' arithmetic


def power_law_grid(times, nlp_err, nlp_time, c=1e-3):
    """A grid study whose error is exactly c / t at every resolution (3 configurations)."""
    t = np.asarray(times, float)
    return {"err": np.tile(c / t, (3, 1)), "time_s": np.tile(t, (3, 1)),
            "nlp_err": np.full(3, nlp_err), "nlp_time_s": np.full(3, nlp_time)}


def test_grid_ratios_read_off_a_power_law():
    r = grid_vs_nlp(power_law_grid([1e-3, 1e-2, 1e-1, 1.0], 1e-2, 3e-3))
    assert r["grid_err_at_nlp_time_kind"] == "interpolated"
    assert r["grid_err_at_nlp_time_deg"] == pytest.approx(1e-3 / 3e-3, rel=1e-9)
    assert r["error_ratio_at_equal_time"] == pytest.approx(1e-3 / 3e-3 / 1e-2, rel=1e-9)
    assert r["grid_time_to_nlp_err_kind"] == "interpolated"
    assert r["grid_time_to_nlp_err_s"] == pytest.approx(0.1, rel=1e-9)
    assert r["time_ratio_to_nlp_accuracy"] == pytest.approx(0.1 / 3e-3, rel=1e-9)
    # the finest grid is still less accurate than the NLP: a bound and an extrapolation
    b = grid_vs_nlp(power_law_grid([1e-3, 1e-2, 1e-1], 1e-4, 3e-3))
    assert b["grid_time_to_nlp_err_kind"].startswith("lower bound")
    assert b["grid_time_to_nlp_err_s"] == pytest.approx(0.1)
    assert b["grid_error_time_slope"] == pytest.approx(-1.0)
    assert b["grid_time_to_nlp_err_extrapolated_s"] == pytest.approx(10.0, rel=1e-9)
    # a coarsest grid already slower than the NLP: a lower bound on its error
    c = grid_vs_nlp(power_law_grid([1e-2, 1e-1], 1e-4, 1e-3))
    assert c["grid_err_at_nlp_time_kind"].startswith("lower bound")
    assert c["grid_err_at_nlp_time_deg"] == pytest.approx(0.1)


def test_noise_growth_is_the_slope_of_the_excess():
    sigmas = [0.0, 0.1, 0.5, 1.0]
    errs = np.array([[0.2 + 3.0 * s for s in sigmas], [0.4 + 3.0 * s for s in sigmas],
                     [0.3 + 3.0 * s for s in sigmas]])
    g = noise_growth(sigmas, errs)
    np.testing.assert_allclose(g["median_deg"], [0.3 + 3.0 * s for s in sigmas])
    assert g["deg_per_px"] == pytest.approx(3.0)
    assert math.isnan(noise_growth([0.0], [[1.0]])["deg_per_px"])


def test_percentiles_skip_missing_values():
    v = [1.0, None, 3.0, float("nan"), 2.0, 10.0]
    p = percentiles(v)
    ref = np.array([1.0, 3.0, 2.0, 10.0])
    assert p == {"median": 2.5, "p10": pytest.approx(np.percentile(ref, 10)),
                 "p90": pytest.approx(np.percentile(ref, 90))}
    assert math.isnan(percentiles([None])["median"])


# ---------------------------------------------------------------- the studies, run small

@pytest.fixture(scope="module")
def small():
    camera = default_scene().camera
    general, _ = make_configurations(1, 7, camera)
    symmetric, _ = make_configurations(1, 8, camera, symmetric=True)
    return general, symmetric, study_estimators(2)


def test_accuracy_and_grid_studies_agree_with_the_truth(small):
    general, _, ests = small
    calls = []
    acc = accuracy_study(general, ("nlp", "nlp-cal", "grid"), ests, sensitivity=True,
                         progress=lambda: calls.append(1))
    assert calls == [1]
    assert acc["exact"]["nlp"]["err"][0] < 0.01 and acc["exact"]["nlp-cal"]["err"][0] < 0.01
    assert acc["exact"]["grid"]["err"][0] < 5.0  # the 0.25 deg grid: not a gross error
    assert acc["image"]["nlp"]["success"] == [True]
    assert acc["sensitivity_deg_per_px"]["nlp"][0] > acc["sensitivity_deg_per_px"]["nlp-cal"][0]
    g = grid_study(general, [4.0, 0.25], acc["exact"]["nlp"])
    assert g["err"].shape == (1, 2) and g["err"][0, 1] <= g["err"][0, 0] + 1e-9
    assert g["nlp_err"][0] == acc["exact"]["nlp"]["err"][0]


def test_approach_and_warm_start_studies(small):
    _, symmetric, ests = small
    a = approach_study(symmetric, [10.0, 1.0], ests)
    c = symmetric[0]
    for j, th in enumerate([10.0, 1.0]):
        if not math.isnan(a["dist_m"][0, j]):  # chord of the circle of radius r_des
            assert a["dist_m"][0, j] == pytest.approx(2 * c.r_des * math.sin(math.radians(th) / 2))
            assert a["nlp-sym"]["err"][0, j] < 0.01
    assert not np.isnan(a["dist_m"]).all()
    poses = general_motion_poses(2.5)[20:23]  # consecutive frames at 2.5 frames/s
    w = warm_start_study(ests["nlp"], poses, frame_rate_hz=2.5)
    assert w["n_frames"] == 3 and w["warm_used"][1:] == [True, True]
    assert max(w["warm_err"]) < 0.01 and max(w["cold_err"]) < 0.01


def test_the_estimation_benchmarks_missed_targets_on_hand_made_values():
    """Upper bounds, the lower bounds of TARGETS_AT_LEAST, NaN (not met) and the checked set."""
    targets = dict(ESTIMATION_TARGETS)
    values = {k: 0.5 * lim for k, lim in targets.items()}  # every upper bound met
    assert set(TARGETS_AT_LEAST) <= set(targets) and set(TARGETS_QUICK) <= set(targets)
    data = {"values": values, "targets": targets, "checked": list(targets)}
    assert missed_targets(data) == [f"{k} = {0.5 * targets[k]:.3g} (target >= {targets[k]:g})"
                                    for k in targets if k in TARGETS_AT_LEAST]
    values.update({k: 2.0 * targets[k] for k in TARGETS_AT_LEAST},
                  exact_median_deg=0.02, image_p95_deg=math.nan)
    assert missed_targets(data) == ["exact_median_deg = 0.02 (target <= 0.01)",
                                    "image_p95_deg = n/a (target <= 2)"]
    data["checked"] = ["image_median_deg"]
    assert missed_targets(data) == []
