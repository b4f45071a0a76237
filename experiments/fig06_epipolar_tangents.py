"""Figs. 6 and 7: epipolar tangents in both views, for the exact and a wrong epipole.

Fig. 6 (Section 4.1, symmetric case ``p = 1``): tangents through the guess ``w`` in the
actual view, and in the desired view the lines of opposite slope through ``-w``, tangent
to the contour only for the exact guess. Fig. 7 (Section 4.2, ``p = 1.5``): three of the
upper and lower tangents from the guesses ``w'``, ``w`` and the fourth from the tan-ratio
constraint Eq. (10). All exact, no image: the conics of the default scene's first object
(:func:`epiopt.tangents.conic_tangents`), the exact epipoles of
:func:`epiopt.geometry.inverse_displacements`; a line through ``e = (1, 0, rho)`` is
labelled by its intercept ``eta`` with the vertical through the principal point, so Eq.
(10) is ``eta_u' / eta_l' = eta_u / eta_l``. A line's tangency mismatch is its signed
distance to the conic (support function, :func:`line_gap`), independent of the tangent
construction.

Draws ``fig06.png`` and ``fig07.png`` (wrong guess above, exact below); the numbers go to
``data.json``.

Self-checks: ``rho_d = -rho_a`` for the symmetric pair (Eq. (4)); every tangent drawn from
an epipole is tangent in its own view; with the exact epipoles the transferred lines
(Fig. 6) and the Eq. (10) lines (Fig. 7) are tangent (< 1e-6 px), with the wrong guesses
the worst misses by more than 0.1 px.
"""

from __future__ import annotations

import math
from dataclasses import asdict

import numpy as np
from _common import check, finite, plt, run, save_figure

from epiopt.geometry import circular_pose, inverse_displacements, relative_configuration
from epiopt.scene import default_scene
from epiopt.tangents import conic_tangents

#: This script's entry in the registry of `epiopt reproduce` (see epiopt.registry).
FIGURE = {"key": "fig06", "paper": True, "order": 6, "figures": [
    ["fig06", "symmetric case: epipolar tangents in both views for the exact and a wrong "
              "epipole"],
    ["fig07", "general case: upper and lower epipolar tangents for the exact and a wrong "
              "epipole pair"]]}

THETA_DEG = 60.0  # phi_d - phi_a (as in the paper's experiments)
P_GENERAL = 1.5  # r_act / r_des of Fig. 7 (p = 2 would put e_d at infinity)
#: Wrong guesses as multiples of the exact displacements de = 1 / rho.
WRONG_SYMMETRIC = 0.6  # w -> 0.6 w (and -w -> -0.6 w)
WRONG_GENERAL = (0.4, 2.5)  # (w' -> 0.4 w', w -> 2.5 w)
OBJECT = 0  # the object whose contours are used
EXACT_TOL_PX, WRONG_MIN_PX = 1e-6, 0.1


def line_pixels(rho: float, eta: float, pp) -> list[float]:
    """The line through ``e = (1, 0, rho)`` with label ``eta``, pixel coordinates.

    Centred: ``l = (-rho eta, -1, eta)``, the line through ``e`` and the centred point
    ``(0, eta)`` (:func:`epiopt.plotting.lines.epipolar_line`); shifted by the principal
    point, not normalised.
    """
    from epiopt.plotting.lines import epipolar_line

    return epipolar_line(rho, (0.0, eta), pp, centred=True, normalise=False).tolist()


def line_gap(line, conic_matrix) -> float:
    """Signed distance (pixels) from an ellipse to a line: 0 tangent, < 0 cutting it.

    For ``f(x) = (x - x0)^T A (x - x0) - 1`` the support of the ellipse along the unit
    normal ``n`` is ``sqrt(n^T A^-1 n)``.
    """
    C = np.asarray(conic_matrix, dtype=float)
    A = C[:2, :2]
    x0 = -np.linalg.solve(A, C[:2, 2])
    k = x0 @ A @ x0 - C[2, 2]
    A = A / k
    a, b, c = line
    norm = math.hypot(a, b)
    n = np.array([a, b]) / norm
    return float(abs(n @ x0 + c / norm) - math.sqrt(n @ np.linalg.solve(A, n)))


def view_data(camera, conics, rho: float, kind: str) -> dict:
    """Tangents from one epipole guess to the chosen object's contour in one view."""
    pp = camera.principal_point
    t = conic_tangents(conics[OBJECT].matrix, rho, pp)
    return {"rho": rho, "kind": kind,
            "labels": t.labels.tolist(), "points": t.points.tolist(),
            "lines": [line_pixels(rho, eta, pp) for eta in t.labels],
            "gaps": [line_gap(line_pixels(rho, eta, pp), conics[OBJECT].matrix)
                     for eta in t.labels]}


def case(scene, p: float, n: int, rows) -> dict:
    """The two views of one case and its rows ``rows(camera, conics_a, conics_d, rho)``.

    Desired camera at ``phi_d = 0`` on the unit circle, actual one at ``phi_a = phi_d -
    theta`` at distance ``p``, both looking at the origin; ``rho`` the exact epipoles.
    """
    desired = circular_pose(0.0, 1.0)
    actual = circular_pose(-math.radians(THETA_DEG), p)
    conics_a, conics_d = scene.check_visible(actual), scene.check_visible(desired)
    rho = inverse_displacements(scene.camera, actual, desired)
    rc = relative_configuration(actual, desired)
    return {"actual_pose": actual.as_array(), "desired_pose": desired.as_array(),
            "configuration": {"theta_deg": math.degrees(rc["theta"]), "p": rc["p"]},
            "rho_exact": list(rho),
            "contours_actual": [c.sample(n).tolist() for c in conics_a],
            "contours_desired": [c.sample(n).tolist() for c in conics_d],
            "rows": rows(scene.camera, conics_a, conics_d, rho)}


def symmetric_rows(cam, conics_a, conics_d, rho) -> dict:
    """Fig. 6: p = 1; the line of the same label through -w in the desired view."""
    rows = {}
    for name, factor in (("wrong", WRONG_SYMMETRIC), ("exact", 1.0)):
        rho_g = rho[0] / factor  # de -> factor * de
        va = view_data(cam, conics_a, rho_g, "tangents from w")
        vd = view_data(cam, conics_d, -rho_g, "true tangents from -w")
        # Remark 1: opposite slope through -w, i.e. the same label eta in the other view
        transferred = [line_pixels(-rho_g, eta, cam.principal_point) for eta in va["labels"]]
        rows[name] = {"factor": factor, "actual": va, "desired": vd,
                      "transferred": transferred,
                      "transferred_gaps": [line_gap(ln, conics_d[OBJECT].matrix)
                                           for ln in transferred]}
    return rows


def general_rows(cam, conics_a, conics_d, rho) -> dict:
    """Fig. 7: p != 1; the fourth tangent from Eq. (10), each of the four in turn."""
    rows = {}
    for name, (fa, fd) in (("wrong", WRONG_GENERAL), ("exact", (1.0, 1.0))):
        va = view_data(cam, conics_a, rho[0] / fa, "tangents from w'")
        vd = view_data(cam, conics_d, rho[1] / fd, "tangents from w")
        (ua, la), (ud, ld) = va["labels"], vd["labels"]
        # Eq. (10) in label form: eta_u' / eta_l' = eta_u / eta_l. Predict each of the
        # four from the other three (the four terms of the cost (11)).
        predicted = {
            "desired_lower": ("desired", ud * la / ua),
            "desired_upper": ("desired", ld * ua / la),
            "actual_lower": ("actual", ua * ld / ud),
            "actual_upper": ("actual", la * ud / ld),
        }
        fourth = {}
        for key, (view, eta) in predicted.items():
            rho_v, conics = (va["rho"], conics_a) if view == "actual" else (vd["rho"], conics_d)
            line = line_pixels(rho_v, eta, cam.principal_point)
            fourth[key] = {"view": view, "label": eta, "line": line,
                           "gap": line_gap(line, conics[OBJECT].matrix)}
        rows[name] = {"factors": [fa, fd], "actual": va, "desired": vd, "fourth": fourth,
                      "cost_11": sum(abs(f["gap"]) for f in fourth.values())}
    return rows


def compute(args) -> dict:
    scene = default_scene()
    cam = scene.camera
    n = 120 if args.quick else 400
    return {"camera": asdict(cam),
            "scene": scene.name, "object": OBJECT,
            "fig06": case(scene, 1.0, n, symmetric_rows),
            "fig07": case(scene, P_GENERAL, n, general_rows)}


# ---------------------------------------------------------------------- drawing


def _draw_line(ax, line, cam, **kw):
    from epiopt.plotting.lines import clip_line, image_box

    seg = clip_line(line, image_box(cam["width"], cam["height"]))
    if seg is not None:  # a line that misses the image is not drawn (its label still is)
        ax.plot(seg[:, 0], seg[:, 1], **kw)
    elif kw.get("label"):
        ax.plot([], [], **kw)


def _frame(ax, cam, contours_, title):
    w, h = cam["width"], cam["height"]
    ax.add_patch(plt.Rectangle((-0.5, -0.5), w, h, fill=False, color="0.3", lw=0.8))
    for i, pts in enumerate(contours_):
        pts = np.array(pts + pts[:1])
        ax.plot(pts[:, 0], pts[:, 1], color="k" if i == OBJECT else "0.7",
                lw=1.4 if i == OBJECT else 0.8)
    ax.axhline(cam["v0"], color="0.6", lw=0.6, ls=":")
    ax.plot(cam["u0"], cam["v0"], "+", color="0.5")
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)  # v down
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=8)
    ax.set(xlabel="u (px)", ylabel="v (px)")
    ax.grid(False)


def _epipole_note(ax, rho, name):
    de = 1.0 / rho if rho != 0 else math.inf
    ax.text(0.02, 0.03, f"{name}: u - u0 = {de:.0f} px", transform=ax.transAxes,
            fontsize=7, color="0.25")


def _panels(d, cam, title_a, title_d, names):
    """The 2x2 figure of one case: (wrong, exact) rows of (actual, desired) views.

    Draws the frames, the tangents from the guess in the actual view and the epipole
    notes (``names`` of the two guesses); returns the figure and, per row, the row's
    data and its two axes.
    """
    fig, axes = plt.subplots(2, 2, figsize=(8.6, 6.6), constrained_layout=True)
    rows = []
    for row, name in enumerate(("wrong", "exact")):
        r = d["rows"][name]
        ax_a, ax_d = axes[row]
        _frame(ax_a, cam, d["contours_actual"], f"({'ac'[row]}) " + title_a.format(name))
        _frame(ax_d, cam, d["contours_desired"], f"({'bd'[row]}) " + title_d)
        for line in r["actual"]["lines"]:
            _draw_line(ax_a, line, cam, color="#0072B2", lw=1.2)
        _epipole_note(ax_a, r["actual"]["rho"], names[0])
        _epipole_note(ax_d, r["desired"]["rho"], names[1])
        rows.append((r, ax_a, ax_d))
    return fig, rows


def plot_fig06(data, cam, out):
    d = data["fig06"]
    fig, rows = _panels(d, cam, "actual view, {} guess: tangents through w",
                        "desired view: opposite slopes through -w", ("w", "-w"))
    for r, _, ax_d in rows:
        for which, line, gap in zip(("upper", "lower"), r["transferred"],
                                    r["transferred_gaps"], strict=True):
            _draw_line(ax_d, line, cam, color="#D55E00", lw=1.2, ls="--",
                       label=f"{which}: mismatch {gap:+.2f} px")
        for line in r["desired"]["lines"]:
            _draw_line(ax_d, line, cam, color="0.6", lw=0.6)
        ax_d.legend(loc="upper right", fontsize=7)
    c = d["configuration"]
    fig.suptitle(f"Fig. 6: symmetric case (theta = {c['theta_deg']:.0f} deg, p = "
                 f"{c['p']:.2g}); wrong guess w = {WRONG_SYMMETRIC:g} x exact (upper), "
                 "exact (lower); grey: true tangents", fontsize=9)
    save_figure(fig, out, "fig06")


def plot_fig07(data, cam, out):
    d = data["fig07"]
    fig, rows = _panels(d, cam, "actual view, {} guess w': upper and lower tangents",
                        "desired view: upper tangent from w, lower from Eq. (10)", ("w'", "w"))
    for r, _, ax_d in rows:
        _draw_line(ax_d, r["desired"]["lines"][0], cam, color="#0072B2", lw=1.2)
        _draw_line(ax_d, r["desired"]["lines"][1], cam, color="0.6", lw=0.6)
        f = r["fourth"]["desired_lower"]
        _draw_line(ax_d, f["line"], cam, color="#D55E00", lw=1.2, ls="--",
                   label=f"from Eq. (10): mismatch {f['gap']:+.2f} px")
        ax_d.legend(loc="upper right", fontsize=7, title=f"cost (11): {r['cost_11']:.3g} px",
                    title_fontsize=7)
    c = d["configuration"]
    fa, fd = WRONG_GENERAL
    fig.suptitle(f"Fig. 7: asymmetric case (theta = {c['theta_deg']:.0f} deg, p = "
                 f"{c['p']:.2g}); wrong guess (w', w) = ({fa:g}, {fd:g}) x exact (upper), "
                 "exact (lower)")
    save_figure(fig, out, "fig07")


def plot(data: dict, out) -> None:
    plot_fig06(data, data["camera"], out)
    plot_fig07(data, data["camera"], out)


def checks(data: dict) -> None:
    s = data["fig06"]
    rho_a, rho_d = s["rho_exact"]
    check(abs(rho_a + rho_d) <= 1e-12 * abs(rho_a),
          f"symmetric pair: rho_d = {rho_d:.6g} is not -rho_a = {-rho_a:.6g} (Eq. (4))")
    check(abs(s["configuration"]["p"] - 1.0) < 1e-12, "Fig. 6 poses are not symmetric")
    check(abs(data["fig07"]["configuration"]["p"] - P_GENERAL) < 1e-12,
          "Fig. 7 poses do not have the intended p")
    for fig in ("fig06", "fig07"):
        for name, r in data[fig]["rows"].items():
            gaps = finite(r["actual"]["gaps"] + r["desired"]["gaps"])
            check(np.all(np.abs(gaps) < EXACT_TOL_PX),
                  f"{fig}, {name} guess: a tangent drawn from an epipole is not tangent "
                  f"(max {np.max(np.abs(gaps)):.3g} px)")
    exact = finite(s["rows"]["exact"]["transferred_gaps"])
    wrong = finite(s["rows"]["wrong"]["transferred_gaps"])
    check(np.all(np.abs(exact) < EXACT_TOL_PX),
          f"Fig. 6: with the exact epipole the transferred lines miss by {exact} px")
    check(np.max(np.abs(wrong)) > WRONG_MIN_PX,
          f"Fig. 6: with the wrong guess the transferred lines are still tangent ({wrong} px)")
    g = data["fig07"]["rows"]
    exact = finite([f["gap"] for f in g["exact"]["fourth"].values()])
    wrong = finite([f["gap"] for f in g["wrong"]["fourth"].values()])
    check(np.all(np.abs(exact) < EXACT_TOL_PX),
          f"Fig. 7: with the exact epipoles the Eq. (10) lines miss by {exact} px")
    check(np.max(np.abs(wrong)) > WRONG_MIN_PX,
          f"Fig. 7: with the wrong guesses the Eq. (10) lines are still tangent ({wrong} px)")


if __name__ == "__main__":
    run(compute, plot, checks, __doc__)
