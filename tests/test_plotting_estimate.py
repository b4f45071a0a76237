"""The drawing of an epipole estimate (epiopt.plotting.estimate).

References: the exact conics of the default scene (lines tangent to them through the
exact epipoles), and the files asked for (a PNG signature).
"""

from __future__ import annotations

import numpy as np
import pytest
from factories import pose_pair_truth

from epiopt.geometry import PlanarPose
from epiopt.scene import default_scene

DESIRED = ("1", "0", "180")
#: A pose pair with both epipoles finite: theta = 35 deg, p = 1.57.
ACTUAL_2 = ("1.35", "-1.1", "145")


def test_overlay_lines_are_tangent_to_the_exact_conics_and_pass_through_the_epipoles():
    """The drawing's computation (no matplotlib): checked against the exact conics."""
    from epiopt.contours import fit_closed_bspline
    from epiopt.estimation import EstimationResult
    from epiopt.plotting.estimate import estimate_overlay
    from epiopt.plotting.lines import clip_line

    scene = default_scene()
    cam, (ra, rd) = pose_pair_truth(ACTUAL_2, DESIRED)
    poses = [PlanarPose.from_degrees(*(float(x) for x in p)) for p in (ACTUAL_2, DESIRED)]
    conics = [scene.apparent_contours(p) for p in poses]
    splines = [[fit_closed_bspline(c.sample(512), n_ctrl=32) for c in cs] for cs in conics]
    res = EstimationResult(rho_a=ra, rho_d=rd, kappa=1.0, objective=0.0, success=True,
                           principal_point=cam.principal_point)
    ov = estimate_overlay(res, *splines, image_size=(cam.width, cam.height), truth=(ra, rd))
    for view, cs, rho in zip(ov.views, conics, (ra, rd)):
        e = np.array([cam.u0 + 1.0 / rho, cam.v0, 1.0])
        assert view.epipole == pytest.approx(e[:2])
        for k, c in enumerate(cs):
            C = c.matrix
            for j in range(2):
                line, x = view.lines[k, j], np.append(view.tangent_points[k, j], 1.0)
                assert abs(line @ e) < 1e-9 * np.linalg.norm(e)       # through e
                assert abs(line @ x) < 1e-9 * np.linalg.norm(x)       # through the point
                assert c.distance(x[:2]) < 1e-3                        # on the contour
                grad = (C @ x)[:2]
                sin = abs(line[0] * grad[1] - line[1] * grad[0]) / np.linalg.norm(grad)
                assert sin < 1e-4                                      # tangent there
                seg = clip_line(line, (-0.5, cam.width - 0.5, -0.5, cam.height - 0.5))
                assert seg is not None and np.allclose(seg @ line[:2] + line[2], 0, atol=1e-9)


def overlay_of_the_truth(success=True):
    """The overlay of an estimate equal to the truth, and that truth."""
    from epiopt.contours import fit_closed_bspline
    from epiopt.estimation import EstimationResult
    from epiopt.plotting.estimate import estimate_overlay

    scene = default_scene()
    cam, (ra, rd) = pose_pair_truth(ACTUAL_2, DESIRED)
    poses = [PlanarPose.from_degrees(*(float(x) for x in p)) for p in (ACTUAL_2, DESIRED)]
    splines = [[fit_closed_bspline(c.sample(256), n_ctrl=24) for c in scene.apparent_contours(p)]
               for p in poses]
    res = EstimationResult(rho_a=ra, rho_d=rd, kappa=1.0, objective=0.0, success=success,
                           principal_point=cam.principal_point)
    return estimate_overlay(res, *splines, image_size=(cam.width, cam.height)), (ra, rd)


def test_overlay_refuses_what_it_cannot_draw():
    from epiopt.errors import EstimationError
    from epiopt.estimation import EstimationResult
    from epiopt.plotting.estimate import estimate_overlay, plot_estimate

    res = EstimationResult(rho_a=1e-3, rho_d=-1e-3, kappa=1.0, objective=0.0, success=True)
    with pytest.raises(EstimationError, match="EstimationResult"):
        estimate_overlay({"rho_a": 1e-3}, [], [], image_size=(320, 240))
    with pytest.raises(EstimationError, match="image_size"):
        estimate_overlay(res, [], [])
    with pytest.raises(EstimationError, match="EstimateOverlay"):
        plot_estimate(None)


def test_plot_has_both_views_and_is_saved_as_png(tmp_path):
    from epiopt.errors import EstimationError
    from epiopt.plotting.estimate import save_estimate_plot

    ov, (ra, rd) = overlay_of_the_truth(success=False)
    assert "FAILED" in ov.title and not ov.success
    assert [v.view for v in ov.views] == ["a", "d"]
    assert [v.rho for v in ov.views] == [ra, rd]
    path = save_estimate_plot(ov, tmp_path / "estimate.png", dpi=40)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(EstimationError, match="cannot write the plot"):
        save_estimate_plot(ov, tmp_path / "no-such-folder" / "estimate.png", dpi=40)


def test_legend_names_the_tangents_and_the_horizon_and_notes_sit_on_a_light_box():
    from matplotlib.colors import to_rgb
    from matplotlib.figure import Figure

    from epiopt.plotting.estimate import plot_estimate

    ov, _ = overlay_of_the_truth()
    ov.actual.notes.append("contour 0: the epipole lies inside the contour")
    fig = plot_estimate(ov, fig=Figure())
    for ax in fig.axes:
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert "horizon v = v0" in labels
        assert "epipolar tangents, tangency points" in labels
    note = next(t for t in fig.axes[0].texts if "inside the contour" in t.get_text())
    box = note.get_bbox_patch()
    assert box is not None and min(to_rgb(box.get_facecolor())) > 0.9  # light box
    assert max(to_rgb(note.get_color())) < 0.6  # dark text: contrast on the box
    # the labels of the epipoles outside the image (arrows at the border) too
    far = [t for ax in fig.axes for t in ax.texts if " at u = " in t.get_text()
           or " at infinity" in t.get_text()]
    assert far and all(min(to_rgb(t.get_bbox_patch().get_facecolor())) > 0.9 for t in far)
