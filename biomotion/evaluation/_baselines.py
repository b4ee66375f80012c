"""Simple predictors every validation scores on the same folds as the generator.

A baseline is a small estimator: ``fit(obs_train) -> self`` on the training
runners' :class:`~biomotion.Observations`, then ``predict(meta) -> (m, N, 72)``
cycles for the held-out rows' meta (their age, sex, height_m, weight_kg and
speed_m_s; :func:`biomotion.design_matrix`).  Anything with those two methods
(and a ``label``) can be passed to :func:`biomotion.validate` as a baseline;
scikit-learn's ``clone`` makes a fresh one per fold.
"""

from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator

from ..core._design import INPUT_COLUMNS, design_matrix

__all__ = ["MeanCycle", "LeastSquares", "NearestSpeeds", "Ridge", "LogLinearDuration",
           "BASELINES"]

_TINY = 1e-9  # below this SD an input is treated as constant
_SHORT = {"speed_m_s": "speed", "height_m": "height", "weight_kg": "weight"}


class MeanCycle(BaseEstimator):
    """The grand mean cycle ``w0`` of the training observations, for every input."""

    label = "baseline: grand mean cycle"

    def fit(self, obs) -> "MeanCycle":
        self.mean_ = obs.W.mean(axis=0)
        return self

    def predict(self, meta) -> np.ndarray:
        """``w0`` repeated, shape (m, N, 72)."""
        return np.broadcast_to(self.mean_, (len(meta), *self.mean_.shape))


class _Inputs(BaseEstimator):
    """Shared by the regressions on some of :data:`biomotion.INPUT_COLUMNS`."""

    def _columns(self) -> list[int]:
        unknown = [c for c in self.inputs if c not in INPUT_COLUMNS]
        if unknown or not self.inputs:
            raise ValueError(f"inputs={self.inputs!r}; expected names of {INPUT_COLUMNS}")
        return [INPUT_COLUMNS.index(c) for c in self.inputs]

    def _standardised(self, meta) -> np.ndarray:
        """The used inputs, standardised on the training rows, with an intercept column.

        A held-out value that is unknown (NaN) is the training mean: the input
        adds nothing to that prediction.
        """
        X = design_matrix(meta)[:, self._columns()][:, self.used_]
        Z = np.nan_to_num((X - self.x_mean_) / self.x_sd_)
        return np.column_stack([np.ones(len(Z)), Z])

    def _fit_inputs(self, meta) -> np.ndarray:
        X = design_matrix(meta)[:, self._columns()]
        # Inputs unknown anywhere (e.g. some ages) or constant in the training rows (one sex,
        # one speed) cannot be estimated: they are left out.
        finite = np.isfinite(X).all(axis=0)
        sd = np.zeros(X.shape[1])
        sd[finite] = X[:, finite].std(axis=0)
        self.used_ = finite & (sd > _TINY)
        self.x_mean_ = X[:, self.used_].mean(axis=0)
        self.x_sd_ = X[:, self.used_].std(axis=0)
        return self._standardised(meta)


class LeastSquares(_Inputs):
    """Ordinary least squares of the flattened cycles on some inputs (and their squares).

    The inputs are standardised on the training rows before the minimum-norm
    least-squares solution, so a rank-deficient fold is not dominated by units.

    Parameters
    ----------
    inputs : tuple of str
        Names of :data:`biomotion.INPUT_COLUMNS` (default: all five).
    degree : {1, 2}
        2 adds each input's square (no cross terms): a curved speed effect.
    symmetric : bool
        Fit on the training strides averaged with their mirrored left-foot
        strides (:func:`biomotion.symmetrise`, each at its own left-strike
        phase), as the mixed model may.
    """

    def __init__(self, inputs: tuple[str, ...] = INPUT_COLUMNS, degree: int = 1,
                 symmetric: bool = False):
        self.inputs = inputs
        self.degree = degree
        self.symmetric = symmetric

    @property
    def label(self) -> str:
        every = tuple(self.inputs) == INPUT_COLUMNS
        what = "all inputs" if every else " + ".join(_SHORT.get(c, c) for c in self.inputs)
        if self.degree == 2:
            what += " + its square" if len(self.inputs) == 1 else " + their squares"
        elif not every:
            what += " only"
        else:
            what += ", unpenalised"
        return f"baseline: least squares, {what}" + (
            ", symmetrised strides" if self.symmetric else "")

    def _features(self, A: np.ndarray) -> np.ndarray:
        if self.degree not in (1, 2):
            raise ValueError(f"degree={self.degree!r}; expected 1 or 2")
        return A if self.degree == 1 else np.column_stack([A, A[:, 1:] ** 2])

    def fit(self, obs) -> "LeastSquares":
        A = self._features(self._fit_inputs(obs.meta))
        self.shape_ = obs.W.shape[1:]
        W = obs.W
        if self.symmetric:
            from ..model._symmetry import left_strike_phases, symmetrise

            W = symmetrise(W, obs.observed, 0.5, left_strike_phases(obs.meta))
        self.coef_ = np.linalg.pinv(A) @ W.reshape(len(W), -1)
        return self

    def predict(self, meta) -> np.ndarray:
        A = self._features(self._standardised(meta))
        return (A @ self.coef_).reshape(len(meta), *self.shape_)


class NearestSpeeds(BaseEstimator):
    """The mean of the ``k`` training strides nearest in speed, ``k`` by inner
    leave-one-runner-out CV of the training runners.

    Parameters
    ----------
    ks : tuple of int
        The ``k`` tried (capped at the training strides).
    """

    label = "baseline: nearest speeds (k by inner leave-one-runner-out)"

    def __init__(self, ks: tuple[int, ...] = (1, 2, 3, 4, 6, 8, 12, 16, 24)):
        self.ks = ks

    @staticmethod
    def _mean_of_nearest(v_train, Y, v, k):
        order = np.argsort(np.abs(v[:, None] - v_train[None, :]), axis=1, kind="stable")
        return Y[order[:, :k]].mean(axis=1)

    def fit(self, obs) -> "NearestSpeeds":
        v = design_matrix(obs.meta)[:, 3]
        if not np.isfinite(v).all():
            raise ValueError("NearestSpeeds needs every training stride's speed_m_s")
        Y = obs.W.reshape(len(obs.W), -1)
        groups = obs.meta["subject"].astype(str).to_numpy()
        ks = sorted({min(int(k), len(v) - 1) for k in self.ks if k >= 1}) or [1]
        error = np.zeros(len(ks))
        for runner in np.unique(groups):
            test = groups == runner
            for a, k in enumerate(ks):
                k = min(k, int((~test).sum()))
                guess = self._mean_of_nearest(v[~test], Y[~test], v[test], k)
                error[a] += ((guess - Y[test]) ** 2).sum()
        self.k_ = ks[int(np.argmin(error))]
        self.v_, self.Y_, self.shape_ = v, Y, obs.W.shape[1:]
        return self

    def predict(self, meta) -> np.ndarray:
        v = design_matrix(meta)[:, 3]
        return self._mean_of_nearest(self.v_, self.Y_, v, self.k_).reshape(
            len(meta), *self.shape_)


class Ridge(_Inputs):
    """Ridge regression of the flattened cycles on some inputs, its penalty by inner
    leave-one-runner-out CV of the training runners (the intercept is not penalised).

    Parameters
    ----------
    inputs : tuple of str
        Names of :data:`biomotion.INPUT_COLUMNS` (default: all five).
    penalties : tuple of float
        Penalties tried on the standardised inputs (0: least squares).
    """

    label = "baseline: ridge, all inputs (penalty by inner leave-one-runner-out)"

    def __init__(self, inputs: tuple[str, ...] = INPUT_COLUMNS,
                 penalties: tuple[float, ...] = (0.0, *np.logspace(-2, 4, 13))):
        self.inputs = inputs
        self.penalties = penalties

    @staticmethod
    def _path(Z, Y, penalties):
        """(intercept (P,), coef (q, P)) of the ridge for each penalty, the intercept
        unpenalised: one SVD of the centred inputs serves every penalty (the minimum-norm
        least-squares solution at 0)."""
        z0, y0 = Z.mean(axis=0), Y.mean(axis=0)
        if Z.shape[1] == 0:
            return [(y0, np.zeros((0, Y.shape[1])))] * len(penalties)
        U, sv, Vt = np.linalg.svd(Z - z0, full_matrices=False)
        UtY = U.T @ (Y - y0)  # (r, P)
        keep = sv > sv.max() * 1e-12
        out = []
        for penalty in penalties:
            d = np.where(keep, sv / (sv**2 + penalty + (~keep)), 0.0)
            coef = Vt.T @ (d[:, None] * UtY)
            out.append((y0 - z0 @ coef, coef))
        return out

    def fit(self, obs) -> "Ridge":
        Z = self._fit_inputs(obs.meta)[:, 1:]  # standardised; the intercept apart
        Y = obs.W.reshape(len(obs.W), -1)
        groups = obs.meta["subject"].astype(str).to_numpy()
        # The CV in the row space of the cycles: Y = C Q with orthonormal rows Q, so every
        # squared error is the same on C (n x r, r <= n) as on Y (n x N * 72), at a fraction
        # of the cost.
        U, sv, _ = np.linalg.svd(Y - Y.mean(axis=0), full_matrices=False)
        C = U * sv
        error = np.zeros(len(self.penalties))
        for runner in np.unique(groups):
            test = groups == runner
            for a, (c0, c) in enumerate(self._path(Z[~test], C[~test], self.penalties)):
                error[a] += ((c0 + Z[test] @ c - C[test]) ** 2).sum()
        self.penalty_ = float(self.penalties[int(np.argmin(error))])
        self.intercept_, self.coef_ = self._path(Z, Y, [self.penalty_])[0]
        self.shape_ = obs.W.shape[1:]
        return self

    def predict(self, meta) -> np.ndarray:
        Z = self._standardised(meta)[:, 1:]
        return (self.intercept_ + Z @ self.coef_).reshape(len(meta), *self.shape_)


class LogLinearDuration(_Inputs):
    """Stride duration: exp of OLS of log(stride_duration_s) on some inputs (NaN without data).

    Parameters
    ----------
    inputs : tuple of str
        Names of :data:`biomotion.INPUT_COLUMNS` (default: speed only).
    """

    label = "baseline: log-linear on speed only"

    def __init__(self, inputs: tuple[str, ...] = ("speed_m_s",)):
        self.inputs = inputs

    def fit(self, obs) -> "LogLinearDuration":
        X = design_matrix(obs.meta)[:, self._columns()]
        y = np.asarray(obs.meta["stride_duration_s"], dtype=float)
        ok = np.isfinite(y) & (y > 0) & np.isfinite(X).all(axis=1)
        self.coef_ = None
        if ok.sum() >= X.shape[1] + 2:
            A = np.column_stack([np.ones(ok.sum()), X[ok]])
            self.coef_, *_ = np.linalg.lstsq(A, np.log(y[ok]), rcond=None)
        return self

    def predict(self, meta) -> np.ndarray:
        """Stride durations (s), shape (m,)."""
        X = design_matrix(meta)[:, self._columns()]
        if self.coef_ is None:
            return np.full(len(X), np.nan)
        return np.exp(np.column_stack([np.ones(len(X)), X]) @ self.coef_)


#: The baselines :func:`biomotion.validate` scores unless told otherwise, by name: the
#: strongest simple predictors found for runners never seen, and the mean cycle and the
#: unpenalised fit on every input beside them.
BASELINES: dict[str, BaseEstimator] = {
    "mean_cycle": MeanCycle(),
    "least_squares_speed": LeastSquares(("speed_m_s",)),
    "least_squares_speed2": LeastSquares(("speed_m_s",), degree=2),
    "least_squares_speed2_sym": LeastSquares(("speed_m_s",), degree=2, symmetric=True),
    "nearest_speeds": NearestSpeeds(),
    "ridge": Ridge(),
    "least_squares": LeastSquares(),
}
