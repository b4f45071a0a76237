"""Shared pytest configuration.

A non-interactive matplotlib backend for every test, and a Hypothesis profile: under CI
(``CI`` set in the environment, as ``.ci/run`` has it) the examples are derandomised, so
a CI run is reproducible; locally they are random, which finds new cases.
"""

import os

from hypothesis import settings

os.environ.setdefault("MPLBACKEND", "Agg")

settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")
