"""epiopt: epipole-based visual servoing for mobile robots, reproduced and extended.

The package follows one road (see the README): scene -> images and apparent contours
-> closed B-spline contours -> epipolar tangents -> epipole estimation -> symmetry
measures -> control -> closed-loop simulation -> experiments and figures.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

from .errors import (
    ContourError,
    DegenerateGeometryError,
    EpioptError,
    EstimationError,
    ScenarioError,
    SceneError,
)
from .geometry import Camera, PlanarPose

try:
    __version__ = version("epiopt")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = [
    "Camera",
    "ContourError",
    "DegenerateGeometryError",
    "EpioptError",
    "EstimationError",
    "PlanarPose",
    "ScenarioError",
    "SceneError",
    "__version__",
]
