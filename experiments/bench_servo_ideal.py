"""Benchmark: accuracy of the ideal closed loop at the paper's simulation settings.

The Fig. 11 runs (scenarios ``fig11_rhat0_*``) from the printed start (``theta = +60``
deg) and from the mirrored start on the other side of the goal (``-60`` deg), then the
Fig. 12 runs and, in full mode, the Fig. 11 runs in the sampled loop at 2.5 frames/s
(exact epipoles at the frames). Per run: final position and heading errors, final radius
estimate, time to stay within 1e-4 m and 0.01 deg, phase switch, wall time. Prints the
table; draws ``bench_servo_ideal.png`` (distance to the goal); the numbers go to
``data.json``.

Self-check: final errors <= 1e-4 m and <= 0.01 deg for every Fig. 11 run, both sides, in
the ideal loop.

    python experiments/bench_servo_ideal.py [--out DIR] [--quick]
"""

from __future__ import annotations

import time

import numpy as np
from _common import check, finite, plt, print_table, run, save_figure, sweep

from epiopt.configurations import mirrored_start

#: This script's entry in the registry of `epiopt reproduce` (see epiopt.registry).
FIGURE = {"key": "bench_servo_ideal", "paper": False, "order": 80, "figures": [
    ["bench_servo_ideal", "ideal closed loop at the paper's settings: final errors on both "
                          "sides of the goal, continuous vs sampled"]]}

FIG11 = ("fig11_rhat0_0p1", "fig11_rhat0_1", "fig11_rhat0_2", "fig11_rhat0_3")
FIG12 = ("fig12_rhat0_3", "fig12_rhat0_0")
TOL_POSITION_M, TOL_HEADING_DEG = 1e-4, 0.01


def run_one(item: dict) -> dict:
    """One closed-loop run (picklable): a shipped scenario with overrides."""
    from epiopt.geometry import PlanarPose
    from epiopt.scenario import load_scenario
    from epiopt.simulation import simulate

    scenario = load_scenario(item["scenario"])
    overrides = dict(item["overrides"])
    if "initial" in overrides:
        overrides["initial"] = PlanarPose.from_degrees(*overrides["initial"])
    t0 = time.perf_counter()
    res = simulate(scenario, **overrides)
    wall = time.perf_counter() - t0
    d = res.to_dict()
    tr = res.to_dict(trajectory=True)["trajectory"]
    return {
        "label": item["label"], "group": item["group"], "scenario": item["scenario"],
        "side": item["side"], "measurement": d["measurement"], "loop": d["loop"],
        "position_error_m": d["position_error_m"],
        "orientation_error_deg": d["orientation_error_deg"],
        "r_hat_final": tr["r_hat"][-1], "r_hat0": scenario.params.control.r_hat0,
        "converged": d["converged"], "success": d["success"],
        "time_to_converge_s": d["time_to_converge_s"], "phase_switch_s": d["phase_switch_s"],
        "reason": d["reason"], "wall_time_s": wall, "frames": d["frames"],
        "t": tr["t"][::5], "distance": res.position_errors[::5].tolist(),
    }


def items(quick: bool) -> list[dict]:
    out = []
    for name in FIG11:
        for side, extra in (("+60", {}), ("-60", {"initial": mirrored_start()})):
            base = {"tol_position_m": TOL_POSITION_M, "tol_heading_deg": TOL_HEADING_DEG}
            out.append({"label": f"{name} theta={side}", "group": "fig11 ideal",
                        "scenario": name, "side": side, "overrides": {**base, **extra}})
            if not quick:
                out.append({"label": f"{name} theta={side} 2.5 fps",
                            "group": "fig11 sampled 2.5 fps", "scenario": name,
                            "side": side, "overrides": {**base, **extra,
                                                        "measurement": "ideal-sampled",
                                                        "frame_rate_hz": 2.5}})
    for name in FIG12:
        out.append({"label": name, "group": "fig12 ideal", "scenario": name, "side": "+60",
                    "overrides": {}})
    return out


def compute(args) -> dict:
    runs = sweep(args, run_one, items(args.quick), "bench_servo_ideal")
    print_table({"run": "{}", "pos err (m)": "{:.3e}", "head err (deg)": "{:.3e}",
                 "r_hat": "{:.6f}", "t_conv (s)": "{:.1f}", "switch (s)": "{:.2f}",
                 "wall (s)": "{:.2f}"},
                [[r[k] for k in ("label", "position_error_m", "orientation_error_deg",
                                 "r_hat_final", "time_to_converge_s", "phase_switch_s",
                                 "wall_time_s")] for r in runs])
    fig11 = [r for r in runs if r["group"] == "fig11 ideal"]
    summary = {
        "fig11_max_position_error_m": max(r["position_error_m"] for r in fig11),
        "fig11_max_orientation_error_deg": max(r["orientation_error_deg"] for r in fig11),
        "fig11_mean_wall_time_s": float(np.mean([r["wall_time_s"] for r in fig11])),
    }
    print(f"Fig. 11, ideal loop, both sides: max position error "
          f"{summary['fig11_max_position_error_m']:.3e} m, max heading error "
          f"{summary['fig11_max_orientation_error_deg']:.3e} deg "
          f"(claim: <= {TOL_POSITION_M:g} m, <= {TOL_HEADING_DEG:g} deg)")
    return {"runs": runs, "summary": summary, "tolerances": {
        "position_m": TOL_POSITION_M, "heading_deg": TOL_HEADING_DEG}}


def plot(data: dict, out) -> None:
    groups = sorted({r["group"] for r in data["runs"]})
    fig, axes = plt.subplots(1, len(groups), figsize=(4.2 * len(groups), 3.6),
                             constrained_layout=True, squeeze=False)
    for ax, group in zip(axes[0], groups, strict=True):
        for r in (r for r in data["runs"] if r["group"] == group):
            ls = "-" if r["side"] == "+60" else "--"
            ax.semilogy(finite(r["t"]), np.maximum(finite(r["distance"]), 1e-12), ls=ls,
                        label=r["label"].replace(" 2.5 fps", ""))
        ax.axhline(data["tolerances"]["position_m"], color="0.5", lw=0.8, ls=":")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("distance to the goal (m)")
        ax.set_title(group)
        ax.legend(fontsize=6)
    save_figure(fig, out, "bench_servo_ideal", pdf=False)


def checks(data: dict) -> None:
    tol = data["tolerances"]
    for r in data["runs"]:
        if r["group"] != "fig11 ideal":
            continue
        check(r["position_error_m"] is not None
              and r["position_error_m"] <= tol["position_m"]
              and r["orientation_error_deg"] <= tol["heading_deg"],
              f"{r['label']}: final errors {r['position_error_m']} m, "
              f"{r['orientation_error_deg']} deg exceed {tol['position_m']} m, "
              f"{tol['heading_deg']} deg ({r['reason']})")


if __name__ == "__main__":
    run(compute, plot, checks, __doc__)
