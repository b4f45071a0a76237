r"""Oriented epipoles, the relative rotation, and the cheirality of the frontier points.

An epipole found from tangent lines is a homogeneous point: the tangents do not tell
whether the other camera's centre is in front of this camera or behind it. Each of the
four orientations ``(s_a, s_d)`` of the two epipoles gives one relative planar pose, up
to the scale of the baseline, once the focal length is known (the known one, or the one
a minimum implies):

* camera a at the origin, heading 0; the baseline towards the centre of d seen from a
  along ``s_a (1, fu rho_a)`` (camera frame of :mod:`epiopt.geometry`: image right,
  optical axis), the baseline towards a seen from d along ``s_d (1, fu rho_d)``;
* the relative rotation ``theta = alpha_d - alpha_a = phi_a - phi_d + pi``, with ``phi``
  the angle of each baseline direction from image right.

A pair of corresponding epipolar tangents touches the object at a *frontier point*
(Fig. 5): it lies on the ray through the tangency point of each view. Its horizontal
position is where the two rays' projections on the motion plane meet, and it must lie
in front of both cameras (positive depth in each). Werner and Pajdla's oriented epipolar
constraint is this condition for point correspondences. A minimum for which no
orientation puts every (well-conditioned) frontier point in front of both cameras is not
a planar motion of a real camera, and is rejected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Orientation", "orient"]

#: Frontier points whose two rays meet at an angle below this (radians) are too poorly
#: conditioned to judge their depth's sign (a point near the baseline's direction).
MIN_RAY_ANGLE = math.radians(0.5)


@dataclass
class Orientation:
    """The oriented epipoles of a minimum and the relative pose they imply.

    Attributes
    ----------
    sign_a, sign_d : {+1, -1}
        ``+1``: the other centre is in front of this camera (positive depth along its
        optical axis), ``-1`` behind; ``0`` when the baseline lies in the image plane.
    theta_deg : float
        Relative rotation ``alpha_d - alpha_a``, degrees in (-180, 180].
    depths : (n, 2) array
        Depths of the frontier points in cameras a and d, in units of the baseline.
    n_checked : int
        How many frontier points were well enough conditioned to be checked.
    focal : float
        The focal length (pixels) the reconstruction used.
    """

    sign_a: int
    sign_d: int
    theta_deg: float
    depths: np.ndarray
    n_checked: int
    focal: float

    def to_dict(self) -> dict:
        return {"sign_a": self.sign_a, "sign_d": self.sign_d, "theta_deg": self.theta_deg,
                "n_checked": self.n_checked, "focal": self.focal}


def _world(alpha: float, x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """World (X, Y) of camera-frame horizontal components ``(x, z)`` for heading ``alpha``."""
    return np.stack([x * math.sin(alpha) + z * math.cos(alpha),
                     -x * math.cos(alpha) + z * math.sin(alpha)], axis=-1)


def orient(rho_a: float, rho_d: float, points_a: np.ndarray, points_d: np.ndarray,
           focal: float) -> tuple[Orientation | None, str]:
    """The orientation of a minimum's epipoles that puts its frontier points in front.

    Parameters
    ----------
    rho_a, rho_d : float
        Inverse epipole displacements, 1/pixel.
    points_a, points_d : (n, 2) arrays
        Corresponding tangency points (pixels, centred on the principal point).
    focal : float
        Focal length ``fu``, pixels.

    Returns
    -------
    (Orientation, "") or (None, reason)
        The orientation with every checked frontier point at positive depth in both
        cameras (the one with the largest smallest depth if several do), or None and
        why no orientation does.
    """
    pa = np.asarray(points_a, dtype=float)
    pd = np.asarray(points_d, dtype=float)
    best = None
    for sa in (1, -1):
        for sd in (1, -1):
            if math.isinf(rho_a) or math.isinf(rho_d):
                return None, "an epipole at the principal point: no reconstruction"
            phi_a = math.atan2(sa * focal * rho_a, sa * 1.0)
            phi_d = math.atan2(sd * focal * rho_d, sd * 1.0)
            theta = phi_a - phi_d + math.pi
            c_d = _world(0.0, np.array(math.cos(phi_a)), np.array(math.sin(phi_a)))
            ra = _world(0.0, pa[:, 0] / focal, np.ones(len(pa)))
            rd = _world(theta, pd[:, 0] / focal, np.ones(len(pd)))
            det = ra[:, 0] * (-rd[:, 1]) - ra[:, 1] * (-rd[:, 0])
            lam = (c_d[0] * (-rd[:, 1]) - c_d[1] * (-rd[:, 0])) / np.where(det == 0, 1, det)
            mu = (ra[:, 0] * c_d[1] - ra[:, 1] * c_d[0]) / np.where(det == 0, 1, det)
            sin_angle = np.abs(det) / (np.hypot(*ra.T) * np.hypot(*rd.T))
            ok = sin_angle > math.sin(MIN_RAY_ANGLE)
            if not np.all((lam[ok] > 0) & (mu[ok] > 0)):
                continue
            margin = float(min(lam[ok].min(), mu[ok].min())) if ok.any() else 0.0
            th = math.degrees(math.atan2(math.sin(theta), math.cos(theta)))
            # in front (+1) or behind (-1): the sign of the baseline's optical-axis component
            front_a = int(np.sign(sa * rho_a))
            front_d = int(np.sign(sd * rho_d))
            o = Orientation(front_a, front_d, th, np.column_stack([lam, mu]), int(ok.sum()),
                            focal)
            if best is None or margin > best[0]:
                best = (margin, o)
    if best is None:
        return None, ("no orientation of the epipoles puts every frontier point in front "
                      "of both cameras (cheirality): not a planar motion of a real camera")
    return best[1], ""
