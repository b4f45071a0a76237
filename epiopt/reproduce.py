"""The registry of figure scripts and the runner behind ``epiopt reproduce``.

The figure scripts live in the ``experiments/`` folder of a source checkout (next
to the installed package, or any folder given as ``experiments``); nothing in
``epiopt`` imports them. Each registry entry names one script and the paper
figures (or new figures) it draws; one script may draw several paper figures
(``fig16_circular_experiment.py`` draws Figs. 16 and 17), and selecting any of
its names runs it once.

Running a script
----------------
A selected script runs as its own process::

    python SCRIPT --out OUT/<key>.partial [--quick] --jobs N [--scheduler ADDR] --quiet

with its output (stdout and stderr) in ``log.txt`` of that folder. When it exits 0
the folder is moved into place as ``OUT/<key>`` with a cache record
``.epiopt-cache.json``; when it fails or is interrupted the ``.partial`` folder is
left for inspection (it never looks cached) and replaced by the next run. Nothing
outside ``OUT/<key>`` and ``OUT/<key>.partial`` is ever written or removed.

Cache
-----
A figure is skipped (status ``"cached"``) when ``OUT/<key>/.epiopt-cache.json``
holds the same key and every output file it lists still exists with the same
SHA-256. The key is the SHA-256 of: the script file, ``experiments/_common.py``,
every file of the installed ``epiopt`` package (sources and data), the files of the
data folders a script reads (:attr:`FigureScript.data`), the options that change
results (``quick``), and the versions of Python, NumPy, SciPy, CasADi, OpenCV and
Matplotlib. ``--jobs`` and ``--scheduler`` do not change results and are
not part of the key. ``force=True`` recomputes.
"""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from importlib import metadata
from pathlib import Path

from .errors import EpioptError
from .parallel import check_jobs, require_dask

__all__ = [
    "CACHE_FILE",
    "REGISTRY",
    "FigureRun",
    "FigureScript",
    "ReproduceInterrupted",
    "ReproduceReport",
    "cache_key",
    "default_experiments_dir",
    "figure_names",
    "find_experiments_dir",
    "library_versions",
    "list_lines",
    "reproduce",
    "select",
]

#: Name of the cache record inside each figure's output folder.
CACHE_FILE = ".epiopt-cache.json"
#: Marker file that identifies a ``<key>.partial`` folder as this runner's own.
PARTIAL_MARKER = ".epiopt-partial"
#: Name of the captured stdout + stderr of a script, inside its output folder.
LOG_FILE = "log.txt"
#: Bump when the meaning of the cache key changes.
CACHE_FORMAT = 1


@dataclass(frozen=True)
class FigureScript:
    """One figure script and the figures it draws.

    Parameters
    ----------
    key : str
        Name of the output folder ``OUT/<key>`` (and a selectable alias).
    script : str
        File name of the script in the experiments folder.
    figures : tuple of (name, description)
        The names a user selects it by, each with a one-line description: paper
        figure numbers (``"fig16"``) for paper figures, a short word for new ones.
    paper : bool
        Whether the figures are the paper's (else: new figures of this project).
    data : tuple of (str or None, str)
        Data folders the script reads, as ``(environment variable, default)``: the
        folder named by the variable when it is set, else the default path relative
        to the folder that holds the source checkout. Their files are part of the
        cache key.
    """

    key: str
    script: str
    figures: tuple[tuple[str, str], ...]
    paper: bool
    data: tuple[tuple[str | None, str], ...] = ()

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.figures)


#: Every figure ``epiopt reproduce`` knows, paper figures first, in the paper's order.
REGISTRY: tuple[FigureScript, ...] = (
    FigureScript(
        "fig06", "fig06_epipolar_tangents.py",
        (("fig06", "symmetric case: epipolar tangents in both views for the exact "
                   "and a wrong epipole"),
         ("fig07", "general case: upper and lower epipolar tangents for the exact "
                   "and a wrong epipole pair")),
        paper=True),
    FigureScript(
        "fig11", "fig11_unknown_radius.py",
        (("fig11", "circular motion of unknown radius: trajectories for r_hat0 = "
                   "0.1r, r, 2r, 3r"),),
        paper=True),
    FigureScript(
        "fig12", "fig12_general_motion.py",
        (("fig12", "general planar motion: translation then rotation, r_hat0 = 3r "
                   "and r_hat0 = 0"),),
        paper=True),
    FigureScript(
        "fig13", "fig13_gain_sweep.py",
        (("fig13", "unknown radius, r_hat0 = 3r: trajectories for lambda_r = "
                   "0.5, 1, 2 (printed lambda_a = 1, and a reduced lambda_a)"),),
        paper=True),
    FigureScript(
        "fig16", "fig16_circular_experiment.py",
        (("fig16", "circular-motion experiment (simulated views): setup and "
                   "trajectory, football only"),
         ("fig17", "circular-motion experiment: final and desired apparent "
                   "contours superimposed")),
        paper=True),
    FigureScript(
        "fig18", "fig18_general_experiment.py",
        (("fig19", "general-motion experiment: actual and desired views with the "
                   "four epipolar tangents"),
         ("fig20", "general-motion experiment: robot positions during the "
                   "translation"),
         ("fig21", "general-motion experiment: robot positions while tracking the "
                   "circle"),
         ("fig22", "general-motion experiment: optical-axis orientations at seven "
                   "sampling times")),
        paper=True),
    FigureScript(
        "relations", "newfig_relations.py",
        (("relations", "maps over (theta, p) of where relations (12) and (17) hold, "
                       "as printed and in epiopt's convention"),),
        paper=False),
    FigureScript(
        "stability", "newfig_stability.py",
        (("stability", "closed loop of Eq. (18)-(19): equilibria and basins of "
                       "attraction"),),
        paper=False),
    FigureScript(
        "bench_estimation", "bench_estimation.py",
        (("bench_estimation", "epipole estimation: NLP vs grid search, paper forms "
                              "vs default form (accuracy and time)"),),
        paper=False),
    FigureScript(
        "robustness", "newfig_robustness.py",
        (("robustness", "Monte Carlo of contour noise and principal-point error: "
                        "epipole and servoing errors"),),
        paper=False),
    FigureScript(
        "realphotos", "realphotos.py",
        (("realphotos", "Middlebury dinoSparseRing photographs: estimated vs true "
                        "epipoles"),),
        paper=False,
        data=(("EPIOPT_MIDDLEBURY", "shared/data/middlebury-dinoSparseRing"),)),
    FigureScript(
        "bench_contours", "bench_contours.py",
        (("bench_contours", "rendered-and-extracted contours vs exact conics: "
                            "sub-pixel accuracy and time"),),
        paper=False),
    FigureScript(
        "bench_bspline", "bench_bspline.py",
        (("bench_bspline", "closed B-spline fits: error vs number of control "
                           "points, and fitting time"),),
        paper=False),
    FigureScript(
        "bench_servo_ideal", "bench_servo_ideal.py",
        (("bench_servo_ideal", "ideal closed loop at the paper's settings: final errors "
                               "on both sides of the goal, continuous vs sampled"),),
        paper=False),
    FigureScript(
        "bench_servo", "bench_servo.py",
        (("bench_servo", "vision-in-the-loop servoing: per-frame cost and final "
                         "accuracy"),),
        paper=False),
)


# --------------------------------------------------------------------------- registry


def figure_names(registry: Sequence[FigureScript] = REGISTRY) -> list[str]:
    """Every selectable figure name, in listing order (paper figures, then new ones)."""
    paper = [n for fs in registry if fs.paper for n in fs.names]
    new = [n for fs in registry if not fs.paper for n in fs.names]
    return paper + new


def select(
    names: Iterable[str] | None, registry: Sequence[FigureScript] = REGISTRY
) -> list[FigureScript]:
    """The scripts that draw the named figures, each once, in registry order.

    ``None`` or an empty list selects every script. A script's ``key`` is accepted
    as an alias of its figures (``fig18`` runs the script of Figs. 19-22).

    Raises
    ------
    EpioptError
        for an unknown name, listing the valid ones.
    """
    names = list(names or [])
    if not names:
        return list(registry)
    lookup: dict[str, FigureScript] = {}
    for fs in registry:
        lookup.setdefault(fs.key, fs)
        for n in fs.names:
            lookup[n] = fs
    unknown = [n for n in names if n not in lookup]
    if unknown:
        plural = "s" if len(unknown) > 1 else ""
        raise EpioptError(
            f"unknown figure name{plural} {', '.join(map(repr, unknown))}; valid names: "
            + ", ".join(figure_names(registry))
        )
    chosen = {lookup[n].key for n in names}
    return [fs for fs in registry if fs.key in chosen]


def default_experiments_dir() -> Path:
    """``experiments/`` of the source checkout that holds the installed package."""
    import epiopt

    return Path(epiopt.__file__).resolve().parents[1] / "experiments"


def find_experiments_dir(path: str | os.PathLike | None = None) -> Path:
    """The folder of the figure scripts: ``path``, or the checkout's ``experiments/``.

    Raises
    ------
    EpioptError
        when the folder does not exist (for example with a non-editable install,
        which ships no figure scripts).
    """
    folder = Path(path) if path is not None else default_experiments_dir()
    if not folder.is_dir():
        how = "" if path is not None else (
            " (the figure scripts are in the source checkout, next to the epiopt "
            "package; pass --experiments DIR to point at them)"
        )
        raise EpioptError(f"experiments folder not found: {folder}{how}")
    return folder.resolve()


def list_lines(
    experiments_dir: Path | None, registry: Sequence[FigureScript] = REGISTRY
) -> list[str]:
    """The lines of ``epiopt reproduce --list``: one per figure name.

    Paper figures come first (by figure number), then a header and the new
    figures. A figure whose script is missing from ``experiments_dir`` (or every
    figure, when it is ``None``) is marked ``(not yet available)``.
    """
    width = max(len(n) for n in figure_names(registry))
    lines: list[str] = []
    for paper in (True, False):
        if not paper:
            lines.append("new figures:")
        for fs in registry:
            if fs.paper != paper:
                continue
            available = experiments_dir is not None and (experiments_dir / fs.script).is_file()
            mark = "" if available else " (not yet available)"
            for name, description in fs.figures:
                lines.append(f"{name:<{width}}  {description}  [{fs.script}]{mark}")
    return lines


# ----------------------------------------------------------------------------- cache


def _sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _distribution_version(*names: str) -> str:
    for name in names:
        try:
            return f"{name} {metadata.version(name)}"
        except metadata.PackageNotFoundError:
            continue
    return "absent"


def library_versions() -> dict[str, str]:
    """Versions of Python and of the libraries that can change a figure's numbers."""
    return {
        "python": sys.version.split()[0],
        "numpy": _distribution_version("numpy"),
        "scipy": _distribution_version("scipy"),
        "casadi": _distribution_version("casadi"),
        "opencv": _distribution_version(
            "opencv-python-headless", "opencv-python", "opencv-contrib-python-headless",
            "opencv-contrib-python",
        ),
        "matplotlib": _distribution_version("matplotlib"),
    }


def _package_digest() -> str:
    """SHA-256 over every file of the installed epiopt package (relative path + bytes)."""
    import epiopt

    root = Path(epiopt.__file__).resolve().parent
    h = hashlib.sha256()
    for path in sorted(root.rglob("*")):
        if not path.is_file() or "__pycache__" in path.parts or path.suffix in (".pyc", ".pyo"):
            continue
        h.update(path.relative_to(root).as_posix().encode() + b"\0")
        h.update(_sha256_file(path).encode() + b"\n")
    return h.hexdigest()


def _folder_digest(folder: Path) -> str | None:
    """SHA-256 over a folder's files (relative path + content hash); None if absent."""
    if not folder.is_dir():
        return None
    h = hashlib.sha256()
    for path in sorted(folder.rglob("*")):
        if path.is_file():
            h.update(path.relative_to(folder).as_posix().encode() + b"\0")
            h.update(_sha256_file(path).encode() + b"\n")
    return h.hexdigest()


def _data_inputs(fs: FigureScript | None, experiments_dir: Path) -> dict:
    out = {}
    for env, default in (fs.data if fs is not None else ()):
        folder = Path(os.environ[env]) if env and os.environ.get(env) else (
            experiments_dir.parent.parent / default)
        out[default] = _folder_digest(folder)
    return out


def cache_key(
    script: Path, experiments_dir: Path, *, quick: bool, package_digest: str | None = None,
    figure: FigureScript | None = None,
) -> tuple[str, dict]:
    """The cache key of one figure script and the inputs it was made from.

    Returns
    -------
    key : str
        SHA-256 (hex) of the JSON of ``inputs``.
    inputs : dict
        The script's and ``_common.py``'s SHA-256, the package digest, the options
        and the library versions (stored in the cache record for inspection).
    """
    common = experiments_dir / "_common.py"
    inputs = {
        "format": CACHE_FORMAT,
        "script": script.name,
        "script_sha256": _sha256_file(script),
        "common_sha256": _sha256_file(common) if common.is_file() else None,
        "package_sha256": package_digest or _package_digest(),
        "options": {"quick": bool(quick)},
        "versions": library_versions(),
    }
    data = _data_inputs(figure, experiments_dir)
    if data:
        inputs["data_sha256"] = data
    blob = json.dumps(inputs, sort_keys=True).encode()
    return hashlib.sha256(blob).hexdigest(), inputs


def _read_cache_record(folder: Path) -> dict | None:
    try:
        with open(folder / CACHE_FILE, encoding="utf-8") as f:
            record = json.load(f)
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) else None


def _is_cached(folder: Path, key: str) -> bool:
    record = _read_cache_record(folder)
    if record is None or record.get("key") != key:
        return False
    outputs = record.get("outputs")
    if not isinstance(outputs, dict) or not outputs:
        return False
    for rel, digest in outputs.items():
        path = folder / rel
        if not path.is_file() or _sha256_file(path) != digest:
            return False
    return True


def _output_hashes(folder: Path) -> dict[str, str]:
    out = {}
    for path in sorted(folder.rglob("*")):
        if path.is_file() and path.name not in (CACHE_FILE, PARTIAL_MARKER):
            out[path.relative_to(folder).as_posix()] = _sha256_file(path)
    return out


# ---------------------------------------------------------------------------- results


@dataclass
class FigureRun:
    """The outcome of one figure script in a reproduce run.

    Attributes
    ----------
    key : str
        The script's registry key (its output folder name).
    names : tuple of str
        The figures the script draws.
    script : str
        Script file name.
    status : str
        ``"ok"`` (computed now), ``"cached"`` (unchanged, skipped), ``"failed"`` (a
        self-check failed: the script exited 1 after printing ``self-check failed:``),
        ``"error"`` (the script crashed or could not start), ``"timeout"``,
        ``"interrupted"``, or ``"missing"`` (the script does not exist yet: skipped
        with a warning, not a failure).
    time_s : float
        Wall time spent on it in this run, seconds.
    message : str
        For failures, the last line the script printed (or the reason).
    out_dir : str
        Where its output is: ``OUT/<key>``, or ``OUT/<key>.partial`` after a failure.
    returncode : int or None
        The script's exit status (None if it did not run).
    """

    key: str
    names: tuple[str, ...]
    script: str
    status: str
    time_s: float = 0.0
    message: str = ""
    out_dir: str = ""
    returncode: int | None = None

    @property
    def failed(self) -> bool:
        return self.status in ("failed", "error", "timeout", "interrupted")


@dataclass
class ReproduceReport:
    """All figure runs of one ``reproduce`` call, in registry order."""

    out: str
    runs: list[FigureRun] = field(default_factory=list)
    total_time_s: float = 0.0
    interrupted: bool = False

    @property
    def failed(self) -> list[FigureRun]:
        return [r for r in self.runs if r.failed]

    @property
    def missing(self) -> list[FigureRun]:
        return [r for r in self.runs if r.status == "missing"]

    @property
    def exit_code(self) -> int:
        """0 when every selected figure was made or cached, else 1 (a missing script
        is a failure: every registered figure has a script in experiments/)."""
        return 1 if (self.failed or self.missing) else 0

    def table(self) -> str:
        """A plain-text table: figure, status, time (s), figures drawn."""
        rows = [("figure", "status", "time (s)", "draws")]
        for r in self.runs:
            rows.append((r.key, r.status, f"{r.time_s:.1f}", " ".join(r.names)))
        rows.append(("total", "", f"{self.total_time_s:.1f}", ""))
        widths = [max(len(row[i]) for row in rows) for i in range(4)]
        lines = []
        for i, row in enumerate(rows):
            lines.append(
                f"{row[0]:<{widths[0]}}  {row[1]:<{widths[1]}}  {row[2]:>{widths[2]}}  "
                f"{row[3]}".rstrip()
            )
            if i == 0 or i == len(rows) - 2:
                lines.append("-" * (sum(widths) + 6 + 6))
        return "\n".join(lines)

    def summary(self) -> str:
        """One line: how many figures were computed, cached, missing and failed."""
        counts: dict[str, int] = {}
        for r in self.runs:
            counts[r.status] = counts.get(r.status, 0) + 1
        parts = [f"{n} {status}" for status, n in counts.items()]
        return f"{len(self.runs)} figure scripts: {', '.join(parts)} ({self.total_time_s:.1f} s)"

    def to_dict(self) -> dict:
        return {"out": self.out, "total_time_s": self.total_time_s,
                "interrupted": self.interrupted, "runs": [asdict(r) for r in self.runs]}


class ReproduceInterrupted(KeyboardInterrupt):
    """A reproduce run stopped by Ctrl-C; ``.report`` holds the figures that finished.

    A :class:`KeyboardInterrupt`, so code that does not know it still stops.
    """

    def __init__(self, report: ReproduceReport) -> None:
        super().__init__("interrupted")
        self.report = report


# ----------------------------------------------------------------------------- runner


def _check_writable(out: Path) -> Path:
    if out.exists() and not out.is_dir():
        raise EpioptError(f"cannot write to the output folder {out}: it is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".epiopt-write-test-"):
            pass
    except OSError as exc:
        raise EpioptError(
            f"cannot write to the output folder {out}: {exc.strerror or exc}"
        ) from exc
    return out.resolve()


def _prepare_partial(partial: Path) -> None:
    """An empty ``<key>.partial`` folder of ours (a stale one of ours is replaced)."""
    if partial.exists() or partial.is_symlink():
        if partial.is_dir() and not partial.is_symlink() and (
            (partial / PARTIAL_MARKER).is_file() or not any(partial.iterdir())
        ):
            shutil.rmtree(partial)
        else:
            raise EpioptError(
                f"{partial} exists and was not made by epiopt reproduce; move it away"
            )
    partial.mkdir()
    (partial / PARTIAL_MARKER).write_text(
        "work folder of `epiopt reproduce`; safe to delete\n", encoding="utf-8"
    )


def _promote(partial: Path, final: Path, record: dict) -> None:
    """Move a finished ``partial`` folder into place as ``final`` with its cache record."""
    (partial / PARTIAL_MARKER).unlink(missing_ok=True)
    record["outputs"] = _output_hashes(partial)
    tmp = partial / (CACHE_FILE + ".tmp")
    tmp.write_text(json.dumps(record, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    os.replace(tmp, partial / CACHE_FILE)
    if final.is_symlink() or (final.exists() and not final.is_dir()):
        raise EpioptError(f"{final} exists and is not a folder; move it away")
    old = None
    if final.exists():
        old = final.with_name(f"{final.name}.old-{os.getpid()}-{threading.get_ident()}")
        os.replace(final, old)
    os.replace(partial, final)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _last_line(path: Path, limit: int = 300) -> str:
    try:
        with open(path, "rb") as f:
            f.seek(0, os.SEEK_END)
            size = f.tell()
            f.seek(max(0, size - 8192))
            tail = f.read().decode("utf-8", "replace")
    except OSError:
        return ""
    lines = [ln.strip() for ln in tail.replace("\r", "\n").splitlines() if ln.strip()]
    return lines[-1][:limit] if lines else ""


def _kill_group(proc: subprocess.Popen, grace_s: float = 3.0) -> None:
    """Stop a script and every process it started (its own process group)."""
    if proc.poll() is not None:
        return
    for sig, wait in ((signal.SIGTERM, grace_s), (signal.SIGKILL, 5.0)):
        try:
            os.killpg(proc.pid, sig)
        except (ProcessLookupError, PermissionError):
            return
        try:
            proc.wait(timeout=wait)
            return
        except subprocess.TimeoutExpired:
            continue


class _Runner:
    """Runs figure scripts (threads waiting on subprocesses) and tracks them for Ctrl-C."""

    def __init__(self, *, experiments_dir, out, quick, force, flags, env, timeout,
                 package_digest):
        self.experiments_dir = experiments_dir
        self.out = out
        self.quick = quick
        self.force = force
        self.flags = flags
        self.env = env
        self.timeout = timeout
        self.package_digest = package_digest
        self.cancel = threading.Event()
        self._procs: set[subprocess.Popen] = set()
        self._lock = threading.Lock()

    def kill_all(self) -> None:
        self.cancel.set()
        with self._lock:
            procs = list(self._procs)
        for proc in procs:
            _kill_group(proc)

    def run(self, fs: FigureScript) -> FigureRun:
        t0 = time.perf_counter()
        result = FigureRun(fs.key, fs.names, fs.script, "error")
        try:
            self._run(fs, result)
        except Exception as exc:  # turned into a failed run; the others go on
            result.status = "error"
            result.message = f"{type(exc).__name__}: {exc}"
        result.time_s = time.perf_counter() - t0
        return result

    def _run(self, fs: FigureScript, result: FigureRun) -> None:
        script = self.experiments_dir / fs.script
        final = self.out / fs.key
        partial = self.out / f"{fs.key}.partial"
        result.out_dir = str(final)
        if not script.is_file():
            result.status = "missing"
            result.message = f"{script} does not exist yet"
            return
        if self.cancel.is_set():
            result.status = "interrupted"
            return
        key, inputs = cache_key(
            script, self.experiments_dir, quick=self.quick,
            package_digest=self.package_digest, figure=fs,
        )
        if not self.force and _is_cached(final, key):
            result.status = "cached"
            return
        _prepare_partial(partial)
        result.out_dir = str(partial)
        cmd = [sys.executable, str(script), "--out", str(partial), *self.flags]
        started = time.perf_counter()
        with open(partial / LOG_FILE, "wb") as log:
            log.write(("$ " + " ".join(cmd) + "\n").encode())
            log.flush()
            proc = subprocess.Popen(
                cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                cwd=str(self.experiments_dir), env=self.env, start_new_session=True,
            )
            with self._lock:
                self._procs.add(proc)
            try:
                if self.cancel.is_set():
                    _kill_group(proc)
                try:
                    rc = proc.wait(timeout=self.timeout)
                except subprocess.TimeoutExpired:
                    _kill_group(proc)
                    result.status = "timeout"
                    result.returncode = proc.returncode
                    result.message = f"stopped after {self.timeout:g} s (timeout)"
                    return
            finally:
                with self._lock:
                    self._procs.discard(proc)
        result.returncode = rc
        if rc != 0:
            if self.cancel.is_set():
                result.status = "interrupted"
                result.message = "interrupted; a rerun starts this figure again"
            else:
                last = _last_line(partial / LOG_FILE)
                result.message = last or f"exit status {rc}"
                # A self-check failure: exit 1 and the message of experiments/_common.
                failed_check = rc == 1 and "self-check failed" in last
                result.status = "failed" if failed_check else "error"
            return
        record = {
            "key": key,
            "inputs": inputs,
            "duration_s": time.perf_counter() - started,
            "command": cmd[1:],
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        }
        _promote(partial, final, record)
        result.status = "ok"
        result.out_dir = str(final)


def _child_env(concurrent: int) -> dict[str, str]:
    env = dict(os.environ)
    env.setdefault("MPLBACKEND", "Agg")
    env["PYTHONUNBUFFERED"] = "1"
    if concurrent > 1:
        # Several scripts (each possibly with worker processes) share the cores:
        # keep BLAS from adding its own threads on top, unless the user chose.
        for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
            env.setdefault(var, "1")
    return env


def reproduce(
    names: Iterable[str] | None = None,
    out: str | os.PathLike = "figures",
    *,
    quick: bool = False,
    jobs: int = 1,
    scheduler: str | None = None,
    force: bool = False,
    experiments: str | os.PathLike | None = None,
    timeout: float | None = None,
    registry: Sequence[FigureScript] = REGISTRY,
    callback: Callable[[FigureRun], None] | None = None,
) -> ReproduceReport:
    """Regenerate figures by running their scripts, skipping unchanged ones.

    Parameters
    ----------
    names : iterable of str, optional
        Figure names (``"fig11"``, ``"relations"``, ...; see :func:`figure_names`);
        None or empty runs every script.
    out : path
        Output folder; each script writes into ``out/<key>``.
    quick : bool
        Pass ``--quick`` (reduced sweeps for a fast check); part of the cache key.
    jobs : int
        Number of worker processes in all: up to ``jobs`` scripts run at once, and
        each gets ``--jobs max(1, jobs // running)`` for its own sweeps (a single
        selected script gets all of them).
    scheduler : str, optional
        Dask scheduler address passed to each script (``--scheduler``).
    force : bool
        Recompute even when the cache says a figure is unchanged.
    experiments : path, optional
        Folder of the figure scripts (default: the checkout's ``experiments/``).
    timeout : float, optional
        Seconds after which a script is stopped and reported as ``"timeout"``.
    registry : sequence of FigureScript
        The figure registry (tests pass a smaller one).
    callback : callable, optional
        Called with each :class:`FigureRun` as it finishes (for a progress bar).

    Returns
    -------
    ReproduceReport
        One :class:`FigureRun` per selected script, in registry order.

    Raises
    ------
    EpioptError
        for an unknown name, a missing experiments folder, an output folder that
        cannot be written, bad ``jobs``, or a scheduler without Dask installed.
    ReproduceInterrupted
        (a KeyboardInterrupt) on Ctrl-C, after stopping every running script;
        finished figures stay cached, so a rerun resumes.
    """
    t_start = time.perf_counter()
    selected = select(names, registry)
    n_jobs = check_jobs(jobs)
    if timeout is not None and not timeout > 0:
        raise EpioptError(f"timeout must be a positive number of seconds, got {timeout!r}")
    if scheduler:
        require_dask()
    experiments_dir = find_experiments_dir(experiments)
    out_dir = _check_writable(Path(out))

    # Parallelism: N scripts at once, and the N cores shared among them (a script run
    # alone gets --jobs N for its own sweeps; several at once get N // running each).
    available = [fs for fs in selected if (experiments_dir / fs.script).is_file()]
    concurrent = max(1, min(n_jobs, len(available)))
    flags: list[str] = []
    if quick:
        flags.append("--quick")
    flags += ["--jobs", str(max(1, n_jobs // concurrent))]
    if scheduler:
        flags += ["--scheduler", str(scheduler)]
    # The scripts' output goes to their log.txt: no progress bars in there.
    flags.append("--quiet")

    # Longest first (by the duration recorded last time), so that parallel runs end
    # together; scripts never run before go first, in registry order.
    def previous_duration(fs: FigureScript) -> float:
        record = _read_cache_record(out_dir / fs.key) or {}
        value = record.get("duration_s")
        return float(value) if isinstance(value, (int, float)) else float("inf")

    order = sorted(selected, key=lambda fs: -previous_duration(fs))
    runner = _Runner(
        experiments_dir=experiments_dir, out=out_dir, quick=quick, force=force,
        flags=flags, env=_child_env(concurrent), timeout=timeout,
        package_digest=_package_digest(),
    )
    report = ReproduceReport(out=str(out_dir))
    done: dict[str, FigureRun] = {}
    pool = cf.ThreadPoolExecutor(max_workers=concurrent, thread_name_prefix="reproduce")
    futures: dict[cf.Future, FigureScript] = {}
    try:
        for fs in order:
            futures[pool.submit(runner.run, fs)] = fs
        for future in cf.as_completed(futures):
            run = future.result()
            done[run.key] = run
            if callback is not None:
                callback(run)
    except KeyboardInterrupt as exc:
        report.interrupted = True
        runner.kill_all()
        pool.shutdown(wait=True, cancel_futures=True)
        for future in futures:
            if future.done() and not future.cancelled() and future.exception() is None:
                done.setdefault(future.result().key, future.result())
        _finish(report, selected, done, t_start)
        raise ReproduceInterrupted(report) from exc
    finally:
        pool.shutdown(wait=True)
    _finish(report, selected, done, t_start)
    return report


def _finish(report, selected, done, t_start) -> None:
    report.runs = [done[fs.key] for fs in selected if fs.key in done]
    report.total_time_s = time.perf_counter() - t_start
