"""epiopt.backend: the numeric/symbolic dispatch shared by the geometry and the laws."""

import casadi as ca
import numpy as np

from epiopt import control, geometry
from epiopt.backend import array_lib, is_symbolic


def test_dispatch_by_input_type():
    x = ca.SX.sym("x")
    m = ca.MX.sym("m")
    assert is_symbolic(1.0, x) and is_symbolic(m) and not is_symbolic(1.0, np.ones(2))
    # DM holds numbers: not symbolic
    assert not is_symbolic(ca.DM(1.0))
    assert array_lib(x) is ca and array_lib(2.0) is np


def test_geometry_and_control_share_the_dispatch():
    # one implementation: the same formula gives the same number through both paths
    x = ca.SX.sym("x")
    f = ca.Function("f", [x], [control.translation_velocity(x, 0.3)[0]])
    assert float(f(0.7)) == float(control.translation_velocity(0.7, 0.3)[0])
    g = ca.Function("g", [x], [geometry.wrap_angle(x)])
    assert abs(float(g(4.0)) - geometry.wrap_angle(4.0)) < 1e-15
