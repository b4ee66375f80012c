"""Cycles from the five inputs by the mixed model, chosen by leave-one-runner-out CV, with a band.

Beyond the paper: the model behind the ``mixed`` generator.  Fitting, on one
cohort or several pooled (:func:`pool_cohorts`):

1. pooled cohorts only: remove each cohort's levels relative to the first
   (reference) cohort; each variable is then fitted on the cohorts that
   measured it (or, ``pooling="em"``, unmeasured cells are filled by EM-PCA);
2. :class:`MixedEffectsRegression` of the flattened cycles (every PC kept,
   so the same as regressing all PC scores) on age, height, weight, speed and
   gender: speed effects within runners, the runner-level inputs shrunk,
   with the penalty, the degree of the speed effect (1 or 2) and bilateral
   symmetry (:func:`symmetrise`, off or full) chosen by leave-one-runner-out
   CV of the training runners;
3. a per-sample prediction band (:func:`fit_band`) from the same CV's
   residuals, one per cohort.

Everything is linear in the training cycles, so a prediction is an affine map
of the features ``[speed terms, standardised runner inputs]``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..core._design import INPUT_COLUMNS, design_matrix
from ..core._motion import Observations
from ..core._skeleton import N_VARIABLES
from ._bands import PredictionBand, fit_band
from ._masked_pca import MaskedPCA
from ._mixed import DEFAULT_PENALTIES, MixedEffectsRegression
from ._parallel import parallel_analysis
from ._pca import _check_fitted
from ._pooling import PooledCohorts
from ._symmetry import left_strike_phases, symmetrise

__all__ = ["MixedCycleModel"]

class MixedCycleModel:
    """The mixed-model cycle predictor (see the module docstring).

    Parameters
    ----------
    penalties : sequence of float
        Ridge penalties on the standardised runner-level inputs tried by CV.
    degrees : sequence of int
        Degrees of the within-runner speed effect tried by CV.
    symmetry : bool
        Try bilateral symmetry (weight 0.5) beside none in the CV.
    band_level : float
        Coverage of the prediction band.
    band_shrinkage : float
        See :func:`fit_band`.
    pooling : {"measured", "em"}
        Pooled cohorts: each variable fitted on the cohorts that measured it
        (variables measured by the same cohorts share one fit), or one fit on
        all cells, the unmeasured ones filled by EM-PCA (:class:`MaskedPCA`)
        with as many components as parallel analysis keeps for the reference
        cohort.  Both score measured cells only in the CV.

    Attributes
    ----------
    blocks_ : list of (ndarray of bool (72,), MixedEffectsRegression)
        Variables of each fit and its regression (one block for one cohort).
    regression_ : MixedEffectsRegression
        The block with the most variables.
    symmetric_ : bool
        Whether the CV chose symmetry (in every block).
    bands_ : dict of str to PredictionBand
        Per cohort (the key ``""`` for a single cohort); absent without CV.
    offsets_ : ndarray, shape (n_cohorts, 72)
        Level of each cohort minus the reference's (zeros for one cohort).
    cohorts_ : tuple of str
    observed_ : ndarray of bool, shape (n_cohorts, 72)
        Variables each cohort measured.
    imputation_ : MaskedPCA or None
        Pooled cohorts only.
    cv_residuals_ : ndarray, shape (n, N, 72)
        Each row's leave-one-runner-out residual at the chosen settings (NaN where
        unmeasured or without cross-validation), as the band and the style model use them.
    n_samples_ : int
    """

    def __init__(self, penalties=DEFAULT_PENALTIES, degrees=(1, 2), symmetry: bool = True,
                 band_level: float = 0.9, band_shrinkage: float = 0.5, pooling: str = "measured"):
        self.penalties = penalties
        self.degrees = degrees
        self.symmetry = symmetry
        self.band_level = band_level
        self.band_shrinkage = band_shrinkage
        self.pooling = pooling

    def fit(self, obs, inputs=None) -> "MixedCycleModel":
        """Fit on an Observations or a :class:`PooledCohorts`; returns self.

        Parameters
        ----------
        inputs : ndarray, shape (n, 5), optional
            The inputs (:data:`INPUT_COLUMNS`) instead of those read from
            ``obs.meta`` (e.g. with factors a generator dropped held constant).
        """
        if inputs is not None:
            inputs = np.asarray(inputs, dtype=float)
            if inputs.shape != (len(obs.meta), len(INPUT_COLUMNS)):
                raise ValueError(f"inputs of shape {inputs.shape}; expected "
                                 f"({len(obs.meta)}, {len(INPUT_COLUMNS)}): {INPUT_COLUMNS}")
        self._inputs = inputs
        if isinstance(obs, Observations):
            rows_observed = np.broadcast_to(obs.observed, (len(obs), N_VARIABLES))
            self._fit_arrays(obs.W, obs.meta.reset_index(drop=True), rows_observed,
                             np.zeros(len(obs), int), ("",))
        elif isinstance(obs, PooledCohorts):
            cohort = obs.cohort
            X = design_matrix(obs.meta) if inputs is None else inputs
            # the reference cohort alone (mean runner, linear speed effect) sets the levels
            alone = MixedCycleModel(penalties=(np.inf,), degrees=(1,), symmetry=False).fit(
                obs.reference(), inputs=X[cohort == 0])
            offsets = obs.level_offsets(lambda rows: alone.predict(X[rows]))
            W = np.nan_to_num(obs.W) - offsets[cohort][:, None, :]
            self._fit_arrays(W, obs.meta, obs.observed, cohort, obs.names)
            self.offsets_ = offsets
        else:
            raise TypeError(f"obs is a {type(obs).__name__}; expected Observations or "
                            "PooledCohorts (biomotion.pool_cohorts)")
        return self

    def _fit_arrays(self, W, meta, rows_observed, cohort, names) -> None:
        if self.pooling not in ("measured", "em"):
            raise ValueError(f"pooling={self.pooling!r}; expected 'measured' (each variable from "
                             "the cohorts that measured it) or 'em' (EM-PCA imputation)")
        n, N, p = W.shape
        rows_observed = np.asarray(rows_observed, bool)
        self.n_samples_ = N
        self.cohorts_ = tuple(names)
        self.observed_ = np.array([rows_observed[cohort == c][0] for c in range(len(names))])
        self.offsets_ = np.zeros((len(names), N_VARIABLES))
        W = np.where(rows_observed[:, None, :], W, 0.0)
        Wsym = self._symmetrise(W, rows_observed, cohort, meta) if self.symmetry else None
        X = design_matrix(meta) if self._inputs is None else self._inputs
        groups = meta["subject"].astype(str).to_numpy()
        # Variables measured by the same cohorts form a block, fitted on those
        # cohorts' rows ("measured"); "em" fits one block on EM-filled cells.
        by_cohorts = self.observed_.T  # (72, n_cohorts)
        if self.pooling == "em":
            by_cohorts = np.where(by_cohorts.any(axis=1, keepdims=True), True, by_cohorts)
        patterns = [pat for pat in np.unique(by_cohorts, axis=0) if pat.any()]
        self.imputation_ = None
        self.blocks_ = []
        residuals = np.full((n, N, p), np.nan)
        for pat in patterns:
            variables = (by_cohorts == pat).all(axis=1)
            rows = pat[cohort]
            Y = W[rows][..., variables].reshape(int(rows.sum()), -1)
            mask = np.repeat(rows_observed[rows][:, None, variables], N, axis=1).reshape(Y.shape)
            if not mask.all():
                k = self._imputation_rank(W[cohort == 0][..., variables])
                self.imputation_ = MaskedPCA(k).fit(np.where(mask, Y, np.nan))
                Y = self.imputation_.completed_
            transforms = {}
            if Wsym is not None:
                sym = Wsym[rows][..., variables].reshape(Y.shape)
                transforms["symmetric"] = lambda A, sym=sym, mask=mask: np.where(mask, sym, A)
            reg = MixedEffectsRegression(self.penalties, self.degrees).fit(
                X[rows], Y, groups[rows], transforms=transforms, mask=mask)
            self.blocks_.append((variables, reg))
            if reg.cv_residuals_ is not None:
                block = residuals[rows]
                block[..., variables] = reg.cv_residuals_.reshape(int(rows.sum()), N, -1)
                residuals[rows] = block
        self.cv_residuals_ = residuals
        self.regression_ = max(self.blocks_, key=lambda b: b[0].sum())[1]
        self.symmetric_ = {reg.transform_ == "symmetric" for _, reg in self.blocks_} == {True}
        self.bands_ = {}
        if np.isfinite(residuals).any():
            for c, name in enumerate(self.cohorts_):
                here = cohort == c
                if here.sum() >= 2:
                    self.bands_[name] = fit_band(residuals[here], self.observed_[c], groups[here],
                                                 self.band_level, self.band_shrinkage)

    @staticmethod
    def _symmetrise(W, rows_observed, cohort, meta) -> np.ndarray:
        """Each cohort's rows mirrored with its own mask, each stride at its own left-strike
        phase (:func:`left_strike_phases`: never another runner's)."""
        out = W.copy()
        phases = left_strike_phases(meta)
        for c in np.unique(cohort):
            rows = cohort == c
            out[rows] = symmetrise(out[rows], rows_observed[rows][0], 0.5, phases[rows])
        return out

    @staticmethod
    def _imputation_rank(W) -> int:
        """Components parallel analysis keeps for the reference cohort (at least 1)."""
        result = parallel_analysis(W.reshape(len(W), -1), n_iter=200, random_state=0)
        return int(min(max(result.n_retained, 1), len(W) - 2))

    def predict(self, inputs, cohort: str | None = None) -> np.ndarray:
        """Cycles (m, N, 72) in ``cohort``'s frame (default: the reference).

        Parameters
        ----------
        inputs : DataFrame or ndarray (m, 5)
            A DataFrame with age, sex (or gender), height_m, weight_kg,
            speed_m_s, or the inputs as columns :data:`INPUT_COLUMNS`.
        """
        _check_fitted(self, "regression_")
        c = self._cohort_index(cohort)
        X = design_matrix(inputs) if isinstance(inputs, pd.DataFrame) else \
            np.array(inputs, dtype=float, ndmin=2)
        out = np.zeros((len(X), self.n_samples_, N_VARIABLES))
        for variables, reg in self.blocks_:
            out[..., variables] = reg.predict(X).reshape(len(X), self.n_samples_, -1)
        return out + self.offsets_[c]

    def affine(self, cohort: str | None = None):
        """The model as ``cycle = c + x @ A + (x ** 2) @ Q`` for inputs x (:data:`INPUT_COLUMNS`).

        Returns
        -------
        c : ndarray, shape (N * 72,)
        A, Q : ndarray, shape (5, N * 72)
            Sample-major like ``W.reshape(n, -1)``; unmeasured variables 0.
        """
        _check_fitted(self, "regression_")
        N = self.n_samples_
        c = np.zeros((N, N_VARIABLES))
        A = np.zeros((len(INPUT_COLUMNS), N, N_VARIABLES))
        Q = np.zeros_like(A)
        for variables, reg in self.blocks_:
            bc, bl, bq = reg.polynomial()
            c[:, variables] = bc.reshape(N, -1)
            A[:, :, variables] = bl.reshape(len(INPUT_COLUMNS), N, -1)
            Q[:, :, variables] = bq.reshape(len(INPUT_COLUMNS), N, -1)
        c = c + self.offsets_[self._cohort_index(cohort)]
        return c.ravel(), A.reshape(len(INPUT_COLUMNS), -1), Q.reshape(len(INPUT_COLUMNS), -1)

    def band(self, cohort: str | None = None) -> PredictionBand | None:
        """The prediction band in ``cohort``'s frame (None when fitted without CV)."""
        _check_fitted(self, "regression_")
        return self.bands_.get(self.cohorts_[self._cohort_index(cohort)])

    def _cohort_index(self, cohort) -> int:
        if cohort is None:
            return 0
        if cohort not in self.cohorts_:
            raise ValueError(f"cohort={cohort!r}; expected one of {list(self.cohorts_)}")
        return self.cohorts_.index(cohort)
