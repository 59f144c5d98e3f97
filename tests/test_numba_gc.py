"""ipmc._numba_gc: no cyclic garbage collection while numba compiles an ipmc kernel.

The collector's state is observed from inside a compilation: an ``@overload`` typing
function runs during numba's type inference and records ``gc.isenabled()``.
"""

from __future__ import annotations

import gc

import numba
import pytest
from numba.extending import overload

from ipmc._numba_gc import pause_gc_while_compiling

pytestmark = pytest.mark.skipif(numba.config.DISABLE_JIT, reason="needs numba compilation")


def _probe_kernel(module: str, *, fail: bool = False):
    """A fresh jitted function defined in ``module`` that records whether the collector is
    on while it compiles (and, with ``fail``, then fails to type)."""
    seen: list[bool] = []

    def probe():
        pass

    @overload(probe)
    def _typing():
        seen.append(gc.isenabled())
        if fail:
            return None  # no implementation: a typing error
        return lambda: 1

    ns = {"__name__": module, "probe": probe}
    exec("def kernel():\n    return probe()\n", ns)
    return numba.njit(cache=False)(ns["kernel"]), seen


@pytest.fixture
def collector_on():
    pause_gc_while_compiling()
    was = gc.isenabled()
    gc.enable()
    yield
    if not was:
        gc.disable()


def test_the_collector_is_off_while_an_ipmc_kernel_compiles(collector_on):
    kernel, seen = _probe_kernel("ipmc.walker._probe")
    assert kernel() == 1
    assert seen == [False]
    assert gc.isenabled()  # back on when the compilation ended


def test_other_packages_compilations_are_left_alone(collector_on):
    kernel, seen = _probe_kernel("ipmcx.user_code")  # a prefix, not the package
    assert kernel() == 1
    assert seen == [True]


def test_an_ipmc_kernel_compiled_inside_another_packages_function(collector_on):
    inner, seen = _probe_kernel("ipmc._probe")
    ns = {"__name__": "user_code", "inner": inner}
    exec("def outer():\n    return inner() + 1\n", ns)
    outer = numba.njit(cache=False)(ns["outer"])
    assert outer() == 2
    assert seen == [False]  # off for the ipmc part of the nested compilation
    assert gc.isenabled()


def test_the_collector_is_back_on_when_the_compilation_fails(collector_on):
    kernel, seen = _probe_kernel("ipmc._probe", fail=True)
    with pytest.raises(numba.core.errors.TypingError):
        kernel()
    assert seen and seen[0] is False
    assert gc.isenabled()


def test_a_collector_the_user_switched_off_stays_off(collector_on):
    gc.disable()
    kernel, seen = _probe_kernel("ipmc._probe")
    assert kernel() == 1
    assert seen == [False]
    assert not gc.isenabled()
    gc.enable()


def test_the_listener_is_registered_once():
    # a second listener would find the collector already off, and leave it off at the end
    import ipmc.swimmer.dynamics  # noqa: F401  (each kernel module registers it at import)
    import ipmc.walker.dynamics  # noqa: F401

    assert pause_gc_while_compiling() is pause_gc_while_compiling()
