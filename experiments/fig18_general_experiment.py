"""Figs. 19-22: the general-motion experiment (Section 6.1.2) re-enacted with camera images.

Paper, Section 6.1.2: "The initial position of the camera-robot is rotated 60 deg about the
center of the circular trajectory whose radius is equal to 1 m and translated 1 m along
the optical axis." Both objects, the football and the sphere; the correspondence by "a
simple procedure"; the epipoles from all four pairs of tangents (Eq. (11), two unknowns).
First a translation along the optical axis by Eq. (13) with ``lambda = 30`` (pixel m)/s,
then the unknown-radius law of Section 5.2 with ``lambda_r = 50`` (pixel m)/s,
``lambda_a = 10`` (pixel rad)/s, ``r_hat0 = 2`` m, ``psi_0 = 0``. Fig. 19: "the active
contours of the two objects and the tangents obtained for displacements w and w' which
minimize the cost function in (11) at a certain sampling time", in the actual and the
desired view; Fig. 20: positions during the translation; Fig. 21: positions while tracking
the circle; Fig. 22: "the optical axis orientation measured at seven sampling times"
(first four in 22a, last three in 22b).

The run is the shipped scenario ``exp_general_motion`` (the package's default scene:
football and sphere, fu = 400 px assumed, principal point (160, 120) px; start
``(1, -1.732, 120 deg)``, goal ``(1, 0, 180 deg)``, 300 s, ``measurement = "image"``:
render, extract, match by left-to-right order, fit closed B-splines, estimate both
epipoles with :class:`epiopt.estimation.EpipoleEstimator`, apply the laws with a
zero-order hold at 2.5 frames/s, :func:`epiopt.simulation.simulate`). Beside the P laws
the script runs the PI variant of the ``psi`` law: ``lambda_i`` the largest integral
gain whose linearised overshoot from the start is the heading tolerance (:func:`pi_gain`;
with a larger one, critical damping for instance, the overshoot of 8 deg past the goal
takes the football out of the image).

Fig. 19 re-runs the pipeline (render both views, extract, match, fit, cold-started
estimator) on the images of the frame 5 s after the switch to the circular phase: the
loop records each frame's pose and estimate but not its contours or tangents.

Time scale: the gains act on pixel-valued measures; near the goal the ``psi`` law of
Eq. (19) decays with the rate ``lambda_a / fu``, a time constant of 40 s with
fu = 400 px; the paper's robot and camera are not modelled (it reports a few degrees of
final error).

Accuracy of the estimates along the run (against
:func:`epiopt.geometry.inverse_displacements` at each frame pose): the law of the
circular phase uses ``m_s = rho_a - rho_d``, which the images give to a heading
equivalent ``fu |dm_s|`` of a fraction of a degree at every frame; ``m_a = rho_a + rho_d``
and the epipole directions themselves become poorly determined near the goal, where the
two views nearly coincide and any common epipole ``e_a = e_d`` fits them (the
uncalibrated two-object estimate; errors of the directions grow to about 10 deg while
``m_s`` stays accurate). ``m_a`` only feeds the translation and the radius law, whose
smoothed ``sign(m_s)`` factor vanishes near the goal.

Self-checks: every frame measured; both objects fully in the image and apart at every
frame pose; the translation stays on the initial optical axis and ends within 1 cm of
the circle (``|m_a| <= 1e-3 |m_s|``); during the translation the epipole directions
from the images within 1 deg of the exact ones in both views; at every frame the
heading equivalent of the ``m_s`` error within 1 deg; the Fig. 19 estimate within
0.5 deg of the exact epipoles; the heading errors at the seven Fig. 22 frames decrease;
full mode: the P run converged, final error <= 1 cm and <= 0.5 deg, radius estimate
within 2 cm of the final distance to the centre.
"""

from __future__ import annotations

import math

import numpy as np
from _common import (
    check,
    draw_pose,
    executor_from,
    finite,
    plt,
    run,
    save_figure,
    simulate_law,
)

from epiopt.geometry import epipole_direction_deg
from epiopt.parallel import parallel_map
from epiopt.plotting.lines import draw_footprint, image_box, tangent_segment

#: This script's entry in the registry of `epiopt reproduce` (see epiopt.registry).
FIGURE = {"key": "fig18", "paper": True, "order": 19, "figures": [
    ["fig19", "general-motion experiment: actual and desired views with the four epipolar "
              "tangents"],
    ["fig20", "general-motion experiment: robot positions during the translation"],
    ["fig21", "general-motion experiment: robot positions while tracking the circle"],
    ["fig22", "general-motion experiment: optical-axis orientations at seven sampling times"]]}

SCENARIO = "exp_general_motion"
TOL_POSITION_M, TOL_HEADING_DEG = 0.01, 0.5
TOL_EPIPOLE_DEG = 1.0
TOL_MS_DEG = 1.0
TOL_FIG19_DEG = 0.5
TOL_SWITCH_M = 0.01
TOL_RADIUS_M = 0.02
QUICK_DURATION_S = 62.0
FIG19_AFTER_SWITCH_S = 5.0
#: The seven Fig. 22 frames: the switch plus these fractions of the circular phase.
FIG22_FRACTIONS = (0.0, 1 / 32, 1 / 16, 1 / 8, 1 / 4, 1 / 2, 1.0)


def frame_errors(scenario, frames) -> dict:
    """Exact ``(rho_a, rho_d)`` at each frame pose and the estimates' errors.

    ``frames``: the run's :class:`epiopt.simulation.Frame` records (the loop stores the
    exact pair of :func:`epiopt.geometry.inverse_displacements` at each frame pose).
    ``direction_error_deg``: estimated minus exact epipole directions (from the optical
    axis), per view; ``m_s_error_deg``, ``m_a_error_deg``: ``fu`` times the errors of
    ``m_s`` and ``m_a`` in degrees (near the goal ``fu m_s`` is the heading error, rad).
    """
    cam = scenario.camera
    exact = np.array([f.rho_exact for f in frames], dtype=float).reshape(-1, 2)
    est = np.array([f.rho for f in frames], dtype=float).reshape(-1, 2)
    err = epipole_direction_deg(est, cam.fu) - epipole_direction_deg(exact, cam.fu)
    ms = np.degrees(cam.fu * ((est[:, 0] - est[:, 1]) - (exact[:, 0] - exact[:, 1])))
    ma = np.degrees(cam.fu * ((est[:, 0] + est[:, 1]) - (exact[:, 0] + exact[:, 1])))
    return {"t": [f.t for f in frames], "rho_exact": exact.tolist(),
            "rho_estimated": est.tolist(), "direction_error_deg": err.tolist(),
            "m_s_error_deg": ms.tolist(), "m_a_error_deg": ma.tolist()}


def visibility(scenario, poses) -> dict:
    """Per pose: smallest contour distance to the image border and between objects (px)."""
    cam = scenario.camera
    margins, gaps, ok = [], [], []
    for pose in poses:
        vis = scenario.scene.visibility(pose, margin=0.0)
        margins.append(min(min(v.bbox[0] + 0.5, cam.width - 0.5 - v.bbox[1], v.bbox[2] + 0.5,
                               cam.height - 0.5 - v.bbox[3]) for v in vis.objects))
        gaps.append(min(vis.gaps.values()) if vis.gaps else math.inf)
        ok.append(vis.ok)
    return {"margin_px": margins, "gap_px": gaps, "ok": ok}


def tangent_segments(spline, s_pair, rho: float, pp, width: int,
                     height: int | None = None) -> list[list[float]]:
    """The two epipolar tangent lines of one contour, clipped to the image.

    Each line passes through its tangency point ``x(s)`` and the horizon epipole
    ``e = (1, 0, rho)`` (:func:`epiopt.plotting.lines.tangent_segment`); per line
    ``[u0, v0, u1, v1, x_u, x_v]``: the end points in the ``width x height`` image
    (``height`` defaults to ``2 v0``; NaN end points when the line misses it) and the
    tangency point, pixels.
    """
    box = image_box(width, 2.0 * pp[1] if height is None else height)
    out = []
    for s in np.asarray(s_pair, dtype=float):
        x = spline.evaluate(float(s))
        seg = tangent_segment(rho, x, pp, box)
        ends = [math.nan] * 4 if seg is None else seg.ravel().tolist()
        out.append([*ends, float(x[0]), float(x[1])])
    return out


def fig19_views(scenario, pose_deg) -> dict:
    """Re-run the vision pipeline on one frame: images, splines, estimate, tangents."""
    from epiopt.estimation import EpipoleEstimator
    from epiopt.geometry import PlanarPose, inverse_displacements
    from epiopt.pipeline import two_view_splines

    p, cam, scene = scenario.params, scenario.camera, scenario.scene
    pose = PlanarPose.from_degrees(*pose_deg)
    views = two_view_splines(scene, pose, p.desired, "image", n_ctrl=p.n_ctrl,
                             render_options={"supersample": p.render_supersample},
                             extract_options={"expected": len(scene.objects)})
    (img_a, img_d), sa, sd = views.images, views.splines_a, views.splines_d
    est = EpipoleEstimator(len(scene.objects), **p.estimator).solve(sa, sd, cam.principal_point)
    exact = inverse_displacements(cam, pose, p.desired)
    views = {}
    for key, img, splines, rho, s in (("a", img_a, sa, est.rho_a, est.tangents["a"]),
                                      ("d", img_d, sd, est.rho_d, est.tangents["d"])):
        views[key] = {
            "image": np.round(255 * img).astype(np.uint8).tolist(),
            "splines": [sp.sample(200).tolist() for sp in splines],
            "tangents": [tangent_segments(sp, s[k], rho, cam.principal_point, cam.width)
                         for k, sp in enumerate(splines)],
        }
    err = (epipole_direction_deg([est.rho_a, est.rho_d], cam.fu)
           - epipole_direction_deg(exact, cam.fu))
    return {"pose": list(pose_deg), "views": views, "estimate": est.to_dict(),
            "rho_exact": list(exact), "direction_error_deg": err.tolist()}


def run_law(item: dict) -> dict:
    """One run of the experiment in the image loop (picklable work item)."""
    scenario, res, out = simulate_law(SCENARIO, item)
    out["frame_errors"] = frame_errors(scenario, res.frames)
    out["visibility"] = visibility(scenario, [f.pose for f in res.frames])
    if item["law"] == "P":
        frames = res.frames
        t19 = (res.phase_switch_s or 0.0) + FIG19_AFTER_SWITCH_S
        k = min(range(len(frames)), key=lambda i: abs(frames[i].t - t19))
        f19 = out["frame_log"][k]  # the JSON form: the pose in degrees, NaN as None
        out["fig19"] = {"frame": k, "t": f19["t"],
                        "loop_estimate": [f19["rho_a"], f19["rho_d"]],
                        **fig19_views(scenario, f19["pose_deg"])}
    return out


def fig22_frames(run_: dict) -> list[int]:
    """Indices (into the frame log) of the seven Fig. 22 sampling times."""
    frames = run_["frame_log"]
    t = np.array([f["t"] for f in frames])
    t0 = run_["phase_switch_s"] if run_["phase_switch_s"] is not None else 0.0
    t1 = t[-1]
    return [int(np.argmin(np.abs(t - (t0 + q * (t1 - t0))))) for q in FIG22_FRACTIONS]


def compute(args) -> dict:
    from epiopt.scenario import load_scenario

    scenario = load_scenario(SCENARIO)
    overrides = {"duration_s": QUICK_DURATION_S} if args.quick else {}
    laws = ("P",) if args.quick else ("P", "PI")  # --quick: the P law only
    items = [{"law": law, "overrides": overrides} for law in laws]
    with executor_from(args) as ex:
        runs = parallel_map(run_law, items, executor=ex, progress=not args.quiet,
                            desc="fig18")
    p, cam = scenario.params, scenario.camera
    objects = [{"name": obj.name, "center": list(map(float, obj.center)),
                "footprint": obj.footprint().tolist()} for obj in scenario.scene.objects]
    summary = {}
    for r in runs:
        fe = r["frame_errors"]
        err = np.abs(finite(fe["direction_error_deg"]).reshape(-1, 2))
        in_tr = np.array([f["phase"] == "translation" for f in r["frame_log"]])
        tr = r["trajectory"]
        summary[r["law"]] = {
            "position_error_m": r["position_error_m"],
            "orientation_error_deg": r["orientation_error_deg"],
            "converged": r["converged"], "time_to_converge_s": r["time_to_converge_s"],
            "phase_switch_s": r["phase_switch_s"], "failed_frames": r["failed_frames"],
            "frames": r["frames"], "lambda_i": r["lambda_i"],
            "r_hat_final_m": tr["r_hat"][-1],
            "max_epipole_direction_error_deg": float(np.nanmax(err)),
            "median_epipole_direction_error_deg": float(np.nanmedian(err)),
            "max_epipole_direction_error_translation_deg": float(np.nanmax(err[in_tr]))
            if in_tr.any() else None,
            "max_m_s_error_deg": float(np.nanmax(np.abs(finite(fe["m_s_error_deg"])))),
            "median_m_s_error_deg": float(np.nanmedian(np.abs(finite(fe["m_s_error_deg"])))),
            "max_m_a_error_deg": float(np.nanmax(np.abs(finite(fe["m_a_error_deg"])))),
            "min_visibility_margin_px": float(min(r["visibility"]["margin_px"])),
            "min_object_gap_px": float(min(r["visibility"]["gap_px"])),
            "wall_time_s": r["wall_time_s"],
        }
        print(f"{r['law']:3s}: final error {r['position_error_m']:.3g} m, "
              f"{r['orientation_error_deg']:.3g} deg, switch at "
              f"{r['phase_switch_s']} s; {r['reason']}")
    p19 = next(r for r in runs if r["law"] == "P")["fig19"]
    print(f"Fig. 19 frame t = {p19['t']:.1f} s: epipole direction errors "
          f"{p19['direction_error_deg'][0]:.3g}, {p19['direction_error_deg'][1]:.3g} deg")
    return {
        "scenario": {"name": scenario.name,
                     "initial": [p.initial.x, p.initial.y, p.initial.alpha_deg],
                     "desired": [p.desired.x, p.desired.y, p.desired.alpha_deg],
                     "centre": [0.0, 0.0], "radius_m": math.hypot(p.desired.x, p.desired.y),
                     "lambda_t": p.control.lambda_t, "lambda_r": p.control.lambda_r,
                     "lambda_a": p.control.lambda_a, "r_hat0": p.control.r_hat0,
                     "frame_rate_hz": p.frame_rate_hz,
                     "duration_s": QUICK_DURATION_S if args.quick else p.duration_s},
        "camera": {"fu": cam.fu, "u0": cam.u0, "v0": cam.v0, "width": cam.width,
                   "height": cam.height},
        "objects": objects, "runs": runs, "summary": summary,
        "tolerances": {"position_m": TOL_POSITION_M, "heading_deg": TOL_HEADING_DEG,
                       "epipole_deg": TOL_EPIPOLE_DEG, "m_s_deg": TOL_MS_DEG,
                       "fig19_deg": TOL_FIG19_DEG, "switch_m": TOL_SWITCH_M,
                       "radius_m": TOL_RADIUS_M},
    }


# ------------------------------------------------------------------------------ plots
def _scene_from_above(ax, data, *, circle=True):
    sc = data["scenario"]
    if circle:
        phi = np.linspace(0, 2 * math.pi, 361)
        R = sc["radius_m"]
        ax.plot(R * np.cos(phi), R * np.sin(phi), color="0.75", lw=0.8, ls="--")
    for obj in data["objects"]:
        draw_footprint(ax, obj["footprint"])
    ax.plot(*sc["centre"], "+", color="0.3")
    ax.set_aspect("equal")
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Y (m)")


def _poses(ax, frames, color, every=1, length=0.12):
    for f in frames[::every]:
        x, y, a = f["pose_deg"]
        ax.plot(x, y, "o", color=color, ms=2.5)
        ax.annotate("", xy=(x + length * math.cos(math.radians(a)),
                            y + length * math.sin(math.radians(a))), xytext=(x, y),
                    arrowprops={"arrowstyle": "->", "color": color, "lw": 0.7})


def plot(data: dict, out) -> None:
    runs = {r["law"]: r for r in data["runs"]}
    P = runs["P"]
    sc = data["scenario"]
    frames = P["frame_log"]
    trans = [f for f in frames if f["phase"] == "translation"]
    circ = [f for f in frames if f["phase"] == "circular_unknown"]

    # Fig. 19: views and tangents at one frame
    f19 = P["fig19"]
    fig, axes = plt.subplots(2, 2, figsize=(9, 6.6), constrained_layout=True)
    for col, key, name in ((0, "a", "actual"), (1, "d", "desired")):
        view = f19["views"][key]
        img = np.array(view["image"], dtype=float) / 255.0
        ax = axes[0, col]
        ax.imshow(img, cmap="gray", vmin=0, vmax=1)
        ax.set_title(f"({'ab'[col]}) {name} view, t = {f19['t']:.1f} s" if key == "a"
                     else f"({'ab'[col]}) {name} view")
        ax.set_xticks([])
        ax.set_yticks([])
        ax = axes[1, col]
        h, w = img.shape
        for sp, tangents in zip(view["splines"], view["tangents"], strict=True):
            sp = np.array(sp + sp[:1])
            ax.plot(sp[:, 0], sp[:, 1], color="k", lw=1.2)
            for k, seg in enumerate(tangents):
                ax.plot([seg[0], seg[2]], [seg[1], seg[3]], lw=0.9,
                        color="#0072B2" if k == 0 else "#D55E00")
                ax.plot(seg[4], seg[5], "o", ms=3, color="#0072B2" if k == 0 else "#D55E00")
        ax.axhline(data["camera"]["v0"], color="0.6", lw=0.6, ls=":")
        ax.set_xlim(-0.5, w - 0.5)
        ax.set_ylim(h - 0.5, -0.5)
        ax.set_aspect("equal")
        ax.set_xlabel("u (px)")
        ax.set_ylabel("v (px)")
        est = f19["estimate"]
        de = est["de_a"] if key == "a" else est["de_d"]
        de_txt = "infinity" if de is None else f"{de:.0f} px"
        ax.set_title(f"({'cd'[col]}) B-spline contours and epipolar tangents, "
                     f"w{'' if key == 'a' else chr(39)} = {de_txt}", fontsize=8)
    fig.suptitle("Fig. 19: general-motion experiment, the four epipolar tangents of the "
                 f"estimate (direction errors {abs(f19['direction_error_deg'][0]):.2g}, "
                 f"{abs(f19['direction_error_deg'][1]):.2g} deg)", fontsize=9)
    save_figure(fig, out, "fig19")

    # Fig. 20: positions during the translation
    fig, ax = plt.subplots(figsize=(5.6, 5.2), constrained_layout=True)
    _scene_from_above(ax, data)
    _poses(ax, trans, "#0072B2", every=max(1, len(trans) // 25))
    draw_pose(ax, sc["initial"], "k", "start $c_a$")
    if circ:
        draw_pose(ax, circ[0]["pose_deg"], "#009E73", "end of translation $c_i$")
    draw_pose(ax, sc["desired"], "#CC79A7", "goal $c_d$")
    ax.set_xlim(-1.1, 1.4)
    ax.set_ylim(-1.9, 0.8)
    ax.legend(loc="upper right", fontsize=7)
    ax.set_title(rf"Fig. 20: positions during the translation ($\lambda = "
                 rf"{sc['lambda_t']:g}$ pixel m/s, {len(trans)} frames)")
    save_figure(fig, out, "fig20")

    # Fig. 21: positions on the circle, and the radius estimate / errors
    fig, (ax, ax_r) = plt.subplots(1, 2, figsize=(10.5, 4.6), constrained_layout=True,
                                   gridspec_kw={"width_ratios": [1, 1.1]})
    _scene_from_above(ax, data)
    _poses(ax, circ, "#009E73", every=max(1, len(circ) // 30))
    if circ:
        draw_pose(ax, circ[0]["pose_deg"], "k", "$c_i$")
    draw_pose(ax, sc["desired"], "#CC79A7", "goal $c_d$")
    ax.set_xlim(-1.1, 1.4)
    ax.set_ylim(-1.2, 0.8)
    ax.legend(loc="lower left", fontsize=7)
    ax.set_title(rf"Fig. 21: positions while tracking the circle ($\lambda_r = "
                 rf"{sc['lambda_r']:g}$, $\lambda_a = {sc['lambda_a']:g}$, "
                 rf"$\hat r_0 = {sc['r_hat0']:g}$ m)", fontsize=8)
    ax_e = ax_r.twinx()
    ax_e.grid(False)
    for law, r in runs.items():
        tr = r["trajectory"]
        ls = "-" if law == "P" else "--"
        t = finite(tr["t"])
        circ_mask = np.array([ph == "circular_unknown" for ph in tr["phase"]])
        ax_r.plot(t[circ_mask], finite(tr["r_hat"])[circ_mask], ls=ls, color="#009E73",
                  label=rf"$\hat r$ ({law})")
        a = finite(tr["alpha_deg"])
        head = np.abs((a - sc["desired"][2] + 180.0) % 360.0 - 180.0)
        ax_e.semilogy(t, np.maximum(head, 1e-4), ls=ls, color="#D55E00",
                      label=f"heading error ({law}, final {r['orientation_error_deg']:.2g} "
                            f"deg, {r['position_error_m']:.2g} m)")
    ax_e.axhline(data["tolerances"]["heading_deg"], color="#D55E00", lw=0.6, ls=":")
    ax_r.set_xlabel("t (s)")
    ax_r.set_ylabel(r"radius estimate $\hat r$ (m)", color="#009E73")
    ax_e.set_ylabel("heading error (deg)", color="#D55E00")
    h1, l1 = ax_r.get_legend_handles_labels()
    h2, l2 = ax_e.get_legend_handles_labels()
    ax_r.legend(h1 + h2, l1 + l2, fontsize=7, loc="upper right")
    ax_r.set_title(rf"Radius estimate and heading error (time constant "
                   rf"$f_u / \lambda_a = {data['camera']['fu'] / sc['lambda_a']:.0f}$ s)",
                   fontsize=8)
    save_figure(fig, out, "fig21")

    # Fig. 22: optical-axis orientations at seven sampling times
    idx = fig22_frames(P)
    fig, axes = plt.subplots(1, 2, figsize=(10.5, 4.6), constrained_layout=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, part, name in ((axes[0], idx[:4], "(a) first four"),
                           (axes[1], idx[4:], "(b) last three")):
        _scene_from_above(ax, data)
        xd, yd, ad = sc["desired"]
        L = 2.4
        ax.plot([xd, xd + L * math.cos(math.radians(ad))],
                [yd, yd + L * math.sin(math.radians(ad))], color="#CC79A7", lw=1.6,
                label="target optical axis")
        for n, k in enumerate(part):
            f = frames[k]
            x, y, a = f["pose_deg"]
            c = colours[(n + (0 if part is idx[:4] else 4)) % len(colours)]
            ax.plot([x, x + L * math.cos(math.radians(a))], [y, y + L * math.sin(math.radians(a))],
                    color=c, lw=0.9, ls="--")
            ax.plot(x, y, "o", color=c, ms=4,
                    label=f"t = {f['t']:.1f} s ({abs((a - ad + 180) % 360 - 180):.2g} deg)")
        ax.set_xlim(-1.3, 1.3)
        ax.set_ylim(-1.1, 1.0)
        ax.legend(fontsize=7, loc="lower left")
        ax.set_title(f"Fig. 22{name[:3]} optical-axis orientation at the {name[4:]} of seven "
                     "sampling times", fontsize=8)
    save_figure(fig, out, "fig22")


def checks(data: dict) -> None:
    tol = data["tolerances"]
    sc = data["scenario"]
    # the claims are about the paper's P laws; the PI variant is reported, whatever it does
    P = next(r for r in data["runs"] if r["law"] == "P")
    check(P["success"] and P["failed_frames"] == 0,
          f"P law: the run did not measure every frame: {P['reason']}")
    vis = P["visibility"]
    check(all(vis["ok"]) and min(vis["margin_px"]) > 0,
          f"P law: an object leaves the image or the objects touch (margin "
          f"{min(vis['margin_px']):.1f} px, gap {min(vis['gap_px']):.1f} px)")
    check(P["phase_switch_s"] is not None, "P law: the translation never ended")
    fe = P["frame_errors"]
    in_translation = np.array([f["phase"] == "translation" for f in P["frame_log"]])
    err = np.abs(finite(fe["direction_error_deg"]).reshape(-1, 2))[in_translation]
    check(err.size and np.all(np.isfinite(err)) and err.max() <= tol["epipole_deg"],
          f"P law: during the translation an epipole direction from the images is off "
          f"by {np.nanmax(err):.3g} deg (> {tol['epipole_deg']} deg)")
    dms = np.abs(finite(fe["m_s_error_deg"]))
    check(np.all(np.isfinite(dms)) and dms.max() <= tol["m_s_deg"],
          f"P law: the m_s from the images is off by a heading equivalent of "
          f"{np.nanmax(dms):.3g} deg (> {tol['m_s_deg']} deg) at some frame")
    tr = P["trajectory"]
    phase = np.array(tr["phase"])
    x, y, a = finite(tr["x"]), finite(tr["y"]), finite(tr["alpha_deg"])
    tm = phase == "translation"
    x0, y0, a0 = sc["initial"]
    lateral = np.abs(-(x[tm] - x0) * math.sin(math.radians(a0))
                     + (y[tm] - y0) * math.cos(math.radians(a0)))
    check(np.max(np.abs(a[tm] - a0)) < 1e-6 and np.max(lateral) < 1e-6,
          "P law: the translation leaves the initial optical axis")
    k = int(np.argmax(phase == "circular_unknown"))
    dist = math.hypot(x[k] - sc["centre"][0], y[k] - sc["centre"][1])
    check(abs(dist - sc["radius_m"]) <= tol["switch_m"],
          f"P law: the translation ends {dist:.4g} m from the centre, not within "
          f"{tol['switch_m']} m of {sc['radius_m']} m")
    e19 = np.abs(finite(P["fig19"]["direction_error_deg"]))
    check(P["fig19"]["estimate"]["success"] and e19.max() <= tol["fig19_deg"],
          f"Fig. 19: the re-run estimate is off by {e19.max():.3g} deg")
    idx = fig22_frames(P)
    head = [abs((P["frame_log"][k]["pose_deg"][2] - sc["desired"][2] + 180) % 360 - 180)
            for k in idx]
    check(all(b < a for a, b in zip(head, head[1:], strict=False)) or data["quick"],
          f"Fig. 22: the heading errors at the seven frames do not decrease: {head}")
    if data["quick"]:
        return
    check(P["converged"] and P["position_error_m"] <= tol["position_m"]
          and P["orientation_error_deg"] <= tol["heading_deg"],
          f"P law: final error {P['position_error_m']:.3g} m, {P['orientation_error_deg']:.3g} "
          f"deg, not within {tol['position_m']} m and {tol['heading_deg']} deg: {P['reason']}")
    tr = P["trajectory"]
    dist = math.hypot(tr["x"][-1] - sc["centre"][0], tr["y"][-1] - sc["centre"][1])
    check(abs(tr["r_hat"][-1] - dist) <= tol["radius_m"],
          f"P law: the radius estimate ends at {tr['r_hat'][-1]:.4g} m, the camera "
          f"{dist:.4g} m from the centre")


if __name__ == "__main__":
    run(compute, plot, checks, __doc__)
