"""Fig. 13: circular motion of unknown radius, r_hat0 = 3 r, for lambda_r = 0.5, 1 and 2.

Paper, Section 6: ``r_hat0 = 3 r``, ``lambda_a = 1``. The runs are the shipped scenarios
``fig13_lambda_r_*`` (the setting of Fig. 11). With the printed ``lambda_a = 1`` every run
stops within the first second: the optical axis sweeps onto the goal centre, ``rho_a``
and the laws of Eq. (19) blow up. The figure shows (a) the printed setting, each run
marked where it stopped, and (b) the same sweep with ``lambda_a = 0.2``, where all three
converge. Draws ``fig13.png``; the numbers go to ``data.json``.

Self-checks: (b) every run converged within 1e-4 m and 0.01 deg; (a) every printed-gain
run that did not converge stopped in a blow-up of ``rho_a`` (recomputed from the last
five poses: rising, more than doubling, ending above 3 or infinite) within 5 s.
"""

from __future__ import annotations

import math

import numpy as np
from _common import check, check_converged, finite, plt, run, save_figure, sweep

from epiopt.geometry import Camera, PlanarPose, inverse_displacements
from epiopt.plotting.servo import draw_circle, draw_pose
from epiopt.simulation import simulate_scenario

#: This script's entry in the registry of `epiopt reproduce` (see epiopt.registry).
FIGURE = {"key": "fig13", "paper": True, "order": 13, "figures": [
    ["fig13", "unknown radius, r_hat0 = 3r: trajectories for lambda_r = 0.5, 1, 2 (printed "
              "lambda_a = 1, and a reduced lambda_a)"]]}

SCENARIOS = ("fig13_lambda_r_0p5", "fig13_lambda_r_1", "fig13_lambda_r_2")
RADIUS = 1.0
LAMBDA_A_REDUCED = 0.2
TOL_POSITION_M, TOL_HEADING_DEG = 1e-4, 0.01
#: |rho_a| (normalised units) that a stop "at the singular set" must have reached:
#: the goal within atan(1/3) = 18 deg of the optical axis, and still approaching.
RHO_BLOW_UP = 3.0


def compute(args) -> dict:
    # The printed-gain runs stop within a second: sample them finely, for 5 s.
    paper = {"duration_s": 5.0, "output_rate_hz": 100.0}
    reduced = {"lambda_a": LAMBDA_A_REDUCED, "duration_s": 120.0,
               "output_rate_hz": 4.0 if args.quick else 20.0}
    items = ([{"scenario": n, "overrides": paper} for n in SCENARIOS]
             + [{"scenario": n, "overrides": reduced} for n in SCENARIOS])
    runs = sweep(args, simulate_scenario, items, "fig13")
    lambda_a_paper = runs[0]["scenario"]["control"]["lambda_a"]
    return {"radius": RADIUS, "centre": [0.0, 0.0],
            "r_hat0": runs[0]["scenario"]["control"]["r_hat0"] / RADIUS,
            "lambda_a_paper": lambda_a_paper, "lambda_a_reduced": LAMBDA_A_REDUCED,
            "paper": runs[: len(SCENARIOS)], "reduced": runs[len(SCENARIOS):]}


def plot(data: dict, out) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(10.5, 4.6), constrained_layout=True,
                             sharex=True, sharey=True)
    for ax, key, la in ((axes[0], "paper", data["lambda_a_paper"]),
                        (axes[1], "reduced", data["lambda_a_reduced"])):
        draw_circle(ax, data["radius"])
        for run_, ls in zip(data[key], ["-", "--", "-."], strict=True):
            tr = run_["trajectory"]
            label = rf"$\lambda_r = {run_['scenario']['control']['lambda_r']:g}$"
            (line,) = ax.plot(tr["x"], tr["y"], ls=ls, label=label)
            if not run_["converged"]:
                ax.plot(tr["x"][-1], tr["y"][-1], "x", color=line.get_color(), ms=9, mew=2)
                x, y, a = tr["x"][-1], tr["y"][-1], math.radians(tr["alpha_deg"][-1])
                ax.plot([x, x + 0.6 * math.cos(a)], [y, y + 0.6 * math.sin(a)],
                        color=line.get_color(), lw=0.6, ls=":")
        draw_pose(ax, data[key][0]["scenario"]["initial"], "k", r"start $c_i$")
        draw_pose(ax, data[key][0]["scenario"]["desired"], "#D55E00", r"goal $c_d$")
        ax.set_aspect("equal")
        ax.set_xlabel("X (m)")
        ax.legend(loc="upper center", ncol=3, fontsize=7)
        state = (r"stopped (x): the optical axis (dotted) swings onto the goal, "
                 r"$\rho_a \to \infty$" if key == "paper" else "all converge")
        ax.set_title(rf"$\hat r_0 = {data['r_hat0']:g}\,r$, $\lambda_a = {la:g}$"
                     + (" (as printed)" if key == "paper" else " (reduced)") + f"\n{state}")
    axes[0].set_ylabel("Y (m)")
    axes[0].set_xlim(-0.8, 0.8)
    axes[0].set_ylim(-1.45, -0.45)
    save_figure(fig, out, "fig13")


def checks(data: dict) -> None:
    check(len(data["paper"]) == len(data["reduced"]) == 3, "Fig. 13 has three gains")
    check(data["lambda_a_paper"] == 1.0, "the Fig. 13 scenarios no longer use lambda_a = 1")
    for run_ in data["reduced"]:
        lr = run_["scenario"]["control"]["lambda_r"]
        check_converged(run_, TOL_POSITION_M, TOL_HEADING_DEG,
                        f"lambda_a = {LAMBDA_A_REDUCED:g}, lambda_r = {lr:g}")
    unit = Camera(1.0, 1.0, 0.0, 0.0)
    for run_ in data["paper"]:
        if run_["converged"]:
            continue
        goal = PlanarPose.from_degrees(*run_["scenario"]["desired"])
        lr = run_["scenario"]["control"]["lambda_r"]
        tr = run_["trajectory"]
        # rho_a recomputed from the recorded poses (independent of the loop's record)
        rho = np.array([
            inverse_displacements(unit, PlanarPose.from_degrees(x, y, a), goal)[0]
            for x, y, a in zip(tr["x"][-5:], tr["y"][-5:], tr["alpha_deg"][-5:], strict=True)
        ])  # +-inf when the last pose is on the singular set itself
        with np.errstate(invalid="ignore"):
            rising = np.all(np.diff(np.abs(rho)) > 0)
        blow_up = (rising and abs(rho[-1]) >= RHO_BLOW_UP
                   and abs(rho[-1]) >= 2.0 * abs(rho[0]))
        check(blow_up and finite(tr["t"])[-1] < 5.0,
              f"lambda_a = 1, lambda_r = {lr:g} stopped, but not at the singular set "
              f"(last rho_a {rho.round(3).tolist()}): {run_['reason']}")

if __name__ == "__main__":
    run(compute, plot, checks, __doc__)
