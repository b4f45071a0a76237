"""Built-once CasADi/IPOPT problems (epiopt.estimation.problem).

References: the construction counters (a structure is built once); a small
equality-constrained quadratic problem with a closed-form solution (the projection of a
point on a line) for the cold, warm (SQP) and bounded solves.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from factories import estimation_scene, paper_camera

from epiopt.contours import fit_closed_bspline
from epiopt.estimation import BUILD_COUNTS, EpipoleEstimator, problem
from epiopt.estimation.problem import SOLVER_COUNTS

CAM = paper_camera()
PP = CAM.principal_point
SCENE = estimation_scene()


def test_the_nlp_is_built_once_per_structure(ellipsoid_views):
    sa, sd = ellipsoid_views
    n = 40  # a structure no other test uses
    sa = [fit_closed_bspline(s.sample(400), n_ctrl=n) for s in sa]
    sd = [fit_closed_bspline(s.sample(400), n_ctrl=n) for s in sd]
    before, solvers = BUILD_COUNTS["nlp"], SOLVER_COUNTS[("nlp", "cold")]
    est = EpipoleEstimator(2, n_ctrl=n)
    assert BUILD_COUNTS["nlp"] == before + 1
    first = est.solve(sa, sd, PP)
    for _ in range(2):
        est.solve(sa, sd, PP)
    est.solve(sa, sd, PP, warm_start=first)
    EpipoleEstimator(2).solve(sa, sd, PP)  # another estimator, same structure
    assert BUILD_COUNTS["nlp"] == before + 1
    assert SOLVER_COUNTS[("nlp", "cold")] == solvers + 1


# ---------------------------------------------------------------- a problem of known answer
def quadratic(lower_x0: float = -np.inf):
    """min |x - p|^2 subject to x0 + x1 = 1 (and x0 >= lower_x0): the builder's tuple."""
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p", 2)
    nlp = {"x": x, "p": p, "f": ca.sumsqr(x - p), "g": x[0] + x[1] - 1.0}
    return nlp, [lower_x0, -np.inf], [np.inf, np.inf], [0.0], [0.0], {"n": 2}


def projection(p):
    """The closed form: the projection of p on the line x0 + x1 = 1."""
    p = np.asarray(p, float)
    return p - 0.5 * (p.sum() - 1.0)


def options():
    return (problem.ipopt_options(50, 1e-10, {}, warm=False),
            problem.ipopt_options(20, 1e-10, {"linear_solver": "mumps"}, warm=True),
            problem.sqp_options(20, 1e-10))


def test_a_problem_is_built_once_per_key_and_solves_to_the_closed_form(monkeypatch):
    monkeypatch.setattr(problem, "_CACHE", {})
    builds = []

    def builder():
        builds.append(1)
        return quadratic()

    cold, warm, sqp = options()
    before = problem.BUILD_COUNTS["quadratic"]
    prob = problem.get_problem(("quadratic", 2), builder, cold, warm, sqp)
    assert problem.get_problem(("quadratic", 2), builder, cold, warm, sqp) is prob
    assert len(builds) == 1 and problem.BUILD_COUNTS["quadratic"] == before + 1
    assert (prob.form, prob.n_x, prob.n_g, prob.n_p) == ("quadratic", 2, 1, 2)
    assert prob.sqp_options is not None  # no finite bounds: SQP warm starts
    for p in ([0.0, 0.0], [3.0, -1.0], [0.2, 0.9]):
        out = prob.run([0.0, 0.0], p)
        assert out.converged and out.status in problem.CONVERGED
        np.testing.assert_allclose(out.x, projection(p), atol=1e-8)
        assert out.f == pytest.approx(np.sum((projection(p) - p) ** 2), abs=1e-10)
        warm_out = prob.run(out.x, p, warm=True, lam_x0=out.lam_x, lam_g0=out.lam_g)
        assert warm_out.converged and warm_out.iterations <= 1  # already at the optimum
        np.testing.assert_allclose(warm_out.x, projection(p), atol=1e-8)
    # other solver options are another problem
    cold2 = problem.ipopt_options(60, 1e-10, {}, warm=False)
    assert problem.get_problem(("quadratic", 2), builder, cold2, warm, sqp) is not prob
    assert len(builds) == 2
    problem.clear_cache()
    assert problem._CACHE == {}


def test_a_bounded_problem_warm_starts_with_ipopt_and_respects_its_bound(monkeypatch):
    monkeypatch.setattr(problem, "_CACHE", {})
    cold, warm, sqp = options()
    prob = problem.get_problem(("quadratic_bounded", 2), lambda: quadratic(0.8), cold, warm,
                               sqp)
    assert prob.sqp_options is None
    with pytest.raises(ValueError, match="no SQP"):
        prob.solver(sqp=True)
    out = prob.run([1.0, 0.0], [0.0, 0.0])  # the projection (0.5, 0.5) violates x0 >= 0.8
    assert out.converged
    np.testing.assert_allclose(out.x, [0.8, 0.2], atol=1e-7)
    # a caller's tighter bound for one solve
    out = prob.run([1.0, 0.0], [0.0, 0.0], lbx=np.array([0.9, -np.inf]))
    np.testing.assert_allclose(out.x, [0.9, 0.1], atol=1e-7)
    before = problem.SOLVER_COUNTS[("quadratic_bounded", "warm")]
    again = prob.run(out.x, [0.0, 0.0], warm=True)
    assert again.converged and problem.SOLVER_COUNTS[("quadratic_bounded", "warm")] == before + 1
    np.testing.assert_allclose(again.x, [0.8, 0.2], atol=1e-6)


def test_a_casadi_error_is_a_failed_outcome_not_a_raise(monkeypatch):
    monkeypatch.setattr(problem, "_CACHE", {})
    cold, warm, sqp = options()
    prob = problem.get_problem(("quadratic", 2), quadratic, cold, warm, sqp)
    out = prob.run([0.0, 0.0, 0.0], [0.0, 0.0])  # x0 of the wrong length
    assert not out.converged and out.status == "casadi_error" and out.error
    assert np.all(np.isnan(out.x)) and math.isnan(out.f)


def test_ipopt_options_prefix_the_extra_options():
    opts = problem.ipopt_options(7, 1e-9, {"linear_solver": "mumps", "ipopt.mu_init": 0.1,
                                           "expand": False}, warm=True)
    assert opts["ipopt.max_iter"] == 7 and opts["ipopt.tol"] == 1e-9
    assert opts["ipopt.linear_solver"] == "mumps" and opts["ipopt.mu_init"] == 0.1
    assert opts["expand"] is False and opts["ipopt.warm_start_init_point"] == "yes"
    assert "ipopt.warm_start_init_point" not in problem.ipopt_options(7, 1e-9, {}, warm=False)


def test_the_solvers_skip_the_parameters_multipliers_with_the_same_iterates():
    nlp = quadratic()[0]
    for opts, plugin in ((problem.ipopt_options(50, 1e-10, {}, warm=False), "ipopt"),
                         (problem.ipopt_options(20, 1e-10, {}, warm=True), "ipopt"),
                         (problem.sqp_options(20, 1e-10), "sqpmethod")):
        assert opts["calc_lam_p"] is False
        with_lam_p = {**opts, "calc_lam_p": True}
        fast, ref = ca.nlpsol("a", plugin, nlp, opts), ca.nlpsol("b", plugin, nlp, with_lam_p)
        args = {"x0": [0.3, -2.0], "p": [3.0, -1.0], "lbg": 0.0, "ubg": 0.0}
        got, want = fast(**args), ref(**args)
        for key in ("x", "f", "lam_x", "lam_g"):
            np.testing.assert_array_equal(np.array(got[key]), np.array(want[key]))
        assert fast.stats()["iter_count"] == ref.stats()["iter_count"]
        np.testing.assert_allclose(np.array(got["x"]).ravel(), projection([3.0, -1.0]),
                                   atol=1e-8)
        # the reference computes the multipliers of p: |d f / d p| = |2 (x - p)| = |p0 + p1 - 1|
        np.testing.assert_allclose(np.abs(np.array(want["lam_p"])).ravel(), [1.0, 1.0],
                                   atol=1e-8)
