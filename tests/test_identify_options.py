"""``n4sid``'s options of issue 13, fast (tools/mutate.toml runs them for every mutant).

enforce_stability, detrend, and the order/horizon choices on held-out data. References: exact
difference equations (``scipy.signal.lfilter``), the reflection λ → 1/λ̄ computed by hand, the
documented selection rules applied by hand to a score table, and ``numpy.mean``.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import scipy.signal as sps

from ipmc.errors import DataError, ParameterError
from ipmc.identify import auto_horizons, n4sid, prbs
from ipmc.identify import subspace as S

pytestmark = pytest.mark.usefixtures("one_blas_thread")


def _second_order(n=1200, seed=0, offset_u=0.0, offset_y=0.0):
    # y[k] = 1.5 y[k-1] − 0.7 y[k-2] + u[k-1] + 0.5 u[k-2]: poles 0.75 ± 0.37j (|λ| = 0.837)
    u = prbs(n, hold=2, seed=seed)
    y = sps.lfilter([0.0, 1.0, 0.5], [1.0, -1.5, 0.7], u)
    return u + offset_u, y + offset_y


def test_stabilize_reflects_exactly_the_unstable_pair():
    lam = 1.25 * np.exp(0.4j)
    A = np.array([[lam.real, -lam.imag, 0.0], [lam.imag, lam.real, 0.0], [0.0, 0.0, 0.5]])
    As, k = S._stabilize(A)
    assert k == 2
    got = np.sort_complex(np.linalg.eigvals(As))
    want = np.sort_complex(np.array([1 / np.conj(lam), 1 / lam, 0.5]))  # λ → 1/λ̄
    np.testing.assert_allclose(got, want, atol=1e-12)
    same, k0 = S._stabilize(np.diag([0.9, -0.3]))
    assert k0 == 0
    np.testing.assert_array_equal(same, np.diag([0.9, -0.3]))
    # |λ| = 1 exactly is not "outside": kept
    assert S._stabilize(np.array([[1.0]]))[1] == 0


def test_unstable_first_order_kept_reflected_and_warned():
    u = np.random.default_rng(3).standard_normal(600)
    y = sps.lfilter([0.0, 1.0], [1.0, -1.02], u)  # pole at 1.02
    keep = n4sid(u, y, 1.0, order=1, horizon=8, enforce_stability=False)
    assert keep.model.A[0, 0] == pytest.approx(1.02, abs=1e-9)
    assert keep.reflected_poles == 0 and keep.stability_enforced is False
    forced = n4sid(u, y, 1.0, order=1, horizon=8, enforce_stability=True)
    assert forced.model.A[0, 0] == pytest.approx(1 / 1.02, abs=1e-9)
    assert forced.reflected_poles == 1 and forced.stability_enforced is True
    assert "1 unstable pole(s) reflected" in forced.order_reason
    with pytest.warns(FutureWarning, match="kept 1 unstable pole"):
        n4sid(u, y, 1.0, order=1, horizon=8)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        n4sid(u, y, 1.0, order=1, horizon=8, enforce_stability=False)
        stable = sps.lfilter([0.0, 1.0], [1.0, -0.5], u)
        n4sid(u, stable, 1.0, order=1, horizon=8)  # default, nothing unstable: silent


def test_detrend_offsets_are_removed_and_added_back():
    u, y = _second_order(offset_u=2.0, offset_y=-40.0)
    res = n4sid(u, y, 1.0, order=2, horizon=10, detrend="mean", enforce_stability=False)
    assert res.detrend == "mean"
    np.testing.assert_allclose(res.u_offset, [u.mean()], rtol=1e-13)
    np.testing.assert_allclose(res.y_offset, [y.mean()], rtol=1e-13)
    # second path: identify the centred record by hand, add the levels back by hand
    ref = n4sid(u - u.mean(), y - y.mean(), 1.0, order=2, horizon=10, enforce_stability=False)
    np.testing.assert_allclose(
        res.simulate(u)[:, 0], ref.simulate(u - u.mean())[:, 0] + y.mean(), rtol=0, atol=1e-9
    )
    assert res.fit_percent == pytest.approx(ref.fit_percent, abs=1e-9)
    assert res.summary()["y_offset"] == pytest.approx([y.mean()])
    plain = n4sid(u, y, 1.0, order=2, horizon=10, enforce_stability=False)
    assert plain.detrend == "none"
    np.testing.assert_array_equal(plain.u_offset, [0.0])
    np.testing.assert_array_equal(plain.y_offset, [0.0])
    with pytest.raises(ParameterError, match="detrend must be one of"):
        n4sid(u, y, 1.0, order=2, horizon=10, detrend="quadratic")


def test_automatic_order_is_the_true_order_on_held_out_data():
    u, y = _second_order(n=1500)
    rng = np.random.default_rng(1)
    y = y + 1e-3 * np.std(y) * rng.standard_normal(y.size)
    res = n4sid(u, y, 1.0, horizon=12, enforce_stability=False)
    assert res.order == 2
    assert "held-out last 500 samples (fit on the first 1000)" in res.order_reason
    assert "refitted on the whole record" in res.order_reason
    scores = {n: sc for s, n, sc in res.candidates if s == 12}
    assert sorted(scores) == list(range(1, 12))  # orders 1 … min(12, (s − 1)·p)
    best = min(scores.values())
    ok = [n for n, sc in scores.items() if sc <= 1.05 * best + 1e-12]
    assert res.order == min(ok)  # the documented rule, applied by hand
    assert scores[1] > 10 * scores[2]


def test_automatic_horizon_is_one_of_the_candidates_and_the_longest_within_1_percent():
    u, y = _second_order(n=2000)
    y = y + 1e-3 * np.std(y) * np.random.default_rng(2).standard_normal(y.size)
    res = n4sid(u, y, 1.0, order=2, enforce_stability=False)
    tried = sorted({s for s, _, _ in res.candidates})
    # auto_horizons of the whole record, those that fit on the first 1333 samples (6s − 1 ≤ 1333)
    assert tried == [s for s in auto_horizons(2000, 1, 1, 2) if 6 * s - 1 <= 1333]
    at2 = {s: sc for s, n, sc in res.candidates if n == 2}
    bn = min(at2.values())
    assert res.horizon == max(s for s, sc in at2.items() if sc <= 1.01 * bn + 1e-12)
    assert f"horizon {res.horizon}: the longest within 1 %" in res.horizon_reason


def test_choose_applies_both_tolerances():
    rows = [(16, 1, 1.0), (16, 2, 0.104), (16, 3, 0.1), (32, 2, 0.1009), (32, 3, 0.0999)]
    # best 0.0999; order 2 (0.1009 ≤ 1.05 × 0.0999) is the smallest within 5 %
    # at order 2 the best is 0.1009; 0.104 > 1.01 × 0.1009, so only horizon 32 qualifies
    assert S._choose(rows, order_given=False) == (32, 2)
    rows2 = [(16, 2, 0.1), (32, 2, 0.1009), (64, 2, 0.1011)]
    assert S._choose(rows2, order_given=True) == (32, 2)  # 0.1009 ≤ 1.01 × 0.1 < 0.1011
    assert S._choose([(16, 4, 0.2), (32, 4, 0.5)], order_given=True) == (16, 4)
    # exact candidates (scores below 1e-12) all count as best: the smallest order wins
    assert S._choose([(8, 1, 0.5), (8, 2, 1e-14), (8, 3, 0.0)], order_given=False) == (8, 2)
    # "within 1 %" includes its bound: a score exactly at (1 + 0.01)·best + 1e-12 qualifies
    edge = (1.0 + 0.01) * 0.1 + 1e-12
    assert S._choose([(16, 2, 0.1), (32, 2, edge)], order_given=True) == (32, 2)
    assert S._choose([(16, 2, 0.1), (32, 2, np.nextafter(edge, 1.0))], True) == (16, 2)
    # a single candidate (one horizon fits the record) is the choice
    assert S._choose([(16, 3, 0.2)], order_given=True) == (16, 3)


def test_score_and_candidate_orders():
    y = np.array([[0.0, 1.0], [2.0, 3.0], [4.0, 5.0]])
    yhat = y + np.array([[1.0, 0.0], [1.0, 0.0], [1.0, 2.0]])
    # mean over outputs of mean((y − ŷ)²)/var(y): (1/(8/3) + (4/3)/(8/3))/2
    assert S._score(y, yhat) == pytest.approx((3 / 8 + 0.5) / 2, rel=1e-14)
    assert S._score(y, np.full_like(y, np.nan)) == math.inf
    assert S._candidate_orders(None, 5, 2) == list(range(1, 9))  # (s − 1)·p = 8
    assert S._candidate_orders(None, 20, 1) == list(range(1, 13))  # capped at 12
    assert S._candidate_orders(3, 4, 1) == [3] and S._candidate_orders(4, 4, 1) == []


def test_auto_horizons_rules():
    # s_max = (N + 1) // (2 + 8(m + p)); candidates 16 … 256 below it, plus s_max if < 256
    assert auto_horizons(2000, 1, 1, None) == [16, 32, 64, 111]
    assert auto_horizons(18 * 256, 1, 1, None) == [16, 32, 64, 128, 256]
    assert auto_horizons(18 * 256 - 2, 1, 1, None) == [16, 32, 64, 128, 255]
    # s_max = 128 is a candidate already: listed once
    assert auto_horizons(18 * 128 - 1, 1, 1, None) == [16, 32, 64, 128]
    assert auto_horizons(300, 2, 2, None) == [8]  # (301) // 34 = 8
    assert auto_horizons(2000, 1, 1, 40) == [64, 111]  # s ≥ order // p + 2 = 42
    assert auto_horizons(2000, 1, 1, 14) == [16, 32, 64, 111]  # 16 ≥ 14 // 1 + 2
    assert auto_horizons(2000, 1, 1, 15) == [32, 64, 111]  # 16 < 17
    assert auto_horizons(2000, 1, 2, 40) == [32, 64, 76]  # p = 2: s ≥ 22; 2001 // 26 = 76
    with pytest.raises(DataError, match="too few"):
        auto_horizons(30, 1, 1, None)
    with pytest.raises(DataError, match=r"need ≥ 36 samples"):
        auto_horizons(20, 1, 1, None)


def test_holdout_option_and_short_record_fallback():
    u, y = _second_order(n=1200)
    res = n4sid(u, y, 1.0, horizon=10, holdout=0.25, enforce_stability=False)
    assert "held-out last 300 samples (fit on the first 900)" in res.order_reason
    with pytest.raises(ParameterError, match="holdout"):
        n4sid(u, y, 1.0, horizon=10, holdout=1.0)
    # too short to hold out a third at horizon 20 (needs 2·20·2 + 39 = 119 samples on the fit)
    us, ys = u[:150], y[:150]
    short = n4sid(us, ys, 1.0, horizon=20, enforce_stability=False)
    assert "the estimation data (the record is too short to hold out" in short.order_reason


def test_fixed_horizon_boundaries_and_iodata():
    from ipmc.identify import IOData

    u, y = _second_order(n=400)
    # horizon 2 is allowed (order ≤ (s − 1)·p = 1); order s − 1 is the largest allowed
    assert n4sid(u, y, 1.0, order=1, horizon=2, enforce_stability=False).horizon == 2
    assert n4sid(u, y, 1.0, order=2, horizon=3, enforce_stability=False).order == 2
    with pytest.raises(ParameterError, match="order = 3 is too large for horizon = 3"):
        n4sid(u, y, 1.0, order=3, horizon=3)
    # two outputs: order ≤ (s − 1)·p = 4 at horizon 3
    y2 = np.column_stack([y, sps.lfilter([0.0, 0.5], [1.0, -0.5], u)])
    assert n4sid(u, y2, 1.0, order=4, horizon=3, enforce_stability=False).order == 4
    with pytest.raises(ParameterError, match=r"order = 5 is too large for horizon = 3"):
        n4sid(u, y2, 1.0, order=5, horizon=3)
    # horizon s needs N ≥ 2s(m+p) + 2s − 1 samples: 29 for s = 5 (SISO)
    assert n4sid(u[:29], y[:29], 1.0, order=1, horizon=5, enforce_stability=False).horizon == 5
    with pytest.raises(DataError, match="horizon = 5 needs at least 29 samples"):
        n4sid(u[:28], y[:28], 1.0, order=1, horizon=5)
    rec = IOData.from_arrays(u=u, y=y, dt=0.5)
    a = n4sid(rec, order=2, horizon=6, enforce_stability=False)
    b = n4sid(u, y, 0.5, order=2, horizon=6, enforce_stability=False)
    np.testing.assert_array_equal(a.matrices[0], b.matrices[0])
    assert a.dt == 0.5
    with pytest.raises(ParameterError, match="do not pass y or dt"):
        n4sid(rec, y, order=2, horizon=6)


def test_held_out_scores_equal_a_refit_on_the_head():
    # With one horizon the candidates' scores are, by definition, the free-run simulation
    # of a model fitted on the first n_fit samples (from its estimated initial state),
    # scored on the tail: recomputed here by separate fixed-order fits.
    u, y = _second_order(n=900)
    y = y + 0.05 * np.std(y) * np.random.default_rng(4).standard_normal(y.size)
    res = n4sid(u, y, 1.0, horizon=6, enforce_stability=False)
    n_fit = 600
    for s, n, sc in res.candidates[:4]:
        head = n4sid(u[:n_fit], y[:n_fit], 1.0, order=n, horizon=s, enforce_stability=False)
        ysim = head.simulate(u, x0=head.x0)[:, 0]
        ref = np.mean((y[n_fit:] - ysim[n_fit:]) ** 2) / np.var(y[n_fit:])
        assert sc == pytest.approx(ref, rel=1e-6), (s, n)


def test_subspace_result_model_argument_is_deprecated_but_still_builds_the_same_model():
    # one release of the old constructor: SubspaceResult(model=StateSpace) warns and simulates
    # as the result n4sid built (second method: the result's own simulate)
    import control

    from ipmc.identify import SubspaceResult, n4sid

    rng = np.random.default_rng(3)
    u = rng.standard_normal(400)
    y = np.r_[0.0, 0.5 * u[:-1]]
    r = n4sid(u, y, dt=0.1, order=1, horizon=5)
    with pytest.warns(DeprecationWarning, match="matrices=\\(A, B, C, D\\) and dt"):
        old = SubspaceResult(
            model=control.ss(*r.matrices, 0.1),
            x0=r.x0,
            singular_values=r.singular_values,
            order=1,
            horizon=5,
            weighting="moesp",
            fit_percent=r.fit_percent,
        )
    assert old.dt == 0.1
    np.testing.assert_allclose(old.simulate(u), r.simulate(u), rtol=1e-12, atol=1e-15)


def test_reasons_name_the_horizons_tried_and_the_gram_jitter():
    u, y = _second_order(n=2000)
    y = y + 1e-2 * np.std(y) * np.random.default_rng(5).standard_normal(y.size)
    res = n4sid(u, y, 1.0, order=2, enforce_stability=False)
    tried = sorted({s for s, _, _ in res.candidates})  # the horizons of the candidate table
    assert f"among horizons {tried}" in res.horizon_reason
    assert "jitter" not in res.horizon_reason  # noisy data: the Gram is positive definite
    # Noise-free data of order 2: past and future outputs are exactly dependent, so the
    # Gram matrix at horizon 6 is singular (numpy's Cholesky refuses it) and the jitter
    # that made it factorable is stated.
    u0, y0 = _second_order(n=400)
    w = np.column_stack([u0 / np.sqrt(np.mean(u0**2)), y0 / np.sqrt(np.mean(y0**2))])
    with pytest.raises(np.linalg.LinAlgError):
        np.linalg.cholesky(S.block_gram(w, 12))
    exact = n4sid(u0, y0, 1.0, order=2, horizon=6, enforce_stability=False)
    assert exact.horizon_reason == (
        "horizon 6 given; Gram jitter 1e-13 × mean diagonal (near-noise-free data)"
    )


def test_every_candidate_failing_on_the_head_is_scored_on_the_whole_record(monkeypatch):
    # The documented fallback: when no candidate survives the fit on the first part, every
    # candidate is fitted and scored on the whole record (and the reason says so). Forced
    # here by a B/x0 fit that fails on any record shorter than the whole one.
    u, y = _second_order(n=1200)
    y = y + 1e-2 * np.std(y) * np.random.default_rng(6).standard_normal(y.size)
    real_fit = S._sim.fit_bdx0

    def fails_on_the_head(A, C, us, ys, feedthrough):
        if us.shape[0] < u.size:
            raise np.linalg.LinAlgError("forced")
        return real_fit(A, C, us, ys, feedthrough)

    monkeypatch.setattr(S._sim, "fit_bdx0", fails_on_the_head)
    res = n4sid(u, y, 1.0, horizon=10, enforce_stability=False)
    assert "the estimation data (no candidate survived the fit on the first part)" in (
        res.order_reason
    )
    # the scores are then in-sample: the order-2 score is that of the whole-record fit
    ref = n4sid(u, y, 1.0, order=2, horizon=10, enforce_stability=False)
    yhat = ref.simulate(u, x0=ref.x0)[:, 0]
    sc2 = next(sc for s, n, sc in res.candidates if n == 2)
    assert sc2 == pytest.approx(np.mean((y - yhat) ** 2) / np.var(y), rel=1e-6)


_EXTENSION = """
import json
import numpy as np, scipy.signal as sps
from ipmc.identify import n4sid, prbs
u = prbs(10400, hold=40, seed=3)
y = sps.lfilter([0.0, 0.002, -0.0019], np.poly([0.999, 0.995]), u)
y = y + 1e-3 * np.std(y) * np.random.default_rng(1).standard_normal(u.size)
r = n4sid(u, y, 1.0, enforce_stability=False)
print(json.dumps({"order": r.order, "horizon": r.horizon, "why": r.horizon_reason}))
"""


def test_slow_plant_extends_the_horizon_grid_and_prints_nothing_but_its_result():
    # Poles 0.999 and 0.995: the slowest turns 1.0e-3 rad per sample, so horizon 256 spans
    # 0.26 rad < 2 rad and the grid is extended; n_fit = 6933 allows s ≤ (6933 + 1) // 18 =
    # 385, so 384 is tried and 512 is not. Unstable high-order candidates overflow over the
    # record; they are skipped without LAPACK printing to the standard output (run in a
    # subprocess, whose stdout must be the one JSON line).
    import json
    import subprocess
    import sys

    env = {**__import__("os").environ, "OPENBLAS_NUM_THREADS": "1"}
    proc = subprocess.run(
        [sys.executable, "-c", _EXTENSION], capture_output=True, text=True, env=env, check=True
    )
    out = json.loads(proc.stdout)  # one JSON line: nothing else on stdout
    assert out["order"] == 2 and out["horizon"] == 384
    assert "among horizons [16, 32, 64, 128, 256, 384] (extended beyond 256" in out["why"]


def test_short_head_rule_and_the_reasons_texts():
    from ipmc.errors import IdentificationError

    # horizon 20 (SISO) needs 2·20·2 + 2·20 − 1 = 119 samples on the part it is fitted on:
    # N = 180 holds out 60 and fits on 120 ≥ 119
    u, y = _second_order(n=180)
    res = n4sid(u, y, 1.0, horizon=20, enforce_stability=False)
    assert res.order_reason.startswith(
        f"order {res.order}: the smallest within 5 % of the best normalised simulation MSE "
        "on the held-out last 60 samples (fit on the first 120)"
    )
    # y[k] = −0.8 y[k−1] + u[k−1]: every candidate has a pole on the negative real axis
    # (no ZOH continuous twin); with nothing else failing, the error names what to check
    u1 = prbs(600, hold=1, seed=0)
    y1 = sps.lfilter([0.0, 1.0], [1.0, 0.8], u1)
    with pytest.raises(IdentificationError) as err:
        n4sid(u1, y1, 1.0, horizon=3, continuous=True, enforce_stability=False)
    assert str(err.value).endswith(
        "every model had a pole on the negative real axis): check that the input excites the system"
    )


def test_length_mismatch_names_both_lengths_and_no_reflection_is_not_reported():
    u, y = _second_order(n=400)
    with pytest.raises(DataError, match="u has 400 samples but y has 399; they must be equal"):
        n4sid(u, y[:399], 1.0, order=2, horizon=6)
    # enforce_stability=True on a stable plant (poles |λ| = 0.837): nothing reflected, and
    # the reason says nothing about reflection
    res = n4sid(u, y, 1.0, order=2, horizon=6, enforce_stability=True)
    assert res.reflected_poles == 0 and res.stability_enforced
    assert res.order_reason == "order 2 given"
