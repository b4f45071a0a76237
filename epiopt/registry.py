"""The figure registry of ``epiopt reproduce``: which scripts draw which figures.

The figure scripts live in the ``experiments/`` folder of a source checkout (next
to the imported package; for a package installed into site-packages, the clone at or
above the current folder; or any folder given as ``experiments``); nothing in
``epiopt`` imports them. Each script declares its own registry entry, a
module-level literal right after its imports::

    FIGURE = {
        "key": "fig16",                 # output folder OUT/<key>, also a selectable name
        "paper": True,                  # the paper's figures (else: new ones)
        "order": 16,                    # listing position among paper / new figures
        "figures": [["fig16", "one-line description"], ["fig17", "..."]],
        "data": [["EPIOPT_MIDDLEBURY", "shared/data/..."]],   # optional
    }

The registry is read without importing any script (:func:`ast.literal_eval` of that
assignment), so listing is fast and a script with a broken import is still listed.
Every ``*.py`` of the folder that does not start with ``_`` and declares ``FIGURE``
is a figure script; one without a declaration is not; a malformed declaration is an
:class:`~epiopt.errors.EpioptError` naming the file. One script may draw several
paper figures (``fig16_circular_experiment.py`` draws Figs. 16 and 17), and
selecting any of its names runs it once.

:data:`REGISTRY` is the registry of the checkout next to the package (read from the
scripts at each use); :func:`registry_for` adds, and lets win, the declarations of
another experiments folder (``epiopt reproduce --experiments DIR``).
"""

from __future__ import annotations

import ast
import os
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from .errors import EpioptError

__all__ = [
    "DECLARATION",
    "REGISTRY",  # noqa: F822 (module __getattr__: read at each use)
    "FigureScript",
    "default_experiments_dir",
    "discover",
    "figure_names",
    "find_experiments_dir",
    "list_lines",
    "read_declaration",
    "registry_for",
    "select",
]

#: The module-level name of a figure script's registry entry.
DECLARATION = "FIGURE"


@dataclass(frozen=True)
class FigureScript:
    """One figure script and the figures it draws.

    Parameters
    ----------
    key : str
        Name of the output folder ``OUT/<key>`` (and a selectable alias).
    script : str
        File name of the script in the experiments folder.
    figures : tuple of (name, description)
        The names a user selects it by, each with a one-line description: paper
        figure numbers (``"fig16"``) for paper figures, a short word for new ones.
    paper : bool
        Whether the figures are the paper's (else: new figures of this project).
    data : tuple of (str or None, str)
        Data folders the script reads, as ``(environment variable, default)``: the
        folder named by the variable when it is set, else the default path relative
        to the folder that holds the source checkout. Their files are part of the
        cache key.
    order : int
        Position in the listing among the paper's (or the new) figures; ties are
        listed by key.
    """

    key: str
    script: str
    figures: tuple[tuple[str, str], ...]
    paper: bool
    data: tuple[tuple[str | None, str], ...] = ()
    order: int = 0

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.figures)


_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
_FIELDS = {"key", "paper", "order", "figures", "data"}


def _declaration_node(tree: ast.Module) -> ast.expr | None:
    """The value of the module-level ``FIGURE = ...`` (None without one)."""
    found = []
    for node in tree.body:
        if isinstance(node, ast.Assign):
            targets = node.targets
        elif isinstance(node, ast.AnnAssign) and node.value is not None:
            targets = [node.target]
        else:
            continue
        if any(isinstance(t, ast.Name) and t.id == DECLARATION for t in targets):
            if len(targets) != 1:
                raise ValueError(f"{DECLARATION} must be assigned on its own")
            found.append(node.value)
    if len(found) > 1:
        raise ValueError(f"{DECLARATION} is assigned {len(found)} times")
    return found[0] if found else None


def _pairs(value, what: str, first_none: bool = False) -> tuple[tuple, ...]:
    if not isinstance(value, (list, tuple)):
        raise ValueError(f"{what!r} must be a list of pairs")
    out = []
    for pair in value:
        ok = isinstance(pair, (list, tuple)) and len(pair) == 2 and isinstance(pair[1], str)
        ok = ok and (isinstance(pair[0], str) or (first_none and pair[0] is None))
        if not ok:
            raise ValueError(f"{what!r} must hold [text, text] pairs, got {pair!r}")
        out.append((pair[0], pair[1]))
    return tuple(out)


def _entry(script: str, value) -> FigureScript:
    """A checked :class:`FigureScript` from the literal value of a declaration."""
    if not isinstance(value, dict):
        raise ValueError(f"{DECLARATION} must be a dict, got {type(value).__name__}")
    unknown = sorted(map(str, set(value) - _FIELDS))
    if unknown:
        raise ValueError(f"unknown field(s) {unknown}; the fields are {sorted(_FIELDS)}")
    absent = sorted(_FIELDS - {"data"} - set(value))
    if absent:
        raise ValueError(f"missing field(s) {absent}")
    key, paper, order = value["key"], value["paper"], value["order"]
    if not (isinstance(key, str) and _NAME.fullmatch(key)):
        raise ValueError(f"'key' must be a folder name (letters, digits, _ . -), got {key!r}")
    if not isinstance(paper, bool):
        raise ValueError(f"'paper' must be True or False, got {paper!r}")
    if isinstance(order, bool) or not isinstance(order, int):
        raise ValueError(f"'order' must be a whole number, got {order!r}")
    figures = _pairs(value["figures"], "figures")
    if not figures:
        raise ValueError("'figures' is empty")
    for name, description in figures:
        if not _NAME.fullmatch(name) or not description.strip():
            raise ValueError(f"bad figure {[name, description]!r}: a name (letters, digits, "
                             "_ . -) and a description")
    data = _pairs(value.get("data", []), "data", first_none=True)
    return FigureScript(key, script, figures, paper, data, order)


def read_declaration(path: str | os.PathLike) -> FigureScript | None:
    """The registry entry a script declares (``FIGURE = {...}``), without importing it.

    Returns
    -------
    FigureScript or None
        None when the script declares no entry (it is then not a figure script).

    Raises
    ------
    EpioptError
        naming the file, when it cannot be read or parsed, or the declaration is not
        a literal of the documented form.
    """
    path = Path(path)
    try:
        node = _declaration_node(ast.parse(path.read_bytes(), filename=str(path)))
        if node is None:
            return None
        return _entry(path.name, ast.literal_eval(node))
    except (OSError, SyntaxError, ValueError, TypeError) as exc:
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
        raise EpioptError(f"{path}: bad {DECLARATION} declaration: {why}") from exc


def _sorted(entries: Iterable[FigureScript]) -> tuple[FigureScript, ...]:
    """Paper figures first, then new ones, each by ``order`` (then key)."""
    return tuple(sorted(entries, key=lambda fs: (not fs.paper, fs.order, fs.key)))


def _check_unique(entries: Sequence[FigureScript], where: Path) -> None:
    owner: dict[str, str] = {}
    for fs in entries:
        for name in dict.fromkeys((fs.key, *fs.names)):
            if owner.setdefault(name, fs.script) != fs.script:
                raise EpioptError(f"{where}: figure name {name!r} is declared by both "
                                  f"{owner[name]} and {fs.script}")


def discover(folder: str | os.PathLike) -> tuple[FigureScript, ...]:
    """The figure scripts of an experiments folder, in listing order.

    Every ``*.py`` not starting with ``_`` that declares ``FIGURE`` (see
    :func:`read_declaration`); a folder that does not exist has none.

    Raises
    ------
    EpioptError
        for a malformed declaration (naming the file) or a name declared twice.
    """
    folder = Path(folder)
    if not folder.is_dir():
        return ()
    entries = [read_declaration(p) for p in sorted(folder.glob("*.py"))
               if not p.name.startswith("_")]
    entries = _sorted(fs for fs in entries if fs is not None)
    _check_unique(entries, folder)
    return entries


def registry_for(experiments_dir: str | os.PathLike | None = None) -> tuple[FigureScript, ...]:
    """The registry for running the scripts of ``experiments_dir``.

    The figures of the checkout next to the package (:data:`REGISTRY`) together
    with those declared in ``experiments_dir``; where both name the same script, key
    or figure, the folder's declaration wins. A figure of the checkout whose script
    the folder lacks stays listed (and is reported as missing when run).
    """
    default = discover(default_experiments_dir())
    if experiments_dir is None:
        return default
    own = discover(experiments_dir)
    taken = {fs.script for fs in own} | {n for fs in own for n in (fs.key, *fs.names)}
    kept = [fs for fs in default
            if not taken & {fs.script, fs.key, *fs.names}]
    return _sorted([*kept, *own])


def __getattr__(name: str):
    if name == "REGISTRY":  # read from the scripts at each use: never stale
        return discover(default_experiments_dir())
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def figure_names(registry: Sequence[FigureScript] | None = None) -> list[str]:
    """Every selectable figure name, in listing order (paper figures, then new ones)."""
    registry = registry_for() if registry is None else registry
    paper = [n for fs in registry if fs.paper for n in fs.names]
    new = [n for fs in registry if not fs.paper for n in fs.names]
    return paper + new


def select(
    names: Iterable[str] | None, registry: Sequence[FigureScript] | None = None
) -> list[FigureScript]:
    """The scripts that draw the named figures, each once, in registry order.

    ``None`` or an empty list selects every script. A script's ``key`` is accepted
    as an alias of its figures (``fig18`` runs the script of Figs. 19-22).
    ``registry`` defaults to :data:`REGISTRY`.

    Raises
    ------
    EpioptError
        for an unknown name, listing the valid ones.
    """
    registry = registry_for() if registry is None else registry
    names = list(names or [])
    if not names:
        return list(registry)
    lookup: dict[str, FigureScript] = {}
    for fs in registry:
        lookup.setdefault(fs.key, fs)
        for n in fs.names:
            lookup[n] = fs
    unknown = [n for n in names if n not in lookup]
    if unknown:
        plural = "s" if len(unknown) > 1 else ""
        raise EpioptError(
            f"unknown figure name{plural} {', '.join(map(repr, unknown))}; valid names: "
            + ", ".join(figure_names(registry))
        )
    chosen = {lookup[n].key for n in names}
    return [fs for fs in registry if fs.key in chosen]


def _is_checkout(folder: Path) -> bool:
    """Whether ``folder`` is a source checkout of epiopt (its figure scripts inside)."""
    try:
        project = (folder / "pyproject.toml").read_text(encoding="utf-8")
    except OSError:
        return False
    return (folder / "experiments" / "_common.py").is_file() and 'name = "epiopt"' in project


def default_experiments_dir() -> Path:
    """``experiments/`` of the source checkout that holds the figure scripts.

    The checkout that holds the imported package (an editable install or a source
    tree); else, for a package installed into site-packages (which ships no figure
    scripts), the checkout at or above the current folder (a clone the user works
    in). When neither exists, the folder next to the package (which does not exist).
    """
    import epiopt

    beside = Path(epiopt.__file__).resolve().parents[1] / "experiments"
    if beside.is_dir():
        return beside
    here = Path.cwd().resolve()
    for folder in (here, *here.parents):
        if _is_checkout(folder):
            return folder / "experiments"
    return beside


def find_experiments_dir(path: str | os.PathLike | None = None) -> Path:
    """The folder of the figure scripts: ``path``, or :func:`default_experiments_dir`.

    Raises
    ------
    EpioptError
        when the folder does not exist (for example with a non-editable install
        used outside a clone of the repository: the wheel ships no figure scripts).
    """
    folder = Path(path) if path is not None else default_experiments_dir()
    if not folder.is_dir():
        how = "" if path is not None else (
            " (the figure scripts are not installed with the package: run epiopt from a "
            "clone of the repository, where its experiments/ folder is found from the "
            "current folder, or pass --experiments DIR)"
        )
        raise EpioptError(f"experiments folder not found: {folder}{how}")
    return folder.resolve()


def list_lines(
    experiments_dir: Path | None, registry: Sequence[FigureScript] | None = None
) -> list[str]:
    """The lines of ``epiopt reproduce --list``: one per figure name.

    Paper figures come first (by figure number), then a header and the new
    figures. A figure whose script is missing from ``experiments_dir`` (or every
    figure, when it is ``None``) is marked ``(not yet available)``. ``registry``
    defaults to :func:`registry_for` of ``experiments_dir``.
    """
    registry = registry_for(experiments_dir) if registry is None else registry
    width = max((len(n) for n in figure_names(registry)), default=0)
    lines: list[str] = []
    for paper in (True, False):
        if not paper:
            lines.append("new figures:")
        for fs in registry:
            if fs.paper != paper:
                continue
            available = experiments_dir is not None and (experiments_dir / fs.script).is_file()
            mark = "" if available else " (not yet available)"
            for name, description in fs.figures:
                lines.append(f"{name:<{width}}  {description}  [{fs.script}]{mark}")
    return lines
