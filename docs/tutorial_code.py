"""The code of the tutorial (``tutorial.rst`` shows it piece by piece).

``conf.py`` runs :func:`main` once per documentation build, so every picture of the
tutorial is what this code makes (about 10 s on one core). Run it by hand with
``python docs/tutorial_code.py OUT_DIR``.
"""

from __future__ import annotations

import sys
from pathlib import Path

# [scene-file]
SCENE = """\
name = "tutorial"
description = "a football and a ball on the floor, 0.42 m below the camera"

[camera]            # pixels; the paper gives only the principal point
fu = 400.0
fv = 400.0
u0 = 160.0
v0 = 120.0
width = 320
height = 240

[[objects]]         # metres, world frame: X, Y on the floor plane, Z up
kind = "ellipsoid"
name = "football"
center = [-0.6217, 0.5035, -0.335]
semi_axes = [0.14, 0.085, 0.085]
yaw_deg = -50.0     # no mirror plane in the scene (see the README, degeneracies)

[[objects]]
kind = "sphere"
name = "ball"
center = [-0.7518, 0.2736, -0.33]
radius = 0.09
"""
# [/scene-file]

# [scenario-file]
SCENARIO = """\
[scenario]
name = "tutorial-run"
scene = "scene.toml"              # the scene file above, next to this file

[servo]
initial = [1.0, -1.732, 120.0]    # x (m), y (m), heading (deg)
desired = [1.0, 0.0, 180.0]
radius = "unknown"                # translation, then the unknown-radius phase
measurement = "contours"          # exact contours -> B-splines -> estimator, each frame
frame_rate_hz = 2.5
duration_s = 300.0
lambda_t = 30.0
lambda_r = 50.0
lambda_a = 10.0
r_hat0 = 2.0
tol_position_m = 0.01             # "converged": within 1 cm and 0.5 deg of the goal
tol_heading_deg = 0.5
"""
# [/scenario-file]


def main(out: str | Path) -> dict:
    """Make the tutorial's files and pictures in ``out``; return what it printed."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    printed: dict = {}
    # [load-render]
    import matplotlib.pyplot as plt

    from epiopt import PlanarPose
    from epiopt.rendering import render
    from epiopt.scene import load_scene

    (out / "scene.toml").write_text(SCENE)
    scene = load_scene(out / "scene.toml")
    actual = PlanarPose.from_degrees(1.0, -1.732, 120.0)    # x (m), y (m), heading (deg)
    desired = PlanarPose.from_degrees(1.0, 0.0, 180.0)
    image_a, image_d = render(scene, actual), render(scene, desired)   # grey, [0, 1]

    fig, axes = plt.subplots(1, 2, figsize=(8, 3), constrained_layout=True)
    for ax, image, title in zip(axes, (image_a, image_d), ("actual", "desired")):
        ax.imshow(image, cmap="gray", vmin=0, vmax=1)
        ax.set_title(f"{title} view (320 x 240 px)")
        ax.set_xlabel("u (px)")
        ax.set_ylabel("v (px)")
    fig.savefig(out / "views.png", dpi=80)
    plt.close(fig)
    # [/load-render]

    # [estimate]
    from epiopt import geometry
    from epiopt.contours import fit_closed_bspline
    from epiopt.estimation import EpipoleEstimator
    from epiopt.imaging import extract_contours, match_contours
    from epiopt.plotting.estimate import estimate_overlay, save_estimate_plot

    views = [extract_contours(image) for image in (image_a, image_d)]
    pairs = match_contours(*views)                      # left-to-right order
    splines_a = [fit_closed_bspline(views[0][i]) for i, _ in pairs]
    splines_d = [fit_closed_bspline(views[1][j]) for _, j in pairs]

    estimator = EpipoleEstimator(n_objects=2)           # built once, solved many times
    result = estimator.solve(splines_a, splines_d, scene.camera.principal_point)
    truth = geometry.inverse_displacements(scene.camera, actual, desired)
    print(result.success, result.rho_a, result.rho_d)   # 1/pixel
    print(truth)

    overlay = estimate_overlay(result, splines_a, splines_d, images=(image_a, image_d),
                               truth=truth)
    save_estimate_plot(overlay, out / "estimate.png", dpi=80)
    # [/estimate]
    printed["estimate"] = (bool(result.success), float(result.rho_a), float(result.rho_d))
    printed["truth"] = tuple(float(t) for t in truth)

    # [servo]
    from epiopt.plotting.servo import plot_trajectory
    from epiopt.scenario import load_scenario
    from epiopt.simulation import simulate

    (out / "run.toml").write_text(SCENARIO)
    run = simulate(load_scenario(out / "run.toml"))
    print(run.converged, run.position_error_m, run.orientation_error_deg)  # m, deg
    print(run.time_to_converge_s, run.phase_switch_s)                      # s

    ax = plot_trajectory(run, scene=scene)
    ax.figure.savefig(out / "run.png", dpi=80)
    plt.close(ax.figure)
    # [/servo]
    printed["servo"] = (bool(run.converged), float(run.position_error_m),
                        float(run.orientation_error_deg), run.time_to_converge_s)
    return printed


if __name__ == "__main__":
    print(main(sys.argv[1] if len(sys.argv) > 1 else "tutorial-out"))
