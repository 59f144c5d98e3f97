"""Direct tests of the sweep store (``ipmc.sweep.store``): ResultStore, StoreLock, salvage.

Every check reads the result back through an independent channel, never through the code under
test: SQLite itself (a separate ``sqlite3`` connection, ``PRAGMA quick_check``, the ``dbstat``
table that says how many rows each B-tree leaf page holds), the SQLite file format (bytes 18-19
of the header are 1 for a rollback journal, 2 for WAL: https://www.sqlite.org/fileformat.html
§1.3.4), the kernel (``fcntl.flock`` from another file description or process,
``/proc/self/fd``, ``os.stat``), and the ``json`` / ``csv`` modules.

They run in a few seconds, so they are the tests that ``tools/mutate.py`` runs for this module.
"""

from __future__ import annotations

import calendar
import contextlib
import csv
import doctest
import fcntl
import hashlib
import json
import math
import os
import shutil
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

import ipmc.sweep.store as store_mod
from ipmc.errors import DataError, MissingDependencyError, ParameterError
from ipmc.sweep.store import (
    RESERVED_COLUMNS,
    PointRecord,
    ResultStore,
    StoreBusyError,
    StoreLock,
    _check_names_free,
    _salvage_rows,
    count_readable,
    export_csv,
    export_parquet,
    load_results,
    store_info,
)

N_BIG = 3000  # rows of the store that is damaged page by page (about 100 leaf pages)


# ---------------------------------------------------------------------------------------------
# helpers: independent views of a store file
# ---------------------------------------------------------------------------------------------


def _hash(i: int) -> str:
    return hashlib.sha256(f"point {i}".encode()).hexdigest()


def _rec(i: int, status: str = "ok", **kw) -> PointRecord:
    return PointRecord(
        point_hash=_hash(i),
        idx=i,
        params={"x": float(i)},
        metrics={"y": float(i) ** 3},
        status=status,
        **kw,
    )


def _make(path: Path, n: int, *, bind: bool = True) -> Path:
    with ResultStore(path, create=True) as st:
        if bind:
            st.bind("pkg.mod:cube", ["x"], n)
        st.write_many(_rec(i) for i in range(n))
    return path


def _ro(path: Path) -> sqlite3.Connection:
    """A read-only connection that creates no file (``immutable``: the store must be closed)."""
    return sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro&immutable=1", uri=True)


def _query(path: Path, sql: str, args: tuple = ()) -> list[tuple]:
    con = _ro(path)
    try:
        return con.execute(sql, args).fetchall()
    finally:
        con.close()


def _header_mode(path: Path) -> int:
    """Byte 18 of the SQLite header: 1 = rollback journal, 2 = WAL (file format §1.3.4)."""
    return path.read_bytes()[18]


def _listing(folder: Path) -> dict[str, tuple[int, int]]:
    """Name -> (size, mtime_ns) of every file in ``folder``, plus the folder's own mtime."""
    out = {p.name: (p.stat().st_size, p.stat().st_mtime_ns) for p in sorted(folder.iterdir())}
    out["."] = (0, folder.stat().st_mtime_ns)  # creating or deleting any file changes it
    return out


def _fds_on(path: Path) -> list[str]:
    """The open file descriptors of this process that point at ``path`` or its side files."""
    if not Path("/proc/self/fd").is_dir():
        pytest.skip("needs /proc/self/fd (Linux)")
    target = str(path.resolve())
    out = []
    for fd in os.listdir("/proc/self/fd"):
        with contextlib.suppress(OSError):
            link = os.readlink(f"/proc/self/fd/{fd}")
            if link.startswith(target):
                out.append(link)
    return out


def _leaves(path: Path) -> list[tuple[int, int]]:
    """(page number, rows) of the ``points`` leaf pages in key (rowid) order, from ``dbstat``."""
    try:
        return _query(
            path,
            "SELECT pageno, ncell FROM dbstat WHERE name = 'points' AND pagetype = 'leaf' "
            "ORDER BY path",
        )
    except sqlite3.OperationalError:
        pytest.skip("this SQLite has no dbstat table")


def _smash_page(path: Path, pageno: int) -> None:
    """Overwrite the B-tree page header of one page: every row on it becomes unreadable."""
    page_size = _query(path, "PRAGMA page_size")[0][0]
    with path.open("r+b") as fh:
        fh.seek((pageno - 1) * page_size)
        fh.write(b"\xff" * 8)


@pytest.fixture(scope="module")
def big_store(tmp_path_factory) -> Path:
    return _make(tmp_path_factory.mktemp("big") / "big.sqlite", N_BIG)


def _utc_seconds(text: str) -> int:
    return calendar.timegm(time.strptime(text, "%Y-%m-%dT%H:%M:%SZ"))


# ---------------------------------------------------------------------------------------------
# PointRecord and rows as SQLite sees them
# ---------------------------------------------------------------------------------------------


def test_point_record_defaults_and_json_encoding():
    rec = PointRecord(
        point_hash="h", idx=3, params={"x": 1.5}, metrics={"y": math.nan}, status="ok"
    )
    assert (rec.error, rec.traceback, rec.duration_s, rec.ipmc_version) == ("", "", 0.0, "")
    # the text json.dumps gives (json is the reference); a NaN metric is kept as JSON's NaN
    assert rec.encoded() == (json.dumps({"x": 1.5}), json.dumps({"y": math.nan}))
    assert rec.encoded()[1] == '{"y": NaN}'
    given = PointRecord(
        point_hash="h", idx=0, params={}, metrics={}, status="ok", params_json="P", metrics_json="M"
    )
    assert given.encoded() == ("P", "M")  # a worker's own encoding is kept verbatim
    bad = PointRecord(point_hash="h", idx=0, params={"x": math.nan}, metrics={}, status="ok")
    with pytest.raises(ValueError):  # a NaN parameter has no stable hash: json refuses it too
        json.dumps({"x": math.nan}, allow_nan=False)
    with pytest.raises(ValueError):
        bad.encoded()


def test_write_and_write_many_rows_as_sqlite_reads_them(tmp_path):
    path = tmp_path / "s.sqlite"
    t0 = int(time.time())
    with ResultStore(path, create=True) as st:
        st.write(
            PointRecord(
                point_hash="a",
                idx=1,
                params={"x": 2.0},
                metrics={"y": 8.0, "z": None},
                status="error",
                error="boom",
                traceback="tb",
                duration_s=1.25,
                ipmc_version="9.9",
            )
        )
        st.write(PointRecord(point_hash="a", idx=1, params={"x": 2.0}, metrics={}, status="ok"))
        assert st.write_many([_rec(i) for i in range(5)]) == 5
        with pytest.raises(ValueError):
            st.write(
                PointRecord(point_hash="n", idx=9, params={"x": math.nan}, metrics={}, status="ok")
            )
        with pytest.raises(ValueError):
            st.write_many(
                [
                    PointRecord(
                        point_hash="n", idx=9, params={"x": math.nan}, metrics={}, status="ok"
                    )
                ]
            )
    t1 = int(time.time())
    got = _query(path, f"SELECT {store_mod._COLUMNS} FROM points ORDER BY point_hash")
    assert len(got) == 6  # the second write of "a" replaced the first; no NaN row
    by_hash = {r[0]: r for r in got}
    a = by_hash["a"]
    assert a[:9] == ("a", 1, '{"x": 2.0}', "{}", "ok", "", "", 0.0, "")
    assert t0 <= _utc_seconds(a[9]) <= t1
    for i in range(5):
        r = by_hash[_hash(i)]
        assert r[1:5] == (i, json.dumps({"x": float(i)}), json.dumps({"y": float(i) ** 3}), "ok")
        assert t0 <= _utc_seconds(r[9]) <= t1
    with ResultStore(path) as st:
        st.write(
            _rec(7, status="error", error="e", traceback="t", duration_s=2.5, ipmc_version="v")
        )
    r = _query(path, "SELECT error, traceback, duration_s, ipmc_version FROM points WHERE idx = 7")
    assert r == [("e", "t", 2.5, "v")]


# ---------------------------------------------------------------------------------------------
# opening: creation, journal mode, refusals
# ---------------------------------------------------------------------------------------------


def test_new_store_in_new_folders_schema_meta_and_wal_while_open(tmp_path):
    path = tmp_path / "a" / "b" / "s.sqlite"
    t0 = int(time.time())
    st = ResultStore(path, create=True)
    try:
        st.write(_rec(0))
        assert _header_mode(path) == 2  # WAL while the store is open (readers do not block)
        assert Path(f"{path}-wal").exists()
    finally:
        st.close()
    t1 = int(time.time())
    meta = dict(_query(path, "SELECT key, value FROM meta"))
    assert meta["schema_version"] == "1"
    assert t0 <= _utc_seconds(meta["created_utc"]) <= t1
    # closed by its last user: back to a rollback journal, no side file, no descriptor left
    assert _header_mode(path) == 1
    assert sorted(p.name for p in path.parent.iterdir()) == ["s.sqlite"]
    assert _fds_on(path) == []
    assert _query(path, "SELECT COUNT(*) FROM points") == [(1,)]


def test_existing_store_reads_change_nothing_first_write_switches_to_wal(tmp_path):
    path = _make(tmp_path / "s.sqlite", 3)
    assert _header_mode(path) == 1
    before = _listing(tmp_path)
    with ResultStore(path) as st:
        assert len(st) == 3 and st.counts() == {"ok": 3} and st.meta()["function"] == "pkg.mod:cube"
        st.rows()
        assert _header_mode(path) == 1 and not Path(f"{path}-wal").exists()
        st.set_meta(note="n")
        assert _header_mode(path) == 2 and Path(f"{path}-wal").exists()
        # PRAGMA synchronous: 1 = NORMAL (https://www.sqlite.org/pragma.html#pragma_synchronous),
        # safe in WAL mode and far faster than the default FULL (2) for one commit per point
        assert st._con.execute("PRAGMA synchronous").fetchone()[0] == 1
        st.set_meta(note2="m")
    assert _header_mode(path) == 1
    assert sorted(_listing(tmp_path)) == sorted(before)
    assert dict(_query(path, "SELECT key, value FROM meta"))["note2"] == "m"
    assert _fds_on(path) == []


def test_missing_store_and_directory_are_refused_nothing_created(tmp_path):
    missing = tmp_path / "nope.sqlite"
    for kwargs in ({}, {"readonly": True}, {"create": True, "readonly": True}):
        with pytest.raises(DataError, match="no sweep store at .*nope.sqlite"):
            ResultStore(missing, **kwargs)
    with pytest.raises(DataError, match="no sweep store"):
        load_results(missing)
    with pytest.raises(DataError, match="no sweep store"):
        load_results(missing, salvage=True)
    with pytest.raises(DataError, match="no sweep store"):
        load_results(tmp_path, salvage=True)  # a folder is no store either
    assert count_readable(missing) == 0
    with pytest.raises(DataError, match="is a directory, not a file"):
        ResultStore(tmp_path, create=True)
    assert list(tmp_path.iterdir()) == []


def test_a_store_sqlite_cannot_open_is_a_data_error(tmp_path):
    link = tmp_path / "s.sqlite"
    link.symlink_to(tmp_path / "no" / "such" / "dir" / "s.sqlite")  # dangling: "missing"
    with pytest.raises(DataError, match="cannot open sweep store .*s.sqlite.: unable to open"):
        ResultStore(link, create=True)
    assert not (tmp_path / "no").exists()


def _sqlite_file(path: Path, *tables: str) -> Path:
    con = sqlite3.connect(path)
    con.execute("PRAGMA user_version = 7")  # makes a valid SQLite file even without tables
    for t in tables:
        con.execute(f"CREATE TABLE {t} (a)")
    con.commit()
    con.close()
    return path


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda p: p.write_bytes(b""), r"is an empty file \(0 bytes\)"),
        (lambda p: p.write_bytes(b"x"), r"not an SQLite file: it starts with b'x'"),
        (
            lambda p: p.write_bytes(b"plain text, no database " * 40),
            r"not an SQLite file: it starts with b'plain te'\)",
        ),
        (
            lambda p: p.write_bytes(store_mod._SQLITE_MAGIC + b"\xee" * 5000),
            "is not a readable sweep store: file is not a database",
        ),
        (lambda p: _sqlite_file(p), r"not an ipmc sweep store \(tables: none\)"),
        (lambda p: _sqlite_file(p, "zeta", "alpha"), r"\(tables: alpha, zeta\)"),
        (lambda p: _sqlite_file(p, "meta"), r"\(tables: meta\)"),
    ],
    ids=["empty", "one-byte", "text", "bad-sqlite", "no-tables", "foreign", "meta-only"],
)
def test_not_a_store_is_refused_and_left_untouched(tmp_path, make, message):
    path = tmp_path / "f.sqlite"
    make(path)
    before = path.read_bytes()
    for kwargs in ({}, {"create": True}, {"readonly": True}):
        with pytest.raises(DataError, match=message):
            ResultStore(path, **kwargs)
        assert _fds_on(path) == []  # the refused connection is closed
    with pytest.raises(DataError, match=message):
        load_results(path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.sqlite"]


def _with_version(path: Path, version: str | None) -> Path:
    _make(path, 1)
    con = sqlite3.connect(path)
    if version is None:
        con.execute("DELETE FROM meta WHERE key = 'schema_version'")
    else:
        con.execute("UPDATE meta SET value = ? WHERE key = 'schema_version'", (version,))
    con.commit()
    con.close()
    return path


@pytest.mark.parametrize(
    ("version", "newer"),
    [("2", True), ("10", True), ("01", False), ("0", False), ("x1", False), (None, False)],
)
def test_other_schema_versions_are_refused(tmp_path, version, newer):
    path = _with_version(tmp_path / "v.sqlite", version)
    before = path.read_bytes()
    with pytest.raises(DataError, match="this ipmc reads version 1; the file is left") as info:
        ResultStore(path)
    assert f"schema version {version!r}" in str(info.value)
    assert ("written by a newer ipmc" in str(info.value)) is newer
    assert path.read_bytes() == before and _fds_on(path) == []


# ---------------------------------------------------------------------------------------------
# read-only opening
# ---------------------------------------------------------------------------------------------


def test_readonly_store_refuses_every_write_and_changes_no_file(tmp_path):
    path = _make(tmp_path / "s.sqlite", 3)
    before = _listing(tmp_path)
    data = path.read_bytes()
    with ResultStore(path, readonly=True) as st:
        writes = [
            lambda: st.write(_rec(9)),
            lambda: st.write_many([_rec(9)]),
            lambda: st.set_meta(a="b"),
            lambda: st.bind("pkg.mod:cube", ["x", "y"]),
            lambda: st.reindex([_hash(2)]),
            lambda: st.reindex_stream(iter([_hash(2)]), 1),
        ]
        for w in writes:
            with pytest.raises(DataError, match="is open read-only"):
                w()
        assert len(st) == 3
    assert path.read_bytes() == data and _listing(tmp_path) == before


def _wal_header_store(path: Path, n: int) -> Path:
    """A closed store whose header says WAL and that has no -wal file (as a store is left when
    its writer could not switch back, e.g. while a reader held it)."""
    _make(path, n)
    con = sqlite3.connect(path)
    assert con.execute("PRAGMA journal_mode = WAL").fetchone() == ("wal",)
    con.close()
    assert _header_mode(path) == 2 and not Path(f"{path}-wal").exists()
    return path


def test_readonly_reads_of_a_wal_store_create_no_side_file(tmp_path):
    path = _wal_header_store(tmp_path / "s.sqlite", 4)
    time.sleep(0.01)
    before = _listing(tmp_path)
    assert len(load_results(path)) == 4
    assert store_info(path)["n_points"] == 4
    assert count_readable(path) == 4
    assert len(load_results(path, salvage=True)) == 4
    with ResultStore(path, readonly=True) as st:
        assert len(st) == 4
    assert _listing(tmp_path) == before  # not even a -shm created and deleted again


def test_readonly_open_sees_rows_a_live_writer_has_only_in_its_wal(tmp_path):
    path = tmp_path / "live.sqlite"
    writer = ResultStore(path, create=True)
    try:
        writer.bind("pkg.mod:cube", ["x"], 5)
        writer.write_many(_rec(i) for i in range(5))
        assert Path(f"{path}-wal").exists()
        assert load_results(path)["y"].tolist() == [float(i) ** 3 for i in range(5)]
        assert store_info(path)["n_points"] == 5
        assert count_readable(path) == 5
        with ResultStore(path, readonly=True) as st:
            assert len(st) == 5
    finally:
        writer.close()


@pytest.mark.parametrize("name", ["run#1.sqlite", "a?b.sqlite", "c%41.sqlite", "sp ace.sqlite"])
def test_uri_characters_in_a_store_name_are_part_of_the_name(tmp_path, name):
    """A '#', '?' or '%' once cut the SQLite URI short: 'run#1.sqlite' wrote a store 'run'."""
    folder = tmp_path / "d#1?%2F"
    path = folder / name
    _make(path, 2)
    assert sorted(p.name for p in folder.iterdir()) == [name]
    assert sorted(p.name for p in tmp_path.iterdir()) == [folder.name]
    assert _query(path, "SELECT COUNT(*) FROM points") == [(2,)]
    assert len(load_results(path)) == 2 and count_readable(path) == 2
    with ResultStore(path) as st:
        st.write(_rec(5))
    assert _query(path, "SELECT COUNT(*) FROM points") == [(3,)]


# ---------------------------------------------------------------------------------------------
# damage: quick_check at open, exact salvage
# ---------------------------------------------------------------------------------------------


def test_damaged_leaf_page_loses_exactly_its_rows(tmp_path, big_store):
    leaves = _leaves(big_store)
    assert sum(n for _, n in leaves) == N_BIG
    k = len(leaves) // 3
    first_lost = sum(n for _, n in leaves[:k])  # rows are x = 0, 1, ... in rowid order
    lost = set(range(first_lost, first_lost + leaves[k][1]))
    path = tmp_path / "d.sqlite"
    shutil.copy(big_store, path)
    _smash_page(path, leaves[k][0])
    before = path.read_bytes()
    expect = N_BIG - len(lost)
    assert count_readable(path) == expect
    with pytest.raises(DataError, match="is damaged") as info:
        ResultStore(path)
    assert f"{expect} point(s) are still readable" in str(info.value)
    assert f"'ipmc sweep export {path} --salvage" in str(info.value)
    with ResultStore(path, check=False) as st:  # without quick_check it opens
        rows = st.salvage()
    xs = [json.loads(r[2])["x"] for r in rows]
    assert xs == sorted(set(range(N_BIG)) - lost)  # every row of every intact page, in order
    assert [r[1] for r in rows] == xs and all(
        r[0] == _hash(int(x)) for r, x in zip(rows, xs, strict=True)
    )
    con = _ro(path)
    try:
        raw = list(_salvage_rows(con))
    finally:
        con.close()
    assert [json.loads(r[2])["x"] for r in raw] == xs  # the helper yields in rowid order
    df = load_results(path, salvage=True)
    assert df["x"].tolist() == xs and df.columns[0] == "x"
    assert (df["y"] == df["x"] ** 3).all() and df["point_hash"].is_unique
    assert path.read_bytes() == before and _fds_on(path) == []


def _index_root(path: Path) -> int:
    return _query(path, "SELECT rootpage FROM sqlite_master WHERE name = ?", (_PK_INDEX,))[0][0]


_PK_INDEX = "sqlite_autoindex_points_1"  # SQLite's name for the index of the TEXT primary key


@pytest.mark.parametrize("index_too", [False, True])
def test_damaged_rightmost_page_salvage_without_max_rowid(tmp_path, big_store, index_too):
    leaves = _leaves(big_store)
    path = tmp_path / "d.sqlite"
    shutil.copy(big_store, path)
    _smash_page(path, leaves[-1][0])
    with pytest.raises(sqlite3.DatabaseError):  # SQLite cannot find the largest rowid now
        _query(path, "SELECT MAX(rowid) FROM points")
    if index_too:  # nor can the primary-key index tell it: only the file size bounds it
        _smash_page(path, _index_root(path))
        with pytest.raises(sqlite3.DatabaseError):
            _query(path, f"SELECT MAX(rowid) FROM points INDEXED BY {_PK_INDEX}")
    assert count_readable(path) == N_BIG - leaves[-1][1]
    assert len(load_results(path, salvage=True)) == N_BIG - leaves[-1][1]


def test_damaged_rightmost_page_of_a_store_whose_rowids_grew_past_its_size(tmp_path):
    """Retried errors rewrite their rows, so rowids outgrow any bound from the file size."""
    path = tmp_path / "r.sqlite"
    with ResultStore(path, create=True) as st:
        for attempt in range(10):  # 300 points, 9 retries of all of them
            st.write_many(_rec(i, status="ok" if attempt == 9 else "error") for i in range(300))
    low, high = _query(path, "SELECT MIN(rowid), MAX(rowid) FROM points")[0]
    pages = _query(path, "PRAGMA page_count")[0][0]
    assert (low, high) == (2701, 3000) and high > 64 * pages  # SQLite: rowid = max + 1
    leaves = _leaves(path)
    _smash_page(path, leaves[-1][0])
    expect = 300 - leaves[-1][1]
    assert count_readable(path) == expect
    assert load_results(path, salvage=True)["x"].tolist() == [float(i) for i in range(expect)]


def test_salvage_of_intact_stores_at_block_edges(tmp_path):
    # reads go in blocks of 1024 rowids; the edges are where a row could be read twice or lost
    path = tmp_path / "s.sqlite"
    with ResultStore(path, create=True) as st:
        done = 0
        for n in (1, 1023, 1024, 1025, 2049):
            st.write_many(_rec(i) for i in range(done, n))
            done = n
            rows = st.salvage()
            assert [r[1] for r in rows] == list(range(n))
            assert count_readable(path) == n
    assert count_readable(path) == 2049
    assert _fds_on(path) == []


def test_salvage_skips_rows_whose_json_does_not_parse(tmp_path):
    path = _make(tmp_path / "s.sqlite", 6)
    con = sqlite3.connect(path)
    con.execute("UPDATE points SET params = 'not json' WHERE idx = 1")
    con.execute("UPDATE points SET metrics = '{' WHERE idx = 4")
    con.commit()
    con.close()
    assert count_readable(path) == 4
    assert load_results(path, salvage=True)["x"].tolist() == [0.0, 2.0, 3.0, 5.0]


def test_count_readable_of_unreadable_files_is_zero(tmp_path):
    garbage = tmp_path / "g.sqlite"
    garbage.write_bytes(store_mod._SQLITE_MAGIC + b"\xee" * 5000)
    assert count_readable(garbage) == 0
    assert count_readable(tmp_path / "missing.sqlite") == 0
    with pytest.raises(DataError, match="nothing readable in sweep store"):
        load_results(garbage, salvage=True)
    assert _fds_on(garbage) == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.sqlite"]


def _null_status(path: Path, n_null: int) -> Path:
    """Rows whose NOT NULL status is NULL (schema relaxed and restored via writable_schema)."""
    _make(path, 5)
    con = sqlite3.connect(path)
    sql = con.execute("SELECT sql FROM sqlite_master WHERE name = 'points'").fetchone()[0]
    relaxed = sql.replace("status       TEXT NOT NULL", "status       TEXT")
    assert relaxed != sql
    for text in (relaxed, None, sql):
        if text is None:
            con.execute("UPDATE points SET status = NULL WHERE idx < ?", (n_null,))
        else:
            con.execute("PRAGMA writable_schema = ON")
            con.execute("UPDATE sqlite_master SET sql = ? WHERE name = 'points'", (text,))
        con.commit()
        con.close()
        con = sqlite3.connect(path)
    con.close()
    return path


@pytest.mark.parametrize("n_null", [1, 3])
def test_quick_check_problems_are_counted_in_the_refusal(tmp_path, n_null):
    path = _null_status(tmp_path / "s.sqlite", n_null)
    found = [r[0] for r in _query(path, "PRAGMA quick_check")]
    assert found == ["NULL value in points.status"] * n_null  # SQLite's own verdict
    with pytest.raises(DataError, match="is damaged") as info:
        ResultStore(path)
    text = str(info.value)
    assert "quick_check: NULL value in points.status" in text
    assert ("more problem" in text) is (n_null > 1)
    if n_null > 1:
        assert f"and {n_null - 1} more problem(s)" in text
    assert "5 point(s) are still readable" in text


def test_quick_check_page_report_quotes_the_first_problem_and_counts_the_rest(tmp_path, big_store):
    path = tmp_path / "q.sqlite"
    shutil.copy(big_store, path)
    leaves = _leaves(path)
    first_rowid = [1 + sum(n for _, n in leaves[:k]) for k in range(len(leaves))]
    swapped = (10, 40, 70)
    with path.open("r+b") as fh:  # swap the first two cell pointers (after the 8-byte header)
        for k in swapped:
            fh.seek((leaves[k][0] - 1) * 4096 + 8)
            two = fh.read(4)
            fh.seek((leaves[k][0] - 1) * 4096 + 8)
            fh.write(two[2:] + two[:2])
    # every row is still intact, only out of order: SQLite's report, one line per page
    report = [r[0] for r in _query(path, "PRAGMA quick_check")]
    lines = [ln for r in report for ln in r.splitlines()]
    assert lines[0] == "*** in database main ***"  # a heading, not a problem
    problems = lines[1:]
    assert sorted(problems) == sorted(
        f"On tree page {leaves[k][0]} cell 0: Rowid {first_rowid[k] + 1} out of order"
        for k in swapped
    )
    with pytest.raises(DataError, match="is damaged") as info:
        ResultStore(path)
    text = str(info.value)
    assert f"(quick_check: {problems[0]} and 2 more problem(s))" in text
    assert "***" not in text and f"{N_BIG} point(s) are still readable" in text


def test_unreadable_meta_page_is_reported_as_damage(tmp_path, big_store):
    path = tmp_path / "m.sqlite"
    shutil.copy(big_store, path)
    (page,) = _query(path, "SELECT pageno FROM dbstat WHERE name = 'meta'")[0]
    _smash_page(path, page)
    with pytest.raises(DataError, match=r"is damaged \(meta table unreadable") as info:
        ResultStore(path)
    assert f"{N_BIG} point(s) are still readable" in str(info.value)


# ---------------------------------------------------------------------------------------------
# the writer lock
# ---------------------------------------------------------------------------------------------


def _locked_elsewhere(path: Path) -> bool:
    """Whether a lock is held on ``path``, asked of the kernel from a new file description."""
    fd = os.open(path, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)
    return False


_HOLDER = """
import fcntl, os, sys
fd = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT, 0o644)
fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
if sys.argv[2] == "pid":
    os.write(fd, f"{os.getpid()}\\n".encode())
print("locked", flush=True)
sys.stdin.read()
"""


@contextlib.contextmanager
def _held_by_child(lock_path: Path, write_pid: bool):
    proc = subprocess.Popen(
        [sys.executable, "-c", _HOLDER, str(lock_path), "pid" if write_pid else "-"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout.readline().strip() == "locked"
        yield proc
    finally:
        proc.kill()
        proc.wait()


def test_lock_file_holds_exactly_our_pid_and_goes_on_release(tmp_path):
    store = tmp_path / "new" / "deeper" / "s.sqlite"
    lock = StoreLock(store)
    assert lock.path == tmp_path / "new" / "deeper" / "s.sqlite.lock"
    store.parent.mkdir(parents=True)
    lock.path.write_text("123456789012345678\n")  # left by a killed run with a longer pid
    with lock as held:
        assert held is lock
        assert lock.path.read_text() == f"{os.getpid()}\n"
        assert os.stat(lock.path).st_mode & 0o777 == 0o644 & ~_umask()
        assert _locked_elsewhere(lock.path)
    assert not lock.path.exists() and _fds_on(lock.path) == []
    assert not store.exists()  # the lock never creates the store
    lock.release()  # a second release is a no-op


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@pytest.mark.parametrize("parts", [("a",), ("a", "b", "c")])
def test_lock_creates_missing_folders_and_accepts_existing_ones(tmp_path, parts):
    store = tmp_path.joinpath(*parts) / "s.sqlite"
    for _ in range(2):  # the second time the folders exist
        with StoreLock(store) as lock:
            assert lock.path.read_text() == f"{os.getpid()}\n"
    assert sorted(p.name for p in store.parent.iterdir()) == []


def test_release_without_acquire_and_after_the_file_vanished(tmp_path):
    lock = StoreLock(tmp_path / "s.sqlite")
    lock.release()  # never acquired: nothing happens, nothing is created
    assert list(tmp_path.iterdir()) == []
    lock.acquire()
    os.unlink(lock.path)  # removed behind our back
    lock.release()
    assert _fds_on(lock.path) == [] and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("write_pid", [True, False])
def test_lock_held_by_another_process_is_refused_at_once(tmp_path, write_pid):
    store = tmp_path / "s.sqlite"
    lock = StoreLock(store)
    with _held_by_child(lock.path, write_pid) as child:
        holder = str(child.pid) if write_pid else "unknown"
        t0 = time.monotonic()
        with pytest.raises(StoreBusyError, match=f"is in use by pid {holder} ") as info:
            lock.acquire()
        assert time.monotonic() - t0 < 5.0  # refused, not waited for
        assert isinstance(info.value, DataError)
        assert _fds_on(lock.path) == []  # the refused descriptor is closed
        assert lock.path.exists()  # the holder's file is not removed
    # the kernel released the killed holder's lock: the stale file is simply locked again
    with lock:
        assert lock.path.read_text() == f"{os.getpid()}\n"
        assert _locked_elsewhere(lock.path)
    assert not lock.path.exists()


def test_lock_file_unlinked_between_open_and_flock_is_not_trusted(tmp_path, monkeypatch):
    # the race: another run releases (and unlinks) the file we opened before we lock it; a
    # lock on the unlinked file would guard nothing, so the lock must be taken again
    lock = StoreLock(tmp_path / "s.sqlite")
    real = fcntl.flock
    calls = []

    def flock_after_unlink(fd, op):
        calls.append(fd)
        if len(calls) == 1:
            os.unlink(lock.path)
        return real(fd, op)

    monkeypatch.setattr(fcntl, "flock", flock_after_unlink)
    lock.acquire()
    monkeypatch.setattr(fcntl, "flock", real)
    try:
        assert len(calls) == 2
        assert lock.path.exists() and lock.path.read_text() == f"{os.getpid()}\n"
        assert _locked_elsewhere(lock.path)
        assert len(_fds_on(lock.path)) == 1  # the first descriptor was closed
    finally:
        lock.release()
    assert _fds_on(lock.path) == [] and not lock.path.exists()


# ---------------------------------------------------------------------------------------------
# the store's API
# ---------------------------------------------------------------------------------------------


def test_bind_records_function_names_and_grid_size(tmp_path):
    path = tmp_path / "s.sqlite"
    with ResultStore(path, create=True) as st:
        st.bind("pkg.mod:f", ["x", "c"])
        assert "grid_points" not in dict(_query_open(st, "SELECT key, value FROM meta"))
        st.bind("pkg.mod:f", ["d", "x", "c", "e"], 12)
        with pytest.raises(ParameterError, match="holds results of 'pkg.mod:f', not 'pkg.mod:g'"):
            st.bind("pkg.mod:g", ["x"])
    meta = dict(_query(path, "SELECT key, value FROM meta"))
    assert meta["function"] == "pkg.mod:f"
    assert json.loads(meta["parameters"]) == ["x", "c", "d", "e"]  # first order kept, new appended
    assert meta["grid_points"] == "12"
    assert store_info(path)["grid_points"] == 12


def _query_open(st: ResultStore, sql: str) -> list[tuple]:
    return st._con.execute(sql).fetchall()


def test_finished_statuses_counts_len_and_row_order(tmp_path):
    path = tmp_path / "s.sqlite"
    n = 1201  # statuses() asks in chunks of 500: three chunks, the last one partial
    status = {i: ("error" if i % 3 == 0 else "fell" if i % 3 == 1 else "ok") for i in range(n)}
    with ResultStore(path, create=True) as st:
        st.write_many(_rec(i, status=status[i]) for i in range(n))
        hashes = [_hash(i) for i in range(n)]
        assert st.statuses([*hashes, "absent"]) == {_hash(i): status[i] for i in range(n)}
        assert st.statuses([]) == {}
        assert len(st) == n
        expect = {s: sum(1 for v in status.values() if v == s) for s in ("error", "fell", "ok")}
        assert st.counts() == expect and list(st.counts()) == ["error", "fell", "ok"]
        assert st.finished() == set(hashes)
        assert st.finished(retry_errors=True) == {
            _hash(i) for i in range(n) if status[i] != "error"
        }
        assert st.hashes_with_status("fell") == {_hash(i) for i in range(n) if status[i] == "fell"}
        st.write(PointRecord(point_hash="0dup", idx=5, params={}, metrics={}, status="ok"))
        order = [r[0] for r in st.rows()]
    by_sql = [r[0] for r in _query(path, "SELECT point_hash FROM points ORDER BY idx, point_hash")]
    assert order == by_sql and order.index("0dup") == order.index(_hash(5)) - (_hash(5) > "0dup")


def test_reindex_puts_the_grid_first_and_other_points_after(tmp_path):
    path = tmp_path / "s.sqlite"
    with ResultStore(path, create=True) as st:
        st.write_many(_rec(i) for i in range(4))  # idx 0..3
        st.reindex([_hash(3), _hash(2)])
        assert [r[0] for r in st.rows()] == [_hash(3), _hash(2), _hash(0), _hash(1)]
        st.reindex_stream(iter([_hash(1), _hash(0)]), 2)
        assert [r[0] for r in st.rows()] == [_hash(1), _hash(0), _hash(3), _hash(2)]
    idx = dict(_query(path, "SELECT point_hash, idx FROM points"))
    assert idx[_hash(1)] == 0 and idx[_hash(0)] == 1 and min(idx[_hash(3)], idx[_hash(2)]) >= 2


def test_reindex_stream_numbers_across_blocks(tmp_path):
    n = 10_001  # the stream is applied in blocks of 10 000 hashes
    path = tmp_path / "s.sqlite"
    with ResultStore(path, create=True) as st:
        st.write_many(
            PointRecord(point_hash=f"{i:06d}", idx=0, params={}, metrics={}, status="ok")
            for i in range(n)
        )
        st.reindex_stream((f"{i:06d}" for i in reversed(range(n))), n)
    got = dict(_query(path, "SELECT point_hash, idx FROM points"))
    assert got == {f"{i:06d}": n - 1 - i for i in range(n)}


def test_set_meta_stores_strings(tmp_path):
    path = tmp_path / "s.sqlite"
    with ResultStore(path, create=True) as st:
        st.set_meta(grid_fingerprint="abc", count=3)
        st.set_meta(grid_fingerprint="def")
    meta = dict(_query(path, "SELECT key, value FROM meta"))
    assert meta["grid_fingerprint"] == "def" and meta["count"] == "3"


def test_load_results_columns_and_values(tmp_path):
    path = tmp_path / "s.sqlite"
    with ResultStore(path, create=True) as st:
        st.bind("pkg.mod:f", ["b", "a"])
        st.write(
            PointRecord(
                point_hash="h1",
                idx=1,
                params={"a": 1, "b": 2, "extra": 5},
                metrics={"m2": 1.0},
                status="ok",
            )
        )
        st.write(
            PointRecord(
                point_hash="h0",
                idx=0,
                params={"a": 3, "b": 4},
                metrics={"m1": 2.0, "m2": 3.0},
                status="error",
                error="E",
                traceback="TB",
                duration_s=0.5,
                ipmc_version="1.2",
            )
        )
    fixed = ["status", "error", "duration_s", "ipmc_version", "point_hash", "finished_utc"]
    df = load_results(path)
    assert list(df.columns) == ["b", "a", "extra", "m1", "m2", *fixed]
    assert df["point_hash"].tolist() == ["h0", "h1"]  # grid order
    assert df["a"].tolist() == [3, 1] and df["m2"].tolist() == [3.0, 1.0]
    assert math.isnan(df.loc[1, "m1"]) and math.isnan(df.loc[0, "extra"])
    assert df.loc[0, ["status", "error", "duration_s", "ipmc_version"]].tolist() == [
        "error",
        "E",
        0.5,
        "1.2",
    ]
    tb = load_results(path, traceback=True)
    assert list(tb.columns) == [*df.columns, "traceback"] and tb["traceback"].tolist() == ["TB", ""]
    pd.testing.assert_frame_equal(load_results(path, salvage=True), df)  # same columns, order
    pd.testing.assert_frame_equal(load_results(path, salvage=True, traceback=True), tb)


def test_store_info_against_sqlite_aggregates(tmp_path):
    path = tmp_path / "s.sqlite"
    with ResultStore(path, create=True) as st:
        st.bind("pkg.mod:f", ["x"])
        st.write_many(
            _rec(i, status="ok" if i % 2 else "fell", duration_s=0.25 * i) for i in range(6)
        )
    info = store_info(path)
    meta = dict(_query(path, "SELECT key, value FROM meta"))
    (total, compute, last) = _query(
        path, "SELECT COUNT(*), SUM(duration_s), MAX(finished_utc) FROM points"
    )[0]
    assert info == {
        "store": str(path),
        "function": "pkg.mod:f",
        "parameters": ["x"],
        "created_utc": meta["created_utc"],
        "last_finished_utc": last,
        "n_points": total,
        "grid_points": None,
        "counts": {"fell": 3, "ok": 3},
        "compute_s": compute,
    }
    assert compute == pytest.approx(0.25 * 15) and isinstance(info["n_points"], int)
    empty = _make(tmp_path / "e.sqlite", 0, bind=False)
    assert store_info(empty)["compute_s"] == 0.0 and store_info(empty)["parameters"] == []


def test_csv_export_read_back_with_the_csv_module(tmp_path, monkeypatch):
    path = _make(tmp_path / "s.sqlite", 3)
    out = tmp_path / "new" / "dir" / "o.csv"
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # CSV needs no pyarrow
    assert export_csv(path, out) == out
    with out.open(newline="") as fh:
        got = list(csv.DictReader(fh))
    assert [float(r["y"]) for r in got] == [0.0, 1.0, 8.0] and got[0]["status"] == "ok"
    with pytest.raises(DataError, match="is a directory; give a file name"):
        export_csv(path, tmp_path / "new")
    with pytest.raises(MissingDependencyError, match="needs pyarrow"):
        export_parquet(path, tmp_path / "o.parquet")
    with pytest.raises(MissingDependencyError, match="needs pyarrow"):
        store_mod._write_table(pd.DataFrame(), tmp_path / "o.parquet", "parquet")
    assert not (tmp_path / "o.parquet").exists()


def test_parquet_export_read_back_with_pyarrow(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet", reason="pyarrow not installed (extra 'parquet')")
    path = _make(tmp_path / "s.sqlite", 3)
    out = export_parquet(path, tmp_path / "p" / "o.parquet", traceback=True)
    table = pq.read_table(out).to_pydict()
    assert table["y"] == [0.0, 1.0, 8.0] and table["traceback"] == ["", "", ""]
    with pytest.raises(DataError, match="is a directory"):
        export_parquet(path, tmp_path / "p")


def test_reserved_names_are_refused_by_name():
    _check_names_free(["x", "duration", "stat"])  # near misses are free
    for name in RESERVED_COLUMNS:
        with pytest.raises(ParameterError, match=f"parameter name.s. '{name}' are reserved"):
            _check_names_free(["x", name])
    with pytest.raises(ParameterError, match="'status', 'error' are reserved"):
        _check_names_free(["status", "x", "error"])


def test_docstring_examples():
    res = doctest.testmod(store_mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert res.failed == 0 and res.attempted > 20, res
