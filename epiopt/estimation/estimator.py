"""The epipole estimator: built-once IPOPT problems, multi-start and warm-started solves.

:class:`EpipoleEstimator` estimates the epipoles of an actual and a desired view of
the same objects from their apparent contours (closed B-splines, one per object, in
corresponding order), by one of three methods:

``"nlp"`` (default)
    The default form of :mod:`epiopt.estimation.nlp`: homogeneous horizon epipoles
    ``e = (1, 0, r)``, well conditioned up to and at the goal (epipoles at infinity).
``"paper"``
    The paper's Eq. (9) (``symmetric=True``) and Eq. (11) forms in the displacements
    ``w`` (:mod:`epiopt.estimation.paper`), as published.
``"grid"``
    The grid-search baseline (:func:`epiopt.estimation.grid.grid_search`).

Cold solve
    1. the objective of the default form, with ``kappa`` eliminated, is evaluated in
       numpy on a coarse periodic grid of homogeneous epipoles using polygon tangents
       (:func:`epiopt.estimation.starts.grid_starts`; vectorised, so much faster than
       calling :func:`epiopt.tangents.tangent_parameters` at every grid point);
       epipoles inside a contour are screened out;
    2. the best distinct candidates (grid and profile minima, and sub-cell crossings
       of pairs of label equations, which find narrow minima on the floors of long
       valleys) are the IPOPT starts, their tangency parameters refined by a few
       Newton steps on the splines (:class:`epiopt.estimation.tangency.ContourSet`);
    3. each start is solved; solutions that are not on the two outer tangents of every
       contour are rejected; non-convex contours add their inner tangencies seen from
       each solution, solved again with those that fit within the noise
       (``EstimatorOptions.inner_tangencies``); the rest are grouped into distinct
       minima, the best (or the prior's choice) is returned, and ambiguity is flagged
       (:mod:`epiopt.estimation.selection`).
Warm solve (``warm_start=previous_result``)
    One IPOPT run from the previous solution (its ``rho_a``, ``rho_d``, ``kappa`` and
    multipliers; tangency parameters re-found on the new contours, whose spline
    parametrisation may differ from frame to frame), falling back to a cold solve with
    the previous estimate as prior when it fails.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any

import numpy as np

from ..errors import EstimationError
from ..tangents import label_denominator
from . import inputs
from .charts import (
    angle_distance_deg,
    canonical_t,
    rho_from_t,
    t_from_rho,
)
from .focal import profile_focal
from .grid import grid_search
from .labels import label_objective, p_from_kappa, tangent_tables
from .nlp import KAPPA_MAX, KAPPA_MIN, build_default
from .options import EstimatorOptions
from .orientation import orient_any
from .paper import build_paper
from .problem import Problem, RunOutcome, get_problem, ipopt_options, sqp_options
from .result import EstimationResult, Prior, StartOutcome, implied_focal
from .selection import Candidate, choose, cluster
from .solvers import compile_requested
from .starts import GridStart, grid_starts
from .uncertainty import chi2_quantile, statistics, weighted_residuals
from .views import SolveData, identical_views, prepare_views

__all__ = ["METHODS", "EpipoleEstimator"]

#: The estimation methods of ``EpipoleEstimator(method=...)``.
METHODS = ("nlp", "paper", "grid")


class EpipoleEstimator:
    """Estimate the epipoles of two views from corresponding apparent contours.

    Parameters
    ----------
    n_objects : int
        Number of objects (contour pairs) of every solve. The general case needs at
        least 2, the calibrated and symmetric cases at least 1
        (:mod:`epiopt.estimation.inputs`); fewer is refused.
    method : {"nlp", "paper", "grid"}
        See the module docstring.
    calibrated : bool
        Use the known focal length (``solve(..., focal=fu)``) through the label scale
        ``kappa(rho_a, rho_d)``. Not available for the paper's forms.
    symmetric : bool
        Assume the symmetric configuration of Fig. 3 (``p = 1``): ``rho_d = -rho_a``,
        one unknown (the paper's Eq. (9)). The focal length is then not needed.
    n_ctrl : int or None
        Number of control points of the splines to expect; when given the NLP is built
        now, otherwise on the first solve. Splines with other numbers of control
        points get their own (cached) NLP structure.
    options : EstimatorOptions

    Raises
    ------
    EstimationError
        for an unknown method, an under-determined request, or the paper's forms
        with ``calibrated=True``.
    """

    def __init__(self, n_objects: int, *, method: str = "nlp", calibrated: bool = False,
                 symmetric: bool = False, n_ctrl: int | None = None,
                 options: EstimatorOptions | None = None) -> None:
        if method not in METHODS:
            raise EstimationError(f"method must be one of {METHODS}, got {method!r}")
        self.method = method
        self.symmetric = bool(symmetric)
        self.calibrated = bool(calibrated) and not self.symmetric
        self.variant = inputs.variant_name(self.calibrated, self.symmetric)
        if method == "paper" and self.calibrated:
            raise EstimationError(
                "the paper's forms (Eq. (9) and Eq. (11)) do not use the focal length: "
                "use method='nlp' for the calibrated variant"
            )
        self.n_objects = inputs.check_n_objects(n_objects, self.variant)
        self.options = options if options is not None else EstimatorOptions()
        if not isinstance(self.options, EstimatorOptions):
            raise EstimationError("options must be an EstimatorOptions")
        self._problems: dict[tuple, Problem] = {}
        self._twins: dict[float, EpipoleEstimator] = {}  # calibrated, for module focal
        if n_ctrl is not None and method != "grid":
            if isinstance(n_ctrl, bool) or int(n_ctrl) != n_ctrl or int(n_ctrl) < 4:
                raise EstimationError(f"n_ctrl must be an integer >= 4, got {n_ctrl!r}")
            sig = (int(n_ctrl),) * self.n_objects
            self._problem(sig, sig)

    def __repr__(self) -> str:
        return (f"EpipoleEstimator(n_objects={self.n_objects}, method={self.method!r}, "
                f"variant={self.variant!r})")

    def __getstate__(self) -> dict:
        # CasADi solvers are not sent to other processes: they are rebuilt (and cached
        # per process) on the first solve there.
        state = self.__dict__.copy()
        state["_problems"] = {}
        state["_twins"] = {}
        return state

    # ------------------------------------------------------------------ problems
    @property
    def form(self) -> str:
        return "paper" if self.method == "paper" else "nlp"

    def _problem(self, n_ctrl_a: tuple[int, ...], n_ctrl_d: tuple[int, ...],
                 inner: tuple[int, ...] = ()) -> Problem:
        sig = (n_ctrl_a, n_ctrl_d, inner) if inner else (n_ctrl_a, n_ctrl_d)
        prob = self._problems.get(sig)
        if prob is None:
            o = self.options
            cold = ipopt_options(o.max_iter, o.tol, o.ipopt, warm=False)
            warm = ipopt_options(o.warm_max_iter, o.tol, o.ipopt, warm=True)
            if self.form == "paper":
                key = ("paper", self.variant, n_ctrl_a, n_ctrl_d)

                def builder():
                    return build_paper(self.variant, n_ctrl_a, n_ctrl_d)
            else:
                key = ("nlp", self.variant, n_ctrl_a, n_ctrl_d)
                if inner:  # inner tangencies: another structure (convex keys unchanged)
                    key = (*key, ("inner", inner))

                def builder():
                    return build_default(self.variant, n_ctrl_a, n_ctrl_d, inner)
            sqp = sqp_options(o.warm_max_iter, o.tol) if o.warm_sqp else None
            prob = get_problem(key, builder, cold, warm, sqp,
                               compiled=compile_requested(o.compiled))
            self._problems[sig] = prob
        return prob

    # ------------------------------------------------------------------ encoding
    def _params(self, d: SolveData) -> np.ndarray:
        parts = [s.coefficients for s in d.splines_a] + [s.coefficients for s in d.splines_d]
        tail = [d.pp[0], d.pp[1]] if self.form == "paper" else [d.pp[0], d.pp[1], d.L, d.phi]
        return np.concatenate([*parts, np.asarray(tail, dtype=float)])

    def _encode(self, d: SolveData, t_a: float, t_d: float, kappa: float,
                s_a: np.ndarray, s_d: np.ndarray, inner=None) -> np.ndarray:
        """Solution vector from epipole angles, ``kappa'`` and tangency parameters."""
        if self.form == "paper":
            wmax = self.options.paper_w_max_factor * d.L

            def w_of(t):  # w = de = L cot t; the epipole at infinity is far, not infinite
                tn = math.tan(t)
                return math.copysign(wmax, tn) if abs(tn) * wmax < d.L else d.L / tn
            head = [w_of(t_a)] if self.symmetric else [w_of(t_a), w_of(t_d)]
        else:
            head = [t_a] if self.symmetric else [t_a, t_d, kappa]
        tail = [] if inner is None else [np.ravel(inner[1]), np.ravel(inner[2])]
        return np.concatenate([np.asarray(head, float), np.ravel(s_a), np.ravel(s_d), *tail])

    def _decode(self, prob: Problem, d: SolveData, x: np.ndarray):
        """``(t_a, t_d, kappa', s_a (K, 2), s_d (K, 2))`` from a solution vector.

        Angles are returned in the canonical chart ``[-pi/2, pi/2)``; ``kappa'`` changes
        sign with each homogeneous epipole moved by pi (the objective is unchanged).
        For the paper's forms ``kappa'`` is fitted to the labels.
        """
        lay = prob.layout
        K = lay["K"]
        s_a = np.asarray(x[lay["s_a"]]).reshape(K, 2)
        s_d = np.asarray(x[lay["s_d"]]).reshape(K, 2)
        if self.form == "paper":
            w_a = x[0]
            w_d = -x[0] if self.symmetric else x[1]
            t_a, t_d = math.atan2(d.L, w_a), math.atan2(d.L, w_d)
            t_a, t_d = float(canonical_t(t_a)), float(canonical_t(t_d))
            kappa = 1.0 if self.symmetric else self._fit_kappa(d, t_a, t_d, s_a, s_d)
            return t_a, t_d, kappa, s_a, s_d
        if self.symmetric:
            # rho_d = -rho_a exactly: one angle, its negative (the chart is symmetric)
            t_a = float(canonical_t(x[0]))
            return t_a, -t_a, 1.0, s_a, s_d
        t_a, t_d, kappa = x[0], x[1], x[2]
        ca_, cd_ = canonical_t(t_a), canonical_t(t_d)
        flips = round((t_a - ca_) / math.pi) + round((t_d - cd_) / math.pi)
        if flips % 2:
            kappa = -kappa
        return float(ca_), float(cd_), float(kappa), s_a, s_d

    def _pencil(self, d: SolveData, t: float, splines, s: np.ndarray):
        """``(v, D)`` (scaled) of the tangency points of one view, (K, 2) each."""
        v = np.empty_like(s)
        D = np.empty_like(s)
        for k, sp in enumerate(splines):
            x = (sp.evaluate(s[k]) - np.asarray(d.pp)) / d.L
            v[k] = x[:, 1]
            D[k] = label_denominator(x[:, 0], math.cos(t), math.sin(t))
        return v, D

    def _fit_kappa(self, d, t_a, t_d, s_a, s_d) -> float:
        """``kappa'`` that best maps the labels of a onto those of d (least squares)."""
        va, Da = self._pencil(d, t_a, d.splines_a, s_a)
        vd, Dd = self._pencil(d, t_d, d.splines_d, s_d)
        a, b = (va * Dd).ravel(), (vd * Da).ravel()
        den = float(a @ a)
        return float(a @ b / den) if den > 0 else math.nan

    # ------------------------------------------------------------------ checks
    def _solution_problems(self, d: SolveData, t_a: float, t_d: float, s_a, s_d) -> str:
        if not (math.isfinite(t_a) and math.isfinite(t_d)
                and np.all(np.isfinite(s_a)) and np.all(np.isfinite(s_d))):
            return "non-finite solution"
        return d.cs.outer_problems(s_a, s_d, t_a, t_d, tol=self.options.support_tol)

    def _threshold(self, prob: Problem) -> tuple[float, float]:
        """(largest usable objective, ambiguity floor) of the problem's form."""
        o = self.options
        if self.form == "paper":
            return (o.paper_max_rms_px**2 * prob.layout["n_terms"],
                    o.paper_objective_floor_px2)
        return o.max_objective, o.objective_floor

    # ------------------------------------------------------------------ starts
    def _start_tangents(self, d: SolveData, starts: list[GridStart]):
        """Refined tangency parameters ``(s_a, s_d)`` (K, 2) of every start, batched."""
        if not starts:
            return []
        n = self.options.n_samples
        K = len(d.splines_a)
        c = np.tile(np.repeat(np.arange(2 * K), 2), len(starts))
        s0 = np.concatenate([np.concatenate([st.idx_a.ravel(), st.idx_d.ravel()]) / n
                             for st in starts])
        t = np.concatenate([np.repeat([st.t_a, st.t_d], 2 * K) for st in starts])
        s = d.cs.refine(c, s0, t, self.options.newton_steps, 0.5 / n).reshape(len(starts), -1)
        return [(row[: 2 * K].reshape(K, 2), row[2 * K:].reshape(K, 2)) for row in s]

    def _point_start(self, d: SolveData, t_a: float, t_d: float, kappa: float | None = None
                     ) -> tuple[GridStart | None, str]:
        """The start at given epipole angles, or None and why it is infeasible.

        ``kappa``: the start's ``kappa'`` when known (a warm start's); with one sign of
        ``kappa'`` allowed the label objective is then not needed."""
        if self.symmetric:
            t_d = -t_a
        ta, td = tangent_tables(d.polys_a, t_a, d.polys_d, t_d)
        for view, tab in (("a", ta), ("d", td)):
            ins = np.flatnonzero(tab.inside[0])
            if ins.size:
                return None, (f"the epipole guess lies inside contour {int(ins[0])} of view "
                              f"{view}: no epipolar tangent exists")
        if kappa is not None and not self.symmetric and self.options.kappa_sign != 0:
            sign = self.options.kappa_sign
            idd = td.idx[0][:, ::-1] if sign < 0 else td.idx[0]
            return GridStart(t_a, t_d, kappa, math.nan, ta.idx[0].copy(), idd.copy(), sign), ""
        best = None
        signs = (1, -1) if self.options.kappa_sign == 0 else (self.options.kappa_sign,)
        for sign in (1,) if self.symmetric else signs:
            J, kappa = label_objective(ta, td, self.variant, phi=d.phi, kappa_sign=sign,
                                       outer=False)
            if best is None or J[0] < best.objective:
                idd = td.idx[0][:, ::-1] if sign < 0 else td.idx[0]
                best = GridStart(t_a, t_d, float(kappa[0]), float(J[0]), ta.idx[0].copy(),
                                 idd.copy(), sign)
        return best, ""

    # ------------------------------------------------------------------ running
    def _run_start(self, prob: Problem, d: SolveData, p: np.ndarray, start: GridStart,
                   s_a: np.ndarray, s_d: np.ndarray, origin: str,
                   warm_state: dict | None = None) -> tuple[StartOutcome, Candidate | None]:
        """One start: the outer tangents first; then (the default form) the inner
        tangencies seen from that solution's epipoles, or from the start's when that
        solve failed, that fit within the noise (:meth:`_consensus`), again from each new
        solution while their set changes."""
        kappa0 = start.kappa if math.isfinite(start.kappa) and start.kappa != 0 else 1.0
        if not self.symmetric and self.form == "nlp":
            kappa0 = float(np.clip(abs(kappa0), KAPPA_MIN, KAPPA_MAX)) * start.sign
        ws = warm_state
        if ws is not None and ws.get("key") != prob.key:
            ws = {**ws, "lam_x": None, "lam_g": None}  # the multipliers of another structure
        outcome, cand = self._run_one(prob, d, p, start, s_a, s_d, origin, ws, kappa0)
        if not (self.form == "nlp" and self.options.inner_tangencies):
            return outcome, cand
        outer = cand
        # every inner tangency pair seen from the solution (from the start when that
        # solve failed), then those of them that fit
        first = start if cand is None else GridStart(
            cand.state["t_a"], cand.state["t_d"], cand.state["kappa_prime"], 0.0,
            start.idx_a, start.idx_d, start.sign)
        inner = self._inner_at(d, first.t_a, first.t_d, first.kappa if cand else kappa0)
        if not inner[0] and cand is not None:
            return outcome, cand  # none seen from the solution (every convex contour)
        if inner[0]:
            prob_i = self._problem(*prob.key[2:4], inner[0])
            s0 = (s_a, s_d) if cand is None else (cand.state["s_a"], cand.state["s_d"])
            out2, cand2 = self._run_one(prob_i, d, p, first, *s0, origin, None,
                                        first.kappa if cand else kappa0, inner)
            outcome.time_s, outcome.iterations = (outcome.time_s + out2.time_s,
                                                  outcome.iterations + out2.iterations)
            if cand2 is not None:
                outcome.solution, outcome.objective = out2.solution, out2.objective
                outcome.status, outcome.success, outcome.message = out2.status, True, ""
                cand = cand2
            elif cand is None:
                outcome.message = "; ".join(m for m in (outcome.message, (
                    f"with {len(inner[0])} inner tangency pairs: "
                    + (out2.message or out2.status))) if m)
        if cand is None:
            return outcome, cand
        for _ in range(4):
            st = cand.state
            used = st.get("inner", ((), np.empty(0), np.empty(0)))
            inner = self._consensus(d, st)
            if len(inner[0]) == len(used[0]) and np.allclose(inner[1], used[1], atol=1e-6):
                break
            again = GridStart(st["t_a"], st["t_d"], st["kappa_prime"], 0.0, start.idx_a,
                              start.idx_d, start.sign)
            prob_i = self._problem(*prob.key[2:4], inner[0]) if inner[0] else prob
            out2, cand2 = self._run_one(prob_i, d, p, again, st["s_a"], st["s_d"], origin,
                                        None, again.kappa, inner if inner[0] else None)
            outcome.time_s, outcome.iterations = (outcome.time_s + out2.time_s,
                                                  outcome.iterations + out2.iterations)
            if cand2 is None:
                break
            outcome.solution, outcome.objective = out2.solution, out2.objective
            cand = cand2
        if outer is not None and cand.state.get("inner") and not self._inner_fit(d, cand.state):
            cand = outer  # no consensus reached: the outer tangents' solution
        cand.state["base_key"] = prob.key  # the structure a warm start begins with
        return outcome, cand

    def _consensus(self, d: SolveData, st: dict):
        """The inner tangency pairs at a solution whose weighted residuals there are
        within ``inner_outlier_sigma`` (the worst ones dropped first)."""
        o = self.options
        objs, s_ai, s_di, _ = self._inner_at(d, st["t_a"], st["t_d"], st["kappa_prime"])
        while objs:
            inner = (objs, s_ai, s_di)
            w = weighted_residuals(d.cs, self.variant, st["t_a"], st["t_d"], st["kappa_prime"],
                                   st["s_a"], st["s_d"], sigma_a=d.noise_a, sigma_d=d.noise_d,
                                   phi=d.phi, inner=inner)
            if w is None:
                break
            wi = np.abs(w[2 * d.cs.K:])
            if wi.max() <= o.inner_outlier_sigma:
                return inner
            keep = wi <= max(o.inner_outlier_sigma, 0.5 * wi.max())
            objs = tuple(k for k, ok in zip(objs, keep, strict=True) if ok)
            s_ai, s_di = s_ai[keep], s_di[keep]
        return (), np.empty(0), np.empty(0)

    def _inner_fit(self, d: SolveData, st: dict) -> bool:
        """Every inner tangency pair of a solution fits there within the noise."""
        w = weighted_residuals(d.cs, self.variant, st["t_a"], st["t_d"], st["kappa_prime"],
                               st["s_a"], st["s_d"], sigma_a=d.noise_a, sigma_d=d.noise_d,
                               phi=d.phi, inner=st["inner"])
        return w is not None and np.abs(w[2 * d.cs.K:]).max() <= self.options.inner_outlier_sigma

    def _inner_at(self, d: SolveData, t_a: float, t_d: float, kappa: float):
        o = self.options
        return d.cs.inner_pairs(t_a, t_d, kappa, n_dense=o.inner_samples,
                                min_depth_px=o.inner_min_depth_px,
                                match_deg=o.inner_match_deg, newton_steps=o.newton_steps)

    def _run_one(self, prob: Problem, d: SolveData, p: np.ndarray, start: GridStart,
                 s_a: np.ndarray, s_d: np.ndarray, origin: str, warm_state: dict | None,
                 kappa0: float, inner=None) -> tuple[StartOutcome, Candidate | None]:
        x0 = self._encode(d, start.t_a, start.t_d, kappa0, s_a, s_d, inner)
        x0_info = {"rho_a": float(rho_from_t(start.t_a, d.L)),
                   "rho_d": float(rho_from_t(start.t_d, d.L)), "origin": origin}
        if not self.symmetric:
            x0_info["kappa"] = p_from_kappa(kappa0, start.t_a, start.t_d)
        kw: dict[str, Any] = {"sqp_first": self.options.cold_sqp and self.options.warm_sqp}
        if warm_state is not None:
            kw.update(warm=True, lam_x0=warm_state["lam_x"], lam_g0=warm_state["lam_g"])
        out: RunOutcome = prob.run(x0, p, **kw)
        outcome = StartOutcome(x0=x0_info, status=out.status, iterations=out.iterations,
                               objective=out.f, time_s=out.time_s)
        if out.error:
            outcome.message = f"CasADi error: {out.error}"
            return outcome, None
        t_a, t_d, kappa, sa, sd = self._decode(prob, d, out.x)
        rho_a, rho_d = float(rho_from_t(t_a, d.L)), float(rho_from_t(t_d, d.L))
        p_kappa = p_from_kappa(kappa, t_a, t_d)
        outcome.solution = {"rho_a": rho_a, "rho_d": rho_d, "kappa": p_kappa}
        if not out.converged:
            outcome.message = f"IPOPT did not converge ({out.status})"
            return outcome, None
        if not math.isfinite(out.f):
            outcome.message = "non-finite objective"
            return outcome, None
        msg = self._solution_problems(d, t_a, t_d, sa, sd)
        if not msg and inner is not None:
            lay = prob.layout
            inner = (inner[0], out.x[lay["s_ai"]], out.x[lay["s_di"]])
            msg = d.cs.inner_problems(inner[0], inner[1], inner[2], sa, sd, t_a, t_d, kappa)
        if msg:
            outcome.message = f"solution rejected: {msg}"
            return outcome, None
        if not self.symmetric:
            pairing = d.cs.pairing_sign(sa, sd, t_a, t_d)
            allowed = (1, -1) if self.options.kappa_sign == 0 else (self.options.kappa_sign,)
            if pairing == 0 or not (KAPPA_MIN <= kappa * pairing <= KAPPA_MAX):
                outcome.message = ("solution rejected: the label scale kappa' = "
                                   f"{kappa:.3g} is inconsistent with the order of the "
                                   "tangents (a tangent correspondence no planar motion gives)")
                return outcome, None
            if pairing not in allowed:
                outcome.message = (f"solution rejected: p = kappa = {p_kappa:.3g} has the sign "
                                   f"{pairing:+d}, excluded by kappa_sign = "
                                   f"{self.options.kappa_sign:+d}")
                return outcome, None
        outcome.success = True
        state = {"key": prob.key, "x": out.x, "lam_x": out.lam_x, "lam_g": out.lam_g,
                 "t_a": t_a, "t_d": t_d, "kappa_prime": kappa, "s_a": sa, "s_d": sd,
                 "scale": d.L}
        if inner is not None:
            state["inner"] = inner
        return outcome, Candidate(-1, rho_a, rho_d, p_kappa, out.f, state)

    # ------------------------------------------------------------------ solve
    def _prepare(self, splines_a, splines_d, principal_point, focal, image_shapes) -> SolveData:
        return prepare_views(splines_a, splines_d, principal_point, focal, image_shapes,
                             n_objects=self.n_objects, variant=self.variant,
                             calibrated=self.calibrated, options=self.options)

    def solve(self, splines_a, splines_d, principal_point, *, focal: float | None = None,
              warm_start: EstimationResult | None = None, prior: Prior | None = None,
              starts=None, image_shapes=None) -> EstimationResult:
        """Estimate the epipoles from corresponding contours of views a and d.

        Parameters
        ----------
        splines_a, splines_d : list of ClosedBSpline (or of (M, 2) point arrays)
            One closed contour per object, pixels, in the same object order in both
            views (point arrays are fitted with
            :func:`~epiopt.contours.fit_closed_bspline`).
        principal_point : (u0, v0)
            Pixels; the only intrinsics the uncalibrated variants need.
        focal : float, optional
            Focal length ``fu`` in pixels: required by the calibrated variant; for the
            others it only sets the scale ``L`` (so that ``psi`` is the baseline angle).
        warm_start : EstimationResult, optional
            The previous frame's result (same estimator structure): one warm IPOPT run
            from it, a cold solve if that fails.
        prior : Prior, optional
            Prior knowledge to choose among ambiguous minima.
        starts : sequence of (rho_a, rho_d), optional
            Starts (1/pixel) to use instead of the grid (``rho_d`` is ignored in the
            symmetric case). Starts inside a contour are screened out.
        image_shapes : pair of shapes, optional
            ``(image_a.shape, image_d.shape)``: refused when they differ.

        Returns
        -------
        EstimationResult
            ``success = False`` with a ``reason`` when no usable estimate was found.

        Raises
        ------
        EstimationError
            for malformed or inconsistent input (different numbers of contours,
            NaN or empty contours, a bad principal point or focal length, images of
            different sizes, an under-determined request).
        """
        t0 = time.perf_counter()
        if prior is not None and not isinstance(prior, Prior):
            raise EstimationError(f"prior must be an epiopt Prior, got {type(prior).__name__}")
        if warm_start is not None and not isinstance(warm_start, EstimationResult):
            raise EstimationError("warm_start must be the EstimationResult of a previous solve")
        if self.method == "grid":
            return grid_search(splines_a, splines_d, principal_point, focal=focal,
                               calibrated=self.calibrated, symmetric=self.symmetric,
                               resolution=self.options.grid_resolution,
                               n_samples=self.options.grid_samples, prior=prior,
                               options=self.options, image_shapes=image_shapes)
        d = self._prepare(splines_a, splines_d, principal_point, focal, image_shapes)
        same = (identical_views(d, self.options.identical_views_sigma)
                if self.options.refuse_identical_views else "")
        if same:
            res = EstimationResult.failed(same, [], method=self.method, variant=self.variant,
                                          principal_point=d.pp, scale=d.L,
                                          noise_px=(d.noise_a, d.noise_d))
            res.time_s = time.perf_counter() - t0
            return res
        prob = self._problem(tuple(s.n_ctrl for s in d.splines_a),
                             tuple(s.n_ctrl for s in d.splines_d))
        p = self._params(d)
        outcomes: list[StartOutcome] = []
        notes: list[str] = []
        if warm_start is not None:
            res = self._solve_warm(prob, d, p, warm_start, outcomes, notes)
            if res is not None:
                res.time_s = time.perf_counter() - t0
                return res
            if prior is None:
                prior = Prior(previous=warm_start)
        res = self._solve_cold(prob, d, p, prior, starts, outcomes, notes)
        res.time_s = time.perf_counter() - t0
        return res

    def _solve_warm(self, prob, d, p, prev: EstimationResult, outcomes, notes):
        state = prev.solver_state
        if state is None or state.get("base_key", state.get("key")) != prob.key \
                or not prev.success:
            notes.append("warm start not usable (no solver state of this structure, or the "
                         "previous solve failed): cold solve")
            return None
        t_a, t_d = float(t_from_rho(prev.rho_a, d.L)), float(t_from_rho(prev.rho_d, d.L))
        kappa = None
        if not self.symmetric and math.isfinite(prev.kappa):
            kappa = prev.kappa * math.cos(t_a) / math.cos(t_d)  # kappa' from p
        start, why = self._point_start(d, t_a, t_d, kappa)
        if start is None:
            outcomes.append(StartOutcome({"rho_a": prev.rho_a, "rho_d": prev.rho_d,
                                          "origin": "warm"}, "screened", message=why))
            notes.append(f"warm start screened out ({why}): cold solve")
            return None
        if kappa is not None:
            start.kappa = kappa
        (s_a, s_d), = self._start_tangents(d, [start])
        outcome, cand = self._run_start(prob, d, p, start, s_a, s_d, "warm", warm_state=state)
        outcomes.append(outcome)
        fmax, floor = self._threshold(prob)
        if cand is None or cand.objective > fmax:
            why = outcome.message or f"objective {outcome.objective:.3g} above {fmax:g}"
            notes.append(f"warm start failed ({why}): cold solve")
            return None
        cand.start = 0
        minima = cluster([cand], d.L, self.options.distinct_deg)
        self._assess(d, minima, None)
        why = minima[0].rejected or self._misfit(minima[0])
        if why:
            notes.append(f"warm start rejected ({why}): cold solve")
            return None
        res = self._result(d, minima[0], minima, outcomes, ambiguous=prev.ambiguous,
                           chosen_by="warm start", notes=notes)
        res.warm = True
        if prev.ambiguous:
            res.reason = ("warm start from an ambiguous estimate (ambiguity inherited, not "
                          "re-assessed)")
        return res

    def _solve_cold(self, prob, d, p, prior, user_starts, outcomes, notes):
        o = self.options
        grid_list: list[tuple[GridStart, str]] = []
        if user_starts is not None:
            try:
                pairs = [(float(s[0]), float(s[-1])) for s in user_starts]
            except (TypeError, ValueError, IndexError) as exc:
                raise EstimationError("starts must be a sequence of (rho_a, rho_d) pairs") \
                    from exc
            if not pairs:
                raise EstimationError("starts is empty")
            for ra, rd in pairs:
                if math.isnan(ra) or math.isnan(rd):
                    raise EstimationError(f"start {(ra, rd)} is not a number")
                st, why = self._point_start(d, float(t_from_rho(ra, d.L)),
                                            float(t_from_rho(rd, d.L)))
                if st is None:
                    outcomes.append(StartOutcome({"rho_a": ra, "rho_d": rd, "origin": "user"},
                                                 "screened", message=why))
                else:
                    grid_list.append((st, "user"))
        else:
            gs, info = grid_starts(d.polys_a, d.polys_d, self.variant, n_grid=o.start_grid,
                                   n_starts=o.n_starts, phi=d.phi, kappa_sign=o.kappa_sign,
                                   min_sep_deg=o.start_separation_deg)
            if not gs:
                notes.append(f"no feasible epipole on the start grid ({info['n_cells']} "
                             "cells, every one inside a contour)")
            grid_list = [(g, "grid") for g in gs]
        cands: list[Candidate] = []
        refined = self._start_tangents(d, [st for st, _ in grid_list])
        for (st, origin), (s_a, s_d) in zip(grid_list, refined, strict=True):
            outcome, cand = self._run_start(prob, d, p, st, s_a, s_d, origin)
            outcomes.append(outcome)
            if cand is not None:
                cand.start = len(outcomes) - 1
                cands.append(cand)
        fmax, floor = self._threshold(prob)
        minima = cluster(cands, d.L, o.distinct_deg)
        for m in minima:
            if not m.objective <= fmax:
                m.rejected = f"objective {m.objective:.3g} above {fmax:g}"
        if not any(m.objective <= fmax for m in minima):
            return self._failure(d, minima, outcomes, notes, "", fmax)
        self._assess(d, [m for m in minima if not m.rejected], prior)
        minima = self._merge(minima)
        kept = [m for m in minima if not m.rejected]
        if self.variant == "general":
            profile_focal(kept, prior, lambda ra, rd, f: self._calibrated_fit(d, ra, rd, f))
        if not kept:
            reasons = "; ".join(sorted({m.rejected for m in minima}))
            return self._failure(d, minima, outcomes, notes,
                                 f"every minimum was rejected: {reasons}", fmax)
        choice = choose(kept, prior, d.L, ambiguity_factor=o.ambiguity_factor, floor=floor,
                        max_objective=fmax, level=o.ambiguity_level,
                        margin=o.ambiguity_margin,
                        inner_level=o.inner_fit_level if o.inner_tangencies else None,
                        inner_min_support=o.inner_min_support, inner_margin=o.inner_margin)
        for m in kept:
            m.rejected = choice.rejected.get(id(m), "")
        if choice.minimum is None:
            return self._failure(d, minima, outcomes, notes, choice.note, fmax)
        misfit = self._misfit(choice.minimum)
        if misfit:
            return self._failure(d, minima, outcomes, notes, misfit, fmax)
        if choice.note:
            notes.append(choice.note)
        return self._result(d, choice.minimum, minima, outcomes, ambiguous=choice.ambiguous,
                            chosen_by=choice.chosen_by, notes=notes)

    # ------------------------------------------------------------------ assessment
    def _focal_guess(self, d: SolveData, m, prior: Prior | None) -> float:
        """The focal length (pixels) to reconstruct a minimum with: the known one, the one
        the minimum implies, the prior's range's geometric mean, or the pixel scale."""
        if d.focal is not None:
            return d.focal
        f = m.focal_implied
        if math.isfinite(f) and f > 0:
            return f
        if prior is not None and prior.focal_range is not None:
            return math.sqrt(prior.focal_range[0] * prior.focal_range[1])
        return d.L

    def _focal_candidates(self, d: SolveData, fu: float, prior: Prior | None) -> list[float]:
        """Focal lengths (pixels) under which a minimum may be a real camera's motion.

        The known focal length alone; otherwise the best guess first, then a spread of
        plausible values (the focal length is the poorly determined unknown of the
        uncalibrated variant: a minimum is rejected only if none of them fits).
        """
        if d.focal is not None:
            return [d.focal]
        out = [fu] + [fu * k for k in (0.8, 1.25, 0.6, 1.6, 0.4, 2.5)]
        if prior is not None and prior.focal_range is not None:
            lo, hi = prior.focal_range
            out = [f for f in out if lo <= f <= hi] + [lo, hi]
        return out

    def _tangency_points(self, d: SolveData, s_a, s_d) -> tuple[np.ndarray, np.ndarray]:
        """Tangency points of both views, pixels centred on the principal point."""
        K = d.cs.K
        x = d.cs.outer_points(s_a, s_d) * d.L
        return x[: 2 * K], x[2 * K:]

    def _assess(self, d: SolveData, minima, prior: Prior | None) -> None:
        """Statistics and orientation of every minimum.

        Sets ``chi2``, ``dof``, ``std_deg`` (:func:`.uncertainty.statistics`: the
        noise-weighted residuals minimised from the NLP's minimum, the maximum-likelihood
        values kept in ``state["ml"]``) and ``orientation`` of each minimum; marks the
        minima no orientation makes real as rejected. The estimate itself stays the NLP's
        minimum: on rendered images the maximum-likelihood point is no more accurate (the
        contour errors are partly systematic, beyond the noise model).
        """
        for m in minima:
            st = m.state
            if not st or "s_a" not in st:
                continue
            fu = self._focal_guess(d, m, prior)
            stats = statistics(d.cs, self.variant, st["t_a"], st["t_d"], st["kappa_prime"],
                               st["s_a"], st["s_d"], sigma_a=d.noise_a, sigma_d=d.noise_d,
                               phi=d.phi, fu=fu, inner=st.get("inner"))
            if stats is not None:
                # the estimate stays the NLP's minimum; chi2 and the covariance are those of
                # the noise-weighted residuals minimised from it (module uncertainty)
                ra, rd = stats.rho(d.L)
                st["ml"] = {"rho_a": ra, "rho_d": rd,
                            "kappa": p_from_kappa(stats.kappa_prime, stats.t_a, stats.t_d)}
                m.chi2, m.dof, m.std_deg = stats.chi2, stats.dof, stats.std_deg
                st["chi2_outer"] = stats.chi2
                if st.get("inner"):  # the outer tangents' share, to compare minima on
                    outer = statistics(d.cs, self.variant, st["t_a"], st["t_d"],
                                       st["kappa_prime"], st["s_a"], st["s_d"],
                                       sigma_a=d.noise_a, sigma_d=d.noise_d, phi=d.phi, fu=fu)
                    st["chi2_outer"] = outer.chi2 if outer is not None else math.nan
                if self.variant == "general":
                    m.focal_std = self._focal_std(d, st, stats.cov)
            pa, pd = self._tangency_points(d, st["s_a"], st["s_d"])
            orientation, why = orient_any(m.rho_a, m.rho_d, pa, pd,
                                          self._focal_candidates(d, fu, prior))
            m.orientation = orientation
            if orientation is None:
                m.rejected = why

    def _calibrated_fit(self, d: SolveData, rho_a: float, rho_d: float, focal: float):
        """The candidate minima ``[(psi_deg, chi2)]`` of the calibrated variant at ``focal``
        from one start at ``(rho_a, rho_d)``, same scale ``L`` (:mod:`.focal`)."""
        twin = self._twins.get(d.L)
        if twin is None:
            o = replace(self.options, scale=d.L, check_fit=False, accept_ambiguous=True,
                        max_std_deg=math.inf, refuse_identical_views=False)
            twin = self._twins[d.L] = EpipoleEstimator(self.n_objects, calibrated=True,
                                                       options=o)
        try:
            res = twin.solve(d.splines_a, d.splines_d, d.pp, focal=focal,
                             starts=[(rho_a, rho_d)])
        except EstimationError:
            return []
        return [(m.psi_deg, m.chi2) for m in res.candidates] if res.success else []

    def _focal_std(self, d: SolveData, st: dict, cov: np.ndarray) -> float:
        """First-order std (pixels) of the implied focal length, from the covariance of
        ``(t_a, t_d, kappa')`` (central differences of :func:`.result.implied_focal`)."""
        x0 = np.array([st["t_a"], st["t_d"], st["kappa_prime"]], dtype=float)

        def focal(x):
            rho_a, rho_d = float(rho_from_t(x[0], d.L)), float(rho_from_t(x[1], d.L))
            return implied_focal(rho_a, rho_d, p_from_kappa(x[2], x[0], x[1]))

        f0 = focal(x0)
        if not (math.isfinite(f0) and f0 > 0 and np.all(np.isfinite(cov))):
            return math.nan
        grad = np.zeros(3)
        for k in range(3):
            h = 1e-6 * max(1.0, abs(x0[k]))
            e = np.zeros(3)
            e[k] = h
            fp, fm = focal(x0 + e), focal(x0 - e)
            if not (math.isfinite(fp) and math.isfinite(fm)):
                return math.nan
            grad[k] = (fp - fm) / (2 * h)
        var = float(grad @ cov @ grad)
        return math.sqrt(var) if var >= 0 else math.nan

    def _merge(self, minima):
        """Minima that the refinement brought together (within ``distinct_deg``) as one.

        Kept in their order (the NLP's objective); a merged minimum keeps the record with
        the smaller ``chi2`` and the starts of both.
        """
        out = []
        tol = self.options.distinct_deg
        for m in minima:
            for k, n in enumerate(out):
                if (not m.rejected and not n.rejected
                        and angle_distance_deg(m.psi_deg[0], n.psi_deg[0]) < tol
                        and angle_distance_deg(m.psi_deg[1], n.psi_deg[1]) < tol):
                    keep, other = (m, n) if m.chi2 < n.chi2 else (n, m)
                    keep.starts = sorted(set(keep.starts) | set(other.starts))
                    out[k] = keep
                    break
            else:
                out.append(m)
        return out

    def _misfit(self, m) -> str:
        """Why the chosen minimum does not fit the contours within their noise, or ""."""
        if not (self.options.check_fit and math.isfinite(m.chi2) and m.dof >= 1):
            return ""
        limit = chi2_quantile(self.options.fit_level, m.dof)
        if m.chi2 <= limit:
            return ""
        return (f"the best minimum's weighted residual chi2 = {m.chi2:.3g} ({m.dof} degrees "
                f"of freedom) exceeds {limit:.3g}, its chi-square quantile at 1 - "
                f"{1 - self.options.fit_level:.1e}: "
                "the contours do not fit a planar motion within their noise (contours that "
                "do not correspond, the wrong variant, or contour errors above the noise "
                "model)")

    # ------------------------------------------------------------------ results
    def _result(self, d: SolveData, m, minima, outcomes, *, ambiguous, chosen_by, notes):
        state = m.state or {}
        tangents = {}
        if "s_a" in state:
            s_a, s_d = np.mod(state["s_a"], 1.0), np.mod(state["s_d"], 1.0)
            # the labels of the tangency points the solution's checks evaluated (kept by
            # the contour set; the same curve as ClosedBSpline.evaluate)
            x = d.cs.outer_points(state["s_a"], state["s_d"]).reshape(2, -1, 2, 2)
            labels = []
            for view, t in enumerate((state["t_a"], state["t_d"])):
                D = label_denominator(x[view, ..., 0], math.cos(t), math.sin(t))
                with np.errstate(divide="ignore", invalid="ignore"):
                    labels.append(d.L * x[view, ..., 1] * math.cos(t) / D)
            tangents = {"a": s_a, "d": s_d, "labels_a": labels[0], "labels_d": labels[1]}
            objs, s_ai, s_di = state.get("inner", ((), np.empty(0), np.empty(0)))
            tangents.update({"inner_objects": np.asarray(objs, dtype=int),
                             "inner_a": np.mod(s_ai, 1.0), "inner_d": np.mod(s_di, 1.0)})
        success = not ambiguous or self.options.accept_ambiguous
        if ambiguous and not success:
            notes = [*notes, "not used: the images do not decide between the candidates "
                     "(EstimatorOptions.accept_ambiguous returns the best one)"]
        if math.isfinite(m.chi2) and m.dof < 1 and not self.options.accept_ambiguous:
            success = False
            notes = [*notes, ("not used: the contours give no spare condition (as many "
                              "equations as unknowns, 0 degrees of freedom): every solution "
                              "fits them exactly, so a wrong one cannot be told from the "
                              "truth (more objects, or the inner tangencies of non-convex "
                              "contours, make the fit testable; "
                              "EstimatorOptions.accept_ambiguous returns it anyway)")]
        if math.isfinite(m.chi2):  # assessed: its uncertainty is known
            worst = max(m.std_deg)
            if not worst <= self.options.max_std_deg:  # NaN: undetermined
                success = False
                notes = [*notes, ("not used: the images determine the baseline direction only "
                                  f"to {worst:.3g} deg (one standard deviation; "
                                  f"EstimatorOptions.max_std_deg = "
                                  f"{self.options.max_std_deg:g})")]
        return EstimationResult(
            rho_a=m.rho_a, rho_d=m.rho_d, kappa=m.kappa, objective=m.objective,
            success=success, reason="; ".join(notes), ambiguous=ambiguous, minima=minima,
            starts=outcomes, tangents=tangents, method=self.method, variant=self.variant,
            principal_point=d.pp, scale=d.L, chosen_by=chosen_by, solver_state=m.state,
            std_deg=m.std_deg, chi2=m.chi2, dof=m.dof, noise_px=(d.noise_a, d.noise_d),
            n_inner=len(state.get("inner", ((),))[0]),
        )

    def _failure(self, d, minima, outcomes, notes, note, fmax):
        run = [s for s in outcomes if s.status != "screened"]
        if not outcomes or (not run and not outcomes):
            reason = "no start could be made"
        elif not run:
            reason = "every start was screened out: " + "; ".join(
                sorted({s.message for s in outcomes}))
        elif not minima:
            stats = sorted({s.message or s.status for s in run})
            reason = f"IPOPT failed on every start ({len(run)} run): " + "; ".join(stats)
        elif note:
            reason = note
        else:
            best = minima[0]
            reason = (f"the best minimum has objective {best.objective:.3g} > {fmax:g}: the "
                      "contours do not satisfy the epipolar geometry of planar motion "
                      "(contours that do not correspond, the wrong variant, or poor contours)")
        if notes:
            reason = reason + " (" + "; ".join(notes) + ")"
        return EstimationResult.failed(reason, minima, starts=outcomes, method=self.method,
                                       variant=self.variant, principal_point=d.pp, scale=d.L,
                                       noise_px=(d.noise_a, d.noise_d))
