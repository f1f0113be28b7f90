"""ocp/horizon.py's horizon_function: codegen's compiled call built with NATIVE_FLAGS (-O3
-march=native), equal to the VM, and its fallback to codegen's own build when the flags do not
compile."""

import logging

import numpy as np

from mpfc_drake.arm.dynamics import ArmDynamics
from mpfc_drake.ocp.codegen import _compiler
from mpfc_drake.ocp.horizon import NATIVE_FLAGS, horizon_function
from mpfc_drake.robot import RobotModel


def _planar_horizon(**kwargs):
    robot = RobotModel(tool_length=0.05, with_gravity=False)
    return horizon_function(ArmDynamics(robot.model, robot.tool_frame), 4, 0.003, **kwargs)


def _inputs():
    rng = np.random.default_rng(7)
    return (np.vstack([rng.uniform(-1.0, 1.0, (2, 4)), rng.uniform(-1.0, 1.0, (2, 4))]),
            rng.uniform(-5.0, 5.0, (2, 4)))


def test_native_build_equals_the_virtual_machine():
    native = _planar_horizon()
    vm = _planar_horizon(compile=False)
    assert vm.flags == () and not vm.compiled
    if _compiler() is None:
        assert not native.compiled
        return
    assert native.compiled and native.flags == NATIVE_FLAGS
    X, U = _inputs()
    for c, v in zip(native(X, U), vm(X, U), strict=True):
        np.testing.assert_allclose(c, v, rtol=1e-12, atol=1e-12)


def test_flags_that_do_not_compile_fall_back_to_codegens_build(caplog):
    if _compiler() is None:
        return
    with caplog.at_level(logging.WARNING, logger="mpfc_drake.ocp.codegen"):
        kernel = _planar_horizon(flags=("-fno-such-flag-mpfc",))
    assert "failed" in caplog.text
    assert kernel.compiled and kernel.flags == ("-O2",)
    X, U = _inputs()
    for c, v in zip(kernel(X, U), _planar_horizon(compile=False)(X, U), strict=True):
        np.testing.assert_allclose(c, v, rtol=1e-12, atol=1e-12)


def test_the_inlined_interval_equals_the_virtual_machine():
    inlined = _planar_horizon(expand=True)
    X, U = _inputs()
    for c, v in zip(inlined(X, U), _planar_horizon(compile=False)(X, U), strict=True):
        np.testing.assert_allclose(c, v, rtol=1e-12, atol=1e-12)
