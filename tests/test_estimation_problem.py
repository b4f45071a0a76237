"""Built-once CasADi/IPOPT problems (epiopt.estimation.problem).

References: the construction counters (a structure is built once); a small
equality-constrained quadratic problem with a closed-form solution (the projection of a
point on a line) for the cold, warm (SQP) and bounded solves.
"""

from __future__ import annotations

from factories import (
    estimation_scene,
    paper_camera,
)

from epiopt.contours import fit_closed_bspline
from epiopt.estimation import (
    BUILD_COUNTS,
    EpipoleEstimator,
)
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
