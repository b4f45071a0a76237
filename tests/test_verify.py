"""Regenerated numbers against committed ones (epiopt.verify, `epiopt reproduce --verify`).

References: hand-made JSON trees whose differences are known, and, for the command, a
quick run of fig11 (the cheapest real figure) compared with a copy of itself before
and after one number of the copy is changed by hand.
"""

from __future__ import annotations

import json
import math
import shutil

import pytest

from epiopt import verify
from epiopt.cli import main


def test_numbers_within_the_tolerance_agree_and_others_move():
    old = {"a": 1.0, "b": [1.0, 2.0, math.nan], "c": {"d": 0.0, "e": "ok"}, "f": True}
    assert verify.compare_data(old, json.loads(json.dumps(old))) == []
    new = {"a": 1.0 + 5e-7, "b": [1.0, 2.1, math.nan], "c": {"d": 1e-13, "e": "no"},
           "f": False}
    moved = verify.compare_data(old, new)
    assert [m.path for m in moved] == ["b[1]", "c.e", "f"]
    assert moved[0].change == pytest.approx(0.1 / 2.1)
    assert verify.compare_data(old, new, rtol=0.1) == [moved[1], moved[2]]
    assert [m.path for m in verify.compare_data(old, {**new, "a": 1.01})][0] == "a"
    # 1 and True are not the same value; a length or key change is reported once.
    assert verify.compare_data({"x": 1}, {"x": True})[0].path == "x"
    assert verify.compare_data([1, 2], [1, 2, 3])[0].regenerated == "[3 values]"
    assert [m.path for m in verify.compare_data({"x": 1}, {"y": 1})] == ["x", "y"]
    assert verify.compare_data(math.inf, math.inf) == [] != verify.compare_data(math.inf, 1e308)


def test_wall_clock_keys_are_skipped_and_simulated_times_are_not():
    for key in ("wall_time_s", "cold_median_ms", "nlp_time_s", "setup_s", "timing",
                "measure_time_s", "grid_median_time_s", "time_s",
                "costs", "load_average_before", "grid_err_at_nlp_time_deg",
                "error_ratio_at_equal_time", "time_ratio_to_nlp_accuracy"):
        assert verify.is_timing_key(key), key
    for key in ("time_to_converge_s", "phase_switch_s", "duration_s", "position_error_m",
                "time_constant_s", "stop_time_s"):
        assert not verify.is_timing_key(key), key
    old = {"runs": [{"wall_time_s": 1.0, "timing": {"n": 3}, "phase_switch_s": 6.46}]}
    new = {"runs": [{"wall_time_s": 9.0, "timing": {"n": 4}, "phase_switch_s": 6.46}]}
    assert verify.compare_data(old, new) == []
    new["runs"][0]["phase_switch_s"] = 6.5
    assert [m.path for m in verify.compare_data(old, new)] == ["runs[0].phase_switch_s"]


def test_compare_figures_and_the_table(tmp_path):
    for folder, value in (("old", 1.0), ("new", 2.0)):
        (tmp_path / folder / "fig11").mkdir(parents=True)
        (tmp_path / folder / "fig11" / "data.json").write_text(json.dumps({"x": value}))
    (tmp_path / "new" / "fresh").mkdir()
    result = verify.compare_figures(tmp_path / "new", tmp_path / "old", ["fig11", "fresh"])
    assert result["fresh"] is None and [m.path for m in result["fig11"]] == ["x"]
    table = verify.moved_table(result)
    assert "fig11   x      1          2            5.00e-01" in table
    assert "fresh: no committed data.json (not compared)" in table


@pytest.fixture(scope="module")
def quick_fig11(tmp_path_factory):
    """fig11 in quick mode, regenerated once: the committed set of this test."""
    out = tmp_path_factory.mktemp("committed")
    assert main(["reproduce", "fig11", "--quick", "--quiet", "--out", str(out)]) == 0
    return out


def test_verify_regenerates_and_compares_the_quick_set(quick_fig11, tmp_path, capsys):
    against = tmp_path / "committed"
    shutil.copytree(quick_fig11, against)
    assert main(["reproduce", "fig11", "--quick", "--quiet", "--verify", "--against",
                 str(against)]) == 0
    assert "every number of 1 figure(s) agrees" in capsys.readouterr().out
    data = json.loads((against / "fig11" / "data.json").read_text())
    data["runs"][0]["position_error_m"] *= 1.5
    data["runs"][1]["wall_time_s"] = 1e6  # a wall-clock number: not compared
    (against / "fig11" / "data.json").write_text(json.dumps(data))
    assert main(["reproduce", "fig11", "--quick", "--quiet", "--verify", "--against",
                 str(against)]) == 1
    cap = capsys.readouterr()
    assert "runs[0].position_error_m" in cap.out and "3.33e-01" in cap.out
    assert "wall_time_s" not in cap.out
    assert "1 value(s) of 1 of 1 figure(s) moved beyond rtol 1e-06" in cap.err
    # A looser tolerance accepts it.
    assert main(["reproduce", "fig11", "--quick", "--quiet", "--verify", "--against",
                 str(against), "--rtol", "0.5"]) == 0


def test_verify_option_errors_are_one_line_before_any_work(tmp_path, capsys):
    for argv, text in (
        (["--against", str(tmp_path / "none")], "the committed figures"),
        (["--rtol", "-1"], "--rtol must be a finite number >= 0, got -1"),
        (["--against", str(tmp_path), "--out", str(tmp_path)], "both are"),
    ):
        assert main(["reproduce", "fig11", "--quick", "--verify", *argv]) == 2
        err = capsys.readouterr().err
        assert err.startswith("epiopt: error: ") and err.count("\n") == 1 and text in err
