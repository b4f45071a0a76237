"""Built-once CasADi/IPOPT problems shared by the estimators.

A :class:`Problem` is one NLP structure (form, variant, numbers of control points of
every contour) with its solvers: IPOPT for cold starts and, for problems without
bounds (the default form), CasADi's exact-Hessian SQP method with the ``qrqp`` QP
solver for warm starts (the same Newton steps IPOPT takes on a purely
equality-constrained problem, without its per-call setup: about 0.4 ms instead of
1.6 ms for the 5 iterations of a typical warm start), falling back to IPOPT's warm
start when the SQP run does not converge. Problems are cached at module level by
:func:`get_problem`, keyed on the structure and the solver options, so every
estimator of the same structure shares them and a solve never rebuilds anything: the
contour coefficients, the principal point and the pixel scale enter as the NLP
parameter ``p``. :data:`BUILD_COUNTS` counts constructions (tests check that a
structure is built once). A problem built with ``compiled=True`` loads its solvers with
compiled NLP functions (:mod:`epiopt.estimation.solvers`: C generated, compiled and
cached on disk once per structure; the same iterates, in less time), or the uncompiled
ones where that is not possible; with its libraries on disk it is loaded without
building the NLP's expressions (built on first use of :attr:`Problem.nlp`).
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from . import solvers as compiled_solvers

__all__ = ["BUILD_COUNTS", "Problem", "RunOutcome", "clear_cache", "get_problem", "sqp_options"]

#: Number of :class:`Problem` constructions per form name ("nlp", "paper").
BUILD_COUNTS: Counter = Counter()

#: Number of IPOPT solver (nlpsol) constructions per ``(form, "cold" | "warm")``.
SOLVER_COUNTS: Counter = Counter()

_CACHE: dict[tuple, Problem] = {}

#: IPOPT return statuses that count as converged.
CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


def _freeze(d: dict) -> tuple:
    return tuple(sorted((str(k), repr(v)) for k, v in d.items()))


@dataclass
class RunOutcome:
    """Raw outcome of one IPOPT call."""

    x: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray
    f: float
    g: np.ndarray
    status: str
    iterations: int
    converged: bool
    time_s: float
    error: str = ""


@dataclass
class Problem:
    """One NLP structure with its cold- and warm-start IPOPT solvers.

    Attributes
    ----------
    key : tuple
        The cache key ``(form, variant, n_ctrl_a, n_ctrl_d, options...)``.
    lbx, ubx, lbg, ubg : ndarray
        Default bounds (the caller may tighten ``lbx``/``ubx`` per solve).
    layout : dict
        Index ranges of the unknowns in ``x`` (form specific).
    """

    key: tuple
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    layout: dict
    cold_options: dict
    warm_options: dict
    sqp_options: dict | None = None
    """Options of the SQP warm solver; None: warm starts use IPOPT only."""
    compiled: bool = False
    """Load the solvers with compiled NLP functions (:mod:`epiopt.estimation.solvers`)."""
    compiled_solvers: set = field(default_factory=set)
    """Which solvers (``"cold"``, ``"warm"``, ``"sqp"``) do run compiled code."""
    record: list | None = None
    """When a list, every :meth:`run` appends its arguments to it (a dict of ``x0``,
    ``p``, ``lbx``, ``ubx``, ``lam_x0``, ``lam_g0``, ``warm``): the solver table
    (:func:`epiopt.estimation.solvers.record_path`) replays them."""
    n_p: int = 0
    """Number of NLP parameters."""
    builder: Callable[[], tuple] | None = field(default=None, repr=False)
    """Builds the NLP when it is first needed (a compiled problem loaded from the disk
    cache never needs its expressions)."""
    _nlp: dict | None = field(default=None, repr=False)
    _solvers: dict = field(default_factory=dict, repr=False)

    @property
    def nlp(self) -> dict:
        """``{"x", "p", "f", "g"}`` SX expressions (built on first use)."""
        if self._nlp is None:
            if self.builder is None:
                raise ValueError("this problem has neither its NLP nor a builder")
            self._nlp = self.builder()[0]
        return self._nlp

    @property
    def digest(self) -> str:
        """:func:`~epiopt.estimation.solvers.structure_digest` of the problem's key."""
        return compiled_solvers.structure_digest(self.key)

    @property
    def form(self) -> str:
        return self.key[0]

    @property
    def n_x(self) -> int:
        return int(self.lbx.size)

    @property
    def n_g(self) -> int:
        return int(self.lbg.size)

    def solver(self, warm: bool = False, sqp: bool = False) -> ca.Function:
        """The IPOPT solver, or the SQP warm solver (built on first use, then reused)."""
        which = "sqp" if sqp else "warm" if warm else "cold"
        if which not in self._solvers:
            if sqp:
                if self.sqp_options is None:
                    raise ValueError("this problem has no SQP warm solver")
                plugin, opts = "sqpmethod", self.sqp_options
            else:
                plugin, opts = "ipopt", self.warm_options if warm else self.cold_options
            name = f"epiopt_{self.form}_{which}"
            if self.compiled:
                solver, done = compiled_solvers.compiled_nlpsol(
                    name, plugin, lambda: self.nlp, opts, digest=self.digest,
                    n_x=self.n_x)
                if done:
                    self.compiled_solvers.add(which)
            else:
                solver = ca.nlpsol(name, plugin, self.nlp, opts)
            self._solvers[which] = solver
            SOLVER_COUNTS[(self.form, which)] += 1
        return self._solvers[which]

    def run(self, x0, p, *, lbx=None, ubx=None, warm: bool = False, lam_x0=None,
            lam_g0=None, sqp_first: bool = False) -> RunOutcome:
        """One solve; errors inside CasADi become a failed outcome, not a raise.

        ``warm=True`` runs the SQP warm solver first when the problem has one, then
        IPOPT's warm start if it did not converge (the outcome's time and iterations
        are the sum of both runs then). ``sqp_first=True`` does the same on a cold solve
        (the SQP solver, then IPOPT's cold solver).
        """
        if self.record is not None:
            self.record.append({
                "x0": np.array(x0, dtype=float), "p": np.array(p, dtype=float),
                "lbx": np.array(self.lbx if lbx is None else lbx, dtype=float),
                "ubx": np.array(self.ubx if ubx is None else ubx, dtype=float),
                "lam_x0": None if lam_x0 is None else np.array(lam_x0, dtype=float),
                "lam_g0": None if lam_g0 is None else np.array(lam_g0, dtype=float),
                "warm": bool(warm)})
        if (warm or sqp_first) and self.sqp_options is not None:
            first = self._run(self.solver(sqp=True), x0, p, lbx, ubx, lam_x0, lam_g0)
            if first.converged:
                return first
            second = self._run(self.solver(warm=warm), x0, p, lbx, ubx, lam_x0, lam_g0)
            second.time_s += first.time_s
            second.iterations += first.iterations
            return second
        return self._run(self.solver(warm), x0, p, lbx, ubx, lam_x0, lam_g0)

    def _run(self, solver, x0, p, lbx, ubx, lam_x0, lam_g0) -> RunOutcome:
        args: dict[str, Any] = {
            "x0": np.asarray(x0, dtype=float), "p": np.asarray(p, dtype=float),
            "lbx": self.lbx if lbx is None else lbx, "ubx": self.ubx if ubx is None else ubx,
            "lbg": self.lbg, "ubg": self.ubg,
        }
        if lam_x0 is not None:
            args["lam_x0"] = np.asarray(lam_x0, dtype=float)
        if lam_g0 is not None:
            args["lam_g0"] = np.asarray(lam_g0, dtype=float)
        t0 = time.perf_counter()
        try:
            sol = solver(**args)
        except RuntimeError as exc:  # CasADi reports evaluation failures as RuntimeError
            dt = time.perf_counter() - t0
            nan = np.full(self.n_x, math.nan)
            return RunOutcome(nan, nan, np.full(self.n_g, math.nan), math.nan,
                              np.full(self.n_g, math.nan), "casadi_error", 0, False, dt,
                              error=str(exc).splitlines()[0] if str(exc) else "error")
        dt = time.perf_counter() - t0
        stats = solver.stats()
        status = str(stats.get("return_status", "unknown"))
        return RunOutcome(
            x=np.array(sol["x"], dtype=float).ravel(),
            lam_x=np.array(sol["lam_x"], dtype=float).ravel(),
            lam_g=np.array(sol["lam_g"], dtype=float).ravel(),
            f=float(sol["f"]),
            g=np.array(sol["g"], dtype=float).ravel(),
            status=status,
            iterations=int(stats.get("iter_count", 0)),
            converged=status in CONVERGED,
            time_s=dt,
        )


def ipopt_options(max_iter: int, tol: float, extra: dict, warm: bool,
                  expand: bool = True) -> dict:
    """nlpsol options: silent IPOPT, exact Hessian of the expanded SX graph, no
    multipliers of the parameters (the same iterates, about 50 us less per solve)."""
    opts: dict[str, Any] = {
        "expand": expand,
        "print_time": False,
        "error_on_fail": False,
        "calc_lam_p": False,  # the parameters' multipliers are not used: not computed
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.max_iter": int(max_iter),
        "ipopt.tol": float(tol),
        "ipopt.acceptable_tol": max(1e3 * float(tol), 1e-8),
        "ipopt.acceptable_iter": 5,
    }
    if warm:
        opts.update({
            "ipopt.warm_start_init_point": "yes",
            "ipopt.warm_start_bound_push": 1e-9,
            "ipopt.warm_start_bound_frac": 1e-9,
            "ipopt.warm_start_mult_bound_push": 1e-9,
            "ipopt.mu_init": 1e-6,
        })
    for k, v in extra.items():
        opts[k if k.startswith("ipopt.") or k in ("expand", "print_time") else f"ipopt.{k}"] = v
    return opts


def sqp_options(max_iter: int, tol: float) -> dict:
    """nlpsol options of the SQP warm solver: silent, exact Hessian, ``qrqp`` QPs, no
    multipliers of the parameters."""
    return {
        "expand": True, "print_time": False, "error_on_fail": False, "calc_lam_p": False,
        "print_header": False, "print_iteration": False, "print_status": False,
        "qpsol": "qrqp",
        "qpsol_options": {"print_iter": False, "print_header": False, "print_info": False,
                          "error_on_fail": False},
        "max_iter": int(max_iter), "tol_pr": float(tol), "tol_du": float(tol),
    }


def get_problem(key: tuple, builder: Callable[[], tuple], cold_options: dict,
                warm_options: dict, sqp: dict | None = None, *,
                compiled: bool = False) -> Problem:
    """The cached problem of ``key``, built by ``builder()`` on first request.

    ``builder`` returns ``(nlp, lbx, ubx, lbg, ubg, layout)``. ``sqp``: options of the
    SQP warm solver (:func:`sqp_options`), used only when the problem has no finite
    variable bounds. ``compiled``: solvers with compiled NLP functions
    (:mod:`epiopt.estimation.solvers`), another problem than the uncompiled one.
    """
    full_key = (*key, _freeze(cold_options), _freeze(warm_options),
                _freeze(sqp) if sqp else None)
    # the compiled and the uncompiled problem are two entries of one key: a warm start
    # may come from either
    cache_key = (full_key, bool(compiled))
    prob = _CACHE.get(cache_key)
    if prob is None:
        # a compiled problem whose library is cached on disk needs no expressions: its
        # bounds and layout are read from the cache too (keyed by the structure alone)
        known = compiled_solvers.load_structure(full_key) if compiled else None
        nlp = None
        if known is None:
            nlp, lbx, ubx, lbg, ubg, layout = builder()
            n_p = int(nlp["p"].numel())
            if compiled:
                compiled_solvers.save_structure(full_key, lbx, ubx, lbg, ubg, layout, n_p)
        else:
            lbx, ubx, lbg, ubg, layout, n_p = known
        unbounded = not (np.any(np.isfinite(lbx)) or np.any(np.isfinite(ubx)))
        prob = Problem(full_key, np.asarray(lbx, float), np.asarray(ubx, float),
                       np.asarray(lbg, float), np.asarray(ubg, float), layout,
                       cold_options, warm_options, sqp if unbounded else None,
                       compiled=bool(compiled), n_p=n_p, builder=builder, _nlp=nlp)
        prob.solver(warm=False)
        BUILD_COUNTS[key[0]] += 1
        _CACHE[cache_key] = prob
    return prob


def clear_cache() -> None:
    """Forget every built problem (tests; the next solve rebuilds)."""
    _CACHE.clear()
