"""Validation of the generator (the paper's eqs. 7-8, Figs. 4-5) beside baselines.

Protocols (:func:`validate`): ``loso`` leaves one subject out (all of a
runner's trials), ``loo`` one observation, and ``holdout=`` fits on one cohort
and evaluates on another.  Each fold refits the whole generator (PCA, parallel
analysis, component choice, step 5) and every baseline (:data:`BASELINES`, or
any estimator with ``fit(obs) -> self`` and ``predict(meta)``) on the same
training rows; the stride duration is scored beside a speed-only log-linear
model.  The work is split in four: :func:`_plan` (what to fit and score),
:func:`folds` (the fold plan), :func:`_run_fold` (one fold: fit, predict, no
shared state written) and :func:`_collect` (scoring with
:func:`score_predictions`, and the results).

Speed: the folds give the same predictions as refitting everything from
scratch (tested); they only avoid work that does not depend on the held-out
rows: the identity null's random curves are simulated once per training size,
and each fold's n x n Gram matrix is cut out of the cohort's instead of being
recomputed.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import os
import threading
import time
import warnings
from collections import OrderedDict
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from sklearn.base import clone

from ..core._motion import Observations
from ..core._skeleton import TRANSLATION_VARIABLES, VARIABLES
from ._baselines import BASELINES, LogLinearDuration
from ._folds import centred_gram, fold_gram, folds
from ._results import DURATION_MODELS, VALIDATION_MODELS, ValidationResults
from ._scoring import MOVING_SD_DEG, band_coverage, score_predictions, scoring_masks

__all__ = ["validate", "fold_components"]

_INPUTS = ["age", "sex", "height_m", "weight_kg", "speed_m_s"]


@dataclass(frozen=True)
class _Generator:
    """One generator to validate: its parameters, and whether it is fitted pooled."""

    params: dict
    pooled: bool = False


@dataclass
class _Plan:
    """Everything a fold needs, fixed before the first fit."""

    obs: Observations
    target: Observations
    protocol: str
    folds: list
    generators: dict            # name -> _Generator
    baselines: dict             # name -> unfitted estimator
    pool_with: dict
    keep: np.ndarray
    moving: np.ndarray
    excluded: dict
    gram: np.ndarray | None
    range_of_motion: bool = True
    sample_seed: int | None = None
    individuals: list = field(default_factory=list)  # observation -> (runner, stride)
    pa_references: dict = field(default_factory=dict)  # training size -> PA result


def validate(obs: Observations, protocol: str = "loso", *, holdout: Observations | None = None,
             preset: str | None = None, generator_params: dict | None = None,
             compare=(), pool_with: dict | None = None, baselines: dict | None = None,
             progress=None, moving_sd_deg: float = MOVING_SD_DEG,
             range_of_motion: bool = True, n_jobs: int | None = None,
             sample_seed: int | None = None) -> ValidationResults:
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
        A generator preset (:data:`biomotion.PRESETS`); default the
        constructor's defaults, which are :data:`biomotion.DEFAULT_PRESET`'s.
        ``generator_params`` override it.
    generator_params : dict, optional
        Keyword arguments of :class:`biomotion.BioMotionGenerator`.
    compare : sequence of str
        More presets fitted and scored on the same folds, each named by its
        preset in the results (e.g. ``("paper", "mixed")``).
    pool_with : mapping of str to Observations, optional
        Other cohorts (name -> observations, same N) added to every training
        fold of each model whose step 5 pools (``regression="mixed"``), as a
        further model named ``"<name>+pooled"`` (``"generator+pooled"`` for
        the generator): the held-out runners are always this cohort's,
        predicted in its frame.
    baselines : mapping of str to estimator, optional
        The baselines scored on the same folds (default :data:`BASELINES`):
        each has ``fit(obs_train) -> self``, ``predict(meta) -> (m, N, 72)``
        and a ``label``; a fresh clone is fitted per fold.
    progress : callable(done, total), optional
        Called after each fold (e.g. a progress bar).
    moving_sd_deg : float
        Angles whose SD across the evaluated cohort is at least this are the
        "moving" curves of the headline figures; the others are reported
        apart.
    range_of_motion : bool
        Score the generators as they synthesise (their range-of-motion policy
        applied, as :meth:`BioMotionGenerator.cycle` does), or their raw
        output (False; e.g. for synthetic data outside the table).
    n_jobs : int, optional
        Folds fitted at once, in threads (default: 2, or 1 on a one-core
        machine).  The results do not depend on it.
    sample_seed : int, optional
        Also draw a sampled counterpart of each held-out observation from each
        generator of its fold, in ``results.samples``: one sampled individual per
        held-out runner (``Style(sample_seed, r)`` for the ``r``-th runner of the
        cohort, sorted by name), at the inputs of each of the runner's
        observations, with a new stride draw per observation (``stride`` = its
        position among the runner's observations), so the sampled set has the
        real set's structure (a person at several speeds) and the draw does not
        depend on the folds.  The style model is fitted without the held-out
        runner, as everything else.  Without it the folds fit no style model (their
        refits without each runner cost time and nothing is sampled).

    Returns
    -------
    ValidationResults
    """
    plan = _plan(obs, protocol, holdout, preset, generator_params, compare, pool_with,
                 baselines, moving_sd_deg)
    plan.range_of_motion = bool(range_of_motion)
    if sample_seed is not None:
        from ..model._style import Style

        plan.sample_seed = Style(sample_seed).seed  # checked before the first fit
        plan.individuals = _individuals(plan.target.meta["subject"])
    jobs = max(1, min(int(n_jobs) if n_jobs is not None else min(2, os.cpu_count() or 1),
                      len(plan.folds)))
    outputs = [None] * len(plan.folds)
    # One recorder for every fold: warnings.catch_warnings is process-wide,
    # so it is entered once here, not in the worker threads.
    with _blas_threads(obs.W.size), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with ThreadPoolExecutor(max_workers=jobs) as pool:
            # Folds are independent; numpy releases the GIL in its heavy parts, so two
            # threads use both cores.  Progress is reported from this (the caller's) thread.
            futures = {pool.submit(_run_fold, plan, train, test): i
                       for i, (train, test) in enumerate(plan.folds)}
            for done, future in enumerate(as_completed(futures), 1):
                outputs[futures[future]] = future.result()
                if progress is not None:
                    progress(done, len(plan.folds))
    notes = list(dict.fromkeys(str(w.message) for w in caught))
    return _collect(plan, outputs, notes, moving_sd_deg, preset)


def data_hash(obs: Observations) -> str:
    """SHA-256 (hex, 16 digits) of observations' strides and metadata: what a stored or
    remembered result of them is keyed by."""
    digest = hashlib.sha256(np.ascontiguousarray(obs.W).tobytes())
    digest.update(str(obs.W.shape).encode())
    digest.update(obs.meta.to_csv(index=False).encode())
    return digest.hexdigest()[:16]


#: The singular values of each fold's PCA, per (data hash, protocol, scaled): they do not
#: depend on the seed, so each new seed costs only its parallel-analysis curves.
_SPECTRA: OrderedDict = OrderedDict()
_SPECTRA_MAX = 16
_SPECTRA_LOCK = threading.Lock()


def _fold_spectra(plan: _Plan, scale: bool) -> list:
    """Each fold's decomposition, its singular values only (a few hundred bytes a fold)."""
    from ..model._pca import MotionPCA

    key = (data_hash(plan.obs), plan.protocol, scale)
    with _SPECTRA_LOCK:
        if key in _SPECTRA:
            _SPECTRA.move_to_end(key)
            return _SPECTRA[key]
    spectra = []
    with _blas_threads(plan.obs.W.size):
        for train_idx, _ in plan.folds:
            full = MotionPCA(scale=scale)._decompose(plan.obs.W[train_idx],
                                                     gram=fold_gram(plan.gram, train_idx))
            spectra.append(dataclasses.replace(full, Xc=np.empty(0), U=None, Vt=None,
                                               mean=np.empty(0), sd=np.empty(0)))
    with _SPECTRA_LOCK:
        _SPECTRA[key] = spectra
        while len(_SPECTRA) > _SPECTRA_MAX:
            _SPECTRA.popitem(last=False)
    return spectra


def fold_components(obs: Observations, protocol: str = "loso", *, preset: str | None = None,
                    generator_params: dict | None = None) -> tuple[int, ...]:
    """The principal components the generator retains in each fold of
    ``validate(obs, protocol, preset=preset, generator_params=generator_params)``.

    Step 4's count only, by the generator's own rule (``_retained``): each fold's PCA
    spectrum (remembered per cohort and protocol: it does not depend on the seed) against
    the parallel-analysis curves of the fold's size (remembered per seed), so a new seed
    costs about its curves (0.2 s each on the simulated lab).  The seed and the iteration
    count of the parallel analysis change a validation only through these counts (nothing
    else in a fit is random), so two seeds with the same counts have the same validation:
    a cache may key it by the counts instead (the app does;
    tests/test_validation_cache.py checks the claim).

    Returns
    -------
    tuple of int
        One count per fold, in :func:`biomotion.folds` order.
    """
    from ..model._generator import BioMotionGenerator, _retained

    plan = _plan(obs, protocol, None, preset, generator_params, (), None, {}, MOVING_SD_DEG)
    gen = BioMotionGenerator(**plan.generators["generator"].params)
    params = gen.get_params()
    counts, references = [], {}
    spectra = _fold_spectra(plan, gen.pa_method == "correlation")
    with _blas_threads(obs.W.size):
        for (train_idx, _), spectrum in zip(plan.folds, spectra):
            n = len(train_idx)
            k, pa = _retained(gen.n_components, spectrum, plan.obs.W[train_idx], params,
                              references.get(n))
            if pa is not None:
                references.setdefault(n, pa)
            counts.append(int(k))
    return tuple(counts)


def _plan(obs, protocol, holdout, preset, generator_params, compare, pool_with, baselines,
          moving_sd_deg) -> _Plan:
    """Check the arguments and fix the models, the folds and the scored variables."""
    from ..model._presets import preset_params
    from ..model._regressions import step5_class

    if not isinstance(obs, Observations):
        raise TypeError(f"obs is {type(obs).__name__}; expected biomotion.Observations")
    baselines = dict(BASELINES if baselines is None else baselines)
    for name, estimator in baselines.items():
        if not all(hasattr(estimator, a) for a in ("fit", "predict", "label")):
            raise TypeError(f"baselines[{name!r}] is a {type(estimator).__name__}; expected an "
                            "estimator with fit(obs), predict(meta) and a label")
    params = {**(preset_params(preset) if preset is not None else {}),
              **dict(generator_params or {})}
    generators = {"generator": _Generator(params)}
    for name in compare:
        if name in generators or name in baselines or name in VALIDATION_MODELS:
            raise ValueError(f"compare={tuple(compare)!r}: {name!r} is given twice or names a "
                             "baseline; expected distinct preset names")
        generators[name] = _Generator(preset_params(name))
    pool_with = dict(pool_with or {})
    for other, data in pool_with.items():
        if not isinstance(data, Observations) or data.n_samples != obs.n_samples:
            raise ValueError(f"pool_with[{other!r}] must be Observations with "
                             f"{obs.n_samples} samples per stride like the cohort")
    if pool_with:
        pooling = {f"{name}+pooled": _Generator(g.params, pooled=True)
                   for name, g in generators.items()
                   if step5_class(g.params).pools}
        if not pooling:
            raise ValueError("pool_with= needs a regression='mixed' model (preset='mixed' "
                             "or compare=('mixed',)): only the mixed model pools cohorts")
        generators.update(pooling)
    if holdout is not None:
        if holdout.n_samples != obs.n_samples:
            raise ValueError(f"holdout has {holdout.n_samples} samples per cycle and the "
                             f"training cohort {obs.n_samples}; expected the same N")
        protocol, target = "external", holdout
        plan_folds = [(np.arange(obs.n_observations), np.arange(holdout.n_observations))]
    else:
        target, plan_folds = obs, folds(obs, protocol)
    keep, moving, excluded = scoring_masks(obs, target, moving_sd_deg)
    gram = centred_gram(obs.W.reshape(len(obs), -1)) if holdout is None else None
    return _Plan(obs, target, protocol, plan_folds, generators, baselines, pool_with, keep,
                 moving, excluded, gram)


def _run_fold(plan: _Plan, train_idx: np.ndarray, test_idx: np.ndarray) -> dict:
    """Fit every model on the training rows and predict the held-out ones."""
    from ..model._generator import BioMotionGenerator  # the generator imports nothing from here
    from ..model._pooling import pool_cohorts

    train = plan.obs.subset(train_idx)
    test_meta = plan.target.meta.iloc[test_idx].reset_index(drop=True)
    shape = (len(test_idx), *plan.obs.W.shape[1:])
    out = {"cycles": {}, "widths": {}, "durations": {}, "seconds": {}, "samples": {}}
    for name, spec in plan.generators.items():
        start = time.perf_counter()
        gen = BioMotionGenerator(**spec.params)
        if spec.pooled:
            gen.fit(pool_cohorts({"cohort": train, **plan.pool_with}))
        else:
            gram = None if plan.gram is None else fold_gram(plan.gram, train_idx)
            gen._fit(train, plan.pa_references.get(len(train_idx)), gram,
                     style=plan.sample_seed is not None)
            if gen.parallel_ is not None:
                plan.pa_references.setdefault(len(train_idx), gen.parallel_)
        inputs = _inputs(test_meta, _training_ages(train, plan.pool_with if spec.pooled else {}),
                         gen)
        cycles, durations = gen.predict_with_duration(inputs,
                                                      range_of_motion=plan.range_of_motion)
        out["cycles"][name] = cycles
        if plan.sample_seed is not None:
            from ..model._style import Style

            out["samples"][name] = gen.predict(
                inputs, range_of_motion=plan.range_of_motion,
                styles=[Style(plan.sample_seed, *plan.individuals[o]) for o in test_idx])
        if name == "generator":
            out["durations"]["generator"] = durations
        band = gen.band()
        if band is not None:
            out["widths"][name] = tuple(None if w is None else np.broadcast_to(w, shape)
                                        for w in (band.half_width, band.curve_half_width))
        out["seconds"][name] = time.perf_counter() - start
    for name, baseline in plan.baselines.items():
        start = time.perf_counter()
        out["cycles"][name] = clone(baseline).fit(train).predict(test_meta).reshape(shape)
        out["seconds"][name] = time.perf_counter() - start
    out["durations"]["speed_only"] = LogLinearDuration().fit(train).predict(test_meta)
    return out


def _individuals(subjects) -> list[tuple[int, int]]:
    """(runner index, position among the runner's rows) of each row: who its sampled
    counterpart is (``Style(seed, runner, stride)``)."""
    labels = pd.Series(subjects).astype(str).reset_index(drop=True)
    runner = pd.Categorical(labels).codes
    position = labels.groupby(labels).cumcount().to_numpy()
    return [(int(r), int(j)) for r, j in zip(runner, position)]


def _training_ages(train: Observations, pool_with: dict) -> np.ndarray:
    """The ages a fit saw (a pooled fit: every cohort's)."""
    return np.concatenate([pd.to_numeric(d.meta["age"], errors="coerce").to_numpy(float)
                           for d in (train, *pool_with.values())])


def _inputs(test: pd.DataFrame, train_ages: np.ndarray, gen) -> pd.DataFrame:
    """The generator's inputs for held-out rows.

    Unknown ages are imputed with the training mean age, as the generator does
    when it fits; the column is dropped when the fitted model has no age factor.
    """
    test = test[_INPUTS].assign(age=pd.to_numeric(test["age"], errors="coerce"))
    if np.isnan(train_ages).all() or "age" not in gen.factors_:
        return test.drop(columns="age")
    if test["age"].isna().any():
        test = test.assign(age=test["age"].fillna(np.nanmean(train_ages)))
    return test


def _collect(plan: _Plan, outputs: list, notes: list, moving_sd_deg: float,
             preset: str | None) -> ValidationResults:
    """Put the folds' predictions in place, score every model, build the results."""
    target = plan.target
    models = (*plan.generators, *plan.baselines)
    preds = {name: np.zeros(target.W.shape) for name in models}
    bands: dict[str, list] = {}
    samples: dict[str, np.ndarray] = {}
    durations = {name: np.full(target.n_observations, np.nan) for name in DURATION_MODELS}
    seconds = dict.fromkeys(models, 0.0)
    fold_of = np.zeros(target.n_observations, int)
    for i, ((_, test_idx), out) in enumerate(zip(plan.folds, outputs)):
        for name, values in out["cycles"].items():
            preds[name][test_idx] = values
        for name, widths in out["widths"].items():  # (pointwise, whole-curve)
            slots = bands.setdefault(name, [np.full(target.W.shape, np.nan) for _ in widths])
            for k, values in enumerate(widths):
                if values is None:
                    slots[k] = None  # a band without this kind in some fold: not scored
                elif slots[k] is not None:
                    slots[k][test_idx] = values
        for name, values in out["samples"].items():
            samples.setdefault(name, np.zeros(target.W.shape))[test_idx] = values
        for name, values in out["durations"].items():
            durations[name][test_idx] = values
        for name, s in out["seconds"].items():
            seconds[name] += s
        fold_of[test_idx] = i
    scored = [score_predictions(name, target.W, preds[name], target.meta, fold_of, plan.keep,
                                plan.moving) for name in models]
    measured = pd.to_numeric(target.meta["stride_duration_s"], errors="coerce").to_numpy(float)
    duration = pd.concat([pd.DataFrame({
        "model": name, "observation": np.arange(target.n_observations), "fold": fold_of,
        "subject": target.meta["subject"].to_numpy(), "measured_s": measured,
        "predicted_s": durations[name]}) for name in DURATION_MODELS], ignore_index=True)
    translation = np.isin(VARIABLES, TRANSLATION_VARIABLES)
    flat_names = tuple(v for j, v in enumerate(VARIABLES) if plan.keep[j]
                       and not translation[j] and not plan.moving[j])
    return ValidationResults(
        protocol=plan.protocol,
        n_folds=len(plan.folds),
        per_observation=pd.concat([s[0] for s in scored], ignore_index=True),
        per_curve=pd.concat([s[1] for s in scored], ignore_index=True),
        excluded=plan.excluded,
        folds=tuple(test for _, test in plan.folds),
        predictions=preds,
        notes=tuple(notes),
        n_subjects=int(target.meta["subject"].nunique()),
        duration=duration,
        moving_sd_deg=float(moving_sd_deg),
        flat_variables=flat_names,
        models=models,
        labels=_labels(plan, preset),
        band_coverage=band_coverage(target, preds, bands, plan.keep & ~translation,
                                    plan.moving),
        baselines=tuple(plan.baselines),
        seconds=seconds,
        samples=samples,
    )


def _labels(plan: _Plan, preset: str | None) -> dict:
    """Readable names of the models: the generator's preset and step 5, the baselines."""
    from ..model._regressions import step5_class

    out = {}
    for name, spec in plan.generators.items():
        base = name.split("+")[0]
        what = step5_class(spec.params).label
        if base == "generator":
            label = f"generator ({preset + ' preset: ' if preset else ''}{what})"
        else:
            label = f"{base} preset ({what})"
        if spec.pooled:
            label += f", pooled with {', '.join(plan.pool_with)}"
        out[name] = label
    out.update({name: baseline.label for name, baseline in plan.baselines.items()})
    return out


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
