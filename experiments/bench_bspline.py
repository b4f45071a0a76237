"""Benchmark: closed B-spline fit error against the number of control points.

Exact ellipses of the sizes seen in a 320 x 240 image (major axes 20 to 80 px, axis ratios
1 to 0.4), sampled every pixel along the curve, are fitted by
:func:`epiopt.contours.fit_closed_bspline` with every admissible value of
``N_CTRL_LADDER``, without and with 0.1 px noise (5 draws), and with the automatic choice
(:func:`epiopt.contours.choose_n_ctrl`); the error is the exact distance of the fitted
curve to the ellipse (max and RMS, pixels). Prints the tables and the default choice;
draws ``bench_bspline.png``; the numbers go to ``data.json``.

Self-checks: on exact samples the error falls with N, at about the cubic rate (N^-4) for
circles; the automatic choice meets its target; a single fixed N meets 0.05 px on 40-80 px
ellipses.

    python experiments/bench_bspline.py [--out DIR] [--quick]
"""

from __future__ import annotations

import math
import time

import numpy as np
from _common import check, finite, plt, print_table, run, save_figure

from epiopt.contours import (
    MIN_POINTS_PER_CTRL,
    N_CTRL_LADDER,
    RMS_TARGET,
    choose_n_ctrl,
    fit_closed_bspline,
)
from epiopt.scene import Conic

#: This script's entry in the registry of `epiopt reproduce` (see epiopt.registry).
FIGURE = {"key": "bench_bspline", "paper": False, "order": 70, "figures": [
    ["bench_bspline", "closed B-spline fits: error vs number of control points, and fitting "
                      "time"]]}

MAJOR_AXES = (20.0, 40.0, 60.0, 80.0)  # full major axis, pixels
RATIOS = (1.0, 0.7, 0.4)  # minor / major
NOISE = 0.1  # px, per coordinate
NOISE_DRAWS = 5
SPACING = 1.0  # px between contour points
EVAL_SAMPLES = 2000
#: error goal for a single fixed NLP structure (worst case over 40-80 px ellipses)
FIXED_GOAL = 0.05


def arc_length_samples(conic: Conic, spacing: float) -> np.ndarray:
    """Points exactly on the ellipse, equally spaced by arc length (about ``spacing`` px)."""
    a, b = conic.semi_axes
    t = np.linspace(0.0, 2 * np.pi, 20001)
    speed = np.hypot(a * np.sin(t), b * np.cos(t))
    length = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t))])
    m = max(8, int(round(length[-1] / spacing)))
    tm = np.interp(np.arange(m) * length[-1] / m, length, t)
    phi = conic.angle
    c, s = math.cos(phi), math.sin(phi)
    x, y = a * np.cos(tm), b * np.sin(tm)
    return conic.center + np.c_[c * x - s * y, s * x + c * y]


def errors(conic: Conic, spline) -> tuple[float, float]:
    d = conic.distance(spline.sample(EVAL_SAMPLES))
    return float(d.max()), float(np.sqrt(np.mean(d**2)))


def compute(args) -> dict:
    majors = MAJOR_AXES[1::2] if args.quick else MAJOR_AXES
    draws = 2 if args.quick else NOISE_DRAWS
    rng = np.random.default_rng(20240517)
    cases = []
    t_fit, n_fit = 0.0, 0
    for major in majors:
        for ratio in RATIOS:
            a = major / 2
            phi = float(rng.uniform(-np.pi / 2, np.pi / 2))
            conic = Conic.from_ellipse(160.0, 120.0, a, a * ratio, phi)
            pts = arc_length_samples(conic, SPACING)
            m = len(pts)
            ladder = [n for n in N_CTRL_LADDER if MIN_POINTS_PER_CTRL * n <= m]
            case = {"major_px": major, "ratio": ratio, "phi": phi, "n_points": m,
                    "ladder": ladder, "exact": {}, "noisy": {}}
            for n in ladder:
                t0 = time.perf_counter()
                sp = fit_closed_bspline(pts, n_ctrl=n)
                t_fit += time.perf_counter() - t0
                n_fit += 1
                mx, rms = errors(conic, sp)
                case["exact"][str(n)] = {"max": mx, "rms": rms, "residual": sp.rms_residual}
            n_auto, info = choose_n_ctrl(pts)
            mx, rms = errors(conic, fit_closed_bspline(pts))
            case["auto_exact"] = {"n_ctrl": n_auto, "max": mx, "rms": rms,
                                  "noise_estimate": info["noise"]}
            noisy = [pts + NOISE * rng.standard_normal(pts.shape) for _ in range(draws)]
            for n in ladder:
                e = np.array([errors(conic, fit_closed_bspline(p, n_ctrl=n)) for p in noisy])
                case["noisy"][str(n)] = {"max": float(e[:, 0].mean()),
                                         "rms": float(e[:, 1].mean())}
            autos = []
            for p in noisy:
                n_auto, info = choose_n_ctrl(p)
                autos.append((n_auto, *errors(conic, fit_closed_bspline(p)), info["noise"]))
            autos = np.array(autos)
            case["auto_noisy"] = {"n_ctrl": autos[:, 0].astype(int).tolist(),
                                  "max": float(autos[:, 1].mean()),
                                  "rms": float(autos[:, 2].mean()),
                                  "noise_estimate": float(autos[:, 3].mean())}
            cases.append(case)

    # a single fixed structure: smallest ladder value meeting FIXED_GOAL for >= 40 px
    fixed = None
    for n in N_CTRL_LADDER:
        worst = [c["exact"][str(n)]["max"] for c in cases
                 if c["major_px"] >= 40 and str(n) in c["exact"]]
        if worst and max(worst) <= FIXED_GOAL:
            fixed = n
            break
    return {
        "ladder": list(N_CTRL_LADDER), "noise_px": NOISE, "noise_draws": draws,
        "spacing_px": SPACING, "rms_target_px": RMS_TARGET, "fixed_goal_px": FIXED_GOAL,
        "cases": cases, "fixed_n_ctrl": fixed,
        "mean_fit_time_ms": 1e3 * t_fit / max(n_fit, 1),
    }


def report(data: dict) -> None:
    """Print the tables (max | RMS distance per N, and the automatic choice) and the default."""
    ladder = data["ladder"]

    def cell(e):
        return f"{e['max']:.1e}|{e['rms']:.1e}" if e else None

    for kind, title in (("exact", "exact samples"), ("noisy", f"{data['noise_px']} px noise "
                                                              f"(mean of {data['noise_draws']})")):
        print(f"\nmax | RMS distance to the true ellipse (px), {title}")
        print_table({"ellipse": "{}", "M": "{}", **{f"N={n}": "{}" for n in ladder},
                     "auto": "{}"},
                    [[f"{c['major_px']:.0f}x{c['major_px'] * c['ratio']:.0f}", c["n_points"],
                      *(cell(c[kind].get(str(n))) for n in ladder),
                      "/".join(str(v) for v in sorted(set(np.atleast_1d(
                          c[f"auto_{kind}"]["n_ctrl"])))) + ":" + cell(c[f"auto_{kind}"])]
                     for c in data["cases"]])
    print(f"\nmean fit time {data['mean_fit_time_ms']:.2f} ms")
    print("Default: fit_closed_bspline(points) chooses n_ctrl per contour (choose_n_ctrl: the "
          f"smallest ladder value with RMS residual <= max({data['rms_target_px']} px, 1.1 x "
          f"estimated noise)); a single fixed NLP structure meeting {data['fixed_goal_px']} "
          f"px max error on 40-80 px ellipses: n_ctrl = {data['fixed_n_ctrl']}.")


def plot(data: dict, out) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.8), sharey=True)
    majors = sorted({c["major_px"] for c in data["cases"]})
    colours = dict(zip(majors, ["#0072B2", "#D55E00", "#009E73", "#CC79A7"], strict=False))
    styles = {1.0: "-", 0.7: "--", 0.4: ":"}
    for ax, kind, title in ((axes[0], "exact", "exact samples"),
                            (axes[1], "noisy", f"{data['noise_px']} px noise")):
        for c in data["cases"]:
            ns = [int(n) for n in c[kind]]
            mx = finite([c[kind][str(n)]["max"] for n in ns])
            ax.loglog(ns, mx, marker="o", ms=3, color=colours[c["major_px"]],
                      ls=styles.get(c["ratio"], "-"),
                      label=f"{c['major_px']:.0f} px, b/a = {c['ratio']}")
        n = np.array(data["ladder"], dtype=float)
        ax.loglog(n, 0.3 * (n / 12) ** -4, color="grey", lw=0.8, label="N^-4")
        ax.axhline(data["rms_target_px"], color="grey", lw=0.8, ls="-.")
        ax.set_xticks(data["ladder"], [str(v) for v in data["ladder"]])
        ax.minorticks_off()
        ax.set_xlabel("control points N")
        ax.set_title(f"max distance to the true ellipse, {title}")
    axes[0].set_ylabel("pixels")
    axes[1].legend(fontsize=6, ncol=2, loc="lower left")
    save_figure(fig, out, "bench_bspline", pdf=False)


def checks(data: dict) -> None:
    report(data)
    for c in data["cases"]:
        ns = [int(n) for n in c["exact"]]
        mx = [c["exact"][str(n)]["max"] for n in ns]
        check(all(b < a for a, b in zip(mx, mx[1:], strict=False)),
              f"fit error does not fall with N for {c['major_px']} px, ratio {c['ratio']}")
        if c["ratio"] == 1.0 and 32 in ns and 64 in ns:
            rate = math.log2(c["exact"]["32"]["max"] / c["exact"]["64"]["max"])
            check(rate > 3.5, f"convergence rate {rate:.2f} < 3.5 for a circle of "
                              f"{c['major_px']} px")
        auto = c["auto_exact"]
        check(auto["max"] <= 3 * data["rms_target_px"] or auto["n_ctrl"] == max(c["ladder"]),
              f"automatic choice misses the target for {c['major_px']} px")
    check(data["fixed_n_ctrl"] is not None, "no ladder value meets the fixed-structure goal")


if __name__ == "__main__":
    run(compute, plot, checks, __doc__)
