"""Fig. 12: general planar motion, a translation and then a rotation of unknown radius.

Paper, Section 6: a translation along the optical axis from ``c_a`` to the circle through
``c_d`` about ``o`` (Eq. (13), ``lambda = 1``), then Section 5.2 (``lambda_r = 1``,
``lambda_a = 0.1``) with ``r_hat0 = 3 r`` (solid) and ``0`` (dashed). The runs are the
shipped scenarios ``fig12_rhat0_3`` and ``fig12_rhat0_0`` (the start is ``c_i`` of Fig.
11 moved back 1 m along its optical axis, ``p = 2``; ``K = I``, ideal epipoles,
continuous loop; the switch at ``|m_a| <= 1e-6 |m_s|``). Draws ``fig12.png``; the numbers
go to ``data.json``.

Self-checks: both runs converged within 1e-4 m and 0.01 deg; during the translation the
robot stayed on the start's optical axis with a constant heading; the translation ended
on the circle (1e-4 m).
"""

from __future__ import annotations

import math

import numpy as np
from _common import check, converged_runs, finite, run, run_scenarios, save_figure

from epiopt.plotting.servo import draw_pose, runs_figure

#: This script's entry in the registry of `epiopt reproduce` (see epiopt.registry).
FIGURE = {"key": "fig12", "paper": True, "order": 12, "figures": [
    ["fig12", "general planar motion: translation then rotation, r_hat0 = 3r and r_hat0 = 0"]]}

SCENARIOS = ("fig12_rhat0_3", "fig12_rhat0_0")  # solid, dashed
RADIUS = 1.0
TOL_POSITION_M, TOL_HEADING_DEG = 1e-4, 0.01


def compute(args) -> dict:
    overrides = {"output_rate_hz": 4.0 if args.quick else 20.0}
    runs = run_scenarios(args, SCENARIOS, overrides, "fig12")
    return {"radius": RADIUS, "centre": [0.0, 0.0], "runs": runs}


def plot(data: dict, out) -> None:
    fig, ax, ax_err, lines = runs_figure(
        data, ["-", "--"], TOL_POSITION_M, figsize=(10, 4.6), width_ratio=1.1,
        circle_label="circle through $c_d$ about o", centre=True,
        xlabel="t (s)  (dotted vertical: end of the translation)")
    for run_, line in zip(data["runs"], lines, strict=True):
        if run_["phase_switch_s"] is not None:
            ax_err.axvline(run_["phase_switch_s"], color=line.get_color(), lw=0.6, ls=":")
    sc = data["runs"][0]
    i = int(np.searchsorted(finite(sc["trajectory"]["t"]), sc["phase_switch_s"]))
    c_i = [sc["trajectory"][k][i] for k in ("x", "y", "alpha_deg")]
    draw_pose(ax, sc["scenario"]["initial"], "k", r"start $c_a$", length=0.2)
    draw_pose(ax, c_i, "0.45", r"$c_i$ (end of the translation)", length=0.2)
    draw_pose(ax, sc["scenario"]["desired"], "#D55E00", r"goal $c_d$", length=0.2)
    ax.set_xlim(-1.3, 1.0)
    ax.set_ylim(-2.0, -0.35)
    ax.legend(loc="upper left", fontsize=7)
    c = sc["scenario"]["control"]
    ax.set_title(rf"General planar motion ($\lambda = {c['lambda_t']:g}$, "
                 rf"$\lambda_r = {c['lambda_r']:g}$, $\lambda_a = {c['lambda_a']:g}$)")
    save_figure(fig, out, "fig12")


def checks(data: dict) -> None:
    for run_, _, name in converged_runs(data, 2, TOL_POSITION_M, TOL_HEADING_DEG, "Fig. 12"):
        x0, y0, a0 = run_["scenario"]["initial"]
        tr = run_["trajectory"]
        t_switch = run_["phase_switch_s"]
        check(t_switch is not None, f"{name}: the translation phase never ended")
        t = finite(tr["t"])
        x, y, a = finite(tr["x"]), finite(tr["y"]), finite(tr["alpha_deg"])
        tra = t < t_switch
        lateral = np.abs(-(x[tra] - x0) * math.sin(math.radians(a0))
                         + (y[tra] - y0) * math.cos(math.radians(a0)))
        check(lateral.max() < 1e-9 and np.abs(a[tra] - a0).max() < 1e-9,
              f"{name}: the translation left the optical axis ({lateral.max():.3g} m)")
        i = int(np.searchsorted(t, t_switch))
        r_goal = math.hypot(*run_["scenario"]["desired"][:2])
        off = abs(math.hypot(x[i], y[i]) - r_goal)
        check(off < 1e-4, f"{name}: the translation ended {off:.3g} m off the circle")


if __name__ == "__main__":
    run(compute, plot, checks, __doc__)
