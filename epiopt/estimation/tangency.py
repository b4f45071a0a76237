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
import weakref

import numpy as np

from ..contours import bspline_basis
from ..tangents import tangency

__all__ = ["ContourSet", "match_inner"]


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
        self._dense: dict = {}  # dense samples of the inner-tangency search, per contour
        self.convex = _spline_convexity(self.splines)
        """Per contour: its control polygon is convex, so is the curve (a B-spline's
        variation diminishing property): no inner tangency from any epipole."""
        self._outer: tuple | None = None  # the last outer tangency points evaluated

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

    def outer_points(self, s_a, s_d) -> np.ndarray:
        """Scaled centred tangency points (4K, 2) of ``s_a``, ``s_d`` (K, 2): contour by
        contour, view a first (:meth:`jet` of order 0; the first derivatives are kept with
        them for the statistics of the same solution)."""
        return self.outer_jet(s_a, s_d, 1)[0]

    def outer_jet(self, s_a, s_d, order: int = 1) -> np.ndarray:
        """:meth:`jet` (order + 1, 4K, 2) of the tangency points of ``s_a``, ``s_d``
        (K, 2), contour by contour, view a first. The last points asked for are kept: the
        checks and statistics of one solution evaluate them once."""
        s = np.concatenate([np.ravel(s_a), np.ravel(s_d)]).astype(float)
        key = s.tobytes()
        if self._outer is None or self._outer[0] != key or len(self._outer[1]) <= order:
            x = self.jet(np.repeat(np.arange(2 * self.K), 2), s, order)
            x.flags.writeable = False
            self._outer = (key, x)
        return self._outer[1][: order + 1]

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
        t = np.concatenate([np.full(2 * K, t_a), np.full(2 * K, t_d)])
        ce, se = np.cos(t), np.sin(t)
        x = self.outer_points(s_a, s_d)                             # (4K, 2)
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
        t = np.concatenate([np.full(2 * K, t_a), np.full(2 * K, t_d)])
        x = self.outer_points(s_a, s_d)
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

    # ------------------------------------------------------------ inner tangencies
    def pencil_extrema(self, c: int, t: float, n_dense: int, min_depth_px: float
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Inner epipolar tangencies of contour ``c`` seen from ``e = (cos t, 0, sin t)``.

        The pencil coordinate of the contour point, ``phi(s) = atan2(v, D) mod pi``
        (:mod:`epiopt.estimation.labels`), measured from the start of the contour's
        pencil arc, is sampled at ``n_dense`` parameters; its local extrema along the
        closed contour other than the global ones (the outer tangents) are the inner
        tangencies. Extrema pairs shallower than ``min_depth_px`` (the distance, pixels,
        from one extremum's point to the other's line through ``e``) are spline
        wiggles, not concavities: they are removed shallowest first.

        Returns
        -------
        s : (M,) array
            Sample parameters of the inner tangency points, in increasing pencil order.
        phi : (M,) array
            Their pencil angles ``atan2(v, D) mod pi`` (radians).
        side : (M,) int array
            +1 where the contour lies locally on the side of smaller pencil angle (a
            local maximum of ``phi``), -1 on the side of larger angle (a minimum). The
            side does not depend on the direction of the parametrisation.
        """
        empty = (np.empty(0), np.empty(0), np.empty(0, dtype=int))
        if self.convex[c]:
            return empty
        s = np.arange(n_dense) / n_dense
        key = (c, n_dense)
        if key not in self._dense:  # the samples do not depend on the epipole
            self._dense[key] = self.jet(np.full(n_dense, c), s, 0)[0]
        x = self._dense[key]
        ce, se = math.cos(t), math.sin(t)
        D = ce - se * x[:, 0]
        phi = np.mod(np.arctan2(x[:, 1], D), math.pi)
        ps = np.sort(phi)
        gaps = np.append(np.diff(ps), ps[0] + math.pi - ps[-1])
        g = int(np.argmax(gaps))
        if gaps[g] < 0.5 * math.pi / n_dense:
            return empty  # the epipole is inside the contour: no pencil arc
        rel = np.mod(phi - ps[(g + 1) % n_dense], math.pi)
        rel = np.where(rel > math.pi - 0.5 * gaps[g], rel - math.pi, rel)  # wrap guard
        step = np.sign(np.roll(rel, -1) - rel)                   # rel[i+1] - rel[i]
        idx = np.flatnonzero(step != 0)
        if idx.size < 2:
            return empty
        # an extremum between two runs of opposite slope: at the sample that ends the run
        sl = step[idx]
        turn = np.flatnonzero(sl != np.roll(sl, 1))
        ext = (idx[turn - 1] + 1) % n_dense if turn.size else np.empty(0, dtype=int)
        kind = -sl[turn]      # slope after the turn -1: a maximum (+1); +1: a minimum
        # walk the extrema in contour order from the global maximum
        if ext.size < 4:
            return empty
        order = np.argsort(ext)
        ext, kind = ext[order], kind[order]
        line = np.column_stack([-se * x[:, 1], se * x[:, 0] - ce, ce * x[:, 1]])
        nrm = np.hypot(line[:, 0], line[:, 1])
        line = line / np.where(nrm > 0, nrm, 1.0)[:, None]
        gmax, gmin = int(ext[np.argmax(rel[ext])]), int(ext[np.argmin(rel[ext])])
        keep = list(range(ext.size))

        def depth(i: int, j: int) -> float:
            p, q = ext[keep[i]], ext[keep[j]]
            dpq = abs(line[p, 0] * x[q, 0] + line[p, 1] * x[q, 1] + line[p, 2])
            dqp = abs(line[q, 0] * x[p, 0] + line[q, 1] * x[p, 1] + line[q, 2])
            return min(dpq, dqp) * self.L

        while len(keep) > 2:
            n = len(keep)
            dep = [depth(i, (i + 1) % n) for i in range(n)]
            i = int(np.argmin(dep))
            if dep[i] >= min_depth_px:
                break
            j = (i + 1) % n
            glob = {gmax, gmin}
            if ext[keep[i]] in glob or ext[keep[j]] in glob:
                # a wiggle beside a global extremum: drop the wiggle and its other side
                i, j = (j, (j + 1) % n) if ext[keep[i]] in glob else ((i - 1) % n, i)
                if ext[keep[i]] in glob or ext[keep[j]] in glob:
                    break
            for q in sorted({i, j}, reverse=True):
                keep.pop(q)
        sel = np.array([ext[k] for k in keep if ext[k] not in (gmax, gmin)], dtype=int)
        if sel.size == 0 or len(keep) < 4:
            return empty
        side = np.array([kind[k] for k in keep if ext[k] not in (gmax, gmin)], dtype=int)
        o = np.argsort(rel[sel], kind="stable")
        return s[sel][o], phi[sel][o], side[o]

    def inner_pairs(self, t_a: float, t_d: float, kappa: float, *, n_dense: int,
                    min_depth_px: float, match_deg: float, newton_steps: int = 3):
        """Corresponding inner tangencies of every object at epipoles ``t_a``, ``t_d``.

        Found on each contour by :meth:`pencil_extrema`, corresponded by
        :func:`match_inner` with the pencil map of ``kappa'``, their parameters refined
        by Newton steps on the tangency condition (:meth:`refine`).

        Returns
        -------
        objects : tuple of int
            The object of each pair, in object order then pencil order of view a.
        s_a, s_d : (M,) arrays
            The pairs' B-spline parameters in views a and d.
        unmatched : int
            Inner tangencies of either view left without a partner.
        """
        K = self.K
        objs, sa, sd, unmatched = [], [], [], 0
        tol = math.radians(match_deg)
        for k in range(K):
            ea = self.pencil_extrema(k, t_a, n_dense, min_depth_px)
            ed = self.pencil_extrema(K + k, t_d, n_dense, min_depth_px)
            pairs = match_inner(ea[1], ea[2], ed[1], ed[2], kappa, tol)
            unmatched += len(ea[0]) + len(ed[0]) - 2 * len(pairs)
            for i, j in pairs:
                objs.append(k)
                sa.append(ea[0][i])
                sd.append(ed[0][j])
        if not objs:
            return (), np.empty(0), np.empty(0), unmatched
        o = np.asarray(objs)
        c = np.concatenate([o, o + K])
        t = np.concatenate([np.full(len(o), t_a), np.full(len(o), t_d)])
        s = self.refine(c, np.concatenate([sa, sd]), t, newton_steps, 0.5 / n_dense)
        return tuple(objs), s[: len(o)], s[len(o):], unmatched

    def inner_problems(self, objects, s_ai, s_di, s_a, s_d, t_a: float, t_d: float,
                       kappa: float, min_separation: float = 0.02) -> str:
        """Why the inner tangency points of a solution are not usable, or "".

        Each must stay apart from the outer tangency points and from the other inner
        ones of its contour (``min_separation`` times the contour size), and the pairs
        of an object must keep the order of the pencil (reversed when ``kappa' < 0``).
        """
        K = self.K
        if not objects:
            return ""
        o = np.asarray(objects)
        phi_a: dict = {}
        if not (np.all(np.isfinite(s_ai)) and np.all(np.isfinite(s_di))):
            return "non-finite inner tangency point"
        for view, oi, si, so, t in (("a", o, s_ai, s_a, t_a), ("d", o + K, s_di, s_d, t_d)):
            x = self.jet(oi, si, 0)[0]
            xo = self.jet(np.repeat(np.arange(K), 2) + (0 if view == "a" else K),
                          np.ravel(so), 0)[0].reshape(K, 2, 2)
            phi = np.mod(np.arctan2(x[:, 1], math.cos(t) - math.sin(t) * x[:, 0]), math.pi)
            for k in np.unique(o):
                sel = np.flatnonzero(o == k)
                pts = np.vstack([x[sel], xo[k]])
                dist = np.hypot(*(pts[:, None] - pts[None]).transpose(2, 0, 1))
                np.fill_diagonal(dist, np.inf)
                if dist.min() < min_separation * self.size[oi[sel[0]]]:
                    return (f"contour {k} of view {view}: an inner tangency point merged "
                            "with another tangency point")
                if view == "a":
                    phi_a[k] = pa = phi[sel]
                else:
                    pa = phi_a[k]
                    step = np.diff(np.mod(phi[sel] - pa[0] + 0.5 * math.pi, math.pi))
                    first = np.diff(np.mod(pa - pa[0] + 0.5 * math.pi, math.pi))
                    if np.any(step * first * kappa <= 0):
                        return (f"object {k}: the inner tangencies lost their order in the "
                                "pencil")
        return ""


#: Convexity of the control polygons of splines seen before (a spline does not change;
#: the desired view's contours come back at every frame of a loop).
_CONVEX: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _spline_convexity(splines) -> np.ndarray:
    """(P,) bool: each spline's control polygon is convex (:func:`_convex_polygons`)."""
    out = np.zeros(len(splines), dtype=bool)
    todo = []
    for i, sp in enumerate(splines):
        known = _CONVEX.get(sp)
        if known is None:
            todo.append(i)
        else:
            out[i] = known
    if todo:
        out[todo] = _convex_polygons([splines[i].ctrl for i in todo])
        for i in todo:
            _CONVEX[splines[i]] = bool(out[i])
    return out


def _convex_polygons(polys) -> np.ndarray:
    """(P,) bool: each closed polygon (n, 2) is convex and simple (every turn of one
    sign, one full turn in all); polygons of one size in one batch."""
    out = np.zeros(len(polys), dtype=bool)
    sizes: dict[int, list[int]] = {}
    for i, q in enumerate(polys):
        sizes.setdefault(len(q), []).append(i)
    for rows in sizes.values():
        q = np.stack([np.asarray(polys[i], dtype=float) for i in rows])   # (G, n, 2)
        e = np.concatenate([q[:, 1:], q[:, :1]], axis=1) - q
        e2 = np.concatenate([e[:, 1:], e[:, :1]], axis=1)
        cross = e[..., 0] * e2[..., 1] - e[..., 1] * e2[..., 0]
        turn = np.arctan2(cross, np.sum(e * e2, axis=-1))
        out[rows] = ((np.all(cross > 0, axis=1) | np.all(cross < 0, axis=1))
                     & (np.abs(np.abs(turn.sum(axis=1)) - 2 * math.pi) < 1e-6))
    return out


def match_inner(phi_a, side_a, phi_d, side_d, kappa: float, tol: float) -> list[tuple]:
    """Correspondence of the inner tangencies of one object in views a and d.

    Both lists are in increasing pencil order (:meth:`ContourSet.pencil_extrema`). The
    pencil map ``eta_d = kappa' eta_a`` (``eta = tan phi``) keeps the order of the pencil
    and the side of the contour when ``kappa' > 0`` and reverses both when ``kappa' < 0``.
    With the same number of tangencies and the same sequence of sides (in that order)
    they correspond one to one by their order. Otherwise only the ones matched by an
    order-keeping assignment of equal sides whose predicted pencil angle
    ``atan(kappa' tan phi_a)`` is within ``tol`` radians of the other view's are used
    (a longest common subsequence, nearest predictions on ties).

    Returns
    -------
    list of (i, j)
        Index pairs into the a and d lists.
    """
    na, nd = len(phi_a), len(phi_d)
    if na == 0 or nd == 0:
        return []
    rev = kappa < 0
    jd = list(range(nd))[::-1] if rev else list(range(nd))
    want = [(-1 if rev else 1) * int(side_d[j]) for j in jd]
    if na == nd and [int(v) for v in side_a] == want:
        return list(zip(range(na), jd, strict=True))
    pred = np.mod(np.arctan(kappa * np.tan(np.asarray(phi_a, float))), math.pi)
    cost = np.full((na, nd), np.inf)
    for i in range(na):
        for k, j in enumerate(jd):
            dist = abs(pred[i] - phi_d[j])
            dist = min(dist, math.pi - dist)
            if int(side_a[i]) == want[k] and dist <= tol:
                cost[i, k] = dist
    # DP: most matches, then least total distance, keeping the order
    best = [[(0, 0.0)] * (nd + 1) for _ in range(na + 1)]
    for i in range(na - 1, -1, -1):
        for k in range(nd - 1, -1, -1):
            opt = max(best[i + 1][k], best[i][k + 1])
            if math.isfinite(cost[i, k]):
                m = best[i + 1][k + 1]
                opt = max(opt, (m[0] + 1, m[1] - cost[i, k]))
            best[i][k] = opt
    out, i, k = [], 0, 0
    while i < na and k < nd:
        if math.isfinite(cost[i, k]):
            m = best[i + 1][k + 1]
            if best[i][k] == (m[0] + 1, m[1] - cost[i, k]):
                out.append((i, jd[k]))
                i, k = i + 1, k + 1
                continue
        if best[i][k] == best[i + 1][k]:
            i += 1
        else:
            k += 1
    return out
