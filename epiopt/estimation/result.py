"""Result objects of the epipole estimators, and the prior a user can pass.

Every estimator (:class:`~epiopt.estimation.nlp.EpipoleEstimator` with any method, and
:func:`~epiopt.estimation.grid.grid_search`) returns an :class:`EstimationResult`. A
failed estimate is a result with ``success = False`` and a ``reason``; its epipole
fields are then the best candidate found, if any, or ``nan`` when there is none (never
a silent ``nan`` with ``success = True``).

Units: inverse displacements ``rho`` in 1/pixel, displacements ``de = 1 / rho`` in
pixels (``+-inf`` for an epipole at infinity), epipoles in pixel coordinates ``(u, v)``
(OpenCV convention, origin top-left), symmetry measures ``m_a, m_s`` in 1/pixel
(:func:`epiopt.geometry.symmetry_measures`; the properties ``m_a``, ``m_s`` of a result are
:class:`epiopt.geometry.SymmetryMeasures`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from ..errors import EstimationError
from ..geometry import SymmetryMeasures
from ..jsonio import to_jsonable

__all__ = ["EstimationResult", "Minimum", "Prior", "StartOutcome", "implied_focal"]


def implied_focal(rho_a: float, rho_d: float, kappa: float, rtol: float = 1e-2) -> float:
    """The focal length ``fu`` (pixels) that an uncalibrated estimate implies.

    For planar motion the label scale of a known focal length is
    ``|kappa| = sqrt((1 + fu^2 rho_a^2) / (1 + fu^2 rho_d^2))`` (:doc:`/geometry`,
    "The label scale"),
    so an estimate ``(rho_a, rho_d, kappa)`` of the general (uncalibrated) variant fixes
    ``fu^2 = (kappa^2 - 1) / (rho_a^2 - kappa^2 rho_d^2)``.

    Returns
    -------
    float
        ``fu > 0`` when ``fu^2 > 0``; ``-sqrt(-fu^2)`` when ``fu^2 < 0`` (no real camera
        gives that estimate: the sign is the test, the magnitude only a diagnostic);
        ``nan`` when the estimate does not determine ``fu``: ``|kappa^2 - 1|`` below
        ``rtol kappa^2`` (near the symmetric case ``kappa = 1, rho_d = -rho_a``, and near
        the goal, where any ``fu`` fits and the sign of ``fu^2`` is noise), or
        ``|rho_a^2 - kappa^2 rho_d^2|`` below ``rtol`` times its terms (an epipole near
        the principal point), or a non-finite input.
    """
    ra, rd, k = float(rho_a), float(rho_d), abs(float(kappa))
    if not (math.isfinite(ra) and math.isfinite(rd) and math.isfinite(k)):
        return math.nan
    num = k * k - 1.0
    den = ra * ra - k * k * rd * rd
    if abs(num) <= rtol * max(1.0, k * k) or abs(den) <= rtol * max(ra * ra, k * k * rd * rd):
        return math.nan
    f2 = num / den
    return math.copysign(math.sqrt(abs(f2)), f2)


def displacement(rho: float) -> float:
    """``de = 1 / rho`` (pixels), ``+-inf`` for ``rho = +-0`` and nan for nan."""
    rho = float(rho)
    if math.isnan(rho):
        return math.nan
    if rho == 0.0:
        return math.copysign(math.inf, rho)
    return 1.0 / rho


@dataclass
class StartOutcome:
    """What happened to one start of a multi-start solve.

    Attributes
    ----------
    x0 : dict
        The start: ``rho_a``, ``rho_d`` (1/pixel) and ``kappa`` (when the form has it),
        and ``origin`` (``"grid"``, ``"user"``, ``"warm"``).
    status : str
        IPOPT's return status (``"Solve_Succeeded"``, ...), or ``"screened"`` for a
        start that was not run (its ``message`` says why).
    iterations : int
        IPOPT iterations (0 when not run).
    objective : float
        Final objective value (nan when not run).
    time_s : float
        Wall time of this start's IPOPT call, seconds.
    success : bool
        IPOPT reported success *and* the solution passed the checks (outer
        tangents, finite values).
    solution : dict or None
        ``rho_a``, ``rho_d``, ``kappa`` at the end of the run.
    message : str
        Why a start was screened out or its solution rejected ("" when accepted).
    """

    x0: dict
    status: str
    iterations: int = 0
    objective: float = math.nan
    time_s: float = 0.0
    success: bool = False
    solution: dict | None = None
    message: str = ""

    def to_dict(self) -> dict:
        return to_jsonable({
            "x0": self.x0, "status": self.status, "iterations": self.iterations,
            "objective": self.objective, "time_s": self.time_s, "success": self.success,
            "solution": self.solution, "message": self.message,
        })


@dataclass
class Minimum:
    """A distinct local minimum found by the estimator.

    Attributes
    ----------
    rho_a, rho_d : float
        Inverse epipole displacements, 1/pixel.
    kappa : float
        Label scale ``eta_d = kappa eta_a`` at the minimum (:doc:`/geometry`, "Labels").
    objective : float
        The best objective value among the starts that reached it.
    starts : list of int
        Indices (into ``EstimationResult.starts``) of the starts that reached it.
    psi_deg : tuple of float
        ``(psi_a, psi_d)``: the epipole directions ``psi = atan2(1, scale * rho)`` in
        degrees, in (0, 180) (``scale`` is ``EstimationResult.scale``; with
        ``scale = fu`` this is the angle between the baseline and the optical axis, a
        line, so modulo 180 degrees; 90 degrees is the epipole at infinity). Used to
        tell minima apart.
    chi2 : float
        Sum of the squared residuals weighted by the contour noise at the minimum's
        maximum-likelihood refinement (:mod:`epiopt.estimation.uncertainty`); NaN where
        not assessed (grid search).
    dof : int
        Degrees of freedom of ``chi2`` (``2 K - p``).
    std_deg : (float, float)
        First-order standard deviation of the baseline direction in views a and d,
        degrees (NaN where not assessed or singular).
    orientation : Orientation or None
        The oriented epipoles and the relative rotation the minimum implies
        (:mod:`epiopt.estimation.orientation`).
    rejected : str
        Why the minimum is not a candidate ("" when it is one): a failed orientation
        (cheirality) check, a prior, or a weighted residual significantly worse than
        the best one's.
    focal_std : float
        First-order standard deviation of :attr:`focal_implied`, pixels (NaN where not
        assessed or undetermined): a focal-length prior discards the minimum only if
        its range is more than two of them away.
    focal_profile : (float, float)
        ``(focal, chi2)``: the calibrated fit in this minimum's valley at a focal length a
        prior or another minimum makes plausible, when its implied focal length is
        imaginary or outside the prior's range (:mod:`epiopt.estimation.focal`); the
        minimum stays a candidate when ``chi2`` is not significantly worse than its
        own. ``(nan, nan)``: not tested, or no fit stayed in the valley.
    n_inner : int
        Pairs of corresponding inner tangencies (non-convex contours) among its
        residuals, besides the outer tangents.
    """

    rho_a: float
    rho_d: float
    kappa: float
    objective: float
    starts: list[int] = field(default_factory=list)
    psi_deg: tuple[float, float] = (math.nan, math.nan)
    state: dict | None = field(default=None, repr=False)
    chi2: float = math.nan
    dof: int = 0
    std_deg: tuple[float, float] = (math.nan, math.nan)
    orientation: Any = None
    rejected: str = ""
    focal_std: float = math.nan
    focal_profile: tuple[float, float] = (math.nan, math.nan)
    n_inner: int = 0

    @property
    def theta_deg(self) -> float:
        """The relative rotation ``alpha_d - alpha_a`` the minimum implies, degrees."""
        return self.orientation.theta_deg if self.orientation is not None else math.nan

    @property
    def focal_implied(self) -> float:
        """The focal length this minimum implies (:func:`implied_focal`), pixels."""
        return implied_focal(self.rho_a, self.rho_d, self.kappa)

    def to_dict(self) -> dict:
        return to_jsonable({
            "rho_a": self.rho_a, "rho_d": self.rho_d, "kappa": self.kappa,
            "objective": self.objective, "starts": self.starts, "psi_deg": self.psi_deg,
            "focal_implied": self.focal_implied, "chi2": self.chi2, "dof": self.dof,
            "std_deg": self.std_deg, "theta_deg": self.theta_deg,
            "orientation": self.orientation, "rejected": self.rejected,
            "focal_std": self.focal_std, "focal_profile": self.focal_profile,
            "n_inner": self.n_inner,
        })


@dataclass(frozen=True)
class Prior:
    """Prior knowledge used to choose among several minima (never to hide them).

    Parameters
    ----------
    theta_sign : {+1, -1} or None
        The sign of the rotation ``theta = alpha_d - alpha_a`` when known (for
        example from odometry). With the optical axes meeting in front of both cameras
        (``p > 0``) ``m_s = rho_a - rho_d`` has the sign of ``sin(theta)``
        (:doc:`/geometry`, "Signs of the symmetry measures"), so minima of the other sign
        are discarded.
    near_symmetric : bool
        The motion is close to the symmetric case of Fig. 3 (``p ~ 1``): among
        equally good minima prefer the one with the smallest ``|m_a| = |rho_a + rho_d|``
        (measured as angles, see :attr:`Minimum.psi_deg`).
    previous : EstimationResult or (rho_a, rho_d) or None
        A previous estimate (the last frame's): among equally good minima prefer the
        one nearest to it.
    focal_range : (fu_min, fu_max) or None
        Bounds on the focal length (pixels) when it is roughly known (a lens's field of
        view): minima whose implied focal length (:func:`implied_focal`) lies outside
        are discarded (minima that do not determine it are kept). For the
        uncalibrated general variant, where the focal length is the weakly determined
        direction of the problem (see the README's estimation benchmark).
    """

    theta_sign: int | None = None
    near_symmetric: bool = False
    previous: Any = None
    focal_range: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if self.theta_sign not in (None, 1, -1):
            raise EstimationError(f"Prior.theta_sign must be +1, -1 or None, got "
                                  f"{self.theta_sign!r}")
        if self.focal_range is not None:
            try:
                lo, hi = (float(v) for v in self.focal_range)
            except (TypeError, ValueError) as exc:
                raise EstimationError("Prior.focal_range must be a pair (fu_min, fu_max) "
                                      "of pixels") from exc
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
                raise EstimationError(f"Prior.focal_range must satisfy 0 < fu_min <= fu_max "
                                      f"(finite), got {(lo, hi)}")
            object.__setattr__(self, "focal_range", (lo, hi))
        prev = self.previous
        if prev is not None and not isinstance(prev, EstimationResult):
            try:
                ra, rd = (float(v) for v in prev)
            except (TypeError, ValueError) as exc:
                raise EstimationError(
                    "Prior.previous must be an EstimationResult or a pair (rho_a, rho_d)"
                ) from exc
            if not (math.isfinite(ra) and math.isfinite(rd)):
                raise EstimationError(f"Prior.previous must be finite, got {(ra, rd)}")
            object.__setattr__(self, "previous", (ra, rd))

    @property
    def previous_rho(self) -> tuple[float, float] | None:
        """``(rho_a, rho_d)`` of the previous estimate, or None."""
        prev = self.previous
        if prev is None:
            return None
        if isinstance(prev, EstimationResult):
            if not prev.success:
                return None
            return (prev.rho_a, prev.rho_d)
        return prev

    def to_dict(self) -> dict:
        return to_jsonable({"theta_sign": self.theta_sign, "near_symmetric": self.near_symmetric,
                          "previous": self.previous_rho, "focal_range": self.focal_range})


@dataclass
class EstimationResult(SymmetryMeasures):
    """The estimated epipoles of an actual (a) and a desired (d) view.

    Attributes
    ----------
    rho_a, rho_d : float
        Inverse epipole displacements ``1 / de`` (1/pixel, 0 at infinity).
    kappa : float
        Label scale ``eta_d = kappa eta_a`` (equals ``p = r_act / r_des`` for the
        configuration of Section 3.2); 1 in the symmetric form.
    objective : float
        Objective at the chosen minimum (dimensionless for the default form and the
        grid search, pixels squared for the paper's forms).
    success : bool
        Whether the estimate can be used: exactly one candidate is left after the
        orientation checks, the priors and the chi-square test (or the caller accepted
        an ambiguous estimate, ``EstimatorOptions.accept_ambiguous``).
    reason : str
        Why not (or a note, for example about ambiguity), "" otherwise.
    ambiguous : bool
        More than one candidate is left: another distinct minimum's weighted residual
        is not significantly worse than the chosen one's (chi-square test at
        ``EstimatorOptions.ambiguity_level``; a factor ``ambiguity_factor`` on the
        objective for the grid search). An ambiguous estimate has ``success = False``
        unless accepted; :attr:`candidates` lists them all.
    minima : list of Minimum
        Every distinct minimum found, best objective first (each with why it was
        rejected, if it was).
    std_deg : (float, float)
        First-order standard deviation of the chosen baseline direction in views a and
        d, degrees (:mod:`epiopt.estimation.uncertainty`; NaN where not assessed).
    chi2, dof : float, int
        The chosen minimum's weighted residual and its degrees of freedom.
    noise_px : (list of float, list of float)
        The contour noise (pixels) of each object in views a and d that weighted the
        residuals.
    starts : list of StartOutcome
        Every start tried, including screened ones, in order.
    time_s : float
        Wall time of the whole call, seconds.
    tangents : dict
        ``{"a": s_a, "d": s_d}``: B-spline parameters of the tangency points at the
        chosen minimum, arrays of shape ``(n_objects, 2)`` (the two outer tangents of
        each object, in corresponding order in the two views); ``"labels_a"``,
        ``"labels_d"``: their labels ``eta`` (pixels, centred); ``"inner_objects"``,
        ``"inner_a"``, ``"inner_d"``: the object and the parameters in both views of
        each pair of corresponding inner tangencies used (arrays of length
        :attr:`n_inner`).
    n_inner : int
        Pairs of inner epipolar tangencies of non-convex contours the chosen minimum
        used besides the outer tangents (``EstimatorOptions.inner_tangencies``; 0 for
        convex contours and for the paper's forms and the grid search).
    method : str
        ``"nlp"``, ``"paper"`` or ``"grid"``.
    variant : str
        ``"general"``, ``"calibrated"`` or ``"symmetric"``.
    principal_point : tuple of float
        ``(u0, v0)`` used, pixels.
    scale : float
        The pixel scale ``L`` of the scaled unknowns ``r = L rho`` (the focal length
        when known), pixels.
    warm : bool
        The estimate came from a warm-started single solve.
    chosen_by : str
        ``"objective"`` or the prior that chose among equally good minima.
    """

    rho_a: float
    rho_d: float
    kappa: float
    objective: float
    success: bool
    reason: str = ""
    ambiguous: bool = False
    minima: list[Minimum] = field(default_factory=list)
    starts: list[StartOutcome] = field(default_factory=list)
    time_s: float = 0.0
    tangents: dict = field(default_factory=dict)
    method: str = "nlp"
    variant: str = "general"
    principal_point: tuple[float, float] = (0.0, 0.0)
    scale: float = 1.0
    warm: bool = False
    chosen_by: str = "objective"
    solver_state: dict | None = field(default=None, repr=False)
    std_deg: tuple[float, float] = (math.nan, math.nan)
    chi2: float = math.nan
    dof: int = 0
    noise_px: tuple[list, list] = ((), ())
    n_inner: int = 0

    @property
    def candidates(self) -> list[Minimum]:
        """The minima left after the checks and the test (more than one: ambiguous)."""
        return [m for m in self.minima if not m.rejected]

    @property
    def theta_deg(self) -> float:
        """Relative rotation ``alpha_d - alpha_a`` of the chosen minimum, degrees."""
        best = self._chosen()
        return best.theta_deg if best is not None else math.nan

    def _chosen(self) -> Minimum | None:
        for m in self.minima:
            if m.rho_a == self.rho_a and m.rho_d == self.rho_d:
                return m
        return None

    @classmethod
    def failed(cls, reason: str, minima: list[Minimum], **fields: Any) -> EstimationResult:
        """A failed result (``success = False``) that reports the best minimum found.

        ``rho_a``, ``rho_d``, ``kappa`` and ``objective`` are those of ``minima[0]`` (the
        best, rejected, minimum), NaN when none was found; ``fields`` are the other
        attributes.
        """
        best = minima[0] if minima else None
        return cls(rho_a=best.rho_a if best else math.nan,
                   rho_d=best.rho_d if best else math.nan,
                   kappa=best.kappa if best else math.nan,
                   objective=best.objective if best else math.nan, success=False,
                   reason=reason, minima=minima, **fields)

    # ------------------------------------------------------------ derived values
    @property
    def de_a(self) -> float:
        """Displacement of the actual epipole, Eq. (8), pixels (``+-inf`` at infinity)."""
        return displacement(self.rho_a)

    @property
    def de_d(self) -> float:
        """Displacement of the desired epipole, Eq. (8), pixels."""
        return displacement(self.rho_d)

    def _epipole(self, de: float) -> tuple[float, float] | None:
        if not math.isfinite(de):
            return None
        return (self.principal_point[0] + de, self.principal_point[1])

    @property
    def e_a(self) -> tuple[float, float] | None:
        """Actual epipole, pixels ``(u, v)``, or None at infinity (or unknown)."""
        return self._epipole(self.de_a)

    @property
    def e_d(self) -> tuple[float, float] | None:
        """Desired epipole, pixels ``(u, v)``, or None at infinity (or unknown)."""
        return self._epipole(self.de_d)

    @property
    def focal_implied(self) -> float:
        """The focal length the estimate implies (:func:`implied_focal`), pixels.

        A by-product of the uncalibrated general variant (``nan`` where the estimate
        does not determine it, negative where no real camera fits); for the
        calibrated variant it returns the given focal length.
        """
        return implied_focal(self.rho_a, self.rho_d, self.kappa)

    @property
    def n_starts_run(self) -> int:
        """Number of starts that reached IPOPT."""
        return sum(1 for s in self.starts if s.status != "screened")

    def to_dict(self) -> dict:
        """A JSON-ready dict (infinite or undefined values become ``None``)."""
        return to_jsonable({
            "rho_a": self.rho_a, "rho_d": self.rho_d, "de_a": self.de_a, "de_d": self.de_d,
            "e_a": self.e_a, "e_d": self.e_d, "m_a": self.m_a, "m_s": self.m_s,
            "kappa": self.kappa, "focal_implied": self.focal_implied,
            "objective": self.objective, "success": self.success,
            "reason": self.reason, "ambiguous": self.ambiguous,
            "minima": [m.to_dict() for m in self.minima],
            "starts": [s.to_dict() for s in self.starts],
            "time_s": self.time_s, "tangents": self.tangents, "method": self.method,
            "variant": self.variant, "principal_point": self.principal_point,
            "scale": self.scale, "warm": self.warm, "chosen_by": self.chosen_by,
            "std_deg": self.std_deg, "chi2": self.chi2, "dof": self.dof,
            "theta_deg": self.theta_deg, "noise_px": self.noise_px, "n_inner": self.n_inner,
            "candidates": [self.minima.index(m) for m in self.candidates],
        })
