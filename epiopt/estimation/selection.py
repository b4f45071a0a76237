"""Distinct minima, ambiguity, and the choice among minima (with a user's prior).

Solutions are told apart by their epipole directions ``psi = atan2(1, L rho)``
(degrees, modulo 180; with ``L = fu`` the angle between the baseline and the optical
axis in each camera, the error measure of the benchmarks). Two solutions are the same
minimum when both directions agree within ``distinct_deg``.

A result is *ambiguous* when another distinct minimum is not significantly worse than
the best: its weighted residual ``chi2`` (:mod:`epiopt.estimation.uncertainty`) exceeds
the best one's by less than a chi-square quantile with one degree of freedom at a stated
level (the estimator's ``ambiguity_level``). For the grid search, whose objective is not
weighted by the contour noise, within ``ambiguity_factor`` of the best objective
(objectives below ``floor`` count as equal to ``floor``: at the level of rounding every
exact solution is as good as another). The caller is told why each minimum was left
out (:attr:`Choice.rejected`). The
prior (:class:`~epiopt.estimation.result.Prior`) then chooses among the candidates:
``theta_sign`` discards minima whose ``m_s = rho_a - rho_d`` has the wrong sign,
``previous`` takes the candidate nearest to the previous estimate, ``near_symmetric``
the one nearest to ``rho_d = -rho_a``, ``focal_range`` discards minima whose implied
focal length lies outside it. Without a prior the best objective wins.

Before any prior, minima that imply an imaginary focal length (``fu^2 < 0``, see
:func:`~epiopt.estimation.result.implied_focal`: no real pinhole camera on a planar
motion gives those label scales) are discarded when another minimum is real or leaves
the focal length undetermined. Neither that nor ``focal_range`` discards a minimum
whose calibrated fit at a plausible focal length is not significantly worse than its
own (:attr:`Minimum.focal_profile`, :mod:`epiopt.estimation.focal`: near the symmetric
configurations the implied focal length is a ratio of two vanishing numbers).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..geometry import epipole_direction_deg
from .charts import angle_distance_deg
from .result import Minimum, Prior
from .uncertainty import chi2_quantile

__all__ = ["Choice", "choose", "cluster"]


@dataclass
class Candidate:
    """One accepted solution before clustering."""

    start: int
    rho_a: float
    rho_d: float
    kappa: float
    objective: float
    state: dict | None = None


def _psi_deg(rho: float, scale: float) -> float:
    """The epipole direction (degrees) of :func:`epiopt.geometry.epipole_direction_deg`."""
    return float(epipole_direction_deg(rho, scale))


def cluster(cands: list[Candidate], scale: float, distinct_deg: float) -> list[Minimum]:
    """Group solutions into distinct minima, best objective first."""
    minima: list[Minimum] = []
    for c in sorted(cands, key=lambda c: c.objective):
        pa, pd = _psi_deg(c.rho_a, scale), _psi_deg(c.rho_d, scale)
        for m in minima:
            if (angle_distance_deg(pa, m.psi_deg[0]) < distinct_deg
                    and angle_distance_deg(pd, m.psi_deg[1]) < distinct_deg):
                m.starts.append(c.start)
                break
        else:
            n_inner = len(c.state.get("inner", ((),))[0]) if c.state else 0
            minima.append(Minimum(c.rho_a, c.rho_d, c.kappa, c.objective, [c.start],
                                  (pa, pd), c.state, n_inner=n_inner))
    return minima


@dataclass
class Choice:
    """The chosen minimum and how it was chosen."""

    minimum: Minimum | None
    ambiguous: bool
    chosen_by: str
    note: str
    rejected: dict = field(default_factory=dict)
    """Why each minimum left out was left out: ``{id(minimum): reason}`` (the first
    reason; the candidates are not in it)."""


def _reject(rejected: dict, minima: list[Minimum], keep: list[Minimum], why: str) -> None:
    """Record the minima of ``minima`` not in ``keep`` as rejected (first reason wins)."""
    kept = {id(m) for m in keep}
    for m in minima:
        if id(m) not in kept:
            rejected.setdefault(id(m), why)


def _chi2_limit(level: float) -> float:
    return chi2_quantile(level, 1)


def _focal_fits(level: float | None, margin: float):
    """``fits(m)``: whether a minimum's calibrated fit at a plausible focal length
    (:attr:`Minimum.focal_profile`, :mod:`epiopt.estimation.focal`) is not significantly
    worse than the minimum (the ambiguity test's limit); False untested or without a
    chi-square level."""
    def fits(m: Minimum) -> bool:
        chi2 = m.focal_profile[1]
        return (level is not None and math.isfinite(chi2) and math.isfinite(m.chi2)
                and chi2 - m.chi2 <= margin * _chi2_limit(level))
    return fits


def choose(minima: list[Minimum], prior: Prior | None, scale: float, *,
           ambiguity_factor: float, floor: float, max_objective: float,
           level: float | None = None, margin: float = 1.0,
           inner_level: float | None = None, inner_min_support: int = 1,
           inner_margin: int = 1) -> Choice:
    """Choose among distinct minima (module docstring).

    Only minima with an objective at most ``max_objective`` are eligible (the caller
    leaves out the minima it rejected itself, by the orientation check); the caller
    reports failure when ``minimum`` is None. With ``level`` and every eligible
    minimum assessed (a finite ``chi2``), the candidates are the minima whose ``chi2``
    exceeds the best one's by less than ``margin`` times the ``level`` quantile of a
    chi-square law with one degree of freedom; otherwise those within
    ``ambiguity_factor`` of the best objective. :attr:`Choice.rejected` says why each
    minimum left out was left out (the minima themselves are not changed).

    Before that test, with ``inner_level``: minima whose residuals include fewer inner
    tangencies (:attr:`Minimum.n_inner`) than another eligible minimum that fits all of
    its own within the noise (``chi2`` below the ``inner_level`` quantile of its
    degrees of freedom), has at least ``inner_min_support`` of them and ``inner_margin``
    more than every minimum it leaves out, are left out: a
    minimum that explains more corresponding tangencies within the noise is better
    supported (at a wrong epipole, the inner tangencies of the two views do not
    correspond). Minima with different numbers of inner tangencies that this does not
    decide are compared by the ``chi2`` of their outer tangents (``state["chi2_outer"]``),
    the evidence they share.
    """
    rejected: dict = {}
    for m in minima:
        if not m.objective <= max_objective:
            rejected[id(m)] = f"objective {m.objective:.3g} above {max_objective:g}"
    eligible = [m for m in minima if id(m) not in rejected]
    if not eligible:
        return Choice(None, False, "objective", "", rejected)
    notes = []
    focal_fits = _focal_fits(level, margin)
    real = [m for m in eligible if not m.focal_implied < 0 or focal_fits(m)]
    if real and len(real) < len(eligible):
        notes.append(f"discarded {len(eligible) - len(real)} minima implying an imaginary "
                     "focal length")
        _reject(rejected, eligible, real, "implies an imaginary focal length")
        eligible = real
    if prior is not None and prior.focal_range is not None:
        lo, hi = prior.focal_range

        def in_range(m: Minimum) -> bool:
            f = m.focal_implied
            tol = 2.0 * m.focal_std if math.isfinite(m.focal_std) else 0.0
            return math.isnan(f) or lo - tol <= f <= hi + tol or focal_fits(m)

        kept = [m for m in eligible if in_range(m)]
        if not kept:
            found = ", ".join(f"{m.focal_implied:.4g}" for m in eligible)
            _reject(rejected, eligible, kept, "prior: implied focal length outside focal_range")
            return Choice(None, False, "prior: focal_range",
                          f"no minimum implies a focal length in the prior's range "
                          f"[{lo:g}, {hi:g}] px (implied: {found}; negative = imaginary)",
                          rejected)
        if len(kept) < len(eligible):
            notes.append(f"prior: focal_range discarded {len(eligible) - len(kept)} minima")
        _reject(rejected, eligible, kept, "prior: implied focal length outside focal_range")
        eligible = kept
    by_chi2 = level is not None and all(math.isfinite(m.chi2) for m in eligible)
    pool = eligible  # the minima the test compares (a prior may still reach the others)
    if by_chi2 and inner_level is not None:
        fits = [m.n_inner for m in eligible
                if m.n_inner and m.dof >= 1 and m.chi2 <= chi2_quantile(inner_level, m.dof)]
        most = max(fits, default=0)
        most = most if most >= inner_min_support else 0
        kept = [m for m in eligible if m.n_inner >= most]
        if any(most - inner_margin < m.n_inner < most for m in eligible):
            kept = eligible  # another minimum explains nearly as many: not decided
        if len(kept) < len(eligible):
            notes.append(f"discarded {len(eligible) - len(kept)} minima that explain fewer "
                         f"inner tangencies than one that fits {most} within the noise")
            _reject(rejected, eligible, kept,
                    f"fewer inner tangencies than a minimum that fits {most}")
            pool = kept
    if by_chi2 and len({m.n_inner for m in pool}) > 1:
        # minima with different evidence: compared on what they share, the outer tangents
        outer = {id(m): (m.state or {}).get("chi2_outer", m.chi2) for m in eligible}
        by_chi2 = all(math.isfinite(outer[id(m)]) for m in pool)

        def chi2_of(m: Minimum) -> float:
            return outer[id(m)]
    else:
        def chi2_of(m: Minimum) -> float:
            return m.chi2
    if by_chi2:
        eligible = sorted(eligible, key=chi2_of)
        pool = sorted(pool, key=chi2_of)
        limit = chi2_of(pool[0]) + margin * _chi2_limit(level)
        cands = [m for m in pool if chi2_of(m) <= limit]
        test = f"chi2 within {limit - chi2_of(pool[0]):.3g} of the best (level {level:g})"
        _reject(rejected, pool, cands,
                f"chi2 significantly worse than the best ({chi2_of(pool[0]):.3g} + "
                f"{limit - chi2_of(pool[0]):.3g}, level {level:g})")
    else:
        best = eligible[0].objective
        limit = ambiguity_factor * max(best, floor)
        cands = [m for m in eligible if m.objective <= limit]
        test = f"objectives within a factor {ambiguity_factor:g} of the best"
        _reject(rejected, eligible, cands,
                f"objective more than {ambiguity_factor:g} times the best")
    chosen_by = "chi2" if by_chi2 else "objective"
    note = ""
    if prior is not None and prior.theta_sign is not None:
        want = prior.theta_sign

        def sign_ok(m: Minimum) -> bool:
            return math.copysign(1.0, m.rho_a - m.rho_d) == want and m.rho_a != m.rho_d

        kept = [m for m in cands if sign_ok(m)]
        if not kept:
            kept = [m for m in eligible if sign_ok(m)]
            if not kept:
                _reject(rejected, cands, [], "prior: theta_sign")
                return Choice(None, False, "prior: theta_sign",
                              f"no minimum has m_s = rho_a - rho_d of the prior's sign "
                              f"({want:+d}); found {len(eligible)} minima of the other sign",
                              rejected)
            kept = kept[:1]
            rejected.pop(id(kept[0]), None)
            note = ("the best minima have the wrong rotation sign; chose the best one of "
                    "the prior's sign")
        if len(kept) < len(cands) or note:
            chosen_by = "prior: theta_sign"
        _reject(rejected, cands, kept, "prior: theta_sign")
        cands = kept
    ambiguous = len(cands) > 1
    chosen = cands[0]
    if ambiguous and prior is not None:
        prev = prior.previous_rho
        if prev is not None:
            pa, pd = _psi_deg(prev[0], scale), _psi_deg(prev[1], scale)
            chosen = min(cands, key=lambda m: max(angle_distance_deg(m.psi_deg[0], pa),
                                                  angle_distance_deg(m.psi_deg[1], pd)))
            chosen_by = "prior: previous"
        elif prior.near_symmetric:
            chosen = min(cands, key=lambda m: angle_distance_deg(m.psi_deg[0],
                                                                 180.0 - m.psi_deg[1]))
            chosen_by = "prior: near_symmetric"
    if notes and not note:
        note = "; ".join(notes)
    elif notes:
        note = "; ".join([*notes, note])
    if ambiguous:
        def describe(m: Minimum) -> str:
            stat = f"chi2 {m.chi2:.3g}" if by_chi2 else f"objective {m.objective:.3g}"
            return (f"(psi_a, psi_d) = ({m.psi_deg[0]:.2f}, {m.psi_deg[1]:.2f}) deg {stat}")
        others = ", ".join(describe(m) for m in cands if m is not chosen)
        note = "; ".join([*notes, (f"ambiguous: {len(cands)} distinct minima with {test}; "
                                   f"best by {chosen_by}; others: {others}")])
    return Choice(chosen, ambiguous, chosen_by, note, rejected)
