"""Loaders and detrending of issue 13 (``load_table``, ``detrend_arrays``, ``IOData.detrend``).

Fast on purpose (tools/mutate.toml runs them for every mutant of identify/data.py). References:
the numbers written to each file, ``numpy.mean`` and ``numpy.polyfit`` for the removed levels.
"""

from __future__ import annotations

import numpy as np
import pytest

from ipmc.errors import DataError, ParameterError
from ipmc.identify import IOData
from ipmc.identify.data import detrend_arrays


def test_detrend_arrays_mean_linear_none():
    t = np.arange(50.0)
    x = np.column_stack([2.0 + 0.3 * t + np.sin(t), -5.0 + np.cos(0.2 * t)])
    d, off = detrend_arrays(x, "mean")
    np.testing.assert_allclose(d, x - x.mean(axis=0), atol=1e-12)
    np.testing.assert_allclose(off, x.mean(axis=0), rtol=1e-14)
    d, off = detrend_arrays(x, "linear")
    for j in range(2):
        line = np.polyval(np.polyfit(t, x[:, j], 1), t)
        np.testing.assert_allclose(d[:, j], x[:, j] - line, atol=1e-10)
    # the reported level is the line's value at mid-record (= the mean for a fitted line)
    np.testing.assert_allclose(off, x.mean(axis=0), rtol=1e-12)
    d, off = detrend_arrays(x, "none")
    np.testing.assert_array_equal(d, x)
    np.testing.assert_array_equal(off, np.zeros(2))
    with pytest.raises(ParameterError, match="detrend"):
        detrend_arrays(x, "cubic")


def test_iodata_detrend_returns_a_new_record_and_the_offsets():
    t = np.arange(200.0)
    rec = IOData.from_arrays(u=3.0 + np.sin(t), y=np.c_[10.0 + 0.01 * t, -1.0 + np.cos(t)], dt=0.5)
    new, off = rec.detrend("mean")
    np.testing.assert_allclose(new.u[:, 0], rec.u[:, 0] - rec.u[:, 0].mean(), atol=1e-12)
    np.testing.assert_allclose(new.y, rec.y - rec.y.mean(axis=0), atol=1e-12)
    assert off["u_offset"] == pytest.approx([rec.u[:, 0].mean()], rel=1e-14)
    assert off["y_offset"] == pytest.approx(list(rec.y.mean(axis=0)), rel=1e-14)
    assert new.dt == 0.5 and new.n_samples == 200
    np.testing.assert_array_equal(rec.u[:, 0], 3.0 + np.sin(t))  # the original is untouched


# --- load_table (issue 13): every format rule pinned down by the numbers written to the file ---


def _load_table(path, **kw):
    from ipmc.identify import load_table

    return load_table(path, **kw)


def test_load_table_comments_and_blank_lines_before_the_header(tmp_path):
    # A comment line without commas first: the separator and the header must be found on the
    # first data line (a comma table read as whitespace-separated would have one column).
    p = tmp_path / "log.csv"
    p.write_text(
        "# logger v2 export\n\n  \nt,volts,disp\n0.0,1.5,-2.0\n0.1,2.5,-3.0\n0.2,3.5,-4.0\n"
    )
    r = _load_table(p, input="volts", output="disp", time="t")
    np.testing.assert_array_equal(r.u[:, 0], [1.5, 2.5, 3.5])
    np.testing.assert_array_equal(r.y[:, 0], [-2.0, -3.0, -4.0])
    assert r.dt == pytest.approx(0.1)


def test_load_table_headerless_after_a_comment_keeps_every_row(tmp_path):
    # "# time voltage" is not a header: the first numeric line is data (3 rows, not 2).
    p = tmp_path / "d.dat"
    p.write_text("# time voltage\n1 10\n2 20\n3 30\n")
    r = _load_table(p, input=0, output=1, dt=1.0)
    assert r.n_samples == 3
    np.testing.assert_array_equal(r.y[:, 0], [10.0, 20.0, 30.0])


def test_load_table_header_detection_and_separators(tmp_path):
    semi = tmp_path / "s.csv"
    semi.write_text("a;b\n1;4\n2;5\n3;6\n")
    r = _load_table(semi, input="a", output="b", dt=2.0)
    np.testing.assert_array_equal(r.u[:, 0], [1.0, 2.0, 3.0])
    assert r.input_names == ("a",) and r.dt == 2.0
    # a header whose first token is numeric-looking but another is not is still a header
    mixed = tmp_path / "m.csv"
    mixed.write_text("1,y\n7,8\n9,10\n11,12\n")
    r = _load_table(mixed, input="1", output="y", dt=1.0)
    np.testing.assert_array_equal(r.u[:, 0], [7.0, 9.0, 11.0])
    # an all-numeric first line is data; columns are then named by index
    num = tmp_path / "n.csv"
    num.write_text("7,8\n9,10\n11,12\n")
    r = _load_table(num, input=0, output="1", dt=1.0)
    np.testing.assert_array_equal(r.y[:, 0], [8.0, 10.0, 12.0])
    assert r.input_names == ("0",) and r.output_names == ("1",)


def test_load_table_trailing_separator_columns_dropped(tmp_path):
    # 'V1,V2,' makes pandas add an empty third column: dropped, so index 2 is out of range
    p = tmp_path / "t.csv"
    p.write_text("V1,V2,\n1,2,\n3,4,\n5,6,\n")
    r = _load_table(p, input=0, output=1, dt=1.0)
    np.testing.assert_array_equal(r.u[:, 0], [1.0, 3.0, 5.0])
    with pytest.raises(DataError, match=r"index 2 is out of range .* \(2 columns, indices 0 … 1\)"):
        _load_table(p, input=2, output=1, dt=1.0)
    q = tmp_path / "q.dat"
    q.write_text("1 2 \n3 4 \n5 6 \n")
    with pytest.raises(DataError, match="2 columns"):
        _load_table(q, input=0, output=2, dt=1.0)


def test_load_table_several_columns_time_by_index_and_errors(tmp_path):
    p = tmp_path / "w.dat"
    p.write_text("".join(f"{0.5 * k} {k} {2 * k} {3 * k}\n" for k in range(5)))
    r = _load_table(p, input=[1, "2"], output=[3], time=0)
    np.testing.assert_array_equal(r.u, np.column_stack([np.arange(5.0), 2 * np.arange(5.0)]))
    assert r.dt == pytest.approx(0.5) and r.y.shape == (5, 1)
    with pytest.raises(DataError, match="input column index -1 is out of range"):
        _load_table(p, input="-1", output=3, dt=1.0)
    with pytest.raises(
        DataError, match=r"output column 'disp' not in w.dat; available: \['0', '1', '2', '3'\]"
    ):
        _load_table(p, input=1, output="disp", dt=1.0)
    with pytest.raises(DataError, match="no time column"):
        _load_table(p, input=1, output=2)
    with pytest.raises(DataError, match="does not exist"):
        _load_table(tmp_path / "none.dat", input=0, output=1, dt=1.0)
    gap = tmp_path / "g.csv"
    gap.write_text("time_s,u,y\n0,1,2\n1,,3\n2,5,6\n")
    with pytest.raises(DataError, match=r"column 'u' of g.csv .* data row 2 of 3"):
        _load_table(gap, input="u", output="y")
    # a default time_s column is used (and checked) without time=
    ok = tmp_path / "ok.csv"
    ok.write_text("time_s,u,y\n0,1,2\n0.25,3,4\n0.5,5,6\n")
    assert _load_table(ok, input="u", output="y").dt == pytest.approx(0.25)


def test_load_table_accepts_a_str_path_and_strips_header_names(tmp_path):
    p = tmp_path / "sp.csv"
    p.write_text("t , volts ,disp\n0,1,2\n1,3,4\n2,5,6\n")
    r = _load_table(str(p), input="volts", output="disp", time="t")
    assert r.input_names == ("volts",) and r.output_names == ("disp",)
    np.testing.assert_array_equal(r.y[:, 0], [2.0, 4.0, 6.0])
