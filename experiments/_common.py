"""Shared plumbing of the figure scripts in this folder.

Every figure script is three functions and one call: ``compute(args) -> dict`` (the
numbers, through epiopt's public API), ``plot(data, out)`` (the figures, from the saved
numbers only), ``checks(data)`` (the key claims, with :func:`check`) and
``run(compute, plot, checks, __doc__)``. :func:`run` parses the common options (``--out
DIR``, ``--quick``, ``--jobs N``, ``--scheduler ADDRESS``, ``--quiet``), calls
``compute``, writes ``OUT/data.json``, reads it back and gives the read-back numbers to
``plot`` and ``checks``. Exit status: 0 when every check held, 1 when a self-check failed
(last line ``self-check failed: ...``), 2 for any other error.

Wall-clock targets (:func:`check_timing`) are checked when a script runs as its own
command, only reported under ``epiopt reproduce`` (unless ``--check-timing``).

Scripts import this module as ``from _common import ...``: Python puts a script's own
folder first on ``sys.path``, so no path manipulation is needed.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

os.environ.setdefault("MPLBACKEND", "Agg")

import matplotlib  # noqa: E402

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402, F401  (re-exported for the scripts)
import numpy as np  # noqa: E402

from epiopt.errors import EpioptError  # noqa: E402
from epiopt.jsonio import to_jsonable  # noqa: E402
from epiopt.parallel import get_executor, parallel_map  # noqa: E402

__all__ = [
    "CHECK_TIMING_ENV",
    "FIXED_METADATA",
    "STYLE",
    "SelfCheckError",
    "check",
    "check_timing",
    "check_converged",
    "converged_runs",
    "executor_from",
    "finite",
    "make_parser",
    "plt",
    "print_table",
    "read_json",
    "run",
    "run_scenarios",
    "save_figure",
    "sweep",
    "to_jsonable",
    "write_json",
]

#: Matplotlib settings shared by every figure (applied by :func:`run`).
STYLE = {
    "figure.dpi": 100,
    "savefig.dpi": 150,
    "savefig.bbox": "tight",
    "font.size": 9,
    "axes.titlesize": 9,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "lines.linewidth": 1.4,
    "axes.prop_cycle": matplotlib.cycler(
        color=["#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9",
               "#000000"]
    ),
    "image.cmap": "viridis",
    "pdf.fonttype": 42,
    "svg.fonttype": "none",
}


#: Set by ``epiopt reproduce`` to "0" (report wall-clock targets) or "1" (check them);
#: unset: check. ``--check-timing`` / ``--no-check-timing`` override it.
CHECK_TIMING_ENV = "EPIOPT_CHECK_TIMING"
#: Whether :func:`check_timing` fails (set by :func:`run`), and the targets it reported.
_timing: dict[str, Any] = {"enforce": True, "missed": []}
#: ``savefig`` metadata of :func:`save_figure` by suffix: no dates, no tool versions.
FIXED_METADATA = {".png": {"Software": None},
                  ".pdf": {"CreationDate": None, "Creator": None, "Producer": None}}


class SelfCheckError(AssertionError):
    """A figure's key claim does not hold (the script exits 1 with the message)."""


def check(condition: Any, message: str) -> None:
    """Raise :class:`SelfCheckError` with ``message`` unless ``condition`` is true."""
    if not bool(condition):
        raise SelfCheckError(message)


def check_timing(condition: Any, message: str) -> None:
    """A wall-clock target: :func:`check` when timing is checked, else reported by
    :func:`run` (exit 0). Call it after the scientific checks: a failure stops them."""
    if bool(condition):
        return
    if _timing["enforce"]:
        raise SelfCheckError(f"{message} (a wall-clock target; --no-check-timing "
                             "reports it without failing)")
    _timing["missed"].append(message)


def make_parser(description: str | None = None, stem: str | None = None):
    """The argument parser every figure script shares (see :func:`run`)."""
    stem = stem or Path(sys.argv[0]).stem
    parser = argparse.ArgumentParser(
        description=(description or "").strip() or None,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--out", type=Path, default=Path("figures") / stem, metavar="DIR",
                        help="output folder (default: %(default)s)")
    parser.add_argument("--quick", action="store_true",
                        help="reduced sweeps, for a fast check")
    parser.add_argument("--jobs", "-j", type=int, default=1, metavar="N",
                        help="worker processes for sweeps (default: %(default)s)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="Dask scheduler address for sweeps (pip install 'epiopt[dask]')")
    parser.add_argument("--quiet", "-q", action="store_true",
                        help="no progress bars")
    parser.add_argument("--check-timing", action=argparse.BooleanOptionalAction,
                        default=os.environ.get(CHECK_TIMING_ENV, "1").strip() != "0",
                        help="fail on a missed wall-clock target (default: yes when run as "
                        "its own command; epiopt reproduce only reports them unless given "
                        "--check-timing)")
    return parser


def executor_from(args):
    """``epiopt.parallel.get_executor`` for the script's ``--jobs`` and ``--scheduler``."""
    return get_executor(jobs=args.jobs, scheduler=args.scheduler)


def sweep(args, fn: Callable, items, desc: str) -> list:
    """``[fn(item) for item in items]`` on the script's executor, in order.

    Runs on :func:`executor_from` ``(args)``, with a progress bar labelled ``desc``
    unless ``--quiet``; ``fn`` must be picklable (module-level) for ``--jobs N > 1``.
    """
    with executor_from(args) as ex:
        return parallel_map(fn, items, executor=ex, progress=not args.quiet, desc=desc)


def write_json(out: Path, name: str, data: Any) -> Path:
    """Write ``data`` (numpy-safe) to ``out/<name>.json`` and return the path."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / (name if name.endswith(".json") else f"{name}.json")
    # strict=False: a figure's numbers are written as computed (NaN / Infinity tokens,
    # which Python's json reads back); see epiopt.jsonio
    text = json.dumps(to_jsonable(data, strict=False), indent=1, sort_keys=False)
    path.write_text(text + "\n", encoding="utf-8")
    return path


def read_json(path: Path) -> Any:
    """Read a JSON file written by :func:`write_json`."""
    with open(path, encoding="utf-8") as f:
        return json.load(f)


def save_figure(fig, out: Path, stem: str, *, pdf: bool = True) -> list[Path]:
    """Save ``fig`` as ``out/<stem>.png`` (and ``.pdf``), close it, return the paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f"{stem}.png"]
    if pdf:
        paths.append(out / f"{stem}.pdf")
    for path in paths:
        # unchanged numbers give byte-identical files (left as they are by reproduce)
        fig.savefig(path, metadata=FIXED_METADATA[path.suffix])
    plt.close(fig)
    return paths


def finite(values) -> np.ndarray:
    """``values`` as a float array (``None`` from JSON becomes NaN)."""
    return np.array([np.nan if v is None else v for v in np.ravel(values)], dtype=float)


def print_table(columns: dict[str, str], rows, title: str | None = None) -> None:
    """Print ``rows`` (sequences of values) as an aligned text table.

    ``columns`` maps each header to the format of its values (``"{:.3e}"``, ``"{}"``);
    ``None`` prints as ``-``. The first column is aligned left, the others right.
    """
    fmts = list(columns.values())
    cells = [["-" if v is None else f.format(v) for v, f in zip(row, fmts, strict=True)]
             for row in rows]
    widths = [max([len(h)] + [len(c[k]) for c in cells]) for k, h in enumerate(columns)]

    def line(values) -> str:
        return "  ".join(v.ljust(w) if k == 0 else v.rjust(w)
                         for k, (v, w) in enumerate(zip(values, widths, strict=True)))

    if title:
        print(title)
    print(line(list(columns)))
    for c in cells:
        print(line(c))


def run(
    compute: Callable[[argparse.Namespace], dict],
    plot: Callable[[dict, Path], None],
    checks: Callable[[dict], None],
    description: str | None = None,
    argv=None,
    options: Callable[[argparse.ArgumentParser], None] | None = None,
) -> None:
    """Parse options, compute, save, plot and self-check; exit with the status.

    ``options``, if given, adds a script's own options to the parser of
    :func:`make_parser`; ``compute`` sees them in its ``args``. Exits 0 when every
    check held, 1 on :class:`SelfCheckError`, 2 on any other error (an
    :class:`epiopt.EpioptError` prints one line, anything else its traceback).
    """
    stem = Path(sys.argv[0]).stem
    parser = make_parser(description, stem)
    if options is not None:
        options(parser)
    args = parser.parse_args(argv)
    matplotlib.rcParams.update(STYLE)
    _timing.update(enforce=bool(args.check_timing), missed=[])
    t0 = time.perf_counter()
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f"{stem}: error: cannot write to the output folder {args.out}: "
              f"{exc.strerror or exc}", file=sys.stderr)
        sys.exit(2)
    try:
        data = compute(args)
        if not isinstance(data, dict):
            raise TypeError(f"compute() must return a dict, got {type(data).__name__}")
        data.setdefault("quick", bool(args.quick))
        path = write_json(args.out, "data", data)
        saved = read_json(path)
        plot(saved, args.out)
        checks(saved)
    except SelfCheckError as exc:
        print(f"{stem}: self-check failed: {exc}", file=sys.stderr)
        sys.exit(1)
    except EpioptError as exc:
        print(f"{stem}: error: {exc}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        print(f"{stem}: interrupted", file=sys.stderr)
        sys.exit(130)
    except Exception:
        traceback.print_exc()
        print(f"{stem}: error: unexpected failure (traceback above)", file=sys.stderr)
        sys.exit(2)
    for message in _timing["missed"]:
        print(f"{stem}: wall-clock target missed (reported, not checked: "
              f"--check-timing checks it): {message}")
    files = sorted(p.name for p in args.out.iterdir() if p.is_file()
                   and not p.name.startswith("."))
    print(f"{stem}: self-checks passed; wrote {', '.join(files)} to {args.out} "
          f"({time.perf_counter() - t0:.1f} s)")


def run_scenarios(args, names, overrides: dict, desc: str) -> list[dict]:
    """:func:`epiopt.simulation.simulate_scenario` of each of ``names`` with ``overrides``."""
    from epiopt.simulation import simulate_scenario

    return sweep(args, simulate_scenario,
                 [{"scenario": name, "overrides": overrides} for name in names], desc)


def check_converged(run_: dict, tol_position_m: float, tol_heading_deg: float,
                    name: str) -> None:
    """Self-check that a run converged with final errors within the tolerances (m, deg)."""
    check(run_["converged"] and run_["position_error_m"] <= tol_position_m
          and run_["orientation_error_deg"] <= tol_heading_deg,
          f"{name} did not converge to the goal: {run_['reason']}")


def converged_runs(data: dict, n: int, tol_position_m: float, tol_heading_deg: float,
                   figure: str) -> list[tuple[dict, float, str]]:
    """Self-check that ``data["runs"]`` are ``n`` runs that all converged.

    Returns ``(run, r_hat0 / r, name)`` per run (``r = data["radius"]``, ``name`` the
    run's ``r_hat0`` in words) for the figure's own checks.
    """
    check(len(data["runs"]) == n, f"{figure} has {n} trajectories")
    out = []
    for run_ in data["runs"]:
        k = run_["scenario"]["control"]["r_hat0"] / data["radius"]
        check_converged(run_, tol_position_m, tol_heading_deg, f"r_hat0 = {k:g} r")
        out.append((run_, k, f"r_hat0 = {k:g} r"))
    return out


# ----------------------------------------------------------------------------- servoing
def simulate_law(scenario_name: str, item: dict):
    """Run a shipped scenario with the P or PI law of ``item`` (a picklable work item).

    ``item`` has ``law`` ("P" or "PI": PI adds the gain of
    :func:`epiopt.stability.pi_gain`) and
    ``overrides`` (scenario fields). Returns ``(scenario, result, out)`` with ``out`` the
    result's dict (trajectory included) plus ``law`` and ``lambda_i``.
    """
    from epiopt.scenario import load_scenario
    from epiopt.simulation import simulate
    from epiopt.stability import pi_gain

    scenario = load_scenario(scenario_name)
    overrides = dict(item["overrides"])
    if item["law"] == "PI":
        overrides["lambda_i"] = pi_gain(scenario)
    scenario = scenario.replace(**overrides)
    res = simulate(scenario)
    out = res.to_dict(trajectory=True)
    out["law"] = item["law"]
    out["lambda_i"] = scenario.params.control.lambda_i
    return scenario, res, out
