"""One compiled classical Runge–Kutta (RK4) step, shared by the fixed-step kernels.

The walker and the swimmer integrate their equations of motion with the classical
fourth-order Runge–Kutta method (Hairer, Nørsett & Wanner, *Solving Ordinary Differential
Equations I*, §II.1, Table 1.2, "the" Runge–Kutta method):

    k1 = f(y_n, u_1)
    k2 = f(y_n + h/2 · k1, u_m)
    k3 = f(y_n + h/2 · k2, u_m)
    k4 = f(y_n + h · k3, u_4)
    y_{n+1} = y_n + h/6 · (k1 + 2 k2 + 2 k3 + k4)

The input ``u`` (a voltage, or one voltage per joint) is sampled just after ``t_n`` (``u_1``),
at the midpoint (``u_m``) and just before ``t_{n+1}`` (``u_4``), so that a piecewise-constant
drive switching on the grid is integrated exactly; a constant input passes the same value
three times.

The right-hand side is any numba-compiled function ``rhs(y, u, pack, dy)`` that writes
``dy = f(y, u)`` in place; ``pack`` is the kernel's parameter pack (a tuple or a
``typing.NamedTuple`` of arrays and workspace). :func:`make_rk4_step` compiles one stepper
per right-hand side (``step(y, k1, h, u_mid, u_end, pack, work, out)``). The caller passes
``k1`` (usually known already: the derivative at the output point, or at the start of the
step), so a kernel that records ``f(y_n)`` pays four evaluations per step, not five.

The stepper is a closure over ``rhs`` rather than a function taking ``rhs`` as an argument:
numba cannot cache a compiled caller that passes a function as a value (it counts it as a
dynamic global and recompiles in every process), whereas a closure is cached on disk keyed by
the closure's contents (``cache=True``), once per right-hand side.

``NUMBA_DISABLE_JIT=1`` (numba's own switch) runs the identical code in plain Python, for
coverage and debugging.

Examples
--------
>>> import numpy as np
>>> from numba import njit
>>> @njit
... def decay(y, u, pack, dy):
...     dy[0] = -pack[0] * y[0] + u
>>> step = make_rk4_step(decay)
>>> y, k1 = np.array([1.0]), np.empty(1)
>>> decay(y, 0.0, (1.0,), k1)
>>> out, work = np.empty(1), np.empty((4, 1))
>>> step(y, k1, 0.1, 0.0, 0.0, (1.0,), work, out)
>>> round(float(out[0]), 9)  # 1 - h + h²/2 - h³/6 + h⁴/24 (exp(-0.1) = 0.904837418)
0.9048375
"""

from __future__ import annotations

from collections.abc import Callable

from numba import njit

from ipmc._numba_gc import pause_gc_while_compiling

__all__ = ["make_rk4_step"]

pause_gc_while_compiling()  # see ipmc._numba_gc: a tenth of a cold compile was GC


def make_rk4_step(rhs: Callable, *, jit: bool = True) -> Callable:
    """Compile one classical RK4 step for the right-hand side ``rhs``.

    Parameters
    ----------
    rhs : numba-compiled function
        ``rhs(y, u, pack, dy)`` writes the time derivative of ``y`` at input ``u`` into ``dy``.
    jit : bool
        Compile the step (default); False returns the plain Python function (for a kernel
        whose ``rhs`` is plain Python). ``NUMBA_DISABLE_JIT=1`` disables compilation anyway.

    Returns
    -------
    step : numba-compiled function
        ``step(y, k1, h, u_mid, u_end, pack, work, out)``: one step of ``h`` [s] from ``y``
        (not modified) with ``k1 = f(y, u_1)`` given, the input ``u_mid`` at the midpoint
        (stages 2 and 3) and ``u_end`` just before the end (stage 4); ``work`` is (4, n)
        scratch (k2, k3, k4, stage state); ``y_{n+1}`` goes into ``out`` (must not alias
        ``y``). Callable from compiled code and from Python.

    Examples
    --------
    >>> import numpy as np
    >>> from numba import njit
    >>> @njit
    ... def const(y, u, pack, dy):
    ...     dy[0] = u
    >>> out = np.empty(1)
    >>> step = make_rk4_step(const)
    >>> step(np.zeros(1), np.array([2.0]), 0.5, 2.0, 2.0, (), np.empty((4, 1)), out)
    >>> float(out[0])
    1.0
    """

    def rk4_step(y, k1, h, u_mid, u_end, pack, work, out):
        n = y.size
        k2 = work[0]
        k3 = work[1]
        k4 = work[2]
        tmp = work[3]
        half = 0.5 * h
        for i in range(n):
            tmp[i] = y[i] + half * k1[i]
        rhs(tmp, u_mid, pack, k2)
        for i in range(n):
            tmp[i] = y[i] + half * k2[i]
        rhs(tmp, u_mid, pack, k3)
        for i in range(n):
            tmp[i] = y[i] + h * k3[i]
        rhs(tmp, u_end, pack, k4)
        sixth = h / 6.0
        for i in range(n):
            out[i] = y[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])

    return njit(cache=True, no_cfunc_wrapper=True)(rk4_step) if jit else rk4_step
