"""Random-start studies of the servo loop: does it reach the goal, and does it stay safe?

A study draws starts around a scenario's goal (seeded), each one seeing every object of
the scene, runs the loop from each (any measurement, on a process pool), and scores
every run: converged (within the tolerances), or stopped with a reason; the largest
distance from the goal against the start's plus the leash; the largest commanded
speeds against the limits. ``experiments/bench_tracking.py`` runs it on the default
scene and a three-object scene (``epiopt reproduce tracking``).

Starts (:func:`random_starts`): the position at a distance drawn uniformly in
``distance_m`` from the goal, in a direction drawn uniformly over a turn; the heading
pointing at the centroid of the objects, turned by a uniform ``heading_jitter_deg``;
kept when every object is fully in the image with ``margin_px`` and none overlap
(:meth:`epiopt.scene.Scene.visibility`).

Comparisons (``experiments/bench_mpc.py``, ``epiopt reproduce mpc``): each record of
:func:`run_start` also carries the robot and the controller it ran with, the length of
its recorded path (:func:`path_length_m`), and how close any object's image came to the
image border over the recorded poses (:func:`border_distance_px`, the smallest over the
run; ``in_view_throughout`` when it stayed >= 0 px: every contour wholly inside the
image at every recorded pose). :func:`comparison_overrides` turns a (robot, controller)
pair into ``[servo]`` overrides, refusing a pair this version cannot run with a
:class:`~epiopt.errors.ScenarioError`; :func:`summarise_comparison` scores the runs of
each (robot, controller, measurement).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np

from .errors import EpioptError, ScenarioError, SceneError
from .geometry import PlanarPose
from .scenario import SERVO_KEYS, load_scenario
from .scene import load_scene

__all__ = ["DEFAULT_CHOICES", "StartRanges", "border_distance_px", "comparison_overrides",
           "path_length_m", "random_starts", "run_start", "start_study",
           "summarise_comparison", "summarise_starts", "view_margins_px"]

#: The ``[servo]`` keys a comparison varies and the value of each that a version without
#: the key runs (its only behaviour): ``robot`` and ``controller``.
DEFAULT_CHOICES = {"robot": "holonomic", "controller": "paper"}


@dataclass(frozen=True)
class StartRanges:
    """How starts are drawn around the goal (module docstring)."""

    distance_m: tuple[float, float] = (0.4, 1.0)
    heading_jitter_deg: float = 10.0
    margin_px: float = 5.0
    max_draws: int = 20000


def random_starts(scene, desired: PlanarPose, n: int, seed: int,
                  ranges: StartRanges = StartRanges()) -> list[PlanarPose]:
    """``n`` seeded starts around ``desired`` that see every object of ``scene``."""
    rng = np.random.default_rng(seed)
    centroid = np.mean([o.center[:2] for o in scene.objects], axis=0)
    out: list[PlanarPose] = []
    for _ in range(ranges.max_draws):
        r = rng.uniform(*ranges.distance_m)
        b = rng.uniform(-math.pi, math.pi)
        x, y = desired.x + r * math.cos(b), desired.y + r * math.sin(b)
        head = math.atan2(centroid[1] - y, centroid[0] - x) \
            + math.radians(rng.uniform(-1.0, 1.0) * ranges.heading_jitter_deg)
        pose = PlanarPose(x, y, math.remainder(head, 2 * math.pi))
        if scene.visibility(pose, margin=ranges.margin_px).ok:
            out.append(pose)
            if len(out) == n:
                return out
    raise EpioptError(f"only {len(out)} of {n} starts see every object after "
                      f"{ranges.max_draws} draws")


def path_length_m(poses) -> float:
    """Length of the polyline through the positions of ``poses`` (rows ``[x m, y m, ...]``), m."""
    P = np.asarray(poses, dtype=float).reshape(len(poses), -1)
    return float(np.sum(np.hypot(np.diff(P[:, 0]), np.diff(P[:, 1]))))


def border_distance_px(scene, pose: PlanarPose) -> float:
    """Smallest distance of any object's image to the image border from ``pose``, pixels.

    Per object, the distance of its exact apparent contour's bounding box
    (:meth:`epiopt.scene.Conic.bbox`) to the nearest side of the image
    ``[-0.5, width - 0.5] x [-0.5, height - 0.5]`` (the convention of
    :meth:`epiopt.scene.Scene.visibility`, whose ``inside`` with ``margin`` m holds exactly
    when this is >= m); negative when a contour crosses the border (by how far its box
    reaches beyond it); ``-inf`` when an object is behind the camera or straddles its
    plane (no closed contour).
    """
    try:
        conics = scene.apparent_contours(pose)
    except SceneError:
        return -math.inf
    cam = scene.camera
    out = math.inf
    for c in conics:
        u0, u1, v0, v1 = c.bbox()
        out = min(out, u0 + 0.5, cam.width - 0.5 - u1, v0 + 0.5, cam.height - 0.5 - v1)
    return float(out)


def view_margins_px(scene, poses) -> np.ndarray:
    """:func:`border_distance_px` at each row ``[x m, y m, alpha rad]`` of ``poses``."""
    return np.array([border_distance_px(scene, PlanarPose(float(x), float(y), float(a)))
                     for x, y, a in np.asarray(poses, dtype=float)], dtype=float)


def comparison_overrides(scenario, robot: str, controller: str, **servo) -> dict:
    """The ``[servo]`` overrides that run ``scenario`` with ``robot`` and ``controller``.

    ``servo``: more ``[servo]`` keys of the runs (``measurement``, ...), returned with
    them. A key this version does not know is left out when its value is the one it
    always runs (:data:`DEFAULT_CHOICES`), so that a comparison runs unchanged before and
    after the key exists; the overrides are checked by building the scenario once.

    Raises
    ------
    ScenarioError
        when the pair is not available: a key this version lacks with another value,
        or a value (or a combination with ``servo`` and the scenario) that its
        ``[servo]`` table refuses.
    """
    if isinstance(scenario, str):
        scenario = load_scenario(scenario)
    out = dict(servo)
    for key, value in (("robot", robot), ("controller", controller)):
        if key in SERVO_KEYS:
            out[key] = value
        elif value != DEFAULT_CHOICES[key]:
            raise ScenarioError(f"[servo] {key} = {value!r} is not available in this version "
                                f"(no [servo] key {key!r}; it runs {DEFAULT_CHOICES[key]!r})")
    scenario.replace(**out)  # a refused value or combination raises ScenarioError here
    return out


def _command_norms(controls: np.ndarray) -> tuple[float, float]:
    """Largest speed (m/s) and turn rate (rad/s) of recorded commands: holonomic rows
    ``[u_x, u_y, omega]`` or unicycle rows ``[v, omega]``."""
    c = np.asarray(controls, dtype=float)
    speed = np.abs(c[:, 0]) if c.shape[1] == 2 else np.hypot(c[:, 0], c[:, 1])
    return float(speed.max()), float(np.abs(c[:, -1]).max())


def run_start(item: dict) -> dict:
    """One run of a study (a picklable work item).

    ``item``: ``scenario`` (name or file), ``scene`` (name, or None for the scenario's),
    ``start`` ``[x m, y m, alpha deg]``, ``overrides`` (``[servo]`` keys), optionally
    ``trajectory`` (True: the record adds the recorded path, ``trajectory = {"t": [s],
    "pose_deg": [[x m, y m, alpha deg], ...]}``, and the goal, ``desired_deg``).

    The record (JSON-ready): the outcome, errors, excursion and largest commands, frame
    counts, and for comparisons ``robot``, ``controller``, ``measurement``,
    ``path_length_m`` (:func:`path_length_m` of the recorded poses), ``min_border_px``
    (the smallest :func:`border_distance_px` over them; None without a scene),
    ``in_view_throughout`` (``min_border_px >= 0``), and the median and 95th percentile
    of the frames' ``frame_time_s`` (measurement and the controller's decision),
    ``frame_time_ms_median`` and ``frame_time_ms_p95`` (None without timed frames), and
    ``mpc_time_ms``, the MPC's solve time of each frame it solved (ms; empty without the
    MPC).
    """
    scenario = load_scenario(item["scenario"])
    if item.get("scene"):
        scenario = scenario.replace(scene=load_scene(item["scene"]))
    x, y, a = item["start"]
    scenario = scenario.replace(initial=PlanarPose(x, y, math.radians(a)),
                                **item.get("overrides", {}))
    from .simulation import simulate

    t0 = time.perf_counter()
    res = simulate(scenario)
    p = scenario.params
    start_d = math.hypot(x - p.desired.x, y - p.desired.y)
    speed, omega = _command_norms(res.controls)
    tracks = [f.track for f in res.frames]
    border = (float(view_margins_px(scenario.scene, res.poses).min())
              if scenario.scene is not None else None)
    ft = np.array([f.frame_time_s for f in res.frames], dtype=float) * 1e3
    ft = ft[np.isfinite(ft)]
    mpc_ms = [round(1e3 * f.mpc_time_s, 3) for f in res.frames if math.isfinite(f.mpc_time_s)]
    out = {
        "start": list(item["start"]), "start_distance_m": start_d,
        "converged": bool(res.converged), "success": bool(res.success),
        "stop_kind": res.stop_kind.value, "reason": res.reason,
        "position_error_m": res.position_error_m,
        "orientation_error_deg": res.orientation_error_deg,
        "time_to_converge_s": res.time_to_converge_s,
        "max_distance_m": float(res.position_errors.max()),
        "excursion_m": float(res.position_errors.max() - start_d),
        "max_speed_m_s": speed, "max_omega_rad_s": omega,
        "frames": len(res.frames), "failed_frames": sum(not f.success for f in res.frames),
        "gated_frames": tracks.count("gated"), "tracks_lost": tracks.count("lost"),
        "probing_frames": sum(f.phase == "probe" for f in res.frames),
        "wall_time_s": time.perf_counter() - t0,
        "robot": p.robot, "controller": p.controller,
        "measurement": p.measurement, "path_length_m": path_length_m(res.poses),
        "min_border_px": border,
        "in_view_throughout": None if border is None else bool(border >= 0.0),
        "frame_time_ms_median": float(np.median(ft)) if ft.size else None,
        "frame_time_ms_p95": float(np.percentile(ft, 95)) if ft.size else None,
        "mpc_time_ms": mpc_ms,
    }
    if item.get("trajectory"):
        out["trajectory"] = {
            "t": res.times.tolist(),
            "pose_deg": np.column_stack([res.poses[:, :2], np.degrees(res.poses[:, 2])]
                                        ).tolist()}
        out["desired_deg"] = [p.desired.x, p.desired.y, math.degrees(p.desired.alpha)]
    return out


def start_study(scenario: str, starts, *, scene: str | None = None,
                overrides: dict | None = None, executor=None, quiet: bool = True,
                desc: str = "starts") -> list[dict]:
    """Run ``scenario`` from each start (``PlanarPose`` list); one record per run."""
    from .parallel import parallel_map

    items = [{"scenario": scenario, "scene": scene, "overrides": dict(overrides or {}),
              "start": [s.x, s.y, math.degrees(s.alpha)]} for s in starts]
    return parallel_map(run_start, items, executor=executor, progress=not quiet, desc=desc)


def summarise_starts(runs: list[dict], *, leash_m: float | None, limits,
                     ranges: StartRanges | None = None) -> dict:
    """Fractions converged / stopped with a reason, the leash and the limits kept.

    ``ranges``: how the starts were drawn (recorded; the defaults when None).
    """
    n = len(runs)
    conv = [r for r in runs if r["converged"]]
    stopped = [r for r in runs if not r["converged"]]
    v_max, w_max = limits
    return {
        "runs": n, "converged": len(conv), "fraction_converged": len(conv) / max(n, 1),
        "stopped_with_reason": sum(bool(r["reason"]) for r in stopped),
        "stop_kinds": {k: sum(r["stop_kind"] == k for r in runs)
                       for k in sorted({r["stop_kind"] for r in runs})},
        "max_excursion_m": max((r["excursion_m"] for r in runs), default=math.nan),
        "within_leash": leash_m is None or all(r["excursion_m"] <= leash_m + 1e-9
                                               for r in runs),
        "within_limits": all(r["max_speed_m_s"] <= v_max * (1 + 1e-9)
                             and r["max_omega_rad_s"] <= w_max * (1 + 1e-9) for r in runs),
        "median_time_to_converge_s": float(np.median([r["time_to_converge_s"]
                                                      for r in conv])) if conv else None,
        "median_wall_time_s": float(np.median([r["wall_time_s"] for r in runs])),
        "ranges": asdict(ranges or StartRanges()),
    }


def _median(values) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.median(v)) if v else None


def summarise_comparison(runs: list[dict]) -> dict:
    """Scores of the runs of one (robot, controller, measurement), from :func:`run_start`.

    Returns ``runs``; ``converged`` and ``success_in_view`` (converged with every object
    in view throughout: the comparison's success) with their fractions; ``in_view``
    (runs with every object in view throughout); medians of ``path_length_m`` and
    ``time_to_converge_s`` over the converged runs; the smallest and the median
    ``min_border_px`` over all runs; ``stop_kinds``; the median wall time; the medians
    over the runs of their frame times' median and 95th percentile (ms); the median and
    95th percentile of the MPC's solve times over every frame of every run (ms; None
    without the MPC).
    """
    n = len(runs)
    conv = [r for r in runs if r["converged"]]
    ok = [r for r in conv if r["in_view_throughout"]]
    borders = [r["min_border_px"] for r in runs if r["min_border_px"] is not None]
    mpc = np.array([v for r in runs for v in r.get("mpc_time_ms", ())], dtype=float)
    return {
        "runs": n, "converged": len(conv), "fraction_converged": len(conv) / max(n, 1),
        "success_in_view": len(ok), "fraction_success_in_view": len(ok) / max(n, 1),
        "in_view": sum(bool(r["in_view_throughout"]) for r in runs),
        "median_path_length_m": _median(r["path_length_m"] for r in conv),
        "median_time_to_converge_s": _median(r["time_to_converge_s"] for r in conv),
        "min_border_px": float(min(borders)) if borders else None,
        "median_min_border_px": _median(borders),
        "stop_kinds": {k: sum(r["stop_kind"] == k for r in runs)
                       for k in sorted({r["stop_kind"] for r in runs})},
        "median_wall_time_s": _median(r["wall_time_s"] for r in runs),
        "frame_time_ms_median": _median(r.get("frame_time_ms_median") for r in runs),
        "frame_time_ms_p95": _median(r.get("frame_time_ms_p95") for r in runs),
        "mpc_time_ms_median": float(np.median(mpc)) if mpc.size else None,
        "mpc_time_ms_p95": float(np.percentile(mpc, 95)) if mpc.size else None,
    }
