r"""The default NLP form: homogeneous horizon epipoles, labels cross-multiplied.

Unknowns (:doc:`/geometry`, "Epipoles on the horizon" and "The label scale")
----------------------------------------------------------------------------
The epipole of each view is the homogeneous horizon point ``e = (cos t, 0, sin t)``
in centred coordinates scaled by a pixel scale ``L`` (a parameter; the focal length
when it is known): ``tan t = L rho`` with ``rho = 1 / de`` the inverse displacement.
``t = 0`` is the epipole at infinity (the goal of the servoing, where the paper's
``w`` diverges) and ``t = +-pi/2`` the epipole at the principal point (aligned
cameras, where ``rho`` diverges): both are ordinary points of this chart, and ``t`` is,
for ``L = fu``, the angle of the baseline from the image plane. The other unknowns are
the label scale ``kappa'`` (``eta_d = kappa' eta_a`` in the labels of
:mod:`epiopt.estimation.labels`; ``kappa' = p cos t_a / cos t_d``) and the B-spline
parameters ``s`` of the tangency points, two (the outer tangents) per object and view,
and those of the pairs of corresponding inner tangencies of non-convex contours, when
the structure has any (``build_default(..., inner=...)``; the estimator finds them,
:meth:`~epiopt.estimation.tangency.ContourSet.inner_pairs`), each pair with the same
tangency equalities and label terms as an outer tangent's.

With centred, scaled contour coordinates ``x(s) = (u, v)``, ``x'(s) = (u', v')``:

* tangency, one equality per tangency point,
  ``g(s) = det[e, x, x'] / |x'| = (-cos t v' + sin t (u v' - v u')) / |x'| = 0``
  (:doc:`/geometry`, "Tangency", multiplied by ``cos t``; normalised by the speed);
* objective ``J = sum_j (b_j - kappa' a_j)^2 / sum_j (b_j^2 + kappa'^2 a_j^2)`` with
  ``b_j = v_dj D_aj``, ``a_j = v_aj D_dj``, ``D = cos t - u sin t``: the label
  mismatch ``eta_dj - kappa' eta_aj`` cross-multiplied by ``D_aj D_dj`` (no division by
  ``D``, which vanishes for a vertical tangent; no logarithm of a label, whose sign
  changes when an object straddles the horizon), normalised to be scale-free (0 at an
  exact solution, at most 1; Eq. (10) in label form).

Variants
--------
``general``
    ``x = [t_a, t_d, kappa', s_a, s_d]``. No bounds: a purely equality-constrained
    NLP, on which IPOPT takes plain Newton steps (no barrier, few iterations). The
    sign of ``kappa'`` (that of ``p``) is set by the pairing of the tangents in the
    start and checked on the solution.
``calibrated``
    as general plus ``kappa'^2 (cos^2 t_d + phi^2 sin^2 t_d) - (cos^2 t_a + phi^2
    sin^2 t_a) = 0`` with ``phi = fu / L`` a parameter: the label scale for a known focal
    length, ``|kappa| = sqrt((1 + fu^2 rho_a^2) / (1 + fu^2 rho_d^2))`` of
    :doc:`/geometry` ("The label scale"; ``fv`` cancels) in this chart. With ``L = fu`` it is
    ``kappa'^2 = 1``. Checked against exact conics in the tests.
``symmetric`` (the paper's Eq. (9) in this form)
    ``x = [t, s_a, s_d]`` with ``t_a = t``, ``t_d = -t`` (``rho_d = -rho_a``) and
    ``kappa' = 1`` (Remark 1: opposite slopes through opposite epipoles give equal
    labels).

Parameters ``p = [coeffs_a (per object), coeffs_d (per object), u0, v0, L, phi]``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..contours import bspline_function as spline_fn
from ..tangents import label_denominator, tangency

__all__ = ["KAPPA_MAX", "KAPPA_MIN", "build_default"]

#: Range of ``|kappa'|`` of an accepted solution and of a start.
KAPPA_MIN, KAPPA_MAX = 1e-4, 1e4


def _points(n_ctrls: tuple[int, ...], view: str, s: ca.SX, u0, v0, L,
            inner: tuple[int, ...] = (), s_in: ca.SX | None = None):
    """Coefficient symbols and scaled point/derivative expressions of one view: the two
    outer tangency points of every object, then the inner ones (object ``inner[m]`` at
    ``s_in[m]``)."""
    coeffs, pts = [], []
    k2 = 0
    for k, n in enumerate(n_ctrls):
        c = ca.SX.sym(f"c{view}{k}", 2 * n)
        coeffs.append(c)
        for _ in range(2):  # the two outer tangents of object k
            x, dx, _ = spline_fn(n)(s[k2], c)
            pts.append(((x[0] - u0) / L, (x[1] - v0) / L, dx[0] / L, dx[1] / L))
            k2 += 1
    for m, k in enumerate(inner):
        x, dx, _ = spline_fn(n_ctrls[k])(s_in[m], coeffs[k])
        pts.append(((x[0] - u0) / L, (x[1] - v0) / L, dx[0] / L, dx[1] / L))
    return coeffs, pts


def _tangency(ce, se, pt):
    u, v, du, dv = pt
    return tangency(u, v, du, dv, ce, se) / ca.sqrt(du * du + dv * dv)


def build_default(variant: str, n_ctrl_a: tuple[int, ...], n_ctrl_d: tuple[int, ...],
                  inner: tuple[int, ...] = ()):
    """The default-form NLP of a variant; returns ``(nlp, lbx, ubx, lbg, ubg, layout)``.

    ``inner``: the object of each corresponding pair of inner epipolar tangencies
    (:meth:`~epiopt.estimation.tangency.ContourSet.pencil_extrema`), whose parameters
    ``s_ai``, ``s_di`` are unknowns after ``s_d``, with the tangency equalities and
    label terms of the outer ones. ``()``: the outer tangents only.
    """
    K = len(n_ctrl_a)
    M = len(inner)
    u0, v0, L, phi = (ca.SX.sym(n) for n in ("u0", "v0", "L", "phi"))
    s_a = ca.SX.sym("s_a", 2 * K)
    s_d = ca.SX.sym("s_d", 2 * K)
    s_ai = ca.SX.sym("s_ai", M)
    s_di = ca.SX.sym("s_di", M)
    ca_syms, pa = _points(n_ctrl_a, "a", s_a, u0, v0, L, inner, s_ai)
    cd_syms, pd = _points(n_ctrl_d, "d", s_d, u0, v0, L, inner, s_di)
    if variant == "symmetric":
        t = ca.SX.sym("t")
        t_a, t_d, kappa = t, -t, 1.0
        head = [t]
    else:
        t_a, t_d, kappa = ca.SX.sym("t_a"), ca.SX.sym("t_d"), ca.SX.sym("kappa")
        head = [t_a, t_d, kappa]
    x = ca.vertcat(*head, s_a, s_d, s_ai, s_di) if M else ca.vertcat(*head, s_a, s_d)
    ca_, sa_ = ca.cos(t_a), ca.sin(t_a)
    cd_, sd_ = ca.cos(t_d), ca.sin(t_d)
    g = [_tangency(ca_, sa_, q) for q in pa] + [_tangency(cd_, sd_, q) for q in pd]
    if variant == "calibrated":
        g.append(kappa**2 * (cd_**2 + phi**2 * sd_**2) - (ca_**2 + phi**2 * sa_**2))
    num, den = 0, 0
    for qa, qd in zip(pa, pd, strict=True):
        D_a = label_denominator(qa[0], ca_, sa_)
        D_d = label_denominator(qd[0], cd_, sd_)
        b = qd[1] * D_a
        a = qa[1] * D_d
        num += (b - kappa * a) ** 2
        den += b * b + kappa**2 * a * a
    f = num / den  # Eq. (10) in label form, scale-free
    p = ca.vertcat(*ca_syms, *cd_syms, u0, v0, L, phi)
    nlp = {"x": x, "p": p, "f": f, "g": ca.vertcat(*g)}
    nh = len(head)
    ng = len(g)
    layout = {"n_head": nh, "K": K, "s_a": slice(nh, nh + 2 * K),
              "s_d": slice(nh + 2 * K, nh + 4 * K), "n_terms": 2 * K + M,
              "inner": tuple(inner), "s_ai": slice(nh + 4 * K, nh + 4 * K + M),
              "s_di": slice(nh + 4 * K + M, nh + 4 * K + 2 * M)}
    return (nlp, np.full(x.numel(), -np.inf), np.full(x.numel(), np.inf), np.zeros(ng),
            np.zeros(ng), layout)
