"""What the app's worker processes run (:mod:`biomotion_app._work_pool`): plain functions
of plain arguments, importable without Streamlit, each taking ``progress=``."""

from __future__ import annotations

import warnings

import pandas as pd

import biomotion as bm


def fit(obs: bm.Observations, preset: str, pa_iterations: int, seed: int, progress=None):
    """A preset's fitted :class:`biomotion.BioMotionGenerator` (its notices, such as dropped
    or imputed factors, are kept in ``gen.notices_``)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return bm.BioMotionGenerator.from_preset(preset, pa_iterations=pa_iterations,
                                                 random_state=seed).fit(obs)


def parallel_analysis(obs: bm.Observations, n_iter: int, quantile: float, seed: int,
                      progress=None):
    """:func:`biomotion.parallel_analysis` of the cohort's W."""
    return bm.parallel_analysis(obs, n_iter=n_iter, quantile=quantile, random_state=seed,
                                progress=progress)


def parallel_sensitivity(obs: bm.Observations, seed: int, iterations: tuple[int, ...],
                         quantiles: tuple[float, ...], progress=None) -> pd.DataFrame:
    """Retained count of parallel analysis for each (iterations, quantile): rows
    iterations, columns quantiles."""
    counts = {q: [bm.parallel_analysis(obs, n_iter=n, quantile=q, random_state=seed).n_retained
                  for n in iterations] for q in quantiles}
    table = pd.DataFrame(counts, index=pd.Index(iterations, name="iterations"))
    table.columns.name = "quantile"
    return table


def fold_components(obs: bm.Observations, protocol: str, step4: tuple, progress=None):
    """:func:`biomotion.fold_components` with these step-4 parameters ((name, value) pairs)."""
    return bm.fold_components(obs, protocol, generator_params=dict(step4))


def validation(obs: bm.Observations, protocol: str, preset: str, params: dict,
               sample_seed: int, components: tuple | None, store: bool, progress=None):
    """(ValidationResults, stored): :func:`biomotion.stored_validate` when ``store`` (the
    bundled cohorts: read from the data cache when it holds the run), else
    :func:`biomotion.validate` (an upload: never written to disk)."""
    if not store:
        return bm.validate(obs, protocol, preset=preset, generator_params=params,
                           progress=progress, sample_seed=sample_seed), False
    return bm.stored_validate(obs, protocol, preset=preset, generator_params=params,
                              sample_seed=sample_seed, progress=progress,
                              components=components)
