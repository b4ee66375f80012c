"""What every page shares: the cohort picker, cached loaders and fits, downloads, errors.

Caching rules (the app's performance rests on them):

- cached functions take plain keys (a cohort *source* string and numbers) and
  read no globals, so a rerun that changes none of them reuses the result;
- data (tables, observations, analysis results) go through ``st.cache_data``
  (each caller gets its own copy); fitted models and cohort objects through
  ``st.cache_resource`` (shared: callers must never mutate them);
- no cached function makes a UI call; computations that report progress
  (parallel analysis, validation) are kept by :mod:`biomotion_app._progress_cache`
  instead, with the page's progress bar drawn outside any cache;
- a cohort source is a bundled cohort name (``"simulated-lab"``) or
  ``"csv:<absolute path of a cohort CSV>"`` (an upload or a local folder).
"""

from __future__ import annotations

import functools
import logging
import shutil
import sys
import threading
import time
import traceback
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import streamlit as st
from streamlit.runtime.scriptrunner import get_script_run_ctx

import biomotion as bm
from biomotion_app import _jobs, _progress_cache, _upload_space, _work_pool
from biomotion_app._markdown import literal
from biomotion_app._playback import crowd_loop, in_place, synthesised_motion  # noqa: F401
from biomotion_app._progress_cache import Progress

DEFAULT_COHORT = "simulated-lab"
N_SAMPLES = 50
#: Parallel-analysis iterations of the app's model (the CLI and paper use 1000;
#: the random spectra are cheap, so the default follows them).
DEFAULT_PA_ITERATIONS = 1000
USER_COHORTS = "user_cohorts"  # session key: {label: source}
UPLOAD_SESSION = "upload_session"  # session key: the id of this session's upload folder
EXPIRED = "uploads_expired"  # session key: labels of uploads removed for idleness
COHORT_KEY = "cohort"
PA_KEY = "model_pa_iterations"
SEED_KEY = "model_seed"
PRESET_KEY = "model_preset"
#: Generator presets (``bm.PRESETS``) the sidebar offers, every page can fit, and the
#: Validation page validates at once under leave-one-runner-out; the others (e.g.
#: ``"matched"``, whose parallel-analysis null is simulated again in every validation
#: fold: minutes) are validated on request only.
INTERACTIVE_PRESETS = ("mixed", "pls-runner", "paper")
#: The app's model: the library's default (``bm.DEFAULT_PRESET``, the ``mixed`` preset;
#: docs/validation.md says how it compares with the baselines).
DEFAULT_PRESET = bm.DEFAULT_PRESET
#: The paper's method, which the step-by-step pages (PCA, parallel analysis,
#: regression) explain; shown there when the model in use has no PLS step.
PAPER_PRESET = "paper"


# --------------------------------------------------------------------------- cohorts

@st.cache_data(show_spinner=False, ttl=600)
def bundled_cohorts() -> list[str]:
    """Names of the bundled cohorts available now, the default first."""
    try:
        listed = bm.list_cohorts()
    except Exception:  # noqa: BLE001 - a broken optional cohort must not hide the default
        listed = [DEFAULT_COHORT]
    if isinstance(listed, pd.DataFrame):
        if "available" in listed.columns:
            listed = listed[listed["available"].astype(bool)]
        names = list(listed["name"])
    else:
        names = list(listed)
    return sorted(names, key=lambda n: (n != DEFAULT_COHORT, n))


def cohort_options() -> dict[str, str]:
    """Label -> source of every cohort the user can pick."""
    options = {name: name for name in bundled_cohorts()}
    options.update(st.session_state.get(USER_COHORTS, {}))
    return options


def add_user_cohort(label: str, csv_path: str) -> None:
    """Register an uploaded or local cohort and make it the one in use.

    Call only from a widget callback (it sets the sidebar picker's value).
    """
    users = dict(st.session_state.get(USER_COHORTS, {}))
    users[label] = f"csv:{csv_path}"
    st.session_state[USER_COHORTS] = users
    st.session_state[COHORT_KEY] = label


def upload_space() -> _upload_space.UploadSpace:
    """This session's share of the server's upload folder (its id made on first use)."""
    if UPLOAD_SESSION not in st.session_state:
        st.session_state[UPLOAD_SESSION] = _upload_space.new_session_id()
    return _upload_space.UploadSpace(_upload_space.upload_root(),
                                     st.session_state[UPLOAD_SESSION])


def _keep_uploads() -> None:
    """Mark this session's uploads as used, and forget those the server removed for
    idleness (:data:`_upload_space.IDLE_S`), saying so on the page."""
    users = st.session_state.get(USER_COHORTS, {})
    if not users:
        return
    space = upload_space()
    space.touch()
    gone = [label for label, src in users.items()
            if src.startswith("csv:") and space.owns(src[4:]) and not Path(src[4:]).is_file()]
    if gone:
        st.session_state[USER_COHORTS] = {k: v for k, v in users.items() if k not in gone}
        st.session_state[EXPIRED] = [*st.session_state.get(EXPIRED, []), *gone]
    if st.session_state.get(EXPIRED):
        hours = _upload_space.IDLE_S / 3600
        st.warning(literal(
            f"Your upload(s) {', '.join(repr(g) for g in st.session_state[EXPIRED])} were "
            f"removed from the server after {hours:g} h without use (uploads are kept while "
            "their session is in use). Upload the cohort again on 'Your own data'."))


def sidebar() -> None:
    """Cohort picker and model settings (their values live in session state)."""
    _keep_uploads()
    options = cohort_options()
    if st.session_state.get(COHORT_KEY) not in options:
        st.session_state[COHORT_KEY] = next(iter(options))
    with st.sidebar:
        st.selectbox("Cohort", list(options), key=COHORT_KEY,
                     help="Bundled cohorts, plus any you added on 'Your own data'.")
        with st.expander("Model settings"):
            st.selectbox("Method (preset)", INTERACTIVE_PRESETS, key=PRESET_KEY,
                         format_func=preset_label,
                         help="mixed (the default): beyond the paper, speed effects within "
                              "runners, body inputs shrunk, with 90 % prediction bands; on "
                              "runners it never saw, better than the paper's method and "
                              "indistinguishable from the strongest simple baselines "
                              "(Validation page); paper: the published method (PCA + PLS, "
                              "gender terms where the trial-level ANOVA of Table 2 is "
                              "significant); pls-runner: the paper's method with gender terms "
                              "only where a runner-level test finds them. Used by every page.")
            st.number_input("Parallel-analysis iterations", min_value=10, max_value=5000,
                            value=DEFAULT_PA_ITERATIONS, step=10, key=PA_KEY,
                            help="Random data sets used to choose the number of PCs.")
            st.number_input("Random seed", min_value=0, value=0, step=1, key=SEED_KEY)
            preset = st.session_state.get(PRESET_KEY, DEFAULT_PRESET)
            if settings_free(preset):
                st.caption(f"The {preset} model predicts from every PC with no random step: "
                           "the iterations and seed do not change it (they apply to the "
                           "paper's step-by-step pages).")


def source() -> str:
    """The cohort source in use (see the module docstring)."""
    options = cohort_options()
    return options.get(st.session_state.get(COHORT_KEY), options[next(iter(options))])


def preset_label(name: str) -> str:
    """How a preset reads in a widget."""
    return {"mixed": "mixed (the default: speed within runners, with a 90 % band)",
            "paper": "paper (the published method, as published)",
            "pls-runner": "pls-runner (the paper's method, runner-level gender test)",
            "matched": "matched (parallel-analysis null with the data's variances)"
            }.get(name, name)


@functools.lru_cache(maxsize=1)
def preset_descriptions() -> dict[str, str]:
    """Preset name -> its one-sentence description (``bm.list_presets``)."""
    table = bm.list_presets()
    return dict(zip(table["name"], table["description"]))


def model_settings() -> tuple[str, int, int]:
    """(preset, parallel-analysis iterations, seed) chosen in the sidebar."""
    preset = st.session_state.get(PRESET_KEY, DEFAULT_PRESET)
    return (preset if preset in INTERACTIVE_PRESETS else DEFAULT_PRESET,
            int(st.session_state.get(PA_KEY, DEFAULT_PA_ITERATIONS)),
            int(st.session_state.get(SEED_KEY, 0)))


@st.cache_resource(show_spinner="Reading the cohort...", max_entries=8)
def cohort(src: str):
    """The :class:`biomotion.Cohort` of a source (shared, never mutated)."""
    if src.startswith("csv:"):  # an upload: confined to its folder (docs/security.md)
        return bm.read_cohort(src[4:], confine=True)
    return bm.load_cohort(src)


@st.cache_data(show_spinner=False, max_entries=8)
def cohort_table(src: str) -> pd.DataFrame:
    """Participants and trials of a cohort, one row per trial (no trial is read)."""
    if src.startswith("csv:"):
        return cohort(src).meta.copy()
    return bm.cohort_table(src)


def trials_on_disk(src: str) -> bool:
    """Whether the cohort's trial files exist (the simulated lab is made on first use)."""
    if src.startswith("csv:"):
        return True
    table = bm.list_cohorts().set_index("name")
    return bool(table.loc[src, "on_disk"])


def cpu_budget(seconds: float) -> Progress:
    """A progress callback that stops a computation (a DataError saying so) once this
    thread has used more than ``seconds`` of CPU since the callback was made."""
    start = time.thread_time()

    def check(done: int, total: int) -> None:
        if time.thread_time() - start > seconds:
            raise bm.DataError(
                f"steps 1-3 stopped after {done} of {total} trials: this upload needs more "
                f"than the {seconds:g} s of server CPU one upload may use (docs/security.md); "
                "upload fewer or shorter trials, or run 'biomotion cycles' on your own machine")

    return check


@st.cache_data(show_spinner="Extracting normalised strides (steps 1-3)...", max_entries=8)
def observations(src: str, n_samples: int = N_SAMPLES):
    """(Observations, CleaningReport) of a cohort; an upload's steps 1-3 stop after
    ``bm.LIMITS["upload_cpu_s"]`` of CPU (:func:`cpu_budget`)."""
    if src.startswith("csv:"):
        return bm.extract_observations(cohort(src), n_samples=n_samples,
                                       progress=cpu_budget(bm.LIMITS["upload_cpu_s"][1]))
    return bm.load_observations(src, n_samples=n_samples)


@st.cache_data(show_spinner=False, max_entries=8)
def spread(src: str, n_samples: int = N_SAMPLES) -> tuple[np.ndarray, np.ndarray]:
    """Cohort mean and SD per sample, each shape (N, 72)."""
    W = observations(src, n_samples)[0].W
    return W.mean(axis=0), (W.std(axis=0, ddof=1) if len(W) > 1 else np.zeros(W.shape[1:]))


@st.cache_data(show_spinner=False, max_entries=8)
def input_ranges(src: str, n_samples: int = N_SAMPLES) -> pd.DataFrame:
    """Training range (min, max) of each input, index age/height_m/weight_kg/bmi/speed_m_s."""
    meta = observations(src, n_samples)[0].meta
    df = meta[["age", "height_m", "weight_kg", "speed_m_s"]].astype(float).copy()
    df["bmi"] = df["weight_kg"] / df["height_m"] ** 2
    return df.agg(["min", "max"]).T


@st.cache_resource(show_spinner="Fitting the PCA...", max_entries=8)
def full_pca(src: str, n_samples: int = N_SAMPLES):
    """MotionPCA with every component (step 4, before parallel analysis)."""
    return bm.MotionPCA().fit(observations(src, n_samples)[0])


def settings_free(preset: str) -> bool:
    """Whether the parallel-analysis iterations and seed leave ``preset``'s fit unchanged:
    a mixed model predicts from every PC with no random step, so neither changes its
    cycles, bands or validation (tests/test_generator_mixed.py checks it)."""
    return not bm.step5_class(bm.preset_params(preset)).per_pc


def settings_used(preset: str, pa_iterations: int, seed: int) -> tuple[int, int]:
    """The (iterations, seed) that key ``preset``'s fit and validation: the sidebar's, or
    fixed ones for a :func:`settings_free` preset, so that one fit and one validation
    serve every setting (a class whose students each pick a seed shares them)."""
    return (DEFAULT_PA_ITERATIONS, 0) if settings_free(preset) else (int(pa_iterations),
                                                                     int(seed))


def generator(src: str, n_samples: int, preset: str, pa_iterations: int, seed: int):
    """The fitted BioMotionGenerator of a cohort (shared, never mutated): the preset's
    parameters, with the sidebar's parallel-analysis iterations and seed where they
    change the fit (:func:`settings_used`)."""
    return _fitted_generator(src, n_samples, preset, *settings_used(preset, pa_iterations,
                                                                     seed))


@st.cache_resource(show_spinner="Fitting the generator (PCA, parallel analysis, PLS)...",
                   max_entries=8)
def _fitted_generator(src: str, n_samples: int, preset: str, pa_iterations: int, seed: int):
    return in_worker(("fit", src, n_samples, preset, pa_iterations, seed), _jobs.fit,
                     observations(src, n_samples)[0], preset, pa_iterations, seed)


def current_generator():
    """The fitted generator for the cohort and model settings in use."""
    return generator(source(), N_SAMPLES, *model_settings())


def current_generator_key() -> tuple:
    """What names :func:`current_generator` (its cache key): the cohort and the settings
    that change the fit."""
    preset, pa_iterations, seed = model_settings()
    return (source(), N_SAMPLES, preset, *settings_used(preset, pa_iterations, seed))


def generator_view(gen, inputs: dict, style_seed: int | None) -> dict:
    """``_jobs.runner_view`` of the model in use, in one of the server's view workers
    (:func:`view_pool`; shared by every session asking for the same inputs at once), or in
    this thread when the server has none."""
    pool = view_pool()
    if pool is None:
        return _jobs.runner_view(gen, inputs, style_seed)
    model = current_generator_key()
    key = ("view", model, tuple(sorted(inputs.items())), style_seed)
    out = pool.run(key, _session_id(), _jobs.generator_view, model, None, inputs, style_seed)
    if isinstance(out, str) and out == _jobs.NEED_MODEL:  # that worker's first use of it
        out = pool.run((*key, "model"), _session_id(), _jobs.generator_view, model, gen,
                       inputs, style_seed)
    return out


def step_by_step_settings() -> tuple[tuple[str, int, int], str]:
    """The model settings a page that explains the paper's step 5 (PLS per PC, the gender
    model) shows, and a one-line note when they are not the sidebar's: the model in use,
    unless it has no PLS step (``regression="mixed"``), then the paper preset's fit with
    the same iterations and seed."""
    preset, pa, seed = model_settings()
    if bm.step5_class(bm.preset_params(preset)).per_pc:
        return (preset, pa, seed), ""
    return (PAPER_PRESET, pa, seed), (
        f"The model in use (*{preset}*) has no PLS step: this section shows the *paper* "
        "preset's fit on the same cohort, the method as the paper explains it.")


@st.cache_data(show_spinner="Fitting the mixed models (MixedLM per PC)...", max_entries=8)
def mixed_gender_table(src: str, n_samples: int, preset: str, pa_iterations: int,
                       seed: int) -> pd.DataFrame:
    """``gender_table(mixed=True)`` of :func:`generator` (a MixedLM per PC: ~0.1 s each)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # statsmodels' convergence notes on tiny variances
        return generator(src, n_samples, preset, pa_iterations, seed).gender_table(mixed=True)


def stride_seconds(meta: pd.DataFrame) -> np.ndarray:
    """Stride durations (s) to play observations at, shape (len(meta),).

    Measured where the cohort has them; time-normalised tables (BMC-RIC) have
    none, and there the fitted generator's prediction for those inputs is used.
    """
    durations = meta["stride_duration_s"].astype(float).to_numpy().copy()
    missing = ~np.isfinite(durations)
    if missing.any():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", bm.ExtrapolationWarning)
            durations[missing] = current_generator().predict_duration(meta[missing])
    return durations


def parallel(src: str, n_samples: int, n_iter: int, quantile: float, seed: int,
             progress: Progress | None = None):
    """Horn's parallel analysis of the cohort's W, computed once per server and key.

    ``progress(done, total)`` is called only when the analysis runs now (see
    :mod:`biomotion_app._progress_cache`: no UI call happens inside a cache).
    The result is shared: never mutate it.
    """
    return _progress_cache.store("parallel", 16).get_or_compute(
        (src, n_samples, n_iter, quantile, seed),
        lambda p: in_worker(("parallel", src, n_samples, n_iter, quantile, seed),
                            _jobs.parallel_analysis, observations(src, n_samples)[0], n_iter,
                            quantile, seed, progress=p),
        progress)


@st.cache_resource(show_spinner=False)
def work_pool() -> _work_pool.WorkPool | None:
    """The server's pool of worker processes for computations of seconds to minutes
    (``$BIOMOTION_WORKERS``, default one per core; 0: none, work runs in the page's
    thread)."""
    workers = _work_pool.workers_from_environment()
    return _work_pool.WorkPool(workers) if workers else None


@st.cache_resource(show_spinner=False)
def view_pool() -> _work_pool.WorkPool | None:
    """The server's worker processes for what one rerun computes (a Generator slider move:
    the locked motion and its physics report, about 30 ms), apart from :func:`work_pool`'s
    so that a move never waits behind a validation; as many, or none.  It keeps no
    finished moves: the page's own rerun is what asks again."""
    workers = _work_pool.workers_from_environment()
    return _work_pool.WorkPool(workers, keep=0) if workers else None


def _session_id() -> str:
    ctx = get_script_run_ctx()
    return ctx.session_id if ctx is not None else ""


def in_worker(key: tuple, fn: Callable, *args, progress: Progress | None = None):
    """``fn(*args, progress=...)`` in the server's worker pool, shared by ``key`` with any
    session asking for the same while it waits or runs, fair between sessions; in this
    thread when the server has no pool.  ``progress`` (a :func:`progress_bar` callback)
    shows the job's place in the queue, then its progress."""
    pool = work_pool()
    if pool is None:
        return fn(*args, progress=progress)

    def update(job: _work_pool.Job, position: int) -> None:
        if progress is None:
            return
        if position and hasattr(progress, "waiting"):
            progress.waiting(position)
        elif job.total:
            progress(job.done, job.total)

    return pool.run(key, _session_id(), fn, *args, update=update)


def validation_params(preset: str, pa_iterations: int, seed: int) -> dict:
    """Generator parameters the app overrides in a preset: the sidebar's iterations and
    seed for the interactive presets, the seed only for the others (their iteration
    count is part of what makes them affordable, e.g. ``matched``'s 200)."""
    if preset in INTERACTIVE_PRESETS:
        return {"pa_iterations": pa_iterations, "random_state": seed}
    return {"random_state": seed}


#: Generator parameters that decide step 4's count (the PCs retained), whatever step 5 does.
_STEP4_PARAMS = ("n_components", "pa_method", "pa_quantile", "pa_null", "pa_iterations",
                 "random_state")


def fold_components(src: str, n_samples: int, protocol: str, preset: str, pa_iterations: int,
                    seed: int) -> tuple[int, ...]:
    """``bm.fold_components``: the PCs each validation fold retains with these settings;
    computed once per step-4 setting, so the two PLS presets of one seed share it."""
    params = bm.BioMotionGenerator(**{**bm.preset_params(preset),  # the defaults filled in
                                      **validation_params(preset, pa_iterations, seed)}
                                   ).get_params()
    return _fold_components(src, n_samples, protocol,
                            tuple((k, params[k]) for k in _STEP4_PARAMS))


@st.cache_data(show_spinner="Counting the PCs each fold retains...", max_entries=256)
def _fold_components(src: str, n_samples: int, protocol: str, step4: tuple) -> tuple[int, ...]:
    return in_worker(("fold_components", src, n_samples, protocol, step4),
                     _jobs.fold_components, observations(src, n_samples)[0], protocol, step4)


def validation_key(src: str, n_samples: int, protocol: str, preset: str, pa_iterations: int,
                   seed: int) -> tuple:
    """The key of a validation run: what determines its result, not the seed that
    produced it (``bm.validation_identity``).  A preset that predicts from every PC:
    the cohort, protocol and preset; one whose step 5 works per PC: those and the PCs
    each fold retains (:func:`fold_components`), so that students whose seeds retain the
    same PCs share one run; a data-driven parallel-analysis null (``matched``): the
    iterations and seed too."""
    base = (src, n_samples, protocol, preset)
    params = {**bm.preset_params(preset), **validation_params(preset, pa_iterations, seed)}
    decided_by = bm.seed_dependence(params)
    if decided_by == "none":
        return base
    if decided_by == "seed":
        return (*base, int(params["pa_iterations"]), int(seed))  # matched: its own 200
    return (*base, "pcs", fold_components(src, n_samples, protocol, preset, pa_iterations,
                                          seed))


def _validation_store():
    """The server's store of validation runs (one, whatever asks: see _progress_cache)."""
    return _progress_cache.store("validation", 16)


def validation_done(*args) -> bool:
    """Whether the run of these :func:`validation_key` arguments is held by this server."""
    return validation_key(*args) in _validation_store()


def validation_run(src: str, n_samples: int, protocol: str, preset: str, pa_iterations: int,
                   seed: int, progress: Progress | None = None):
    """(ValidationResults, stored) of a protocol for one generator preset: computed once
    per server and :func:`validation_key`; ``stored`` when it was not computed for this
    call (held by the server, or read from the data cache, where the bundled cohorts'
    runs are kept: ``bm.stored_validate``, ``biomotion cache --warm``).

    ``progress(done, total)`` as in :func:`parallel`; the result is shared.
    """
    key = validation_key(src, n_samples, protocol, preset, pa_iterations, seed)
    held = key in _validation_store()

    def compute(p):
        # An upload's run is kept in this server's memory only, never stored on disk.
        return in_worker(("validation", *key), _jobs.validation,
                         observations(src, n_samples)[0], protocol, preset,
                         validation_params(preset, pa_iterations, seed), SAMPLE_SEED,
                         key[5] if key[4:5] == ("pcs",) else None,
                         not src.startswith("csv:"), progress=p)

    res, from_disk = _validation_store().get_or_compute(key, compute, progress)
    return res, held or from_disk


#: The protocol of the validations a server reads (or computes) at its first page view.
PRELOAD_PROTOCOL = "loso"


@st.cache_resource(show_spinner=False)
def preload_validations() -> threading.Thread | None:
    """Start, once per server with a worker pool, reading the validations the Validation
    page opens with (the default cohort and settings, :data:`PRELOAD_PROTOCOL`, each of
    :data:`INTERACTIVE_PRESETS`) in a background thread: from the data cache when stored
    (``biomotion cache --warm``), else computed in the pool; so the first class to open the
    page does not wait for them.  None without a pool (the in-process tests)."""
    if work_pool() is None:
        return None

    def run() -> None:
        for preset in INTERACTIVE_PRESETS:
            try:
                validation_run(DEFAULT_COHORT, N_SAMPLES, PRELOAD_PROTOCOL, preset,
                               DEFAULT_PA_ITERATIONS, 0)
            except Exception:  # noqa: BLE001 - a page asking for it computes it, or says why
                traceback.print_exc(file=sys.stderr)

    thread = threading.Thread(target=run, name="preload-validations", daemon=True)
    # Its cached calls have no session, which Streamlit logs as a warning at each: not news.
    logging.getLogger("streamlit.runtime.scriptrunner_utils.script_run_context").addFilter(
        lambda record: record.threadName != thread.name)
    thread.start()
    return thread


def validation(src: str, n_samples: int, protocol: str, preset: str, pa_iterations: int,
               seed: int, progress: Progress | None = None):
    """The ValidationResults of :func:`validation_run` (shared: never mutate it)."""
    return validation_run(src, n_samples, protocol, preset, pa_iterations, seed, progress)[0]


#: Seed of the sampled individuals a validation run draws for each held-out observation
#: (``ValidationResults.samples``: the quiz's synthetic runners).
SAMPLE_SEED = 0


#: Metrics of ``ValidationResults.stats`` whose per-model table the Validation page shows.
VALIDATION_METRICS = ("rmse_per_curve_deg", "sem_per_curve_deg", "icc_per_curve",
                      "icc_per_observation")


def band_coverage(src: str, n_samples: int, preset: str, pa_iterations: int,
                  seed: int) -> pd.DataFrame | None:
    """Measured coverage of the generator's prediction bands on held-out runners: the rows
    of ``ValidationResults.band_coverage`` (``kind``, ``group``, ``coverage``, ``ci_low``,
    ...) indexed by (kind, group), from the leave-one-runner-out validation of these
    settings; None when that validation has not run on this server (nothing is computed
    here), empty when the model has no band."""
    args = (src, n_samples, "loso", preset, pa_iterations, seed)
    if not validation_done(*args):
        return None
    cov = validation(*args).band_coverage
    return cov[cov["model"] == "generator"].set_index(["kind", "group"])


def validation_report(src: str, n_samples: int, protocol: str, preset: str,
                      pa_iterations: int, seed: int) -> dict:
    """:func:`_validation_report` of the run of these settings, computed once per
    :func:`validation_key` (seeds that retain the same PCs share it)."""
    args = (src, n_samples, protocol, preset, pa_iterations, seed)
    return _validation_report(validation_key(*args), args)


@st.cache_data(show_spinner=False, max_entries=16)
def _validation_report(key: tuple, _args: tuple) -> dict:
    """What the Validation page reads from a run, computed once per run: ``summary``
    (text), ``stats`` (tidy table), ``tables`` (metric -> ``res.table(metric)``: every
    model's mean and its ratio to each baseline, for :data:`VALIDATION_METRICS`),
    ``groups`` (mean SEM, RMSE and ICC per curve of the moving angles by model and joint
    group: columns ``model, group, sem, rmse, icc``), ``coverage``
    (``res.band_coverage``), ``comparisons`` (``res.comparisons()``: each model against
    each baseline by RMSE, with its interval over runners), ``duration`` (stride-duration
    accuracy) and ``worst``
    (held-out observations by the mean RMSE of their moving angle curves, deg, worst
    first).  Call after :func:`validation`; ``_args`` (not hashed: ``key`` is) are the
    settings that name the run."""
    res = validation(*_args)
    moving = res.per_curve[(res.per_curve["kind"] == "angle") & res.per_curve["moving"]]
    groups = (moving[moving["group"] != ""].groupby(["model", "group"], sort=False)
              [["sem", "rmse", "icc"]].mean().reset_index())
    curves = res.per_curve[(res.per_curve["model"] == "generator")
                           & (res.per_curve["kind"] == "angle") & res.per_curve["moving"]]
    rmse = curves.groupby("observation")["rmse"].mean().rename("rmse_deg")
    obs = res.per_observation[res.per_observation["model"] == "generator"]
    worst = obs.set_index("observation")[["subject", "trial", "icc", "sem_mean"]].join(rmse)
    worst = worst.reset_index().sort_values("rmse_deg", ascending=False)[
        ["observation", "subject", "trial", "rmse_deg", "sem_mean", "icc"]]
    return {"summary": res.summary(), "stats": res.stats(),
            "tables": {m: res.table(m) for m in VALIDATION_METRICS}, "groups": groups,
            "comparisons": res.comparisons(), "coverage": res.band_coverage.copy(),
            "duration": res.duration_stats(), "worst": worst}


@st.cache_data(show_spinner="Checking how the retained count moves with the settings...",
               max_entries=8)
def parallel_sensitivity(src: str, n_samples: int, seed: int,
                         iterations: tuple[int, ...] = (100, 1000),
                         quantiles: tuple[float, ...] = (0.5, 0.9, 0.95, 0.99)) -> pd.DataFrame:
    """Retained count of parallel analysis for each (iterations, quantile): rows
    iterations, columns quantiles."""
    return in_worker(("sensitivity", src, n_samples, seed, iterations, quantiles),
                     _jobs.parallel_sensitivity, observations(src, n_samples)[0], seed,
                     iterations, quantiles)


@st.cache_data(show_spinner="Reading the trial and detecting strides...", max_entries=32)
def trial(src: str, index: int):
    """(Motion or StrideSet, StrideAnalysis or None, problem text or "") of one trial."""
    c = cohort(src)
    loaded = c.load_trial(index)
    if not isinstance(loaded, bm.Motion):
        return loaded, None, ""
    row = c.meta.iloc[index]
    speed = row.get("speed_m_s")
    try:
        analysis = bm.analyse_strides(
            loaded, height_m=float(row["height_m"]),
            speed_m_s=None if pd.isna(speed) else float(speed))
    except (bm.DataError, ValueError) as exc:
        return loaded, None, str(exc)
    return loaded, analysis, ""


@st.cache_data(show_spinner=False, max_entries=8)
def score_correlations(src: str, n_samples: int, n_pcs: int) -> pd.DataFrame:
    """Pearson r of each PC's scores with the inputs (sex coded 0 man, 1 woman)."""
    return bm.score_correlations(full_pca(src, n_samples), observations(src, n_samples)[0],
                                 n_pcs)


# --------------------------------------------------------------------------- output

def _png_possible() -> bool:
    # kaleido 1.x renders through a local Chrome/Chromium; without one, HTML only.
    import importlib.util

    if importlib.util.find_spec("kaleido") is None:
        return False
    return any(shutil.which(b) for b in ("chromium", "chromium-browser", "google-chrome",
                                         "chrome"))


def show_figure(fig, name: str, key: str, *, png: bool = True) -> None:
    """Draw a plotly figure with HTML (and, when possible, PNG) downloads.

    The files are produced only when a button is clicked (deferred data), so
    they cost nothing on a rerun.
    """
    st.plotly_chart(fig, key=f"{key}_chart", config={"displaylogo": False})
    row = st.container(horizontal=True)
    row.download_button(
        "HTML", data=lambda: fig.to_html(include_plotlyjs=True, full_html=True),
        file_name=f"{name}.html", mime="text/html", key=f"{key}_html", on_click="ignore",
        help="Interactive figure, works offline")
    if png and _png_possible():
        row.download_button(
            "PNG", data=lambda: fig.to_image(format="png", scale=2), file_name=f"{name}.png",
            mime="image/png", key=f"{key}_png", on_click="ignore",
            help="Rendered by kaleido with the local Chromium")


@functools.lru_cache(maxsize=1)
def _variable_rows() -> dict[str, dict]:
    # The library's name table, read once: widgets and downloads use it on every rerun.
    return {row["code"]: row for row in bm.variable_table().to_dict("records")}


def variable_unit(code: str) -> str:
    """The unit of a motion variable (``"deg"``, or ``"m"`` for the root translations),
    from the library's name table."""
    return _variable_rows()[code]["unit"]


#: Suffixes of the prediction bands' columns (``Cycle.to_frame``: ``code_pointwise_lower``,
#: ``code_wholecurve_upper``, ...) and what each is.
BAND_EDGES = {f"_{kind}_{side}": f"{side} edge of the {what} 90 % prediction band"
              for kind, what in (("pointwise", "pointwise"), ("wholecurve", "whole-curve"))
              for side in ("lower", "upper")}


def _variable_of(column: str) -> tuple[str, str, str]:
    """(variable code, sample, band edge) of a CSV column: ``code``, ``code@sample`` or a
    band's edge (``code_pointwise_lower``, ...); the code is "" when the column is no
    variable's."""
    code, _, sample = column.partition("@")
    rows = _variable_rows()
    if code not in rows:
        for suffix, edge in BAND_EDGES.items():
            if code.endswith(suffix) and code[:-len(suffix)] in rows:
                return code[:-len(suffix)], sample, edge
        return "", sample, ""
    return code, sample, ""


def data_dictionary(columns) -> pd.DataFrame | None:
    """What each motion-variable column of a CSV means (``code``, ``code@sample``, or a
    prediction band's edge ``code_pointwise_lower``, ...), from the library's name table;
    None when no column is a variable."""
    table = _variable_rows()
    rows = []
    for col in map(str, columns):
        code, sample, edge = _variable_of(col)
        if code:
            row = table[code]
            band = edge
            rows.append({"column": col, "variable": code, "sample": sample,
                         "name": row["name"], "unit": row["unit"], "positive": row["positive"],
                         "note": "; ".join(filter(None, (band, row["note"])))})
    if not rows:
        return None
    out = pd.DataFrame(rows)
    return out if (out["sample"] != "").any() else out.drop(columns="sample")


def dictionary_button(columns, name: str, key: str) -> None:
    """A download of the data dictionary of a CSV's variable columns (if it has any)."""
    if not any(_variable_of(str(c))[0] for c in columns):
        return
    st.download_button("Data dictionary", data=lambda: bm.csv_text(data_dictionary(columns)),
                       file_name=f"{name}_dictionary.csv", mime="text/csv",
                       key=f"{key}_dictionary", on_click="ignore",
                       help="Each variable column's anatomical name, unit and sign")


def show_table(df: pd.DataFrame, name: str, key: str, *, index: bool = False,
               height: int | None = None) -> None:
    """Draw a table with a CSV download (and its data dictionary, for variable columns)."""
    kwargs = {"hide_index": not index}
    if height:
        kwargs["height"] = height
    st.dataframe(df, key=f"{key}_table", **kwargs)
    row = st.container(horizontal=True)
    row.download_button("CSV", data=lambda: bm.csv_text(df, index=index), file_name=f"{name}.csv",
                        mime="text/csv", key=f"{key}_csv", on_click="ignore")
    with row:
        dictionary_button(df.columns, name, key)


def _server_folders() -> list[str]:
    """Folders of this server whose names must not reach a user, longest first."""
    import tempfile
    from pathlib import Path

    folders = [bm.cache_dir(), tempfile.gettempdir(), Path(__file__).resolve().parents[1],
               Path.home()]
    try:
        shared = bm.shared_datasets()
    except Exception:  # noqa: BLE001 - no shared data on this machine
        shared = None
    if shared:
        folders.append(shared)
    names = {str(Path(f)) for f in folders} | {str(Path(f).resolve()) for f in folders}
    return sorted((n for n in names if len(n) > 1), key=len, reverse=True)


def public_text(text: str) -> str:
    """``text`` with this server's folders taken out of any path in it (a path
    relative to its folder stays, so a message still names the file)."""
    for folder in _server_folders():
        text = text.replace(folder + "/", "").replace(folder, "<server folder>")
    return text


def problems_table(exc: Exception) -> pd.DataFrame | None:
    """Rows of a CohortError's problems (row, column, value, expected), else None."""
    problems = getattr(exc, "problems", None)
    if not problems:
        return None
    return pd.DataFrame([{"row": p.row, "column": p.column, "value": str(p.value),
                          "expected": p.expected} for p in problems])


def run_page(body: Callable[[], None]) -> None:
    """Run a page body; bad data shows a message, never a traceback."""
    try:
        body()
    except (bm.DataError, ValueError, KeyError, OSError, IndexError,
            _work_pool.ServerBusy) as exc:
        message = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
        st.error(literal(public_text(f"{message}")))
        table = problems_table(exc)
        if table is not None:
            st.dataframe(table.map(lambda v: public_text(v) if isinstance(v, str) else v),
                         hide_index=True)
    except Exception as exc:  # noqa: BLE001 - the page must not show a traceback
        traceback.print_exc(file=sys.stderr)
        st.error(literal(public_text(f"Unexpected {type(exc).__name__}: {exc}. The details are "
                                     "in the server log; please report this.")))


def fragment(func: Callable) -> Callable:
    """``st.fragment`` whose reruns, like whole pages, show errors instead of tracebacks."""
    @functools.wraps(func)
    def guarded(*args, **kwargs):
        run_page(lambda: func(*args, **kwargs))

    return st.fragment(guarded)


GUIDE_HEADINGS = ("What you see", "Try this", "Watch out")


def guide(what: str, try_this: str, watch_out: str) -> None:
    """The page's short teaching box: what you see, what to try, what to watch out for."""
    with st.container(border=True):
        for col, head, text in zip(st.columns(3), GUIDE_HEADINGS, (what, try_this, watch_out)):
            col.markdown(f"**{head}**\n\n{text}")


def variable_option(code: str) -> str:
    """How a variable reads in a widget: its anatomical name, then its code."""
    return f"{_variable_rows()[code]['name']} ({code})"


def runner_view(key: str) -> dict:
    """Display widgets of a 3-D runner; returns keyword arguments of
    ``bm.fig_skeleton_animation`` (display, dot size)."""
    c1, c2 = st.columns([1, 1])
    display = c1.radio("Display", ["skeleton", "points"], key=f"{key}_display",
                       horizontal=True,
                       format_func={"skeleton": "skeleton", "points": "point lights"}.get,
                       help="Point lights: 15 white dots on black, as in Johansson's "
                            "biological-motion studies")
    dot = c2.slider("Dot size (px)", 2, 16, 7, 1, key=f"{key}_dot",
                    help="Point lights, and the skeleton's joints at half size")
    return {"display": display, "dot_size": float(dot)}


@st.cache_data(show_spinner="Drawing the crowd...", max_entries=16)
def crowd(src: str, n_samples: int, preset: str, pa_iterations: int, seed: int,
          inputs: tuple, crowd_seed: int, n: int) -> tuple[list, list[bm.Motion]]:
    """(sampled individuals, their looping motions) of :func:`generator` for the inputs
    (``inputs``: sorted (name, value) pairs of ``cycle``'s keywords): ``Style(crowd_seed, i)``
    for ``i < n``."""
    gen = generator(src, n_samples, preset, pa_iterations, seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the page shows the inputs' warnings already
        cycles = gen.sample({k: v for k, v in inputs if v is not None}, n=n, seed=crowd_seed)
    return cycles, crowd_loop(cycles)


RUNNER_CAPTION = ("Buttons: play/pause, and side, front, top or 3/4 views; drag to rotate. "
                  "A coloured disc on the floor marks a foot in contact (its lowest point "
                  "within 1 cm of the floor): orange right, green left. A synthesised "
                  "runner moves as in the BVH file: its pelvis follows the model's path (free "
                  "fall in flight) and its stance feet are locked on the floor by leg inverse "
                  "kinematics; it runs in place, as on a treadmill.")


def cohort_caption() -> None:
    label = literal(st.session_state.get(COHORT_KEY, DEFAULT_COHORT))  # an upload's own name
    st.caption(f"Cohort in use: **{label}** (change it in the sidebar)")
