"""The files the commands write, checked before any work is done.

Every output option of ``epiopt render``, ``estimate`` and ``simulate`` (``--out``,
``--plot``, ``--animate``) names one file. :func:`check_output_file` is called once the
inputs are read and before anything is computed, so that a run never ends in a
traceback after minutes of work and never replaces a user's file:

- the name has one of the suffixes the writer supports (a name without one is refused:
  the file written is always the file named);
- it is not an existing folder;
- its folder exists and is writable;
- an existing file is replaced only with ``--overwrite``.

:func:`check_output_folder` does the same for an output folder (``epiopt reproduce
--out``) without creating anything: the folder, or the nearest of its parents that
exists, is a writable folder.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from ..errors import EpioptError

__all__ = ["OVERWRITE_HELP", "add_overwrite_argument", "check_output_file",
           "check_output_folder", "plot_suffixes"]

#: Help line of the ``--overwrite`` option of every command that writes files.
OVERWRITE_HELP = "replace output files that already exist (default: refuse)"


def add_overwrite_argument(parser) -> None:
    """Add the ``--overwrite`` flag (see :data:`OVERWRITE_HELP`) to a parser or group."""
    parser.add_argument("--overwrite", action="store_true", help=OVERWRITE_HELP)


def plot_suffixes() -> tuple[str, ...]:
    """The file suffixes matplotlib can save a figure as (``".png"``, ``".pdf"``, ...)."""
    from matplotlib.backend_bases import FigureCanvasBase

    return tuple(sorted("." + s for s in FigureCanvasBase.get_supported_filetypes()))


def check_output_file(path: str | os.PathLike, option: str, suffixes: Iterable[str], *,
                      overwrite: bool = False) -> Path:
    """The path of an output file, checked before the work that writes it.

    Parameters
    ----------
    path : str or path-like
        The file name given to the option.
    option : str
        The option's name in the messages (``"--plot"``).
    suffixes : iterable of str
        Accepted suffixes, lower case with the dot (``(".png",)``).
    overwrite : bool
        An existing file may be replaced.

    Returns
    -------
    Path
        ``path``, unchanged: the file that will be written.

    Raises
    ------
    EpioptError
        for a name without an accepted suffix, an existing folder, a folder that does
        not exist or cannot be written, or an existing file without ``overwrite``.
    """
    p = Path(path)
    allowed = tuple(s.lower() for s in suffixes)
    if p.is_dir():
        raise EpioptError(f"{option} {str(p)!r} is a folder; give a file name such as "
                          f"{str(p / ('out' + allowed[0]))!r}")
    if p.suffix.lower() not in allowed:
        shown = ", ".join(allowed) if len(allowed) <= 6 else ", ".join(allowed[:6]) + ", ..."
        what = "has no file extension" if not p.suffix else f"has the extension {p.suffix!r}"
        raise EpioptError(f"{option} {str(p)!r} {what}; give a file name ending in {shown}")
    folder = p.parent
    if not folder.exists():
        raise EpioptError(f"{option}: the folder {str(folder)!r} of {str(p)!r} does not exist")
    if not folder.is_dir():
        raise EpioptError(f"{option}: {str(folder)!r} in {str(p)!r} is a file, not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise EpioptError(f"{option}: cannot write to the folder {str(folder)!r} "
                          "(permission denied)")
    if p.exists() or p.is_symlink():
        if not overwrite:
            raise EpioptError(f"{option} {str(p)!r} already exists; give --overwrite to "
                              "replace it, or another file name")
        if not os.access(p, os.W_OK):
            raise EpioptError(f"{option}: cannot replace {str(p)!r} (permission denied)")
    return p


def check_output_folder(path: str | os.PathLike, option: str) -> Path:
    """An output folder, checked without creating it.

    Parameters
    ----------
    path : str or path-like
        The folder given to the option; it may not exist yet.
    option : str
        The option's name in the messages (``"--out"``).

    Returns
    -------
    Path
        ``path``, unchanged.

    Raises
    ------
    EpioptError
        when ``path`` or one of its parents is a file, or when the folder (or the
        nearest existing parent, where it would be made) cannot be written.
    """
    p = Path(path)
    here = p
    while not here.exists() and here != here.parent:
        here = here.parent
    if not here.is_dir():
        what = "it is not a folder" if here == p else f"{str(here)!r} is a file, not a folder"
        raise EpioptError(f"{option}: cannot write to the output folder {str(p)!r}: {what}")
    if not os.access(here, os.W_OK | os.X_OK):
        raise EpioptError(f"{option}: cannot write to the output folder {str(p)!r}: "
                          f"permission denied on {str(here)!r}")
    return p
