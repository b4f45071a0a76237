"""epiopt.jsonio: one JSON conversion for records (strict) and figure data (numbers kept)."""

import dataclasses
import enum
import json
import math
from pathlib import Path

import numpy as np
import pytest

from epiopt.jsonio import json_float, to_jsonable


class Kind(enum.Enum):
    GOAL = "goal"


@dataclasses.dataclass
class Rec:
    x: float
    tags: tuple


class WithDict:
    def to_dict(self):
        return {"v": np.float32(0.5)}


def test_strict_output_is_valid_json_for_every_reader():
    obj = {1: np.array([1.0, np.nan, np.inf]), "b": np.bool_(True), "i": np.int64(3),
           "c": 1 + 2j, "k": Kind.GOAL, "p": Path("a/b"), "r": Rec(-np.inf, (1, 2)),
           "d": WithDict(), "n": None, "s": "x"}
    out = to_jsonable(obj)
    text = json.dumps(out, allow_nan=False)  # raises on any NaN or infinity left
    back = json.loads(text)
    assert back == {"1": [1.0, None, None], "b": True, "i": 3, "c": [1.0, 2.0], "k": "goal",
                    "p": "a/b", "r": {"x": None, "tags": [1, 2]}, "d": {"v": 0.5},
                    "n": None, "s": "x"}
    assert type(back["i"]) is int and type(out["b"]) is bool


def test_non_strict_keeps_the_numbers_python_reads_back():
    out = to_jsonable({"a": np.array([np.nan, -np.inf, 2.0])}, strict=False)
    back = json.loads(json.dumps(out))
    assert math.isnan(back["a"][0]) and back["a"][1] == -math.inf and back["a"][2] == 2.0


def test_json_float_and_unknown_objects():
    assert json_float(None) is None and json_float(np.float64(2.5)) == 2.5
    assert json_float(math.inf) is None and json_float(math.inf, strict=False) == math.inf
    with pytest.raises(TypeError, match="object"):
        to_jsonable(object())
