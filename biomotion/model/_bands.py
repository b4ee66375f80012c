"""Prediction bands: how far a new runner's cycle may lie from the predicted one.

Beyond the paper.  The band is estimated from leave-one-runner-out residuals
``r = measured - predicted`` of the training runners (each predicted by a model
that never saw them), as a split-conformal band with a per-sample scale
(Lei et al. 2018, "Distribution-free predictive inference for regression",
JASA 113:1094, section 5.2): ``s(t, v)`` is the RMS residual at sample ``t`` of
variable ``v`` over all held-out strides (shrunk towards the variable's
RMS over the stride), and the band is
``predicted +- q s(t, v)`` with ``q`` the ``level`` quantile of ``|r| / s`` over
every residual of every variable.  One ``q`` for all variables keeps the
band's shape from the residuals' spread (wide at the knee's swing peak,
narrow at mid stance) while ``q`` itself is estimated from all of them, not
from a handful of runners per sample.
"""

from __future__ import annotations

from dataclasses import dataclass

import warnings

import numpy as np

__all__ = ["PredictionBand", "fit_band"]

_TINY = 1e-12


@dataclass(frozen=True, eq=False)
class PredictionBand:
    """A symmetric per-sample band ``prediction +- half_width``.

    Attributes
    ----------
    level : float
        Intended coverage of a new runner's measured samples (e.g. 0.9).
    half_width : ndarray, shape (N, 72)
        Same units as the variables (deg, m); 0 for unobserved variables.
    scale : ndarray, shape (N, 72)
        RMS leave-one-runner-out residual ``s(t, v)``.
    multiplier : float
        ``q``: ``half_width = q * scale``.
    n_residuals : int
        Held-out strides the band was estimated from.
    n_runners : int
        Runners they came from.
    """

    level: float
    half_width: np.ndarray
    scale: np.ndarray
    multiplier: float
    n_residuals: int
    n_runners: int

    def bounds(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) around predicted ``values`` of shape (..., N, 72)."""
        return values - self.half_width, values + self.half_width


def fit_band(residuals, observed, groups, level: float = 0.9,
             shrinkage: float = 0.5) -> PredictionBand:
    """A band from leave-one-runner-out residuals.

    Parameters
    ----------
    residuals : ndarray, shape (n, N, 72)
        Measured minus predicted, each stride predicted without its runner.
    observed : ndarray of bool, shape (72,)
        Variables measured (the others get a zero-width band).
    groups : array_like, shape (n,)
        Runner of each residual.
    level : float
        Coverage in (0, 1).
    shrinkage : float
        Weight, 0 to 1, of each variable's mean squared residual in its
        per-sample scale: ``s^2 = (1 - w) s_t^2 + w mean_t(s_t^2)``.  A
        per-sample variance from a few runners is noisy, and a sample where it
        is low by chance would be under-covered; 0.5 halves that noise
        (measured in docs/validation.md).  NaN residuals (cells a pooled
        cohort did not measure) are ignored.

    Returns
    -------
    PredictionBand
    """
    R = np.asarray(residuals, dtype=float)
    observed = np.asarray(observed, dtype=bool)
    if R.ndim != 3 or R.shape[-1] != observed.size or len(R) < 2:
        raise ValueError(f"residuals of shape {R.shape} and observed of shape {observed.shape}; "
                         "expected (n >= 2, N, 72) and (72,)")
    if not 0 < level < 1:
        raise ValueError(f"level={level!r}; expected a coverage in (0, 1), e.g. 0.9")
    if not 0 <= shrinkage <= 1:
        raise ValueError(f"shrinkage={shrinkage!r}; expected a weight from 0 to 1")
    measured = np.isfinite(R).any(axis=(0, 1)) & observed
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # unmeasured columns are all NaN
        s2 = np.nanmean(R**2, axis=0)
    s2[:, ~measured] = 0.0
    scale = np.sqrt((1 - shrinkage) * s2 + shrinkage * s2.mean(axis=0))
    moving = scale > _TINY
    ratio = np.abs(R[:, moving]) / scale[moving]
    ratio = ratio[np.isfinite(ratio)]
    q = float(np.quantile(ratio, level)) if ratio.size else 0.0
    return PredictionBand(level=float(level), half_width=q * scale, scale=scale, multiplier=q,
                          n_residuals=len(R), n_runners=int(len(np.unique(np.asarray(groups)))))
