"""New figure: epipoles estimated on real photographs against the calibration's.

Data: the Middlebury "dinoSparseRing" set (Seitz et al., CVPR 2006), read from ``--data
DIR``, else ``$EPIOPT_MIDDLEBURY``, else ``../shared/data/middlebury-dinoSparseRing``,
never copied (the figure re-reads its two views from the folder named in ``data.json``).
:mod:`epiopt.datasets` rectifies the views to upright virtual cameras (fu = 900 px) and
extracts their silhouettes; the usable views (:func:`~epiopt.datasets.usable_views`) give
the pairs ``(i, i + k)``, k = 2..5 (``--quick``: 3, 4), each estimated from its one
contour pair by every configuration of :data:`CONFIGS` (symmetric Eq. (9) and calibrated;
NLP and grid; with and without the priors "sense of rotation" and "near symmetric") and
scored by :func:`epiopt.accuracy.scored_row` (the larger camera error, a
failure counting as 90 deg). Draws ``realphotos_pair.png`` (a pair with its outer
epipolar tangents) and ``realphotos_errors.png``; the numbers, a grid-resolution sweep and
the label consistency at the true epipoles go to ``data.json``.

Self-checks: the virtual poses reproduce the true epipoles, on the horizon; views 2, 3 and
6 left out; at least ten pairs; calibrated median pair error at most 2 deg.
"""

from __future__ import annotations

import time
from dataclasses import asdict

import numpy as np
from _common import check, finite, plt, run, save_figure

from epiopt.accuracy import row_summary, scored_row
from epiopt.contours import N_CTRL_LADDER, choose_n_ctrl, fit_closed_bspline
from epiopt.datasets import (
    label_consistency,
    load_middlebury_ring,
    rectified_view,
    rotation_sign,
    true_epipoles,
    usable_views,
    virtual_geometry_error,
)
from epiopt.errors import ContourError
from epiopt.estimation import EpipoleEstimator, EstimatorOptions, Prior
from epiopt.tangents import tangent_parameters

#: This script's entry in the registry of `epiopt reproduce` (see epiopt.registry).
FIGURE = {"key": "realphotos", "paper": False, "order": 50, "figures": [
    ["realphotos", "Middlebury dinoSparseRing photographs: estimated vs true epipoles"]],
    "data": [["EPIOPT_MIDDLEBURY", "shared/data/middlebury-dinoSparseRing"]]}

#: Ring steps k of the view pairs (i, i + k).
STEPS, QUICK_STEPS = (2, 3, 4, 5), (3, 4)
#: Ladder of control-point numbers for the dinosaur's contours: the package ladder plus
#: 96 and 128 (its spines have detail at every scale, and the package rule keeps
#: asking for more: 128 caps the size of the NLP).
LADDER = tuple(N_CTRL_LADDER) + (96, 128)
#: The pair drawn in the figure (file numbers 1 and 5, as in the design notes).
FIG_PAIR = (0, 4)
#: Key claim: median pair error of the calibrated estimator, degrees.
TARGET_MEDIAN_DEG = 2.0
#: Data-side tolerances: relative agreement of the epipoles, horizon offset (pixels).
RHO_RTOL, HORIZON_TOL_PX = 1e-9, 1e-7

#: Estimator configurations: key -> (method, variant kwargs, options, prior?, ladder).
#: With one object the calibrated equations have several near-exact roots: the estimator
#: reports most pairs as ambiguous (success False). The configurations with the priors
#: (rotation sign, near-symmetric) accept an ambiguous or loosely determined estimate and
#: let the prior choose
#: (the key claim); "calibrated_verdict" is the estimator's own verdict, focal length
#: only, reported (its confident answers are the issue's trust measure).
ACCEPT = {"accept_ambiguous": True, "max_std_deg": 180.0}
CONFIGS = {
    "symmetric": ("nlp", {"symmetric": True}, ACCEPT, True, LADDER),
    "calibrated": ("nlp", {"calibrated": True}, ACCEPT, True, LADDER),
    "symmetric_no_prior": ("nlp", {"symmetric": True}, ACCEPT, False, LADDER),
    "calibrated_no_prior": ("nlp", {"calibrated": True}, ACCEPT, False, LADDER),
    "calibrated_verdict": ("nlp", {"calibrated": True}, {}, False, LADDER),
    "calibrated_16_starts": ("nlp", {"calibrated": True}, {**ACCEPT, "n_starts": 16}, True,
                             LADDER),
    "calibrated_ladder64": ("nlp", {"calibrated": True}, ACCEPT, True, tuple(N_CTRL_LADDER)),
    "symmetric_grid": ("grid", {"symmetric": True}, {}, True, LADDER),
    "calibrated_grid": ("grid", {"calibrated": True}, {}, True, LADDER),
}
#: Grid resolutions (deg) of the calibrated grid search's sensitivity study.
GRID_RESOLUTIONS, QUICK_GRID_RESOLUTIONS = (0.1, 0.25, 0.5, 1.0), (0.25, 0.5, 1.0)
#: The configurations drawn in the error figure.
PLOTTED = ("symmetric", "calibrated", "calibrated_grid")


def _solve(est, spl_a, spl_d, ds, i, j, prior) -> dict:
    """One estimate of the pair (i, j), scored against the calibration's epipoles."""
    cam, te = ds.camera, true_epipoles(ds, i, j)
    t0 = time.perf_counter()
    res = est.solve([spl_a], [spl_d], cam.principal_point, focal=cam.fu, prior=prior)
    row = scored_row(res, (te.rho_a, te.rho_d), cam.fu, time.perf_counter() - t0)
    # n_inner: pairs of inner epipolar tangencies (the dinosaur's concavities) used
    return {"i": i, "j": j, "names": [ds.views[i].name, ds.views[j].name], **row,
            "n_inner": res.n_inner}, res


def _figure_data(ds, i, j, splines, results) -> dict:
    """Spline samples and tangents of one pair (the images are re-read by ``plot``)."""
    cam = ds.camera
    te = true_epipoles(ds, i, j)
    fig = {"i": i, "j": j, "principal_point": list(cam.principal_point),
           "size": [cam.width, cam.height], "focal": cam.fu, "contours": [],
           "true": {"rho": [te.rho_a, te.rho_d]}, "estimates": {}}
    for k in (i, j):
        fig["contours"].append(splines[k].sample(600).tolist())

    def tangents(rho_a, rho_d):
        pts = []
        for k, rho in ((i, rho_a), (j, rho_d)):
            try:
                pts.append(tangent_parameters(splines[k], rho, cam.principal_point)
                           .outer_points.tolist())
            except ContourError:
                pts.append(None)
        return pts

    fig["true"]["tangent_points"] = tangents(te.rho_a, te.rho_d)  # "true" of STYLES
    for key, res in results.items():
        if res.success:
            fig["estimates"][key] = {"rho": [res.rho_a, res.rho_d],
                                     "tangent_points": tangents(res.rho_a, res.rho_d)}
    return fig


def compute(args) -> dict:
    ds = load_middlebury_ring(args.data)
    cam = ds.camera
    views, contours = usable_views(ds)
    usable = sorted(contours)
    steps = QUICK_STEPS if args.quick else STEPS
    pairs = [(i, i + k) for k in steps for i in usable if i + k in contours]
    theta_sign = rotation_sign(ds, pairs)
    prior = Prior(theta_sign=theta_sign, near_symmetric=True)

    splines, fits = {}, {}
    for ladder in sorted({cfg[4] for cfg in CONFIGS.values()}):
        for k in usable:
            n, info = choose_n_ctrl(contours[k].points, ladder=ladder)
            sp = fit_closed_bspline(contours[k].points, n_ctrl=n)
            splines[(ladder, k)] = sp
            fits.setdefault(f"ladder_max_{max(ladder)}", {})[ds.views[k].name] = {
                "n_ctrl": n, "rms_px": sp.rms_residual, "noise_px": info["noise"]}

    estimators, configs, fig_results = {}, {}, {}
    for key, (method, kw, opts, use_prior, ladder) in CONFIGS.items():
        sig = (method, tuple(sorted(kw)), tuple(sorted(opts.items())))
        if sig not in estimators:
            estimators[sig] = EpipoleEstimator(1, method=method,
                                               options=EstimatorOptions(**opts), **kw)
        rows = []
        for i, j in pairs:
            row, res = _solve(estimators[sig], splines[(ladder, i)], splines[(ladder, j)],
                              ds, i, j, prior if use_prior else None)
            rows.append(row)
            if (i, j) == FIG_PAIR and key in PLOTTED:
                fig_results[key] = res
        configs[key] = {"method": method, "variant": kw, "options": opts,
                        "prior": prior.to_dict() if use_prior else None,
                        "ladder": list(ladder), "pairs": rows, "summary": row_summary(rows)}

    # Sensitivity of the exhaustive search to its grid (same data, same prior).
    sweep = []
    for res_deg in QUICK_GRID_RESOLUTIONS if args.quick else GRID_RESOLUTIONS:
        est = EpipoleEstimator(1, method="grid", calibrated=True,
                               options=EstimatorOptions(grid_resolution=res_deg))
        rows = [_solve(est, splines[(LADDER, i)], splines[(LADDER, j)], ds, i, j, prior)[0]
                for i, j in pairs]
        sweep.append({"resolution_deg": res_deg, **row_summary(rows)})

    labels = [{"i": i, "j": j, **label_consistency(ds, i, j, splines[(LADDER, i)],
                                                    splines[(LADDER, j)])} for i, j in pairs]
    figure = None
    if FIG_PAIR[0] in contours and FIG_PAIR[1] in contours:
        figure = _figure_data(ds, *FIG_PAIR, {k: splines[(LADDER, k)] for k in usable},
                              fig_results)
    return {
        "data": str(ds.path), "camera": asdict(cam),
        "ring": {"radius_m": ds.ring.radius, "plane_residual_m": ds.ring.plane_residual,
                 "circle_residual_m": ds.ring.circle_residual},
        "poses": [p.as_array() for p in ds.poses],
        "data_side": virtual_geometry_error(ds), "views": views, "fits": fits,
        "steps": list(steps), "pairs": pairs, "theta_sign": theta_sign,
        "error_measure": "angle between estimated and true baseline lines in the "
                         "horizontal plane, per camera, mod 180 deg; pair error = max of "
                         "the two cameras; a failed solve counts as 90 deg",
        "configs": configs, "grid_resolution_sweep": sweep, "label_check": labels,
        "label_check_summary": {
            "median_abs_kappa_minus_1_pct": float(np.median(
                [abs(r["kappa_true"] - 1.0) * 100 for r in labels])),
            "median_abs_ratio_error_pct": float(np.median(
                np.abs([r["ratio_error_pct"] for r in labels]))),
        },
        "figure": figure,
    }


STYLES = {"true": ("#009E73", "-", "true"),
          "calibrated": ("#D55E00", "--", "calibrated NLP"),
          "symmetric": ("#0072B2", ":", "symmetric NLP (p = 1)"),
          "calibrated_grid": ("#CC79A7", "-.", "calibrated grid")}


def _draw_view(ax, fig_data, col, img):
    from epiopt.plotting.lines import image_box, tangent_segment

    pp = np.array(fig_data["principal_point"])
    w, h = fig_data["size"]
    ax.imshow(img, cmap="gray", vmin=0, vmax=1, extent=(-0.5, w - 0.5, h - 0.5, -0.5))
    c = np.array(fig_data["contours"][col])
    ax.plot(*np.vstack([c, c[:1]]).T, color="#E69F00", lw=0.8, label="B-spline contour")
    ax.axhline(pp[1], color="#56B4E9", lw=0.8, ls="-.", label="horizon v = v0")
    for key, ent in [("true", fig_data["true"]), *fig_data["estimates"].items()]:
        color, ls, label = STYLES[key]
        rho, tp = ent["rho"][col], ent["tangent_points"][col]
        if tp is None:
            continue
        # the epipole is far outside the image: the tangent lines across it
        for p in np.array(tp):
            seg = tangent_segment(rho, p, pp, image_box(w, h))
            if seg is not None:
                ax.plot(seg[:, 0], seg[:, 1], color=color, ls=ls, lw=1.0)
            ax.plot(*p, "o", color=color, ms=3)
        ax.plot([], [], color=color, ls=ls, label=f"{label}: de = {1 / rho:.0f} px")
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    k = fig_data["i" if col == 0 else "j"]
    ax.set_title(f"view {k + 1} ({'actual' if col == 0 else 'desired'})")
    ax.set_xlabel("u (px)", fontsize=7, labelpad=1)
    ax.set_ylabel("v (px)" if col == 0 else "", fontsize=7, labelpad=1)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), fontsize=6, frameon=False)
    ax.grid(False)


def plot(data: dict, out) -> None:
    fig_data = data.get("figure")
    if fig_data is not None:
        # The photographs are not copied into the output: the two rectified views are
        # made again from the data folder recorded in data.json (same virtual camera).
        ds = load_middlebury_ring(data["data"], focal=fig_data["focal"])
        check(list(ds.camera.principal_point) == fig_data["principal_point"],
              "the data folder's virtual camera differs from the saved one")
        fig, axes = plt.subplots(1, 2, figsize=(6.4, 8.0))
        for col, ax in enumerate(axes):
            img = rectified_view(ds, fig_data["i" if col == 0 else "j"])
            _draw_view(ax, fig_data, col, img)
        fig.suptitle("dinoSparseRing rectified to upright cameras: outer epipolar tangents\n"
                     "(epipoles far outside the images, on the horizon)")
        save_figure(fig, out, "realphotos_pair")
    fig, ax = plt.subplots(figsize=(8.0, 3.6))
    pairs = data["configs"]["calibrated"]["pairs"]
    x = np.arange(len(pairs))
    width = 0.8 / len(PLOTTED)
    for n, key in enumerate(PLOTTED):
        rows = data["configs"][key]["pairs"]
        err = finite([r["err_deg"] for r in rows])
        err = np.where(np.isnan(err), 90.0, err)
        amb = np.array([r["ambiguous"] for r in rows])
        fail = np.array([not r["success"] for r in rows])
        xs = x + (n - (len(PLOTTED) - 1) / 2) * width
        s = data["configs"][key]["summary"]
        ax.bar(xs, err, width=width, color=STYLES[key][0],
               label=f"{STYLES[key][2]}: median {s['median_deg']:.2f} deg")
        ax.plot(xs[amb], err[amb] * 1.3, "kv", ms=3, label="flagged ambiguous" if n == 0
                else None)
        ax.plot(xs[fail], err[fail], "rx", ms=5, label="failed (counted 90 deg)" if n == 0
                else None)
    ax.axhline(TARGET_MEDIAN_DEG, color="k", lw=0.8, ls="--", label="2 deg target")
    ax.set_yscale("log")
    ax.set_ylim(0.01, 200)
    ax.set_xticks(x, [f"{r['i'] + 1}-{r['j'] + 1}" for r in pairs], rotation=90, fontsize=6)
    ax.set_xlabel("view pair (file numbers)")
    ax.set_ylabel("baseline direction error (deg)")
    ax.set_title("dinoSparseRing: epipole estimates from one contour pair vs calibration")
    ax.legend(fontsize=6, ncol=3, loc="upper left")
    save_figure(fig, out, "realphotos_errors")


def checks(data: dict) -> None:
    ds = data["data_side"]
    check(ds["max_rel_rho_deviation"] <= RHO_RTOL,
          f"virtual poses miss the true epipoles by {ds['max_rel_rho_deviation']:.2g} "
          f"(relative) > {RHO_RTOL:g}")
    check(ds["max_horizon_offset_px"] <= HORIZON_TOL_PX,
          f"a true epipole is {ds['max_horizon_offset_px']:.2g} px off the horizon")
    excluded = [v["index"] + 1 for v in data["views"] if not v["usable"]]
    check(excluded == [2, 3, 6], f"expected views 2, 3 and 6 to be left out, got {excluded}")
    s = data["configs"]["calibrated"]["summary"]
    check(s["n_pairs"] >= 10, f"only {s['n_pairs']} view pairs (at least 10 needed)")
    check(s["median_deg"] <= TARGET_MEDIAN_DEG,
          f"median pair error of the calibrated estimator {s['median_deg']:.2f} deg > "
          f"{TARGET_MEDIAN_DEG} deg over {s['n_pairs']} pairs ({s['n_failed']} failed, "
          f"{s['n_ambiguous']} ambiguous)")


def options(parser) -> None:
    parser.add_argument("--data", metavar="DIR", help="the dinoSparseRing folder (default: "
                        "$EPIOPT_MIDDLEBURY, else ../shared/data/middlebury-dinoSparseRing)")


if __name__ == "__main__":
    run(compute, plot, checks, __doc__, options=options)
