"""Benchmark: exact apparent contours, rendering, and contour extraction accuracy.

1. The exact conics of the default scene's objects against a brute-force silhouette
   (bisection along image rays, each pixel tested by intersecting its back-projected ray
   with the ellipsoid in the object's frame: no quadrics, no conics), at poses along the
   paper's trajectories.
2. Timing of :func:`epiopt.rendering.render`, :func:`~epiopt.imaging.extract_contours`
   and :func:`epiopt.contours.fit_closed_bspline` (medians).
3. Rendered image -> contour -> B-spline against the exact conic (RMS and max distance,
   pixels): for each refinement method of :data:`METHODS`, then with the default one
   against pixel noise, camera blur, 8-bit quantisation and shading.

Prints the tables; draws ``bench_contours.png``; the numbers go to ``data.json``.

Self-checks: brute force within 1e-6 px; noise-free default contour points and spline
within RMS 0.1 px and max 0.3 px; no extraction failure with the default method.

    python experiments/bench_contours.py [--out DIR] [--quick]
"""

from __future__ import annotations

import math
import time

import numpy as np
from _common import check, plt, print_table, run, save_figure

from epiopt.contours import fit_closed_bspline
from epiopt.geometry import PlanarPose, circular_pose
from epiopt.imaging import extract_contours
from epiopt.pipeline import extraction_errors
from epiopt.rendering import render
from epiopt.scene import default_scene, paper_poses

#: This script's entry in the registry of `epiopt reproduce` (see epiopt.registry).
FIGURE = {"key": "bench_contours", "paper": False, "order": 60, "figures": [
    ["bench_contours", "rendered-and-extracted contours vs exact conics: sub-pixel accuracy "
                       "and time"]]}

NOISE_GL = (0.0, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0)  # 8-bit grey levels
BLUR = (0.0, 0.5, 1.0, 2.0, 3.0)  # pixels
METHODS = {
    "pixel chain (no refinement)": {"subpixel": False},
    "mid-level, no curvature correction": {"level": "contour", "curvature_correction": False},
    "mid-level, refined on 0.7 px smoothing": {"level": "contour", "smooth_sigma": 0.7,
                                               "refine_sigma": 0.7},
    "mid-level, refined on 1.0 px smoothing": {"level": "contour", "refine_sigma": 1.0},
    "mid-level, refined on 1.5 px smoothing (default)": {},
    "mid-level, refined on 2.0 px smoothing": {"level": "contour", "refine_sigma": 2.0},
    "mid-level, bilinear interpolation": {"level": "contour", "interpolation": 1},
    "gradient peak": {"level": "gradient"},
}
SPLINE_SAMPLES = 2000


def trajectory_poses(quick: bool) -> list[PlanarPose]:
    """Poses on the paper's circle (polar -60..0 deg) and translation."""
    p = paper_poses()
    n_circle = 4 if quick else 7
    circle = [circular_pose(math.radians(a)) for a in np.linspace(-60.0, 0.0, n_circle)]
    a, b = p["initial_general"], p["initial_circular"]
    trans = [PlanarPose(a.x + t * (b.x - a.x), a.y + t * (b.y - a.y), a.alpha)
             for t in ((0.0, 0.5) if quick else (0.0, 0.33, 0.67))]
    return circle + trans


# ------------------------------------------------------------------ brute force
def _ray_discriminant(scene, obj, pose, uv):
    """>= 0 where the back-projected ray of pixel points hits the ellipsoid."""
    cam = scene.camera
    al = pose.alpha
    x = (uv[:, 0] - cam.u0) / cam.fu
    y = (uv[:, 1] - cam.v0) / cam.fv
    # camera frame: x right (sin a, -cos a, 0), y down (0, 0, -1), z ahead (cos a, sin a, 0)
    d = (np.outer(x, [math.sin(al), -math.cos(al), 0.0]) + np.outer(y, [0.0, 0.0, -1.0])
         + np.array([math.cos(al), math.sin(al), 0.0]))
    R, a = obj.rotation, obj.semi_axes_array
    dl = (d @ R) / a
    o = (R.T @ (np.array([pose.x, pose.y, 0.0]) - obj.center)) / a
    b = dl @ o
    return b * b - (dl * dl).sum(1) * (o @ o - 1.0)


def brute_force_silhouette(scene, obj, pose, n_rays=180):
    cam = scene.camera
    al = pose.alpha
    rel = obj.center - np.array([pose.x, pose.y, 0.0])
    xc = np.array([rel @ [math.sin(al), -math.cos(al), 0.0], -rel[2],
                   rel @ [math.cos(al), math.sin(al), 0.0]])
    start = np.array([cam.fu * xc[0] / xc[2] + cam.u0, cam.fv * xc[1] / xc[2] + cam.v0])
    ang = np.linspace(0.0, 2 * np.pi, n_rays, endpoint=False)
    dirs = np.column_stack([np.cos(ang), np.sin(ang)])
    lo, hi = np.zeros(n_rays), np.full(n_rays, 4.0 * max(cam.width, cam.height))
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        hit = _ray_discriminant(scene, obj, pose, start + mid[:, None] * dirs) >= 0.0
        lo, hi = np.where(hit, mid, lo), np.where(hit, hi, mid)
    return start + (0.5 * (lo + hi))[:, None] * dirs


def contour_errors(scene, poses, render_kw, extract_kw, seeds=(None,)) -> dict:
    """:func:`epiopt.pipeline.extraction_errors` with SPLINE_SAMPLES spline samples."""
    return extraction_errors(scene, poses, render_kw, extract_kw, seeds, SPLINE_SAMPLES)


def timing(fn, repeat):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1e3 * float(np.median(times))


def compute(args) -> dict:
    scene = default_scene()
    poses = trajectory_poses(args.quick)
    seeds = (0, 1) if args.quick else (0, 1, 2, 3, 4)
    # 1. exact conic vs brute force
    brute = []
    for pose in poses:
        conics = scene.apparent_contours(pose)
        for obj, conic in zip(scene.objects, conics, strict=True):
            pts = brute_force_silhouette(scene, obj, pose)
            brute.append(float(np.max(conic.distance(pts))))
    # 2. timing
    pose = paper_poses()["initial_circular"]
    rep = 5 if args.quick else 30
    times = {f"render_ss{s}_ms": timing(lambda s=s: render(scene, pose, supersample=s), rep)
             for s in (1, 2, 4)}
    image = render(scene, pose)
    times["extract_ms"] = timing(lambda: extract_contours(image), rep)
    contours = extract_contours(image)
    times["fit_ms"] = timing(lambda: [fit_closed_bspline(c) for c in contours], rep)
    # 3. accuracy
    methods = {name: contour_errors(scene, poses, {}, kw) for name, kw in METHODS.items()}
    noise = {str(g): contour_errors(scene, poses, {"noise_sigma": g / 255.0}, {},
                                    seeds if g > 0 else (None,)) for g in NOISE_GL}
    blur = {str(b): contour_errors(scene, poses, {"blur_sigma": b}, {}) for b in BLUR}
    other = {
        "8-bit image": contour_errors(scene, poses, {"dtype": np.uint8}, {}),
        "8-bit, blur 1 px, noise 2 grey levels": contour_errors(
            scene, poses, {"dtype": np.uint8, "blur_sigma": 1.0, "noise_sigma": 2 / 255}, {},
            seeds),
        "shading 0.5 (auto: gradient peak)": contour_errors(scene, poses, {"shading": 0.5},
                                                            {}),
        "shading 0.5, mid-level forced": contour_errors(scene, poses, {"shading": 0.5},
                                                        {"level": "contour"}),
    }
    contrast = scene.objects[0].albedo - scene.background
    return {
        "scene": scene.name, "n_poses": len(poses),
        "poses": [p.as_array().tolist() for p in poses],
        "brute_force_max_px": max(brute), "brute_force_per_object_px": brute,
        "timing": times, "methods": methods, "noise": noise, "blur": blur, "other": other,
        "contrast_grey_levels": 255.0 * contrast, "seeds": list(seeds),
        "spline_samples": SPLINE_SAMPLES,
    }


# ------------------------------------------------------------------ report, plot, checks
def _table(title: str, entries: dict) -> None:
    """One accuracy table: per entry the four distances (pixels) and the N chosen."""
    keys = ("points_rms", "points_max", "spline_rms", "spline_max")
    print()
    print_table({title: "{}", "pts RMS": "{:.4f}", "pts max": "{:.4f}", "spl RMS": "{:.4f}",
                 "spl max": "{:.4f}", "N (failed)": "{}"},
                [[name, *(e.get(k) for k in keys),
                  f"{e.get('n_ctrl', '-')} ({len(e['failures'])})"]
                 for name, e in entries.items()])


def report(data: dict) -> None:
    print(f"default scene '{data['scene']}', {data['n_poses']} poses on the paper's "
          "trajectories, 2 objects each")
    print(f"\n1. exact conic vs brute-force silhouette: max distance "
          f"{data['brute_force_max_px']:.2e} px")
    t = data["timing"]
    print("\n2. time per call (median, ms): render supersample 1 / 2 / 4: "
          f"{t['render_ss1_ms']:.2f} / {t['render_ss2_ms']:.2f} / {t['render_ss4_ms']:.2f}; "
          f"extract_contours {t['extract_ms']:.2f}; fit_closed_bspline x2 {t['fit_ms']:.2f}")
    c = data["contrast_grey_levels"]
    _table("3a. refinement methods, no noise, no blur (px)", data["methods"])
    _table(f"3b. pixel noise, 8-bit grey levels (contrast {c:.0f}; {len(data['seeds'])} "
           "seeds)", {f"sigma {float(g):4.1f} gl = {float(g) / c:.4f} contrast": e
                      for g, e in data["noise"].items()})
    _table("3c. camera blur (Gaussian sigma)", {f"blur {float(b):.1f} px": e
                                                for b, e in data["blur"].items()})
    _table("3d. other images", data["other"])


#: The four error measures of the plot: key, label, marker and line style.
MEASURES = (("points_rms", "contour points, RMS", "o-"),
            ("points_max", "contour points, max", "o--"),
            ("spline_rms", "B-spline, RMS", "s-"),
            ("spline_max", "B-spline, max", "s--"))


def plot(data: dict, out) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    ax = axes[0]
    g = np.array([float(k) for k in data["noise"]])
    pos = g > 0
    for key, label, style in MEASURES:
        vals = np.array([e.get(key, np.nan) for e in data["noise"].values()])
        ax.loglog(g[pos], vals[pos], style, ms=3, label=label)
    ax.axhline(0.1, color="grey", lw=0.8, ls=":")
    ax.axhline(0.3, color="grey", lw=0.8, ls="-.")
    ax.set_xlabel("pixel noise sigma (8-bit grey levels)")
    ax.set_ylabel("distance to the exact conic (px)")
    ax.set_title("render -> extract -> B-spline, against noise")
    ax.legend(fontsize=7)
    ax = axes[1]
    b = np.array([float(k) for k in data["blur"]])
    for key, label, style in MEASURES:
        ax.plot(b, [e.get(key, np.nan) for e in data["blur"].values()], style, ms=3,
                label=label)
    ax.set_xlabel("camera blur sigma (px)")
    ax.set_title("against blur (no noise)")
    ax.set_ylim(bottom=0)
    save_figure(fig, out, "bench_contours", pdf=False)


def checks(data: dict) -> None:
    report(data)
    check(data["brute_force_max_px"] < 1e-6,
          f"exact conic vs brute force: {data['brute_force_max_px']:.2e} px >= 1e-6 px")
    d = data["noise"]["0.0"]
    check(d.get("spline_rms", 1.0) <= 0.1 and d.get("spline_max", 1.0) <= 0.3,
          f"noise-free default spline error {d.get('spline_rms')} / {d.get('spline_max')} px "
          "misses RMS <= 0.1, max <= 0.3")
    check(d.get("points_rms", 1.0) <= 0.1 and d.get("points_max", 1.0) <= 0.3,
          "noise-free default contour-point error misses RMS <= 0.1, max <= 0.3")
    for group in ("methods", "noise", "blur", "other"):
        for name, e in data[group].items():
            if group != "methods" or "default" in name:
                check(not e["failures"], f"{group} / {name}: extraction failed: "
                                         f"{e['failures'][:1]}")


if __name__ == "__main__":
    run(compute, plot, checks, __doc__)
