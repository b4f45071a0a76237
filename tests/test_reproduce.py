"""Tests of `epiopt reproduce` (epiopt.registry, epiopt.reproduce) and experiments/_common.

Most tests run the real command on a tiny fake experiments folder (``--experiments``)
whose scripts carry registry file names but only write a file, count their runs, fail
or sleep, so that cache hits, failures, time-outs and interruptions are observable
in well under a second each. The last test runs every real figure script in quick
mode, so that a broken figure fails the suite.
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

from epiopt import reproduce as rp
from epiopt.cli import main
from epiopt.errors import EpioptError

REPO = Path(__file__).resolve().parents[1]
EXPERIMENTS = REPO / "experiments"

#: The paper figures the issue asks `--list` to name, in this order.
PAPER_NAMES = ["fig06", "fig07", "fig11", "fig12", "fig13", "fig16", "fig17",
               "fig19", "fig20", "fig21", "fig22"]
#: The new figures the lead's design asks for (at least these).
NEW_NAMES = {"bench_estimation", "stability", "robustness", "realphotos",
             "bench_contours", "bench_bspline", "bench_servo", "relations"}

FAKE = '''\
import argparse, os, pathlib, sys, time
p = argparse.ArgumentParser()
p.add_argument("--out", required=True)
p.add_argument("--quick", action="store_true")
p.add_argument("--jobs", type=int, default=1)
p.add_argument("--scheduler")
p.add_argument("--quiet", action="store_true")
a = p.parse_args()
out = pathlib.Path(a.out)
counter = os.environ.get("FAKE_COUNTER")
if counter:
    with open(counter, "a") as f:
        f.write(pathlib.Path(__file__).name + "\\n")
(out / "data.json").write_text('{"quick": %s, "jobs": %d}' % (str(a.quick).lower(), a.jobs))
BEHAVIOUR = "{behaviour}"
if BEHAVIOUR == "fail":
    print("fake: self-check failed: the claim does not hold", file=sys.stderr)
    sys.exit(1)
if BEHAVIOUR == "crash":
    raise RuntimeError("boom")
if BEHAVIOUR == "sleep":
    (out / "started").write_text("yes")
    time.sleep(60)
(out / "figure.png").write_bytes(b"not really a png")
print("fake: done")
'''


def write_fake(folder: Path, script: str, behaviour: str = "ok") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / script
    path.write_text(FAKE.replace("{behaviour}", behaviour), encoding="utf-8")
    return path


@pytest.fixture
def fake(tmp_path, monkeypatch):
    """A fake experiments folder with fig11 (ok) and fig12 (ok); a run counter."""
    exp = tmp_path / "exp"
    write_fake(exp, "fig11_unknown_radius.py")
    write_fake(exp, "fig12_general_motion.py")
    counter = tmp_path / "counter.txt"
    monkeypatch.setenv("FAKE_COUNTER", str(counter))

    class Fake:
        dir = exp
        out = tmp_path / "out"

        @staticmethod
        def runs() -> list[str]:
            return counter.read_text().split() if counter.exists() else []

        @staticmethod
        def cli(*args: str) -> int:
            return main(["reproduce", "--experiments", str(exp), "--out",
                         str(tmp_path / "out"), "--quiet", *args])

    return Fake


# ----------------------------------------------------------------------------- registry


def test_registry_names_are_the_papers_figures_then_the_new_ones():
    names = rp.figure_names()
    assert names[: len(PAPER_NAMES)] == PAPER_NAMES
    assert NEW_NAMES <= set(names[len(PAPER_NAMES):])
    assert len(names) == len(set(names)), "a figure name is listed twice"
    keys = [fs.key for fs in rp.REGISTRY]
    scripts = [fs.script for fs in rp.REGISTRY]
    assert len(keys) == len(set(keys)) and len(scripts) == len(set(scripts))
    # Shared scripts named by the design.
    assert rp.select(["fig16"]) == rp.select(["fig17"])
    assert rp.select(["fig16"])[0].script == "fig16_circular_experiment.py"
    fig18 = rp.select(["fig19", "fig20", "fig21", "fig22"])
    assert len(fig18) == 1 and fig18[0].script == "fig18_general_experiment.py"
    assert rp.select(["fig18"]) == fig18  # the key is an alias
    assert rp.select(["fig11"])[0].script == "fig11_unknown_radius.py"


def test_select_keeps_registry_order_and_runs_a_shared_script_once():
    chosen = rp.select(["fig22", "fig11", "fig19", "fig11"])
    assert [fs.key for fs in chosen] == ["fig11", "fig18"]
    assert rp.select(None) == list(rp.REGISTRY) == rp.select([])


def test_unknown_name_is_an_error_listing_the_valid_names(fake, capsys):
    with pytest.raises(EpioptError) as info:
        rp.select(["fig99"])
    for name in PAPER_NAMES + sorted(NEW_NAMES):
        assert name in str(info.value)
    assert fake.cli("fig11", "fig99") == 2
    err = capsys.readouterr().err
    assert "unknown figure name 'fig99'" in err and "fig06" in err and "bench_servo" in err
    assert fake.runs() == [], "nothing may run when a name is wrong"


def test_list_prints_one_line_per_figure_and_marks_missing_scripts(fake, capsys):
    assert main(["reproduce", "--list", "--experiments", str(fake.dir)]) == 0
    lines = capsys.readouterr().out.splitlines()
    header = lines.index("new figures:")
    paper = [ln.split()[0] for ln in lines[:header]]
    new = [ln.split()[0] for ln in lines[header + 1:]]
    assert paper == PAPER_NAMES
    assert NEW_NAMES <= set(new)
    by_name = {ln.split()[0]: ln for ln in lines if ln != "new figures:"}
    assert "(not yet available)" not in by_name["fig11"]
    assert "fig11_unknown_radius.py" in by_name["fig11"]
    assert by_name["fig06"].endswith("(not yet available)")
    assert "fig16_circular_experiment.py" in by_name["fig17"]
    assert all(len(ln.split("  ")) >= 2 for ln in by_name.values()), "no description"
    assert fake.runs() == []


def test_list_works_without_an_experiments_folder(tmp_path, capsys):
    assert main(["reproduce", "--list", "--experiments", str(tmp_path / "none")]) == 0
    cap = capsys.readouterr()
    assert "experiments folder not found" in cap.err
    assert len(cap.out.splitlines()) == len(rp.figure_names()) + 1


def test_missing_experiments_folder_is_a_clean_error(tmp_path, capsys):
    code = main(["reproduce", "--experiments", str(tmp_path / "none"), "--out",
                 str(tmp_path / "out"), "--quiet"])
    assert code == 2
    assert "experiments folder not found" in capsys.readouterr().err


# -------------------------------------------------------------------- declarations

DECLARED = '''\
"""A figure script that declares itself."""
import sys

import no_such_module_anywhere  # a broken import: the script is listed all the same

#: Registry entry.
FIGURE = {
    "key": "%(key)s",
    "paper": %(paper)s,
    "order": %(order)d,
    "figures": [["%(key)s", "a figure " "in two literals"], ["%(key)s_b", "its twin"]],
    "data": [["FAKE_DATA", "some/folder"], [None, "other/folder"]],
}
'''


def write_declared(folder: Path, script: str, key: str, *, paper=False, order=10) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / script
    path.write_text(DECLARED % {"key": key, "paper": paper, "order": order}, encoding="utf-8")
    return path


def test_discovery_reads_declarations_without_importing_and_skips_other_scripts(tmp_path):
    exp = tmp_path / "exp"
    write_declared(exp, "newfig_b.py", "b", order=20)
    write_declared(exp, "newfig_a.py", "a", order=30)
    write_declared(exp, "paperfig.py", "fig99", paper=True, order=99)
    write_declared(exp, "_helper.py", "helper")  # a helper module, never a figure
    (exp / "plain.py").write_text("FIGURES = {'key': 'not-a-declaration'}\nx = 1\n")
    (exp / "notes.txt").write_text("FIGURE = {}\n")
    found = rp.discover(exp)
    # paper figures first, then by "order": b (20) before a (30), not by file name
    assert [fs.script for fs in found] == ["paperfig.py", "newfig_b.py", "newfig_a.py"]
    b = found[1]
    assert b == rp.FigureScript(
        "b", "newfig_b.py", (("b", "a figure in two literals"), ("b_b", "its twin")),
        paper=False, data=(("FAKE_DATA", "some/folder"), (None, "other/folder")), order=20)
    assert found[0].paper is True and found[0].names == ("fig99", "fig99_b")
    assert rp.read_declaration(exp / "plain.py") is None
    assert rp.discover(tmp_path / "none") == ()


@pytest.mark.parametrize("value,why", [
    ("[1, 2]", "must be a dict"),
    ('{"key": "k", "paper": False, "figures": [["k", "d"]]}', "missing field(s) ['order']"),
    ('{"key": "k", "paper": False, "order": 1, "figures": [["k", "d"]], "title": "t"}',
     "unknown field(s) ['title']"),
    ('{"key": "a/b", "paper": False, "order": 1, "figures": [["k", "d"]]}', "folder name"),
    ('{"key": "k", "paper": 1, "order": 1, "figures": [["k", "d"]]}', "True or False"),
    ('{"key": "k", "paper": False, "order": 1.5, "figures": [["k", "d"]]}', "whole number"),
    ('{"key": "k", "paper": False, "order": 1, "figures": []}', "'figures' is empty"),
    ('{"key": "k", "paper": False, "order": 1, "figures": [["k"]]}', "pairs"),
    ('{"key": "k", "paper": False, "order": 1, "figures": [["k", "  "]]}', "description"),
    ('{"key": "k", "paper": False, "order": 1, "figures": [["k", "d"]], "data": [[1, "x"]]}',
     "pairs"),
    ('dict(key="k")', "malformed node"),
    ('{"key": "k", "paper": False, "order": 1, "figures": [["k", "d"]]}\nFIGURE = {}',
     "assigned 2 times"),
    ('{"key": "k", "paper": False, "order": 1, "figures": [["k", "d" ]]', "never closed"),
])
def test_a_malformed_declaration_is_an_error_naming_the_file(tmp_path, value, why, capsys):
    exp = tmp_path / "exp"
    write_declared(exp, "good.py", "good")
    (exp / "broken_fig.py").write_text(f'"""Doc."""\nFIGURE = {value}\n', encoding="utf-8")
    with pytest.raises(EpioptError) as info:
        rp.discover(exp)
    message = str(info.value)
    assert str(exp / "broken_fig.py") in message and why in message
    assert main(["reproduce", "--list", "--experiments", str(exp)]) == 2
    assert "broken_fig.py" in capsys.readouterr().err


def test_a_name_declared_by_two_scripts_is_an_error(tmp_path):
    exp = tmp_path / "exp"
    write_declared(exp, "one.py", "same")
    write_declared(exp, "two.py", "same")
    with pytest.raises(EpioptError, match=r"'same' is declared by both one.py and two.py"):
        rp.discover(exp)


def test_registry_is_every_script_of_experiments_that_declares_one():
    # Independent of the parser: a declaration is a line that starts with "FIGURE = {".
    declaring = {p.name for p in EXPERIMENTS.glob("*.py")
                 if not p.name.startswith("_")
                 and any(ln.startswith("FIGURE = {") for ln in p.read_text().splitlines())}
    assert {fs.script for fs in rp.REGISTRY} == declaring
    assert len(declaring) >= len(PAPER_NAMES) // 2
    assert rp.registry_for() == rp.REGISTRY == rp.registry_for(EXPERIMENTS)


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


def test_output_folder_that_cannot_be_written_is_a_clean_error(fake, tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    for out in (blocker, blocker / "sub"):
        code = main(["reproduce", "--experiments", str(fake.dir), "--out", str(out),
                     "--quiet", "fig11"])
        assert code == 2
        assert "cannot write to the output folder" in capsys.readouterr().err
    assert fake.runs() == []
    assert blocker.read_text() == "not a folder"


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0,
                    reason="permission bits do not stop root")
def test_read_only_output_folder_is_a_clean_error(fake, tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        assert main(["reproduce", "--experiments", str(fake.dir), "--out", str(ro),
                     "--quiet", "fig11"]) == 2
    finally:
        ro.chmod(0o700)
    assert "cannot write to the output folder" in capsys.readouterr().err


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
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    started = fake.out / "fig13.partial" / "started"
    deadline = time.monotonic() + 30
    while not (started.exists() and (fake.out / "fig11" / rp.CACHE_FILE).exists()):
        assert time.monotonic() < deadline and proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=30)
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


def test_progress_table_is_printed_with_times(fake, capsys):
    assert main(["reproduce", "--experiments", str(fake.dir), "--out", str(fake.out),
                 "fig11"]) == 0
    out = capsys.readouterr().out
    row = next(ln for ln in out.splitlines() if ln.startswith("fig11"))
    assert row.split()[1] == "ok" and float(row.split()[2]) >= 0


def test_bad_jobs_and_scheduler_options(fake, capsys, monkeypatch):
    assert fake.cli("fig11", "--jobs", "-3") == 2
    assert "jobs must be at least 1" in capsys.readouterr().err
    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # as if not installed
    assert fake.cli("fig11", "--scheduler", "tcp://127.0.0.1:8786") == 2
    assert "pip install 'epiopt[dask]'" in capsys.readouterr().err
    assert fake.runs() == []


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


def test_every_script_in_experiments_is_registered():
    registered = {fs.script for fs in rp.REGISTRY}
    scripts = {p.name for p in EXPERIMENTS.glob("*.py") if not p.name.startswith("_")}
    assert scripts <= registered, (
        f"scripts in experiments/ that `epiopt reproduce` does not know: "
        f"{sorted(scripts - registered)}; declare FIGURE in them (see epiopt.registry)")


def test_experiments_dir_is_found_next_to_the_package():
    assert rp.find_experiments_dir() == EXPERIMENTS.resolve()
    with pytest.raises(EpioptError, match="experiments folder not found"):
        rp.find_experiments_dir(REPO / "no-such-folder")


def test_scripts_do_not_get_imported_by_the_package():
    for path in (REPO / "epiopt").rglob("*.py"):
        text = path.read_text(encoding="utf-8")
        assert "from experiments" not in text and "import experiments" not in text, path
