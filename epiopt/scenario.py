r"""Servoing scenarios: the parameters of one closed-loop run, and their TOML files.

A scenario file is a scene file (:mod:`epiopt.scene`: ``[camera]``, ``[[objects]]``,
``[render]``) with two more tables, ``[scenario]`` (metadata) and ``[servo]`` (the
run)::

    [scenario]                       # optional
    name = "fig11_rhat0_2"
    description = "Fig. 11: unknown radius, r_hat0 = 2 r"
    scene = "default"                # optional: a shipped scene name or a path
                                     # (relative to this file) instead of inline tables
    [servo]
    initial = [0.5, -0.866, 120.0]   # x (m), y (m), alpha (deg)
    desired = [1.0, 0.0, 180.0]
    radius = "unknown"               # or r_des in metres (Eq. (15)-(16))
    measurement = "ideal"            # "ideal" | "ideal-sampled" | "contours" | "image"
    frame_rate_hz = 2.5
    duration_s = 60.0
    lambda_t = 30.0                  # Eq. (13), pixel m/s
    lambda = 20.0                    # Eq. (16), pixel rad/s
    lambda_r = 50.0                  # Eq. (19), pixel m/s
    lambda_a = 10.0                  # Eq. (19), pixel rad/s
    r_hat0 = 2.0                     # m

Every ``[servo]`` key is listed in :data:`SERVO_KEYS` with its default and meaning
(among them ``law``, ``sign_eps``, ``switch_tol``, ``lambda_i`` for the PI variant,
``v_max`` / ``omega_max`` for saturation, ``latency_s``, ``pixel_noise_px``,
``principal_point_error_px``, ``on_failure`` / ``max_failed_frames``, and
``estimator = { symmetric = true }`` for the vision pipeline's estimator).
Without scene tables the camera is the normalised one of the paper's Section 6
simulations (``K = I``: ``fu = fv = 1``, principal point 0), unless a ``[camera]``
table gives one; ``measurement = "contours"`` and ``"image"`` need objects.

Measurements
------------
``"ideal"``
    Exact epipoles from the geometry, inside one symbolic ODE (continuous loop).
``"ideal-sampled"``
    Exact epipoles computed at the camera frames (``frame_rate_hz``), with optional
    pixel noise, principal-point error and latency; the control is held between frames.
``"contours"``, ``"image"``
    The vision pipeline at the frames: exact conic contours (or rendered images and
    extracted contours), B-spline fits and the epipole estimator.

Malformed files raise :class:`~epiopt.errors.ScenarioError` naming the file, the
table and the key.
"""

from __future__ import annotations

import difflib
import math
import sys
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path
from typing import Any

from .control import LAWS, ControlParams
from .errors import EpioptError, ScenarioError, SceneError
from .geometry import Camera, PlanarPose

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10 only
    import tomli as tomllib

__all__ = [
    "MEASUREMENTS",
    "NORMALISED_CAMERA",
    "SERVO_KEYS",
    "Scenario",
    "ServoParams",
    "load_scenario",
    "scenario_from_dict",
    "shipped_scenarios",
]

#: Measurement models a scenario can name.
MEASUREMENTS = ("ideal", "ideal-sampled", "contours", "image")

#: The camera of the paper's Section 6 simulations: K = I (normalised units, fu = 1).
NORMALISED_CAMERA = Camera(1.0, 1.0, 0.0, 0.0, 320, 240)

_SCENARIO_DIR = ("data", "scenarios")

#: ``[servo]`` keys: default and one-line meaning (``...`` marks a required key).
SERVO_KEYS: dict[str, tuple[Any, str]] = {
    "initial": (..., "initial pose [x m, y m, alpha deg]"),
    "desired": (..., "desired pose [x m, y m, alpha deg]"),
    "radius": ("unknown", '"unknown" (Eq. (18)-(19)) or r_des in metres (Eq. (15)-(16))'),
    "measurement": ("ideal", f"one of {MEASUREMENTS}"),
    "frame_rate_hz": (2.5, "camera frame rate of the sampled loop, Hz"),
    "duration_s": (60.0, "simulated time, s"),
    "output_rate_hz": (10.0, "sampling of the recorded trajectory of the continuous loop, Hz"),
    "lambda_t": (1.0, "Eq. (13) gain, pixel m/s"),
    "lambda": (1.0, "Eq. (16) gain, pixel rad/s"),
    "lambda_r": (1.0, "Eq. (19) radius gain, pixel m/s"),
    "lambda_a": (0.1, "Eq. (19) angle gain, pixel rad/s"),
    "lambda_i": (0.0, "integral gain of the angular law (Section 6.1.1), pixel rad/s^2"),
    "r_hat0": (1.0, "initial radius estimate of Eq. (19), m"),
    "law": ("sign", f"sign variant of the laws, one of {LAWS} (epiopt.control)"),
    "switch_tol": (1e-3, "leave the translation when |m_a| <= switch_tol |m_s|"),
    "sign_eps": (None, "smoothing of sign(m_s), 1/pixel (default: 0 continuous, 0.5/fu sampled)"),
    "skip_translation": (False, "start with the circular phase"),
    "v_max": (None, "linear velocity limit, m/s (none if absent)"),
    "omega_max": (None, "angular velocity limit, rad/s (none if absent)"),
    "aligned_tol_px": (None, "aligned case when both |de| <= this, px (default 1e-3 fu)"),
    "latency_s": (0.0, "delay from a frame to its control being applied, s (sampled)"),
    "pixel_noise_px": (0.0, "epipole direction noise, pixels at the principal point"),
    "principal_point_error_px": (0.0, "error of the assumed u0, pixels"),
    "seed": (0, "seed of the measurement noise"),
    "tol_position_m": (1e-3, "convergence tolerance on the position, m"),
    "tol_heading_deg": (0.1, "convergence tolerance on the heading, deg"),
    "on_failure": ("hold", '"hold" the last control or "stop" the robot on a failed frame'),
    "max_failed_frames": (5, "consecutive failed frames after which the run stops"),
    "max_distance_m": (100.0, "the run stops as diverged beyond this distance from the goal, m"),
    "check_visibility": (True, "a frame fails when an object leaves the image (needs a scene)"),
    "stop_on_converged": (False, "end the run once converged"),
    "n_ctrl": (None, "B-spline control points of the vision pipeline (its default if absent)"),
    "estimator": ({}, "keyword options of epiopt.estimation.EpipoleEstimator (symmetric, ...)"),
    "render_supersample": (4, "supersampling of rendered images (measurement = image)"),
    "render_noise_sigma": (0.0, "image noise of rendered images, grey levels"),
}

_SCENARIO_META_KEYS = {"name", "description", "scene", "reference"}


def _where(source: str, key: str) -> str:
    return f"{source} [servo] {key}"


def _real(source: str, key: str, value: Any, *, positive=False, nonneg=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{_where(source, key)} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ScenarioError(f"{_where(source, key)} must be finite, got {value!r}")
    if positive and v <= 0:
        raise ScenarioError(f"{_where(source, key)} must be positive, got {v}")
    if nonneg and v < 0:
        raise ScenarioError(f"{_where(source, key)} must be non-negative, got {v}")
    return v


def _pose(source: str, key: str, value: Any) -> PlanarPose:
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise ScenarioError(
            f"{_where(source, key)} must be [x m, y m, alpha deg], got {value!r}")
    x, y, a = (_real(source, key, v) for v in value)
    return PlanarPose.from_degrees(x, y, a)


@dataclass(frozen=True)
class ServoParams:
    """Everything about one closed-loop run except the camera and the scene.

    Attributes mirror the ``[servo]`` keys of :data:`SERVO_KEYS` (poses as
    :class:`~epiopt.geometry.PlanarPose`, radians inside); the gains and phase options
    are grouped in :attr:`control` (:class:`~epiopt.control.ControlParams`).
    """

    initial: PlanarPose
    desired: PlanarPose
    control: ControlParams = field(default_factory=ControlParams)
    measurement: str = "ideal"
    frame_rate_hz: float = 2.5
    duration_s: float = 60.0
    output_rate_hz: float = 10.0
    latency_s: float = 0.0
    pixel_noise_px: float = 0.0
    principal_point_error_px: float = 0.0
    seed: int | None = 0
    tol_position_m: float = 1e-3
    tol_heading_deg: float = 0.1
    on_failure: str = "hold"
    max_failed_frames: int = 5
    max_distance_m: float = 100.0
    check_visibility: bool = True
    stop_on_converged: bool = False
    n_ctrl: int | None = None
    estimator: dict = field(default_factory=dict)
    render_supersample: int = 4
    render_noise_sigma: float = 0.0

    def __post_init__(self) -> None:
        src = "ServoParams"
        for name in ("initial", "desired"):
            if not isinstance(getattr(self, name), PlanarPose):
                raise ScenarioError(f"{name} must be a PlanarPose, got {getattr(self, name)!r}")
        if not isinstance(self.control, ControlParams):
            raise ScenarioError(f"control must be ControlParams, got {self.control!r}")
        if self.measurement not in MEASUREMENTS:
            close = difflib.get_close_matches(str(self.measurement), MEASUREMENTS, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ScenarioError(
                f"measurement must be one of {MEASUREMENTS}, got {self.measurement!r}{hint}")
        for name in ("frame_rate_hz", "duration_s", "output_rate_hz", "tol_position_m",
                     "tol_heading_deg", "max_distance_m"):
            object.__setattr__(self, name, _real(src, name, getattr(self, name), positive=True))
        for name in ("latency_s", "pixel_noise_px", "render_noise_sigma"):
            object.__setattr__(self, name, _real(src, name, getattr(self, name), nonneg=True))
        object.__setattr__(self, "principal_point_error_px",
                           _real(src, "principal_point_error_px", self.principal_point_error_px))
        if self.on_failure not in ("hold", "stop"):
            raise ScenarioError(f"on_failure must be 'hold' or 'stop', got {self.on_failure!r}")
        for name, lo in (("max_failed_frames", 1), ("render_supersample", 1)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise ScenarioError(f"{name} must be an integer >= {lo}, got {v!r}")
        if self.n_ctrl is not None and (isinstance(self.n_ctrl, bool)
                                        or not isinstance(self.n_ctrl, int) or self.n_ctrl < 4):
            raise ScenarioError(f"n_ctrl must be an integer >= 4, got {self.n_ctrl!r}")
        if not isinstance(self.estimator, dict):
            raise ScenarioError(f"estimator must be a table of options, got {self.estimator!r}")
        if self.seed is not None and (isinstance(self.seed, bool)
                                      or not isinstance(self.seed, int)):
            raise ScenarioError(f"seed must be an integer, got {self.seed!r}")
        dist = math.hypot(self.initial.x - self.desired.x, self.initial.y - self.desired.y)
        if dist >= self.max_distance_m:
            raise ScenarioError(
                f"the initial pose is {dist:.3g} m from the goal, beyond max_distance_m = "
                f"{self.max_distance_m} m")

    @property
    def sampled(self) -> bool:
        """True for the sampled-data loop (every measurement but ``"ideal"``)."""
        return self.measurement != "ideal"

    def replace(self, **changes) -> ServoParams:
        """A copy with some fields changed (control fields are accepted too)."""
        ctrl_names = {f.name for f in fields(ControlParams)}
        ctrl = {k: changes.pop(k) for k in list(changes) if k in ctrl_names}
        if ctrl:
            changes["control"] = replace(self.control, **ctrl)
        return replace(self, **changes)


@dataclass(frozen=True)
class Scenario:
    """A named run: servo parameters, camera and (optionally) a scene of objects.

    Attributes
    ----------
    params : ServoParams
    camera : Camera
        The scene's camera, a ``[camera]`` table, or :data:`NORMALISED_CAMERA`.
    scene : epiopt.scene.Scene or None
        The objects (needed by the ``"contours"`` and ``"image"`` measurements and by
        the visibility checks).
    name, description, reference : str
    source : str
        The file it was read from (or ``"<dict>"``).
    """

    params: ServoParams
    camera: Camera = NORMALISED_CAMERA
    scene: Any = None
    name: str = ""
    description: str = ""
    reference: str = ""
    source: str = "<dict>"

    def replace(self, **changes) -> Scenario:
        """A copy with servo (or control) parameters changed: ``replace(duration_s=10)``."""
        own = {f.name for f in fields(Scenario)}
        mine = {k: changes.pop(k) for k in list(changes) if k in own}
        params = self.params.replace(**changes) if changes else self.params
        return replace(self, params=params, **mine)


def _servo_params(table: dict, source: str) -> ServoParams:
    if not isinstance(table, dict):
        raise ScenarioError(f"{source}: [servo] must be a table")
    for key in table:
        if key not in SERVO_KEYS:
            close = difflib.get_close_matches(key, list(SERVO_KEYS), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ScenarioError(f"{source} [servo]: unknown key {key!r}{hint}")
    for key, (default, _) in SERVO_KEYS.items():
        if default is ... and key not in table:
            raise ScenarioError(f"{source} [servo]: missing key {key!r}")
    get = {k: table.get(k, d) for k, (d, _) in SERVO_KEYS.items()}
    radius = get["radius"]
    if radius == "unknown":
        radius = None
    elif isinstance(radius, str):
        raise ScenarioError(f"{_where(source, 'radius')} must be \"unknown\" or metres, "
                            f"got {radius!r}")
    else:
        radius = _real(source, "radius", radius, positive=True)
    for key in ("law", "measurement", "on_failure"):
        if not isinstance(get[key], str):
            raise ScenarioError(f"{_where(source, key)} must be a string, got {get[key]!r}")
    for key in ("skip_translation", "check_visibility", "stop_on_converged"):
        if not isinstance(get[key], bool):
            raise ScenarioError(f"{_where(source, key)} must be true or false, got {get[key]!r}")
    try:
        control = ControlParams(
            radius=radius,
            lambda_t=_real(source, "lambda_t", get["lambda_t"]),
            lambda_=_real(source, "lambda", get["lambda"]),
            lambda_r=_real(source, "lambda_r", get["lambda_r"]),
            lambda_a=_real(source, "lambda_a", get["lambda_a"]),
            lambda_i=_real(source, "lambda_i", get["lambda_i"]),
            r_hat0=_real(source, "r_hat0", get["r_hat0"]),
            law=get["law"],
            switch_tol=_real(source, "switch_tol", get["switch_tol"]),
            sign_eps=None if get["sign_eps"] is None
            else _real(source, "sign_eps", get["sign_eps"]),
            skip_translation=get["skip_translation"],
            v_max=None if get["v_max"] is None else _real(source, "v_max", get["v_max"]),
            omega_max=None if get["omega_max"] is None
            else _real(source, "omega_max", get["omega_max"]),
            aligned_tol_px=None if get["aligned_tol_px"] is None
            else _real(source, "aligned_tol_px", get["aligned_tol_px"]),
        )
        numbers = {k: _real(source, k, get[k]) for k in (
            "frame_rate_hz", "duration_s", "output_rate_hz", "latency_s", "pixel_noise_px",
            "principal_point_error_px", "tol_position_m", "tol_heading_deg",
            "max_distance_m", "render_noise_sigma")}
        return ServoParams(
            initial=_pose(source, "initial", get["initial"]),
            desired=_pose(source, "desired", get["desired"]),
            control=control, measurement=get["measurement"], seed=get["seed"],
            on_failure=get["on_failure"], max_failed_frames=get["max_failed_frames"],
            check_visibility=get["check_visibility"],
            stop_on_converged=get["stop_on_converged"], n_ctrl=get["n_ctrl"],
            estimator=get["estimator"],
            render_supersample=get["render_supersample"], **numbers,
        )
    except ScenarioError as exc:
        msg = str(exc)
        raise ScenarioError(msg if msg.startswith(source) else f"{source} [servo]: {msg}") from None


def _camera_table(table: Any, source: str) -> Camera:
    keys = ("fu", "fv", "u0", "v0", "width", "height")
    if not isinstance(table, dict):
        raise ScenarioError(f"{source}: [camera] must be a table")
    missing = [k for k in keys if k not in table]
    unknown = [k for k in table if k not in keys]
    if missing or unknown:
        raise ScenarioError(f"{source} [camera]: missing {missing} / unknown {unknown} keys; "
                            f"expected {keys}")
    try:
        return Camera(**{k: table[k] for k in keys})
    except EpioptError as exc:
        raise ScenarioError(f"{source} [camera]: {exc}") from None


def scenario_from_dict(data: dict, source: str = "<dict>", base_dir: Path | None = None,
                       ) -> Scenario:
    """Build a :class:`Scenario` from a parsed scenario file (module docstring).

    Parameters
    ----------
    data : dict
        The TOML document.
    source : str
        Name used in error messages.
    base_dir : Path, optional
        Directory that a relative ``[scenario] scene`` path is read from.
    """
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: a scenario must be a table")
    if "servo" not in data:
        raise ScenarioError(f"{source}: missing table [servo]")
    meta = data.get("scenario", {})
    if not isinstance(meta, dict):
        raise ScenarioError(f"{source}: [scenario] must be a table")
    for key, value in meta.items():
        if key not in _SCENARIO_META_KEYS:
            raise ScenarioError(f"{source} [scenario]: unknown key {key!r}; allowed: "
                                f"{', '.join(sorted(_SCENARIO_META_KEYS))}")
        if not isinstance(value, str):
            raise ScenarioError(f"{source} [scenario] {key} must be a string")
    params = _servo_params(data["servo"], source)
    scene_data = {k: v for k, v in data.items() if k not in ("servo", "scenario")}
    scene, camera = None, NORMALISED_CAMERA
    if "scene" in meta and scene_data:
        raise ScenarioError(f"{source}: give the scene either inline or as [scenario] scene, "
                            "not both")
    if "scene" in meta or "objects" in scene_data:
        try:
            from . import scene as scene_module
        except ImportError as exc:  # pragma: no cover - the scene module is part of epiopt
            raise ScenarioError(f"{source}: scenes need epiopt.scene ({exc})") from None
        try:
            if "scene" in meta:
                ref = meta["scene"]
                path = Path(ref)
                if base_dir is not None and not path.is_absolute() and (base_dir / path).exists():
                    path = base_dir / path
                scene = scene_module.load_scene(path if path.exists() else ref)
            else:
                scene = scene_module.scene_from_dict(scene_data, source)
        except SceneError as exc:
            raise ScenarioError(f"{source}: scene: {exc}") from None
        camera = scene.camera
    elif "camera" in scene_data:
        extra = set(scene_data) - {"camera", "name", "description", "render"}
        if extra:
            raise ScenarioError(f"{source}: unknown tables or keys {sorted(extra)}")
        camera = _camera_table(scene_data["camera"], source)
    elif scene_data:
        raise ScenarioError(f"{source}: unknown tables or keys {sorted(scene_data)} "
                            "(expected [scenario], [servo] and optionally a scene)")
    if params.measurement in ("contours", "image") and scene is None:
        raise ScenarioError(f"{source}: measurement {params.measurement!r} needs a scene "
                            "with [[objects]] (or [scenario] scene = ...)")
    name = meta.get("name") or (Path(source).stem if source != "<dict>" else "")
    return Scenario(params=params, camera=camera, scene=scene, name=name,
                    description=meta.get("description", ""),
                    reference=meta.get("reference", ""), source=source)


def _scenario_dir():
    return resources.files("epiopt").joinpath(*_SCENARIO_DIR)


def shipped_scenarios() -> list[str]:
    """Names of the scenarios shipped in ``epiopt/data/scenarios`` (``load_scenario(name)``)."""
    root = _scenario_dir()
    if not root.is_dir():
        return []
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def load_scenario(path) -> Scenario:
    """Load a scenario file, or a shipped scenario by name.

    Raises
    ------
    ScenarioError
        for a missing or unreadable file, invalid TOML, or a malformed scenario
        (the message names the file, table and key).
    """
    p = Path(path)
    base_dir = None
    if not p.exists() and p.suffix == "" and str(path) in shipped_scenarios():
        text = _scenario_dir().joinpath(f"{path}.toml").read_text("utf-8")
        source = f"{path}.toml"
        base_dir = None
    else:
        if not p.is_file():
            names = ", ".join(shipped_scenarios())
            raise ScenarioError(f"scenario file {str(path)!r} does not exist "
                                f"(shipped scenarios: {names})")
        try:
            text = p.read_text("utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise ScenarioError(f"cannot read scenario file {str(path)!r}: {exc}") from None
        source = p.name
        base_dir = p.parent
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: invalid TOML: {exc}") from None
    return scenario_from_dict(data, source, base_dir)
