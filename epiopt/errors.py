"""Exceptions raised by epiopt.

Every error that a user's input can cause is an :class:`EpioptError`, which is a
:class:`ValueError`, so ``except ValueError`` keeps working for callers that do not
know this package.
"""

from __future__ import annotations

import math
from typing import Any

__all__ = [
    "ContourError",
    "DegenerateGeometryError",
    "EpioptError",
    "EstimationError",
    "ScenarioError",
    "SceneError",
    "finite_real",
]


class EpioptError(ValueError):
    """Base class of every input error raised by epiopt."""


class DegenerateGeometryError(EpioptError):
    """The two camera poses do not define an epipolar geometry.

    Raised for coincident camera centres (no baseline) and, where a quantity is
    undefined, for aligned cameras (each centre on the other's optical axis).
    """


class SceneError(EpioptError):
    """A scene or scene file is malformed (missing key, wrong type, bad value)."""


class ContourError(EpioptError):
    """A contour cannot be extracted, fitted or used (empty, too small, cut, ...)."""


class EstimationError(EpioptError):
    """An estimation problem is ill-posed as requested (under-determined, ...)."""


class ScenarioError(EpioptError):
    """A servoing scenario or its parameters are malformed."""


def finite_real(value: Any, name: str, *, error: type[EpioptError] = EpioptError,
                unit: str = "") -> float:
    """``value`` as a finite ``float``, or ``error`` naming it.

    Parameters
    ----------
    value : Any
        Anything ``float()`` accepts (numbers, numeric strings, 0-d arrays).
    name : str
        The quantity's name in the message (``"PlanarPose.x"``).
    error : type of EpioptError
        Raised when ``value`` is not a real number or not finite.
    unit : str
        Appended to ``name`` in the message (``" (1/pixel)"``).

    Returns
    -------
    float
    """
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise error(f"{name} must be a real number{unit}, got {value!r}") from exc
    if not math.isfinite(v):
        raise error(f"{name} must be finite{unit}, got {v}")
    return v
