"""Benchmark: vision-in-the-loop servoing, per-frame cost and final accuracy.

The paper's two experiments re-enacted in simulation with rendered camera images
(shipped scenarios ``exp_circular_known``, Section 6.1.1, and ``exp_general_motion``,
Section 6.1.2: 2.5 frames/s, the printed gains, ``measurement = "image"``). Every
camera frame runs the whole vision loop of :class:`epiopt.measurement.ImageMeasurement`:
render the image (:func:`epiopt.imaging.render`), extract the contours
(:func:`~epiopt.imaging.extract_contours`), match them to the desired view
(:func:`~epiopt.imaging.match_contours`), fit closed B-splines
(:func:`epiopt.contours.fit_closed_bspline`), estimate the epipoles
(:class:`epiopt.estimation.EpipoleEstimator`, warm-started), then the supervisor and
control law and the integration of the robot over the frame interval
(:func:`epiopt.simulation.simulate`).

Per-frame cost split (wall time, milliseconds)
    ``render``, ``extract``, ``match``, ``fit``, ``estimate``: the pipeline's calls,
    timed by wrapping the model's stage functions; ``other``: the rest of the
    measurement (the simulator's visibility check of the true pose against the scene,
    conversions); ``control``: everything between two measurements (supervisor, law,
    CVODES integration of the frame interval, recording); ``total``: from one frame's
    measurement to the next; ``loop``: ``total`` without ``other`` (what a robot would
    run); ``total_cpu``: the process CPU time of ``total`` (the machine is shared: wall
    times grow with other jobs, CPU times much less). Median and 95th percentile over
    the frames of both experiments together (and per experiment); the load averages
    before and after the timed runs are recorded. The desired view's contours, splines
    and the NLP are prepared once before the run (``setup``, reported apart).

Final accuracy, P vs PI
    ``P``: the paper's proportional laws; ``PI``: the same with the integral action the
    paper suggests (Section 6.1.1), ``lambda_i`` the largest integral gain whose
    linearised overshoot from the 60 deg start is the heading tolerance (:func:`pi_gain`;
    the plant integrates, so the P law has no steady-state error here and any integral
    action overshoots). Final position and heading errors at the end of the run (300 s).

Targets: P runs of both experiments converged, final error <= 1 cm and <= 0.5 deg; median
per-frame wall time of the whole loop (``total``, both experiments' frames together)
<= 20 ms (checked in full mode; ``--quick`` runs 20 s of
each experiment and checks only that every frame succeeded and was timed). The timed
runs run one after the other in this process (parallel runs would share the 2 cores);
the PI runs use ``--jobs``.

    python experiments/bench_servo.py [--out figures/bench_servo] [--quick] [--jobs 2]
"""

from __future__ import annotations

import math
import os
import platform
import time

import numpy as np
from _common import check, executor_from, finite, pi_gain, plt, run, save_figure

from epiopt.parallel import parallel_map

#: This script's entry in the registry of `epiopt reproduce` (see epiopt.registry).
FIGURE = {"key": "bench_servo", "paper": False, "order": 90, "figures": [
    ["bench_servo", "vision-in-the-loop servoing: per-frame cost and final accuracy"]]}

EXPERIMENTS = ("exp_circular_known", "exp_general_motion")
STAGES = ("render", "extract", "match", "fit", "estimate", "other", "control")
TOTALS = ("total", "loop", "total_cpu")
TOL_POSITION_M, TOL_HEADING_DEG = 0.01, 0.5
TARGET_MEDIAN_MS = 20.0
QUICK_DURATION_S = 20.0


class _Timed:
    """A callable that adds its wall time to ``frame[key]`` of the current frame."""

    def __init__(self, fn, clock, key):
        self.fn, self.clock, self.key = fn, clock, key

    def __call__(self, *args, **kwargs):
        t0 = time.perf_counter()
        try:
            return self.fn(*args, **kwargs)
        finally:
            cur = self.clock.current
            cur[self.key] = cur.get(self.key, 0.0) + time.perf_counter() - t0


class TimedImageMeasurement:
    """The scenario's ``ImageMeasurement`` with every pipeline stage timed per frame.

    Wraps the model's stage functions (``render``, ``extract``, ``match``, ``fit`` and
    the estimator's ``solve``); ``measure`` records the start and end of every call.
    """

    name = "image"

    def __init__(self, scenario):
        from epiopt.measurement import ImageMeasurement, make_measurement

        t0 = time.perf_counter()
        self.current: dict = {}
        model = make_measurement("image", scenario)
        if not isinstance(model, ImageMeasurement):
            raise TypeError("the image measurement is not an ImageMeasurement")
        self.setup_s = time.perf_counter() - t0
        for key, attr in (("render", "render"), ("extract", "extract"), ("match", "match"),
                          ("fit", "fit")):
            if not callable(getattr(model.views, attr, None)):
                raise TypeError(f"ImageMeasurement has no stage function {attr!r} to time")
            setattr(model.views, attr, _Timed(getattr(model.views, attr), self, key))
        model.estimator.solve = _Timed(model.estimator.solve, self, "estimate")
        self.model = model
        self.frames: list[dict] = []

    def measure(self, pose):
        self.current = {}
        c0, t0 = time.process_time(), time.perf_counter()
        meas = self.model.measure(pose)
        t1 = time.perf_counter()
        rec = {k: self.current.get(k, 0.0) for k in STAGES[:-2]}
        rec["measure"] = t1 - t0
        rec["other"] = rec["measure"] - sum(rec[k] for k in STAGES[:-2])
        rec["start"], rec["end"], rec["start_cpu"] = t0, t1, c0
        self.frames.append(rec)
        return meas


def frame_costs(frames: list[dict]) -> dict:
    """Per-frame stage times in ms (``control`` and ``total`` need the next frame).

    ``total``: wall time from one frame's measurement to the next; ``loop``: the same
    without ``other`` (the simulator's visibility check against the true scene, which a
    robot does not run); ``total_cpu``: the process CPU time of ``total`` (less
    sensitive to other jobs on the machine).
    """
    out = {k: [] for k in (*STAGES, *TOTALS)}
    for k in range(len(frames) - 1):
        f, nxt = frames[k], frames[k + 1]
        for key in STAGES[:-1]:
            out[key].append(1e3 * f[key])
        out["control"].append(1e3 * (nxt["start"] - f["end"]))
        out["total"].append(1e3 * (nxt["start"] - f["start"]))
        out["loop"].append(out["total"][-1] - out["other"][-1])
        out["total_cpu"].append(1e3 * (nxt["start_cpu"] - f["start_cpu"]))
    return out


def timed_run(item: dict) -> dict:
    """One experiment in the image loop with per-frame timing (in this process)."""
    from epiopt.scenario import load_scenario
    from epiopt.simulation import simulate

    scenario = load_scenario(item["scenario"]).replace(**item["overrides"])
    model = TimedImageMeasurement(scenario)
    t0 = time.perf_counter()
    res = simulate(scenario, measurement=model)
    wall = time.perf_counter() - t0
    d = res.to_dict()
    return {**_summary(item, d), "wall_time_s": wall, "setup_s": model.setup_s,
            "costs_ms": frame_costs(model.frames)}


def final_run(item: dict) -> dict:
    """One experiment in the image loop, untimed (picklable work item)."""
    from epiopt.scenario import load_scenario
    from epiopt.simulation import simulate

    scenario = load_scenario(item["scenario"])
    overrides = dict(item["overrides"])
    if overrides.pop("pi", False):
        overrides["lambda_i"] = pi_gain(scenario)
    t0 = time.perf_counter()
    res = simulate(scenario.replace(**overrides))
    return {**_summary(item, res.to_dict()), "wall_time_s": time.perf_counter() - t0}


def _summary(item: dict, d: dict) -> dict:
    return {"scenario": item["scenario"], "law": item["law"],
            "lambda_i": item["overrides"].get("lambda_i", 0.0),
            "position_error_m": d["position_error_m"],
            "orientation_error_deg": d["orientation_error_deg"],
            "converged": d["converged"], "success": d["success"],
            "time_to_converge_s": d["time_to_converge_s"],
            "phase_switch_s": d["phase_switch_s"], "frames": d["frames"],
            "failed_frames": d["failed_frames"], "duration_s": d["duration_s"],
            "reason": d["reason"]}


def stats(values) -> dict:
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return {"n": 0, "median": math.nan, "p95": math.nan, "mean": math.nan,
                "max": math.nan}
    return {"n": int(v.size), "median": float(np.median(v)),
            "p95": float(np.percentile(v, 95)), "mean": float(np.mean(v)),
            "max": float(np.max(v))}


def compute(args) -> dict:
    from epiopt.scenario import load_scenario

    base = {"duration_s": QUICK_DURATION_S} if args.quick else {}
    load_before = list(os.getloadavg())
    timed = []
    for name in EXPERIMENTS:
        timed.append(timed_run({"scenario": name, "law": "P", "overrides": dict(base)}))
    load_after = list(os.getloadavg())
    pi_items = []
    for name in EXPERIMENTS:
        lam_i = pi_gain(load_scenario(name))
        pi_items.append({"scenario": name, "law": "PI",
                         "overrides": {**base, "lambda_i": lam_i}})
    with executor_from(args) as ex:
        pi_runs = parallel_map(final_run, pi_items, executor=ex, progress=not args.quiet,
                               desc="bench_servo PI")
    pooled = {k: [v for r in timed for v in r["costs_ms"][k]] for k in (*STAGES, *TOTALS)}
    table = {"all": {k: stats(v) for k, v in pooled.items()}}
    for r in timed:
        table[r["scenario"]] = {k: stats(v) for k, v in r["costs_ms"].items()}
    # print the tables
    cols = (*STAGES, *TOTALS)
    print("per-frame cost (ms), median / p95")
    print(f"{'':19s}" + "".join(f"{c:>13s}" for c in cols))
    for key, row in table.items():
        print(f"{key:19s}" + "".join(f"{row[c]['median']:7.2f}/{row[c]['p95']:<5.1f}"
                                     for c in cols))
    print(f"load averages (1, 5, 15 min) before the timed runs {load_before}, after "
          f"{load_after} on {os.cpu_count()} CPUs")
    print("setup (desired view, NLP): "
          + ", ".join(f"{r['scenario']} {r['setup_s']:.2f} s" for r in timed))
    print(f"\n{'run':28s} {'pos err (m)':>12s} {'head err (deg)':>14s} {'conv':>5s} "
          f"{'t_conv (s)':>10s} {'switch (s)':>10s} {'failed':>6s}")
    for r in [*timed, *pi_runs]:
        tc = "-" if r["time_to_converge_s"] is None else f"{r['time_to_converge_s']:.1f}"
        sw = "-" if r["phase_switch_s"] is None else f"{r['phase_switch_s']:.1f}"
        print(f"{r['scenario'] + ' ' + r['law']:28s} {r['position_error_m']:12.3e} "
              f"{r['orientation_error_deg']:14.3e} {str(r['converged']):>5s} {tc:>10s} "
              f"{sw:>10s} {r['failed_frames']:6d}")
    runs = []
    for r in timed:
        runs.append({k: v for k, v in r.items() if k != "costs_ms"})
    return {
        "stages": list(STAGES), "costs": table,
        "frame_costs_ms": {r["scenario"]: r["costs_ms"] for r in timed},
        "runs": runs + pi_runs,
        "target_median_ms": TARGET_MEDIAN_MS,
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
    labels = {"other": "other (simulator's visibility check)",
              "control": "control + integration"}
    for st in stages:
        h = np.array([data["costs"][n][st]["median"] for n in names])
        ax_bar.bar(x, h, 0.5, bottom=bottom, label=labels.get(st, st))
        bottom += h
    ax_bar.plot(x, [data["costs"][n]["total"]["median"] for n in names], "k_", ms=30,
                mew=2, label="median total")
    ax_bar.axhline(data["target_median_ms"], color="0.4", ls=":", lw=1)
    ax_bar.set_xticks(x, [n.replace("exp_", "") for n in names])
    ax_bar.set_ylabel("median per-frame cost (ms)")
    ax_bar.set_title("Vision loop cost per frame, by stage (medians)")
    ax_bar.legend(fontsize=7, ncol=2)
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
    check(med <= data["target_median_ms"],
          f"median per-frame cost of the vision loop {med:.1f} ms > "
          f"{data['target_median_ms']} ms (1, 5, 15 min load averages before the timed "
          f"runs {data['machine']['load_average_before']})")


if __name__ == "__main__":
    run(compute, plot, checks, __doc__)
