"""Camera poses given on the command line (``--pose``, ``--actual``, ``--desired``).

A pose is ``X Y ALPHA_DEG``: the camera centre in metres and the heading in degrees,
world frame (:class:`epiopt.geometry.PlanarPose`). The values are checked where they
are parsed, so that a pose that no scene can be seen from (``1e300 0 180``) is one
clear error naming the option, not numpy overflow warnings and a message about conic
matrices.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from ..errors import EpioptError
from ..geometry import PlanarPose

__all__ = ["MAX_COORDINATE_M", "MAX_HEADING_DEG", "pose_option"]

#: Largest accepted ``|X|`` and ``|Y|``, metres (a thousand kilometres).
MAX_COORDINATE_M = 1e6
#: Largest accepted ``|ALPHA_DEG|``, degrees.
MAX_HEADING_DEG = 1e6


def pose_option(values: Sequence[float], option: str) -> PlanarPose:
    """The pose of an ``X Y ALPHA_DEG`` option, checked.

    Parameters
    ----------
    values : sequence of 3 floats
        ``X`` and ``Y`` in metres, ``ALPHA_DEG`` in degrees, as parsed.
    option : str
        The option's name in the messages (``"--actual"``).

    Returns
    -------
    PlanarPose

    Raises
    ------
    EpioptError
        for a value that is not finite, ``|X|`` or ``|Y|`` above
        :data:`MAX_COORDINATE_M` or ``|ALPHA_DEG|`` above :data:`MAX_HEADING_DEG`.
    """
    x, y, a = (float(v) for v in values)
    for name, v, unit, bound in (("X", x, "m", MAX_COORDINATE_M),
                                 ("Y", y, "m", MAX_COORDINATE_M),
                                 ("ALPHA_DEG", a, "deg", MAX_HEADING_DEG)):
        if not math.isfinite(v):
            raise EpioptError(f"{option}: {name} must be a finite number of {unit}, got {v}")
        if abs(v) > bound:
            raise EpioptError(f"{option}: pose out of range: {name} = {v:g} {unit}; "
                              f"|{name}| must be at most {bound:g} {unit}")
    return PlanarPose.from_degrees(x, y, a)
