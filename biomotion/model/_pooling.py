"""Pooling cohorts that measured different variables, at different speeds, in different labs.

Beyond the paper.  Hamner & Delp (2013): 8 men, whole body, 4 speeds each.
BMC-RIC: 45 runners with age, height and weight, right leg only, one speed.
Pooled, speed effects can come from the cohort with speeds and effects of the
runner-level inputs from the larger one.  Three things keep the pooling honest:

1. **Levels.**  Labs define joint zeros differently (marker sets, static
   poses): the pooled cohorts' mean knee angles differ by several degrees at
   the same speed.  Each cohort's level of each variable it shares with the
   reference cohort (a constant offset, the mean over its strides and samples
   of its cycles minus the reference cohort's prediction at its inputs) is
   removed before pooling and added back when predicting in that cohort's
   frame.  Shapes are shared; levels are not.
2. **Masks.**  A cohort's unmeasured variables are filled by EM-PCA
   (:class:`MaskedPCA`) for fitting only; cross-validation and residuals use
   measured cells alone.
3. **Runners.**  Runner labels are prefixed with the cohort (``"bmc-ric:RIC01"``),
   so leave-one-runner-out never splits a runner and never merges two.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..core._motion import Observations
from ..core._skeleton import N_VARIABLES

__all__ = ["PooledCohorts", "pool_cohorts"]


@dataclass(frozen=True, eq=False)
class PooledCohorts:
    """Several cohorts' observations stacked, with the cells each one measured.

    Attributes
    ----------
    W : ndarray, shape (n, N, 72)
        NaN where the row's cohort did not measure the variable.
    meta : DataFrame
        The cohorts' meta columns, ``subject`` prefixed by the cohort, and ``cohort``.
    observed : ndarray of bool, shape (n, 72)
        Variables measured, per row (its cohort's mask).
    names : tuple of str
        Cohort names in order; the first is the reference frame.
    """

    W: np.ndarray
    meta: pd.DataFrame
    observed: np.ndarray
    names: tuple

    @property
    def cohort(self) -> np.ndarray:
        """Cohort index of each row, shape (n,)."""
        return pd.Categorical(self.meta["cohort"], categories=self.names).codes.astype(int)

    def cohort_mask(self, name: str) -> np.ndarray:
        """Variables cohort ``name`` measured, shape (72,)."""
        return self.observed[self.cohort == self.names.index(name)][0]

    def reference(self) -> Observations:
        """The first (reference) cohort alone, as it was given (unmeasured cells 0)."""
        rows = self.cohort == 0
        meta = self.meta[rows].reset_index(drop=True).drop(columns="cohort")
        meta["subject"] = meta["subject"].str.split(":", n=1).str[1]
        return Observations(np.nan_to_num(self.W[rows]), meta, self.cohort_mask(self.names[0]))

    def level_offsets(self, predict_reference) -> np.ndarray:
        """Each cohort's level minus the reference's, per variable, shape (n_cohorts, 72).

        Parameters
        ----------
        predict_reference : callable(rows) -> ndarray (m, N, 72)
            Predictions of a model fitted on the reference cohort alone for
            the pooled rows at integer positions ``rows``.

        Only variables measured by both the cohort and the reference get an
        offset; the others are 0 (nothing to align them with).
        """
        out = np.zeros((len(self.names), N_VARIABLES))
        ref = self.cohort_mask(self.names[0])
        for c, name in enumerate(self.names[1:], start=1):
            rows = np.flatnonzero(self.cohort == c)
            both = ref & self.cohort_mask(name)
            diff = self.W[rows][..., both] - predict_reference(rows)[..., both]
            out[c, both] = diff.mean(axis=(0, 1))
        return out


def pool_cohorts(cohorts) -> PooledCohorts:
    """Stack cohorts (a mapping name -> Observations; the first is the reference frame).

    Raises
    ------
    ValueError
        Fewer than two cohorts, different numbers of samples N, or a repeated name.
    """
    items = list(dict(cohorts).items())
    if len(items) < 2:
        raise ValueError(f"{len(items)} cohort(s) given; pooling needs at least two "
                         "(a mapping of name to Observations)")
    sizes = {name: obs.n_samples for name, obs in items}
    if len(set(sizes.values())) > 1:
        raise ValueError(f"samples per stride differ: {sizes}; expected one common N "
                         "(load every cohort with the same n_samples)")
    Ws, metas, masks = [], [], []
    for name, obs in items:
        if not isinstance(obs, Observations):
            raise TypeError(f"cohort {name!r} is a {type(obs).__name__}; expected Observations")
        W = obs.W.copy()
        W[..., ~obs.observed] = np.nan
        Ws.append(W)
        meta = obs.meta.copy()
        meta["subject"] = f"{name}:" + meta["subject"].astype(str)
        meta["cohort"] = name
        metas.append(meta)
        masks.append(np.broadcast_to(obs.observed, (len(obs), N_VARIABLES)))
    return PooledCohorts(W=np.concatenate(Ws), meta=pd.concat(metas, ignore_index=True),
                         observed=np.concatenate(masks), names=tuple(n for n, _ in items))
