"""No cyclic garbage collection while numba compiles an ipmc kernel (level 0: numba only).

numba's compiler allocates hundreds of thousands of Python objects (IR, types, LLVM IR
text), and each allocation counts towards CPython's cyclic garbage collector. A cold
``ipmc walk --find-gait`` triggered about 700 young and six full collections; a full one walks
every tracked object in the process, including everything numpy, scipy and numba imported.
Together they took about a tenth of the compile time (``bench/startup.py``).
:func:`pause_gc_while_compiling` registers a listener for numba's ``"numba:compile"`` event
(numba's public event API). While numba compiles a kernel whose module is in ``ipmc``, the
listener switches the collector off. When that compilation ends, or fails, it switches the
collector back on, if it was on.

The garbage of one compilation is collected by the next collection after it. The peak
memory of a cold walk grows by about 23 MB (244 MB against 221 MB). Compilations of other
packages' functions are left alone, and so is a collector the user switched off. Kernels
loaded from numba's cache compile nothing and fire no event.

Examples
--------
>>> from ipmc._numba_gc import pause_gc_while_compiling
>>> pause_gc_while_compiling() is pause_gc_while_compiling()  # registered once
True
"""

from __future__ import annotations

import gc

from numba.core import event

__all__ = ["pause_gc_while_compiling"]

PACKAGE = "ipmc"


def _compiles_ipmc(ev: event.Event) -> bool:
    """Whether a ``"numba:compile"`` event is for a function defined in ``ipmc``."""
    dispatcher = (ev.data or {}).get("dispatcher")
    module = getattr(getattr(dispatcher, "py_func", None), "__module__", None) or ""
    return module == PACKAGE or module.startswith(PACKAGE + ".")


class _GcPause(event.Listener):
    """Switch the collector off from the start of the outermost compilation of an ipmc
    kernel to its end. Callees compile inside it (nested events); numba holds its compiler
    lock across a compilation, so events from several threads do not interleave."""

    def __init__(self) -> None:
        self._depth = 0
        self._was_enabled = False

    def on_start(self, ev: event.Event) -> None:
        if self._depth == 0:
            if not _compiles_ipmc(ev):
                return
            self._was_enabled = gc.isenabled()
            gc.disable()
        self._depth += 1

    def on_end(self, ev: event.Event) -> None:
        if self._depth == 0:  # the end of a compilation this listener did not count
            return
        self._depth -= 1
        if self._depth == 0 and self._was_enabled:
            gc.enable()


_LISTENER: _GcPause | None = None


def pause_gc_while_compiling() -> event.Listener:
    """Register (once per process) the listener described in the module docstring.

    Each module that defines numba kernels calls this at import.

    Returns
    -------
    numba.core.event.Listener
        The registered listener; the same object on every call.

    Examples
    --------
    >>> listener = pause_gc_while_compiling()
    >>> from numba import njit
    >>> njit(lambda x: x + 1)(1)  # not an ipmc function: the collector stays on throughout
    2
    """
    global _LISTENER
    if _LISTENER is None:
        _LISTENER = _GcPause()
        event.register("numba:compile", _LISTENER)
    return _LISTENER
