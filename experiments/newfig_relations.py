"""New figure: where relations (12) and (17) hold, as printed and in epiopt's convention.

The maps of :func:`epiopt.stability.relation_maps` over the relative configuration
``(theta, p)`` (``K = I``): Eq. (12) ``m_a r_tilde <= 0`` and Eq. (17) ``m_s (phi_a -
phi_d) >= 0`` as printed, and the convention-independent forms ``sign(m_s) m_a r_tilde
>= 0`` and ``m_s (phi_a - phi_d) <= 0``. Two independent references: explicit pose
pairs through ``epiopt.geometry`` on a sub-grid (:func:`row`), and the closed forms
``m_a = (p - 1/p) / sin(theta)``, ``m_s = (p + 1/p - 2 cos(theta)) / sin(theta)``.
Draws ``relations.png``; the numbers go to ``data.json``.

Self-checks: the sub-grid poses have the intended ``(theta, p)`` and the maps' measures;
the measures match the closed forms; ``m_a = 0`` exactly on ``p = 1``; the printed (12)
holds exactly where ``theta < 0``; the printed (17) fails everywhere; both corrected
forms hold everywhere.
"""

from __future__ import annotations

import math

import numpy as np
from _common import check, finite, plt, run, save_figure, sweep
from matplotlib.colors import ListedColormap

from epiopt.geometry import (
    Camera,
    circular_pose,
    inverse_displacements,
    relative_configuration,
    symmetry_measures,
)
from epiopt.stability import relation_maps

#: This script's entry in the registry of `epiopt reproduce` (see epiopt.registry).
FIGURE = {"key": "relations", "paper": False, "order": 10, "figures": [
    ["relations", "maps over (theta, p) of where relations (12) and (17) hold, as printed and "
                  "in epiopt's convention"]]}

#: K = I, as in the paper's Section 3 (m_a and m_s then in units of 1/focal length).
CAMERA = Camera(fu=1.0, fv=1.0, u0=0.0, v0=0.0, width=2, height=2)
P_MAX = 5.0


def grid(quick: bool) -> tuple[np.ndarray, np.ndarray]:
    """theta (rad, cell midpoints in (-pi, pi), never 0) and p (log-spaced, 1 exactly)."""
    n_theta, n_p = (72, 41) if quick else (240, 161)
    theta = -math.pi + (np.arange(n_theta) + 0.5) * (2 * math.pi / n_theta)
    p = 10.0 ** np.linspace(-math.log10(P_MAX), math.log10(P_MAX), n_p)
    p[n_p // 2] = 1.0
    return theta, p


def row(args: tuple[float, list[float]]) -> dict:
    """Measures and configuration for one theta and every p (picklable work item).

    The reference computation: explicit pose pairs through the numeric path of
    ``epiopt.geometry``.
    """
    theta, ps = args
    out = {k: [] for k in ("m_a", "m_s", "theta_rc", "p_rc")}
    desired = circular_pose(0.0, 1.0)  # phi_d = 0, r_des = 1
    for p in ps:
        actual = circular_pose(-theta, p)  # phi_a = phi_d - theta, r_act = p
        rc = relative_configuration(actual, desired)
        m_a, m_s = symmetry_measures(*inverse_displacements(CAMERA, actual, desired))
        out["m_a"].append(m_a)
        out["m_s"].append(m_s)
        out["theta_rc"].append(rc["theta"])
        out["p_rc"].append(rc["p"])
    return out


def compute(args) -> dict:
    theta, p = grid(args.quick)
    maps = relation_maps(theta, p, fu=CAMERA.fu).to_dict()  # arrays (n_p, n_theta)
    # Reference on a sub-grid (every 4th theta, every 4th p, and p = 1).
    sub_t = theta[::4]
    sub_i = sorted(set(range(0, p.size, 4)) | {p.size // 2})
    rows = sweep(args, row, [(float(t), p[sub_i].tolist()) for t in sub_t], "relations")
    reference = {k: np.array([r[k] for r in rows]).T for k in rows[0]}  # (n_sub_p, n_t)
    return {"camera": {"fu": CAMERA.fu, "u0": CAMERA.u0}, "maps": maps,
            "reference": {"theta_index": list(range(0, theta.size, 4)),
                          "p_index": sub_i, **reference}}


def plot(data: dict, out) -> None:
    maps = data["maps"]
    theta = np.degrees(finite(maps["theta"]))
    p = finite(maps["p"])
    rel = {k: np.array(v, dtype=bool) for k, v in maps["holds"].items()}
    cmap = ListedColormap(["#D55E00", "#009E73"])  # fails, holds
    fig, axes = plt.subplots(2, 3, figsize=(11, 6.2), sharex=True, sharey=True,
                             constrained_layout=True)
    panels = [
        ("eq12_printed", r"(12) as printed: $m_a\,\tilde r \leq 0$"),
        ("eq12_corrected", r"(12) in epiopt: $\mathrm{sign}(m_s)\,m_a\,\tilde r \geq 0$"),
        ("eq17_printed", r"(17) as printed: $m_s(\varphi_a-\varphi_d) \geq 0$"),
        ("eq17_corrected", r"(17) in epiopt: $m_s(\varphi_a-\varphi_d) \leq 0$"),
    ]
    for ax, (key, title) in zip(axes[:, :2].ravel(), panels, strict=True):
        ax.pcolormesh(theta, p, rel[key].astype(float), cmap=cmap, vmin=0, vmax=1,
                      shading="nearest", rasterized=True)
        share = 100.0 * rel[key].mean()
        where = ("everywhere on the grid" if maps["neighbourhood"][key]["whole_grid"]
                 else f"on {share:.0f}% of the grid")
        ax.set_title(f"{title}\nholds {where}")
    for ax, key, label in ((axes[0, 2], "m_a", r"$m_a$ (1/focal)"),
                           (axes[1, 2], "m_s", r"$m_s$ (1/focal)")):
        values = np.array(maps[key], dtype=float)
        lim = 5.0
        im = ax.pcolormesh(theta, p, np.clip(values, -lim, lim), cmap="RdBu_r",
                           vmin=-lim, vmax=lim, shading="nearest", rasterized=True)
        fig.colorbar(im, ax=ax, label=label + f", clipped to $\\pm${lim:g}")
        ax.set_title(f"{label} from the exact epipoles")
    for ax in axes.ravel():
        ax.set_yscale("log")
        ax.set_yticks([0.2, 0.5, 1.0, 2.0, 5.0], ["0.2", "0.5", "1", "2", "5"])
        ax.minorticks_off()
        ax.set_xticks([-180, -90, 0, 90, 180])
        ax.axhline(1.0, color="k", lw=0.5, ls=":")
        ax.axvline(0.0, color="k", lw=0.5, ls=":")
        ax.grid(False)
    for ax in axes[1]:
        ax.set_xlabel(r"$\theta = \varphi_d - \varphi_a$ (deg)")
    for ax in axes[:, 0]:
        ax.set_ylabel(r"$p = r_{act} / r_{des}$")
    handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in ("#009E73", "#D55E00")]
    fig.legend(handles, ["holds", "fails"], loc="outside lower center", ncol=2)
    fig.suptitle("Relations (12) and (17) over the relative configuration (K = I)")
    save_figure(fig, out, "relations")


def checks(data: dict) -> None:
    maps = data["maps"]
    theta = finite(maps["theta"])[None, :]
    p = finite(maps["p"])[:, None]
    m_a = np.array(maps["m_a"], dtype=float)
    m_s = np.array(maps["m_s"], dtype=float)
    ref = data["reference"]
    ti, pi = ref["theta_index"], ref["p_index"]
    check(np.allclose(np.array(ref["theta_rc"]), theta[:, ti] + 0 * p[pi], atol=1e-12)
          and np.allclose(np.array(ref["p_rc"]), p[pi] + 0 * theta[:, ti], rtol=1e-12),
          "the reference poses do not have the intended relative configuration")
    for key in ("m_a", "m_s"):
        mine = np.array(maps[key], dtype=float)[np.ix_(pi, ti)]
        theirs = np.array(ref[key], dtype=float)
        dev = np.max(np.abs(mine - theirs) / (1.0 + np.abs(theirs)))
        check(dev < 1e-9, f"{key} of the maps differs from the numeric geometry ({dev:.2g})")
    # Closed forms from Eq. (5)-(8) in epiopt's reading (geometry-notes section 2).
    ma_ref = (p - 1.0 / p) / np.sin(theta)
    ms_ref = (p + 1.0 / p - 2.0 * np.cos(theta)) / np.sin(theta)
    scale = np.abs(ma_ref) + np.abs(ms_ref)
    err = max(np.max(np.abs(m_a - ma_ref) / scale), np.max(np.abs(m_s - ms_ref) / scale))
    check(err < 1e-9, f"m_a, m_s differ from their closed forms (relative {err:.2g})")
    zero_ma = np.abs(m_a) <= 1e-9 * scale
    check(np.array_equal(zero_ma, np.broadcast_to(p == 1.0, m_a.shape)),
          "m_a = 0 <=> r_tilde = 0 (p = 1) fails somewhere")
    rel = {k: np.array(v, dtype=bool) for k, v in maps["holds"].items()}
    # Printed (12) holds where sin(theta) < 0, and on p = 1 where m_a r_tilde = 0 up
    # to rounding: compare off the p = 1 row, where the product is not a rounding.
    off = np.broadcast_to(p != 1.0, m_a.shape)
    expected = np.broadcast_to(np.sin(theta) < 0, m_a.shape)
    check(np.array_equal(rel["eq12_printed"][off], expected[off]),
          "printed (12) does not hold exactly on theta < 0")
    check(not rel["eq17_printed"].any(),
          "printed (17) holds somewhere: the sign convention differs from the derivation")
    check(rel["eq12_corrected"][off].all() and rel["eq17_corrected"].all(),
          "a corrected relation fails somewhere on the grid")

if __name__ == "__main__":
    run(compute, plot, checks, __doc__)
