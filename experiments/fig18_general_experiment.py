"""Figs. 19-22: the general-motion experiment (Section 6.1.2) re-enacted with camera images.

The run is the shipped scenario ``exp_general_motion`` (football and sphere, fu = 400 px
assumed, 2.5 frames/s, 300 s, rendered images): a translation by Eq. (13) (``lambda =
30`` pixel m/s), then the unknown-radius law (``lambda_r = 50``, ``lambda_a = 10``,
``r_hat0 = 2`` m), both epipoles estimated from the four tangents of the two objects at
every frame; beside the P laws the PI variant of the ``psi`` law (integral gain of
:func:`epiopt.stability.pi_gain`; ``--quick``: P only). The per-frame estimates are
scored by :class:`epiopt.records.FrameErrors`, the objects' room in the image by
:func:`epiopt.pipeline.view_margins`. Fig. 19 re-runs the pipeline on the frame 5 s after
the switch to the circular phase (the loop keeps no contours).

Draws ``fig19.png`` (views, contours, the four tangents), ``fig20.png`` (the
translation), ``fig21.png`` (the circle, radius estimate, heading error) and
``fig22.png`` (optical axes at seven times); the numbers go to ``data.json``.

Self-checks (P law): every frame measured; both objects in the image and apart; the
translation on the initial optical axis, ending within 1 cm of the circle, its epipole
directions within 1 deg; the heading equivalent of the ``m_s`` error within 1 deg at every
frame; the Fig. 19 estimate within 0.5 deg; the Fig. 22 heading errors decreasing; full
mode: converged within 1 cm and 0.5 deg, ``r_hat`` within 2 cm of the final distance to
the centre.
"""

from __future__ import annotations

import math

import numpy as np
from _common import check, executor_from, finite, plt, run, save_figure, simulate_law

from epiopt.geometry import epipole_direction_deg
from epiopt.parallel import parallel_map
from epiopt.pipeline import view_margins
from epiopt.plotting.lines import draw_footprint, image_box, tangent_segments
from epiopt.plotting.servo import draw_circle, draw_headings, draw_pose
from epiopt.records import FrameErrors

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
    box = image_box(cam.width, 2.0 * cam.principal_point[1])
    views = {}
    for key, img, splines, rho, s in (("a", img_a, sa, est.rho_a, est.tangents["a"]),
                                      ("d", img_d, sd, est.rho_d, est.tangents["d"])):
        views[key] = {
            "image": np.round(255 * img).astype(np.uint8).tolist(),
            "splines": [sp.sample(200).tolist() for sp in splines],
            "tangents": [tangent_segments(sp, s[k], rho, cam.principal_point, box)
                         for k, sp in enumerate(splines)],
        }
    err = (epipole_direction_deg([est.rho_a, est.rho_d], cam.fu)
           - epipole_direction_deg(exact, cam.fu))
    return {"pose": list(pose_deg), "views": views, "estimate": est.to_dict(),
            "rho_exact": list(exact), "direction_error_deg": err.tolist()}


def run_law(item: dict) -> dict:
    """One run of the experiment in the image loop (picklable work item)."""
    scenario, res, out = simulate_law(SCENARIO, item)
    out["frame_errors"] = FrameErrors.from_frames(res.frames, scenario.camera.fu).to_dict()
    out["visibility"] = view_margins(scenario.scene, [f.pose for f in res.frames])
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
        dms = np.abs(finite(fe["m_s_error_deg"]))
        in_tr = np.array([f["phase"] == "translation" for f in r["frame_log"]])
        tr = r["trajectory"]
        summary[r["law"]] = {
            **{k: r[k] for k in ("position_error_m", "orientation_error_deg", "converged",
                                 "time_to_converge_s", "phase_switch_s", "failed_frames",
                                 "frames", "lambda_i")},
            "r_hat_final_m": tr["r_hat"][-1],
            "max_epipole_direction_error_deg": float(np.nanmax(err)),
            "median_epipole_direction_error_deg": float(np.nanmedian(err)),
            "max_epipole_direction_error_translation_deg": float(np.nanmax(err[in_tr]))
            if in_tr.any() else None,
            "max_m_s_error_deg": float(np.nanmax(dms)),
            "median_m_s_error_deg": float(np.nanmedian(dms)),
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
def _scene_from_above(ax, data):
    sc = data["scenario"]
    draw_circle(ax, sc["radius_m"])
    for obj in data["objects"]:
        draw_footprint(ax, obj["footprint"])
    ax.plot(*sc["centre"], "+", color="0.3")
    ax.set_aspect("equal")
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Y (m)")


def _positions(ax, data, frames, n_arrows, colour, marks, ylim, legend_loc) -> None:
    """Figs. 20, 21 from above: the scene, about ``n_arrows`` of the frames' headings, the
    marked poses ``(pose_deg, colour, label)`` and then the goal."""
    _scene_from_above(ax, data)
    draw_headings(ax, [f["pose_deg"] for f in frames[::max(1, len(frames) // n_arrows)]],
                  colour, dots=True)
    for pose, c, label in [*marks, (data["scenario"]["desired"], "#CC79A7", "goal $c_d$")]:
        draw_pose(ax, pose, c, label)
    ax.set_xlim(-1.1, 1.4)
    ax.set_ylim(*ylim)
    ax.legend(loc=legend_loc, fontsize=7)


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
    c_i = [(circ[0]["pose_deg"], "#009E73", "end of translation $c_i$")] if circ else []
    _positions(ax, data, trans, 25, "#0072B2", [(sc["initial"], "k", "start $c_a$"), *c_i],
               (-1.9, 0.8), "upper right")
    ax.set_title(rf"Fig. 20: positions during the translation ($\lambda = "
                 rf"{sc['lambda_t']:g}$ pixel m/s, {len(trans)} frames)")
    save_figure(fig, out, "fig20")

    # Fig. 21: positions on the circle, and the radius estimate / errors
    fig, (ax, ax_r) = plt.subplots(1, 2, figsize=(10.5, 4.6), constrained_layout=True,
                                   gridspec_kw={"width_ratios": [1, 1.1]})
    _positions(ax, data, circ, 30, "#009E73", [(circ[0]["pose_deg"], "k", "$c_i$")]
               if circ else [], (-1.2, 0.8), "lower left")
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
