"""Compiled CasADi solvers (epiopt.estimation.solvers).

References: the uncompiled solvers themselves (the compiled NLP functions must give the
same iterates, to rounding), the closed-form projection of a point on a line (the small
problem of tests/test_estimation_problem.py), and the cache folder's contents (a library
compiled once is loaded, not rebuilt, by a fresh problem).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from factories import desired_pose, estimation_scene, exact_splines, paper_camera
from test_estimation_problem import options, projection, quadratic

from epiopt.contours import fit_closed_bspline
from epiopt.errors import EstimationError
from epiopt.estimation import EpipoleEstimator, EstimatorOptions, problem, solvers
from epiopt.estimation import estimator as estimator_module
from epiopt.geometry import baseline_angle_error, circular_pose, inverse_displacements

PP = paper_camera().principal_point

needs_compiler = pytest.mark.skipif(solvers.find_compiler() is None,
                                    reason="no C compiler on this machine")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """An empty cache folder, no problem built yet, no warning given yet."""
    monkeypatch.setenv(solvers.ENV_CACHE, str(tmp_path / "cache"))
    monkeypatch.setattr(problem, "_CACHE", {})
    monkeypatch.setattr(solvers, "_WARNED", set())
    return tmp_path / "cache"


def quadratic_problem(compiled: bool):
    cold, warm, sqp = options()
    return problem.get_problem(("quadratic", 2), quadratic, cold, warm, sqp, compiled=compiled)


@needs_compiler
def test_the_compiled_solvers_solve_to_the_closed_form_and_are_cached_on_disk(cache):
    before = dict(solvers.COMPILE_COUNTS)
    prob = quadratic_problem(compiled=True)
    plain = quadratic_problem(compiled=False)
    assert prob is not plain and prob.key == plain.key  # a warm start may come from either
    for p in ([0.0, 0.0], [3.0, -1.0], [0.2, 0.9]):
        out, ref = prob.run([0.0, 0.0], p), plain.run([0.0, 0.0], p)
        assert out.converged and out.iterations == ref.iterations
        np.testing.assert_allclose(out.x, projection(p), atol=1e-8)
        np.testing.assert_allclose(out.x, ref.x, rtol=0, atol=1e-12)
        warm = prob.run(out.x, p, warm=True, lam_x0=out.lam_x, lam_g0=out.lam_g)
        assert warm.converged and warm.iterations <= 1
        np.testing.assert_allclose(warm.x, projection(p), atol=1e-8)
    assert prob.compiled_solvers == {"cold", "sqp"} and plain.compiled_solvers == set()
    libs = sorted(p.name for p in cache.rglob("*.so"))
    assert [n.split("-")[0] for n in libs] == ["ipopt", "sqpmethod"]
    assert solvers.COMPILE_COUNTS["ipopt"] == before.get("ipopt", 0) + 1
    # a fresh problem (as in a new process) loads the libraries: nothing is compiled
    problem.clear_cache()
    again = quadratic_problem(compiled=True)
    again.run([1.0, 1.0], [0.5, 0.5], warm=True)
    assert again.compiled_solvers == {"cold", "sqp"}
    assert solvers.COMPILE_COUNTS["ipopt"] == before.get("ipopt", 0) + 1
    assert solvers.COMPILE_COUNTS["sqpmethod"] == before.get("sqpmethod", 0) + 1
    # the warm IPOPT solver (a bounded problem's) shares the cold one's library
    prob.solver(warm=True)
    assert "warm" in prob.compiled_solvers and len(list(cache.rglob("*.so"))) == 2


@needs_compiler
def test_a_fresh_process_with_a_warm_disk_cache_does_not_build_the_nlp(cache):
    cold, warm, sqp = options()
    calls = []

    def counted():
        calls.append(1)
        return quadratic()

    def get():
        return problem.get_problem(("quadratic", 2), counted, cold, warm, sqp, compiled=True)

    first = get()
    first.run([0.0, 0.0], [3.0, -1.0], warm=True)  # compiles both libraries
    assert len(calls) == 1
    problem.clear_cache()  # as in a new process
    again = get()
    out = again.run([0.0, 0.0], [3.0, -1.0])
    warm_out = again.run(out.x, [0.2, 0.9], warm=True, lam_x0=out.lam_x, lam_g0=out.lam_g)
    assert len(calls) == 1 and again._nlp is None  # loaded, not built
    assert again.compiled_solvers == {"cold", "sqp"}
    assert (again.n_x, again.n_g, again.n_p, again.layout) == (2, 1, 2, {"n": 2})
    np.testing.assert_array_equal(again.lbx, first.lbx)
    np.testing.assert_allclose(out.x, projection([3.0, -1.0]), atol=1e-8)
    np.testing.assert_allclose(warm_out.x, projection([0.2, 0.9]), atol=1e-8)
    assert again.digest == first.digest == solvers.structure_digest(first.key)
    # another structure (another key) has another digest, and its own build
    other = problem.get_problem(("quadratic", 3), counted, cold, warm, sqp, compiled=False)
    assert other.digest != first.digest and len(calls) == 2


def test_the_structure_record_keeps_slices_tuples_and_infinite_bounds(cache):
    key = ("nlp", "general", (4, 4), (4, 4))
    layout = {"K": 2, "s_a": slice(3, 7), "inner": (0, 1), "none": None}
    assert solvers.load_structure(key) is None
    assert solvers.save_structure(key, [-np.inf, 0.0], [np.inf, 1.0], [0.0], [0.0], layout, 5)
    lbx, ubx, lbg, ubg, got, n_p = solvers.load_structure(key)
    assert got == layout and n_p == 5 and isinstance(got["inner"], tuple)
    np.testing.assert_array_equal(lbx, [-np.inf, 0.0])
    np.testing.assert_array_equal(ubx, [np.inf, 1.0])
    assert solvers.load_structure(("nlp", "general", (4, 4), (5, 4))) is None


@pytest.mark.parametrize("cc, why", [("no-such-compiler-epiopt", "no C compiler found"),
                                     ("false", "failed")])
def test_without_a_working_compiler_the_uncompiled_solvers_are_used_with_one_warning(
        cache, monkeypatch, cc, why):
    monkeypatch.setenv("CC", cc)
    with pytest.warns(solvers.CompileWarning, match=why) as record:
        prob = quadratic_problem(compiled=True)
        out = prob.run([0.0, 0.0], [3.0, -1.0], warm=True)
    assert len(record) == 1 and "uncompiled" in str(record[0].message)
    assert out.converged and prob.compiled_solvers == set()
    np.testing.assert_allclose(out.x, projection([3.0, -1.0]), atol=1e-8)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # said once: no second warning
        problem.clear_cache()
        quadratic_problem(compiled=True).run([0.0, 0.0], [1.0, 1.0], warm=True)
    assert not list(cache.rglob("*.so"))


@needs_compiler
def test_a_damaged_cached_library_falls_back_with_a_warning(cache):
    cold, _, sqp = options()
    digest = quadratic_problem(compiled=False).digest  # the structure's (as a fresh process)
    for plugin, opts in (("ipopt", cold), ("sqpmethod", sqp)):
        lib = solvers.library_path(plugin, digest, opts, solvers.find_compiler())
        lib.parent.mkdir(parents=True, exist_ok=True)
        lib.write_bytes(b"not a shared library")
    with pytest.warns(solvers.CompileWarning, match="did not load"):
        prob = quadratic_problem(compiled=True)
        out = prob.run([0.0, 0.0], [0.2, 0.9], warm=True)
    assert prob.compiled_solvers == set() and out.converged
    np.testing.assert_allclose(out.x, projection([0.2, 0.9]), atol=1e-8)


def test_the_switch_and_the_cache_folder_follow_the_environment(monkeypatch, tmp_path):
    monkeypatch.delenv(solvers.ENV_COMPILE, raising=False)
    assert solvers.compile_requested() is False
    for value, expected in (("1", True), ("Yes", True), ("on", True), ("0", False),
                            ("", False)):
        monkeypatch.setenv(solvers.ENV_COMPILE, value)
        assert solvers.compile_requested() is expected
    monkeypatch.setenv(solvers.ENV_COMPILE, "1")
    assert solvers.compile_requested(False) is False  # the option wins
    monkeypatch.setenv(solvers.ENV_CACHE, str(tmp_path / "c"))
    assert solvers.cache_dir() == tmp_path / "c"
    monkeypatch.delenv(solvers.ENV_CACHE)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert solvers.cache_dir() == tmp_path / "xdg" / "epiopt"
    lib = solvers.library_path("ipopt", "d" * 64, {"ipopt.tol": 1e-8}, ["gcc"])
    assert lib.parent.name.startswith("casadi-") and lib.name.startswith("ipopt-")
    # runtime settings do not change the library; what shapes the functions does
    assert lib == solvers.library_path("ipopt", "d" * 64, {"ipopt.tol": 1e-3}, ["gcc"])
    assert lib != solvers.library_path("ipopt", "e" * 64, {"ipopt.tol": 1e-8}, ["gcc"])
    assert lib != solvers.library_path(
        "ipopt", "d" * 64, {"ipopt.hessian_approximation": "limited-memory"}, ["gcc"])


def test_the_compiled_option_is_a_bool_or_none():
    assert EstimatorOptions().compiled is None
    with pytest.raises(EstimationError, match="compiled must be a bool"):
        EstimatorOptions(compiled="yes")


@needs_compiler
def test_the_compiled_estimator_gives_the_uncompiled_estimates(cache, ellipsoid_views,
                                                                monkeypatch):
    n = 10  # a small structure: a few seconds to compile
    sa, sd = ([fit_closed_bspline(s.sample(400), n_ctrl=n) for s in view]
              for view in ellipsoid_views)
    results = {}
    for compiled in (False, True):
        est = EpipoleEstimator(2, options=EstimatorOptions(compiled=compiled))
        cold = est.solve(sa, sd, PP)
        warm = est.solve(sa, sd, PP, warm_start=cold)
        results[compiled] = (cold, warm)
        assert est._problems[((n, n), (n, n))].compiled_solvers == (
            {"cold", "sqp"} if compiled else set())
    for ref, res in zip(results[False], results[True], strict=True):
        assert ref.success and res.success and res.warm == ref.warm
        assert [s.iterations for s in res.starts] == [s.iterations for s in ref.starts]
        for name in ("rho_a", "rho_d", "kappa", "chi2"):
            assert getattr(res, name) == pytest.approx(getattr(ref, name), rel=1e-10, abs=1e-14)
        assert res.objective == pytest.approx(ref.objective, rel=1e-8, abs=1e-16)
    # a fresh process with the libraries on disk: no NLP is built, the same estimates
    problem.clear_cache()

    def no_build(*args):
        raise AssertionError("the NLP was built although its libraries are cached")

    monkeypatch.setattr(estimator_module, "build_default", no_build)
    est = EpipoleEstimator(2, options=EstimatorOptions(compiled=True))
    cold = est.solve(sa, sd, PP)
    warm = est.solve(sa, sd, PP, warm_start=cold)
    assert est._problems[((n, n), (n, n))].compiled_solvers == {"cold", "sqp"}
    for ref, res in zip(results[True], (cold, warm), strict=True):
        assert res.success and res.warm == ref.warm
        assert [s.iterations for s in res.starts] == [s.iterations for s in ref.starts]
        for name in ("rho_a", "rho_d", "kappa", "chi2", "objective"):
            assert getattr(res, name) == getattr(ref, name)


def test_the_solver_table_replays_the_estimators_nlps_and_scores_them_against_the_truth():
    scene, desired = estimation_scene(), desired_pose()
    poses = [circular_pose(math.radians(a), 1.3) for a in (-30.0, -29.0, -28.0)]
    frames = [exact_splines(scene, p) for p in poses]
    est = EpipoleEstimator(2)
    recorded = solvers.record_path(est, frames, exact_splines(scene, desired), PP)
    assert len(recorded["warm"]) == len(recorded["cold"]) == 3
    assert recorded["warm"][0] is None  # the first frame has no previous estimate
    assert all(c is not None and c["lam_x0"] is not None for c in recorded["warm"][1:])
    assert all(len(c) >= 1 and all(n["lam_x0"] is None for n in c) for c in recorded["cold"])
    # the estimator's own cold solve of a frame: its starts' iterations and its estimate
    ref = est.solve(frames[1], exact_splines(scene, desired), PP)
    specs = [s for s in solvers.SOLVER_SPECS if s.name in ("ipopt", "sqp")]
    truths = [inverse_displacements(scene.camera, p, desired) for p in poses]
    table = solvers.solver_table(recorded, truths, scene.camera.fu, specs=specs, repeats=1)
    cold = table["ipopt"]["cold"]
    assert cold["iterations"][1] == sum(s.iterations for s in ref.starts)
    truth_err = max(baseline_angle_error(e, t, scene.camera.fu)
                    for e, t in zip((ref.rho_a, ref.rho_d), truths[1], strict=True))
    assert cold["err_deg"][1] == pytest.approx(truth_err, abs=1e-6)
    assert max(cold["err_deg"]) < 0.05 and max(table["sqp"]["warm"]["err_deg"]) < 0.05
    assert len(table["sqp"]["warm"]["time_s"]) == 2 and table["sqp"]["warm"]["failures"] == [0, 0]
    rows = solvers.table_summary(table)
    assert [(r["solver"], r["kind"]) for r in rows] == [
        ("ipopt", "warm"), ("ipopt", "cold"), ("sqp", "warm"), ("sqp", "cold")]
    for r in rows:
        assert 0 < r["overhead_us"] < r["per_nlp_us"] <= r["time_us"]


def test_sqp_first_cold_starts_reach_the_ipopt_estimate(monkeypatch, ellipsoid_views):
    monkeypatch.setattr(problem, "_CACHE", {})
    sa, sd = ellipsoid_views
    ref = EpipoleEstimator(2).solve(sa, sd, PP)
    before = problem.SOLVER_COUNTS[("nlp", "sqp")]
    res = EpipoleEstimator(2, options=EstimatorOptions(cold_sqp=True)).solve(sa, sd, PP)
    assert problem.SOLVER_COUNTS[("nlp", "sqp")] == before + 1  # built by a cold solve
    assert ref.success and res.success and not res.warm
    assert res.rho_a == pytest.approx(ref.rho_a, rel=1e-6)
    assert res.rho_d == pytest.approx(ref.rho_d, rel=1e-6)
    assert res.chi2 == pytest.approx(ref.chi2, rel=1e-4)
    # the starts were solved by the SQP method: other iteration counts than IPOPT's
    assert [s.iterations for s in res.starts] != [s.iterations for s in ref.starts]
    with pytest.raises(EstimationError, match="cold_sqp must be a bool"):
        EstimatorOptions(cold_sqp=1)


def test_a_layout_json_cannot_hold_is_not_cached(cache):
    key = ("nlp", "general", (4, 4), (4, 4))
    layout = {"K": np.int64(2), "n_terms": np.float64(3.0)}
    assert solvers.save_structure(key, [0.0], [1.0], [], [], layout, 1)
    assert solvers.load_structure(key)[4] == {"K": 2, "n_terms": 3.0}
    assert not solvers.save_structure(key, [0.0], [1.0], [], [], {"f": object()}, 1)
    assert not list(cache.rglob(".nlp-*"))  # no partial file left
