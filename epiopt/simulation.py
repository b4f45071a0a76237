r"""Closed-loop visual servoing of the holonomic robot of Eq. (1), with CasADi integrators.

Two loops share the control laws of :mod:`epiopt.control` and one ODE builder:

Continuous loop (``measurement = "ideal"``)
    The epipoles come from the exact geometry (:mod:`epiopt.geometry` on CasADi
    symbols), so robot, measurement and controller form one symbolic ODE, integrated
    by CVODES. The supervisor's switch (``|m_a| <= switch_tol |m_s|``) is located by
    bisection between output samples.
Sampled-data loop (every other measurement)
    At each camera frame (``frame_rate_hz``) a :class:`MeasurementModel` returns
    ``(rho_a, rho_d)`` from the current pose. With ``tracking = "off"`` (the paper's
    loop) the controller's commands are held until the next frame (zero-order hold)
    while the kinematics (Eq. (1), (15), (18)) run continuously; the held measurement
    enters the one integrator as a parameter. With ``tracking = "predict"`` (the
    default) each frame updates the goal tracked in the odometry frame
    (:mod:`epiopt.tracking`), and once its distance is known the laws act between
    frames on the epipoles predicted from it and the robot's motion (the continuous
    loop's ODE with the tracked goal as parameter); ``"gate"`` tracks to choose and
    reject frames only. Optional: pixel noise, principal-point error
    (:class:`~epiopt.measurement.IdealSampledMeasurement`) and latency (a frame's
    command is applied ``latency_s`` after the frame).

The receding horizon (``controller = "mpc"``, :mod:`epiopt.mpc`)
    Always a sampled loop (the MPC is a sampled controller): with ``measurement =
    "ideal"`` the exact epipoles at the frames, as ``"ideal-sampled"``. Until the
    tracked goal is established the paper's laws (or probing) act as above; where they
    are undefined (an epipole at the principal point) the robot moves along its optical
    axis towards the tracked goal for the parallax instead of stopping. From then on
    each frame solves the OCP from the pose (odometry) to the tracked goal and holds its
    first command until the next frame (phase ``"command"``, ``"uni_command"`` for the
    unicycle: :data:`epiopt.loop.COMMAND_PHASES`); no epipole enters the command, so the
    ``EPIPOLE_AT_PRINCIPAL_POINT`` and ``ALIGNED`` stops do not apply, and there is no
    final approach (the OCP's cost ends at the goal). A failed solve is a failed frame
    (``on_failure``). Each :class:`~epiopt.records.Frame` records the solve
    (``mpc_status``, ``mpc_time_s``, ``mpc_iterations``, ``mpc_slack``) and the objects'
    least distance to the image border (``border_px``). A latency is not compensated.

The final approach on the image moments (``final_cue = "moments"``, :mod:`epiopt.moments`)
    Where the tracked loop starts its final approach (and, with the MPC, within
    ``final_approach_m`` of the tracked goal once its command is small), the objects are
    located from two frames and the contours' moments are servoed to the desired image's
    (gain ``approach_gain``), held over the frame (phase ``"command"``); the frames keep
    coming (no dead reckoning). A frame without contours is a failed frame.

The continuous loop's measurement is ``rho = z x / (fu (x^2 + eps^2))`` with the
baseline components ``(x, z)`` of :func:`epiopt.geometry.baseline_in_camera` and
``eps = GOAL_REGULARISATION_M = 1e-9`` m (``z / (fu x)`` up to nanometres from the goal,
defined on a path through the goal itself). In the sampled loop ``law="sign"`` uses
the smoothed sign ``m_s / (|m_s| + sign_eps)``, ``sign_eps = 0.5 / fu`` unless set
(:class:`~epiopt.control.ControlParams`).

State of the ODE: ``(x, y, alpha, r_hat, psi, integral)``: the planar pose (metres,
radians; world frame of :mod:`epiopt.geometry`) and the controller states (radius
estimate of Eq. (19) in metres, angle ``psi`` turned in the circular phase in
radians, and the integral of the angular error for the PI variant). Time is scaled:
every integrator runs over ``[0, 1]`` with the interval length ``h`` as a parameter,
so one integrator per phase serves every step of every run (integrators are built
once per process and cached, never inside the time loop).

Rules for bad situations
------------------------
Each ends in :attr:`ServoResult.stop_kind`, a :class:`~epiopt.records.StopKind`, and in
the human-readable :attr:`ServoResult.reason` with the time.

* A failed frame (estimator failure, object out of the image, measurement error; with
  tracking also a frame the innovation gate rejects, an ambiguous first frame without
  probing, a lost track): ``on_failure = "stop"`` (default) halts the robot until a
  good frame, ``"hold"`` keeps the last command (the zero-order hold goes on),
  ``"coast"`` carries on the track's prediction; after ``max_failed_frames``
  consecutive failures the run stops (``FAILED_FRAMES``, ``NOT_VISIBLE`` when the last
  one failed because the objects are not in view, ``AMBIGUOUS``). Every failure is
  listed in :attr:`ServoResult.events`. An ambiguous first frame that probing cannot
  resolve stops the run (``AMBIGUOUS``).
* Sampled loops: farther from the goal than the start plus ``max_excursion_m``
  (``DIVERGED``, checked at every recorded sample); velocity limits
  (:data:`epiopt.control.SAMPLED_LIMITS` unless set).
* Continuous loop: objects leaving the image (when a scene is given and
  ``check_visibility``) stop the run (``NOT_VISIBLE``).
* The aligned case (both epipoles at the principal point, Section 5: ``ALIGNED``), an
  infinite (``EPIPOLE_AT_PRINCIPAL_POINT``) or NaN (``NAN_MEASUREMENT``) measurement
  stop the run (no law is defined there).
* An integrator failure (``INTEGRATOR_FAILED``, or ``EPIPOLE_AT_PRINCIPAL_POINT`` when
  the last state it reached has an epipole there: in the tracked loop, an epipole
  predicted from the tracked goal), a non-finite state (``NON_FINITE``)
  or a distance to the goal above ``max_distance_m`` (``DIVERGED``) stop the run.
* The goal not reached within ``duration_s``: the run completes (``COMPLETED``, or
  ``STALLED`` when the robot is at rest) with ``converged = False`` and the final
  errors in the reason.
* Malformed parameters, gains of the wrong sign: :class:`~epiopt.errors.ScenarioError`
  before the run starts.

The measurement models are in :mod:`epiopt.measurement`, the records
(:class:`~epiopt.records.ServoResult`, :class:`~epiopt.records.Frame`) in
:mod:`epiopt.records`, the drawings of a run in :mod:`epiopt.plotting.servo`.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from . import geometry as geo
from .decide import (  # noqa: F401  (the constants: importable from here)
    _IDLE,
    APPROACH_STD,
    MOMENTS_SMALL_COMMAND,
    STALL_DEG,
    _coast_command,
    _Command,
    _decide,
    _unicycle_bearings,
)
from .errors import DegenerateGeometryError, EpioptError, ScenarioError
from .geometry import PlanarPose
from .loop import (  # noqa: F401  (STATE_NAMES, _integrator: importable from here)
    _P,
    COMMAND_PHASES,
    GOAL_REGULARISATION_M,
    SAMPLED_SIGN_EPS,
    STATE_NAMES,
    IntegratorOptions,
    _integrator,
    _mpc_objects,
    _Run,
    _Stop,
)

# the measurement models (epiopt.measurement) and the run's records (epiopt.records) live
# in their own modules; the records stay importable from here
from .measurement import Measurement, MeasurementModel, make_measurement
from .moments import MomentsServo
from .mpc import MpcResult, image_border_px
from .records import Frame, ServoResult, StopKind
from .scenario import NORMALISED_CAMERA, Scenario, ServoParams, load_scenario

__all__ = [
    "STATE_NAMES",
    "Frame",
    "IntegratorOptions",
    "ServoResult",
    "StopKind",
    "simulate",
    "simulate_scenario",
]

def _continuous_loop(run: _Run, bar) -> StopKind | None:
    """Ideal measurements inside the ODE; switch located by bisection (returns as
    :func:`_sampled_loop`)."""
    p, rec, opt = run.p, run.rec, run.options
    T = p.duration_s
    dt = T / max(1, math.ceil(T * p.output_rate_hz - 1e-9))
    t, s = 0.0, run.s0.copy()
    rec.sample(t, s, "idle", (0.0, 0.0, 0.0))  # replaced below once the phase is known
    m = run.ideal_measure(s)
    if m is None:
        raise _Stop(0.0, StopKind.GOAL_AT_START, "the initial pose is the goal")
    rec.measurement(t, *m)
    run.check_measures(0.0, *m)
    run.check_visible(0.0, s)
    m_a, m_s = m[0] + m[1], m[0] - m[1]
    phase = run.supervisor.update(0.0, m_a, m_s)
    s = run.start_phase(phase, s, 0.0, run.supervisor.side)
    rec.s[-1], rec.phase[-1] = np.array(s), phase
    rec.u[-1] = run.outputs(phase, True, s, run.pvec)[:3]
    while t < T - 1e-9:
        n = max(1, min(opt.chunk, math.ceil((T - t) / dt - 1e-9)))
        h = min(n * dt, T - t)
        pending: _Stop | None = None
        try:
            out = run.integrate(phase, True, s, run.pvec, h, n, t)
        except _Stop:  # redo step by step, to keep what was good and say where it failed
            cols, sj, tj = [], s, t
            for _ in range(n):
                try:
                    col = run.integrate(phase, True, sj, run.pvec, h / n, 1, tj)
                except _Stop as exc:
                    pending = _locate_failure(run, phase, sj, tj, h / n, exc)
                    break
                cols.append(col)
                sj, tj = col[:, 0], tj + h / n
            out = np.hstack(cols) if cols else np.empty((len(STATE_NAMES), 0))
        t_prev, s_prev = t, s
        for j in range(out.shape[1]):
            tj = t_prev + (j + 1) * h / n
            sj = out[:, j]
            run.check_state(tj, sj)
            m = run.ideal_measure(sj)
            if m is None:
                raise _Stop(tj, StopKind.GOAL_REACHED, "reached the goal exactly")
            run.check_measures(tj, *m)
            run.check_visible(tj, sj)
            m_a, m_s = m[0] + m[1], m[0] - m[1]
            if phase == "translation" and run.supervisor.switch_condition(m_a, m_s):
                base_t = t_prev + j * h / n
                base_s = out[:, j - 1] if j > 0 else s_prev
                t_sw, s_sw = _locate_switch(run, base_t, base_s, h / n)
                m = run.ideal_measure(s_sw)
                phase = run.supervisor.update(t_sw, m[0] + m[1], m[0] - m[1])
                if phase == "translation":  # pragma: no cover - bisection keeps the condition
                    phase = run.c.circular_phase
                s_sw = run.start_phase(phase, s_sw, t_sw, run.supervisor.side)
                rec.sample(t_sw, s_sw, phase, run.outputs(phase, True, s_sw, run.pvec)[:3])
                rec.measurement(t_sw, *m)
                t, s = t_sw, s_sw
                pending = None  # the failure (if any) was after the switch: retry
                break
            rec.sample(tj, sj, phase, run.outputs(phase, True, sj, run.pvec)[:3])
            rec.measurement(tj, *m)
            t, s = tj, sj
            if p.stop_on_converged and run.within_tolerance(sj):
                bar.update(bar.total - bar.n)
                return StopKind.CONVERGED
        bar.update(min(bar.total, t) - bar.n)
        if pending is not None:
            if pending.state is not None and pending.t > t:
                rec.sample(pending.t, pending.state, phase,
                           run.outputs(phase, True, pending.state, run.pvec)[:3])
                m_fail = run.ideal_measure(pending.state)
                if m_fail is not None:
                    rec.measurement(pending.t, *m_fail)
            raise pending
    return None


def _locate_failure(run: _Run, phase: str, s0: np.ndarray, t0: float, dt: float,
                    exc: _Stop, pv: np.ndarray | None = None,
                    goal: tuple | None = None) -> _Stop:
    """Bisect a failed step for the last time the integrator still reaches (to dt / 4096).

    ``pv`` and ``goal``: the sampled loop's parameters and, for a step on the predicted
    epipoles, the tracked goal they are predicted from (the continuous loop's are
    ``run.pvec`` and the true goal). A predicted epipole at the principal point ends the
    run with ``EPIPOLE_AT_PRINCIPAL_POINT`` and says so (the laws are undefined there)."""
    lo, s_lo = 0.0, None
    hi = 1.0
    continuous = pv is None or goal is not None
    pv = run.pvec if pv is None else pv
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        try:
            s_mid = run.integrate(phase, continuous, s0, pv, mid * dt, 1, t0)[:, 0]
        except _Stop:
            hi = mid
            continue
        lo, s_lo = mid, s_mid
    if s_lo is None:
        return exc
    t_fail = t0 + lo * dt
    if goal is not None:  # the epipoles the integrator predicted, from the tracked goal
        try:
            m = geo.inverse_displacements(run.camera, PlanarPose(*s_lo[:3]), PlanarPose(*goal))
        except DegenerateGeometryError:
            m = None
    else:
        m = run.ideal_measure(s_lo)
    de = None
    if m is not None and not any(math.isnan(v) for v in m):
        de = [1.0 / v if v != 0 else math.inf for v in m]
    at_pp = de is not None and min(abs(d) for d in de) < 0.05 * run.camera.fu
    if goal is not None:
        if at_pp:
            return _Stop(t_fail, StopKind.EPIPOLE_AT_PRINCIPAL_POINT,
                         f"a predicted epipole reached the principal point at t = "
                         f"{t_fail:.6g} s ({phase} phase; de_a = {de[0]:.3g} px, de_d = "
                         f"{de[1]:.3g} px from the tracked goal): the other centre is on "
                         "this camera's optical axis, where m_a and m_s are infinite and "
                         "the laws undefined", s_lo)
        return _Stop(t_fail, StopKind.INTEGRATOR_FAILED, f"the integrator failed at t = "
                     f"{t_fail:.6g} s ({phase} phase, on the predicted epipoles)", s_lo)
    hint = "" if de is None else (f"; last reached t = {t_fail:.6g} s with de_a = "
                                  f"{de[0]:.3g} px, de_d = {de[1]:.3g} px")
    kind = StopKind.INTEGRATOR_FAILED
    if at_pp:
        kind = StopKind.EPIPOLE_AT_PRINCIPAL_POINT  # what made the integrator fail
        hint += (" (an epipole at the principal point: the other centre is on this "
                 "camera's optical axis, where m_a and m_s are infinite)")
    return _Stop(t_fail, kind,
                 f"the integrator failed at t = {t_fail:.6g} s ({phase} phase){hint}", s_lo)


def _locate_switch(run: _Run, t0: float, s0: np.ndarray, dt: float) -> tuple[float, np.ndarray]:
    """Bisect ``[t0, t0 + dt]`` for the first time the switch condition holds."""
    lo, hi = 0.0, 1.0
    s_hi = run.integrate("translation", True, s0, run.pvec, dt, 1, t0)[:, 0]
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        s_mid = run.integrate("translation", True, s0, run.pvec, mid * dt, 1, t0)[:, 0]
        m = run.ideal_measure(s_mid)
        if m is not None and run.supervisor.switch_condition(m[0] + m[1], m[0] - m[1]):
            hi, s_hi = mid, s_mid
        else:
            lo = mid
        if (hi - lo) * dt < 1e-9:
            break
    return t0 + hi * dt, s_hi


def _frame(k: int, t: float, s: np.ndarray, meas: Measurement,
           exact: tuple[float, float] | None, phase: str, used: bool,
           decision=None, frame_time_s: float = math.nan) -> Frame:
    """The record of frame ``k`` (``exact``: the true rho pair, None at the goal)."""
    return Frame(index=k, t=float(t), pose=PlanarPose(*(float(v) for v in s[:3])),
                 rho_a=float(meas.rho_a), rho_d=float(meas.rho_d), success=bool(meas.success),
                 reason=meas.reason, phase=phase, used=used,
                 rho_exact=(math.nan, math.nan) if exact is None
                 else (float(exact[0]), float(exact[1])),
                 measure_time_s=float(meas.time_s),
                 std_deg=_std(meas.details.get("std_deg")),
                 ambiguous=bool(meas.details.get("ambiguous", False)),
                 track="" if decision is None else decision.status,
                 chi2=math.nan if decision is None else float(decision.chi2),
                 frame_time_s=float(frame_time_s))


def _with_mpc(run: _Run, frame: Frame, res: MpcResult | None, s: np.ndarray) -> Frame:
    """A frame of an MPC run with the solve's record and the objects' image-border distance."""
    border = math.nan
    if run.scenario.scene is not None:
        border = image_border_px(run.scenario.scene, PlanarPose(*s[:3]))
    if res is None:  # the laws or probing (goal not yet established), or a failed frame
        status = "mpc_failed" if frame.track == "mpc_failed" else "not_used"
        return replace(frame, mpc_status=status, border_px=border)
    return replace(frame, mpc_status=res.status, mpc_time_s=res.solve_time_s,
                   mpc_iterations=res.iterations, mpc_slack=res.slack, border_px=border)


def _std(values) -> tuple[float, float]:
    """A measurement's ``std_deg`` detail as two floats (NaN where absent)."""
    if not values:
        return (math.nan, math.nan)
    return tuple(math.nan if v is None else float(v) for v in values)


def _unicycle_continuous_loop(run: _Run, bar) -> StopKind | None:
    """The unicycle's steps on the exact geometry inside the ODE; a step changes at the
    first output sample that meets its end condition (returns as :func:`_sampled_loop`)."""
    p, rec, opt = run.p, run.rec, run.options
    T = p.duration_s
    dt = T / max(1, math.ceil(T * p.output_rate_hz - 1e-9))
    goal = (p.desired.x, p.desired.y, p.desired.alpha)
    t, s = 0.0, run.s0.copy()
    m = run.ideal_measure(s)
    if m is None:
        raise _Stop(0.0, StopKind.GOAL_AT_START, "the initial pose is the goal")
    phase = run.uni_supervisor.update(0.0, *_unicycle_bearings(run, s, goal)[:2])
    rec.sample(t, s, phase, run.outputs(phase, True, s, run.pvec)[:3])
    rec.measurement(t, *m)
    run.check_visible(0.0, s)
    while t < T - 1e-9:
        n = max(1, min(opt.chunk, math.ceil((T - t) / dt - 1e-9)))
        h = min(n * dt, T - t)
        out = run.integrate(phase, True, s, run.pvec, h, n, t)
        t0 = t
        for j in range(out.shape[1]):
            tj, sj = t0 + (j + 1) * h / n, out[:, j]
            run.check_state(tj, sj)
            m = run.ideal_measure(sj)
            if m is None:
                raise _Stop(tj, StopKind.GOAL_REACHED, "reached the goal exactly")
            run.check_visible(tj, sj)
            rec.sample(tj, sj, phase, run.outputs(phase, True, sj, run.pvec)[:3])
            rec.measurement(tj, *m)
            t, s = tj, sj
            if p.stop_on_converged and run.within_tolerance(sj):
                bar.update(bar.total - bar.n)
                return StopKind.CONVERGED
            new = run.uni_supervisor.update(tj, *_unicycle_bearings(run, sj, goal)[:2])
            if new != phase:
                rec.event(tj, "phase", f"{new} starts")
                if run.phase_switch is None:
                    run.phase_switch = tj
                phase = new
                rec.phase[-1] = phase
                break
        bar.update(min(bar.total, t) - bar.n)
    return None


def _sampled_loop(run: _Run, model: MeasurementModel, bar) -> StopKind | None:
    """Measurements at the frames, commands held (zero-order hold) or, with tracking =
    "predict", the laws on the epipoles predicted from the tracked goal between frames;
    optional latency.

    Returns ``StopKind.CONVERGED`` when ``stop_on_converged`` ended the run, None at the
    end of the duration; raises :class:`_Stop` for a stop rule.
    """
    p, rec, opt = run.p, run.rec, run.options
    T, L = p.duration_s, p.latency_s
    period = 1.0 / p.frame_rate_hz
    n_frames = int(math.floor(T / period + 1e-9)) + 1
    # events: (time, order, kind, frame index); a frame's command is applied L later
    events = []
    for k in range(n_frames):
        tk = k * period
        events.append((tk, 1, "frame", k))
        if tk + L <= T + 1e-12:
            events.append((tk + L, 2, "apply", k))
    events.append((T, 3, "end", -1))
    events.sort()
    s = run.s0.copy()
    active = _IDLE  # the command in force
    commands: dict[int, _Command | None] = {}
    last_good = None
    failures = 0
    t = 0.0
    rec.sample(0.0, s, "idle", (0.0, 0.0, 0.0))
    for te, _, kind, k in events:
        if te > t + 1e-12:  # integrate [t, te] under the active command
            phase_now = active.phase
            pv = run.pvec.copy()
            pv[_P["rho_a"]], pv[_P["rho_d"]] = active.rho_a, active.rho_d
            pv[_P["probe_v"]] = active.probe_v
            if active.uni_u is not None:
                pv[_P["uni_v"]], pv[_P["uni_w"]] = active.uni_u
            for name, value in zip(("u1", "u2", "u3"), active.u):
                pv[_P[name]] = value
            predicted = active.goal is not None
            if predicted:
                pv[_P["xd"]], pv[_P["yd"]], pv[_P["ad"]] = active.goal
            if phase_now == "idle":
                for j in range(1, opt.substeps + 1):
                    rec.sample(t + (te - t) * j / opt.substeps, s, "idle", (0.0, 0.0, 0.0))
            else:
                try:
                    out = run.integrate(phase_now, predicted, s, pv, te - t, opt.substeps, t)
                except _Stop as exc:  # say where, and why when an epipole is to blame
                    stop = _locate_failure(run, phase_now, s, t, te - t, exc, pv,
                                           active.goal if predicted else None)
                    if stop.state is not None and stop.t > t:  # the last state reached
                        rec.sample(stop.t, stop.state, phase_now,
                                   run.outputs(phase_now, predicted, stop.state, pv)[:3])
                    raise stop from None
                for j in range(opt.substeps):
                    tj = t + (te - t) * (j + 1) / opt.substeps
                    run.check_state(tj, out[:, j])
                    rec.sample(tj, out[:, j], phase_now,
                               run.outputs(phase_now, predicted, out[:, j], pv)[:3])
                s = out[:, -1]
            t = te
            bar.update(min(bar.total, round(t, 6)) - bar.n)
        if kind == "end":
            break
        if kind == "frame":
            pose = PlanarPose(*s[:3])
            try:
                meas = model.measure(pose)
            except EpioptError as exc:  # a model that raises is treated as a failed frame
                meas = Measurement.failure(f"{type(exc).__name__}: {exc}")
            rec.measurement(t, meas.rho_a, meas.rho_d)
            exact = run.ideal_measure(s)  # the truth at the frame, for the record
            t_dec = time.perf_counter()
            try:
                command, dec = _decide(run, t, s, meas)
            except _Stop:
                rec.frames.append(_frame(k, t, s, meas, exact, run.supervisor.phase, False))
                raise
            # the vision pipeline's time on this frame (the camera's stand-ins excluded) +
            # the control's
            frame_s = float(meas.details.get("frame_time_s", meas.time_s)) \
                + time.perf_counter() - t_dec
            used = command is not None and command.phase != "probe"
            if command is not None:
                failures = 0
                if used:
                    last_good = command
            else:
                failures += 1
                reason = (meas.reason or "measurement failed") if dec is None or \
                    dec.status == "failed" else f"{dec.status}: {dec.message}"
                rec.event(t, "frame_failed", f"frame {k}: {reason}")
                if failures >= p.max_failed_frames:
                    rec.frames.append(_frame(k, t, s, meas, exact, run.supervisor.phase,
                                             False, dec, frame_s))
                    why = StopKind.NOT_VISIBLE if meas.not_visible else StopKind.FAILED_FRAMES
                    if dec is not None and dec.status == "ambiguous":
                        why = StopKind.AMBIGUOUS
                    raise _Stop(t, why, f"{failures} consecutive failed frames (last at "
                                f"t = {t:.4g} s: {reason})")
                coast = _coast_command(run, s, active) if p.on_failure == "coast" else None
                if coast is not None:
                    command = coast  # the track's prediction carries on (bounded by the count)
                else:
                    command = last_good if p.on_failure == "hold" and last_good else _IDLE
            frame = _frame(k, t, s, meas, exact, command.phase, used, dec, frame_s)
            if run.mpc is not None:
                frame = _with_mpc(run, frame, command.mpc, s)
            rec.frames.append(frame)
            commands[k] = command
            if L == 0.0:
                kind = "apply"
        if kind == "apply":
            command = commands.pop(k, None)
            if command is None:
                continue
            new_phase = command.phase
            if new_phase in ("circular", "circular_unknown") and run.phase_switch is None:
                s = run.start_phase(new_phase, s, t, run.supervisor.side)
            elif new_phase == "translation":
                run.pvec[_P["side"]] = run.supervisor.side
            active = command
            if rec.t and rec.t[-1] == t and rec.phase[-1] == "idle":
                rec.phase[-1] = active.phase  # the sample at this instant starts the command
            if p.stop_on_converged and run.within_tolerance(s):
                return StopKind.CONVERGED
    return None


def _as_scenario(obj) -> Scenario:
    if isinstance(obj, Scenario):
        return obj
    if isinstance(obj, ServoParams):
        return Scenario(params=obj, camera=NORMALISED_CAMERA)
    if isinstance(obj, (str, Path)):
        return load_scenario(obj)
    if isinstance(obj, dict):
        from .scenario import scenario_from_dict

        return scenario_from_dict(obj if "servo" in obj else {"servo": obj})
    raise ScenarioError(f"simulate needs a Scenario, ServoParams, a file or a dict, "
                        f"got {type(obj).__name__}")


def simulate(scenario_or_params, measurement: str | MeasurementModel | None = None, *,
             quiet: bool = True, options: IntegratorOptions | None = None,
             **overrides) -> ServoResult:
    """Run one closed-loop servoing scenario.

    Parameters
    ----------
    scenario_or_params : Scenario, ServoParams, str, Path or dict
        The run: a scenario, bare parameters (normalised camera ``K = I``, no scene),
        a scenario file or shipped scenario name, or a ``[servo]``-like dict.
    measurement : str or MeasurementModel, optional
        Overrides the scenario's measurement: a name (``"ideal"``: continuous loop;
        ``"ideal-sampled"``, ``"contours"``, ``"image"``: sampled loop) or any object
        with ``measure(pose) -> Measurement`` (sampled loop).
    quiet : bool
        No progress bar when True (default).
    options : IntegratorOptions, optional
    **overrides
        Servo or control parameters to change (``duration_s=30``, ``lambda_a=1.0``).

    Returns
    -------
    ServoResult
        Never raises for what happens during the run (see the module docstring for
        the rules); raises :class:`~epiopt.errors.ScenarioError` for malformed input.
    """
    scenario = _as_scenario(scenario_or_params)
    if overrides:
        try:
            scenario = scenario.replace(**overrides)
        except TypeError as exc:
            raise ScenarioError(f"unknown parameter in {sorted(overrides)}: {exc}") from None
    model = None
    if isinstance(measurement, str):
        scenario = scenario.replace(measurement=measurement)
    elif measurement is not None:
        if not isinstance(measurement, MeasurementModel):
            raise ScenarioError("measurement must be a name or have measure(pose)")
        model = measurement
    p = scenario.params
    sampled = model is not None or p.sampled
    if sampled and model is None:
        model = make_measurement(p.measurement, scenario)
    if sampled and p.robot == "unicycle" and p.tracking == "off":
        raise ScenarioError('[servo] robot = "unicycle" needs tracking = "predict" or "gate" '
                            'in a sampled loop (its last step needs the goal\'s depth)')
    run = _Run(scenario, options or IntegratorOptions(), sampled)
    if sampled and p.horizon == "estimate":
        _estimate_principal(run, model, "v")
    if sampled and p.principal_column == "estimate":
        _estimate_principal(run, model, "u")
    run.moments = MomentsServo.for_model(model, run.camera, run.c.approach_gain) \
        if sampled and p.final_cue_in_use == "moments" and (
            p.final_cue or hasattr(model, "moments_d")) else None
    _mpc_objects(run, model)
    from tqdm.auto import tqdm

    t0 = time.perf_counter()
    stop: _Stop | None = None
    early: StopKind | None = None
    with tqdm(total=p.duration_s, disable=quiet, unit="s", leave=False,
              desc=scenario.name or "simulate", bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} s"
              ) as bar:
        try:
            if sampled:
                early = _sampled_loop(run, model, bar)
            elif run.robot == "unicycle":
                early = _unicycle_continuous_loop(run, bar)
            else:
                early = _continuous_loop(run, bar)
        except _Stop as exc:
            stop = exc
            run.rec.event(exc.t, "stop", exc.message)
    return _finish(run, stop, early, "sampled" if sampled else "continuous",
                   getattr(model, "name", p.measurement if not sampled else "custom"),
                   time.perf_counter() - t0)


def simulate_scenario(item: dict) -> dict:
    """Run one servoing scenario as a JSON record; a picklable work item (figure sweeps).

    Parameters
    ----------
    item : dict
        ``{"scenario": name or path, "overrides": {...}}``: a shipped scenario
        (``epiopt/data/scenarios``) or a file, and parameters to change
        (``duration_s``, ``lambda_a``, ...; see ``epiopt.scenario.SERVO_KEYS``).

    Returns
    -------
    dict
        ``ServoResult.to_dict(trajectory=True)`` plus the ``item`` and the scenario's
        name, description and initial / desired poses ``[x m, y m, alpha deg]``.
    """
    scenario = load_scenario(item["scenario"])
    overrides = dict(item.get("overrides") or {})
    result = simulate(scenario, **overrides)
    out = result.to_dict(trajectory=True)
    p = scenario.replace(**overrides).params if overrides else scenario.params
    out["item"] = item
    out["scenario"] = {
        "name": scenario.name, "description": scenario.description,
        "initial": [p.initial.x, p.initial.y, p.initial.alpha_deg],
        "desired": [p.desired.x, p.desired.y, p.desired.alpha_deg],
        "control": {k: v for k, v in vars(p.control).items() if k != "extra"},
    }
    return out


def _estimate_principal(run: _Run, model, axis: str) -> None:
    """``horizon = "estimate"`` (``axis`` "v") or ``principal_column = "estimate"`` ("u"):
    that coordinate of the principal point from the first frame and the desired view
    (:meth:`epiopt.measurement.ContourMeasurement.estimate_horizon`,
    :meth:`~epiopt.measurement.ContourMeasurement.estimate_principal_column`), before the
    loop starts; the given one is kept, with an event, when it cannot be estimated."""
    key, what, method = (("horizon", "the horizon row v0", "estimate_horizon") if axis == "v"
                         else ("principal_column", "the principal column u0",
                               "estimate_principal_column"))
    fn = getattr(model, method, None)
    if fn is None:
        raise ScenarioError(f'[servo] {key} = "estimate" needs the contours or image '
                            f"measurement (a model with {method})")
    h = fn(run.p.initial)
    if isinstance(h, str):
        run.rec.event(0.0, key, f"{what} was not estimated ({h}); the given one is used")
        return
    setattr(run, "horizon" if axis == "v" else "column", h.to_dict())
    if h.success:
        run.rec.event(0.0, key, f"{what} = {h.value:.2f} +- {h.std_px:.2f} px from the first "
                      f"frame (given {h.given:.2f} px)")
    else:
        run.rec.event(0.0, key, f"{what} was not estimated ({h.reason}); the given one is "
                      "used")


def _finish(run: _Run, stop: _Stop | None, early: StopKind | None, loop: str,
            measurement: str, wall: float) -> ServoResult:
    """The result of a run that ended by ``stop`` (a rule), ``early`` (stop_on_converged)
    or, when both are None, at the end of its duration."""
    rec, p = run.rec, run.p
    times = np.array(rec.t)
    S = np.array(rec.s).reshape(-1, len(STATE_NAMES))
    poses = S[:, :3]
    d = p.desired
    desired = np.array([d.x, d.y, d.alpha])
    pos_err = np.hypot(poses[:, 0] - d.x, poses[:, 1] - d.y)
    head_err = np.degrees(np.abs(np.angle(np.exp(1j * (poses[:, 2] - d.alpha)))))
    within = (pos_err <= p.tol_position_m) & (head_err <= p.tol_heading_deg)
    kind = stop.kind if stop is not None else (early or StopKind.COMPLETED)
    at_goal_exactly = kind.at_goal
    converged = bool(within[-1]) or at_goal_exactly
    t_conv = None
    if converged:
        outside = np.nonzero(~within)[0]
        t_conv = float(times[0]) if outside.size == 0 else (
            float(times[outside[-1] + 1]) if outside[-1] + 1 < len(times) else float(times[-1]))
    success = kind.ended_normally
    tol = {"position_m": p.tol_position_m, "heading_deg": p.tol_heading_deg}
    final = f"final error {pos_err[-1]:.3g} m, {head_err[-1]:.3g} deg"
    if stop is not None and not at_goal_exactly:
        reason = f"stopped at t = {stop.t:.4g} s: {stop.message}; {final}"
    elif at_goal_exactly:
        reason = f"converged: {stop.message} (t = {stop.t:.4g} s); {final}"
    elif converged:
        reason = (f"converged: within {p.tol_position_m:g} m and {p.tol_heading_deg:g} deg "
                  f"from t = {t_conv:.4g} s; {final}")
    else:
        reason = f"not converged within the duration ({p.duration_s:g} s): {final}"
        u = np.array(rec.u[-1]) if rec.u else np.zeros(3)
        if np.all(np.abs(u) < 1e-9) and rec.m and all(math.isfinite(v) for v in rec.m[-1]):
            kind = StopKind.STALLED
            ra, rd = rec.m[-1]
            scale = max(abs(ra), abs(rd), 1e-300)
            same_heading = head_err[-1] <= p.tol_heading_deg
            if abs(ra - rd) <= 1e-9 * scale and abs(ra + rd) > 1e-9 * scale and same_heading:
                reason += ("; the robot has stopped with the goal's heading but not its "
                           "position (m_s = 0, m_a != 0: a pure translation is left, whose "
                           "sign the epipoles cannot tell; the radius law is frozen)")
            elif abs(ra - rd) <= 1e-9 * scale and abs(ra + rd) > 1e-9 * scale:
                reason += ("; the robot has stopped where the measured m_s is 0 but the "
                           "heading is not the goal's (a wrong measurement or a camera "
                           "facing away)")
            else:
                reason += ("; the robot has stopped away from the goal (a spurious "
                           "equilibrium with m_a = m_s = 0, or a held zero command)")
    controls = np.array(rec.u).reshape(-1, 3)
    m = np.array(rec.m, dtype=float).reshape(-1, 2)
    return ServoResult(
        times=times, poses=poses, phases=list(rec.phase), controls=controls,
        states=S[:, 3:], measurement_times=np.array(rec.mt), measurements=m,
        frames=rec.frames, events=rec.events, loop=loop, success=success,
        converged=converged, reason=reason, stop_kind=kind,
        stop_time_s=None if stop is None else float(stop.t),
        time_to_converge_s=t_conv, phase_switch_s=run.phase_switch,
        position_error_m=float(pos_err[-1]), orientation_error_deg=float(head_err[-1]),
        desired=desired, tolerances=tol, name=run.scenario.name, measurement=measurement,
        wall_time_s=wall,
        tracked_goal=run.track.tracker.goal().to_dict()
        if run.track is not None and run.track.started else None, horizon=run.horizon,
        column=run.column)
