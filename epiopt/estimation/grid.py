r"""Grid-search baseline: the "classical global optimisation" of the epipoles.

The paper solves Eq. (11) with "classical numerical global optimisation methods" (its
Section 6.1.2). The baseline here is the plain version of that: evaluate the objective
on a uniform grid of epipole directions in both views and take the best cell. It works
on *polygon* contours (no splines needed; a spline is sampled), with the epipolar
tangents of a polygon found as its extreme vertices in the pencil of lines through the
epipole (:func:`epiopt.estimation.labels.tangent_table`), and is vectorised with
numpy (the sums over tangents are matrix products, see
:func:`epiopt.estimation.labels.label_objective`).

Grid
    Homogeneous epipoles ``e = (cos t, 0, sin t)`` (scaled centred coordinates,
    ``tan t = L rho``) at angles ``t = -90 + k * resolution`` degrees in each view, a
    periodic grid that contains the epipole at infinity (``t = 0``, the goal of the
    servoing) and at the principal point (``t = -90``). With ``L = fu`` (pass
    ``focal``) ``t`` is the angle of the baseline from the image plane, so the grid's
    resolution is its accuracy in the benchmark's error measure. General and calibrated
    cases scan the full ``(t_a, t_d)`` torus, the symmetric case the line
    ``rho_d = -rho_a``.
Objective
    The default form's label mismatch with ``kappa`` eliminated in closed form
    (general case: ``J = 1 - cos`` of the angle between the cross-multiplied label
    vectors), ``kappa`` from the focal length (calibrated) or 1 (symmetric).

The result is an :class:`~epiopt.estimation.result.EstimationResult` with the best
cell and the distinct local minima of the grid (ambiguity as for the NLP). The
objective often has long, narrow valleys (two objects give barely more equations than
unknowns): along such a valley the best cell can lie several resolution steps from
the minimum, so the grid's error is its resolution only where the problem is well
conditioned, and distinct grid minima within ``ambiguity_factor`` of each other are
common at coarse resolutions.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy import ndimage

from ..contours import ClosedBSpline
from ..errors import EstimationError
from . import inputs
from .charts import angle_grid, pixel_scale, rho_from_t, scaled_points
from .labels import label_objective, p_from_kappa, tangent_table
from .options import EstimatorOptions
from .result import EstimationResult, Prior, StartOutcome
from .selection import Candidate, choose, cluster

__all__ = ["grid_search"]

#: Largest number of grid directions per view (memory and time stay bounded by rows).
MAX_DIRECTIONS = 36000

#: Rows of the (psi_a, psi_d) grid evaluated at once.
_CHUNK = 256


def _polygons(contours, view: str, n_samples: int):
    if isinstance(contours, (ClosedBSpline, np.ndarray)) or not isinstance(contours,
                                                                            (list, tuple)):
        raise EstimationError(f"the contours of view {view} must be a list (one per object)")
    if not contours:
        raise EstimationError(f"view {view} has no contours")
    polys, is_spline = [], []
    for k, c in enumerate(contours):
        if isinstance(c, ClosedBSpline):
            polys.append(c.sample(n_samples))
            is_spline.append(True)
            continue
        try:
            p = np.asarray(c, dtype=float)
        except (TypeError, ValueError) as exc:
            raise EstimationError(f"contour {k} of view {view} is not an (M, 2) array") from exc
        if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 3:
            raise EstimationError(f"contour {k} of view {view} is empty or not an (M, 2) "
                                  f"polygon (shape {p.shape})")
        if not np.all(np.isfinite(p)):
            raise EstimationError(f"contour {k} of view {view} contains NaN or infinite points")
        polys.append(p)
        is_spline.append(False)
    return polys, is_spline


def _grid_minima(ta, td, variant, phi, kappa_sign, n_keep):
    """Best local minima ``(J, kappa', i, k, sign)`` of the periodic 2-D grid, by rows."""
    na = len(ta.t)
    found = []
    for i0 in range(0, na, _CHUNK):
        i1 = min(i0 + _CHUNK, na)
        rows = np.arange(i0 - 1, i1 + 1) % na          # one halo row each side (periodic)
        J, kappa = label_objective(ta.take(rows), td, variant, phi=phi,
                                   kappa_sign=kappa_sign)
        finite = np.isfinite(J)
        if not np.any(finite):
            continue
        big = np.where(finite, J, np.inf)
        # columns wrap (periodic grid); interior rows see their true neighbours
        filt = ndimage.minimum_filter(big, size=3, mode="wrap")
        mask = finite & (big <= filt)
        mask[0] = mask[-1] = False                     # halo rows belong to other blocks
        cells = np.argwhere(mask)
        if cells.size == 0:
            continue
        vals = big[tuple(cells.T)]
        order = np.argsort(vals, kind="stable")[: 4 * n_keep]
        for c in cells[order]:
            found.append((float(big[tuple(c)]), float(kappa[tuple(c)]),
                          int(rows[c[0]]), int(c[1]), kappa_sign))
    found.sort(key=lambda t: t[0])
    return found[: 4 * n_keep]


def grid_search(contours_a, contours_d, principal_point, *, resolution: float = 0.25,
                focal: float | None = None, calibrated: bool = False, symmetric: bool = False,
                n_samples: int = 256, prior: Prior | None = None, options=None,
                image_shapes=None, scale: float | None = None) -> EstimationResult:
    """Estimate the epipoles by exhaustive search on a grid of epipole directions.

    Parameters
    ----------
    contours_a, contours_d : list of ClosedBSpline or of (M, 2) arrays
        Corresponding contours (pixels), one per object, same order in both views.
        Splines are sampled at ``n_samples`` points ``s = k / n_samples``; arrays are
        used as ordered polygons.
    principal_point : (u0, v0)
        Pixels.
    resolution : float
        Grid step in epipole direction, degrees (see the module docstring).
    focal : float, optional
        ``fu`` (pixels): required when ``calibrated``; sets the scale ``L`` otherwise.
    calibrated, symmetric : bool
        The variant, as for :class:`~epiopt.estimation.estimator.EpipoleEstimator`.
    n_samples : int
        Points per spline contour.
    prior : Prior, optional
        Chooses among ambiguous minima.
    options : EstimatorOptions, optional
        Ambiguity and acceptance thresholds (defaults if None).
    image_shapes : pair of shapes, optional
        Refused when they differ.
    scale : float, optional
        Pixel scale ``L`` (default: ``focal``, else ``2 max(u0, v0)``).

    Returns
    -------
    EstimationResult
        ``method = "grid"``; ``starts`` holds one entry describing the grid.
    """
    t0 = time.perf_counter()
    o = options if options is not None else EstimatorOptions()
    inputs.check_image_shapes(image_shapes)
    pp = inputs.check_principal_point(principal_point)
    symmetric = bool(symmetric)
    calibrated = bool(calibrated) and not symmetric
    variant = inputs.variant_name(calibrated, symmetric)
    focal = inputs.check_focal(focal, required=calibrated)
    try:
        res_deg = float(resolution)
    except (TypeError, ValueError) as exc:
        raise EstimationError(f"resolution must be a number of degrees, got {resolution!r}") \
            from exc
    if not (math.isfinite(res_deg) and 0 < res_deg <= 45):
        raise EstimationError(f"resolution must be in (0, 45] degrees, got {resolution!r}")
    n_dir = int(round(180.0 / res_deg))
    if n_dir > MAX_DIRECTIONS:
        raise EstimationError(f"resolution {res_deg} deg needs {n_dir} directions per view; "
                              f"the grid allows at most {MAX_DIRECTIONS}")
    if isinstance(n_samples, bool) or int(n_samples) != n_samples or n_samples < 8:
        raise EstimationError(f"n_samples must be an integer >= 8, got {n_samples!r}")
    polys_a, spl_a = _polygons(contours_a, "a", int(n_samples))
    polys_d, spl_d = _polygons(contours_d, "d", int(n_samples))
    if len(polys_a) != len(polys_d):
        raise EstimationError(f"the views have different numbers of contours "
                              f"({len(polys_a)} and {len(polys_d)})")
    inputs.check_n_objects(len(polys_a), variant)
    inputs.check_identifiable(polys_a, polys_d, pp[1], variant, o.horizon_symmetry_tol)
    L = pixel_scale(pp, polys_a + polys_d, focal=focal, scale=scale)
    phi = focal / L if focal is not None else 1.0
    sa = [scaled_points(p, pp, L) for p in polys_a]
    sd = [scaled_points(p, pp, L) for p in polys_d]

    t = angle_grid(n_dir)
    ta = tangent_table(sa, t)
    n_keep = 8
    if symmetric:
        td = tangent_table(sd, -t)
        J, kappa = label_objective(ta, td, variant, kappa_sign=1)
        finite = np.isfinite(J)
        big = np.where(finite, J, np.inf)
        filt = ndimage.minimum_filter1d(big, size=3, mode="wrap")
        cells = np.flatnonzero(finite & (big <= filt))
        cells = cells[np.argsort(big[cells], kind="stable")][: 4 * n_keep]
        found = [(float(big[i]), 1.0, int(i), int(i), 1) for i in cells]
        n_cells = int(J.size)
    else:
        td = tangent_table(sd, t)
        signs = (1, -1) if o.kappa_sign == 0 else (o.kappa_sign,)
        found = sorted((f for sign in signs
                        for f in _grid_minima(ta, td, variant, phi, sign, n_keep)),
                       key=lambda f: f[0])[: 4 * n_keep]
        n_cells = len(t) ** 2

    cands = [Candidate(-1, float(rho_from_t(ta.t[i], L)), float(rho_from_t(td.t[k], L)),
                       p_from_kappa(kap, ta.t[i], td.t[k]), Jv, {"i": i, "k": k, "sign": sign})
             for Jv, kap, i, k, sign in found]
    for c in cands:
        c.start = 0
    minima = cluster(cands, L, max(o.distinct_deg, 2.0 * res_deg))
    fmax = o.grid_max_objective
    choice = choose(minima, prior, L, ambiguity_factor=o.ambiguity_factor,
                    floor=o.objective_floor, max_objective=fmax)
    elapsed = time.perf_counter() - t0
    start = StartOutcome(x0={"origin": "grid", "resolution_deg": res_deg, "n_cells": n_cells},
                         status="grid", iterations=0,
                         objective=minima[0].objective if minima else math.nan,
                         time_s=elapsed, success=bool(minima))
    base = dict(starts=[start], method="grid", variant=variant, principal_point=pp, scale=L)
    if choice.minimum is None:
        if not minima:
            reason = "every grid cell puts an epipole inside a contour"
        elif choice.note:
            reason = choice.note
        else:
            reason = (f"the best grid cell has objective {minima[0].objective:.3g} > {fmax:g}: "
                      "the contours do not satisfy the epipolar geometry of planar motion")
        return EstimationResult.failed(reason, minima, time_s=elapsed, **base)
    m = choice.minimum
    i, k = m.state["i"], m.state["k"]
    idx_a = ta.idx[i]
    idx_d = td.idx[k][:, ::-1] if m.state["sign"] < 0 else td.idx[k]
    tangents = {"a_vertex": idx_a, "d_vertex": idx_d}
    if all(spl_a):
        tangents["a"] = idx_a / float(n_samples)
    if all(spl_d):
        tangents["d"] = idx_d / float(n_samples)
    return EstimationResult(
        rho_a=m.rho_a, rho_d=m.rho_d, kappa=m.kappa, objective=m.objective, success=True,
        reason=choice.note, ambiguous=choice.ambiguous, tangents=tangents,
        chosen_by=choice.chosen_by, time_s=elapsed, minima=minima, **base)
