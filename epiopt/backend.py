"""Numeric or symbolic: one dispatch for the formulas written once for numpy and CasADi.

The geometry (:mod:`epiopt.geometry`) and the control laws (:mod:`epiopt.control`) are
written with operations that numpy floats and CasADi ``SX``/``MX`` expressions share; a
function asks :func:`array_lib` which namespace its inputs call for.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

__all__ = ["CASADI_TYPES", "array_lib", "is_symbolic"]

#: CasADi matrix types. ``DM`` holds numbers: it is accepted where a number is, but is not
#: symbolic (a formula on a ``DM`` runs through numpy after conversion by the caller).
CASADI_TYPES = (ca.SX, ca.MX, ca.DM)


def is_symbolic(*values: Any) -> bool:
    """Whether any input is a CasADi symbolic expression (``SX`` or ``MX``)."""
    return any(isinstance(v, (ca.SX, ca.MX)) for v in values)


def array_lib(*values: Any):
    """The namespace (``casadi`` or ``numpy``) that the inputs call for."""
    return ca if is_symbolic(*values) else np
