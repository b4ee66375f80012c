"""What the app's worker processes run (:mod:`biomotion_app._work_pool`): plain functions
of plain arguments, importable without Streamlit, each taking ``progress=``."""

from __future__ import annotations

import warnings
from collections import OrderedDict

import pandas as pd

import biomotion as bm
from biomotion_app._playback import in_place

#: What :func:`generator_view` returns when this worker does not hold the model yet: the
#: server sends it with the job again.
NEED_MODEL = "need-model"
#: Cycles of the Generator page's written motion that :func:`runner_view` plays and checks.
VIEW_CYCLES = 3
#: Fitted generators a worker holds, by the app's model key (least recently used dropped).
_MODELS: OrderedDict = OrderedDict()
_MODELS_MAX = 8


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


def runner_view(gen, inputs: dict, style_seed: int | None) -> dict:
    """What the Generator page shows for ``inputs`` (keywords of ``gen.cycle``) and a
    sampled individual's seed (None: the average runner): ``cycle`` (its feet locked),
    ``messages`` (its warnings but the range-of-motion ones, which the page words
    itself), ``loop`` and ``written`` (:func:`~biomotion_app._playback.in_place` of
    :data:`VIEW_CYCLES` cycles at two frames per sample), ``report``
    (``bm.contact_report`` of ``written`` against the model's own curves) and
    ``corrections`` (``bm.joint_corrections``)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cycle = gen.cycle(**inputs, style=None if style_seed is None else bm.Style(style_seed))
    messages = list(dict.fromkeys(str(w.message) for w in caught
                                  if not issubclass(w.category, bm.RangeOfMotionWarning)))
    # One solve of the locked feet serves the metrics, the runner and the physics report.
    loop, written = in_place(cycle, n_cycles=VIEW_CYCLES, frames_per_sample=2)
    model = cycle.to_motion(n_cycles=VIEW_CYCLES, fps=written.fps, root="model")
    return {"cycle": cycle, "messages": messages, "loop": loop, "written": written,
            "report": bm.contact_report(written, model=model),
            "corrections": bm.joint_corrections(written, model)}


def generator_view(model_key: tuple, gen, inputs: dict, style_seed: int | None,
                   progress=None):
    """:func:`runner_view` with the model this worker holds under ``model_key``, or with
    ``gen`` (then held); :data:`NEED_MODEL` when it holds none and ``gen`` is None."""
    if gen is None:
        gen = _MODELS.get(model_key)
        if gen is None:
            return NEED_MODEL
    _MODELS[model_key] = gen
    _MODELS.move_to_end(model_key)
    while len(_MODELS) > _MODELS_MAX:
        _MODELS.popitem(last=False)
    return runner_view(gen, inputs, style_seed)
