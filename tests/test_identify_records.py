"""Issue 13 on synthetic data: stability, detrending, MIMO scaling, loaders, the blockwise fit,
the free-response truncation, the identify CLI (orders 1, 2, a pure gain) and bad input.

References: analytic models (first-order and second-order recursions run by
``scipy.signal.lfilter`` / ``dlsim``), SLICOT IB01 through ``ctrlsys`` on the same data,
numpy's dense least squares on the explicit regressor, and explicit loops for the powers.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import scipy.signal as sps

from _cli_inprocess import cli as _cli
from ipmc.errors import DataError
from ipmc.identify import IOData, _sim, load_model, load_table, n4sid, prbs, save_model

pytestmark = pytest.mark.usefixtures("one_blas_thread")


def unstable_record(n=1500, seed=0):
    # y[k] = 1.004 y[k-1] + u[k-1]: an open-loop unstable pole at z = 1.004.
    u = np.random.default_rng(seed).standard_normal(n)
    return u, sps.lfilter([0.0, 1.0], [1.0, -1.004], u)


def test_unstable_pole_kept_by_default_and_reflected_on_request():
    u, y = unstable_record()
    keep = n4sid(u, y, 1.0, order=1, horizon=10)
    assert keep.model.A[0, 0] == pytest.approx(1.004, abs=1e-9)
    assert keep.reflected_poles == 0 and not keep.stability_enforced
    forced = n4sid(u, y, 1.0, order=1, horizon=10, enforce_stability=True)
    assert forced.model.A[0, 0] == pytest.approx(1 / 1.004, abs=1e-9)  # λ → 1/λ̄
    assert forced.reflected_poles == 1 and "reflected" in forced.order_reason
    assert keep.fit_percent == pytest.approx(100.0, abs=1e-6)
    assert forced.fit_percent < 99.0


def test_detrend_linear_removes_the_line_and_reports_the_level():
    t = np.arange(400.0)
    u = np.sin(0.1 * t) + 3.0 + 0.01 * t
    y = np.cos(0.05 * t) - 7.0 + 0.002 * t
    rec = IOData.from_arrays(u=u, y=y, dt=1.0)
    r, off = rec.detrend("linear")
    # The removed line is the least-squares line (numpy.polyfit, degree 1).
    for x, xd in ((u, r.u[:, 0]), (y, r.y[:, 0])):
        line = np.polyval(np.polyfit(t, x, 1), t)
        np.testing.assert_allclose(xd, x - line, atol=1e-9)
    assert off["u_offset"][0] == pytest.approx(u.mean(), rel=1e-12)
    assert off["y_offset"][0] == pytest.approx(y.mean(), rel=1e-12)
    with pytest.raises(Exception, match="detrend"):
        rec.detrend("quadratic")


def test_detrended_identification_equals_identifying_centred_data():
    u = prbs(3000, hold=3, seed=1) + 5.0
    y = sps.lfilter([0.0, 0.3], [1.0, -0.9], u - 5.0) + 98.0
    a = n4sid(u, y, 1.0, order=1, horizon=10, detrend="mean")
    b = n4sid(u - u.mean(), y - y.mean(), 1.0, order=1, horizon=10)
    np.testing.assert_allclose(a.model.A, b.model.A, rtol=1e-12)
    np.testing.assert_allclose(a.simulate(u) - a.y_offset, b.simulate(u - u.mean()), atol=1e-9)
    assert a.summary()["y_offset"] == [pytest.approx(y.mean())]


def mimo_record(n, seed):
    # A 2×2 plant (order 4) whose outputs differ by four orders of magnitude in scale.
    plant = np.random.default_rng(42)  # the same plant for every record
    A = np.diag([0.95, 0.8, 0.6, -0.3])
    A[0, 1] = 0.2
    B = plant.standard_normal((4, 2))
    C = plant.standard_normal((2, 4)) * np.array([[1.0], [1e4]])
    rng = np.random.default_rng(seed)
    u = np.column_stack([prbs(n, hold=2, seed=seed + 1), prbs(n, hold=3, seed=seed + 2)])
    _, y0, _ = sps.dlsim((A, B, C, np.zeros((2, 2)), 1.0), u)
    y = y0 + 0.1 * y0.std(axis=0) * rng.standard_normal(y0.shape)
    return u, y


def test_mimo_outputs_of_very_different_scales_match_slicot():
    # Issue 13's MIMO gap: per-channel scaling changed the MOESP subspace. Reference: SLICOT IB01
    # on the same data, validation fit per output on fresh data, orders 2–8.
    pytest.importorskip("ctrlsys")
    from ipmc.identify._slicot import moesp

    u, y = mimo_record(3000, 3)
    uv, yv = mimo_record(3000, 4)
    for n in range(2, 9):
        res = n4sid(u, y, 1.0, order=n, horizon=20)
        A, B, C, D, _ = moesp(u, y, 20, n)
        _, ys, _ = sps.dlsim((A, B, C, D, 1.0), uv)
        f_s = 100 * (1 - np.linalg.norm(yv - ys, axis=0) / np.linalg.norm(yv - yv.mean(0), axis=0))
        f_i = np.asarray(res.compare(uv, yv, initial="zero")[0])
        if max(abs(np.linalg.eigvals(A))) < 1 and max(abs(np.linalg.eigvals(res.model.A))) < 1:
            np.testing.assert_allclose(f_i, f_s, atol=0.5)
    # at the true order both outputs are fitted close to the noise level (10 % output noise)
    f4 = n4sid(u, y, 1.0, order=4, horizon=20).compare(uv, yv, initial="zero")[0]
    assert np.all(f4 > 85)


def test_blockwise_fit_equals_dense_least_squares():
    rng = np.random.default_rng(5)
    A = np.array([[0.9, 0.3, 0.0], [-0.3, 0.9, 0.0], [0.0, 0.0, 0.5]])
    C = rng.standard_normal((2, 3))
    u = rng.standard_normal((5000, 2))
    y = rng.standard_normal((5000, 2))
    B, D, x0 = _sim.fit_bdx0(A, C, u, y, True, chunk=700)  # 8 blocks
    Phi = _sim.output_regressors(A, C, u, feedthrough=True)
    theta = np.linalg.lstsq(Phi, y.T.reshape(-1), rcond=None)[0]
    np.testing.assert_allclose(np.r_[B.ravel("F"), D.ravel("F"), x0], theta, rtol=1e-9, atol=1e-12)


def test_direct_regressor_equals_the_modal_one_and_the_fits_agree(monkeypatch):
    # The short-record regressor (the state recursion, ipmc.identify._kernels) against the
    # modal form of output_regressors, a second method: a complex pair, a real mode and a
    # fast mode (0.05ᵗ falls below 1e-300 within the record: the free response stops there).
    from ipmc.identify._kernels import regressor_direct

    rng = np.random.default_rng(8)
    A = np.array([[0.9, 0.3, 0.0, 0.0], [-0.3, 0.9, 0.0, 0.0], [0.0, 0.0, 0.5, 0.0]])
    A = np.vstack([A, [0.0, 0.0, 0.0, 0.05]])
    C = rng.standard_normal((2, 4))
    u = rng.standard_normal((900, 3))
    y = rng.standard_normal((900, 2))
    for ft in (False, True):
        direct = regressor_direct(A, C, u, ft, True)
        modal = _sim.output_regressors(A, C, u, feedthrough=ft)
        np.testing.assert_allclose(direct, modal, rtol=0, atol=1e-12 * np.abs(modal).max())
    # fit_bdx0 on the direct path (forced: N·m·n³ = 1.7e5 is above its default bound) and on
    # the blockwise modal one: the same least-squares solution
    blockwise = _sim.fit_bdx0(A, C, u, y, True, chunk=400)
    monkeypatch.setattr(_sim, "DIRECT_REGRESSOR_WORK", 10**6)
    direct = _sim.fit_bdx0(A, C, u, y, True)
    for a, b in zip(direct, blockwise, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)


def test_free_response_is_truncated_without_subnormals():
    # Issue 13: 0.9·e^{±0.3j} over 87 381 samples used to leave 145 258 subnormal entries.
    lam = np.array([0.9 * np.exp(0.3j), 0.9 * np.exp(-0.3j)])
    from ipmc._lti import powers

    P = powers(lam, 87_381)
    assert P.shape[0] < 500  # 0.9^k < 1e-18 after 394 samples
    assert not np.any((P != 0) & (np.abs(P) < np.finfo(float).tiny))
    k = np.arange(P.shape[0])
    np.testing.assert_allclose(P, lam[None, :] ** k[:, None], rtol=1e-10, atol=1e-300)
    # dsim with x0 = an explicit state recursion (loop), all 2000 samples
    A = np.array([[0.9 * np.cos(0.3), -0.9 * np.sin(0.3)], [0.9 * np.sin(0.3), 0.9 * np.cos(0.3)]])
    x, out = np.array([1.0, -2.0]), []
    for _ in range(2000):
        out.append(x[0])
        x = A @ x
    y = _sim.dsim(
        A, np.zeros((2, 1)), np.array([[1.0, 0.0]]), np.zeros((1, 1)), np.zeros(2000), [1.0, -2.0]
    )
    np.testing.assert_allclose(y[:, 0], out, atol=1e-15)


def test_load_table_formats(tmp_path):
    u = np.arange(6.0)
    y = u**2
    ws = tmp_path / "a.dat"
    ws.write_text("".join(f"  {a:.7e}\t {b:.7e}\t\n" for a, b in zip(u, y, strict=True)))
    r = load_table(ws, input=0, output="1", dt=0.5)
    np.testing.assert_array_equal(r.y[:, 0], y)
    assert r.dt == 0.5
    cs = tmp_path / "b.csv"
    cs.write_text('"V1","V2",\n' + "".join(f"{a},{b},\n" for a, b in zip(u, y, strict=True)))
    r = load_table(cs, input="V1", output=1, dt=1.0)
    np.testing.assert_array_equal(r.u[:, 0], u)
    hd = tmp_path / "c.csv"
    pd.DataFrame({"time_s": u * 0.1, "v": u, "y": y}).to_csv(hd, index=False)
    assert load_table(hd, input="v", output="y").dt == pytest.approx(0.1)
    bad = tmp_path / "d.dat"
    bad.write_text("1 2\n3 nan\n5 6\n")
    with pytest.raises(DataError, match="row 2"):
        load_table(bad, input=0, output=1, dt=1.0)
    with pytest.raises(DataError, match="index 5"):
        load_table(ws, input=5, output=1, dt=1.0)


def test_load_model_validation(tmp_path):
    p = save_model(tmp_path / "m.json", {"G": __import__("control").tf([1.0], [1.0, 2.0])})
    doc = json.loads(p.read_text())
    cases = [
        (lambda d: d["models"]["G"].__setitem__("num", [float("nan")]), "models.G.num.*NaN"),
        (lambda d: d.__setitem__("format_version", "one"), "format_version"),
        (lambda d: d["models"].__setitem__("G", [1, 2]), "models.G must be a table"),
        (lambda d: d["models"]["G"].__setitem__("poles", [1]), "unknown key"),
        (lambda d: d["models"]["G"].__setitem__("den", "x"), "models.G.den"),
    ]
    for k, (edit, msg) in enumerate(cases):
        d = json.loads(json.dumps(doc))
        edit(d)
        q = tmp_path / f"bad{k}.json"
        q.write_text(json.dumps(d))
        with pytest.raises(DataError, match=f"bad{k}.json.*{msg}|{msg}.*bad{k}.json|bad{k}.json"):
            load_model(q)
        try:
            load_model(q)
        except DataError as exc:
            assert f"bad{k}.json" in str(exc)


@pytest.mark.parametrize("case", ["order1", "order2", "gain"])
def test_identify_cli_first_order_second_order_and_gain(case, tmp_path, capsys):
    # Issue 13's crash: any first-order result broke the CLI (0-d array). References: the
    # generating recursions (pole ln(0.99)/dt for order 1; poles of the order-2 filter).
    rng = np.random.default_rng(0)
    u = rng.standard_normal(5000)
    if case == "order1":
        y = sps.lfilter([0.01], [1, -0.99], u) + 1e-4 * rng.standard_normal(5000)
        extra, poles = ["--order", "1"], [np.log(0.99)]
    elif case == "order2":
        y = sps.lfilter([0.0, 0.1], [1, -1.5, 0.7], u)
        extra, poles = ["--order", "2"], list(np.log(np.roots([1, -1.5, 0.7])))
    else:
        y = 2.0 * u
        extra, poles = ["--order", "1", "--feedthrough"], None
    p = tmp_path / "d.dat"
    np.savetxt(p, np.column_stack([u, y]))
    code, out, err = _cli(
        ["identify", str(p), "--input", "0", "--output", "1", "--dt", "1", "--json", *extra], capsys
    )
    assert code == 0, err
    s = json.loads(out)
    assert s["detrend"] == "mean" and len(s["y_offset"]) == 1
    if poles is not None:
        got = [complex(c) for c in s["continuous_poles"]]
        np.testing.assert_allclose(
            sorted(poles, key=lambda z: (z.real, z.imag)),
            sorted(got, key=lambda z: (z.real, z.imag)),
            rtol=1e-3,
        )
    else:
        assert s["fit_percent"] == pytest.approx(100.0, abs=1e-6)


def test_identify_cli_bad_input_one_line(tmp_path, capsys):
    rng = np.random.default_rng(1)
    u = rng.standard_normal(300)
    short = tmp_path / "short.dat"
    np.savetxt(short, np.column_stack([u, u]))
    const = tmp_path / "const.dat"
    np.savetxt(const, np.column_stack([np.ones(300), u]))
    nan = tmp_path / "nan.csv"
    nan.write_text("u,y\n1,2\n3,\n5,6\n")
    cases = [
        (
            [
                "identify",
                str(short),
                "--input",
                "0",
                "--output",
                "1",
                "--dt",
                "1",
                "--horizon",
                "100",
            ],
            "needs at least",
        ),
        (["identify", str(const), "--input", "0", "--output", "1", "--dt", "1"], "constant"),
        (["identify", str(nan), "--input", "u", "--output", "y", "--dt", "1"], "row 2"),
    ]
    for args, msg in cases:
        code, out, err = _cli(args, capsys)
        assert code == 1, (args, err)
        assert err.startswith("error: ") and msg in err and err.count("\n") == 1, err
