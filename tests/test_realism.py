"""The realism checks of sampled runners on sets of known structure."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import stats

import biomotion as bm
from biomotion.evaluation._realism import _energy

N = 12


def _runners(seed, n_runners=16, per=4, shift=0.0, scale=1.0):
    """Cycles (n, N, 72): runner styles plus stride noise, optionally shifted or scaled."""
    rng = np.random.default_rng(seed)
    basis = np.random.default_rng(99).standard_normal((6, N * 72))
    style = rng.standard_normal((n_runners, 6)) * 3
    rows = np.repeat(style, per, axis=0) + rng.standard_normal((n_runners * per, 6))
    W = (rows * scale + shift) @ basis
    return W.reshape(-1, N, 72), np.repeat(np.arange(n_runners), per), rng


@pytest.mark.slow
def test_c2st_is_chance_for_the_same_distribution_and_high_for_a_shifted_one():
    real, groups, _ = _runners(0)
    same, _, _ = _runners(1)
    shifted, _, _ = _runners(2, shift=4.0)
    both = np.r_[groups, groups]
    chance = bm.c2st(real, same, both, n_estimators=100)
    assert 0.3 < chance.accuracy[0] < 0.7
    assert bm.c2st(real, shifted, both, n_estimators=100).accuracy[0] > 0.9
    assert chance.n_splits[0] == 6
    with pytest.raises(ValueError, match="one per row of real then synthetic"):
        bm.c2st(real, same, groups)


def test_nearest_ratio_is_near_one_for_new_runners_and_zero_for_copies():
    real, groups, _ = _runners(0)
    new, _, _ = _runners(1)
    # a copy: each stride replaced by another runner's real stride
    copies = real[(np.arange(len(real)) + 4) % len(real)]
    fresh = bm.nearest_distance_ratio(real, new, groups).iloc[0]
    assert 0.7 < fresh["median_ratio"] < 1.4 and fresh["ci_low"] <= fresh["median_ratio"]
    assert bm.nearest_distance_ratio(real, copies, groups).median_ratio[0] == pytest.approx(0)


def test_spread_ratio_measures_spread_around_each_sets_speed_trend():
    real, groups, rng = _runners(0)
    speed = rng.uniform(2.5, 5, len(real))
    trend = np.einsum("n,ij->nij", speed, rng.standard_normal((N, 72)))
    wider = trend + 1.5 * real      # 1.5 times the spread, its own trend
    other_trend = 3 * trend + real  # another trend, the same spread
    out = bm.spread_ratio(trend + real, wider, speed, groups).iloc[0]
    assert out["median_ratio"] == pytest.approx(1.5, rel=1e-9)
    assert out["share_within"] == 0.0 and out["ci_low"] <= 1.5 <= out["ci_high"]
    same = bm.spread_ratio(trend + real, other_trend, speed, groups).iloc[0]
    assert same["median_ratio"] == pytest.approx(1.0, rel=1e-9) and same["share_within"] == 1
    cells = np.zeros((N, 72), bool)
    cells[:, :5] = True
    assert bm.spread_ratio(trend + real, wider, speed, groups, cells).n_cells[0] == 5 * N


def test_energy_distance_against_scipy_in_one_dimension():
    rng = np.random.default_rng(3)
    a, b = rng.normal(0, 1, 40), rng.normal(0.5, 2, 30)
    assert_allclose(_energy(np.r_[a, b][:, None], len(a)), stats.energy_distance(a, b) ** 2,
                    rtol=1e-12)


def test_energy_test_p_values():
    """Under the null (both sets drawn alike) the p-values are about uniform: whole runners
    are swapped; a shifted set is found."""
    real, groups, _ = _runners(0)
    p_null = [bm.energy_test(*(_runners(2 * k)[0], _runners(2 * k + 1)[0]), groups,
                             n_permutations=99, seed=k).p_value[0] for k in range(20)]
    assert np.mean(np.array(p_null) < 0.2) <= 0.4 and np.median(p_null) > 0.25
    shifted, _, _ = _runners(2, shift=2.0)
    assert bm.energy_test(real, shifted, groups, n_permutations=199).p_value[0] < 0.02
    assert bm.energy_test(real, shifted, n_permutations=99).p_value[0] == pytest.approx(0.01)


def test_trend_residual_sd_matches_numpy_polyfit():
    """The closed-form line of spread_ratio against numpy's own least-squares fit."""
    from biomotion.evaluation._realism import _trend_residual_sd

    rng = np.random.default_rng(5)
    X, speed = rng.standard_normal((30, 7)), rng.uniform(2, 5, 30)
    fit = np.polynomial.polynomial.polyfit(speed, X, 1)
    residual = X - np.polynomial.polynomial.polyval(speed, fit).T
    assert_allclose(_trend_residual_sd(X, speed), residual.std(axis=0, ddof=2), rtol=1e-12)
    assert_allclose(_trend_residual_sd(X, np.full(30, 3.0)), X.std(axis=0, ddof=1), rtol=1e-12)
