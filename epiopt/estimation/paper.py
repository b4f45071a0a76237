r"""The paper's estimators, Eq. (9) and Eq. (11), in the epipole displacements ``w``.

These are the reproduction: unknown epipole displacements in pixels (centred on the
principal point), epipolar tangents constructed through them, and a cost that sums
distances between constructed lines and the contours. The B-spline parameters ``s``
of the tangency points are decision variables, with the tangency of the line through
the epipole ``(w, 0)`` and ``x(s)`` as an equality constraint,
``((u - w) v' - v u') / |x'| = 0`` (pixels; centred coordinates, not scaled).

Eq. (9), symmetric case (Section 4.1)
    Epipoles ``delta e_a = w`` and ``delta e_d = -w``. For every epipolar tangent ``j``
    (the two outer tangents of each object): the tangent through ``(w, 0)`` in view a
    has slope ``m_a = v_a / (u_a - w)``; the line of opposite slope through ``(-w, 0)``
    in view d (Remark 1) must be the tangent there, and its distance to the contour
    is measured at the contour's tangency point ``x_d(s_d)``:
    ``dist_d = (v_d + m_a (u_d + w)) / sqrt(1 + m_a^2)``. The construction is also
    run from d to a (``m_d = v_d / (u_d + w)``, ``dist_a``). Cost
    ``sum_j dist_a^2 + dist_d^2`` (pixels^2).
Eq. (11), asymmetric case (Section 4.2)
    Epipoles ``delta e_a = w'`` (``w_a``) and ``delta e_d = w`` (``w_d``), slopes
    ``m'_j = v_aj / (u_aj - w')`` and ``m_j = v_dj / (u_dj - w)``. For a pair of
    tangents ``(i, j)`` Eq. (10) says ``m'_i / m'_j = m_i / m_j``: build three of the
    four tangents, draw the fourth with the slope Eq. (10) gives, through its epipole,
    and measure its distance to its contour at the tangency point; cycle through the
    four choices. With one object this is exactly the paper's construction with its
    upper and lower tangents; with several objects every pair of tangents is used (the
    paper's experiment uses "all the four couples of tangent lines" of two objects).

Deviation, stated: the paper's cost is a sum of distances; IPOPT needs a smooth cost,
so the distances are squared (the same exact solutions, zero cost). Nothing else is
"improved": as the epipoles go to infinity (the goal of the servoing) ``w`` grows
without bound, the slopes vanish and the cost flattens (its gradient in ``w`` decays
like ``1 / w^2``), which the benchmark shows.

Parameters ``p = [coeffs_a (per object), coeffs_d (per object), u0, v0]``.
"""

from __future__ import annotations

import itertools

import casadi as ca
import numpy as np

from ..contours import bspline_function as spline_fn
from ..tangents import tangency

__all__ = ["build_paper"]


def _points(n_ctrls, view, s, u0, v0):
    coeffs, pts = [], []
    k2 = 0
    for k, n in enumerate(n_ctrls):
        c = ca.SX.sym(f"c{view}{k}", 2 * n)
        coeffs.append(c)
        for _ in range(2):
            x, dx, _ = spline_fn(n)(s[k2], c)
            pts.append((x[0] - u0, x[1] - v0, dx[0], dx[1]))
            k2 += 1
    return coeffs, pts


def _tangency_w(w, pt):
    u, v, du, dv = pt
    return tangency(u, v, du, dv, w, 1.0) / ca.sqrt(du * du + dv * dv)  # e = (w, 0, 1)


def _dist(pt, w, m):
    """Signed distance (pixels) of the contour point to the line through (w, 0), slope m."""
    u, v = pt[0], pt[1]
    return (v - m * (u - w)) / ca.sqrt(1 + m * m)


def build_paper(variant: str, n_ctrl_a: tuple[int, ...], n_ctrl_d: tuple[int, ...]):
    """The Eq. (9) (``symmetric``) or Eq. (11) (``general``) NLP.

    Returns ``(nlp, lbx, ubx, lbg, ubg, layout)``.
    """
    K = len(n_ctrl_a)
    u0, v0 = ca.SX.sym("u0"), ca.SX.sym("v0")
    s_a = ca.SX.sym("s_a", 2 * K)
    s_d = ca.SX.sym("s_d", 2 * K)
    ca_syms, pa = _points(n_ctrl_a, "a", s_a, u0, v0)
    cd_syms, pd = _points(n_ctrl_d, "d", s_d, u0, v0)
    if variant == "symmetric":
        w = ca.SX.sym("w")
        w_a, w_d = w, -w
        head = [w]
    else:
        w_a, w_d = ca.SX.sym("w_a"), ca.SX.sym("w_d")
        head = [w_a, w_d]
    x = ca.vertcat(*head, s_a, s_d)
    g = [_tangency_w(w_a, q) for q in pa] + [_tangency_w(w_d, q) for q in pd]
    terms = []
    if variant == "symmetric":  # Eq. (9)
        for qa, qd in zip(pa, pd, strict=True):
            m_a = qa[1] / (qa[0] - w_a)
            m_d = qd[1] / (qd[0] - w_d)
            terms.append(_dist(qd, w_d, -m_a))  # opposite slope through -w (Remark 1)
            terms.append(_dist(qa, w_a, -m_d))
    else:  # Eq. (10) and (11)
        m_a = [q[1] / (q[0] - w_a) for q in pa]
        m_d = [q[1] / (q[0] - w_d) for q in pd]
        for i, j in itertools.combinations(range(2 * K), 2):
            terms.append(_dist(pd[j], w_d, m_d[i] * m_a[j] / m_a[i]))
            terms.append(_dist(pd[i], w_d, m_d[j] * m_a[i] / m_a[j]))
            terms.append(_dist(pa[j], w_a, m_a[i] * m_d[j] / m_d[i]))
            terms.append(_dist(pa[i], w_a, m_a[j] * m_d[i] / m_d[j]))
    f = sum(t * t for t in terms)  # Eq. (9) / (11), distances squared
    p = ca.vertcat(*ca_syms, *cd_syms, u0, v0)
    nlp = {"x": x, "p": p, "f": f, "g": ca.vertcat(*g)}
    nh = len(head)
    ng = len(g)
    layout = {"n_head": nh, "K": K, "s_a": slice(nh, nh + 2 * K),
              "s_d": slice(nh + 2 * K, nh + 4 * K), "n_terms": len(terms)}
    return (nlp, np.full(x.numel(), -np.inf), np.full(x.numel(), np.inf), np.zeros(ng),
            np.zeros(ng), layout)
