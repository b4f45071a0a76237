"""Compiled CasADi solvers: the NLP's functions as C, compiled once and cached on disk.

An ``nlpsol`` of the estimator evaluates its NLP's functions (objective, constraints,
their Jacobian and the Lagrangian's Hessian) in CasADi's virtual machine. The same
functions generated as C (:class:`casadi.CodeGenerator`), compiled with the system's C
compiler into a shared library and loaded with ``nlpsol(name, plugin, "lib.so", opts)``
give the same solver with compiled derivatives: the same iterates (the generated code
does the operations of the virtual machine in the same order; on the NLPs of the
general-motion path the solutions agree to the last bit), in less time (a warm SQP solve
of the general form with 48 control points per contour: about 0.25 ms instead of
0.55 ms; IPOPT's per-iteration work is mostly its own, about 20 % faster).

Compiling takes seconds (about 8 s per library with ``-O1`` for two contours per view of 48
control points), so a library is compiled once per NLP and cached on disk, in
:func:`cache_dir` (``$EPIOPT_CACHE``, else ``$XDG_CACHE_HOME/epiopt``, else
``~/.cache/epiopt``), named by a digest of the NLP's structure (:func:`structure_digest`:
the problem's key, the code that writes its expressions, the CasADi version; computed
without building the NLP), the plugin, the options that shape its functions and the
compiler command. Beside the libraries the cache keeps each structure's bounds and
layout (:func:`save_structure`): a fresh process loads a problem's solvers in a few
milliseconds without building its expressions or the solver's derivatives (tens of
milliseconds).

Where no compiler is found (``$CC``, else ``gcc``, ``cc``, ``clang`` on the ``PATH``), or
compiling or loading fails, :func:`compiled_nlpsol` returns the ordinary solver and
says why once per process (a :class:`CompileWarning`). The compiled path is off by
default (:attr:`EstimatorOptions.compiled <epiopt.estimation.options.EstimatorOptions>`,
or ``EPIOPT_COMPILE=1`` in the environment: :func:`compile_requested`).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shlex
import shutil
import subprocess
import tempfile
import time
import warnings
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from ..geometry import baseline_angle_error
from .charts import rho_from_t

__all__ = ["COMPILE_COUNTS", "COMPILE_FLAGS", "ENV_CACHE", "ENV_COMPILE", "FAILURE_DEG",
           "SOLVER_SPECS", "CompileWarning", "SolverSpec", "cache_dir", "compile_requested",
           "compiled_nlpsol", "find_compiler", "library_path", "load_structure", "nlp_digest",
           "record_path", "save_structure", "solver_table", "spec_options",
           "structure_digest", "table_summary"]

#: Environment variable that switches the compiled solvers on ("1", "true", "yes", "on").
ENV_COMPILE = "EPIOPT_COMPILE"
#: Environment variable naming the folder of the compiled libraries.
ENV_CACHE = "EPIOPT_CACHE"
#: Flags of the C compiler (``-O1``: the speed of ``-O2`` at two thirds of its build time).
COMPILE_FLAGS = ("-O1", "-fPIC", "-shared")
#: Compilations per plugin in this process (tests check that a cached library is reused).
COMPILE_COUNTS: Counter = Counter()

#: Options that set how a solver runs, not which functions it evaluates (left out of the
#: library's key: the cold and the warm IPOPT solvers share one library).
_RUNTIME_OPTIONS = ("expand", "print_time", "record_time", "error_on_fail", "print_header",
                    "print_iteration", "print_status", "max_iter", "tol_pr", "tol_du",
                    "qpsol_options", "min_step_size", "max_iter_ls")
_WARNED: set[str] = set()

#: The error of a solve that found no solution, degrees (as in :mod:`epiopt.accuracy`).
FAILURE_DEG = 90.0


class CompileWarning(UserWarning):
    """The compiled solvers are not available; the uncompiled ones are used."""


def _warn_once(kind: str, message: str) -> None:
    if kind not in _WARNED:
        _WARNED.add(kind)
        warnings.warn(f"{message}; using the uncompiled CasADi solvers", CompileWarning,
                      stacklevel=3)


def compile_requested(value: bool | None = None) -> bool:
    """Whether to compile: ``value`` when given, else ``$EPIOPT_COMPILE``."""
    if value is not None:
        return bool(value)
    return os.environ.get(ENV_COMPILE, "").strip().lower() in ("1", "true", "yes", "on")


def cache_dir() -> Path:
    """The folder of the compiled libraries (not created here)."""
    env = os.environ.get(ENV_CACHE, "").strip()
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME", "").strip()
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "epiopt"


def find_compiler() -> list[str] | None:
    """The C compiler command: ``$CC`` (split like a shell), else ``gcc``, ``cc`` or
    ``clang`` from the ``PATH``; None when there is none."""
    env = os.environ.get("CC", "").strip()
    if env:
        cmd = shlex.split(env)
        return cmd if shutil.which(cmd[0]) else None
    for name in ("gcc", "cc", "clang"):
        path = shutil.which(name)
        if path:
            return [path]
    return None


def nlp_digest(nlp: dict) -> str:
    """SHA-256 of the NLP's expressions (``{"x", "p", "f", "g"}``, serialised)."""
    fn = ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]])
    return hashlib.sha256(fn.serialize().encode()).hexdigest()


#: The package's modules whose code writes the estimator's NLP expressions (their text is
#: part of :func:`structure_digest`: an edit of them makes new libraries).
NLP_SOURCES = ("estimation/nlp.py", "estimation/paper.py", "contours.py", "tangents.py")
_SOURCES_DIGEST: list[str] = []


def _sources_digest() -> str:
    if not _SOURCES_DIGEST:
        root = Path(__file__).resolve().parent.parent
        h = hashlib.sha256()
        for rel in NLP_SOURCES:
            h.update(rel.encode() + b"\0" + (root / rel).read_bytes())
        _SOURCES_DIGEST.append(h.hexdigest())
    return _SOURCES_DIGEST[0]


def structure_digest(key: tuple) -> str:
    """SHA-256 of an NLP's structure, computed without building it.

    ``key`` is the problem's cache key (:func:`~epiopt.estimation.problem.get_problem`:
    form, variant, numbers of control points, inner tangencies, solver options), which
    names its expressions completely given the code that writes them
    (:data:`NLP_SOURCES`, hashed) and the CasADi version. A fresh process finds the
    compiled libraries of a structure by it before building anything.
    """
    text = repr((key, _sources_digest(), ca.__version__))
    return hashlib.sha256(text.encode()).hexdigest()


def _structure_path(key: tuple) -> Path:
    return (cache_dir() / f"casadi-{ca.__version__}"
            / f"nlp-{structure_digest(key)[:24]}.json")


def _encode(value):
    if isinstance(value, slice):
        return {"slice": [value.start, value.stop, value.step]}
    if isinstance(value, tuple):
        return {"tuple": [_encode(v) for v in value]}
    if isinstance(value, np.ndarray):
        return {"array": [float(v) for v in value.ravel()]}
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    return value


def _decode(value):
    if isinstance(value, dict):
        if "slice" in value:
            return slice(*value["slice"])
        if "tuple" in value:
            return tuple(_decode(v) for v in value["tuple"])
        if "array" in value:
            return np.asarray(value["array"], dtype=float)
    return value


def save_structure(key: tuple, lbx, ubx, lbg, ubg, layout: dict, n_p: int) -> bool:
    """Keep an NLP's bounds, layout and parameter count in the cache folder, by its
    :func:`structure_digest` (beside the compiled libraries); False when the folder is
    not writable."""
    path = _structure_path(key)
    data = {"lbx": _encode(np.asarray(lbx, float)), "ubx": _encode(np.asarray(ubx, float)),
            "lbg": _encode(np.asarray(lbg, float)), "ubg": _encode(np.asarray(ubg, float)),
            "layout": {k: _encode(v) for k, v in layout.items()}, "n_p": int(n_p),
            "key": repr(key)}
    try:
        text = json.dumps(data)
    except (TypeError, ValueError):  # a layout JSON cannot hold: not cached
        return False
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile("w", dir=path.parent, prefix=".nlp-", delete=False,
                                         suffix=".json") as fh:
            fh.write(text)
        os.replace(fh.name, path)  # atomic: a concurrent process reads all of it or nothing
    except OSError:
        return False
    return True


def load_structure(key: tuple):
    """``(lbx, ubx, lbg, ubg, layout, n_p)`` of :func:`save_structure`, or None when not
    cached (or unreadable, or of another key)."""
    try:
        data = json.loads(_structure_path(key).read_text())
        if data.get("key") != repr(key):
            return None
        arrays = [_decode(data[k]) for k in ("lbx", "ubx", "lbg", "ubg")]
        layout = {k: _decode(v) for k, v in data["layout"].items()}
        return (*arrays, layout, int(data["n_p"]))
    except (OSError, ValueError, KeyError, TypeError):
        return None


def library_path(plugin: str, digest: str, opts: dict, compiler: list[str]) -> Path:
    """Where the library of an NLP (its :func:`nlp_digest`) and solver plugin is cached."""
    shaping = sorted((k, repr(v)) for k, v in opts.items()
                     if k not in _RUNTIME_OPTIONS and not (k.startswith("ipopt.")
                                                            and k != "ipopt.hessian_approximation"))
    key = repr((plugin, digest, shaping, compiler, COMPILE_FLAGS, ca.__version__))
    name = f"{plugin}-{hashlib.sha256(key.encode()).hexdigest()[:24]}.so"
    return cache_dir() / f"casadi-{ca.__version__}" / name


def _compile(solver: ca.Function, plugin: str, path: Path, compiler: list[str]) -> str:
    """Generate the C of ``solver``'s NLP functions and compile it to ``path``; "" or why
    it failed."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=path.parent, prefix=".build-") as tmp:
            gen = ca.CodeGenerator("epiopt_nlp.c")
            gen.add(solver.oracle())
            for name in solver.get_function():
                gen.add(solver.get_function(name))
            src = gen.generate(tmp + os.sep)
            so = Path(tmp) / path.name
            try:
                run = subprocess.run([*compiler, *COMPILE_FLAGS, src, "-o", str(so)],
                                     capture_output=True, text=True, timeout=900)
            except (OSError, subprocess.SubprocessError) as exc:
                return f"the C compiler {compiler[0]} did not run ({exc})"
            if run.returncode != 0:
                first = (run.stderr or run.stdout).strip().splitlines()
                return (f"the C compiler {compiler[0]} failed (exit {run.returncode}"
                        + (f": {first[0]}" if first else "") + ")")
            os.replace(so, path)  # atomic: a concurrent process sees all of it or nothing
    except OSError as exc:
        return f"the cache folder {path.parent} is not writable ({exc})"
    COMPILE_COUNTS[plugin] += 1
    return ""


def compiled_nlpsol(name: str, plugin: str, nlp: dict | Callable[[], dict], opts: dict, *,
                    digest: str | None = None, n_x: int | None = None
                    ) -> tuple[ca.Function, bool]:
    """The solver ``nlpsol(name, plugin, nlp, opts)`` with compiled NLP functions.

    Loads the cached library of the NLP (:func:`library_path`), compiling it first when it
    is not there. Falls back to the uncompiled solver when there is no compiler, or
    compiling or loading fails (a :class:`CompileWarning`, once per process and cause).

    Parameters
    ----------
    name, plugin, nlp, opts
        As for :func:`casadi.nlpsol` (``nlp`` of SX expressions, or a function that
        returns them: called only when they are needed, not when the library is cached).
    digest : str, optional
        The digest naming the NLP's library: its :func:`structure_digest`, or by default
        its :func:`nlp_digest`.
    n_x : int, optional
        The number of unknowns: a cached library of another size is not used.

    Returns
    -------
    solver : casadi.Function
    compiled : bool
        Whether ``solver`` runs compiled code.
    """
    made: list[dict] = []

    def expressions() -> dict:
        if not made:
            made.append(nlp() if callable(nlp) else nlp)
        return made[0]

    compiler = find_compiler()
    if compiler is None:
        _warn_once("compiler", "no C compiler found ($CC, gcc, cc or clang)")
        return ca.nlpsol(name, plugin, expressions(), opts), False
    path = library_path(plugin, digest or nlp_digest(expressions()), opts, compiler)
    plain = None
    if not path.is_file():
        plain = ca.nlpsol(name, plugin, expressions(), opts)
        why = _compile(plain, plugin, path, compiler)
        if why:
            _warn_once("compile", why)
            return plain, False
    lib_opts = {k: v for k, v in opts.items() if k != "expand"}
    try:
        solver = ca.nlpsol(name, plugin, str(path), lib_opts)
    except RuntimeError as exc:
        _warn_once("load", f"the compiled library {path} did not load "
                           f"({str(exc).strip().splitlines()[-1] if str(exc) else exc})")
        return (plain if plain is not None else ca.nlpsol(name, plugin, expressions(),
                                                          opts)), False
    if n_x is not None and solver.size1_in("x0") != n_x:
        _warn_once("size", f"the compiled library {path} has {solver.size1_in('x0')} "
                           f"unknowns, not {n_x}")
        return (plain if plain is not None else ca.nlpsol(name, plugin, expressions(),
                                                          opts)), False
    return solver, True


# ----------------------------------------------------------------------------- solver table
@dataclass(frozen=True)
class SolverSpec:
    """One solver of the table (:func:`solver_table`).

    Attributes
    ----------
    name : str
        Short key (``"ipopt"``, ``"sqp-c"``...).
    plugin : str
        The CasADi ``nlpsol`` plugin.
    compiled : bool
        Compiled NLP functions (:func:`compiled_nlpsol`).
    label : str
        For tables and figures.
    """

    name: str
    plugin: str
    compiled: bool
    label: str


#: The solvers of the table: IPOPT (the estimator's cold solver), CasADi's SQP method with
#: the ``qrqp`` QP solver (its warm solver), FATROP (shipped with CasADi; the estimator's
#: NLP has no stage structure, so it runs as one stage), each uncompiled and compiled.
SOLVER_SPECS = (
    SolverSpec("ipopt", "ipopt", False, "IPOPT"),
    SolverSpec("ipopt-c", "ipopt", True, "IPOPT, compiled"),
    SolverSpec("sqp", "sqpmethod", False, "SQP + qrqp"),
    SolverSpec("sqp-c", "sqpmethod", True, "SQP + qrqp, compiled"),
    SolverSpec("fatrop", "fatrop", False, "FATROP"),
    SolverSpec("fatrop-c", "fatrop", True, "FATROP, compiled"),
)


def spec_options(spec: SolverSpec, prob, warm: bool) -> dict:
    """nlpsol options of ``spec`` on a problem's warm or cold solves: the estimator's own
    for IPOPT and SQP (the SQP's iteration limit is IPOPT's on cold solves), the same
    tolerance and limits for FATROP; timing recorded, nothing printed."""
    max_iter = int((prob.warm_options if warm else prob.cold_options)["ipopt.max_iter"])
    tol = float(prob.cold_options["ipopt.tol"])
    if spec.plugin == "ipopt":
        opts = dict(prob.warm_options if warm else prob.cold_options)
    elif spec.plugin == "sqpmethod":
        opts = dict(prob.sqp_options or {})
        if not opts:
            raise ValueError("this problem has no SQP solver (it has bounds)")
        opts["max_iter"] = max_iter
    else:
        opts = {"expand": True, "print_time": False, "error_on_fail": False,
                "structure_detection": "none", "fatrop.print_level": 0, "fatrop.tol": tol,
                "fatrop.max_iter": max_iter}
    opts["record_time"] = True
    return opts


def record_path(estimator, frames, splines_d, principal_point) -> dict:
    """Solve along a path of views, warm-started and cold, and record every NLP solved.

    Parameters
    ----------
    estimator : EpipoleEstimator
        Of the default form (``method="nlp"``).
    frames : list of list of ClosedBSpline
        The actual view's contours at every frame (one structure for all).
    splines_d : list of ClosedBSpline
        The desired view's contours.
    principal_point : (u0, v0)
        Pixels.

    Returns
    -------
    dict
        ``problem`` (the :class:`~epiopt.estimation.problem.Problem`), ``scale`` (the
        pixel scale ``L`` of every frame), ``warm`` (per frame: the one warm NLP solved,
        or None where the frame was solved cold) and ``cold`` (per frame: the NLPs of
        its multi-start cold solve), each NLP a dict of the arguments of
        :meth:`Problem.run`; ``warm_time_s``, ``warm_nlp_time_s``, ``cold_time_s`` and
        ``cold_nlp_time_s`` per frame (the estimator's whole solve, and the part spent in
        its NLP solves).
    """
    if estimator.form != "nlp":
        raise ValueError("the solver table is made on the default form's NLPs")
    sig = (tuple(s.n_ctrl for s in frames[0]), tuple(s.n_ctrl for s in splines_d))
    prob = estimator._problem(*sig)
    first = estimator.solve(frames[0], splines_d, principal_point)  # builds every solver
    estimator.solve(frames[0], splines_d, principal_point, warm_start=first)
    out: dict = {"problem": prob, "scale": [], "warm": [], "cold": [], "warm_time_s": [],
                 "warm_nlp_time_s": [], "cold_time_s": [], "cold_nlp_time_s": []}
    prev = None
    for sa in frames:
        for kind in ("warm", "cold"):
            prob.record = []
            warm = kind == "warm" and prev is not None and prev.success
            res = estimator.solve(sa, splines_d, principal_point,
                                  warm_start=prev if warm else None)
            calls, prob.record = prob.record, None
            if kind == "warm":
                prev = res
                out["warm"].append(calls[0] if warm and res.warm else None)
                out["scale"].append(res.scale)
            else:
                out["cold"].append(calls)
            out[f"{kind}_time_s"].append(res.time_s)
            out[f"{kind}_nlp_time_s"].append(sum(s.time_s for s in res.starts))
    return out


def _call(solver: ca.Function, prob, call: dict):
    args = {"x0": call["x0"], "p": call["p"], "lbx": call["lbx"], "ubx": call["ubx"],
            "lbg": prob.lbg, "ubg": prob.ubg}
    if call.get("lam_x0") is not None:
        args["lam_x0"], args["lam_g0"] = call["lam_x0"], call["lam_g0"]
    t0 = time.perf_counter()
    try:
        sol = solver(**args)
    except RuntimeError:
        return time.perf_counter() - t0, math.nan, 0, False, None, math.inf
    wall = time.perf_counter() - t0
    st = solver.stats()
    inner = float(st.get("t_wall_total", math.nan))
    return (wall, inner, int(st.get("iter_count", 0)), bool(st.get("success", False)),
            np.array(sol["x"], dtype=float).ravel(), float(sol["f"]))


def _rho(x: np.ndarray, L: float, symmetric: bool) -> tuple[float, float]:
    t_a = x[0]
    t_d = -x[0] if symmetric else x[1]
    return float(rho_from_t(t_a, L)), float(rho_from_t(t_d, L))


def solver_table(recorded: dict, truths, fu: float, *, specs=SOLVER_SPECS, repeats: int = 3,
                 symmetric: bool = False) -> dict:
    """Every solver of ``specs`` on the NLPs of :func:`record_path`, timed and scored.

    Each NLP is solved ``repeats`` times from the same start and the fastest run is kept
    (the least disturbed by other processes). The Python call overhead is the wall time
    of the call minus CasADi's own time of the solve (``t_wall_total``): argument
    conversion, the output records and ``stats()``.

    Parameters
    ----------
    recorded : dict
        :func:`record_path`'s output.
    truths : sequence of (rho_a, rho_d)
        The exact inverse displacements of every frame, 1/pixel.
    fu : float
        Focal length, pixels (the baseline-angle error's scale).
    specs : sequence of SolverSpec
    repeats : int
    symmetric : bool
        The estimator's variant is the symmetric one (one epipole angle).

    Returns
    -------
    dict
        Per solver name: ``label``, ``compiled`` (True when its code is compiled: False
        after a fallback), ``error`` (why it could not be built, else ""), and per kind
        (``"warm"``, ``"cold"``) the lists ``time_s`` (per solve: the warm NLP, or the sum
        of a frame's cold starts), ``solver_s`` (CasADi's part of it), ``iterations``,
        ``failures`` (starts that did not converge), ``n_nlp`` and ``err_deg`` (the
        larger of the two cameras' baseline-angle errors of the solve's solution, for a
        cold solve its lowest converged objective's; 90 when none converged).
    """
    prob = recorded["problem"]
    table: dict = {}
    for spec in specs:
        entry: dict = {"label": spec.label, "plugin": spec.plugin, "compiled": spec.compiled,
                       "error": ""}
        table[spec.name] = entry
        solvers: dict = {}
        try:
            for kind in ("warm", "cold"):
                opts = spec_options(spec, prob, warm=kind == "warm")
                name = f"table_{spec.name.replace('-', '_')}_{kind}"
                if spec.compiled:
                    solvers[kind], done = compiled_nlpsol(name, spec.plugin, prob.nlp, opts,
                                                          digest=prob.digest)
                    entry["compiled"] = entry["compiled"] and done
                else:
                    solvers[kind] = ca.nlpsol(name, spec.plugin, prob.nlp, opts)
        except (RuntimeError, ValueError) as exc:
            entry["error"] = str(exc).strip().splitlines()[-1] if str(exc) else type(exc).__name__
            continue
        for kind in ("warm", "cold"):
            rec = {k: [] for k in ("time_s", "solver_s", "iterations", "failures", "n_nlp",
                                   "err_deg")}
            groups = recorded[kind] if kind == "cold" else [[c] if c is not None else []
                                                            for c in recorded["warm"]]
            for frame, calls in enumerate(groups):
                if not calls:
                    continue
                wall = inner = 0.0
                iters = fails = 0
                best_f, best_x = math.inf, None
                for call in calls:
                    runs = [_call(solvers[kind], prob, call) for _ in range(max(1, repeats))]
                    w, s, it, ok, x, f = min(runs, key=lambda r: r[0])
                    wall, inner, iters = wall + w, inner + s, iters + it
                    fails += not ok
                    if ok and x is not None and f < best_f:
                        best_f, best_x = f, x
                err = FAILURE_DEG
                if best_x is not None:
                    L = recorded["scale"][frame]
                    est = _rho(best_x, L, symmetric)
                    err = max(float(baseline_angle_error(e, t, fu))
                              for e, t in zip(est, truths[frame], strict=True))
                for key, value in (("time_s", wall), ("solver_s", inner),
                                   ("iterations", iters), ("failures", fails),
                                   ("n_nlp", len(calls)), ("err_deg", err)):
                    rec[key].append(value)
            entry[kind] = rec
    return table


def table_summary(table: dict) -> list[dict]:
    """One row per solver and kind: medians of :func:`solver_table`'s lists.

    ``time_us`` (per warm NLP or per cold multi-start solve), ``per_nlp_us``,
    ``overhead_us`` (the Python call overhead per NLP), ``iterations`` (per NLP, mean),
    ``failures`` (total non-converged NLPs), ``n_nlp``, ``median_err_deg`` and
    ``max_err_deg``.
    """
    rows = []
    for name, entry in table.items():
        for kind in ("warm", "cold"):
            rec = entry.get(kind)
            if not rec or not rec["time_s"]:
                rows.append({"solver": name, "label": entry["label"], "kind": kind,
                             "error": entry.get("error", "")})
                continue
            t, s = np.asarray(rec["time_s"]), np.asarray(rec["solver_s"])
            n = np.asarray(rec["n_nlp"], dtype=float)
            err = np.asarray(rec["err_deg"])
            rows.append({
                "solver": name, "label": entry["label"], "kind": kind,
                "compiled": entry["compiled"], "error": "",
                "time_us": float(np.median(t) * 1e6),
                "per_nlp_us": float(np.median(t / n) * 1e6),
                "overhead_us": float(np.nanmedian((t - s) / n) * 1e6),
                "iterations": float(np.sum(rec["iterations"]) / np.sum(n)),
                "failures": int(np.sum(rec["failures"])), "n_nlp": int(np.sum(n)),
                "median_err_deg": float(np.median(err)), "max_err_deg": float(np.max(err)),
            })
    return rows
