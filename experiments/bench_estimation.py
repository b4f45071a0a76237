"""Epipole estimation benchmark: accuracy and speed of the NLP, grid search and paper forms.

Seeded two-object configurations (:func:`epiopt.configurations.make_configurations`):
sets ``near`` (objects within 0.5 m of where the optical axes meet; the accuracy targets
are checked here), ``general`` (objects 0.8-3 m along the desired view), ``symmetric``
(``p = 1``, for Eq. (9)) and ``paper-objects`` (football + sphere, reported only:
:data:`OBJECT_SETS_WHY`). The studies of :mod:`epiopt.accuracy`: every method
(``nlp``, the default and the one checked; ``nlp-cal``, ``grid``, ``paper-eq11``,
``nlp-sym``, ``paper-eq9``) on exact and rendered contours with the label sensitivity and
the first-order error the contours allow, the grid at growing resolution against the NLP,
contour-point noise, warm starts along the paper's general-motion path and the approach
to the goal. Error: the larger of the cameras' baseline-angle errors (a failure counts as
90 deg, gross is above 5 deg). Writes ``data.json``, ``summary.md`` and four figures.

Self-checks (:data:`epiopt.accuracy.ESTIMATION_TARGETS`; summary.md is written by
:func:`epiopt.accuracy.summary_table`): on ``near``, exact median <= 0.01 deg and gross
<= 1 %; image median <= 0.3 deg, P95 <= 2 deg, gross <= 2 %; on ``general``, the grid's
error at the NLP's time >= 10x the NLP's and its time to the NLP's error >= 30x; warm
solve median <= 5 ms, cold <= 50 ms (wall-clock: reported only under epiopt reproduce,
see _common.check_timing). ``--quick`` checks only the exact median.

    python experiments/bench_estimation.py [--out figures/bench_estimation]   (~6.5 min)
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np
from _common import check, check_timing, finite, plt, run, save_figure

from epiopt.accuracy import (
    APPROACH_METHODS,
    ESTIMATION_TARGETS,
    EXACT_N_CTRL,
    FAILURE_DEG,
    GRID_RESOLUTION_DEG,
    GROSS_DEG,
    NOISE_CURVES,
    TARGETS_QUICK,
    accuracy_study,
    approach_study,
    error_summary,
    grid_study,
    grid_vs_nlp,
    missed_targets,
    noise_growth,
    noise_study,
    percentiles,
    study_estimators,
    summary_table,
    warm_start_study,
    warm_up,
)
from epiopt.configurations import DEFAULT_RANGES as RANGES
from epiopt.configurations import general_motion_poses, make_configurations
from epiopt.estimation import BUILD_COUNTS
from epiopt.geometry import PlanarPose
from epiopt.pipeline import EXACT_SAMPLES
from epiopt.scene import default_scene

#: This script's entry in the registry of `epiopt reproduce` (see epiopt.registry).
FIGURE = {"key": "bench_estimation", "paper": False, "order": 30, "figures": [
    ["bench_estimation", "epipole estimation: NLP vs grid search, paper forms vs default form "
                         "(accuracy and time)"]]}

# ----------------------------------------------------------------------------- settings
SEED = 20240607
#: Objects of the target set ("general", "symmetric") and of the reported-only set
#: "paper-objects" (the paper's football and ball); see OBJECT_SETS_WHY.
TARGET_OBJECTS = ("rugby", "rugby")
PAPER_OBJECTS = ("football", "sphere")
OBJECT_SETS_WHY = (
    "The targets are checked on two non-spherical objects (rugby-ball-like prolate "
    "spheroids, random size, yaw and placement). A sphere gives only ONE condition on the "
    "epipoles: its two tangent planes through a horizontal baseline depend only on the "
    "line's distance to the centre, so the two labels of a sphere carry one equation. The "
    "paper's football + sphere is therefore, uncalibrated, just determined (3 conditions "
    "for the 3 unknowns rho_a, rho_d, kappa) with near-ambiguous minima: on it the "
    "default NLP had, on rendered images, median 1.81 deg, P95 65.9 deg, 31 % gross "
    "(previous full run, 200 configurations), and more control points on the image "
    "contours made it worse (median 2.4 -> 4.5 -> 7.6 -> 11.7 deg for the automatic "
    "choice, 24, 32, 48). Two non-spherical ellipsoids give 4 label equations for 3 "
    "unknowns. The football + sphere set is kept, reported but not checked "
    "('paper-objects'), so that the degeneracy stays visible.")
GRID_RESOLUTIONS = (16.0, 8.0, 4.0, 2.0, 1.0, 0.5, 0.25, 0.125, 0.0625, 0.03125)
GRID_RESOLUTIONS_QUICK = (8.0, 4.0, 2.0, 1.0, 0.5, 0.25)
NOISE_PX = (0.0, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0)
NOISE_PX_QUICK = (0.0, 0.1, 0.5)
APPROACH_THETA_DEG = (30.0, 10.0, 3.0, 1.0, 0.3, 0.1, 0.03, 0.01)
APPROACH_THETA_DEG_QUICK = (10.0, 0.03)
FRAME_RATE_HZ = 2.5
TRAJ_TRANSLATION_S, TRAJ_ARC_S, TRAJ_ARC_TAU_S = 10.0, 40.0, 8.0

GENERAL_METHODS = ("nlp", "nlp-cal", "grid", "paper-eq11")
NEAR_METHODS = ("nlp", "nlp-cal")
PAPER_OBJECT_METHODS = ("nlp", "nlp-cal")
SYMMETRIC_METHODS = ("nlp", "nlp-sym", "paper-eq9")
#: The method whose numbers are checked against the targets (the package's default).
TARGET_METHOD = "nlp"
#: The set on which the accuracy targets are checked (see the module docstring).
TARGET_SET = "near"

FULL = {"n_general": 200, "n_near": 200, "n_paper": 100, "n_symmetric": 60, "n_grid": 24,
        "n_noise": 20, "n_approach": 12, "traj_frames": None}
QUICK = {"n_general": 4, "n_near": 4, "n_paper": 4, "n_symmetric": 2, "n_grid": 2, "n_noise": 1,
         "n_approach": 1, "traj_frames": 6}

def trajectory(n_frames: int | None) -> list[PlanarPose]:
    """The paper's general-motion path at FRAME_RATE_HZ (``n_frames`` of it, or all)."""
    return general_motion_poses(FRAME_RATE_HZ, translation_s=TRAJ_TRANSLATION_S,
                                arc_s=TRAJ_ARC_S, arc_tau_s=TRAJ_ARC_TAU_S, n_frames=n_frames)


# ----------------------------------------------------------------------------- compute
def compute(args) -> dict:
    from tqdm.auto import tqdm

    size = QUICK if args.quick else FULL
    camera = default_scene().camera
    t_start = time.perf_counter()
    general, draws_g = make_configurations(size["n_general"], SEED, camera,
                                           kinds=TARGET_OBJECTS)
    near, draws_n = make_configurations(size["n_near"], SEED + 3, camera, kinds=TARGET_OBJECTS,
                                        placement="centre")
    paper_objs, draws_p = make_configurations(size["n_paper"], SEED + 2, camera,
                                              kinds=PAPER_OBJECTS)
    symmetric, draws_s = make_configurations(size["n_symmetric"], SEED + 1, camera,
                                             kinds=TARGET_OBJECTS, symmetric=True)
    ests = study_estimators(2)
    warm_up(ests, general[0])
    n_traj = len(trajectory(size["traj_frames"]))
    total = (len(general) + len(near) + len(paper_objs) + len(symmetric) + size["n_grid"]
             + size["n_noise"] + n_traj + size["n_approach"])
    bar = tqdm(total=total, desc="bench_estimation", unit="step", disable=args.quiet,
               file=sys.stderr)
    step = {"progress": lambda: bar.update(1)}
    gen = accuracy_study(general, GENERAL_METHODS, ests, sensitivity=True, **step)
    nea = accuracy_study(near, NEAR_METHODS, ests, sensitivity=True, **step)
    pap = accuracy_study(paper_objs, PAPER_OBJECT_METHODS, ests, sensitivity=True, **step)
    sym = accuracy_study(symmetric, SYMMETRIC_METHODS, ests, **step)
    grid = grid_study(general[: size["n_grid"]],
                      GRID_RESOLUTIONS_QUICK if args.quick else GRID_RESOLUTIONS,
                      gen["exact"]["nlp"], **step)
    noise = noise_study(general[: size["n_noise"]], NOISE_PX_QUICK if args.quick else NOISE_PX,
                        ests, SEED, **step)
    warm = warm_start_study(ests["nlp"], trajectory(size["traj_frames"]),
                            frame_rate_hz=FRAME_RATE_HZ, **step)
    approach = approach_study(symmetric[: size["n_approach"]],
                              APPROACH_THETA_DEG_QUICK if args.quick else APPROACH_THETA_DEG,
                              ests, **step)
    bar.close()

    summary = {"near": {}, "general": {}, "paper-objects": {}, "symmetric": {}}
    for name, block in (("near", nea), ("general", gen), ("paper-objects", pap),
                        ("symmetric", sym)):
        for src in ("exact", "image"):
            for m, rec in block[src].items():
                summary[name][f"{src}/{m}"] = error_summary(
                    rec["err"], rec["time_s"], rec["ambiguous"], rec["truth_in_minima"],
                    rec["success"])
    ratios = grid_vs_nlp(grid)
    noise_fits = {k: noise_growth(noise["sigmas_px"], noise[k]) for k in
                  (f"{s}/{m}" for s, m in NOISE_CURVES)}
    cerr = np.array([e for blk in (nea, gen) for row in blk["image_contour_error_px"] if row
                     for e in row], float)
    wt = np.array(warm["warm_time_s"], float)
    used = np.array(warm["warm_used"], bool)

    def values_for(m, name=TARGET_SET):
        ex, im = summary[name][f"exact/{m}"], summary[name][f"image/{m}"]
        return {"exact_median_deg": ex["median_deg"], "exact_gross_frac": ex["gross_frac"],
                "image_median_deg": im["median_deg"], "image_p95_deg": im["p95_deg"],
                "image_gross_frac": im["gross_frac"]}

    values = {**values_for(TARGET_METHOD),
              # an upper bound cannot show a ">=" target: n/a (not met) then
              "grid_error_ratio_at_equal_time": ratios["error_ratio_at_equal_time"]
              if not ratios["grid_err_at_nlp_time_kind"].startswith("upper") else math.nan,
              "grid_time_ratio_to_nlp_accuracy": ratios["time_ratio_to_nlp_accuracy"]
              if not ratios["grid_time_to_nlp_err_kind"].startswith("upper") else math.nan,
              "warm_median_ms": float(np.median(wt[used]) * 1e3) if used.any() else math.inf,
              "cold_median_ms": summary["general"][f"exact/{TARGET_METHOD}"]["median_time_ms"]}

    sens = {m: percentiles(v) for m, v in gen["sensitivity_deg_per_px"].items()}
    sens_near = {m: percentiles(v) for m, v in nea["sensitivity_deg_per_px"].items()}
    first_order = {name: {m: {**percentiles(v),
                              "gross_frac": float(np.mean(finite(v) > GROSS_DEG))}
                          for m, v in blk["first_order_deg"].items()}
                   for name, blk in (("near", nea), ("general", gen))}
    sens_paper = {m: percentiles(v) for m, v in pap["sensitivity_deg_per_px"].items()}
    data = {
        "settings": {
            "seed": SEED, "camera": {"fu": camera.fu, "fv": camera.fv, "u0": camera.u0,
                                     "v0": camera.v0, "width": camera.width,
                                     "height": camera.height},
            "theta_abs_deg": RANGES.theta_abs_deg, "theta_sign": "random", "p": RANGES.p,
            "r_des_m": RANGES.r_des_m, "floor_depth_m": RANGES.floor_depth_m,
            "object_distance_from_desired_m": RANGES.object_distance_m,
            "object_bearing": "uniform in the desired camera's horizontal field of view",
            "near_radius_m": RANGES.near_radius_m,
            "near_placement": "uniform in the disc of this radius about the point where "
                              "both optical axes meet (the world origin)",
            "target_set": TARGET_SET,
            "target_objects": TARGET_OBJECTS, "paper_objects": PAPER_OBJECTS,
            "object_sets_why": OBJECT_SETS_WHY, "rugby_axes_m": RANGES.rugby_axes_m,
            "football_axes_m": RANGES.football_axes_m,
            "sphere_radius_m": RANGES.sphere_radius_m, "margin_px": RANGES.margin_px,
            "gap_px": RANGES.gap_px, "min_semi_axis_px": RANGES.min_semi_axis_px,
            "exact_n_ctrl": EXACT_N_CTRL, "exact_samples": EXACT_SAMPLES,
            "image_n_ctrl": "automatic (epiopt.contours.choose_n_ctrl)",
            "gross_deg": GROSS_DEG, "failure_counts_as_deg": FAILURE_DEG,
            "grid_default_resolution_deg": GRID_RESOLUTION_DEG, "sizes": size,
            "acceptance": {"general": len(general) / draws_g, "near": len(near) / draws_n,
                           "paper-objects": len(paper_objs) / draws_p,
                           "symmetric": len(symmetric) / draws_s},
            "error": "max over the two cameras of the angle between the estimated and the "
                     "true baseline lines, deg",
            "target_method": TARGET_METHOD,
            "nlp_structures_built": dict(BUILD_COUNTS),
        },
        "configs": {"near": [c.describe() for c in near],
                    "general": [c.describe() for c in general],
                    "paper-objects": [c.describe() for c in paper_objs],
                    "symmetric": [c.describe() for c in symmetric]},
        "near": nea, "general": gen, "paper-objects": pap, "symmetric": sym,
        "grid": {**grid, "ratios": ratios},
        "noise": {**noise, "fits": noise_fits}, "warm": warm, "approach": approach,
        "sensitivity_deg_per_px": sens, "sensitivity_deg_per_px_near": sens_near,
        "sensitivity_deg_per_px_paper_objects": sens_paper, "first_order_deg": first_order,
        "image_contour_error_px": {
            "mean_signed_median": float(np.median(cerr[:, 0])) if cerr.size else math.nan,
            "rms_median": float(np.median(cerr[:, 1])) if cerr.size else math.nan,
            "rms_max": float(np.max(cerr[:, 1])) if cerr.size else math.nan},
        "summary": summary, "targets": ESTIMATION_TARGETS, "values": values,
        "values_calibrated": values_for("nlp-cal"),
        "values_general": values_for(TARGET_METHOD, "general"),
        "values_general_calibrated": values_for("nlp-cal", "general"),
        "checked": list(TARGETS_QUICK) if args.quick else list(ESTIMATION_TARGETS),
        "wall_time_s": time.perf_counter() - t_start,
    }
    data["quick"] = bool(args.quick)
    table = summary_table(data)
    print(table)
    (Path(args.out) / "summary.md").write_text(table + "\n", encoding="utf-8")
    return data


# ----------------------------------------------------------------------------- plots
def _arr(x) -> np.ndarray:
    """A JSON list (of lists) as a float array, None as nan."""
    a = np.array(x, dtype=object)
    return np.where(a == None, np.nan, a).astype(float)  # noqa: E711


def plot(data: dict, out: Path) -> None:
    # 1. grid vs NLP
    g, r = data["grid"], data["grid"]["ratios"]
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    t, e = finite(r["grid_median_time_s"]), finite(r["grid_median_err_deg"])
    E = _arr(g["err"])
    ax.fill_between(t, np.percentile(E, 25, axis=0), np.percentile(E, 75, axis=0),
                    color="C0", alpha=0.2)
    ax.loglog(t, e, "o-", color="C0", label="grid search: median (quartiles shaded)")
    for ti, ei, res in zip(t, e, g["resolutions_deg"]):
        ax.annotate(f"{res:g} deg", (ti, ei), textcoords="offset points", xytext=(4, 4),
                    fontsize=7)
    ax.loglog(finite(g["nlp_time_s"]), np.maximum(finite(g["nlp_err"]), 1e-7), ".",
              color="C1", alpha=0.5, label="NLP, per configuration")
    ax.loglog([r["nlp_median_time_s"]], [r["nlp_median_err_deg"]], "s", color="C1", ms=8,
              label="NLP (cold multi-start): median")
    ax.axvline(r["nlp_median_time_s"], color="C1", lw=0.8, ls=":")
    ax.axhline(r["nlp_median_err_deg"], color="C1", lw=0.8, ls=":")
    ax.set_xlabel("wall time per estimate (s)")
    ax.set_ylabel("baseline angle error (deg)")
    ax.set_title(f"grid search vs NLP, exact contours, {len(E)} configurations: error ratio "
                 f"{r['error_ratio_at_equal_time']:.3g} at equal time, time ratio "
                 f"{r['time_ratio_to_nlp_accuracy']:.3g}"
                 + (" (bound)" if "bound" in r["grid_time_to_nlp_err_kind"] else ""),
                 fontsize=8)
    ax.legend(loc="lower left")
    save_figure(fig, out, "grid_vs_nlp")

    # 2. error vs noise, and error vs conditioning
    n = data["noise"]
    s = finite(n["sigmas_px"])
    x = np.where(s > 0, s, 0.5 * s[s > 0].min())
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    labels = {"image/nlp": "rendered + noise, uncalibrated NLP",
              "image/nlp-cal": "rendered + noise, calibrated NLP",
              "exact/nlp": f"exact samples ({EXACT_SAMPLES}) + noise, uncalibrated NLP"}
    for (k, lab), col in zip(labels.items(), ("C0", "C1", "C2")):
        E = _arr(n[k])
        axes[0].loglog(x, np.maximum(np.median(E, axis=0), 1e-7), "o-", color=col,
                       label=f"{lab} ({n['fits'][k]['deg_per_px']:.3g} deg/px)")
        axes[0].fill_between(x, np.maximum(np.percentile(E, 25, axis=0), 1e-7),
                             np.percentile(E, 75, axis=0), color=col, alpha=0.12)
    axes[0].set_xlabel("contour-point noise sigma (px; leftmost: none)")
    axes[0].set_ylabel("baseline angle error (deg)")
    axes[0].set_title("error vs edge noise (median, quartiles shaded)", fontsize=8)
    axes[0].legend(fontsize=7, loc="upper left")
    for name, mk in (("general", "."), ("near", "x")):
        blk = data.get(name)
        if not blk:
            continue
        for m, col in (("nlp", "C0"), ("nlp-cal", "C1")):
            sv = finite(blk["sensitivity_deg_per_px"][m])
            ev = finite(blk["image"][m]["err"])
            axes[1].loglog(sv, np.maximum(ev, 1e-5), mk, color=col, alpha=0.6,
                           label=f"{m}, rendered contours, set '{name}'")
    ce = data["image_contour_error_px"]["rms_median"]
    if ce and math.isfinite(ce):
        xs = np.logspace(0, 4, 20)
        axes[1].loglog(xs, xs * ce, "k--", lw=0.8,
                       label=f"sensitivity x contour RMS error ({ce:.2g} px)")
    axes[1].set_xlabel("label sensitivity of the configuration (deg per px)")
    axes[1].set_ylabel("baseline angle error (deg)")
    axes[1].set_title("what limits it: the conditioning of the label equations", fontsize=8)
    axes[1].legend(fontsize=7)
    save_figure(fig, out, "error_vs_noise")

    # 3. approach to the goal
    a = data["approach"]
    th = finite(a["theta_deg"])
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for m, col in zip(APPROACH_METHODS, ("C1", "C3", "C0", "C2")):
        E = _arr(a[m]["err"])
        med = np.array([np.median(c[~np.isnan(c)]) if np.any(~np.isnan(c)) else np.nan
                        for c in E.T])
        axes[0].loglog(th, np.maximum(med, 1e-8), "o-", color=col, label=m)
        ok = np.array(a[m]["success"], bool)
        cnt = np.sum(~np.isnan(E), axis=0)
        axes[1].semilogx(th, np.sum(ok, axis=0) / np.maximum(cnt, 1), "o-", color=col,
                         label=m)
    for ax in axes:
        ax.invert_xaxis()
        ax.set_xlabel("theta to the goal along the circle (deg; epipoles -> infinity)")
        ax.legend(fontsize=7)
    axes[0].set_ylabel(f"median baseline angle error (deg; failure = {FAILURE_DEG:g})")
    axes[1].set_ylabel("fraction of successful estimates")
    axes[1].set_ylim(-0.05, 1.05)
    fig.suptitle("the paper's forms (Eq. (9), (11), in w) vs the default form near the goal, "
                 "exact contours", fontsize=9)
    save_figure(fig, out, "error_vs_goal")

    # 4. error distributions and trajectory timing
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    def cdf(ax, err, **kw):
        ev = np.sort(finite(err))
        ax.semilogx(np.maximum(ev, 1e-7), np.arange(1, ev.size + 1) / ev.size, **kw)

    for ax, src in zip(axes[:2], ("exact", "image")):
        for m, rec in data["general"][src].items():
            cdf(ax, rec["err"], label=m)
        for m, rec in data.get("near", {}).get(src, {}).items():
            cdf(ax, rec["err"], ls="-.", lw=2, label=f"{m} (near set: targets)")
        for m, rec in data["symmetric"][src].items():
            if m != "nlp":
                cdf(ax, rec["err"], ls="--", label=f"{m} (symmetric set)")
        ax.axvline(GROSS_DEG, color="0.5", lw=0.8, ls=":")
        ax.set_xlabel("baseline angle error (deg)")
        ax.set_ylabel("fraction of configurations")
        ax.set_title(f"{src} contours: error distribution", fontsize=8)
        ax.legend(fontsize=7)
    w = data["warm"]
    k = np.arange(len(w["warm_time_s"]))
    used = np.array(w["warm_used"], bool)
    axes[2].semilogy(k, 1e3 * finite(w["cold_time_s"]), ".", color="C0", label="cold")
    axes[2].semilogy(k[used], 1e3 * finite(w["warm_time_s"])[used], ".", color="C1",
                     label="warm-started from the previous frame")
    axes[2].set_xlabel(f"frame ({w['frame_rate_hz']:g} frames/s, the paper's general motion)")
    axes[2].set_ylabel("wall time per estimate (ms)")
    axes[2].set_title("speed along a trajectory", fontsize=8)
    axes[2].legend(fontsize=7)
    save_figure(fig, out, "error_cdf_and_speed")


# ----------------------------------------------------------------------------- checks
#: Targets in wall-clock time (machine load moves them); the grid/NLP ratios are checked.
WALL_CLOCK_TARGETS = ("warm_median_ms", "cold_median_ms")


def checks(data: dict) -> None:
    method, wall = data["settings"]["target_method"], WALL_CLOCK_TARGETS
    checked = data["checked"]
    failed = missed_targets({**data, "checked": [k for k in checked if k not in wall]})
    check(not failed, "targets not met for method " + method + ": " + "; ".join(failed))
    slow = missed_targets({**data, "checked": [k for k in checked if k in wall]})
    check_timing(not slow, f"solve-time targets not met for method {method}: " + "; ".join(slow))


if __name__ == "__main__":
    run(compute, plot, checks, __doc__)
