"""The exceptions of epiopt (epiopt.errors) and its one check of a finite number.

References: the class hierarchy the module docstring states (every input error is an
EpioptError, which is a ValueError), and values whose finiteness is known.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import epiopt
from epiopt import errors
from epiopt.errors import EpioptError, finite_real

KINDS = [errors.DegenerateGeometryError, errors.SceneError, errors.ContourError,
         errors.EstimationError, errors.ScenarioError]


@pytest.mark.parametrize("kind", KINDS)
def test_every_input_error_is_an_epiopt_error_and_a_value_error(kind):
    assert issubclass(kind, EpioptError) and issubclass(kind, ValueError)
    with pytest.raises(ValueError, match="bad input"):
        raise kind("bad input")
    # the kinds are distinct: catching one does not catch another
    others = [k for k in KINDS if k is not kind]
    assert not any(issubclass(kind, k) for k in others)


def test_the_errors_are_importable_from_the_package():
    for name in ["EpioptError", *[k.__name__ for k in KINDS]]:
        assert getattr(epiopt, name) is getattr(errors, name)


@pytest.mark.parametrize("value, expected", [
    (3, 3.0), (-2.5, -2.5), ("1e-3", 1e-3), (np.float32(0.5), 0.5), (np.array(7.0), 7.0),
])
def test_finite_real_returns_a_float(value, expected):
    v = finite_real(value, "x")
    assert type(v) is float and v == expected


@pytest.mark.parametrize("value, message", [
    ("abc", r"^x must be a real number, got 'abc'$"),
    (None, r"^x must be a real number, got None$"),
    ([1.0, 2.0], r"^x must be a real number, got \[1.0, 2.0\]$"),
    (math.nan, r"^x must be finite, got nan$"),
    (-math.inf, r"^x must be finite, got -inf$"),
])
def test_finite_real_refuses_with_the_name(value, message):
    with pytest.raises(EpioptError, match=message):
        finite_real(value, "x")


def test_finite_real_raises_the_callers_error_with_its_unit():
    with pytest.raises(errors.ContourError, match=r"^rho must be finite \(1/pixel\), got inf$"):
        finite_real(math.inf, "rho", error=errors.ContourError, unit=" (1/pixel)")
    with pytest.raises(errors.SceneError, match=r"^radius must be a real number \(m\), got 'big'$"):
        finite_real("big", "radius", error=errors.SceneError, unit=" (m)")
