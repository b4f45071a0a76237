"""The two views of one solve, prepared once for all its steps.

:func:`prepare_views` checks a solve's input (:mod:`epiopt.estimation.inputs`) and
computes what every step of :class:`~epiopt.estimation.estimator.EpipoleEstimator`
reads: the contours' dense samples (pixels) and polygons (the scaled centred
coordinates of :mod:`epiopt.estimation.charts`, scale ``L``), the batched contour set
(:class:`~epiopt.estimation.tangency.ContourSet`) and the contour noise of every object
(:func:`~epiopt.estimation.uncertainty.contour_noise`), in one :class:`SolveData`.
:func:`identical_views` tells two views that are the same within that noise (no
measurable baseline).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..contours import ClosedBSpline
from . import inputs
from .charts import pixel_scale, scaled_points
from .options import EstimatorOptions
from .tangency import ContourSet
from .uncertainty import contour_noise

__all__ = ["SolveData", "identical_views", "prepare_views"]


@dataclass
class SolveData:
    """Per-solve data shared by the steps of a solve.

    Attributes
    ----------
    splines_a, splines_d : list of ClosedBSpline
        The checked contours of views a and d (pixels).
    pp : (u0, v0)
        Principal point, pixels.
    focal : float or None
        The known focal length ``fu``, pixels.
    L : float
        Pixel scale of the scaled coordinates (:func:`~.charts.pixel_scale`).
    phi : float
        ``fu / L`` (1 without a focal length).
    samples_a, samples_d : list of (M, 2) arrays
        Dense samples of each contour, pixels.
    polys_a, polys_d : list of (M, 2) arrays
        The same in scaled centred coordinates.
    cs : ContourSet
    noise_a, noise_d : list of float
        Contour noise of each object in each view, pixels.
    """

    splines_a: list[ClosedBSpline]
    splines_d: list[ClosedBSpline]
    pp: tuple[float, float]
    focal: float | None
    L: float
    phi: float
    samples_a: list[np.ndarray]
    samples_d: list[np.ndarray]
    polys_a: list[np.ndarray]
    polys_d: list[np.ndarray]
    cs: ContourSet
    noise_a: list[float]
    noise_d: list[float]


def prepare_views(splines_a, splines_d, principal_point, focal, image_shapes, *,
                  n_objects: int, variant: str, calibrated: bool,
                  options: EstimatorOptions) -> SolveData:
    """Check a solve's input and prepare its :class:`SolveData`.

    Raises
    ------
    EstimationError
        for malformed or inconsistent input (:mod:`epiopt.estimation.inputs`).
    """
    inputs.check_image_shapes(image_shapes)
    pp = inputs.check_principal_point(principal_point)
    focal = inputs.check_focal(focal, required=calibrated)
    sa, sd = inputs.prepare_splines(splines_a, splines_d, n_objects)
    n = options.n_samples
    samples_a = [s.sample(n) for s in sa]
    samples_d = [s.sample(n) for s in sd]
    inputs.check_identifiable(samples_a, samples_d, pp[1], variant,
                              options.horizon_symmetry_tol)
    L = pixel_scale(pp, samples_a + samples_d, focal=focal, scale=options.scale)
    phi = focal / L if focal is not None else 1.0
    polys_a = [scaled_points(p, pp, L) for p in samples_a]
    polys_d = [scaled_points(p, pp, L) for p in samples_d]
    cs = ContourSet(sa, sd, samples_a, samples_d, pp, L)
    noise_a = [contour_noise(s, floor_px=options.noise_floor_px, factor=options.noise_factor)
               for s in sa]
    noise_d = [contour_noise(s, floor_px=options.noise_floor_px, factor=options.noise_factor)
               for s in sd]
    return SolveData(sa, sd, pp, focal, L, phi, samples_a, samples_d, polys_a, polys_d, cs,
                     noise_a, noise_d)


def _polyline_distance(points: np.ndarray, closed: np.ndarray) -> np.ndarray:
    """Distance (pixels) of each point to the closed polygon through ``closed``."""
    q0 = closed
    q1 = np.roll(closed, -1, axis=0)
    seg = q1 - q0                                              # (M, 2)
    rel = points[:, None, :] - q0[None, :, :]                  # (N, M, 2)
    len2 = np.maximum((seg * seg).sum(-1), 1e-300)
    t = np.clip((rel * seg[None]).sum(-1) / len2, 0.0, 1.0)
    foot = rel - t[..., None] * seg[None]
    return np.sqrt((foot * foot).sum(-1)).min(axis=1)


def identical_views(d: SolveData, sigma: float) -> str:
    """Why the two views are the same within the contour noise, or "".

    Every contour of view a within ``sigma`` noise standard deviations (of both views,
    in quadrature) of its counterpart in view d, both ways, makes them identical.
    """
    lims = [sigma * math.hypot(na, nd) for na, nd in zip(d.noise_a, d.noise_d, strict=True)]
    for pa, pd, lim in zip(d.samples_a, d.samples_d, lims, strict=True):
        # a quick necessary condition: identical contours have the same extent
        if np.max(np.abs(pa.min(axis=0) - pd.min(axis=0))) > lim + 1.0 or \
                np.max(np.abs(pa.max(axis=0) - pd.max(axis=0))) > lim + 1.0:
            return ""
    worst = 0.0
    for pa, pd, lim in zip(d.samples_a, d.samples_d, lims, strict=True):
        dist = max(_polyline_distance(pa, pd).max(), _polyline_distance(pd, pa).max())
        if dist > lim:
            return ""
        worst = max(worst, dist)
    return (f"the two views are identical within the contour noise (every contour of "
            f"view a lies within {worst:.3g} px of its counterpart in view d, "
            f"{sigma:g} noise standard deviations allow that much): no measurable "
            "baseline, no epipoles")
