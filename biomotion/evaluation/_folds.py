"""The fold plans of the validation protocols, and the Gram matrices folds share.

A fold is ``(train, test)``: integer positions of the training and held-out
observations.  ``loso`` holds out one subject (all of a runner's trials) per
fold, ``loo`` one observation.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..core._motion import Observations

__all__ = ["folds", "PROTOCOLS"]

#: The protocols of :func:`folds` (an external validation is ``validate(holdout=...)``).
PROTOCOLS: tuple[str, ...] = ("loso", "loo")


def folds(obs: Observations, protocol: str = "loso") -> list[tuple[np.ndarray, np.ndarray]]:
    """(train, test) integer positions for each fold of ``protocol``.

    Parameters
    ----------
    obs : Observations
    protocol : {"loso", "loo"}
        Leave one subject out, or one observation out.

    Returns
    -------
    list of (ndarray, ndarray)
        One per subject (in order of first appearance) or per observation.

    Raises
    ------
    ValueError
        An unknown protocol, or a fold with fewer than 3 training observations.
    """
    n = obs.n_observations
    everything = np.arange(n)
    if protocol == "loo":
        groups = everything
    elif protocol == "loso":
        groups = pd.factorize(obs.meta["subject"].astype(str))[0]
    else:
        raise ValueError(f"protocol {protocol!r}; expected 'loo' or 'loso' "
                         "(or pass holdout= for an external validation)")
    plan = [(everything[groups != g], everything[groups == g]) for g in np.unique(groups)]
    if min(len(train) for train, _ in plan) < 3:
        raise ValueError(f"{protocol} leaves fewer than 3 training observations in some fold "
                         f"({n} observations); expected a larger cohort")
    return plan


def centred_gram(flat: np.ndarray) -> np.ndarray:
    """Gram matrix of the rows centred on the cohort mean, (n, n)."""
    Xc = flat - flat.mean(axis=0)
    return Xc @ Xc.T


def fold_gram(gram: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Gram matrix of the training rows centred on their own mean (J G J).

    Re-centring moves every row by the same vector, so the fold's Gram is
    the cohort's, restricted to the rows, double-centred: no pass over the
    N * 72 columns.
    """
    G = gram[np.ix_(rows, rows)]
    r = G.mean(axis=1)
    return G - r[:, None] - r[None, :] + r.mean()
