"""The two-view pipeline: scene -> contour points of both views -> paired B-spline contours.

Stages (each a function, usable on its own)
    :func:`exact_points`
        Samples of the exact apparent contours of a scene at a pose, in the scene's
        object order (pixels).
    :func:`image_contours`
        The rendered image of a pose (:func:`epiopt.rendering.render`) and its sub-pixel
        contours (:func:`epiopt.imaging.extract_contours`), options passed through.
    :func:`match_images`
        Extract the contours of two images and pair them
        (:func:`epiopt.imaging.match_contours`, the paper's "simple procedure"): both
        point lists in corresponding order and what was found.
    :func:`scene_order`
        With a scene known, which object each extracted contour shows (nearest exact
        conic centre): the correspondence without the matching rule.
    :func:`contour_errors`, :func:`extraction_errors`
        How far contour points are from the exact conics; the same for rendered and
        extracted contours and their B-splines over poses and rendering options.
    :func:`view_margins`
        How far the objects are from leaving the image, and from each other, at poses.
    :func:`perturb_points`, :func:`fit_splines`
        Gaussian noise on contour points; closed B-splines of one view
        (:func:`epiopt.contours.fit_closed_bspline`), errors naming the view and contour.
One call
    :func:`two_view_contours` (points, :class:`TwoViewContours`) and
    :func:`two_view_splines` (B-splines, :class:`TwoViewSplines`) for a scene and a pose
    pair, from the exact conics (``source="exact"``) or from rendered images
    (``source="image"``).
Per frame
    :class:`ReferenceContours`: the desired view computed once, each actual view matched
    to it (the servo loop's measurement).

Pixels throughout; poses in the world frame of :mod:`epiopt.geometry`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import partial
from typing import Any

import numpy as np

from .contours import ClosedBSpline, fit_closed_bspline
from .errors import ContourError, EpioptError
from .geometry import PlanarPose
from .imaging import EDGE_NOISE_PX, Contours, extract_contours, match_contours
from .rendering import render
from .scene import Scene

__all__ = [
    "EXACT_SAMPLES",
    "NoContourError",
    "ReferenceContours",
    "TwoViewContours",
    "TwoViewSplines",
    "contour_errors",
    "exact_points",
    "extraction_errors",
    "fit_splines",
    "image_contours",
    "match_images",
    "perturb_points",
    "scene_order",
    "two_view_contours",
    "two_view_splines",
    "view_margins",
]

#: Samples of each exact conic that the exact-source B-splines are fitted to.
EXACT_SAMPLES = 512

#: View names used in messages and in the ``view`` arguments.
VIEWS = ("actual", "desired")


class NoContourError(ContourError):
    """No object contour was found in one of the images.

    Attributes
    ----------
    view : str
        ``"actual"`` or ``"desired"``.
    """

    def __init__(self, view: str) -> None:
        super().__init__(f"no object contour found in the {view} image")
        self.view = view


# --------------------------------------------------------------------------- stages
def exact_points(scene: Scene, pose: PlanarPose, n_samples: int = EXACT_SAMPLES, *,
                 check_visible: bool = False, margin: float = 1.0,
                 min_gap: float = 2.0) -> list[np.ndarray]:
    """Samples of the exact apparent contours, in the scene's object order.

    Parameters
    ----------
    scene : Scene
    pose : PlanarPose
    n_samples : int
        Points per contour (:meth:`epiopt.scene.Conic.sample`).
    check_visible : bool
        Require every object fully in the image and apart
        (:meth:`epiopt.scene.Scene.check_visible` with ``margin`` and ``min_gap``, pixels).

    Returns
    -------
    list of ndarray, shape (n_samples, 2)
        Pixels.

    Raises
    ------
    SceneError
        for an object behind the camera, or one not visible with ``check_visible``.
    """
    if check_visible:
        conics = scene.check_visible(pose, margin=margin, min_gap=min_gap)
    else:
        conics = scene.apparent_contours(pose)
    return [c.sample(n_samples) for c in conics]


def image_contours(scene: Scene, pose: PlanarPose, *, seed=None,
                   render_options: Mapping[str, Any] | None = None,
                   extract_options: Mapping[str, Any] | None = None,
                   view: str | None = None) -> tuple[np.ndarray, Contours]:
    """The rendered image of a pose and the contours extracted from it.

    Parameters
    ----------
    scene : Scene
    pose : PlanarPose
    seed : int or numpy Generator, optional
        Seed of the image noise (``render_options["noise_sigma"]``).
    render_options : mapping, optional
        Keyword arguments of :func:`epiopt.rendering.render` (``supersample``,
        ``noise_sigma``, ...), except ``seed``.
    extract_options : mapping, optional
        Keyword arguments of :func:`epiopt.imaging.extract_contours` (``threshold``,
        ``expected``, ...).
    view : str, optional
        The view's name (``"actual"``, ``"desired"``): extraction errors start with
        ``"<view> image: "``.

    Returns
    -------
    (ndarray, Contours)
        The grey image (H x W) and its contours, left to right.
    """
    image = render(scene, pose, **dict(render_options or {}), seed=seed)
    if view is None:
        return image, extract_contours(image, **dict(extract_options or {}))
    return image, _extract(image, view, extract_options)


def _extract(image, view: str, options: Mapping[str, Any] | None) -> Contours:
    """:func:`epiopt.imaging.extract_contours`, its errors naming the view."""
    try:
        return extract_contours(image, **dict(options or {}))
    except ContourError as exc:
        raise ContourError(f"{view} image: {exc}") from None


def match_images(image_a, image_d, *, rule: str = "order",
                 extract_options: Mapping[str, Any] | None = None,
                 ) -> tuple[list[np.ndarray], list[np.ndarray], dict]:
    """Extract the contours of two images and pair them.

    Parameters
    ----------
    image_a, image_d : array_like
        The actual and desired images (grey or BGR; see
        :func:`epiopt.imaging.extract_contours`).
    rule : {"order", "area"}
        The pairing rule of :func:`epiopt.imaging.match_contours`.
    extract_options : mapping, optional
        Keyword arguments of :func:`epiopt.imaging.extract_contours`, both images.

    Returns
    -------
    (points_a, points_d, info)
        The paired contours (pixels) in the actual view's left-to-right order, and
        ``info = {"contours_found": [n_a, n_d], "pairs": [[i_a, i_d], ...]}``.

    Raises
    ------
    NoContourError
        when an image has no object contour (the error names it).
    ContourError
        when the contours of an image cannot be extracted (the message starts with
        ``"actual image: "`` or ``"desired image: "``) or cannot be paired.
    """
    ca = _extract(image_a, "actual", extract_options)
    cd = _extract(image_d, "desired", extract_options)
    if not ca or not cd:
        raise NoContourError("actual" if not ca else "desired")
    pairs = match_contours(ca, cd, rule=rule)
    if not pairs:
        raise ContourError("no contour of the actual image matches one of the desired image")
    return ([np.asarray(ca[i], dtype=float) for i, _ in pairs],
            [np.asarray(cd[j], dtype=float) for _, j in pairs],
            {"contours_found": [len(ca), len(cd)], "pairs": [list(p) for p in pairs]})


def scene_order(scene: Scene, pose: PlanarPose, contours: Sequence) -> list[int]:
    """The object each contour shows: the one whose exact conic has the nearest centre.

    Parameters
    ----------
    scene : Scene
    pose : PlanarPose
        The pose the contours were seen from.
    contours : sequence of (M, 2) arrays
        Pixels.

    Returns
    -------
    list of int
        ``owner[k]``: the scene index of the object of contour ``k``.

    Raises
    ------
    ContourError
        unless every object owns exactly one contour.
    """
    centres = np.array([c.center for c in scene.apparent_contours(pose)])
    owner = [int(np.argmin(np.hypot(*(centres - np.mean(p, axis=0)).T))) for p in contours]
    if sorted(owner) != list(range(len(scene.objects))):
        raise ContourError("extracted contours do not map one to one to the objects")
    return owner


def contour_errors(scene: Scene, pose: PlanarPose, points: Sequence[np.ndarray],
                   ) -> list[list[float]]:
    """Per contour: mean signed and RMS distance of its points to the exact conic, pixels.

    Each contour is compared with the exact apparent contour whose centre is nearest to
    the mean of its points (:meth:`epiopt.scene.Conic.distance`, negative inside).

    Returns
    -------
    list of [float, float]
        ``[mean_signed, rms]`` per contour, pixels.
    """
    conics = scene.apparent_contours(pose)
    out = []
    for p in points:
        p = np.asarray(p, dtype=float)
        k = int(np.argmin([np.hypot(*(c.center - p.mean(axis=0))) for c in conics]))
        d = conics[k].distance(p, signed=True)
        out.append([float(np.mean(d)), float(np.sqrt(np.mean(d * d)))])
    return out


def extraction_errors(scene: Scene, poses: Sequence[PlanarPose],
                      render_options: Mapping[str, Any] | None = None,
                      extract_options: Mapping[str, Any] | None = None, seeds=(None,),
                      spline_samples: int = 2000) -> dict:
    """How far rendered-and-extracted contours and their B-splines are from the exact conics.

    At each pose (and, with image noise, for each seed) the scene is rendered
    (:func:`epiopt.rendering.render` with ``render_options``), its contours extracted
    (:func:`epiopt.imaging.extract_contours` with ``extract_options``), each paired with
    the exact apparent contour whose centre is nearest and fitted with the automatic
    number of control points (:func:`epiopt.contours.fit_closed_bspline`). Distances are
    exact (:meth:`epiopt.scene.Conic.distance`), pixels; the spline is sampled at
    ``spline_samples`` points.

    Returns
    -------
    dict
        ``points_rms``, ``points_max``, ``spline_rms``, ``spline_max`` (over every
        contour), ``spline_max_median`` (the median of the contours' maxima),
        ``n_contours``, ``n_ctrl`` (the numbers chosen) and ``failures`` (one message
        per view whose extraction failed); only ``failures`` when every view failed.
    """
    pts_d, spl_d, n_ctrl, failures = [], [], [], []
    for pose in poses:
        conics = scene.apparent_contours(pose)
        for seed in seeds:
            kw = dict(render_options or {})
            if kw.get("noise_sigma", 0.0) > 0.0:
                kw["seed"] = seed
            image = render(scene, pose, **kw)
            try:
                contours = extract_contours(image, expected=len(conics),
                                            **(extract_options or {}))
            except EpioptError as exc:  # reported as a failure of the options
                failures.append(f"{pose.as_array().round(3).tolist()}: {exc}")
                continue
            for c in contours:
                k = int(np.argmin([np.linalg.norm(c.mean(0) - q.center) for q in conics]))
                pts_d.append(conics[k].distance(c))
                spline = fit_closed_bspline(c)
                n_ctrl.append(spline.n_ctrl)
                spl_d.append(conics[k].distance(spline.sample(spline_samples)))
    if not pts_d:
        return {"failures": failures}
    p, s = np.concatenate(pts_d), np.concatenate(spl_d)
    return {
        "points_rms": float(np.sqrt(np.mean(p**2))), "points_max": float(p.max()),
        "spline_rms": float(np.sqrt(np.mean(s**2))), "spline_max": float(s.max()),
        "spline_max_median": float(np.median([float(np.max(d)) for d in spl_d])),
        "n_contours": len(pts_d), "n_ctrl": sorted(set(n_ctrl)), "failures": failures,
    }


def view_margins(scene: Scene, poses: Sequence[PlanarPose]) -> dict:
    """How far the objects are from leaving the image, and from each other, at each pose.

    From :meth:`epiopt.scene.Scene.visibility` with no required margin: per pose,
    ``margin_px``, the smallest distance of an object's contour (its bounding box) to
    the image border, pixels (negative: outside); ``gap_px``, the smallest distance
    between two objects' contours (``inf`` for one object; negative: overlapping); and
    ``ok``, the scene's verdict that every object is in view and apart.
    """
    cam = scene.camera
    margins, gaps, ok = [], [], []
    for pose in poses:
        vis = scene.visibility(pose, margin=0.0)
        margins.append(min(min(v.bbox[0] + 0.5, cam.width - 0.5 - v.bbox[1], v.bbox[2] + 0.5,
                               cam.height - 0.5 - v.bbox[3]) for v in vis.objects))
        gaps.append(min(vis.gaps.values()) if vis.gaps else math.inf)
        ok.append(vis.ok)
    return {"margin_px": margins, "gap_px": gaps, "ok": ok}


def perturb_points(points: Sequence[np.ndarray], sigma: float, rng: np.random.Generator,
                   ) -> list[np.ndarray]:
    """Add Gaussian noise of standard deviation ``sigma`` (pixels) to every point.

    The contours are perturbed in order, each with ``rng.normal(0, sigma, shape)``;
    ``sigma <= 0`` returns the points unchanged (no random number drawn).
    """
    if sigma <= 0:
        return [np.asarray(p, dtype=float) for p in points]
    return [np.asarray(p, dtype=float) + rng.normal(0.0, sigma, size=np.shape(p))
            for p in points]


def fit_splines(points: Sequence[np.ndarray], n_ctrl: int | None = None,
                view: str = "actual", *, noise_floor_px: float | None = None,
                ) -> list[ClosedBSpline]:
    """Closed B-splines of one view's contours (:func:`epiopt.contours.fit_closed_bspline`).

    Parameters
    ----------
    points : sequence of (M, 2) arrays
        Pixels.
    n_ctrl : int, optional
        Control points of every spline; chosen from the data when None.
    view : str
        The view's name, for messages.
    noise_floor_px : float, optional
        The points' source's error the fit residual does not show, kept on every spline
        (:attr:`~epiopt.contours.ClosedBSpline.noise_floor_px`;
        :data:`epiopt.imaging.EDGE_NOISE_PX` for contours extracted from images).

    Raises
    ------
    ContourError
        ``"contour k of the <view> view: ..."`` when a contour cannot be fitted.
    """
    out = []
    for k, p in enumerate(points):
        try:
            out.append(fit_closed_bspline(p, n_ctrl=n_ctrl, noise_floor_px=noise_floor_px))
        except ContourError as exc:
            raise ContourError(f"contour {k} of the {view} view: {exc}") from None
    return out


# --------------------------------------------------------------------------- two views
@dataclass
class TwoViewSplines:
    """Paired closed B-spline contours of two views.

    Attributes
    ----------
    splines_a, splines_d : list of ClosedBSpline
        Corresponding contours of the actual and desired views (pixels).
    images : (ndarray, ndarray) or None
        The two images the contours come from (None for exact contours).
    info : dict
        What was done: the source's record (:class:`TwoViewContours`) and ``points``,
        ``n_ctrl`` and ``fit_rms_px`` (per view, per contour).
    points_a, points_d : list of ndarray
        The points the splines were fitted to (after any noise), pixels.
    """

    splines_a: list
    splines_d: list
    images: tuple | None = None
    info: dict = field(default_factory=dict)
    points_a: list = field(default_factory=list)
    points_d: list = field(default_factory=list)


@dataclass
class TwoViewContours:
    """Paired contour points of two views, before the B-spline fit.

    Attributes
    ----------
    points_a, points_d : list of ndarray, shape (M, 2)
        Corresponding contours of the actual and desired views, pixels.
    images : (ndarray, ndarray) or None
        The two images (None for exact contours).
    info : dict
        Exact source: ``exact_samples``. Image source with ``order="match"``:
        ``contours_found`` and ``pairs`` (:func:`match_images`); with ``order="scene"``:
        ``contours_found``, ``owners`` (:func:`scene_order` of both views) and
        ``rule_agrees`` (whether :func:`epiopt.imaging.match_contours` pairs them the
        same way).
    """

    points_a: list
    points_d: list
    images: tuple | None = None
    info: dict = field(default_factory=dict)

    def fit(self, n_ctrl: int | None = None, *, noise_px: float = 0.0,
            rng: np.random.Generator | int | None = None) -> TwoViewSplines:
        """Closed B-splines of both views, optionally after Gaussian point noise.

        The noise (pixels, :func:`perturb_points`) is drawn from ``rng`` for the actual
        view's contours, then the desired view's. Contours extracted from images (with
        :attr:`images`) carry the extractor's error as their splines' noise floor
        (:data:`epiopt.imaging.EDGE_NOISE_PX`).
        """
        pa, pd = self.points_a, self.points_d
        if noise_px > 0:
            gen = np.random.default_rng(rng)
            pa, pd = perturb_points(pa, noise_px, gen), perturb_points(pd, noise_px, gen)
        floor = None if self.images is None else EDGE_NOISE_PX
        sa = fit_splines(pa, n_ctrl, "actual", noise_floor_px=floor)
        sd = fit_splines(pd, n_ctrl, "desired", noise_floor_px=floor)
        info = {**self.info, "points": [[len(p) for p in pa], [len(p) for p in pd]],
                "n_ctrl": [[s.n_ctrl for s in sa], [s.n_ctrl for s in sd]],
                "fit_rms_px": [[s.rms_residual for s in sa], [s.rms_residual for s in sd]]}
        return TwoViewSplines(sa, sd, self.images, info, list(pa), list(pd))


def two_view_contours(scene: Scene, pose_a: PlanarPose, pose_d: PlanarPose,
                      source: str = "exact", *, n_samples: int = EXACT_SAMPLES,
                      order: str = "match", rule: str = "order", seeds=(None, None),
                      render_options: Mapping[str, Any] | None = None,
                      extract_options: Mapping[str, Any] | None = None,
                      ) -> TwoViewContours:
    """Paired contour points of a scene seen from two poses.

    Parameters
    ----------
    scene : Scene
    pose_a, pose_d : PlanarPose
        The actual and desired camera poses.
    source : {"exact", "image"}
        ``"exact"``: ``n_samples`` samples of every exact apparent contour, in the
        scene's object order. ``"image"``: both views rendered and their contours
        extracted (:func:`image_contours`) and paired.
    order : {"match", "scene"}
        How image contours are paired: ``"match"`` by :func:`match_images`'s rule
        (``rule``; the actual view's left-to-right order), as a user without the scene
        would; ``"scene"`` by the object each shows (:func:`scene_order`), in the
        scene's object order (``expected`` defaults to the number of objects).
    seeds : (seed, seed)
        Seeds of the image noise of the two renders.
    render_options, extract_options : mapping, optional
        Passed to :func:`epiopt.rendering.render` and
        :func:`epiopt.imaging.extract_contours`.

    Raises
    ------
    EpioptError
        for an object behind a camera, contours that cannot be extracted (the error
        names the view) or paired.
    """
    if source == "exact":
        return TwoViewContours(exact_points(scene, pose_a, n_samples),
                               exact_points(scene, pose_d, n_samples), None,
                               {"exact_samples": n_samples})
    if source != "image":
        raise EpioptError(f"source must be 'exact' or 'image', got {source!r}")
    if order == "match":
        images = tuple(render(scene, pose, **dict(render_options or {}), seed=s)
                       for pose, s in zip((pose_a, pose_d), seeds, strict=True))
        pa, pd, info = match_images(images[0], images[1], rule=rule,
                                    extract_options=extract_options)
        return TwoViewContours(pa, pd, images, info)
    if order != "scene":
        raise EpioptError(f"order must be 'match' or 'scene', got {order!r}")
    kw = {"expected": len(scene.objects), **dict(extract_options or {})}
    views = []
    for pose, s, view in zip((pose_a, pose_d), seeds, VIEWS, strict=True):
        image, found = image_contours(scene, pose, seed=s, render_options=render_options,
                                      extract_options=kw, view=view)
        try:
            owner = scene_order(scene, pose, found)
        except ContourError as exc:
            raise ContourError(f"{view} image: {exc}") from None
        views.append((image, found, owner))
    (img_a, fa, own_a), (img_d, fd, own_d) = views
    try:
        rule_agrees = all(own_a[i] == own_d[j] for i, j in match_contours(fa, fd, rule=rule))
    except ContourError:
        rule_agrees = False
    return TwoViewContours(
        [np.asarray(fa[own_a.index(k)]) for k in range(len(own_a))],
        [np.asarray(fd[own_d.index(k)]) for k in range(len(own_d))], (img_a, img_d),
        {"contours_found": [len(fa), len(fd)], "owners": [own_a, own_d],
         "rule_agrees": bool(rule_agrees)})


def two_view_splines(scene: Scene, pose_a: PlanarPose, pose_d: PlanarPose,
                     source: str = "exact", *, n_ctrl: int | None = None,
                     noise_px: float = 0.0, rng: np.random.Generator | int | None = None,
                     **options) -> TwoViewSplines:
    """Paired closed B-spline contours of a scene seen from two poses.

    :func:`two_view_contours` (``options`` are its keywords), then
    :meth:`TwoViewContours.fit` with ``n_ctrl``, ``noise_px`` and ``rng``.

    Example::

        views = two_view_splines(default_scene(), actual, desired, source="image")
        EpipoleEstimator(2).solve(views.splines_a, views.splines_d, (160, 120))
    """
    return two_view_contours(scene, pose_a, pose_d, source, **options).fit(
        n_ctrl, noise_px=noise_px, rng=rng)


# --------------------------------------------------------------------------- per frame
class ReferenceContours:
    """A desired view computed once, and each actual view matched to it.

    The servo loop's vision pipeline: the desired view's contours and B-splines are
    made when the object is built; :meth:`splines` gives those of an actual view in the
    same (desired view's) order, ready for the estimator.

    Parameters
    ----------
    scene : Scene
    desired : PlanarPose
    source : {"exact", "image"}
        ``"exact"``: ``n_points`` samples of the exact conics (scene order).
        ``"image"``: rendered (``supersample``, ``noise_sigma`` in [0, 1] grey levels,
        a fresh seed per view from ``numpy.random.default_rng(seed)``, the desired view
        first) and extracted; an actual view's contours are paired with the desired
        view's by :func:`epiopt.imaging.match_contours` (``rule``).
    n_ctrl : int, optional
        Control points of every B-spline (chosen from the data when None).
    n_points : int
        Samples per exact conic.
    check_visibility : bool
        Require every object fully in view and apart at each pose
        (:meth:`epiopt.scene.Scene.check_visible`).

    Attributes
    ----------
    points_d : list of ndarray
        The desired view's contour points, pixels (left to right for images).
    splines_d : list of ClosedBSpline
        Their B-splines.
    render, check, sample, extract, match, fit : callable
        The stage functions (:func:`epiopt.rendering.render`, the scene's
        :meth:`~epiopt.scene.Scene.check_visible`, :func:`exact_points`,
        :func:`epiopt.imaging.extract_contours`, :func:`epiopt.imaging.match_contours`,
        :func:`fit_splines`); an instance may replace them, to time them for instance.
        ``render``, ``check`` and ``sample`` (the exact contours) stand in for the camera
        (``check``: the simulator's test that every object is in view, which a camera
        answers by what it sees); the others are the robot's vision pipeline.

    Raises
    ------
    EpioptError
        when the desired view cannot be used.
    """

    def __init__(self, scene: Scene, desired: PlanarPose, *, source: str = "exact",
                 n_ctrl: int | None = None, n_points: int = 256,
                 check_visibility: bool = True, supersample: int = 4,
                 noise_sigma: float = 0.0, seed=0, rule: str = "order") -> None:
        if source not in ("exact", "image"):
            raise EpioptError(f"source must be 'exact' or 'image', got {source!r}")
        self.scene, self.desired, self.source = scene, desired, source
        self.n_ctrl, self.n_points = n_ctrl, n_points
        self.check_visibility = bool(check_visibility)
        self.supersample, self.noise_sigma, self.rule = supersample, noise_sigma, rule
        self.rng = np.random.default_rng(seed)
        self.render, self.extract, self.match = render, extract_contours, match_contours
        self.check, self.sample = self._check_visible, exact_points
        self.fit = (fit_splines if source == "exact"
                    else partial(fit_splines, noise_floor_px=EDGE_NOISE_PX))
        self.points_d = self._points(desired)
        self.splines_d = self.fit(self.points_d, self.n_ctrl, "desired")

    def _check_visible(self, pose: PlanarPose) -> None:
        self.scene.check_visible(pose)

    def _points(self, pose: PlanarPose) -> list[np.ndarray]:
        """The contour points of one view, in the order found (scene order if exact)."""
        if self.source == "exact":
            return self.sample(self.scene, pose, self.n_points,
                               check_visible=self.check_visibility)
        if self.check_visibility:
            self.check(pose)
        seed = int(self.rng.integers(2**31))
        image = self.render(self.scene, pose, supersample=self.supersample,
                            noise_sigma=self.noise_sigma, seed=seed)
        return self.extract(image)

    def points(self, pose: PlanarPose) -> list[np.ndarray]:
        """The actual view's contour points, paired with :attr:`points_d` (same order).

        Raises
        ------
        EpioptError
            when the contours cannot be made or paired.
        """
        contours = self._points(pose)
        if self.source == "exact":
            return contours
        pairs = self.match(contours, self.points_d, rule=self.rule)
        if len(pairs) != len(self.points_d):
            raise ContourError(f"matched {len(pairs)} of {len(self.points_d)} contours")
        by_d = {j: i for i, j in pairs}
        return [contours[by_d[j]] for j in range(len(self.points_d))]

    def splines(self, pose: PlanarPose) -> list[ClosedBSpline]:
        """The actual view's B-splines, paired with :attr:`splines_d` (same order)."""
        return self.fit(self.points(pose), self.n_ctrl, "actual")
