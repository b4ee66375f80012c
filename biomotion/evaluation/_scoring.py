"""Scoring held-out predictions: which variables count, the metrics, the band's coverage.

Metrics (:mod:`biomotion.evaluation._metrics`): ICC(2,1) per observation and per
curve, ICC(3,1) beside it, SEM and RMSE per curve, RMSE per joint group.  The
headline figures are over the *moving* curves (SD >= 1 deg across the evaluated
cohort); nearly flat curves (toes, wrists, shoulder girdles, secondary axes)
get a small SEM whatever the error and are reported apart, with their count.
Which variables count is decided on the evaluated cohort as a whole, so it is
the same for every model compared.
"""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd

from ..core._motion import Observations
from ..core._skeleton import TRANSLATION_VARIABLES, VARIABLES
from ._metrics import _pair_stats

__all__ = ["MOVING_SD_DEG", "JOINT_GROUPS", "joint_group", "scoring_masks", "score_predictions"]

#: A curve "moves" when its SD across the evaluated cohort (all observations
#: and samples) is at least this (deg); the headline figures are over those.
MOVING_SD_DEG = 1.0

#: Joint groups of the headline RMSE, by segment (the rotation of the segment
#: relative to its parent: the hip is the upper leg's, the knee the lower leg's).
JOINT_GROUPS: dict[str, tuple[str, ...]] = {
    "hip": ("RightUpperLeg", "LeftUpperLeg"),
    "knee": ("RightLowerLeg", "LeftLowerLeg"),
    "ankle": ("RightFoot", "LeftFoot", "RightToe", "LeftToe"),
    "trunk": ("Pelvis", "L5", "L3", "T12", "T8", "Neck", "Head"),
    "arms": ("RightShoulder", "RightUpperArm", "RightForeArm", "RightHand",
             "LeftShoulder", "LeftUpperArm", "LeftForeArm", "LeftHand"),
}
_TINY = 1e-9  # below this SD (deg or m) a variable is treated as constant
_IS_TRANSLATION = np.isin(VARIABLES, TRANSLATION_VARIABLES)


def joint_group(variable: str) -> str:
    """The joint group of a rotation variable (``"hip"``, ..., ``"arms"``); "" for translations."""
    segment, axis = variable.split(".")
    if axis.startswith("t"):
        return ""
    return next((g for g, segs in JOINT_GROUPS.items() if segment in segs), "")


def scoring_masks(train: Observations, target: Observations,
                  moving_sd_deg: float = MOVING_SD_DEG):
    """The variables to score, the moving angles, and the excluded ones with their reason.

    Parameters
    ----------
    train, target : Observations
        The training cohort and the evaluated one (the same for loo/loso).
    moving_sd_deg : float
        An angle moves when its SD across ``target`` is at least this.

    Returns
    -------
    keep, moving : ndarray of bool, shape (72,)
        Scored variables (measured by both, with variance); the moving angles among them.
    excluded : dict of str to str
        Variables left out: ``"unobserved"`` or ``"no variance"``.
    """
    spread = target.W.std(axis=(0, 1))
    excluded = {}
    for j, name in enumerate(VARIABLES):
        if not (train.observed[j] and target.observed[j]):
            excluded[name] = "unobserved"
        elif spread[j] <= _TINY:
            excluded[name] = "no variance"
    keep = np.array([v not in excluded for v in VARIABLES])
    moving = keep & ~_IS_TRANSLATION & (spread >= moving_sd_deg)
    return keep, moving, excluded


def score_predictions(name: str, W: np.ndarray, P: np.ndarray, meta: pd.DataFrame,
                      fold: np.ndarray, keep: np.ndarray, moving: np.ndarray
                      ) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Per-observation and per-curve metrics of one model's predictions.

    Parameters
    ----------
    name : str
        The model's name (the ``model`` column).
    W, P : ndarray, shape (m, N, 72)
        Measured and predicted cycles of the held-out observations.
    meta : DataFrame
        Their meta (``subject``, ``trial``), m rows.
    fold : ndarray of int, shape (m,)
        The fold each was held out in.
    keep, moving : ndarray of bool, shape (72,)
        Variables scored and the angles that move (see :func:`scoring_masks`).

    Returns
    -------
    per_observation, per_curve : DataFrame
        The layouts of :attr:`ValidationResults.per_observation` and
        :attr:`ValidationResults.per_curve`.
    """
    m, n_samples, _ = W.shape
    is_trans = _IS_TRANSLATION
    angles, trans = keep & ~is_trans, keep & is_trans
    base = pd.DataFrame({
        "model": name, "observation": np.arange(m), "fold": fold,
        "subject": meta["subject"].to_numpy(), "trial": meta["trial"].to_numpy(),
    })
    per_obs = base.copy()
    for label, mask in (("", angles), ("_moving", angles & moving), ("_translation", trans)):
        if mask.any():
            forms = _pair_stats(W[:, :, mask].reshape(m, -1), P[:, :, mask].reshape(m, -1))
            per_obs["icc" + label] = forms["ICC2"]
            if label != "_moving":
                per_obs["icc_consistency" + label] = forms["ICC3"]
                per_obs["icc_oneway" + label] = forms["ICC1"]
    # Curves: the N samples of each (observation, variable) are the targets.
    cols = np.flatnonzero(keep)
    forms = _pair_stats(W[:, :, cols], P[:, :, cols], axis=1)  # (m, variables)
    sd, rmse = forms["sd"], forms["rmse"]
    with np.errstate(invalid="ignore"):
        sem_c = sd * np.sqrt(1 - forms["ICC2"])
    names = np.asarray(VARIABLES)[cols]
    per_curve = pd.DataFrame({
        "model": name,
        "observation": np.repeat(np.arange(m), len(cols)),
        "fold": np.repeat(fold, len(cols)),
        "subject": np.repeat(meta["subject"].to_numpy(), len(cols)),
        "variable": np.tile(names, m),
        "kind": np.tile(np.where(is_trans[cols], "translation", "angle"), m),
        "unit": np.tile(np.where(is_trans[cols], "m", "deg"), m),
        "moving": np.tile(moving[cols] | is_trans[cols], m),
        "group": np.tile([joint_group(v) for v in names], m),
        "icc": forms["ICC2"].ravel(), "icc_consistency": forms["ICC3"].ravel(),
        "sem": sem_c.ravel(), "rmse": rmse.ravel(), "pooled_sd": sd.ravel(),
    })
    angle_sem = np.where(is_trans[cols] | ~moving[cols], np.nan, sem_c)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an observation of flat curves
        per_obs["sem_mean"] = np.nanmean(angle_sem, axis=1)
    return per_obs, per_curve


def band_coverage(target: Observations, preds: dict, bands: dict, angles: np.ndarray,
                  moving: np.ndarray) -> pd.DataFrame:
    """Share of the held-out runners' measured samples, and curves, inside each band.

    Parameters
    ----------
    target : Observations
        The held-out observations (W (n, N, 72), meta with ``subject``).
    preds : dict of str to ndarray (n, N, 72)
        Each model's predictions.
    bands : dict of str to (ndarray, ndarray)
        Each model with bands: its pointwise and whole-curve half-widths (n, N, 72)
        (the whole-curve one may be None).
    angles, moving : ndarray of bool, shape (72,)
        Scored angles, and the moving ones.

    Returns
    -------
    DataFrame
        Rows ``model, kind, group, n_units, coverage, ci_low, ci_high, runner_min,
        runner_max, n_runners``: ``kind`` is ``"pointwise"`` (the units are samples)
        or ``"whole-curve"`` (a curve is inside when every sample of it is);
        ``group`` is ``"all"`` (every scored angle), ``"moving"`` or a
        :data:`JOINT_GROUPS` name (its moving angles); the interval is a
        bootstrap over runners (:func:`runner_bootstrap_share`).
    """
    from ._uncertainty import runner_bootstrap_share

    rows = []
    groups = np.array([joint_group(v) for v in VARIABLES])
    runner = target.meta["subject"].astype(str).to_numpy()
    for name, widths in bands.items():
        error = np.abs(target.W - preds[name])
        for kind, width in zip(("pointwise", "whole-curve"), widths):
            if width is None:
                continue
            inside = error <= width  # (n, N, 72)
            for group, cols in (("all", angles), ("moving", moving),
                                *((g, moving & (groups == g)) for g in JOINT_GROUPS)):
                if not cols.any():
                    continue
                units = (inside[..., cols].reshape(len(inside), -1) if kind == "pointwise"
                         else inside[..., cols].all(axis=1))  # (n, samples) or (n, curves)
                per = pd.DataFrame({"runner": runner, "hits": units.sum(axis=1),
                                    "n": units.shape[1]}).groupby("runner", sort=False).sum()
                rows.append({"model": name, "kind": kind, "group": group,
                             "n_units": int(units.size),
                             **_renamed(runner_bootstrap_share(per["hits"], per["n"]))})
    return pd.DataFrame(rows, columns=["model", "kind", "group", "n_units", "coverage", "ci_low",
                                       "ci_high", "runner_min", "runner_max", "n_runners"])


def _renamed(share: dict) -> dict:
    return {"coverage": share.pop("share"), **share}
