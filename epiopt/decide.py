"""What a frame of the sampled loop commands: the decision of each controller and robot.

:func:`_decide` turns one frame's measurement into the command held until the next frame
(:class:`_Command`), or into None (an unusable frame, handled by ``on_failure``); it is
called by :func:`epiopt.simulation._sampled_loop` and raises
:class:`~epiopt.loop._Stop` for a stop rule. The commands, by ``[servo]`` keys:

* ``controller = "paper"``, holonomic robot: the paper's laws (:mod:`epiopt.control`)
  on the held measurement, or (``tracking = "predict"``) on the epipoles predicted from
  the tracked goal (:mod:`epiopt.tracking`); the probing motion of an ambiguous first
  frame; the final approach to the tracked goal (``final_cue = "goal"``) or on the image
  moments (``final_cue = "moments"``, :mod:`epiopt.moments`).
* ``robot = "unicycle"``: the three steps of :mod:`epiopt.unicycle`.
* ``controller = "mpc"``: once the tracked goal is established, the first command of the
  receding-horizon problem (:mod:`epiopt.mpc`); before it, with objects located from the
  images the survey for the parallax (:func:`_survey`), else the laws or a motion along
  the optical axis; the moments' final approach with images.

The ODE each command runs under is built in :mod:`epiopt.loop` (a phase name).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import NamedTuple

import numpy as np

from . import geometry as geo
from . import unicycle as uni
from .control import is_aligned
from .errors import EpioptError
from .geometry import PlanarPose
from .landmarks import extent_depth, locate_object, resect
from .loop import COMMAND_PHASES, MARGIN_NEAR_M, SURVEY_STD_DEG, _Run, _Stop
from .measurement import Measurement
from .mpc import MpcResult
from .records import StopKind
from .tracking import worst_std

__all__ = ["APPROACH_STD", "GUIDE_DEG", "LEASH_MARGIN_M", "MOMENTS_SMALL_COMMAND", "STALL_DEG",
           "SURVEY_CENTRING", "SURVEY_DISTANCE_M", "SURVEY_GAP_PX", "SURVEY_ROOM_PX",
           "SURVEY_SPEED"]

#: ``controller = "mpc"``: the MPC plans within the loop's leash less this, metres,
#: about the tracked goal (room for the tracked goal's error and the sampled motion).
LEASH_MARGIN_M = 0.05

#: The final approach starts within ``final_approach_m`` of the tracked goal once the
#: goal's position is known to this fraction of that distance (its largest std).
APPROACH_STD = 0.2

#: ... or earlier, once the laws have brought the heading within this of the tracked
#: goal's (degrees), where the radius law no longer corrects a translation.
STALL_DEG = 0.5

#: ``controller = "mpc"`` with objects from the images: the survey before the goal is
#: established (:func:`_survey`): its speed (m/s), the fraction of the silhouettes' excess
#: over the room turned away per frame, and the longest survey (m).
SURVEY_SPEED, SURVEY_CENTRING, SURVEY_DISTANCE_M = 0.05, 0.5, 0.4

#: The survey turns only to keep the silhouettes this far from the image borders, px,
#: and turns back (once) when two objects' images come closer than this, px.
SURVEY_ROOM_PX, SURVEY_GAP_PX = 30.0, 15.0

#: ``controller = "mpc"`` with objects from the images: the goal located from the objects
#: (:func:`_locate_goal`): a view kept per this much motion (m), the latest kept (and the
#: first), the least span of the views (m) and the std of a silhouette extent (px: the
#: fitted contours are 0.005 px RMS off the true ones, experiments/bench_contours.py; the
#: rest is a margin; 0.15 px, after 0.3 px, was chosen on study runs of bench_mpc's set).
LOCATE_BASELINE_M, LOCATE_VIEWS, LOCATE_SPAN_M, LOCATE_SIGMA_PX = 0.02, 30, 0.06, 0.15

#: ``final_cue = "moments"``, the unicycle's MPC: the moments' goal replaces the tracked
#: goal once the robot is within ``final_approach_m`` and this many degrees of it.
GUIDE_DEG = 5.0

#: ``final_cue = "moments"`` with ``controller = "mpc"``: the moments take over within
#: ``final_approach_m`` of the tracked goal once the MPC's command is below this fraction
#: of the velocity limits.
MOMENTS_SMALL_COMMAND = 0.25

#: ``final_cue = "moments"``, the paper's laws: the moments also take over once the view
#: is this close to the desired image, whatever the tracked goal says (its estimate
#: carries the estimator's bias near the goal, centimetres and degrees): every object's
#: centroid within this many pixels of the desired one and its size within this fraction.
IMAGE_NEAR_PX, IMAGE_NEAR_SIZE = 25.0, 0.03


class _Command(NamedTuple):
    """A command decided at a frame: the phase, the held measurement, and (tracking =
    "predict") the tracked goal the laws' epipoles are predicted from, or the probing
    speed."""

    phase: str
    rho_a: float = 0.0
    rho_d: float = 0.0
    goal: tuple | None = None
    probe_v: float = 0.0
    uni_u: tuple | None = None  # the unicycle's held (v, omega) (epiopt.unicycle)
    u: tuple = ()  # the held command of the "command" phases (controller = "mpc")
    mpc: MpcResult | None = None


_IDLE = _Command("idle")


def _decide(run: _Run, t: float, s: np.ndarray, meas: Measurement):
    """The command of a frame: ``(command or None, decision or None)``.

    ``None`` for the command means the frame is unusable (failed, gated, ambiguous
    without probing, track lost); raises :class:`_Stop` for a stop rule.
    """
    if run.track is None:
        ok = meas.success and not (math.isnan(meas.rho_a) or math.isnan(meas.rho_d))
        if not ok:
            return None, None
        run.check_measures(t, meas.rho_a, meas.rho_d)
        phase = run.supervisor.update(t, meas.m_a, meas.m_s)
        return _Command(phase, meas.rho_a, meas.rho_d), None
    if meas.details.get("coincident_centres"):
        kind = StopKind.GOAL_AT_START if t == 0.0 else StopKind.GOAL_REACHED
        raise _Stop(t, kind, "the camera is at the goal's position (no baseline)")
    if run.approach:  # dead reckoning to the tracked goal: the frames are not used
        return run.approach, None
    if run.moments is not None:
        if run.moments.engaged:  # the image moments decide
            return _moments_command(run, s, meas), None
        run.moments.observe(s[:3], meas.details.get("moments"))
    if run.mpc is not None and run.objects is not None and meas.success \
            and "edges" in meas.details:
        # the silhouettes at the odometry pose, whatever the frame's epipoles
        run.objects.add_view(s[:3], meas.details["edges"])
        _locate_goal(run, t, s, meas.details["edges"])
    dec = run.track.step(s[:3], meas)
    if dec.message and dec.status != "failed":
        run.rec.event(t, f"track_{dec.status}", dec.message)
    if run.mpc is not None:  # once established, the MPC decides (the relative
        # criterion of "established" fails again near the goal, whose distance tends to 0)
        tracker = run.track.tracker
        run.mpc_engaged = tracker is not None and tracker.started and (
            run.mpc_engaged or tracker.established)
        if not run.mpc_engaged and run.objects is not None:
            # before the goal is established: the survey, not the laws or probing
            return _survey(run, t, s, meas, dec), dec
        if dec.use and run.mpc_engaged:
            command, dec = _mpc_command(run, s, dec, t, meas)
            # near the tracked goal the moments take over from a small MPC command, or
            # from the motion for parallax that stands in while the objects are not
            # located yet (near the goal the robot may not have moved enough to locate them)
            if command is not None and run.moments is not None and run.robot == "holonomic" \
                    and _near_and_slow(run, s, command.u if command.mpc is not None else None):
                command = _engage_moments(run, t, s, meas) or command
            return command, dec
    if dec.use and run.robot == "unicycle" and run.mpc is None:
        return _unicycle_command(run, t, s, meas, dec)
    if dec.use:
        tracker = run.track.tracker
        if run.tracking == "predict" and tracker.established:
            goal = tuple(float(v) for v in tracker.goal().goal)
            rho_a, rho_d = tracker.predict(s[:3])
        else:
            goal, rho_a, rho_d = None, dec.rho_a, dec.rho_d
        if run.mpc is not None and (run.robot != "holonomic"
                                    or not _laws_defined(run, rho_a, rho_d)):
            return _parallax_motion(run, s), dec
        run.check_measures(t, rho_a, rho_d)
        m = geo.symmetry_measures(rho_a, rho_d)
        phase = run.supervisor.update(t, m[0], m[1])
        command = _Command(phase, rho_a, rho_d, goal)
        near = run.p.final_approach_m
        if goal is not None and near > 0:
            d = math.hypot(s[0] - goal[0], s[1] - goal[1])
            std = tracker.goal().position_std_m
            # the laws leave a translation at the goal's heading uncorrected (Section 5
            # notes of epiopt.control): once the heading is the tracked goal's, drive to it
            stalled = phase != "translation" and std <= APPROACH_STD * d and abs(
                math.remainder(s[2] - goal[2], 2 * math.pi)) <= math.radians(STALL_DEG)
            close = d <= near and std <= APPROACH_STD * near
            if not (run.approaching or stalled or close) and _image_near(run, meas):
                engaged = _engage_moments(run, t, s, meas)  # the images agree: their basin
                if engaged is not None:
                    run.approaching = True
                    return engaged, dec
            if run.approaching or stalled or close:
                if not run.approaching:
                    run.rec.event(t, "phase", "final approach to the tracked goal starts "
                                  f"{d:.3g} m from it")
                run.approaching = True
                command = _Command("approach", rho_a, rho_d, goal)
                if run.moments is not None:  # final_cue = "moments": frames keep coming
                    return _engage_moments(run, t, s, meas) or command, dec
                if close:  # on odometry from here
                    run.approach = command
        return command, dec
    if dec.status in ("ambiguous", "probing") and run.track.probing:
        left = run.p.probe_distance_m - run.probe_travelled
        if left <= 1e-9:
            raise _Stop(t, StopKind.AMBIGUOUS, "the first frame's candidates could not be "
                        f"told apart after probing {run.p.probe_distance_m:g} m along the "
                        "optical axis")
        period = 1.0 / run.p.frame_rate_hz
        speed = min(0.5 * run.v_max, run.p.probe_distance_m / (4 * period), left / period)
        run.probe_travelled += speed * period
        return _Command("probe", probe_v=run.track.probe_direction(s[:3]) * speed), dec
    return None, dec


# ---------------------------------------------------------------- the image moments

def _near_and_slow(run: _Run, s: np.ndarray, u) -> bool:
    """``controller = "mpc"``: within ``final_approach_m`` of the tracked goal, and the
    MPC's command ``u`` small (:data:`MOMENTS_SMALL_COMMAND`; None: no MPC command)."""
    g = run.track.tracker.goal().goal
    near = math.hypot(s[0] - g[0], s[1] - g[1]) <= run.p.final_approach_m
    if u is None or not near:
        return near
    return math.hypot(u[0], u[1]) <= MOMENTS_SMALL_COMMAND * run.v_max and \
        abs(u[2]) <= MOMENTS_SMALL_COMMAND * run.omega_max


def _engage_moments(run: _Run, t: float, s: np.ndarray, meas: Measurement):
    """Hand the final approach to the image moments once the objects are located (this
    frame and an earlier one triangulated, :meth:`MomentsServo.locate`): the moments'
    command, or None (not yet: the caller's command)."""
    moments = meas.details.get("moments")
    goal = run.track.tracker.goal().goal
    if moments is None or not run.moments.locate(s[:3], moments):
        return None
    command = _moments_command(run, s, meas)
    if command is not None:
        run.moments.engaged = True
        run.rec.event(t, "phase", "final approach on the image moments starts "
                      f"{math.hypot(s[0] - goal[0], s[1] - goal[1]):.3g} m from the tracked "
                      "goal")
    return command


def _image_near(run: _Run, meas: Measurement) -> bool:
    """``final_cue = "moments"``: the frame's moments within :data:`IMAGE_NEAR_PX` and
    :data:`IMAGE_NEAR_SIZE` of the desired image's, object by object."""
    moments = meas.details.get("moments")
    if run.moments is None or moments is None:
        return False
    m = np.asarray(moments, dtype=float).reshape(-1, 3)
    if m.shape != run.moments.desired.shape:
        return False
    e = run.moments.error(m).reshape(-1, 3)
    g = run.moments.s_star.reshape(-1, 3)[:, 2]
    return bool(np.all(np.abs(e[:, :2]) <= IMAGE_NEAR_PX)
                and np.all(np.abs(e[:, 2]) <= IMAGE_NEAR_SIZE * g))


def _moments_command(run: _Run, s: np.ndarray, meas: Measurement) -> _Command | None:
    """The moments law's world velocity, held over the frame (the ``"command"`` phase);
    None (a failed frame) without the frame's moments."""
    u = run.moments.try_command(s[:3], meas.details.get("moments"))
    return None if u is None else _Command(COMMAND_PHASES["holonomic"], u=u)


# ---------------------------------------------------------------- the unicycle

def _unicycle_bearings(run: _Run, s, goal) -> tuple[float, float, float]:
    """``(phi_a, phi_d, z_a)`` of the pose ``s`` and a goal pose (exact geometry)."""
    (xa, za), (xd, zd) = geo.baseline_in_camera(PlanarPose(*(float(v) for v in s[:3])),
                                                PlanarPose(*goal))
    phi_a, phi_d = uni.bearings(xa, za, xd, zd)
    return phi_a, phi_d, za


def _unicycle_law(run: _Run, phase: str, s, phi_a: float, phi_d: float, depth: float,
                  goal_heading: float) -> tuple[float, float]:
    """The unicycle's command ``(v, omega)`` of a step, on numbers (epiopt.unicycle)."""
    q = run.uni
    if phase == "uni_rotate":
        return 0.0, float(uni.rotation_rate(phi_a, phi_d, q.k_rotate))
    if phase == "uni_align":
        v, w = uni.alignment_command(phi_a, phi_d, q.k_align, q.distance_m, q.k_symmetric)
        return float(v), float(w)
    v, w = uni.translation_command(depth, float(s[2]) - goal_heading, q.k_translate)
    return float(v), float(w)


def _unicycle_command(run: _Run, t: float, s: np.ndarray, meas: Measurement, dec):
    """A usable frame's command for the unicycle (sampled loops; the track exists).

    The bearings come from the tracked goal once it is established (from then on:
    :attr:`~epiopt.unicycle.UnicycleSupervisor.goal_tracked`; predicted between frames
    with tracking = "predict", held with "gate"), else from the frame's epipoles oriented
    by the measurement (``details["front"]``); step 3 needs the tracked goal. Returns
    ``(None, dec)`` with ``dec.message`` naming what is missing (an unusable frame) when
    the step cannot act.
    """
    tracker = run.track.tracker
    sup = run.uni_supervisor
    sup.goal_tracked = sup.goal_tracked or tracker.established
    goal = tuple(float(v) for v in tracker.goal().goal) if sup.goal_tracked else None
    if goal is not None:
        phi_a, phi_d, depth = _unicycle_bearings(run, s, goal)
    else:
        front = meas.details.get("front")
        if not front or 0 in front:
            return None, _unusable(dec, "the unicycle's steps need the epipoles' sides "
                                   "(the measurement gives none) until the tracked goal "
                                   "is established")
        phi_a = uni.oriented_bearing(dec.rho_a, int(front[0]), run.camera.fu)
        phi_d = uni.oriented_bearing(dec.rho_d, int(front[1]), run.camera.fu)
        depth = math.nan
    before = run.uni_supervisor.phase
    phase = run.uni_supervisor.update(t, phi_a, phi_d)
    if phase != before:
        run.rec.event(t, "phase", f"{phase} starts")
    if phase == "uni_translate" and goal is None:
        return None, _unusable(dec, "the unicycle's step 3 needs the tracked goal, not "
                               "established yet")
    u = _unicycle_law(run, phase, s, phi_a, phi_d, depth,
                      goal[2] if goal is not None else 0.0)
    predicted = run.tracking == "predict" and goal is not None
    return _Command(phase, dec.rho_a, dec.rho_d, goal if predicted else None, uni_u=u), dec


def _unusable(dec, why: str):
    """``dec`` with ``why`` (the cause of an unusable frame) added to its message."""
    return replace(dec, message="; ".join(m for m in (dec.message, why) if m))


def _laws_defined(run: _Run, rho_a: float, rho_d: float) -> bool:
    """Finite epipoles, not both at the principal point: the paper's laws can act."""
    return math.isfinite(rho_a) and math.isfinite(rho_d) and \
        not is_aligned(rho_a, rho_d, run.aligned_tol)


def _parallax_motion(run: _Run, s: np.ndarray) -> _Command:
    """``controller = "mpc"`` before the goal is established, where the laws are undefined
    (an epipole at the principal point) or are not this robot's (the paper's laws are the
    holonomic robot's): a motion along the optical axis towards the tracked goal (the
    probing speed, a motion every robot can make) until the track fixes the distance;
    the other way when that breaks the MPC's view constraints (its objects known) more
    than the other way does (the tracked goal may be on the wrong side then)."""
    period = 1.0 / run.p.frame_rate_hz
    zc = (math.cos(s[2]), math.sin(s[2]))
    g = run.track.tracker.goal().goal
    ahead = (g[0] - s[0]) * zc[0] + (g[1] - s[1]) * zc[1]
    speed = math.copysign(min(0.5 * run.v_max, max(run.p.probe_distance_m, 0.02)
                              / (4 * period)), ahead)
    if run.objects is None or run.objects.rows is not None:
        step = speed * period
        there, back = ([s[0] + k * step * zc[0], s[1] + k * step * zc[1], s[2]]
                       for k in (1.0, -1.0))
        if run.mpc.view_violation(there) > run.mpc.view_violation(back):
            speed = -speed
    return _Command("probe", probe_v=speed)


def _survey(run: _Run, t: float, s: np.ndarray, meas: Measurement, dec) -> _Command | None:
    """``controller = "mpc"`` with objects located from the images, before the tracked
    goal is established: a motion for the parallax that fixes the goal's distance (and
    tells an ambiguous first frame's candidates apart) and keeps the objects in view.

    The holonomic robot moves at :data:`SURVEY_SPEED` (at most half the velocity limit)
    across the line to the goal given by a well-determined frame (the actual epipole;
    larger std at most :data:`epiopt.loop.SURVEY_STD_DEG`), first the way that leans
    backwards, then on the same way; never forwards along the optical axis, which grows the
    objects' images out of the view. Until a frame fixes that line it moves sideways, to
    the side the images have room to move to. The unicycle, which cannot move sideways,
    moves along its optical axis: towards the goal when a well-determined oriented frame
    puts it ahead (the images grow towards the desired image's sizes, and the goal's
    bearing opens as the robot nears it); without one, towards the desired image's sizes
    (forwards when its silhouettes are taller in all than the frame's, else backwards,
    where the images shrink towards the principal point). Both turn only to keep the
    silhouettes :data:`SURVEY_ROOM_PX` from the image borders, and turn back once when two
    objects' images come within :data:`SURVEY_GAP_PX`. None (a failed frame) without the
    frame's silhouettes; the run stops after
    :data:`SURVEY_DISTANCE_M` of survey (the unicycle's backwards within the leash, less
    :data:`LEASH_MARGIN_M`): :attr:`StopKind.AMBIGUOUS` when candidates are left, else
    ``FAILED_FRAMES``."""
    edges = meas.details.get("edges")
    if dec is None or dec.status == "failed" or edges is None:
        return None
    edges = np.asarray(edges, dtype=float).reshape(-1, 4)
    if not np.all(np.isfinite(edges)):
        return None
    period = 1.0 / run.p.frame_rate_hz
    holonomic = run.robot == "holonomic"
    sure = worst_std(meas.details.get("std_deg")) <= SURVEY_STD_DEG
    front = meas.details.get("front")
    if not holonomic and sure and front and front[0] in (1, -1) and run.survey_dir is None:
        # the unicycle: towards a goal ahead (the images grow towards the desired image's
        # sizes, the bearing of the goal opens as it nears), else backwards
        run.survey_dir = (0.0, float(front[0]))
    longest = SURVEY_DISTANCE_M
    if run.survey_dir is not None:
        ahead_u = run.survey_dir[1]
    else:  # towards the desired image's sizes: forwards when its silhouettes are taller
        desired = run.objects.desired_edges
        ahead_u = 1.0 if np.sum(desired[:, 3] - desired[:, 2]) \
            >= np.sum(edges[:, 3] - edges[:, 2]) else -1.0
    backwards = ahead_u * (-1.0 if run.survey_turned else 1.0) < 0
    if not holonomic and backwards and run.p.max_excursion_m is not None:
        longest = max(0.0, min(longest, run.p.max_excursion_m - LEASH_MARGIN_M))
    if run.probe_travelled >= longest - 1e-9:
        kind = StopKind.AMBIGUOUS if run.track.probing else StopKind.FAILED_FRAMES
        raise _Stop(t, kind, f"the tracked goal was not established after a survey of "
                    f"{longest:g} m" + (" (the first frame's candidates could not be told "
                                        "apart)" if run.track.probing else ""))
    left, right = float(edges[:, 0].min()), float(edges[:, 1].max())
    gap = _least_gap(edges)
    if run.survey_side == 0.0:
        run.survey_side = 1.0 if 0.5 * (left + right) >= run.objects.u0 else -1.0
        run.survey_gap = gap
        run.rec.event(t, "phase", "survey for the parallax until the goal is established ("
                      + ("across the line to the goal" if holonomic
                         else "along the optical axis") + ")")
    elif not run.survey_turned and gap < SURVEY_GAP_PX and gap < run.survey_gap:
        run.survey_turned = True  # the objects' images towards each other: the other way
        run.rec.event(t, "phase", f"survey reversed (least gap between the objects' images "
                      f"{run.survey_gap:.3g} -> {gap:.3g} px)")
    sign = -1.0 if run.survey_turned else 1.0
    # no turn while the silhouettes keep SURVEY_ROOM_PX from the borders, else a turn that
    # brings them back (the bearing of the goal then changes fastest)
    lo, hi = -0.5 + SURVEY_ROOM_PX, run.camera.width - 0.5 - SURVEY_ROOM_PX
    shift = max(0.0, lo - left) - max(0.0, right - hi)  # pixels the view should move by
    omega = SURVEY_CENTRING / period * math.atan(shift / run.camera.fu)
    omega = max(-run.omega_max, min(run.omega_max, omega))
    speed = min(SURVEY_SPEED, 0.5 * run.v_max)
    run.probe_travelled += speed * period
    if not holonomic:
        return _Command(COMMAND_PHASES[run.robot], u=(sign * ahead_u * speed, float(omega)))
    # a frame that does not fix the goal's line keeps the last direction, or the side
    lateral, ahead = run.survey_dir or (run.survey_side, 0.0)
    lateral, ahead = sign * lateral, sign * ahead
    rho_a = dec.rho_a if math.isfinite(dec.rho_a) else meas.rho_a
    if sure and math.isfinite(rho_a):
        # across the line to the goal (camera (X, Z) along (cos b, sin b), tan b = fu rho_a):
        # on the way it goes, or at first the way that leans backwards
        b = math.atan(run.camera.fu * rho_a)
        new = (math.sin(b), -math.cos(b))
        if run.probe_travelled > speed * period and new[0] * lateral + new[1] * ahead < 0.0:
            new = (-new[0], -new[1])
        run.survey_dir = (sign * new[0], sign * new[1])
        lateral, ahead = new
    ahead = min(ahead, 0.0)  # never forwards (kept on, the way may lean forwards a little)
    pose = s[:3]
    xc = np.array([math.sin(pose[2]), -math.cos(pose[2])])
    zc = np.array([math.cos(pose[2]), math.sin(pose[2])])
    ux, uy = speed * (lateral * xc + ahead * zc)
    return _Command(COMMAND_PHASES["holonomic"], u=(float(ux), float(uy), float(omega)))


def _locate_goal(run: _Run, t: float, s: np.ndarray, edges) -> None:
    """``controller = "mpc"`` with objects from the images: the goal located from the
    objects (:mod:`epiopt.landmarks`: each object an upright ellipsoid fitted to its
    silhouette's extents in the robot's own frames, :func:`~epiopt.landmarks.locate_object`;
    its depth in the desired view from the silhouette's height there,
    :func:`~epiopt.landmarks.extent_depth`; the desired view placed on them,
    :func:`~epiopt.landmarks.resect`), given to the track
    (:meth:`epiopt.tracking.Track.locate`) while the robot is farther than
    :data:`epiopt.loop.MARGIN_NEAR_M` from it: it fixes the goal's distance where the
    epipoles cannot (a goal ahead near the optical axis: no parallax, and an epipole near
    the principal point), from the silhouettes' growth along the line of sight. The
    objects also stand in for the MPC's (``run.located_rows``) until the views with the
    goal's locate them (:class:`epiopt.mpc.ImageObjects`). Kept views: one per
    :data:`LOCATE_BASELINE_M` of motion, the first and the :data:`LOCATE_VIEWS` latest;
    nothing with fewer than two objects or before the views span :data:`LOCATE_SPAN_M`.
    The depth's std is the rows' noise over the least silhouette height, twice (the
    desired view's and the frames', through the semi-axis)."""
    edges = np.asarray(edges, dtype=float).reshape(-1, 4)
    if len(edges) < 2 or not np.all(np.isfinite(edges)):
        return
    views = run.locate_views
    if views and math.hypot(*(s[:2] - views[-1][0][:2])) < LOCATE_BASELINE_M:
        return
    views.append((np.array(s[:3], dtype=float), edges.copy()))
    if len(views) > LOCATE_VIEWS + 1:
        del views[1]
    if math.hypot(*(views[-1][0][:2] - views[0][0][:2])) < LOCATE_SPAN_M:
        return
    u0, fu, v0, fv = run.objects.u0, run.objects.fu, run.objects.v0, run.objects.fv
    desired = run.objects.desired_edges
    try:
        centres, depths, rows = [], [], []
        for j in range(len(edges)):
            c, C, r, a, cz = locate_object([(p, e[j]) for p, e in views], u0, v0, fu, fv,
                                           LOCATE_SIGMA_PX)
            centres.append((c, C))
            rows.append([c[0], c[1], cz, r * r, 0.0, r * r, 0.0, 0.0, a * a])
            # its depth in the desired view from the silhouette's height there: an upright
            # body's height does not change with the direction of view
            z = extent_depth(a, r, desired[j, 2], desired[j, 3], v0, fv)
            # its std: the rows' noise over the desired height and over the frames'
            h = min(desired[j, 3] - desired[j, 2], *(e[j, 3] - e[j, 2] for _, e in views))
            depths.append((z, z * 2.0 * LOCATE_SIGMA_PX / h))
        tracker = run.track.tracker
        start = tracker.goal().goal if tracker is not None and tracker.started else None
        goal, cov = resect(centres, desired[:, :2], depths, u0, fu,
                           LOCATE_SIGMA_PX, start=start)
    except (EpioptError, np.linalg.LinAlgError):
        return
    run.located_rows = np.array(rows, dtype=float)
    if math.hypot(*(goal[:2] - s[:2])) <= MARGIN_NEAR_M:
        return
    if not run.located:
        run.rec.event(t, "phase", "goal located from the objects' silhouettes, "
                      f"{math.hypot(*(goal[:2] - s[:2])):.3g} m away (std "
                      f"{math.sqrt(max(0.0, float(np.linalg.eigvalsh(cov[:2, :2])[-1]))):.2g} m)")
        run.located = True
    run.track.locate(s[:3], goal, cov)


def _least_gap(edges: np.ndarray) -> float:
    """The least gap between the column extents of the objects' silhouettes, px (inf for
    one object; negative when two overlap)."""
    order = np.argsort(edges[:, 0])
    e = edges[order]
    if len(e) < 2:
        return math.inf
    return float(np.min(e[1:, 0] - np.maximum.accumulate(e[:-1, 1])))


def _coast_command(run: _Run, s: np.ndarray, active: _Command) -> _Command | None:
    """``on_failure = "coast"``: the command of an unusable frame from the track alone, or
    None (stop). The laws go on with the epipoles predicted from the tracked goal (the
    command in force, when it has a goal); the MPC, once engaged, plans again from the
    pose (odometry) to the tracked goal with the objects it has. The frame still counts as
    failed, so coasting ends after ``max_failed_frames``."""
    if run.mpc is not None:
        tracker = run.track.tracker if run.track is not None else None
        if not run.mpc_engaged or tracker is None or (
                run.objects is not None and run.objects.rows is None):
            return None
        command, _ = _mpc_command(run, s, None)
        return command if command is not None and command.mpc is not None else None
    return active if active.goal is not None else None


def _moments_guide(run: _Run, t: float, s: np.ndarray, meas: Measurement | None,
                   goal: np.ndarray) -> np.ndarray:
    """``controller = "mpc"`` with ``final_cue = "moments"`` and a robot the moments' law
    cannot drive (the unicycle): the MPC's goal. The tracked goal until the robot is
    within ``final_approach_m`` and :data:`GUIDE_DEG` of it (where one Gauss-Newton step
    of the moments is accurate) and the objects are located (this frame and an earlier one
    triangulated); from then on the pose where the frame's moments would be the desired
    image's (:meth:`epiopt.moments.MomentsServo.goal`, the last one on a frame without
    moments)."""
    mo = run.moments
    moments = None if meas is None else meas.details.get("moments")
    if mo.guide is None:
        near = math.hypot(s[0] - goal[0], s[1] - goal[1]) <= run.p.final_approach_m and \
            abs(math.remainder(s[2] - goal[2], 2 * math.pi)) <= math.radians(GUIDE_DEG)
        if not near or moments is None or not mo.locate(s[:3], moments):
            return goal
    try:
        guide = mo.goal(s[:3], moments) if moments is not None else mo.guide
    except EpioptError:
        guide = mo.guide
    if guide is None:
        return goal
    if mo.guide is None:
        run.rec.event(t, "phase", "the MPC follows the image moments' goal from "
                      f"{math.hypot(s[0] - goal[0], s[1] - goal[1]):.3g} m of the tracked goal")
    mo.guide = guide
    return guide


def _mpc_command(run: _Run, s: np.ndarray, dec, t: float = math.nan,
                 meas: Measurement | None = None):
    """``controller = "mpc"``: the first command of the OCP from the pose (odometry) to the
    tracked goal. No epipole enters it, so an epipole at the principal point (an infinite
    ``rho``, where the laws are undefined) does not stop the run; a failed solve is a
    failed frame (``on_failure``). With objects located from the images
    (:class:`epiopt.mpc.ImageObjects`) they are refreshed from the tracked goal first,
    or, while the views with the goal's do not locate them (too little parallax), taken
    from the frames alone (:func:`_locate_goal`); until they exist the robot moves along
    its optical axis for the parallax."""
    goal = run.track.tracker.goal().goal
    if run.objects is not None:
        rows = run.objects.update(goal)
        if rows is None:  # the objects located from the frames alone (_locate_goal)
            rows = run.located_rows
        if rows is None:
            return _parallax_motion(run, s), dec
        run.mpc.set_objects(rows)
    if run.moments is not None and run.robot != "holonomic":
        goal = _moments_guide(run, t, s, meas, goal)
    if run.mpc_margins is not None:
        near = math.hypot(s[0] - goal[0], s[1] - goal[1]) <= MARGIN_NEAR_M
        run.mpc.set_margin(run.mpc_margins[1 if near else 0])
    res = run.mpc.solve(s[:3], goal, leash_m=run.leash - LEASH_MARGIN_M)
    if not res.success:
        return None, dec and replace(dec, status="mpc_failed", use=False,
                                     message=f"the MPC's solve failed: {res.status}")
    return _Command(COMMAND_PHASES[run.robot], u=res.command, mpc=res), dec


