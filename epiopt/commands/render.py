"""Render the grey-level camera image of a scene from a planar pose, as a PNG.

The scene is a TOML file (see ``epiopt.scene``) or, without ``--scene``, the package's
default scene (the paper's football and sphere). The pose is the camera centre
``X Y`` in metres and the heading ``ALPHA_DEG`` in degrees (world frame). With
``--overlay`` the exact apparent contours are drawn in red on a colour image.
"""

from __future__ import annotations

import argparse
import math

import cv2
import numpy as np

from ..errors import EpioptError, SceneError
from ..rendering import render
from ..scene import default_scene, load_scene
from .outputs import add_overwrite_argument, check_output_file
from .poses import pose_option


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scene", metavar="FILE", default=None,
                        help="scene TOML file or shipped scene name (default: the default "
                        "scene)")
    parser.add_argument("--pose", nargs=3, type=float, required=True,
                        metavar=("X", "Y", "ALPHA_DEG"),
                        help="camera pose: centre X Y (m) and heading ALPHA_DEG (deg)")
    parser.add_argument("--out", metavar="PNG", required=True, help="output PNG file")
    parser.add_argument("--supersample", type=int, default=4,
                        help="sub-pixels per pixel side (default 4)")
    parser.add_argument("--shading", type=float, default=0.0,
                        help="Lambertian shading strength in [0, 1] (default 0: flat)")
    parser.add_argument("--blur", type=float, default=0.0, metavar="SIGMA",
                        help="Gaussian blur, pixels (default 0)")
    parser.add_argument("--noise", type=float, default=0.0, metavar="SIGMA",
                        help="pixel noise standard deviation, 8-bit grey levels (default 0)")
    parser.add_argument("--seed", type=int, default=None, help="seed of the noise")
    parser.add_argument("--overlay", action="store_true",
                        help="draw the exact apparent contours in red")
    add_overwrite_argument(parser)


def run(args: argparse.Namespace) -> int:
    scene = default_scene() if args.scene is None else load_scene(args.scene)
    pose = pose_option(args.pose, "--pose")
    if not (math.isfinite(args.noise) and 0.0 <= args.noise <= 255.0):
        raise EpioptError(f"--noise must be a grey-level standard deviation in [0, 255] "
                          f"(8-bit levels), got {args.noise:g}")
    out = check_output_file(args.out, "--out", (".png",), overwrite=args.overwrite)
    image = render(scene, pose, supersample=args.supersample, shading=args.shading,
                   blur_sigma=args.blur, noise_sigma=args.noise / 255.0, seed=args.seed,
                   dtype=np.uint8)
    try:
        vis = scene.visibility(pose)
        views, problems = vis.objects, vis.problems
    except SceneError as exc:  # an object behind the camera: rendered without it
        views, problems = [], [str(exc)]
    if args.overlay:
        image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
        for view in views:
            pts = np.round(view.conic.sample(360) * 16).astype(np.int32)
            cv2.polylines(image, [pts], True, (0, 0, 255), 1, cv2.LINE_AA, shift=4)
    # encoded by OpenCV, written by Python: a failure is one epiopt error, never an
    # OpenCV warning line
    ok, png = cv2.imencode(".png", image)
    try:
        if not ok:
            raise OSError("the image could not be encoded as PNG")
        out.write_bytes(png.tobytes())
    except OSError as exc:
        raise EpioptError(f"--out: could not write {str(out)!r}: "
                          f"{getattr(exc, 'strerror', None) or exc}") from None
    print(f"wrote {out} ({scene.camera.width}x{scene.camera.height}, {len(scene.objects)} "
          f"object(s))")
    for problem in problems:
        print(f"warning: {problem}")
    return 0
