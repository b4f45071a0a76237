r"""New figure: equilibria and basins of attraction of the unknown-radius loop (18)-(19).

Setting: the paper's Section 6 simulations (``K = I``, circle of radius 1, goal at polar
angle 0 looking at the centre, start ``Delta`` before it, translation skipped,
``lambda_r = 1``, ``lambda_a = 0.1``, law ``"sign"``). From :mod:`epiopt.stability`:
:func:`~epiopt.stability.equilibrium_study` per ``Delta`` (equilibria, closed form,
linearisation checked by simulation) and :func:`~epiopt.stability.basin_map` over
``Delta`` x ``r_hat0`` for (a) the ideal loop, (b) the printed signs, (c) the sampled loop
at 2.5 frames/s with exact epipoles, (d) the vision loop (``"contours"``) on the scenario
``exp_general_motion`` beside (e) the same with exact epipoles, each cell classified by
:func:`~epiopt.stability.classify`. Draws ``stability.png`` (the maps),
``stability_times.png`` (time to converge) and ``equilibria.png``; the numbers go to
``data.json``.

Self-checks: one spurious equilibrium per ``Delta``, at its closed form, facing away,
``m_a = m_s = 0``, a saddle for the law with the start's sign, its eigenvalues the
simulated growth rates, and ``simulate`` started on it does not move; the ideal loop
converges for ``|Delta| <= 60 deg``, ``r_hat0`` in ``[0.1, 3] r``; the sampled loop there
for ``|Delta| >= 30 deg``, failing nearer only by a translation left at the goal heading;
both maps symmetric in ``Delta``; the printed signs never converge; the vision loop and
its twin converge in the paper's setting, the twin failing only where an object leaves
the image.

    python experiments/newfig_stability.py [--out DIR] [--quick] [--jobs N]
"""

from __future__ import annotations

import math
import time

import numpy as np
from _common import check, executor_from, finite, plt, run, save_figure
from matplotlib.colors import ListedColormap
from matplotlib.patches import Patch

from epiopt import geometry as geo
from epiopt.records import StopKind  # noqa: F401  (the tests read it here)
from epiopt.scenario import load_scenario
from epiopt.stability import (
    CELL_CLASSES,
    basin_map,
    class_differences,
    classify,  # noqa: F401  (the tests read it here)
    equilibrium_study,
    relation_maps,
    summarise_basin,
)

#: This script's entry in the registry of `epiopt reproduce` (see epiopt.registry).
FIGURE = {"key": "stability", "paper": False, "order": 20, "figures": [
    ["stability", "closed loop of Eq. (18)-(19): equilibria and basins of attraction"]]}

#: Radius of the circle (m), focal length (K = I) and the package's default gains.
R = 1.0
FU = 1.0
LAMBDA_R, LAMBDA_A = 1.0, 0.1
FRAME_RATE_HZ = 2.5
DURATION_S = 150.0
TOL_POSITION_M, TOL_HEADING_DEG = 1e-3, 0.1
#: The scenario of the vision-in-the-loop map (scene, camera, gains, tolerances).
VISION_SCENARIO = "exp_general_motion"
#: The neighbourhood of the goal the self-checks claim for the ideal and sampled loops.
CLAIM_ANGLE_DEG = 60.0
CLAIM_R_HAT0 = (0.1, 3.0)
#: The sampled loop's band starts here: closer to theta = 0 the goal heading is
#: reached before the radius (smoothed sign, see epiopt.control), a documented limit.
SAMPLED_MIN_ANGLE_DEG = 30.0
#: The setting of the paper's general-motion experiment: Delta = 60 deg, r_hat0 = 2 r.
PAPER_CELL = (60.0, 2.0)
#: Perturbation (r_hat in units of r, psi in rad) of the linearisation-by-simulation check.
EPS = 1e-5

#: Colours of the cell classes of epiopt.stability.CELL_CLASSES, in legend order.
COLOURS = {"converged": "#009E73", "translation_left": "#F0E442", "facing_away": "#CC79A7",
           "stalled": "#882255", "slow": "#AA9900", "principal_point": "#D55E00",
           "aligned": "#E69F00", "diverged": "#000000", "not_visible": "#56B4E9",
           "measurement": "#0072B2", "integrator": "#999999", "other": "#666666"}
#: Classes of the cells' outcomes: key -> (legend label, colour), in legend order.
CLASSES = {k: (label, COLOURS[k]) for k, label in CELL_CLASSES.items()}


def grids(quick: bool) -> dict:
    """Angles (deg) and r_hat0 (units of r) of every map."""
    if quick:
        main = ([-150.0, -60.0, -30.0, 30.0, 60.0, 150.0], [0.1, 1.0, 3.0])
        vision = ([60.0], [2.0])
        deltas = [60.0, -120.0]
    else:
        half = [5.0, 10.0, 20.0, 30.0, 45.0, 60.0, 75.0, 90.0, 105.0, 120.0, 135.0, 150.0]
        main = ([-a for a in reversed(half)] + half,
                [0.0, 0.1, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0])
        vision = ([-30.0, 15.0, 30.0, 45.0, 60.0, 75.0], [0.1, 1.0, 3.0])
        deltas = [30.0, 60.0, 90.0, 120.0, -30.0, -60.0, -90.0, -120.0]
    return {"angles_deg": main[0], "r_hat0": main[1], "vision_angles_deg": vision[0],
            "vision_r_hat0": vision[1], "equilibrium_deltas_deg": deltas}


# ---------------------------------------------------------------- compute

def compute(args) -> dict:
    """The numbers of the figure.

    ``args`` are the common options of ``_common``; an optional attribute ``vision``
    (default True) set to False skips the vision-in-the-loop maps (the tests use it).
    """
    g = grids(args.quick)
    timings = {}
    t0 = time.perf_counter()
    table = [equilibrium_study(d, r=R, lambda_r=LAMBDA_R, lambda_a=LAMBDA_A, fu=FU,
                               duration_s=DURATION_S, eps=EPS)
             for d in g["equilibrium_deltas_deg"]]
    timings["equilibria"] = time.perf_counter() - t0
    nb = relation_maps().neighbourhood
    common = {"r": R, "lambda_r": LAMBDA_R, "lambda_a": LAMBDA_A, "fu": FU,
              "duration_s": DURATION_S, "tol_position_m": TOL_POSITION_M,
              "tol_heading_deg": TOL_HEADING_DEG, "quiet": args.quiet}
    angles, r0 = g["angles_deg"], [R * k for k in g["r_hat0"]]
    maps = {}
    with executor_from(args) as ex:
        specs = {"ideal": {"law": "sign"}, "paper": {"law": "paper"},
                 "sampled": {"law": "sign", "measurement": "ideal-sampled",
                             "frame_rate_hz": FRAME_RATE_HZ},
                 "tracked": {"law": "sign", "measurement": "ideal-sampled",
                             "frame_rate_hz": FRAME_RATE_HZ, "tracking": "predict"}}
        for key, kw in specs.items():
            t = time.perf_counter()
            maps[key] = basin_map(angles, r0, executor=ex, **common, **kw).to_dict()
            timings[key] = time.perf_counter() - t
        if getattr(args, "vision", True):
            sc = load_scenario(VISION_SCENARIO).params
            vis = {"scenario": VISION_SCENARIO, "r": R, "frame_rate_hz": sc.frame_rate_hz,
                   "duration_s": sc.duration_s, "tol_position_m": sc.tol_position_m,
                   "tol_heading_deg": sc.tol_heading_deg, "quiet": args.quiet}
            va, vr = g["vision_angles_deg"], [R * k for k in g["vision_r_hat0"]]
            for key, meas in (("vision", "contours"), ("vision_exact", "ideal-sampled")):
                t = time.perf_counter()
                maps[key] = basin_map(va, vr, measurement=meas, executor=ex,
                                      **vis).to_dict()
                timings[key] = time.perf_counter() - t
    for m in maps.values():
        m["summary"] = summarise_basin(m, r=R, claim_angle_deg=CLAIM_ANGLE_DEG,
                                       claim_r_hat0=CLAIM_R_HAT0)
    if "vision" in maps:
        maps["vision"]["summary"]["differs_from_exact"] = class_differences(
            maps["vision"], maps["vision_exact"])
    return {
        "setting": {"r": R, "fu": FU, "lambda_r": LAMBDA_R, "lambda_a": LAMBDA_A,
                    "frame_rate_hz": FRAME_RATE_HZ, "duration_s": DURATION_S,
                    "tolerances": [TOL_POSITION_M, TOL_HEADING_DEG],
                    "vision_scenario": VISION_SCENARIO,
                    "claim": {"abs_angle_deg": CLAIM_ANGLE_DEG, "r_hat0": CLAIM_R_HAT0}},
        "grids": g,
        "relations": {"see": "experiments/newfig_relations.py (epiopt reproduce relations)",
                      "neighbourhood": nb},
        "equilibria": table,
        "basins": maps,
        "classes": {k: v[0] for k, v in CLASSES.items()},
        "timings_s": timings,
        "jobs": args.jobs,
    }


# ---------------------------------------------------------------- plot

def _edges(values, half: float) -> np.ndarray:
    """Cell edges around grid values: midpoints inside, half a spacing at the ends."""
    v = np.asarray(values, dtype=float)
    if v.size == 1:
        return np.array([v[0] - half, v[0] + half])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.r_[v[0] - (mid[0] - v[0]), mid, v[-1] + (v[-1] - mid[-1])]


def _basin_panel(ax, basin: dict, title: str) -> set:
    angles = finite(basin["angles_deg"])
    r0 = finite(basin["r_hat0"]) / R
    keys = list(CLASSES)
    idx = np.array([[keys.index(c) for c in row] for row in basin["summary"]["classes"]])
    cmap = ListedColormap([CLASSES[k][1] for k in keys])
    ax.pcolormesh(_edges(angles, 5.0), _edges(r0, 0.25), idx, cmap=cmap, vmin=-0.5,
                  vmax=len(keys) - 0.5, rasterized=True, edgecolors="w", linewidth=0.3)
    ax.axhline(1.0, color="k", lw=0.5, ls=":")
    ax.axvline(0.0, color="k", lw=0.5, ls=":")
    s = basin["summary"]
    ax.set_title(f"{title}\nconverged: {100 * s['fraction_converged']:.0f}% of "
                 f"{idx.size} cells")
    ax.set_xlabel(r"initial angle $\Delta = \varphi_d - \varphi_i$ (deg)")
    ax.set_ylabel(r"$\hat r_0 / r$")
    ax.grid(False)
    return {c for row in basin["summary"]["classes"] for c in row}


def plot(data: dict, out) -> None:
    basins = data["basins"]
    panels = [("ideal", "(a) ideal continuous loop, law 'sign'"),
              ("paper", "(b) ideal loop, printed signs ('paper')"),
              ("sampled", f"(c) sampled, {data['setting']['frame_rate_hz']:g} frames/s, "
                          "exact epipoles")]
    if "tracked" in basins:
        panels.append(("tracked", "(d) the same, tracked (laws on predicted epipoles)"))
    if "vision" in basins:
        panels += [("vision", f"(e) vision in the loop ('contours'), "
                              f"{data['setting']['vision_scenario']}"),
                   ("vision_exact", "(f) same scenario, exact epipoles at the frames")]
    ncol = 3
    nrow = math.ceil(len(panels) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(13, 4.1 * nrow), constrained_layout=True,
                             squeeze=False)
    used = set()
    for ax, (key, title) in zip(axes.ravel(), panels, strict=False):
        used |= _basin_panel(ax, basins[key], title)
    for ax in axes.ravel()[len(panels):]:
        ax.axis("off")
    handles = [Patch(color=CLASSES[k][1], label=CLASSES[k][0]) for k in CLASSES if k in used]
    fig.legend(handles=handles, loc="outside lower center", ncol=4)
    fig.suptitle(r"Basins of attraction of Eq. (18)-(19): start on the circle at $\Delta$ "
                 r"before the goal, initial radius estimate $\hat r_0$ "
                 f"(K = I, r = 1, $\\lambda_r$ = {LAMBDA_R:g}, $\\lambda_a$ = {LAMBDA_A:g})")
    save_figure(fig, out, "stability")

    # time to converge of the converged cells
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    for ax, key in zip(axes, ("ideal", "sampled"), strict=True):
        b = basins[key]
        tc = np.array(finite(b["time_to_converge_s"])).reshape(len(b["r_hat0"]), -1)
        im = ax.pcolormesh(_edges(finite(b["angles_deg"]), 5.0),
                           _edges(finite(b["r_hat0"]) / R, 0.25), tc, rasterized=True,
                           cmap="viridis")
        fig.colorbar(im, ax=ax, label="time to converge (s); blank: not converged")
        ax.set_title(f"{key}: time to within {TOL_POSITION_M:g} m and "
                     f"{TOL_HEADING_DEG:g} deg")
        ax.set_xlabel(r"$\Delta$ (deg)")
        ax.set_ylabel(r"$\hat r_0 / r$")
        ax.grid(False)
    save_figure(fig, out, "stability_times")

    # equilibria: positions on the plane, eigenvalues
    fig, (ax, axe) = plt.subplots(1, 2, figsize=(11.5, 5.0), constrained_layout=True,
                                  gridspec_kw={"width_ratios": [1.0, 1.1]})
    phi = np.linspace(0, 2 * math.pi, 361)
    ax.plot(R * np.cos(phi), R * np.sin(phi), color="0.7", lw=0.8, ls="--",
            label="circle of radius r")
    ax.plot([R, R], [-20, 20], color="0.85", lw=3, zorder=0,
            label=r"$m_a = m_s = 0$ (baseline $\perp$ axes)")
    L = 0.25
    ax.plot(R, 0.0, "o", color="#009E73", ms=8, zorder=6, label="goal")
    ax.annotate("", xy=(R - L, 0), xytext=(R, 0),
                arrowprops={"arrowstyle": "->", "color": "#009E73", "lw": 1.6})
    for k, row in enumerate(data["equilibria"]):
        d = math.radians(row["delta_deg"])
        col = plt.get_cmap("tab10")(k % 10)
        ax.plot(R * math.cos(-d), R * math.sin(-d), "s", color=col, ms=5)
        for e in row["spurious"]:
            x, y, a = e["pose"]
            ax.plot(x, y, "x", color=col, ms=8, mew=2,
                    label=rf"$\Delta$ = {row['delta_deg']:g}: start (square), "
                          rf"$\hat r$ = {e['r_hat']:.3g}")
            ax.annotate("", xy=(x + L * math.cos(math.radians(a)),
                                y + L * math.sin(math.radians(a))), xytext=(x, y),
                        arrowprops={"arrowstyle": "->", "color": col, "lw": 1.2})
    ax.set_aspect("equal", adjustable="box")
    ymax = max([1.2] + [abs(e["pose"][1]) + 0.4 for row in data["equilibria"]
                        for e in row["spurious"]])
    ax.set_xlim(-4.6, 2.4)
    ax.set_ylim(-ymax, ymax)
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Y (m)")
    ax.set_title("Spurious equilibria (x, facing away) for starts on the circle")
    ax.legend(fontsize=6, loc="lower left")
    # the eigenvalues are real (checked): drawn against Delta, one marker per law
    laws = {"side+1": ("o", "#0072B2", "law 'side', sign(m_s) = +1"),
            "side-1": ("s", "#D55E00", "law 'side', sign(m_s) = -1"),
            "paper": ("^", "#009E73", "printed signs")}
    imag, top = 0.0, 1.0
    for law, (mk, col, label) in laws.items():
        xs, ys = [], []
        for row in data["equilibria"]:
            for e in row["spurious"]:
                ev = np.array(e["eigenvalues"][law], dtype=float)
                imag = max(imag, float(np.max(np.abs(ev[:, 1]))))
                xs += [row["delta_deg"]] * len(ev)
                ys += ev[:, 0].tolist()
                top = max(top, float(np.max(np.abs(ev[:, 0]))))
        axe.plot(xs, ys, mk, color=col, mfc="none", ms=8, mew=1.3, label=label)
    axe.axhline(0.0, color="k", lw=0.6)
    lambda_a = float(data["setting"]["lambda_a"]) / float(data["setting"]["fu"])
    axe.axhline(-lambda_a, color="0.6", lw=0.6, ls=":")
    axe.axhline(lambda_a, color="0.6", lw=0.6, ls=":")
    axe.set_yscale("symlog", linthresh=0.05)
    axe.set_ylim(-2.0 * top, 2.0 * top)
    axe.set_xlabel(r"$\Delta$ (deg)")
    axe.set_ylabel("eigenvalue (1/s)")
    axe.set_title("Eigenvalues of the linearisation at the spurious equilibrium\n"
                  f"({'all real' if imag == 0 else f'|Im| <= {imag:.1g}'}; "
                  r"dotted: $\pm\lambda_a$; positive: unstable; the goal has no Jacobian)")
    axe.legend(fontsize=7, loc="center right")
    save_figure(fig, out, "equilibria")


# ---------------------------------------------------------------- checks

def checks(data: dict) -> None:
    claim_a = data["setting"]["claim"]["abs_angle_deg"]
    lo, hi = data["setting"]["claim"]["r_hat0"]
    lambda_a = data["setting"]["lambda_a"]
    for row in data["equilibria"]:
        d, cf = row["delta_deg"], row["closed_form"]
        check(len(row["spurious"]) == 1,
              f"Delta = {d:g}: {len(row['spurious'])} spurious equilibria, expected 1")
        e = row["spurious"][0]
        scale = max(1.0, abs(cf["r_hat"]))
        check(abs(e["r_hat"] - cf["r_hat"]) <= 1e-9 * scale,
              f"Delta = {d:g}: spurious r_hat = {e['r_hat']:.12g}, closed form "
              f"-r tan^2(Delta/2) = {cf['r_hat']:.12g}")
        check(abs(geo.wrap_angle(e["psi"] - cf["psi"])) <= 1e-9,
              f"Delta = {d:g}: spurious psi {e['psi']:.6g} != Delta - pi")
        dev = max(abs(e["pose"][0] - cf["pose"][0]), abs(e["pose"][1] - cf["pose"][1]))
        check(dev <= 1e-9 * scale and abs(geo.wrap_angle(math.radians(e["pose"][2]))) < 1e-9,
              f"Delta = {d:g}: spurious pose {e['pose']} != {cf['pose']}")
        check(e["facing_away"] and abs(e["m_a"]) < 1e-9 and abs(e["m_s"]) < 1e-9,
              f"Delta = {d:g}: the spurious equilibrium is not a facing-away m_a = m_s = 0 "
              "configuration")
        start_side = "side+1" if d > 0 else "side-1"
        check(not e["stable"][start_side],
              f"Delta = {d:g}: the spurious equilibrium is stable for the law with the "
              "start's sign (runs from the circle could end there)")
        check(any(abs(v[0] - lambda_a) < 1e-9 and abs(v[1]) < 1e-12
                  for v in e["eigenvalues"]["paper"]),
              f"Delta = {d:g}: the printed psi law has no eigenvalue +lambda_a")
        for law, rates in row["growth"].items():
            ev = sorted(v[0] for v in e["eigenvalues"][law])
            check(len(rates) == 2 and all(abs(g_["eigenvalue"] - ev_) < 1e-9 for g_, ev_
                                          in zip(sorted(rates, key=lambda q: q["eigenvalue"]),
                                                 ev, strict=True)),
                  f"Delta = {d:g}, {law}: eigenvalues are not both real")
            for g_ in rates:
                err = abs(g_["measured_rate"] - g_["eigenvalue"])
                check(err <= 0.02 * abs(g_["eigenvalue"]) and g_["stays_on_eigenvector"]
                      > 0.999,
                      f"Delta = {d:g}, {law}: simulated growth rate {g_['measured_rate']:.5g}"
                      f" /s from near the equilibrium, eigenvalue {g_['eigenvalue']:.5g} /s")
        rest = row["simulate_from_spurious_pose"]
        check(not rest["converged"] and rest["max_displacement_m"] < 1e-6
              and rest["max_rotation_deg"] < 1e-6,
              f"Delta = {d:g}: simulate() started on the spurious pose moved "
              f"{rest['max_displacement_m']:.3g} m, {rest['max_rotation_deg']:.3g} deg")
    b = data["basins"]
    r = data["setting"]["r"]

    def cells(m):
        angles, r0 = finite(m["angles_deg"]), finite(m["r_hat0"]) / r
        A, R0 = np.meshgrid(angles, r0)
        return A, R0, np.array(m["converged"], dtype=bool), np.array(m["summary"]["classes"])

    def where(mask, A, R0):
        return [(float(a), float(q)) for a, q in zip(A[mask], R0[mask], strict=True)][:5]

    def in_r(R0):
        return (R0 >= lo - 1e-12) & (R0 <= hi + 1e-12)

    # (a) the ideal loop: the goal attracts the stated neighbourhood
    A, R0, conv, cls = cells(b["ideal"])
    bad = (np.abs(A) <= claim_a) & in_r(R0) & ~conv
    check(not bad.any(), f"ideal loop: not every cell with |Delta| <= {claim_a:g} deg and "
          f"r_hat0 in [{lo:g}, {hi:g}] r converged; failures (Delta, r_hat0/r): "
          f"{where(bad, A, R0)}")
    # (c) the sampled loop: the same band away from theta = 0; closer to it only the
    # documented limit (goal heading reached first, the radius law then frozen)
    A, R0, conv, cls = cells(b["sampled"])
    bad = (np.abs(A) <= claim_a) & (np.abs(A) >= SAMPLED_MIN_ANGLE_DEG) & in_r(R0) & ~conv
    check(not bad.any(), f"sampled loop: not every cell with {SAMPLED_MIN_ANGLE_DEG:g} <= "
          f"|Delta| <= {claim_a:g} deg and r_hat0 in [{lo:g}, {hi:g}] r converged; "
          f"failures: {where(bad, A, R0)}")
    other = (np.abs(A) <= claim_a) & ~conv & (cls != "translation_left")
    check(not other.any(), "sampled loop: a failure with |Delta| <= "
          f"{claim_a:g} deg is not a translation left at the goal heading: "
          f"{where(other, A, R0)}")
    for key in ("ideal", "sampled"):
        A, R0, conv, cls = cells(b[key])
        m = b[key]
        pos = np.array(finite(m["position_error_m"])).reshape(conv.shape)[conv]
        head = np.array(finite(m["orientation_error_deg"])).reshape(conv.shape)[conv]
        check(np.all(pos <= TOL_POSITION_M) and np.all(head <= TOL_HEADING_DEG),
              f"{key} loop: a converged cell is outside the tolerances")
        # mirror symmetry: the configuration at -Delta is the reflection of the one at
        # Delta, and the laws in epiopt's convention treat both sides alike
        angles = finite(m["angles_deg"])
        if np.allclose(angles, -angles[::-1]):
            asym = cls != cls[:, ::-1]
            check(not asym.any(), f"{key} loop: the map is not symmetric in Delta -> "
                  f"-Delta at {where(asym, A, R0)}")
    # (d) tracked: the sampled loop converges wherever the continuous one does
    if "tracked" in b:
        miss = np.array(b["ideal"]["converged"], bool) & ~np.array(b["tracked"]["converged"],
                                                                    bool)
        check(miss.mean() <= 0.02, f"tracked sampled loop: {int(miss.sum())} cells that "
              f"converge in continuous time do not: {where(miss, *cells(b['ideal'])[:2])}")
    # (b) the printed signs: no cell converges
    paper = np.array(b["paper"]["converged"], dtype=bool)
    check(not paper.any(), f"the printed signs converged in {int(paper.sum())} cells; the "
          "printed psi law of Eq. (19) should turn the camera away on both sides")
    # (d), (e) vision in the loop
    if "vision" in b:
        va, vr = finite(b["vision"]["angles_deg"]), finite(b["vision"]["r_hat0"]) / r
        i = np.nonzero(np.isclose(vr, PAPER_CELL[1]))[0]
        j = np.nonzero(np.isclose(va, PAPER_CELL[0]))[0]
        if i.size and j.size:
            for key in ("vision", "vision_exact"):
                check(b[key]["converged"][i[0]][j[0]],
                      f"{key}: the paper's setting (Delta = {PAPER_CELL[0]:g} deg, r_hat0 = "
                      f"{PAPER_CELL[1]:g} r) did not converge: {b[key]['reasons'][i[0]][j[0]]}")
        A, R0, conv, cls = cells(b["vision_exact"])
        bad = ~conv & (cls != "not_visible")
        check(not bad.any(), "with exact epipoles the vision scenario failed for a reason "
              f"other than visibility at {where(bad, A, R0)}")

if __name__ == "__main__":
    run(compute, plot, checks, __doc__)
