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
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np

from .errors import EpioptError
from .geometry import PlanarPose
from .scenario import load_scenario
from .scene import load_scene

__all__ = ["StartRanges", "random_starts", "run_start", "start_study", "summarise_starts"]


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


def run_start(item: dict) -> dict:
    """One run of a study (a picklable work item).

    ``item``: ``scenario`` (name or file), ``scene`` (name, or None for the scenario's),
    ``start`` ``[x m, y m, alpha deg]``, ``overrides`` (``[servo]`` keys).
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
    speed = np.hypot(res.controls[:, 0], res.controls[:, 1])
    tracks = [f.track for f in res.frames]
    return {
        "start": list(item["start"]), "start_distance_m": start_d,
        "converged": bool(res.converged), "success": bool(res.success),
        "stop_kind": res.stop_kind.value, "reason": res.reason,
        "position_error_m": res.position_error_m,
        "orientation_error_deg": res.orientation_error_deg,
        "time_to_converge_s": res.time_to_converge_s,
        "max_distance_m": float(res.position_errors.max()),
        "excursion_m": float(res.position_errors.max() - start_d),
        "max_speed_m_s": float(speed.max()), "max_omega_rad_s": float(
            np.abs(res.controls[:, 2]).max()),
        "frames": len(res.frames), "failed_frames": sum(not f.success for f in res.frames),
        "gated_frames": tracks.count("gated"), "tracks_lost": tracks.count("lost"),
        "probing_frames": sum(f.phase == "probe" for f in res.frames),
        "wall_time_s": time.perf_counter() - t0,
    }


def start_study(scenario: str, starts, *, scene: str | None = None,
                overrides: dict | None = None, executor=None, quiet: bool = True,
                desc: str = "starts") -> list[dict]:
    """Run ``scenario`` from each start (``PlanarPose`` list); one record per run."""
    from .parallel import parallel_map

    items = [{"scenario": scenario, "scene": scene, "overrides": dict(overrides or {}),
              "start": [s.x, s.y, math.degrees(s.alpha)]} for s in starts]
    return parallel_map(run_start, items, executor=executor, progress=not quiet, desc=desc)


def summarise_starts(runs: list[dict], *, leash_m: float | None, limits) -> dict:
    """Fractions converged / stopped with a reason, the leash and the limits kept."""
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
        "ranges": asdict(StartRanges()),
    }
