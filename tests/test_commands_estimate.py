"""`epiopt estimate` (epiopt.commands.estimate) as a user runs it (``python -m epiopt``).

References are independent of the estimator: the true inverse epipole displacements of
:func:`epiopt.geometry.inverse_displacements` for the poses given on the command line,
and the files the command is asked to write.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from factories import pose_pair_truth

from epiopt.geometry import PlanarPose
from epiopt.scene import default_scene

ACTUAL = ("1", "-1.7320508", "120")  # the paper's general-motion start (Section 6.1.2)
DESIRED = ("1", "0", "180")
#: A pose pair with both epipoles finite: theta = 35 deg, p = 1.57.
ACTUAL_2 = ("1.35", "-1.1", "145")


def run_cli(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "epiopt", "estimate", *args],
                          capture_output=True, text=True, timeout=120, cwd=cwd,
                          env={**os.environ, "MPLBACKEND": "Agg"})


def angle_error_deg(rho, rho_true, fu):
    """Angle between the baseline lines of two epipoles (independent of epiopt)."""
    d = abs(math.atan2(1.0, fu * rho) - math.atan2(1.0, fu * rho_true)) % math.pi
    return math.degrees(min(d, math.pi - d))


@pytest.fixture(scope="module")
def exact_json():
    out = run_cli("--scene", "default", "--actual", *ACTUAL_2, "--desired", *DESIRED,
                  "--source", "exact", "--json")
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def test_json_keys_types_and_values_against_the_true_epipoles(exact_json):
    d = exact_json
    for key in ("rho_a", "rho_d", "m_a", "m_s", "time_s"):
        assert isinstance(d[key], float) and math.isfinite(d[key]), key
    assert d["success"] is True and isinstance(d["reason"], str)
    cam, (ra, rd) = pose_pair_truth(ACTUAL_2, DESIRED)
    # exact contours: the epipoles to a small fraction of a degree of baseline direction
    assert angle_error_deg(d["rho_a"], ra, cam.fu) < 0.05
    assert angle_error_deg(d["rho_d"], rd, cam.fu) < 0.05
    assert d["m_a"] == pytest.approx(d["rho_a"] + d["rho_d"], rel=1e-12)
    assert d["m_s"] == pytest.approx(d["rho_a"] - d["rho_d"], rel=1e-12)
    # finite epipoles are pixel pairs on the horizon at u0 + 1 / rho
    for view, rho in (("e_a", d["rho_a"]), ("e_d", d["rho_d"])):
        assert isinstance(d[view], list) and len(d[view]) == 2
        assert d[view][0] == pytest.approx(cam.u0 + 1.0 / rho, rel=1e-9)
        assert d[view][1] == pytest.approx(cam.v0)
    assert d["truth"]["rho_a"] == pytest.approx(ra) and d["truth"]["rho_d"] == pytest.approx(rd)


def test_grid_method(exact_json):
    out = run_cli("--scene", "default", "--actual", *ACTUAL_2, "--desired", *DESIRED,
                  "--source", "exact", "--method", "grid", "--grid-resolution", "0.5",
                  "--json")
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert d["method"] == "grid" and d["success"] is True
    assert d["starts"][0]["x0"]["resolution_deg"] == 0.5
    cam, (ra, rd) = pose_pair_truth(ACTUAL_2, DESIRED)
    # a 0.5 deg grid of epipole directions on 256-point polygons: within a few cells,
    # and less accurate than the NLP on the same contours
    err = max(angle_error_deg(d["rho_a"], ra, cam.fu), angle_error_deg(d["rho_d"], rd, cam.fu))
    nlp = max(angle_error_deg(exact_json["rho_a"], ra, cam.fu),
              angle_error_deg(exact_json["rho_d"], rd, cam.fu))
    assert err < 1.5 and nlp < err


def test_summary_and_plot_with_an_epipole_at_infinity(tmp_path):
    # the actual centre lies in the desired camera's image plane: e_d is at infinity
    cam, (ra, rd) = pose_pair_truth(ACTUAL, DESIRED)
    assert rd == 0.0
    png = tmp_path / "views.png"
    out = run_cli("--scene", "default", "--actual", *ACTUAL, "--desired", *DESIRED,
                  "--source", "exact", "--plot", str(png))
    assert out.returncode == 0, out.stderr
    text = out.stdout
    assert "method nlp" in text and "success" in text and "m_s =" in text
    truth_line = next(line for line in text.splitlines() if "truth:" in line)
    assert "e_d at infinity" in truth_line
    rho_d = float(text.split("rho_d = ")[1].split()[0])
    assert math.isfinite(rho_d) and abs(rho_d) < 1e-5  # |de_d| > 1e5 px
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_rendered_images_calibrated():
    # the default source: render both views, extract sub-pixel contours, match, fit
    out = run_cli("--scene", "default", "--actual", *ACTUAL, "--desired", *DESIRED,
                  "--calibrated", "--json")
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    cam, (ra, rd) = pose_pair_truth(ACTUAL, DESIRED)
    assert d["variant"] == "calibrated" and d["input"]["focal"] == cam.fu
    assert d["input"]["source"] == "image" and d["input"]["contours_found"] == [2, 2]
    assert d["success"] is True
    assert angle_error_deg(d["rho_a"], ra, cam.fu) < 1.0
    assert angle_error_deg(d["rho_d"], rd, cam.fu) < 1.0


def test_image_files_with_principal_point_and_focal(tmp_path):
    import cv2

    from epiopt.rendering import render

    scene = default_scene()
    cam, (ra, rd) = pose_pair_truth(ACTUAL, DESIRED)
    for name, pose in (("a.png", ACTUAL), ("d.png", DESIRED)):
        img = render(scene, PlanarPose.from_degrees(*(float(x) for x in pose)), dtype=np.uint8)
        cv2.imwrite(str(tmp_path / name), img)
    out = run_cli("--images", str(tmp_path / "a.png"), str(tmp_path / "d.png"),
                  "--principal-point", str(cam.u0), str(cam.v0), "--focal", str(cam.fu),
                  "--calibrated", "--json")
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert d["input"]["source"] == "images" and "truth" not in d
    assert d["principal_point"] == [cam.u0, cam.v0] and d["success"] is True
    # 8-bit images: a little less accurate than the float renders
    assert angle_error_deg(d["rho_a"], ra, cam.fu) < 1.5
    assert angle_error_deg(d["rho_d"], rd, cam.fu) < 1.5


def test_contours_that_do_not_correspond_give_success_false(tmp_path):
    import cv2

    from epiopt.rendering import render
    from epiopt.scene import Ellipsoid, Scene, Sphere

    scene = default_scene()
    other = Scene(scene.camera, (Sphere([-0.9, 0.45, -0.2], 0.1),
                                 Ellipsoid([-0.6, 0.1, -0.3], [0.1, 0.05, 0.05], yaw=1.0)))
    for name, sc, pose in (("a.png", scene, ACTUAL), ("d.png", other, DESIRED)):
        img = render(sc, PlanarPose.from_degrees(*(float(x) for x in pose)), dtype=np.uint8)
        cv2.imwrite(str(tmp_path / name), img)
    out = run_cli("--images", str(tmp_path / "a.png"), str(tmp_path / "d.png"),
                  "--principal-point", "160", "120", "--json")
    assert out.returncode == 1, out.stderr
    d = json.loads(out.stdout)  # valid JSON (no NaN) with the reason
    assert d["success"] is False and d["reason"]
    assert "Traceback" not in out.stderr


def test_images_of_different_sizes_are_refused(tmp_path):
    import cv2

    a = np.full((240, 320), 50, np.uint8)
    d = np.full((200, 320), 50, np.uint8)
    for img in (a, d):
        cv2.circle(img, (150, 150), 20, 200, -1)
    cv2.imwrite(str(tmp_path / "a.png"), a)
    cv2.imwrite(str(tmp_path / "d.png"), d)
    out = run_cli("--images", str(tmp_path / "a.png"), str(tmp_path / "d.png"),
                  "--principal-point", "160", "120")
    assert out.returncode == 2
    assert out.stderr.startswith("epiopt: error:") and "different sizes" in out.stderr
    assert "Traceback" not in out.stderr


def test_missing_scene_file_is_an_error(tmp_path):
    out = run_cli("--scene", str(tmp_path / "nope.toml"), "--actual", *ACTUAL,
                  "--desired", *DESIRED)
    assert out.returncode == 2
    assert "epiopt: error:" in out.stderr and "nope.toml" in out.stderr
    assert "Traceback" not in out.stderr


def test_missing_pose_is_an_error():
    out = run_cli("--scene", "default", "--actual", *ACTUAL)
    assert out.returncode == 2 and "--desired" in out.stderr




# ---------------------------------------------------------------- verdict and priors

MIRROR_ACTUAL = ("0.93969", "-0.34202", "160")


def test_an_ambiguous_estimate_exits_1_with_every_candidate_and_can_be_accepted():
    """The mirror-symmetric scene: two candidates; exit 1 unless --accept-ambiguous."""
    out = run_cli("--scene", "mirror", "--actual", *MIRROR_ACTUAL, "--desired", *DESIRED,
                  "--json")
    assert out.returncode == 1, out.stderr
    d = json.loads(out.stdout)
    assert d["success"] is False and d["ambiguous"] is True and len(d["candidates"]) >= 2
    cam, (ra, rd) = pose_pair_truth(MIRROR_ACTUAL, DESIRED)
    # the truth is among the candidates (independent reference: the true epipoles)
    errs = [max(angle_error_deg(d["minima"][i]["rho_a"], ra, cam.fu),
                angle_error_deg(d["minima"][i]["rho_d"], rd, cam.fu)) for i in d["candidates"]]
    assert min(errs) < 2.0
    assert all(len(d["minima"][i]["std_deg"]) == 2 for i in d["candidates"])
    acc = run_cli("--scene", "mirror", "--actual", *MIRROR_ACTUAL, "--desired", *DESIRED,
                  "--json", "--accept-ambiguous")
    assert acc.returncode == 0, acc.stderr
    a = json.loads(acc.stdout)
    assert a["success"] is True and a["ambiguous"] is True and len(a["candidates"]) >= 2


def test_priors_from_the_command_line():
    base = ("--scene", "default", "--actual", *ACTUAL_2, "--desired", *DESIRED, "--json")
    cam, (ra, rd) = pose_pair_truth(ACTUAL_2, DESIRED)
    # a focal range around the truth keeps the estimate; one that excludes it fails
    ok = run_cli(*base, "--focal-range", "320", "480")
    assert ok.returncode == 0, ok.stdout[-500:]
    d = json.loads(ok.stdout)
    assert d["success"] and max(angle_error_deg(d["rho_a"], ra, cam.fu),
                                angle_error_deg(d["rho_d"], rd, cam.fu)) < 2.0
    assert all(len(v) == 2 and all(x > 0 for x in v) for v in [d["std_deg"]])
    bad = run_cli(*base, "--focal-range", "1000", "2000")
    assert bad.returncode == 1
    assert "focal length in the prior's range" in json.loads(bad.stdout)["reason"]
    # the rotation's sign: theta = alpha_d - alpha_a = +35 deg, so m_s > 0; -1 finds nothing
    wrong = run_cli(*base, "--theta-sign", "-1")
    assert wrong.returncode == 1 and "prior's sign" in json.loads(wrong.stdout)["reason"]
    right = run_cli(*base, "--theta-sign", "+1", "--previous", str(ra), str(rd))
    assert right.returncode == 0 and json.loads(right.stdout)["m_s"] > 0


def test_prior_options_are_checked():
    base = ("--scene", "default", "--actual", *ACTUAL_2, "--desired", *DESIRED)
    for args, what in ((("--theta-sign", "2"), "--theta-sign"),
                       (("--focal-range", "500", "300"), "LO <= HI"),
                       (("--focal-range", "-1", "300"), "--focal-range"),
                       (("--previous", "nan", "0"), "--previous")):
        out = run_cli(*base, *args)
        assert out.returncode == 2, (args, out.stdout[-300:])
        assert what in out.stderr, (args, out.stderr)


def test_identical_views_are_refused(tmp_path):
    import cv2

    from epiopt.rendering import render

    scene = default_scene()
    img = render(scene, PlanarPose.from_degrees(*map(float, ACTUAL_2)))
    path = tmp_path / "view.png"
    cv2.imwrite(str(path), np.round(255 * img).astype(np.uint8))
    out = run_cli("--images", str(path), str(path), "--principal-point", "160", "120",
                  "--json")
    assert out.returncode == 1, out.stderr
    d = json.loads(out.stdout)
    assert d["success"] is False and "identical" in d["reason"]


def test_plot_file_is_checked_before_the_estimate(tmp_path):
    existing = tmp_path / "views.png"
    existing.write_bytes(b"mine")
    base = ("--scene", "default", "--actual", *ACTUAL_2, "--desired", *DESIRED,
            "--source", "exact")
    for path, what in ((existing, "already exists"), (tmp_path / "vnoext", "no file extension"),
                       (tmp_path / "nodir" / "v.png", "does not exist"),
                       (tmp_path, "is a folder")):
        out = run_cli(*base, "--plot", str(path))
        assert out.returncode == 2, (path, out.stderr)
        assert out.stdout == ""  # nothing estimated
        assert out.stderr.count("\n") == 1 and "--plot" in out.stderr and what in out.stderr
    assert existing.read_bytes() == b"mine"
    out = run_cli(*base, "--plot", str(existing), "--overwrite", "--json")
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["plot"] == str(existing)
    assert existing.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_pose_out_of_range_is_one_error_without_numpy_warnings():
    out = run_cli("--actual", "1e300", "0", "180", "--desired", *DESIRED)
    assert out.returncode == 2
    assert out.stderr.count("\n") == 1, out.stderr
    assert "--actual" in out.stderr and "pose out of range" in out.stderr
    assert "Warning" not in out.stderr and "conic" not in out.stderr


@pytest.mark.parametrize("actual, desired, expected", [
    (ACTUAL, ("0", "0", "0"), "desired image: the image is uniform"),  # looks away
    (("1000", "0", "180"), DESIRED, "actual image: no object found in the 320x240 image"),
])
def test_extraction_errors_name_the_view(actual, desired, expected):
    out = run_cli("--actual", *actual, "--desired", *desired)
    assert out.returncode == 2
    assert out.stderr.count("\n") == 1 and expected in out.stderr, out.stderr


def test_a_principal_point_outside_the_images_is_refused(tmp_path):
    import cv2

    img = np.full((240, 320), 50, np.uint8)
    cv2.circle(img, (150, 150), 20, 200, -1)
    cv2.imwrite(str(tmp_path / "a.png"), img)
    for pp in (("5000", "-3000"), ("160", "241"), ("-0.5", "120")):
        out = run_cli("--images", str(tmp_path / "a.png"), str(tmp_path / "a.png"),
                      "--principal-point", *pp)
        assert out.returncode == 2, (pp, out.stdout[-300:])
        assert out.stderr.count("\n") == 1 and "--principal-point" in out.stderr
        assert "outside the 320x240 image" in out.stderr


def test_the_horizon_row_is_estimated_from_the_command_line(tmp_path):
    """A principal point given 4 px low: --estimate-horizon finds the renderer's v0 and
    the estimate at it is as accurate as with the right row; without the flag it is not."""
    import cv2

    from epiopt.rendering import render

    scene = default_scene()
    cam, (ra, rd) = pose_pair_truth(ACTUAL_2, DESIRED)
    for name, pose in (("a.png", ACTUAL_2), ("d.png", DESIRED)):
        img = render(scene, PlanarPose.from_degrees(*(float(x) for x in pose)), dtype=np.uint8)
        cv2.imwrite(str(tmp_path / name), img)
    args = ("--images", str(tmp_path / "a.png"), str(tmp_path / "d.png"),
            "--principal-point", str(cam.u0), str(cam.v0 + 4), "--focal", str(cam.fu))
    out = run_cli(*args, "--estimate-horizon", "--json")
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert d["horizon"]["success"] and d["horizon"]["v0_given"] == cam.v0 + 4
    assert abs(d["horizon"]["v0"] - cam.v0) < 0.5
    assert d["principal_point"] == [cam.u0, d["horizon"]["v0"]]
    assert d["input"]["principal_point"] == [cam.u0, cam.v0 + 4]  # what the user gave
    err = max(angle_error_deg(d["rho_a"], ra, cam.fu), angle_error_deg(d["rho_d"], rd, cam.fu))
    assert err < 1.5
    summary = run_cli(*args, "--estimate-horizon", "--accept-ambiguous").stdout
    assert "horizon row: v0 = " in summary and "estimated" in summary
    without = json.loads(run_cli(*args, "--json", "--accept-ambiguous").stdout)
    assert "horizon" not in without
    assert max(angle_error_deg(without["rho_a"], ra, cam.fu),
               angle_error_deg(without["rho_d"], rd, cam.fu)) > 3 * max(err, 0.3)


def test_the_principal_column_is_estimated_from_the_command_line(tmp_path):
    """The circular experiment's start and goal images (8-bit) with u0 given 5 px right:
    --estimate-column finds the renderer's u0, and the estimate there is the one made at
    the true u0; at the given one the symmetric fit fails its test. (Whether the
    one-object estimate at the true u0 is right is the estimator's own matter: on these
    8-bit images it is ambiguous, tests/test_horizon.py checks the column's effect against
    the exact epipoles.)"""
    import cv2

    from epiopt.rendering import render
    from epiopt.scene import load_scene

    scene = load_scene("circular")
    cam = scene.camera
    for name, pose in (("a.png", (0.5, -math.sqrt(0.75), 120.0)), ("d.png", (1, 0, 180))):
        img = render(scene, PlanarPose.from_degrees(*pose), dtype=np.uint8)
        cv2.imwrite(str(tmp_path / name), img)

    def cli(u0, *extra):
        return run_cli("--images", str(tmp_path / "a.png"), str(tmp_path / "d.png"),
                       "--principal-point", str(u0), str(cam.v0), "--symmetric", *extra)

    d = json.loads(cli(cam.u0 + 5, "--estimate-column", "--json").stdout)
    col = d["principal_column"]
    assert col["success"] and col["u0_given"] == cam.u0 + 5 and abs(col["u0"] - cam.u0) < 0.1
    assert col["std_px"] < 0.1 and d["principal_point"] == [col["u0"], cam.v0]
    true_u0 = json.loads(cli(cam.u0, "--json").stdout)
    assert d["rho_a"] == pytest.approx(true_u0["rho_a"], rel=0.01)
    assert len(d["candidates"]) == len(true_u0["candidates"])
    given = json.loads(cli(cam.u0 + 5, "--json").stdout)
    assert "principal_column" not in given
    assert not given["success"] and "exceeds" in given["reason"]
    assert "principal column: u0 = " in cli(cam.u0 + 5, "--estimate-column").stdout
    refused = run_cli("--images", str(tmp_path / "a.png"), str(tmp_path / "d.png"),
                      "--principal-point", str(cam.u0), str(cam.v0), "--calibrated",
                      "--focal", str(cam.fu), "--estimate-column")
    assert refused.returncode == 2 and "--symmetric" in refused.stderr


def test_the_horizon_row_needs_the_focal_length(tmp_path):
    import cv2

    from epiopt.rendering import render

    scene = default_scene()
    cam, _ = pose_pair_truth(ACTUAL_2, DESIRED)
    for name, pose in (("a.png", ACTUAL_2), ("d.png", DESIRED)):
        img = render(scene, PlanarPose.from_degrees(*(float(x) for x in pose)), dtype=np.uint8)
        cv2.imwrite(str(tmp_path / name), img)
    out = run_cli("--images", str(tmp_path / "a.png"), str(tmp_path / "d.png"),
                  "--principal-point", str(cam.u0), str(cam.v0), "--estimate-horizon")
    assert out.returncode == 2 and "--focal" in out.stderr
