"""Compiled CasADi solvers: the NLP's functions as C, compiled once and cached on disk.

An ``nlpsol`` of the estimator evaluates its NLP's functions (objective, constraints,
their Jacobian and the Lagrangian's Hessian) in CasADi's virtual machine. The same
functions generated as C (:class:`casadi.CodeGenerator`), compiled with the system's C
compiler into a shared library and loaded with ``nlpsol(name, plugin, "lib.so", opts)``
give the same solver with compiled derivatives: the same iterates to the last bit (the
generated code does the operations of the virtual machine in the same order), in less
time (a warm SQP solve of the general form with 48 control points per contour: about
0.25 ms instead of 0.55 ms; IPOPT's per-iteration work is mostly its own, about 20 %
faster).

Compiling takes seconds (about 8 s per library with ``-O1`` for 2 x 2 contours of 48
control points), so a library is compiled once per NLP and cached on disk, in
:func:`cache_dir` (``$EPIOPT_CACHE``, else ``$XDG_CACHE_HOME/epiopt``, else
``~/.cache/epiopt``), named by a digest of the NLP's expressions, the plugin, the options
that shape its functions, the compiler command and the CasADi version: a fresh process
loads it in about a millisecond instead of building the solver's derivatives (tens to
hundreds of milliseconds).

Where no compiler is found (``$CC``, else ``gcc``, ``cc``, ``clang`` on the ``PATH``), or
compiling or loading fails, :func:`compiled_nlpsol` returns the ordinary solver and
says why once per process (a :class:`CompileWarning`). The compiled path is off by
default (:attr:`EstimatorOptions.compiled <epiopt.estimation.options.EstimatorOptions>`,
or ``EPIOPT_COMPILE=1`` in the environment: :func:`compile_requested`).
"""

from __future__ import annotations

import hashlib
import os
import shlex
import shutil
import subprocess
import tempfile
import warnings
from collections import Counter
from pathlib import Path

import casadi as ca

__all__ = ["COMPILE_COUNTS", "COMPILE_FLAGS", "ENV_CACHE", "ENV_COMPILE", "CompileWarning",
           "cache_dir", "compile_requested", "compiled_nlpsol", "find_compiler", "library_path",
           "nlp_digest"]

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


def compiled_nlpsol(name: str, plugin: str, nlp: dict, opts: dict, *,
                    digest: str | None = None) -> tuple[ca.Function, bool]:
    """The solver ``nlpsol(name, plugin, nlp, opts)`` with compiled NLP functions.

    Loads the cached library of the NLP (:func:`library_path`), compiling it first when it
    is not there. Falls back to the uncompiled solver when there is no compiler, or
    compiling or loading fails (a :class:`CompileWarning`, once per process and cause).

    Parameters
    ----------
    name, plugin, nlp, opts
        As for :func:`casadi.nlpsol` (``nlp`` of SX expressions).
    digest : str, optional
        :func:`nlp_digest` of ``nlp`` when already known.

    Returns
    -------
    solver : casadi.Function
    compiled : bool
        Whether ``solver`` runs compiled code.
    """
    compiler = find_compiler()
    if compiler is None:
        _warn_once("compiler", "no C compiler found ($CC, gcc, cc or clang)")
        return ca.nlpsol(name, plugin, nlp, opts), False
    path = library_path(plugin, digest or nlp_digest(nlp), opts, compiler)
    plain = None
    if not path.is_file():
        plain = ca.nlpsol(name, plugin, nlp, opts)
        why = _compile(plain, plugin, path, compiler)
        if why:
            _warn_once("compile", why)
            return plain, False
    lib_opts = {k: v for k, v in opts.items() if k != "expand"}
    try:
        return ca.nlpsol(name, plugin, str(path), lib_opts), True
    except RuntimeError as exc:
        _warn_once("load", f"the compiled library {path} did not load "
                           f"({str(exc).strip().splitlines()[-1] if str(exc) else exc})")
        return (plain if plain is not None else ca.nlpsol(name, plugin, nlp, opts)), False
