"""Settings of the estimators (epiopt.estimation.options.EstimatorOptions).

References: the rules of ``__post_init__`` written out by hand (which fields are positive
integers, which positive numbers), and the source of the class itself (every field has
a docstring, as the style asks), read with :mod:`ast`.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import math

import pytest

from epiopt.errors import EstimationError
from epiopt.estimation import EstimatorOptions
from epiopt.estimation import options as options_module

INTEGERS = ["n_starts", "start_grid", "n_samples", "max_iter", "warm_max_iter",
            "grid_samples", "inner_samples", "inner_min_support", "inner_margin"]
POSITIVE = ["tol", "max_objective", "paper_max_rms_px", "distinct_deg", "ambiguity_factor",
            "objective_floor", "start_separation_deg", "paper_objective_floor_px2",
            "grid_max_objective", "horizon_symmetry_tol", "support_tol", "paper_w_max_factor",
            "grid_resolution", "noise_floor_px", "noise_factor", "identical_views_sigma",
            "ambiguity_margin", "inner_min_depth_px", "inner_match_deg", "inner_outlier_sigma"]
PROBABILITIES = ["ambiguity_level", "fit_level", "inner_fit_level"]


def test_the_defaults_are_valid_and_the_record_is_frozen():
    o = EstimatorOptions()
    assert o.kappa_sign == 1 and o.scale is None and o.ipopt == {}
    with pytest.raises(dataclasses.FrozenInstanceError):
        o.n_starts = 3
    # the dict default comes from a factory: two records do not share it
    assert EstimatorOptions().ipopt is not o.ipopt


def test_every_field_is_checked_or_free():
    names = {f.name for f in dataclasses.fields(EstimatorOptions)}
    assert set(INTEGERS) | set(POSITIVE) | set(PROBABILITIES) | {
        "kappa_sign", "scale", "ipopt", "newton_steps", "warm_sqp", "accept_ambiguous",
        "check_fit", "refuse_identical_views", "max_std_deg", "compiled",
        "cold_sqp", "inner_tangencies"} == names


@pytest.mark.parametrize("name", PROBABILITIES)
@pytest.mark.parametrize("bad", [0.0, 1.0, -0.5, 2.0, math.nan, "0.9"])
def test_levels_are_probabilities(name, bad):
    with pytest.raises(EstimationError, match=rf"EstimatorOptions.{name} must be a probability"):
        EstimatorOptions(**{name: bad})


def test_max_std_deg_is_positive_or_infinite():
    import math as _m

    assert EstimatorOptions(max_std_deg=_m.inf).max_std_deg == _m.inf
    for bad in (0.0, -1.0, _m.nan, "2"):
        with pytest.raises(EstimationError, match="max_std_deg must be a positive"):
            EstimatorOptions(max_std_deg=bad)


def test_accept_ambiguous_is_a_bool():
    assert EstimatorOptions(accept_ambiguous=True).accept_ambiguous is True
    with pytest.raises(EstimationError, match="accept_ambiguous must be a bool"):
        EstimatorOptions(accept_ambiguous=1)


@pytest.mark.parametrize("name", INTEGERS)
@pytest.mark.parametrize("bad", [0, -1, 2.0, True, "3"])
def test_integer_fields_refuse_what_is_not_a_positive_integer(name, bad):
    with pytest.raises(EstimationError, match=rf"EstimatorOptions.{name} must be a positive"):
        EstimatorOptions(**{name: bad})


@pytest.mark.parametrize("name", POSITIVE)
@pytest.mark.parametrize("bad", [0.0, -1e-3, math.nan, math.inf, "1"])
def test_number_fields_refuse_what_is_not_a_positive_number(name, bad):
    with pytest.raises(EstimationError, match=rf"EstimatorOptions.{name} must be a positive"):
        EstimatorOptions(**{name: bad})


def test_the_other_rules():
    EstimatorOptions(kappa_sign=0, scale=320.0, ipopt={"linear_solver": "mumps"})
    EstimatorOptions(kappa_sign=-1, start_grid=4, n_samples=8)
    for kw, match in (({"kappa_sign": 2}, "kappa_sign"), ({"start_grid": 3}, "start_grid"),
                      ({"n_samples": 7}, "n_samples"), ({"scale": 0.0}, "scale"),
                      ({"scale": math.nan}, "scale"), ({"ipopt": ["tol", 1]}, "ipopt")):
        with pytest.raises(EstimationError, match=match):
            EstimatorOptions(**kw)


def test_every_field_has_a_docstring():
    tree = ast.parse(inspect.getsource(options_module))
    cls = next(n for n in tree.body if isinstance(n, ast.ClassDef)
               and n.name == "EstimatorOptions")
    documented = set()
    for field, after in zip(cls.body, cls.body[1:]):
        if (isinstance(field, ast.AnnAssign) and isinstance(after, ast.Expr)
                and isinstance(after.value, ast.Constant) and isinstance(after.value.value, str)
                and after.value.value.strip()):
            documented.add(field.target.id)
    assert documented == {f.name for f in dataclasses.fields(EstimatorOptions)}
