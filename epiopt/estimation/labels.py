r"""Outer polygon tangents on grids of epipoles, and the label objective on them.

Everything here is vectorised numpy, in the scaled centred coordinates and the
epipole angle ``t`` of :mod:`epiopt.estimation.charts`. It serves the cheap global
look at the objective that gives the IPOPT starts (:mod:`epiopt.estimation.starts`)
and the grid-search baseline (:mod:`epiopt.estimation.grid`).

The pencil of lines
-------------------
The line through ``e = (cos t, 0, sin t)`` and ``x = (u, v, 1)`` is ``e x x =
(-v sin t, u sin t - cos t, v cos t)``; with ``D = cos t - u sin t`` its pencil
coordinate is ``(D : v)`` and ``eta = v / D`` is, up to the factor ``cos t``, the label
of :doc:`/geometry` ("Labels": the intercept with the vertical through the principal
point). The pencil angle ``phi = atan2(v, D) mod pi`` orders the lines through ``e``;
an epipole outside a contour sees it in an arc of pencil angles whose two ends are the
outer epipolar tangents, found as the complement of the largest circular gap between
the sorted angles of the polygon vertices and ordered ``(start, end)`` by increasing
``phi`` (:func:`tangent_table`). For planar motion the pencil map is ``eta_d = kappa'
eta_a`` with ``kappa' = kappa cos t_a / cos t_d`` (``kappa = p = r_act / r_des`` of
Section 3.2): in the canonical chart it preserves the orientation when ``p > 0`` (the
optical axes meet in front of both cameras) and reverses it when ``p < 0``, so pairing
``start`` with ``start`` (or with ``end``) is the correspondence of the tangents.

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
are small matrix products (:func:`label_objective`). With a known focal length,
``kappa'^2 = (cos^2 t_a + phi^2 sin^2 t_a) / (cos^2 t_d + phi^2 sin^2 t_d)`` with
``phi = fu / L`` (``kappa'^2 = 1`` when ``L = fu``, :func:`calibrated_kappa`), and in
the symmetric case ``t_d = -t_a``, ``kappa' = 1``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "TangentTable",
    "calibrated_kappa",
    "label_objective",
    "p_from_kappa",
    "tangent_table",
    "tangent_tables",
]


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


def _polygon_tangents(polys: np.ndarray, t: np.ndarray):
    """Pencil-arc ends and inside test of polygons (P, M, 2) (scaled coordinates, one
    number of vertices) for many t, (N,) or one per polygon (N, P): ``(idx (N, P, 2),
    inside (N, P))``."""
    u, v = polys[None, :, :, 0], polys[None, :, :, 1]           # (1, P, M)
    m = polys.shape[1]
    tt = t[:, None, None] if t.ndim == 1 else t[..., None]      # or one t per polygon
    c, s = np.cos(tt), np.sin(tt)
    D = c - s * u                                                # (N, P, M)
    phi = np.mod(np.arctan2(np.broadcast_to(v, D.shape), D), math.pi)
    order = np.argsort(phi, axis=-1)
    ps = np.take_along_axis(phi, order, axis=-1)
    gaps = np.empty_like(ps)
    gaps[..., :-1] = ps[..., 1:] - ps[..., :-1]
    gaps[..., -1] = ps[..., 0] + math.pi - ps[..., -1]
    g = np.argmax(gaps, axis=-1)[..., None]                      # (N, P, 1)
    end = np.take_along_axis(order, g, axis=-1)[..., 0]
    start = np.take_along_axis(order, (g + 1) % m, axis=-1)[..., 0]
    # Winding number of the polygon about e: directions sin(t) x - cos(t) (0, 0)... that
    # is (s u - c, s v) = (-D, s v), parallel to x - e for a finite epipole.
    dx, dy = -D, s * v
    dx2 = np.concatenate([dx[..., 1:], dx[..., :1]], axis=-1)   # the next vertex's
    dy2 = np.concatenate([dy[..., 1:], dy[..., :1]], axis=-1)
    turn = np.arctan2(dx * dy2 - dy * dx2, dx * dx2 + dy * dy2)
    inside = np.abs(turn.sum(axis=-1)) > math.pi
    return np.stack([start, end], axis=-1), inside


def tangent_table(polys: list[np.ndarray], t) -> TangentTable:
    """Outer tangents of every polygon (scaled coordinates) from every epipole angle t.

    Polygons of one number of vertices are done in one batch (the estimator's: every
    contour sampled alike)."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if len({np.shape(p) for p in polys}) == 1:
        stack = np.stack([np.asarray(p, dtype=float) for p in polys])   # (K, M, 2)
        idx, inside = _polygon_tangents(stack, t)
        k = np.arange(len(polys))[None, :, None]
        return TangentTable(t=t, idx=idx, u=stack[k, idx, 0], v=stack[k, idx, 1],
                            inside=inside)
    idx, inside, us, vs = [], [], [], []
    for poly in polys:
        poly = np.asarray(poly, dtype=float)
        i2, ins = _polygon_tangents(poly[None], t)
        i2, ins = i2[:, 0], ins[:, 0]
        idx.append(i2)
        inside.append(ins)
        us.append(poly[i2, 0])
        vs.append(poly[i2, 1])
    return TangentTable(t=t, idx=np.stack(idx, axis=1), u=np.stack(us, axis=1),
                        v=np.stack(vs, axis=1), inside=np.stack(inside, axis=1))


def tangent_tables(polys_a: list[np.ndarray], t_a: float, polys_d: list[np.ndarray],
                   t_d: float) -> tuple[TangentTable, TangentTable]:
    """:func:`tangent_table` of both views at one epipole each (``t_a``, ``t_d``), in one
    batch when every polygon has the same number of vertices."""
    polys = [*polys_a, *polys_d]
    if len({np.shape(p) for p in polys}) != 1:
        return tangent_table(polys_a, [t_a]), tangent_table(polys_d, [t_d])
    stack = np.stack([np.asarray(p, dtype=float) for p in polys])       # (2K, M, 2)
    K = len(polys_a)
    t = np.array([[t_a] * K + [t_d] * len(polys_d)], dtype=float)      # (1, 2K)
    idx, inside = _polygon_tangents(stack, t)
    k = np.arange(len(polys))[None, :, None]
    u, v = stack[k, idx, 0], stack[k, idx, 1]
    return (TangentTable(np.array([float(t_a)]), idx[:, :K], u[:, :K], v[:, :K],
                         inside[:, :K]),
            TangentTable(np.array([float(t_d)]), idx[:, K:], u[:, K:], v[:, K:],
                         inside[:, K:]))


def calibrated_kappa(t_a, t_d, phi: float, kappa_sign: int = 1) -> np.ndarray:
    """``kappa'`` for a known focal length (module docstring), broadcasting."""
    ca, sa = np.cos(t_a), np.sin(t_a)
    cd, sd = np.cos(t_d), np.sin(t_d)
    return kappa_sign * np.sqrt((ca**2 + phi**2 * sa**2) / (cd**2 + phi**2 * sd**2))


def p_from_kappa(kappa_prime: float, t_a: float, t_d: float) -> float:
    """The label scale ``kappa = p = kappa' cos t_d / cos t_a`` (module docstring).

    ``kappa'`` is the scale of the pencil map in the angle chart; ``p = r_act / r_des``
    of Section 3.2 is that of the labels ``eta = v / (1 - rho u)``. ``+-inf`` (the sign
    of ``kappa'``) when the actual epipole is at the principal point (``cos t_a = 0``).
    """
    ca_ = math.cos(t_a)
    if ca_ == 0.0:
        return math.copysign(math.inf, kappa_prime)
    return kappa_prime * math.cos(t_d) / ca_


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

