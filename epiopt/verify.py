"""Regenerated numbers against committed ones: what moved in a figure's ``data.json``.

``epiopt reproduce --verify`` regenerates figures and compares every number of each
``data.json`` with the committed one (``figures/<key>/data.json``), key by key and
element by element: a number moved when ``|new - old| > rtol * max(|new|, |old|) +
atol`` (:data:`RTOL`, :data:`ATOL`); NaN equals NaN and an infinity equals itself; a
changed string, flag, length or set of keys moved too. Wall-clock measurements change
from run to run and are not compared: the keys of :data:`TIMING_KEYS` (and everything
under them), the one list of them.
"""

from __future__ import annotations

import fnmatch
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = [
    "ATOL",
    "RTOL",
    "TIMING_KEYS",
    "Moved",
    "compare_data",
    "compare_figures",
    "is_timing_key",
    "moved_table",
]

#: Default relative tolerance of a number.
RTOL = 1e-6
#: Default absolute tolerance (numbers that are zero up to rounding).
ATOL = 1e-12
#: Keys of wall-clock measurements (``fnmatch`` patterns, case-insensitive), skipped with
#: everything under them. Simulated times (``time_to_converge_s``, ``phase_switch_s``,
#: ``stop_time_s``, ``duration_s``) are results, compared like any number.
TIMING_KEYS = (
    "*wall*", "*_ms", "time_s", "*median_time_s", "nlp_time_s", "cold_time_s", "warm_time_s",
    "measure_time_s", "setup_s", "timing", "timings", "timings_s", "costs", "total_cpu",
    "machine", "load_average*",
    # the grid-vs-NLP comparison at equal wall time
    "*at_equal_time*", "*at_nlp_time*", "*time_to_nlp*", "time_ratio*", "*error_time_slope",
)


def is_timing_key(key: str) -> bool:
    """Whether ``key`` names a wall-clock measurement (:data:`TIMING_KEYS`)."""
    key = str(key).lower()
    return any(fnmatch.fnmatchcase(key, pattern) for pattern in TIMING_KEYS)


@dataclass(frozen=True)
class Moved:
    """One value that differs between the committed and the regenerated numbers.

    Attributes
    ----------
    path : str
        Where in ``data.json`` (``runs[2].position_error_m``).
    committed, regenerated : Any
        The two values (a short description for a container).
    change : float or None
        Relative change of a number, ``|new - old| / max(|new|, |old|)``; None otherwise.
    """

    path: str
    committed: Any
    regenerated: Any
    change: float | None = None


def _short(x: Any) -> Any:
    if isinstance(x, dict):
        return f"{{{len(x)} keys}}"
    if isinstance(x, list):
        return f"[{len(x)} values]"
    return x


def _number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _same_number(a: float, b: float, rtol: float, atol: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    if math.isinf(a) or math.isinf(b):
        return a == b
    return abs(a - b) <= rtol * max(abs(a), abs(b)) + atol


def compare_data(committed: Any, regenerated: Any, *, rtol: float = RTOL,
                 atol: float = ATOL, path: str = "") -> list[Moved]:
    """Every value of ``regenerated`` that moved from ``committed`` (JSON-like trees).

    Parameters
    ----------
    committed, regenerated : Any
        Decoded ``data.json`` contents.
    rtol, atol : float
        Tolerances of a number (see the module docstring).
    path : str
        Prefix of the reported paths.

    Returns
    -------
    list of Moved
        Empty when everything but the timing keys agrees.
    """
    a, b = committed, regenerated
    if _number(a) and _number(b):
        if _same_number(float(a), float(b), rtol, atol):
            return []
        scale = max(abs(float(a)), abs(float(b)))
        change = abs(float(a) - float(b)) / scale if math.isfinite(scale) and scale else None
        return [Moved(path, a, b, change)]
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for key in list(a) + [k for k in b if k not in a]:
            if is_timing_key(key):
                continue
            sub = f"{path}.{key}" if path else str(key)
            if key not in a or key not in b:
                out.append(Moved(sub, _short(a.get(key, "(absent)")),
                                 _short(b.get(key, "(absent)"))))
                continue
            out += compare_data(a[key], b[key], rtol=rtol, atol=atol, path=sub)
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [Moved(path, _short(a), _short(b))]
        out = []
        for i, (x, y) in enumerate(zip(a, b)):
            out += compare_data(x, y, rtol=rtol, atol=atol, path=f"{path}[{i}]")
        return out
    return [] if a == b and type(a) is type(b) else [Moved(path, _short(a), _short(b))]


def compare_figures(
    out: str | os.PathLike, against: str | os.PathLike, keys, *, rtol: float = RTOL,
    atol: float = ATOL,
) -> dict[str, list[Moved] | None]:
    """For each figure key, what moved from ``against/<key>/data.json`` to ``out/<key>/``.

    Returns
    -------
    dict
        ``key -> list of Moved``; None for a figure without a committed ``data.json``
        (a new figure: nothing to compare with).
    """
    result: dict[str, list[Moved] | None] = {}
    for key in keys:
        old, new = Path(against) / key / "data.json", Path(out) / key / "data.json"
        if not old.is_file():
            result[key] = None
            continue
        committed = json.loads(old.read_text(encoding="utf-8"))
        if not new.is_file():
            result[key] = [Moved("data.json", "present", "(absent)")]
            continue
        result[key] = compare_data(committed, json.loads(new.read_text(encoding="utf-8")),
                                   rtol=rtol, atol=atol)
    return result


def _cell(x: Any) -> str:
    if isinstance(x, float):
        return f"{x:.9g}"
    text = json.dumps(x) if not isinstance(x, str) else x
    return text if len(text) <= 30 else text[:27] + "..."


def moved_table(result: dict[str, list[Moved] | None], *, limit: int = 20) -> str:
    """A plain-text table of what moved, figure by figure (at most ``limit`` rows each)."""
    rows = [("figure", "value", "committed", "regenerated", "change")]
    notes = []
    for key, moved in result.items():
        if moved is None:
            notes.append(f"{key}: no committed data.json (not compared)")
            continue
        for m in moved[:limit]:
            change = "" if m.change is None else f"{m.change:.2e}"
            rows.append((key, m.path, _cell(m.committed), _cell(m.regenerated), change))
        if len(moved) > limit:
            rows.append((key, f"... {len(moved) - limit} more", "", "", ""))
    widths = [max(len(r[i]) for r in rows) for i in range(5)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]
    lines.insert(1, "-" * (sum(widths) + 8))
    return "\n".join(lines + notes)
