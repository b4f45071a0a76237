"""Fig. 11: circular motion of unknown radius, trajectories for four initial estimates.

Paper, Section 5.2: ``r_hat0`` in {0.1, 1, 2, 3} r, ``r = 1``, ``lambda_r = 1``,
``lambda_a = 0.1``. The runs are the shipped scenarios ``fig11_rhat0_*`` (their comments
give the reading of the Section 6 poses; ``K = I``, ideal epipoles, continuous loop),
simulated by :func:`epiopt.simulation.simulate` (Eq. (18)-(19), ``law = "sign"``). Draws
``fig11.png`` (trajectories, distance to the goal); the numbers go to ``data.json``.

Self-checks: every run converged within 1e-4 m and 0.01 deg; the radius estimate ends at
the goal's distance from the centre; with ``r_hat0 = r`` the camera stays on the circle
(1e-4 m).
"""

from __future__ import annotations

import math

import numpy as np
from _common import check, converged_runs, finite, run, run_scenarios, save_figure

from epiopt.plotting.servo import draw_pose, runs_figure

#: This script's entry in the registry of `epiopt reproduce` (see epiopt.registry).
FIGURE = {"key": "fig11", "paper": True, "order": 11, "figures": [
    ["fig11", "circular motion of unknown radius: trajectories for r_hat0 = 0.1r, r, 2r, 3r"]]}

SCENARIOS = ("fig11_rhat0_0p1", "fig11_rhat0_1", "fig11_rhat0_2", "fig11_rhat0_3")
RADIUS = 1.0  # r = r_des of the paper, metres
TOL_POSITION_M, TOL_HEADING_DEG = 1e-4, 0.01


def compute(args) -> dict:
    overrides = {"output_rate_hz": 2.0} if args.quick else {}
    runs = run_scenarios(args, SCENARIOS, overrides, "fig11")
    return {"radius": RADIUS, "centre": [0.0, 0.0], "runs": runs}


def plot(data: dict, out) -> None:
    fig, ax, _, _ = runs_figure(data, ["-", "--", "-.", ":"], TOL_POSITION_M, figsize=(10, 4.4),
                                width_ratio=1.15, circle_label="circle of radius r")
    first = data["runs"][0]["scenario"]
    draw_pose(ax, first["initial"], "k", r"start $c_i$")
    draw_pose(ax, first["desired"], "#D55E00", r"goal $c_d$")
    xs = np.concatenate([finite(r_["trajectory"]["x"]) for r_ in data["runs"]])
    ys = np.concatenate([finite(r_["trajectory"]["y"]) for r_ in data["runs"]])
    ax.set_xlim(np.nanmin(xs) - 0.25, np.nanmax(xs) + 0.25)
    ax.set_ylim(np.nanmin(ys) - 0.2, np.nanmax(ys) + 0.45)
    ax.legend(loc="upper center", ncol=3)
    c = first["control"]
    ax.set_title(rf"Trajectories, unknown radius ($\lambda_r = {c['lambda_r']:g}$, "
                 rf"$\lambda_a = {c['lambda_a']:g}$)")
    save_figure(fig, out, "fig11")


def checks(data: dict) -> None:
    r = data["radius"]
    for run_, k, _ in converged_runs(data, 4, TOL_POSITION_M, TOL_HEADING_DEG, "Fig. 11"):
        sc = run_["scenario"]
        r_goal = math.hypot(*sc["desired"][:2])
        r_hat = finite(run_["trajectory"]["r_hat"])
        check(abs(r_hat[-1] - r_goal) < 1e-3,
              f"r_hat0 = {k:g} r: the radius estimate ends at {r_hat[-1]:.6g}, "
              f"not {r_goal:.6g}")
        if k == 1.0:
            tr = run_["trajectory"]
            dev = np.max(np.abs(np.hypot(finite(tr["x"]), finite(tr["y"])) - r))
            check(dev < 1e-4, f"with the exact radius the camera leaves the circle by "
                  f"{dev:.3g} m")


if __name__ == "__main__":
    run(compute, plot, checks, __doc__)
