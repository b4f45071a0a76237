"""Tests of `epiopt reproduce` (epiopt.reproduce) and experiments/_common.

Most tests run the real command on a tiny fake experiments folder (``--experiments``,
the ``fake`` fixture of conftest.py) whose scripts carry registry file names but only
write a file, count their runs, fail or sleep, so that cache hits, failures, time-outs
and interruptions are observable in well under a second each. Near the end every real
figure script runs in quick mode, so that a broken figure fails the suite. The registry
itself is tested in test_registry.py, the command's listing and errors in
test_commands_reproduce.py.
"""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from factories import (
    DECLARED,
    NEW_NAMES,
    PAPER_NAMES,
    default_sigint,
    write_declared,
    write_fake,
)

from epiopt import reproduce as rp
from epiopt.cli import main
from epiopt.errors import EpioptError

REPO = Path(__file__).resolve().parents[1]
EXPERIMENTS = REPO / "experiments"


# ----------------------------------------------------------------------------- names


def test_unknown_name_is_an_error_listing_the_valid_names(fake, capsys):
    with pytest.raises(EpioptError) as info:
        rp.select(["fig99"])
    for name in PAPER_NAMES + sorted(NEW_NAMES):
        assert name in str(info.value)
    assert fake.cli("fig11", "fig99") == 2
    err = capsys.readouterr().err
    assert "unknown figure name 'fig99'" in err and "fig06" in err and "bench_servo" in err
    assert fake.runs() == [], "nothing may run when a name is wrong"


# ------------------------------------------------------------ another experiments folder


def test_another_folder_adds_figures_and_its_declarations_win(tmp_path, capsys):
    exp = tmp_path / "exp"
    write_declared(exp, "extra.py", "extra", order=5)  # with a broken import
    write_fake(exp, "fig12_general_motion.py")  # no declaration: the checkout's fig12
    fig11 = write_declared(exp, "fig11_unknown_radius.py", "fig11", paper=True, order=11)
    registry = rp.registry_for(exp)
    by_key = {fs.key: fs for fs in registry}
    assert set(by_key) == {fs.key for fs in rp.REGISTRY} | {"extra"}
    assert by_key["fig11"] == rp.read_declaration(fig11)  # the folder's version
    assert by_key["fig12"] in rp.REGISTRY
    assert [fs.key for fs in registry if not fs.paper][0] == "extra"  # order 5
    assert main(["reproduce", "--list", "--experiments", str(exp)]) == 0
    lines = {ln.split()[0]: ln for ln in capsys.readouterr().out.splitlines()[:-1]}
    assert "a figure in two literals  [extra.py]" in lines["extra"]
    assert "fig11_b" in lines and "(not yet available)" in lines["fig06"]
    assert "(not yet available)" not in lines["fig12"]
    # A declared script of the folder runs like any other.
    write_fake(exp, "extra.py")
    (exp / "extra.py").write_text((exp / "extra.py").read_text() + "\n" + DECLARED.split(
        "#: Registry entry.\n")[1] % {"key": "extra", "paper": False, "order": 5})
    report = rp.reproduce(["extra_b"], tmp_path / "out", experiments=exp)
    assert [(r.key, r.status) for r in report.runs] == [("extra", "ok")]


# -------------------------------------------------------------------------------- cache


def test_cache_hit_miss_and_force(fake):
    assert fake.cli("fig11") == 0
    assert fake.runs() == ["fig11_unknown_radius.py"]
    folder = fake.out / "fig11"
    record = json.loads((folder / rp.CACHE_FILE).read_text())
    assert set(record["outputs"]) == {"data.json", "figure.png", rp.LOG_FILE}
    assert record["inputs"]["versions"]["numpy"].startswith("numpy ")
    assert not (fake.out / "fig11.partial").exists()

    report = rp.reproduce(["fig11"], fake.out, experiments=fake.dir)
    assert [r.status for r in report.runs] == ["cached"]
    assert len(fake.runs()) == 1, "a cached figure was recomputed"

    assert fake.cli("fig11", "--force") == 0
    assert len(fake.runs()) == 2

    # An output changed or removed by hand: recomputed.
    (folder / "figure.png").write_bytes(b"edited")
    assert fake.cli("fig11") == 0 and len(fake.runs()) == 3
    (folder / "figure.png").unlink()
    assert fake.cli("fig11") == 0 and len(fake.runs()) == 4
    assert (folder / "figure.png").read_bytes() == b"not really a png"

    # The script changed: recomputed.
    script = fake.dir / "fig11_unknown_radius.py"
    script.write_text(script.read_text() + "\n# edited\n")
    assert fake.cli("fig11") == 0 and len(fake.runs()) == 5

    # experiments/_common.py is part of the key too.
    (fake.dir / "_common.py").write_text("# shared helpers\n")
    assert fake.cli("fig11") == 0 and len(fake.runs()) == 6
    assert fake.cli("fig11") == 0 and len(fake.runs()) == 6

    # --quick changes the results, hence the key; quick data was written.
    assert fake.cli("fig11", "--quick") == 0 and len(fake.runs()) == 7
    assert json.loads((folder / "data.json").read_text())["quick"] is True
    assert fake.cli("fig11", "--quick") == 0 and len(fake.runs()) == 7


def test_cache_key_depends_on_inputs_not_on_jobs(fake, tmp_path):
    script = fake.dir / "fig11_unknown_radius.py"
    k1, inputs = rp.cache_key(script, fake.dir, quick=False)
    k2, _ = rp.cache_key(script, fake.dir, quick=False)
    k3, _ = rp.cache_key(script, fake.dir, quick=True)
    assert k1 == k2 != k3
    assert set(inputs["versions"]) == {"python", "numpy", "scipy", "casadi", "opencv",
                                       "matplotlib"}
    other = tmp_path / "copy.py"
    shutil.copy(script, other)
    assert rp.cache_key(other, fake.dir, quick=False)[0] != k1  # name is an input too
    # --jobs does not change results: a figure computed with -j 2 is cached for -j 1.
    assert fake.cli("fig11", "--jobs", "2") == 0
    assert json.loads((fake.out / "fig11" / "data.json").read_text())["jobs"] == 2
    assert fake.cli("fig11") == 0
    assert len(fake.runs()) == 1


def test_data_folders_a_script_reads_are_part_of_the_key(fake, tmp_path, monkeypatch):
    data = tmp_path / "data"
    data.mkdir()
    (data / "a.txt").write_text("1")
    monkeypatch.setenv("FAKE_DATA", str(data))
    registry = (rp.FigureScript("fig11", "fig11_unknown_radius.py", (("fig11", "x"),),
                                paper=True, data=(("FAKE_DATA", "unused/default"),)),)

    def status():
        report = rp.reproduce(None, fake.out, experiments=fake.dir, registry=registry)
        return report.runs[0].status

    assert status() == "ok"
    assert status() == "cached"
    (data / "a.txt").write_text("2")
    assert status() == "ok"
    (data / "b.txt").write_text("new file")
    assert status() == "ok"
    assert status() == "cached"
    monkeypatch.delenv("FAKE_DATA")  # the default folder does not exist: a new key
    assert status() == "ok"


# ----------------------------------------------------------------------------- failures


def test_failing_self_check_reports_and_the_others_still_run(fake, capsys):
    write_fake(fake.dir, "fig12_general_motion.py", "fail")
    write_fake(fake.dir, "fig13_gain_sweep.py", "crash")
    code = fake.cli("fig11", "fig12", "fig13")
    assert code == 1
    err = capsys.readouterr().err
    assert "fig12 failed: fake: self-check failed: the claim does not hold" in err
    assert "fig13 error" in err and "RuntimeError: boom" in err
    assert sorted(fake.runs()) == sorted(
        ["fig11_unknown_radius.py", "fig12_general_motion.py", "fig13_gain_sweep.py"])
    assert (fake.out / "fig11" / rp.CACHE_FILE).is_file()
    for key in ("fig12", "fig13"):
        assert not (fake.out / key).exists(), "a failed figure must not look done"
        assert "boom" in (fake.out / f"{key}.partial" / rp.LOG_FILE).read_text() or (
            "claim does not hold" in (fake.out / f"{key}.partial" / rp.LOG_FILE).read_text()
        )
    report = rp.reproduce(["fig11", "fig12"], fake.out, experiments=fake.dir)
    assert {r.key: r.status for r in report.runs} == {"fig11": "cached", "fig12": "failed"}
    assert report.exit_code == 1 and [r.key for r in report.failed] == ["fig12"]

    # Fixed: the stale .partial is replaced and the figure is moved into place.
    write_fake(fake.dir, "fig12_general_motion.py", "ok")
    assert fake.cli("fig12") == 0
    assert (fake.out / "fig12" / rp.CACHE_FILE).is_file()
    assert not (fake.out / "fig12.partial").exists()


def test_missing_scripts_are_reported_and_fail_the_run_while_others_run(fake, capsys):
    code = fake.cli()  # everything: only fig11 and fig12 exist
    cap = capsys.readouterr()
    assert code == 1
    assert "not yet available" in cap.err and "fig06_epipolar_tangents.py" in cap.err
    assert sorted(fake.runs()) == ["fig11_unknown_radius.py", "fig12_general_motion.py"]
    report = rp.reproduce(None, fake.out, experiments=fake.dir)
    statuses = {r.key: r.status for r in report.runs}
    assert statuses["fig11"] == statuses["fig12"] == "cached"
    assert statuses["fig06"] == "missing" and report.exit_code == 1
    assert len(report.runs) == len(rp.REGISTRY)


def test_foreign_partial_folder_is_never_deleted(fake):
    foreign = fake.out / "fig11.partial"
    foreign.mkdir(parents=True)
    (foreign / "precious.txt").write_text("mine")
    report = rp.reproduce(["fig11"], fake.out, experiments=fake.dir)
    assert report.runs[0].status == "error"
    assert "was not made by epiopt reproduce" in report.runs[0].message
    assert (foreign / "precious.txt").read_text() == "mine"


def test_timeout_stops_the_script(fake):
    write_fake(fake.dir, "fig13_gain_sweep.py", "sleep")
    t0 = time.perf_counter()
    report = rp.reproduce(["fig13", "fig11"], fake.out, experiments=fake.dir, timeout=1.5,
                          jobs=2)
    assert time.perf_counter() - t0 < 20
    statuses = {r.key: r.status for r in report.runs}
    assert statuses == {"fig11": "ok", "fig13": "timeout"}
    assert not (fake.out / "fig13").exists()


def test_interrupted_run_leaves_no_cached_folder_and_a_rerun_resumes(fake, tmp_path):
    write_fake(fake.dir, "fig13_gain_sweep.py", "sleep")
    cmd = [sys.executable, "-m", "epiopt", "reproduce", "--experiments", str(fake.dir),
           "--out", str(fake.out), "--jobs", "2", "fig11", "fig13"]
    # generous deadlines: a busy machine may take long to start the scripts; the process
    # is killed (and its pipes closed) whatever happens
    with subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                          text=True, preexec_fn=default_sigint) as proc:
        try:
            started = fake.out / "fig13.partial" / "started"
            deadline = time.monotonic() + 180
            while not (started.exists() and (fake.out / "fig11" / rp.CACHE_FILE).exists()):
                assert time.monotonic() < deadline and proc.poll() is None, proc.communicate()
                time.sleep(0.05)
            proc.send_signal(signal.SIGINT)
            out, err = proc.communicate(timeout=180)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
    assert proc.returncode == 130, err
    assert "interrupted" in err
    assert not (fake.out / "fig13").exists(), "an interrupted figure looks done"
    assert not (fake.out / "fig13.partial" / rp.CACHE_FILE).exists()
    # The sleeping script (own process group) was stopped with the run.
    log = (fake.out / "fig13.partial" / rp.LOG_FILE).read_text()
    assert "done" not in log
    # Rerun: fig11 comes from the cache, fig13 runs again.
    write_fake(fake.dir, "fig13_gain_sweep.py", "ok")
    report = rp.reproduce(["fig11", "fig13"], fake.out, experiments=fake.dir)
    assert {r.key: r.status for r in report.runs} == {"fig11": "cached", "fig13": "ok"}
    assert fake.runs().count("fig11_unknown_radius.py") == 1


def test_parallel_run_of_several_scripts(fake):
    write_fake(fake.dir, "fig13_gain_sweep.py")
    report = rp.reproduce(["fig11", "fig12", "fig13"], fake.out, experiments=fake.dir,
                          jobs=2)
    assert [r.status for r in report.runs] == ["ok", "ok", "ok"]
    assert [r.key for r in report.runs] == ["fig11", "fig12", "fig13"]
    table = report.table()
    for key in ("fig11", "fig12", "fig13", "total"):
        assert key in table


# ------------------------------------------------------------------------------ _common


COMMON_SCRIPT = '''\
"""A figure script in the house style."""
import numpy as np
from _common import check, plt, run, save_figure

def compute(args):
    x = np.linspace(0.0, 1.0, 5)
    return {{"x": x, "y": x ** 2, "n": np.int64(5), "ok": np.bool_(True),
             "inf": float("inf"), "quick": args.quick}}

def plot(data, out):
    assert isinstance(data["x"], list)  # drawn from the numbers read back
    fig, ax = plt.subplots()
    ax.plot(data["x"], data["y"])
    save_figure(fig, out, "fig11")

def checks(data):
    check({condition}, "y is not x squared")

if __name__ == "__main__":
    run(compute, plot, checks, __doc__)
'''


def _load_common():
    """experiments/_common.py as a module (loaded from its file: no sys.path edit)."""
    spec = importlib.util.spec_from_file_location("_common_under_test",
                                                  EXPERIMENTS / "_common.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_common_script_writes_numbers_and_figures(tmp_path):
    exp = tmp_path / "exp"
    exp.mkdir()
    shutil.copy(EXPERIMENTS / "_common.py", exp / "_common.py")
    script = exp / "fig11_unknown_radius.py"
    script.write_text(COMMON_SCRIPT.format(condition="True"))
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, str(script), "--out", str(out), "--quick"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    data = json.loads((out / "data.json").read_text())
    assert data["y"] == [v * v for v in data["x"]] and data["n"] == 5
    assert data["ok"] is True and data["inf"] == float("inf") and data["quick"] is True
    assert (out / "fig11.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "fig11.pdf").read_bytes()[:5] == b"%PDF-"
    assert "self-checks passed" in proc.stdout


@pytest.mark.parametrize("fail,code,text", [
    ("check", 1, "self-check failed: y is not x squared"),
    ("epiopt", 2, "error: the scene is bad"),
    ("bug", 2, "ZeroDivisionError"),
])
def test_common_run_exit_status(tmp_path, capsys, fail, code, text):
    common = _load_common()

    def compute(args):
        if fail == "epiopt":
            raise EpioptError("the scene is bad")
        return {"x": [1.0, 2.0]}

    def plot(data, out):
        fig, ax = common.plt.subplots()
        ax.plot(data["x"])
        common.save_figure(fig, out, "figure", pdf=False)

    def checks(data):
        common.check(fail != "check", "y is not x squared")
        assert 1 / (fail != "bug")

    with pytest.raises(SystemExit) as info:
        common.run(compute, plot, checks, argv=["--out", str(tmp_path / "o")])
    assert info.value.code == code
    assert text in capsys.readouterr().err
    # The figure is drawn before the checks, so a failed check can be looked at.
    assert (tmp_path / "o" / "figure.png").exists() == (fail != "epiopt")


def test_common_run_with_an_unwritable_out_folder(tmp_path, capsys):
    common = _load_common()
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(SystemExit) as info:
        common.run(lambda a: {}, lambda d, o: None, lambda d: None,
                   argv=["--out", str(blocker / "sub")])
    assert info.value.code == 2
    assert "cannot write to the output folder" in capsys.readouterr().err


def test_common_json_is_numpy_safe_and_round_trips(tmp_path):
    import numpy as np

    common = _load_common()
    data = {"a": np.arange(3), "b": np.float32(0.5), "c": (1, np.int8(2)),
            "d": {"e": np.array([[1.0, np.nan]])}, "p": tmp_path}
    back = common.read_json(common.write_json(tmp_path, "d", data))
    assert back["a"] == [0, 1, 2] and back["b"] == 0.5 and back["c"] == [1, 2]
    assert back["d"]["e"][0][0] == 1.0 and np.isnan(back["d"]["e"][0][1])
    assert back["p"] == str(tmp_path)
    with pytest.raises(TypeError, match="cannot write"):
        common.write_json(tmp_path, "bad", {"x": object()})
    with pytest.raises(common.SelfCheckError, match="nope"):
        common.check(np.bool_(False), "nope")
    common.check(np.bool_(True), "fine")


# ------------------------------------------------------------------ the real figures


def _available_scripts():
    params = []
    for fs in rp.REGISTRY:
        if not (EXPERIMENTS / fs.script).is_file():
            continue
        marks = [pytest.mark.data] if fs.data else []
        params.append(pytest.param(fs, id=fs.key, marks=marks))
    return params


@pytest.mark.parametrize("fs", _available_scripts())
def test_figure_script_runs_in_quick_mode_and_passes_its_self_checks(fs, tmp_path):
    for env, default in fs.data:
        folder = os.environ.get(env) if env else None
        folder = Path(folder) if folder else REPO.parent / default
        if not folder.is_dir():
            pytest.skip(f"{fs.key} needs its data folder {folder} (or ${env})")
    out = tmp_path / fs.key
    proc = subprocess.run(
        [sys.executable, str(EXPERIMENTS / fs.script), "--out", str(out), "--quick",
         "--quiet"],
        capture_output=True, text=True, timeout=300, cwd=str(tmp_path),
        env={**os.environ, "MPLBACKEND": "Agg"},
    )
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-3000:]
    data = json.loads((out / "data.json").read_text())
    assert isinstance(data, dict) and data.get("quick") is True
    assert list(out.glob("*.png")), "no figure was drawn"


def test_scripts_do_not_get_imported_by_the_package():
    for path in (REPO / "epiopt").rglob("*.py"):
        text = path.read_text(encoding="utf-8")
        assert "from experiments" not in text and "import experiments" not in text, path
