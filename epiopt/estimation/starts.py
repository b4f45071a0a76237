r"""Polygon epipolar tangents on grids of epipoles, start generation and screening.

Everything here is vectorised numpy. It serves three purposes:

* the cheap global look at the objective that gives the IPOPT starts
  (:func:`grid_starts`),
* the grid-search baseline (:mod:`epiopt.estimation.grid`),
* batched work on the tangency points of a solve: Newton refinement of starts and
  the outer-tangent check of solutions (:class:`ContourSet`).

Coordinates, homogeneous epipoles and the pencil of lines
---------------------------------------------------------
Points are centred on the principal point and divided by a pixel scale ``L``:
``(u, v) = ((u_px - u0) / L, (v_px - v0) / L)``. An epipole on the horizon is the
homogeneous point ``e = (cos t, 0, sin t)`` (design notes, section 3, with
``(1, 0, r)`` scaled by ``cos t``): ``r = L rho = tan t``, so ``t = 0`` is the epipole
at infinity (the goal of the servoing) and ``t = +-pi/2`` the epipole at the principal
point (aligned cameras); ``t`` and ``t + pi`` are the same point. The canonical chart
is ``t`` in ``[-pi/2, pi/2]`` (``cos t >= 0``); the direction used to tell solutions
apart is ``psi = pi/2 - t`` in ``[0, pi]`` (with ``L = fu`` the angle between the
baseline and the optical axis).

The line through ``e`` and ``x = (u, v, 1)`` is ``e x x = (-v sin t, u sin t - cos t,
v cos t)``; with ``D = cos t - u sin t`` its pencil coordinate is ``(D : v)`` and
``eta = v / D`` is, up to the factor ``cos t``, the label of the design notes (the
intercept with the vertical through the principal point). The pencil angle
``phi = atan2(v, D) mod pi`` orders the lines through ``e``; an epipole outside a
contour sees it in an arc of pencil angles whose two ends are the outer epipolar
tangents, found as the complement of the largest circular gap between the sorted
angles of the polygon vertices and ordered ``(start, end)`` by increasing ``phi``.
For planar motion the pencil map is ``eta_d = kappa' eta_a`` with
``kappa' = kappa cos t_a / cos t_d`` (``kappa = p = r_act / r_des`` of Section 3.2):
in the canonical chart it preserves the orientation when ``p > 0`` (the optical axes
meet in front of both cameras) and reverses it when ``p < 0``, so pairing ``start``
with ``start`` (or with ``end``) is the correspondence of the tangents.

Objective (default form)
------------------------
With ``b_j = v_dj D_aj`` and ``a_j = v_aj D_dj`` (cross-multiplied labels:
``b_j - kappa' a_j = D_aj D_dj (eta_dj - kappa' eta_aj)``, no division by ``D``)

.. math::

    J(t_a, t_d, \kappa') = \frac{\sum_j (b_j - \kappa' a_j)^2}
                                {\sum_j (b_j^2 + \kappa'^2 a_j^2)},

which is scale-free (invariant to the pixel scale, to the scale of the labels in
either view and to the sign of each homogeneous epipole), 0 at an exact solution and
at most 1. Minimised over ``kappa'`` it is ``1 - |C| / sqrt(A B)`` (``A = sum a^2``,
``B = sum b^2``, ``C = sum a b``), at ``kappa' = sign(C) sqrt(B / A)``: one minus the
cosine of the angle between the vectors ``a`` and ``b``. On a grid ``A``, ``B``, ``C``
are small matrix products. With a known focal length,
``kappa'^2 = (cos^2 t_a + phi^2 sin^2 t_a) / (cos^2 t_d + phi^2 sin^2 t_d)`` with
``phi = fu / L`` (``kappa'^2 = 1`` when ``L = fu``), and in the symmetric case
``t_d = -t_a``, ``kappa' = 1``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

__all__ = [
    "ContourSet",
    "GridStart",
    "TangentTable",
    "angle_distance_deg",
    "angle_grid",
    "grid_starts",
    "label_objective",
    "psi_deg",
    "rho_from_t",
    "scaled_points",
    "t_from_rho",
    "tangent_table",
]

HALF_PI = 0.5 * math.pi


# --------------------------------------------------------------------------- angles
def t_from_rho(rho, scale: float) -> np.ndarray:
    """Epipole angle ``t = atan(L rho)`` in the canonical chart, radians."""
    return np.arctan(np.asarray(rho, dtype=float) * scale)


def rho_from_t(t, scale: float) -> np.ndarray:
    """Inverse displacement ``rho = tan(t) / L`` (1/pixel); 0 exactly at ``t = 0``."""
    t = np.asarray(t, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.cos(t)
        rho = np.where(np.abs(c) > 1e-300, np.sin(t) / np.where(np.abs(c) > 1e-300, c, 1.0),
                       np.inf) / scale
    return np.where(t == 0.0, 0.0, rho)


def canonical_t(t) -> np.ndarray:
    """``t`` moved by a multiple of pi into ``[-pi/2, pi/2)``."""
    return np.mod(np.asarray(t, dtype=float) + HALF_PI, math.pi) - HALF_PI


def psi_deg(rho, scale: float) -> np.ndarray:
    """Epipole direction ``psi = atan2(1, L rho)`` in degrees, in [0, 180]."""
    return np.degrees(np.arctan2(1.0, np.asarray(rho, dtype=float) * scale))


def angle_grid(n: int) -> np.ndarray:
    """``n`` epipole angles ``-pi/2 + k pi / n`` (a periodic grid: the principal point,
    ``-pi/2``, and, for even ``n``, the epipole at infinity, 0, are on it)."""
    return -HALF_PI + np.arange(n) * (math.pi / n)


def stretch_t(t_g, sigma: float) -> np.ndarray:
    """Angle in the chart of scale ``L`` of the angle ``t_g`` of scale ``L_g``.

    ``tan t = sigma tan t_g`` with ``sigma = L / L_g``; keeps ``cos t >= 0``.
    """
    t_g = np.asarray(t_g, dtype=float)
    return np.arctan2(sigma * np.sin(t_g), np.cos(t_g))


def angle_distance_deg(psi1, psi2) -> np.ndarray:
    """Distance between line directions (degrees, modulo 180)."""
    d = np.abs(np.asarray(psi1, dtype=float) - np.asarray(psi2, dtype=float)) % 180.0
    return np.minimum(d, 180.0 - d)


# --------------------------------------------------------------------------- polygons
def scaled_points(points: np.ndarray, principal_point, scale: float) -> np.ndarray:
    """Pixel points ``(M, 2)`` to centred, scaled coordinates ``(p - pp) / L``."""
    return (np.asarray(points, dtype=float) - np.asarray(principal_point, dtype=float)) / scale


@dataclass
class TangentTable:
    """Outer polygon tangents of every object of one view, for many epipoles.

    Attributes
    ----------
    t : (N,) array
        Epipole angles (``e = (cos t, 0, sin t)`` in scaled coordinates).
    idx : (N, K, 2) int array
        Vertex index of the tangency point, ``(start, end)`` of the pencil arc.
    u, v : (N, K, 2) arrays
        Scaled centred coordinates of those vertices.
    inside : (N, K) bool array
        The epipole lies inside the object's polygon (no tangent exists).
    """

    t: np.ndarray
    idx: np.ndarray
    u: np.ndarray
    v: np.ndarray
    inside: np.ndarray

    @property
    def c(self) -> np.ndarray:
        return np.cos(self.t)

    @property
    def s(self) -> np.ndarray:
        return np.sin(self.t)

    @property
    def feasible(self) -> np.ndarray:
        """(N,) bool: the epipole is outside every contour."""
        return ~np.any(self.inside, axis=1)

    @property
    def D(self) -> np.ndarray:
        """``D = cos t - u sin t`` at the tangency vertices, (N, K, 2)."""
        return self.c[:, None, None] - self.s[:, None, None] * self.u

    def flat(self, swap: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """``(v, D)`` flattened to (N, 2K); ``swap`` exchanges start and end."""
        v, D = self.v, self.D
        if swap:
            v, D = v[..., ::-1], D[..., ::-1]
        n = v.shape[0]
        return v.reshape(n, -1), D.reshape(n, -1)

    def take(self, rows) -> TangentTable:
        """The table restricted to some epipoles (an index array)."""
        return TangentTable(self.t[rows], self.idx[rows], self.u[rows], self.v[rows],
                            self.inside[rows])


def _polygon_tangents(poly: np.ndarray, t: np.ndarray):
    """Pencil-arc ends and inside test of one polygon (scaled coordinates) for many t."""
    u, v = poly[:, 0], poly[:, 1]
    m = poly.shape[0]
    c, s = np.cos(t)[:, None], np.sin(t)[:, None]
    D = c - s * u[None, :]                                   # (N, M)
    phi = np.mod(np.arctan2(np.broadcast_to(v, D.shape), D), math.pi)
    order = np.argsort(phi, axis=1)
    ps = np.take_along_axis(phi, order, axis=1)
    gaps = np.empty_like(ps)
    gaps[:, :-1] = ps[:, 1:] - ps[:, :-1]
    gaps[:, -1] = ps[:, 0] + math.pi - ps[:, -1]
    g = np.argmax(gaps, axis=1)
    rows = np.arange(len(t))
    end = order[rows, g]
    start = order[rows, (g + 1) % m]
    # Winding number of the polygon about e: directions sin(t) x - cos(t) (0, 0)... that
    # is (s u - c, s v) = (-D, s v), parallel to x - e for a finite epipole.
    dx, dy = -D, s * v[None, :]
    dx2, dy2 = np.roll(dx, -1, axis=1), np.roll(dy, -1, axis=1)
    turn = np.arctan2(dx * dy2 - dy * dx2, dx * dx2 + dy * dy2)
    inside = np.abs(turn.sum(axis=1)) > math.pi
    return np.stack([start, end], axis=1), inside


def tangent_table(polys: list[np.ndarray], t) -> TangentTable:
    """Outer tangents of every polygon (scaled coordinates) from every epipole angle t."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    idx, inside, us, vs = [], [], [], []
    for poly in polys:
        i2, ins = _polygon_tangents(poly, t)
        idx.append(i2)
        inside.append(ins)
        us.append(poly[i2, 0])
        vs.append(poly[i2, 1])
    return TangentTable(t=t, idx=np.stack(idx, axis=1), u=np.stack(us, axis=1),
                        v=np.stack(vs, axis=1), inside=np.stack(inside, axis=1))


def calibrated_kappa(t_a, t_d, phi: float, kappa_sign: int = 1) -> np.ndarray:
    """``kappa'`` for a known focal length (module docstring), broadcasting."""
    ca, sa = np.cos(t_a), np.sin(t_a)
    cd, sd = np.cos(t_d), np.sin(t_d)
    return kappa_sign * np.sqrt((ca**2 + phi**2 * sa**2) / (cd**2 + phi**2 * sd**2))


# --------------------------------------------------------------------------- objective
def label_objective(ta: TangentTable, td: TangentTable, variant: str, *, phi: float = 1.0,
                    kappa_sign: int = 1, outer: bool = True):
    """Default-form objective ``J`` (module docstring) with ``kappa'`` eliminated.

    Parameters
    ----------
    ta, td : TangentTable
        Tangents of view a at ``N_a`` epipoles and of view d at ``N_d`` epipoles.
    variant : {"general", "calibrated", "symmetric"}
        ``symmetric`` evaluates pairs ``(i, i)`` (the caller puts ``t_d = -t_a``) with
        ``kappa' = 1``; the others all pairs (``outer``) or pairs ``(i, i)``.
    phi : float
        ``fu / L`` (calibrated only).
    kappa_sign : {+1, -1}
        Sign of ``kappa'`` (of ``p``); -1 pairs the start tangent of a with the end
        tangent of d.
    outer : bool
        All pairs (``N_a x N_d`` result) if true, else elementwise pairs.

    Returns
    -------
    J : ndarray
        ``(N_a, N_d)`` (or ``(N,)``), ``inf`` where an epipole is inside a contour.
    kappa : ndarray
        ``kappa'`` at which ``J`` is attained, same shape.
    """
    va, Da = ta.flat()
    vd, Dd = td.flat(swap=kappa_sign < 0)
    if variant == "symmetric" or not outer:
        A = np.sum((va * Dd) ** 2, axis=1)
        B = np.sum((vd * Da) ** 2, axis=1)
        C = np.sum(va * Dd * vd * Da, axis=1)
        feas = ta.feasible & td.feasible
        t_a, t_d = ta.t, td.t
    else:
        A = (va**2) @ (Dd**2).T
        B = (Da**2) @ (vd**2).T
        C = (va * Da) @ (vd * Dd).T
        feas = ta.feasible[:, None] & td.feasible[None, :]
        t_a, t_d = ta.t[:, None], td.t[None, :]
    if variant == "general":
        AB = np.sqrt(A * B)
        pos = AB > 0.0
        c = np.where(pos, kappa_sign * C / np.where(pos, AB, 1.0), 0.0)
        J = np.where(c > 0.0, 1.0 - c, 1.0)
        kappa = np.where(A > 0.0, kappa_sign * np.sqrt(B / np.where(A > 0, A, 1.0)), 1.0)
    else:
        if variant == "symmetric":
            kappa = np.ones_like(A)
        else:
            kappa = np.broadcast_to(calibrated_kappa(t_a, t_d, phi, kappa_sign), A.shape)
        den = B + kappa**2 * A
        pos = den > 0.0
        J = np.where(pos, (B - 2.0 * kappa * C + kappa**2 * A) / np.where(pos, den, 1.0), 1.0)
    J = np.where(feas, np.clip(J, 0.0, None), np.inf)
    return J, np.asarray(kappa, dtype=float)


# --------------------------------------------------------------------------- starts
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


# --------------------------------------------------------------------------- splines
class ContourSet:
    """The contours of both views, batched for fast numpy work on tangency points.

    Contour ``c = view * K + k`` (view 0 = a, 1 = d; object k). Tangency points are
    addressed by ``(c, s)`` arrays; a point's epipole angle is given per point (``t``).

    Parameters
    ----------
    splines_a, splines_d : list of ClosedBSpline
    samples_a, samples_d : list of (M, 2) arrays
        Dense samples of each contour (pixels), all with the same M.
    principal_point : (u0, v0)
    scale : float
        The pixel scale ``L`` of the scaled coordinates.
    """

    def __init__(self, splines_a, splines_d, samples_a, samples_d, principal_point,
                 scale: float) -> None:
        self.splines = list(splines_a) + list(splines_d)
        self.K = len(splines_a)
        self.pp = np.asarray(principal_point, dtype=float)
        self.L = float(scale)
        self.n = np.array([sp.n_ctrl for sp in self.splines])
        self.offset = np.concatenate([[0], np.cumsum(self.n)[:-1]])
        self.ctrl = np.vstack([sp.ctrl for sp in self.splines])
        P = np.stack([(np.asarray(q) - self.pp) / self.L for q in list(samples_a)
                      + list(samples_d)])                        # (2K, M, 2) scaled
        self.samples = P
        self.size = np.hypot(*(P.max(axis=1) - P.min(axis=1)).T)  # (2K,)

    def jet(self, c, s) -> np.ndarray:
        """Scaled centred point and derivatives of contours ``c`` at ``s``: (3, P, 2).

        The same curves as :meth:`ClosedBSpline.evaluate` (``P_j`` centred at
        ``s = j / N``, uniform cubic basis; checked against it in the tests).
        """
        c = np.asarray(c, dtype=int)
        n = self.n[c][:, None]
        t = np.asarray(s, dtype=float)[:, None] * n
        i = np.floor(t)
        f = t - i
        i = i.astype(int)
        o = self.offset[c][:, None]
        q = [self.ctrl[(o + (i + m) % n)[:, 0]] for m in (-1, 0, 1, 2)]
        w0 = ((1 - f) ** 3 / 6, (3 * f**3 - 6 * f**2 + 4) / 6,
              (-3 * f**3 + 3 * f**2 + 3 * f + 1) / 6, f**3 / 6)
        w1 = (-((1 - f) ** 2) / 2, (3 * f**2 - 4 * f) / 2, (-3 * f**2 + 2 * f + 1) / 2,
              f**2 / 2)
        w2 = (1 - f, 3 * f - 2, 1 - 3 * f, f)
        x = (w0[0] * q[0] + w0[1] * q[1] + w0[2] * q[2] + w0[3] * q[3] - self.pp) / self.L
        dx = (w1[0] * q[0] + w1[1] * q[1] + w1[2] * q[2] + w1[3] * q[3]) * (n / self.L)
        ddx = (w2[0] * q[0] + w2[1] * q[1] + w2[2] * q[2] + w2[3] * q[3]) * (n * n / self.L)
        return np.stack([x, dx, ddx])

    def refine(self, c, s0, t, iterations: int = 3, max_step: float = 0.02) -> np.ndarray:
        """Newton steps on the tangency condition ``g(s) = 0`` for many points at once.

        ``g(s) = det[e, x, x'] = -cos(t) v' + sin(t) (u v' - v u')`` in scaled centred
        coordinates (design notes, section 3, with ``e = (cos t, 0, sin t)``),
        ``g'(s) = -cos(t) v'' + sin(t) (u v'' - v u'')``; ``t`` per point. Steps are
        clipped to ``max_step`` so that a start stays on its tangent.
        """
        s = np.array(s0, dtype=float)
        t = np.asarray(t, dtype=float)
        ce, se = np.cos(t), np.sin(t)
        for _ in range(iterations):
            x, dx, ddx = self.jet(c, s)
            g = -ce * dx[:, 1] + se * (x[:, 0] * dx[:, 1] - x[:, 1] * dx[:, 0])
            dg = -ce * ddx[:, 1] + se * (x[:, 0] * ddx[:, 1] - x[:, 1] * ddx[:, 0])
            ok = np.abs(dg) > 1e-300
            step = np.where(ok, -g / np.where(ok, dg, 1.0), 0.0)
            s = s + np.clip(np.where(np.isfinite(step), step, 0.0), -max_step, max_step)
        return s

    def outer_problems(self, s_a, s_d, t_a: float, t_d: float, tol: float = 2e-3,
                       min_separation: float = 0.05) -> str:
        """Check that ``s_a``, ``s_d`` (K, 2) are the outer tangency points.

        Each line through the epipole ``e = (cos t, 0, sin t)`` of its view and a tangency
        point must support its contour (every sample on one side, within ``tol`` times
        the contour size), and the two tangency points of a contour must be distinct
        (at least ``min_separation`` times its size apart).

        Returns
        -------
        str
            "" when all are outer tangents, else a description of the first problem.
        """
        K = self.K
        c = np.repeat(np.arange(2 * K), 2)
        s = np.concatenate([np.ravel(s_a), np.ravel(s_d)])
        t = np.concatenate([np.full(2 * K, t_a), np.full(2 * K, t_d)])
        ce, se = np.cos(t), np.sin(t)
        x = self.jet(c, s)[0]                                       # (4K, 2)
        if not np.all(np.isfinite(x)):
            return "non-finite tangency point"
        sep = np.hypot(*(x[0::2] - x[1::2]).T) / self.size          # (2K,)
        # lines e x x = (-s v, s u - c, c v), normalised
        line = np.column_stack([-se * x[:, 1], se * x[:, 0] - ce, ce * x[:, 1]])
        nrm = np.hypot(line[:, 0], line[:, 1])
        P = self.samples[c]                                         # (4K, M, 2)
        d = (P[..., 0] * line[:, None, 0] + P[..., 1] * line[:, None, 1]
             + line[:, None, 2]) / np.where(nrm > 0, nrm, 1.0)[:, None]
        lim = tol * self.size[c]
        crosses = (d.min(axis=1) < -lim) & (d.max(axis=1) > lim)
        for q in range(2 * K):
            where = f"contour {q % K} of view {'ad'[q // K]}"
            if sep[q] < min_separation:
                return f"{where}: both tangency points coincide (not the two outer tangents)"
            if nrm[2 * q] == 0 or nrm[2 * q + 1] == 0:
                return f"{where}: degenerate tangent line"
            if crosses[2 * q] or crosses[2 * q + 1]:
                return (f"{where}: a tangency point is not on an outer tangent (the line "
                        "through the epipole crosses the contour)")
        return ""

    def pairing_sign(self, s_a, s_d, t_a: float, t_d: float) -> int:
        """Orientation of the tangent correspondence at a solution (canonical chart).

        In each view the two tangency points of an object are ordered ``(start, end)``
        along the pencil of lines through the epipole (module docstring), using the
        pencil angle of the contour's centroid, which lies inside the arc. Returns +1
        when ``start`` corresponds to ``start`` for every object (the pencil map keeps
        its orientation: ``kappa' > 0``), -1 when ``start`` corresponds to ``end`` for
        every object (``kappa' < 0``), 0 when the objects disagree.
        """
        K = self.K
        c = np.repeat(np.arange(2 * K), 2)
        s = np.concatenate([np.ravel(s_a), np.ravel(s_d)])
        t = np.concatenate([np.full(2 * K, t_a), np.full(2 * K, t_d)])
        x = self.jet(c, s)[0]
        phi = np.mod(np.arctan2(x[:, 1], np.cos(t) - np.sin(t) * x[:, 0]), math.pi)
        cen = self.samples.mean(axis=1)                             # (2K, 2)
        tc = np.concatenate([np.full(K, t_a), np.full(K, t_d)])
        phc = np.mod(np.arctan2(cen[:, 1], np.cos(tc) - np.sin(tc) * cen[:, 0]), math.pi)
        p0, p1 = phi[0::2], phi[1::2]
        first_is_start = np.mod(phc - p0, math.pi) < np.mod(p1 - p0, math.pi)
        orient = np.where(first_is_start, 1, -1)
        pair = orient[:K] * orient[K:]
        if np.all(pair == 1):
            return 1
        if np.all(pair == -1):
            return -1
        return 0
