"""The one validator of scene files, scenario files and parameter records (epiopt.tables).

References: messages whose shape the module's docstring states (``"<file> [<table>] <key>
<reason>"``, ``"<file> [<table>]: unknown key ..."``), the same for a scene file and a
scenario file; values each reader must accept (idempotently) or refuse, written by hand;
a dataclass declared here with :func:`~epiopt.tables.param` fields.
"""

from __future__ import annotations

import dataclasses
import math
import re

import pytest
from factories import camera_toml, write_file

from epiopt import tables
from epiopt.errors import EpioptError, ScenarioError, SceneError
from epiopt.geometry import PlanarPose
from epiopt.scenario import MEASUREMENTS, load_scenario
from epiopt.scene import load_scene

SCENE = "\n" + camera_toml() + """
[[objects]]
kind = "sphere"
center = [-0.7, 0.3, -0.3]
radius = 0.1
"""


def load_errors(tmp_path, scene_text: str, scenario_text: str):
    """The errors of loading a scene file and a scenario file, both of which must fail."""
    scene = write_file(tmp_path, "scene.toml", scene_text)
    scenario = write_file(tmp_path, "scenario.toml", scenario_text)
    with pytest.raises(SceneError) as scene_err:
        load_scene(scene)
    with pytest.raises(ScenarioError) as scenario_err:
        load_scenario(scenario)
    return scene_err.value, scenario_err.value


def test_scene_and_scenario_errors_have_the_same_shape(tmp_path):
    value = re.compile(r"^(?P<file>[\w.]+\.toml) \[(?P<table>\w+)\] (?P<key>\w+) "
                       r"must be a number, got '\w+'$")
    unknown = re.compile(r"^(?P<file>[\w.]+\.toml) \[(?P<table>\w+)\]: unknown key "
                         r"'\w+' \(did you mean '(?P<key>\w+)'\?\)$")
    scene_err, scenario_err = load_errors(
        tmp_path, SCENE.replace("fu = 400.0", 'fu = "big"'),
        '[servo]\ninitial = [0.5, -0.866, 120]\ndesired = [1, 0, 180]\nduration_s = "long"\n')
    a, b = value.match(str(scene_err)), value.match(str(scenario_err))
    assert a and b, (str(scene_err), str(scenario_err))
    assert (a["file"], a["table"], a["key"]) == ("scene.toml", "camera", "fu")
    assert (b["file"], b["table"], b["key"]) == ("scenario.toml", "servo", "duration_s")

    scene_err, scenario_err = load_errors(
        tmp_path, SCENE.replace("width", "widht"),
        "[servo]\ninitial = [0.5, -0.866, 120]\ndesired = [1, 0, 180]\nduraton_s = 5\n")
    a, b = unknown.match(str(scene_err)), unknown.match(str(scenario_err))
    assert a and b, (str(scene_err), str(scenario_err))
    assert (a["table"], a["key"], b["table"], b["key"]) == ("camera", "width", "servo",
                                                            "duration_s")
    # the caller's error class, both input errors of epiopt
    assert issubclass(SceneError, EpioptError) and issubclass(ScenarioError, EpioptError)
    assert not isinstance(scene_err, ScenarioError)


def test_missing_files_are_reported_by_kind(tmp_path):
    with pytest.raises(SceneError, match=r"scene file .* does not exist \(shipped scenes: "
                                         r".*default"):
        load_scene(tmp_path / "nope.toml")
    with pytest.raises(ScenarioError, match=r"scenario file .* does not exist \(shipped "
                                            r"scenarios: .*fig11_rhat0_2"):
        load_scenario(tmp_path / "nope.toml")
    bad = write_file(tmp_path, "broken.toml", "[servo\n")
    with pytest.raises(ScenarioError, match=r"^broken.toml: invalid TOML"):
        load_scenario(bad)
    with pytest.raises(SceneError, match=r"^broken.toml: invalid TOML"):
        load_scene(bad)


@pytest.mark.parametrize("reader, good, bad", [
    (tables.real(), [0, -2.5, 3], ["1", True, None, math.nan, [1.0]]),
    (tables.real(positive=True), [1e-9, 2], [0, -1.0]),
    (tables.real(nonneg=True), [0, 2.0], [-1e-12]),
    (tables.integer(4), [4, 10], [3, 4.0, True, "4"]),
    (tables.boolean(), [True, False], [0, 1, "true", None]),
    (tables.choice(MEASUREMENTS), list(MEASUREMENTS), ["Ideal", 1, None]),
    (tables.grey(), [0, 0.5, 1], [-0.1, 1.1]),
    (tables.vector3(), [[1, 2, 3], (0.0, 0.0, 0.0)], [[1, 2], "abc", [1, "x", 3], 5]),
    (tables.pose(), [[0, 0, 90]], [[0, 0], [0, 0, None], (0, 0, math.inf)]),
    (tables.optional(tables.real()), [None, 1.0], ["x"]),
])
def test_readers_accept_good_values_idempotently_and_refuse_bad_ones(reader, good, bad):
    for value in good:
        once = reader(value)
        again = reader(once)
        assert (again == once).all() if hasattr(once, "all") else again == once
    for value in bad:
        with pytest.raises(tables.Invalid):
            reader(value)


# ---------------------------------------------------------------- readers, hand-made
def test_a_refused_component_is_named_by_its_index():
    for reader, value, subkey in ((tables.vector3(), [1.0, "x", 3.0], "[1]"),
                                  (tables.pose(), [0.0, 0.0, math.nan], "[2]")):
        with pytest.raises(tables.Invalid) as info:
            reader(value)
        assert info.value.subkey == subkey
    with pytest.raises(SceneError, match=r"^sphere center\[1\] must be a number, got 'x'$"):
        tables.check_value("sphere center", [1.0, "x", 3.0], tables.vector3(), SceneError)
    pose = tables.pose()([1.0, -2.0, 90.0])
    assert (pose.x, pose.y) == (1.0, -2.0) and pose.alpha == pytest.approx(math.pi / 2)


def test_did_you_mean_names_the_closest_option_or_nothing():
    assert tables.did_you_mean("lamda_a", ["lambda_a", "lambda_r", "radius"]) == \
        " (did you mean 'lambda_a'?)"
    assert tables.did_you_mean("zzz", ["lambda_a", "radius"]) == ""


def test_word_or_reads_a_word_or_a_value():
    read = tables.word_or("unknown", None, tables.real(positive=True), "a positive number")
    assert read("unknown") is None and read(None) is None and read(2) == 2.0
    with pytest.raises(tables.Invalid, match='must be "unknown" or a positive number'):
        read("known")
    with pytest.raises(tables.Invalid, match="must be positive"):
        read(-1.0)


# ---------------------------------------------------------------- tables, hand-made
def test_a_table_names_its_place_in_every_message():
    t = tables.Table({"servo": {"radius": -1.0, "nme": "x"}}, "case.toml", ScenarioError)
    servo = t.table("servo")
    assert servo.where == "case.toml [servo]" and "radius" in servo
    with pytest.raises(ScenarioError, match=r"^case.toml \[servo\] radius must be positive"):
        servo.read("radius", tables.real(positive=True))
    assert servo.get("missing", tables.real(), default=7) == 7
    with pytest.raises(ScenarioError, match=r"^case.toml \[servo\]: unknown key 'nme' "
                                            r"\(did you mean 'name'\?\)$"):
        servo.check_keys(optional=("name", "radius"))
    with pytest.raises(ScenarioError, match=r"^case.toml \[servo\]: unknown key 'nme'; "
                                            r"allowed: duration_s, radius$"):
        servo.check_keys(optional=("duration_s", "radius"))
    with pytest.raises(ScenarioError, match=r"^case.toml \[servo\]: missing key 'initial'$"):
        servo.check_keys(required=("initial",), optional=("nme", "radius"))
    with pytest.raises(SceneError, match=r"^scene.toml \[camera\] must be a table, got int$"):
        tables.Table(3, "scene.toml [camera]", SceneError)

    def refuse():
        raise EpioptError("the pose is 1 m from the goal")

    with pytest.raises(ScenarioError, match=r"^case.toml \[servo\]: the pose is 1 m"):
        servo.build(refuse)


# ---------------------------------------------------------------- records, hand-made
@dataclasses.dataclass(frozen=True)
class Gains:
    """A record declared with :func:`tables.param` fields (the shape of ServoParams)."""

    where: PlanarPose = tables.param(doc="a pose", check=tables.pose())
    gain: float = tables.param(1.0, doc="a gain, 1/s", check=tables.real(positive=True))
    lambda_: float = tables.param(0.5, doc="another, 1/s", check=tables.real(), key="lambda")
    extra: dict = tables.param(default_factory=dict, doc="free options")

    def __post_init__(self) -> None:
        tables.check_fields(self, ScenarioError)


def test_param_fields_carry_their_key_default_and_check():
    fields = {f.name: f for f in dataclasses.fields(Gains)}
    assert [tables.key_of(f) for f in fields.values()] == ["where", "gain", "lambda", "extra"]
    assert tables.default_of(fields["gain"]) == 1.0
    assert tables.default_of(fields["where"]) is ...  # required
    a, b = tables.default_of(fields["extra"]), tables.default_of(fields["extra"])
    assert a == {} and a is not b  # a fresh default from the factory
    assert fields["lambda_"].metadata["doc"] == "another, 1/s"
    g = Gains(gain=2, where=[0.0, 1.0, 180.0])
    assert g.gain == 2.0 and isinstance(g.gain, float)  # normalised in place
    assert isinstance(g.where, PlanarPose) and g.where.alpha == pytest.approx(math.pi)
    with pytest.raises(ScenarioError, match=r"^gain must be positive, got -1.0$"):
        Gains(gain=-1.0, where=[0, 0, 0])
    with pytest.raises(ScenarioError, match=r"^where\[1\] must be a number"):
        Gains(where=[0, "y", 0])
