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

__all__ = ["Orientation", "orient", "orient_any"]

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


#: The four orientations ``(s_a, s_d)`` in the order they are tried (ties: the first).
_SIGNS = np.array([(1, 1), (1, -1), (-1, 1), (-1, -1)], dtype=float)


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
    return orient_any(rho_a, rho_d, points_a, points_d, [focal])


def orient_any(rho_a: float, rho_d: float, points_a: np.ndarray, points_d: np.ndarray,
               focals) -> tuple[Orientation | None, str]:
    """:func:`orient` with the first of several focal lengths (pixels) that gives one.

    Every focal length and orientation is reconstructed at once (arrays of shape
    ``(focals, 4, n)``); the result is that of :func:`orient` with the first focal
    length for which an orientation puts every checked frontier point in front.
    """
    if math.isinf(rho_a) or math.isinf(rho_d):
        return None, "an epipole at the principal point: no reconstruction"
    pa = np.asarray(points_a, dtype=float)
    pd = np.asarray(points_d, dtype=float)
    f = np.asarray(focals, dtype=float)[:, None]                    # (F, 1)
    sa, sd = _SIGNS[:, 0], _SIGNS[:, 1]                             # (4,)
    phi_a = np.arctan2(sa * f * rho_a, sa)                          # (F, 4)
    phi_d = np.arctan2(sd * f * rho_d, sd)
    theta = (phi_a - phi_d + math.pi)[..., None]                    # (F, 4, 1)
    # in the world frame of camera a (heading 0): the baseline towards d, the rays of
    # the tangency points of a, and those of d (heading theta), (X, Y) components
    cx, cy = np.sin(phi_a)[..., None], -np.cos(phi_a)[..., None]    # (F, 4, 1)
    xa = (pa[:, 0] / f)[:, None, :]                                 # (F, 1, n)
    xd = (pd[:, 0] / f)[:, None, :]
    ra0, ra1 = np.ones_like(xa), -xa
    st, ct = np.sin(theta), np.cos(theta)
    rd0, rd1 = xd * st + ct, -xd * ct + st                          # (F, 4, n)
    det = ra0 * (-rd1) - ra1 * (-rd0)
    den = np.where(det == 0, 1, det)
    lam = (cx * (-rd1) - cy * (-rd0)) / den
    mu = (ra0 * cy - ra1 * cx) / den
    sin_angle = np.abs(det) / (np.hypot(ra0, ra1) * np.hypot(rd0, rd1))
    ok = sin_angle > math.sin(MIN_RAY_ANGLE)
    front = np.all(~ok | ((lam > 0) & (mu > 0)), axis=-1)           # (F, 4)
    margin = np.where(ok, np.minimum(lam, mu), np.inf).min(axis=-1)
    margin = np.where(np.isfinite(margin), margin, 0.0)  # no point checked: margin 0
    for i in range(f.shape[0]):
        good = np.flatnonzero(front[i])
        if not good.size:
            continue
        j = int(good[np.argmax(margin[i, good])])  # the first of the largest margins
        th = float(theta[i, j, 0])
        o = Orientation(int(np.sign(sa[j] * rho_a)), int(np.sign(sd[j] * rho_d)),
                        math.degrees(math.atan2(math.sin(th), math.cos(th))),
                        np.column_stack([lam[i, j], mu[i, j]]), int(ok[i, j].sum()),
                        float(f[i, 0]))
        return o, ""
    return None, ("no orientation of the epipoles puts every frontier point in front "
                  "of both cameras (cheirality): not a planar motion of a real camera")
