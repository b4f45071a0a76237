"""`epiopt reproduce` (epiopt.commands.reproduce): listing, progress table, errors.

Run on a tiny fake experiments folder (the ``fake`` fixture of conftest.py) whose scripts
only write a file and count their runs, so that what the command prints and refuses is
observable at once. References: the names of the paper's figures and of the new ones,
and the run counter (nothing may run when the command refuses).
"""

from __future__ import annotations

import os
import sys

import pytest
from factories import NEW_NAMES, PAPER_NAMES

from epiopt import reproduce as rp
from epiopt.cli import main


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


def test_negative_jobs_is_an_option_error(fake, capsys):
    for jobs in ("-1", "-3", "1.5"):
        assert fake.cli("fig11", "--jobs", jobs) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--jobs" in err and jobs in err, err
    assert fake.cli("fig11", "--timeout", "-5") == 2
    assert "--timeout" in capsys.readouterr().err
    assert fake.runs() == []


def test_options_are_checked_before_the_progress_bar(fake, tmp_path, capsys):
    """Without --quiet: a refused --out is one line, no progress bar drawn before it."""
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    code = main(["reproduce", "--experiments", str(fake.dir), "--out", str(blocker / "sub"),
                 "fig11"])
    assert code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot write to the output folder" in err, err
    assert "reproduce" not in err.split("error:")[0] and "%" not in err
    assert fake.runs() == [] and blocker.read_text() == "not a folder"
