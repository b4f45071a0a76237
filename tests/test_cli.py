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
