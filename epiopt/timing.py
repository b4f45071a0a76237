r"""Per-frame cost of the vision loop: a measurement whose pipeline stages are timed.

:class:`TimedMeasurement` wraps a contour or image measurement
(:class:`epiopt.measurement.ContourMeasurement`,
:class:`~epiopt.measurement.ImageMeasurement`) and records, at every camera frame, the
wall time of each stage of its two-view pipeline
(:class:`epiopt.pipeline.ReferenceContours`: ``render`` (with the exact contours'
``sample``), the simulator's visibility ``check`` as ``visible``, ``extract``,
``match``, ``fit``; the estimator's ``solve`` as ``estimate``) and of the whole
measurement. Given to :func:`epiopt.simulation.simulate` as its ``measurement``, it
times a closed-loop run; :func:`frame_costs` turns the records into per-frame costs,
including the time the loop spends between two measurements (supervisor, control law,
integration) and the ``loop`` (the whole frame but the camera's stand-ins ``render`` and
``visible``), and :func:`cost_statistics` summarises them. (The robot's own time on a
frame, its vision pipeline and its control's decision, is each frame's
:attr:`epiopt.records.Frame.frame_time_s`.)

A module of its own: timing wraps the measurement models from outside (it replaces
their stage functions), so the models stay free of clocks.

Example::

    model = TimedMeasurement.for_scenario(scenario)        # "image" by default
    result = simulate(scenario, measurement=model)
    costs = frame_costs(model.frames)                      # ms per frame and stage
    cost_statistics(costs["total"])                        # median, p95, mean, max
"""

from __future__ import annotations

import math
import time

import numpy as np

from .measurement import Measurement, make_measurement

__all__ = ["CAMERA_STAGES", "COSTS", "PIPELINE_STAGES", "STAGES", "TOTALS", "TimedMeasurement",
           "TimedStage", "cost_statistics", "frame_costs"]

#: The timed stages of the pipeline: key -> attribute of the model's ``views``
#: (``estimate`` is the estimator's ``solve``; ``visible`` is ``views.check``, the
#: simulator's visibility check, timed when the views have one; ``render`` includes
#: ``views.sample``, the exact contours, when they have it).
PIPELINE_STAGES = ("render", "visible", "extract", "match", "fit", "estimate")
#: The stages that stand in for the camera (left out of ``loop``).
CAMERA_STAGES = ("render", "visible")
#: The stages of a frame's cost: the pipeline, ``other`` (the rest of the measurement:
#: the contours' moments and extents, the verdict's bookkeeping) and ``control`` (from
#: the end of one measurement to the start of the next).
STAGES = (*PIPELINE_STAGES, "other", "control")
#: The totals of a frame's cost (:func:`frame_costs`).
TOTALS = ("total", "loop", "total_cpu")
#: The stage functions every timed model's ``views`` has (each timed under its name).
_REQUIRED_VIEW_STAGES = ("render", "extract", "match", "fit")
#: The stage functions timed when the views have them: ``views`` attribute -> stage key.
_OPTIONAL_VIEW_STAGES = {"check": "visible", "sample": "render"}
#: Every key of :func:`frame_costs`.
COSTS = (*STAGES, *TOTALS)


class TimedStage:
    """A callable that adds its wall time (seconds) to ``owner.current[key]``."""

    def __init__(self, fn, owner, key: str) -> None:
        self.fn, self.owner, self.key = fn, owner, key

    def __call__(self, *args, **kwargs):
        t0 = time.perf_counter()
        try:
            return self.fn(*args, **kwargs)
        finally:
            cur = self.owner.current
            cur[self.key] = cur.get(self.key, 0.0) + time.perf_counter() - t0


class TimedMeasurement:
    """A measurement model whose pipeline stages are timed at every frame.

    Parameters
    ----------
    model : ContourMeasurement or ImageMeasurement
        A model with the stage functions ``views.render``, ``views.extract``,
        ``views.match``, ``views.fit`` and ``estimator.solve`` (and, if it has them,
        ``views.check`` and ``views.sample``); they are replaced by timed wrappers (the
        model is changed in place).
    setup_s : float
        The time it took to build the model (desired view and NLP), seconds, if known.

    Attributes
    ----------
    frames : list of dict
        Per measured frame: the seconds spent in each of :data:`PIPELINE_STAGES`,
        ``measure`` (the whole measurement), ``other`` (``measure`` minus the stages),
        and the clocks ``start``, ``end`` (``time.perf_counter``) and ``start_cpu``
        (``time.process_time``) of the measurement.
    name : str
        The wrapped model's name.

    Raises
    ------
    TypeError
        when the model lacks a stage function.
    """

    def __init__(self, model, setup_s: float = math.nan) -> None:
        views = getattr(model, "views", None)
        for attr in _REQUIRED_VIEW_STAGES:
            if not callable(getattr(views, attr, None)):
                raise TypeError(f"{type(model).__name__} has no stage function "
                                f"views.{attr} to time")
        stages = {**{a: a for a in _REQUIRED_VIEW_STAGES}, **_OPTIONAL_VIEW_STAGES}
        for attr, key in stages.items():
            if callable(getattr(views, attr, None)):
                setattr(views, attr, TimedStage(getattr(views, attr), self, key))
        if not callable(getattr(getattr(model, "estimator", None), "solve", None)):
            raise TypeError(f"{type(model).__name__} has no estimator.solve to time")
        model.estimator.solve = TimedStage(model.estimator.solve, self, "estimate")
        self.model, self.setup_s = model, float(setup_s)
        self.name = getattr(model, "name", "timed")
        self.current: dict = {}
        self.frames: list[dict] = []

    @classmethod
    def for_scenario(cls, scenario, name: str = "image") -> TimedMeasurement:
        """The scenario's measurement ``name`` (``"contours"`` or ``"image"``), timed.

        :attr:`setup_s` is the time :func:`epiopt.measurement.make_measurement` took.
        """
        t0 = time.perf_counter()
        model = make_measurement(name, scenario)
        return cls(model, time.perf_counter() - t0)

    def measure(self, pose) -> Measurement:
        """The wrapped model's measurement at ``pose``, with its frame record."""
        self.current = {}
        c0, t0 = time.process_time(), time.perf_counter()
        meas = self.model.measure(pose)
        t1 = time.perf_counter()
        rec = {k: self.current.get(k, 0.0) for k in PIPELINE_STAGES}
        rec["measure"] = t1 - t0
        rec["other"] = rec["measure"] - sum(rec[k] for k in PIPELINE_STAGES)
        rec["start"], rec["end"], rec["start_cpu"] = t0, t1, c0
        self.frames.append(rec)
        return meas


def frame_costs(frames: list[dict]) -> dict:
    """Per-frame costs in milliseconds from :attr:`TimedMeasurement.frames`.

    Every frame but the last (``control`` and the totals need the next one). Keys
    (:data:`COSTS`): the stages, ``control`` (from the end of a measurement to the start
    of the next: supervisor, law, integration, recording), ``total`` (from one
    measurement's start to the next), ``loop`` (``total`` without the camera's
    stand-ins :data:`CAMERA_STAGES`, the rendering and the simulator's visibility check:
    the vision pipeline, the control and the simulator's integration) and
    ``total_cpu`` (the process CPU time of ``total``, less sensitive to other jobs on the
    machine).
    """
    out = {k: [] for k in COSTS}
    for k in range(len(frames) - 1):
        f, nxt = frames[k], frames[k + 1]
        for key in STAGES[:-1]:
            out[key].append(1e3 * f.get(key, 0.0))
        out["control"].append(1e3 * (nxt["start"] - f["end"]))
        out["total"].append(1e3 * (nxt["start"] - f["start"]))
        out["loop"].append(out["total"][-1] - sum(out[c][-1] for c in CAMERA_STAGES))
        out["total_cpu"].append(1e3 * (nxt["start_cpu"] - f["start_cpu"]))
    return out


def cost_statistics(values) -> dict:
    """``n``, ``median``, ``p95`` (95th percentile), ``mean`` and ``max`` of costs (NaN if none)."""
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return {"n": 0, "median": math.nan, "p95": math.nan, "mean": math.nan,
                "max": math.nan}
    return {"n": int(v.size), "median": float(np.median(v)),
            "p95": float(np.percentile(v, 95)), "mean": float(np.mean(v)),
            "max": float(np.max(v))}
