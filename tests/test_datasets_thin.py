"""The checks of the real-photograph set in epiopt.datasets, on the Middlebury data.

References: the border-cut and not-good views named in the data folder's notes (file
numbers 2, 3 and 6); planar headings read directly from the poses; the label scale
``kappa`` of planar motion written out here; a dataset with one pose moved, which the
geometry check must notice.
"""

from __future__ import annotations

import dataclasses
import math

import pytest

from epiopt import EpioptError, PlanarPose
from epiopt.contours import fit_closed_bspline
from epiopt.datasets import (
    DATA_ENV,
    default_data_path,
    find_middlebury_ring,
    label_consistency,
    load_middlebury_ring,
    rotation_sign,
    true_epipoles,
    usable_views,
    virtual_geometry_error,
)


def _data_folder():
    try:
        return find_middlebury_ring()
    except EpioptError:
        return None


DATA = _data_folder()
pytestmark = pytest.mark.skipif(
    DATA is None, reason=f"Middlebury dinoSparseRing data not found (set ${DATA_ENV} or "
                         f"put it at {default_data_path()})")


@pytest.fixture(scope="module")
def ring():
    return load_middlebury_ring(DATA)


@pytest.fixture(scope="module")
def views(ring):
    return usable_views(ring)


def test_usable_views_leave_out_the_cut_and_the_not_good_silhouettes(ring, views):
    records, contours = views
    assert [v["index"] + 1 for v in records if not v["usable"]] == [2, 3, 6]
    assert sorted(contours) == [v["index"] for v in records if v["usable"]]
    why = {v["index"] + 1: v["excluded_because"] for v in records}
    assert "border" in why[2] and "border" in why[3] and "good" in why[6]
    assert all(why[k] == "" for k in why if k not in (2, 3, 6))
    assert all(records[k]["n_points"] == len(c.points) for k, c in contours.items())


def test_virtual_geometry_error_is_rounding_and_sees_a_moved_pose(ring):
    err = virtual_geometry_error(ring)
    assert err["max_rel_rho_deviation"] < 1e-9 and err["max_horizon_offset_px"] < 1e-7
    p = ring.poses[3]
    moved = dataclasses.replace(ring, poses=ring.poses[:3] + (
        PlanarPose(p.x + 0.01, p.y, p.alpha),) + ring.poses[4:])
    assert virtual_geometry_error(moved)["max_rel_rho_deviation"] > 1e-3


def test_rotation_sign_is_the_sign_of_the_heading_change(ring):
    pairs = [(0, 3), (4, 8), (9, 12)]
    d = math.remainder(ring.poses[3].alpha - ring.poses[0].alpha, 2 * math.pi)
    assert rotation_sign(ring, pairs) == (1 if d > 0 else -1)
    assert rotation_sign(ring, [(j, i) for i, j in pairs]) == (-1 if d > 0 else 1)
    with pytest.raises(EpioptError, match="same way"):
        rotation_sign(ring, [(0, 3), (3, 0)])


def test_label_consistency_at_the_true_epipoles(ring, views):
    _, contours = views
    i, j = 0, 4
    si, sj = (fit_closed_bspline(contours[k].points) for k in (i, j))
    out = label_consistency(ring, i, j, si, sj)
    te, fu = true_epipoles(ring, i, j), ring.camera.fu
    kappa = math.hypot(1.0, fu * te.rho_a) / math.hypot(1.0, fu * te.rho_d)
    assert out["kappa_true"] == pytest.approx(kappa, rel=1e-12)
    assert len(out["label_ratios"]) == 2
    for ratio, pct in zip(out["label_ratios"], out["ratio_error_pct"], strict=True):
        assert pct == pytest.approx(100.0 * (ratio / kappa - 1.0))
        assert abs(pct) < 5.0  # the photographs agree with planar motion
    # the contours of the wrong views break the relation
    wrong = label_consistency(ring, i, j, si, fit_closed_bspline(contours[9].points))
    assert max(abs(p) for p in wrong["ratio_error_pct"]) > 5.0
