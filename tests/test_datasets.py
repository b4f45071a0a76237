"""Tests of epiopt.datasets: the Middlebury dinoSparseRing loader and its virtual cameras.

Two kinds of test:

* a synthetic ring written to a temporary folder in the data set's file format, whose
  planar poses are known by construction (no real data needed);
* tests marked ``data`` that read the real photographs and compare with the numbers
  stated independently in the data folder's ``SOURCE.txt`` (radius, azimuth step, plane
  normal, tilt, vanishing line, object height, border-cut views) and with projections
  computed directly from the calibration.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import cv2
import numpy as np
import pytest

from epiopt import EpioptError, PlanarPose
from epiopt.contours import fit_closed_bspline
from epiopt.datasets import (
    DATA_ENV,
    OBJECT_BOX,
    baseline_angle,
    baseline_angle_error,
    default_data_path,
    find_middlebury_ring,
    label_consistency,
    load_middlebury_ring,
    rectified_silhouette_contour,
    rectified_view,
    rotation_sign,
    silhouette_contour,
    true_epipoles,
    usable_views,
    view_image,
    virtual_geometry_error,
)
from epiopt.errors import ContourError, DegenerateGeometryError
from epiopt.geometry import camera_rotation, inverse_displacements, wrap_angle

# --------------------------------------------------------------------------- fixtures


def _data_folder():
    try:
        return find_middlebury_ring()
    except EpioptError:
        return None


DATA = _data_folder()
needs_data = pytest.mark.skipif(
    DATA is None,
    reason=f"Middlebury dinoSparseRing data not found (set ${DATA_ENV} or put it at "
           f"{default_data_path()})",
)


@pytest.fixture(scope="module")
def ring():
    return load_middlebury_ring(DATA)


def _rot(axis, angle):
    return cv2.Rodrigues(np.asarray(axis, float) * angle)[0]


def _write_ring(folder, *, n=8, radius=0.5, tilt_deg=12.0, offset_deg=2.0, step_deg=-40.0,
                seed=0, size=(64, 48)):
    """A synthetic ring in the dinoSR file format; returns the generating poses.

    The ring frame is a random rotation ``Q`` (columns: ring X, Y, up) about a random
    origin; view k sits at polar angle ``phi_k = k step`` with heading
    ``phi_k + pi + offset``; the real camera is that upright camera tilted down by
    ``tilt`` and rolled by 90 deg about its optical axis (as the real photographs).
    """
    rng = np.random.default_rng(seed)
    Q = _rot(rng.normal(size=3), rng.uniform(0.3, 2.0))
    origin = rng.normal(size=3) * 0.2
    t = math.radians(tilt_deg)
    K = np.array([[300.0, 0.0, size[0] / 2], [0.0, 310.0, size[1] / 2 - 3], [0.0, 0.0, 1.0]])
    lines, poses = [str(n)], []
    for k in range(n):
        phi = math.radians(step_deg * k)
        alpha = phi + math.pi + math.radians(offset_deg)
        C = origin + Q @ np.array([radius * math.cos(phi), radius * math.sin(phi), 0.0])
        xv, yv, zv = (Q @ camera_rotation(alpha)).T  # virtual axes in the world
        z1 = math.cos(t) * zv + math.sin(t) * yv  # tilted down (y is down)
        y1 = math.cos(t) * yv - math.sin(t) * zv
        R = np.array([y1, -xv, z1])  # rolled by 90 deg about the optical axis
        tvec = -R @ C
        name = f"syn{k:04d}.png"
        vals = np.concatenate([K.ravel(), R.ravel(), tvec])
        lines.append(name + " " + " ".join(f"{v:.17g}" for v in vals))
        img = np.zeros((size[1], size[0]), np.uint8)
        cv2.circle(img, (size[0] // 2, size[1] // 2), 8, 255, -1)
        cv2.imwrite(str(folder / name), img)
        poses.append((radius * math.cos(phi), radius * math.sin(phi), alpha))
    (folder / "dinoSR_par.txt").write_text("\n".join(lines) + "\n")
    (folder / "dinoSR_good_silhouette_images.txt").write_text(
        "\n".join(f"syn{k:04d}.png" for k in range(n) if k != 2) + "\n")
    return np.array(poses), Q, origin


# ------------------------------------------------------------ no real data needed


def test_missing_folder_is_a_clear_error(tmp_path, monkeypatch):
    missing = tmp_path / "nowhere"
    with pytest.raises(EpioptError, match="data folder not found.*given path"):
        load_middlebury_ring(missing)
    monkeypatch.setenv(DATA_ENV, str(missing))
    with pytest.raises(EpioptError, match=r"\$EPIOPT_MIDDLEBURY"):
        load_middlebury_ring()
    with pytest.raises(EpioptError, match="no dinoSR_par.txt"):
        load_middlebury_ring(tmp_path)


@pytest.mark.parametrize("damage, message", [
    (lambda f: f.write_text("x\n"), "number of images"),
    (lambda f: f.write_text(f.read_text().replace(".png ", ".png 1 ", 1)), "22 fields"),
    (lambda f: f.write_text(f.read_text().replace(" 300 ", " abc ", 1)), "non-numeric"),
    (lambda f: f.write_text("\n".join(f.read_text().splitlines()[:-1])), "announces"),
])
def test_malformed_calibration_is_a_clear_error(tmp_path, damage, message):
    _write_ring(tmp_path)
    damage(tmp_path / "dinoSR_par.txt")
    with pytest.raises(EpioptError, match=message):
        load_middlebury_ring(tmp_path)


def test_non_rotation_and_missing_files_are_clear_errors(tmp_path):
    _write_ring(tmp_path)
    par = tmp_path / "dinoSR_par.txt"
    lines = par.read_text().splitlines()
    tok = lines[1].split()
    tok[10] = str(float(tok[10]) * 1.01)  # r11 scaled: not orthonormal
    par.write_text("\n".join([lines[0], " ".join(tok)] + lines[2:]))
    with pytest.raises(EpioptError, match="line 2: R is not a rotation"):
        load_middlebury_ring(tmp_path)
    _write_ring(tmp_path)
    (tmp_path / "syn0003.png").unlink()
    with pytest.raises(EpioptError, match="syn0003.png .*missing"):
        load_middlebury_ring(tmp_path)
    _write_ring(tmp_path)
    (tmp_path / "dinoSR_good_silhouette_images.txt").unlink()
    with pytest.raises(EpioptError, match="missing dinoSR_good_silhouette_images"):
        load_middlebury_ring(tmp_path)


def test_synthetic_ring_recovers_the_generating_poses(tmp_path):
    poses, Q, origin = _write_ring(tmp_path)
    ds = load_middlebury_ring(tmp_path, focal=500.0)
    assert np.allclose(ds.ring.normal, Q[:, 2], atol=1e-12)
    assert np.allclose(ds.ring.origin, origin, atol=1e-12)
    assert ds.ring.radius == pytest.approx(0.5, rel=1e-12)
    got = np.array([p.as_array() for p in ds.poses])
    assert np.allclose(got[:, :2], poses[:, :2], atol=1e-12)
    assert np.allclose(wrap_angle(got[:, 2] - poses[:, 2]), 0.0, atol=1e-12)
    assert [v.good_silhouette for v in ds.views] == [k != 2 for k in range(8)]
    # Each virtual rotation is the upright camera of its pose, in the ring frame.
    for Rv, p in zip(ds.rotations, ds.poses):
        assert np.allclose(Rv, (Q @ camera_rotation(p.alpha)).T, atol=1e-12)
    for i, j in itertools.permutations(range(8), 2):
        te = true_epipoles(ds, i, j)
        ref = inverse_displacements(ds.camera, ds.poses[i], ds.poses[j])
        assert np.allclose([te.rho_a, te.rho_d], ref, rtol=1e-9, atol=0)


def test_synthetic_silhouette_is_the_disc(tmp_path):
    img = np.zeros((120, 160))
    cv2.circle(img, (70, 50), 30, 1.0, -1, lineType=cv2.LINE_AA, shift=0)
    pts, cut = silhouette_contour(img, 0.5)
    r = np.hypot(pts[:, 0] - 70, pts[:, 1] - 50)
    assert not cut
    assert abs(np.median(r) - 30.0) < 0.6 and np.ptp(r) < 1.5
    img[:, :40] = 1.0  # a second, bigger object reaching the border
    pts, cut = silhouette_contour(img, 0.5, close_radius=0)
    assert cut and pts[:, 0].min() <= 0.0


def test_silhouette_of_an_empty_image_is_an_error():
    with pytest.raises(ContourError, match="no pixel above"):
        silhouette_contour(np.zeros((20, 30)), 0.19)


def test_baseline_angle_closed_forms():
    fu = 800.0
    assert baseline_angle(0.0, fu) == 0.0  # epipole at infinity: baseline along x
    assert baseline_angle(1 / fu, fu) == pytest.approx(45.0)
    assert baseline_angle(math.inf, fu) == 90.0 and baseline_angle(-math.inf, fu) == 90.0
    assert baseline_angle_error(1 / fu, 0.0, fu) == pytest.approx(45.0)
    # lines: +-89.9 deg are 0.2 deg apart, not 179.8
    big = math.tan(math.radians(89.9)) / fu
    assert baseline_angle_error(big, -big, fu) == pytest.approx(0.2, abs=1e-9)
    rho = np.linspace(-0.01, 0.01, 7)
    assert np.all(baseline_angle_error(rho, rho, fu) == 0.0)


# ------------------------------------------------------------------ real data


@pytest.mark.data
@needs_data
def test_parsing_matches_the_source_notes(ring):
    assert len(ring) == 16 and ring.image_size == (640, 480)
    assert [v.name for v in ring.views] == [f"dinoSR{k:04d}.png" for k in range(1, 17)]
    K = np.array([[3310.4, 0, 316.73], [0, 3325.5, 200.55], [0, 0, 1]])
    assert all(np.array_equal(v.K, K) for v in ring.views)
    assert [v.number for v in ring.views if not v.good_silhouette] == [6]
    for v in ring.views:  # the centre is the null vector of P, and C ~ -R^T t
        assert np.allclose(v.projection_matrix @ np.append(v.centre, 1.0), 0.0, atol=1e-12)
        assert np.allclose(v.centre, -v.R.T @ v.t, atol=1e-5)


@pytest.mark.data
@needs_data
def test_ring_geometry_matches_the_source_notes(ring):
    g = ring.ring
    assert g.plane_residual < 1e-9  # SOURCE: ~1e-13 m
    assert g.circle_residual < 1e-5
    assert g.radius == pytest.approx(0.6324, abs=1e-4)
    assert np.allclose(g.normal, [-0.024, 0.999, -0.049], atol=1e-3)
    phi = np.array([math.atan2(p.y, p.x) for p in ring.poses])
    steps = np.degrees(wrap_angle(np.diff(phi)))
    assert np.allclose(np.abs(steps), 23.48, atol=0.01)
    tilt = [math.degrees(math.asin(-(v.optical_axis @ g.normal))) for v in ring.views]
    assert np.allclose(tilt, 15.85, atol=0.01)
    # the object lies 0.167 m below the ring plane (its README bounding box)
    assert g.to_ring(OBJECT_BOX.mean(axis=0))[2] == pytest.approx(-0.167, abs=1e-3)
    # every virtual camera looks at the ring centre within a degree
    for p, ph in zip(ring.poses, phi):
        assert abs(math.degrees(wrap_angle(p.alpha - ph - math.pi))) < 1.0


@pytest.mark.data
@needs_data
def test_virtual_poses_reproduce_the_true_epipoles(ring):
    v0 = ring.camera.v0
    for i, j in itertools.permutations(range(len(ring)), 2):
        te = true_epipoles(ring, i, j)
        ref = inverse_displacements(ring.camera, ring.poses[i], ring.poses[j])
        assert np.allclose([te.rho_a, te.rho_d], ref, rtol=1e-9, atol=0), (i, j)
        # horizon: both epipoles on v = v0
        # (the centres are off the plane by ~1e-13 m, so ~1e-9 px is the data's own limit)
        for e in (te.e_a, te.e_d):
            assert abs(e[1] / e[2] - v0) < 1e-7
        assert te.angle_a == pytest.approx(baseline_angle(te.rho_a, ring.camera.fu))
        assert te.angle_d == pytest.approx(baseline_angle(te.rho_d, ring.camera.fu))
    with pytest.raises(DegenerateGeometryError):
        true_epipoles(ring, 3, 3)
    with pytest.raises(EpioptError, match="out of range"):
        true_epipoles(ring, 0, 16)


@pytest.mark.data
@needs_data
def test_homography_maps_real_projections_to_virtual_ones(ring):
    rng = np.random.default_rng(1)
    X = np.column_stack([rng.uniform(-0.06, 0.01, 20), rng.uniform(-0.02, 0.07, 20),
                         rng.uniform(-0.06, 0.02, 20), np.ones(20)])
    for i in range(len(ring)):
        real = ring.views[i].projection_matrix @ X.T
        virt = ring.virtual_projection_matrix(i) @ X.T
        mapped = ring.homographies[i] @ real
        assert np.allclose(mapped[:2] / mapped[2], virt[:2] / virt[2], atol=1e-6)


@pytest.mark.data
@needs_data
def test_horizon_is_the_vanishing_line_of_the_ring_plane(ring):
    # The vanishing line of the plane with normal n is l = K^-T R^-T n (Hartley and
    # Zisserman, result 8.13); SOURCE.txt puts it near x = 1255 px in the 480-px-high
    # images (it prints the slope as -0.0052; the calibration gives +0.00524).
    cam = ring.camera
    u = np.linspace(-5000.0, 5000.0, 11)
    for v, H in zip(ring.views, ring.homographies):
        l = np.linalg.inv(v.K).T @ np.linalg.inv(v.R).T @ ring.ring.normal
        q = np.linalg.solve(H, np.vstack([u, np.full_like(u, cam.v0), np.ones_like(u)]))
        assert np.allclose(l @ q / np.linalg.norm(l[:2]) / q[2], 0.0, atol=1e-6)
        x_mid = -(l[1] * 240.0 + l[2]) / l[0]
        assert x_mid == pytest.approx(1255.0, abs=3.0)


@pytest.mark.data
@needs_data
def test_border_cut_views_are_views_2_and_3(ring):
    cut = [v.number for v in ring.views
           if rectified_silhouette_contour(ring, v.index, allow_cut=True).touches_border]
    assert cut == [2, 3]
    with pytest.raises(ContourError, match="touches the image border"):
        rectified_silhouette_contour(ring, 1)


@pytest.mark.data
@needs_data
@pytest.mark.parametrize("i", [0, 8, 13])
def test_rectified_contour_is_closed_inside_and_on_the_edge(ring, i):
    cam = ring.camera
    c = rectified_silhouette_contour(ring, i)
    p = c.points
    assert not c.touches_border and c.area > 3000.0
    steps = np.linalg.norm(np.diff(np.vstack([p, p[:1]]), axis=0), axis=1)
    assert steps.max() < 1.0 and steps.min() > 0.0  # closed, no repeated point
    assert p[:, 0].min() > 0 and p[:, 0].max() < cam.width - 1
    assert p[:, 1].min() > cam.v0 and p[:, 1].max() < cam.height - 1  # below the horizon
    # the real points lie on the threshold crossing of the real image
    g = view_image(ring, i).astype(np.float32)
    rp = c.real_points.astype(np.float32)
    vals = cv2.remap(g, rp[:, 0], rp[:, 1], cv2.INTER_LINEAR)
    assert abs(np.median(vals) - c.threshold) < 0.05
    # the outer boundary: every bright pixel of the object is inside it (to 1 px)
    filled = np.zeros(g.shape, np.uint8)
    cv2.fillPoly(filled, [np.round(c.real_points).astype(np.int32)], 1)
    n, lab, stats, _ = cv2.connectedComponentsWithStats((g > c.threshold).astype(np.uint8))
    obj = lab == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    assert not np.any(obj & (cv2.dilate(filled, np.ones((3, 3), np.uint8)) == 0))
    # bright inside, dark outside, in the rectified view
    img = rectified_view(ring, i)
    assert img.shape == (cam.height, cam.width) and 0.0 <= img.min() and img.max() <= 1.0
    inside = np.zeros(img.shape, np.uint8)
    cv2.fillPoly(inside, [np.round(p).astype(np.int32)], 1)
    ring_out = cv2.dilate(inside, np.ones((9, 9), np.uint8)) - cv2.dilate(
        inside, np.ones((5, 5), np.uint8))
    assert img[inside > 0].mean() > 0.25 and img[ring_out > 0].mean() < 0.1


# ------------------------------------------------------------
# The checks of the real-photograph set in epiopt.datasets, on the Middlebury data.





@pytest.fixture(scope="module")
def views(ring):
    return usable_views(ring)


@needs_data
def test_usable_views_leave_out_the_cut_and_the_not_good_silhouettes(ring, views):
    records, contours = views
    assert [v["index"] + 1 for v in records if not v["usable"]] == [2, 3, 6]
    assert sorted(contours) == [v["index"] for v in records if v["usable"]]
    why = {v["index"] + 1: v["excluded_because"] for v in records}
    assert "border" in why[2] and "border" in why[3] and "good" in why[6]
    assert all(why[k] == "" for k in why if k not in (2, 3, 6))
    assert all(records[k]["n_points"] == len(c.points) for k, c in contours.items())


@needs_data
def test_virtual_geometry_error_is_rounding_and_sees_a_moved_pose(ring):
    err = virtual_geometry_error(ring)
    assert err["max_rel_rho_deviation"] < 1e-9 and err["max_horizon_offset_px"] < 1e-7
    p = ring.poses[3]
    moved = dataclasses.replace(ring, poses=ring.poses[:3] + (
        PlanarPose(p.x + 0.01, p.y, p.alpha),) + ring.poses[4:])
    assert virtual_geometry_error(moved)["max_rel_rho_deviation"] > 1e-3


@needs_data
def test_rotation_sign_is_the_sign_of_the_heading_change(ring):
    pairs = [(0, 3), (4, 8), (9, 12)]
    d = math.remainder(ring.poses[3].alpha - ring.poses[0].alpha, 2 * math.pi)
    assert rotation_sign(ring, pairs) == (1 if d > 0 else -1)
    assert rotation_sign(ring, [(j, i) for i, j in pairs]) == (-1 if d > 0 else 1)
    with pytest.raises(EpioptError, match="same way"):
        rotation_sign(ring, [(0, 3), (3, 0)])


@needs_data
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
