"""Prediction bands from held-out residuals: the Gaussian quantile, coverage on fresh draws."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import stats

from biomotion import PredictionBand, fit_band


def _residuals(rng, n=400, N=50, p=72):
    shape = 1 + 0.8 * np.sin(2 * np.pi * np.arange(N) / N)[:, None] * np.ones(p)
    return rng.normal(size=(n, N, p)) * shape, shape


def test_gaussian_residuals_give_the_normal_quantile_and_coverage(rng):
    R, shape = _residuals(rng)
    observed = np.ones(72, bool)
    observed[10] = False
    band = fit_band(R, observed, np.arange(len(R)) // 4, level=0.9, shrinkage=0.0)
    assert isinstance(band, PredictionBand)
    assert_allclose(band.multiplier, stats.norm.ppf(0.95), rtol=0.02)
    assert band.n_runners == 100 and band.n_residuals == 400
    assert (band.half_width[:, 10] == 0).all()
    assert_allclose(band.scale[:, 0], shape[:, 0], rtol=0.15)  # follows the residuals' spread
    fresh, _ = _residuals(rng, n=200)
    lo, hi = band.bounds(np.zeros_like(fresh))
    inside = ((fresh >= lo) & (fresh <= hi))[..., observed]
    assert 0.88 < inside.mean() < 0.92


def test_level_and_shape_errors(rng):
    R, _ = _residuals(rng, n=5)
    with pytest.raises(ValueError, match="coverage in \\(0, 1\\)"):
        fit_band(R, np.ones(72, bool), np.arange(5), level=90)
    with pytest.raises(ValueError, match="expected \\(n >= 2, N, 72\\)"):
        fit_band(R[0], np.ones(72, bool), np.arange(5))
