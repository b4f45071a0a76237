"""Output folders of `epiopt reproduce` (epiopt.outputs): the lock, the manifest, the writes.

References: the files a test puts in a folder by hand (a user's, or ones a manifest
lists), their bytes and modification times, and the holder of a lock (this process, a
child process, or a pid that is not running).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import pytest

from epiopt.errors import EpioptError
from epiopt.outputs import (
    LOCK_FILE,
    MANIFEST_FILE,
    FolderInUseError,
    FolderLock,
    install,
    read_manifest,
    write_if_changed,
)

# ------------------------------------------------------------------------------- lock


def test_a_second_lock_on_a_folder_is_refused_naming_the_holder(tmp_path):
    with FolderLock(tmp_path):
        assert (tmp_path / LOCK_FILE).read_text().split() == [str(os.getpid())]
        with pytest.raises(FolderInUseError, match=f"folder in use.*pid {os.getpid()}"):
            FolderLock(tmp_path).acquire()
    assert not (tmp_path / LOCK_FILE).exists(), "the lock file is removed on release"
    with FolderLock(tmp_path):  # free again
        pass


def test_a_lock_held_by_another_process_is_refused_and_freed_when_it_dies(tmp_path):
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from epiopt.outputs import FolderLock; "
         "l = FolderLock(sys.argv[1]); l.acquire(); print('held', flush=True); "
         "time.sleep(60)", str(tmp_path)],
        stdout=subprocess.PIPE, text=True, env={**os.environ})
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(FolderInUseError, match=f"pid {holder.pid}"):
            FolderLock(tmp_path).acquire()
    finally:
        holder.kill()
        holder.wait(timeout=10)
        holder.stdout.close()
    # Killed without releasing: its lock file (with its dead pid) stays, and is stale.
    assert (tmp_path / LOCK_FILE).read_text().split() == [str(holder.pid)]
    with FolderLock(tmp_path):
        assert (tmp_path / LOCK_FILE).read_text().split() == [str(os.getpid())]


def test_a_stale_lock_file_of_a_dead_pid_is_taken_over(tmp_path):
    (tmp_path / LOCK_FILE).write_text("999999999\n")
    with FolderLock(tmp_path):
        assert (tmp_path / LOCK_FILE).read_text().split() == [str(os.getpid())]


# ---------------------------------------------------------------------------- install


def _made(folder, **files):
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (folder / name.replace("__", "/")).parent.mkdir(parents=True, exist_ok=True)
        (folder / name.replace("__", "/")).write_text(text)
    return sorted(n.replace("__", "/") for n in files)


def test_install_replaces_only_listed_files_and_leaves_a_users_files(tmp_path):
    target = tmp_path / "fig"
    target.mkdir()
    (target / "notes.txt").write_text("mine")
    done = install(tmp_path / "a", target, _made(tmp_path / "a", data="1", old="x",
                                                 sub__deep="d"))
    assert done.written == ("data", "old", "sub/deep") and done.foreign == ("notes.txt",)
    assert read_manifest(target) == {"data", "old", "sub/deep"}
    assert not (tmp_path / "a").exists()
    # The next run makes data (changed) and no "old": old is removed, notes.txt is kept.
    done = install(tmp_path / "b", target, _made(tmp_path / "b", data="2", sub__deep="d"))
    assert done.written == ("data",) and done.unchanged == ("sub/deep",)
    assert done.removed == ("old",) and done.foreign == ("notes.txt",)
    assert (target / "notes.txt").read_text() == "mine"
    assert (target / "data").read_text() == "2" and not (target / "old").exists()
    assert json.loads((target / MANIFEST_FILE).read_text())["files"] == ["data", "sub/deep"]


def test_an_output_whose_name_a_users_file_takes_stops_before_any_change(tmp_path):
    target = tmp_path / "fig"
    _made(target, data="the user's")
    new = _made(tmp_path / "a", data="1", other="2")
    with pytest.raises(EpioptError, match="data is in the way: epiopt did not make it"):
        install(tmp_path / "a", target, new)
    assert sorted(p.name for p in target.iterdir()) == ["data"]
    assert (target / "data").read_text() == "the user's"
    assert (tmp_path / "a" / "other").read_text() == "2", "the new output is kept"
    # Files an older epiopt listed in its cache record count as its own.
    done = install(tmp_path / "a", target, new, previous=["data"])
    assert done.written == ("data", "other") and done.foreign == ()


def test_unchanged_bytes_are_not_rewritten_and_keep_their_time(tmp_path):
    target = tmp_path / "fig"
    install(tmp_path / "a", target, _made(tmp_path / "a", data="same", pic="v1"))
    past = time.time() - 1000
    for name in ("data", "pic", MANIFEST_FILE):
        os.utime(target / name, (past, past))
    done = install(tmp_path / "b", target, _made(tmp_path / "b", data="same", pic="v2"))
    assert done.unchanged == ("data",) and done.written == ("pic",)
    assert (target / "data").stat().st_mtime == past
    assert (target / MANIFEST_FILE).stat().st_mtime == past  # same list of files
    assert (target / "pic").stat().st_mtime > past
    path = tmp_path / "f.json"
    assert write_if_changed(path, b"{}") and not write_if_changed(path, b"{}")


def test_install_into_something_that_is_not_a_folder_is_refused(tmp_path):
    (tmp_path / "fig").write_text("a file")
    with pytest.raises(EpioptError, match="is not a folder"):
        install(tmp_path / "a", tmp_path / "fig", _made(tmp_path / "a", data="1"))
