"""epiopt.pipeline.view_margins, against distances of sampled exact contours to the border."""

from __future__ import annotations

import math

import numpy as np
import pytest

from epiopt import PlanarPose
from epiopt.pipeline import view_margins
from epiopt.scene import default_scene, paper_poses


def sampled_margins(scene, pose, n=4000):
    """Border distance and gap from dense samples of the exact conics (pixels)."""
    cam = scene.camera
    pts = [c.sample(n) for c in scene.apparent_contours(pose)]
    border = min(float(np.min(np.minimum.reduce([p[:, 0] + 0.5, cam.width - 0.5 - p[:, 0],
                                                  p[:, 1] + 0.5, cam.height - 0.5 - p[:, 1]])))
                 for p in pts)
    gap = float(np.min(np.linalg.norm(pts[0][:, None] - pts[1][None], axis=-1)))
    return border, gap


def test_margins_and_gaps_of_the_default_scene():
    scene = default_scene()
    poses = [paper_poses()["desired"], paper_poses()["initial_circular"]]
    m = view_margins(scene, poses)
    assert m["ok"] == [True, True]
    for k, pose in enumerate(poses):
        border, gap = sampled_margins(scene, pose)
        assert m["margin_px"][k] == pytest.approx(border, abs=0.05)
        assert m["gap_px"][k] == pytest.approx(gap, abs=0.5)
        assert m["margin_px"][k] > 0 and m["gap_px"][k] > 0


def test_an_object_leaving_the_image_has_a_negative_margin():
    scene = default_scene()
    d = paper_poses()["desired"]
    turned = PlanarPose(d.x, d.y, d.alpha + math.radians(25.0))
    m = view_margins(scene, [turned])
    assert m["ok"] == [False] and m["margin_px"][0] < 0


def test_extraction_errors_are_sub_pixel_and_failures_are_reported():
    from epiopt.pipeline import extraction_errors

    scene = default_scene()
    pose = paper_poses()["initial_circular"]
    fine = extraction_errors(scene, [pose])
    coarse = extraction_errors(scene, [pose], extract_options={"subpixel": False})
    assert fine["failures"] == [] and fine["n_contours"] == 2
    assert fine["points_rms"] < 0.02 and fine["spline_max"] < 0.1
    assert fine["points_rms"] <= fine["points_max"] and fine["spline_max_median"] <= \
        fine["spline_max"]
    assert coarse["points_rms"] > 5 * fine["points_rms"]  # pixel chains are coarser
    d = paper_poses()["desired"]
    half_out = PlanarPose(d.x, d.y, d.alpha + math.radians(25.0))
    failed = extraction_errors(scene, [half_out])
    assert set(failed) == {"failures"} and len(failed["failures"]) == 1
