"""The runner behind ``epiopt reproduce``: run figure scripts, cache their output.

Which scripts draw which figures is the registry of :mod:`epiopt.registry` (each
script of ``experiments/`` declares its own entry); its names are importable from
here too. Nothing in ``epiopt`` imports the scripts: each runs as its own process.

Running a script
----------------
A selected script runs as its own process::

    python SCRIPT --out OUT/<key>.partial [--quick] --jobs N [--scheduler ADDR] --quiet

with its output (stdout and stderr) in ``log.txt`` of that folder. When it exits 0
its files are moved into ``OUT/<key>`` (:func:`epiopt.outputs.install`: only files
epiopt made are replaced or removed, listed in the folder's manifest
``.epiopt-manifest.json``; a user's files there are left untouched; a file whose bytes
did not change is not rewritten, nor a ``data.json`` that differs only in wall-clock
numbers when every other output is unchanged) with a cache record ``.epiopt-cache.json``; when it
fails or is interrupted the ``.partial`` folder is left for inspection (it never looks
cached) and replaced by the next run. Nothing outside ``OUT/<key>`` and
``OUT/<key>.partial`` is ever written or removed, and one run at a time writes into
``OUT`` (:class:`epiopt.outputs.FolderLock`; a second one stops with "folder in use").

Wall-clock targets of the benchmarks are only reported, not checked, unless
``check_timing=True`` (``epiopt reproduce --check-timing``): the scripts share the
machine. The choice reaches each script through ``EPIOPT_CHECK_TIMING`` (see
``experiments/_common.py``).

Cache
-----
A figure is skipped (status ``"cached"``) when ``OUT/<key>/.epiopt-cache.json``
holds the same key and every output file it lists still exists with the same
SHA-256. The key is the SHA-256 of: the script file, ``experiments/_common.py``,
every file of the installed ``epiopt`` package (sources and data), the files of the
data folders a script reads (:attr:`FigureScript.data`), the options that change
results (``quick``; ``check_timing`` when set), and the versions of Python, NumPy,
SciPy, CasADi, OpenCV and Matplotlib. ``--jobs`` and ``--scheduler`` do not change results and are
not part of the key. ``force=True`` recomputes.
"""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import json
import os
import re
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

from . import registry as _registry
from .errors import EpioptError
from .outputs import MANIFEST_FILE, FolderLock, install, same_bytes
from .parallel import check_jobs, require_dask
from .registry import (
    DECLARATION,
    FigureScript,
    default_experiments_dir,
    discover,
    figure_names,
    find_experiments_dir,
    list_lines,
    read_declaration,
    registry_for,
    select,
)
from .verify import compare_data

__all__ = [
    "CACHE_FILE",
    "DECLARATION",
    "REGISTRY",  # noqa: F822 (module __getattr__: read at each use)
    "FigureRun",
    "FigureScript",
    "Plan",
    "ReproduceInterrupted",
    "ReproduceReport",
    "cache_key",
    "default_experiments_dir",
    "discover",
    "figure_names",
    "find_experiments_dir",
    "library_versions",
    "list_lines",
    "read_declaration",
    "registry_for",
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
#: The environment variable that tells a figure script whether to check its wall-clock
#: targets ("1") or only report them ("0"); read by ``experiments/_common.py``.
CHECK_TIMING_ENV = "EPIOPT_CHECK_TIMING"


def __getattr__(name: str):
    if name == "REGISTRY":  # epiopt.registry.REGISTRY, read from the scripts at each use
        return _registry.REGISTRY
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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
    figure: FigureScript | None = None, check_timing: bool = False,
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
    if check_timing:  # only when set: the keys of runs without it stay as they were
        inputs["options"]["check_timing"] = True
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
        if path.is_file() and path.name not in (CACHE_FILE, PARTIAL_MARKER, MANIFEST_FILE):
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
    foreign : tuple of str
        Files of ``OUT/<key>`` that epiopt did not make (left untouched).
    """

    key: str
    names: tuple[str, ...]
    script: str
    status: str
    time_s: float = 0.0
    message: str = ""
    out_dir: str = ""
    returncode: int | None = None
    foreign: tuple[str, ...] = ()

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


def _equivalent_data(partial: Path, final: Path, outputs: Iterable[str]) -> bool:
    """Whether a new run of a figure changed nothing but wall-clock numbers.

    True when its ``data.json`` differs from the one in ``final`` only in the keys of
    :data:`epiopt.verify.TIMING_KEYS` (every other value exactly equal) and every other
    output but the log has the same bytes: the old ``data.json`` is then kept.
    """
    old, new = final / "data.json", partial / "data.json"
    if not (old.is_file() and new.is_file()) or same_bytes(old, new):
        return False
    if any(not same_bytes(partial / rel, final / rel) for rel in outputs
           if rel not in ("data.json", LOG_FILE)):
        return False
    try:
        a, b = (json.loads(p.read_text(encoding="utf-8")) for p in (old, new))
    except (OSError, ValueError):
        return False
    return not compare_data(a, b, rtol=0.0, atol=0.0)


def _promote(partial: Path, final: Path, record: dict) -> tuple[str, ...]:
    """Move a finished ``partial`` folder's files into ``final`` with its cache record.

    Returns the files of ``final`` that epiopt did not make (left untouched).
    """
    (partial / PARTIAL_MARKER).unlink(missing_ok=True)
    outputs = sorted(_output_hashes(partial))
    # A cache record of an epiopt from before manifests says which files it made.
    old = _read_cache_record(final) if final.is_dir() and not final.is_symlink() else None
    previous = (old or {}).get("outputs")
    keep = ("data.json",) if _equivalent_data(partial, final, outputs) else ()
    done = install(partial, final, outputs, ours=(CACHE_FILE,), keep=keep,
                   previous=previous if isinstance(previous, dict) else (),
                   invalidate=lambda: (final / CACHE_FILE).unlink(missing_ok=True))
    record["outputs"] = {rel: _sha256_file(final / rel) for rel in outputs}
    tmp = final / f"{CACHE_FILE}.tmp-{os.getpid()}"
    tmp.write_text(json.dumps(record, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    os.replace(tmp, final / CACHE_FILE)
    return done.foreign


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


#: A progress-bar update of tqdm: ``desc:  40%|####      | 4/10 [...]``.
_BAR = re.compile(r"^\s*(?:(?P<desc>.*?):\s*)?\d+%\|.*?\|\s*(?P<n>\d+)/(?P<total>\d+)\b")


def _pump(stream, log, key: str, progress: Callable[[str, str, int, int], None]) -> None:
    """Copy a script's stderr into its log, turning its progress bars into callbacks.

    A piece that looks like a tqdm bar becomes ``progress(key, desc, n, total)``; every
    line ended by a newline goes to the log (bar updates ended by ``\\r`` do not).
    """
    pending = b""
    for chunk in iter(lambda: stream.read1(65536), b""):
        pending += chunk
        *pieces, pending = re.split(rb"(\r|\n)", pending)
        for text, end in zip(pieces[::2], pieces[1::2]):
            if end == b"\n":  # a bar left on screen ends with a newline: logged too
                log.write(text + b"\n")
            match = _BAR.match(text.decode("utf-8", "replace"))
            if match:
                progress(key, match["desc"] or "", int(match["n"]), int(match["total"]))
        log.flush()
    if pending:
        log.write(pending + b"\n")
        log.flush()


class _Runner:
    """Runs figure scripts (threads waiting on subprocesses) and tracks them for Ctrl-C."""

    def __init__(self, *, experiments_dir, out, quick, force, flags, env, timeout,
                 package_digest, check_timing=False, progress=None):
        self.experiments_dir = experiments_dir
        self.out = out
        self.quick = quick
        self.force = force
        self.flags = flags
        self.env = env
        self.timeout = timeout
        self.package_digest = package_digest
        self.check_timing = check_timing
        self.progress = progress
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
            package_digest=self.package_digest, figure=fs, check_timing=self.check_timing,
        )
        if not self.force and _is_cached(final, key):
            result.status = "cached"
            return
        _prepare_partial(partial)
        result.out_dir = str(partial)
        cmd = [sys.executable, str(script), "--out", str(partial), *self.flags]
        started = time.perf_counter()
        with open(partial / LOG_FILE, "ab") as log:
            log.write((f"$ {CHECK_TIMING_ENV}={self.env.get(CHECK_TIMING_ENV, '')} "
                       + " ".join(cmd) + "\n").encode())
            log.flush()
            # With a progress callback, the script's stderr (its progress bars) is read
            # here: bar updates go to the callback, everything else to the log.
            proc = subprocess.Popen(
                cmd, stdout=log, stdin=subprocess.DEVNULL,
                stderr=subprocess.PIPE if self.progress else subprocess.STDOUT,
                cwd=str(self.experiments_dir), env=self.env, start_new_session=True,
            )
            pump = None
            if self.progress is not None:
                pump = threading.Thread(target=_pump, daemon=True,
                                        args=(proc.stderr, log, fs.key, self.progress))
                pump.start()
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
                if pump is not None:
                    pump.join(timeout=10)
                    proc.stderr.close()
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
        result.foreign = _promote(partial, final, record)
        result.status = "ok"
        result.out_dir = str(final)


def _child_env(concurrent: int, check_timing: bool = False) -> dict[str, str]:
    env = dict(os.environ)
    env[CHECK_TIMING_ENV] = "1" if check_timing else "0"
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
    registry: Sequence[FigureScript] | None = None,
    callback: Callable[[FigureRun], None] | None = None,
    check_timing: bool = False,
    progress: Callable[[str, str, int, int], None] | None = None,
    plan: Callable[[Plan], None] | None = None,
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
    registry : sequence of FigureScript, optional
        The figure registry (default: :func:`registry_for` the experiments folder;
        tests pass a smaller one).
    callback : callable, optional
        Called with each :class:`FigureRun` as it finishes (for a progress bar).
    check_timing : bool
        Let the benchmarks fail on a missed wall-clock target (by default they only
        report it: scripts that share the cores miss them). Part of the cache key when
        set.
    progress : callable, optional
        ``progress(key, desc, n, total)`` for each progress-bar update of a running
        script (its sweeps); without it the scripts run with ``--quiet``.
    plan : callable, optional
        Called once with the :class:`Plan` (what will run, what is cached, the time
        estimate) after the options are checked and before any script starts.

    Returns
    -------
    ReproduceReport
        One :class:`FigureRun` per selected script, in registry order.

    Raises
    ------
    EpioptError
        for an unknown name, a missing experiments folder, an output folder that
        cannot be written, bad ``jobs``, or a scheduler without Dask installed;
        :class:`~epiopt.outputs.FolderInUseError` when another run writes into ``out``.
    ReproduceInterrupted
        (a KeyboardInterrupt) on Ctrl-C, after stopping every running script;
        finished figures stay cached, so a rerun resumes.
    """
    t_start = time.perf_counter()
    experiments_dir = find_experiments_dir(experiments)
    if registry is None:
        registry = registry_for(experiments_dir)
    selected = select(names, registry)
    n_jobs = check_jobs(jobs)
    if timeout is not None and not timeout > 0:
        raise EpioptError(f"timeout must be a positive number of seconds, got {timeout!r}")
    if scheduler:
        require_dask()
    out_dir = _check_writable(Path(out))
    with FolderLock(out_dir):
        return _run_all(selected, out_dir, experiments_dir, n_jobs, t_start, quick=quick,
                        scheduler=scheduler, force=force, timeout=timeout,
                        callback=callback, check_timing=check_timing, progress=progress,
                        plan=plan)


def _run_all(selected, out_dir, experiments_dir, n_jobs, t_start, *, quick, scheduler,
             force, timeout, callback, check_timing, progress, plan) -> ReproduceReport:
    """The body of :func:`reproduce`, run while the output folder's lock is held."""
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
    if progress is None:  # their output goes to log.txt: no progress bars in there
        flags.append("--quiet")

    # Longest first (by the duration recorded last time), so that parallel runs end
    # together; scripts never run before go first, in registry order.
    def previous_duration(fs: FigureScript) -> float:
        record = _read_cache_record(out_dir / fs.key) or {}
        value = record.get("duration_s")
        return float(value) if isinstance(value, (int, float)) else float("inf")

    order = sorted(selected, key=lambda fs: -previous_duration(fs))
    digest = _package_digest()
    if plan is not None:
        plan(_plan(available, out_dir, experiments_dir, concurrent, digest, quick=quick,
                   force=force, check_timing=check_timing))
    runner = _Runner(
        experiments_dir=experiments_dir, out=out_dir, quick=quick, force=force,
        flags=flags, env=_child_env(concurrent, check_timing), timeout=timeout,
        package_digest=digest, check_timing=check_timing, progress=progress,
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


@dataclass(frozen=True)
class Plan:
    """What a reproduce run will do, known before it starts.

    Attributes
    ----------
    to_run : tuple of str
        Keys of the figures that will be computed.
    cached : tuple of str
        Keys of the figures that are unchanged (skipped).
    estimate_s : float or None
        Expected wall time of the run, seconds, from the durations recorded by the last
        run of each figure to compute (in this output folder, same ``quick``), with
        ``concurrent`` scripts at once; None when no figure to compute has one.
    unknown : tuple of str
        Figures to compute without a recorded duration (not in ``estimate_s``).
    """

    to_run: tuple[str, ...]
    cached: tuple[str, ...]
    estimate_s: float | None
    unknown: tuple[str, ...]


def _plan(available, out_dir, experiments_dir, concurrent, digest, *, quick, force,
          check_timing) -> Plan:
    to_run, cached, durations, unknown = [], [], [], []
    for fs in available:
        key, _ = cache_key(experiments_dir / fs.script, experiments_dir, quick=quick,
                           package_digest=digest, figure=fs, check_timing=check_timing)
        if not force and _is_cached(out_dir / fs.key, key):
            cached.append(fs.key)
            continue
        to_run.append(fs.key)
        record = _read_cache_record(out_dir / fs.key) or {}
        options = (record.get("inputs") or {}).get("options") or {}
        value = record.get("duration_s")
        if isinstance(value, (int, float)) and options.get("quick") == bool(quick):
            durations.append(float(value))
        else:
            unknown.append(fs.key)
    estimate = (max(max(durations), sum(durations) / concurrent) if durations else None)
    return Plan(tuple(to_run), tuple(cached), estimate, tuple(unknown))


def _finish(report, selected, done, t_start) -> None:
    report.runs = [done[fs.key] for fs in selected if fs.key in done]
    report.total_time_s = time.perf_counter() - t_start
