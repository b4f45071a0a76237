"""Shared factories of the tests (import with ``from factories import ...``).

Small functions returning :class:`epiopt.scene.Scene` objects and pose pairs, so that every
test module uses the same geometry. The paper's poses and shipped scenes come from the
package (:func:`epiopt.scene.paper_poses`, :func:`epiopt.scene.default_scene`), which the
experiments use too. Also here, each shared by several test modules: the estimation tests'
scenes, exact splines and error measures; two measurement models of the sampled loop (test
doubles); the Fig. 11 servo parameters; a scene file's ``[camera]`` table; a figure script
that declares its registry entry.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from epiopt.contours import fit_closed_bspline
from epiopt.control import ControlParams
from epiopt.geometry import Camera, PlanarPose, circular_pose, inverse_displacements
from epiopt.measurement import IdealSampledMeasurement, Measurement
from epiopt.scenario import ServoParams
from epiopt.scene import Ellipsoid, Scene, Sphere, default_scene, load_scene, paper_poses

__all__ = [
    "DECLARED",
    "FAKE",
    "NEW_NAMES",
    "PAPER_NAMES",
    "ESTIMATION_N_CTRL",
    "ConstantMeasurement",
    "FlakyMeasurement",
    "baseline_error_deg",
    "camera_toml",
    "circle_poses",
    "circular_scene",
    "desired_pose",
    "ellipsoid_scene",
    "estimate_error",
    "estimation_scene",
    "exact_splines",
    "general_initial_pose",
    "circular_initial_pose",
    "min_estimate_error",
    "one_sphere_scene",
    "paper_camera",
    "paper_pose_pairs",
    "paper_scene",
    "pose_pair_truth",
    "random_pose_pairs",
    "sphere_pair_scene",
    "translation_poses",
    "two_object_scene",
    "unknown_radius",
    "write_fake",
    "write_file",
    "write_declared",
]


def paper_camera() -> Camera:
    """The 320x240 camera with principal point (160, 120) px and fu = fv = 400 px."""
    return Camera(400.0, 400.0, 160.0, 120.0, 320, 240)


def write_file(folder: Path, name: str, text: str) -> Path:
    """Write ``text`` to ``folder/name`` and return the path."""
    path = folder / name
    path.write_text(text)
    return path


def camera_toml(camera: Camera | None = None) -> str:
    """The ``[camera]`` table of a scene file for ``camera`` (:func:`paper_camera` if None).

    One ``key = value`` line per field, floats written as Python writes them
    (``fu = 400.0``), so that tests can edit a line by its text.
    """
    camera = camera or paper_camera()
    keys = ("fu", "fv", "u0", "v0", "width", "height")
    return "[camera]\n" + "".join(f"{k} = {getattr(camera, k)!r}\n" for k in keys)


def paper_scene() -> Scene:
    """The default scene: football and sphere of the paper's general-motion experiment."""
    return default_scene()


def circular_scene() -> Scene:
    """The football alone (the paper's circular experiment, Fig. 16)."""
    return load_scene("circular")


def two_object_scene() -> Scene:
    """Alias of :func:`paper_scene` (two objects: enough for the asymmetric estimator)."""
    return default_scene()


def one_sphere_scene(center=(-0.7, 0.4, -0.3), radius=0.1) -> Scene:
    """A single sphere below the camera, on the far side of the paper's circle."""
    return Scene(paper_camera(), (Sphere(center, radius, name="ball"),))


def ellipsoid_scene(center=(-0.7, 0.4, -0.3), semi_axes=(0.14, 0.085, 0.085),
                    yaw_deg=-30.0) -> Scene:
    """A single yawed ellipsoid below the camera."""
    return Scene(paper_camera(),
                 (Ellipsoid(center, semi_axes, yaw=math.radians(yaw_deg), name="egg"),))


def desired_pose() -> PlanarPose:
    """The paper's desired pose (1, 0, 180 deg)."""
    return paper_poses()["desired"]


def circular_initial_pose() -> PlanarPose:
    """The paper's circular initial pose (0.5, -0.866, 120 deg), polar angle -60 deg."""
    return paper_poses()["initial_circular"]


def general_initial_pose() -> PlanarPose:
    """The paper's general-motion initial pose (1, -1.732, 120 deg)."""
    return paper_poses()["initial_general"]


def circle_poses(n: int = 7, start_deg: float = -60.0, stop_deg: float = 0.0,
                 radius: float = 1.0) -> list[PlanarPose]:
    """Poses on the paper's circle looking at its centre, polar angles start..stop (deg)."""
    return [circular_pose(math.radians(p), radius) for p in np.linspace(start_deg, stop_deg, n)]


def translation_poses(n: int = 5) -> list[PlanarPose]:
    """Poses on the paper's translation from the general initial pose to the circle."""
    a, b = general_initial_pose(), circular_initial_pose()
    return [PlanarPose(a.x + t * (b.x - a.x), a.y + t * (b.y - a.y), a.alpha)
            for t in np.linspace(0.0, 1.0, n)]


def paper_pose_pairs() -> list[tuple[PlanarPose, PlanarPose]]:
    """(actual, desired) pairs along the paper's trajectories, desired = (1, 0, 180 deg).

    Circle poses at polar -60, -45, -30, -15, -5 deg and three translation poses.
    """
    d = desired_pose()
    actual = circle_poses(5, -60.0, -15.0) + [circular_pose(math.radians(-5.0))]
    actual += translation_poses(3)[:2]
    return [(a, d) for a in actual]


def random_pose_pairs(n: int, seed: int = 0, scene: Scene | None = None,
                      ) -> list[tuple[PlanarPose, PlanarPose]]:
    """``n`` seeded (actual, desired) pairs from which every object of ``scene`` is visible.

    The actual camera is on a circle of radius 1 to 2 m about the origin at a polar angle
    in [-60, 0] deg, looking at the origin up to +-5 deg; the desired pose is the paper's.
    Pairs whose views fail :meth:`Scene.visibility` are redrawn.
    """
    scene = scene or default_scene()
    rng = np.random.default_rng(seed)
    d = desired_pose()
    out = []
    for _ in range(200 * n):
        if len(out) == n:
            break
        phi = math.radians(rng.uniform(-60.0, -3.0))
        r = rng.uniform(1.0, 2.0)
        dalpha = math.radians(rng.uniform(-5.0, 5.0))
        a = PlanarPose(r * math.cos(phi), r * math.sin(phi), phi + math.pi + dalpha)
        if scene.visibility(a, margin=3.0).ok:
            out.append((a, d))
    if len(out) < n:  # pragma: no cover - the default scene always gives enough
        raise RuntimeError(f"could only draw {len(out)} visible pose pairs")
    return out


# --------------------------------------------------------------------------- estimation
#: Control points of the splines fitted to exact contours by :func:`exact_splines`.
ESTIMATION_N_CTRL = 48


def estimation_scene() -> Scene:
    """Two yawed ellipsoids at different heights below the camera: two conditions each."""
    return Scene(paper_camera(), (
        Ellipsoid([-0.65, 0.55, -0.35], [0.15, 0.07, 0.08], yaw=math.radians(-40)),
        Ellipsoid([-0.8, 0.2, -0.25], [0.06, 0.12, 0.07], yaw=math.radians(25)),
    ))


def sphere_pair_scene() -> Scene:
    """Two spheres below the camera (about where the paper's football and ball lie)."""
    return Scene(paper_camera(), (Sphere([-0.61, 0.51, -0.335], 0.09),
                                  Sphere([-0.75, 0.27, -0.33], 0.09)))


def exact_splines(scene: Scene, pose: PlanarPose, n_ctrl: int = ESTIMATION_N_CTRL):
    """Splines fitted to 400 exact samples of every apparent contour."""
    vis = scene.visibility(pose)
    assert vis.ok, vis.problems  # a precondition of the test, not a check of the code
    return [fit_closed_bspline(c.sample(400), n_ctrl=n_ctrl)
            for c in scene.apparent_contours(pose)]


def baseline_error_deg(rho_est: float, rho_true: float, fu: float = 400.0) -> float:
    """Angle between estimated and true baseline directions (lines), degrees."""
    a = math.degrees(math.atan2(1.0, fu * rho_est))
    b = math.degrees(math.atan2(1.0, fu * rho_true))
    d = abs(a - b) % 180.0
    return min(d, 180.0 - d)


def estimate_error(res, truth) -> float:
    """Larger baseline error (degrees) of an estimate's two epipoles against ``truth``."""
    return max(baseline_error_deg(res.rho_a, truth[0]), baseline_error_deg(res.rho_d, truth[1]))


def min_estimate_error(res, truth) -> float:
    """Error of the best of the minima listed (is the truth among them?)."""
    return min(max(baseline_error_deg(m.rho_a, truth[0]), baseline_error_deg(m.rho_d, truth[1]))
               for m in res.minima)


def pose_pair_truth(actual, desired):
    """The default scene's camera and the exact ``(rho_a, rho_d)`` of two poses.

    The poses as given on the command line: ``(x m, y m, alpha deg)``, strings or numbers.
    """
    cam = default_scene().camera
    a = PlanarPose.from_degrees(*(float(x) for x in actual))
    d = PlanarPose.from_degrees(*(float(x) for x in desired))
    return cam, inverse_displacements(cam, a, d)


# --------------------------------------------------------------------------- closed loops
def unknown_radius(delta_deg, r_hat0, **kw):
    """Servo parameters of Fig. 11: on the unit circle, ``delta_deg`` before the goal."""
    kw.setdefault("duration_s", 150.0)
    kw.setdefault("output_rate_hz", 2.0)
    return ServoParams(initial=circular_pose(-math.radians(delta_deg)),
                       desired=circular_pose(0.0),
                       control=ControlParams(lambda_r=1.0, lambda_a=0.1, r_hat0=r_hat0),
                       tol_position_m=1e-4, tol_heading_deg=0.01, **kw)


class FlakyMeasurement:
    """Exact epipoles, except at the listed frames (a failed estimate)."""

    name = "flaky"

    def __init__(self, camera, desired, fail_frames):
        self.inner = IdealSampledMeasurement(camera, desired)
        self.fail = set(fail_frames)
        self.k = 0

    def measure(self, pose):
        k, self.k = self.k, self.k + 1
        if k in self.fail:
            return Measurement.failure(f"simulated estimator failure at frame {k}")
        return self.inner.measure(pose)


class ConstantMeasurement:
    """The same successful measurement ``(rho_a, rho_d)`` at every frame."""

    name = "constant"

    def __init__(self, rho_a, rho_d):
        self.rho = (rho_a, rho_d)

    def measure(self, pose):
        return Measurement(*self.rho)


# --------------------------------------------------------------------------- figure scripts
#: The paper figures the issue asks `--list` to name, in this order.
PAPER_NAMES = ["fig06", "fig07", "fig11", "fig12", "fig13", "fig16", "fig17",
               "fig19", "fig20", "fig21", "fig22"]


#: The new figures the lead's design asks for (at least these).
NEW_NAMES = {"bench_estimation", "stability", "robustness", "realphotos",
             "bench_contours", "bench_bspline", "bench_servo", "relations"}

#: A figure script that declares its registry entry (``%``-formatted with key, paper,
#: order), with a broken import: the registry must list it without importing it.
DECLARED = '''\
"""A figure script that declares itself."""
import sys

import no_such_module_anywhere  # a broken import: the script is listed all the same

#: Registry entry.
FIGURE = {
    "key": "%(key)s",
    "paper": %(paper)s,
    "order": %(order)d,
    "figures": [["%(key)s", "a figure " "in two literals"], ["%(key)s_b", "its twin"]],
    "data": [["FAKE_DATA", "some/folder"], [None, "other/folder"]],
}
'''


def write_declared(folder: Path, script: str, key: str, *, paper=False, order=10) -> Path:
    """Write :data:`DECLARED` as ``folder/script``, declaring ``key``."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / script
    path.write_text(DECLARED % {"key": key, "paper": paper, "order": order}, encoding="utf-8")
    return path


#: A stand-in figure script (no declaration) that writes ``data.json`` and a figure,
#: appends its name to ``$FAKE_COUNTER`` and then behaves as told: ``"ok"``, ``"fail"``
#: (a failed self-check), ``"crash"`` or ``"sleep"`` (60 s).
FAKE = '''\
import argparse, os, pathlib, sys, time
p = argparse.ArgumentParser()
p.add_argument("--out", required=True)
p.add_argument("--quick", action="store_true")
p.add_argument("--jobs", type=int, default=1)
p.add_argument("--scheduler")
p.add_argument("--quiet", action="store_true")
a = p.parse_args()
out = pathlib.Path(a.out)
counter = os.environ.get("FAKE_COUNTER")
if counter:
    with open(counter, "a") as f:
        f.write(pathlib.Path(__file__).name + "\\n")
(out / "data.json").write_text('{"quick": %s, "jobs": %d}' % (str(a.quick).lower(), a.jobs))
BEHAVIOUR = "{behaviour}"
if BEHAVIOUR == "fail":
    print("fake: self-check failed: the claim does not hold", file=sys.stderr)
    sys.exit(1)
if BEHAVIOUR == "crash":
    raise RuntimeError("boom")
if BEHAVIOUR == "sleep":
    (out / "started").write_text("yes")
    time.sleep(60)
(out / "figure.png").write_bytes(b"not really a png")
print("fake: done")
'''


def write_fake(folder: Path, script: str, behaviour: str = "ok") -> Path:
    """Write :data:`FAKE` as ``folder/script``, behaving as ``behaviour``."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / script
    path.write_text(FAKE.replace("{behaviour}", behaviour), encoding="utf-8")
    return path


# ------------------------------------------------------------------ figure scripts

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"


def import_script(name: str):
    """A figure script of experiments/ as a module (its sibling _common importable)."""
    import importlib

    import pytest

    with pytest.MonkeyPatch.context() as mp:
        mp.syspath_prepend(str(EXPERIMENTS))
        return importlib.import_module(name)


def trust_full_run(data: dict) -> dict:
    """Quick bench_trust data turned into a full run's (every target scored, no timing)."""
    import copy

    d = copy.deepcopy(data)
    d["quick"], d["check_timing"] = False, False
    for block in d["summary"].values():
        for m in block.values():
            m.update(confident_wrong_frac=0.0, confident_frac=0.95, median_deg=0.01,
                     p95_deg=0.5, within_2std_a=0.95, within_2std_d=0.95, n_confident=150,
                     confident_wrong=0)
    d["timing"].update(warm_median_ms=100.0, cold_median_ms=1000.0)
    return d


def default_sigint() -> None:
    """``preexec_fn`` of a child the tests interrupt: SIGINT back to its default action (a
    test run started in the background of a non-interactive shell ignores SIGINT, and a
    child inherits that)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)
