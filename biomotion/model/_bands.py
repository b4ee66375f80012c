"""Prediction bands: how far a new runner's cycle may lie from the predicted one.

Beyond the paper.  A *cross-validated residual band* in the spirit of the
jackknife+ (Barber, Candès, Ramdas & Tibshirani 2021, Ann. Statist. 49:486),
with the runner as the exchangeable unit.  It is estimated from the
leave-one-runner-out residuals ``r = measured - predicted`` of the training
runners (each predicted by a model that never saw them):

- a per-sample scale ``s(t, v)``: the RMS residual at sample ``t`` of variable
  ``v`` (shrunk half-way towards the variable's RMS over the stride: a
  per-sample variance from a handful of runners is noisy);
- *cross-fitted* ratios: each runner's residuals are divided by the scale
  estimated without that runner, so the multiplier pays for the scale's own
  estimation noise, as a new runner's band must (dividing by a scale that
  includes the runner is what made the earlier band under-cover);
- each runner weighs the same in the quantiles, whatever its number of strides:
  cells of one runner are not independent draws, runners are;
- two multipliers: ``q``, the ``level`` quantile of the ratios ``|r| / s`` (a
  **pointwise** band: about ``level`` of a new runner's samples inside), and
  ``q_curve``, the ``level`` quantile of each curve's largest ratio over the
  cycle (a **whole-curve** band: about ``level`` of a new runner's curves
  wholly inside it, a simultaneous band per curve).

Both are calibrated for the *average* coverage of a new runner; an exact
finite-sample (conformal) guarantee over runners would take the
``ceil(level (R + 1))``-th of the ``R`` runners' own coverages, which does not
exist at 90 % below 9 runners and over-covers (95-97 %) above: measured in
docs/validation.md beside these bands.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["PredictionBand", "fit_band", "BAND_KINDS"]

_TINY = 1e-12
#: The kinds of band: per sample, and per whole curve.
BAND_KINDS: tuple[str, ...] = ("pointwise", "whole-curve")


@dataclass(frozen=True, eq=False)
class PredictionBand:
    """A symmetric band ``prediction +- multiplier * scale`` of either kind.

    Attributes
    ----------
    level : float
        Intended coverage (e.g. 0.9): of a new runner's measured samples
        (pointwise) or of their whole curves (whole-curve).
    half_width : ndarray, shape (N, 72)
        The pointwise band's half-width ``q * scale`` (deg, m); 0 for unobserved
        variables.
    scale : ndarray, shape (N, 72)
        RMS leave-one-runner-out residual ``s(t, v)`` (shrunk, see the module).
    multiplier : float
        ``q``: ``half_width = q * scale``.
    n_residuals : int
        Held-out strides the band was estimated from.
    n_runners : int
        Runners they came from.
    curve_multiplier : float or None
        ``q_curve`` of the whole-curve band (None: a model file written before
        it existed).
    """

    level: float
    half_width: np.ndarray
    scale: np.ndarray
    multiplier: float
    n_residuals: int
    n_runners: int
    curve_multiplier: float | None = None

    @property
    def curve_half_width(self) -> np.ndarray | None:
        """The whole-curve band's half-width ``q_curve * scale``, shape (N, 72), or None."""
        return None if self.curve_multiplier is None else self.curve_multiplier * self.scale

    def width(self, kind: str = "pointwise") -> np.ndarray | None:
        """The half-width of one kind of band (:data:`BAND_KINDS`)."""
        if kind not in BAND_KINDS:
            raise ValueError(f"kind={kind!r}; expected one of {BAND_KINDS}")
        return self.half_width if kind == "pointwise" else self.curve_half_width

    def bounds(self, values: np.ndarray, kind: str = "pointwise"
               ) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) around predicted ``values`` of shape (..., N, 72)."""
        w = self.width(kind)
        if w is None:
            raise ValueError("this band has no whole-curve multiplier (a model file written "
                             "before it existed): refit the model")
        return values - w, values + w


def _weighted_quantile(values: list, level: float) -> float:
    """The ``level`` quantile of the pooled values, each group (list item) weighing the same."""
    values = [v[np.isfinite(v)] for v in values]
    values = [v for v in values if v.size]
    if not values:
        return 0.0
    v = np.concatenate(values)
    w = np.concatenate([np.full(x.size, 1.0 / x.size) for x in values])
    order = np.argsort(v, kind="stable")
    cum = np.cumsum(w[order]) / w.sum()
    return float(v[order][min(np.searchsorted(cum, level), v.size - 1)])


def fit_band(residuals, observed, groups, level: float = 0.9,
             shrinkage: float = 0.5) -> PredictionBand:
    """Both bands from leave-one-runner-out residuals (see the module docstring).

    Parameters
    ----------
    residuals : ndarray, shape (n, N, 72)
        Measured minus predicted, each stride predicted without its runner;
        NaN where a pooled cohort did not measure a variable (ignored).
    observed : ndarray of bool, shape (72,)
        Variables measured (the others get a zero-width band).
    groups : array_like, shape (n,)
        Runner of each residual.
    level : float
        Coverage in (0, 1) of both bands.
    shrinkage : float
        Weight, 0 to 1, of each variable's mean squared residual in its
        per-sample scale: ``s^2 = (1 - w) s_t^2 + w mean_t(s_t^2)``.  It shapes
        the band (0.5 halves the per-sample noise); with cross-fitted ratios
        the coverage hardly depends on it (docs/validation.md).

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
    groups = np.asarray(groups)
    finite = np.isfinite(R)
    measured = finite.any(axis=0) & observed[None, :]
    squares = np.where(finite, R**2, 0.0)
    sums, counts = squares.sum(axis=0), finite.sum(axis=0)
    scale = _shrunk(sums, counts, measured, shrinkage)
    cells, curves = [], []
    for runner in np.unique(groups):
        rows = groups == runner
        # the scale without this runner: its ratios pay for the scale's estimation noise
        s = _shrunk(sums - squares[rows].sum(axis=0), counts - finite[rows].sum(axis=0),
                    measured, shrinkage)
        moving = (s > _TINY) & measured
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = np.where(moving, np.abs(R[rows]) / s, np.nan)  # (m, N, 72)
        cells.append(ratio[:, moving].ravel())
        curve = moving.any(axis=0)
        peak = np.where(np.isfinite(ratio), ratio, -np.inf).max(axis=1)  # (m, 72)
        curves.append(np.where(np.isfinite(peak), peak, np.nan)[:, curve].ravel())
    q = _weighted_quantile(cells, level)
    q_curve = _weighted_quantile(curves, level)
    return PredictionBand(level=float(level), half_width=q * scale, scale=scale, multiplier=q,
                          n_residuals=len(R), n_runners=int(len(np.unique(groups))),
                          curve_multiplier=q_curve)


def _shrunk(sums: np.ndarray, counts: np.ndarray, measured: np.ndarray,
            shrinkage: float) -> np.ndarray:
    """Per-sample RMS residual (N, 72), shrunk towards each variable's mean square."""
    with np.errstate(invalid="ignore", divide="ignore"):
        s2 = np.where(measured & (counts > 0), sums / np.maximum(counts, 1), 0.0)
    return np.sqrt((1 - shrinkage) * s2 + shrinkage * s2.mean(axis=0, keepdims=True))
