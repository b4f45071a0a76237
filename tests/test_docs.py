"""The package's documentation: the typing marker, the docstrings' citations, the Sphinx site."""

from __future__ import annotations

import fnmatch
import sys
from pathlib import Path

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
