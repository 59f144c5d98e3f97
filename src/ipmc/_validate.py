"""Argument checks shared by every module.

Each check raises :class:`~ipmc.errors.ParameterError` (scalars) or
:class:`~ipmc.errors.DataError` (arrays) with a message that names the argument, its value,
the allowed range and the unit, so that bad input never surfaces as a NumPy traceback.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from ipmc.errors import DataError, ParameterError

ELECTROLYSIS_LIMIT_V = 3.0
"""Largest admissible |voltage| [V] before the ionic polymer electrolyses (chapter §8.2.2.2)."""


def _unit(unit: str) -> str:
    return f" {unit}" if unit else ""


def check_finite(name: str, value: float, unit: str = "") -> float:
    """Return ``value`` as a float, refusing NaN, infinities and non-numbers (text included:
    ``"0.5"`` is a string, not a number, and is refused rather than converted)."""
    if isinstance(value, str | bytes):
        raise ParameterError(f"{name} must be a number{_unit(unit)}, got the text {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number{_unit(unit)}, got {value!r}") from None
    if not math.isfinite(v):
        raise ParameterError(f"{name} must be finite, got {value!r}{_unit(unit)}")
    return v


def check_positive(name: str, value: float, unit: str = "", *, allow_zero: bool = False) -> float:
    """Return ``value`` if it is > 0 (or ≥ 0 with ``allow_zero``)."""
    v = check_finite(name, value, unit)
    if v < 0 or (v == 0 and not allow_zero):
        bound = "≥ 0" if allow_zero else "> 0"
        raise ParameterError(f"{name} must be {bound}{_unit(unit)}, got {v:g}{_unit(unit)}")
    return v


def check_range(
    name: str,
    value: float,
    low: float,
    high: float,
    unit: str = "",
    *,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """Return ``value`` if it lies in the interval [low, high] (ends open on request)."""
    v = check_finite(name, value, unit)
    bad_low = v <= low if low_open else v < low
    bad_high = v >= high if high_open else v > high
    if bad_low or bad_high:
        lb = "(" if low_open else "["
        hb = ")" if high_open else "]"
        raise ParameterError(
            f"{name} = {v:g}{_unit(unit)} is outside the allowed range {lb}{low:g}, {high:g}{hb}"
            f"{_unit(unit)}"
        )
    return v


def check_int(name: str, value: int, low: int = 1, high: int | None = None) -> int:
    """Return ``value`` if it is an integer in [low, high]."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ParameterError(f"{name} must be an integer, got {value!r}")
    v = int(value)
    if v < low or (high is not None and v > high):
        hi = "∞" if high is None else str(high)
        raise ParameterError(f"{name} = {v} is outside the allowed range [{low}, {hi}]")
    return v


def as_1d(name: str, x: object, *, min_len: int = 1) -> np.ndarray:
    """Return ``x`` as a finite 1-D float array, or raise DataError saying what is wrong."""
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise DataError(f"{name} must be numeric, got {type(x).__name__}") from None
    if a.ndim != 1:
        raise DataError(f"{name} must be one-dimensional, got shape {a.shape}")
    if a.size < min_len:
        raise DataError(f"{name} needs at least {min_len} samples, got {a.size}")
    bad = ~np.isfinite(a)
    if bad.any():
        i = int(np.argmax(bad))
        raise DataError(f"{name} must be finite; sample {i} is {a[i]!r}")
    return a


def as_time(name: str, t: object, *, min_len: int = 2) -> np.ndarray:
    """Return a strictly increasing, finite 1-D time vector [s]."""
    a = as_1d(name, t, min_len=min_len)
    d = np.diff(a)
    if (d <= 0).any():
        i = int(np.argmax(d <= 0))
        raise DataError(
            f"{name} must be strictly increasing; sample {i + 1} ({a[i + 1]:g} s) does not "
            f"follow sample {i} ({a[i]:g} s)"
        )
    return a


def broadcast_signal(name: str, x: object, n: int) -> np.ndarray:
    """Return a scalar or length-``n`` signal as a finite array of length ``n``."""
    if np.ndim(x) == 0:
        return np.full(n, check_finite(name, x))  # type: ignore[arg-type]
    a = as_1d(name, x)
    if a.size != n:
        raise DataError(f"{name} has {a.size} samples but time has {n}; they must be equal")
    return a


def check_voltage(
    name: str, v: np.ndarray, *, clip: bool = False, limit: float = ELECTROLYSIS_LIMIT_V
) -> np.ndarray:
    """Refuse |v| > ``limit`` [V] (the electrolysis limit), or clip to it when ``clip`` is set."""
    if clip:
        return np.clip(v, -limit, limit)
    peak = float(np.max(np.abs(v))) if np.size(v) else 0.0
    if peak > limit + 1e-12:
        raise ParameterError(
            f"{name} reaches {peak:g} V, beyond the electrolysis limit of ±{limit:g} V "
            f"(chapter §8.2.2.2); lower it or pass clip=True to clip it"
        )
    return v


def check_fractions(name: str, fractions: dict[str, float], *, atol: float = 1e-9) -> None:
    """Mole fractions must be finite, ≥ 0, and sum to 1 within ``atol``."""
    if not fractions:
        raise ParameterError(f"{name} must name at least one counterion")
    for ion, x in fractions.items():
        check_range(f"{name}[{ion!r}]", x, 0.0, 1.0)
    total = math.fsum(fractions.values())
    if abs(total - 1.0) > atol:
        raise ParameterError(f"{name} must sum to 1 (within {atol:g}), got {total:.12g}")


def names(items: Sequence[str]) -> str:
    """Format a list of allowed names for an error message."""
    return ", ".join(repr(s) for s in items)


def record_stride(
    n_samples: int,
    record_every: int | None,
    max_samples: int,
    *,
    what: str,
    rows: Callable[[int], int] | None = None,
) -> int:
    """Stride ``k`` of a recorded series that keeps every ``k``-th of ``n_samples`` samples.

    The vocabulary of :func:`ipmc.walker.simulate_walk`: ``record_every`` None keeps every
    sample while at most ``max_samples`` rows are stored, else every 2nd, 4th, … (the
    smallest power of two that fits: uniform decimation over the whole run); a fixed
    ``record_every`` whose rows would exceed ``max_samples`` is refused up front.

    Parameters
    ----------
    n_samples : int
        Full-rate samples of the run (indices 0 … n − 1).
    record_every : int or None
        Requested stride (≥ 1), or None for the automatic one.
    max_samples : int
        Largest number of stored rows (≥ 2).
    what : str
        The run, for the error message (e.g. ``"duration = 5 s at dt = 0.001 s"``).
    rows : callable, optional
        Stored rows at stride ``k``; default ``(n − 1) // k + 1`` (samples 0, k, 2k, …).

    Returns
    -------
    int
        The stride ``k`` ≥ 1.

    Raises
    ------
    ParameterError
        A bad ``record_every``/``max_samples``, or a storage above ``max_samples`` rows
        (the message names the numbers and the smallest ``record_every`` that fits).

    Examples
    --------
    >>> record_stride(10, None, 4, what="a run"), record_stride(10, 3, 4, what="a run")
    (4, 3)
    """
    max_samples = check_int("max_samples", max_samples, 2)
    n = check_int("n_samples", n_samples, 1)
    count = rows if rows is not None else (lambda k: (n - 1) // k + 1)
    if count(max(n, 1)) > max_samples:
        raise ParameterError(
            f"{what} stores at least {count(n):,} samples at any record_every (its fixed "
            f"samples) > max_samples = {max_samples:,}; raise max_samples"
        )
    if record_every is not None:
        k = check_int("record_every", record_every, 1)
        need = count(k)
        if need > max_samples:
            lo, hi = k, max(n, k)  # count is non-increasing in k: bisect the smallest k
            while lo < hi:
                mid = (lo + hi) // 2
                lo, hi = (mid + 1, hi) if count(mid) > max_samples else (lo, mid)
            raise ParameterError(
                f"recording every {k} step(s) of {n:,} steps ({what}) needs {need:,} samples "
                f"> max_samples = {max_samples:,}; use record_every ≥ {lo}, a larger "
                "max_samples, or record_every=None (automatic decimation)"
            )
        return k
    k = 1
    while count(k) > max_samples:
        k *= 2
    return k


def check_steps(n_steps: int, max_steps: int, *, what: str, hint: str) -> int:
    """Refuse a run of more than ``max_steps`` full-rate steps up front (its compute time).

    Decimation bounds a long run's memory, not its time: ``max_steps`` bounds that. The
    message names the run (``what``), the steps, the limit and a ``hint``.

    Examples
    --------
    >>> check_steps(100, 1000, what="a run", hint="shorten it")
    1000
    """
    max_steps = check_int("max_steps", max_steps, 1)
    if n_steps > max_steps:
        raise ParameterError(
            f"{what} needs {n_steps:.3g} steps; allowed at most max_steps = {max_steps:,} "
            f"({hint}, or raise max_steps)"
        )
    return max_steps


def deprecated_init_argument(
    cls: type, name: str, to_fields: Callable[[object], dict], message: str
) -> None:
    """Let ``cls(name=value, ...)`` keep working for one release of a frozen dataclass.

    The old keyword warns (``DeprecationWarning`` with ``message``), is converted by
    ``to_fields(value)`` into the new fields (which an explicit field argument overrides), and
    the value itself is kept on the instance as ``_<name>`` (a slot or field the class
    defines). ``cls.__init__``'s signature and docstring stay those of the dataclass.

    Examples
    --------
    >>> from dataclasses import dataclass, field
    >>> @dataclass(frozen=True)
    ... class R:
    ...     total: float
    ...     _parts: object = field(default=None, repr=False)
    >>> deprecated_init_argument(R, "parts", lambda p: {"total": float(sum(p))}, "use total")
    >>> import warnings
    >>> with warnings.catch_warnings(record=True) as w:
    ...     warnings.simplefilter("always")
    ...     r = R(parts=[1, 2])
    >>> r.total, r._parts, w[0].category.__name__
    (3.0, [1, 2], 'DeprecationWarning')
    """
    import inspect
    import warnings

    init = cls.__init__

    def __init__(self, *args: object, **fields: object) -> None:
        old = fields.pop(name, None)
        if old is not None:
            warnings.warn(message, DeprecationWarning, stacklevel=2)
            for key, value in to_fields(old).items():
                fields.setdefault(key, value)
        init(self, *args, **fields)
        if old is not None:
            object.__setattr__(self, f"_{name}", old)

    __init__.__doc__ = init.__doc__
    __init__.__signature__ = inspect.signature(init)  # the fields, as documented
    cls.__init__ = __init__
