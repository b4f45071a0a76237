"""New figure: robustness of the vision loop to noise, principal point, latency and focal length.

A seeded Monte Carlo over the paper's two experiments with rendered images (scenarios
``exp_general_motion`` and ``exp_circular_known``, 2.5 frames/s, 300 s, each run ended
once converged), ``RUNS_PER_CELL`` runs per cell (``--runs``; one for a cell without
noise or principal-point error, which is deterministic):

* the grid: image noise (``noise_sigma`` of :func:`epiopt.rendering.render`, [0, 1] grey
  levels, a fresh draw per frame) x principal-point error (the pipeline assumes
  ``(u0, v0) + e (cos a, sin a)`` px, servo keys ``principal_point_error_px`` and
  ``principal_point_error_v_px``; the directions ``a`` of a cell's runs spread over a
  full turn from a seeded offset);
* one frame of latency (``latency_s = 0.4`` s) at the grid's corners (noise 0 and 0.04,
  error 0 and 5 px);
* the general experiment's calibrated variant (``estimator = {calibrated = true}``) with a
  focal-length error (``focal_error`` -10 % and +10 %: the estimator, the tracker and
  the final approach assume ``fu (1 + error)``) at noise 0.02 and a 2 px error.

The loop of every run is the package's (fixed before the first run of this set, which
missed the target in 14 of 28 cells; the hand-over of the final approach to the image
moments near the desired image, ``epiopt.decide.IMAGE_NEAR_PX``, was then developed on
runs of other seeds, and the set run again with it: README, Robustness): the
general experiment with the tracked loop (``tracking = "predict"``, the velocity
limits, the 0.2 m leash), coasting on the track through a failed frame (``on_failure =
"coast"``, at most 5 in a row: the football's image is 9 px from the border in the
desired view, and near the goal a noisy frame's heading error pushes it out) and the
horizon row estimated from the first frame (``horizon = "estimate"``,
:mod:`epiopt.estimation.horizon`); the circular one with its scenario's loop (the
symmetric estimator of Eq. (9) assumes the camera on the circle, which the tracked loop's
probing leaves), the given horizon row (one object: no redundant condition for it) and
the principal column estimated from the first frame (``principal_column = "estimate"``:
on the circle a shifted ``u0`` breaks the symmetry Eq. (9) assumes; added in session 11,
after the study's runs with the given column failed from ``u0`` errors of 3.9-5 px).
The general experiment again with the MPC (``controller = "mpc"``,
``exp_general_motion_mpc``: the same cells, seeds and principal-point directions, paired
run by run; added in session 11, after ten of the tracked law's failed runs had been tried
with it, six of which converged, and nothing tuned).
Session 7's study ran the paper's loop (measurements held, no limits, the given
principal point) with one run per cell: the general experiment failed in every cell
with noise or a principal-point error (README).

A run is a success when it ends within 1 cm and 0.5 deg. Each run records its outcome,
final errors, failed frames, the horizon row's error, its largest distance from the goal
and speed, the heading equivalent ``fu |dm_s|`` of the ``m_s`` error at every frame and
the epipole direction errors while the heading error is above 5 deg. Target (issue 11,
reported, not asserted): >= 95 % success in every cell. Draws ``robustness.png``; the
numbers go to ``data.json``.

Self-checks: every run ends with a reason and finite final errors; every tracked run
within its start distance + the leash and within the velocity limits; full mode: the
deterministic cells (no noise, no principal-point error) converge. ``--quick``: the grid's
corners, one run each, 20 s runs.

    python experiments/newfig_robustness.py [--out figures/robustness] [--quick] [--jobs 2]
                                            [--runs N]
"""

from __future__ import annotations

import math

import numpy as np
from _common import check, executor_from, finite, plt, print_table, run, save_figure

from epiopt.control import SAMPLED_LIMITS
from epiopt.parallel import parallel_map

#: This script's entry in the registry of `epiopt reproduce` (see epiopt.registry).
FIGURE = {"key": "robustness", "paper": False, "order": 40, "figures": [
    ["robustness", "Monte Carlo of image noise, principal-point error, latency and "
                   "focal-length error: success rates and errors"]]}

EXPERIMENTS = ("exp_general_motion", "exp_circular_known", "exp_general_motion_mpc")
#: an experiment that is another's scenario on another loop, run on that experiment's
#: cells with the same seeds and principal-point directions (paired runs)
PAIRED = {"exp_general_motion_mpc": "exp_general_motion"}
NOISE = (0.0, 0.02, 0.04)
PP_ERROR_PX = (0.0, 2.0, 5.0)
LATENCY_S = 0.4  # one frame at 2.5 frames/s
FOCAL_ERRORS = (-0.1, 0.1)
FOCAL_CELL = {"noise": 0.02, "pp_error_px": 2.0}
RUNS_PER_CELL = 20
QUICK = {"noise": (0.0, 0.04), "pp": (0.0, 5.0), "runs": 1, "duration_s": 20.0}
SEED = 20240531
CONDITIONED_HEADING_DEG = 5.0
LEASH_M = 0.2
#: each experiment's loop (besides the cell's errors): see the module docstring
LOOPS = {
    "exp_general_motion": {"tracking": "predict", "on_failure": "coast", "v_max": None,
                           "omega_max": None, "max_excursion_m": LEASH_M,
                           "horizon": "estimate"},
    "exp_circular_known": {"horizon": "given", "principal_column": "estimate"},
}
LOOPS["exp_general_motion_mpc"] = dict(LOOPS["exp_general_motion"], controller="mpc")
TARGET = 0.95


def run_one(item: dict) -> dict:
    """One Monte Carlo run (picklable work item)."""
    from epiopt.scenario import load_scenario
    from epiopt.simulation import simulate

    e, a = item["pp_error_px"], item["pp_angle_rad"]
    du, dv = e * math.cos(a), e * math.sin(a)
    over = dict(LOOPS[item["experiment"]], measurement="image",
                stop_on_converged=True, render_noise_sigma=item["noise"], seed=item["seed"],
                principal_point_error_px=du, principal_point_error_v_px=dv,
                latency_s=item["latency_s"], focal_error=item["focal_error"],
                **item["overrides"])
    scenario = load_scenario(item["scenario"])
    if item["calibrated"]:
        over["estimator"] = dict(scenario.params.estimator, calibrated=True)
    scenario = scenario.replace(**over)
    res = simulate(scenario, quiet=True)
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
    hz = d.get("horizon") or {}
    v_err = (hz["v0"] - cam.principal_point[1]) if hz.get("success") else None
    col = d.get("principal_column") or {}
    u_err = (col["u0"] - cam.principal_point[0]) if col.get("success") else None
    start = float(res.position_errors[0])
    u = np.asarray(res.controls, dtype=float)
    return {**{k: item[k] for k in ("experiment", "scenario", "cell", "noise", "pp_error_px",
                                    "pp_angle_rad", "latency_s", "focal_error",
                                    "calibrated", "seed", "run")},
            "pp_error_uv_px": [du, dv],
            "success": ok, "ended_normally": d["success"], "converged": d["converged"],
            "position_error_m": d["position_error_m"],
            "orientation_error_deg": d["orientation_error_deg"],
            "failed_frames": d["failed_frames"], "frames": d["frames"],
            "stop_time_s": d["stop_time_s"], "stop_kind": d["stop_kind"],
            "reason": d["reason"],
            "horizon_error_px": v_err, "horizon_std_px": hz.get("std_px"),
            "column_error_px": u_err, "column_std_px": col.get("std_px"),
            "start_distance_m": start,
            "max_distance_m": float(np.max(res.position_errors)),
            "max_speed_m_s": float(np.max(np.hypot(u[:, 0], u[:, 1]))) if len(u) else 0.0,
            "max_turn_rate_rad_s": float(np.max(np.abs(u[:, 2]))) if len(u) else 0.0,
            "m_s_error_deg": {"median": float(np.median(ms_err)) if ms_err else None,
                              "max": float(np.max(ms_err)) if ms_err else None},
            "direction_error_deg": {"median": float(np.median(dir_err)) if dir_err else None,
                                    "p95": float(np.percentile(dir_err, 95))
                                    if dir_err else None},
            "wall_time_s": d["wall_time_s"]}


def cell_list(quick: bool) -> list[dict]:
    """Every cell of the experiments that are not paired: ``kind`` "grid", "latency" or
    "focal" and its errors (a paired experiment's cells are made by :func:`work_items`)."""
    noise = QUICK["noise"] if quick else NOISE
    pp = QUICK["pp"] if quick else PP_ERROR_PX
    out = []
    for name in EXPERIMENTS:  # the costlier experiment first: better load balance
        if name in PAIRED:
            continue
        base = {"experiment": name, "scenario": name, "latency_s": 0.0, "focal_error": 0.0,
                "calibrated": False}
        for s in noise:
            for e in pp:
                out.append(dict(base, kind="grid", noise=s, pp_error_px=e))
        if quick:
            continue
        for s in (NOISE[0], NOISE[-1]):
            for e in (PP_ERROR_PX[0], PP_ERROR_PX[-1]):
                out.append(dict(base, kind="latency", noise=s, pp_error_px=e,
                                latency_s=LATENCY_S))
        if name == "exp_general_motion":
            for fe in FOCAL_ERRORS:
                out.append(dict(base, kind="focal", **FOCAL_CELL, focal_error=fe,
                                calibrated=True))
    for k, c in enumerate(out):
        c["cell"] = k
    return out


def work_items(quick: bool, runs_per_cell: int) -> tuple[list[dict], list[dict]]:
    """The cells and their runs. The seeds and directions are drawn cell after cell for
    the experiments that are not paired; a paired experiment (``PAIRED``) then repeats
    its partner's cells and runs on its own loop, with the same seeds and directions."""
    rng = np.random.default_rng(SEED)
    n = QUICK["runs"] if quick else runs_per_cell
    overrides = {"duration_s": QUICK["duration_s"]} if quick else {}
    cells, items = cell_list(quick), []
    for c in cells:
        runs = 1 if (c["noise"] == 0.0 and c["pp_error_px"] == 0.0) else n
        offset = float(rng.uniform(0.0, 2.0 * math.pi))
        c["runs"] = runs
        for k in range(runs):
            items.append({**{key: c[key] for key in ("experiment", "scenario", "cell",
                                                     "noise", "pp_error_px", "latency_s",
                                                     "focal_error", "calibrated")},
                          "pp_angle_rad": (offset + 2.0 * math.pi * k / runs) % (2 * math.pi),
                          "seed": int(rng.integers(2**31)), "run": k,
                          "overrides": overrides})
    for name in EXPERIMENTS:
        partner = PAIRED.get(name)
        if partner is None:
            continue
        for c in [c for c in cells if c["experiment"] == partner]:
            twin = dict(c, experiment=name, cell=len(cells))
            cells.append(twin)
            items += [dict(it, experiment=name, cell=twin["cell"]) for it in items
                      if it["cell"] == c["cell"]]
    return cells, items


def summarise(cells: list[dict], runs: list[dict]) -> list[dict]:
    out = []
    for c in cells:
        rs = [r for r in runs if r["cell"] == c["cell"]]
        pos = finite([r["position_error_m"] for r in rs])
        head = finite([r["orientation_error_deg"] for r in rs])
        hz = np.abs(finite([r["horizon_error_px"] for r in rs]))
        out.append({**c, "runs": len(rs),
                    "success_rate": sum(r["success"] for r in rs) / len(rs),
                    "position_error_m": {"median": float(np.nanmedian(pos)),
                                         "max": float(np.nanmax(pos))},
                    "orientation_error_deg": {"median": float(np.nanmedian(head)),
                                              "max": float(np.nanmax(head))},
                    "horizon_error_px_max": float(np.nanmax(hz)) if np.isfinite(hz).any()
                    else None,
                    "horizon_failed": int(np.sum(~np.isfinite(hz))),
                    "column_error_px_max": _max_abs([r["column_error_px"] for r in rs]),
                    "m_s_error_deg_median": json_median(
                        [r["m_s_error_deg"]["median"] for r in rs]),
                    "failed_frames": int(sum(r["failed_frames"] for r in rs)),
                    "stopped": sum(not r["ended_normally"] for r in rs),
                    "max_excursion_m": float(max(r["max_distance_m"] - r["start_distance_m"]
                                                 for r in rs))})
    return out


def _max_abs(values) -> float | None:
    v = np.abs(finite(values))
    return float(np.nanmax(v)) if np.isfinite(v).any() else None


def json_median(values) -> float | None:
    v = finite(values)
    return float(np.nanmedian(v)) if np.isfinite(v).any() else None


def label(c: dict) -> str:
    if c["kind"] == "latency":
        return f"latency {c['latency_s']:g} s"
    if c["kind"] == "focal":
        return f"calibrated, focal {c['focal_error']:+.0%}"
    return "grid"


def compute(args) -> dict:
    cells, items = work_items(args.quick, args.runs)
    with executor_from(args) as ex:
        runs = parallel_map(run_one, items, executor=ex, progress=not args.quiet,
                            desc="robustness")
    table = summarise(cells, runs)
    print_table({"experiment": "{}", "cell": "{}", "noise": "{:.3f}", "pp px": "{:.1f}",
                 "runs": "{}", "success": "{:.2f}", "pos err m (med/max)": "{}",
                 "head deg (med/max)": "{}", "|dv0| px max": "{}", "|du0| px max": "{}",
                 "stopped": "{}"},
                [[c["experiment"], label(c), c["noise"], c["pp_error_px"], c["runs"],
                  c["success_rate"],
                  f"{c['position_error_m']['median']:.2e}/{c['position_error_m']['max']:.2e}",
                  f"{c['orientation_error_deg']['median']:.3f}/"
                  f"{c['orientation_error_deg']['max']:.3f}",
                  "-" if c["horizon_error_px_max"] is None
                  else f"{c['horizon_error_px_max']:.2f}",
                  "-" if c["column_error_px_max"] is None
                  else f"{c['column_error_px_max']:.2f}", c["stopped"]] for c in table])
    missed = [c for c in table if c["success_rate"] < TARGET]
    print(f"cells below the {TARGET:.0%} target: {len(missed)} of {len(table)}")
    for r in runs:
        if not r["success"]:
            print(f"  not a success: {r['experiment']} cell {r['cell']} noise {r['noise']} pp "
                  f"{r['pp_error_px']} px latency {r['latency_s']} s focal "
                  f"{r['focal_error']:+g} run {r['run']}: {r['reason']}")
    return {"runs": runs, "cells": table, "noise": list(QUICK["noise"] if args.quick else NOISE),
            "pp_error_px": list(QUICK["pp"] if args.quick else PP_ERROR_PX),
            "latency_s": LATENCY_S, "focal_errors": list(FOCAL_ERRORS),
            "experiments": list(EXPERIMENTS), "seed": SEED, "target": TARGET,
            "runs_per_cell": QUICK["runs"] if args.quick else args.runs,
            "leash_m": LEASH_M, "limits": list(SAMPLED_LIMITS), "loops": LOOPS,
            "noise_units": "grey levels of the [0, 1] image (contrast 0.6; 1/255 = one "
                           "8-bit level)"}


def _rate_map(ax, data: dict, name: str, kind: str) -> None:
    noise, pp = data["noise"], data["pp_error_px"]
    cs = {(c["noise"], c["pp_error_px"]): c for c in data["cells"]
          if c["experiment"] == name and c["kind"] == kind}
    rate = np.full((len(pp), len(noise)), np.nan)
    for i, e in enumerate(pp):
        for j, s in enumerate(noise):
            c = cs.get((s, e))
            if c is None:
                continue
            rate[i, j] = c["success_rate"]
            n = c["runs"]
            ax.text(j, i, f"{c['success_rate']:.0%}\n{n} run{'' if n == 1 else 's'}",
                    ha="center", va="center", fontsize=7)
    ax.imshow(np.ma.masked_invalid(rate), vmin=0, vmax=1, cmap="RdYlGn", origin="lower",
              aspect="auto")
    ax.set_xticks(range(len(noise)), [f"{s:g}" for s in noise])
    ax.set_yticks(range(len(pp)), [f"{e:g}" for e in pp])
    ax.set_xlabel("pixel noise sigma (grey levels, contrast 0.6)")
    ax.set_ylabel("principal-point error (px)")
    ax.grid(False)


def plot(data: dict, out) -> None:
    names = data["experiments"]
    fig, axes = plt.subplots(len(names), 4, figsize=(17, 3.8 * len(names)),
                             constrained_layout=True, squeeze=False)
    for row, name in enumerate(names):
        short = name.replace("exp_", "").replace("_", " ")
        ax = axes[row, 0]
        _rate_map(ax, data, name, "grid")
        ax.set_title(f"{short}: success (<= 1 cm, 0.5 deg), no latency",
                     fontsize=8)
        ax = axes[row, 1]
        _rate_map(ax, data, name, "latency")
        ax.set_title(f"{short}: success, latency {data['latency_s']:g} s (one frame)"
                     + ("" if not any(c["kind"] == "latency" for c in data["cells"])
                        else ", at the corners"), fontsize=8)
        ax = axes[row, 2]
        cells = [c for c in data["cells"] if c["experiment"] == name]
        for k, c in enumerate(cells):
            rs = [r for r in data["runs"] if r["cell"] == c["cell"]]
            ys = np.maximum(finite([r["orientation_error_deg"] for r in rs]), 1e-5)
            ok = np.array([r["success"] for r in rs], dtype=bool)
            xs = np.full(len(ys), k, dtype=float)
            ax.semilogy(xs[ok], ys[ok], "o", ms=3, mfc="none", color="C0")
            ax.semilogy(xs[~ok], ys[~ok], "x", ms=4, color="C3")
        ax.axhline(0.5, color="0.5", ls=":", lw=0.8)
        ax.set_xticks(range(len(cells)),
                      [f"{c['noise']:g}/{c['pp_error_px']:g}"
                       + {"grid": "", "latency": " L", "focal": f" f{c['focal_error']:+.0%}"}
                       [c["kind"]] for c in cells], rotation=90, fontsize=6)
        ax.set_xlabel("cell: noise / pp error px (L: latency; f: calibrated, focal error)")
        ax.set_ylabel("final heading error (deg)")
        ax.set_title(f"{short}: final heading error, every run (x: not a success)",
                     fontsize=8)
        ax = axes[row, 3]
        rs = [r for r in data["runs"] if r["experiment"] == name]
        column = data["loops"][name].get("principal_column") == "estimate"
        key, k, what = (("column_error_px", 0, "u0") if column else
                        ("horizon_error_px", 1, "v0"))
        e = finite([r.get(key) for r in rs])
        given = finite([r["pp_error_uv_px"][k] for r in rs])
        ax.plot(given, e, "o", ms=3, mfc="none")
        ax.axhline(0.0, color="0.5", lw=0.8)
        if not np.isfinite(e).any():
            ax.text(0.5, 0.5, f"horizon = \"{LOOPS[name].get('horizon', 'given')}\": "
                    "the given row is used\n(one object: no spare condition to estimate it)",
                    transform=ax.transAxes, ha="center", va="center", fontsize=8)
        ax.set_xlabel(f"error of the given {what} (px)")
        ax.set_ylabel(f"error of the estimated {what} (px)")
        ax.set_title(f"{short}: the {'principal column' if column else 'horizon row'} "
                     "estimated from the first frame", fontsize=8)
    save_figure(fig, out, "robustness")


def checks(data: dict) -> None:
    for r in data["runs"]:
        where = (f"run {r['experiment']} cell {r['cell']} noise {r['noise']} pp "
                 f"{r['pp_error_px']}")
        check(isinstance(r["reason"], str) and r["reason"] != "", f"{where}: no reason")
        check(r["position_error_m"] is not None and math.isfinite(r["position_error_m"]),
              f"{where}: non-finite final error ({r['reason']})")
        if "max_excursion_m" in data["loops"][r["experiment"]]:  # the tracked loop's rules
            v_max, w_max = data["limits"]
            check(r["max_distance_m"] - r["start_distance_m"] <= data["leash_m"] + 1e-9,
                  f"{where}: beyond its start distance + {data['leash_m']} m")
            check(r["max_speed_m_s"] <= v_max * (1 + 1e-9)
                  and r["max_turn_rate_rad_s"] <= w_max * (1 + 1e-9),
                  f"{where}: a command beyond the velocity limits")
    if data["quick"]:
        return
    for c in data["cells"]:
        if c["noise"] == 0.0 and c["pp_error_px"] == 0.0:
            check(c["success_rate"] == 1.0,
                  f"{c['experiment']} ({label(c)}), no pixel noise and no principal-point "
                  "error: the run did not converge to 1 cm and 0.5 deg")


def options(parser) -> None:
    parser.add_argument("--runs", type=int, default=RUNS_PER_CELL, metavar="N",
                        help="runs per cell with noise or an error (default: %(default)s)")


if __name__ == "__main__":
    run(compute, plot, checks, __doc__, options=options)
