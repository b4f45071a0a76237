"""Exceptions raised by epiopt.

Every error that a user's input can cause is an :class:`EpioptError`, which is a
:class:`ValueError`, so ``except ValueError`` keeps working for callers that do not
know this package.
"""

from __future__ import annotations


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
