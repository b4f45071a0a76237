r"""Measurement models of the sampled loop: the epipoles at a camera frame.

A measurement model turns the robot's true pose at a camera frame into the inverse
epipole displacements ``(rho_a, rho_d)`` (1/pixel) the controller sees, with the desired
view fixed when the model is made (:class:`MeasurementModel`). Three models ship:

:class:`IdealSampledMeasurement`
    The exact geometry (:func:`epiopt.geometry.inverse_displacement`, Eq. (8)), with
    optional noise on the epipole directions and a principal-point error.
:class:`ContourMeasurement`
    The vision pipeline on exact contours: the scene's conics sampled, closed B-splines
    fitted (:func:`epiopt.contours.fit_closed_bspline`), the epipole NLP solved
    (:class:`epiopt.estimation.EpipoleEstimator`, built once, warm-started).
:class:`ImageMeasurement`
    The vision pipeline on rendered images: :func:`epiopt.rendering.render`,
    :func:`~epiopt.imaging.extract_contours`, :func:`~epiopt.imaging.match_contours`,
    then as :class:`ContourMeasurement`.

A model never raises for a bad view: it returns :meth:`Measurement.failure` with the
reason, and with ``not_visible = True`` when the scene's objects are not all in view
(outside the image, behind the camera, overlapping), which the loop reports as
:attr:`epiopt.simulation.StopKind.NOT_VISIBLE` when such failures stop a run.
:func:`make_measurement` builds the model a scenario names.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from . import geometry as geo
from .errors import DegenerateGeometryError, EpioptError, ScenarioError, SceneError
from .estimation import EpipoleEstimator, EstimatorOptions
from .geometry import Camera, PlanarPose
from .jsonio import json_float
from .moments import spline_moments
from .pipeline import ReferenceContours
from .scenario import Scenario

__all__ = [
    "ContourMeasurement",
    "IdealSampledMeasurement",
    "ImageMeasurement",
    "Measurement",
    "MeasurementModel",
    "make_measurement",
    "silhouette_edges",
    "WARM_STD_DEG",
]

#: With the MPC's loop, a frame's estimate is warm-started from the previous frame's only
#: when that one's larger std is at most this (degrees; ``ContourMeasurement.warm_std_deg``):
#: a poorly determined estimate may sit in a wrong minimum, which warm starts would carry
#: from frame to frame: the next frame searches again.
WARM_STD_DEG = 3.0


@dataclass
class Measurement(geo.SymmetryMeasures):
    """One measurement of the inverse epipole displacements.

    The symmetry measures ``m_a``, ``m_s`` (1/pixel) are properties
    (:class:`epiopt.geometry.SymmetryMeasures`).

    Attributes
    ----------
    rho_a, rho_d : float
        ``1/de_a``, ``1/de_d`` in 1/pixel (0: epipole at infinity; infinite: epipole at
        the principal point). NaN when ``success`` is False.
    success : bool
    reason : str
        Why the measurement failed (empty on success).
    time_s : float
        Computation time, seconds.
    details : dict
        Model-specific information (JSON-ready).
    not_visible : bool
        The measurement failed because the scene's objects are not all in view from the
        pose (an object outside the image or behind the camera, objects overlapping).
    """

    rho_a: float
    rho_d: float
    success: bool = True
    reason: str = ""
    time_s: float = 0.0
    details: dict = field(default_factory=dict)
    not_visible: bool = False

    @classmethod
    def failure(cls, reason: str, *, not_visible: bool = False, **details) -> Measurement:
        return cls(math.nan, math.nan, False, reason, details=details,
                   not_visible=not_visible)

    def to_dict(self) -> dict:
        return {"rho_a": json_float(self.rho_a), "rho_d": json_float(self.rho_d),
                "success": self.success, "reason": self.reason, "time_s": self.time_s,
                "details": self.details, "not_visible": self.not_visible}


@runtime_checkable
class MeasurementModel(Protocol):
    """What the sampled loop needs from a measurement: ``measure(pose) -> Measurement``.

    The desired view is fixed when the model is made; ``measure`` is called once per
    camera frame with the robot's true pose (``PlanarPose``, numeric) and must not
    raise for a bad view: it returns ``Measurement.failure(reason)``.
    """

    def measure(self, pose: PlanarPose) -> Measurement: ...


class IdealSampledMeasurement:
    """Exact epipoles at the frames, with optional noise and principal-point error.

    Parameters
    ----------
    camera : Camera
    desired : PlanarPose
    pixel_noise_px : float
        Standard deviation of the error of each epipole's *direction*, expressed in
        pixels at the principal point: the direction of the other centre seen from
        the camera is turned by ``N(0, (sigma / fu)^2)`` radians. (Additive noise on
        ``de`` itself would vanish at the goal, where ``de`` is infinite; a direction
        error of this size is what a contour-based estimate near the image centre has.)
    principal_point_error_px : float
        The controller assumes ``u0 + error``: ``de_measured = de - error``, so
        ``rho_measured = rho / (1 - error rho)``. (It does not move the goal, where
        both ``rho`` are 0.)
    seed : int or None
        Seed of the noise generator.
    scene : epiopt.scene.Scene, optional
        With ``check_visibility``, a frame fails when an object is not fully in the
        image (or is behind the camera, or objects overlap).
    """

    name = "ideal-sampled"

    def __init__(self, camera: Camera, desired: PlanarPose, *, pixel_noise_px: float = 0.0,
                 principal_point_error_px: float = 0.0, seed: int | None = 0, scene=None,
                 check_visibility: bool = True, margin_px: float = 1.0) -> None:
        self.camera = camera
        self.desired = desired
        self.sigma = float(pixel_noise_px) / camera.fu
        self.du0 = float(principal_point_error_px)
        self.rng = np.random.default_rng(seed)
        self.scene = scene
        self.check_visibility = bool(check_visibility) and scene is not None
        self.margin_px = margin_px

    def _rho(self, x: float, z: float) -> float:
        if self.sigma > 0:
            eps = self.rng.normal(0.0, self.sigma)
            x, z = x * math.cos(eps) + z * math.sin(eps), z * math.cos(eps) - x * math.sin(eps)
        # de_measured = fu x / z - du0
        return geo.inverse_displacement(x, z, self.camera.fu, u0_error=self.du0)

    def measure(self, pose: PlanarPose) -> Measurement:
        t0 = time.perf_counter()
        if self.check_visibility:
            try:
                vis = self.scene.visibility(pose, margin=self.margin_px)
            except SceneError as exc:
                return Measurement.failure(f"object not visible: {exc}", not_visible=True)
            if not vis.ok:
                return Measurement.failure("object not visible: " + "; ".join(vis.problems),
                                           not_visible=True)
        try:
            (xa, za), (xd, zd) = geo.baseline_in_camera(pose, self.desired)
        except DegenerateGeometryError:
            # at the goal's position: no baseline, no epipoles; report both at infinity
            # (rho = 0, the limit of the goal), so that the commands vanish
            return Measurement(0.0, 0.0, True, "", time.perf_counter() - t0,
                               {"coincident_centres": True})
        ra, rd = self._rho(xa, za), self._rho(xd, zd)
        # the side of each camera the other centre is on (oriented epipoles; the unicycle)
        front = [int(math.copysign(1, za)) if za else 0, int(math.copysign(1, zd)) if zd else 0]
        return Measurement(ra, rd, True, "", time.perf_counter() - t0, {"front": front})


def _loop_options(options) -> EstimatorOptions:
    """The estimator's options in the servo loop: the estimator's verdict relaxed.

    The loop acts on the best candidate of an ambiguous estimate, on a loosely determined
    one, on one that fits worse than the noise model allows (a wrong principal point) and
    on nearly identical views (the goal), as it did before the estimator judged its own
    trust; the frame's ``details`` say so (``ambiguous``, ``std_deg``). The tracked loop
    (``[servo] tracking``, :mod:`epiopt.tracking`) judges them itself: it chooses among
    the candidates by its prediction, weights each frame by its ``std_deg`` and rejects a
    frame inconsistent with the track; the paper's loop (``tracking = "off"``) acts on
    the best candidate, however loosely determined.
    """
    if options is None:
        options = EstimatorOptions()
    elif isinstance(options, dict):
        options = EstimatorOptions(**options)
    if not isinstance(options, EstimatorOptions):
        raise ScenarioError("estimator options must be an EstimatorOptions or a table of "
                            "its fields")
    return dataclasses.replace(options, accept_ambiguous=True, max_std_deg=math.inf,
                               check_fit=False, refuse_identical_views=False)


def silhouette_edges(contours) -> list[list[float]]:
    """Each contour's extent ``[u_left, u_right, v_top, v_bottom]``, pixels.

    ``contours``: exact conics (:class:`epiopt.scene.Conic`: their tight bounding box,
    :meth:`~epiopt.scene.Conic.bbox`, from the dual conic) or arrays of contour points,
    shape ``(n, 2)`` (their least and largest ``u`` and ``v``).
    """
    out = []
    for c in contours:
        if hasattr(c, "bbox"):
            box = c.bbox()
        else:
            pts = np.asarray(c, dtype=float).reshape(-1, 2)
            box = (pts[:, 0].min(), pts[:, 0].max(), pts[:, 1].min(), pts[:, 1].max())
        out.append([float(v) for v in box])
    return out


def _orientation_of(res):
    """The orientation (epiopt.estimation.orientation) of the minimum an estimate chose."""
    for m in getattr(res, "minima", ()) or ():
        if m.rho_a == res.rho_a and m.rho_d == res.rho_d:
            return getattr(m, "orientation", None)
    return None


class ContourMeasurement:
    """Vision pipeline on exact contours: conics -> points -> B-splines -> estimator.

    The two-view pipeline is :class:`epiopt.pipeline.ReferenceContours`: the desired
    view's splines are fitted once; each frame samples the exact apparent contours
    (:meth:`epiopt.scene.Scene.apparent_contours`), fits closed B-splines
    (:func:`epiopt.contours.fit_closed_bspline`) and solves the epipole NLP
    (:class:`epiopt.estimation.EpipoleEstimator`, built once), warm-started from the
    previous frame.

    The stages are attributes of ``views`` (``render``, ``extract``, ``match``, ``fit``)
    and ``estimator.solve``, so that a caller can wrap them, for example to time them
    (``experiments/bench_servo.py``); ``principal_point`` is the one the pipeline
    assumes, ``(u0 + principal_point_error_px, v0 + principal_point_error_v_px)`` (its
    ``v0`` replaced by :meth:`estimate_horizon`, its ``u0`` by
    :meth:`estimate_principal_column`), and ``focal`` the focal lengths
    ``(fu, fv) (1 + focal_error)`` (the calibrated estimator's, the tracker's and the
    final approach's). Every frame whose contours were
    fitted has ``details["moments"]``, the objects' image moments ``[A px^2, u px, v px]``
    (:func:`epiopt.moments.spline_moments`), also when the estimate failed; the desired
    image's are :attr:`moments_d` (an array, rows in the same order).

    Each successful frame's ``details["edges"]`` is every object's silhouette extent in
    the actual view, ``[u_left, u_right, v_top, v_bottom]`` (pixels, in the desired
    view's object order), and :attr:`desired_edges` the desired view's
    (:func:`silhouette_edges`): what :class:`epiopt.mpc.ImageObjects` locates the
    objects from.

    Raises
    ------
    ScenarioError
        without a scene, or when the desired view cannot be used.
    """

    name = "contours"
    source = "exact"

    def __init__(self, scene, desired: PlanarPose, *, n_ctrl: int | None = None,
                 n_points: int = 256, check_visibility: bool = True,
                 estimator_kwargs: dict | None = None,
                 principal_point_error_px: float = 0.0,
                 principal_point_error_v_px: float = 0.0, focal_error: float = 0.0,
                 **view_options) -> None:
        if scene is None:
            raise ScenarioError(f"the {self.name} measurement needs a scene with objects")
        self.scene = scene
        self.n_ctrl = n_ctrl
        self.check_visibility = check_visibility
        # the intrinsics the robot assumes: the principal point off by the errors given,
        # the focal lengths scaled by 1 + focal_error
        cam = scene.camera
        u0, v0 = cam.principal_point
        self.principal_point = (u0 + float(principal_point_error_px),
                                v0 + float(principal_point_error_v_px))
        self.focal = (cam.fu * (1.0 + float(focal_error)), cam.fv * (1.0 + float(focal_error)))
        #: the horizon row estimated by :meth:`estimate_horizon` (None: the given one)
        self.horizon = None
        #: the column estimated by :meth:`estimate_principal_column` (None: the given one)
        self.column = None
        try:
            self.views = ReferenceContours(scene, desired, source=self.source, n_ctrl=n_ctrl,
                                           n_points=n_points,
                                           check_visibility=check_visibility,
                                           **view_options)
        except EpioptError as exc:
            raise ScenarioError(f"the desired view cannot be used: {exc}") from None
        self.splines_d = self.views.splines_d
        # the desired image's moments, rows [A px^2, u px, v px] (epiopt.moments)
        self.moments_d = spline_moments(self.splines_d)
        #: the desired view's silhouette extents (:func:`silhouette_edges`), once
        self.desired_edges = self._edges(desired, self.views.points_d)
        kwargs = dict(estimator_kwargs or {})
        if n_ctrl is not None:
            kwargs.setdefault("n_ctrl", n_ctrl)
        kwargs["options"] = _loop_options(kwargs.get("options"))
        self.estimator = EpipoleEstimator(len(scene.objects), **kwargs)
        self.previous = None
        #: warm-start only from a previous estimate whose stds are at most this (degrees;
        #: the MPC's loop sets :data:`WARM_STD_DEG`, the paper's loops keep every warm start)
        self.warm_std_deg = math.inf
        # the rendering and the visibility check stand in for the camera: their time is
        # kept apart from the pipeline's (``details["frame_time_s"]``: extraction, fit,
        # estimate)
        self._camera_s = 0.0
        for stage in ("render", "check", "sample"):
            setattr(self.views, stage, self._camera_stage(getattr(self.views, stage)))

    def _camera_stage(self, fn):
        """``fn`` with its wall time added to the frame's camera time."""
        def timed(*args, **kw):
            t = time.perf_counter()
            try:
                return fn(*args, **kw)
            finally:
                self._camera_s += time.perf_counter() - t
        return timed

    def _estimate(self, splines_a) -> Measurement:
        t0 = time.perf_counter()
        prev = self.previous
        if prev is not None and not all(v <= self.warm_std_deg for v in prev.std_deg):
            prev = None  # a poorly determined estimate may be a wrong minimum: search again
        res = self.estimator.solve(splines_a, self.splines_d, self.principal_point,
                                   focal=self.focal[0] if self.estimator.calibrated else None,
                                   warm_start=prev)
        dt = time.perf_counter() - t0
        if not res.success:
            return Measurement(math.nan, math.nan, False,
                               f"estimator failed: {res.reason}", dt)
        self.previous = res
        details = {"objective": json_float(getattr(res, "objective", math.nan)),
                   "ambiguous": bool(getattr(res, "ambiguous", False)),
                   "std_deg": [json_float(v) for v in res.std_deg]}
        orient = _orientation_of(res)
        if orient is not None:  # oriented epipoles (the unicycle's law needs the sides)
            details["front"] = [int(orient.sign_a), int(orient.sign_d)]
        if details["ambiguous"]:  # for the loop's track to choose (epiopt.tracking)
            details["candidates"] = [
                [float(m.rho_a), float(m.rho_d), *(json_float(v) for v in m.std_deg)]
                for m in res.candidates]
        return Measurement(float(res.rho_a), float(res.rho_d), True, "", dt, details)

    def measure(self, pose: PlanarPose) -> Measurement:
        t0 = time.perf_counter()
        self._camera_s = 0.0
        meas = self._measure(pose)
        meas.details["frame_time_s"] = time.perf_counter() - t0 - self._camera_s
        return meas

    def estimate_horizon(self, pose: PlanarPose):
        """Estimate the horizon row ``v0`` from the view at ``pose`` and the desired view
        (:func:`epiopt.estimation.horizon.estimate_horizon`, with the calibrated variant at
        the focal length the robot assumes: the general variant leaves no redundancy for
        it with two objects) and use it from now on when it succeeds.

        Returns the :class:`~epiopt.estimation.horizon.PrincipalEstimate`, or a reason
        (str) when the view has no usable contours."""
        from .estimation.horizon import estimate_horizon

        est = self.estimator
        if not est.calibrated:
            est = EpipoleEstimator(len(self.scene.objects), calibrated=True,
                                   n_ctrl=self.n_ctrl, options=est.options)
        return self._estimate_coordinate(
            pose, lambda sa: estimate_horizon(est, sa, self.splines_d, self.principal_point,
                                              focal=self.focal[0]))

    def estimate_principal_column(self, pose: PlanarPose):
        """Estimate the principal column ``u0`` from the view at ``pose`` and the desired
        view with the symmetric estimator
        (:func:`epiopt.estimation.horizon.estimate_principal_column`: the views of a
        circle about the objects) and use it from now on when it succeeds.

        Returns the :class:`~epiopt.estimation.horizon.PrincipalEstimate`, or a reason
        (str) when the view has no usable contours or the estimator is not symmetric."""
        from .estimation.horizon import estimate_principal_column

        return self._estimate_coordinate(
            pose, lambda sa: estimate_principal_column(self.estimator, sa, self.splines_d,
                                                       self.principal_point))

    def _estimate_coordinate(self, pose: PlanarPose, estimate):
        try:
            splines_a = self.views.fit(self.views.points(pose), self.n_ctrl, "actual")
        except EpioptError as exc:
            return f"contours: {exc}"
        try:
            h = estimate(splines_a)
        except EpioptError as exc:
            return f"estimator: {exc}"
        if h.success:
            u0, v0 = self.principal_point
            if h.axis == "v":
                self.horizon, self.principal_point = h, (u0, h.value)
            else:
                self.column, self.principal_point = h, (h.value, v0)
            self.previous = None  # estimates at the old principal point are no warm start
        return h

    def _edges(self, pose: PlanarPose, points) -> list[list[float]]:
        """The silhouette extents of a view: of the exact conics (``source = "exact"``),
        of the contour points otherwise."""
        if self.source == "exact":
            return silhouette_edges(self.scene.apparent_contours(pose))
        return silhouette_edges(points)

    def _measure(self, pose: PlanarPose) -> Measurement:
        try:
            points = self.views.points(pose)
            splines_a = self.views.fit(points, self.n_ctrl, "actual")
            edges = self._edges(pose, points)
        except SceneError as exc:  # an object out of view, behind the camera, or hidden
            return Measurement.failure(f"contours: {exc}", not_visible=True)
        except EpioptError as exc:
            return Measurement.failure(f"contours: {exc}")
        try:
            meas = self._estimate(splines_a)
        except EpioptError as exc:
            meas = Measurement.failure(f"estimator: {exc}")
        try:  # the contours' moments, whatever the estimate (the final approach's cue)
            meas.details["moments"] = spline_moments(splines_a).tolist()
        except EpioptError:
            pass
        meas.details["edges"] = edges
        return meas


class ImageMeasurement(ContourMeasurement):
    """Vision pipeline on rendered images: render -> extract -> match -> fit -> estimate.

    :class:`epiopt.pipeline.ReferenceContours` with ``source = "image"``: uses
    :func:`epiopt.rendering.render`, :func:`epiopt.imaging.extract_contours` and
    :func:`epiopt.imaging.match_contours` for both views (the desired image once).
    """

    name = "image"
    source = "image"

    def __init__(self, scene, desired: PlanarPose, *, supersample: int = 4,
                 noise_sigma: float = 0.0, seed: int | None = 0, **kwargs) -> None:
        super().__init__(scene, desired, supersample=supersample, noise_sigma=noise_sigma,
                         seed=seed, **kwargs)


def _assumed(p) -> dict:
    """The errors of the intrinsics the vision pipeline assumes, from the servo keys."""
    return {"principal_point_error_px": p.principal_point_error_px,
            "principal_point_error_v_px": p.principal_point_error_v_px,
            "focal_error": p.focal_error}


def make_measurement(name: str, scenario: Scenario) -> MeasurementModel:
    """The measurement model a scenario names (``"ideal-sampled"``, ``"contours"``, ``"image"``)."""
    p = scenario.params
    if name in ("ideal", "ideal-sampled"):
        return IdealSampledMeasurement(
            scenario.camera, p.desired, pixel_noise_px=p.pixel_noise_px,
            principal_point_error_px=p.principal_point_error_px, seed=p.seed,
            scene=scenario.scene, check_visibility=p.check_visibility)
    if name == "contours":
        return ContourMeasurement(scenario.scene, p.desired, n_ctrl=p.n_ctrl,
                                  check_visibility=p.check_visibility,
                                  estimator_kwargs=p.estimator, **_assumed(p))
    if name == "image":
        return ImageMeasurement(scenario.scene, p.desired, n_ctrl=p.n_ctrl,
                                check_visibility=p.check_visibility,
                                supersample=p.render_supersample,
                                noise_sigma=p.render_noise_sigma, seed=p.seed,
                                estimator_kwargs=p.estimator, **_assumed(p))
    raise ScenarioError(f"unknown measurement {name!r}")
