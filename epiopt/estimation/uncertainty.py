r"""First-order statistics of an estimate: contour noise, weighted residuals, covariance.

The label form of the epipolar tangency (:mod:`epiopt.estimation.labels`): in the scaled
centred coordinates of :mod:`epiopt.estimation.charts`, with the epipole of a view
``e = (cos t, 0, sin t)`` and a tangency point ``x = (u, v)``, the line through ``e``
and ``x`` has the label ``eta = v / D`` with ``D = cos t - u sin t`` (its intercept with
the vertical through the principal point, up to the factor ``cos t``). Corresponding
epipolar tangents of the two views satisfy ``eta_d = kappa' eta_a`` (Eq. (10) in label
form), so tangent pair ``j`` has the residual

    r_j = v_dj / D_dj - kappa' v_aj / D_aj .

Noise model
    Each contour is a closed B-spline fitted to noisy points. The curve's error along
    its normal has a standard deviation ``sigma`` (:func:`contour_noise`), a calibrated
    multiple of the fit's own RMS residual (bounded below by a floor). Moving a contour
    by ``dn`` along its normal moves a tangent's label by ``grad(eta) . n dn`` (to first
    order the tangency point slides along the contour, where the label is stationary),
    so

    var(r_j) = sigma_d^2 (G_dj / D_dj^2)^2 + kappa'^2 sigma_a^2 (G_aj / D_aj^2)^2,
    G = v sin(t) n_u + D n_v .

    The weighted residuals ``w_j = r_j / sqrt(var(r_j))`` are independent standard
    normals at the truth: ``chi2 = sum w_j^2`` follows a chi-square law with
    ``2 K + M - p`` degrees of freedom (``K`` objects, two outer tangents each, and
    ``M`` pairs of inner tangencies of non-convex contours; ``p`` = 3 unknowns
    ``(t_a, t_d, kappa')`` in the general variant, 2 calibrated, 1 symmetric).

Estimate and covariance
    The label is stationary along the contour at a tangency point, so the residuals'
    derivatives with respect to the unknowns are their partial derivatives at fixed
    tangency points. :func:`statistics` linearises the weighted residuals at the NLP's
    minimum: the least-squares step of the linear model is the maximum-likelihood correction under
    this noise, the residual it leaves is the minimum of ``chi2``. It returns that
    ``chi2``, the covariance ``(J^T J)^{-1}`` of the unknowns (scaled by ``chi2 / dof``
    when that exceeds 1: contour errors larger than the noise model) and the standard
    deviation of each view's baseline direction in degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..tangents import label_denominator
from .charts import canonical_t, rho_from_t


def chi2_quantile(level: float, dof: int) -> float:
    """The ``level`` quantile of a chi-square law with ``dof`` degrees of freedom.

    ``scipy.special.chdtri`` (the inverse of the upper tail): the same number as
    ``scipy.stats.chi2.ppf`` to the last digits or so, without importing ``scipy.stats``,
    which costs a fresh process about 0.2 s.
    """
    from scipy.special import chdtri

    return float(chdtri(dof, 1.0 - level))

__all__ = ["Statistics", "contour_noise", "statistics", "weighted_residuals"]

#: Smallest ``|D|`` (scaled) of a usable tangent: a tangent through the principal point's
#: vertical has an infinite label, and no first-order variance.
_MIN_D = 1e-9


def contour_noise(spline, *, floor_px: float, factor: float) -> float:
    """Standard deviation (pixels) of a fitted contour's error along its normal.

    ``sigma = max(floor, factor * rms)`` with ``rms`` the fit's RMS residual
    (:attr:`ClosedBSpline.rms_residual`) and ``floor`` the larger of ``floor_px`` and the
    spline's own :attr:`~epiopt.contours.ClosedBSpline.noise_floor_px` (the error of its
    points' source that the residual does not show: the sub-pixel edges of an image).
    The errors of contour points found on a smoothed image are correlated along the
    contour and partly systematic (the sub-pixel edge bias), so the fit does not average
    them away: the curve's error is of the order of the residual itself, not of
    ``rms sqrt(n_ctrl / m)`` as for independent noise; ``factor`` is calibrated on
    rendered images (``EstimatorOptions.noise_factor``). A spline made without a fit
    (no residual) has the floor.
    """
    floor = max(float(floor_px), getattr(spline, "noise_floor_px", None) or 0.0)
    rms = getattr(spline, "rms_residual", None)
    if rms is None or not math.isfinite(rms):
        return floor
    return float(max(floor, factor * rms))


@dataclass
class Statistics:
    """First-order statistics of one minimum.

    Attributes
    ----------
    t_a, t_d, kappa_prime : float
        The linearised maximum-likelihood unknowns (canonical chart, see :mod:`.charts`).
    s_a, s_d : (K, 2) arrays
        The tangency parameters of the minimum the statistics were taken at.
    chi2 : float
        Sum of squared weighted residuals.
    dof : int
        Its degrees of freedom, ``2 K + M - p`` (``M`` pairs of inner tangencies).
    std_deg : (float, float)
        Standard deviation of the baseline direction in views a and d, degrees (with the
        focal length given to :func:`statistics`); NaN where the covariance is singular.
    cov : (p, p) array
        Covariance of the unknowns (``t_a, t_d, kappa'`` of the variant).
    residuals : (2K + M,) array
        The weighted residuals ``w_j``.
    """

    t_a: float
    t_d: float
    kappa_prime: float
    s_a: np.ndarray
    s_d: np.ndarray
    chi2: float
    dof: int
    std_deg: tuple[float, float]
    cov: np.ndarray
    residuals: np.ndarray

    def rho(self, scale: float) -> tuple[float, float]:
        """``(rho_a, rho_d)`` in 1/pixel for the chart's pixel scale."""
        return float(rho_from_t(self.t_a, scale)), float(rho_from_t(self.t_d, scale))


def _unknowns(variant: str, t_a: float, t_d: float, kappa: float) -> np.ndarray:
    if variant == "symmetric":
        return np.array([t_a])
    if variant == "calibrated":
        return np.array([t_a, t_d])
    return np.array([t_a, t_d, kappa])


def _expand(variant: str, th: np.ndarray, phi: float, kappa_sign: float):
    """``(t_a, t_d, kappa', dkappa'/dth)`` of a variant's unknowns ``th``."""
    if variant == "symmetric":
        return th[0], -th[0], 1.0, np.zeros(1)
    if variant == "calibrated":
        t_a, t_d = th
        qa = math.cos(t_a) ** 2 + phi**2 * math.sin(t_a) ** 2
        qd = math.cos(t_d) ** 2 + phi**2 * math.sin(t_d) ** 2
        k = kappa_sign * math.sqrt(qa / qd)  # the calibrated label scale of nlp.py
        dk = k * (phi**2 - 1.0) * np.array([math.sin(t_a) * math.cos(t_a) / qa,
                                            -math.sin(t_d) * math.cos(t_d) / qd])
        return t_a, t_d, k, dk
    return th[0], th[1], th[2], np.array([0.0, 0.0, 1.0])


def _residuals(cs, variant, th, phi, kappa_sign, sigma_a, sigma_d, s_a, s_d, inner=None):
    """Weighted residuals and their Jacobian at fixed tangency parameters.

    ``inner = (objects, s_ai, s_di)``: pairs of inner tangencies after the outer ones.
    """
    K = cs.K
    t_a, t_d, k, dk = _expand(variant, th, phi, kappa_sign)
    obj = np.repeat(np.arange(K), 2)
    sa_all, sd_all = np.ravel(s_a), np.ravel(s_d)
    if inner is not None and len(inner[0]):
        obj = np.concatenate([obj, np.asarray(inner[0], dtype=int)])
        sa_all = np.concatenate([sa_all, np.ravel(inner[1])])
        sd_all = np.concatenate([sd_all, np.ravel(inner[2])])
    n_pts = obj.size
    if n_pts == 2 * K:  # the outer tangency points alone (kept by the contour set)
        jet = cs.outer_jet(sa_all, sd_all, 1)
    else:
        jet = cs.jet(np.concatenate([obj, obj + K]), np.concatenate([sa_all, sd_all]), 1)
    x, dx = jet[0], jet[1]
    n = np.column_stack([dx[:, 1], -dx[:, 0]])
    n /= np.maximum(np.hypot(n[:, 0], n[:, 1]), 1e-300)[:, None]
    xa, xd = x[:n_pts], x[n_pts:]
    na, nd = n[:n_pts], n[n_pts:]
    ca_, sa_ = math.cos(t_a), math.sin(t_a)
    cd_, sd_ = math.cos(t_d), math.sin(t_d)
    Da = label_denominator(xa[:, 0], ca_, sa_)
    Dd = label_denominator(xd[:, 0], cd_, sd_)
    if np.any(np.abs(Da) < _MIN_D) or np.any(np.abs(Dd) < _MIN_D):
        return None
    eta_a, eta_d = xa[:, 1] / Da, xd[:, 1] / Dd
    r = eta_d - k * eta_a
    Ga = xa[:, 1] * sa_ * na[:, 0] + Da * na[:, 1]
    Gd = xd[:, 1] * sd_ * nd[:, 0] + Dd * nd[:, 1]
    sa_pt = np.asarray(sigma_a, dtype=float)[obj]
    sd_pt = np.asarray(sigma_d, dtype=float)[obj]
    var = (sd_pt * Gd / Dd**2) ** 2 + (k * sa_pt * Ga / Da**2) ** 2
    sd_r = np.sqrt(np.maximum(var, 1e-300))
    # partial derivatives at fixed tangency points (the label is stationary along the
    # contour there); dD/dt = -sin t - u cos t
    dr_dta = k * xa[:, 1] * (-sa_ - xa[:, 0] * ca_) / Da**2
    dr_dtd = -xd[:, 1] * (-sd_ - xd[:, 0] * cd_) / Dd**2
    dr_dk = -eta_a
    if variant == "symmetric":
        J = (dr_dta - dr_dtd)[:, None]
    elif variant == "calibrated":
        J = np.column_stack([dr_dta, dr_dtd]) + np.outer(dr_dk, dk)
    else:
        J = np.column_stack([dr_dta, dr_dtd, dr_dk])
    return r / sd_r, J / sd_r[:, None], (t_a, t_d, k)


def weighted_residuals(cs, variant: str, t_a: float, t_d: float, kappa_prime: float, s_a,
                       s_d, *, sigma_a, sigma_d, phi: float, inner=None) -> np.ndarray | None:
    """The weighted residuals ``w_j`` (module docstring) at given unknowns and tangency
    parameters: the outer tangents' ``2 K`` (object by object), then one per pair of
    ``inner = (objects, s_ai, s_di)``. None where a tangent has no first-order variance.
    Arguments as for :func:`statistics` (``sigma_a``, ``sigma_d`` in pixels)."""
    out = _residuals(cs, variant, _unknowns(variant, t_a, t_d, kappa_prime), phi,
                     math.copysign(1.0, kappa_prime), np.asarray(sigma_a, float) / cs.L,
                     np.asarray(sigma_d, float) / cs.L, np.asarray(s_a, float),
                     np.asarray(s_d, float), inner)
    return None if out is None else out[0]


def _direction_std_deg(t: float, var_t: float, scale: float, fu: float) -> float:
    """Standard deviation of ``atan(fu rho)`` (degrees) for ``rho = tan(t) / scale``."""
    if not (math.isfinite(var_t) and var_t >= 0):
        return math.nan
    # d atan(fu tan(t) / L) / dt = (fu / L) sec^2 t / (1 + (fu/L)^2 tan^2 t)
    g = fu / scale
    c, s = math.cos(t), math.sin(t)
    deriv = g / (c * c + g * g * s * s)
    return math.degrees(abs(deriv) * math.sqrt(var_t))


def statistics(cs, variant: str, t_a: float, t_d: float, kappa_prime: float, s_a, s_d, *,
               sigma_a, sigma_d, phi: float, fu: float, inner=None
               ) -> Statistics | None:
    """First-order statistics of one minimum and its linearised maximum-likelihood point.

    Parameters
    ----------
    cs : ContourSet
        The contours of the solve (scaled coordinates, scale ``cs.L``).
    variant : {"general", "calibrated", "symmetric"}
    t_a, t_d, kappa_prime, s_a, s_d
        The minimum found by the NLP (canonical chart, tangency parameters (K, 2)).
    sigma_a, sigma_d : (K,) arrays
        Contour noise of each object in each view (:func:`contour_noise`), pixels.
    phi : float
        ``fu / L`` of the calibrated variant (unused by the others).
    fu : float
        Focal length (pixels) used to express the baseline directions' standard
        deviation in degrees (the known one, or the one the minimum implies).
    inner : (objects, s_ai, s_di) or None
        Corresponding inner tangencies (:meth:`.ContourSet.inner_pairs`): the object of
        each pair and its parameters in both views; each pair adds one residual and one
        degree of freedom.

    Returns
    -------
    Statistics or None
        None when a tangent is vertical through the principal point's line (no
        first-order label variance).
    """
    sig_a = np.asarray(sigma_a, dtype=float) / cs.L
    sig_d = np.asarray(sigma_d, dtype=float) / cs.L
    kappa_sign = math.copysign(1.0, kappa_prime)
    th = _unknowns(variant, t_a, t_d, kappa_prime)
    s_a, s_d = np.asarray(s_a, float), np.asarray(s_d, float)
    out = _residuals(cs, variant, th, phi, kappa_sign, sig_a, sig_d, s_a, s_d, inner)
    if out is None:
        return None
    w, J, (ta, td, k) = out
    p = J.shape[1]
    dof = w.size - p
    JtJ = J.T @ J
    try:
        cov = np.linalg.inv(JtJ) if np.linalg.cond(JtJ) < 1e14 else np.full((p, p), np.nan)
    except np.linalg.LinAlgError:
        cov = np.full((p, p), np.nan)
    # the minimum of chi2 to first order about this point: the part of the weighted
    # residuals that no change of the unknowns removes; the step is the linearised
    # maximum-likelihood correction of the unknowns
    step, *_ = np.linalg.lstsq(J, -w, rcond=None)
    if not np.all(np.isfinite(step)):
        step = np.zeros(p)
    chi2 = float(np.sum((w + J @ step) ** 2))
    if dof >= 1 and chi2 > dof:
        # residuals larger than the noise model says: scale the covariance by the
        # a-posteriori variance factor (the unknowns' errors grow with the contours')
        cov = cov * (chi2 / dof)
    var_a = cov[0, 0]
    var_d = cov[0, 0] if variant == "symmetric" else cov[1, 1]
    # (the directions' std at the NLP's point, where the estimate is reported)
    std = (_direction_std_deg(ta, var_a, cs.L, fu), _direction_std_deg(td, var_d, cs.L, fu))
    ta, td, k, _ = _expand(variant, th + step, phi, kappa_sign)
    # back to the canonical chart (a homogeneous epipole moved by pi flips kappa')
    ca_, cd_ = float(canonical_t(ta)), float(canonical_t(td))
    flips = round((ta - ca_) / math.pi) + round((td - cd_) / math.pi)
    if flips % 2:
        k = -k
    return Statistics(ca_, cd_, float(k), s_a, s_d, chi2, dof, std, cov, w)
