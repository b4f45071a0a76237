r"""New figure: equilibria and basins of attraction of the unknown-radius loop (18)-(19).

The paper states that its laws converge "in some neighbourhood of the desired
position"; this script measures it. (Where the sign relations (12) and (17) hold over
the configuration plane is mapped by ``newfig_relations.py``, ``epiopt reproduce
relations``; only its neighbourhood summary is repeated here, from
:func:`epiopt.stability.relation_maps`.)

Setting: the paper's Section 6 simulations, ``K = I`` (``fu = 1``), the circle of
radius ``r = 1`` about the origin, the goal at polar angle 0 looking at the centre,
the start ``c_i`` on the circle at ``Delta = phi_d - phi_i`` before the goal
(translation skipped), the package's gains ``lambda_r = 1``, ``lambda_a = 0.1`` (those
of Fig. 11) and law ``"sign"`` (epiopt's sign convention, :mod:`epiopt.control`).

Equilibria (:func:`epiopt.stability.equilibria`, a CasADi Newton root finder from
108 starts per ``Delta``). Both gains are nonzero, so an equilibrium has
``m_a = m_s = 0``: both epipoles at infinity, i.e. parallel optical axes and a
baseline perpendicular to them. Derivation of the closed form checked here: with
``phi_i = -Delta`` the centre estimate is ``o_hat = (r - r_hat) c(-Delta)`` and the
camera is at ``o_hat + r_hat c(psi - Delta)`` with heading ``psi - Delta + pi``.
Parallel axes need the heading ``pi`` (the goal's: then ``X = r`` forces ``r_hat = r``,
``psi = Delta``, the goal) or ``0`` (facing away: ``psi = Delta - pi``, the camera at
``((r - r_hat) cos Delta - r_hat, -(r - r_hat) sin Delta)``, and ``X = r`` gives
``r_hat = -r (1 - cos Delta) / (1 + cos Delta) = -r tan^2(Delta/2)``, at
``Y = -2 r tan(Delta/2)``). So there is exactly one spurious equilibrium per ``Delta``
(modulo ``2 pi`` in ``psi``). At the goal the field has no Jacobian (``m_a`` tends to a
direction-dependent limit); at the spurious one the eigenvalues of the linearisation
are given for the two smooth laws that ``"sign"`` equals on either side of
``m_s = 0`` (``side = +1``, ``-1``) and for the printed signs, and are checked by
simulation: the reduced closed loop in ``(r_hat, psi)`` (a CasADi integrator on
:func:`epiopt.stability.closed_loop_field`), started ``1e-5`` along each
eigenvector, grows or decays at the eigenvalue's rate. The full simulator
(:func:`epiopt.simulation.simulate`) started at the spurious pose stays there.

Basins (:func:`epiopt.stability.basin_map`, through :mod:`epiopt.parallel`): initial
angle ``Delta`` (both signs) times ``r_hat0`` for

(a) the ideal continuous loop, law ``"sign"``;
(b) the same with the printed signs (``law = "paper"``);
(c) the sampled loop at the paper's 2.5 frames/s with exact epipoles at the frames
    (``"ideal-sampled"``, smoothed sign, see :class:`epiopt.control.ControlParams`);
(d) the vision-in-the-loop at 2.5 frames/s, ``"contours"`` (exact conic contours,
    B-spline fits, the epipole NLP) on the scene, camera and gains of the shipped
    scenario ``exp_general_motion`` (Section 6.1.2: football and ball, ``fu = 300``
    px, 320 x 240), on a coarser grid, next to (e) the same scenario with exact
    epipoles at the frames, which isolates the effect of the estimation from that of
    the objects leaving the image. (``"image"``, rendering and extraction, takes about
    20 s per run: too slow for a map.)

Each cell records its outcome (converged / not converged within the duration /
stopped), its stop kind (:class:`epiopt.simulation.StopKind`) and the class derived
from both (:func:`classify`), the final errors, the time to converge and the reason
text; the vision map also lists the cells whose class differs from its exact-epipole
twin.

Self-checks: one spurious equilibrium per ``Delta``, at the closed form above (``r_hat``,
``psi`` and pose), facing away, with ``m_a = m_s = 0``; its eigenvalues agree with the
growth rates of the simulated reduced loop; it is a saddle for the law with the sign
measured at the start (``side = sign(Delta)``), so runs from the circle do not end
there; the simulator started on it does not move. The goal attracts every ideal-loop
cell with ``|Delta| <= 60 deg`` and ``r_hat0`` in ``[0.1, 3] r``; the sampled loop
every such cell with ``|Delta| >= 30 deg``, and its failures with ``|Delta| <= 60 deg``
are all the limit stated in :mod:`epiopt.control` (goal heading reached while the
position is not: with the smoothed sign the radius law fades with ``m_s`` and is
frozen once ``theta = 0``); both maps are symmetric under ``Delta -> -Delta``. With the
printed signs no cell converges (the printed ``psi`` law of Eq. (19) turns the camera
away from the goal on both sides, as the design notes and :mod:`epiopt.control` state;
its ``psi`` eigenvalue at the spurious equilibrium is ``+lambda_a``). The vision loop
and its twin converge in the paper's setting (``Delta = 60 deg``, ``r_hat0 = 2 r``),
and the twin fails only where an object leaves the image.
"""

from __future__ import annotations

import math
import time

import casadi as ca
import numpy as np
from _common import check, executor_from, finite, plt, run, save_figure
from matplotlib.colors import ListedColormap
from matplotlib.patches import Patch

from epiopt import geometry as geo
from epiopt.control import ControlParams
from epiopt.geometry import Camera, PlanarPose
from epiopt.scenario import Scenario, ServoParams, load_scenario
from epiopt.simulation import StopKind, simulate
from epiopt.stability import basin_map, closed_loop_field, equilibria, relation_maps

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

#: Classes of the cells' outcomes: key -> (legend label, colour), in legend order.
CLASSES = {
    "converged": ("converged", "#009E73"),
    "translation_left": ("not converged: goal heading, position off", "#F0E442"),
    "facing_away": ("not converged: facing away", "#CC79A7"),
    "stalled": ("not converged: stopped elsewhere", "#882255"),
    "slow": ("not converged: still moving", "#AA9900"),
    "principal_point": ("stopped: goal centre on the optical axis", "#D55E00"),
    "aligned": ("stopped: aligned case", "#E69F00"),
    "diverged": ("stopped: diverged", "#000000"),
    "not_visible": ("stopped: objects left the image", "#56B4E9"),
    "measurement": ("stopped: failed measurements", "#0072B2"),
    "integrator": ("stopped: integrator failed", "#999999"),
    "other": ("stopped: other", "#666666"),
}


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


# ---------------------------------------------------------------- classification

#: The class of a run stopped by a rule, by its stop kind (anything else: "other").
STOPPED_CLASSES = {
    StopKind.DIVERGED: "diverged",
    StopKind.ALIGNED: "aligned",
    StopKind.EPIPOLE_AT_PRINCIPAL_POINT: "principal_point",
    StopKind.NOT_VISIBLE: "not_visible",
    StopKind.FAILED_FRAMES: "measurement",
    StopKind.INTEGRATOR_FAILED: "integrator",
}


def classify(outcome: str, stop_kind: StopKind | str, orientation_error_deg: float | None,
             tol_heading_deg: float) -> str:
    """The class (a key of :data:`CLASSES`) of one cell, from its outcome and stop kind.

    Not converged: ``"translation_left"`` when the heading is the goal's (within the
    tolerance) but not the position (the limit of Eq. (19) on ``theta = 0`` stated in
    :mod:`epiopt.control`), ``"facing_away"`` for a heading error above 90 deg,
    ``"stalled"`` when the simulator reports the robot at rest elsewhere
    (``StopKind.STALLED``), else ``"slow"``. Stopped: by the rule that fired
    (:data:`STOPPED_CLASSES`; :class:`epiopt.simulation.StopKind`, a value or its string).
    """
    kind = StopKind(stop_kind)
    if outcome == "converged":
        return "converged"
    if outcome == "not converged":
        err = math.inf if orientation_error_deg is None else orientation_error_deg
        if err <= tol_heading_deg:
            return "translation_left"
        if err > 90.0:
            return "facing_away"
        return "stalled" if kind is StopKind.STALLED else "slow"
    return STOPPED_CLASSES.get(kind, "other")


def summarise(basin: dict, r: float = R) -> dict:
    """Cell classes, counts and the converged neighbourhood of the goal of one map."""
    angles = finite(basin["angles_deg"])
    r0 = finite(basin["r_hat0"]) / r
    err = np.array(basin["orientation_error_deg"], dtype=object)
    tol = basin["settings"]["tol_heading_deg"]
    classes = [[classify(o, k, None if e is None else float(e), tol)
                for o, k, e in zip(orow, krow, erow, strict=True)]
               for orow, krow, erow in zip(basin["outcome"], basin["stop_kinds"], err,
                                           strict=True)]
    conv = np.array(basin["converged"], dtype=bool)
    in_r = (r0 >= CLAIM_R_HAT0[0] - 1e-12) & (r0 <= CLAIM_R_HAT0[1] + 1e-12)
    # largest a (on the grid) with every cell |Delta| <= a, r_hat0 in the claim range
    # converged
    a_max = 0.0
    for a in sorted(set(np.abs(angles))):
        cols = np.abs(angles) <= a
        if conv[np.ix_(in_r, cols)].all():
            a_max = float(a)
        else:
            break
    # contiguous r_hat0 block around r where every |Delta| <= 60 deg cell converged
    cols = np.abs(angles) <= CLAIM_ANGLE_DEG
    ok_rows = conv[:, cols].all(axis=1) if cols.any() else np.zeros(r0.size, bool)
    i0 = int(np.argmin(np.abs(r0 - 1.0)))
    lo = hi = None
    if ok_rows[i0]:
        lo = hi = i0
        while lo > 0 and ok_rows[lo - 1]:
            lo -= 1
        while hi < r0.size - 1 and ok_rows[hi + 1]:
            hi += 1
    flat = [c for row in classes for c in row]
    return {
        "classes": classes,
        "counts": {k: flat.count(k) for k in CLASSES if flat.count(k)},
        "fraction_converged": float(conv.mean()),
        "max_abs_angle_all_converged_deg": a_max,
        "r_hat0_range_all_converged_within_60deg": (
            None if lo is None else [float(r0[lo]), float(r0[hi])]),
    }


# ---------------------------------------------------------------- equilibria

def _growth_rates(delta: float, z_eq: np.ndarray, law: str, side: float) -> list[dict]:
    """Linearisation checked by simulating the reduced loop from near the equilibrium.

    For each real eigenpair ``(lam, v)`` of the Jacobian at ``z_eq``: start at
    ``z_eq + EPS v`` and integrate (CVODES) for ``T = min(3 / |lam|, 60)`` s, forward
    in time for the larger eigenvalue and backward for the smaller one, so that the
    mode studied dominates the other (rounding errors along a faster unstable
    direction would otherwise swamp a decaying mode); returns ``lam`` with the
    measured rate ``+-ln(|z(+-T) - z_eq| / EPS) / T``.
    """
    F = closed_loop_field(delta, r=R, law=law, side=side, lambda_r=LAMBDA_R,
                          lambda_a=LAMBDA_A, fu=FU)
    z, h = ca.SX.sym("z", 2), ca.SX.sym("h")
    # time scaled to [0, 1]: one integrator serves every duration and direction
    integ = ca.integrator("reduced_loop", "cvodes", {"x": z, "p": h, "ode": h * F(z)[0]},
                          0.0, 1.0, {"abstol": 1e-14, "reltol": 1e-12,
                                     "max_num_steps": 100000,
                                     "disable_internal_warnings": True})
    J = np.array(F(z_eq)[1])
    lam, vecs = np.linalg.eig(J)
    out = []
    for k in range(lam.size):
        if abs(lam[k].imag) > 1e-12:
            continue
        v = np.real(vecs[:, k])
        v = v / np.linalg.norm(v)
        T = min(3.0 / abs(lam[k].real), 60.0)
        direction = 1.0 if lam[k].real >= np.max(lam.real) else -1.0
        zT = np.array(integ(x0=z_eq + EPS * v, p=direction * T)["xf"]).ravel()
        dev = zT - z_eq
        out.append({"eigenvalue": float(lam[k].real), "duration_s": direction * T,
                    "measured_rate": direction * math.log(np.linalg.norm(dev) / EPS) / T,
                    "stays_on_eigenvector": float(abs(dev @ v) / np.linalg.norm(dev))})
    return out


def _rest_at(pose: list, r_hat0: float) -> dict:
    """``epiopt.simulation.simulate`` started at a pose (law "sign"): how far it moves."""
    start = PlanarPose.from_degrees(*pose)
    ctrl = ControlParams(lambda_r=LAMBDA_R, lambda_a=LAMBDA_A, r_hat0=r_hat0,
                         skip_translation=True)
    params = ServoParams(initial=start, desired=geo.circular_pose(0.0, R), control=ctrl,
                         duration_s=DURATION_S, output_rate_hz=1.0)
    res = simulate(Scenario(params, Camera(FU, FU, 0.0, 0.0)))
    moved = np.hypot(res.poses[:, 0] - start.x, res.poses[:, 1] - start.y)
    turned = np.abs(np.degrees(geo.wrap_angle(res.poses[:, 2] - start.alpha)))
    return {"max_displacement_m": float(moved.max()), "max_rotation_deg": float(turned.max()),
            "converged": bool(res.converged), "reason": res.reason,
            "duration_s": float(res.times[-1])}


def equilibria_table(deltas_deg) -> list[dict]:
    rows = []
    for d in deltas_deg:
        delta = math.radians(d)
        eqs = equilibria(delta, r=R, lambda_r=LAMBDA_R, lambda_a=LAMBDA_A, fu=FU)
        goal, spurious = eqs[0], eqs[1:]
        row = {"delta_deg": d, "goal": goal.to_dict(),
               "spurious": [e.to_dict() for e in spurious],
               "closed_form": {"r_hat": -R * math.tan(delta / 2) ** 2,
                               "psi": float(geo.wrap_angle(delta - math.pi)),
                               "pose": [R, -2.0 * R * math.tan(delta / 2), 0.0]}}
        if spurious:
            e = spurious[0]
            z_eq = np.array([e.r_hat, e.psi])
            row["growth"] = {key: _growth_rates(delta, z_eq, law, side)
                             for key, (law, side) in (("side+1", ("side", 1.0)),
                                                      ("side-1", ("side", -1.0)),
                                                      ("paper", ("paper", 1.0)))}
            row["simulate_from_spurious_pose"] = _rest_at(e.pose, e.r_hat)
        rows.append(row)
    return rows


# ---------------------------------------------------------------- compute

def compute(args) -> dict:
    """The numbers of the figure.

    ``args`` are the common options of ``_common``; an optional attribute ``vision``
    (default True) set to False skips the vision-in-the-loop maps (the tests use it).
    """
    g = grids(args.quick)
    timings = {}
    t0 = time.perf_counter()
    table = equilibria_table(g["equilibrium_deltas_deg"])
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
                             "frame_rate_hz": FRAME_RATE_HZ}}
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
        m["summary"] = summarise(m)
    if "vision" in maps:
        cls_v = np.array(maps["vision"]["summary"]["classes"])
        cls_e = np.array(maps["vision_exact"]["summary"]["classes"])
        va, vr = maps["vision"]["angles_deg"], maps["vision"]["r_hat0"]
        maps["vision"]["summary"]["differs_from_exact"] = [
            {"delta_deg": va[j], "r_hat0": vr[i], "vision": cls_v[i, j],
             "exact": cls_e[i, j], "reason": maps["vision"]["reasons"][i][j]}
            for i, j in np.argwhere(cls_v != cls_e)]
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


def lambda_a_of(data: dict) -> float:
    return float(data["setting"]["lambda_a"]) / float(data["setting"]["fu"])


def plot(data: dict, out) -> None:
    basins = data["basins"]
    panels = [("ideal", "(a) ideal continuous loop, law 'sign'"),
              ("paper", "(b) ideal loop, printed signs ('paper')"),
              ("sampled", f"(c) sampled, {data['setting']['frame_rate_hz']:g} frames/s, "
                          "exact epipoles")]
    if "vision" in basins:
        panels += [("vision", f"(d) vision in the loop ('contours'), "
                              f"{data['setting']['vision_scenario']}"),
                   ("vision_exact", "(e) same scenario, exact epipoles at the frames")]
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
    axe.axhline(-lambda_a_of(data), color="0.6", lw=0.6, ls=":")
    axe.axhline(lambda_a_of(data), color="0.6", lw=0.6, ls=":")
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
