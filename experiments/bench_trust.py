"""Trust benchmark of the epipole estimator: is a confident answer right, and does it know?

Draws the seeded configuration sets of :mod:`epiopt.trust` (near, general, circle, small,
mirror, three; 200 configurations each), renders both views at 320x240, extracts and fits
their contours and solves each configuration with the estimator in two variants
(uncalibrated with a +-20 % focal-length prior, and calibrated); then times warm and cold
solves along the paper's general-motion path. The sets, variants, measures, targets and
timing are defined in the docstring of :mod:`epiopt.trust`, which also holds the code
that draws, solves and scores them; this script runs it, writes the numbers and draws the
figure: the verdicts (confident, ambiguous, failed; confident wrong marked) per set and
variant, the errors of the confident answers, and their error / stated std against the
half-normal law.

Self-check (full run): the key claim, no confident wrong answer (error > 5 deg with
success) in the sets near, small and three, both variants (:data:`epiopt.trust.CLAIM_SETS`);
with ``--check-timing`` (the default, not under epiopt reproduce) also the warm (<= 5 ms)
and cold (<= 50 ms) solve medians. Every
target of :data:`epiopt.trust.TARGETS` is computed and reported with met / missed in
summary.md and data.json (``evaluation``); a missed target does not fail the run.
``--quick`` (two configurations per set, 6 frames of the path) checks only that the
script runs and that its numbers are finite.

Run: ``python experiments/bench_trust.py [--out figures/bench_trust] [--jobs 2]
[--no-check-timing] [--quick]`` (writes data.json: settings, per-configuration records by
set, summaries, timing, targets and their evaluation; summary.md: the tables and the
claim; bench_trust.png / .pdf).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
from _common import check, plt, run, save_figure, sweep

from epiopt.trust import (
    STD_MULTIPLE,
    TRAJ_FRAMES_QUICK,
    VARIANTS,
    WRONG_DEG,
    claim_violations,
    evaluate,
    missed_targets,
    percent,
    results,
    run_one,
    summary_table,
    timing,
    work_items,
)

#: This script's entry in the registry of `epiopt reproduce` (see epiopt.registry).
FIGURE = {"key": "bench_trust", "paper": False, "order": 35, "figures": [
    ["bench_trust", "trust of the epipole estimator: confident, ambiguous and failed "
                    "answers, confident errors and their stated uncertainty"]]}


# ----------------------------------------------------------------------------- compute
def compute(args) -> dict:
    t0 = time.perf_counter()
    records = sweep(args, run_one, work_items(args.quick), "bench_trust")
    tim = timing(TRAJ_FRAMES_QUICK if args.quick else None, args.quiet)
    data = results(records, tim, quick=args.quick,
                   check_timing=getattr(args, "check_timing", False))
    data["wall_time_s"] = time.perf_counter() - t0
    data["evaluation"] = evaluate(data)
    table = summary_table(data)
    print(table)
    (Path(args.out) / "summary.md").write_text(table + "\n", encoding="utf-8")
    return data


# ----------------------------------------------------------------------------- plot
def _ratios(records: list[dict], variant: str) -> np.ndarray:
    """error / std of both views of the confident answers."""
    out = []
    for r in records:
        o = r[variant]
        if o["category"] == "confident":
            out += [o["err_a"] / o["std_a"], o["err_d"] / o["std_d"]]
    a = np.array([np.nan if x is None else x for x in out], float)
    return a[np.isfinite(a)]


def plot(data: dict, out: Path) -> None:
    fig, axes = plt.subplots(2, 2, figsize=(12, 8.5))
    summ = data["summary"]
    # 1. what the estimator says
    ax = axes[0, 0]
    labels, y = [], 0.0
    for s in summ:
        for v in VARIANTS:
            m = summ[s][v]
            left = 0.0
            for key, col in (("confident_frac", "C2"), ("ambiguous_frac", "C4"),
                             ("failed_frac", "0.6")):
                ax.barh(y, m[key], left=left, color=col, height=0.8,
                        label=key.replace("_frac", "") if y == 0 else None)
                left += m[key]
            if m["confident_wrong"]:
                ax.text(1.01, y, f"{m['confident_wrong']} wrong", va="center", fontsize=7,
                        color="C1")
            labels.append(f"{s} / {v[:3]}.")
            y += 1.0
    ax.set_yticks(np.arange(len(labels)), labels, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlim(0, 1.15)
    ax.set_xlabel("fraction of the set")
    ax.set_title("verdicts (confident wrong: error > 5 deg)", pad=16)
    ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=3, fontsize=7, frameon=False,
              borderaxespad=0.1)
    # 2. accuracy of the confident answers
    ax = axes[0, 1]
    for k, s in enumerate(summ):
        for v, ls in zip(VARIANTS, ("-", "--"), strict=True):
            e = np.sort([r[v]["err"] for r in data["records"][s]
                         if r[v]["category"] == "confident"])
            e = e[np.isfinite(e)]
            if e.size:
                ax.semilogx(np.maximum(e, 1e-5), np.arange(1, e.size + 1) / e.size, ls=ls,
                            color=f"C{k}", label=f"{s}, {v}")
    ax.axvline(WRONG_DEG, color="0.5", lw=0.8, ls=":")
    ax.set_xlabel("error of a confident answer (deg)")
    ax.set_ylabel("fraction of the confident answers")
    ax.set_title("accuracy of the confident answers (solid: uncalibrated, dashed: "
                 "calibrated)")
    ax.legend(fontsize=6, ncol=2)
    # 3-4. error / std
    bins = np.linspace(0.0, 6.0, 25)
    x = np.linspace(0.0, 6.0, 200)
    for ax, v in zip(axes[1], VARIANTS, strict=True):
        for k, s in enumerate(summ):
            q = _ratios(data["records"][s], v)
            if q.size:
                ax.hist(np.minimum(q, bins[-1] - 1e-9), bins=bins, density=True,
                        histtype="step", color=f"C{k}",
                        label=f"{s} ({percent(summ[s][v]['within_2std_a'])} / "
                              f"{percent(summ[s][v]['within_2std_d'])} within 2 std)")
        ax.plot(x, 2.0 * np.exp(-0.5 * x * x) / math.sqrt(2.0 * math.pi), "k--", lw=1,
                label="half-normal (errors as stated)")
        ax.axvline(STD_MULTIPLE, color="0.5", lw=0.8, ls=":")
        ax.set_xlabel("error / std_deg of a confident answer, both views (last bin: >= 6)")
        ax.set_ylabel("density")
        ax.set_title(f"stated uncertainty, {v}")
        ax.legend(fontsize=6)
    fig.suptitle(f"bench_trust: rendered 320x240 images, {data['settings']['n_per_set']} "
                 "configurations per set" + (" (quick)" if data["quick"] else ""), fontsize=9)
    fig.subplots_adjust(hspace=0.32, wspace=0.25)
    save_figure(fig, out, "bench_trust")


# ----------------------------------------------------------------------------- checks
def checks(data: dict) -> None:
    if data["quick"]:
        bad = []
        for s, block in data["summary"].items():
            for v, m in block.items():
                for key in ("confident_frac", "confident_wrong_frac", "ambiguous_frac",
                            "failed_frac"):
                    if not math.isfinite(m[key]):
                        bad.append(f"{s}/{v} {key}")
                if m["n_confident"]:
                    for key in ("median_deg", "p95_deg", "within_2std_a", "within_2std_d"):
                        if not math.isfinite(m[key]):
                            bad.append(f"{s}/{v} {key}")
        for key in ("warm_median_ms", "cold_median_ms"):
            if not math.isfinite(data["timing"][key]):
                bad.append(f"timing {key}")
        check(not bad, "non-finite numbers: " + ", ".join(bad))
        return
    wrong = claim_violations(data)
    check(not wrong, f"confident wrong answers (error > {WRONG_DEG:g} deg with success): "
          + "; ".join(wrong))
    missed = missed_targets(data, timing_only=True)
    check(not missed, f"{len(missed)} target(s) missed: " + "; ".join(missed))


if __name__ == "__main__":
    run(compute, plot, checks, __doc__)
