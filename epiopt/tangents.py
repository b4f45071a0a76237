r"""Epipolar tangents from a point on the horizon to a closed contour.

Coordinates are centred on the principal point, ``(u, v) = (u_pix - u0, v_pix - v0)``
(pixels, u right, v down). For planar motion the epipole lies on the horizon ``v = 0``
and is written homogeneously as ``e = (1, 0, rho)``, ``rho = 1 / de`` (1/pixel), so
``rho = 0`` is the epipole at infinity and ``rho < 0`` an epipole left of the principal
point (``geometry.inverse_displacements``).

Tangency (documentation, :doc:`/geometry`, "Tangency")
    The line through ``e`` and the contour point ``x(s)`` is tangent there iff
    ``det[e, x, x'] = 0``, i.e.

    .. math:: g(s) = -v'(s) + \rho\,(u(s) v'(s) - v(s) u'(s)) = 0,

    smooth in ``rho`` and valid at ``rho = 0`` (where it reads ``v'(s) = 0``).
Label
    ``eta = v / (1 - rho u)`` (pixels): the intercept of the line with the vertical
    through the principal point; the lines through ``e`` are ``l(eta) = (-rho eta, -1,
    eta)`` (homogeneous, centred). ``eta = +-inf`` for the vertical line ``u = 1/rho``.
Outermost tangents
    For a non-convex contour ``g`` has more than two roots; the two that bound the
    contour are the extremes of the direction of the line at ``e`` along the contour.
    It is measured by the angle ``psi(s) = atan2(Y, X)`` of the pair
    ``X = rho^2 (x - e).(x_0 - e)``, ``Y = rho ((x - e) x (x_0 - e))`` (``x_0 = x(0)``),
    written without ``1/rho`` so that it is finite at ``rho = 0``, where it becomes
    ``atan(v - v_0)``; it is a monotone function of the line's angle for a fixed ``rho``
    and ``d psi / ds = 0`` exactly where ``g = 0``. Its winding number around the
    contour is non-zero iff ``e`` is inside the contour (no tangent exists then).
Upper and lower
    Of the two outermost tangent lines, the *upper* one is the line whose unit normal
    pointing towards the contour has the larger v-component: when one line has the
    contour below it (larger v) and the other above, that is the upper one and the
    other the lower one. This is the order of :attr:`TangentSet.outer` and of
    :func:`conic_tangents`. For an upright camera, world-down maps to image +v, so the
    rule follows the tangent planes through the baseline above and below the object
    and pairs the tangents of the two views. The score is continuous as a line turns
    through the vertical (label ``+-inf``); when the contour is straight above or below
    ``e`` both lines have it on the same side and the order is by the slope of the
    lines (it swaps as the contour crosses the vertical through ``e``). The upper
    tangent has the smaller label when the contour and the principal point are on the
    same side of ``e`` (the usual case with a distant epipole), the larger otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize

from .contours import ClosedBSpline
from .errors import ContourError, finite_real

__all__ = [
    "ConicTangents",
    "TangentSet",
    "conic_tangents",
    "label_denominator",
    "tangency",
    "tangency_residual",
    "tangent_labels",
    "tangent_parameters",
]

#: Grid samples per knot span used to bracket the roots of g(s).
SAMPLES_PER_SPAN: int = 32

#: Smallest number of grid samples over the whole contour.
MIN_SAMPLES: int = 1024

#: Largest grid (used only when the epipole is very close to the contour).
MAX_SAMPLES: int = 1 << 20


def _check_rho(rho) -> float:
    return finite_real(rho, "rho", error=ContourError, unit=" (1/pixel; 0 at infinity)")


def _check_pp(principal_point) -> np.ndarray:
    try:
        pp = np.asarray(principal_point, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ContourError(f"principal point must be (u0, v0), got {principal_point!r}") from exc
    if pp.shape != (2,) or not np.all(np.isfinite(pp)):
        raise ContourError(f"principal point must be two finite numbers, got {principal_point!r}")
    return pp


def _describe(rho: float) -> str:
    """Where e is, for messages (no overflow for tiny rho)."""
    if abs(rho) < 1e-300:
        return "at infinity"
    return f"u - u0 = {1.0 / rho:.6g} px"


def tangency(u, v, du, dv, c, s):
    """The epipolar tangency condition ``det[e, x, x'] = -c v' + s (u v' - v u')``.

    The one home of the formula (:doc:`/geometry`, "Tangency"): the line through the contour
    point ``x = (u, v, 1)`` along its tangent ``x' = (u', v', 0)`` passes through the
    horizon epipole ``e = (c, 0, s)`` (homogeneous, centred coordinates) iff it vanishes.
    ``e = (1, 0, rho)`` is the inverse-displacement chart, ``(cos t, 0, sin t)`` the
    estimators' angle chart, ``(w, 0, 1)`` the paper's displacement ``w``. Applied to
    ``(u, v, u'', v'')`` it is the derivative along the contour. Works on floats, numpy
    arrays and CasADi expressions alike.
    """
    return -c * dv + s * (u * dv - v * du)


def label_denominator(u, c, s):
    """``D = c - s u``: the label of the line through ``e = (c, 0, s)`` and ``(u, v)`` is
    ``eta = c v / D`` (its intercept with the vertical through the principal point)."""
    return c - s * u


def tangency_residual(x, dx, rho):
    """Tangency function ``g = -v' + rho (u v' - v u')`` (pixels per unit s).

    Parameters
    ----------
    x, dx : array_like, shape (..., 2)
        Contour points (centred pixels) and their derivatives along the contour.
    rho : float
        Inverse displacement of the epipole on the horizon, 1/pixel.
    """
    x, dx = np.asarray(x, dtype=float), np.asarray(dx, dtype=float)
    return tangency(x[..., 0], x[..., 1], dx[..., 0], dx[..., 1], 1.0, rho)


def tangent_labels(points_centred, rho) -> np.ndarray:
    """Labels ``eta = v / (1 - rho u)`` of the lines through ``e`` and the points (pixels).

    ``+-inf`` (sign of ``v``) for a point on the vertical ``u = 1/rho`` through ``e``.
    """
    x = np.asarray(points_centred, dtype=float)
    den = label_denominator(x[..., 0], 1.0, rho)
    num = x[..., 1]
    out = np.full(np.shape(num), np.inf)
    out = np.where(num < 0, -np.inf, out)
    np.divide(num, den, out=out, where=den != 0)
    return out


def _psi_xy(x, rho, ref):
    """The pair (X, Y) whose angle orders the lines through e (module docstring)."""
    u, v = x[..., 0], x[..., 1]
    u0, v0 = ref
    big_x = (rho * u - 1.0) * (rho * u0 - 1.0) + rho**2 * v * v0
    big_y = rho * (u * v0 - v * u0) + (v - v0)
    return big_x, big_y


def _upper_first(points_c, rho, inside_point) -> np.ndarray:
    """Order (2,) of two tangents through e as (upper, lower); see the module docstring.

    Score of a line: the v-component of its unit normal pointing towards the contour
    (``inside_point``, centred pixels); the upper line has the larger score.
    """
    score = []
    for (u, v) in points_c:
        # l = e x (u, v, 1) = (-rho v, rho u - 1, v), normal (l0, l1)
        n = np.array([-rho * v, rho * u - 1.0])
        side = n @ inside_point + v  # l . (inside, 1): which side the contour is on
        score.append(math.copysign(1.0, side) * n[1] / math.hypot(n[0], n[1]))
    return np.array([0, 1]) if score[0] >= score[1] else np.array([1, 0])


@dataclass(frozen=True)
class TangentSet:
    """All epipolar tangents from ``e = (1, 0, rho)`` to one closed spline contour.

    Attributes
    ----------
    s : ndarray, shape (K,)
        Spline parameters in ``[0, 1)`` of all tangency points (roots of ``g``), sorted.
    points : ndarray, shape (K, 2)
        Tangency points, pixels (not centred).
    labels : ndarray, shape (K,)
        Labels ``eta`` of the tangent lines, centred pixels (``+-inf`` if vertical).
    angles : ndarray, shape (K,)
        The line-direction coordinate ``psi`` (radians, unwrapped along the contour).
    outer : ndarray, shape (2,)
        ``s`` of the two outermost tangents, ordered (upper, lower).
    outer_labels : ndarray, shape (2,)
        Their labels, same order.
    outer_points : ndarray, shape (2, 2)
        Their tangency points, pixels, same order.
    outer_index : ndarray, shape (2,)
        Their positions in ``s``.
    rho : float
        The epipole's inverse displacement, 1/pixel.
    principal_point : ndarray, shape (2,)
        ``(u0, v0)``, pixels.
    """

    s: np.ndarray
    points: np.ndarray
    labels: np.ndarray
    angles: np.ndarray
    outer: np.ndarray
    outer_labels: np.ndarray
    outer_points: np.ndarray
    outer_index: np.ndarray
    rho: float
    principal_point: np.ndarray

    def to_dict(self) -> dict:
        """JSON-ready dictionary (infinite labels become the strings "inf"/"-inf")."""
        def clean(a):
            return [x if math.isfinite(x) else str(x) for x in np.asarray(a, float).ravel()]
        return {
            "s": self.s.tolist(), "points": self.points.tolist(),
            "labels": clean(self.labels), "outer": self.outer.tolist(),
            "outer_labels": clean(self.outer_labels),
            "outer_points": self.outer_points.tolist(), "rho": self.rho,
            "principal_point": self.principal_point.tolist(),
        }


def tangent_parameters(spline: ClosedBSpline, rho, principal_point, *,
                       samples: int | None = None) -> TangentSet:
    """Tangency parameters of every line through the horizon point ``e`` tangent to a spline.

    The roots of ``g(s)`` are bracketed by its sign changes on a uniform grid
    (``max(1024, 32 N)`` samples unless ``samples`` is given) and refined with
    :func:`scipy.optimize.brentq`; a root missed by the grid at an extreme of the line
    direction (a double root) is recovered by maximising ``psi`` locally.

    Parameters
    ----------
    spline : ClosedBSpline
        The contour, pixels.
    rho : float
        ``1 / de`` of the epipole on the horizon, 1/pixel; ``0`` at infinity.
    principal_point : (float, float)
        ``(u0, v0)``, pixels.
    samples : int, optional
        Number of grid samples.

    Returns
    -------
    TangentSet

    Raises
    ------
    ContourError
        If ``e`` is inside the contour or on it (no tangent line), or for bad input.
    """
    if not isinstance(spline, ClosedBSpline):
        raise ContourError(f"expected a ClosedBSpline, got {type(spline).__name__}")
    rho = _check_rho(rho)
    pp = _check_pp(principal_point)
    k = int(samples) if samples is not None else max(MIN_SAMPLES, SAMPLES_PER_SPAN * spline.n_ctrl)
    if k < 16:
        raise ContourError(f"samples must be at least 16, got {k}")

    k0 = k
    while True:
        grid = np.arange(k) / k
        xg = spline.evaluate(grid) - pp
        if rho == 0.0:
            break
        # psi is unwrapped between grid samples: the grid must be fine near e. The
        # distance to e times |rho| is computed without 1/rho (finite for tiny rho).
        dist_h = np.hypot(rho * xg[:, 0] - 1.0, rho * xg[:, 1]).min()
        step = np.max(np.hypot(*(np.roll(xg, -1, axis=0) - xg).T))
        if dist_h >= 2.0 * abs(rho) * step:
            break
        if k == k0:  # the true distance, to stop at once when e is on the contour
            j = int(np.argmin(np.hypot(rho * xg[:, 0] - 1.0, rho * xg[:, 1])))
            res = optimize.minimize_scalar(
                lambda t: float(np.hypot(*(rho * (spline.evaluate(t) - pp) - [1.0, 0.0]))),
                bounds=(grid[j] - 1.0 / k, grid[j] + 1.0 / k), method="bounded",
                options={"xatol": 1e-15})
            dist_h = min(dist_h, float(res.fun))
        if dist_h < 1e-6 * abs(rho) or k >= MAX_SAMPLES:
            raise ContourError(
                f"the epipole (rho = {rho:.6g} 1/px) lies on the contour (within "
                f"{dist_h / abs(rho):.2g} px): tangents are undefined"
            )
        k = min(4 * k, MAX_SAMPLES)
    dxg = spline.evaluate(grid, 1)
    gg = tangency_residual(xg, dxg, rho)
    ref = xg[0]
    bx, by = _psi_xy(xg, rho, ref)
    psi_raw = np.arctan2(by, bx)
    psi = np.unwrap(np.append(psi_raw, psi_raw[0]))
    winding = (psi[-1] - psi[0]) / (2 * np.pi)
    if abs(winding) > 0.5:
        raise ContourError(
            f"the epipole (rho = {rho:.6g} 1/px, {_describe(rho)}) is inside the contour: "
            "no epipolar tangent exists"
        )
    psi = psi[:-1]

    def g_scalar(s):
        x = spline.evaluate(s) - pp
        return float(tangency_residual(x, spline.evaluate(s, 1), rho))

    roots, branch = [], []
    sign = np.sign(gg)
    nxt = np.roll(np.arange(k), -1)
    for i in np.flatnonzero(sign == 0):
        roots.append(grid[i])
        branch.append(i)
    for i in np.flatnonzero(sign * sign[nxt] < 0):
        a, b = grid[i], grid[i] + 1.0 / k
        r = optimize.brentq(g_scalar, a, b, xtol=1e-15, rtol=4 * np.finfo(float).eps)
        roots.append(r)
        branch.append(i)

    def psi_at(s, i):
        x = spline.evaluate(s) - pp
        bx_, by_ = _psi_xy(x, rho, ref)
        d = np.arctan2(by_, bx_) - psi_raw[i]
        return psi[i] + (d + np.pi) % (2 * np.pi) - np.pi

    angles = [float(psi_at(r, i)) for r, i in zip(roots, branch, strict=True)]

    # Extremes of psi are tangents; recover any the sign test missed (double roots).
    tol = 1e-9
    for pick in (np.argmax, np.argmin):
        j = int(pick(psi))
        sgn = 1.0 if pick is np.argmax else -1.0
        best = sgn * max((sgn * a for a in angles), default=-np.inf)
        if angles and sgn * (psi[j] - best) <= tol:
            continue
        lo, hi = grid[j] - 1.0 / k, grid[j] + 1.0 / k
        res = optimize.minimize_scalar(lambda s, j=j, sgn=sgn: -sgn * psi_at(s, j),
                                       bounds=(lo, hi), method="bounded",
                                       options={"xatol": 1e-14})
        roots.append(float(res.x))
        branch.append(j)
        angles.append(float(psi_at(res.x, j)))

    if len(roots) < 2:
        raise ContourError(
            f"found {len(roots)} epipolar tangent(s) for rho = {rho:.6g} 1/px; at least two "
            "exist for an epipole outside a closed contour"
        )
    s = np.mod(np.array(roots, dtype=float), 1.0)
    s[s >= 1.0] = 0.0  # mod of a tiny negative number rounds to 1
    angles = np.array(angles)
    order = np.argsort(s, kind="stable")
    s, angles = s[order], angles[order]
    pts_c = spline.evaluate(s) - pp
    labels = tangent_labels(pts_c, rho)

    i_max, i_min = int(np.argmax(angles)), int(np.argmin(angles))
    if i_max == i_min:
        raise ContourError("degenerate contour: the outermost tangents coincide")
    pair = np.array([i_max, i_min])
    inside = xg.mean(axis=0)
    pair = pair[_upper_first(pts_c[pair], rho, inside)]
    return TangentSet(
        s=s, points=pts_c + pp, labels=labels, angles=angles, outer=s[pair],
        outer_labels=labels[pair], outer_points=pts_c[pair] + pp, outer_index=pair,
        rho=rho, principal_point=pp,
    )


@dataclass(frozen=True)
class ConicTangents:
    """The two exact epipolar tangents from ``e = (1, 0, rho)`` to an ellipse.

    Attributes
    ----------
    points : ndarray, shape (2, 2)
        Tangency points, pixels, ordered (upper, lower).
    labels : ndarray, shape (2,)
        Labels ``eta`` (centred pixels; ``+-inf`` for a vertical line), same order.
    lines : ndarray, shape (2, 3)
        Tangent lines in centred homogeneous coordinates, ``l . (u, v, 1) = 0``.
    """

    points: np.ndarray
    labels: np.ndarray
    lines: np.ndarray


def conic_tangents(conic_matrix, rho, principal_point) -> ConicTangents:
    """Exact epipolar tangents from the horizon point ``e`` to an ellipse.

    The lines through ``e`` are ``l = lam a + mu b`` with ``a = (-rho, 0, 1)`` and
    ``b = (0, -1, 0)`` (label ``eta = lam / mu``); a line is tangent to the conic ``C``
    iff ``l^T C* l = 0`` with the dual conic ``C* = C^{-1}``, a binary quadratic form
    in ``(lam, mu)`` solved through its 2x2 eigen-decomposition (robust at
    ``rho = 0`` and for vertical tangents). The tangency point is the pole ``C* l``.

    Parameters
    ----------
    conic_matrix : array_like, shape (3, 3)
        Symmetric matrix of a real ellipse in pixel coordinates, ``x^T C x = 0``.
    rho : float
        ``1 / de``, 1/pixel (0 at infinity).
    principal_point : (float, float)
        ``(u0, v0)``, pixels.

    Raises
    ------
    ContourError
        If the matrix is not a real non-degenerate ellipse, or ``e`` is inside it or on it.
    """
    rho = _check_rho(rho)
    pp = _check_pp(principal_point)
    try:
        c = np.asarray(conic_matrix, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ContourError(f"conic matrix must be a numeric 3x3 array: {exc}") from exc
    if c.shape != (3, 3) or not np.all(np.isfinite(c)):
        raise ContourError(f"conic matrix must be a finite 3x3 array, got shape {c.shape}")
    t = np.array([[1.0, 0.0, pp[0]], [0.0, 1.0, pp[1]], [0.0, 0.0, 1.0]])
    cc = t.T @ (0.5 * (c + c.T)) @ t  # centred coordinates
    norm = np.linalg.norm(cc)
    if norm == 0:
        raise ContourError("conic matrix is zero")
    cc = cc / norm
    if np.linalg.det(cc[:2, :2]) <= 0:
        raise ContourError("conic is not an ellipse (its 2x2 block is not definite)")
    if cc[0, 0] < 0:
        cc = -cc
    det = np.linalg.det(cc)
    if not det < -1e-14:
        raise ContourError("conic is degenerate or has no real points")
    dual = np.linalg.inv(cc)
    basis = np.array([[-rho, 0.0, 1.0], [0.0, -1.0, 0.0]])  # rows a, b
    m = basis @ dual @ basis.T
    w, q = np.linalg.eigh(0.5 * (m + m.T))
    if not (w[0] < 0.0 < w[1]) or abs(w[0] * w[1]) <= 1e-13 * np.max(np.abs(w)) ** 2:
        raise ContourError(
            f"the epipole (rho = {rho:.6g} 1/px) is inside the conic or on it: "
            "no epipolar tangent exists"
        )
    # w0 y0^2 + w1 y1^2 = 0  ->  y = (sqrt(w1), +-sqrt(-w0))
    coords = np.array([[math.sqrt(w[1]), math.sqrt(-w[0])],
                       [math.sqrt(w[1]), -math.sqrt(-w[0])]]) @ q.T  # rows (lam, mu)
    lines = coords @ basis
    poles = lines @ dual  # C* l (dual symmetric)
    pts_c = poles[:, :2] / poles[:, 2:3]
    lam, mu = coords[:, 0], coords[:, 1]
    # eta = lam / mu; a vertical tangent (mu = 0) gets +-inf from its point's side
    labels = np.where(mu != 0, lam / np.where(mu != 0, mu, 1.0), tangent_labels(pts_c, rho))
    centre = np.linalg.solve(cc[:2, :2], -cc[:2, 2])
    order = _upper_first(pts_c, rho, centre)
    return ConicTangents(points=pts_c[order] + pp, labels=labels[order], lines=lines[order])
