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
    measurement = "contours"         # "ideal" | "ideal-sampled" | "contours" | "image"
    frame_rate_hz = 5.0
    duration_s = 120.0
    lambda_t = 30.0                  # Eq. (13), pixel m/s
    lambda = 20.0                    # Eq. (16), pixel rad/s
    lambda_r = 50.0                  # Eq. (19), pixel m/s
    lambda_a = 10.0                  # Eq. (19), pixel rad/s
    r_hat0 = 2.0                     # m
    estimator = { symmetric = true }
    tracking = "off"                 # the paper's loop (the symmetric estimator needs it)

Without scene tables the camera is the normalised one of the paper's Section 6
simulations (``K = I``: ``fu = fv = 1``, principal point 0), unless a ``[camera]``
table gives one; ``measurement = "contours"`` and ``"image"`` need objects.

Keys of ``[servo]``
-------------------
Each key is a field of :class:`ServoParams` or :class:`~epiopt.control.ControlParams`
of the same name (``lambda`` is ``lambda_``); its default and one-line meaning are
those of the field, collected in :data:`SERVO_KEYS`. Only the poses are required.

* the poses: ``initial``, ``desired``;
* the laws: ``radius``, ``lambda_t``, ``lambda``, ``lambda_r``, ``lambda_a``,
  ``lambda_i`` (the PI variant), ``r_hat0``, ``law``, ``sign_eps``, ``switch_tol``,
  ``skip_translation``, ``v_max`` and ``omega_max`` (saturation), ``aligned_tol_px``;
* the run: ``measurement``, ``frame_rate_hz``, ``duration_s``, ``output_rate_hz``,
  ``tol_position_m``, ``tol_heading_deg``, ``max_distance_m``, ``stop_on_converged``;
* the sampled loop: ``latency_s``, ``pixel_noise_px``, ``principal_point_error_px``,
  ``principal_point_error_v_px``, ``focal_error``, ``horizon``, ``principal_column``,
  ``seed``, ``on_failure``,
  ``max_failed_frames``, ``check_visibility``, ``max_excursion_m``;
* tracking (sampled loops): ``tracking``, ``tracker``, ``max_gated_frames``,
  ``probe_distance_m``, ``final_approach_m`` (and ``approach_gain``), ``final_cue``
  (``"goal"``: the final approach drives to the tracked goal; ``"moments"``: it servoes
  the contours' image moments to the desired image's, :mod:`epiopt.moments`; not given:
  ``"moments"`` with contours or images, tracking on and the holonomic robot or the MPC,
  else
  ``"goal"``, :attr:`ServoParams.final_cue_in_use`);
* the vision pipeline: ``n_ctrl``, ``estimator`` (options of
  :class:`~epiopt.estimation.EpipoleEstimator`), ``render_supersample``,
  ``render_noise_sigma``;
* the robot: ``robot`` (``"holonomic"``, Eq. (1) and the paper's laws, or
  ``"unicycle"``, :mod:`epiopt.unicycle`'s three-step law) and ``unicycle`` (its options,
  :class:`~epiopt.unicycle.UnicycleParams`; read, and checked, for either robot).
* the controller: ``controller`` (``"paper"`` or ``"mpc"``), ``mpc`` (options of
  :class:`~epiopt.mpc.MpcOptions`).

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

import math
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any, NamedTuple

from . import scene as scene_module
from . import tables
from .control import ControlParams
from .errors import ScenarioError, SceneError
from .geometry import Camera, PlanarPose
from .mpc import MpcOptions
from .robots import ROBOTS, check_robot
from .unicycle import UnicycleParams

__all__ = [
    "CONTROLLERS",
    "FINAL_CUES",
    "MEASUREMENTS",
    "PAPER_LOOP",
    "TRACKING",
    "NORMALISED_CAMERA",
    "SERVO_KEYS",
    "Scenario",
    "ServoKey",
    "ServoParams",
    "load_scenario",
    "scenario_from_dict",
    "shipped_scenarios",
]

#: Measurement models a scenario can name.
MEASUREMENTS = ("ideal", "ideal-sampled", "contours", "image")

#: Controllers of the sampled loops (``[servo] controller``).
CONTROLLERS = ("paper", "mpc")

#: Cues of the final approach (``[servo] final_cue``, :mod:`epiopt.simulation`).
FINAL_CUES = ("goal", "moments")

#: Tracking modes of the sampled loops (:mod:`epiopt.simulation`).
TRACKING = ("predict", "gate", "off")

#: The sampled loop as the paper ran it, for ``Scenario.replace(**PAPER_LOOP)``: the
#: measurement held between frames (no tracking), the last command held on a failed frame,
#: no velocity limit and no leash. The defaults are safer (README, "The sampled loop").
PAPER_LOOP = {"tracking": "off", "on_failure": "hold", "v_max": math.inf,
              "omega_max": math.inf, "max_excursion_m": None}

#: The camera of the paper's Section 6 simulations: K = I (normalised units, fu = 1).
NORMALISED_CAMERA = Camera(1.0, 1.0, 0.0, 0.0, 320, 240)

_FILES = tables.TomlFiles("scenario", ("data", "scenarios"), ScenarioError)

_SCENARIO_META_KEYS = ("name", "description", "scene", "reference")

_POSITIVE = tables.real(positive=True)
_NONNEG = tables.real(nonneg=True)


def _focal_error(value):
    """A relative focal-length error: a number in (-1, 1)."""
    v = tables.real()(value)
    if not -1.0 < v < 1.0:
        raise tables.Invalid(f"must be a fraction in (-1, 1) such as 0.05, got {v}")
    return v


@dataclass(frozen=True)
class ServoParams:
    """Everything about one closed-loop run except the camera and the scene.

    Attributes mirror the ``[servo]`` keys of :data:`SERVO_KEYS` (poses as
    :class:`~epiopt.geometry.PlanarPose`, radians inside); the gains and phase options
    are grouped in :attr:`control` (:class:`~epiopt.control.ControlParams`). Each
    field's default and meaning is its ``[servo]`` key's (``metadata["doc"]``).
    """

    initial: PlanarPose = tables.param(doc="initial pose [x m, y m, alpha deg]",
                                       check=tables.instance(PlanarPose), read=tables.pose())
    desired: PlanarPose = tables.param(doc="desired pose [x m, y m, alpha deg]",
                                       check=tables.instance(PlanarPose), read=tables.pose())
    control: ControlParams = tables.param(
        doc="the gains and phase options (their keys are those of its fields)",
        default_factory=ControlParams, check=tables.instance(ControlParams))
    measurement: str = tables.param("ideal", doc=f"one of {MEASUREMENTS}",
                                    check=tables.choice(MEASUREMENTS))
    frame_rate_hz: float = tables.param(2.5, doc="camera frame rate of the sampled loop, Hz",
                                        check=_POSITIVE)
    duration_s: float = tables.param(60.0, doc="simulated time, s", check=_POSITIVE)
    output_rate_hz: float = tables.param(
        10.0, doc="sampling of the recorded trajectory of the continuous loop, Hz",
        check=_POSITIVE)
    latency_s: float = tables.param(
        0.0, doc="delay from a frame to its control being applied, s (sampled)", check=_NONNEG)
    pixel_noise_px: float = tables.param(
        0.0, doc="epipole direction noise, pixels at the principal point", check=_NONNEG)
    principal_point_error_px: float = tables.param(
        0.0, doc="error of the assumed u0, pixels", check=tables.real())
    principal_point_error_v_px: float = tables.param(
        0.0, doc="error of the assumed v0 (the horizon row), pixels (contours, image)",
        check=tables.real())
    focal_error: float = tables.param(
        0.0, doc="relative error of the focal length the robot assumes (contours, image)",
        check=_focal_error)
    horizon: str = tables.param(
        "given", doc='the horizon row v0: "given" or "estimate" (from the first frame)',
        check=tables.choice(("given", "estimate")))
    principal_column: str = tables.param(
        "given", doc='the principal column u0: "given" or "estimate" (the symmetric estimator)',
        check=tables.choice(("given", "estimate")))
    seed: int | None = tables.param(0, doc="seed of the measurement noise",
                                    check=tables.optional(tables.integer()))
    tol_position_m: float = tables.param(1e-3, doc="convergence tolerance on the position, m",
                                         check=_POSITIVE)
    tol_heading_deg: float = tables.param(0.1, doc="convergence tolerance on the heading, deg",
                                          check=_POSITIVE)
    on_failure: str = tables.param(
        "stop", doc='on a failed, ambiguous or gated frame: "stop", "hold" the last '
        'control, or "coast" on the track', check=tables.choice(("stop", "hold", "coast")))
    max_failed_frames: int = tables.param(
        5, doc="consecutive failed frames after which the run stops", check=tables.integer(1))
    max_distance_m: float = tables.param(
        100.0, doc="the run stops as diverged beyond this distance from the goal, m",
        check=_POSITIVE)
    check_visibility: bool = tables.param(
        True, doc="a frame fails when an object leaves the image (needs a scene)",
        check=tables.boolean())
    tracking: str = tables.param(
        "predict", doc=f"sampled loops: one of {TRACKING} (epiopt.simulation)",
        check=tables.choice(TRACKING))
    tracker: dict = tables.param(
        doc="options of epiopt.tracking.TrackerOptions (prior_distance_m, ...)",
        default_factory=dict, check=tables.mapping("a table of options"))
    max_gated_frames: int = tables.param(
        3, doc="consecutive frames rejected by the innovation gate after which the track "
        "is lost (and restarted)", check=tables.integer(1))
    probe_distance_m: float = tables.param(
        0.15, doc="longest probing motion along the optical axis that resolves an ambiguous "
        "first frame, m (0: none)", check=_NONNEG)
    final_approach_m: float = tables.param(
        0.05, doc="tracking = predict: drive straight to the tracked goal within this "
        "distance of it, m (0: never)", check=_NONNEG)
    final_cue: str | None = tables.param(
        None, doc=f"final approach: to the tracked goal or on the image moments, {FINAL_CUES}",
        check=tables.optional(tables.choice(FINAL_CUES)))
    max_excursion_m: float | None = tables.param(
        0.2, doc='sampled loops stop farther from the goal than the start plus this, m '
        '("none": never)', check=tables.optional(_POSITIVE),
        read=tables.word_or("none", None, _POSITIVE, "metres"))
    stop_on_converged: bool = tables.param(False, doc="end the run once converged",
                                           check=tables.boolean())
    n_ctrl: int | None = tables.param(
        None, doc="B-spline control points of the vision pipeline (its default if absent)",
        check=tables.optional(tables.integer(4)))
    estimator: dict = tables.param(
        doc="keyword options of epiopt.estimation.EpipoleEstimator (symmetric, ...)",
        default_factory=dict, check=tables.mapping("a table of options"))
    render_supersample: int = tables.param(
        4, doc="supersampling of rendered images (measurement = image)",
        check=tables.integer(1))
    render_noise_sigma: float = tables.param(
        0.0, doc="image noise of rendered images, grey levels", check=_NONNEG)
    robot: str = tables.param(
        "holonomic", doc=f"robot model, one of {ROBOTS} (epiopt.robots; the unicycle's "
        "law: epiopt.unicycle)", check=tables.choice(ROBOTS))
    unicycle: dict = tables.param(
        doc="robot = unicycle: options of epiopt.unicycle.UnicycleParams (k_rotate, ...)",
        default_factory=dict, check=tables.mapping("a table of options"))
    controller: str = tables.param(
        "paper", doc=f"one of {CONTROLLERS}: the laws, or epiopt.mpc once the goal is tracked",
        check=tables.choice(CONTROLLERS))
    mpc: dict = tables.param(
        doc="options of epiopt.mpc.MpcOptions (horizon, margin_deg, ...)",
        default_factory=dict, check=tables.mapping("a table of options"))

    def __post_init__(self) -> None:
        tables.check_fields(self, ScenarioError)
        if self.estimator.get("symmetric") and self.tracking != "off" and \
                self.measurement in ("contours", "image"):
            raise ScenarioError(
                "[servo] tracking must be \"off\" with estimator = { symmetric = true }: the "
                "symmetric estimator (Eq. (9)) assumes the camera on the circle through the "
                "goal (p = 1), which the tracked loop's probing and final approach leave")
        if self.principal_column == "estimate" and not self.estimator.get("symmetric"):
            raise ScenarioError(
                '[servo] principal_column = "estimate" needs estimator = { symmetric = true }: '
                "only the symmetric variant (Eq. (9)) tells a shifted u0 from a yaw of the "
                "camera (epiopt.estimation.horizon)")
        _check_unicycle(self)
        _check_final_cue(self)
        if self.controller == "mpc":
            self._check_mpc()
        dist = math.hypot(self.initial.x - self.desired.x, self.initial.y - self.desired.y)
        if dist >= self.max_distance_m:
            raise ScenarioError(
                f"the initial pose is {dist:.3g} m from the goal, beyond max_distance_m = "
                f"{self.max_distance_m} m")

    def _check_mpc(self) -> None:
        MpcOptions.from_dict(self.mpc)
        if self.tracking == "off":
            raise ScenarioError('[servo] controller = "mpc" needs the tracked goal: tracking '
                                'must be "predict" or "gate", not "off"')
        for name in ("v_max", "omega_max"):
            value = getattr(self.control, name)
            if value is not None and not math.isfinite(value):
                raise ScenarioError(f'[servo] controller = "mpc" needs a finite {name} (its '
                                    'velocity limits), got none')

    @property
    def final_cue_in_use(self) -> str:
        """``final_cue``, or where it is not given ``"moments"`` when they apply (contours
        or images, tracking on, the holonomic robot or the MPC) and ``"goal"`` otherwise."""
        if self.final_cue is not None:
            return self.final_cue
        moments = self.measurement in ("contours", "image") and self.tracking != "off" and (
            self.robot == "holonomic" or self.controller == "mpc")
        return "moments" if moments else "goal"

    @property
    def sampled(self) -> bool:
        """True for the sampled-data loop (every measurement but ``"ideal"``, and every
        measurement with ``controller = "mpc"``, a sampled controller)."""
        return self.measurement != "ideal" or self.controller == "mpc"

    def replace(self, **changes) -> ServoParams:
        """A copy with some fields changed (control fields are accepted too)."""
        ctrl_names = {f.name for f in fields(ControlParams)}
        ctrl = {k: changes.pop(k) for k in list(changes) if k in ctrl_names}
        if ctrl:
            changes["control"] = replace(self.control, **ctrl)
        return replace(self, **changes)


def _check_unicycle(p: ServoParams) -> None:
    """Refuse what the unicycle's loop cannot do (keys named)."""
    check_robot(p.robot)
    UnicycleParams.from_table(p.unicycle)  # unknown or bad options
    if p.robot != "unicycle":
        return
    if p.measurement != "ideal" and p.tracking == "off":
        raise ScenarioError(
            '[servo] robot = "unicycle" with tracking = "off" in a sampled loop '
            f'(measurement = "{p.measurement}"): the unicycle\'s last step needs the goal\'s '
            'depth, which the epipoles alone do not give (use tracking = "predict" or "gate")')
    if p.control.skip_translation or p.control.radius is not None or p.control.law != "sign":
        raise ScenarioError(
            '[servo] robot = "unicycle" uses epiopt.unicycle\'s law: the holonomic law\'s '
            'keys skip_translation, radius and law do not apply')


def _check_final_cue(p: ServoParams) -> None:
    """Refuse ``final_cue = "moments"`` where there are no contours to take moments of."""
    if p.final_cue != "moments":
        return
    if p.measurement not in ("contours", "image") or p.tracking == "off" or (
            p.robot != "holonomic" and p.controller != "mpc"):
        raise ScenarioError(
            '[servo] final_cue = "moments" needs measurement = "contours" or "image", '
            'tracking = "predict" or "gate", and robot = "holonomic" or controller = "mpc" '
            f'(got measurement = "{p.measurement}", tracking = "{p.tracking}", robot = '
            f'"{p.robot}", controller = "{p.controller}")')


class ServoKey(NamedTuple):
    """A ``[servo]`` key: its default (``...`` for a required key) and one-line meaning."""

    default: Any
    doc: str


def _servo_fields() -> dict[str, tuple[type, Any]]:
    """``[servo]`` key -> (record, field): the fields of ServoParams, ``control`` expanded."""
    out = {}
    for f in fields(ServoParams):
        owner, group = ((ControlParams, fields(ControlParams)) if f.name == "control"
                        else (ServoParams, (f,)))
        out.update({tables.key_of(g): (owner, g) for g in group if "doc" in g.metadata})
    return out


_SERVO_FIELDS = _servo_fields()

#: ``[servo]`` keys: default and one-line meaning (``...`` marks a required key), read
#: from the fields of :class:`ServoParams` and :class:`~epiopt.control.ControlParams`.
SERVO_KEYS: dict[str, ServoKey] = {
    key: ServoKey(tables.default_of(f), f.metadata["doc"])
    for key, (_, f) in _SERVO_FIELDS.items()
}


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


def _servo_params(table: tables.Table) -> ServoParams:
    required = [k for k, spec in SERVO_KEYS.items() if spec.default is ...]
    table.check_keys(required, [k for k in SERVO_KEYS if k not in required])
    values: dict[type, dict[str, Any]] = {ServoParams: {}, ControlParams: {}}
    for key, (owner, f) in _SERVO_FIELDS.items():
        if key in table:
            values[owner][f.name] = table.read(key, f.metadata["read"])
    control = table.build(ControlParams, **values[ControlParams])
    return table.build(ServoParams, control=control, **values[ServoParams])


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
    top = tables.Table(data, source, ScenarioError)
    if "servo" not in data:
        raise ScenarioError(f"{source}: missing table [servo]")
    meta: dict[str, str] = {}
    if "scenario" in top:
        meta_table = top.table("scenario")
        meta_table.check_keys(optional=_SCENARIO_META_KEYS)
        meta = {k: meta_table.read(k, tables.string()) for k in meta_table.data}
    params = _servo_params(top.table("servo"))
    scene_data = {k: v for k, v in data.items() if k not in ("servo", "scenario")}
    scene, camera = None, NORMALISED_CAMERA
    if "scene" in meta and scene_data:
        raise ScenarioError(f"{source}: give the scene either inline or as [scenario] scene, "
                            "not both")
    if "scene" in meta or "objects" in scene_data:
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
        camera = scene_module.camera_from_table(top.table("camera"))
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


def shipped_scenarios() -> list[str]:
    """Names of the scenarios shipped in ``epiopt/data/scenarios`` (``load_scenario(name)``)."""
    return _FILES.names()


def load_scenario(path) -> Scenario:
    """Load a scenario file, or a shipped scenario by name.

    Raises
    ------
    ScenarioError
        for a missing or unreadable file, invalid TOML, or a malformed scenario
        (the message names the file, table and key).
    """
    file = _FILES.load(path)
    return scenario_from_dict(file.data, file.source, file.base_dir)
