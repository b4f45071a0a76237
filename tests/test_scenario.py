"""Scenario files: the documented keys, their defaults, the shipped files and the errors.

The references are independent of :data:`epiopt.scenario.SERVO_KEYS`: the key lists
written in the module docstring of ``epiopt/scenario.py`` and in the README (read here
as text), the dataclass fields (read through :func:`dataclasses.fields`), and values
written out by hand.
"""

from __future__ import annotations

import dataclasses
import math
import re
import sys
from pathlib import Path

import pytest
from factories import write_file

import epiopt.scenario as scenario_module
from epiopt.control import LAWS, ControlParams
from epiopt.errors import ScenarioError
from epiopt.geometry import PlanarPose
from epiopt.scenario import (
    MEASUREMENTS,
    SERVO_KEYS,
    ServoParams,
    load_scenario,
    scenario_from_dict,
    shipped_scenarios,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10 only
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
GOOD = {"initial": [0.5, -0.866, 120.0], "desired": [1.0, 0.0, 180.0]}
#: The one key whose name is not its field's (``lambda`` is a Python keyword).
ALIASES = {"lambda_": "lambda"}


def docstring_section(title: str) -> str:
    doc = scenario_module.__doc__
    start = doc.index(f"{title}\n" + "-" * len(title))
    rest = doc[start + 2 * len(title) + 2:]
    end = re.search(r"\n\n\S.*\n-{3,}\n", rest)
    return rest[:end.start()] if end else rest


def documented_keys() -> list[str]:
    """The ``[servo]`` keys listed (as bullets) in the module docstring."""
    section = docstring_section("Keys of ``[servo]``")
    bullets = section[section.index("\n* "):]
    return re.findall(r"``([a-z_][a-z0-9_]*)``", bullets)


# ---------------------------------------------------------------- (a) documented keys

def test_the_documented_keys_are_exactly_the_accepted_keys():
    keys = documented_keys()
    assert len(keys) == len(set(keys)), "a key is documented twice"
    assert set(keys) == set(SERVO_KEYS)


def test_the_readme_names_only_accepted_keys_and_every_measurement():
    readme = (ROOT / "README.md").read_text("utf-8")
    start = readme.index("A scenario adds a `[servo]` table")
    sentence = readme[start:readme.index("epiopt simulate --list", start)]
    measurements = re.search(r"`measurement` = ((?:`[a-z-]+`(?: \| )?)+)", sentence)
    assert tuple(re.findall(r"`([a-z-]+)`", measurements.group(1))) == MEASUREMENTS
    named = re.findall(r"`([a-z_][a-z0-9_]*)`", sentence.replace(measurements.group(0), ""))
    keys = [k for k in named if k not in ("servo",)]
    assert len(keys) >= 10
    assert set(keys) <= set(SERVO_KEYS), set(keys) - set(SERVO_KEYS)


def test_the_docstring_example_is_a_valid_scenario(tmp_path):
    doc = scenario_module.__doc__
    block = doc[doc.index("run)::\n") + len("run)::\n"):doc.index("\nWithout scene tables")]
    text = "\n".join(line[4:] for line in block.splitlines())
    scenario = load_scenario(write_file(tmp_path, "example.toml", text))
    assert scenario.name == "fig11_rhat0_2"
    assert scenario.scene is not None and scenario.params.measurement == "contours"
    assert scenario.params.control.lambda_ == 20.0
    assert scenario.params.estimator == {"symmetric": True}


# ---------------------------------------------------------------- (b) defaults

def test_every_default_is_the_dataclass_default():
    expected = {}
    for cls, skip in ((ServoParams, "control"), (ControlParams, "extra")):
        for f in dataclasses.fields(cls):
            if f.name == skip:
                continue
            if f.default is not dataclasses.MISSING:
                default = f.default
            elif f.default_factory is not dataclasses.MISSING:
                default = f.default_factory()
            else:
                default = ...
            expected[ALIASES.get(f.name, f.name)] = default
    assert {k: spec.default for k, spec in SERVO_KEYS.items()} == expected
    assert [k for k, spec in SERVO_KEYS.items() if spec.default is ...] == ["initial",
                                                                          "desired"]
    # and a file that gives only the poses gets exactly those defaults
    params = scenario_from_dict({"servo": GOOD}).params
    assert params.control == ControlParams()
    for f in dataclasses.fields(ServoParams):
        if f.name not in ("initial", "desired", "control"):
            assert getattr(params, f.name) == expected[f.name], f.name


def test_every_key_has_a_one_line_meaning():
    for key, (_, doc) in SERVO_KEYS.items():
        assert doc and "\n" not in doc and len(doc) < 100, key


def test_every_key_reaches_its_field():
    values = {
        "initial": [2.0, -1.0, 90.0], "desired": [1.0, 0.0, 180.0], "radius": 0.75,
        "lambda_t": 2.0, "lambda": 3.0, "lambda_r": 4.0, "lambda_a": 5.0, "lambda_i": 0.5,
        "r_hat0": 1.5, "law": "side", "sign_eps": 0.25, "switch_tol": 0.01,
        "skip_translation": True, "v_max": 0.3, "omega_max": 0.2, "aligned_tol_px": 0.05,
        "measurement": "ideal-sampled", "frame_rate_hz": 7.5, "duration_s": 12,
        "output_rate_hz": 4.0, "latency_s": 0.1, "pixel_noise_px": 0.2,
        "principal_point_error_px": -1.5, "principal_point_error_v_px": 0.5,
        "focal_error": 0.05, "horizon": "estimate", "principal_column": "estimate",
        "seed": 7, "tol_position_m": 0.02,
        "tol_heading_deg": 0.3, "on_failure": "stop", "max_failed_frames": 2,
        "max_distance_m": 20.0, "check_visibility": False, "stop_on_converged": True,
        "n_ctrl": 9, "estimator": {"symmetric": True}, "render_supersample": 2,
        "render_noise_sigma": 0.01, "tracking": "gate", "tracker": {"window": 50},
        "max_gated_frames": 4, "probe_distance_m": 0.05, "final_approach_m": 0.01,
        "max_excursion_m": 0.5, "approach_gain": 0.8, "final_cue": "goal", "robot": "holonomic",
        "unicycle": {"k_rotate": 0.7}, "controller": "mpc", "mpc": {"horizon": 10},
    }
    assert set(values) == set(SERVO_KEYS)
    p = scenario_from_dict({"servo": values}).params
    assert p.initial == PlanarPose(2.0, -1.0, math.radians(90.0))
    assert p.desired == PlanarPose(1.0, 0.0, math.pi)
    c = p.control
    assert (c.radius, c.lambda_t, c.lambda_, c.lambda_r, c.lambda_a, c.lambda_i) == (
        0.75, 2.0, 3.0, 4.0, 5.0, 0.5)
    assert (c.r_hat0, c.law, c.sign_eps, c.switch_tol, c.skip_translation) == (
        1.5, "side", 0.25, 0.01, True)
    assert (c.v_max, c.omega_max, c.aligned_tol_px, c.approach_gain) == (0.3, 0.2, 0.05, 0.8)
    for key in ("measurement", "frame_rate_hz", "output_rate_hz", "latency_s",
                "pixel_noise_px", "principal_point_error_px", "principal_point_error_v_px",
                "focal_error", "horizon", "principal_column", "seed", "tol_position_m",
                "tol_heading_deg", "on_failure", "max_failed_frames", "max_distance_m",
                "check_visibility", "stop_on_converged", "n_ctrl", "estimator",
                "render_supersample", "render_noise_sigma", "tracking", "tracker",
                "max_gated_frames", "probe_distance_m", "final_approach_m", "max_excursion_m",
                "robot", "unicycle", "final_cue",
                "controller", "mpc"):
        assert getattr(p, key) == values[key], key
    assert p.duration_s == 12.0 and isinstance(p.duration_s, float)
    assert scenario_from_dict({"servo": {**GOOD, "radius": "unknown"}}).params.control.radius \
        is None


# ---------------------------------------------------------------- (c) shipped files

@pytest.mark.parametrize("name", shipped_scenarios())
def test_every_shipped_scenario_loads(name):
    scenario = load_scenario(name)
    assert scenario.name == name and scenario.source == f"{name}.toml"
    assert scenario.description
    text = (ROOT / "epiopt" / "data" / "scenarios" / f"{name}.toml").read_text("utf-8")
    servo = tomllib.loads(text)["servo"]
    assert set(servo) <= set(SERVO_KEYS)
    if "frame_rate_hz" in servo:
        assert scenario.params.frame_rate_hz == servo["frame_rate_hz"]
    assert scenario.params.initial == PlanarPose.from_degrees(*servo["initial"])


def test_shipped_scenarios_are_the_files():
    files = sorted(p.stem for p in (ROOT / "epiopt" / "data" / "scenarios").glob("*.toml"))
    assert shipped_scenarios() == files and len(files) >= 7


# ---------------------------------------------------------------- (d) errors

@pytest.mark.parametrize("edit, key, message", [
    ({"lamda_a": 1.0}, "lamda_a", r"unknown key 'lamda_a' \(did you mean 'lambda_a'\?\)"),
    ({"xyzzy": 1.0}, "xyzzy", r"unknown key 'xyzzy'; allowed: .*lambda_a"),
    ({"initial": None}, "initial", r"missing key 'initial'"),
    ({"lambda_t": "fast"}, "lambda_t", r"lambda_t must be a number, got 'fast'"),
    ({"skip_translation": 1}, "skip_translation", r"must be true or false, got 1"),
    ({"seed": 1.5}, "seed", r"seed must be an integer, got 1.5"),
    ({"measurement": "ideal_sampled"}, "measurement", r"did you mean 'ideal-sampled'"),
    ({"law": "flipped"}, "law", r"law must be one of \('sign', 'side', 'paper'\)"),
    ({"duration_s": -5}, "duration_s", r"duration_s must be positive, got -5.0"),
    ({"lambda": 0.0}, "lambda", r"lambda must be positive, got 0.0 \(gains are positive"),
    ({"latency_s": -0.1}, "latency_s", r"latency_s must be non-negative"),
    ({"initial": [0.5, -0.866]}, "initial", r"initial must be \[x m, y m, alpha deg\]"),
    ({"initial": [0.5, "a", 1.0]}, "initial", r"initial\[1\] must be a number, got 'a'"),
    ({"desired": [1.0, 0.0, math.inf]}, "desired", r"desired\[2\] must be finite"),
    ({"radius": "big"}, "radius", r'radius must be "unknown" or metres, got \'big\''),
    ({"n_ctrl": 3}, "n_ctrl", r"n_ctrl must be an integer >= 4, got 3"),
    ({"estimator": 3}, "estimator", r"estimator must be a table of options"),
])
def test_bad_servo_values_name_the_file_and_the_key(tmp_path, edit, key, message):
    servo = {**GOOD, **edit}
    servo = {k: v for k, v in servo.items() if v is not None}
    lines = "\n".join(f"{k} = {toml_value(v)}" for k, v in servo.items())
    path = write_file(tmp_path, "scenario.toml", f"[servo]\n{lines}\n")
    with pytest.raises(ScenarioError, match=message) as info:
        load_scenario(path)
    text = str(info.value)
    assert text.startswith("scenario.toml [servo]")
    assert key in text


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, float) and math.isinf(v):
        return "inf"
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + "}"
    return repr(v)


def test_bad_scenario_tables_name_the_table():
    cases = [
        ({"servo": GOOD, "scenario": {"nme": "x"}}, r"\[scenario\]: unknown key 'nme' "
                                                    r"\(did you mean 'name'\?\)"),
        ({"servo": GOOD, "scenario": {"name": 1}}, r"\[scenario\] name must be a string"),
        ({"servo": 3}, r"\[servo\] must be a table"),
        ({"servo": GOOD, "camera": {"fu": 1.0}}, r"\[camera\]: missing key 'fv'"),
        ({"servo": {**GOOD, "max_distance_m": 0.1}}, r"\[servo\]: the initial pose is 1 m"),
    ]
    for data, message in cases:
        with pytest.raises(ScenarioError, match=message) as info:
            scenario_from_dict(data, "case.toml")
        assert str(info.value).startswith("case.toml")


def test_records_built_in_python_are_checked_by_the_same_rules():
    pose = PlanarPose(0.0, 0.0, 0.0)
    with pytest.raises(ScenarioError, match=r"^duration_s must be positive, got -5.0$"):
        ServoParams(pose, PlanarPose(1.0, 0.0, 0.0), duration_s=-5)
    with pytest.raises(ScenarioError, match=r"^initial must be a PlanarPose"):
        ServoParams([0, 0, 0], pose)
    with pytest.raises(ScenarioError, match=r"^lambda_ must be positive"):
        ControlParams(lambda_=-1.0)
    with pytest.raises(ScenarioError, match=r"^law must be one of"):
        ControlParams(law=LAWS[0].upper())
    params = ServoParams(pose, PlanarPose(1.0, 0.0, 0.0))
    with pytest.raises(ScenarioError, match="frame_rate_hz"):
        params.replace(frame_rate_hz=0.0)
    with pytest.raises(ScenarioError, match="v_max"):
        params.replace(v_max=-1.0)
    with pytest.raises(TypeError):  # simulate() reports this as an unknown parameter
        params.replace(no_such_option=1)
