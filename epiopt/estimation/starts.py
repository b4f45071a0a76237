"""Starts of the IPOPT solves: the distinct promising minima of a coarse grid.

:func:`grid_starts` evaluates the label objective (:func:`epiopt.estimation.labels.
label_objective`) on a coarse periodic grid of epipole angles (the charts of
:mod:`epiopt.estimation.charts`), screens out epipoles inside a contour, and returns
the best distinct candidates as :class:`GridStart` records: the local minima of the
grid and of its row and column profiles, and the sub-cell crossings of pairs of label
equations (which find narrow minima on the floors of long valleys of the objective).
Everything here is vectorised numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from .charts import angle_distance_deg, angle_grid, canonical_t, stretch_t
from .labels import TangentTable, label_objective, tangent_table

__all__ = ["GridStart", "grid_starts"]


@dataclass
class GridStart:
    """A start: epipole angles (chart of scale ``L``), ``kappa'`` and polygon tangents."""

    t_a: float
    t_d: float
    kappa: float
    objective: float
    idx_a: np.ndarray  # (K, 2) vertex indices, paired order
    idx_d: np.ndarray
    sign: int = 1      # sign of kappa' assumed by the pairing


def _profile_minima(big: np.ndarray, axis: int) -> np.ndarray:
    """Cells that are local minima of the profile ``min over the other axis``.

    A narrow pit on the floor of a long valley of ``J`` (two nearly parallel curves of
    solutions of single objects' ratio equations, crossed by the third equation) is
    often not a 3x3 local minimum of the grid but shows as a local minimum of the
    profile along the valley.
    """
    arg = np.argmin(big, axis=1 - axis)
    prof = np.take_along_axis(big, np.expand_dims(arg, 1 - axis), axis=1 - axis).squeeze()
    filt = ndimage.minimum_filter1d(prof, size=3, mode="wrap")
    idx = np.flatnonzero(np.isfinite(prof) & (prof <= filt))
    if axis == 0:
        return np.column_stack([idx, arg[idx]])
    return np.column_stack([arg[idx], idx])


def _local_minima(J: np.ndarray, n: int) -> list[tuple[int, ...]]:
    """The ``n`` best cells that are local minima of ``J`` (3x3, or 3 in 1-D; the grid
    is periodic) or of its row and column profiles, best first."""
    finite = np.isfinite(J)
    if not np.any(finite):
        return []
    big = np.where(finite, J, np.inf)
    if big.ndim == 1:
        filt = ndimage.minimum_filter1d(big, size=3, mode="wrap")
        cand = np.argwhere(finite & (big <= filt))
    else:
        filt = ndimage.minimum_filter(big, size=3, mode="wrap")
        cand = np.vstack([np.argwhere(finite & (big <= filt)), _profile_minima(big, 0),
                          _profile_minima(big, 1)])
        cand = np.unique(cand, axis=0)
    order = np.argsort(big[tuple(cand.T)], kind="stable")[:n]
    return [tuple(int(x) for x in c) for c in cand[order]]


def _normalised(t1: np.ndarray, t2: np.ndarray) -> np.ndarray:
    den = np.abs(t1) + np.abs(t2)
    return np.where(den > 0, (t1 - t2) / np.where(den > 0, den, 1.0), 0.0)


def _pair_residual(va, Da, vd, Dd, i1: int, i2: int) -> np.ndarray:
    """``eta_a,i1 eta_d,i2 - eta_a,i2 eta_d,i1`` times the four ``D`` (continuous, no
    division by ``D``), normalised to [-1, 1]; (N_a, N_d). Its zero set is Eq. (10)
    for the tangents ``i1`` and ``i2`` (the same label ratio in both views). Odd in
    each homogeneous epipole."""
    Pa, Qa = va[:, i1] * Da[:, i2], va[:, i2] * Da[:, i1]
    Pd, Qd = vd[:, i1] * Dd[:, i2], vd[:, i2] * Dd[:, i1]
    return _normalised(Pa[:, None] * Qd[None, :], Qa[:, None] * Pd[None, :])


def _scale_residual(va, Da, vd, Dd, j: int, kappa: np.ndarray) -> np.ndarray:
    """``v_dj D_aj - kappa' v_aj D_dj`` (tangent ``j``, known ``kappa'``), normalised."""
    return _normalised(Da[:, None, j] * vd[None, :, j], kappa * va[:, None, j] * Dd[None, :, j])


def _crossings(F: np.ndarray, G: np.ndarray, feasible: np.ndarray) -> np.ndarray:
    """Sub-cell points where two gridded functions both vanish (bilinear model).

    Returns fractional grid coordinates ``(row, column)`` of the crossings, (n, 2).
    """
    def corners(A):
        return A[:-1, :-1], A[1:, :-1], A[:-1, 1:], A[1:, 1:]

    f, g = corners(F), corners(G)
    ok = feasible[:-1, :-1] & feasible[1:, :-1] & feasible[:-1, 1:] & feasible[1:, 1:]
    cells = np.argwhere(ok & (np.minimum.reduce(f) < 0) & (np.maximum.reduce(f) > 0)
                        & (np.minimum.reduce(g) < 0) & (np.maximum.reduce(g) > 0))
    if cells.size == 0:
        return np.empty((0, 2))
    i, j = cells[:, 0], cells[:, 1]
    f00, f10, f01, f11 = (c[i, j] for c in f)
    g00, g10, g01, g11 = (c[i, j] for c in g)
    x = np.full(len(i), 0.5)
    y = np.full(len(i), 0.5)
    for _ in range(8):  # Newton on the bilinear interpolants
        fxy, gxy = f11 - f10 - f01 + f00, g11 - g10 - g01 + g00
        fv = f00 + (f10 - f00) * x + (f01 - f00) * y + fxy * x * y
        gv = g00 + (g10 - g00) * x + (g01 - g00) * y + gxy * x * y
        fx, fy = (f10 - f00) + fxy * y, (f01 - f00) + fxy * x
        gx, gy = (g10 - g00) + gxy * y, (g01 - g00) + gxy * x
        det = fx * gy - fy * gx
        safe = np.abs(det) > 1e-300
        dx = np.where(safe, (-fv * gy + gv * fy) / np.where(safe, det, 1.0), 0.0)
        dy = np.where(safe, (-gv * fx + fv * gx) / np.where(safe, det, 1.0), 0.0)
        x, y = np.clip(x + dx, -0.5, 1.5), np.clip(y + dy, -0.5, 1.5)
    inside = (x >= 0) & (x <= 1) & (y >= 0) & (y <= 1)
    return np.column_stack([i + x, j + y])[inside]


def _wrap(A: np.ndarray, odd: bool) -> np.ndarray:
    """Append the first row and column (the periodic grid's next cells, ``t + pi``);
    a function odd in each homogeneous epipole changes sign there."""
    if odd:
        A = np.vstack([A, -A[:1]])
        return np.hstack([A, -A[:, :1]])
    A = np.vstack([A, A[:1]])
    return np.hstack([A, A[:, :1]])


def _crossing_points(ta: TangentTable, td: TangentTable, variant: str, kappa: np.ndarray,
                     kappa_sign: int) -> np.ndarray:
    """Fractional grid points where two of the label equations hold at once.

    The equations are the per-object ratio equations (Eq. (10), both tangents of one
    object), the ratio equations between the first tangents of consecutive objects,
    and (calibrated) the scale equations of the first tangent of each object with the
    known ``kappa'``. Every exact solution is a common zero of all of them; a narrow
    minimum on the floor of a long valley of ``J`` is found this way even when no
    grid node is near it. The periodic grid is closed by one wrapped row and column.
    """
    va, Da = ta.flat()
    vd, Dd = td.flat(swap=kappa_sign < 0)
    K = va.shape[1] // 2
    funcs = [_pair_residual(va, Da, vd, Dd, 2 * k, 2 * k + 1) for k in range(K)]
    funcs += [_pair_residual(va, Da, vd, Dd, 2 * k, 2 * k + 2) for k in range(K - 1)]
    if variant == "calibrated":
        funcs += [_scale_residual(va, Da, vd, Dd, 2 * k, kappa) for k in range(K)]
    funcs = [_wrap(F, odd=True) for F in funcs]
    feas = _wrap(ta.feasible[:, None] & td.feasible[None, :], odd=False)
    pts = [_crossings(funcs[m], funcs[n], feas)
           for m in range(len(funcs)) for n in range(m + 1, len(funcs))]
    return np.vstack(pts) if pts else np.empty((0, 2))


def grid_starts(polys_a: list[np.ndarray], polys_d: list[np.ndarray], variant: str, *,
                n_grid: int, n_starts: int, phi: float = 1.0, kappa_sign: int = 1,
                min_sep_deg: float = 3.0, stretch: float | None = None
                ) -> tuple[list[GridStart], dict]:
    """Distinct promising starts from a coarse epipole-angle grid, best first.

    The grid is :func:`angle_grid` (``n_grid`` angles per view, periodic, including
    the epipole at infinity and at the principal point; ``8 n_grid`` angles in the
    symmetric case, which has one unknown); epipoles inside a contour are screened
    out. Candidates are the local minima of ``J`` on the grid and of its row and
    column profiles, and (two unknown epipoles) the sub-cell crossings of pairs of
    label equations (:func:`_crossing_points`). ``J`` is evaluated at every
    candidate and the best ones at least ``min_sep_deg`` apart (grid angle, in one
    view at least) are returned, with a summary dict (``n_cells``, ``n_feasible``,
    ``n_candidates``). ``kappa_sign = 0`` takes candidates of both signs of ``p``.

    The grid is uniform in the angle ``t_g = atan(L_g rho)`` of its own scale ``L_g``:
    the labels change fastest when the epipole is near the contours, so ``L_g`` is the
    contours' largest horizontal distance from the principal point (``stretch = L /
    L_g``; None computes it from the polygons, given in the scale ``L``). Half of the
    grid then puts the epipole within that distance of the principal point.
    """
    if stretch is None:
        ext = max(float(np.max(np.abs(p[:, 0]))) for p in list(polys_a) + list(polys_d))
        stretch = 1.0 / max(ext, 1e-6)
    sym = variant == "symmetric"
    if sym:  # one unknown: a fine 1-D grid costs no more than the coarse 2-D one
        n_grid = 8 * n_grid
    tg = angle_grid(n_grid)
    dt = math.pi / n_grid
    t = stretch_t(tg, stretch)
    ta = tangent_table(polys_a, t)
    td = tangent_table(polys_d, -t if sym else t)
    signs = (1,) if sym else ((1, -1) if kappa_sign == 0 else (kappa_sign,))
    info = {"n_cells": 0, "n_feasible": 0, "n_candidates": 0}
    pool = []  # (J, grid angle a, grid angle d, sign, t_a, t_d, kappa', idx_a, idx_d)
    for sign in signs:
        J, kappa = label_objective(ta, td, variant, phi=phi, kappa_sign=sign)
        info["n_cells"] = int(J.size)
        info["n_feasible"] = int(np.isfinite(J).sum())
        cells = _local_minima(J, 8 * n_starts)
        if sym:
            ga = np.array([tg[c[0]] for c in cells])
            gd = -ga
        else:
            pts = np.array([[c[0], c[1]] for c in cells], dtype=float).reshape(-1, 2)
            pts = np.vstack([pts, _crossing_points(ta, td, variant, kappa, sign)])
            ga, gd = tg[0] + pts[:, 0] * dt, tg[0] + pts[:, 1] * dt
        info["n_candidates"] += int(len(ga))
        if len(ga) == 0:
            continue
        t_a = stretch_t(canonical_t(ga), stretch)
        t_d = stretch_t(canonical_t(gd), stretch)
        ca_ = tangent_table(polys_a, t_a)
        cd_ = tangent_table(polys_d, t_d)
        Jc, kc = label_objective(ca_, cd_, variant, phi=phi, kappa_sign=sign, outer=False)
        for c in range(len(ga)):
            if Jc[c] < 0.5:  # not inf (infeasible), and some usable label match
                idd = cd_.idx[c][:, ::-1] if sign < 0 else cd_.idx[c]
                pool.append((float(Jc[c]), math.degrees(ga[c]), math.degrees(gd[c]), sign,
                             float(t_a[c]), float(t_d[c]), float(kc[c]), ca_.idx[c], idd))
    pool.sort(key=lambda q: q[0])
    chosen: list[tuple] = []
    for q in pool:
        if all(q[3] != o[3] or max(angle_distance_deg(q[1], o[1]),
                                   angle_distance_deg(q[2], o[2])) >= min_sep_deg
               for o in chosen):
            chosen.append(q)
            if len(chosen) >= n_starts:
                break
    starts = [GridStart(q[4], q[5], q[6], q[0], q[7].copy(), q[8].copy(), q[3])
              for q in chosen]
    return starts, info

