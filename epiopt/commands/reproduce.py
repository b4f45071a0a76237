"""Regenerate the paper's figures (and this project's new ones) from the figure scripts.

Each figure is drawn by a script of the checkout's experiments/ folder, run as its
own process into OUT/<figure>. Unchanged figures are not recomputed: results are
cached on a hash of the script, the package and the library versions (--force
recomputes). A figure whose self-check fails is reported and the others still run;
the exit status is then 1. An interrupted run resumes from the cache.

Examples:
  epiopt reproduce --list
  epiopt reproduce                  # everything, into figures/
  epiopt reproduce fig11 fig12 --out /tmp/figs
  epiopt reproduce --quick --jobs 2
  epiopt reproduce --verify fig11 fig12   # regenerate and compare with figures/
"""

from __future__ import annotations

import argparse
import contextlib
import math
import signal
import sys
import tempfile
import threading
from pathlib import Path

from .. import reproduce as rp
from .. import verify
from ..errors import EpioptError
from ..parallel import require_dask
from .outputs import check_output_folder

#: Default of ``--timeout``, seconds: a hung figure script is stopped after it (the longest
#: figure, the robustness study, takes about an hour on one core).
TIMEOUT_S = 4 * 3600.0


def _jobs(text: str) -> int:
    """``--jobs``: a whole number, 0 for all cores."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"jobs must be a whole number, got {text!r}") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"jobs must be at least 1, or 0 for all cores; "
                                         f"got {n}")
    return n


def _seconds(text: str) -> float:
    """``--timeout``: a positive finite number of seconds."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number of seconds: {text!r}") from None
    if not (v > 0 and v < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a positive number of seconds, got {text!r}")
    return v


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.add_argument(
        "names", nargs="*", metavar="NAME",
        help="figures to regenerate (paper figure numbers such as fig11, or new-figure "
        "names; see --list); default: all",
    )
    parser.add_argument("--list", action="store_true",
                        help="list the figures, one per line, and exit")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="output folder (default: figures; with --verify a temporary "
                        "folder)")
    parser.add_argument("--quick", action="store_true",
                        help="reduced sweeps for a fast check")
    parser.add_argument("--jobs", "-j", type=_jobs, default=0, metavar="N",
                        help="N worker processes in all: up to N figure scripts at once, "
                        "the N cores shared among their sweeps (default 0: all cores; "
                        "1: one at a time)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run the large sweeps on the Dask cluster at ADDRESS "
                        "(needs pip install 'epiopt[dask]')")
    parser.add_argument("--force", action="store_true",
                        help="recompute even unchanged (cached) figures")
    parser.add_argument("--quiet", "-q", action="store_true",
                        help="no progress bar and no table; only warnings and failures")
    parser.add_argument("--experiments", metavar="DIR",
                        help="folder of the figure scripts (default: experiments/ of the "
                        "source checkout); the figures its scripts declare add to, and "
                        "win over, the checkout's")
    parser.add_argument("--check-timing", action="store_true",
                        help="fail a benchmark whose wall-clock target is missed (by "
                        "default they are measured and reported only: scripts running "
                        "together share the cores)")
    parser.add_argument("--verify", action="store_true",
                        help="regenerate, then compare every number of each data.json with "
                        "the committed one (--against); print what moved; exit 1 if "
                        "anything moved beyond --rtol (wall-clock numbers are skipped)")
    parser.add_argument("--against", metavar="DIR", default=None,
                        help="with --verify: the folder of the committed figures (default: "
                        "figures/ next to the experiments folder)")
    parser.add_argument("--rtol", type=float, default=verify.RTOL, metavar="R",
                        help="with --verify: relative tolerance of a number (default: "
                        f"%(default)g; absolute {verify.ATOL:g})")
    parser.add_argument("--timeout", type=_seconds, default=TIMEOUT_S, metavar="SECONDS",
                        help="stop a figure script after this long and report it "
                        "(default: %(default)g, 4 h: the robustness study at its full "
                        "size takes about 32 min on 2 cores and an hour on one, as when "
                        "it shares the machine with another figure)")


def run(args: argparse.Namespace) -> int:
    if args.list:
        try:
            folder = rp.find_experiments_dir(args.experiments)
        except EpioptError as exc:
            folder = None
            print(f"epiopt: note: {exc}", file=sys.stderr)
        for line in rp.list_lines(folder):
            print(line)
        return 0

    folder = rp.find_experiments_dir(args.experiments)
    registry = rp.registry_for(folder)
    selected = rp.select(args.names, registry)  # unknown names fail before any work
    # every option checked before the progress bar is drawn: a refusal is one line
    if args.scheduler:
        require_dask()
    if args.out is not None:
        check_output_folder(args.out, "--out")
    against = _against(args, folder) if args.verify else None
    with contextlib.ExitStack() as stack:
        out = args.out
        if out is None:
            out = (stack.enter_context(tempfile.TemporaryDirectory(prefix="epiopt-verify-"))
                   if args.verify else "figures")
        report = _run(args, out, folder, registry, selected)
        if not args.verify:
            return report.exit_code
        keys = [r.key for r in report.runs if r.status in ("ok", "cached")]
        result = verify.compare_figures(report.out, against, keys, rtol=args.rtol)
        return max(report.exit_code, _print_verification(result, against, args.rtol))


def _against(args: argparse.Namespace, folder: Path) -> Path:
    """The folder of the committed figures for --verify (checked before any work)."""
    if not (args.rtol >= 0 and math.isfinite(args.rtol)):
        raise EpioptError(f"--rtol must be a finite number >= 0, got {args.rtol:g}")
    against = Path(args.against) if args.against else folder.parent / "figures"
    if not against.is_dir():
        why = "is not a folder" if against.exists() else "does not exist"
        raise EpioptError(f"--against: the folder of the committed figures {against} {why}")
    if args.out is not None and Path(args.out).resolve() == against.resolve():
        raise EpioptError(f"--verify regenerates into --out and compares with --against: "
                          f"both are {against}; leave --out out (a temporary folder)")
    return against


def _print_verification(result, against: Path, rtol: float) -> int:
    """Print what moved (a table) and a verdict line; 1 if anything moved, else 0."""
    moved = {k: m for k, m in result.items() if m}
    compared = [k for k, m in result.items() if m is not None]
    if moved or any(m is None for m in result.values()):
        print(verify.moved_table({k: m for k, m in result.items() if m or m is None}))
    n = sum(len(m) for m in moved.values())
    if moved:
        print(f"epiopt: verify: {n} value(s) of {len(moved)} of {len(compared)} figure(s) "
              f"moved beyond rtol {rtol:g} from {against}: {', '.join(moved)}",
              file=sys.stderr)
        return 1
    print(f"verify: every number of {len(compared)} figure(s) agrees with {against} "
          f"(rtol {rtol:g}; wall-clock numbers not compared)")
    return 0


def _duration(seconds: float) -> str:
    """``"about 5 min 30 s"`` style."""
    seconds = round(seconds)
    m, sec = divmod(seconds, 60)
    h, m = divmod(m, 60)
    if h:
        return f"{h} h {m} min"
    return f"{m} min {sec} s" if m else f"{sec} s"


def estimate_line(plan: rp.Plan) -> str:
    """The up-front line of a run: what runs, what is cached, the time estimate."""
    head = f"epiopt: {len(plan.to_run)} figure script(s) to run, {len(plan.cached)} cached"
    if not plan.to_run:
        return head
    if plan.estimate_s is None:
        return f"{head}; estimated time: unknown (no recorded duration in this folder)"
    rest = (f"; {len(plan.unknown)} never timed here ({', '.join(plan.unknown)}) not "
            "counted" if plan.unknown else "")
    return (f"{head}; estimated time: about {_duration(plan.estimate_s)} (the last "
            f"recorded durations{rest})")


class _Bars:
    """The progress display: one bar for the figures, one per running script's sweep."""

    def __init__(self, quiet: bool) -> None:
        self.quiet = quiet
        self.main = None
        self.sweeps: dict[str, object] = {}
        self.lock = threading.Lock()

    def plan(self, plan: rp.Plan) -> None:
        from tqdm.auto import tqdm

        if self.quiet:
            return
        print(estimate_line(plan), file=sys.stderr)
        self.main = tqdm(total=len(plan.to_run) + len(plan.cached), desc="reproduce",
                         unit="fig", file=sys.stderr)

    def sweep(self, key: str, desc: str, n: int, total: int) -> None:
        from tqdm.auto import tqdm

        with self.lock:
            bar = self.sweeps.get(key)
            if bar is None:
                bar = self.sweeps[key] = tqdm(total=total, file=sys.stderr, leave=False,
                                              unit="run")
            bar.total = total
            bar.n = n
            label = f"  {key}: {desc}" if desc and desc != key else f"  {key}"
            bar.set_description_str(label, refresh=False)
            bar.refresh()

    def done(self, r: rp.FigureRun) -> None:
        with self.lock:
            bar = self.sweeps.pop(r.key, None)
            if bar is not None:
                bar.close()
            if self.main is None or r.status == "missing":
                return
            self.main.update(1)
            self.main.set_postfix_str(f"{r.key}: {r.status}")
            if r.failed:
                self.main.write(f"epiopt: {r.key} {r.status}: {r.message}", file=sys.stderr)

    def close(self) -> None:
        with self.lock:
            for bar in [*self.sweeps.values(), self.main]:
                if bar is not None:
                    bar.close()
            self.sweeps.clear()


def _run(args, out, folder, registry, selected) -> rp.ReproduceReport:
    """Run the selected figures with progress bars; print the table; the report."""
    bars = _Bars(args.quiet)
    try:
        with _sigterm_as_interrupt():
            report = rp.reproduce(
                args.names, out, quick=args.quick, jobs=args.jobs,
                scheduler=args.scheduler, force=args.force,
                experiments=folder, timeout=args.timeout, registry=registry,
                callback=bars.done, check_timing=args.check_timing, plan=bars.plan,
                progress=None if args.quiet else bars.sweep,
            )
    except rp.ReproduceInterrupted as exc:
        bars.close()
        _print_report(exc.report, quiet=args.quiet)
        print("epiopt: interrupted; finished figures are cached, a rerun resumes",
              file=sys.stderr)
        raise
    finally:
        bars.close()
    _print_report(report, quiet=args.quiet)
    return report


@contextlib.contextmanager
def _sigterm_as_interrupt():
    """Treat SIGTERM like Ctrl-C, so that running figure scripts are stopped too."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _print_report(report: rp.ReproduceReport, *, quiet: bool) -> None:
    if not quiet:
        print(report.table())
        print(f"output: {report.out}")
    for r in report.runs:
        if r.foreign:
            shown = ", ".join(r.foreign[:5]) + (", ..." if len(r.foreign) > 5 else "")
            print(f"epiopt: note: {r.key}: left {len(r.foreign)} file(s) epiopt did not "
                  f"make untouched in {r.out_dir}: {shown}", file=sys.stderr)
    if report.missing:
        names = ", ".join(f"{r.key} ({r.script})" for r in report.missing)
        print(f"epiopt: warning: skipped {len(report.missing)} figure scripts that are not "
              f"yet available: {names}", file=sys.stderr)
    for r in report.failed:
        log = f" (log: {r.out_dir}/{rp.LOG_FILE})" if r.returncode is not None else ""
        print(f"epiopt: {r.key} {r.status}: {r.message}{log}", file=sys.stderr)
    if report.failed and not report.interrupted:
        print(f"epiopt: {len(report.failed)} of {len(report.runs)} figure scripts failed",
              file=sys.stderr)
