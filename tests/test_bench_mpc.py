"""Tests of experiments/bench_mpc.py (the comparison of issue 15: paper law vs MPC,
holonomic vs unicycle; ``epiopt reproduce mpc``).

The script's ``compute`` runs in quick mode (three starts), its JSON is read back, its
self-check passes and it draws the figure and the animations; the pairs this version
cannot run are reported "not available"; the issue's targets are scored on hand-made
runs where the answer is known. The whole script also runs in quick mode as every
registered figure does (tests/test_reproduce.py). The metrics are tested in
test_servo_study.py, the animation in test_plotting_animation.py.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import sys

import pytest
from factories import import_script
from PIL import Image

from epiopt import registry
from epiopt.errors import ScenarioError
from epiopt.geometry import PlanarPose
from epiopt.scenario import load_scenario
from epiopt.scene import load_scene
from epiopt.servo_study import comparison_overrides, summarise_comparison


@pytest.fixture(scope="module")
def script():
    return import_script("bench_mpc")


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    return tmp_path_factory.mktemp("bench_mpc")


@pytest.fixture(scope="module")
def data(script, out):
    """Quick-mode numbers as written to and read back from JSON."""
    args = argparse.Namespace(quick=True, jobs=1, scheduler=None, quiet=True, out=out,
                              starts=script.STARTS, image_starts=script.IMAGE_STARTS)
    common = sys.modules["_common"]
    path = common.write_json(out, "data", script.compute(args))
    return json.loads(path.read_text())


def test_the_registry_runs_it_as_mpc():
    (fs,) = registry.select(["mpc"])
    assert fs.script == "bench_mpc.py" and fs.key == "bench_mpc" and not fs.paper


def test_the_quick_run_passes_its_checks_and_draws_the_figure_and_animations(
        script, data, out):
    script.plot(data, out)
    script.checks(data)
    assert (out / "bench_mpc.png").is_file() and (out / "bench_mpc.pdf").is_file()
    gifs = sorted(out.glob("anim_*.gif"))
    assert "anim_holonomic_paper.gif" in [g.name for g in gifs]
    assert len(gifs) == sum(a["available"] for a in data["animations"].values())
    for gif in gifs:
        assert gif.stat().st_size <= 2_000_000
        with Image.open(gif) as im:
            assert im.n_frames == script.QUICK_ANIMATION_FRAMES <= 60
    base = data["combos"]["holonomic/paper/ideal"]
    assert base["available"] and len(base["runs"]) == script.QUICK_STARTS
    assert "| holonomic | paper | ideal | 3 |" in (out / "summary.md").read_text()


def test_a_pair_is_run_exactly_when_this_version_can_run_it(script, data):
    base = load_scenario("exp_general_motion")
    for key, c in data["combos"].items():
        try:
            comparison_overrides(base, c["robot"], c["controller"],
                                 measurement=script.MEASUREMENTS[c["measurement"]],
                                 **script.LOOP)
            can = True
        except ScenarioError:
            can = False
        assert c["available"] is can, key
        if not can:
            assert c["runs"] == [] and "not available" in c["why"]
            row = f"| {c['robot']} | {c['controller']} | {c['measurement']} |"
            assert f"{row} {c['planned_runs']} | not available |" in script.summary_table(data)


def test_the_animation_start_is_the_issue_s(script):
    x, y, a = script.ANIMATION_START
    assert math.hypot(x - 1.0, y) == pytest.approx(1.5, abs=1e-12)
    assert 180.0 - a == pytest.approx(50.0)  # turned 50 deg from the goal's heading
    assert load_scene("default").visibility(PlanarPose(x, y, math.radians(a)), margin=5).ok


def _runs(n_ok, n, lost=(), rescued=()):
    """Hand-made records: ``n_ok`` of ``n`` converged in view; ``lost`` runs lose the
    view (not converged) unless in ``rescued``."""
    out = []
    for i in range(n):
        ok = (i < n_ok and i not in lost) or i in rescued
        out.append({"converged": ok, "in_view_throughout": ok or i not in lost,
                    "min_border_px": 8.0 if ok else -3.0, "path_length_m": 1.0,
                    "time_to_converge_s": 100.0 if ok else None, "stop_kind": "converged"
                    if ok else "not_visible", "reason": "" if ok else "left the view",
                    "wall_time_s": 1.0,
                    "frame_time_ms_median": 12.0, "frame_time_ms_p95": 30.0,
                    "mpc_time_ms": [5.0, 10.0, 15.0, 30.0]})
    return out


def _entry(robot, controller, meas, runs):
    return {"robot": robot, "controller": controller, "measurement": meas,
            "available": True, "why": "", "planned_runs": len(runs), "runs": runs,
            "summary": summarise_comparison(runs)}


def test_the_issue_s_targets_are_scored_met_or_missed(script, data):
    d = copy.deepcopy(data)
    n = 50
    d["combos"] = {
        "holonomic/paper/ideal": _entry("holonomic", "paper", "ideal",
                                        _runs(n, n, lost=(3, 7))),
        "holonomic/mpc/ideal": _entry("holonomic", "mpc", "ideal", _runs(49, n)),
        "unicycle/paper/ideal": _entry("unicycle", "paper", "ideal", _runs(n, n, lost=(5,))),
        "unicycle/mpc/ideal": _entry("unicycle", "mpc", "ideal",
                                     _runs(n, n, lost=(5,), rescued=())),
        "holonomic/mpc/image": _entry("holonomic", "mpc", "image", _runs(19, 20)),
        "unicycle/mpc/image": _entry("unicycle", "mpc", "image", _runs(18, 20)),
        "unicycle/paper/claim": _entry("unicycle", "paper", "claim", _runs(49, 50)),
    }
    ev = {r["target"]: r for r in script.evaluate(d)}

    def find(*words):
        (hit,) = [r for t, r in ev.items() if all(w in t for w in words)]
        return hit

    assert find("ideal, holonomic, MPC", "98 %")["met"] is True  # 49 of 50
    assert find("ideal, holonomic, MPC", "loses the view") == {
        "target": find("ideal, holonomic, MPC", "loses the view")["target"],
        "value": "2 of 2", "met": True}
    assert find("ideal, unicycle, MPC", "98 %")["met"] is True  # 49 of 50 in view
    assert find("ideal, unicycle, MPC", "loses the view")["value"] == "0 of 1"
    assert find("ideal, unicycle, MPC", "loses the view")["met"] is False
    assert find("unicycle, paper", "claims")["value"] == "49 of 50 (98.0 %)"
    assert find("unicycle, paper", "claims")["met"] is True  # 49 of 50 >= 98 %
    d2 = copy.deepcopy(d)
    d2["combos"]["unicycle/paper/claim"] = _entry("unicycle", "paper", "claim", _runs(48, 50))
    assert [r for r in script.evaluate(d2) if "claims" in r["target"]][0]["met"] is False
    assert find("image, holonomic")["met"] is True  # 95 %
    assert find("image, unicycle")["met"] is False  # 90 %
    solve = find("holonomic, MPC solve time")
    assert solve["met"] is True and solve["value"].startswith("12.5 ms, P95 30.0 ms")
    d["combos"]["holonomic/mpc/ideal"]["summary"]["mpc_time_ms_p95"] = 41.0
    assert [r for r in script.evaluate(d) if "holonomic, MPC solve time" in r["target"]
            ][0]["met"] is False
    # and a missed target is reported in the table, never asserted away
    d["evaluation"] = script.evaluate(d)
    script.checks(d)
    assert "**missed**" in script.summary_table(d)
