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
