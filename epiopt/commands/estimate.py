"""Estimate the epipoles of an actual and a desired view from apparent contours.

Two kinds of input:

  --scene FILE --actual X Y ALPHA_DEG --desired X Y ALPHA_DEG
      views of a scene file (or a shipped scene name such as "default"); the contours
      are rendered and extracted (--source image, the default) or the exact conics
      (--source exact: the B-spline fitted to dense samples of the exact apparent
      contour). Poses in metres and degrees (world frame of epiopt.geometry). The true
      epipoles are reported too.
  --images ACTUAL.png DESIRED.png --principal-point U0 V0
      two photographs (or rendered images) of the same objects, same camera; the
      objects are segmented (--threshold) and matched between the views.

Methods: nlp (default; the package's form, homogeneous epipoles), grid (grid
search), paper-eq9 (the paper's symmetric form, p = 1), paper-eq11 (the paper's
general form). --calibrated uses the focal length (the scene's camera, or --focal FU
for images). --noise adds Gaussian noise (pixels) to every contour point before the
B-spline fit. --estimate-horizon first estimates the image row v0 of the horizon (where
both epipoles lie) from the two views and uses it: a v0 off by 2 px moves the
uncalibrated epipoles by degrees (the JSON's "horizon"). --estimate-column, with
--symmetric, estimates the principal column u0 the same way (views on a circle about the
objects: a shifted u0 breaks their symmetry; the JSON's "principal_column").

Output: a short summary, or with --json one JSON object (rho_a, rho_d in 1/pixel,
m_a, m_s, e_a, e_d as pixel pairs or null at infinity, success, reason, time_s, and
the details). --plot OUT.png draws both views with the contours, the epipolar tangents
and the epipoles. Exit status: 0 for a usable estimate, 1 when the estimate failed
(success false, with a reason), 2 for bad input.

Examples:
  epiopt estimate --scene default --actual 1 -1.732 120 --desired 1 0 180
  epiopt estimate --scene default --actual 2 -2 135 --desired 1 0 180 --source exact --json
  epiopt estimate --images a.png d.png --principal-point 160 120 --plot views.png
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ContourError, EpioptError, EstimationError
from ..geometry import baseline_angle_error, check_principal_point
from ..jsonio import to_jsonable
from .outputs import add_overwrite_argument, check_output_file, plot_suffixes
from .poses import pose_option

__all__ = [
    "EXACT_N_CTRL",
    "METHOD_CHOICES",
    "EstimateInputs",
    "add_arguments",
    "baseline_error_deg",
    "estimate",
    "format_summary",
    "prepare_inputs",
    "run",
]

#: ``--method`` values and the estimator they select: (method, symmetric).
METHOD_CHOICES = {
    "nlp": ("nlp", False),
    "grid": ("grid", False),
    "paper-eq9": ("paper", True),
    "paper-eq11": ("paper", False),
}

#: Control points of the ``--source exact`` B-splines unless ``--n-ctrl`` is given
#: (fit residual about 3e-5 px for the default scene's contours; the automatic rule of
#: :func:`epiopt.contours.choose_n_ctrl` stops at 0.02 px, which costs ~0.05 deg).
EXACT_N_CTRL = 32


# --------------------------------------------------------------------------- arguments
def _finite(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be finite: {text!r}")
    return v


def _nonneg(text: str) -> float:
    v = _finite(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0: {text!r}")
    return v


def _positive(text: str) -> float:
    v = _finite(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0: {text!r}")
    return v


def _theta_sign(text: str) -> int:
    if text.strip() in ("+1", "1", "+"):
        return 1
    if text.strip() in ("-1", "-"):
        return -1
    raise argparse.ArgumentTypeError(f"must be +1 or -1: {text!r}")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    src = parser.add_argument_group("input (a scene and two poses, or two images)")
    what = src.add_mutually_exclusive_group()
    what.add_argument("--scene", metavar="FILE",
                      help="scene TOML file, or a shipped scene name (default, circular); "
                      "the default scene when neither --scene nor --images is given")
    what.add_argument("--images", nargs=2, metavar=("ACTUAL", "DESIRED"),
                      help="actual and desired images (PNG, JPEG, ...) of the same camera")
    src.add_argument("--actual", nargs=3, type=_finite, metavar=("X", "Y", "ALPHA_DEG"),
                     help="actual camera pose (metres, metres, degrees); with --scene")
    src.add_argument("--desired", nargs=3, type=_finite, metavar=("X", "Y", "ALPHA_DEG"),
                     help="desired camera pose; with --scene")
    src.add_argument("--source", choices=("image", "exact"), default="image",
                     help="with --scene: render and extract the contours (image, default) "
                     "or use the exact conics (exact)")
    src.add_argument("--principal-point", nargs=2, type=_finite, metavar=("U0", "V0"),
                     help="principal point in pixels; required with --images")
    src.add_argument("--focal", type=_positive, metavar="FU",
                     help="focal length fu in pixels (with --images for --calibrated; with "
                     "--scene it replaces the camera's)")
    src.add_argument("--threshold", type=_finite, metavar="T",
                     help="segmentation threshold, grey level in [0, 1] (8- and 16-bit "
                     "images are scaled to [0, 1]; default: Otsu's)")
    src.add_argument("--noise", type=_nonneg, default=0.0, metavar="SIGMA",
                     help="Gaussian noise (pixels) added to every contour point before the "
                     "B-spline fit (default: %(default)s)")
    src.add_argument("--image-noise", type=_nonneg, default=0.0, metavar="SIGMA",
                     help="with --source image: Gaussian noise of the rendered grey levels, "
                     "[0, 1] scale (default: %(default)s)")
    src.add_argument("--seed", type=int, default=None, help="random seed of the noise")
    src.add_argument("--n-ctrl", type=int, default=None, metavar="N",
                     help="control points of every B-spline contour (default: "
                     f"{EXACT_N_CTRL} for --source exact, otherwise chosen from the data)")
    est = parser.add_argument_group("estimator")
    est.add_argument("--method", choices=tuple(METHOD_CHOICES), default="nlp",
                     help="estimator (default: %(default)s)")
    est.add_argument("--calibrated", action="store_true",
                     help="use the known focal length (the scene's camera, or --focal)")
    est.add_argument("--symmetric", action="store_true",
                     help="assume the symmetric configuration p = 1 (Fig. 3) with nlp or "
                     "grid (paper-eq9 implies it)")
    est.add_argument("--grid-resolution", type=_positive, default=0.25, metavar="DEG",
                     help="grid step of --method grid, degrees (default: %(default)s)")
    est.add_argument("--estimate-horizon", action="store_true",
                     help="estimate the horizon row v0 from the two views first and use it "
                     "(epiopt.estimation.horizon: the calibrated variant at the focal length, "
                     "so it needs --focal with --images, and two objects or more)")
    est.add_argument("--estimate-column", action="store_true",
                     help="estimate the principal column u0 from the two views first and use "
                     "it (epiopt.estimation.horizon: the symmetric variant, so it needs "
                     "--symmetric or --method paper-eq9)")
    pri = parser.add_argument_group("priors and verdict (the same as epiopt.estimation.Prior)")
    pri.add_argument("--focal-range", nargs=2, type=_positive, metavar=("LO", "HI"),
                     help="the focal length lies in [LO, HI] pixels: minima implying another "
                     "are discarded")
    pri.add_argument("--theta-sign", type=_theta_sign, metavar="+1|-1",
                     help="the sign of the rotation alpha_d - alpha_a (for example from "
                     "odometry): minima of the other sign are discarded")
    pri.add_argument("--previous", nargs=2, type=_finite, metavar=("RHO_A", "RHO_D"),
                     help="a previous estimate (1/pixel): among candidates that the images do "
                     "not tell apart, the nearest one is chosen")
    pri.add_argument("--accept-ambiguous", action="store_true",
                     help="return the best candidate of an ambiguous estimate (still flagged "
                     "ambiguous, exit status 0) instead of failing (exit status 1)")
    out = parser.add_argument_group("output")
    out.add_argument("--json", action="store_true", help="print one JSON object")
    out.add_argument("--plot", metavar="OUT.png",
                     help="draw both views with contours, tangents and epipoles (the "
                     "format from the file extension: .png, .pdf, .svg, ...)")
    add_overwrite_argument(out)


# --------------------------------------------------------------------------- compute
#: The error measure of the issue and the benchmarks (kept under this name for scripts).
baseline_error_deg = baseline_angle_error


@dataclass
class EstimateInputs:
    """The contours and camera data of one ``epiopt estimate`` run.

    Attributes
    ----------
    splines_a, splines_d : list of ClosedBSpline
        Corresponding contours (pixels), one per object.
    principal_point : (float, float)
        Pixels.
    image_size : (int, int)
        ``(width, height)``, pixels.
    focal : float or None
        The focal length passed to the estimator (pixels).
    camera_fu : float or None
        The focal length of the camera when known (scene input or ``--focal``), for the
        baseline-angle error.
    images : tuple or None
        The two grey images (image input, or rendered).
    truth : dict or None
        With scene input: the true ``rho_a``, ``rho_d`` (1/pixel), ``e_a``, ``e_d``.
    info : dict
        What was done (source, numbers of points and control points, noise).
    """

    splines_a: list
    splines_d: list
    principal_point: tuple[float, float]
    image_size: tuple[int, int]
    focal: float | None
    camera_fu: float | None
    images: tuple | None = None
    truth: dict | None = None
    info: dict = field(default_factory=dict)

    @property
    def image_shapes(self):
        if self.images is None:
            return None
        return (np.shape(self.images[0]), np.shape(self.images[1]))


def _pose(values, what: str):
    if values is None:
        raise EpioptError(f"estimating from a scene needs --{what} X Y ALPHA_DEG "
                          "(metres, metres, degrees), or give --images")
    return pose_option(values, f"--{what}")


def _read_image(path: str) -> np.ndarray:
    import cv2

    p = Path(path)
    if p.is_dir():
        raise EpioptError(f"image file {path!r} is a folder, not an image file")
    if not p.is_file():
        raise EpioptError(f"image file {path!r} does not exist")
    img = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
    if img is None or img.size == 0:
        raise EpioptError(f"cannot read image {path!r} (not an image file OpenCV can decode)")
    return img


def prepare_inputs(args: argparse.Namespace) -> EstimateInputs:
    """Build the contours of both views from the command-line options.

    The two-view pipeline of :mod:`epiopt.pipeline`: exact conics or rendered images of
    a scene (:func:`~epiopt.pipeline.two_view_contours`), or two image files
    (:func:`~epiopt.pipeline.match_images`); then the point noise and the B-spline fit
    (:meth:`~epiopt.pipeline.TwoViewContours.fit`). With ``--seed`` the random numbers
    are drawn in a fixed order: the two render seeds (image source), then the noise of
    the actual view's points, then the desired view's.

    Raises
    ------
    EpioptError
        for missing or inconsistent options, unreadable files, images of different
        sizes, or contours that cannot be extracted or fitted.
    """
    from ..estimation.inputs import check_image_shapes
    from ..pipeline import NoContourError, TwoViewContours, match_images, two_view_contours

    rng = np.random.default_rng(args.seed)
    if args.n_ctrl is not None and args.n_ctrl < 4:
        raise EpioptError(f"--n-ctrl must be at least 4, got {args.n_ctrl}")
    info: dict[str, Any] = {"noise_px": args.noise, "seed": args.seed}
    extract = {} if args.threshold is None else {"threshold": args.threshold}
    if args.images is None:
        from ..geometry import inverse_displacements
        from ..scene import load_scene

        if args.principal_point is not None:
            raise EpioptError("--principal-point is for --images; a scene's camera has its "
                              "own")
        scene = load_scene(args.scene or "default")
        cam = scene.camera
        pose_a, pose_d = _pose(args.actual, "actual"), _pose(args.desired, "desired")
        rho_true = inverse_displacements(cam, pose_a, pose_d)
        pp = cam.principal_point
        truth = {"rho_a": rho_true[0], "rho_d": rho_true[1],
                 "e_a": None if rho_true[0] == 0 or not math.isfinite(rho_true[0])
                 else [pp[0] + 1.0 / rho_true[0], pp[1]],
                 "e_d": None if rho_true[1] == 0 or not math.isfinite(rho_true[1])
                 else [pp[0] + 1.0 / rho_true[1], pp[1]]}
        info.update(scene=str(args.scene or "default"), source=args.source,
                    actual=list(args.actual), desired=list(args.desired))
        if args.source == "exact":
            if args.image_noise:
                raise EpioptError("--image-noise needs --source image")
            # the B-splines are fitted to epiopt.pipeline.EXACT_SAMPLES samples per conic
            views = two_view_contours(scene, pose_a, pose_d, "exact")
        else:
            seeds = rng.integers(0, 2**31 - 1, size=2)
            try:
                views = two_view_contours(scene, pose_a, pose_d, "image",
                                          seeds=(int(seeds[0]), int(seeds[1])),
                                          render_options={"noise_sigma": args.image_noise},
                                          extract_options=extract)
            except NoContourError as exc:
                raise ContourError(f"{exc} (try --threshold)") from None
            views.info["image_noise"] = args.image_noise
        fu = args.focal if args.focal is not None else cam.fu
        size = (cam.width, cam.height)
        camera_fu = fu
    else:
        if args.actual is not None or args.desired is not None:
            raise EpioptError("--actual and --desired are for --scene (poses of a scene)")
        if args.source != "image":
            raise EpioptError("--source exact needs --scene (exact contours come from a scene)")
        if args.image_noise:
            raise EpioptError("--image-noise is for rendered images (--scene)")
        if args.principal_point is None:
            raise EpioptError("--images needs --principal-point U0 V0 (pixels)")
        img_a, img_d = _read_image(args.images[0]), _read_image(args.images[1])
        check_image_shapes((img_a.shape, img_d.shape))
        try:
            pp = check_principal_point(args.principal_point,
                                       (int(img_a.shape[1]), int(img_a.shape[0])))
        except EpioptError as exc:
            raise EpioptError(f"--principal-point: {exc}") from None
        try:
            pa, pd, more = match_images(img_a, img_d, extract_options=extract)
        except NoContourError as exc:
            raise ContourError(f"{exc} (try --threshold)") from None
        views = TwoViewContours(pa, pd, (img_a, img_d),
                                {**more, "images": list(args.images), "source": "images"})
        truth = None
        fu = args.focal
        camera_fu = args.focal
        size = (int(img_a.shape[1]), int(img_a.shape[0]))
    n_ctrl = args.n_ctrl
    if n_ctrl is None and args.images is None and args.source == "exact":
        n_ctrl = EXACT_N_CTRL
    fitted = views.fit(n_ctrl, noise_px=args.noise, rng=rng)
    info.update(fitted.info)
    if args.calibrated and fu is None:
        raise EstimationError("--calibrated needs the focal length: give --focal FU (pixels)")
    focal = fu if (args.calibrated or args.focal is not None) else None
    return EstimateInputs(fitted.splines_a, fitted.splines_d, (float(pp[0]), float(pp[1])),
                          size, focal, camera_fu, fitted.images, truth, info)


def _estimator(args: argparse.Namespace, n_objects: int):
    from ..estimation import EpipoleEstimator, EstimatorOptions

    method, symmetric = METHOD_CHOICES[args.method]
    if method == "paper":
        if args.calibrated:
            raise EstimationError(f"--method {args.method}: the paper's forms do not use the "
                                  "focal length; use --method nlp with --calibrated")
        if args.symmetric and not symmetric:
            raise EstimationError("--symmetric with --method paper-eq11: use paper-eq9 (the "
                                  "paper's symmetric form)")
    symmetric = symmetric or args.symmetric
    if args.calibrated and symmetric:
        raise EstimationError("--calibrated and the symmetric form (--symmetric or paper-eq9) "
                              "exclude each other: the symmetric form has no focal length")
    options = EstimatorOptions(grid_resolution=args.grid_resolution,
                               accept_ambiguous=bool(args.accept_ambiguous))
    return EpipoleEstimator(n_objects, method=method, calibrated=args.calibrated,
                            symmetric=symmetric, options=options)


def _prior(args: argparse.Namespace):
    """The :class:`~epiopt.estimation.Prior` of the options, or None."""
    from ..estimation import Prior

    if args.focal_range is None and args.theta_sign is None and args.previous is None:
        return None
    lo_hi = tuple(args.focal_range) if args.focal_range is not None else None
    if lo_hi is not None and lo_hi[0] > lo_hi[1]:
        raise EstimationError(f"--focal-range LO HI needs LO <= HI, got {lo_hi[0]:g} "
                              f"{lo_hi[1]:g}")
    prev = tuple(args.previous) if args.previous is not None else None
    return Prior(theta_sign=args.theta_sign, focal_range=lo_hi, previous=prev)


def _horizon(inputs: EstimateInputs, est):
    """``--estimate-horizon``: the horizon row from the two views (the calibrated variant
    at the focal length of the scene or of ``--focal``: ``est`` itself when it is that)."""
    from ..estimation import EpipoleEstimator, estimate_horizon

    fu = inputs.focal if inputs.focal is not None else inputs.camera_fu
    if fu is None:
        raise EstimationError("--estimate-horizon needs the focal length: give --focal FU "
                              "(pixels)")
    if not (est.calibrated and est.method == "nlp"):
        est = EpipoleEstimator(len(inputs.splines_a), calibrated=True)
    return estimate_horizon(est, inputs.splines_a, inputs.splines_d, inputs.principal_point,
                            focal=fu, image_shapes=inputs.image_shapes)


def _column(inputs: EstimateInputs, est, principal_point):
    """``--estimate-column``: the principal column from the two views (the symmetric
    variant: ``est`` itself when it is the package's symmetric NLP)."""
    from ..estimation import EpipoleEstimator, estimate_principal_column

    if not getattr(est, "symmetric", False):
        raise EstimationError("--estimate-column needs the symmetric variant: give "
                              "--symmetric (or --method paper-eq9); the other variants take "
                              "a shifted u0 for a yaw of the camera")
    if est.method != "nlp":
        est = EpipoleEstimator(len(inputs.splines_a), symmetric=True)
    return estimate_principal_column(est, inputs.splines_a, inputs.splines_d, principal_point,
                                     image_shapes=inputs.image_shapes)


def estimate(args: argparse.Namespace) -> tuple[Any, EstimateInputs, dict]:
    """Run one estimate from parsed options.

    Returns
    -------
    (result, inputs, payload)
        The :class:`~epiopt.estimation.EstimationResult`, the :class:`EstimateInputs`
        and the JSON-ready payload (``result.to_dict()`` with the inputs and, for scene
        input, the truth and the baseline-angle errors).
    """
    inputs = prepare_inputs(args)
    est = _estimator(args, len(inputs.splines_a))
    horizon = _horizon(inputs, est) if args.estimate_horizon else None
    pp = inputs.principal_point
    if horizon is not None and horizon.success:
        pp = (pp[0], horizon.v0)
    column = _column(inputs, est, pp) if args.estimate_column else None
    if column is not None and column.success:
        pp = (column.u0, pp[1])
    result = est.solve(inputs.splines_a, inputs.splines_d, pp,
                       focal=inputs.focal, image_shapes=inputs.image_shapes,
                       prior=_prior(args))
    payload = result.to_dict()
    payload["input"] = {**inputs.info, "method": args.method,
                        "calibrated": bool(args.calibrated), "focal": inputs.focal,
                        "principal_point": list(inputs.principal_point),
                        "image_size": list(inputs.image_size),
                        "n_objects": len(inputs.splines_a)}
    if horizon is not None:
        payload["horizon"] = horizon.to_dict()
    if column is not None:
        payload["principal_column"] = column.to_dict()
    if inputs.truth is not None:
        truth = dict(inputs.truth)
        fu = inputs.camera_fu
        truth["error_deg"] = {
            "a": baseline_error_deg(result.rho_a, truth["rho_a"], fu),
            "d": baseline_error_deg(result.rho_d, truth["rho_d"], fu),
        }
        payload["truth"] = truth
    return result, inputs, to_jsonable(payload)


def _fmt_epipole(e, rho) -> str:
    if rho is None:
        return "unknown"
    if e is None:
        return "at infinity"
    return f"({e[0]:.2f}, {e[1]:.2f}) px"


def format_summary(payload: dict) -> str:
    """A short human-readable summary of an estimate payload (see :func:`estimate`)."""
    inp = payload.get("input", {})
    src = inp.get("source", "?")
    n_ctrl = inp.get("n_ctrl")
    lines = [f"epiopt estimate: method {inp.get('method')} ({payload.get('variant')} variant), "
             f"{inp.get('n_objects')} object(s), contours from {src}"
             + (f", B-splines with {n_ctrl[0]} / {n_ctrl[1]} control points" if n_ctrl
                else "")]

    def num(x, fmt):
        return "n/a" if x is None else format(x, fmt)

    for view, name in (("a", "actual"), ("d", "desired")):
        rho = payload.get("rho_" + view)
        lines.append(f"  {name:7s} view: e_{view} {_fmt_epipole(payload.get('e_' + view), rho)}"
                     f"   rho_{view} = {num(rho, '.6g')} 1/px")
    lines.append(f"  m_a = {num(payload.get('m_a'), '.6g')} 1/px   "
                 f"m_s = {num(payload.get('m_s'), '.6g')} 1/px")
    if payload.get("variant") == "general":
        f = payload.get("focal_implied")
        lines.append("  implied focal length: "
                     + ("undetermined" if f is None else "imaginary (no real camera fits)"
                        if f < 0 else f"{f:.4g} px"))
    for key, what, x in (("horizon", "horizon row", "v0"),
                         ("principal_column", "principal column", "u0")):
        est = payload.get(key)
        if est is not None:
            lines.append(f"  {what}: {x} = {est[x]:.2f} +- {est['std_px']:.2g} px, estimated "
                         f"(given {est[x + '_given']:.2f} px)" if est["success"] else
                         f"  {what} not estimated ({est['reason']}); the given "
                         f"{x} = {est[x + '_given']:.2f} px is used")
    std = payload.get("std_deg") or [None, None]
    if std[0] is not None:
        lines.append(f"  uncertainty: baseline direction +- {num(std[0], '.3g')} deg (a), "
                     f"+- {num(std[1], '.3g')} deg (d), one standard deviation; chi2 = "
                     f"{num(payload.get('chi2'), '.3g')} ({payload.get('dof')} dof)")
    theta = payload.get("theta_deg")
    if theta is not None:
        chosen = [m for m in payload.get("minima", []) if m.get("rho_a") == payload.get("rho_a")]
        orient = (chosen[0].get("orientation") or {}) if chosen else {}
        with_fu = f" (reconstructed with fu = {orient['focal']:.4g} px)" if "focal" in orient \
            else ""
        lines.append(f"  relative rotation alpha_d - alpha_a: {theta:.4g} deg{with_fu}")
    cands = payload.get("candidates", [])
    if len(cands) > 1:
        minima = payload.get("minima", [])
        for i in cands:
            m = minima[i]
            lines.append(f"  candidate: rho = ({num(m.get('rho_a'), '.6g')}, "
                         f"{num(m.get('rho_d'), '.6g')}) 1/px, chi2 {num(m.get('chi2'), '.3g')}")
    n_run = sum(1 for s in payload.get("starts", []) if s.get("status") != "screened")
    status = "success" if payload.get("success") else "FAILED"
    lines.append(f"  {status}: {n_run} start(s) run, {len(payload.get('minima', []))} distinct "
                 f"minimum/minima, {num(payload.get('time_s'), '.3f')} s"
                 + ("; AMBIGUOUS" if payload.get("ambiguous") else ""))
    if payload.get("reason"):
        lines.append(f"  reason: {payload['reason']}")
    truth = payload.get("truth")
    if truth:
        err = truth.get("error_deg", {})
        lines.append(f"  truth: e_a {_fmt_epipole(truth.get('e_a'), truth.get('rho_a'))}, "
                     f"e_d {_fmt_epipole(truth.get('e_d'), truth.get('rho_d'))}; baseline "
                     f"angle error {num(err.get('a'), '.3g')} deg (a), "
                     f"{num(err.get('d'), '.3g')} deg (d)")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    if args.plot:
        check_output_file(args.plot, "--plot", plot_suffixes(), overwrite=args.overwrite)
    result, inputs, payload = estimate(args)
    if args.plot:
        from ..plotting.estimate import estimate_overlay, save_estimate_plot

        truth = None
        if inputs.truth is not None:
            truth = (inputs.truth["rho_a"], inputs.truth["rho_d"])
        overlay = estimate_overlay(result, inputs.splines_a, inputs.splines_d,
                                   image_size=inputs.image_size, images=inputs.images,
                                   truth=truth)
        path = save_estimate_plot(overlay, args.plot)
        payload["plot"] = str(path)
    if args.json:
        print(json.dumps(payload, allow_nan=False))
    else:
        print(format_summary(payload))
        if args.plot:
            print(f"  plot: {args.plot}")
    return 0 if result.success else 1
