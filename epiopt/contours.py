r"""Closed (periodic) cubic B-spline contours: fitting, numeric and CasADi evaluation.

An apparent contour is represented, as in the paper's Section 4 ("segmentation and
B-splines representation"), by a closed cubic B-spline with ``N`` control points
``P_0 .. P_{N-1}`` (pixels, image frame ``(u, v)``, u right, v down) on *uniform*
periodic knots:

.. math::

    x(s) = \sum_{j=0}^{N-1} P_j \, \beta_3(N s - j \bmod N), \qquad s \in [0, 1),

with :math:`\beta_3` the centred cardinal cubic B-spline (support ``[-2, 2]``), so that
``P_j`` weighs most at ``s = j / N`` and ``s`` and ``s + 1`` are the same point. The
curve is twice continuously differentiable in ``s`` everywhere.

Because the knots are uniform and fixed by ``N`` alone, the CasADi evaluation
(:func:`casadi_bspline`, :func:`bspline_function`) has one structure per ``N`` and the
control points enter only as the flat parameter vector ``coeffs = [u_0 .. u_{N-1},
v_0 .. v_{N-1}]`` (:attr:`ClosedBSpline.coefficients`): one NLP built for a given ``N``
serves every frame, and the spline parameters ``s`` of the tangency points can be
decision variables. Fits are made on the ladder :data:`N_CTRL_LADDER` so that only a
few NLP structures ever exist.

Fitting (:func:`fit_closed_bspline`) is the least-squares periodic spline of FITPACK
(Dierckx's ``clocur`` through :func:`scipy.interpolate.splprep` with ``per=1`` and
``task=-1``) on the uniform knots, with the data parametrised by normalised chord
length; optional smoothing on the same knots uses :func:`scipy.interpolate.make_splprep`
with ``bc_type="periodic"``.

Numeric evaluation (:meth:`ClosedBSpline.evaluate`) uses :class:`scipy.interpolate.BSpline`
with periodic extrapolation; the CasADi expressions (and the estimator's batched
numpy evaluation, :class:`epiopt.estimation.tangency.ContourSet`) are written from the
uniform cubic basis :func:`bspline_basis`, its one home. The two are independent
implementations of the same curve and agree to about 1e-12 px
(``tests/test_contours.py``).
"""

from __future__ import annotations

import functools
import math
import threading
from collections.abc import Sequence

import casadi as ca
import numpy as np
from scipy import interpolate

from .errors import ContourError
from .geometry import signed_area

__all__ = [
    "MIN_POINTS_PER_CTRL",
    "NOISE_FACTOR",
    "N_CTRL_LADDER",
    "RMS_TARGET",
    "ClosedBSpline",
    "bspline_basis",
    "bspline_function",
    "casadi_bspline",
    "choose_n_ctrl",
    "fit_closed_bspline",
]

#: Numbers of control points a fit may choose from when ``n_ctrl`` is not given; each
#: value is one NLP structure of the estimator.
N_CTRL_LADDER: tuple[int, ...] = (12, 16, 24, 32, 48, 64)

#: Target RMS fit residual in pixels for noise-free contours (see :func:`choose_n_ctrl`).
RMS_TARGET: float = 0.02

#: A ladder value is accepted once its RMS residual is within this factor of the
#: estimated noise level (see :func:`choose_n_ctrl`).
NOISE_FACTOR: float = 1.1

#: A ladder value ``N`` is admissible for automatic choice only when the contour has at
#: least ``MIN_POINTS_PER_CTRL * N`` points (at least two data per knot span).
MIN_POINTS_PER_CTRL: int = 2

#: Smallest number of control points of any closed spline.
MIN_CTRL: int = 4

#: Smallest number of contour points accepted by the fit.
MIN_POINTS: int = 8

#: Smallest isoperimetric quotient ``4 pi A / L^2`` of an accepted contour polygon (a
#: circle has 1, a 1:1000 ellipse about 6e-3); below it the contour has no area.
MIN_ISOPERIMETRIC: float = 1e-4

DEGREE: int = 3

#: 3-point Gauss-Legendre nodes and weights on [-1, 1] (exact for degree 5).
_GAUSS3 = (np.array([-math.sqrt(0.6), 0.0, math.sqrt(0.6)]), np.array([5.0, 8.0, 5.0]) / 9.0)

# scipy's FITPACK wrapper `splprep` keeps module-level work arrays; serialise its calls.
_SPLPREP_LOCK = threading.Lock()


def _knots(n_ctrl: int) -> np.ndarray:
    """The full uniform periodic knot vector ``(j - 3) / N``, ``j = 0 .. N + 6``."""
    return (np.arange(n_ctrl + 2 * DEGREE + 1, dtype=float) - DEGREE) / n_ctrl


def _fitpack_index(n_ctrl: int) -> np.ndarray:
    """Control-point index of each of the ``N + 3`` FITPACK coefficients.

    FITPACK coefficient ``b`` multiplies the basis function centred at ``(b - 1) / N``,
    which is control point ``P_{(b - 1) mod N}`` in the centred convention used here.
    """
    return (np.arange(n_ctrl + DEGREE) - 1) % n_ctrl


def bspline_basis(f, der: int = 0) -> tuple:
    r"""The uniform cubic B-spline basis on one knot span, or its derivative.

    On the span ``[i, i + 1)`` of ``t = N s`` (local parameter ``f = t - i``) the curve
    of the module docstring is ``x = w_0 P_{i-1} + w_1 P_i + w_2 P_{i+1} + w_3 P_{i+2}``
    (indices modulo ``N``) with the weights

    .. math::

        w_0 = \frac{(1 - f)^3}{6}, \quad w_1 = \frac{3 f^3 - 6 f^2 + 4}{6}, \quad
        w_2 = \frac{-3 f^3 + 3 f^2 + 3 f + 1}{6}, \quad w_3 = \frac{f^3}{6},

    the values of :math:`\beta_3` at ``f + 1, f, f - 1, f - 2``. They sum to 1 for
    every ``f``. Derivatives are with respect to ``f``; ``d/ds = N d/df``.

    Parameters
    ----------
    f : float, ndarray, or CasADi SX/MX
        Local parameter(s) in ``[0, 1)`` (the polynomials are valid for any value, but
        are the curve only on the span); arrays are evaluated elementwise.
    der : {0, 1, 2}
        Derivative order with respect to ``f``.

    Returns
    -------
    tuple of 4
        ``(w_0, w_1, w_2, w_3)``, each of the type and shape of ``f``.

    Raises
    ------
    ContourError
        For another derivative order.
    """
    if der == 0:
        return ((1 - f) ** 3 / 6, (3 * f**3 - 6 * f**2 + 4) / 6,
                (-3 * f**3 + 3 * f**2 + 3 * f + 1) / 6, f**3 / 6)
    if der == 1:
        return (-((1 - f) ** 2) / 2, (3 * f**2 - 4 * f) / 2,
                (-3 * f**2 + 2 * f + 1) / 2, f**2 / 2)
    if der == 2:
        return (1 - f, 3 * f - 2, 1 - 3 * f, f)
    raise ContourError(f"derivative order must be 0, 1 or 2, got {der!r}")


@functools.lru_cache(maxsize=128)
def _gauss_matrix(n_ctrl: int, der: int = 0) -> np.ndarray:
    """The curve at the 3-point Gauss-Legendre nodes of every knot span as a matrix:
    ``x = M @ ctrl`` (3 N x N, read-only; derivative ``der`` with respect to ``s``), for
    :attr:`ClosedBSpline.area`. The span sums of :func:`_curve_points`, made once per N."""
    s = ((np.arange(n_ctrl)[:, None] + 0.5 * (_GAUSS3[0][None, :] + 1.0)) / n_ctrl).ravel()
    t = n_ctrl * s
    i = np.floor(t)
    rows = np.arange(s.size)
    m = np.zeros((s.size, n_ctrl))
    for k, wk in enumerate(bspline_basis(t - i, der)):
        np.add.at(m, (rows, (i.astype(int) + k - 1) % n_ctrl), wk * float(n_ctrl) ** der)
    m.setflags(write=False)
    return m


class ClosedBSpline:
    """A closed cubic B-spline on uniform periodic knots, in pixel coordinates.

    Parameters
    ----------
    ctrl : array_like, shape (N, 2)
        Control points ``P_j = (u_j, v_j)``, pixels; ``N >= 4``. ``P_j`` is centred at
        ``s = j / N``.
    rms_residual : float, optional
        RMS distance (pixels) between the fitted data points and the curve at their
        parameters; set by :func:`fit_closed_bspline`, ``None`` otherwise.
    data_parameters : array_like, optional
        The spline parameters ``s_i`` of the fitted data points (chord length).
    noise_floor_px : float, optional
        A lower bound (pixels) of the curve's error along its normal that the fit
        residual does not show: the systematic error of the points' source, such as the
        sub-pixel edges of a rendered image (:data:`epiopt.imaging.EDGE_NOISE_PX`),
        which is smooth along the contour and followed by the fit. Used by the
        estimator's noise model (:func:`epiopt.estimation.uncertainty.contour_noise`);
        ``None``: none known.

    Notes
    -----
    The orientation is whatever ``ctrl`` gives; every spline made by
    :func:`fit_closed_bspline` has positive signed area :attr:`area` in ``(u, v)``
    (the same sign as the shoelace area of its control polygon).
    """

    degree: int = DEGREE

    def __init__(self, ctrl, rms_residual: float | None = None, data_parameters=None,
                 noise_floor_px: float | None = None):
        ctrl = np.array(ctrl, dtype=float)
        if ctrl.ndim != 2 or ctrl.shape[1] != 2:
            raise ContourError(f"control points must have shape (N, 2), got {ctrl.shape}")
        if ctrl.shape[0] < MIN_CTRL:
            raise ContourError(
                f"a closed cubic B-spline needs at least {MIN_CTRL} control points, "
                f"got {ctrl.shape[0]}"
            )
        if not np.all(np.isfinite(ctrl)):
            raise ContourError("control points must be finite (NaN or inf found)")
        ctrl.setflags(write=False)
        self._ctrl = ctrl
        self.rms_residual = None if rms_residual is None else float(rms_residual)
        if noise_floor_px is not None and not (math.isfinite(noise_floor_px)
                                               and noise_floor_px >= 0):
            raise ContourError(f"noise_floor_px must be a number >= 0, got {noise_floor_px!r}")
        self.noise_floor_px = None if noise_floor_px is None else float(noise_floor_px)
        if data_parameters is not None:
            data_parameters = np.array(data_parameters, dtype=float)
            data_parameters.setflags(write=False)
        self.data_parameters = data_parameters
        self._scipy = None  # scipy's BSpline of the curve, made on the first evaluate
        self._samples: dict = {}  # sample(n) by n: the curve does not change

    @property
    def _bspline(self) -> interpolate.BSpline:
        if getattr(self, "_scipy", None) is None:  # (also a spline pickled without it)
            n = self._ctrl.shape[0]
            self._scipy = interpolate.BSpline(
                _knots(n), self._ctrl[_fitpack_index(n)], DEGREE, extrapolate="periodic"
            )
        return self._scipy

    # -- construction ---------------------------------------------------------------
    @classmethod
    def from_coefficients(cls, coeffs) -> ClosedBSpline:
        """The spline of a flat vector ``[u_0 .. u_{N-1}, v_0 .. v_{N-1}]`` (pixels)."""
        c = np.asarray(coeffs, dtype=float).ravel()
        if c.size % 2:
            raise ContourError(f"coefficient vector must have even length 2N, got {c.size}")
        return cls(c.reshape(2, -1).T)

    # -- data -----------------------------------------------------------------------
    @property
    def ctrl(self) -> np.ndarray:
        """Control points, shape (N, 2), pixels (read-only)."""
        return self._ctrl

    @property
    def n_ctrl(self) -> int:
        """Number of control points ``N``."""
        return self._ctrl.shape[0]

    @property
    def coefficients(self) -> np.ndarray:
        """Flat ``(2N,)`` vector ``[u_0 .. u_{N-1}, v_0 .. v_{N-1}]`` (pixels).

        The value to feed the ``coeffs`` parameter of :func:`casadi_bspline` and
        :func:`bspline_function`.
        """
        return self._ctrl.T.ravel().copy()

    @property
    def knots(self) -> np.ndarray:
        """The full uniform periodic knot vector ``(j - 3) / N``, ``j = 0 .. N + 6``."""
        return _knots(self.n_ctrl)

    # -- evaluation -----------------------------------------------------------------
    def evaluate(self, s, der: int = 0) -> np.ndarray:
        """Point or derivative of the curve.

        Parameters
        ----------
        s : float or array_like
            Spline parameter(s); any real value (the curve has period 1).
        der : {0, 1, 2, 3}
            Derivative order: the point ``x(s)`` (pixels) or ``d^k x / ds^k``
            (pixels per unit of ``s`` to the power k).

        Returns
        -------
        ndarray, shape ``np.shape(s) + (2,)``
            ``(u, v)`` components in the image frame.
        """
        if der not in (0, 1, 2, 3):
            raise ContourError(f"derivative order must be 0, 1, 2 or 3, got {der!r}")
        s = np.asarray(s, dtype=float)
        if not np.all(np.isfinite(s)):
            raise ContourError("spline parameter s must be finite")
        return self._bspline(s, nu=der)

    def __call__(self, s, der: int = 0) -> np.ndarray:
        return self.evaluate(s, der)

    def sample(self, n: int) -> np.ndarray:
        """``n`` points at ``s = k / n``, ``k = 0 .. n-1``; shape (n, 2), pixels.

        Evaluated once per ``n`` and kept (a spline's control points are read-only): the
        desired view's contours are sampled at every frame of a loop. Returns a copy.
        """
        n = int(n)
        if n < 1:
            raise ContourError(f"number of samples must be positive, got {n}")
        cache = self.__dict__.setdefault("_samples", {})  # (also a spline pickled without)
        if n not in cache:
            cache[n] = self.evaluate(np.arange(n) / n)
        return cache[n].copy()

    @property
    def area(self) -> float:
        """Signed area enclosed by the curve, pixels^2 (Green's theorem).

        Computed exactly: ``u v' - v u'`` is a polynomial of degree 4 on each knot
        span, integrated by 3-point Gauss-Legendre quadrature.
        """
        n = self.n_ctrl
        x = (_gauss_matrix(n) @ self._ctrl).reshape(n, 3, 2)
        dx = (_gauss_matrix(n, 1) @ self._ctrl).reshape(n, 3, 2)
        integrand = x[..., 0] * dx[..., 1] - x[..., 1] * dx[..., 0]
        return float(0.5 * np.sum(integrand * (0.5 * _GAUSS3[1][None, :] / n)))

    def centroid(self, n: int | None = None) -> np.ndarray:
        """Mean of ``n`` equally spaced curve samples (default ``16 N``), pixels."""
        return self.sample(n or 16 * self.n_ctrl).mean(axis=0)

    def perimeter(self, n: int | None = None) -> float:
        """Length of the curve, pixels (polygon of ``n`` samples, default ``64 N``)."""
        p = self.sample(n or 64 * self.n_ctrl)
        return float(np.sum(np.hypot(*(np.roll(p, -1, axis=0) - p).T)))

    def reversed(self) -> ClosedBSpline:
        """The same curve traversed backwards: ``x_r(s) = x(-s)`` exactly."""
        idx = (-np.arange(self.n_ctrl)) % self.n_ctrl
        return ClosedBSpline(self._ctrl[idx])

    def __repr__(self) -> str:
        res = "" if self.rms_residual is None else f", rms_residual={self.rms_residual:.3g}"
        return f"ClosedBSpline(n_ctrl={self.n_ctrl}{res})"


# ---------------------------------------------------------------------------------------
# Fitting
# ---------------------------------------------------------------------------------------
def _prepare_points(points) -> np.ndarray:
    """Validate an ordered closed polygon; return it positively oriented, shape (M, 2)."""
    try:
        p = np.array(points, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ContourError(f"contour points must be a numeric (M, 2) array: {exc}") from exc
    if p.ndim != 2 or p.shape[1] != 2:
        raise ContourError(f"contour points must have shape (M, 2), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ContourError("contour points must be finite (NaN or inf found)")
    if p.shape[0] > 1 and np.array_equal(p[0], p[-1]):
        p = p[:-1]  # tolerate a closing point that repeats the first
    if p.shape[0] < MIN_POINTS:
        raise ContourError(f"a closed contour needs at least {MIN_POINTS} points, "
                           f"got {p.shape[0]}")
    chords = np.hypot(*(_next(p) - p).T)
    perimeter = float(chords.sum())
    area = signed_area(p)
    if perimeter <= 0.0 or 4.0 * math.pi * abs(area) < MIN_ISOPERIMETRIC * perimeter**2:
        raise ContourError(
            f"contour encloses no area (signed area {area:.3g} px^2 for perimeter "
            f"{perimeter:.3g} px): degenerate or self-overlapping polygon"
        )
    if area < 0.0:
        p = np.concatenate([p[:1], p[:0:-1]])  # reverse, keeping the first point first
    return p


def _next(p: np.ndarray) -> np.ndarray:
    """Each point's successor along the closed polygon: ``numpy.roll(p, -1, axis=0)``
    without its per-call overhead (the loop fits contours at every frame)."""
    return np.concatenate((p[1:], p[:1]))


def _chord_parameters(p: np.ndarray) -> np.ndarray:
    """Normalised chord-length parameters of the closed polygon, ``M + 1`` values, 0..1."""
    chords = np.hypot(*(_next(p) - p).T)
    cum = np.cumsum(chords)
    u = np.concatenate([[0.0], cum / cum[-1]])
    u[-1] = 1.0  # exactly, for FITPACK's bounds checks
    return u


def _lsq_fit(p: np.ndarray, u: np.ndarray, n_ctrl: int) -> tuple[np.ndarray, float]:
    """Least-squares periodic cubic spline on uniform knots (FITPACK clocur).

    Returns the control points (N, 2) and the sum of squared residuals (px^2).
    """
    closed = np.vstack([p, p[:1]])
    with _SPLPREP_LOCK:
        try:
            (tck, _), _, ier, msg = interpolate.splprep(
                closed.T, u=u, k=DEGREE, task=-1, t=_knots(n_ctrl), per=1,
                full_output=1, quiet=1,
            )
        except ValueError as exc:  # FITPACK ier=10: Schoenberg-Whitney violated, ...
            raise ContourError(
                f"least-squares fit with {n_ctrl} control points failed for "
                f"{p.shape[0]} points (some knot spans hold too few data): {exc}"
            ) from exc
    if ier > 0:
        raise ContourError(f"least-squares fit with {n_ctrl} control points failed: {msg}")
    c = np.array(tck[1], dtype=float).T  # (N + 3, 2), the last three wrap the first
    ctrl = c[1 : n_ctrl + 1]
    res = _curve_points(ctrl, u[:-1]) - p
    return ctrl, float(np.sum(res**2))


def _curve_points(ctrl: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Points ``(M, 2)`` of the closed spline of ``ctrl`` at ``s`` in ``[0, 1]`` (pixels).

    The span sum of :func:`bspline_basis`, vectorised over the points; the value of
    :meth:`ClosedBSpline.evaluate` (to rounding) without building the spline.
    """
    n = len(ctrl)
    t = n * s
    i = np.floor(t)
    w = bspline_basis(t - i)
    idx = i.astype(int) - 1
    return sum(wk[:, None] * ctrl[(idx + k) % n] for k, wk in enumerate(w))


def _smooth_fit(p: np.ndarray, u: np.ndarray, n_ctrl: int, ssr: float) -> np.ndarray:
    """FITPACK smoothing spline on the fixed uniform knots with residual ``ssr`` px^2."""
    closed = np.vstack([p, p[:1]])
    knots = _knots(n_ctrl)
    try:
        spl, _ = interpolate.make_splprep(
            closed.T, u=u, k=DEGREE, s=ssr, t=knots, bc_type="periodic"
        )
    except (ValueError, RuntimeWarning) as exc:
        raise ContourError(f"smoothing fit with {n_ctrl} control points failed: {exc}") from exc
    if spl.t.shape != knots.shape or np.max(np.abs(spl.t - knots)) > 1e-12:
        raise ContourError("smoothing fit changed the knots (scipy behaviour changed)")
    c = np.asarray(spl.c, dtype=float)
    c = c.T if c.shape[0] == 2 and c.shape[1] == n_ctrl + DEGREE else c
    return c[1 : n_ctrl + 1]


def _admissible(n_points: int, ladder: Sequence[int]) -> list[int]:
    return [n for n in ladder if MIN_POINTS_PER_CTRL * n <= n_points]


def choose_n_ctrl(points, *, ladder: Sequence[int] = N_CTRL_LADDER,
                  rms_target: float = RMS_TARGET,
                  noise_factor: float = NOISE_FACTOR) -> tuple[int, dict]:
    r"""Number of control points for a contour, chosen from the data.

    Rule
    ----
    1. Admissible values are the ladder values ``N`` with ``M >= 2 N`` (``M`` contour
       points, :data:`MIN_POINTS_PER_CTRL`).
    2. Every admissible value is fitted by least squares; ``r(N)`` is its RMS residual
       (pixels, per point).
    3. The noise level is estimated from the richest admissible fit, corrected for its
       degrees of freedom: :math:`\hat\sigma = r(N_{max}) \sqrt{M / (M - N_{max})}`
       (the expected per-point RMS of white noise left by a fit with ``N`` parameters
       per coordinate is :math:`\sigma \sqrt{(M - N)/M}`).
    4. The choice is the smallest ``N`` with
       :math:`r(N) \le \max(\text{rms\_target}, \text{noise\_factor}\,\hat\sigma)`,
       else :math:`N_{max}`.

    On exact samples of a smooth contour this is the smallest ``N`` that fits to
    ``rms_target`` (0.02 px by default); on noisy contours the smallest ``N`` whose
    model error is small against the noise (about half of it for the default factor).
    The residual, hence ``sigma_hat``, measures the noise normal to the contour (the
    chord-length parametrisation absorbs the tangential part).
    ``experiments/bench_bspline.py`` measures the rule on exact and noisy ellipses.

    Parameters
    ----------
    points : array_like, shape (M, 2)
        Ordered closed polygon, pixels.
    ladder : sequence of int
        Candidate numbers of control points, ascending.
    rms_target : float
        RMS residual (pixels) that is good enough whatever the noise.
    noise_factor : float
        Tolerance factor on the estimated noise level.

    Returns
    -------
    n_ctrl : int
        The chosen number of control points.
    info : dict
        ``{"rms": {N: r(N)}, "noise": sigma_hat, "threshold": ...}`` (pixels).
    """
    p = _prepare_points(points)
    return _choose(p, _chord_parameters(p), ladder, rms_target, noise_factor)[:2]


def _choose(p, u, ladder, rms_target, noise_factor, every: bool = True):
    """The rule of :func:`choose_n_ctrl`: the choice, its record and the fits made.

    With ``every=False`` only the fits the choice needs are made (the richest, then the
    ladder upwards until one is accepted); ``info["rms"]`` then holds those.
    """
    m = p.shape[0]
    ladder = sorted(int(n) for n in ladder)
    cand = _admissible(m, ladder)
    if not cand:
        raise ContourError(
            f"too few contour points ({m}) to choose the number of control points: the "
            f"smallest ladder value {ladder[0]} needs {MIN_POINTS_PER_CTRL * ladder[0]}"
        )
    n_max = cand[-1]
    fits = {n_max: _lsq_fit(p, u, n_max)}
    rms = {n_max: math.sqrt(fits[n_max][1] / m)}
    noise = rms[n_max] * math.sqrt(m / (m - n_max))
    threshold = max(float(rms_target), float(noise_factor) * noise)
    chosen = None
    for n in cand[:-1]:
        fits[n] = _lsq_fit(p, u, n)
        rms[n] = math.sqrt(fits[n][1] / m)
        if chosen is None and rms[n] <= threshold:
            chosen = n
            if not every:
                break
    chosen = n_max if chosen is None else chosen
    fits, rms = {n: fits[n] for n in sorted(fits)}, {n: rms[n] for n in sorted(rms)}
    info = {"rms": rms, "noise": noise, "threshold": threshold, "admissible": cand}
    return chosen, info, fits


def fit_closed_bspline(points, n_ctrl: int | None = None,
                       smoothing: float | str | None = None, *,
                       noise_floor_px: float | None = None) -> ClosedBSpline:
    """Fit a closed cubic B-spline with uniform knots to an ordered closed polygon.

    Parameters
    ----------
    points : array_like, shape (M, 2)
        Contour points in pixels, ordered along the contour, first point not repeated
        (a repeated closing point is dropped). Either orientation: the result always
        has positive signed area in ``(u, v)``; the first point gets ``s = 0``.
    n_ctrl : int, optional
        Number of control points (``>= 4``, and no more than the number of points).
        When ``None`` it is chosen from the data by :func:`choose_n_ctrl` (without
        smoothing) or is the largest admissible ladder value (with smoothing).
    smoothing : float or "auto", optional
        ``None`` (default): plain least squares. A number ``sigma >= 0`` (pixels): the
        FITPACK smoothing spline on the same uniform knots whose RMS residual is
        ``sigma`` (sum of squared residuals ``M sigma^2``), minimising the jumps of
        the third derivative; when the least-squares fit already has a residual of at
        least ``sigma`` it is returned unchanged. ``"auto"``: ``sigma`` is the noise
        level estimated as in :func:`choose_n_ctrl`. (With chord-length parameters the
        residual measures the noise normal to the contour: the tangential part is
        absorbed by the parametrisation.)
    noise_floor_px : float, optional
        The points' source's error that the residual does not show
        (:attr:`ClosedBSpline.noise_floor_px`), kept on the spline.

    Returns
    -------
    ClosedBSpline
        With :attr:`~ClosedBSpline.rms_residual` (pixels) and the data parameters
        (normalised chord length).

    Raises
    ------
    ContourError
        For NaN/inf points, fewer than 8 points, a polygon without area, too few
        points for ``n_ctrl``, or a failed fit.
    """
    p = _prepare_points(points)
    m = p.shape[0]
    u = _chord_parameters(p)
    if n_ctrl is not None:
        if isinstance(n_ctrl, bool) or int(n_ctrl) != n_ctrl:
            raise ContourError(f"n_ctrl must be an integer, got {n_ctrl!r}")
        n_ctrl = int(n_ctrl)
        if n_ctrl < MIN_CTRL:
            raise ContourError(f"n_ctrl must be at least {MIN_CTRL}, got {n_ctrl}")
        if n_ctrl > m:
            raise ContourError(f"{m} contour points are too few for {n_ctrl} control points")

    if smoothing is None:
        if n_ctrl is None:
            n_ctrl, _, fits = _choose(p, u, N_CTRL_LADDER, RMS_TARGET, NOISE_FACTOR,
                                      every=False)
            ctrl, ssr = fits[n_ctrl]
        else:
            ctrl, ssr = _lsq_fit(p, u, n_ctrl)
    else:
        if isinstance(smoothing, str):
            if smoothing != "auto":
                raise ContourError(f"smoothing must be a number or 'auto', got {smoothing!r}")
            sigma = _choose(p, u, N_CTRL_LADDER, RMS_TARGET, NOISE_FACTOR,
                            every=False)[1]["noise"]
        else:
            sigma = float(smoothing)
            if not math.isfinite(sigma) or sigma < 0:
                raise ContourError(f"smoothing must be a finite number >= 0, got {smoothing}")
        if n_ctrl is None:
            cand = _admissible(m, N_CTRL_LADDER)
            if not cand:
                raise ContourError(f"too few contour points ({m}) for the smallest ladder "
                                   f"value {N_CTRL_LADDER[0]}")
            n_ctrl = cand[-1]
        ctrl, ssr = _lsq_fit(p, u, n_ctrl)
        target = m * sigma**2
        if ssr < target * (1.0 - 1e-3):
            ctrl = _smooth_fit(p, u, n_ctrl, target)
            ssr = float(np.sum((ClosedBSpline(ctrl).evaluate(u[:-1]) - p) ** 2))

    spline = ClosedBSpline(ctrl, rms_residual=math.sqrt(ssr / m), data_parameters=u[:-1],
                           noise_floor_px=noise_floor_px)
    if not spline.area > 0.0:
        raise ContourError(
            f"fitted spline has non-positive area {spline.area:.3g} px^2: the contour is "
            "degenerate for this number of control points"
        )
    return spline


# ---------------------------------------------------------------------------------------
# CasADi evaluation
# ---------------------------------------------------------------------------------------
def _casadi_expressions(s, coeffs, n_ctrl: int) -> tuple:
    """Point and first two derivatives (2x1 each) of the closed spline at ``s``.

    The knot span is found with ``floor`` (derivative zero almost everywhere) and the
    four active control points are picked by a 0/1 mask over the N spans, so the
    expression has a fixed structure for a given N and is a polynomial in ``s`` on each
    span (C2 across spans). Exact for any real ``s``.
    """
    n = n_ctrl
    t = n * s
    i = ca.floor(t)
    f = t - i                            # local parameter in [0, 1)
    idx = i - n * ca.floor(i / n)        # span index modulo N, an exact integer value
    mask = idx == ca.DM(np.arange(n, dtype=float))  # N x 1, one entry is 1
    cu, cv = coeffs[:n], coeffs[n:]
    sel_u, sel_v = [], []
    for m in range(4):
        perm = [int(j) for j in (np.arange(n) + m - 1) % n]
        sel_u.append(ca.dot(mask, cu[perm]))
        sel_v.append(ca.dot(mask, cv[perm]))
    out = []
    for der in range(3):
        w = bspline_basis(f, der)
        scale = float(n) ** der          # d/ds = N d/df
        xu = scale * sum(wk * qk for wk, qk in zip(w, sel_u, strict=True))
        xv = scale * sum(wk * qk for wk, qk in zip(w, sel_v, strict=True))
        out.append(ca.vertcat(xu, xv))
    return tuple(out)


def _check_n_ctrl(n_ctrl) -> int:
    if isinstance(n_ctrl, bool) or int(n_ctrl) != n_ctrl or int(n_ctrl) < MIN_CTRL:
        raise ContourError(f"n_ctrl must be an integer >= {MIN_CTRL}, got {n_ctrl!r}")
    return int(n_ctrl)


@functools.cache
def _bspline_function(n_ctrl: int) -> ca.Function:
    s = ca.SX.sym("s")
    coeffs = ca.SX.sym("coeffs", 2 * n_ctrl)
    x, dx, ddx = _casadi_expressions(s, coeffs, n_ctrl)
    return ca.Function(
        f"closed_bspline_{n_ctrl}", [s, coeffs], [x, dx, ddx],
        ["s", "coeffs"], ["x", "dx", "ddx"],
    )


def bspline_function(n_ctrl: int) -> ca.Function:
    """CasADi Function of the closed cubic spline with ``n_ctrl`` control points.

    Named ``"closed_bspline_<N>"``; inputs ``s`` (1x1, any real, period 1) and
    ``coeffs`` (2N x 1, ``[u_0 .. u_{N-1}, v_0 .. v_{N-1}]`` pixels, see
    :attr:`ClosedBSpline.coefficients`); outputs ``x`` (2x1 point, pixels), ``dx`` and
    ``ddx`` (2x1, first and second derivatives with respect to ``s``). Built once per
    ``N`` (cached) from SX; call it with numbers, SX or MX. Twice (indeed infinitely)
    differentiable in ``s`` within each knot span and C2 across spans, so IPOPT's exact
    Hessian applies with ``s`` a decision variable and ``coeffs`` a parameter.
    """
    return _bspline_function(_check_n_ctrl(n_ctrl))


def casadi_bspline(s, coeffs, n_ctrl: int, der: int = 0):
    """CasADi expression of the closed spline point or derivative at ``s``.

    Parameters
    ----------
    s : SX, MX, DM or float
        Scalar spline parameter (any real value; period 1).
    coeffs : SX, MX, DM or array_like, 2N x 1
        ``[u_0 .. u_{N-1}, v_0 .. v_{N-1}]`` in pixels; typically an NLP parameter.
    n_ctrl : int
        Number of control points ``N`` (fixes the expression's structure).
    der : {0, 1, 2}
        Derivative order with respect to ``s``.

    Returns
    -------
    SX, MX or DM, 2x1
        ``x(s)`` (pixels) or ``d^k x / ds^k``; the same curve as
        :meth:`ClosedBSpline.evaluate`. SX inputs give an inline SX expression, MX
        inputs a call of the cached :func:`bspline_function`.
    """
    n = _check_n_ctrl(n_ctrl)
    if der not in (0, 1, 2):
        raise ContourError(f"derivative order must be 0, 1 or 2, got {der!r}")
    if not isinstance(coeffs, (ca.SX, ca.MX, ca.DM)):
        coeffs = ca.DM(np.asarray(coeffs, dtype=float).reshape(-1, 1))
    if coeffs.numel() != 2 * n:
        raise ContourError(f"coeffs must have 2 * n_ctrl = {2 * n} entries, got "
                           f"{coeffs.numel()}")
    if coeffs.size2() != 1:
        coeffs = ca.vec(coeffs) if coeffs.size1() == 1 else coeffs
        if coeffs.size2() != 1:
            raise ContourError(f"coeffs must be a column vector, got {coeffs.shape}")
    if isinstance(s, (ca.SX, ca.MX, ca.DM)) and s.numel() != 1:
        raise ContourError(f"s must be a scalar, got shape {s.shape}")
    return bspline_function(n)(s, coeffs)[der]
