"""Whether an uncalibrated minimum is compatible with a focal length: a profile test.

A minimum of the general (uncalibrated) variant implies a focal length
(:func:`~epiopt.estimation.result.implied_focal`), and the choice discards minima whose
implied focal length is imaginary or outside a prior's range
(:func:`~epiopt.estimation.selection.choose`). The implied value is a ratio of two
numbers that both vanish on the symmetric configurations (``rho_d = -rho_a``, ``kappa =
1``), where every focal length fits: a minimum within a standard deviation or so of
them can imply 300 px, with a first-order standard deviation of 2 px, and fit the
contours at 400 px almost as well (a change of ``chi2`` of 1.5 on a rendered circle
pair of the trust benchmark). Its first-order standard deviation does not say so, and a
prior then discards the minimum nearest to the truth.

The test here is a profile of the weighted residual over the focal length: the
calibrated variant is fitted at a focal length ``f`` from the minimum's epipoles (one
start), and the minimum is compatible with ``f`` when that fit's ``chi2`` exceeds the
minimum's by less than the ambiguity test's limit (the focal length is one more
condition: one degree of freedom). The focal lengths tested are the nearest bound of a
prior's range (an implied value outside it), or the range's bounds and geometric mean
(an imaginary implied value), or, without a prior, the real focal lengths the other
minima imply (an imaginary one). The calibrated fit is kept only if it is the
minimum's own valley: nearer, in epipole directions, to it than to any other minimum.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from .charts import angle_distance_deg
from .result import Minimum, Prior

__all__ = ["focal_lengths_to_test", "profile_focal"]

#: A calibrated fit: ``fit(rho_a, rho_d, focal) -> [(psi_deg, chi2), ...]`` of its
#: candidate minima (``psi_deg = (psi_a, psi_d)``, as :attr:`Minimum.psi_deg`).
CalibratedFit = Callable[[float, float, float], list[tuple[tuple[float, float], float]]]


def focal_lengths_to_test(m: Minimum, others: list[Minimum], prior: Prior | None
                          ) -> list[float]:
    """The focal lengths (pixels) at which to profile ``m`` (module docstring); [] when
    its implied focal length needs no test (real and within the prior's range with two
    first-order standard deviations, or undetermined)."""
    f = m.focal_implied
    if math.isnan(f):
        return []
    rng = prior.focal_range if prior is not None else None
    if f < 0:
        if rng is not None:
            lo, hi = rng
            return [lo, math.sqrt(lo * hi), hi]
        return sorted({round(o.focal_implied, 6) for o in others
                       if o is not m and o.focal_implied > 0})
    if rng is None:
        return []
    lo, hi = rng
    tol = 2.0 * m.focal_std if math.isfinite(m.focal_std) else 0.0
    if lo - tol <= f <= hi + tol:
        return []
    return [lo if f < lo else hi]


def profile_focal(minima: list[Minimum], prior: Prior | None, fit: CalibratedFit) -> None:
    """Set :attr:`Minimum.focal_profile` of every minimum that needs the test.

    ``focal_profile = (focal, chi2)``: the tested focal length whose calibrated fit in
    the minimum's valley has the smallest ``chi2``, and that ``chi2``; ``(nan, nan)``
    when no fit stays in the valley (the minimum then keeps its implied focal length's
    verdict).
    """
    for m in minima:
        focals = focal_lengths_to_test(m, minima, prior)
        if not focals or not math.isfinite(m.chi2):
            continue
        best = (math.nan, math.nan)
        for f in focals:
            for psi, chi2 in fit(m.rho_a, m.rho_d, f):
                if not math.isfinite(chi2) or not _in_valley(psi, m, minima):
                    continue
                if not chi2 >= best[1]:  # smaller, or the first
                    best = (float(f), float(chi2))
        m.focal_profile = best


def _in_valley(psi: tuple[float, float], m: Minimum, minima: list[Minimum]) -> bool:
    """Whether epipole directions ``psi`` are nearer to ``m`` than to every other minimum."""
    def dist(n: Minimum) -> float:
        return max(angle_distance_deg(psi[0], n.psi_deg[0]),
                   angle_distance_deg(psi[1], n.psi_deg[1]))
    own = dist(m)
    return all(own < dist(n) for n in minima if n is not m)
