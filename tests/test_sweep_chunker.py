"""The executors' chunk sizing (ipmc.sweep.executors._Chunker): guided self-scheduling."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from ipmc.sweep.executors import _Chunker
from ipmc.sweep.store import PointRecord


def _rec(d: float) -> PointRecord:
    return PointRecord(point_hash="h", idx=0, params={}, metrics={}, status="ok", duration_s=d)


@settings(max_examples=60, deadline=None)
@given(
    n_total=st.integers(1, 5000),
    workers=st.integers(1, 8),
    point_s=st.floats(1e-6, 1.0),
    target_s=st.floats(0.01, 1.0),
)
def test_chunks_cover_every_point_once_and_shrink_as_the_grid_runs_out(
    n_total, workers, point_s, target_s
):
    c = _Chunker(iter(range(n_total)), n_workers=workers, n_total=n_total, target_s=target_s)
    chunks, issued = [], 0
    while chunk := c.next():
        remaining = n_total - issued
        # guided self-scheduling: never more than remaining / (2 workers) points, except one
        assert len(chunk) <= max(1, remaining // (2 * workers))
        assert len(chunk) <= max(1, -(-n_total // (4 * workers)))  # the spread cap
        chunks.append(chunk)
        issued += len(chunk)
        c.observe([_rec(point_s)] * len(chunk))
    # every point exactly once, in order
    assert [p for ch in chunks for p in ch] == list(range(n_total))
    # the tail: the last 2·workers points go out one per chunk
    tail = min(n_total, 2 * workers)
    assert all(len(ch) == 1 for ch in chunks[-tail:])


def test_fixed_batch_ignores_the_remaining_work():
    c = _Chunker(iter(range(10)), n_workers=2, n_total=10, batch=4)
    assert [len(ch) for ch in iter(c.next, [])] == [4, 4, 2]
