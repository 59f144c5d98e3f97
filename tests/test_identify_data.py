"""Tests of excitation signals, metrics, IOData + loaders and model files (ipmc.identify).

References: hand-computed metric values; properties of maximum-length sequences (2^(r−1)
ones per period, two-valued autocorrelation); scipy.io / pandas round trips.
"""

from __future__ import annotations

import json

import control
import numpy as np
import pandas as pd
import pytest
import scipy.io

from ipmc.errors import DataError, ParameterError
from ipmc.identify import (
    IOData,
    fit_percent,
    load_csv,
    load_mat,
    load_model,
    mse,
    multilevel,
    multisine,
    prbs,
    save_model,
    square,
    step,
    vaf,
)

# -- signals -------------------------------------------------------------------------------


@pytest.mark.parametrize("r", [5, 7, 10])
def test_prbs_is_a_maximum_length_sequence(r):
    n = 2**r - 1
    x = prbs(n, register=r, seed=3)
    assert int((x > 0).sum()) == 2 ** (r - 1)
    # Circular autocorrelation of an m-sequence: n at lag 0, −1 elsewhere.
    ac = np.array([np.dot(x, np.roll(x, k)) for k in range(n)])
    assert ac[0] == n
    np.testing.assert_array_equal(ac[1:], -1.0)


def test_prbs_hold_seed_and_amplitude():
    x = prbs(1000, hold=10, amplitude=2.5, seed=1)
    assert x.size == 1000 and set(np.unique(x)) == {-2.5, 2.5}
    assert np.all(x.reshape(100, 10) == x.reshape(100, 10)[:, :1])
    np.testing.assert_array_equal(x, prbs(1000, hold=10, amplitude=2.5, seed=1))
    assert not np.array_equal(x, prbs(1000, hold=10, amplitude=2.5, seed=2))
    with pytest.raises(ParameterError):
        prbs(100, hold=0)


def test_multilevel_uniform_and_levels():
    x = multilevel(100_000, hold=1, low=-2.0, high=2.0, seed=0)
    assert x.mean() == pytest.approx(0.0, abs=0.02)
    assert x.var() == pytest.approx(16 / 12, rel=0.02)  # uniform on [−2, 2]
    y = multilevel(500, hold=5, levels=5, seed=0)
    assert set(np.unique(y)) <= {-1.0, -0.5, 0.0, 0.5, 1.0}
    with pytest.raises(ParameterError, match="must exceed"):
        multilevel(10, low=1.0, high=1.0)


def test_step_square_multisine():
    t = np.arange(0, 2, 0.25)
    assert step(t, 2.0, t0=1.0).tolist() == [0, 0, 0, 0, 2, 2, 2, 2]
    sq = square(t, 1.0, period=1.0)
    assert sq.tolist() == [1, 1, -1, -1, 1, 1, -1, -1]
    tt = np.arange(10_000) * 1e-3
    ms = multisine(tt, [1.0, 3.0], 1.0, phases="random", seed=4)
    spec = np.abs(np.fft.rfft(ms))
    f = np.fft.rfftfreq(tt.size, 1e-3)
    top = sorted(f[np.argsort(spec)[-2:]])
    assert top == pytest.approx([1.0, 3.0])
    with pytest.raises(ParameterError):
        multisine(tt, [1.0], phases="zero")
    with pytest.raises(ParameterError):
        square(t, period=0.0)


# -- metrics -------------------------------------------------------------------------------


def test_metrics_hand_values():
    y = np.array([1.0, 2.0, 3.0, 4.0])
    yh = np.array([1.0, 2.0, 3.0, 5.0])
    # ‖y − ȳ‖ = √5, ‖e‖ = 1 → fit = 100(1 − 1/√5)
    assert fit_percent(y, yh) == pytest.approx(100 * (1 - 1 / np.sqrt(5)))
    assert mse(y, yh) == pytest.approx(0.25)
    # var(e) = 3/16, var(y) = 5/4
    assert vaf(y, yh) == pytest.approx(100 * (1 - (3 / 16) / (5 / 4)))
    two = fit_percent(np.c_[y, 2 * y], np.c_[yh, 2 * y])
    assert two.shape == (2,) and two[1] == 100.0
    with pytest.raises(DataError, match="constant"):
        fit_percent(np.ones(4), yh)
    with pytest.raises(DataError, match="shape"):
        mse(y, yh[:3])


# -- IOData --------------------------------------------------------------------------------


def test_iodata_validation_messages():
    u = np.sin(np.arange(100) * 0.1)
    with pytest.raises(DataError, match="sample 5 of column 0"):
        IOData.from_arrays(u=np.where(np.arange(100) == 5, np.nan, u), y=u, dt=0.01)
    with pytest.raises(DataError, match="samples but time has"):
        IOData.from_arrays(u=u, y=u[:-2], dt=0.01)
    t = np.arange(100) * 0.01
    t2 = t.copy()
    t2[50:] += 0.003
    with pytest.raises(DataError, match="not uniformly sampled: step 49"):
        IOData.from_arrays(u=u, y=u, time=t2)
    t3 = t.copy()
    t3[10] = t3[9]
    with pytest.raises(DataError, match="strictly increasing"):
        IOData.from_arrays(u=u, y=u, time=t3)
    with pytest.raises(ParameterError, match="time"):
        IOData.from_arrays(u=u, y=u)
    d = IOData.from_arrays(u=u, y=u, time=t, input_names="v", output_names="y_m")
    assert d.dt == pytest.approx(0.01) and d.input_names == ("v",)
    with pytest.raises(DataError, match="horizon = 30 needs at least"):
        d.check_horizon(30)
    est, val = d.split(0.6)
    assert est.n_samples == 60 and val.n_samples == 40 and val.time[0] == 0.0
    assert list(d.to_pandas().columns) == ["time_s", "v", "y_m"]
    assert d.summary()["duration_s"] == pytest.approx(0.99)


def test_csv_loader(tmp_path):
    t = np.arange(200) * 1e-3
    df = pd.DataFrame({"time_s": t, "voltage_v": np.sign(np.sin(t * 50)), "y_m": np.cos(t)})
    p = tmp_path / "data.csv"
    df.to_csv(p, index=False)
    d = load_csv(p, input="voltage_v", output="y_m")
    assert d.n_samples == 200 and d.dt == pytest.approx(1e-3)
    np.testing.assert_array_equal(d.u[:, 0], df["voltage_v"].to_numpy())
    with pytest.raises(DataError, match=r"column\(s\) \['force'\] not in data.csv"):
        load_csv(p, input="force", output="y_m")
    with pytest.raises(DataError, match="does not exist"):
        load_csv(tmp_path / "nope.csv", input="a", output="b")
    df.drop(columns="time_s").to_csv(tmp_path / "nt.csv", index=False)
    with pytest.raises(DataError, match="no time column"):
        load_csv(tmp_path / "nt.csv", input="voltage_v", output="y_m")
    assert load_csv(tmp_path / "nt.csv", input="voltage_v", output="y_m", dt=0.5).dt == 0.5
    df.assign(y_m="x").to_csv(tmp_path / "bad.csv", index=False)
    with pytest.raises(DataError, match="not numeric"):
        load_csv(tmp_path / "bad.csv", input="voltage_v", output="y_m")


def test_mat_loader(tmp_path):
    p = tmp_path / "d.mat"
    scipy.io.savemat(p, {"v": np.arange(50.0), "y": np.arange(50.0) ** 2, "t": np.arange(50) * 0.1})
    d = load_mat(p, input="v", output="y", time="t")
    assert d.n_samples == 50 and d.dt == pytest.approx(0.1)
    np.testing.assert_array_equal(d.y[:, 0], np.arange(50.0) ** 2)
    with pytest.raises(DataError, match="variable 'w' not in d.mat"):
        load_mat(p, input="w", output="y", dt=0.1)
    (tmp_path / "x.mat").write_bytes(b"not a mat file at all")
    with pytest.raises(DataError, match="cannot read"):
        load_mat(tmp_path / "x.mat", input="v", output="y", dt=0.1)


# -- model files ---------------------------------------------------------------------------


def test_model_json_roundtrip_exact(tmp_path):
    import ipmc

    P2 = control.tf([-3.49e3, -1.23e6, -3.81e6], [1, 7.19, 6.49e4, 4.14e5, 1.33e6])
    sysd = control.ss([[0.9, 0.1], [0.0, 0.8]], [[1.0], [0.5]], [[1.0, 0.0]], [[0.0]], 1e-3)
    p = save_model(tmp_path / "m.json", {"P2": P2, "G": sysd}, provenance={"data": "x.csv"})
    doc = json.loads(p.read_text())
    assert doc["ipmc_version"] == ipmc.__version__ and doc["format"] == "ipmc-model"
    m = load_model(p)
    assert m.provenance == {"data": "x.csv"}
    np.testing.assert_array_equal(np.squeeze(m["P2"].num[0][0]), np.squeeze(P2.num[0][0]))
    np.testing.assert_array_equal(np.squeeze(m["P2"].den[0][0]), np.squeeze(P2.den[0][0]))
    assert m["P2"].dt == 0
    np.testing.assert_array_equal(m["G"].A, sysd.A)
    assert m["G"].dt == 1e-3
    with pytest.raises(ParameterError, match="not in file"):
        m["P1"]
    (tmp_path / "bad.json").write_text('{"format": "other"}')
    with pytest.raises(DataError, match="not an ipmc model file"):
        load_model(tmp_path / "bad.json")
    (tmp_path / "bad2.json").write_text("{")
    with pytest.raises(DataError, match="not valid JSON"):
        load_model(tmp_path / "bad2.json")


@pytest.mark.parametrize(
    "module",
    [
        "metrics",
        "signals",
        "subspace",
        "convert",
        "data",
        "io",
        "hammerstein",
        "procedure",
        "__init__",
    ],
)
def test_docstring_examples(module):
    # The Examples sections are executable documentation; run them.
    import doctest
    import importlib

    mod = importlib.import_module("ipmc.identify" + ("" if module == "__init__" else f".{module}"))
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover
        import contextlib

        threadpool_limits = lambda n: contextlib.nullcontext()  # noqa: E731
    with threadpool_limits(1):
        res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS)
    assert res.attempted > 0 and res.failed == 0


def test_load_mat_refuses_v73_hdf5_files(tmp_path):
    # A MATLAB v7.3 header: 116 bytes of text, 8 bytes subsystem offset, version 0x0200, 'IM'.
    path = tmp_path / "v73.mat"
    header = b"MATLAB 7.3 MAT-file, Platform: GLNXA64".ljust(116, b" ") + bytes(8) + b"\x00\x02IM"
    path.write_bytes(header + bytes(512))
    from ipmc.identify import load_mat

    with pytest.raises(DataError, match="v7.3"):
        load_mat(path, input="v", output="y", dt=1.0)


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
