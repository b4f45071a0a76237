"""JSON-ready copies of epiopt's records: one conversion for every ``to_dict`` and writer.

Every record of the package (estimates, servo runs, stability maps, the CLI's ``--json``)
and every figure's ``data.json`` goes through :func:`to_jsonable`. Its rule for floats
that are not finite is the one choice a caller makes:

``strict=True`` (records, the CLI)
    NaN and +-inf become ``None`` (JSON ``null``): the text is valid JSON for every
    reader (``json.dumps(..., allow_nan=False)`` accepts it). A record that needs to
    tell an infinite value from a missing one says so in another field (for example an
    epipole at infinity has ``e_a = None`` and ``rho_a = 0``).
``strict=False`` (figure ``data.json``)
    Floats are kept as they are: Python's :mod:`json` writes ``NaN`` / ``Infinity`` and
    reads them back, so a figure script's checks see the numbers it computed.
"""

from __future__ import annotations

import dataclasses
import math
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["json_float", "to_jsonable"]


def json_float(x: Any, *, strict: bool = True) -> float | None:
    """``x`` as a plain float; ``None`` for ``None`` and, when ``strict``, for NaN and +-inf."""
    if x is None:
        return None
    x = float(x)
    if strict and not math.isfinite(x):
        return None
    return x


def to_jsonable(obj: Any, *, strict: bool = True) -> Any:
    """A copy of ``obj`` made of dicts, lists, str, int, float, bool and None.

    numpy arrays and scalars become lists and Python numbers, tuples become lists, dict
    keys become strings, paths strings, enums their value, complex numbers ``[re, im]``;
    objects with a ``to_dict()`` method and dataclasses are converted through it (or
    through their fields). Non-finite floats follow ``strict`` (module docstring).

    Raises
    ------
    TypeError
        for an object that has no JSON form (naming its type).
    """
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v, strict=strict) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v, strict=strict) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist(), strict=strict)
    if obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return json_float(obj, strict=strict)
    if isinstance(obj, (complex, np.complexfloating)):
        return [json_float(obj.real, strict=strict), json_float(obj.imag, strict=strict)]
    if isinstance(obj, Enum):
        return to_jsonable(obj.value, strict=strict)
    if isinstance(obj, Path):
        return str(obj)
    if callable(getattr(obj, "to_dict", None)):
        return to_jsonable(obj.to_dict(), strict=strict)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return to_jsonable({f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)},
                           strict=strict)
    raise TypeError(f"cannot write {type(obj).__name__} to JSON: {obj!r}")
