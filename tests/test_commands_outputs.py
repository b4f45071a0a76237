"""epiopt.commands.outputs: the output files of the commands, checked before the work.

References: the file system itself (files and folders made by the tests) and the
formats matplotlib documents (png, pdf, svg).
"""

from __future__ import annotations

import os

import pytest

from epiopt.commands.outputs import check_output_file, plot_suffixes
from epiopt.errors import EpioptError


def test_a_new_file_in_an_existing_folder_is_returned_unchanged(tmp_path):
    p = tmp_path / "run.PNG"
    assert check_output_file(str(p), "--plot", (".png",)) == p
    assert not p.exists()  # nothing written by the check


@pytest.mark.parametrize("name, what", [
    ("noext", "has no file extension"),
    ("notes.txt", "has the extension '.txt'"),
    ("nodir/x.png", "does not exist"),
    ("afile/x.png", "is a file, not a folder"),
    ("adir", "is a folder"),
    ("old.png", "already exists; give --overwrite"),
])
def test_refusals_name_the_option_and_the_problem(tmp_path, name, what):
    (tmp_path / "adir").mkdir()
    (tmp_path / "afile").write_text("x")
    (tmp_path / "old.png").write_bytes(b"mine")
    with pytest.raises(EpioptError, match="--out") as info:
        check_output_file(tmp_path / name, "--out", (".png",))
    assert what in str(info.value) and "\n" not in str(info.value)
    assert (tmp_path / "old.png").read_bytes() == b"mine"


def test_overwrite_allows_an_existing_file_only(tmp_path):
    old = tmp_path / "old.png"
    old.write_bytes(b"mine")
    assert check_output_file(old, "--out", (".png",), overwrite=True) == old
    (tmp_path / "d.png").mkdir()
    with pytest.raises(EpioptError, match="is a folder"):
        check_output_file(tmp_path / "d.png", "--out", (".png",), overwrite=True)


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0,
                    reason="permission bits do not stop root")
def test_a_read_only_folder_is_refused(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(EpioptError, match="cannot write to the folder"):
            check_output_file(ro / "x.png", "--out", (".png",))
    finally:
        ro.chmod(0o700)


def test_plot_suffixes_are_matplotlibs_formats(tmp_path):
    from matplotlib.figure import Figure

    s = plot_suffixes()
    assert {".png", ".pdf", ".svg"} <= set(s) and ".txt" not in s
    assert all(x.startswith(".") and x == x.lower() for x in s)
    p = check_output_file(tmp_path / "x.svg", "--plot", s)
    Figure().savefig(p)  # matplotlib writes what the check accepted
    assert p.read_bytes().lstrip().startswith(b"<?xml")


def test_output_folder_is_checked_without_being_made(tmp_path):
    from epiopt.commands.outputs import check_output_folder

    new = tmp_path / "a" / "b"
    assert check_output_folder(new, "--out") == new and not (tmp_path / "a").exists()
    assert check_output_folder(tmp_path, "--out") == tmp_path
    blocker = tmp_path / "f"
    blocker.write_text("x")
    with pytest.raises(EpioptError, match="it is not a folder"):
        check_output_folder(blocker, "--out")
    with pytest.raises(EpioptError, match="is a file, not a folder"):
        check_output_folder(blocker / "sub" / "deeper", "--out")
