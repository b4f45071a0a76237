"""The trust benchmark's sets, their estimators and scoring (``experiments/bench_trust.py``).

The estimator states its own trust (``epiopt.estimation``): ``res.success`` is True only
when exactly one candidate is left after the orientation (cheirality) checks, the priors
and a chi-square test, and its first-order standard deviation ``res.std_deg`` (degrees,
views a and d) is at most ``EstimatorOptions.max_std_deg``; otherwise the estimate is
ambiguous (``res.ambiguous``: several candidates left) or failed. The benchmark measures,
on rendered images of seeded random configurations, how often it is confident, how often
a confident answer is wrong, how accurate the confident answers are and whether their
stated standard deviations describe their errors.

Example::

    records = [run_one(item) for item in work_items(quick=True)]
    set_summary([r for r in records if r["set"] == "near"], "calibrated")

Sets (seeds in :data:`SEEDS`; the contour-noise factor ``EstimatorOptions.noise_factor``
was calibrated on other configurations, ``make_configurations`` seed 777, so none of the
seeds here is 777; the sets and the targets were fixed and committed before the benchmark
was first run). Every set has :data:`N_PER_SET` = 200 configurations,
configuration ``i`` drawn from ``numpy.random.default_rng([seed, i])``
(:func:`epiopt.configurations.draw_configurations`, which rejects a draw at its first
unusable object and has the distribution of ``make_configurations``), with the default
ranges of :class:`epiopt.configurations.ConfigurationRanges` (``|theta|`` 5-60 deg,
``p`` 0.6-1.6, ``r_des`` 0.8-1.3 m, floor 0.30-0.42 m below the cameras) and its
acceptance rule (every contour inside both images with a 3 px margin, two contours at
least 4 px apart, every semi-minor axis at least 5 px) unless said otherwise
(:func:`work_items`, :func:`draw_item`):

``near``
    two rugby-ball-like prolate spheroids in the disc of radius 0.5 m about ``o``, the
    point where both optical axes meet (placement "centre", ``recipe_objects``); the
    camera of the default scene (320x240, fu = fv = 400 px, principal point (160, 120));
    as ``experiments/bench_estimation.py``'s set 'near'.
``general``
    the same objects along the desired camera's view, 0.8-3 m from it (placement
    "view"); bench_estimation's set 'general'.
``circle``
    the paper's circle: ``p = 1`` (both cameras at the same distance from ``o``),
    ``|theta|`` uniform in [2, 90] deg with a random sign (``CIRCLE_RANGES``), two
    objects, each of a kind uniform over ``OBJECT_KINDS`` (sphere, football, rugby,
    tri-axial ellipsoid) and a placement uniform over "view" and "centre"
    (:func:`epiopt.configurations.circle_configurations`): :data:`N_CIRCLE_RANDOM` = 170
    of them; plus :data:`N_CIRCLE_DEFAULT` = 30 pose pairs of the shipped default scene
    (football and sphere) on its circle, radius 1 m about the origin, desired pose
    (1, 0, 180 deg), the actual camera at polar angle ``-theta`` looking at the centre,
    ``|theta|`` uniform in [2, 60] deg with a random sign
    (:func:`epiopt.configurations.default_circle_pairs`, seed ``SEEDS["circle-default"]``).
    Where not both objects are in view (margin, gap and size as above) the draw is
    rejected and redrawn, so the pairs are uniform over the part of the range where
    they fit: for the default scene, ``theta > 0`` (the paper's side of the circle),
    every ``|theta|`` in [2, 60] deg; from the other side its objects leave the image. A
    pair not found in 10000 draws is an error (the run stops): it does not happen here.
``small``
    the ``near`` recipe with a camera of fu = fv = 250 px (320x240, principal point
    (160, 120)): wider field of view, smaller objects in the image.
``mirror``
    mirror-symmetric scenes (:func:`epiopt.configurations.mirror_configurations`): the
    poses of ``near`` and two objects in the disc about ``o``, each a sphere, an upright
    spheroid (vertical axis of revolution) or a prolate spheroid lying on the floor with
    its long axis parallel or perpendicular to the line of centres (uniform over the
    four), so that the vertical plane through both centres is a mirror plane of the
    scene and every pose pair has a second, mirrored, solution for the epipoles.
``three``
    the ``near`` recipe with three rugby balls.
Variants (:data:`VARIANTS`, :func:`run_one`)
    ``uncalibrated``: ``EpipoleEstimator(K)`` with ``Prior(focal_range=(0.8 fu, 1.2 fu))``
    (a focal length known to +-20 %, :data:`FOCAL_RANGE`), no focal length given;
    ``calibrated``: ``EpipoleEstimator(K, calibrated=True)`` with ``focal=fu``. Default
    ``EstimatorOptions`` otherwise.
Contours
    Both views rendered at 320x240 (supersample 4, no noise,
    :func:`epiopt.pipeline.two_view_contours` with ``source="image"``), contours
    extracted with sub-pixel edges and paired with the objects through the scene
    (``order="scene"``: the benchmark measures the estimate, not the matching), fitted
    with the automatic number of control points. A configuration whose contours cannot
    be extracted counts as failed in both variants.
Measures (per set and variant, :func:`set_summary`; n = the set's configurations)
    error: the larger over the two views of :func:`epiopt.geometry.baseline_angle_error`
    of the returned estimate with the true fu, degrees. confident: ``success``;
    confident wrong: confident with error > 5 deg (:data:`WRONG_DEG`), as a fraction of
    n; ambiguous: not confident and ``res.ambiguous``; failed: the rest (no candidate,
    a standard deviation above ``max_std_deg``, an error raised, contours not
    extracted); the three rates add up to 1. Accuracy of the confident answers: median
    and 95th percentile of their errors. Calibration of the stated uncertainty: in each
    view, the fraction of confident answers whose error in that view is at most twice
    that view's ``std_deg`` ("within 2 std", views a and d separately; both views at
    once is reported too), and in the figure the histogram of error / std of both
    views (a normal error would give the half-normal law, 95.4 % within 2 std).
Timing (:func:`timing`)
    The uncalibrated estimator (no prior) on the paper's general-motion path
    (:func:`epiopt.configurations.general_motion_poses` at 2.5 frames/s, 126 frames) with
    the default scene, exact contours fitted with 48 control points, as
    bench_estimation's warm-start study: every frame solved warm from the previous
    estimate (the median over the frames that were solved warm) and cold with the
    multi-start (median over every frame), after an untimed warm-up; serially, after
    the sweep.
Targets (:data:`TARGETS`; scored by :func:`evaluate`, listed by :func:`summary_table`)
    confident wrong <= 0.5 % in every set, both variants; confident >= 90 % in near,
    general, circle and three, both variants; uncalibrated confident answers: median
    <= 0.2 deg and 95th percentile <= 1 deg on near, general and circle; calibrated:
    median <= 0.05 deg on near, general and circle; within 2 std: between 90 and 98 %
    of the confident answers in each view, for every set and variant with at least 20
    confident answers; warm solve median <= 5 ms, cold <= 50 ms, scored only with
    ``--check-timing``. The summary lists every target with its value and, for a missed
    one, by how much; a missed target is reported, not a failure of the figure.
Key claim (:data:`CLAIM_SETS`, :func:`claim_violations`)
    No confident wrong answer (error > 5 deg with success) in the sets near, small and
    three, both variants: the self-check of a full run of the script, with the timing
    targets under ``--check-timing``. ``--quick`` (two configurations per set, one
    random and one default-scene pair for 'circle'; 6 frames of the path) checks only
    that the script runs and that its numbers are finite.
"""

from __future__ import annotations

import math
import sys

import numpy as np

from .accuracy import Score, failed_score, timed_score
from .configurations import (
    CIRCLE_RANGES,
    DEFAULT_CIRCLE_THETA_DEG,
    DEFAULT_RANGES,
    circle_configurations,
    default_circle_pairs,
    draw_configurations,
    general_motion_poses,
    mirror_configurations,
    recipe_objects,
)
from .errors import EpioptError
from .estimation import EpipoleEstimator, EstimatorOptions, Prior
from .geometry import Camera, inverse_displacements
from .pipeline import exact_points, fit_splines, two_view_contours
from .scene import default_scene, paper_poses

__all__ = [
    "CAMERA",
    "CLAIM_SETS",
    "FOCAL_RANGE",
    "MIN_CONFIDENT_FOR_STD",
    "N_CIRCLE_DEFAULT",
    "N_CIRCLE_RANDOM",
    "N_PER_SET",
    "N_QUICK",
    "SEEDS",
    "SETS",
    "SMALL_CAMERA",
    "STD_MULTIPLE",
    "TARGETS",
    "TRAJ_FRAMES_QUICK",
    "VARIANTS",
    "WRONG_DEG",
    "claim_violations",
    "draw_item",
    "estimator",
    "evaluate",
    "missed_targets",
    "outcome",
    "percent",
    "results",
    "run_one",
    "set_summary",
    "summary_table",
    "timing",
    "work_items",
]

# ----------------------------------------------------------------------------- settings
#: The seeds of the sets (the noise factor was calibrated on seed 777: none here).
SEEDS = {"near": 31001, "general": 31002, "circle": 31003, "circle-default": 31004,
         "small": 31005, "mirror": 31006, "three": 31007}
SETS = ("near", "general", "circle", "small", "mirror", "three")
VARIANTS = ("uncalibrated", "calibrated")
N_PER_SET = 200
N_CIRCLE_DEFAULT = 30
N_CIRCLE_RANDOM = N_PER_SET - N_CIRCLE_DEFAULT
#: Configurations per set of --quick ('circle': one random, one default-scene pair).
N_QUICK = 2
RUGBY = ("rugby", "rugby")
#: The camera of every set but 'small' (the default scene's) and that of 'small'.
CAMERA = default_scene().camera
SMALL_CAMERA = Camera(250.0, 250.0, 160.0, 120.0, 320, 240)
#: The uncalibrated variant's prior: the focal length within +-FOCAL_RANGE of the truth.
FOCAL_RANGE = 0.2
#: A confident answer with an error above this (degrees) is confidently wrong.
WRONG_DEG = 5.0
#: Within how many standard deviations a confident answer's error should be.
STD_MULTIPLE = 2.0
#: Sets and variants with fewer confident answers are not scored for "within 2 std".
MIN_CONFIDENT_FOR_STD = 20
EXACT_N_CTRL = 48
TRAJ_FRAMES_QUICK = 6
REASON_CHARS = 300
#: The sets of the key claim: no confident wrong answer there, in either variant.
CLAIM_SETS = ("near", "small", "three")

TARGETS = {
    "confident_wrong_frac": {"op": "<=", "limit": 0.005, "sets": SETS, "variants": VARIANTS},
    "confident_frac": {"op": ">=", "limit": 0.90,
                       "sets": ("near", "general", "circle", "three"), "variants": VARIANTS},
    "median_deg": [
        {"op": "<=", "limit": 0.2, "sets": ("near", "general", "circle"),
         "variants": ("uncalibrated",)},
        {"op": "<=", "limit": 0.05, "sets": ("near", "general", "circle"),
         "variants": ("calibrated",)}],
    "p95_deg": {"op": "<=", "limit": 1.0, "sets": ("near", "general", "circle"),
                "variants": ("uncalibrated",)},
    "within_2std_a": {"op": "in", "limit": (0.90, 0.98), "sets": SETS, "variants": VARIANTS,
                      "min_confident": MIN_CONFIDENT_FOR_STD},
    "within_2std_d": {"op": "in", "limit": (0.90, 0.98), "sets": SETS, "variants": VARIANTS,
                      "min_confident": MIN_CONFIDENT_FOR_STD},
    "warm_median_ms": {"op": "<=", "limit": 5.0, "timing": True},
    "cold_median_ms": {"op": "<=", "limit": 50.0, "timing": True},
}


# ----------------------------------------------------------------------------- the sets
def work_items(quick: bool) -> list[dict]:
    """One item per configuration: ``{"set", "part", "index"}`` (three first: the slowest)."""
    n = N_QUICK if quick else N_PER_SET
    items = []
    for name in ("three", *[s for s in SETS if s != "three"]):
        if name == "circle":
            n_random, n_default = (1, 1) if quick else (N_CIRCLE_RANDOM, N_CIRCLE_DEFAULT)
            items += [{"set": name, "part": "random", "index": i} for i in range(n_random)]
            items += [{"set": name, "part": "default", "index": i} for i in range(n_default)]
        else:
            items += [{"set": name, "part": "random", "index": i} for i in range(n)]
    return items


def draw_item(item: dict):
    """The configuration of a work item and the draws it took."""
    name, i = item["set"], item["index"]
    if name == "circle" and item["part"] == "default":
        configs, draws = default_circle_pairs(1, SEEDS["circle-default"], start=i)
    elif name == "circle":
        configs, draws = circle_configurations(1, SEEDS[name], CAMERA, start=i)
    elif name == "mirror":
        configs, draws = mirror_configurations(1, SEEDS[name], CAMERA, start=i)
    else:
        camera = SMALL_CAMERA if name == "small" else CAMERA
        kinds, placement = {"near": (RUGBY, "centre"), "general": (RUGBY, "view"),
                            "small": (RUGBY, "centre"),
                            "three": (("rugby",) * 3, "centre")}[name]
        configs, draws = draw_configurations(1, SEEDS[name], camera,
                                             recipe_objects(kinds, placement), start=i)
    return configs[0], draws


# ----------------------------------------------------------------------------- one item
_ESTIMATORS: dict = {}


def estimator(n_objects: int, calibrated: bool) -> EpipoleEstimator:
    """The estimator of a structure, built once per process."""
    key = (n_objects, calibrated)
    if key not in _ESTIMATORS:
        _ESTIMATORS[key] = EpipoleEstimator(n_objects, calibrated=calibrated)
    return _ESTIMATORS[key]


def outcome(s: Score) -> dict:
    """What one solve says about itself, and its errors (degrees)."""
    res = s.result
    ok = bool(s.success)
    amb = bool(s.ambiguous) and not ok
    std = tuple(res.std_deg) if res is not None else (math.nan, math.nan)
    err_a, err_d = float(s.err_a), float(s.err_d)
    return {"category": "confident" if ok else "ambiguous" if amb else "failed",
            "success": ok, "ambiguous": bool(s.ambiguous),
            "rho_a": float(res.rho_a) if res is not None else math.nan,
            "rho_d": float(res.rho_d) if res is not None else math.nan,
            "err_a": err_a, "err_d": err_d, "err": float(np.max([err_a, err_d])),  # NaN: none
            "std_a": float(std[0]), "std_d": float(std[1]),
            "chi2": float(res.chi2) if res is not None else math.nan,
            "dof": int(res.dof) if res is not None else 0,
            "n_candidates": len(res.candidates) if res is not None else 0,
            "theta_deg": float(res.theta_deg) if res is not None else math.nan,
            "time_s": float(s.time_s), "reason": str(s.reason)[:REASON_CHARS]}


def run_one(item: dict) -> dict:
    """Draw, render and estimate one configuration in both variants (picklable)."""
    c, draws = draw_item(item)
    cam = c.scene.camera
    truth = inverse_displacements(cam, c.actual, c.desired)
    rec = {**item, "draws": draws, "config": c.describe(), "fu": cam.fu,
           "truth_rho": [float(truth[0]), float(truth[1])],
           "theta_true_deg": c.theta_deg, "contours": "ok"}
    try:
        views = two_view_contours(c.scene, c.actual, c.desired, "image", order="scene").fit()
    except EpioptError as exc:
        rec["contours"] = f"error: {exc}"[:REASON_CHARS]
        for v in VARIANTS:
            rec[v] = outcome(failed_score(rec["contours"]))
        return rec
    sa, sd, pp = views.splines_a, views.splines_d, cam.principal_point
    rec["n_ctrl"] = [[s.n_ctrl for s in sa], [s.n_ctrl for s in sd]]
    k = len(c.scene.objects)
    prior = Prior(focal_range=((1.0 - FOCAL_RANGE) * cam.fu, (1.0 + FOCAL_RANGE) * cam.fu))
    unc, cal = estimator(k, False), estimator(k, True)
    rec["uncalibrated"] = outcome(timed_score(lambda: unc.solve(sa, sd, pp, prior=prior),
                                              truth, cam.fu))
    rec["calibrated"] = outcome(timed_score(lambda: cal.solve(sa, sd, pp, focal=cam.fu),
                                            truth, cam.fu))
    return rec


# ----------------------------------------------------------------------------- statistics
def _frac(mask) -> float:
    mask = np.asarray(mask, bool)
    return float(mask.mean()) if mask.size else math.nan


def set_summary(records: list[dict], variant: str) -> dict:
    """The measures of one set and variant (module docstring)."""
    out = [r[variant] for r in records]
    cat = np.array([o["category"] for o in out])
    conf = cat == "confident"
    err = np.array([o["err"] for o in out], float)
    ea, ed = (np.array([o[k] for o in out], float) for k in ("err_a", "err_d"))
    sa, sd = (np.array([o[k] for o in out], float) for k in ("std_a", "std_d"))
    wrong = conf & ~(err <= WRONG_DEG)  # a NaN error of a confident answer is wrong too
    ce = err[conf]
    in_a = ea[conf] <= STD_MULTIPLE * sa[conf]
    in_d = ed[conf] <= STD_MULTIPLE * sd[conf]
    return {"n": len(out), "n_confident": int(conf.sum()),
            "confident_frac": _frac(conf), "confident_wrong": int(wrong.sum()),
            "confident_wrong_frac": _frac(wrong),
            "wrong_among_confident_frac": _frac(wrong[conf]),
            "ambiguous_frac": _frac(cat == "ambiguous"), "failed_frac": _frac(cat == "failed"),
            "median_deg": float(np.median(ce)) if ce.size else math.nan,
            "p95_deg": float(np.percentile(ce, 95)) if ce.size else math.nan,
            "within_2std_a": _frac(in_a), "within_2std_d": _frac(in_d),
            "within_2std_both": _frac(in_a & in_d),
            "median_std_deg": float(np.median(np.maximum(sa[conf], sd[conf])))
            if conf.any() else math.nan,
            "contour_failures": sum(r["contours"] != "ok" for r in records),
            "median_solve_ms": float(np.nanmedian([o["time_s"] for o in out]) * 1e3)}


# ----------------------------------------------------------------------------- timing
def timing(n_frames: int | None, quiet: bool) -> dict:
    """Warm and cold solves along the general-motion path (module docstring, Timing)."""
    from tqdm.auto import tqdm

    scene = default_scene()
    cam, pp = scene.camera, scene.camera.principal_point
    desired = paper_poses()["desired"]
    sd = fit_splines(exact_points(scene, desired), EXACT_N_CTRL)
    poses = general_motion_poses(n_frames=n_frames)
    frames = [fit_splines(exact_points(scene, p), EXACT_N_CTRL) for p in poses]
    est = EpipoleEstimator(2)
    r0 = est.solve(frames[0], sd, pp)  # untimed: builds the NLP and the warm solver
    est.solve(frames[0], sd, pp, warm_start=r0)
    rec = {k: [] for k in ("warm_time_s", "warm_used", "warm_err", "cold_time_s",
                           "cold_err", "cold_success")}
    prev = None
    for pose, sa in tqdm(list(zip(poses, frames)), desc="bench_trust timing", leave=False,
                         disable=quiet, file=sys.stderr):
        truth = inverse_displacements(cam, pose, desired)
        if prev is not None and prev.success:
            w = timed_score(lambda sa=sa, prev=prev: est.solve(sa, sd, pp, warm_start=prev),
                            truth, cam.fu)
        else:
            w = timed_score(lambda sa=sa: est.solve(sa, sd, pp), truth, cam.fu)
        prev = w.result
        c = timed_score(lambda sa=sa: est.solve(sa, sd, pp), truth, cam.fu)
        rec["warm_time_s"].append(w.time_s)
        rec["warm_used"].append(bool(w.warm))
        rec["warm_err"].append(w.err)
        rec["cold_time_s"].append(c.time_s)
        rec["cold_err"].append(c.err)
        rec["cold_success"].append(bool(c.success))
    wt = np.array(rec["warm_time_s"])[np.array(rec["warm_used"], bool)]
    rec["n_frames"] = len(poses)
    rec["warm_median_ms"] = float(np.median(wt) * 1e3) if wt.size else math.nan
    rec["cold_median_ms"] = float(np.median(rec["cold_time_s"]) * 1e3)
    return rec


# ----------------------------------------------------------------------------- results
def results(records: list[dict], tim: dict, *, quick: bool, check_timing: bool) -> dict:
    """The benchmark's numbers: settings, records and summaries by set, timing, targets.

    ``records`` are :func:`run_one` of :func:`work_items` ``(quick)`` (in any order of
    sets), ``tim`` is :func:`timing`. The caller adds ``wall_time_s`` and then
    ``evaluation`` (:func:`evaluate`).
    """
    by_set = {s: [r for r in records if r["set"] == s] for s in SETS}
    summary = {s: {v: set_summary(rs, v) for v in VARIANTS} for s, rs in by_set.items()}
    opts = EstimatorOptions()
    return {
        "settings": {
            "seeds": SEEDS, "sets": list(SETS), "variants": list(VARIANTS),
            "n_per_set": N_QUICK if quick else N_PER_SET,
            "n_circle_default": 1 if quick else N_CIRCLE_DEFAULT,
            "camera": {"fu": CAMERA.fu, "fv": CAMERA.fv, "u0": CAMERA.u0, "v0": CAMERA.v0,
                       "width": CAMERA.width, "height": CAMERA.height},
            "small_camera_fu": SMALL_CAMERA.fu,
            "circle_theta_abs_deg": CIRCLE_RANGES.theta_abs_deg,
            "default_circle_theta_abs_deg": DEFAULT_CIRCLE_THETA_DEG,
            "theta_abs_deg": DEFAULT_RANGES.theta_abs_deg, "p": DEFAULT_RANGES.p,
            "focal_range": FOCAL_RANGE, "wrong_deg": WRONG_DEG, "std_multiple": STD_MULTIPLE,
            "noise_factor": opts.noise_factor, "max_std_deg": opts.max_std_deg,
            "calibration_seed_not_used": 777,
            "acceptance": {s: len(rs) / max(sum(r["draws"] for r in rs), 1)
                           for s, rs in by_set.items()},
            "error": "max over the two views of the angle between the estimated and the "
                     "true baseline lines (true fu), deg",
        },
        "records": by_set, "summary": summary, "timing": tim, "targets": TARGETS,
        "quick": bool(quick), "check_timing": bool(check_timing),
    }


# ----------------------------------------------------------------------------- targets
def _rules():
    for key, spec in TARGETS.items():
        yield from ((key, s) for s in (spec if isinstance(spec, list) else [spec]))


def _met(op: str, value: float, limit) -> bool:
    if not math.isfinite(value):
        return False
    if op == "in":
        return limit[0] <= value <= limit[1]
    return value <= limit if op == "<=" else value >= limit


def _by(op: str, value: float, limit) -> str:
    """How far a value misses its target."""
    if not math.isfinite(value):
        return "no value"
    if op == "in":
        lo, hi = limit
        return f"{lo - value:.3g} below" if value < lo else f"{value - hi:.3g} above"
    return f"{abs(value - limit):.3g} {'above' if op == '<=' else 'below'}"


def evaluate(data: dict) -> list[dict]:
    """Every target row: its value, limit, whether it is met and scored, and the miss.

    A row is ``checked`` (scored on this run) when it applies (enough confident answers
    for "within 2 std"), the run is a full one and, for a timing target, the run has
    ``check_timing``; the script's self-check is :func:`claim_violations` and the timing
    rows, a missed set target is reported only.
    """
    rows = []
    for key, spec in _rules():
        if spec.get("timing"):
            cells = [(None, None, data["timing"][key])]
        else:
            cells = [(s, v, data["summary"][s][v][key]) for s in spec["sets"]
                     for v in spec["variants"] if s in data["summary"]]
        for s, v, value in cells:
            value = math.nan if value is None else float(value)
            applies = True
            if "min_confident" in spec:
                applies = data["summary"][s][v]["n_confident"] >= spec["min_confident"]
            met = _met(spec["op"], value, spec["limit"])
            checked = (applies and not data["quick"]
                       and (not spec.get("timing") or data["check_timing"]))
            rows.append({"target": key, "set": s, "variant": v, "value": value,
                         "op": spec["op"], "limit": spec["limit"], "met": met,
                         "applies": applies, "checked": checked,
                         "miss": "" if met else _by(spec["op"], value, spec["limit"])})
    return rows


def _miss_line(r: dict) -> str:
    return (f"{r['target']} ({r['set'] or 'timing'}, {r['variant'] or '-'}) = "
            f"{_num(r['value'])}, target {_limit(r['op'], r['limit'])}: {r['miss']}")


def missed_targets(data: dict, *, timing_only: bool = False) -> list[str]:
    """The scored targets a run missed (:func:`evaluate`), one line each: value, target
    and by how much; with ``timing_only`` the timing targets only."""
    return [_miss_line(r) for r in evaluate(data) if r["checked"] and not r["met"]
            and (r["set"] is None or not timing_only)]


def claim_violations(data: dict) -> list[str]:
    """Where the key claim fails: confident wrong answers in a set of :data:`CLAIM_SETS`."""
    return [f"{s}, {v}: {m['confident_wrong']} confident wrong of {m['n']}"
            for s in CLAIM_SETS if s in data["summary"]
            for v, m in data["summary"][s].items() if m["confident_wrong"]]


# ----------------------------------------------------------------------------- table
def percent(x) -> str:
    """A fraction as a percentage with one decimal ("n/a" for none or NaN)."""
    return "n/a" if x is None or not math.isfinite(x) else f"{100 * x:.1f} %"


def _num(x) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.3g}"


def _limit(op: str, limit) -> str:
    return f"in [{limit[0]:g}, {limit[1]:g}]" if op == "in" else f"{op} {limit:g}"


def summary_table(data: dict) -> str:
    """summary.md: the measures by set and variant, the timing, the key claim, the targets."""
    lines = ["# bench_trust" + (" (quick)" if data["quick"] else ""), "",
             f"Error: {data['settings']['error']}. Confident = success; wrong = error > "
             f"{WRONG_DEG:g} deg. Rates of the n configurations of a set; accuracy and "
             "'within 2 std' of the confident answers.", "",
             "| set | variant | n | confident | confident wrong | ambiguous | failed | "
             "median (deg) | P95 (deg) | within 2 std a / d (both) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for s, block in data["summary"].items():
        for v, m in block.items():
            lines.append(
                f"| {s} | {v} | {m['n']} | {percent(m['confident_frac'])} | "
                f"{m['confident_wrong']} ({percent(m['confident_wrong_frac'])}) | "
                f"{percent(m['ambiguous_frac'])} | {percent(m['failed_frac'])} | "
                f"{_num(m['median_deg'])} | {_num(m['p95_deg'])} | "
                f"{percent(m['within_2std_a'])} / {percent(m['within_2std_d'])} "
                f"({percent(m['within_2std_both'])}) |")
    t = data["timing"]
    violations = claim_violations(data)
    claim = ("checked on a full run" if data["quick"] else
             "holds" if not violations else "FAILS: " + "; ".join(violations))
    lines += ["", f"Timing (general-motion path, {t['n_frames']} frames, exact contours, "
              f"uncalibrated): warm solve median {_num(t['warm_median_ms'])} ms "
              f"({sum(t['warm_used'])} warm frames), cold multi-start median "
              f"{_num(t['cold_median_ms'])} ms"
              + ("" if data["check_timing"] else " (reported; checked with --check-timing)")
              + ".", "",
              f"Key claim (the self-check): no confident wrong answer (error > {WRONG_DEG:g} "
              f"deg with success) in the sets {', '.join(CLAIM_SETS[:-1])} and "
              f"{CLAIM_SETS[-1]}, both variants: {claim}.", "",
              "Targets (reported; a miss is not a self-check failure, except timing with "
              "--check-timing):", "",
              "| target | set | variant | value | limit | scored | met |",
              "|---|---|---|---|---|---|---|"]
    for r in data["evaluation"]:
        status = "yes" if r["met"] else f"NO ({r['miss']})"
        scored = ("yes" if r["checked"] else "quick run" if data["quick"] else
                  f"no (< {MIN_CONFIDENT_FOR_STD} confident)" if not r["applies"] else "no")
        lines.append(f"| {r['target']} | {r['set'] or '-'} | {r['variant'] or '-'} | "
                     f"{_num(r['value'])} | {_limit(r['op'], r['limit'])} | {scored} | "
                     f"{status} |")
    missed = [_miss_line(r) for r in data["evaluation"] if r["checked"] and not r["met"]]
    lines += ["", f"Targets scored: {sum(r['checked'] for r in data['evaluation'])}, "
              f"missed: {len(missed)}."]
    lines += [f"- MISSED {m}" for m in missed]
    lines.append(f"\nwall time {data['wall_time_s']:.0f} s")
    return "\n".join(lines)
