"""Contour extraction and correspondence, against exact conics and independent references.

References: the exact apparent contours (checked in test_scene.py against brute-force
silhouettes) for the contours extracted from rendered images; the shoelace area for their
orientation.
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from factories import (
    circular_initial_pose,
    desired_pose,
    general_initial_pose,
    paper_camera,
    paper_scene,
)

from epiopt import ContourError, PlanarPose
from epiopt.imaging import extract_contours, match_contours
from epiopt.rendering import render
from epiopt.scene import Scene, Sphere

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "middlebury-dinoSparseRing"


def shoelace(p):
    return 0.5 * np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])


# ------------------------------------------------------------------ extraction
def errors_to_conics(contours, conics):
    """Signed distances of each extracted contour to the exact conic with the nearest centre."""
    out = []
    for c in contours:
        k = int(np.argmin([np.linalg.norm(c.mean(0) - q.center) for q in conics]))
        out.append(conics[k].distance(c, signed=True))
    return out


@pytest.mark.parametrize("pose", [desired_pose(), circular_initial_pose(),
                                  general_initial_pose()], ids=["desired", "circ", "general"])
def test_extracted_contours_lie_on_the_exact_conics(pose):
    scene = paper_scene()
    conics = scene.apparent_contours(pose)
    contours = extract_contours(render(scene, pose), expected=2)
    assert len(contours) == 2
    for d in errors_to_conics(contours, conics):
        assert np.sqrt(np.mean(d**2)) < 0.03 and np.abs(d).max() < 0.08
    # ordering and orientation conventions
    us = [c[:, 0].mean() for c in contours]
    assert us == sorted(us)
    for c in contours:
        assert shoelace(c) > 0
        assert c[0, 0] == c[:, 0].min()
        assert not np.allclose(c[0], c[-1])
    # each contour goes once around its conic: angles about the centre cover the circle
    for c in contours:
        ang = np.unwrap(np.arctan2(*(c - c.mean(0)).T[::-1]))
        assert abs(ang[-1] - ang[0]) == pytest.approx(2 * np.pi, abs=0.2)
    # without refinement the pixel chain is about half a pixel inside
    pix = extract_contours(render(scene, pose), subpixel=False)
    d = np.concatenate(errors_to_conics(pix, conics))
    assert -0.8 < d.mean() < -0.2


def test_extraction_with_noise_and_blur():
    scene = paper_scene()
    pose = circular_initial_pose()
    conics = scene.apparent_contours(pose)
    for kw, rms_max in (({"noise_sigma": 2 / 255, "seed": 1}, 0.03),
                        ({"blur_sigma": 2.0}, 0.03),
                        ({"noise_sigma": 10 / 255, "seed": 2, "blur_sigma": 1.0}, 0.08)):
        contours = extract_contours(render(scene, pose, **kw), expected=2)
        for d in errors_to_conics(contours, conics):
            assert np.sqrt(np.mean(d**2)) < rms_max, kw


def test_shaded_objects_use_the_gradient_peak():
    scene = paper_scene()
    pose = desired_pose()
    conics = scene.apparent_contours(pose)
    image = render(scene, pose, shading=0.5)
    contours = extract_contours(image)
    assert contours.level_modes == ["gradient", "gradient"]
    for d in errors_to_conics(contours, conics):
        assert np.sqrt(np.mean(d**2)) < 0.1 and np.abs(d).max() < 0.3
    # the mid-level of the interior median is biased by the shading: worse
    mid = extract_contours(image, level="contour")
    assert mid.level_modes == ["contour", "contour"]
    assert (np.sqrt(np.mean(np.concatenate(errors_to_conics(mid, conics)) ** 2))
            > 2 * np.sqrt(np.mean(np.concatenate(errors_to_conics(contours, conics)) ** 2)))
    flat = extract_contours(render(scene, pose))
    assert flat.level_modes == ["contour", "contour"]


def test_dark_objects_and_uint8_and_colour_images():
    scene = paper_scene()
    pose = desired_pose()
    conics = scene.apparent_contours(pose)
    img = render(scene, pose)
    for image in (1.0 - img, np.round(img * 255).astype(np.uint8),
                  np.repeat(np.round(img * 255).astype(np.uint8)[:, :, None], 3, axis=2)):
        contours = extract_contours(image)
        assert len(contours) == 2
        for d in errors_to_conics(contours, conics):
            assert np.sqrt(np.mean(d**2)) < 0.05
    assert extract_contours(1.0 - img).polarity == "dark"


def test_non_convex_silhouette_keeps_its_outer_boundary():
    # two overlapping discs (objects merged by occlusion): one outer contour, on the
    # boundary of the union, with its concavities
    cam = paper_camera()
    scene = Scene(cam, (Sphere((-0.6, 0.08, -0.2), 0.1), Sphere((-0.7, -0.08, -0.2), 0.12)))
    pose = desired_pose()
    img = render(scene, pose)
    c1, c2 = scene.apparent_contours(pose)
    contours = extract_contours(img)
    assert len(contours) == 1
    pts = contours[0]
    d1, d2 = c1.distance(pts, signed=True), c2.distance(pts, signed=True)
    on_union = np.minimum(np.abs(d1) + np.maximum(-d2, 0), np.abs(d2) + np.maximum(-d1, 0))
    # at the concave corner the curvature correction (smoothed along the contour, and
    # proportional to the edge variance w^2 ~ 2.3 px^2 at the default refine_sigma of
    # 1.5 px) moves the contour by up to about 0.1 px within 6 px of the corner; away
    # from it the contour is on the union's boundary
    junction = (np.abs(d1) < 6) & (np.abs(d2) < 6)
    assert np.max(on_union[~junction]) < 0.08
    assert np.sum(junction) < 0.1 * len(pts)
    assert contours.solidity[0] < 0.98
    hull = cv2.convexHull(pts.astype(np.float32))[:, 0, :]
    inner = [cv2.pointPolygonTest(hull, (float(u), float(v)), True) for u, v in pts]
    assert max(inner) > 2.0  # the concave part is kept, not the convex hull
    with pytest.raises(ContourError, match="expected 2.*merged"):
        extract_contours(img, expected=2)


def test_small_blobs_are_rejected():
    img = render(paper_scene(), desired_pose())
    img[20:24, 30:34] = 0.8  # 16 px^2 < min_area = 20
    contours = extract_contours(img)
    assert len(contours) == 2 and contours.n_rejected >= 1
    assert len(extract_contours(img, min_area=1.0)) == 3


def test_contours_cut_by_the_border():
    scene = paper_scene()
    pose = PlanarPose(1.0, 0.05, math.radians(186.0))  # the right object leaves the image
    vis = scene.visibility(pose, margin=0.0)
    assert any("partly outside" in p for p in vis.problems)
    img = render(scene, pose)
    with pytest.raises(ContourError, match="cut by the image border"):
        extract_contours(img)
    kept = extract_contours(img, border="keep")
    assert kept.cut_by_border == [False, True]
    assert len(extract_contours(img, border="drop")) == 1


@pytest.mark.parametrize("image, message", [
    (np.zeros((0, 0)), "empty"), (None, "None"), (np.zeros(10), "2-D"),
    (np.full((20, 20), 0.3), "uniform"), (np.array([["a"]]), "numeric"),
    (np.full((20, 20), np.nan), "NaN"), (np.zeros((2, 50)), "too small"),
])
def test_bad_images_raise_contour_error(image, message):
    with pytest.raises(ContourError, match=message):
        extract_contours(image)


def test_no_object_and_bad_options():
    img = np.full((40, 40), 0.2)
    img[0, 0] = 0.21  # not uniform, but nothing large enough
    with pytest.raises(ContourError, match="no object found"):
        extract_contours(img)
    good = render(paper_scene(), desired_pose())
    with pytest.raises(ContourError, match="threshold"):
        extract_contours(good, threshold=2.0)
    with pytest.raises(ContourError, match="polarity"):
        extract_contours(good, polarity="up")
    with pytest.raises(ContourError, match="border"):
        extract_contours(good, border="ignore")
    for bad in (-1.0, 25.0, "wide", True):
        with pytest.raises(ContourError, match="refine_sigma"):
            extract_contours(good, refine_sigma=bad)


@pytest.mark.parametrize("pose", [desired_pose(), circular_initial_pose()],
                         ids=["desired", "circ"])
def test_refinement_on_the_smoother_image_is_closer_to_the_exact_conics(pose):
    """The default refine_sigma (1.5 px) against refining on the 1.0 px segmentation image.

    Reference: the exact conics. At 1.0 px the smoothed edge is too sharp for its cubic
    interpolation between pixels (a pixel-phase error); at 1.5 px it is not.
    """
    scene = paper_scene()
    conics = scene.apparent_contours(pose)
    img = render(scene, pose)

    def rms(**kw):
        d = np.concatenate(errors_to_conics(extract_contours(img, expected=2, **kw), conics))
        return float(np.sqrt(np.mean(d**2)))

    default, sharp = rms(), rms(refine_sigma=1.0)
    assert default < 0.007 and default < 0.75 * sharp


# ------------------------------------------------------------------ correspondence
def test_match_contours_rules_and_errors():
    scene = paper_scene()
    ca = extract_contours(render(scene, circular_initial_pose()))
    cd = extract_contours(render(scene, desired_pose()))
    pairs = match_contours(ca, cd)
    assert pairs == [(0, 0), (1, 1)]
    # correct in scene terms: matched contours belong to the same object
    ka = [int(np.argmin([np.linalg.norm(c.mean(0) - q.center) for q in
                         scene.apparent_contours(circular_initial_pose())])) for c in ca]
    kd = [int(np.argmin([np.linalg.norm(c.mean(0) - q.center) for q in
                         scene.apparent_contours(desired_pose())])) for c in cd]
    assert all(ka[i] == kd[j] for i, j in pairs)
    assert match_contours(list(ca)[::-1], cd) == [(0, 1), (1, 0)]
    big, small = (ca[0], ca[1]) if shoelace(ca[0]) > shoelace(ca[1]) else (ca[1], ca[0])
    assert match_contours([small, big], [big * 1.0, small * 1.0], rule="area") == [(0, 1),
                                                                                    (1, 0)]
    with pytest.raises(ContourError, match="has 2 contour.*desired view 1"):
        match_contours(ca, cd[:1])
    with pytest.raises(ContourError, match="ambiguous"):
        match_contours([ca[0], ca[0] + [0.5, 30.0]], cd)
    with pytest.raises(ContourError, match="rule"):
        match_contours(ca, cd, rule="colour")


# ------------------------------------------------------------------ a real photograph
@pytest.mark.data
def test_real_photograph_gives_one_closed_non_convex_contour():
    path = DATA / "dinoSR0005.png"
    if not path.exists():
        pytest.skip(f"{path} is not available")
    img = cv2.imread(str(path))
    # the data set's own threshold (0.19 of full scale): Otsu's cuts the dark shadows
    contours = extract_contours(img, threshold=0.19, close_radius=3)
    assert len(contours) == 1 and not contours.cut_by_border[0]
    main = contours[0]
    assert contours.areas[0] > 50000 and len(main) > 1000
    assert contours.solidity[0] < 0.9  # the concavities of the silhouette are kept
    assert contours.level_modes == ["gradient"]  # a shaded object
    assert shoelace(main) > 0 and np.all(np.isfinite(main))
    with pytest.raises(ContourError, match="close_radius"):
        extract_contours(img, close_radius=-1)


# ------------------------------------------------------------------ region of interest
def _two_close_spheres():
    """Two spheres a few pixels apart in the desired view: each in the other's region."""
    scene = Scene(paper_camera(), (Sphere((-0.6, 0.115, -0.2), 0.1),
                                   Sphere((-0.6, -0.115, -0.2), 0.1)))
    return render(scene, desired_pose())


def _roi_cases():
    scene = paper_scene()
    cut = PlanarPose(1.0, 0.05, math.radians(186.0))  # the right object is cut off
    return {
        "default": (render(scene, general_initial_pose()), {}),
        "noise and blur": (render(scene, circular_initial_pose(), noise_sigma=5 / 255,
                                  blur_sigma=1.0, seed=4), {}),
        "8-bit, refine 2 px": (render(scene, desired_pose(), dtype=np.uint8),
                               {"refine_sigma": 2.0}),
        "shaded (gradient)": (render(scene, desired_pose(), shading=0.5), {}),
        "local level, bilinear": (render(scene, circular_initial_pose()),
                                  {"level": "local", "interpolation": 1}),
        "no smoothing": (render(scene, desired_pose(), noise_sigma=2 / 255, seed=0),
                         {"smooth_sigma": 0.0, "refine_sigma": 0.0}),
        "cut by the border": (render(scene, cut), {"border": "keep"}),
        "close objects": (_two_close_spheres(), {}),
    }


@pytest.mark.parametrize("case", list(_roi_cases()))
def test_region_of_interest_refinement_agrees_with_the_whole_image(case):
    """Each object refined on its region of interest, against the whole image.

    Reference: the refinement on the whole image (``roi=False``, the computation of
    epiopt before regions of interest). The region's margin bounds the change of the
    prefilter's coefficients beyond it: the points agree to 1e-6 px.
    """
    image, kw = _roi_cases()[case]
    fast = extract_contours(image, **kw)
    ref = extract_contours(image, roi=False, **kw)
    assert len(fast) == len(ref) >= 1
    assert fast.level_modes == ref.level_modes
    assert fast.cut_by_border == ref.cut_by_border
    np.testing.assert_allclose(fast.levels, ref.levels, atol=1e-9)
    np.testing.assert_allclose(fast.refined_fraction, ref.refined_fraction, atol=0)
    for a, b, pa, pb in zip(fast, ref, fast.pixel_contours, ref.pixel_contours, strict=True):
        np.testing.assert_array_equal(pa, pb)
        assert a.shape == b.shape
        assert np.max(np.abs(a - b)) < 1e-6


def test_close_objects_lie_in_each_others_region_of_interest():
    """The hard case of the test above: each region holds the other object's edge."""
    image = _two_close_spheres()
    contours = extract_contours(image, expected=2)
    gap = np.min(np.linalg.norm(contours[0][:, None, :] - contours[1][None, :, :], axis=2))
    assert 0 < gap < 10  # px: well within the region's margin


def test_the_prefilter_runs_on_regions_much_smaller_than_the_image(monkeypatch):
    """The cubic prefilter of the refinement runs on each object's region, not the image."""
    from scipy import ndimage

    import epiopt.imaging as imaging

    shapes = []
    real = ndimage.spline_filter

    def recording(img, *args, **kwargs):
        shapes.append(np.shape(img))
        return real(img, *args, **kwargs)

    monkeypatch.setattr(imaging.ndimage, "spline_filter", recording)
    image = render(paper_scene(), general_initial_pose())
    contours = extract_contours(image)
    assert len(contours) == 2
    # one call per object for the segmentation image, one for the refinement image
    assert len(shapes) == 4
    assert all(h * w < 0.15 * image.size for h, w in shapes)


def test_roi_option_is_checked():
    with pytest.raises(ContourError, match="roi must be True or False"):
        extract_contours(render(paper_scene(), desired_pose()), roi="yes")


# ------------------------------------------------------------------ all contours at once
def _spheres(n):
    """``n`` spheres in a row in the desired view, well apart in the image (44 px or more)."""
    ys = np.linspace(-0.35, 0.35, n) if n > 1 else np.zeros(1)
    return [Sphere((-0.6, float(y), -0.2), 0.05) for y in ys]


def test_each_contour_is_refined_as_if_alone():
    """Reference: each object rendered alone and extracted alone (the same threshold).

    The contours are refined together; each keeps its own levels, mode and root-finding
    steps, so that a contour does not depend on the other objects of the image.
    """
    cam, pose = paper_camera(), desired_pose()
    spheres = _spheres(3)
    for kw in ({}, {"shading": 0.5}):
        together = extract_contours(render(Scene(cam, tuple(spheres)), pose, **kw),
                                    threshold=0.35, expected=3)
        assert len(set(together.level_modes)) == 1
        for sphere in spheres:
            alone = extract_contours(render(Scene(cam, (sphere,)), pose, **kw),
                                     threshold=0.35, expected=1)
            k = int(np.argmin([np.linalg.norm(c - alone.centroids[0])
                               for c in together.centroids]))
            assert alone.level_modes[0] == together.level_modes[k]
            assert alone[0].shape == together[k].shape
            assert np.max(np.abs(alone[0] - together[k])) < 1e-9


def test_the_refinement_samples_every_contour_in_the_same_calls(monkeypatch):
    """The interpolation calls of the refinement do not grow with the number of objects."""
    import epiopt.imaging as imaging

    calls = []
    real = imaging.ndimage.map_coordinates

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(imaging.ndimage, "map_coordinates", counting)
    cam, pose = paper_camera(), desired_pose()
    counts = []
    for n in (1, 2, 5):
        calls.clear()
        assert len(extract_contours(render(Scene(cam, tuple(_spheres(n))), pose))) == n
        counts.append(len(calls))
    assert counts[0] == counts[1] == counts[2]


# ------------------------------------------------------------------ the profile's window
def _sampling(monkeypatch):
    """Record the number of samples of every interpolation call of the refinement."""
    import epiopt.imaging as imaging

    sizes = []
    real = imaging.ndimage.map_coordinates

    def recording(img, coords, *args, **kwargs):
        sizes.append(int(np.asarray(coords[0]).size))
        return real(img, coords, *args, **kwargs)

    monkeypatch.setattr(imaging.ndimage, "map_coordinates", recording)
    return sizes


def test_the_level_crossing_is_searched_near_the_expected_edge_first(monkeypatch):
    """Fewer interpolated samples per boundary point than the whole profile.

    The profile of the default settings has 37 samples (4.5 px either side, steps of
    0.25 px); with its two ends, the 8 root-finding steps and the 2 slope samples the
    whole-profile search takes 49 samples per point, the windowed one 29 when every
    crossing lies within 2 px of the expected edge (as on the default scene).
    """
    sizes = _sampling(monkeypatch)
    contours = extract_contours(render(paper_scene(), general_initial_pose()), expected=2)
    n_points = sum(len(p) for p in contours.pixel_contours)
    assert sum(sizes) / n_points < 35


@pytest.mark.parametrize("case", list(_roi_cases()))
@pytest.mark.parametrize("window", [0.5, 1.0])
def test_the_windowed_crossing_search_is_the_whole_profiles(monkeypatch, case, window):
    """Reference: every point's whole profile searched (a window wider than the profile).

    Narrow windows leave many points to the whole-profile pass; the points, levels and
    fractions are the same to the last bit.
    """
    import epiopt.imaging as imaging

    image, kw = _roi_cases()[case]
    monkeypatch.setattr(imaging, "PROFILE_WINDOW", 1e3)
    ref = extract_contours(image, **kw)
    for w in (window, 2.0):
        monkeypatch.setattr(imaging, "PROFILE_WINDOW", w)
        got = extract_contours(image, **kw)
        assert got.level_modes == ref.level_modes
        np.testing.assert_array_equal(got.levels, ref.levels)  # NaN: the gradient peak
        assert got.refined_fraction == ref.refined_fraction
        for a, b in zip(got, ref, strict=True):
            np.testing.assert_array_equal(a, b)


def test_percentiles_are_numpys():
    """Reference: numpy.percentile (linear method), to the last bit."""
    from epiopt.imaging import _percentiles

    rng = np.random.default_rng(3)
    for n in (*range(1, 40), 121, 240):
        for _ in range(20):
            x = rng.normal(size=n) * rng.uniform(0.01, 100.0)
            if rng.random() < 0.3:
                x = np.round(x, 1)  # ties
            for qs in ((90, 10), (50,), (0, 100), (99.9, 0.1), (33.3, 66.7)):
                assert _percentiles(x, qs) == list(np.percentile(x, qs))


def test_a_finite_image_whose_sum_overflows_is_accepted():
    """The finiteness check sums the image first: an overflowing sum is checked in full."""
    image = render(paper_scene(), general_initial_pose())
    big = extract_contours(image * 1e305, expected=2)
    ref = extract_contours(image, expected=2)
    assert [len(c) for c in big] == [len(c) for c in ref]
    bad = image * 1e305
    bad[5, 7] = -np.inf
    with pytest.raises(ContourError, match="NaN or infinite"):
        extract_contours(bad)


def test_the_shoelace_area_is_computed_twice_per_contour(monkeypatch):
    """The pixel chain's orientation from OpenCV's signed area (exact on integer points),
    the final area reused to orient: two shoelace sums per contour (the refined points
    and the curvature-corrected ones), not four; the same contours as ever (the tests
    above)."""
    import epiopt.imaging as imaging

    calls = []
    real = imaging.signed_area

    def counting(p):
        calls.append(len(p))
        return real(p)

    monkeypatch.setattr(imaging, "signed_area", counting)
    contours = extract_contours(render(paper_scene(), general_initial_pose()), expected=2)
    assert len(calls) == 2 * len(contours)
    # the orientation of a pixel chain: OpenCV's signed area is the shoelace area
    for c in contours.pixel_contours:
        chain = np.round(c).astype(np.int32).reshape(-1, 1, 2)
        assert cv2.contourArea(chain, oriented=True) == real(c) > 0
