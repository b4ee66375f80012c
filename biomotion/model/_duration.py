"""The stride duration from the five inputs: ``log(stride_duration_s) = d0 + design @ d``.

The log keeps predictions positive and makes effects relative (cadence changes
by a percentage per m/s).  Three fits, one per situation:

- the paper's generator: ordinary least squares on the kept factors;
- the mixed model's: the same mixed model as its cycles (speed within runners,
  runner inputs shrunk by leave-one-runner-out CV), kept log-linear (degree 1)
  so the duration stays one exponential of the design;
- a cohort without stride durations (time-normalised tables such as
  BMC-RIC): the mean stride frequency against speed of real runners, from the
  Hamner & Delp (2013) calibration, with a notice.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ._inputs import FACTORS

__all__: list[str] = []

_FALLBACK_NOTE = ("the cohort has no stride durations: cadence from the Hamner & Delp (2013) "
                  "calibration (mean stride frequency against speed)")


def fit_log_duration(meta: pd.DataFrame, design: np.ndarray, factors, within_runners: bool
                     ) -> tuple[float, np.ndarray, float, str]:
    """Fit the log stride duration on the kept factors.

    Parameters
    ----------
    meta : DataFrame
        ``stride_duration_s`` and ``subject`` per observation.
    design : ndarray, shape (n, 5)
    factors : sequence of str
        The kept factors (:data:`FACTORS` names).
    within_runners : bool
        The mixed model's fit (speed within runners) instead of OLS.

    Returns
    -------
    intercept : float
    coef : ndarray, shape (5,)
        Zero for dropped factors.
    r2 : float
        In-sample R^2 (NaN for the calibration fallback).
    notice : str
        Why the calibration was used ("" when fitted on the cohort).
    """
    dur = pd.to_numeric(meta["stride_duration_s"], errors="coerce").to_numpy(dtype=float)
    ok = np.isfinite(dur) & (dur > 0)
    if ok.sum() < 2:
        return (*_calibration_fallback(design, factors), float("nan"), _FALLBACK_NOTE)
    cols = [FACTORS.index(f) for f in factors]
    X, y = design[ok][:, cols], np.log(dur[ok])
    coef = np.zeros(5)
    if within_runners:
        from ._mixed import MixedEffectsRegression

        groups = meta["subject"].astype(str).to_numpy()[ok]
        c, L, _ = MixedEffectsRegression(degrees=(1,)).fit(X, y[:, None], groups).polynomial()
        intercept, coef[cols] = float(c[0]), L[:, 0]
        fitted = c[0] + X @ L[:, 0]
    else:
        Xd = np.column_stack([np.ones(len(y)), X])
        beta, *_ = np.linalg.lstsq(Xd, y, rcond=None)
        intercept, coef[cols] = float(beta[0]), beta[1:]
        fitted = Xd @ beta
    ss = ((y - y.mean()) ** 2).sum()
    r2 = float(1 - ((y - fitted) ** 2).sum() / ss) if ss > 0 else 0.0
    return intercept, coef, r2, ""


def _calibration_fallback(design: np.ndarray, factors) -> tuple[float, np.ndarray]:
    # Rather than refuse to fit a cohort without durations, take the cadence of real
    # runners at its speeds (men, 2-5 m/s).
    from ..datasets._calibration import load_cycle_model

    model = load_cycle_model()
    speeds = design[:, 3]
    coef = np.zeros(5)
    if "speed_m_s" in factors:
        grid = np.linspace(speeds.min(), speeds.max(), 25)
        slope, intercept = np.polyfit(grid, -np.log(model.stride_frequency(grid)), 1)
        coef[3] = slope
    else:
        intercept = float(-np.log(model.stride_frequency(speeds.mean())))
    return float(intercept), coef
