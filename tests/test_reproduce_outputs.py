"""`epiopt reproduce` and its output folders: a user's files, one run at a time, no rewrites.

Run on the fake experiments folder of conftest.py (scripts that write data.json and
figure.png and count their runs). References: files put in the output folder by hand,
their bytes and modification times, and the run counter.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

from factories import default_sigint, write_fake

from epiopt import reproduce as rp
from epiopt.outputs import LOCK_FILE, MANIFEST_FILE, FolderLock


def test_a_users_file_in_a_figure_folder_is_left_untouched(fake, capsys):
    folder = fake.out / "fig11"
    folder.mkdir(parents=True)
    (folder / "notes.txt").write_text("notes")
    assert fake.cli("fig11") == 0
    err = capsys.readouterr().err
    assert (folder / "notes.txt").read_text() == "notes"
    assert "note: fig11: left 1 file(s) epiopt did not make untouched" in err
    assert "notes.txt" in err
    assert json.loads((folder / MANIFEST_FILE).read_text())["files"] == [
        "data.json", "figure.png", rp.LOG_FILE]
    assert fake.cli("fig11", "--force") == 0 and len(fake.runs()) == 2
    assert (folder / "notes.txt").read_text() == "notes"
    report = rp.reproduce(["fig11"], fake.out, experiments=fake.dir)
    assert report.runs[0].status == "cached", "a user's file does not spoil the cache"


def test_a_file_epiopt_made_before_and_no_longer_makes_is_removed(fake):
    folder = fake.out / "fig11"
    assert fake.cli("fig11") == 0
    (folder / "stale.png").write_text("made by an older script")
    manifest = json.loads((folder / MANIFEST_FILE).read_text())
    manifest["files"].append("stale.png")
    (folder / MANIFEST_FILE).write_text(json.dumps(manifest))
    (folder / "mine.png").write_text("a user's")
    assert fake.cli("fig11", "--force") == 0
    assert not (folder / "stale.png").exists()
    assert (folder / "mine.png").read_text() == "a user's"


def test_a_users_file_with_an_outputs_name_stops_that_figure_only(fake, capsys):
    folder = fake.out / "fig11"
    folder.mkdir(parents=True)
    (folder / "data.json").write_text("the user's own")
    assert fake.cli("fig11", "fig12") == 1
    err = capsys.readouterr().err
    assert "data.json is in the way: epiopt did not make it" in err
    assert (folder / "data.json").read_text() == "the user's own"
    assert (fake.out / "fig12" / "data.json").is_file()


def test_regenerated_files_with_the_same_bytes_keep_their_time(fake):
    folder = fake.out / "fig11"
    assert fake.cli("fig11") == 0
    past = time.time() - 1000
    for name in ("data.json", "figure.png", MANIFEST_FILE):
        os.utime(folder / name, (past, past))
    assert fake.cli("fig11", "--force") == 0 and len(fake.runs()) == 2
    for name in ("data.json", "figure.png", MANIFEST_FILE):
        assert (folder / name).stat().st_mtime == past, name
    assert (folder / rp.LOG_FILE).stat().st_mtime > past  # its bytes changed


def test_a_second_run_into_a_folder_in_use_is_refused_in_one_line(fake, capsys):
    fake.out.mkdir(parents=True)
    with FolderLock(fake.out):
        assert fake.cli("fig11") == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("epiopt: error: folder in use: ")
    assert fake.runs() == [], "nothing may run in a folder in use"
    (fake.out / LOCK_FILE).write_text("999999999\n")  # a stale lock: taken over
    assert fake.cli("fig11") == 0 and not (fake.out / LOCK_FILE).exists()


def test_two_concurrent_runs_into_one_folder(fake, tmp_path):
    """The first holds the folder while its script sleeps; the second stops at once
    without touching it; the first is then interrupted and ends as an interrupted run
    (no wall-clock race: a busy machine may take seconds to start a process)."""
    write_fake(fake.dir, "fig13_gain_sweep.py", "sleep")
    cmd = [sys.executable, "-m", "epiopt", "reproduce", "--experiments", str(fake.dir),
           "--out", str(fake.out), "--quiet", "--timeout", "600"]
    with subprocess.Popen([*cmd, "fig13"], stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True,
                          preexec_fn=default_sigint) as first:
        try:
            started = fake.out / "fig13.partial" / "started"
            deadline = time.monotonic() + 180
            while not started.exists():
                assert time.monotonic() < deadline and first.poll() is None, \
                    first.communicate()
                time.sleep(0.05)
            second = subprocess.run([*cmd, "fig11"], capture_output=True, text=True,
                                    timeout=300)
            assert first.poll() is None, "the first run ended before the second was refused"
            first.send_signal(signal.SIGINT)
            out, err = first.communicate(timeout=180)
        finally:
            if first.poll() is None:
                first.kill()
                first.communicate()
    assert second.returncode == 2
    assert second.stderr.startswith("epiopt: error: folder in use: ")
    assert f"pid {first.pid}" in second.stderr and second.stderr.count("\n") == 1
    assert first.returncode == 130 and "interrupted" in err, err
    assert "Traceback" not in err + out
    assert not (fake.out / "fig11").exists() and fake.runs() == ["fig13_gain_sweep.py"]
    log = (fake.out / "fig13.partial" / rp.LOG_FILE).read_text()
    assert "fig11" not in log


TIMED = '''\
import argparse, json, pathlib, sys, time
p = argparse.ArgumentParser()
for flag in ("--out", "--jobs", "--scheduler"):
    p.add_argument(flag)
p.add_argument("--quick", action="store_true")
p.add_argument("--quiet", action="store_true")
a = p.parse_args()
out = pathlib.Path(a.out)
result = float(pathlib.Path(__file__).with_name("result.txt").read_text())
(out / "data.json").write_text(json.dumps({"x": result, "wall_time_s": time.time()}))
(out / "figure.png").write_text(str(result))
'''


def test_a_data_json_that_moved_only_in_wall_times_is_not_rewritten(tmp_path):
    exp = tmp_path / "exp"
    exp.mkdir()
    (exp / "fig11_unknown_radius.py").write_text(TIMED)
    (exp / "result.txt").write_text("1.5")
    folder = tmp_path / "out" / "fig11"

    def run() -> str:
        report = rp.reproduce(["fig11"], tmp_path / "out", experiments=exp, force=True)
        assert report.exit_code == 0, report.runs[0].message
        return (folder / "data.json").read_text()

    first = run()
    past = time.time() - 1000
    os.utime(folder / "data.json", (past, past))
    assert run() == first and (folder / "data.json").stat().st_mtime == past
    report = rp.reproduce(["fig11"], tmp_path / "out", experiments=exp)
    assert report.runs[0].status == "cached", "the record describes the kept file"
    (exp / "result.txt").write_text("2.5")  # a real change: every file is new
    assert json.loads(run())["x"] == 2.5 and (folder / "figure.png").read_text() == "2.5"


def test_saved_figures_carry_no_date_nor_tool_version(tmp_path):
    from factories import import_script

    import_script("fig11_unknown_radius")
    common = sys.modules["_common"]
    for folder in ("a", "b"):
        fig, ax = common.plt.subplots()
        ax.plot([0, 1], [1, 0])
        common.save_figure(fig, tmp_path / folder, "f")
    for name in ("f.png", "f.pdf"):
        data = (tmp_path / "a" / name).read_bytes()
        assert data == (tmp_path / "b" / name).read_bytes(), name
        for key in (b"Software", b"CreationDate", b"Producer", b"matplotlib version"):
            assert key not in data, (name, key)
