"""Sphinx configuration of the epiopt documentation.

Build: ``sphinx-build -W -b html docs docs/_build/html`` (the ``docs`` extra installs
Sphinx and myst-parser). The API reference is generated from the numpydoc docstrings
(autodoc + napoleon + autosummary); the paper-vs-reproduction and errata tables are the
README's own sections, included, so the README stays their one home.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT))  # the epiopt of this checkout, installed or not
os.environ.setdefault("MPLBACKEND", "Agg")

import epiopt  # noqa: E402

project = "epiopt"
author = "epiopt developers"
copyright = "epiopt developers, BSD-3-Clause"
release = epiopt.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "myst_parser",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store"]
templates_path = ["_templates"]

# numpydoc docstrings
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_ivar = True  # "Attributes" as fields: no second description of a dataclass field
napoleon_use_rtype = False

autosummary_generate = True
# Submodules are found by walking the package (a package's __all__ lists the names it
# re-exports, not its modules); the members documented on a module's page are its
# __all__ (autodoc's rule).
autosummary_ignore_module_all = True
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_typehints_description_target = "documented"  # types only of documented parameters
autodoc_typehints_format = "short"

myst_heading_anchors = 3


def _reexports() -> dict[str, dict[str, str]]:
    """For each module of epiopt, the names of its ``__all__`` that another module owns.

    A name is documented once, on its owner's page; the page of a module that imports it
    (a package's ``__init__``, a convenience import) links there instead.
    """
    import importlib
    import inspect
    import pkgutil

    modules = [epiopt] + [importlib.import_module(m.name) for m in
                          pkgutil.walk_packages(epiopt.__path__, "epiopt.")
                          if not m.name.endswith("__main__")]
    found: dict[str, dict[str, str]] = {}
    for module in modules:
        homes = {}
        for name in getattr(module, "__all__", ()):
            obj = getattr(module, name)
            owner = getattr(obj, "__module__", None) if (
                inspect.isclass(obj) or inspect.isfunction(obj)) else None
            if owner is None:  # data: the module whose __all__ has the same object
                owner = next((m.__name__ for m in modules if m is not module
                              and name in getattr(m, "__all__", ())
                              and getattr(m, name, None) is obj
                              and m.__name__.startswith(module.__name__ + ".")), None)
            if owner and owner != module.__name__:  # an alias links to the original
                homes[name] = f"{owner}.{getattr(obj, '__qualname__', name)}"
        found[module.__name__] = homes
    return found


REEXPORTS = _reexports()
autosummary_context = {"reexports": REEXPORTS}
#: ``epiopt.estimation.EpipoleEstimator`` -> ``epiopt.estimation.estimator.EpipoleEstimator``
ALIASES = {f"{module}.{name}": home for module, homes in REEXPORTS.items()
           for name, home in homes.items()}

html_theme = "alabaster"
html_title = f"epiopt {release}"
html_static_path: list[str] = []


def _tutorial_figures(app) -> None:
    """Run the tutorial's own code once, so that its pictures are the code's output."""
    out = DOCS / "_generated"
    out.mkdir(exist_ok=True)
    sys.path.insert(0, str(DOCS))
    import contextlib
    import io

    import tutorial_code

    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        tutorial_code.main(out)
    (out / "printed.txt").write_text(printed.getvalue())


def _resolve_alias(app, env, node, contnode):
    """A reference to a name where it is imported (``epiopt.PlanarPose``, or
    ``ServoResult`` inside :mod:`epiopt.simulation`) links to where it is documented."""
    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "")
    candidates = [target]
    if node.get("py:module"):
        candidates.append(f"{node['py:module']}.{target}")
    for name in candidates:
        for alias, home in ALIASES.items():
            if name == alias or name.startswith(alias + "."):
                return env.get_domain("py").resolve_xref(
                    env, node["refdoc"], app.builder, node["reftype"],
                    home + name[len(alias):], node, contnode)
    return None


def setup(app):
    app.connect("builder-inited", _tutorial_figures)
    app.connect("missing-reference", _resolve_alias)
