"""Distinct minima, ambiguity and the prior's choice (epiopt.estimation.selection).

References: hand-built minima whose objectives, signs of ``m_s`` and implied focal lengths
are known by construction.
"""

from __future__ import annotations

import math

import pytest
from factories import estimation_scene, paper_camera

from epiopt.errors import EstimationError
from epiopt.estimation import Prior
from epiopt.estimation.result import Minimum
from epiopt.estimation.selection import choose

CAM = paper_camera()
PP = CAM.principal_point
SCENE = estimation_scene()


def test_choose_applies_the_prior():
    L = 400.0

    def minimum(ra, rd, f):
        m = Minimum(ra, rd, 1.0, f)
        m.psi_deg = (math.degrees(math.atan2(1, L * ra)), math.degrees(math.atan2(1, L * rd)))
        return m

    ms = [minimum(0.002, 0.001, 1e-14), minimum(-0.001, 0.003, 2e-14),
          minimum(0.0021, -0.0020, 5e-14), minimum(0.01, 0.0, 1e-6)]
    kw = dict(ambiguity_factor=10.0, floor=1e-12, max_objective=1e-4)
    c = choose(ms, None, L, **kw)
    assert c.minimum is ms[0] and c.ambiguous and c.chosen_by == "objective"
    c = choose(ms, Prior(theta_sign=-1), L, **kw)        # m_s = rho_a - rho_d < 0
    assert c.minimum is ms[1] and not c.ambiguous
    c = choose(ms, Prior(near_symmetric=True), L, **kw)  # rho_d ~ -rho_a
    assert c.minimum is ms[2] and c.ambiguous
    c = choose(ms, Prior(previous=(0.0095, 0.0)), L, **kw)
    assert c.minimum is not ms[3]                        # not eligible: 1e-6 > 10 x floor
    assert choose(ms[3:], None, L, **kw).ambiguous is False
    assert choose([], None, L, **kw).minimum is None
    with pytest.raises(EstimationError):
        Prior(theta_sign=2)


def test_choose_discards_imaginary_focal_lengths_and_applies_a_focal_range():
    L = 400.0

    def minimum(ra, rd, kappa, f):
        m = Minimum(ra, rd, kappa, f)
        m.psi_deg = (math.degrees(math.atan2(1, L * ra)), math.degrees(math.atan2(1, L * rd)))
        return m

    kw = dict(ambiguity_factor=10.0, floor=1e-12, max_objective=1e-4)
    imaginary = minimum(0.001, 0.002, 1.5, 1e-12)            # best objective, fu^2 < 0
    real = minimum(0.004, 0.002, math.sqrt((1 + 0.16**2 * 16) / (1 + 0.16**2 * 4)), 1e-9)
    assert real.focal_implied == pytest.approx(160.0)
    c = choose([imaginary, real], None, L, **kw)
    assert c.minimum is real and not c.ambiguous and "imaginary" in c.note
    c = choose([imaginary], None, L, **kw)                    # nothing better: kept
    assert c.minimum is imaginary
    c = choose([imaginary, real], Prior(focal_range=(300, 500)), L, **kw)
    assert c.minimum is None and "focal length in the prior's range" in c.note
    c = choose([imaginary, real], Prior(focal_range=(100, 200)), L, **kw)
    assert c.minimum is real
    undetermined = minimum(0.002, -0.002, 1.0, 1e-10)       # symmetric: kept by the range
    assert choose([undetermined], Prior(focal_range=(300, 500)), L, **kw).minimum \
        is undetermined
    for bad in [(500, 300), (0, 10), (1, math.inf), "wide", (1, 2, 3)]:
        with pytest.raises(EstimationError, match="focal_range"):
            Prior(focal_range=bad)
