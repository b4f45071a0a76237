"""Solver table: IPOPT, CasADi's SQP with qrqp and FATROP, uncompiled and compiled.

The NLPs are the estimator's own (default form, general variant, two objects): every NLP
:class:`epiopt.estimation.EpipoleEstimator` solves along the paper's general-motion path
(2.5 frames/s, exact contours of the default scene, the estimation benchmark's path),
warm-started from the previous frame and cold (multi-start from the coarse grid),
recorded by :func:`epiopt.estimation.solvers.record_path` and replayed from the same
starts by every solver of :data:`epiopt.estimation.solvers.SOLVER_SPECS`
(:func:`~epiopt.estimation.solvers.solver_table`): microseconds per warm NLP and per cold
multi-start solve (the fastest of three runs), CasADi's own part of it and the Python
call overhead apart (wall time minus CasADi's ``t_wall_total``), iterations, NLPs that
did not converge, and the baseline-angle error of the solution against the exact
epipoles. The estimator's own warm and cold solve times (its Python work around the NLP
included) are reported beside, with the default solvers, compiled, and compiled with
SQP-first cold starts (``EstimatorOptions(compiled=True, cold_sqp=True)``). Compiled
forms: :mod:`epiopt.estimation.solvers` (the library of each solver is compiled once and
cached; the first run compiles for about 10 s per solver).

Self-checks: a compiled solver takes the iterations of its uncompiled form and reaches
the same errors (to 1e-9 deg); IPOPT's cold solves and the SQP's warm ones (the
estimator's defaults) are within 0.01 deg of the truth (median; ``--quick``: 0.1 deg).
Wall-clock (reported, checked only with --check-timing outside `epiopt reproduce`): the
compiled SQP warm solve faster than the uncompiled one.

    python experiments/bench_solvers.py [--out figures/bench_solvers] [--quick]   (~1 min)
"""

from __future__ import annotations

import casadi as ca
import numpy as np
from _common import check, check_timing, plt, print_table, run, save_figure

from epiopt.accuracy import EXACT_N_CTRL, exact_splines
from epiopt.configurations import general_motion_poses
from epiopt.estimation import EpipoleEstimator, EstimatorOptions
from epiopt.estimation.solvers import (
    SOLVER_SPECS,
    find_compiler,
    record_path,
    solver_table,
    table_summary,
)
from epiopt.geometry import inverse_displacements
from epiopt.scene import default_scene, paper_poses

#: This script's entry in the registry of `epiopt reproduce` (see epiopt.registry).
FIGURE = {"key": "bench_solvers", "paper": False, "order": 90, "figures": [
    ["bench_solvers", "solvers of the estimator's NLPs (IPOPT, SQP + qrqp, FATROP; compiled "
                      "or not): time per warm and cold solve, iterations, accuracy"]]}

FRAME_RATE_HZ = 2.5
#: The estimator's own solves along the path, with its solver options.
ESTIMATORS = {"default": {}, "compiled": {"compiled": True},
              "compiled, cold SQP": {"compiled": True, "cold_sqp": True}}
#: ``n_frames``: the first frames of the path (None: all of it).
FULL = {"n_frames": None, "n_ctrl": EXACT_N_CTRL, "repeats": 3, "max_err_deg": 0.01}
QUICK = {"n_frames": 6, "n_ctrl": 20, "repeats": 1, "max_err_deg": 0.1}


def compute(args) -> dict:
    size = QUICK if args.quick else FULL
    scene, desired = default_scene(), paper_poses()["desired"]
    cam = scene.camera
    poses = general_motion_poses(FRAME_RATE_HZ)[: size["n_frames"]]
    sd = exact_splines(scene, desired, size["n_ctrl"])
    frames = [exact_splines(scene, p, size["n_ctrl"]) for p in poses]
    truths = [inverse_displacements(cam, p, desired) for p in poses]
    est = {}
    for name, kw in ESTIMATORS.items():
        rec = record_path(EpipoleEstimator(2, options=EstimatorOptions(**kw)), frames, sd,
                          cam.principal_point)
        est[name] = {k: 1e3 * float(np.median(rec[k])) for k in
                     ("warm_time_s", "warm_nlp_time_s", "cold_time_s", "cold_nlp_time_s")}
        if name == "default":
            recorded = rec
    table = solver_table(recorded, truths, cam.fu, repeats=size["repeats"])
    compiler = find_compiler()
    data = {"settings": {**size, "frame_rate_hz": FRAME_RATE_HZ, "n_frames_run": len(poses),
                         "casadi": ca.__version__, "compiler": compiler and compiler[0]},
            "rows": table_summary(table), "table": table, "estimator_ms": est}
    report(data)
    return data


def report(data: dict) -> None:
    rows = [[r["label"], r["kind"], r.get("time_us"), r.get("per_nlp_us"), r.get("overhead_us"),
             r.get("iterations"), r.get("failures"), r.get("n_nlp"), r.get("median_err_deg"),
             r.get("max_err_deg"), r.get("error") or ""] for r in data["rows"]]
    print_table({"solver": "{}", "solve": "{}", "us/solve": "{:.0f}", "us/NLP": "{:.0f}",
                 "overhead us": "{:.0f}", "iter/NLP": "{:.1f}", "failed": "{}", "NLPs": "{}",
                 "median err deg": "{:.2e}", "max err deg": "{:.2e}", "note": "{}"}, rows,
                title=f"Solvers of the estimator's NLPs ({data['settings']['n_frames_run']} "
                      f"frames; CasADi {data['settings']['casadi']})")
    print_table({"estimator": "{}", "warm ms": "{:.2f}", "of which NLP": "{:.2f}",
                 "cold ms": "{:.2f}", "of which NLPs": "{:.2f}"},
                [[name, e["warm_time_s"], e["warm_nlp_time_s"], e["cold_time_s"],
                  e["cold_nlp_time_s"]] for name, e in data["estimator_ms"].items()],
                title="\nThe estimator's solves along the path (medians; its Python work "
                      "around the NLPs included)")


def _row(data: dict, solver: str, kind: str) -> dict:
    return next(r for r in data["rows"] if r["solver"] == solver and r["kind"] == kind)


def plot(data: dict, out) -> None:
    built = [r for r in data["rows"] if not r.get("error")]
    names = list(dict.fromkeys(r["solver"] for r in built))
    labels = [_row(data, n, "warm")["label"] for n in names]
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2))
    y = np.arange(len(names))
    for k, kind in enumerate(("warm", "cold")):
        rows = [_row(data, n, kind) for n in names]
        t = np.array([r["time_us"] for r in rows])
        ov = np.array([r["overhead_us"] * r["n_nlp"] / max(len(data["table"][r["solver"]][kind]
                                                                ["time_s"]), 1) for r in rows])
        axes[k].barh(y, t, color="C0" if kind == "warm" else "C1", label="solve")
        axes[k].barh(y, ov, color="0.3", label="Python call overhead")
        axes[k].set_xscale("log")
        axes[k].set_xlabel(f"microseconds per {kind} solve (median)"
                           + (" (all starts)" if kind == "cold" else ""))
        axes[k].set_yticks(y, labels if k == 0 else [""] * len(y))
        axes[k].legend(loc="lower right", fontsize=8)
        axes[k].set_title(f"({'ab'[k]}) {kind} solves")
        axes[k].set_xlim(left=0.5 * max(min(ov), 1.0))
    for off, kind in ((-0.2, "warm"), (0.2, "cold")):
        rows = [_row(data, n, kind) for n in names]
        axes[2].barh(y + off, [r["iterations"] for r in rows], height=0.4, label=kind,
                     color="C0" if kind == "warm" else "C1")
        for yy, r in zip(y + off, rows, strict=True):
            axes[2].annotate(f"{r['failures']}/{r['n_nlp']} failed, "
                             f"{r['median_err_deg']:.1e} deg", (r["iterations"], yy),
                             xytext=(3, 0), textcoords="offset points", va="center", fontsize=7)
    axes[2].set_yticks(y, [""] * len(y))
    axes[2].set_xlabel("iterations per NLP (mean); NLPs not converged, median error")
    axes[2].set_xlim(right=1.8 * max(r["iterations"] for r in built))
    axes[2].legend(fontsize=8, loc="lower right")
    axes[2].set_title("(c) iterations, failures, accuracy")
    fig.tight_layout()
    save_figure(fig, out, "bench_solvers")
    plt.close(fig)


def checks(data: dict) -> None:
    limit = data["settings"]["max_err_deg"]
    for kind, solver in (("cold", "ipopt"), ("warm", "sqp")):
        r = _row(data, solver, kind)
        check(r["median_err_deg"] <= limit, f"{r['label']} {kind}: median error "
              f"{r['median_err_deg']:.3g} deg above {limit} deg")
    for spec in SOLVER_SPECS:
        if not spec.compiled or data["table"][spec.name]["error"]:
            continue
        if not data["table"][spec.name]["compiled"]:
            print(f"{spec.label}: not compiled (no compiler or compiling failed), not compared")
            continue
        plain = spec.name.removesuffix("-c")
        for kind in ("warm", "cold"):
            a, b = data["table"][spec.name][kind], data["table"][plain][kind]
            check(a["iterations"] == b["iterations"], f"{spec.label} {kind}: iterations "
                  "differ from the uncompiled solver's")
            diff = np.nanmax(np.abs(np.subtract(a["err_deg"], b["err_deg"]))) if a["err_deg"] \
                else 0.0
            check(diff <= 1e-9, f"{spec.label} {kind}: errors differ from "
                  f"the uncompiled solver's by {diff:.3g} deg")
    if data["table"]["sqp-c"]["compiled"]:
        fast, slow = _row(data, "sqp-c", "warm"), _row(data, "sqp", "warm")
        check_timing(fast["per_nlp_us"] < slow["per_nlp_us"], "the compiled SQP warm solve "
                     f"({fast['per_nlp_us']:.0f} us) is not faster than the uncompiled one "
                     f"({slow['per_nlp_us']:.0f} us)")


if __name__ == "__main__":
    run(compute, plot, checks, __doc__)
