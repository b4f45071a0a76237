"""The estimation problem as a whole (epiopt.estimation): what the contours determine.

Spheres give one condition on the epipoles each (their two tangent planes through a
horizontal baseline depend only on its distance to the centre): two spheres leave a
second exact solution, one sphere with a known focal length a continuum. The estimator
must find these and report them as ambiguity (the facts :mod:`epiopt.estimation.inputs`
states). The modules of the subpackage have their own test modules
(``test_estimation_<module>.py``).

Reference: exact epipolar tangents of the exact conics
(:func:`epiopt.tangents.conic_tangents`, closed form), the objective evaluated on exact
labels, not on the splines the estimator saw; exact epipoles of
:func:`epiopt.geometry.inverse_displacements`.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from factories import (
    baseline_error_deg,
    desired_pose,
    estimate_error,
    estimation_scene,
    exact_splines,
    min_estimate_error,
    paper_camera,
    sphere_pair_scene,
)

from epiopt.estimation import EpipoleEstimator, Prior
from epiopt.geometry import circular_pose, inverse_displacements
from epiopt.scene import Scene, Sphere
from epiopt.tangents import conic_tangents

CAM = paper_camera()
PP = CAM.principal_point
SCENE = estimation_scene()


def _exact_objective(scene, a, d, rho_a, rho_d):
    """1 - |cos| of the angle between exact label vectors (kappa eliminated)."""
    la = np.concatenate([conic_tangents(c.matrix, rho_a, PP).labels
                         for c in scene.apparent_contours(a)])
    ld = np.concatenate([conic_tangents(c.matrix, rho_d, PP).labels
                         for c in scene.apparent_contours(d)])
    return 1.0 - abs(la @ ld) / (np.linalg.norm(la) * np.linalg.norm(ld))


def test_two_spheres_have_two_exact_solutions_reported_as_ambiguity(general_estimator):
    """A sphere gives one condition, so two spheres leave a second exact solution.

    Both minima found are exact solutions of the label equations for the exact conics
    (not an artefact of the splines); the result says so, and a prior chooses.
    """
    scene = sphere_pair_scene()
    a, d = circular_pose(math.radians(-40), 1.3), desired_pose()
    truth = inverse_displacements(CAM, a, d)
    sa, sd = exact_splines(scene, a), exact_splines(scene, d)
    res = general_estimator.solve(sa, sd, PP)
    assert not res.success and res.ambiguous and "ambiguous" in res.reason
    assert len(res.minima) >= 2
    assert min_estimate_error(res, truth) < 0.01
    wrong = [m for m in res.minima if max(baseline_error_deg(m.rho_a, truth[0]),
                                          baseline_error_deg(m.rho_d, truth[1])) > 5]
    assert wrong
    assert _exact_objective(scene, a, d, wrong[0].rho_a, wrong[0].rho_d) < 1e-12
    near_truth = (truth[0] * 1.05, truth[1] * 1.05)
    chosen = general_estimator.solve(sa, sd, PP, prior=Prior(previous=near_truth))
    assert chosen.chosen_by == "prior: previous" and estimate_error(chosen, truth) < 0.01
    # calibration adds nothing for spheres: the same second solution
    cal = EpipoleEstimator(2, calibrated=True).solve(sa, sd, PP, focal=CAM.fu)
    assert cal.ambiguous and min_estimate_error(cal, truth) < 0.01


def test_one_sphere_with_known_focal_length_is_a_continuum():
    scene = Scene(CAM, (Sphere([-0.7, 0.4, -0.3], 0.1),))
    a, d = circular_pose(math.radians(-30), 1.3), desired_pose()
    res = EpipoleEstimator(1, calibrated=True).solve(exact_splines(scene, a),
                                                     exact_splines(scene, d), PP, focal=CAM.fu)
    assert res.ambiguous and len(res.minima) >= 3
    for m in res.minima[:3]:
        assert m.objective < 1e-12
        assert _exact_objective(scene, a, d, m.rho_a, m.rho_d) < 1e-10




def _mirror_pose(pose, p0, p1):
    """The pose reflected in the vertical plane through the points p0, p1 (x, y)."""
    from epiopt.geometry import PlanarPose

    u = (np.asarray(p1) - np.asarray(p0)) / np.linalg.norm(np.asarray(p1) - np.asarray(p0))
    r = np.array([pose.x, pose.y]) - p0
    m = p0 + 2 * (r @ u) * u - r
    line = math.atan2(u[1], u[0])
    return PlanarPose(float(m[0]), float(m[1]), 2 * line - pose.alpha)


@pytest.mark.parametrize("phi", [-20.0, -40.0])
def test_a_mirror_symmetric_scene_has_a_second_solution_reported_as_ambiguity(phi):
    """The shipped 'mirror' scene: the second solution is the mirror image's epipoles.

    Reference (not computed by the estimator): the desired pose reflected in the scene's
    mirror plane, ``D'``. The desired image is the mirror image of what ``D'`` sees, so
    ``(rho_a, -rho_d)`` of the pair (actual, ``D'``) satisfies every tangency of the data
    as well as the truth does (the shipped file is symmetric to 0.02 deg: with contours as
    good as rendered images', 0.005 px, the two cannot be told apart). The default scene
    has no mirror plane: it decides.
    """
    from epiopt.estimation import EstimatorOptions
    from epiopt.scene import load_scene

    image_noise = EstimatorOptions(noise_floor_px=0.005)
    mirror, default = load_scene("mirror"), load_scene("default")
    a, d = circular_pose(math.radians(phi), 1.0), desired_pose()
    truth = inverse_displacements(mirror.camera, a, d)
    c0, c1 = (o.center[:2] for o in mirror.objects)
    ra, rd = inverse_displacements(mirror.camera, a, _mirror_pose(d, c0, c1))
    alternative = (ra, -rd)
    res = EpipoleEstimator(2, options=image_noise).solve(exact_splines(mirror, a),
                                                         exact_splines(mirror, d), PP)
    assert res.ambiguous and not res.success
    found = [(m.rho_a, m.rho_d) for m in res.candidates]
    for target in (truth, alternative):
        assert min(max(baseline_error_deg(r[0], target[0]), baseline_error_deg(r[1], target[1]))
                   for r in found) < 0.5
    ok = EpipoleEstimator(2, options=image_noise).solve(exact_splines(default, a),
                                                        exact_splines(default, d), PP)
    truth = inverse_displacements(default.camera, a, d)
    assert ok.success and estimate_error(ok, truth) < 0.05
