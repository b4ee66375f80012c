"""Validation of the generator (the paper's eqs. 7-8, Figs. 4-5).

Metrics (:mod:`biomotion.evaluation._metrics`): ICC(2,1) per observation and per curve,
ICC(3,1) beside it, SEM and RMSE per curve, RMSE per joint group, and the
stride duration's R^2 and RMSE.  The headline figures are over the *moving*
curves (SD >= 1 deg across the evaluated cohort); nearly flat curves (toes,
wrists, shoulder girdles, secondary axes) get a small SEM whatever the error
and are reported apart, with their count.

Protocols (:func:`validate`): ``loo`` leaves one observation out, ``loso`` one
subject (all of a runner's trials), and ``holdout=`` fits on one cohort and
evaluates on another.  Each fold refits the whole generator (PCA, parallel
analysis, component choice, regression) and two baselines on the same
training rows: the grand mean cycle, and ordinary least squares of the
flattened cycles on the same inputs; the stride duration beside a speed-only
log-linear model.

Speed: the folds give the same predictions as refitting everything from
scratch (tested); they only avoid work that does not depend on the held-out
rows: the identity null's random curves are simulated once per training size,
and each fold's n x n Gram matrix is cut out of the cohort's instead of being
recomputed.
"""

from __future__ import annotations

import contextlib
import json
import os
import warnings
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ._metrics import _pair_stats
from ..core._motion import Observations
from ..core._skeleton import TRANSLATION_VARIABLES, VARIABLES

__all__ = ["validate", "ValidationResults", "PAPER_VALIDATION", "VALIDATION_MODELS", "BASELINES",
           "DURATION_MODELS", "JOINT_GROUPS", "joint_group", "MOVING_SD_DEG"]

#: The paper's validation figures (leave-one-out, 105 observations).
PAPER_VALIDATION: dict[str, dict[str, float]] = {
    "icc_per_observation": {"mean": 0.91, "sd": 0.04, "p5": 0.829, "p95": 0.971},
    "sem_per_curve_deg": {"mean": 4.16, "sd": 6.80, "p5": 0.41, "p95": 14.23},
}

#: Predictors every :func:`validate` scores: the generator and its three baselines
#: (models added with ``compare=`` or ``pool_with=`` are named by their preset).
VALIDATION_MODELS: dict[str, str] = {
    "generator": "generator",
    "mean_cycle": "baseline: grand mean cycle",
    "least_squares_speed": "baseline: least squares, speed only",
    "least_squares": "baseline: least squares, all inputs",
}
#: The baselines among them.
BASELINES: tuple[str, ...] = ("mean_cycle", "least_squares_speed", "least_squares")

#: Stride-duration predictors compared by :func:`validate`.
DURATION_MODELS: dict[str, str] = {
    "generator": "generator (log-linear on the factors)",
    "speed_only": "baseline: log-linear on speed only",
}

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


def joint_group(variable: str) -> str:
    """The joint group of a rotation variable (``"hip"``, ..., ``"arms"``); "" for translations."""
    segment, axis = variable.split(".")
    if axis.startswith("t"):
        return ""
    return next((g for g, segs in JOINT_GROUPS.items() if segment in segs), "")


_INPUTS = ["age", "sex", "height_m", "weight_kg", "speed_m_s"]
_TINY = 1e-9  # below this SD (deg or m) a variable is treated as constant


# --------------------------------------------------------------------------- folds

def _folds(obs: Observations, protocol: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """(train, test) integer positions for each fold of ``protocol``."""
    n = obs.n_observations
    everything = np.arange(n)
    if protocol == "loo":
        groups = everything
    elif protocol == "loso":
        groups = pd.factorize(obs.meta["subject"].astype(str))[0]
    else:
        raise ValueError(f"protocol {protocol!r}; expected 'loo' or 'loso' "
                         "(or pass holdout= for an external validation)")
    folds = [(everything[groups != g], everything[groups == g]) for g in np.unique(groups)]
    if min(len(train) for train, _ in folds) < 3:
        raise ValueError(f"{protocol} leaves fewer than 3 training observations in some fold "
                         f"({n} observations); expected a larger cohort")
    return folds


def _numeric_inputs(meta: pd.DataFrame) -> np.ndarray:
    """The five inputs as numbers (n, 5): age, sex (0 = man, 1 = woman), height, weight, speed."""
    cols = meta[_INPUTS].copy()
    cols["sex"] = cols["sex"].astype(str).str.strip().str.upper().map({"M": 0.0, "F": 1.0})
    return cols.apply(pd.to_numeric, errors="coerce").to_numpy(dtype=float)


def _least_squares(x_train: np.ndarray, y_train: np.ndarray, x_test: np.ndarray) -> np.ndarray:
    """OLS of flattened cycles ``y_train`` (n, N * 72) on the inputs; predictions (m, N * 72).

    Inputs missing anywhere (e.g. unknown ages) or constant in the training
    rows (one sex, one speed) are dropped: OLS cannot estimate them.  The
    inputs are standardised on the training rows before the minimum-norm
    least-squares solution, so a rank-deficient fold is not dominated by units.
    """
    usable = np.isfinite(x_train).all(0) & np.isfinite(x_test).all(0)
    a, b = x_train[:, usable], x_test[:, usable]
    mu, sd = a.mean(0), a.std(0)
    keep = sd > _TINY
    a, b = (a[:, keep] - mu[keep]) / sd[keep], (b[:, keep] - mu[keep]) / sd[keep]
    a = np.column_stack([np.ones(len(a)), a])
    b = np.column_stack([np.ones(len(b)), b])
    return b @ (np.linalg.pinv(a) @ y_train)


# --------------------------------------------------------------------------- scoring

def _evaluated(train: Observations, target: Observations):
    """Variables to score and the excluded ones with their reason."""
    spread = target.W.std(axis=(0, 1))
    excluded = {}
    for j, name in enumerate(VARIABLES):
        if not (train.observed[j] and target.observed[j]):
            excluded[name] = "unobserved"
        elif spread[j] <= _TINY:
            excluded[name] = "no variance"
    keep = np.array([v not in excluded for v in VARIABLES])
    return keep, excluded


def _score(name: str, W: np.ndarray, P: np.ndarray, meta: pd.DataFrame, fold: np.ndarray,
           keep: np.ndarray, moving: np.ndarray) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Per-observation and per-curve metrics of predictions ``P`` of ``W`` (m, N, 72).

    ``moving`` (72,) marks the angles that move (SD >= MOVING_SD_DEG).
    """
    m, n_samples, _ = W.shape
    is_trans = np.isin(VARIABLES, TRANSLATION_VARIABLES)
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


def _log_linear(x_train: np.ndarray, y_train: np.ndarray, x_test: np.ndarray) -> np.ndarray:
    """exp of an OLS of log(y) on the columns of x (with intercept); NaN without data."""
    ok = np.isfinite(y_train) & (y_train > 0) & np.isfinite(x_train).all(axis=1)
    if ok.sum() < x_train.shape[1] + 2:
        return np.full(len(x_test), np.nan)
    A = np.column_stack([np.ones(ok.sum()), x_train[ok]])
    coef, *_ = np.linalg.lstsq(A, np.log(y_train[ok]), rcond=None)
    return np.exp(np.column_stack([np.ones(len(x_test)), x_test]) @ coef)


# --------------------------------------------------------------------------- protocols

def _blas_threads(n_values: int):
    """One BLAS thread for paper-sized folds.

    A fold's products and SVDs (about 100 x 3600) are too small to share out:
    with OpenBLAS's default threads a loo at paper size took 25 s instead of
    6 s on a 2-core machine with one core busy (measured, docs/validation.md).
    Large cohorts keep the default.
    """
    if n_values > 2_000_000:
        return contextlib.nullcontext()
    from threadpoolctl import threadpool_limits  # a dependency of scikit-learn

    return threadpool_limits(limits=1, user_api="blas")


def _inputs(test: pd.DataFrame, train_ages: np.ndarray, gen) -> pd.DataFrame:
    """The generator's inputs for held-out rows.

    Unknown ages are imputed with the training mean age, as the generator does
    when it fits; the column is dropped when the fitted model has no age factor.
    """
    factors = getattr(gen, "factors_", None)
    if np.isnan(train_ages).all() or (factors is not None and "age" not in factors):
        return test.drop(columns="age")
    if test["age"].isna().any():
        test = test.assign(age=test["age"].fillna(np.nanmean(train_ages)))
    return test


def validate(obs: Observations, protocol: str = "loso", *, holdout: Observations | None = None,
             preset: str | None = None, generator_params: dict | None = None,
             compare=(), pool_with: dict | None = None,
             progress=None, moving_sd_deg: float = MOVING_SD_DEG,
             n_jobs: int | None = None) -> "ValidationResults":
    """Validate the generator, other presets and the baselines on held-out observations.

    Parameters
    ----------
    obs : Observations
        The cohort, W of shape (n, N, 72).
    protocol : {"loso", "loo"}
        Leave one subject out (all trials of a runner: generalising to a new
        person, the headline) or one observation out (the paper's protocol,
        flattered by the runner's other trials).  Ignored when ``holdout`` is
        given.
    holdout : Observations, optional
        External validation: fit once on ``obs``, evaluate on ``holdout``
        (same number of samples N).
    preset : str, optional
        A generator preset (:data:`biomotion.PRESETS`, e.g. ``"paper"``);
        ``generator_params`` override it.
    generator_params : dict, optional
        Keyword arguments of :class:`biomotion.BioMotionGenerator`.
    compare : sequence of str
        More presets fitted and scored on the same folds, each named by its
        preset in the results (e.g. ``("paper", "mixed")``).
    pool_with : mapping of str to Observations, optional
        Other cohorts (name -> observations, same N) added to every training
        fold of each ``regression="mixed"`` model, as a further model named
        ``"<name>+pooled"`` (``"generator+pooled"`` for the generator): the
        held-out runners are always this cohort's, predicted in its frame.
    progress : callable(done, total), optional
        Called after each fold (e.g. a progress bar).
    moving_sd_deg : float
        Angles whose SD across the evaluated cohort is at least this are the
        "moving" curves of the headline figures; the others are reported
        apart.
    n_jobs : int, optional
        Folds fitted at once, in threads (default: 2, or 1 on a one-core
        machine).  The results do not depend on it.

    Returns
    -------
    ValidationResults
    """
    from ..model._generator import BioMotionGenerator  # the generator imports nothing from here
    from ..model._pooling import pool_cohorts
    from ..model._presets import preset_params

    if not isinstance(obs, Observations):
        raise TypeError(f"obs is {type(obs).__name__}; expected biomotion.Observations")
    params = {**(preset_params(preset) if preset is not None else {}),
              **dict(generator_params or {})}
    generators = {"generator": params}
    for name in compare:
        if name in generators or name in BASELINES or name in VALIDATION_MODELS:
            raise ValueError(f"compare={tuple(compare)!r}: {name!r} is given twice or names a "
                             "baseline; expected distinct preset names")
        generators[name] = preset_params(name)
    pool_with = dict(pool_with or {})
    for other, data in pool_with.items():
        if not isinstance(data, Observations) or data.n_samples != obs.n_samples:
            raise ValueError(f"pool_with[{other!r}] must be Observations with "
                             f"{obs.n_samples} samples per stride like the cohort")
    if pool_with:
        for name, p in list(generators.items()):
            if p.get("regression") == "mixed":
                generators[f"{name}+pooled"] = {**p, "_pooled": True}
        if not any(p.get("_pooled") for p in generators.values()):
            raise ValueError("pool_with= needs a regression='mixed' model (preset='mixed' "
                             "or compare=('mixed',)): only the mixed model pools cohorts")
    model_names = (*generators, *BASELINES)
    pool_ages = [pd.to_numeric(d.meta["age"], errors="coerce").to_numpy(float)
                 for d in pool_with.values()]
    if holdout is not None:
        if holdout.n_samples != obs.n_samples:
            raise ValueError(f"holdout has {holdout.n_samples} samples per cycle and the "
                             f"training cohort {obs.n_samples}; expected the same N")
        protocol = "external"
        target = holdout
        folds = [(np.arange(obs.n_observations), np.arange(holdout.n_observations))]
    else:
        target = obs
        folds = _folds(obs, protocol)
    keep, excluded = _evaluated(obs, target)
    is_trans = np.isin(VARIABLES, TRANSLATION_VARIABLES)
    moving = keep & ~is_trans & (target.W.std(axis=(0, 1)) >= moving_sd_deg)
    preds = {name: np.zeros(target.W.shape) for name in model_names}
    bands: dict[str, np.ndarray] = {}
    durations = {name: np.full(target.n_observations, np.nan) for name in DURATION_MODELS}
    fold_of = np.zeros(target.n_observations, int)
    notes: list[str] = []
    # Horn's random eigenvalue curves depend only on the training shape (n, p),
    # the iterations, quantile and seed, never on the data: simulate them once
    # per training size and hand them to the later folds (all loo folds share
    # one size; loso folds one per number of trials a runner has).
    pa_references: dict[int, object] = {}
    x_obs, x_target = _numeric_inputs(obs.meta), _numeric_inputs(target.meta)
    inputs = target.meta[_INPUTS].reset_index(drop=True)
    inputs["age"] = pd.to_numeric(inputs["age"], errors="coerce")
    dur_obs = pd.to_numeric(obs.meta["stride_duration_s"], errors="coerce").to_numpy(float)
    flat = obs.W.reshape(obs.n_observations, -1)
    gram = _centred_gram(flat) if holdout is None else None
    def fit_one(p, train, train_idx):
        fit_args = {"pa_reference": pa_references.get(len(train_idx))}
        if p.get("_pooled"):
            data = pool_cohorts({"cohort": train, **pool_with})
            return BioMotionGenerator(**{k: v for k, v in p.items() if k != "_pooled"}).fit(data)
        if gram is not None and p.get("regression", "pls") == "pls":
            fit_args["_gram"] = _fold_gram(gram, train_idx)
        gen = BioMotionGenerator(**p).fit(train, **fit_args)
        if getattr(gen, "parallel_", None) is not None:
            pa_references.setdefault(len(train_idx), gen.parallel_)
        return gen

    def run_fold(train_idx, test_idx):
        """Fit on the training rows, predict the held-out ones (no shared state written)."""
        train = obs.subset(train_idx)
        shape = (len(test_idx), *obs.W.shape[1:])
        cycles, widths = {}, {}
        for name, p in generators.items():
            gen = fit_one(p, train, train_idx)
            # the held-out runners' cohort is the reference frame of a pooled fit
            ages = x_obs[train_idx, 0] if not p.get("_pooled") else np.concatenate(
                [x_obs[train_idx, 0], *pool_ages])
            held_out = _inputs(inputs.iloc[test_idx], ages, gen)
            if name == "generator":
                cycles[name], durations = gen.predict_with_duration(held_out)
            else:
                cycles[name] = gen.predict(held_out)
            band = gen.band() if hasattr(gen, "band") else None
            if band is not None:
                widths[name] = np.broadcast_to(band.half_width, shape)
        cycles.update({
            "mean_cycle": np.broadcast_to(train.W.mean(axis=0), shape),
            "least_squares_speed": _least_squares(x_obs[train_idx, 4:5], flat[train_idx],
                                                  x_target[test_idx, 4:5]).reshape(shape),
            "least_squares": _least_squares(x_obs[train_idx], flat[train_idx],
                                            x_target[test_idx]).reshape(shape),
        })
        return cycles, widths, {
            "generator": durations,
            "speed_only": _log_linear(x_obs[train_idx, 4:5], dur_obs[train_idx],
                                      x_target[test_idx, 4:5]),
        }

    jobs = max(1, min(int(n_jobs) if n_jobs is not None else min(2, os.cpu_count() or 1),
                      len(folds)))
    # One recorder for every fold: warnings.catch_warnings is process-wide,
    # so it is entered once here, not in the worker threads.
    with _blas_threads(flat.size), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with ThreadPoolExecutor(max_workers=jobs) as pool:
            # Folds are independent; numpy releases the GIL in its heavy parts,
            # so two threads use both cores.  Results go back in fold order and
            # progress is reported from this (the caller's) thread.
            futures = {pool.submit(run_fold, tr, te): i for i, (tr, te) in enumerate(folds)}
            for done, future in enumerate(as_completed(futures), 1):
                i = futures[future]
                test_idx = folds[i][1]
                cycles, widths, strides = future.result()
                for name, values in cycles.items():
                    preds[name][test_idx] = values
                for name, values in widths.items():
                    bands.setdefault(name, np.full(target.W.shape, np.nan))[test_idx] = values
                for name, values in strides.items():
                    durations[name][test_idx] = values
                fold_of[test_idx] = i
                if progress is not None:
                    progress(done, len(folds))
    for w in caught:
        if str(w.message) not in notes:
            notes.append(str(w.message))
    scored = [_score(name, target.W, preds[name], target.meta, fold_of, keep, moving)
              for name in model_names]
    coverage = _coverage(target, preds, bands, keep & ~is_trans, moving)
    measured = pd.to_numeric(target.meta["stride_duration_s"], errors="coerce").to_numpy(float)
    duration = pd.concat([pd.DataFrame({
        "model": name, "observation": np.arange(target.n_observations), "fold": fold_of,
        "subject": target.meta["subject"].to_numpy(), "measured_s": measured,
        "predicted_s": durations[name]}) for name in DURATION_MODELS], ignore_index=True)
    flat_names = tuple(v for j, v in enumerate(VARIABLES) if keep[j] and not is_trans[j]
                       and not moving[j])
    return ValidationResults(
        protocol=protocol,
        n_folds=len(folds),
        per_observation=pd.concat([s[0] for s in scored], ignore_index=True),
        per_curve=pd.concat([s[1] for s in scored], ignore_index=True),
        excluded=excluded,
        folds=tuple(test for _, test in folds),
        predictions=preds,
        notes=tuple(notes),
        n_subjects=int(target.meta["subject"].nunique()),
        duration=duration,
        moving_sd_deg=float(moving_sd_deg),
        flat_variables=flat_names,
        models=model_names,
        labels=_labels(generators, preset, pool_with),
        band_coverage=coverage,
    )


def _labels(generators: dict, preset: str | None, pool_with: dict) -> dict:
    """Readable names of the models: the generator's preset and regression, the baselines."""
    out = {}
    for name, p in generators.items():
        base = name.split("+")[0]
        what = ("mixed model" if p.get("regression") == "mixed" else "PCA + PLS + gender")
        if base == "generator":
            label = f"generator ({preset + ' preset: ' if preset else ''}{what})"
        else:
            label = f"{base} preset ({what})"
        if p.get("_pooled"):
            label += f", pooled with {', '.join(pool_with)}"
        out[name] = label
    out.update({name: VALIDATION_MODELS[name] for name in BASELINES})
    return out


def _coverage(target: Observations, preds: dict, bands: dict, angles: np.ndarray,
              moving: np.ndarray) -> pd.DataFrame:
    """Share of measured held-out samples inside each model's band, per joint group.

    Rows ``model, group, n_samples, coverage``: ``group`` is ``"all"``
    (every scored angle), ``"moving"`` or a :data:`JOINT_GROUPS` name (its
    moving angles).
    """
    rows = []
    groups = np.array([joint_group(v) for v in VARIABLES])
    for name, width in bands.items():
        inside = np.abs(target.W - preds[name]) <= width
        for group, cols in (("all", angles), ("moving", moving),
                            *((g, moving & (groups == g)) for g in JOINT_GROUPS)):
            if cols.any():
                rows.append({"model": name, "group": group, "n_samples": int(
                    inside[..., cols].size), "coverage": float(inside[..., cols].mean())})
    return pd.DataFrame(rows, columns=["model", "group", "n_samples", "coverage"])


def _centred_gram(flat: np.ndarray) -> np.ndarray:
    """Gram matrix of the rows centred on the cohort mean, (n, n)."""
    Xc = flat - flat.mean(axis=0)
    return Xc @ Xc.T


def _fold_gram(gram: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Gram matrix of the training rows centred on their own mean (J G J).

    Re-centring moves every row by the same vector, so the fold's Gram is
    the cohort's, restricted to the rows, double-centred: no pass over the
    N * 72 columns.
    """
    G = gram[np.ix_(rows, rows)]
    r = G.mean(axis=1)
    return G - r[:, None] - r[None, :] + r.mean()


# --------------------------------------------------------------------------- results

def _describe(values) -> dict[str, float]:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return {"n": 0, "mean": np.nan, "sd": np.nan, "p5": np.nan, "p95": np.nan}
    return {"n": int(v.size), "mean": float(v.mean()),
            "sd": float(v.std(ddof=1)) if v.size > 1 else np.nan,
            "p5": float(np.percentile(v, 5)), "p95": float(np.percentile(v, 95))}


def _excluded_text(excluded: dict) -> str:
    if not excluded:
        return ""
    if len(excluded) <= 6:
        return " (" + ", ".join(f"{v}: {r}" for v, r in excluded.items()) + ")"
    reasons = pd.Series(excluded).value_counts()
    return " (" + ", ".join(f"{n} {r}" for r, n in reasons.items()) + ")"


#: (key, heading, table, column, subset) of each summary figure.  ``subset``:
#: None (every row), "angle", "moving", "flat", "translation" or "group:<name>".
_METRICS = (
    ("sem_per_curve_deg", "SEM per curve, moving angles, deg (the paper's Fig. 5)",
     "curve", "sem", "moving"),
    ("rmse_per_curve_deg", "RMSE per curve, moving angles, deg", "curve", "rmse", "moving"),
    ("icc_per_curve", "ICC(2,1) per curve, moving angles (stricter)", "curve", "icc", "moving"),
    ("icc_per_observation", "ICC(2,1) per observation, all angles (the paper's Fig. 4)",
     "obs", "icc", None),
    ("icc_per_observation_moving", "ICC(2,1) per observation, moving angles",
     "obs", "icc_moving", None),
    ("icc_consistency_per_observation", "ICC(3,1) per observation, all angles (consistency)",
     "obs", "icc_consistency", None),
    *((f"rmse_deg_{g}", f"RMSE per curve, {g}, moving angles, deg", "curve", "rmse", f"group:{g}")
      for g in JOINT_GROUPS),
    *((f"sem_deg_{g}", f"SEM per curve, {g}, moving angles, deg", "curve", "sem", f"group:{g}")
      for g in JOINT_GROUPS),
    ("sem_per_curve_deg_flat", "SEM per curve, flat angles, deg (apart: small whatever the "
     "error)", "curve", "sem", "flat"),
    ("rmse_per_curve_deg_flat", "RMSE per curve, flat angles, deg", "curve", "rmse", "flat"),
    ("sem_per_curve_deg_all", "SEM per curve, all angles (moving and flat), deg",
     "curve", "sem", "angle"),
    ("sem_per_curve_m", "SEM per curve, translations, m", "curve", "sem", "translation"),
)


@dataclass(frozen=True, eq=False)
class ValidationResults:
    """Results of :func:`validate` for the generator and its baselines.

    Attributes
    ----------
    protocol : str
        ``"loo"``, ``"loso"`` or ``"external"``.
    n_folds : int
        Number of refits.
    per_observation : DataFrame
        One row per (model, held-out observation): ``icc`` (ICC(2,1) over all
        of the observation's angle values x samples, the paper's Fig. 4),
        ``icc_moving`` (the same over the moving angles), ``icc_consistency``
        (ICC(3,1)), ``icc_oneway`` (ICC(1,1)), the same with suffix
        ``_translation`` for the root translations, and ``sem_mean`` (mean of
        its per-curve SEMs over the moving angles, deg).
    per_curve : DataFrame
        One row per (model, observation, variable): ``icc``,
        ``icc_consistency``, ``sem``, ``rmse``, ``pooled_sd``, ``kind``
        (``angle`` / ``translation``), ``unit`` (deg / m), ``moving`` (SD
        across the cohort >= ``moving_sd_deg``; True for translations) and
        ``group`` (joint group, :data:`JOINT_GROUPS`).
    excluded : dict
        Variables left out, with the reason (``unobserved``, ``no variance``).
    folds : tuple of ndarray
        Positions of the held-out observations of each fold.
    predictions : dict of ndarray (m, N, 72)
        Each model's held-out predictions.
    notes : tuple of str
        Distinct warnings raised while fitting and predicting the folds.
    n_subjects : int
        Runners among the held-out observations.
    duration : DataFrame
        One row per (model, held-out observation) of :data:`DURATION_MODELS`:
        ``measured_s``, ``predicted_s`` (NaN where unknown).
    moving_sd_deg : float
        The SD (deg) from which an angle counts as moving.
    flat_variables : tuple of str
        The scored angles below it, reported apart.
    models : tuple of str
        Every model scored, in order: ``generator``, the compared presets,
        the pooled variants, then the baselines.
    labels : dict of str to str
        A readable name of each model.
    band_coverage : DataFrame
        Models with a prediction band (the mixed model): ``model, group,
        n_samples, coverage``, the share of the held-out runners' measured
        angle samples inside the band, over all scored angles (``all``), the
        moving ones (``moving``) and each joint group's moving angles.
    baselines : tuple of str
        The baselines' names in the ``model`` columns (:data:`BASELINES`).
    """

    protocol: str
    n_folds: int
    per_observation: pd.DataFrame
    per_curve: pd.DataFrame
    excluded: dict = field(default_factory=dict)
    folds: tuple = ()
    predictions: dict = field(default_factory=dict, repr=False)
    notes: tuple = ()
    n_subjects: int = 0
    duration: pd.DataFrame = field(default_factory=pd.DataFrame, repr=False)
    moving_sd_deg: float = MOVING_SD_DEG
    flat_variables: tuple = ()
    models: tuple = tuple(VALIDATION_MODELS)
    labels: dict = field(default_factory=lambda: dict(VALIDATION_MODELS))
    band_coverage: pd.DataFrame = field(default_factory=pd.DataFrame, repr=False)

    @property
    def baselines(self) -> tuple[str, ...]:
        """Names of the baselines scored on the same folds as the generator."""
        return tuple(m for m in self.models if m in BASELINES)

    @property
    def n_observations(self) -> int:
        return int((self.per_observation["model"] == "generator").sum())

    def table(self, metric: str = "sem_per_curve_deg") -> pd.DataFrame:
        """One metric's mean for every model, with its ratio to each baseline.

        Returns
        -------
        DataFrame
            Indexed by model (in :attr:`models` order): ``label``, ``mean`` and
            ``vs_<baseline>`` (the mean divided by that baseline's).
        """
        stats = self.stats()
        part = stats[stats["metric"] == metric].set_index("model").reindex(list(self.models))
        if part["n"].isna().all():
            raise ValueError(f"metric {metric!r}; expected one of {sorted(stats['metric'].unique())}")
        out = pd.DataFrame({"label": [self.labels[m] for m in self.models],
                            "mean": part["mean"].to_numpy()}, index=list(self.models))
        for b in self.baselines:
            out[f"vs_{b}"] = out["mean"] / out.loc[b, "mean"]
        return out

    def _values(self, model: str, table: str, column: str, subset: str | None) -> pd.Series:
        df = self.per_observation if table == "obs" else self.per_curve
        rows = df["model"] == model
        if column not in df:
            return pd.Series(dtype=float)
        if subset in ("angle", "translation"):
            rows &= df["kind"] == subset
        elif subset == "moving":
            rows &= (df["kind"] == "angle") & df["moving"]
        elif subset == "flat":
            rows &= (df["kind"] == "angle") & ~df["moving"]
        elif subset is not None and subset.startswith("group:"):
            rows &= (df["kind"] == "angle") & df["moving"] & (df["group"] == subset[6:])
        return df.loc[rows, column]

    def stats(self) -> pd.DataFrame:
        """Tidy summary: one row per (metric, model) with n, mean, sd, p5, p95."""
        rows = []
        for key, _, table, column, subset in _METRICS:
            for model in self.models:
                rows.append({"metric": key, "model": model,
                             **_describe(self._values(model, table, column, subset))})
        return pd.DataFrame(rows)

    def duration_stats(self) -> pd.DataFrame:
        """Stride-duration accuracy on the held-out trials, per model.

        Returns
        -------
        DataFrame
            ``model``, ``n`` (held-out trials with a measured duration),
            ``r2`` (1 - sum of squared errors / sum of squares about the
            measured mean: for loo, the PRESS-based Q^2), ``rmse_ms`` and
            ``mae_ms``; empty when the cohort has no measured durations.
        """
        rows = []
        df = self.duration
        for model in DURATION_MODELS:
            part = df[(df["model"] == model)] if len(df) else df
            y = part["measured_s"].to_numpy(float) if len(part) else np.zeros(0)
            yhat = part["predicted_s"].to_numpy(float) if len(part) else np.zeros(0)
            ok = np.isfinite(y) & np.isfinite(yhat)
            if ok.sum() < 2:
                continue
            err = yhat[ok] - y[ok]
            ss = ((y[ok] - y[ok].mean()) ** 2).sum()
            rows.append({"model": model, "n": int(ok.sum()),
                         "r2": float(1 - (err**2).sum() / ss) if ss > 0 else np.nan,
                         "rmse_ms": float(1000 * np.sqrt((err**2).mean())),
                         "mae_ms": float(1000 * np.abs(err).mean())})
        return pd.DataFrame(rows, columns=["model", "n", "r2", "rmse_ms", "mae_ms"])

    def per_variable(self, model: str = "generator") -> pd.DataFrame:
        """Mean ICC, SEM and RMSE of each variable's curves for one model."""
        df = self.per_curve[self.per_curve["model"] == model]
        return (df.groupby(["variable", "kind", "unit", "moving", "group"], sort=False)
                [["icc", "sem", "rmse"]].mean().reset_index())

    def histogram(self, metric: str = "icc", bins: int = 20,
                  curves: str = "moving") -> pd.DataFrame:
        """Histogram data for the paper's Fig. 4 (``"icc"``) or Fig. 5 (``"sem"``).

        ``curves`` (for ``"sem"``): ``"moving"`` (the headline), ``"flat"`` or
        ``"all"`` angles.  Common bin edges for all models; rows ``model,
        bin_low, bin_high, count``.
        """
        subsets = {"moving": "moving", "flat": "flat", "all": "angle"}
        if metric not in ("icc", "sem"):
            raise ValueError(f"metric {metric!r}; expected 'icc' (Fig. 4) or 'sem' (Fig. 5)")
        if curves not in subsets:
            raise ValueError(f"curves {curves!r}; expected one of {sorted(subsets)}")
        source = ("obs", "icc", None) if metric == "icc" else ("curve", "sem", subsets[curves])
        values = {m: self._values(m, *source).to_numpy(dtype=float)
                  for m in self.models}
        pooled = np.concatenate(list(values.values()))
        edges = np.histogram_bin_edges(pooled[np.isfinite(pooled)], bins=bins)
        rows = []
        for model, v in values.items():
            counts, _ = np.histogram(v[np.isfinite(v)], bins=edges)
            rows += [{"model": model, "bin_low": lo, "bin_high": hi, "count": int(c)}
                     for lo, hi, c in zip(edges[:-1], edges[1:], counts)]
        return pd.DataFrame(rows)

    def summary(self) -> str:
        """Readable text: headline figures over the moving curves, then every metric."""
        names = {"loo": "leave-one-out", "loso": "leave-one-subject-out",
                 "external": "external (fit on one cohort, evaluated on another)"}
        kinds = self.per_curve[self.per_curve["model"] == "generator"]
        angle_vars = kinds.loc[kinds["kind"] == "angle", "variable"].unique()
        n_trans = kinds.loc[kinds["kind"] == "translation", "variable"].nunique()
        n_flat = len(self.flat_variables)
        lines = [
            f"Validation: {names.get(self.protocol, self.protocol)}",
            f"  {self.n_folds} fold{'s' if self.n_folds != 1 else ''}, "
            f"{self.n_observations} held-out observations, "
            f"{self.n_subjects} subjects",
            f"  variables scored: {len(angle_vars)} angles (deg), {n_trans} translations (m); "
            f"excluded: {len(self.excluded)}" + _excluded_text(self.excluded),
            f"  moving curves (SD >= {self.moving_sd_deg:g} deg across the cohort): "
            f"{len(angle_vars) - n_flat} angles, the headline; flat curves apart: {n_flat}"
            + (f" ({_short_list(self.flat_variables)})" if n_flat else ""),
        ]
        full = self.stats()
        table = full.set_index(["metric", "model"])
        width = max(len(label) for label in (*self.labels.values(),
                                             *DURATION_MODELS.values())) + 2

        def cell(metric, model):
            v = table.loc[(metric, model), "mean"]
            return f"{v:>10.3f}" if np.isfinite(v) else f"{'-':>10}"

        head = [("sem_per_curve_deg", "SEM deg"), ("rmse_per_curve_deg", "RMSE deg"),
                ("icc_per_curve", "ICC curve"), ("icc_per_observation", "ICC obs")]
        lines += ["", "Headline, moving angles (means; ICC obs = Fig. 4 over all angles)",
                  f"  {'':{width}}" + "".join(f"{h:>10}" for _, h in head)]
        for model in self.models:
            lines.append(f"  {self.labels[model]:{width}}" + "".join(cell(k, model)
                                                                     for k, _ in head))
        p = PAPER_VALIDATION
        lines.append(f"  {'paper (loo, 105 obs.)':{width}}{p['sem_per_curve_deg']['mean']:>10.3f}"
                     f"{'-':>10}{'-':>10}{p['icc_per_observation']['mean']:>10.3f}")
        lines += ["", "RMSE per joint group, moving angles, deg (mean per curve)",
                  f"  {'':{width}}" + "".join(f"{g:>10}" for g in JOINT_GROUPS)]
        for model in self.models:
            lines.append(f"  {self.labels[model]:{width}}" + "".join(
                cell(f"rmse_deg_{g}", model) for g in JOINT_GROUPS))
        lines += ["", "SEM per joint group, moving angles, deg (mean per curve)",
                  f"  {'':{width}}" + "".join(f"{g:>10}" for g in JOINT_GROUPS)]
        for model in self.models:
            lines.append(f"  {self.labels[model]:{width}}" + "".join(
                cell(f"sem_deg_{g}", model) for g in JOINT_GROUPS))
        cov = self.band_coverage
        if len(cov):
            groups = ["all", "moving", *JOINT_GROUPS]
            lines += ["", "Prediction band: share of the held-out runners' measured samples "
                      "inside it (target 85-95 % for a 90 % band)",
                      f"  {'':{width}}" + "".join(f"{g:>10}" for g in groups)]
            table_cov = cov.set_index(["model", "group"])["coverage"]
            for model in cov["model"].unique():
                lines.append(f"  {self.labels[model]:{width}}" + "".join(
                    f"{100 * table_cov[(model, g)]:>9.1f}%" if (model, g) in table_cov.index
                    else f"{'-':>10}" for g in groups))
        dur = self.duration_stats()
        if len(dur):
            lines += ["", "Stride duration, held-out trials",
                      f"  {'':{width}}{'n':>7}{'R^2':>10}{'RMSE ms':>10}{'MAE ms':>10}"]
            for row in dur.itertuples():
                lines.append(f"  {DURATION_MODELS[row.model]:{width}}{row.n:>7}{row.r2:>10.3f}"
                             f"{row.rmse_ms:>10.1f}{row.mae_ms:>10.1f}")
        else:
            lines += ["", "Stride duration: not scored (no measured durations)"]
        for key, heading, *_ in _METRICS:
            part = full[full["metric"] == key]
            if part["n"].sum() == 0:
                continue
            lines += ["", heading,
                      f"  {'':{width}}{'n':>7}{'mean':>10}{'sd':>10}{'p5':>10}{'p95':>10}"]
            for row in part.itertuples():
                lines.append(f"  {self.labels[row.model]:{width}}{row.n:>7}{row.mean:>10.3f}"
                             f"{row.sd:>10.3f}{row.p5:>10.3f}{row.p95:>10.3f}")
            if key in PAPER_VALIDATION:
                pv = PAPER_VALIDATION[key]
                lines.append(f"  {'paper (loo, 105 obs.)':{width}}{'':>7}{pv['mean']:>10.3f}"
                             f"{pv['sd']:>10.3f}{pv['p5']:>10.3f}{pv['p95']:>10.3f}")
        if self.notes:
            lines += ["", f"{len(self.notes)} distinct warning(s) while fitting the folds:"]
            lines += [f"  - {note}" for note in self.notes[:10]]
            if len(self.notes) > 10:
                lines.append(f"  ... and {len(self.notes) - 10} more (in .notes)")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.summary()

    def to_dict(self, detail: bool = False) -> dict:
        """Plain-JSON dictionary; ``detail=True`` adds every per-curve row."""
        def records(df):
            return json.loads(df.to_json(orient="records"))

        out = {
            "protocol": self.protocol,
            "n_folds": self.n_folds,
            "n_observations": self.n_observations,
            "n_subjects": self.n_subjects,
            "excluded": dict(self.excluded),
            "moving_sd_deg": self.moving_sd_deg,
            "flat_variables": list(self.flat_variables),
            "models": list(self.models),
            "labels": dict(self.labels),
            "stats": records(self.stats()),
            "band_coverage": records(self.band_coverage),
            "duration": records(self.duration_stats()),
            "paper": PAPER_VALIDATION,
            "histograms": {m: records(self.histogram(m)) for m in ("icc", "sem")},
            "per_observation": records(self.per_observation),
            "notes": list(self.notes),
        }
        if detail:
            out["per_curve"] = records(self.per_curve)
        return out

    def to_json(self, detail: bool = False, indent: int | None = 2) -> str:
        """:meth:`to_dict` as a JSON string (NaN written as null)."""
        return json.dumps(self.to_dict(detail), indent=indent)


def _short_list(names, limit: int = 6) -> str:
    names = list(names)
    return ", ".join(names[:limit]) + (f", ... ({len(names) - limit} more)"
                                       if len(names) > limit else "")
