r"""First-order error model of the epipole estimate: how contour errors become angle errors.

The label equations
    For every object the two outer epipolar tangents of the two views have labels
    ``eta`` (the intercept of the line with the vertical through the principal point,
    pixels; :mod:`epiopt.tangents`) related by ``eta_d = kappa eta_a``
    (:doc:`/geometry`, "The label scale"). With ``n`` objects that is
    ``2 n`` equations for the unknowns ``x = (psi_a, psi_d, kappa)`` (general case) or
    ``x = (psi_a, psi_d)`` with ``kappa = sin(psi_d) / sin(psi_a)`` (focal length known;
    ``kappa = sqrt((1 + fu^2 rho_a^2) / (1 + fu^2 rho_d^2))``, same section).
    ``psi`` is the direction of the baseline from the optical axis,
    ``psi = atan2(1, fu rho)`` (radians, :func:`epiopt.geometry.epipole_direction_deg`),
    so ``rho = cos(psi) / (fu sin(psi))``.
Label Jacobian
    ``J = d(eta_d - kappa eta_a) / dx`` at the true epipoles, from the exact conics
    (:func:`epiopt.tangents.conic_tangents`) by central differences of step ``h`` in
    ``psi`` (:func:`label_jacobian`).
Sensitivity
    A label error ``d`` (pixels) moves the least-squares solution by ``-pinv(J) d``; the
    2-norm of the ``psi`` rows of ``pinv(J)`` is the worst-case epipole-direction error
    per pixel of label error, degrees per pixel (:func:`label_sensitivity`). It is a
    property of the geometry, not of an estimator.
First-order error
    The labels of the outer tangents from the TRUE epipoles to given contours
    (B-splines, :func:`epiopt.tangents.tangent_parameters`) minus those of the exact
    conics are the label errors ``da``, ``dd``; ``dx = -pinv(J) (dd - kappa da)`` and the
    larger of its two direction components is the error an estimator that finds the
    minimum nearest the truth makes at first order, whatever its algorithm: what the
    contours allow (:func:`first_order_error`).

Example::

    jac = label_jacobian(scene, actual, desired)
    label_sensitivity(jac)                       # deg per px of label error
    first_order_error(jac, splines_a, splines_d)  # deg, for these contours
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import EpioptError
from ..geometry import PlanarPose, inverse_displacements
from ..scene import Scene
from ..tangents import conic_tangents, tangent_parameters

__all__ = [
    "LabelJacobian",
    "exact_labels",
    "first_order_error",
    "label_jacobian",
    "label_sensitivity",
]


@dataclass(frozen=True)
class LabelJacobian:
    """The linearised label equations of one configuration at its true epipoles.

    Attributes
    ----------
    matrix : ndarray, shape (2 n, 3) or (2 n, 2)
        ``J``, pixels per radian (columns ``psi_a``, ``psi_d``) and pixels (``kappa``).
    labels_a, labels_d : ndarray, shape (2 n,)
        Exact outer-tangent labels of both views (centred pixels), object by object in
        the order of :attr:`epiopt.tangents.ConicTangents.labels`.
    kappa : float
        The least-squares ``kappa`` of the exact labels.
    rho : (float, float)
        True ``(rho_a, rho_d)``, 1/pixel.
    principal_point : (float, float)
        Pixels.
    calibrated : bool
        Whether ``kappa`` follows from the focal length (two unknowns) or is unknown.
    """

    matrix: np.ndarray
    labels_a: np.ndarray
    labels_d: np.ndarray
    kappa: float
    rho: tuple[float, float]
    principal_point: tuple[float, float]
    calibrated: bool


def exact_labels(conics, psi: float, fu: float, principal_point) -> np.ndarray:
    """Labels of the exact outer tangents from the horizon epipole at direction ``psi``.

    Parameters
    ----------
    conics : sequence of Conic
        Exact apparent contours (pixels).
    psi : float
        Direction of the baseline from the optical axis, radians (``atan2(1, fu rho)``).
    fu : float
        Focal length, pixels.
    principal_point : (float, float)
        Pixels.

    Returns
    -------
    ndarray, shape (2 len(conics),)
        Centred pixels, two per conic (upper, lower).
    """
    rho = math.cos(psi) / math.sin(psi) / fu
    return np.concatenate([conic_tangents(c.matrix, rho, principal_point).labels
                           for c in conics])


def label_jacobian(scene: Scene, actual: PlanarPose, desired: PlanarPose, *,
                   calibrated: bool = False, step: float = 1e-6) -> LabelJacobian:
    """The Jacobian of the label residuals ``eta_d - kappa eta_a`` at the true epipoles.

    Parameters
    ----------
    scene : Scene
    actual, desired : PlanarPose
    calibrated : bool
        Unknowns ``(psi_a, psi_d)`` with ``kappa = sin(psi_d) / sin(psi_a)``; otherwise
        ``(psi_a, psi_d, kappa)``.
    step : float
        Central-difference step in ``psi``, radians.

    Raises
    ------
    EpioptError
        for an object behind a camera, or an epipole inside a contour.
    """
    h = step
    cam = scene.camera
    pp, fu = cam.principal_point, cam.fu
    ca, cd = scene.apparent_contours(actual), scene.apparent_contours(desired)
    tr = inverse_displacements(cam, actual, desired)
    pa = math.atan2(1.0, fu * tr[0]) if math.isfinite(tr[0]) else 0.0
    pd = math.atan2(1.0, fu * tr[1]) if math.isfinite(tr[1]) else 0.0
    la, ld = exact_labels(ca, pa, fu, pp), exact_labels(cd, pd, fu, pp)
    kappa = float(np.dot(la, ld) / np.dot(la, la))
    dla = (exact_labels(ca, pa + h, fu, pp) - exact_labels(ca, pa - h, fu, pp)) / (2 * h)
    dld = (exact_labels(cd, pd + h, fu, pp) - exact_labels(cd, pd - h, fu, pp)) / (2 * h)
    if calibrated:
        def kap(a, d):
            return math.sin(d) / math.sin(a)
        dka = (kap(pa + h, pd) - kap(pa - h, pd)) / (2 * h)
        dkd = (kap(pa, pd + h) - kap(pa, pd - h)) / (2 * h)
        J = np.column_stack([-kappa * dla - dka * la, dld - dkd * la])
    else:
        J = np.column_stack([-kappa * dla, dld, -la])
    return LabelJacobian(J, la, ld, kappa, (float(tr[0]), float(tr[1])),
                         (float(pp[0]), float(pp[1])), bool(calibrated))


def label_sensitivity(jacobian: LabelJacobian) -> float:
    """Degrees of epipole-direction error per pixel of tangent-label error (linearised).

    The 2-norm of the ``psi`` rows of ``pinv(J)`` (module docstring), degrees per pixel.
    """
    return math.degrees(float(np.linalg.norm(np.linalg.pinv(jacobian.matrix)[:2], 2)))


def first_order_error(jacobian: LabelJacobian, splines_a, splines_d) -> float:
    """The error (deg) that the contours' own label errors cause at first order.

    Parameters
    ----------
    jacobian : LabelJacobian
        Of the configuration the contours show (:func:`label_jacobian`).
    splines_a, splines_d : sequence of ClosedBSpline
        Contours of the actual and desired views (pixels), in the scene's object order.

    Returns
    -------
    float
        The larger of the two epipole-direction components of
        ``-pinv(J) (dd - kappa da)``, degrees; ``nan`` when a tangent cannot be computed.
        The two tangents of an object are paired with the exact ones by sorting their
        labels.
    """
    J, la, ld, kappa = jacobian.matrix, jacobian.labels_a, jacobian.labels_d, jacobian.kappa
    pp = jacobian.principal_point

    def errors(splines, rho, exact):
        out = np.empty(len(exact))
        for k, sp in enumerate(splines):
            got = np.sort(tangent_parameters(sp, rho, pp).outer_labels)
            order = 2 * k + np.argsort(exact[2 * k:2 * k + 2])
            out[order] = got - exact[order]
        return out

    try:
        da = errors(splines_a, jacobian.rho[0], la)
        dd = errors(splines_d, jacobian.rho[1], ld)
    except EpioptError:
        return math.nan
    dx = -np.linalg.pinv(J) @ (dd - kappa * da)
    return math.degrees(float(np.max(np.abs(dx[:2]))))
