"""Per-frame estimate errors (epiopt.records.FrameErrors), against angles computed here."""

from __future__ import annotations

import math

import numpy as np
import pytest

from epiopt import PlanarPose
from epiopt.records import Frame, FrameErrors

FU = 400.0


def direction_deg(rho):
    """Angle of the epipole direction (fu rho, 1) from image right (independent of epiopt)."""
    return math.degrees(math.atan2(1.0, FU * rho))


def frame(k, rho, exact, success=True):
    return Frame(k, 0.4 * k, PlanarPose(0.0, 0.0, 0.0), rho[0], rho[1], success, "",
                 "translation", success, exact)


def test_frame_errors_against_hand_computed_angles():
    frames = [frame(0, (2e-3, -1e-3), (2.1e-3, -0.9e-3)),
              frame(1, (0.0, 5e-4), (1e-4, 5e-4)),
              frame(2, (math.nan, math.nan), (1e-3, -1e-3), success=False)]
    fe = FrameErrors.from_frames(frames, FU)
    np.testing.assert_allclose(fe.t, [0.0, 0.4, 0.8])
    for k, f in enumerate(frames[:2]):
        for v in range(2):
            expected = direction_deg(f.rho[v]) - direction_deg(f.rho_exact[v])
            assert fe.direction_error_deg[k, v] == pytest.approx(expected, abs=1e-12)
        (ea, ed), (xa, xd) = f.rho, f.rho_exact
        assert fe.m_s_error_deg[k] == pytest.approx(math.degrees(FU * ((ea - ed) - (xa - xd))))
        assert fe.m_a_error_deg[k] == pytest.approx(math.degrees(FU * ((ea + ed) - (xa + xd))))
    assert np.isnan(fe.direction_error_deg[2]).all() and np.isnan(fe.m_s_error_deg[2])
    d = fe.to_dict()
    assert d["rho_estimated"][0] == [2e-3, -1e-3] and d["rho_exact"][1] == [1e-4, 5e-4]
    assert set(fe.to_dict(measures=False)) == {"t", "rho_exact", "rho_estimated",
                                               "direction_error_deg"}
    np.testing.assert_array_equal(d["m_a_error_deg"], fe.m_a_error_deg)


def test_no_frames_give_empty_errors():
    fe = FrameErrors.from_frames([], FU)
    assert fe.direction_error_deg.shape == (0, 2) and fe.to_dict()["t"] == []
