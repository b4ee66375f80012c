"""Contact timing of a synthesised stride: toe-offs and the left foot's strike, predicted.

A cycle starts at the right foot's touchdown (phase 0).  Its other contact
events are predicted from the inputs, as the stride duration is, by ordinary
least squares on the generator's kept factors ``d = [age, height_m,
weight_kg, speed_m_s, gender]``:

- the duty factor, each foot's contact time as a fraction of the stride (the
  mean of the two feet's: runners are close to symmetric, and one value per
  stride halves the noise of two), so that the flight time follows from it
  alone and the contact time in seconds from it and the predicted stride
  duration,
- the left foot strike's phase (fraction of the stride),

from the observations' ``toe_off_phase``, ``left_strike_phase`` and
``left_toe_off_phase`` (fractions of the stride, found by step 1), over the
observations whose strides are running (each stance followed by a flight).  A cohort without those columns (time-normalised tables
such as BMC-RIC, or cohorts extracted before toe-offs were kept) falls back
on the force plates of Hamner & Delp (2013): the mean contact times and
left-strike phase of 8 runners at 2-5 m/s (the calibration in
``biomotion/datasets/data/calibration``), as a log-linear fit in speed over
the cohort's speeds, with a notice.  Both feet get the predicted contact time.

The predicted phases are then :meth:`ContactPhases.limited` to a running
stride (a flight after each stance) and drive the root motion of
:meth:`Cycle.to_motion` (:func:`biomotion.core._foot_lock.lock_cycle`).
"""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd

from ..core._design import INPUT_COLUMNS
from ..core._ground import ContactPhases
from ..core._motion import CONTACT_COLUMNS

__all__: list[str] = []  # used by the generator; the observation columns are core.META_COLUMNS

#: Observation columns the contact model is fitted on (fractions of the stride).
CONTACT_PHASE_COLUMNS: tuple[str, ...] = CONTACT_COLUMNS[:3]
_MIN_ROWS = 3
#: Centre of the quadratic speed term (m/s).
_V_REF = 3.5


class ContactModel:
    """Linear model of the contact timing on the generator's design.

    Attributes (after :meth:`fit` or :meth:`fit_fallback`)
    ----------
    coef_ : ndarray, shape (6, 2)
        Rows for age, height_m, weight_kg, speed_m_s, gender and
        ``(speed_m_s - 3.5)^2`` (zero when not used); columns ``duty factor``
        and ``left strike phase``.
    inputs_ : list of int
        The rows chosen by leave-one-subject-out prediction (see :meth:`fit`).
    intercept_ : ndarray, shape (2,)
    source_ : str
        ``"observations"`` or ``"Hamner & Delp (2013) force plates"``.
    n_fitted_ : int
        Observations with running contact phases (0 for the fallback).
    """

    def fit(self, meta: pd.DataFrame, design: np.ndarray, kept_columns,
            groups=None) -> "ContactModel":
        """Robust regression on the observations that carry running contact phases.

        The inputs are chosen first: among the subsets of ``kept_columns``
        and a quadratic speed term (always with speed when it is kept: the
        duty factor falls with speed and flattens above about 4 m/s, Hamner's
        force plates), the one whose least-squares fit
        predicts held-out runners best (leave-one-subject-out over ``groups``;
        a smaller subset wins ties).  A cohort of a few runners has a few
        heights and weights, and a fit on them alone follows those runners,
        not height or weight.  The chosen inputs are then fitted with Huber's
        loss, so that a toe-off found in the wrong place (a grazing toe, a
        stride without flight) does not pull every synthesised stride.

        Parameters
        ----------
        meta : DataFrame
            Observations meta with the contact phase columns.
        design : ndarray, shape (n, 5)
        kept_columns : sequence of int
            Columns of ``design`` the generator kept.
        groups : array_like, shape (n,), optional
            Subject of each observation (default: each observation its own).

        Returns
        -------
        self

        Raises
        ------
        ValueError
            Fewer than 3 usable rows (use :meth:`fit_fallback`).
        """
        from itertools import combinations

        from sklearn.linear_model import HuberRegressor

        y, ok = self.targets(meta)
        if ok.sum() < _MIN_ROWS:
            raise ValueError(f"{int(ok.sum())} observations have contact phases; expected at "
                             f"least {_MIN_ROWS}")
        # a sixth candidate column, (speed - 3.5)^2: the duty factor flattens above ~4 m/s
        X_all = np.column_stack([design, (design[:, 3] - _V_REF) ** 2])[ok]
        Y = y[ok]
        groups = np.arange(len(meta)) if groups is None else np.asarray(groups)
        g = groups[ok]
        cols = list(kept_columns) + ([5] if 3 in kept_columns else [])
        must = [3] if 3 in cols else []
        others = [c for c in cols if c not in must]
        scale = np.maximum(Y.std(axis=0), 1e-12)
        best, best_err = must, np.inf
        for r in range(len(others) + 1):
            for extra in combinations(others, r):
                subset = must + list(extra)
                err = 0.0
                for label in np.unique(g):
                    test = g == label
                    A = np.column_stack([np.ones((~test).sum()), X_all[~test][:, subset]])
                    B = np.column_stack([np.ones(test.sum()), X_all[test][:, subset]])
                    coef = np.linalg.lstsq(A, Y[~test], rcond=None)[0]
                    err += float((((B @ coef - Y[test]) / scale) ** 2).sum())
                if err < best_err * (1 - 1e-9):
                    best, best_err = subset, err
        self.inputs_ = [c for c in best]
        self.intercept_ = np.zeros(2)
        self.coef_ = np.zeros((6, 2))
        for k in range(2):
            if not best:
                self.intercept_[k] = float(np.median(Y[:, k]))
                continue
            fit = HuberRegressor(alpha=0.0, max_iter=500).fit(X_all[:, best], Y[:, k])
            self.intercept_[k] = fit.intercept_
            self.coef_[best, k] = fit.coef_
        self.source_ = "observations"
        self.n_fitted_ = int(ok.sum())
        return self

    @staticmethod
    def targets(meta: pd.DataFrame):
        """Targets (n, 2) and the rows where they are all finite and valid."""
        n = len(meta)
        if not all(c in meta.columns for c in CONTACT_PHASE_COLUMNS):
            return np.full((n, 2), np.nan), np.zeros(n, bool)
        to, ls, lo = (pd.to_numeric(meta[c], errors="coerce").to_numpy(float)
                      for c in CONTACT_PHASE_COLUMNS)
        with np.errstate(invalid="ignore"):
            y = np.column_stack([0.5 * (to + lo - ls), ls])
            # running strides: a flight after each stance (the left stance ends before the
            # next right strike)
            ok = np.isfinite(y).all(axis=1) & (0 < to) & (to < ls) & (ls < lo) & (lo < 1.0)
        return y, ok

    def fit_fallback(self, speeds: np.ndarray, use_speed: bool) -> "ContactModel":
        """The Hamner & Delp (2013) force-plate means against speed (no contact phases).

        Parameters
        ----------
        speeds : ndarray
            The cohort's speeds (m/s): the log-linear fit covers their range.
        use_speed : bool
            Whether the generator kept speed (else: constants at the mean speed).
        """
        from ..datasets._calibration import load_cycle_model

        model = load_cycle_model()
        grid = (np.linspace(speeds.min(), speeds.max(), 25) if use_speed and np.ptp(speeds) > 0
                else np.array([float(np.mean(speeds))]))
        ph = model.contact_phases(grid)  # (g, 4): touchdown, toe-off, left strike, left toe-off
        y = np.column_stack([0.5 * (ph[:, 1] - ph[:, 0] + ph[:, 3] - ph[:, 2]),
                             ph[:, 2] - ph[:, 0]])
        self.coef_ = np.zeros((6, 2))
        if len(grid) > 1:
            X = np.column_stack([np.ones(len(grid)), grid, (grid - _V_REF) ** 2])
            coef, *_ = np.linalg.lstsq(X, y, rcond=None)
            self.intercept_, self.coef_[3], self.coef_[5] = coef[0], coef[1], coef[2]
        else:
            self.intercept_ = y[0]
        self.source_ = "Hamner & Delp (2013) force plates"
        self.n_fitted_ = 0
        return self

    def predict(self, x: np.ndarray) -> ContactPhases:
        """Contact phases of one stride from its design row ``x`` (5,)."""
        y = (self.intercept_ + x @ self.coef_[:5]
             + (x[3] - _V_REF) ** 2 * self.coef_[5]).tolist()
        return ContactPhases.limited(y[0], y[1], y[1] + y[0], source=self.source_)

    def to_arrays(self) -> dict:
        return {"contact_coef": self.coef_, "contact_intercept": self.intercept_}

    @classmethod
    def from_arrays(cls, coef, intercept, source: str, n_fitted: int) -> "ContactModel":
        out = cls()
        out.coef_ = np.asarray(coef, float).reshape(6, 2)
        out.intercept_ = np.asarray(intercept, float).reshape(2)
        out.source_ = str(source)
        out.n_fitted_ = int(n_fitted)
        return out


def fit_contact(meta: pd.DataFrame, design: np.ndarray, factors) -> tuple[ContactModel, str]:
    """The generator's contact timing and its notice ("" when fitted on every observation).

    From the observations' contact phases (toe-offs known, a flight after each
    stance), else the force-plate means of Hamner & Delp (2013) against speed,
    with a warning.
    """
    cols = [INPUT_COLUMNS.index(f) for f in factors]
    _, ok = ContactModel.targets(meta)
    if ok.sum() >= _MIN_ROWS:
        model = ContactModel().fit(meta, design, cols,
                                   groups=meta["subject"].astype(str).to_numpy())
        if ok.sum() == len(meta):
            return model, ""
        return model, (f"contact timing fitted on the {int(ok.sum())} of {len(meta)} "
                       "observations with running contact phases (toe-offs known, a flight "
                       "after each stance)")
    note = ("the cohort has no contact phases (toe-offs): contact times from the Hamner & "
            "Delp (2013) force plates (means against speed)")
    warnings.warn(note, stacklevel=4)
    return ContactModel().fit_fallback(design[:, 3], "speed_m_s" in factors), note
