"""The package's documentation: the typing marker, the docstrings' citations, the Sphinx site."""

from __future__ import annotations

import fnmatch
import importlib.util
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import epiopt

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = Path(epiopt.__file__).resolve().parent


def _package_data() -> list[str]:
    with open(ROOT / "pyproject.toml", "rb") as f:
        config = tomllib.load(f)
    return config["tool"]["setuptools"]["package-data"]["epiopt"]


def test_py_typed_marker_is_in_the_package_and_shipped_as_package_data():
    marker = PACKAGE / "py.typed"
    assert marker.is_file(), "epiopt/py.typed is missing (PEP 561 marker)"
    assert marker.read_bytes() == b"", "py.typed is an empty marker"
    patterns = _package_data()
    assert any(fnmatch.fnmatch("py.typed", pattern) for pattern in patterns), patterns


#: Citations of files that are not part of the package (the project's working notes).
OUTSIDE_CITATIONS = re.compile(r"\.\./shared|shared/design|geometry-notes|design notes",
                               re.IGNORECASE)


def test_no_docstring_or_comment_cites_a_file_outside_the_package():
    hits = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if OUTSIDE_CITATIONS.search(line):
                hits.append(f"{path.relative_to(PACKAGE.parent)}:{number}: {line.strip()}")
    assert not hits, ("cite the paper or the package's own documentation (README, docs/) "
                      "instead:\n" + "\n".join(hits))


def test_the_geometry_pages_label_scale_is_the_distance_ratio_p():
    # docs/geometry.rst, "The label scale": eta_d = kappa eta_a for every outer tangent of
    # every object, with kappa = p = r_act / r_des, and |kappa| from the focal length
    from factories import random_pose_pairs

    from epiopt import geometry as g
    from epiopt.scene import default_scene
    from epiopt.tangents import conic_tangents

    scene = default_scene()
    cam = scene.camera
    for actual, desired in random_pose_pairs(10, seed=21):
        rho_a, rho_d = g.inverse_displacements(cam, actual, desired)
        p = g.relative_configuration(actual, desired)["p"]
        for c_a, c_d in zip(scene.apparent_contours(actual), scene.apparent_contours(desired)):
            labels_a = conic_tangents(c_a.matrix, rho_a, cam.principal_point).labels
            labels_d = conic_tangents(c_d.matrix, rho_d, cam.principal_point).labels
            np.testing.assert_allclose(np.divide(labels_d, labels_a), p, rtol=1e-7)
        assert abs(p) == pytest.approx(math.sqrt((1 + (cam.fu * rho_a) ** 2)
                                                 / (1 + (cam.fu * rho_d) ** 2)), rel=1e-9)


def test_the_documentation_builds_with_warnings_as_errors(tmp_path):
    # the CI check of the documentation site: `sphinx-build -W` into a temporary folder
    missing = [m for m in ("sphinx", "myst_parser") if importlib.util.find_spec(m) is None]
    if missing:
        pytest.skip(f"{' and '.join(missing)} not installed (pip install -e '.[docs]'): the "
                    "documentation build is not checked")
    env = dict(os.environ, MPLBACKEND="Agg",
               PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    out = tmp_path / "html"
    done = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
         "-d", str(tmp_path / "doctrees"), str(ROOT / "docs"), str(out)],
        capture_output=True, text=True, env=env, timeout=900)
    assert done.returncode == 0, f"sphinx-build -W failed:\n{done.stderr[-6000:]}"
    api = out / "api" / "generated"
    for page in ("index.html", "tutorial.html", "geometry.html", "reproduction.html",
                 "errata.html", "api/generated/epiopt.estimation.estimator.html"):
        assert (out / page).is_file(), page
    # every module of the package has its page in the API reference
    modules = {".".join(p.relative_to(PACKAGE.parent).with_suffix("").parts).removesuffix(
        ".__init__") for p in PACKAGE.rglob("*.py") if p.name != "__main__.py"}
    assert {m for m in modules if not (api / f"{m}.html").is_file()} == set()
    # the README's tables are on their pages, the tutorial's pictures were made
    assert "Eq. (19), <code" in (out / "errata.html").read_text(encoding="utf-8")
    assert "Fig. 11: unknown radius" in (out / "reproduction.html").read_text(encoding="utf-8")
    for picture in ("views.png", "estimate.png", "run.png"):
        assert (out / "_images" / picture).is_file(), picture


def test_every_module_imports_without_running_anything():
    # the API reference imports every module; `python -m epiopt` runs the command only as
    # the main module (before the guard, importing epiopt.__main__ parsed sys.argv and
    # exited: here it would print the version)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT),
                                                       os.environ.get("PYTHONPATH", "")]))
    done = subprocess.run([sys.executable, "-c", "import epiopt.__main__", "--version"],
                          capture_output=True, text=True, env=env, timeout=120)
    assert (done.returncode, done.stdout, done.stderr) == (0, "", "")
