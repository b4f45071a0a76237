"""Figs. 16-17: the circular-motion experiment (Section 6.1.1) re-enacted with camera images.

The run is the shipped scenario ``exp_circular_known`` (football only, fu = 400 px
assumed, 2.5 frames/s, Eq. (15)-(16) with ``lambda = 20`` pixel rad/s, 300 s): every
frame renders the image, extracts and fits the contour and estimates the epipole with
the one-object symmetric estimator (Eq. (9)), :func:`epiopt.simulation.simulate` with
``measurement = "image"``. Beside the paper's P law the PI variant runs (the integral
gain of :func:`epiopt.stability.pi_gain`). The per-frame estimates are scored against
the exact epipoles (:class:`epiopt.records.FrameErrors`); near the goal the heading
error follows the closed form ``sin(theta/2) = sin(theta_0/2) exp(-lambda t / (2 fu))``.

Draws ``fig16.png`` (setup and trajectories from above, the control variable of Eq. (16),
the heading error against the closed form) and ``fig17.png`` (final and desired contours
superimposed, P and PI); the numbers go to ``data.json``.

Self-checks (P law): every frame measured; the football in the image at every frame; the
camera on the 1 m circle (1e-5 m); epipole directions from the images within 0.5 deg of
the exact ones from t = 1 s on (``CHECK_FROM_S``); the heading error decays at
``lambda / (2 fu)`` within 2 %; full mode: converged within 1 cm and 0.5 deg.
"""

from __future__ import annotations

import math

import numpy as np
from _common import check, executor_from, finite, plt, run, save_figure, simulate_law

from epiopt.parallel import parallel_map
from epiopt.pipeline import view_margins
from epiopt.plotting.lines import draw_footprint
from epiopt.plotting.servo import draw_circle, draw_headings, draw_pose
from epiopt.records import FrameErrors

#: This script's entry in the registry of `epiopt reproduce` (see epiopt.registry).
FIGURE = {"key": "fig16", "paper": True, "order": 16, "figures": [
    ["fig16", "circular-motion experiment (simulated views): setup and trajectory, football "
              "only"],
    ["fig17", "circular-motion experiment: final and desired apparent contours superimposed"]]}

SCENARIO = "exp_circular_known"
TOL_POSITION_M, TOL_HEADING_DEG = 0.01, 0.5
TOL_EPIPOLE_DEG = 0.5
#: Frames before this time are left out of the epipole check (their errors are reported):
#: a football lying on the bisector of the start and goal poses with its long axis along
#: it makes the start view the mirror image of the desired view, and then the one-object
#: symmetric estimate (Eq. (9)) is undetermined there. The shipped ``circular`` scene turns
#: the football off the bisector (yaw 15 deg; first-frame error 0.23 deg), and the first
#: second is still left out for scenes that do not.
CHECK_FROM_S = 1.0
TOL_RATE = 0.02
TOL_CIRCLE_M = 1e-5
QUICK_DURATION_S = 60.0
#: Heading errors used for the decay-rate fit (degrees): away from the start's transient
#: (the first frame interval) and above the level where estimation noise matters.
RATE_FIT_DEG = (1.0, 55.0)


def view_contours(scenario, pose) -> dict:
    """Contours (render + extract, as the loop does) and exact conic samples at a pose."""
    from epiopt.imaging import extract_contours
    from epiopt.rendering import render

    image = render(scenario.scene, pose, supersample=scenario.params.render_supersample)
    contours = extract_contours(image, expected=len(scenario.scene.objects))
    conics = scenario.scene.apparent_contours(pose)
    return {"pose": [pose.x, pose.y, pose.alpha_deg],
            "contours": [c.tolist() for c in contours],
            "conics": [c.sample(180).tolist() for c in conics]}


def run_law(item: dict) -> dict:
    """One run of the experiment in the image loop (picklable work item)."""
    from epiopt.geometry import PlanarPose

    scenario, res, out = simulate_law(SCENARIO, item)
    out["frame_errors"] = FrameErrors.from_frames(res.frames, scenario.camera.fu).to_dict(
        measures=False)
    vis = view_margins(scenario.scene, [f.pose for f in res.frames])
    # a pose where the scene is not in view counts as a negative margin
    out["visibility_margin_px"] = [m if ok else -abs(m) - 1.0
                                   for m, ok in zip(vis["margin_px"], vis["ok"], strict=True)]
    out["final_view"] = view_contours(scenario, PlanarPose(*res.final_pose))
    return out


def compute(args) -> dict:
    from epiopt.scenario import load_scenario

    scenario = load_scenario(SCENARIO)
    overrides = {"duration_s": QUICK_DURATION_S} if args.quick else {}
    items = [{"law": law, "overrides": overrides} for law in ("P", "PI")]
    with executor_from(args) as ex:
        runs = parallel_map(run_law, items, executor=ex, progress=not args.quiet,
                            desc="fig16")
    p, cam = scenario.params, scenario.camera
    obj = scenario.scene.objects[0]
    summary = {}
    for r in runs:
        err = finite(r["frame_errors"]["direction_error_deg"]).reshape(-1, 2)
        late = finite(r["frame_errors"]["t"]) >= CHECK_FROM_S
        summary[r["law"]] = {
            **{k: r[k] for k in ("position_error_m", "orientation_error_deg", "converged",
                                 "time_to_converge_s", "failed_frames", "frames", "lambda_i")},
            "max_epipole_direction_error_deg": float(np.nanmax(np.abs(err))),
            "max_epipole_direction_error_deg_from_1s": float(np.nanmax(np.abs(err[late]))),
            "first_frames_epipole_direction_error_deg": np.abs(err[:3, 0]).tolist(),
            "median_epipole_direction_error_deg": float(np.nanmedian(np.abs(err))),
            "min_visibility_margin_px": float(min(r["visibility_margin_px"])),
            "wall_time_s": r["wall_time_s"],
        }
        print(f"{r['law']:3s}: final error {r['position_error_m']:.3g} m, "
              f"{r['orientation_error_deg']:.3g} deg; {r['reason']}")
    return {
        "scenario": {"name": scenario.name, "initial": [p.initial.x, p.initial.y,
                                                        p.initial.alpha_deg],
                     "desired": [p.desired.x, p.desired.y, p.desired.alpha_deg],
                     "radius_m": p.control.radius, "lambda": p.control.lambda_,
                     "frame_rate_hz": p.frame_rate_hz, "duration_s": p.duration_s
                     if not args.quick else QUICK_DURATION_S},
        "camera": {"fu": cam.fu, "u0": cam.u0, "v0": cam.v0, "width": cam.width,
                   "height": cam.height},
        "object": {"name": obj.name, "center": list(map(float, obj.center)),
                   "footprint": obj.footprint().tolist(),
                   "distance_from_centre_m": float(np.hypot(*obj.center[:2]))},
        "desired_view": view_contours(scenario, p.desired),
        "time_constant_s": 2.0 * cam.fu / p.control.lambda_,
        "runs": runs, "summary": summary,
        "tolerances": {"position_m": TOL_POSITION_M, "heading_deg": TOL_HEADING_DEG,
                       "epipole_deg": TOL_EPIPOLE_DEG, "check_from_s": CHECK_FROM_S,
                       "rate": TOL_RATE},
    }


def heading_error(tr: dict, desired_deg: float) -> np.ndarray:
    a = finite(tr["alpha_deg"])
    return np.abs((a - desired_deg + 180.0) % 360.0 - 180.0)


def decay_rate(tr: dict, desired_deg: float) -> float:
    """Least-squares rate of ``log sin(theta/2)`` where RATE_FIT_DEG[0] < theta < [1]."""
    t = finite(tr["t"])
    th = heading_error(tr, desired_deg)
    sel = (th > RATE_FIT_DEG[0]) & (th < RATE_FIT_DEG[1])
    if np.count_nonzero(sel) < 10:
        return math.nan
    y = np.log(np.sin(np.radians(th[sel]) / 2.0))
    return float(-np.polyfit(t[sel], y, 1)[0])


def plot(data: dict, out) -> None:
    sc, cam = data["scenario"], data["camera"]
    runs = {r["law"]: r for r in data["runs"]}
    colours = {"P": "#0072B2", "PI": "#D55E00"}
    fig = plt.figure(figsize=(11, 4.4), constrained_layout=True)
    gs = fig.add_gridspec(2, 2, width_ratios=[1.0, 1.25])
    ax = fig.add_subplot(gs[:, 0])
    draw_circle(ax, sc["radius_m"], label="circle, r = 1 m")
    draw_footprint(ax, data["object"]["footprint"], data["object"]["name"])
    ax.plot(0, 0, "+", color="0.3")
    for law, r in runs.items():
        tr = r["trajectory"]
        ax.plot(tr["x"], tr["y"], color=colours[law], ls="-" if law == "P" else "--",
                label=f"{law} law")
        if law == "P":
            frames = r["frame_log"]
            draw_headings(ax, [f["pose_deg"] for f in frames[:: max(1, len(frames) // 12)]],
                          "0.45")
    draw_pose(ax, sc["initial"], "k", "start")
    draw_pose(ax, sc["desired"], "#CC79A7", "goal")
    ax.set_aspect("equal")
    ax.set_xlim(-1.0, 1.35)
    ax.set_ylim(-1.15, 0.75)
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Y (m)")
    ax.legend(loc="lower left", fontsize=7)
    ax.set_title("Fig. 16: setup and trajectory (from above)")

    ax_u = fig.add_subplot(gs[0, 1])
    ax_e = fig.add_subplot(gs[1, 1], sharex=ax_u)
    lam = sc["lambda"]
    for law, r in runs.items():
        fe = r["frame_errors"]
        t = finite(fe["t"])
        rho = np.array([[np.nan if v is None else v for v in row]
                        for row in fe["rho_estimated"]])
        ax_u.plot(t, lam * rho[:, 0], color=colours[law], lw=1.0,
                  ls="-" if law == "P" else "--",
                  label=rf"{law}: $\lambda / w$ (estimated $w$)")
        tr = r["trajectory"]
        ax_e.semilogy(finite(tr["t"]), np.maximum(heading_error(tr, sc["desired"][2]), 1e-4),
                      color=colours[law], ls="-" if law == "P" else "--",
                      label=f"{law} law (final error {r['position_error_m']:.2g} m, "
                            f"{r['orientation_error_deg']:.2g} deg)")
    tp = finite(runs["P"]["trajectory"]["t"])
    th0 = math.radians(heading_error(runs["P"]["trajectory"], sc["desired"][2])[0])
    closed = 2.0 * np.degrees(np.arcsin(math.sin(th0 / 2.0)
                                        * np.exp(-lam * tp / (2.0 * cam["fu"]))))
    ax_e.semilogy(tp, closed, color="k", lw=1.0, ls=":", zorder=5,
                  label=r"closed form $\sin(\theta/2) \propto e^{-\lambda t / 2 f_u}$")
    ax_e.axhline(data["tolerances"]["heading_deg"], color="0.6", lw=0.7)
    ax_u.set_ylabel(r"$\dot\varphi = \lambda / w$ (rad/s)")
    ax_u.set_title(rf"Control variable of Eq. (16), $\lambda = {lam:g}$ pixel rad/s, "
                   rf"$f_u = {cam['fu']:g}$ px (time constant "
                   rf"$2 f_u / \lambda = {data['time_constant_s']:.0f}$ s)")
    ax_u.legend(fontsize=7)
    ax_e.set_xlabel("t (s)")
    ax_e.set_ylabel("heading error (deg)")
    ax_e.legend(fontsize=7)
    save_figure(fig, out, "fig16")

    fig, axes = plt.subplots(1, len(runs), figsize=(5.2 * len(runs), 3.8),
                             constrained_layout=True, squeeze=False)
    dv = data["desired_view"]
    for ax, (law, r) in zip(axes[0], runs.items(), strict=True):
        for c in dv["contours"]:
            c = np.array(c + c[:1])
            ax.plot(c[:, 0], c[:, 1], color="k", lw=1.2, label="desired")
        for c in r["final_view"]["contours"]:
            c = np.array(c + c[:1])
            ax.plot(c[:, 0], c[:, 1], color=colours[law], lw=1.2, ls="--", label="final")
        allp = np.vstack([np.array(c) for c in dv["contours"] + r["final_view"]["contours"]])
        lo, hi = allp.min(axis=0) - 8, allp.max(axis=0) + 8
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(hi[1], lo[1])
        ax.set_aspect("equal")
        ax.set_xlabel("u (px)")
        ax.set_ylabel("v (px)")
        ax.legend(fontsize=7)
        ax.set_title(f"Fig. 17 ({law} law): final and desired contours, final error "
                     f"{r['orientation_error_deg']:.2g} deg", fontsize=8)
    save_figure(fig, out, "fig17")


def checks(data: dict) -> None:
    tol = data["tolerances"]
    fu, lam = data["camera"]["fu"], data["scenario"]["lambda"]
    desired = data["scenario"]["desired"]
    # the claims are about the paper's P law; the PI variant is reported, whatever it does
    for r in (r for r in data["runs"] if r["law"] == "P"):
        law = r["law"]
        check(r["success"] and r["failed_frames"] == 0,
              f"{law}: the run did not measure every frame: {r['reason']}")
        check(min(r["visibility_margin_px"]) > 0,
              f"{law}: the football leaves the image (margin "
              f"{min(r['visibility_margin_px']):.1f} px)")
        tr = r["trajectory"]
        dev = float(np.max(np.abs(np.hypot(finite(tr["x"]), finite(tr["y"])) - 1.0)))
        check(dev <= TOL_CIRCLE_M, f"{law}: the camera leaves the circle by {dev:.3g} m")
        err = np.abs(finite(r["frame_errors"]["direction_error_deg"]).reshape(-1, 2))
        late = finite(r["frame_errors"]["t"]) >= tol["check_from_s"]
        worst = np.nanmax(err[late]) if late.any() else math.nan
        check(np.all(np.isfinite(err)) and worst <= tol["epipole_deg"],
              f"{law}: epipole direction from the images off by {worst:.3g} deg "
              f"(> {tol['epipole_deg']} deg) at some frame after t = {tol['check_from_s']} s")
    rate = decay_rate(next(r for r in data["runs"] if r["law"] == "P")["trajectory"],
                      desired[2])
    expected = lam / (2.0 * fu)
    check(math.isfinite(rate) and abs(rate / expected - 1.0) <= tol["rate"],
          f"P law: heading error decays at {rate:.4g} 1/s, not lambda / (2 fu) = "
          f"{expected:.4g} 1/s (within {100 * tol['rate']:g} %)")
    if data["quick"]:
        return
    p = next(r for r in data["runs"] if r["law"] == "P")
    check(p["converged"] and p["position_error_m"] <= tol["position_m"]
          and p["orientation_error_deg"] <= tol["heading_deg"],
          f"P law: final error {p['position_error_m']:.3g} m, {p['orientation_error_deg']:.3g} "
          f"deg, not within {tol['position_m']} m and {tol['heading_deg']} deg: {p['reason']}")


if __name__ == "__main__":
    run(compute, plot, checks, __doc__)
