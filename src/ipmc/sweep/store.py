"""The SQLite result store of a sweep (design.md §10).

One row per point: its parameters and metrics (JSON text), a status (``"ok"``, ``"error"``, or
whatever the point function reported under the reserved ``"status"`` key, e.g. ``"fell"``),
the error text and traceback of a point that raised, the wall time it took, the ``ipmc``
version that computed it, when it finished, and the point's hash (the primary key, so a point
is stored at most once). The database runs in WAL mode so that ``ipmc sweep status`` can read
it while a sweep writes; only the process driving the sweep writes, one committed transaction
per finished point, so an interrupted sweep loses nothing it had finished.

Examples
--------
>>> import tempfile, pathlib
>>> from ipmc.sweep import Grid, run_sweep, load_results
>>> path = pathlib.Path(tempfile.mkdtemp()) / "demo.sqlite"
>>> _ = run_sweep("ipmc.sweep.demo:square", Grid({"x": [1.0, 2.0]}), store=path,
...               executor="serial")
>>> load_results(path)[["x", "y", "status"]].to_dict("list")
{'x': [1.0, 2.0], 'y': [1.0, 4.0], 'status': ['ok', 'ok']}
"""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import sqlite3
import time
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from ipmc.errors import DataError, MissingDependencyError, ParameterError

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "RESERVED_COLUMNS",
    "PointRecord",
    "ResultStore",
    "StoreBusyError",
    "StoreLock",
    "count_readable",
    "export_csv",
    "export_parquet",
    "load_results",
    "store_info",
]

SCHEMA_VERSION = "1"

RESERVED_COLUMNS = (
    "status",
    "error",
    "traceback",
    "duration_s",
    "ipmc_version",
    "point_hash",
    "finished_utc",
)
"""Columns the store adds; neither a parameter nor a metric may use these names."""

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS points (
    point_hash   TEXT PRIMARY KEY,
    idx          INTEGER NOT NULL,
    params       TEXT NOT NULL,
    metrics      TEXT NOT NULL,
    status       TEXT NOT NULL,
    error        TEXT NOT NULL DEFAULT '',
    traceback    TEXT NOT NULL DEFAULT '',
    duration_s   REAL NOT NULL,
    ipmc_version TEXT NOT NULL,
    finished_utc TEXT NOT NULL
);
"""


@dataclass(frozen=True, slots=True, kw_only=True)
class PointRecord:
    """The outcome of one point, as the executors return it and the store writes it.

    Examples
    --------
    >>> PointRecord(point_hash="h", idx=0, params={"x": 1}, metrics={"y": 1}, status="ok").status
    'ok'
    """

    point_hash: str
    idx: int
    params: Mapping[str, object]
    metrics: Mapping[str, object]
    status: str
    error: str = ""
    traceback: str = ""
    duration_s: float = 0.0
    ipmc_version: str = ""
    params_json: str = ""
    metrics_json: str = ""

    def encoded(self) -> tuple[str, str]:
        """``params`` and ``metrics`` as the JSON text the store keeps (encoded once, by the
        worker that computed the point, when it set ``params_json`` / ``metrics_json``)."""
        return (
            self.params_json or _PARAMS_JSON.encode(dict(self.params)),
            self.metrics_json or _METRICS_JSON.encode(dict(self.metrics)),
        )


_PARAMS_JSON = json.JSONEncoder(allow_nan=False)  # same text as json.dumps(..., allow_nan=False)
_METRICS_JSON = json.JSONEncoder()


def _utc_now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


class StoreBusyError(DataError):
    """Another live process holds the store's writer lock."""


_SQLITE_MAGIC = b"SQLite format 3\x00"
_COLUMNS = (
    "point_hash, idx, params, metrics, status, error, traceback, duration_s, ipmc_version, "
    "finished_utc"
)


class StoreLock:
    """The one-writer lock of a store: ``fcntl.flock`` on ``<store>.lock`` beside it.

    The kernel releases the lock when the holding process ends, however it ends (SIGKILL
    included), so a killed run never leaves a stale lock; a lock file left behind by such a
    run is simply locked again by the next one. The holder's PID is written into the file so
    that a refused run can say who holds it. A clean release removes the file.

    Parameters
    ----------
    store : str or Path
        The store the lock protects.

    Raises
    ------
    StoreBusyError
        (from :meth:`acquire`) another process holds the lock.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "s.sqlite"
    >>> with StoreLock(p) as lock:
    ...     lock.path.name, lock.path.read_text().strip() == str(os.getpid())
    ('s.sqlite.lock', True)
    >>> lock.path.exists()
    False
    """

    def __init__(self, store: str | Path) -> None:
        self.store = Path(store)
        self.path = self.store.with_name(self.store.name + ".lock")
        self._fd: int | None = None

    def acquire(self) -> StoreLock:
        """Take the lock now or raise :class:`StoreBusyError` (never waits)."""
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX: no cross-process guard
            return self
        self.path.parent.mkdir(parents=True, exist_ok=True)
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                holder = os.pread(fd, 64, 0).decode("ascii", "replace").strip() or "unknown"
                os.close(fd)
                raise StoreBusyError(
                    f"store {str(self.store)!r} is in use by pid {holder} (another sweep "
                    "writes to it); wait for that run to end or stop it, or use another store"
                ) from None
            try:  # the file we locked must still be the one at the path (not unlinked)
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if not same:
                os.close(fd)
                continue
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
            self._fd = fd
            return self

    def release(self) -> None:
        """Remove the lock file and release the lock (no-op if not held)."""
        fd, self._fd = self._fd, None
        if fd is None:
            return
        with contextlib.suppress(OSError):
            os.unlink(self.path)
        os.close(fd)

    def __enter__(self) -> StoreLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


def _max_rowid(con: sqlite3.Connection) -> int | None:
    """The largest rowid of ``points`` (None if it is empty), even if its last page is damaged.

    Asked of the table, else of its primary-key index (which holds every row's rowid: rowids
    grow past the number of rows when points are rewritten, e.g. retried errors), else bounded
    by the file size (64 rows per page, more than a page of store rows holds).
    """
    for sql in (
        "SELECT MAX(rowid) FROM points",
        "SELECT MAX(rowid) FROM points INDEXED BY sqlite_autoindex_points_1",
    ):
        with contextlib.suppress(sqlite3.DatabaseError):
            return con.execute(sql).fetchone()[0]
    return 64 * int(con.execute("PRAGMA page_count").fetchone()[0])


def _salvage_rows(con: sqlite3.Connection) -> Iterator[tuple]:
    """Every row of ``points`` that can still be read, in rowid order, skipping damaged ones.

    Reads rowid blocks and splits a block that raises ``DatabaseError`` down to single rows,
    so the rows on intact pages are all recovered; a row whose JSON does not parse is skipped.
    """
    hi = _max_rowid(con)
    if hi is None:
        return
    stack = [(int(a), min(int(a) + 1024, int(hi) + 1)) for a in range(0, int(hi) + 1, 1024)]
    stack.reverse()
    while stack:
        a, b = stack.pop()
        try:
            if b - a == 1:  # one row: a direct lookup, which does not step onto the next page
                rows = con.execute(f"SELECT {_COLUMNS} FROM points WHERE rowid = ?", (a,))
            else:
                rows = con.execute(
                    f"SELECT {_COLUMNS} FROM points WHERE rowid >= ? AND rowid < ? ORDER BY rowid",
                    (a, b),
                )
            rows = rows.fetchall()
        except sqlite3.DatabaseError:
            if b - a > 1:
                m = (a + b) // 2
                stack.extend([(m, b), (a, m)])
            continue
        for row in rows:
            try:
                json.loads(row[2])
                json.loads(row[3])
            except (TypeError, ValueError):
                continue
            yield tuple(row)


def _uri(path: Path, mode: str) -> str:
    """SQLite URI of ``path`` opened in ``mode`` (``ro``, ``rw``, ``rwc``).

    The path is percent-encoded (:meth:`pathlib.Path.as_uri`): a ``#``, ``?`` or ``%`` in a
    file or folder name is part of the name, not the start of a URI fragment or query.
    """
    return f"{path.resolve().as_uri()}?mode={mode}"


def _readonly_uri(path: Path) -> str:
    """URI that reads ``path`` without creating or changing any file.

    A read-only connection to a WAL-mode database creates ``-wal`` / ``-shm`` files when
    they are missing; when no writer is active (no ``-wal`` file) the file is opened as
    immutable instead, which creates nothing.
    """
    uri = _uri(path, "ro")
    wal = path.with_name(path.name + "-wal")
    with path.open("rb") as fh:
        header = fh.read(20)
    if len(header) >= 20 and header[18] == 2 and not wal.exists():
        uri += "&immutable=1"
    return uri


def _check_header(path: Path) -> None:
    size = path.stat().st_size
    if size == 0:
        raise DataError(
            f"{str(path)!r} is an empty file (0 bytes), not an ipmc sweep store; it is left "
            "as it is: delete it or choose another store"
        )
    with path.open("rb") as fh:
        head = fh.read(len(_SQLITE_MAGIC))
    if head != _SQLITE_MAGIC:
        raise DataError(
            f"{str(path)!r} is not an ipmc sweep store (not an SQLite file: it starts with "
            f"{head[:8]!r}); it is left as it is: choose another store"
        )


def count_readable(path: str | Path) -> int:
    """How many points of a (possibly damaged) store can still be read.

    Parameters
    ----------
    path : str or Path
        A store written by :func:`~ipmc.sweep.run_sweep` (opened read-only, never modified).

    Returns
    -------
    int
        Number of point rows that can be read, skipping damaged pages; 0 if the file cannot be
        opened at all.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from ipmc.sweep import run_sweep
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "s.sqlite"
    >>> _ = run_sweep("ipmc.sweep.demo:square", {"x": [1, 2]}, store=p, executor="serial")
    >>> count_readable(p)
    2
    """
    path = Path(path)
    try:
        con = sqlite3.connect(_readonly_uri(path), uri=True)
    except (sqlite3.Error, OSError):
        return 0
    try:
        return sum(1 for _ in _salvage_rows(con))
    except sqlite3.Error:
        return 0
    finally:
        con.close()


def _corrupt(path: Path, detail: str) -> DataError:
    n = count_readable(path)
    return DataError(
        f"sweep store {str(path)!r} is damaged ({detail}); {n} point(s) are still readable: "
        f"salvage them with 'ipmc sweep export {path} --salvage --csv OUT.csv' and start a "
        "new store"
    )


class ResultStore:
    """An open sweep store (a context manager).

    An existing file is accepted only if it is a complete ipmc store of a schema this version
    reads; anything else (an empty file, another file type, another application's SQLite
    database, a newer schema, a damaged file) is refused with a :class:`~ipmc.errors.DataError`
    and left untouched. ``PRAGMA quick_check`` runs at open.

    Parameters
    ----------
    path : str or Path
        The SQLite file.
    create : bool
        Create the file if it does not exist (otherwise a missing file is a DataError).
    readonly : bool
        Open read-only (SQLite ``mode=ro``): no file is created or modified.
    check : bool
        Run ``PRAGMA quick_check`` at open (default).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "s.sqlite"
    >>> with ResultStore(p, create=True) as st:
    ...     st.bind("pkg.mod:fn", ["x"])
    ...     st.write(PointRecord(point_hash="h1", idx=0, params={"x": 1}, metrics={"y": 2},
    ...                          status="ok"))
    ...     st.counts()
    {'ok': 1}
    >>> _ = (p.parent / "empty.sqlite").write_bytes(b"")
    >>> ResultStore(p.parent / "empty.sqlite", create=True)
    Traceback (most recent call last):
    ...
    ipmc.errors.DataError: '...empty.sqlite' is an empty file (0 bytes), not an ipmc sweep store; ...
    """

    def __init__(
        self,
        path: str | Path,
        *,
        create: bool = False,
        readonly: bool = False,
        check: bool = True,
    ) -> None:
        self.path = Path(path)
        self.readonly = readonly
        new = not self.path.exists()
        if new:
            if not create or readonly:
                raise DataError(f"no sweep store at {str(self.path)!r}")
            self.path.parent.mkdir(parents=True, exist_ok=True)
            uri = _uri(self.path, "rwc")
        else:
            if self.path.is_dir():
                raise DataError(f"sweep store {str(self.path)!r} is a directory, not a file")
            _check_header(self.path)
            uri = _readonly_uri(self.path) if readonly else _uri(self.path, "rw")
        try:
            self._con = sqlite3.connect(uri, uri=True, timeout=30.0)
        except sqlite3.Error as exc:
            raise DataError(f"cannot open sweep store {str(self.path)!r}: {exc}") from None
        try:
            self._open(new, check)
        except BaseException:
            self._con.close()
            raise

    def _open(self, new: bool, check: bool) -> None:
        con = self._con
        try:
            con.execute("PRAGMA busy_timeout = 30000")
            tables = {
                r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")
            }
        except sqlite3.DatabaseError as exc:
            raise DataError(f"{str(self.path)!r} is not a readable sweep store: {exc}") from None
        if new:
            con.execute("PRAGMA journal_mode = WAL")
            with con:
                con.executescript(_SCHEMA)
                con.execute(
                    "INSERT OR IGNORE INTO meta VALUES ('schema_version', ?), ('created_utc', ?)",
                    (SCHEMA_VERSION, _utc_now()),
                )
        elif not {"meta", "points"} <= tables:
            raise DataError(
                f"{str(self.path)!r} is an SQLite file but not an ipmc sweep store (tables: "
                f"{', '.join(sorted(tables)) or 'none'}); it is left as it is: choose another "
                "store"
            )
        try:
            version = self.meta().get("schema_version")
        except sqlite3.DatabaseError as exc:
            raise _corrupt(self.path, f"meta table unreadable: {exc}") from None
        if version != SCHEMA_VERSION:
            newer = (
                isinstance(version, str)
                and version.isdigit()
                and int(version) > int(SCHEMA_VERSION)
            )
            raise DataError(
                f"{str(self.path)!r} has sweep store schema version {version!r}"
                + (" (written by a newer ipmc: upgrade ipmc to read it)" if newer else "")
                + f"; this ipmc reads version {SCHEMA_VERSION}; the file is left as it is"
            )
        if check and not new:
            try:
                res = [r[0] for r in con.execute("PRAGMA quick_check")]
            except sqlite3.DatabaseError as exc:
                raise _corrupt(self.path, f"quick_check failed: {exc}") from None
            if res != ["ok"]:
                lines = [
                    ln.strip()
                    for r in res
                    for ln in str(r).splitlines()
                    if ln.strip() and not ln.startswith("***")
                ] or ["not ok"]
                more = f" and {len(lines) - 1} more problem(s)" if len(lines) > 1 else ""
                raise _corrupt(self.path, f"quick_check: {lines[0]}{more}")
        self._wal = new

    def _writable(self) -> sqlite3.Connection:
        """The connection, switched to WAL on the first write (reads change no file)."""
        if self.readonly:
            raise DataError(f"sweep store {str(self.path)!r} is open read-only")
        if not self._wal:
            self._con.execute("PRAGMA journal_mode = WAL")
            self._con.execute("PRAGMA synchronous = NORMAL")
            self._wal = True
        return self._con

    # -- context manager ---------------------------------------------------------------
    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the connection (also done on leaving a ``with`` block).

        Examples
        --------
        >>> import tempfile, pathlib
        >>> ResultStore(pathlib.Path(tempfile.mkdtemp()) / "s.sqlite", create=True).close()
        """
        con = self._con
        if getattr(self, "_wal", False):
            # back to a rollback journal when we are the last user, so that a later
            # read-only open needs no -wal / -shm files (best effort: a reader may hold it)
            with contextlib.suppress(sqlite3.Error):
                con.execute("PRAGMA busy_timeout = 0")
                con.execute("PRAGMA journal_mode = DELETE")
        con.close()

    # -- metadata ----------------------------------------------------------------------
    def meta(self) -> dict[str, str]:
        """The store's metadata (schema version, function, parameter names, creation time).

        Examples
        --------
        >>> import tempfile, pathlib
        >>> with ResultStore(pathlib.Path(tempfile.mkdtemp()) / "s.sqlite", create=True) as st:
        ...     st.meta()["schema_version"]
        '1'
        """
        return dict(self._con.execute("SELECT key, value FROM meta"))

    def bind(self, function: str, names: Iterable[str], n_points: int | None = None) -> None:
        """Record the point function and parameter names, or check they match the store's.

        Raises
        ------
        ParameterError
            The store holds results of a different function.

        Examples
        --------
        >>> import tempfile, pathlib
        >>> with ResultStore(pathlib.Path(tempfile.mkdtemp()) / "s.sqlite", create=True) as st:
        ...     st.bind("m:f", ["x"], 3)
        ...     st.bind("m:g", ["x"])
        Traceback (most recent call last):
        ...
        ipmc.errors.ParameterError: store ... holds results of 'm:f', not 'm:g'; use another store file
        """
        meta = self.meta()
        old = meta.get("function")
        if old is not None and old != function:
            raise ParameterError(
                f"store {str(self.path)!r} holds results of {old!r}, not {function!r}; use "
                "another store file"
            )
        known = json.loads(meta.get("parameters", "[]"))
        merged = known + [n for n in names if n not in known]
        with self._writable():
            self._con.execute(
                "INSERT OR REPLACE INTO meta VALUES ('function', ?), ('parameters', ?)",
                (function, json.dumps(merged)),
            )
            if n_points is not None:
                self._con.execute(
                    "INSERT OR REPLACE INTO meta VALUES ('grid_points', ?)", (str(int(n_points)),)
                )

    # -- rows --------------------------------------------------------------------------
    def finished(self, *, retry_errors: bool = False) -> set[str]:
        """Hashes of the points that need no recomputation (all stored, or all but errors).

        Examples
        --------
        >>> import tempfile, pathlib
        >>> with ResultStore(pathlib.Path(tempfile.mkdtemp()) / "s.sqlite", create=True) as st:
        ...     st.write(PointRecord(point_hash="h", idx=0, params={}, metrics={}, status="error"))
        ...     st.finished(), st.finished(retry_errors=True)
        ({'h'}, set())
        """
        sql = "SELECT point_hash FROM points"
        if retry_errors:
            sql += " WHERE status != 'error'"
        return {r[0] for r in self._con.execute(sql)}

    def reindex(self, hashes: list[str]) -> None:
        """Order the rows as ``hashes`` (the current grid); other stored points go after it.

        Examples
        --------
        >>> import tempfile, pathlib
        >>> with ResultStore(pathlib.Path(tempfile.mkdtemp()) / "s.sqlite", create=True) as st:
        ...     for h in ("a", "b"):
        ...         st.write(PointRecord(point_hash=h, idx=0, params={}, metrics={}, status="ok"))
        ...     st.reindex(["b", "a"])
        ...     [r[0] for r in st.rows()]
        ['b', 'a']
        """
        n = len(hashes)
        with self._writable():
            self._con.execute("UPDATE points SET idx = idx + ?", (n + 1,))
            self._con.executemany(
                "UPDATE points SET idx = ? WHERE point_hash = ?",
                [(i, h) for i, h in enumerate(hashes)],
            )

    def hashes_with_status(self, status: str) -> set[str]:
        """Hashes of the stored points whose status is ``status``.

        Examples
        --------
        >>> import tempfile, pathlib
        >>> with ResultStore(pathlib.Path(tempfile.mkdtemp()) / "s.sqlite", create=True) as st:
        ...     st.write(PointRecord(point_hash="h", idx=0, params={}, metrics={}, status="fell"))
        ...     st.hashes_with_status("fell")
        {'h'}
        """
        return {
            r[0]
            for r in self._con.execute("SELECT point_hash FROM points WHERE status = ?", (status,))
        }

    def write(self, rec: PointRecord) -> None:
        """Store one point (replacing an earlier row of the same point) and commit.

        Examples
        --------
        >>> import tempfile, pathlib
        >>> with ResultStore(pathlib.Path(tempfile.mkdtemp()) / "s.sqlite", create=True) as st:
        ...     for status in ("error", "ok"):
        ...         st.write(PointRecord(point_hash="h", idx=0, params={}, metrics={},
        ...                              status=status))
        ...     len(st), st.counts()
        (1, {'ok': 1})
        """
        with self._writable():
            self._con.execute(
                "INSERT OR REPLACE INTO points VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    rec.point_hash,
                    rec.idx,
                    json.dumps(dict(rec.params), allow_nan=False),
                    json.dumps(dict(rec.metrics)),
                    rec.status,
                    rec.error,
                    rec.traceback,
                    float(rec.duration_s),
                    rec.ipmc_version,
                    _utc_now(),
                ),
            )

    def write_many(self, records: Iterable[PointRecord]) -> int:
        """Store several points in one transaction (as :meth:`write`); returns how many.

        Examples
        --------
        >>> import tempfile, pathlib
        >>> with ResultStore(pathlib.Path(tempfile.mkdtemp()) / "s.sqlite", create=True) as st:
        ...     st.write_many([PointRecord(point_hash=h, idx=0, params={}, metrics={},
        ...                                status="ok") for h in "abc"])
        3
        """
        now = _utc_now()
        rows = [
            (
                rec.point_hash,
                rec.idx,
                *rec.encoded(),
                rec.status,
                rec.error,
                rec.traceback,
                float(rec.duration_s),
                rec.ipmc_version,
                now,
            )
            for rec in records
        ]
        with self._writable():
            self._con.executemany(
                "INSERT OR REPLACE INTO points VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)", rows
            )
        return len(rows)

    def statuses(self, hashes: Sequence[str]) -> dict[str, str]:
        """The stored status of those of ``hashes`` that are in the store.

        Examples
        --------
        >>> import tempfile, pathlib
        >>> with ResultStore(pathlib.Path(tempfile.mkdtemp()) / "s.sqlite", create=True) as st:
        ...     _ = st.write_many([PointRecord(point_hash="a", idx=0, params={}, metrics={},
        ...                                    status="error")])
        ...     st.statuses(["a", "b"])
        {'a': 'error'}
        """
        out: dict[str, str] = {}
        for k in range(0, len(hashes), 500):
            part = list(hashes[k : k + 500])
            marks = ",".join("?" * len(part))
            out.update(
                self._con.execute(
                    f"SELECT point_hash, status FROM points WHERE point_hash IN ({marks})", part
                )
            )
        return out

    def reindex_stream(self, hashes: Iterable[str], n: int) -> None:
        """As :meth:`reindex`, for an iterable of ``n`` hashes (a grid of any size).

        Examples
        --------
        >>> import tempfile, pathlib
        >>> with ResultStore(pathlib.Path(tempfile.mkdtemp()) / "s.sqlite", create=True) as st:
        ...     _ = st.write_many([PointRecord(point_hash=h, idx=0, params={}, metrics={},
        ...                                    status="ok") for h in "ab"])
        ...     st.reindex_stream(iter(["b", "a"]), 2)
        ...     [r[0] for r in st.rows()]
        ['b', 'a']
        """
        it = iter(hashes)
        with self._writable():
            self._con.execute("UPDATE points SET idx = idx + ?", (n + 1,))
            i = 0
            while block := list(itertools.islice(it, 10_000)):
                self._con.executemany(
                    "UPDATE points SET idx = ? WHERE point_hash = ?",
                    [(i + k, h) for k, h in enumerate(block)],
                )
                i += len(block)

    def set_meta(self, **values: str) -> None:
        """Set metadata entries (strings).

        Examples
        --------
        >>> import tempfile, pathlib
        >>> with ResultStore(pathlib.Path(tempfile.mkdtemp()) / "s.sqlite", create=True) as st:
        ...     st.set_meta(grid_fingerprint="abc")
        ...     st.meta()["grid_fingerprint"]
        'abc'
        """
        with self._writable():
            self._con.executemany(
                "INSERT OR REPLACE INTO meta VALUES (?, ?)",
                [(k, str(v)) for k, v in values.items()],
            )

    def counts(self) -> dict[str, int]:
        """Number of stored points per status.

        Examples
        --------
        >>> import tempfile, pathlib
        >>> with ResultStore(pathlib.Path(tempfile.mkdtemp()) / "s.sqlite", create=True) as st:
        ...     st.counts()
        {}
        """
        return dict(
            self._con.execute("SELECT status, COUNT(*) FROM points GROUP BY status ORDER BY status")
        )

    def __len__(self) -> int:
        return int(self._con.execute("SELECT COUNT(*) FROM points").fetchone()[0])

    def rows(self) -> list[tuple]:
        """Raw rows ordered by grid index then hash (:func:`load_results` is the tidy view).

        Examples
        --------
        >>> import tempfile, pathlib
        >>> with ResultStore(pathlib.Path(tempfile.mkdtemp()) / "s.sqlite", create=True) as st:
        ...     st.write(PointRecord(point_hash="h", idx=0, params={"x": 1}, metrics={},
        ...                          status="ok"))
        ...     st.rows()[0][:5]
        ('h', 0, '{"x": 1}', '{}', 'ok')
        """
        return self._con.execute(
            f"SELECT {_COLUMNS} FROM points ORDER BY idx, point_hash"
        ).fetchall()

    def salvage(self) -> list[tuple]:
        """The rows that can still be read from a damaged store, ordered as :meth:`rows`.

        Examples
        --------
        >>> import tempfile, pathlib
        >>> with ResultStore(pathlib.Path(tempfile.mkdtemp()) / "s.sqlite", create=True) as st:
        ...     st.write(PointRecord(point_hash="h", idx=0, params={}, metrics={}, status="ok"))
        ...     len(st.salvage())
        1
        """
        return sorted(_salvage_rows(self._con), key=lambda r: (r[1], r[0]))


def _salvaged(store: str | Path) -> tuple[list[str], list[tuple]]:
    """Parameter names (best effort) and every readable row of a possibly damaged store."""
    path = Path(store)
    if not path.is_file():
        raise DataError(f"no sweep store at {str(path)!r}")
    _check_header(path)
    try:
        con = sqlite3.connect(_readonly_uri(path), uri=True)
    except sqlite3.Error as exc:
        raise DataError(f"cannot open sweep store {str(path)!r}: {exc}") from None
    try:
        names: list[str] = []
        with contextlib.suppress(sqlite3.Error, ValueError, TypeError):
            row = con.execute("SELECT value FROM meta WHERE key = 'parameters'").fetchone()
            names = list(json.loads(row[0])) if row else []
        try:
            rows = sorted(_salvage_rows(con), key=lambda r: (r[1], r[0]))
        except sqlite3.Error as exc:
            raise DataError(f"nothing readable in sweep store {str(path)!r}: {exc}") from None
    finally:
        con.close()
    return names, rows


def load_results(
    store: str | Path, *, traceback: bool = False, salvage: bool = False
) -> pd.DataFrame:
    """The store as a tidy DataFrame: one row per point, in grid order.

    Columns: the parameters (in grid order), the metrics (in the order the point function
    returned them), then ``status``, ``error``, ``duration_s``, ``ipmc_version``,
    ``point_hash``, ``finished_utc`` (and ``traceback`` on request). A metric a point did not
    return (e.g. because it raised) is missing (NaN / None). The store is opened read-only:
    no file is created or modified.

    Parameters
    ----------
    store : str or Path
        The SQLite file written by :func:`~ipmc.sweep.run_sweep`.
    traceback : bool
        Include the ``traceback`` column of points that raised.
    salvage : bool
        Read whatever rows of a damaged store are still readable (skipping damaged pages)
        instead of refusing it.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from ipmc.sweep import Grid, run_sweep
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "s.sqlite"
    >>> _ = run_sweep("ipmc.sweep.demo:square", Grid({"x": [3]}), store=p, executor="serial")
    >>> load_results(p).loc[0, "y"]
    np.int64(9)
    """
    if salvage:
        names, raw = _salvaged(store)
    else:
        with ResultStore(store, readonly=True) as st:
            names = json.loads(st.meta().get("parameters", "[]"))
            raw = st.rows()
    records = []
    metric_names: list[str] = []
    seen: set[str] = set()
    for h, _idx, params, metrics, status, error, tb, dur, ver, fin in raw:
        p = json.loads(params)
        m = json.loads(metrics)
        for k in m:
            if k not in seen:
                seen.add(k)
                metric_names.append(k)
        for k in p:
            if k not in names:
                names.append(k)
        row = {
            **p,
            **m,
            "status": status,
            "error": error,
            "duration_s": dur,
            "ipmc_version": ver,
            "point_hash": h,
            "finished_utc": fin,
        }
        if traceback:
            row["traceback"] = tb
        records.append(row)
    columns = [
        *names,
        *metric_names,
        "status",
        "error",
        "duration_s",
        "ipmc_version",
        "point_hash",
        "finished_utc",
    ]
    if traceback:
        columns.append("traceback")
    import pandas as pd  # lazily (start-up)

    return pd.DataFrame.from_records(records, columns=columns)


def store_info(store: str | Path) -> dict[str, object]:
    """A summary of a store: function, parameters, points per status, total compute time.

    Parameters
    ----------
    store : str or Path
        The SQLite file written by :func:`~ipmc.sweep.run_sweep` (opened read-only).

    Returns
    -------
    dict
        JSON-ready summary with keys ``store``, ``function`` (``"module:function"``),
        ``parameters`` (names in grid order), ``created_utc``, ``last_finished_utc``,
        ``n_points`` (int, points stored), ``grid_points`` (int or None, the grid's size when
        recorded), ``counts`` (status → number of points) and ``compute_s`` (total point
        compute time [s]).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from ipmc.sweep import Grid, run_sweep
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "s.sqlite"
    >>> _ = run_sweep("ipmc.sweep.demo:square", Grid({"x": [1, 2]}), store=p, executor="serial")
    >>> store_info(p)["counts"]
    {'ok': 2}
    """
    with ResultStore(store, readonly=True) as st:
        meta = st.meta()
        counts = st.counts()
        total, compute, last = st._con.execute(
            "SELECT COUNT(*), COALESCE(SUM(duration_s), 0), MAX(finished_utc) FROM points"
        ).fetchone()
    return {
        "store": str(Path(store)),
        "function": meta.get("function"),
        "parameters": json.loads(meta.get("parameters", "[]")),
        "created_utc": meta.get("created_utc"),
        "last_finished_utc": last,
        "n_points": int(total),
        "grid_points": int(meta["grid_points"]) if "grid_points" in meta else None,
        "counts": counts,
        "compute_s": float(compute),
    }


def _write_table(df: pd.DataFrame, path: str | Path, fmt: str) -> Path:
    """Write a results table as CSV or Parquet (Parquet needs pyarrow)."""
    out = Path(path)
    if fmt == "parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise MissingDependencyError(
                "Parquet export needs pyarrow: pip install 'ipmc[parquet]' (or pyarrow); CSV "
                "export needs nothing extra"
            ) from None
    if out.is_dir():
        raise DataError(f"export path {str(out)!r} is a directory; give a file name")
    out.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "parquet":
        df.to_parquet(out, index=False)
    else:
        df.to_csv(out, index=False)
    return out


def export_csv(
    store: str | Path, path: str | Path, *, traceback: bool = False, salvage: bool = False
) -> Path:
    """Write :func:`load_results` to a CSV file; returns its path.

    With ``salvage``, a damaged store's readable rows are written (see :func:`load_results`).

    Parameters
    ----------
    store : str or Path
        The SQLite file written by :func:`~ipmc.sweep.run_sweep` (opened read-only).
    path : str or Path
        The CSV file to write (overwritten if it exists; missing parent folders are created;
        a folder is refused).
    traceback : bool, default False
        Include the ``traceback`` column of points that raised.
    salvage : bool, default False
        Write the rows of a damaged store that are still readable instead of refusing it.

    Returns
    -------
    Path
        ``path``, as written.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from ipmc.sweep import run_sweep
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = run_sweep("ipmc.sweep.demo:square", {"x": [2]}, store=d / "s.sqlite",
    ...               executor="serial")
    >>> export_csv(d / "s.sqlite", d / "s.csv").read_text().splitlines()[1][:8]
    '2,4,ok,,'
    """
    return _write_table(load_results(store, traceback=traceback, salvage=salvage), path, "csv")


def export_parquet(
    store: str | Path, path: str | Path, *, traceback: bool = False, salvage: bool = False
) -> Path:
    """Write :func:`load_results` to a Parquet file (needs the optional ``pyarrow``).

    Parameters
    ----------
    store : str or Path
        The SQLite file written by :func:`~ipmc.sweep.run_sweep` (opened read-only).
    path : str or Path
        The Parquet file to write (overwritten if it exists; missing parent folders are created;
        a folder is refused).
    traceback : bool, default False
        Include the ``traceback`` column of points that raised.
    salvage : bool, default False
        Write the rows of a damaged store that are still readable instead of refusing it.

    Returns
    -------
    Path
        ``path``, as written.

    Raises
    ------
    MissingDependencyError
        ``pyarrow`` is not installed (``pip install 'ipmc[parquet]'``).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from ipmc.sweep import run_sweep
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = run_sweep("ipmc.sweep.demo:square", {"x": [2]}, store=d / "s.sqlite",
    ...               executor="serial")
    >>> try:
    ...     out = export_parquet(d / "s.sqlite", d / "s.parquet")
    ... except MissingDependencyError:
    ...     out = d / "s.parquet"  # pyarrow not installed
    >>> out.name
    's.parquet'
    """
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        raise MissingDependencyError(
            "Parquet export needs pyarrow: pip install 'ipmc[parquet]' (or pyarrow); CSV "
            "export needs nothing extra"
        ) from None
    df = load_results(store, traceback=traceback, salvage=salvage)
    return _write_table(df, path, "parquet")


def _check_names_free(names: Iterable[str]) -> None:
    bad = [n for n in names if n in RESERVED_COLUMNS]
    if bad:
        raise ParameterError(
            f"parameter name(s) {', '.join(map(repr, bad))} are reserved for the store's own "
            f"columns ({', '.join(RESERVED_COLUMNS)})"
        )
