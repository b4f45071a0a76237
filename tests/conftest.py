"""Shared pytest configuration and fixtures.

A non-interactive matplotlib backend for every test, and a Hypothesis profile: under CI
(``CI`` set in the environment, as ``.ci/run`` has it) the examples are derandomised, so
a CI run is reproducible; locally they are random, which finds new cases. The fixtures
shared by several test modules are here (the estimation tests' estimator and views, one
instance per module; the fake experiments folder of the ``epiopt reproduce`` tests); the
factories they call are in ``factories.py``.
"""

import math
import os
import tempfile

import pytest
from factories import desired_pose, estimation_scene, exact_splines, write_fake
from hypothesis import settings

from epiopt.cli import main
from epiopt.estimation import EpipoleEstimator
from epiopt.geometry import circular_pose

# compiled solvers (epiopt.estimation.solvers) are cached on disk: the tests use a
# folder of their own, never the user's cache
os.environ.setdefault("EPIOPT_CACHE", tempfile.mkdtemp(prefix="epiopt-test-cache-"))

os.environ.setdefault("MPLBACKEND", "Agg")

settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")


@pytest.fixture(scope="module")
def general_estimator():
    """The uncalibrated two-object estimator (built once per structure and shared)."""
    return EpipoleEstimator(2)


@pytest.fixture(scope="module")
def ellipsoid_views():
    """Exact splines of :func:`factories.estimation_scene` from (-30 deg, 1.3 m) and the goal."""
    a, d = circular_pose(math.radians(-30), 1.3), desired_pose()
    scene = estimation_scene()
    return exact_splines(scene, a), exact_splines(scene, d)


@pytest.fixture
def fake(tmp_path, monkeypatch):
    """A fake experiments folder with fig11 (ok) and fig12 (ok); a run counter."""
    exp = tmp_path / "exp"
    write_fake(exp, "fig11_unknown_radius.py")
    write_fake(exp, "fig12_general_motion.py")
    counter = tmp_path / "counter.txt"
    monkeypatch.setenv("FAKE_COUNTER", str(counter))

    class Fake:
        dir = exp
        out = tmp_path / "out"

        @staticmethod
        def runs() -> list[str]:
            return counter.read_text().split() if counter.exists() else []

        @staticmethod
        def cli(*args: str) -> int:
            return main(["reproduce", "--experiments", str(exp), "--out",
                         str(tmp_path / "out"), "--quiet", *args])

    return Fake
