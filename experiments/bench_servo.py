"""Benchmark: vision-in-the-loop servoing, per-frame cost and final accuracy.

The paper's two experiments (scenarios ``exp_circular_known`` and
``exp_general_motion``: 2.5 frames/s, the printed gains, rendered images) run with every
frame's pipeline stages timed by :class:`epiopt.timing.TimedMeasurement` (render, the
simulator's visibility check ``visible``, extract, match, fit, estimate; ``other``: the
rest of the measurement; ``control``: supervisor, law and integration; ``total``: one
frame to the next; ``loop``: ``total`` without the camera's stand-ins, ``render`` and
``visible``; ``total_cpu``: its CPU time) and ``vision``, each frame's ``frame_time_s``:
the robot's own time on the frame, its vision pipeline (extraction, fit, estimate) and
its controller's decision, without the camera's stand-ins or the simulator's
integration. The speed issue's targets for ``vision`` on the general-motion experiment
(median 5 ms, 95th percentile 10 ms) are reported as met or missed. The machine's
speed drifts between runs: full mode also runs REPEATS interleaved pairs of 100 s
general-motion runs, uncompiled and compiled, and reports the spread of their vision
medians and the compiled / uncompiled ratio pair by pair. The timed runs go
one after the other in this process; the PI variants (integral gain of
:func:`epiopt.stability.pi_gain`) use ``--jobs``. Median and 95th percentile per
experiment and pooled, the load averages around the timed runs, and the final errors of
the P and PI runs go to ``data.json``; ``bench_servo.png`` draws the costs.

Self-checks: every frame of the P runs measured and timed; the runs with the compiled
solvers (full mode, timed after the others, where a C compiler is found) end where the
uncompiled ones do, after as many frames (the same iterates); full mode (``--quick`` runs
20 s of each and checks only that): both P runs converged within 1 cm and 0.5 deg, and
the median per-frame cost of the whole loop is at most 20 ms (wall-clock: only reported
under ``epiopt reproduce``, see _common.check_timing).

    python experiments/bench_servo.py [--out figures/bench_servo] [--quick] [--jobs 2]
"""

from __future__ import annotations

import dataclasses
import os
import platform
import time

import numpy as np
from _common import check, check_timing, executor_from, finite, plt, print_table, run, save_figure

from epiopt.estimation.solvers import find_compiler
from epiopt.parallel import parallel_map
from epiopt.stability import pi_gain
from epiopt.timing import COSTS, STAGES, TimedMeasurement, cost_statistics, frame_costs

#: This script's entry in the registry of `epiopt reproduce` (see epiopt.registry).
FIGURE = {"key": "bench_servo", "paper": False, "order": 90, "figures": [
    ["bench_servo", "vision-in-the-loop servoing: per-frame cost and final accuracy"]]}

EXPERIMENTS = ("exp_circular_known", "exp_general_motion")
TOL_POSITION_M, TOL_HEADING_DEG = 0.01, 0.5
TARGET_MEDIAN_MS = 20.0
#: The speed targets of the robot's vision frame on the general-motion experiment (ms):
#: reported, not checked (wall-clock, and a target not yet met).
VISION_TARGET_MS = {"median": 5.0, "p95": 10.0}
#: Interleaved pairs (uncompiled, compiled) of general-motion runs of REPEAT_DURATION_S
#: seconds, for the spread of the vision frame's median (full mode, with a C compiler).
REPEATS = 4
REPEAT_DURATION_S = 100.0
#: The table row of a run with the compiled solvers.
COMPILED_ROW = "{} compiled"
#: The costs tabulated: the timed stages and totals, and each frame's ``frame_time_s``.
TABLE_COSTS = (*COSTS, "vision")
QUICK_DURATION_S = 20.0
#: The keys of a run's result recorded per run.
RUN_KEYS = ("position_error_m", "orientation_error_deg", "converged", "success",
            "time_to_converge_s", "phase_switch_s", "frames", "failed_frames", "duration_s",
            "reason")


def _summary(item: dict, d: dict) -> dict:
    return {"scenario": item["scenario"], "law": item["law"],
            "lambda_i": item["overrides"].get("lambda_i", 0.0), **{k: d[k] for k in RUN_KEYS}}


def _compiled(scenario) -> dict:
    """The scenario's estimator table with the compiled solvers switched on."""
    est = dict(scenario.params.estimator or {})
    options = est.get("options") or {}
    if not isinstance(options, dict):  # an EstimatorOptions
        options = dataclasses.asdict(options)
    return {**est, "options": {**options, "compiled": True}}


def _repeat_scenario(scenario, compiled: bool):
    """A repeat run: the first REPEAT_DURATION_S of the scenario, solvers as asked."""
    over = {"duration_s": REPEAT_DURATION_S}
    if compiled:
        over["estimator"] = _compiled(scenario)
    return scenario.replace(**over)


def _vision_ms(res) -> list[float]:
    """Each frame's ``frame_time_s`` of a run, milliseconds."""
    return [1e3 * f.frame_time_s for f in res.frames]


def vision_median(scenario) -> float:
    """The median ``frame_time_s`` (ms) of a run of ``scenario``'s image loop, first frame
    (the solvers' set-up) left out."""
    from epiopt.simulation import simulate

    res = simulate(scenario.replace(measurement="image"), quiet=True)
    return float(np.median(_vision_ms(res)[1:]))


def _row(run: dict) -> str:
    """The table row of a timed run: its scenario, marked when its solvers were compiled."""
    return COMPILED_ROW.format(run["scenario"]) if run.get("compiled") else run["scenario"]


def timed_run(item: dict) -> dict:
    """One experiment in the image loop with per-frame timing (in this process)."""
    from epiopt.scenario import load_scenario
    from epiopt.simulation import simulate

    scenario = load_scenario(item["scenario"]).replace(**item["overrides"])
    model = TimedMeasurement.for_scenario(scenario, "image")
    t0 = time.perf_counter()
    res = simulate(scenario, measurement=model)
    wall = time.perf_counter() - t0
    costs = frame_costs(model.frames)
    costs["vision"] = _vision_ms(res)
    return {**_summary(item, res.to_dict()), "wall_time_s": wall, "setup_s": model.setup_s,
            "costs_ms": costs}


def final_run(item: dict) -> dict:
    """One experiment in the image loop, untimed (picklable work item)."""
    from epiopt.scenario import load_scenario
    from epiopt.simulation import simulate

    t0 = time.perf_counter()
    res = simulate(load_scenario(item["scenario"]).replace(**item["overrides"]))
    return {**_summary(item, res.to_dict()), "wall_time_s": time.perf_counter() - t0}


def compute(args) -> dict:
    from epiopt.scenario import load_scenario

    base = {"duration_s": QUICK_DURATION_S} if args.quick else {}
    load_before = list(os.getloadavg())
    timed = [timed_run({"scenario": name, "law": "P", "overrides": dict(base)})
             for name in EXPERIMENTS]
    # the same runs with the compiled solvers (epiopt.estimation.solvers), where there is
    # a C compiler (full mode): their libraries are built (or loaded from the disk cache)
    # at the first frame's solve, which is the first frame's cost
    compiler = None if args.quick else find_compiler()
    compiled = [] if compiler is None else [
        {**timed_run({"scenario": name, "law": "P",
                      "overrides": {**base, "estimator": _compiled(load_scenario(name))}}),
         "compiled": True} for name in EXPERIMENTS]
    # the machine's speed drifts between runs: interleaved pairs (uncompiled, compiled) of
    # shorter general-motion runs give the spread of the vision frame's median, and the
    # compiled solvers' paired ratio
    repeats = [] if compiler is None else [
        {"pair": k, "compiled": comp,
         "vision_median_ms": vision_median(_repeat_scenario(load_scenario(
             "exp_general_motion"), comp))}
        for k in range(REPEATS) for comp in (False, True)]
    load_after = list(os.getloadavg())
    pi_items = [{"scenario": name, "law": "PI",
                 "overrides": {**base, "lambda_i": pi_gain(load_scenario(name))}}
                for name in EXPERIMENTS]
    with executor_from(args) as ex:
        pi_runs = parallel_map(final_run, pi_items, executor=ex, progress=not args.quiet,
                               desc="bench_servo PI")
    pooled = {k: [v for r in timed for v in r["costs_ms"][k]] for k in TABLE_COSTS}
    table = {"all": {k: cost_statistics(v) for k, v in pooled.items()}}
    for r in [*timed, *compiled]:
        table[_row(r)] = {k: cost_statistics(v) for k, v in r["costs_ms"].items()}
    print_table({"per-frame cost (ms), median / p95": "{}", **{c: "{}" for c in TABLE_COSTS}},
                [[key] + [f"{row[c]['median']:.2f}/{row[c]['p95']:.1f}" for c in TABLE_COSTS]
                 for key, row in table.items()])
    print(f"load averages (1, 5, 15 min) before the timed runs {load_before}, after "
          f"{load_after} on {os.cpu_count()} CPUs")
    if repeats:
        med = {c: [r["vision_median_ms"] for r in repeats if r["compiled"] == c]
               for c in (False, True)}
        ratio = [b / a for a, b in zip(med[False], med[True], strict=True)]
        print(f"vision frame median over {REPEATS} interleaved pairs of {REPEAT_DURATION_S:g} s "
              f"general-motion runs: uncompiled {min(med[False]):.2f}-{max(med[False]):.2f} ms "
              f"(median {np.median(med[False]):.2f}), compiled {min(med[True]):.2f}-"
              f"{max(med[True]):.2f} ms (median {np.median(med[True]):.2f}); compiled / "
              f"uncompiled {min(ratio):.2f}-{max(ratio):.2f} (median {np.median(ratio):.2f})")
    vision_met = {}
    for row in ("exp_general_motion", COMPILED_ROW.format("exp_general_motion")):
        if row not in table:
            print(f"{row}: not run (--quick, or no C compiler found)")
            continue
        gm = table[row]["vision"]
        vision_met[row] = {k: bool(gm[k] <= VISION_TARGET_MS[k]) for k in VISION_TARGET_MS}
        print(f"vision frame (frame_time_s) on {row}: "
              + ", ".join(f"{k} {gm[k]:.2f} ms (target {VISION_TARGET_MS[k]:g} ms, "
                          f"{'met' if vision_met[row][k] else 'missed'})"
                          for k in VISION_TARGET_MS))
    print("setup (desired view, NLP): "
          + ", ".join(f"{r['scenario']} {r['setup_s']:.2f} s" for r in timed))
    print_table({"run": "{}", "pos err (m)": "{:.3e}", "head err (deg)": "{:.3e}",
                 "conv": "{}", "t_conv (s)": "{:.1f}", "switch (s)": "{:.1f}",
                 "failed": "{}"},
                [[f"{r['scenario']} {r['law']}", r["position_error_m"],
                  r["orientation_error_deg"], r["converged"], r["time_to_converge_s"],
                  r["phase_switch_s"], r["failed_frames"]] for r in [*timed, *pi_runs]])
    return {
        "stages": list(STAGES), "costs": table,
        "frame_costs_ms": {_row(r): r["costs_ms"] for r in [*timed, *compiled]},
        "runs": [{k: v for k, v in r.items() if k != "costs_ms"} for r in timed] + pi_runs,
        "compiled_runs": [{k: v for k, v in r.items() if k != "costs_ms"} for r in compiled],
        "compiler": compiler,
        "repeats": repeats,
        "target_median_ms": TARGET_MEDIAN_MS,
        "vision_target_ms": VISION_TARGET_MS,
        "vision_met": vision_met,
        "tolerances": {"position_m": TOL_POSITION_M, "heading_deg": TOL_HEADING_DEG},
        "machine": {"cpus": os.cpu_count(), "load_average_before": load_before,
                    "load_average_after": load_after,
                    "platform": platform.platform(), "python": platform.python_version()},
        "jobs": args.jobs,
    }


def plot(data: dict, out) -> None:
    fig, (ax_bar, ax_hist) = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
    stages = data["stages"]
    names = [k for k in data["costs"] if k != "all"]
    x = np.arange(len(names))
    bottom = np.zeros(len(names))
    labels = {"visible": "visible (the simulator's visibility check)",
              "control": "control + integration"}
    colours = plt.get_cmap("tab10").colors
    for k, st in enumerate(stages):
        h = np.array([data["costs"][n][st]["median"] for n in names])
        ax_bar.bar(x, h, 0.5, bottom=bottom, label=labels.get(st, st),
                   color=colours[k % len(colours)])
        bottom += h
    ax_bar.plot(x, [data["costs"][n]["total"]["median"] for n in names], "k_", ms=30,
                mew=2, label="median total")
    ax_bar.axhline(data["target_median_ms"], color="0.4", ls=":", lw=1)
    ax_bar.set_xticks(x, [n.replace("exp_", "").replace(" ", "\n") for n in names])
    ax_bar.set_ylabel("median per-frame cost (ms)")
    ax_bar.set_title("Vision loop cost per frame, by stage (medians)")
    ax_bar.set_ylim(0, 1.6 * max(bottom.max(), data["target_median_ms"]))  # legend room
    ax_bar.legend(fontsize=7, ncol=2, loc="upper left", markerscale=0.4)  # above them all
    for n in names:
        tot = finite(data["frame_costs_ms"][n]["total"])
        ax_hist.hist(tot, bins=np.linspace(0, max(60.0, np.nanpercentile(tot, 99)), 61),
                     histtype="step", label=n.replace("exp_", ""))
    ax_hist.axvline(data["target_median_ms"], color="0.4", ls=":", lw=1)
    ax_hist.set_xlabel("per-frame cost of the whole loop (ms)")
    ax_hist.set_ylabel("frames")
    ax_hist.set_title("Distribution over the frames")
    ax_hist.legend()
    save_figure(fig, out, "bench_servo", pdf=False)


def checks(data: dict) -> None:
    for name in EXPERIMENTS:
        check(data["costs"][name]["total"]["n"] > 0, f"{name}: no timed frames")
    for r in data["runs"]:
        if r["law"] != "P":  # the PI variant is reported, whatever its outcome
            continue
        check(r["success"] and r["failed_frames"] == 0,
              f"{r['scenario']} {r['law']}: {r['failed_frames']} failed frames ({r['reason']})")
    by_name = {r["scenario"]: r for r in data["runs"] if r["law"] == "P"}
    for r in data.get("compiled_runs", []):  # the same iterates (epiopt.estimation.solvers)
        ref = by_name[r["scenario"]]
        check(r["position_error_m"] == ref["position_error_m"]
              and r["orientation_error_deg"] == ref["orientation_error_deg"]
              and r["frames"] == ref["frames"],
              f"{r['scenario']}: the compiled solvers' run ended elsewhere "
              f"({r['position_error_m']:.6g} m, {r['orientation_error_deg']:.6g} deg) than "
              f"the uncompiled one's ({ref['position_error_m']:.6g} m, "
              f"{ref['orientation_error_deg']:.6g} deg)")
    if data["quick"]:
        return
    tol = data["tolerances"]
    for r in data["runs"]:
        if r["law"] != "P":
            continue
        check(r["converged"] and r["position_error_m"] <= tol["position_m"]
              and r["orientation_error_deg"] <= tol["heading_deg"],
              f"{r['scenario']} (P law): final error {r['position_error_m']:.3g} m, "
              f"{r['orientation_error_deg']:.3g} deg, not within {tol['position_m']} m and "
              f"{tol['heading_deg']} deg ({r['reason']})")
    med = data["costs"]["all"]["total"]["median"]
    check_timing(med <= data["target_median_ms"],
                 f"median per-frame cost of the vision loop {med:.1f} ms > "
                 f"{data['target_median_ms']} ms (1, 5, 15 min load averages before the "
                 f"timed runs {data['machine']['load_average_before']})")


if __name__ == "__main__":
    run(compute, plot, checks, __doc__)
