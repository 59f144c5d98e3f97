"""Parameter grids: cartesian axes, zipped axes and fixed values (design.md §10).

A :class:`Grid` is the list of points a sweep visits. Each point is a ``dict`` mapping
parameter names to scalars (``int``, ``float``, ``str`` or ``bool``); the point function is
called as ``fn(**point)``. Points are ordered deterministically: the cartesian product of the
axes in the order they were given (the first axis varies slowest), each zipped group acting
as one axis whose values are tuples, and the fixed values added to every point.

Every point has a stable hash (:func:`point_hash`) computed from its canonical JSON text;
the result store uses it to recognise finished points when a sweep is resumed.

Examples
--------
>>> g = Grid({"ion": ["Na", "Cs"], "frequency_hz": [1.0, 2.0]}, fixed={"amplitude_v": 2.5})
>>> len(g)
4
>>> g.points()[1]
{'ion': 'Na', 'frequency_hz': 2.0, 'amplitude_v': 2.5}
>>> z = Grid({"n": [1, 2]}, zipped=[{"a": [0.1, 0.2, 0.3], "b": [1, 2, 3]}])
>>> len(z), z.names
(6, ('n', 'a', 'b'))
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ipmc.errors import ParameterError

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "MAX_AXIS_VALUES",
    "Grid",
    "RangeValues",
    "axis_values",
    "canonical_json",
    "point_hash",
    "read_toml",
]

Scalar = int | float | str | bool


def _scalar(where: str, value: object) -> Scalar:
    """Return ``value`` as a plain Python scalar, or raise ParameterError saying why not."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, bool | int | str):
        return value
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ParameterError(f"{where} must be finite, got {value!r}")
        return value
    raise ParameterError(
        f"{where} must be a scalar (int, float, str or bool), got {type(value).__name__} {value!r}"
    )


def _check_name(name: object) -> str:
    if not isinstance(name, str) or not name.isidentifier():
        raise ParameterError(
            f"parameter name {name!r} is not a valid Python identifier (the point function is "
            "called with keyword arguments)"
        )
    return name


def _values(name: str, values: object, unique: bool = True) -> tuple[Scalar, ...]:
    if isinstance(values, str | bytes) or not isinstance(values, Sequence | np.ndarray):
        raise ParameterError(
            f"axis {name!r} must be a list of values, got {type(values).__name__} {values!r}"
        )
    out = tuple(_scalar(f"axis {name!r} value {i}", v) for i, v in enumerate(values))
    if not out:
        raise ParameterError(f"axis {name!r} is empty; give at least one value")
    seen: set = set()
    for v in out if unique else ():
        key = (type(v) is str, v)
        if key in seen:
            raise ParameterError(f"axis {name!r} repeats the value {v!r} (duplicate points)")
        seen.add(key)
    return out


MAX_AXIS_VALUES = 10_000_000
"""Most values :func:`axis_values` materialises (a :class:`Grid` keeps a range axis lazy)."""


class RangeValues(Sequence):
    """The values of a ``{start, stop, num[, log]}`` axis, computed on demand (never all held).

    Element ``k`` is bit for bit ``numpy.linspace(start, stop, num)[k]`` (or
    ``numpy.geomspace`` with ``log``): the same operations (``k * step + start``, the last
    value set to ``stop``; ``10 ** that`` in log10 space with both ends set exactly), done on
    blocks of :attr:`BLOCK` values, so an axis of 10⁹ values costs a few bytes.

    Examples
    --------
    >>> r = RangeValues(0.0, 1.0, 5)
    >>> len(r), r[1], list(r)[-1], r.spec()
    (5, 0.25, 1.0, {'start': 0.0, 'stop': 1.0, 'num': 5})
    >>> RangeValues(1.0, 100.0, 3, log=True)[1]
    10.0
    """

    BLOCK = 4096
    __slots__ = ("_hi", "_lo", "log", "num", "start", "stop")

    def __init__(self, start: float, stop: float, num: int, log: bool = False) -> None:
        self.start, self.stop, self.num, self.log = float(start), float(stop), int(num), log
        self._lo, self._hi = (
            (float(np.log10(self.start)), float(np.log10(self.stop)))  # as numpy.geomspace
            if log
            else (self.start, self.stop)
        )

    def spec(self) -> dict[str, object]:
        """The range table this sequence came from (round-trips through :func:`axis_values`)."""
        out: dict[str, object] = {"start": self.start, "stop": self.stop, "num": self.num}
        if self.log:
            out["log"] = True
        return out

    def block(self, a: int, b: int) -> np.ndarray:
        """Values ``a`` to ``b - 1`` as a float64 array (``0 ≤ a ≤ b ≤ num``)."""
        num = self.num
        y = np.arange(a, b, dtype=float)
        if num > 1:
            div = num - 1
            delta = self._hi - self._lo
            step = delta / div
            if step == 0:  # denormal spacing, as numpy.linspace handles it
                y /= div
                y *= delta
            else:
                y *= step
        else:
            y *= self._hi - self._lo
        y += self._lo
        if num > 1 and b == num and b > a:
            y[-1] = self._hi
        if self.log:
            y = np.power(10.0, y)
            if a == 0 and b > 0:
                y[0] = self.start
            if num > 1 and b == num and b > a:
                y[-1] = self.stop
        return y

    def __len__(self) -> int:
        return self.num

    def __getitem__(self, k):  # type: ignore[override]
        if isinstance(k, slice):
            a, b, st = k.indices(self.num)
            if st == 1:
                return tuple(self.block(a, max(a, b)).tolist())
            return tuple(self[i] for i in range(a, b, st))
        k = int(k)
        if k < 0:
            k += self.num
        if not 0 <= k < self.num:
            raise IndexError(k)
        return float(self.block(k, k + 1)[0])

    def __iter__(self) -> Iterator[float]:
        for a in range(0, self.num, self.BLOCK):
            yield from self.block(a, min(self.num, a + self.BLOCK)).tolist()

    def __eq__(self, other: object) -> bool:
        if isinstance(other, RangeValues):
            return self.spec() == other.spec()
        return NotImplemented

    def __hash__(self) -> int:
        return hash(tuple(self.spec().items()))

    def __repr__(self) -> str:
        return f"RangeValues({self.start!r}, {self.stop!r}, {self.num!r}, log={self.log!r})"


def _range(name: str, spec: Mapping, unique: bool) -> RangeValues:
    allowed = {"start", "stop", "num", "log"}
    extra = set(spec) - allowed
    missing = {"start", "stop", "num"} - set(spec)
    if extra or missing:
        raise ParameterError(
            f"axis {name!r}: a range table needs keys start, stop, num (and optionally log); "
            f"got {sorted(spec)}"
        )
    start = _scalar(f"axis {name!r} start", spec["start"])
    stop = _scalar(f"axis {name!r} stop", spec["stop"])
    num = spec["num"]
    if isinstance(num, np.integer):
        num = int(num)
    if isinstance(num, bool) or not isinstance(num, int) or num < 1:
        raise ParameterError(f"axis {name!r}: num must be an integer ≥ 1, got {num!r}")
    if isinstance(start, str | bool) or isinstance(stop, str | bool):
        raise ParameterError(f"axis {name!r}: start and stop must be numbers")
    log = spec.get("log", False)
    if not isinstance(log, bool):
        raise ParameterError(f"axis {name!r}: log must be true or false, got {log!r}")
    if log and (start <= 0 or stop <= 0):
        raise ParameterError(
            f"axis {name!r}: a log range needs start > 0 and stop > 0, got {start!r}, {stop!r}"
        )
    r = RangeValues(start, stop, num, log)
    if unique and num > 1:
        if num <= 100_000:
            vals = r.block(0, num)
            if np.unique(vals).size != num:
                raise ParameterError(
                    f"axis {name!r}: the range start={start!r}, stop={stop!r}, num={num} "
                    "repeats values (duplicate points)"
                )
        else:
            span = abs(r._hi - r._lo)
            scale = max(abs(r._lo), abs(r._hi), np.finfo(float).tiny)
            if span / (num - 1) <= 8 * np.finfo(float).eps * scale:
                raise ParameterError(
                    f"axis {name!r}: {num} values between {start!r} and {stop!r} are closer "
                    "than float64 resolution (duplicate points)"
                )
    return r


LAZY_AXIS_VALUES = 100_000
"""A range axis longer than this stays a lazy :class:`RangeValues` inside a :class:`Grid`;
a shorter one is a tuple of its values (the same floats: ``numpy.linspace`` / ``geomspace``)."""


def _axis(name: str, spec: object, unique: bool = True) -> Sequence:
    """A range table as a tuple (or, above :data:`LAZY_AXIS_VALUES`, a lazy
    :class:`RangeValues`), a list as a checked tuple."""
    if isinstance(spec, Mapping):
        r = _range(name, spec, unique)
        return r if len(r) > LAZY_AXIS_VALUES else tuple(r.block(0, len(r)).tolist())
    return _values(name, spec, unique)


def axis_values(name: str, spec: object, *, unique: bool = True) -> tuple[Scalar, ...]:
    """Values of one axis from a list or a ``{start, stop, num[, log]}`` table.

    ``{start, stop, num}`` gives ``num`` evenly spaced floats from ``start`` to ``stop``
    inclusive (``numpy.linspace``); with ``log = true`` they are evenly spaced in logarithm
    (``numpy.geomspace``, both ends > 0). With ``unique`` (the default), a repeated value is
    refused (it would make duplicate points). At most :data:`MAX_AXIS_VALUES` values are
    materialised here (a :class:`Grid` keeps a range lazy, whatever its length).

    Parameters
    ----------
    name : str
        Axis name, used in error messages.
    spec : list of scalar or mapping
        Either the values themselves (a non-empty list of int, float, str or bool) or a range
        table with keys ``start``, ``stop`` (numbers), ``num`` (integer ≥ 1) and optionally
        ``log`` (bool, default false).
    unique : bool, default True
        Refuse a repeated value; False allows repeats.

    Returns
    -------
    tuple of scalar
        The axis values, in order.

    Raises
    ------
    ParameterError
        An empty list, a non-scalar value, a repeated value (with ``unique``), a malformed range
        table, or a range above :data:`MAX_AXIS_VALUES` values.

    Examples
    --------
    >>> axis_values("f", {"start": 1.0, "stop": 2.0, "num": 3})
    (1.0, 1.5, 2.0)
    >>> axis_values("f", [3, 1])
    (3, 1)
    """
    values = _axis(name, spec, unique)
    if isinstance(values, RangeValues):
        if len(values) > MAX_AXIS_VALUES:
            raise ParameterError(
                f"axis {name!r}: num = {len(values)} values is above {MAX_AXIS_VALUES} to "
                "hold in memory; use it inside a Grid, which generates them lazily"
            )
        return tuple(values.block(0, len(values)).tolist())
    return values


_CANONICAL = json.JSONEncoder(sort_keys=True, separators=(",", ":"), allow_nan=False)


def _describe(values: Sequence) -> object:
    """A range axis as its table, a list axis as a list (for :meth:`Grid.to_dict`)."""
    return values.spec() if isinstance(values, RangeValues) else list(values)


def canonical_json(point: Mapping[str, Scalar]) -> str:
    """The point as compact JSON with sorted keys (the text its hash is computed from).

    Examples
    --------
    >>> canonical_json({"b": 1.5, "a": "Na"})
    '{"a":"Na","b":1.5}'
    """
    return _CANONICAL.encode(dict(point))


def point_hash(point: Mapping[str, Scalar]) -> str:
    """A stable 32-hex-digit hash of a point (SHA-256 of :func:`canonical_json`).

    Parameters
    ----------
    point : mapping of str to scalar
        One sweep point, parameter name → value (int, float, str or bool; finite numbers). Key
        order does not matter; the value type does (``1`` and ``1.0`` hash differently).

    Returns
    -------
    str
        The first 32 hexadecimal digits of the SHA-256 digest.

    Examples
    --------
    >>> point_hash({"a": 1, "b": "x"}) == point_hash({"b": "x", "a": 1})
    True
    >>> point_hash({"a": 1}) == point_hash({"a": 1.0})
    False
    """
    return hashlib.sha256(canonical_json(point).encode("utf-8")).hexdigest()[:32]


@dataclass(frozen=True, slots=True)
class Grid:
    """The points of a sweep: cartesian ``axes``, ``zipped`` groups and ``fixed`` values.

    Parameters
    ----------
    axes : mapping of str to list, optional
        Cartesian axes, in order (the first varies slowest). A scalar value (not a list) is
        taken as a fixed value, so a plain "dict of lists" with a few constants works.
    zipped : sequence of mappings of str to list, optional
        Groups of axes that advance together (all lists in a group have the same length);
        each group is one more cartesian factor, after ``axes``.
    fixed : mapping of str to scalar, optional
        Values shared by every point.

    Raises
    ------
    ParameterError
        An empty axis, a repeated value (duplicate points), zipped lists of different
        lengths, a name used twice, a non-identifier name or a non-scalar value.

    Examples
    --------
    >>> g = Grid({"x": [1, 2, 3]}, fixed={"y": 0.5})
    >>> [p["x"] for p in g], g.shape
    ([1, 2, 3], (3,))
    >>> Grid({"x": []})
    Traceback (most recent call last):
    ...
    ipmc.errors.ParameterError: axis 'x' is empty; give at least one value
    """

    axes: Mapping[str, Sequence] = field(default_factory=dict)
    zipped: Sequence[Mapping[str, Sequence]] = ()
    fixed: Mapping[str, Scalar] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.axes, Mapping):
            raise ParameterError(f"axes must be a mapping of name → values, got {self.axes!r}")
        axes: dict[str, tuple] = {}
        fixed: dict[str, Scalar] = {}
        for name, spec in self.axes.items():
            _check_name(name)
            if isinstance(spec, Mapping) or (
                isinstance(spec, Sequence | np.ndarray) and not isinstance(spec, str | bytes)
            ):
                axes[name] = _axis(name, spec)
            else:
                fixed[name] = _scalar(f"fixed value {name!r}", spec)
        groups: list[dict[str, tuple]] = []
        if isinstance(self.zipped, Mapping):
            raise ParameterError("zipped must be a list of groups (each a mapping name → values)")
        for k, group in enumerate(self.zipped):
            if not isinstance(group, Mapping) or not group:
                raise ParameterError(f"zipped group {k} must be a non-empty mapping name → values")
            # a zipped list may repeat values; only whole rows must be distinct
            g = {_check_name(n): _axis(n, v, unique=False) for n, v in group.items()}
            lengths = {n: len(v) for n, v in g.items()}
            if len(set(lengths.values())) != 1:
                raise ParameterError(
                    f"zipped group {k}: all lists must have the same length, got {lengths}"
                )
            # a strictly monotone range in the group makes every row distinct already
            monotone = any(
                isinstance(v, RangeValues) and (len(v) == 1 or v.start != v.stop)
                for v in g.values()
            )
            if not monotone:
                n_rows = next(iter(lengths.values()))
                if len(set(zip(*g.values(), strict=True))) != n_rows:
                    raise ParameterError(f"zipped group {k} repeats a row (duplicate points)")
            groups.append(g)
        if not isinstance(self.fixed, Mapping):
            raise ParameterError(f"fixed must be a mapping of name → value, got {self.fixed!r}")
        for name, v in self.fixed.items():
            _check_name(name)
            if name in fixed:
                raise ParameterError(f"parameter {name!r} is given twice")
            fixed[name] = _scalar(f"fixed value {name!r}", v)
        seen: set[str] = set()
        for name in [*axes, *(n for g in groups for n in g), *fixed]:
            if name in seen:
                raise ParameterError(
                    f"parameter {name!r} is given twice (as an axis, zipped or fixed)"
                )
            seen.add(name)
        object.__setattr__(self, "axes", axes)
        object.__setattr__(self, "zipped", tuple(groups))
        object.__setattr__(self, "fixed", fixed)

    # -- construction ---------------------------------------------------------------------
    @classmethod
    def from_dict(cls, spec: Mapping[str, object]) -> Grid:
        """A grid from a dict: lists are axes, scalars fixed, ``"zip"`` a list of groups.

        Examples
        --------
        >>> len(Grid.from_dict({"a": [1, 2], "b": 3, "zip": [{"c": [1, 2], "d": [3, 4]}]}))
        4
        """
        if not isinstance(spec, Mapping):
            raise ParameterError(f"a grid must be a mapping, got {type(spec).__name__}")
        spec = dict(spec)
        zipped = spec.pop("zip", ())
        fixed = spec.pop("fixed", {})
        return cls(spec, zipped=zipped, fixed=fixed)

    @classmethod
    def from_toml(cls, path: str | Path) -> Grid:
        """A grid from the ``[grid]``, ``[[zip]]`` and ``[fixed]`` tables of a TOML file.

        See :func:`ipmc.sweep.load_config` for the full file layout.

        Examples
        --------
        >>> import tempfile, pathlib
        >>> p = pathlib.Path(tempfile.mkdtemp()) / "g.toml"
        >>> _ = p.write_text("[grid]\\nx = [1, 2]\\n[fixed]\\ny = 0.5\\n")
        >>> Grid.from_toml(p).points()
        [{'x': 1, 'y': 0.5}, {'x': 2, 'y': 0.5}]
        """
        doc = read_toml(path)
        return cls.from_config(doc, source=str(path))

    @classmethod
    def from_config(cls, doc: Mapping[str, object], *, source: str = "config") -> Grid:
        """A grid from an already parsed config (``grid``, ``zip`` and ``fixed`` keys).

        Examples
        --------
        >>> len(Grid.from_config({"grid": {"x": [1, 2]}, "zip": [{"a": [1, 2], "b": [3, 4]}]}))
        4
        """
        grid = doc.get("grid")
        if not isinstance(grid, Mapping) or not grid:
            raise ParameterError(f"{source}: needs a non-empty [grid] table of parameter axes")
        zipped = doc.get("zip", ())
        if isinstance(zipped, Mapping):
            zipped = [zipped]
        fixed = doc.get("fixed", {})
        return cls(grid, zipped=zipped, fixed=fixed)

    # -- access ---------------------------------------------------------------------------
    @property
    def names(self) -> tuple[str, ...]:
        """Parameter names in column order: axes, zipped, fixed.

        Examples
        --------
        >>> Grid({"b": [1], "a": [2]}, fixed={"c": 0}).names
        ('b', 'a', 'c')
        """
        return (*self.axes, *(n for g in self.zipped for n in g), *self.fixed)

    @property
    def shape(self) -> tuple[int, ...]:
        """Length of each cartesian factor (axes, then one per zipped group).

        Examples
        --------
        >>> Grid({"x": [1, 2, 3]}, zipped=[{"a": [1, 2], "b": [3, 4]}]).shape
        (3, 2)
        """
        return (
            *(len(v) for v in self.axes.values()),
            *(len(next(iter(g.values()))) for g in self.zipped),
        )

    def __len__(self) -> int:
        return math.prod(self.shape)

    def _factors(self) -> list:
        """One entry per cartesian factor: a callable returning a fresh iterator of rows, each
        row a tuple of (name, value) pairs."""
        factors = []
        for name, values in self.axes.items():
            factors.append(lambda name=name, values=values: (((name, v),) for v in values))
        for g in self.zipped:
            names = tuple(g)
            factors.append(
                lambda names=names, g=g: (
                    tuple(zip(names, row, strict=True)) for row in zip(*g.values(), strict=True)
                )
            )
        return factors

    def __iter__(self) -> Iterator[dict[str, Scalar]]:
        # Lazy: nested loops over the factors (a range axis yields its values block by
        # block), so a grid of 10⁹ points is walked without being held.
        factors = self._factors()
        fixed = tuple(self.fixed.items())
        n = len(factors)
        if n == 0:
            yield dict(fixed)
            return

        def walk(k: int, prefix: tuple) -> Iterator[dict[str, Scalar]]:
            if k == n - 1:
                for pairs in factors[k]():
                    point = dict(prefix)
                    point.update(pairs)
                    point.update(fixed)
                    yield point
                return
            for pairs in factors[k]():
                yield from walk(k + 1, prefix + pairs)

        yield from walk(0, ())

    def points(self) -> list[dict[str, Scalar]]:
        """All points, in sweep order.

        Examples
        --------
        >>> Grid({"x": [1, 2], "s": ["a", "b"]}).points()[:2]
        [{'x': 1, 's': 'a'}, {'x': 1, 's': 'b'}]
        """
        return list(self)

    def hashes(self) -> list[str]:
        """:func:`point_hash` of every point, in sweep order.

        Examples
        --------
        >>> Grid({"x": [1]}).hashes() == [point_hash({"x": 1})]
        True
        """
        return [point_hash(p) for p in self]

    def to_pandas(self) -> pd.DataFrame:
        """One row per point, one column per parameter.

        Examples
        --------
        >>> Grid({"x": [1, 2]}, fixed={"y": 0}).to_pandas().shape
        (2, 2)
        """
        import pandas as pd  # lazily (start-up)

        return pd.DataFrame(self.points(), columns=list(self.names))

    def to_dict(self) -> dict[str, object]:
        """A JSON/TOML-ready description (round-trips through :meth:`from_dict`).

        Examples
        --------
        >>> Grid({"x": [1, 2]}, fixed={"y": 0}).to_dict()
        {'x': [1, 2], 'fixed': {'y': 0}}
        """
        out: dict[str, object] = {n: _describe(v) for n, v in self.axes.items()}
        if self.zipped:
            out["zip"] = [{n: _describe(v) for n, v in g.items()} for g in self.zipped]
        if self.fixed:
            out["fixed"] = dict(self.fixed)
        return out


def read_toml(path: str | Path) -> dict:
    """Parse a TOML file; a missing file or a syntax error is a ParameterError naming it.

    Examples
    --------
    >>> read_toml("/nonexistent/sweep.toml")
    Traceback (most recent call last):
    ...
    ipmc.errors.ParameterError: cannot read config '/nonexistent/sweep.toml': No such file or directory
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ParameterError(f"cannot read config {str(p)!r}: {exc.strerror or exc}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{str(p)!r} is not valid TOML: {exc}") from None
