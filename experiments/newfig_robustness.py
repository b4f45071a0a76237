"""New figure: robustness of vision-in-the-loop servoing to pixel noise and principal-point error.

A seeded Monte Carlo over the paper's two experiments with rendered images (scenarios
``exp_circular_known`` and ``exp_general_motion``, 2.5 frames/s, 300 s) in cells of
image noise (``noise_sigma`` of :func:`epiopt.rendering.render`, [0, 1] grey levels, a
fresh draw per frame) x principal-point error (the pipeline assumes ``(u0, v0) + e (cos
a, sin a)`` px, the directions ``a`` of a cell's runs spread over half a turn).
``RUNS_PER_CELL`` runs per cell (one for the deterministic noise-free, error-free cell);
``--quick``: noise {0, 0.04} x error {0, 5} px, 20 s runs. Each run records its outcome,
final errors, failed frames, the heading equivalent ``fu |dm_s|`` of the ``m_s`` error
at every frame and the epipole direction errors while the heading error is above 5 deg.
A run is a success when it ends normally within 1 cm and 0.5 deg. Draws
``robustness.png``; the numbers go to ``data.json``.

Self-checks: every run ends with a reason and finite final errors; full mode: the
noise-free, error-free runs of both experiments converge. The other cells are measured,
not asserted.

    python experiments/newfig_robustness.py [--out figures/robustness] [--quick] [--jobs 2]
"""

from __future__ import annotations

import math

import numpy as np
from _common import check, executor_from, finite, plt, print_table, run, save_figure

from epiopt.parallel import parallel_map

#: This script's entry in the registry of `epiopt reproduce` (see epiopt.registry).
FIGURE = {"key": "robustness", "paper": False, "order": 40, "figures": [
    ["robustness", "Monte Carlo of contour noise and principal-point error: epipole and "
                   "servoing errors"]]}

EXPERIMENTS = ("exp_general_motion", "exp_circular_known")
NOISE = (0.0, 0.02, 0.04)
PP_ERROR_PX = (0.0, 2.0, 5.0)
RUNS_PER_CELL = 1  # per cell and experiment; raise it for a larger study (--jobs, Dask)
QUICK = {"noise": (0.0, 0.04), "pp": (0.0, 5.0), "runs": 1, "duration_s": 20.0}
SEED = 20240531
CONDITIONED_HEADING_DEG = 5.0


def run_one(item: dict) -> dict:
    """One Monte Carlo run (picklable work item)."""
    from epiopt.measurement import ImageMeasurement, make_measurement
    from epiopt.scenario import load_scenario
    from epiopt.simulation import simulate

    scenario = load_scenario(item["scenario"]).replace(
        render_noise_sigma=item["noise"], seed=item["seed"], **item["overrides"])
    model = make_measurement("image", scenario)
    if not isinstance(model, ImageMeasurement) or len(model.principal_point) != 2:
        raise TypeError("the image measurement has no principal_point to perturb")
    u0, v0 = scenario.camera.principal_point
    e, a = item["pp_error_px"], item["pp_angle_rad"]
    # [servo] principal_point_error_px shifts u0 only; this study errs in a direction
    # (u0 and v0): set the principal point the pipeline assumes
    model.principal_point = (u0 + e * math.cos(a), v0 + e * math.sin(a))
    res = simulate(scenario, measurement=model)
    d = res.to_dict()
    cam, desired = scenario.camera, scenario.params.desired
    ms_err, dir_err = [], []
    for f in res.frames:  # epiopt.simulation.Frame: the estimate and the exact pair
        if not f.success:
            continue
        xa, xd = f.rho_exact
        ms_err.append(math.degrees(cam.fu * abs((f.rho_a - f.rho_d) - (xa - xd))))
        head = abs(math.degrees(math.remainder(f.pose.alpha - desired.alpha, 2 * math.pi)))
        if head > CONDITIONED_HEADING_DEG:
            for est, ex in ((f.rho_a, xa), (f.rho_d, xd)):
                dir_err.append(abs(math.degrees(math.atan2(1.0, cam.fu * est)
                                                - math.atan2(1.0, cam.fu * ex))))
    tol = d["tolerances"]
    ok = bool(d["success"] and d["position_error_m"] <= tol["position_m"]
              and d["orientation_error_deg"] <= tol["heading_deg"])
    return {**{k: item[k] for k in ("scenario", "noise", "pp_error_px", "pp_angle_rad",
                                    "seed", "run")},
            "pp_error_uv_px": [e * math.cos(a), e * math.sin(a)],
            "success": ok, "ended_normally": d["success"], "converged": d["converged"],
            "position_error_m": d["position_error_m"],
            "orientation_error_deg": d["orientation_error_deg"],
            "failed_frames": d["failed_frames"], "frames": d["frames"],
            "stop_time_s": d["stop_time_s"], "stop_kind": d["stop_kind"],
            "reason": d["reason"],
            "m_s_error_deg": {"median": float(np.median(ms_err)) if ms_err else None,
                              "max": float(np.max(ms_err)) if ms_err else None},
            "direction_error_deg": {"median": float(np.median(dir_err)) if dir_err else None,
                                    "p95": float(np.percentile(dir_err, 95))
                                    if dir_err else None},
            "wall_time_s": d["wall_time_s"]}


def work_items(quick: bool) -> list[dict]:
    rng = np.random.default_rng(SEED)
    noise = QUICK["noise"] if quick else NOISE
    pp = QUICK["pp"] if quick else PP_ERROR_PX
    n = QUICK["runs"] if quick else RUNS_PER_CELL
    overrides = {"duration_s": QUICK["duration_s"]} if quick else {}
    items = []
    for name in EXPERIMENTS:  # the costlier experiment first: better load balance
        for s in noise:
            for e in pp:
                runs = 1 if (s == 0.0 and e == 0.0) else n
                offset = float(rng.uniform(0.0, 2.0 * math.pi))
                for k in range(runs):
                    items.append({"scenario": name, "noise": s, "pp_error_px": e,
                                  "pp_angle_rad": (offset + math.pi * k / runs)
                                  % (2.0 * math.pi),
                                  "seed": int(rng.integers(2**31)), "run": k,
                                  "overrides": overrides})
    return items


def cells(runs: list[dict]) -> list[dict]:
    out = []
    keys = sorted({(r["scenario"], r["noise"], r["pp_error_px"]) for r in runs})
    for name, s, e in keys:
        rs = [r for r in runs if (r["scenario"], r["noise"], r["pp_error_px"]) == (name, s, e)]
        pos = finite([r["position_error_m"] for r in rs])
        head = finite([r["orientation_error_deg"] for r in rs])
        ms = finite([r["m_s_error_deg"]["median"] for r in rs])
        de = finite([r["direction_error_deg"]["median"] for r in rs])
        out.append({"scenario": name, "noise": s, "pp_error_px": e, "runs": len(rs),
                    "success_rate": sum(r["success"] for r in rs) / len(rs),
                    "position_error_m": {"median": float(np.nanmedian(pos)),
                                         "max": float(np.nanmax(pos))},
                    "orientation_error_deg": {"median": float(np.nanmedian(head)),
                                              "max": float(np.nanmax(head))},
                    "m_s_error_deg_median": float(np.nanmedian(ms)),
                    "direction_error_deg_median": float(np.nanmedian(de))
                    if np.isfinite(de).any() else None,
                    "failed_frames": int(sum(r["failed_frames"] for r in rs)),
                    "stopped": sum(not r["ended_normally"] for r in rs)})
    return out


def compute(args) -> dict:
    items = work_items(args.quick)
    with executor_from(args) as ex:
        runs = parallel_map(run_one, items, executor=ex, progress=not args.quiet,
                            desc="robustness")
    table = cells(runs)
    print_table({"experiment": "{}", "noise": "{:.3f}", "pp px": "{:.1f}", "runs": "{}",
                 "success": "{:.2f}", "pos err m (med/max)": "{}",
                 "head deg (med/max)": "{}", "dm_s deg": "{:.3f}", "dir deg": "{:.3f}",
                 "failed": "{}"},
                [[c["scenario"], c["noise"], c["pp_error_px"], c["runs"], c["success_rate"],
                  f"{c['position_error_m']['median']:.2e}/{c['position_error_m']['max']:.2e}",
                  f"{c['orientation_error_deg']['median']:.3f}/"
                  f"{c['orientation_error_deg']['max']:.3f}", c["m_s_error_deg_median"],
                  c["direction_error_deg_median"], c["failed_frames"]] for c in table])
    for r in runs:
        if not r["success"]:
            print(f"  not a success: {r['scenario']} noise {r['noise']} pp {r['pp_error_px']} "
                  f"px run {r['run']}: {r['reason']}")
    return {"runs": runs, "cells": table, "noise": list(QUICK["noise"] if args.quick else NOISE),
            "pp_error_px": list(QUICK["pp"] if args.quick else PP_ERROR_PX),
            "experiments": list(EXPERIMENTS), "seed": SEED,
            "noise_units": "grey levels of the [0, 1] image (contrast 0.6; 1/255 = one "
                           "8-bit level)"}


def plot(data: dict, out) -> None:
    names, noise, pp = data["experiments"], data["noise"], data["pp_error_px"]
    fig, axes = plt.subplots(len(names), 4, figsize=(17, 3.6 * len(names)),
                             constrained_layout=True, squeeze=False)
    for row, name in enumerate(names):
        short = name.replace("exp_", "").replace("_", " ")
        cs = {(c["noise"], c["pp_error_px"]): c for c in data["cells"] if c["scenario"] == name}
        rate = np.array([[cs[(s, e)]["success_rate"] for s in noise] for e in pp])
        ax = axes[row, 0]
        im = ax.imshow(rate, vmin=0, vmax=1, cmap="RdYlGn", origin="lower", aspect="auto")
        for i, e in enumerate(pp):
            for j, s in enumerate(noise):
                c = cs[(s, e)]
                n = c["runs"]
                ax.text(j, i, f"{c['success_rate']:.0%}\n{n} run{'' if n == 1 else 's'}",
                        ha="center", va="center", fontsize=7)
        ax.set_xticks(range(len(noise)), [f"{s:g}" for s in noise])
        ax.set_yticks(range(len(pp)), [f"{e:g}" for e in pp])
        ax.set_xlabel("pixel noise sigma (grey levels, contrast 0.6)")
        ax.set_ylabel("principal-point error (px)")
        ax.set_title(f"{short}: success rate (final <= 1 cm, 0.5 deg)", fontsize=8)
        ax.grid(False)
        fig.colorbar(im, ax=ax, shrink=0.8)
        for col, key, label in ((1, "orientation_error_deg", "final heading error (deg)"),
                                (2, "m_s_error_deg", r"median $f_u |\delta m_s|$ (deg)")):
            ax = axes[row, col]
            for k, e in enumerate(pp):
                rs = [r for r in data["runs"] if r["scenario"] == name
                      and r["pp_error_px"] == e]
                xs = np.array([noise.index(r["noise"]) for r in rs], dtype=float)
                xs = xs + 0.08 * (k - (len(pp) - 1) / 2)
                if key == "m_s_error_deg":
                    ys = finite([r[key]["median"] for r in rs])
                else:
                    ys = finite([r[key] for r in rs])
                ax.semilogy(xs, np.maximum(ys, 1e-5), "o", ms=4, mfc="none",
                            label=f"pp error {e:g} px")
            if key == "orientation_error_deg":
                ax.axhline(0.5, color="0.5", ls=":", lw=0.8)
            ax.set_xticks(range(len(noise)), [f"{s:g}" for s in noise])
            ax.set_xlabel("pixel noise sigma (grey levels)")
            ax.set_ylabel(label)
            ax.legend(fontsize=7)
            ax.set_title(f"{short}: {label}, every run", fontsize=8)
        ax = axes[row, 3]
        rs = [r for r in data["runs"] if r["scenario"] == name and r["pp_error_px"] > 0]
        du = np.abs(finite([r["pp_error_uv_px"][0] for r in rs]))
        dv = np.abs(finite([r["pp_error_uv_px"][1] for r in rs]))
        head = np.maximum(finite([r["orientation_error_deg"] for r in rs]), 1e-5)
        ok = np.array([r["success"] for r in rs], dtype=bool)
        sc = ax.scatter(du, dv, c=np.log10(head), cmap="viridis", vmin=-2, vmax=2,
                        marker="o", s=28, edgecolors=np.where(ok, "k", "r"))
        fig.colorbar(sc, ax=ax, shrink=0.8, label="log10 final heading error (deg)")
        lim = max(pp) * 1.08 + 0.1
        ax.set_xlim(-0.1, lim)
        ax.set_ylim(-0.1, lim)
        ax.set_aspect("equal")
        ax.set_xlabel("|u0 error| (px)")
        ax.set_ylabel("|v0 error| (px)")
        ax.set_title(f"{short}: final heading error by principal-point error\n"
                     "(red edge: not a success)", fontsize=8)
    save_figure(fig, out, "robustness")


def checks(data: dict) -> None:
    for r in data["runs"]:
        check(isinstance(r["reason"], str) and r["reason"] != "",
              f"run {r['scenario']} noise {r['noise']} pp {r['pp_error_px']}: no reason")
        check(r["position_error_m"] is not None and math.isfinite(r["position_error_m"]),
              f"run {r['scenario']} noise {r['noise']} pp {r['pp_error_px']}: non-finite "
              f"final error ({r['reason']})")
    if data["quick"]:
        return
    for c in data["cells"]:
        if c["noise"] == 0.0 and c["pp_error_px"] == 0.0:
            check(c["success_rate"] == 1.0,
                  f"{c['scenario']}, no pixel noise and no principal-point error: the run "
                  "did not converge to 1 cm and 0.5 deg")

if __name__ == "__main__":
    run(compute, plot, checks, __doc__)
