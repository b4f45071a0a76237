"""Tests of epiopt.plotting.animation: the field-of-view wedge and the GIF of a run."""

from __future__ import annotations

import math

import matplotlib
import numpy as np
import pytest
from factories import two_object_scene
from PIL import Image

from epiopt.errors import EpioptError
from epiopt.geometry import Camera, PlanarPose, projection_matrix
from epiopt.plotting.animation import animate_run, fov_wedge


def test_the_wedge_s_rays_are_those_through_the_image_borders():
    cam = Camera(400.0, 400.0, 100.0, 120.0, 320, 240)
    tri = fov_wedge(cam, [0.5, -0.2, 30.0], 2.0)
    assert np.allclose(tri[0], [0.5, -0.2])
    bearings = [math.degrees(math.atan2(*(p - tri[0])[::-1])) for p in tri[1:]]
    # the left border (u = -0.5) is 100.5 px left of the principal point: the ray turns
    # left (counter-clockwise, towards +alpha) by atan(100.5 / 400); the right one right
    assert bearings[0] == pytest.approx(30.0 + math.degrees(math.atan(100.5 / 400)))
    assert bearings[1] == pytest.approx(30.0 - math.degrees(math.atan(219.5 / 400)))
    assert np.allclose(np.linalg.norm(tri[1:] - tri[0], axis=1), 2.0)


@pytest.mark.parametrize("u0, alpha_deg", [(160.0, -40.0), (60.0, 75.0)])
def test_the_wedge_s_far_corners_project_onto_the_image_borders(u0, alpha_deg):
    """Reference: the pinhole projection of Eq. (2) (``projection_matrix``)."""
    cam = Camera(400.0, 400.0, u0, 120.0, 320, 240)
    pose = PlanarPose(0.3, 0.1, math.radians(alpha_deg))
    tri = fov_wedge(cam, [0.3, 0.1, alpha_deg], 1.7)
    P = projection_matrix(cam, pose)
    u = [(P @ [x, y, 0.0, 1.0]) for x, y in tri[1:]]
    assert [x[0] / x[2] for x in u] == pytest.approx([-0.5, 319.5], abs=1e-9)
    assert all(x[2] > 0 for x in u)  # in front of the camera


def test_a_run_is_written_as_a_small_gif_of_the_requested_frames(tmp_path):
    scene = two_object_scene()
    t = np.linspace(0.0, 10.0, 11)
    poses = np.column_stack([np.linspace(1.3, 1.0, 11), np.linspace(-0.6, 0.0, 11),
                             np.full(11, 160.0)])
    with matplotlib.rc_context({"savefig.dpi": 150}):  # the figure scripts' style
        path = animate_run(tmp_path / "run.gif", scene, t, poses, [1.0, 0.0, 180.0],
                           title="test", max_frames=3, dpi=30, supersample=1)
    assert path.is_file() and path.stat().st_size < 200_000
    with Image.open(path) as im:  # 3 frames of 8.4 x 3.6 inches at the given 30 dpi
        assert im.n_frames == 3 and im.size == (252, 108)
    with pytest.raises(EpioptError, match="one time per pose"):
        animate_run(tmp_path / "bad.gif", scene, t[:3], poses, [1.0, 0.0, 180.0])
    with pytest.raises(EpioptError, match="max_frames"):
        animate_run(tmp_path / "bad.gif", scene, t, poses, [1.0, 0.0, 180.0], max_frames=0)
