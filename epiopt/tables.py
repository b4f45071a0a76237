r"""Typed tables: the one validator of scene files, scenario files and parameter records.

Scene files (:mod:`epiopt.scene`), scenario files (:mod:`epiopt.scenario`) and the
parameter records behind them (:class:`~epiopt.control.ControlParams`,
:class:`~epiopt.scenario.ServoParams`) are all checked here, so that a rule is written
once and every error has the same shape:

* a value: ``"<file> [<table>] <key> <reason>"``, e.g.
  ``"case.toml [servo] duration_s must be positive, got -5.0"`` (a record built in
  Python gives ``"duration_s must be positive, got -5.0"``);
* a table: ``"<file> [<table>]: unknown key 'lamda_a' (did you mean 'lambda_a'?)"``
  (or ``"...; allowed: ..."`` when no key is close) and
  ``"<file> [<table>]: missing key 'initial'"``.

The error class is the caller's (:class:`~epiopt.errors.SceneError` for scenes,
:class:`~epiopt.errors.ScenarioError` for scenarios); both are
:class:`~epiopt.errors.EpioptError`.

Readers
-------
A *reader* is a callable ``value -> value`` that checks and normalises one value
(:func:`real`, :func:`integer`, :func:`boolean`, :func:`choice`, :func:`string`,
:func:`mapping`, :func:`vector3`, :func:`grey`, :func:`pose`, :func:`instance`,
:func:`optional`, :func:`word_or`) and raises :class:`Invalid` with a reason that does
not name the place; :class:`Table` (a TOML table) and :func:`check_fields` (a dataclass)
add the place and raise the caller's error class. Readers are idempotent: reading a
value they returned gives it back unchanged.

Parameter records
-----------------
:func:`param` declares a dataclass field that is also a file key: its default, its
one-line meaning (``metadata["doc"]``), its reader (``metadata["check"]``, run by
:func:`check_fields` in ``__post_init__``), optionally another reader for the file's
spelling of the value (``metadata["read"]``: ``radius = "unknown"``) and the key's
name when it differs from the field's (``metadata["key"]``: ``lambda`` for
``lambda_``). :func:`key_of` and :func:`default_of` read them back.

Files
-----
:class:`TomlFiles` loads a TOML file given by path, or one shipped with the package by
name (``epiopt/data/scenes``, ``epiopt/data/scenarios``).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import numbers
import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .errors import EpioptError
from .geometry import PlanarPose

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10 only
    import tomli as tomllib

__all__ = [
    "Invalid",
    "Reader",
    "Table",
    "TomlFile",
    "TomlFiles",
    "boolean",
    "check_fields",
    "check_value",
    "choice",
    "default_of",
    "did_you_mean",
    "grey",
    "instance",
    "integer",
    "key_of",
    "mapping",
    "optional",
    "param",
    "pose",
    "real",
    "string",
    "vector3",
    "word_or",
]

#: A reader: checks one value and returns it normalised, or raises :class:`Invalid`.
Reader = Callable[[Any], Any]


class Invalid(Exception):
    """A value a reader refused.

    Parameters
    ----------
    reason : str
        What was expected and what was found, without the place
        (``"must be positive, got -5.0"``).
    subkey : str
        A part of the value the reason is about, appended to the key (``"[1]"``).
    """

    def __init__(self, reason: str, subkey: str = "") -> None:
        super().__init__(reason)
        self.reason = reason
        self.subkey = subkey


def did_you_mean(word: Any, options: Iterable[str]) -> str:
    """``" (did you mean 'x'?)"`` for the closest of ``options`` (difflib), or ``""``."""
    close = difflib.get_close_matches(str(word), sorted(options), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def check_value(name: str, value: Any, reader: Reader, error: type[EpioptError]) -> Any:
    """``reader(value)``, or ``error("<name> <reason>")``.

    Parameters
    ----------
    name : str
        The value's name in the message (``"sphere radius"``, ``"lambda_t"``).
    value : Any
    reader : Reader
    error : type of EpioptError
        The class of the error raised.
    """
    try:
        return reader(value)
    except Invalid as exc:
        raise error(f"{name}{exc.subkey} {exc.reason}") from None


# --------------------------------------------------------------------------- readers
def _is_real(value: Any) -> bool:
    if isinstance(value, (bool, np.bool_)):
        return False
    if isinstance(value, np.ndarray):
        return value.ndim == 0 and value.dtype.kind in "iuf"
    return isinstance(value, numbers.Real)


def real(*, positive: bool = False, nonneg: bool = False, hint: str = "") -> Reader:
    """A finite real number, as a ``float``.

    Parameters
    ----------
    positive, nonneg : bool
        Require ``> 0`` or ``>= 0``.
    hint : str
        Appended to the reason when the sign is wrong.
    """

    def read(value: Any) -> float:
        if not _is_real(value):
            raise Invalid(f"must be a number, got {value!r}")
        v = float(value)
        if not math.isfinite(v):
            raise Invalid(f"must be finite, got {v}")
        if positive and v <= 0:
            raise Invalid(f"must be positive, got {v}{hint}")
        if nonneg and v < 0:
            raise Invalid(f"must be non-negative, got {v}{hint}")
        return v

    return read


def integer(minimum: int | None = None) -> Reader:
    """An integer (not a bool), at least ``minimum`` if given, as an ``int``."""
    what = ("an integer" if minimum is None else "a positive integer" if minimum == 1
            else f"an integer >= {minimum}")

    def read(value: Any) -> int:
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
            raise Invalid(f"must be {what}, got {value!r}")
        if minimum is not None and value < minimum:
            raise Invalid(f"must be {what}, got {value!r}")
        return int(value)

    return read


def boolean() -> Reader:
    """``true`` or ``false``, as a ``bool``."""

    def read(value: Any) -> bool:
        if not isinstance(value, (bool, np.bool_)):
            raise Invalid(f"must be true or false, got {value!r}")
        return bool(value)

    return read


def string() -> Reader:
    """A string."""

    def read(value: Any) -> str:
        if not isinstance(value, str):
            raise Invalid(f"must be a string, got {value!r}")
        return value

    return read


def choice(options: Iterable[str]) -> Reader:
    """One of the strings ``options``, with a "did you mean" hint for a near miss."""
    options = tuple(options)

    def read(value: Any) -> str:
        if not isinstance(value, str) or value not in options:
            raise Invalid(f"must be one of {options}, got {value!r}"
                          f"{did_you_mean(value, options)}")
        return value

    return read


def mapping(what: str = "a table") -> Reader:
    """A table (``dict``), returned as it is."""

    def read(value: Any) -> dict:
        if not isinstance(value, dict):
            raise Invalid(f"must be {what}, got {value!r}")
        return value

    return read


def instance(cls: type) -> Reader:
    """An instance of ``cls`` (a record built elsewhere)."""

    def read(value: Any) -> Any:
        if not isinstance(value, cls):
            raise Invalid(f"must be {'an' if cls.__name__[0] in 'AEIOU' else 'a'} "
                          f"{cls.__name__}, got {value!r}")
        return value

    return read


def optional(reader: Reader) -> Reader:
    """``None``, or what ``reader`` accepts."""

    def read(value: Any) -> Any:
        return None if value is None else reader(value)

    return read


def word_or(word: str, means: Any, reader: Reader, what: str) -> Reader:
    """The string ``word`` (read as ``means``) or what ``reader`` accepts.

    ``word_or("unknown", None, real(positive=True), "metres")`` reads a radius that is
    either ``"unknown"`` (``None``) or a positive number of metres.
    """

    def read(value: Any) -> Any:
        if isinstance(value, str):
            if value == word:
                return means
            raise Invalid(f'must be "{word}" or {what}, got {value!r}')
        return means if value is means else reader(value)

    return read


def _components(read: Reader, values: Iterable[Any]) -> list:
    """``read`` applied to each of ``values``; a refusal names the component (``"[i]"``)."""
    out = []
    for i, v in enumerate(values):
        try:
            out.append(read(v))
        except Invalid as exc:
            raise Invalid(exc.reason, f"[{i}]") from None
    return out


def vector3() -> Reader:
    """A list of 3 finite numbers, as a float array of shape ``(3,)``."""
    component = real()

    def read(value: Any) -> np.ndarray:
        if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)):
            raise Invalid(f"must be a list of 3 numbers, got {value!r}")
        if len(value) != 3:
            raise Invalid(f"must have 3 components, got {len(value)}: {list(value)!r}")
        return np.array(_components(component, value))

    return read


def grey() -> Reader:
    """A grey level in ``[0, 1]``, as a ``float``."""
    number = real()

    def read(value: Any) -> float:
        v = number(value)
        if not 0.0 <= v <= 1.0:
            raise Invalid(f"must be a grey level in [0, 1], got {v}")
        return v

    return read


def pose() -> Reader:
    """A planar pose ``[x m, y m, alpha deg]``, as a :class:`~epiopt.geometry.PlanarPose`."""
    number = real()

    def read(value: Any) -> PlanarPose:
        if isinstance(value, PlanarPose):
            return value
        if not isinstance(value, (list, tuple)) or len(value) != 3:
            raise Invalid(f"must be [x m, y m, alpha deg], got {value!r}")
        return PlanarPose.from_degrees(*_components(number, value))

    return read


# --------------------------------------------------------------------------- tables
class Table:
    """One table of a TOML file, with its place in messages and the caller's error class.

    Parameters
    ----------
    data : Any
        The parsed table (must be a ``dict``).
    where : str
        Its place, e.g. ``"case.toml [servo]"`` (the file name alone for the top level).
    error : type of EpioptError
        Raised for every problem.

    Raises
    ------
    EpioptError
        (``error``) when ``data`` is not a table.
    """

    def __init__(self, data: Any, where: str, error: type[EpioptError]) -> None:
        if not isinstance(data, dict):
            raise error(f"{where} must be a table, got {type(data).__name__}")
        self.data = data
        self.where = where
        self.error = error

    def __contains__(self, key: str) -> bool:
        return key in self.data

    def table(self, key: str) -> Table:
        """The sub-table ``[key]``."""
        return Table(self.data[key], f"{self.where} [{key}]", self.error)

    def check_keys(self, required: Iterable[str] = (), optional: Iterable[str] = ()) -> None:
        """Refuse unknown keys and missing required ones.

        An unknown key's message gives the closest allowed key ("did you mean"), or the
        list of allowed keys when none is close.
        """
        required = tuple(required)
        allowed = set(required) | set(optional)
        for key in self.data:
            if key not in allowed:
                hint = did_you_mean(key, allowed) or f"; allowed: {', '.join(sorted(allowed))}"
                raise self.error(f"{self.where}: unknown key {key!r}{hint}")
        for key in required:
            if key not in self.data:
                raise self.error(f"{self.where}: missing key {key!r}")

    def read(self, key: str, reader: Reader) -> Any:
        """``reader(table[key])``; the message names the place and the key."""
        return check_value(f"{self.where} {key}", self.data[key], reader, self.error)

    def get(self, key: str, reader: Reader, default: Any = None) -> Any:
        """:meth:`read` when the key is present, else ``default`` (not read)."""
        return self.read(key, reader) if key in self.data else default

    def build(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        """``fn(*args, **kwargs)``; an :class:`EpioptError` is re-raised as this table's."""
        try:
            return fn(*args, **kwargs)
        except EpioptError as exc:
            raise self.error(f"{self.where}: {exc}") from None


# --------------------------------------------------------------------------- records
def param(default: Any = dataclasses.MISSING, *, doc: str, check: Reader | None = None,
          read: Reader | None = None, key: str | None = None,
          default_factory: Any = dataclasses.MISSING) -> Any:
    """A dataclass field that is also a file key.

    Parameters
    ----------
    default, default_factory
        As for :func:`dataclasses.field` (neither: a required key).
    doc : str
        One-line meaning, with units.
    check : Reader, optional
        Run on the attribute by :func:`check_fields` (the record's ``__post_init__``).
    read : Reader, optional
        Reads the file's value when it is spelled differently (default: ``check``).
    key : str, optional
        The key in the file when it is not the field's name.
    """
    meta = {"doc": doc, "check": check, "read": read if read is not None else check,
            "key": key}
    return dataclasses.field(default=default, default_factory=default_factory, metadata=meta)


def key_of(f: dataclasses.Field) -> str:
    """The file key of a :func:`param` field."""
    return f.metadata.get("key") or f.name


def default_of(f: dataclasses.Field) -> Any:
    """The default of a field (a fresh one from its factory), ``...`` when required."""
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return ...


def check_fields(obj: Any, error: type[EpioptError]) -> None:
    """Check and normalise, in place, every field of ``obj`` declared with a ``check``.

    For a (frozen) dataclass's ``__post_init__``; the message names the field.
    """
    for f in dataclasses.fields(obj):
        reader = f.metadata.get("check")
        if reader is not None:
            value = check_value(f.name, getattr(obj, f.name), reader, error)
            object.__setattr__(obj, f.name, value)


# --------------------------------------------------------------------------- files
@dataclass(frozen=True)
class TomlFile:
    """A parsed TOML file.

    Attributes
    ----------
    data : dict
    source : str
        Its name in messages (the file name, no directory).
    base_dir : Path or None
        Its directory (relative references are read from there); ``None`` for a shipped
        file.
    """

    data: dict
    source: str
    base_dir: Path | None


@dataclass(frozen=True)
class TomlFiles:
    """TOML files of one kind, given by path or shipped with epiopt and given by name.

    Attributes
    ----------
    what : str
        The kind, in messages (``"scene"``).
    folder : tuple of str
        The folder of the shipped files inside the package (``("data", "scenes")``).
    error : type of EpioptError
        Raised for a missing or unreadable file and invalid TOML.
    shipped_source : str
        The name of a shipped file in messages, ``{name}`` replaced.
    """

    what: str
    folder: tuple[str, ...]
    error: type[EpioptError]
    shipped_source: str = "{name}.toml"

    def _root(self):
        return resources.files("epiopt").joinpath(*self.folder)

    def names(self) -> list[str]:
        """Names of the shipped files, sorted (without ``.toml``)."""
        root = self._root()
        if not root.is_dir():
            return []
        return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))

    def load(self, path: str | Path) -> TomlFile:
        """Read and parse a file, or the shipped file of that name.

        Raises
        ------
        EpioptError
            (:attr:`error`) for a missing or unreadable file or invalid TOML.
        """
        p = Path(path)
        if not p.exists() and p.suffix == "" and str(path) in self.names():
            text = self._root().joinpath(f"{path}.toml").read_text("utf-8")
            source, base_dir = self.shipped_source.format(name=path), None
        else:
            if p.is_dir():
                raise self.error(f"{self.what} file {str(path)!r} is a folder, not a "
                                 f"{self.what} file")
            if not p.is_file():
                raise self.error(f"{self.what} file {str(path)!r} does not exist "
                                 f"(shipped {self.what}s: {', '.join(self.names())})")
            try:
                text = p.read_text("utf-8")
            except (OSError, UnicodeDecodeError) as exc:
                raise self.error(f"cannot read {self.what} file {str(path)!r}: {exc}") from None
            source, base_dir = p.name, p.parent
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise self.error(f"{source}: invalid TOML: {exc}") from None
        return TomlFile(data, source, base_dir)
