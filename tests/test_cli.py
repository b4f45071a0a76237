"""The `epiopt` console script, as a user runs it."""

from __future__ import annotations

import subprocess
import sys

import epiopt


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "epiopt", *args], capture_output=True,
                          text=True, timeout=120)


def test_version():
    out = run_cli("--version")
    assert out.returncode == 0
    assert out.stdout.strip() == f"epiopt {epiopt.__version__}"


def test_help_lists_available_subcommands():
    out = run_cli("--help")
    assert out.returncode == 0
    assert "usage: epiopt" in out.stdout


def test_unknown_subcommand_is_an_error():
    out = run_cli("no-such-command")
    assert out.returncode == 2
    assert "invalid choice" in out.stderr


def test_a_folder_given_as_an_input_file_is_named_a_folder(tmp_path):
    """A folder where a file is expected: the error says so (not "does not exist")."""
    folder = tmp_path / "not_a_file"
    folder.mkdir()
    for args in (("render", "--scene", str(folder), "--pose", "1", "0", "180", "--out",
                  str(tmp_path / "x.png")),
                 ("estimate", "--images", str(folder), str(folder), "--principal-point",
                  "160", "120"),
                 ("simulate", "--scenario", str(folder))):
        out = run_cli(*args)
        assert out.returncode == 2, (args, out.stderr)
        last = out.stderr.strip().splitlines()[-1]
        assert last.startswith("epiopt: error:") and "is a folder" in last, (args, last)
        assert "does not exist" not in last


def test_render_noise_is_checked_in_the_options_unit(tmp_path):
    out = run_cli("render", "--pose", "1", "0", "180", "--noise", "-3", "--out",
                  str(tmp_path / "x.png"))
    assert out.returncode == 2
    last = out.stderr.strip().splitlines()[-1]
    assert "--noise" in last and "-3" in last and "[0, 255]" in last
    assert "noise_sigma" not in last and not (tmp_path / "x.png").exists()


def test_the_readme_image_example_runs_as_written(tmp_path):
    """The README's render and estimate examples, in order, in a fresh folder."""
    import re
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    block = readme.split("### From the command line", 1)[1].split("```bash", 1)[1]
    lines = [ln.split("#")[0].strip() for ln in block.split("```", 1)[0].splitlines()]
    wanted = [ln for ln in lines if re.match(r"epiopt (render|estimate --images)", ln)]
    assert len(wanted) >= 3  # two renders, then the estimate from their images
    for line in wanted:
        out = subprocess.run([sys.executable, "-m", "epiopt", *line.split()[1:]],
                             capture_output=True, text=True, timeout=120, cwd=tmp_path,
                             env={**__import__("os").environ, "MPLBACKEND": "Agg"})
        assert out.returncode == 0, (line, out.stderr[-500:])


def test_option_errors_are_one_line_naming_the_subcommand():
    """argparse's errors: one line `epiopt: error: ...`, no usage block (issue 12)."""
    for args, what in ((("render", "--pose", "1", "0"), "--pose"),
                       (("estimate", "--method", "nope"), "--method"),
                       (("simulate", "--duration", "abc"), "--duration"),
                       (("reproduce", "--jobs", "two"), "--jobs"),
                       (("no-such-command",), "invalid choice")):
        out = run_cli(*args)
        assert out.returncode == 2, args
        assert out.stderr.count("\n") == 1, (args, out.stderr)
        assert out.stderr.startswith("epiopt: error:") and what in out.stderr, out.stderr
        assert "usage:" not in out.stderr and out.stdout == ""
    out = run_cli("render", "--help")
    assert out.returncode == 0 and out.stdout.startswith("usage: epiopt render")


def test_main_returns_the_status_of_option_errors_and_help(capsys):
    from epiopt.cli import main

    assert main(["render", "--pose", "1"]) == 2
    assert main(["--version"]) == 0
    assert capsys.readouterr().err.startswith("epiopt: error: render: argument --pose")


def test_negative_numbers_in_scientific_notation_are_values(tmp_path):
    """`--pose 1 -1e-3 180`: -1e-3 is the Y coordinate, not an unknown option."""
    png = tmp_path / "v.png"
    out = run_cli("render", "--pose", "1", "-1e-3", "180", "--out", str(png))
    assert out.returncode == 0, out.stderr
    assert png.read_bytes()[:4] == b"\x89PNG"
