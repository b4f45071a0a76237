"""Tangency points on the spline contours of both views, batched.

:class:`ContourSet` holds the contours of both views of a solve for fast numpy work on
many tangency points at once: their evaluation (the basis of
:func:`epiopt.contours.bspline_basis`), the Newton refinement of a start's tangency
parameters, the check that a solution's points are on the outer tangents, and the
orientation of the tangent correspondence. Coordinates are the scaled centred ones of
:mod:`epiopt.estimation.charts`, the epipole of a view ``e = (cos t, 0, sin t)``.
"""

from __future__ import annotations

import math

import numpy as np

from ..contours import bspline_basis
from ..tangents import tangency

__all__ = ["ContourSet"]


#: Offsets of the four active control points of a span from its index ``i``.
_SPAN = np.arange(-1, 3)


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

    def jet(self, c, s, order: int = 2) -> np.ndarray:
        """Scaled centred point and derivatives of contours ``c`` at ``s``: (order + 1, P, 2).

        The same curves as :meth:`ClosedBSpline.evaluate` (``P_j`` centred at
        ``s = j / N``, the basis :func:`~epiopt.contours.bspline_basis`; checked against
        scipy's evaluation in the tests); ``order`` (0, 1 or 2) is the highest derivative
        returned. The four active control points of every point are one gather.
        """
        c = np.asarray(c, dtype=int)
        n = self.n[c][:, None]
        t = np.asarray(s, dtype=float)[:, None] * n
        i = np.floor(t)
        f = t - i
        q = self.ctrl[self.offset[c][:, None] + (i.astype(int) + _SPAN) % n]  # (P, 4, 2)
        q = (q[:, 0], q[:, 1], q[:, 2], q[:, 3])
        out = np.empty((order + 1, c.size, 2))
        for der in range(order + 1):
            w = bspline_basis(f, der)
            out[der] = w[0] * q[0] + w[1] * q[1] + w[2] * q[2] + w[3] * q[3]
        out[0] -= self.pp
        out[0] /= self.L
        if order >= 1:
            out[1] *= n / self.L
        if order >= 2:
            out[2] *= n * n / self.L
        return out

    def refine(self, c, s0, t, iterations: int = 3, max_step: float = 0.02) -> np.ndarray:
        """Newton steps on the tangency condition ``g(s) = 0`` for many points at once.

        ``g(s) = det[e, x, x'] = -cos(t) v' + sin(t) (u v' - v u')`` in scaled centred
        coordinates (:doc:`/geometry`, "Tangency", with ``e = (cos t, 0, sin t)``),
        ``g'(s) = -cos(t) v'' + sin(t) (u v'' - v u'')``; ``t`` per point. Steps are
        clipped to ``max_step`` so that a start stays on its tangent.
        """
        s = np.array(s0, dtype=float)
        t = np.asarray(t, dtype=float)
        ce, se = np.cos(t), np.sin(t)
        for _ in range(iterations):
            x, dx, ddx = self.jet(c, s)
            g = tangency(x[:, 0], x[:, 1], dx[:, 0], dx[:, 1], ce, se)
            dg = tangency(x[:, 0], x[:, 1], ddx[:, 0], ddx[:, 1], ce, se)  # its derivative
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
        x = self.jet(c, s, 0)[0]                                    # (4K, 2)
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
        x = self.jet(c, s, 0)[0]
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
