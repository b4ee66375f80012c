"""The fitted bio-motion generator: (age, sex, height, weight, speed) -> running cycle.

Fitting chains step 4 (PCA of W, components chosen by parallel analysis) and
step 5 (PLS per PC score + gender model).  Because every step is linear, the
fitted generator collapses to one affine map of the five inputs,
``cycle = c + [age, height_m, weight_kg, speed_m_s, gender] @ A`` with
``A = [B | b]^T V_c`` and ``c = w0 + (Y0 + a - B X0) V_c`` (eq. 6 then eq. 2),
computed once at fit and used for every prediction.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..core._errors import CohortError, Problem
from ..core._csv import write_csv
from ..core._ground import ContactPhases, plant_cycle
from ..core._limits import check_limit
from ..core._motion import Motion, Observations
from ._parallel import PA_NULLS, ParallelAnalysisResult, _varying_columns, compare_with_random
from ._pca import MotionPCA, _check_fitted
from ._presets import preset_params
from ._regression import GENDER_TESTS, ScoreRegression, gender_tests
from ..steps._cleaning import ROM_LIMITS
from ._contact import _MIN_ROWS as _MIN_CONTACT_ROWS, ContactModel
from ._rom import (RangeOfMotionWarning, RomLimiter, UnusedInputWarning,
                   limit_range_of_motion)
from ..core._skeleton import N_VARIABLES, VARIABLES, Skeleton

__all__ = ["BioMotionGenerator", "Cycle", "ExtrapolationWarning", "FACTORS",
           "CONTINUOUS_INPUTS", "INPUT_LIMITS", "REGRESSIONS"]

#: Continuous inputs X of eq. (4), in the column order of the affine map.
CONTINUOUS_INPUTS: tuple[str, ...] = ("age", "height_m", "weight_kg", "speed_m_s")
#: All five factors: the continuous inputs then gender (0 = man, 1 = woman).
FACTORS: tuple[str, ...] = CONTINUOUS_INPUTS + ("gender",)
#: Physically possible values (exclusive lower, inclusive upper) and their units.
INPUT_LIMITS: dict[str, tuple[float, float, str]] = {
    "age": (-1e-12, 120.0, "years"), "height_m": (0.0, 2.6, "m"),
    "weight_kg": (0.0, 650.0, "kg"), "bmi": (0.0, 200.0, "kg/m^2"),
    "speed_m_s": (0.0, 12.0, "m/s"),
}


def _impossible(name: str, value: float, row: int | None = None):
    """Raise the ValueError for a physically impossible input."""
    lo, hi, unit = INPUT_LIMITS[name]
    where = f" (row {row})" if row is not None else ""
    low = "0 <=" if name == "age" else "0 <"
    raise ValueError(f"{name}={value!r}{where} is impossible: expected {low} {name} <= {hi:g} "
                     f"{unit}; give {name} in {unit}")


def _checked(name: str, value) -> float:
    """One scalar input, checked against :data:`INPUT_LIMITS` (the fast path of cycle)."""
    v = float(value)
    lo, hi, _ = INPUT_LIMITS[name]
    if not (lo < v <= hi):  # also rejects NaN
        _impossible(name, v)
    return v


_PARAM_NAMES = ("n_components", "pa_iterations", "pa_quantile", "max_pls_components",
                "r2_threshold", "alpha", "random_state", "pa_method", "pls_cv", "select_inputs",
                "pa_null", "gender_test", "pls_scale", "regression", "band_level")
#: Step 5 choices: the paper's PLS per PC with the gender model, or the mixed model.
REGRESSIONS = ("pls", "mixed")

_SEX_CODES = {"M": 0.0, "MALE": 0.0, "F": 1.0, "FEMALE": 1.0, 0: 0.0, 1: 1.0}


class ExtrapolationWarning(UserWarning):
    """An input lies outside the range of the cohort the generator was fitted on."""


def _sex_code(values, source: str = "sex") -> np.ndarray:
    """'M'/'F' (any case) or 0/1 -> 0 (man) / 1 (woman)."""
    out = []
    for i, v in enumerate(np.atleast_1d(np.asarray(values, dtype=object))):
        key = str(v).strip().upper() if isinstance(v, str) else v
        if key in ("M", "MALE", 0, 0.0, False):
            out.append(0.0)
        elif key in ("F", "FEMALE", 1, 1.0, True):
            out.append(1.0)
        else:
            raise ValueError(f"{source}={v!r} (row {i}); expected 'M' or 'F' (or 0 = man, "
                             "1 = woman)")
    return np.array(out)


@dataclass(frozen=True, eq=False)
class Cycle:
    """One synthesised running cycle.

    Attributes
    ----------
    values : ndarray, shape (N, 72)
        Canonical variables at phases 0, 1/N, ..., (N-1)/N (right foot strike at
        0); ``Pelvis.tx`` detrended (forward position minus steady progression).
        These are the model's prediction; a motion made from the cycle
        (:meth:`to_motion`, :meth:`to_bvh`) derives its root translation from
        contact instead (docs/model.md).
    stride_duration_s : float
    inputs : dict
        age, sex, height_m, weight_kg, bmi, speed_m_s.
    observed : ndarray of bool, shape (72,)
        Variables the training cohort measured (others hold the rest pose).
    band : ndarray, shape (N, 72), or None
        Half-width of the prediction band: a new runner with these inputs has
        about ``band_level`` of their measured samples within ``values +- band``
        (estimated from leave-one-runner-out residuals; docs/validation.md).
        None when the model has no band (the ``pls`` regression).
    band_level : float or None
        The band's intended coverage (e.g. 0.9).
    contact : ContactPhases or None
        Predicted contact phases (right touchdown at 0; toe-off, left strike
        and left toe-off as fractions of the stride; ``contact.source`` says
        whether from the cohort's observations or the force-plate fallback).
        ``None``: the force-plate means at the cycle's speed.
    rom_scale : float
        Range-of-motion policy (docs/model.md): the share of the predicted
        deviation from the mean cycle ``w0`` that was kept, 1.0 when every
        angle was within :data:`biomotion.ROM_LIMITS`; below 1 the PC scores
        were shrunk towards the mean until the first joint reached its limit.
    rom_limited_by : str
        The variable that reached its limit (``""`` when ``rom_scale`` is 1).
    """

    values: np.ndarray
    stride_duration_s: float
    inputs: dict
    observed: np.ndarray
    band: np.ndarray | None = None
    band_level: float | None = None
    contact: ContactPhases | None = None
    rom_scale: float = 1.0
    rom_limited_by: str = ""

    @property
    def n_samples(self) -> int:
        return self.values.shape[0]

    @property
    def lower(self) -> np.ndarray | None:
        """Lower edge of the prediction band, shape (N, 72) (None without a band)."""
        return None if self.band is None else self.values - self.band

    @property
    def upper(self) -> np.ndarray | None:
        """Upper edge of the prediction band, shape (N, 72) (None without a band)."""
        return None if self.band is None else self.values + self.band

    @property
    def contact_time_s(self) -> float:
        """Right foot's contact time (s) of the motion made from this cycle."""
        return self.contact_phases().right_toe_off * self.stride_duration_s

    def contact_phases(self) -> ContactPhases:
        """:attr:`contact`, or the force-plate means at the cycle's speed when it is None."""
        if self.contact is not None:
            return self.contact
        return ContactModel().fit_fallback(np.array([self.inputs["speed_m_s"]]), False) \
            .predict(np.zeros(5))

    def to_frame(self) -> pd.DataFrame:
        """N rows: ``phase``, the 72 named variables, then the band.

        With a band, each observed variable ``v`` adds ``v_lower`` and
        ``v_upper`` (the band's edges at ``band_level``, e.g. the 5th and 95th
        percentiles of a 90 % band) after the 72 variables.
        """
        df = pd.DataFrame(self.values, columns=list(VARIABLES))
        df.insert(0, "phase", np.arange(self.n_samples) / self.n_samples)
        if self.band is not None:
            edges = {"lower": self.lower, "upper": self.upper}
            band = {}
            for name in self.frame_columns()[1 + N_VARIABLES:]:
                variable, side = name.rsplit("_", 1)
                band[name] = edges[side][:, VARIABLES.index(variable)]
            df = pd.concat([df, pd.DataFrame(band)], axis=1)
        return df

    def frame_columns(self) -> list[str]:
        """The columns of :meth:`to_frame` (and of its CSV), without building it."""
        band = ([f"{v}_{side}" for v, seen in zip(VARIABLES, self.observed) if seen
                 for side in ("lower", "upper")] if self.band is not None else [])
        return ["phase", *VARIABLES, *band]

    def to_csv(self, path) -> None:
        """Write :meth:`to_frame` atomically (with the band's columns when there is one)."""
        write_csv(self.to_frame(), path)

    def to_motion(self, n_cycles: int = 4, fps: float = 120.0,
                  height_m: float | None = None, root: str = "contact") -> Motion:
        """Loop the cycle into a timed motion whose feet obey the ground.

        The joint angles are the cycle's, resampled with a periodic cubic
        spline (and held within :data:`biomotion.ROM_LIMITS` between samples).  The frame count is ``round(n_cycles * stride_duration * fps)``
        and exactly ``n_cycles`` cycles fill it, so the last frame runs
        seamlessly into the first (the stride lasts up to half a frame per
        loop longer or shorter than predicted).  The root translation
        (``root="contact"``, the default) is derived from contact
        (:func:`biomotion.core._ground.plant_cycle`): in each stance (the
        phases of :meth:`contact_phases`) the stance foot's lowest point
        stays on the floor without sliding, in flight the centre of mass
        falls at -g, and the root advances exactly ``speed_m_s`` on average.
        ``root="model"`` instead adds ``speed * t`` to the predicted
        (detrended) ``Pelvis.tx`` and keeps the predicted ``Pelvis.ty/tz``
        (the paper's output, for comparison).  Root translations are
        displacements from the rest-pose pelvis position, the convention of
        strides and :class:`Motion` (docs/architecture.md); the skeleton is
        scaled to ``height_m`` (default: the cycle's input height).

        Returns
        -------
        Motion, values shape (n_frames, 72)
        """
        from scipy.interpolate import CubicSpline

        if int(n_cycles) < 1 or not (np.isfinite(fps) and fps > 0):
            raise ValueError(f"n_cycles={n_cycles!r}, fps={fps!r}; expected n_cycles >= 1 "
                             "and a positive frame rate")
        if root not in ("contact", "model"):
            raise ValueError(f"root={root!r}; expected 'contact' (derived from the feet) or "
                             "'model' (the predicted translations)")
        height = float(self.inputs["height_m"] if height_m is None else height_m)
        skeleton = Skeleton.from_height(height)
        speed = float(self.inputs["speed_m_s"])
        N = self.n_samples
        knots = np.arange(N + 1) / N
        spline = CubicSpline(knots, np.vstack([self.values, self.values[:1]]), axis=0,
                             bc_type="periodic")
        n_frames = max(2, int(round(n_cycles * self.stride_duration_s * fps)))
        check_limit("frames", n_frames, "the frame count (n_cycles x stride x fps)")
        k, phase = np.divmod(np.arange(n_frames) * n_cycles / n_frames, 1.0)
        values = spline(phase)
        for name, (lo, hi) in ROM_LIMITS.items():  # the table holds between samples too
            j = VARIABLES.index(name)
            np.clip(values[:, j], lo, hi, out=values[:, j])
        if root == "model":
            values[:, 0] += speed * np.arange(n_frames) / fps
        else:
            played = n_frames / (n_cycles * fps)  # the stride the file plays
            grid, planted = plant_cycle(self.values, self.contact_phases(), played, speed,
                                        skeleton)
            for j in range(3):
                values[:, j] = np.interp(phase, grid, planted[:, j])
            values[:, 0] += k * speed * played
        return Motion(values, frame_time=1.0 / fps, observed=self.observed, skeleton=skeleton,
                      source="biomotion generator")

    def to_bvh(self, path, n_cycles: int = 4, fps: float = 120.0) -> None:
        """Write :meth:`to_motion` as BVH (via :func:`biomotion.write_bvh`, atomic)."""
        from ..io._bvh import write_bvh

        write_bvh(self.to_motion(n_cycles=n_cycles, fps=fps), path)


class BioMotionGenerator:
    """The paper's bio-motion generator (steps 4 and 5, synthesis by eq. 6).

    Parameters
    ----------
    n_components : "parallel" or int
        PCs kept: by parallel analysis, or a fixed number.
    pa_iterations, pa_quantile : int, float
        Parallel-analysis iterations and quantile.
    max_pls_components, r2_threshold, alpha :
        See :class:`ScoreRegression`.
    random_state : int
        Seed of the parallel analysis.
    pa_method : {"covariance", "correlation"}
        The decomposition: the paper's raw-unit (covariance) PCA, or a
        correlation PCA (``MotionPCA(scale=True)``: every column standardised)
        whose count comes from a parallel analysis of that same correlation
        PCA.  See :func:`parallel_analysis`.
    pa_null : {"identity", "variances", "permutation"}
        The parallel analysis's random data (see :func:`parallel_analysis`):
        i.i.d. N(0, 1) (the paper's "randomized normal variables"; exact fast
        path), normal data with the observed column variances, or the columns
        permuted.  The last two are simulated from the data (n x p normals per
        iteration), so they cost seconds per fit.
    pls_cv : {"loo", "subject"}
        How each PC's number of PLS components is chosen: from its
        leave-one-observation-out R^2 curve (the paper) or its
        leave-one-subject-out curve, which does not reward components that
        only recognise a runner by height and weight (the stricter choice for
        a generator meant for new people; see docs/model.md).
    select_inputs : bool
        Beyond the paper: choose per PC which inputs enter its PLS model
        (see :class:`ScoreRegression`).
    gender_test : {"runner", "trial", "mixed"}
        Which test decides the gender terms (eq. 5): the ANOVA of the PLS
        residuals averaged per runner (default: sex varies between runners),
        the paper's trial-level ANOVA (Table 2), or a MixedLM with a runner
        random intercept.  :meth:`gender_table` shows the trial- and
        runner-level tests side by side whichever decides.
    pls_scale : bool
        Standardise the inputs inside PLS (scikit-learn's default, and the
        ``paper`` preset's) or only centre them (R's ``pls::plsr`` default;
        the paper does not say which).
    regression : {"pls", "mixed"}
        Step 5: the paper's PLS per PC score with the gender model, or, beyond
        the paper, the mixed model (:class:`MixedCycleModel`: speed effects
        within runners, runner-level inputs shrunk, bilateral symmetry and
        the speed effect's degree chosen by leave-one-runner-out CV, a
        prediction band).  The PCA and parallel analysis of step 4 are fitted
        either way (``pca_``, ``parallel_``); the mixed model predicts from
        every component, since truncating did not help under
        leave-one-runner-out (docs/validation.md).  The ``mixed`` preset.
    band_level : float
        Coverage of the mixed model's prediction band (``band_``, ``Cycle.band``).

    Presets: :meth:`from_preset` (``"paper"`` is the paper's method exactly;
    ``"mixed"`` the best under leave-one-runner-out; see :data:`biomotion.PRESETS`).

    Attributes
    ----------
    pca_ : MotionPCA
        Truncated to the retained components (``w0 = pca_.mean_``, ``V = pca_.components_``).
    regression_ : ScoreRegression or MixedCycleModel
        ``B``, ``a``, ``b`` per retained PC (``pls``), or the mixed model.
    band_ : PredictionBand or None
        The mixed model's band (in the reference cohort's frame); None for ``pls``.
    mixed_choice_ : list of dict
        ``regression="mixed"``: what its cross-validation chose, per block of
        variables measured by the same cohorts (one block for one cohort):
        cohorts, n_variables, degree, symmetric, penalty (None: the runner
        inputs dropped), n_runners, cv.
    cohorts_ : tuple of str
        Cohorts fitted (one ``""`` unless pooled with :func:`pool_cohorts`).
    parallel_ : ParallelAnalysisResult or None
    explained_variance_ratio_ : ndarray, shape (n_obs - 1,)
        Of all PCs (the observed curve of Fig. 2; of the standardised W when
        ``pa_method="correlation"``).
    factors_ : list of str
        Factors kept (of :data:`FACTORS`).
    notices_ : list of str
        Dropped or imputed factors.
    input_ranges_ : dict of str to (min, max)
        Training range of age, height_m, weight_kg, bmi, speed_m_s.
    affine_coef_ : ndarray, shape (5, N * 72)
        A: rows for age, height_m, weight_kg, speed_m_s, gender (zero when dropped).
    affine_intercept_ : ndarray, shape (N * 72,)
        c.
    quadratic_coef_ : ndarray, shape (5, N * 72)
        Q: ``cycle = c + x @ A + (x ** 2) @ Q`` (zero for ``pls``; the mixed
        model's speed effect may be quadratic).
    duration_coef_ : ndarray, shape (5,), duration_intercept_ : float
        ``log(stride_duration_s) = duration_intercept_ + design @ duration_coef_`` (OLS;
        for ``regression="mixed"`` the mixed model, speed within runners, degree 1).
    duration_r2_ : float
        In-sample R^2 of that fit.
    observed_ : ndarray of bool, shape (72,)
    n_samples_ : int
    """

    def __init__(self, n_components="parallel", pa_iterations: int = 1000,
                 pa_quantile: float = 0.95, max_pls_components: int | None = None,
                 r2_threshold: float = 0.01, alpha: float = 0.05, random_state: int = 0,
                 pa_method: str = "covariance", pls_cv: str = "loo",
                 select_inputs: bool = False, pa_null: str = "identity",
                 gender_test: str = "runner", pls_scale: bool = True,
                 regression: str = "pls", band_level: float = 0.9):
        self.n_components = n_components
        self.pa_iterations = pa_iterations
        self.pa_quantile = pa_quantile
        self.max_pls_components = max_pls_components
        self.r2_threshold = r2_threshold
        self.alpha = alpha
        self.random_state = random_state
        self.pa_method = pa_method
        self.pls_cv = pls_cv
        self.select_inputs = select_inputs
        self.pa_null = pa_null
        self.gender_test = gender_test
        self.pls_scale = pls_scale
        self.regression = regression
        self.band_level = band_level

    @classmethod
    def from_preset(cls, name: str, **overrides) -> "BioMotionGenerator":
        """An unfitted generator with the parameters of preset ``name``.

        Parameters
        ----------
        name : str
            A key of :data:`biomotion.PRESETS` (``"paper"``, ``"default"``, ...).
        **overrides
            Parameters to change on top of the preset.
        """
        return cls(**{**preset_params(name), **overrides})

    def get_params(self) -> dict:
        """The constructor parameters (as scikit-learn's ``get_params``)."""
        return {name: getattr(self, name) for name in _PARAM_NAMES}

    def _check_params(self) -> None:
        if self.pls_cv not in ("loo", "subject"):
            raise ValueError(f"pls_cv={self.pls_cv!r}; expected 'loo' (the paper) or 'subject'")
        if self.pa_null not in PA_NULLS:
            raise ValueError(f"pa_null={self.pa_null!r}; expected one of {PA_NULLS}")
        if self.pa_method not in ("covariance", "correlation"):
            raise ValueError(f"pa_method={self.pa_method!r}; expected 'covariance' or "
                             "'correlation'")
        if self.pa_method == "correlation" and self.pa_null == "variances":
            raise ValueError("pa_null='variances' with pa_method='correlation': a correlation "
                             "PCA does not see the column variances; use pa_null='identity'")
        if self.gender_test not in GENDER_TESTS:
            raise ValueError(f"gender_test={self.gender_test!r}; expected one of "
                             f"{GENDER_TESTS}")
        if self.regression not in REGRESSIONS:
            raise ValueError(f"regression={self.regression!r}; expected 'pls' (the paper) or "
                             "'mixed' (beyond the paper)")
        if not (isinstance(self.band_level, (int, float)) and 0 < self.band_level < 1):
            raise ValueError(f"band_level={self.band_level!r}; expected a coverage in (0, 1), "
                             "e.g. 0.9")

    # ------------------------------------------------------------------ fit
    def fit(self, obs: Observations, pa_reference: ParallelAnalysisResult | None = None,
            *, _gram: np.ndarray | None = None) -> "BioMotionGenerator":
        """Fit on a cohort's observations.

        Parameters
        ----------
        obs : Observations or PooledCohorts
            W (n, N, 72) and meta (age, sex, height_m, weight_kg, speed_m_s,
            stride_duration_s).  Several cohorts pooled by
            :func:`biomotion.pool_cohorts` need ``regression="mixed"``; the
            PCA (``pca_``) is then the first (reference) cohort's and the
            cycles are in its frame (``cycle(..., cohort=...)`` for another's).
        pa_reference : ParallelAnalysisResult, optional
            Reuse its random curves (see :func:`parallel_analysis`), e.g. across
            leave-one-out refits.
        _gram : ndarray (n, n), optional
            Internal (validation folds): the Gram matrix of the centred W,
            cut out of the full cohort's instead of recomputed.

        Returns
        -------
        self
        """
        from ._pooling import PooledCohorts

        self._check_params()
        pooled = None
        if isinstance(obs, PooledCohorts):
            if self.regression != "mixed":
                raise ValueError("pooled cohorts need regression='mixed' (the 'mixed' preset): "
                                 "the paper's PLS has no way to honour each cohort's variables")
            pooled, obs = obs, obs.reference()
            _gram = None
        if not isinstance(obs, Observations):
            raise TypeError(f"obs is a {type(obs).__name__}; expected biomotion.Observations")
        design, notices, kept = self._design_from_meta(
            obs.meta if pooled is None else pooled.meta)
        for msg in notices:
            warnings.warn(msg, UserWarning, stacklevel=2)
        n = len(obs)
        pca = MotionPCA(scale=self.pa_method == "correlation")
        full = pca._decompose(obs.W, gram=_gram)
        ratios = full.explained_variance_ratio()  # every component with variance
        self.parallel_ = None
        if isinstance(self.n_components, str):
            if self.n_components != "parallel":
                raise ValueError(f"n_components={self.n_components!r}; expected 'parallel' or "
                                 "a positive integer")
            flat = obs.W.reshape(n, -1)
            varying = _varying_columns(flat)
            p = int(varying.sum())
            # The PCA already has the observed curve: no second decomposition.
            # For a correlation PCA the correlation eigenvalues are the
            # variances of its (standardised) scores.
            curve = ratios if self.pa_method == "covariance" else ratios * full.total
            observed = np.zeros(min(n - 1, p))
            r = min(len(observed), full.rank)
            observed[:r] = curve[:r]
            self.parallel_ = compare_with_random(
                observed, n, p, n_iter=self.pa_iterations, quantile=self.pa_quantile,
                random_state=self.random_state, method=self.pa_method,
                reference=pa_reference, null=self.pa_null,
                data=None if self.pa_null == "identity" else flat[:, varying])
            k = min(self.parallel_.n_retained, full.rank)
        else:
            k = int(self.n_components)
            if not 1 <= k <= full.rank:
                raise ValueError(f"n_components={self.n_components!r}; expected 1 to "
                                 f"{full.rank} for {n} observations")
        if k == 0:
            notices.append("parallel analysis retained no component: the model is the mean "
                           "cycle w0")
            warnings.warn(notices[-1], UserWarning, stacklevel=2)
        self.explained_variance_ratio_ = ratios
        self.pca_ = MotionPCA(n_components=k, scale=pca.scale)._finish(full, k)
        self.factors_ = kept
        self.notices_ = notices
        self.observed_ = obs.observed.copy()
        self.n_samples_ = obs.n_samples
        self.band_ = None
        self.bands_ = {}
        self.cohorts_ = ("",) if pooled is None else pooled.names
        self.cohort_offsets_ = np.zeros((len(self.cohorts_), N_VARIABLES))
        if self.regression == "mixed":
            meta = obs.meta if pooled is None else pooled.meta
            self._fit_mixed(obs if pooled is None else pooled, design)
            self._fit_duration(meta, design, kept)
            self._fit_contact(meta, design, kept)
            return self
        scores = (self.pca_._scores if hasattr(self.pca_, "_scores")
                  else self.pca_.transform(obs.W))  # alpha, (n, k)
        cont = [j for j, f in enumerate(CONTINUOUS_INPUTS) if f in kept]
        gender = design[:, 4] if "gender" in kept else None
        groups = obs.meta["subject"].astype(str).to_numpy()
        self.regression_ = ScoreRegression(
            self.max_pls_components, self.r2_threshold, self.alpha,
            cv="group" if self.pls_cv == "subject" else "loo",
            select_inputs=self.select_inputs, gender_test=self.gender_test,
            scale=self.pls_scale,
        ).fit(design[:, cont], gender, scores, groups)
        self._fit_duration(obs.meta, design, kept)
        self._fit_contact(obs.meta, design, kept)
        self._build_affine()
        return self

    def _fit_mixed(self, obs, design: np.ndarray) -> None:
        """Step 5 by the mixed model; the affine (and square) map from its fit."""
        from ._mixed_cycles import MixedCycleModel

        inputs = design * np.array([f in self.factors_ for f in FACTORS], dtype=float)
        model = MixedCycleModel(band_level=self.band_level).fit(obs, inputs=inputs)
        self.regression_ = model
        self.bands_ = dict(model.bands_)
        self.band_ = model.band()
        self.cohort_offsets_ = model.offsets_.copy()
        self.observed_ = model.observed_.any(axis=0)
        self.mixed_choice_ = []
        for variables, reg in model.blocks_:
            cohorts = [name for c, name in enumerate(self.cohorts_)
                       if model.observed_[c][variables].all()]
            self.mixed_choice_.append({
                "cohorts": cohorts, "n_variables": int(variables.sum()),
                "degree": int(reg.degree_), "symmetric": reg.transform_ == "symmetric",
                "penalty": float(reg.penalty_) if np.isfinite(reg.penalty_) else None,
                "n_runners": int(reg.n_groups_),
                "cv": ("leave-one-runner-out" if reg.n_groups_ <= reg.max_folds
                       else f"{reg.max_folds}-fold grouped")})
        c, A, Q = model.affine()
        self._set_affine(A, c, Q)

    def _fit_contact(self, meta: pd.DataFrame, design: np.ndarray, kept: list[str]) -> None:
        # Contact timing (model/_contact.py): from the observations' contact phases, else
        # the force-plate means of Hamner & Delp (2013) against speed, with a notice.
        cols = [FACTORS.index(f) for f in kept]
        _, ok = ContactModel.targets(meta)
        if ok.sum() >= _MIN_CONTACT_ROWS:
            self.contact_ = ContactModel().fit(meta, design, cols,
                                               groups=meta["subject"].astype(str).to_numpy())
            if ok.sum() < len(meta):
                self.notices_.append(
                    f"contact timing fitted on the {int(ok.sum())} of {len(meta)} observations "
                    "with running contact phases (toe-offs known, a flight after each stance)")
            return
        self.contact_ = ContactModel().fit_fallback(design[:, 3], "speed_m_s" in kept)
        note = ("the cohort has no contact phases (toe-offs): contact times from the Hamner & "
                "Delp (2013) force plates (means against speed)")
        warnings.warn(note, stacklevel=4)
        self.notices_.append(note)

    def _design_from_meta(self, meta: pd.DataFrame):
        """Inputs (n, 5), notices, kept factors; missing/invalid values -> CohortError."""
        n = len(meta)
        problems: list[Problem] = []
        design = np.zeros((n, 5))
        notices: list[str] = []
        for j, name in enumerate(CONTINUOUS_INPUTS):
            col = pd.to_numeric(meta[name], errors="coerce").to_numpy(dtype=float)
            bad = ~np.isfinite(col)
            if name == "age" and bad.all():
                notices.append("age is unknown for every observation: the age factor is "
                               "dropped from the model")
                continue
            if name == "age" and bad.any():
                notices.append(f"age is unknown for {int(bad.sum())} of {n} observations "
                               f"(rows {np.flatnonzero(bad)[:10].tolist()}): imputed with "
                               f"the mean age {np.nanmean(col):.1f}")
                col = np.where(bad, np.nanmean(col), col)
                bad = np.zeros(n, bool)
            for i in np.flatnonzero(bad):
                problems.append(Problem(i, name, meta[name].iloc[i], "a finite number"))
            design[:, j] = col
        raw_sex = meta["sex"].to_numpy(dtype=object)
        unknown_sex = pd.isna(raw_sex)
        # plain Python over n short strings: several times faster than the
        # pandas string methods on the few hundred rows of a cohort
        sex = np.array([str(v).strip().upper() for v in raw_sex], dtype=object)
        for i in np.flatnonzero(~np.isin(sex, ("M", "F")) & ~unknown_sex):
            problems.append(Problem(i, "sex", meta["sex"].iloc[i], "'M' or 'F'"))
        if problems:
            raise CohortError(problems, source="observations meta")
        design[:, 4] = (sex == "F").astype(float)
        if unknown_sex.any():
            # a gender model needs every runner's sex; the other factors still fit
            notices.append(f"sex is unknown for {int(unknown_sex.sum())} of {n} observations: "
                           "the gender factor is dropped and its input is ignored")
        kept = []
        for j, name in enumerate(FACTORS):
            if name == "age" and any(m.startswith("age is unknown for every") for m in notices):
                continue
            if name == "gender" and unknown_sex.any():
                continue
            if np.ptp(design[:, j]) == 0:
                what = ("only one sex" if name == "gender" else
                        f"{name} = {design[0, j]:g} for every observation")
                notices.append(f"{name} does not vary in this cohort ({what}): the factor is "
                               "dropped from the model and its input is ignored")
                continue
            kept.append(name)
        return design, notices, kept

    def _fit_duration(self, meta: pd.DataFrame, design: np.ndarray, kept: list[str]) -> None:
        # log-duration keeps predictions positive and makes effects relative
        # (cadence changes by a percentage per m/s).
        dur = pd.to_numeric(meta["stride_duration_s"], errors="coerce").to_numpy(dtype=float)
        ok = np.isfinite(dur) & (dur > 0)
        if ok.sum() < 2:
            self._fallback_duration(design, kept)
        elif self.regression == "mixed":
            self._fit_mixed_logduration(dur, ok, design, kept, meta)
        else:
            self._fit_logduration(dur, ok, design, kept)
        ranges = {}

        for j, name in enumerate(CONTINUOUS_INPUTS):
            if name in kept:
                ranges[name] = (float(design[:, j].min()), float(design[:, j].max()))
        if "height_m" in kept or "weight_kg" in kept:
            bmi = design[:, 2] / design[:, 1] ** 2
            ranges["bmi"] = (float(bmi.min()), float(bmi.max()))
        self.input_ranges_ = ranges

    def _fit_logduration(self, dur, ok, design, kept) -> None:
        cols = [FACTORS.index(f) for f in kept]
        Xd = np.column_stack([np.ones(ok.sum()), design[ok][:, cols]])
        y = np.log(dur[ok])
        coef, *_ = np.linalg.lstsq(Xd, y, rcond=None)
        ss = ((y - y.mean()) ** 2).sum()
        self.duration_r2_ = float(1 - ((y - Xd @ coef) ** 2).sum() / ss) if ss > 0 else 0.0
        self.duration_intercept_ = float(coef[0])
        self.duration_coef_ = np.zeros(5)
        self.duration_coef_[cols] = coef[1:]

    def _fit_mixed_logduration(self, dur, ok, design, kept, meta) -> None:
        # Cadence is a runner's trait as much as the cycle is: the same mixed
        # model (speed within runners, runner inputs shrunk by CV), kept
        # log-linear (degree 1) so the duration stays one exp of the design.
        from ._mixed import MixedEffectsRegression

        cols = [FACTORS.index(f) for f in kept]
        X = design[ok][:, cols]
        y = np.log(dur[ok])
        groups = meta["subject"].astype(str).to_numpy()[ok]
        reg = MixedEffectsRegression(degrees=(1,)).fit(X, y[:, None], groups)
        c, L, _ = reg.polynomial()
        fitted = c[0] + X @ L[:, 0]
        ss = ((y - y.mean()) ** 2).sum()
        self.duration_r2_ = float(1 - ((y - fitted) ** 2).sum() / ss) if ss > 0 else 0.0
        self.duration_intercept_ = float(c[0])
        self.duration_coef_ = np.zeros(5)
        self.duration_coef_[cols] = L[:, 0]

    def _fallback_duration(self, design, kept) -> None:
        # Time-normalised tables (e.g. BMC-RIC) carry no stride durations:
        # take the cadence of real runners at the cohort's speeds instead of
        # refusing to fit.  The Hamner & Delp (2013) calibration gives the mean
        # stride frequency against speed (men, 2-5 m/s).
        from ..datasets._calibration import load_cycle_model

        model = load_cycle_model()
        speeds = design[:, 3]
        self.duration_coef_ = np.zeros(5)
        self.duration_r2_ = float("nan")
        if "speed_m_s" in kept:
            grid = np.linspace(speeds.min(), speeds.max(), 25)
            slope, intercept = np.polyfit(grid, -np.log(model.stride_frequency(grid)), 1)
            self.duration_coef_[3] = slope
        else:
            intercept = float(-np.log(model.stride_frequency(speeds.mean())))
        self.duration_intercept_ = float(intercept)
        note = ("the cohort has no stride durations: cadence from the Hamner & Delp (2013) "
                "calibration (mean stride frequency against speed)")
        warnings.warn(note, stacklevel=4)
        self.notices_.append(note)

    def _build_affine(self) -> None:
        reg, pca = self.regression_, self.pca_
        k = pca.n_components_
        cont = [j for j, f in enumerate(CONTINUOUS_INPUTS) if f in self.factors_]
        Bfull = np.zeros((k, 5))
        Bfull[:, cont] = reg.B_
        Bfull[:, 4] = reg.b_
        const = reg.intercept_ + reg.a_ - reg.B_ @ reg.x_mean_  # eq. (6), first bracket
        V = pca.loadings_  # V in the data's units (eq. 2), standardised PCA or not
        self._set_affine(Bfull.T @ V, pca.mean_.ravel() + const @ V)

    def _set_affine(self, coef: np.ndarray, intercept: np.ndarray,
                    quadratic: np.ndarray | None = None) -> None:
        self.affine_coef_ = coef
        self.affine_intercept_ = intercept
        self.quadratic_coef_ = np.zeros_like(coef) if quadratic is None else quadratic
        # inputs with a square term (the mixed model's speed, at degree 2)
        self._squared = np.flatnonzero(np.abs(self.quadratic_coef_).max(axis=1) > 0)
        # [design, design[squared]**2, 1] @ [A; Q; c] writes each output value
        # once (the batch is memory-bound: 10,000 cycles are 288 MB).
        self._affine_aug = np.vstack([coef, self.quadratic_coef_[self._squared], intercept])
        self._kept_mask = np.array([f in self.factors_ for f in FACTORS], dtype=float)
        self.__dict__.pop("_box_safe", None)  # decided for the map it was computed on

    # ------------------------------------------------------------ predict
    def design(self, inputs) -> np.ndarray:
        """Checked inputs as the (m, 5) design [age, height_m, weight_kg, speed_m_s, gender].

        Parameters
        ----------
        inputs : DataFrame or dict of array_like
            ``age``, ``sex`` ('M'/'F' or 0/1), ``height_m``, ``speed_m_s`` and
            one of ``weight_kg`` or ``bmi``.  Dropped factors may be omitted.

        Raises
        ------
        ValueError
            Impossible values, or both/neither of weight and BMI.
        """
        _check_fitted(self, "affine_coef_")
        cols = {k: inputs[k] for k in inputs.keys()} if not isinstance(inputs, pd.DataFrame) \
            else {k: inputs[k].to_numpy() for k in inputs.columns}
        lengths = {len(np.atleast_1d(v)) for v in cols.values()}
        m = max(lengths) if lengths else 1
        if len(lengths - {1, m}) or not lengths:
            raise ValueError(f"inputs have different lengths {sorted(lengths)}; expected "
                             "arrays of one common length")

        def get(name, required):
            v = cols.get(name)
            if v is None:
                if required:
                    raise ValueError(f"input {name!r} is missing; give {name} (the model uses "
                                     f"the factors {self.factors_})")
                return None
            arr = np.broadcast_to(np.asarray(v, dtype=float), (m,)).copy()
            if not required and np.isnan(arr).all():
                return None  # e.g. unknown ages for a model without an age factor
            lo, hi, _ = INPUT_LIMITS[name]
            bad = ~(np.isfinite(arr) & (arr > lo) & (arr <= hi))
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                _impossible(name, float(arr[i]), i if m > 1 else None)
            return arr

        has_w = cols.get("weight_kg") is not None
        has_b = cols.get("bmi") is not None
        if has_w == has_b:
            raise ValueError("give exactly one of weight_kg or bmi (got "
                             f"{'both' if has_w else 'neither'}); bmi = weight_kg / height_m^2")
        X = np.zeros((m, 5))
        age = get("age", "age" in self.factors_)
        height = get("height_m", True)
        speed = get("speed_m_s", True)
        if has_w:
            weight = get("weight_kg", True)
            self._warn_range("weight_kg", weight)
        else:
            bmi = get("bmi", True)
            self._warn_range("bmi", bmi)
            weight = bmi * height**2
        for name, arr in (("age", age), ("height_m", height), ("speed_m_s", speed)):
            self._warn_range(name, arr)
        sex = cols.get("sex", cols.get("gender"))
        if sex is None and "gender" in self.factors_:
            raise ValueError("input 'sex' is missing; give 'M' or 'F' (or 0 = man, 1 = woman)")
        if sex is not None and "gender" not in self.factors_:
            # unused by this model: unknown (NaN) is fine, a wrong code still is not
            codes = np.atleast_1d(np.asarray(sex, dtype=object))
            _sex_code(codes[~pd.isna(codes)])
            sex = None
        g = (np.broadcast_to(_sex_code(sex), (m,)) if sex is not None else np.zeros(m))
        for j, arr in enumerate((age, height, weight, speed, g)):
            # Dropped factors have zero coefficients; keep their column finite.
            if FACTORS[j] in self.factors_ and arr is not None:
                X[:, j] = arr
        return X

    def _warn_range(self, name: str, values, stacklevel: int = 4) -> None:
        rng = self.input_ranges_.get(name)
        if values is None or rng is None:
            return
        lo, hi = rng
        out = (values < lo) | (values > hi)
        if out.any():
            v = values[np.flatnonzero(out)[0]]
            unit = INPUT_LIMITS[name][2]
            warnings.warn(f"{name}={v:g} is outside the training range {lo:g}-{hi:g} {unit}; "
                          "the model extrapolates", ExtrapolationWarning, stacklevel=stacklevel)

    def synthesize(self, design: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Cycles from a checked design by ``c + d @ A + d**2 @ Q`` (no input checks).

        Parameters
        ----------
        design : ndarray, shape (m, 5)
            Rows [age, height_m, weight_kg, speed_m_s, gender] (see :meth:`design`).
        out : ndarray, shape (m, N * 72), optional
            Buffer to write into (a large batch is memory-bound: reusing a
            buffer saves the page faults of a fresh allocation).

        Returns
        -------
        ndarray, shape (m, N, 72)
        """
        design = np.asarray(design, dtype=float).reshape(-1, 5)
        m = len(design)
        sq = self._squared
        if m == 1 and out is None:
            flat = design[0] @ self.affine_coef_ + self.affine_intercept_
            if sq.size:
                flat = flat + design[0, sq] ** 2 @ self.quadratic_coef_[sq]
            return flat.reshape(1, self.n_samples_, N_VARIABLES)
        aug = np.empty((m, 6 + sq.size))
        aug[:, :5] = design
        aug[:, 5:5 + sq.size] = design[:, sq] ** 2
        aug[:, -1] = 1.0
        flat = np.matmul(aug, self._affine_aug, out=out)
        return flat.reshape(m, self.n_samples_, N_VARIABLES)

    def predict(self, inputs, cohort: str | None = None) -> np.ndarray:
        """Cycles for the inputs (see :meth:`design`), shape (m, N, 72).

        ``cohort``: the frame (levels) of one of the pooled cohorts
        (``cohorts_``); default the first (reference) one.
        """
        cycles = self.synthesize(self.design(inputs))
        return cycles + self._offset(cohort) if cohort is not None else cycles

    def _offset(self, cohort: str | None) -> np.ndarray:
        """The level of ``cohort`` minus the reference cohort's, shape (72,)."""
        if cohort is None or cohort == self.cohorts_[0]:
            return np.zeros(N_VARIABLES)
        if cohort not in self.cohorts_:
            raise ValueError(f"cohort={cohort!r}; expected one of the fitted cohorts "
                             f"{list(self.cohorts_)}")
        return self.cohort_offsets_[self.cohorts_.index(cohort)]

    def band(self, cohort: str | None = None):
        """The prediction band (:class:`PredictionBand`) in ``cohort``'s frame, or None."""
        _check_fitted(self, "affine_coef_")
        if cohort is None or self.regression != "mixed":
            return self.band_
        self._offset(cohort)  # checks the name
        return self.bands_.get(cohort)

    def predict_scores(self, inputs) -> np.ndarray:
        """PC scores alpha_hat, shape (m, c): eq. (6) for ``pls``; the projection of the
        predicted cycles on the retained PCs for ``mixed``."""
        X = self.design(inputs)
        if self.regression == "mixed":
            return self.pca_.transform(self.synthesize(X))
        cont = [j for j, f in enumerate(CONTINUOUS_INPUTS) if f in self.factors_]
        return self.regression_.predict(X[:, cont], X[:, 4])

    def predict_duration(self, inputs) -> np.ndarray:
        """Stride durations (s), shape (m,)."""
        return np.exp(self.duration_intercept_ + self.design(inputs) @ self.duration_coef_)

    def predict_with_duration(self, inputs) -> tuple[np.ndarray, np.ndarray]:
        """Cycles (m, N, 72) and stride durations (s, (m,)), the inputs checked once."""
        X = self.design(inputs)
        return self.synthesize(X), np.exp(self.duration_intercept_ + X @ self.duration_coef_)

    def cycle(self, age, sex, height_m, speed_m_s, weight_kg=None, bmi=None,
              cohort: str | None = None) -> Cycle:
        """One synthesised cycle, with its predicted stride duration and (``mixed``) its band.

        ``cohort``: a pooled cohort's frame (see :meth:`predict`).
        """
        # Scalar checks in plain Python: a cycle costs microseconds, not the
        # array machinery of design().
        _check_fitted(self, "affine_coef_")
        if (weight_kg is None) == (bmi is None):
            raise ValueError("give exactly one of weight_kg or bmi (got "
                             f"{'neither' if weight_kg is None else 'both'}); "
                             "bmi = weight_kg / height_m^2")
        h = _checked("height_m", height_m)
        v = _checked("speed_m_s", speed_m_s)
        if weight_kg is not None:
            w = _checked("weight_kg", weight_kg)
            b = w / h**2
        else:
            b = _checked("bmi", bmi)
            w = b * h**2
        if age is None and "age" in self.factors_:
            raise ValueError("input 'age' is missing; give age in years (the model uses "
                             f"the factors {self.factors_})")
        unknown_age = age is None or (isinstance(age, float) and math.isnan(age))
        a = None if unknown_age and "age" not in self.factors_ else _checked("age", age)
        g = _SEX_CODES.get(sex.strip().upper() if isinstance(sex, str) else sex)
        if g is None and "gender" not in self.factors_ and (sex is None or pd.isna(sex)):
            g = 0.0  # unknown sex, and this model has no gender factor
        if g is None and sex is None:
            raise ValueError("input 'sex' is missing; give 'M' or 'F' (the model uses the "
                             f"factors {self.factors_})")
        if g is None:
            g = float(_sex_code(sex)[0])  # raises the error naming the value
        ranges = self.input_ranges_
        for name, val in (("age", a), ("height_m", h), ("speed_m_s", v),
                          ("weight_kg" if weight_kg is not None else "bmi",
                           w if weight_kg is not None else b)):
            r = ranges.get(name)
            if r is not None and val is not None and not r[0] <= val <= r[1]:
                self._warn_range(name, np.array([val]), stacklevel=3)
        self._warn_unused({"age": None if unknown_age else age,
                           "sex": None if sex is None or (not isinstance(sex, str)
                                                          and pd.isna(sex)) else sex,
                           "weight_kg": weight_kg, "bmi": bmi})
        x = np.array([a or 0.0, h, w, v, g]) * self._kept_mask
        flat = self.synthesize(x).reshape(-1)  # a fresh row: _limit_pose writes into it
        in_box = all(r[0] <= val <= r[1] for name, val in (("age", a), ("height_m", h),
                                                            ("weight_kg", w), ("speed_m_s", v))
                     if (r := ranges.get(name)) is not None and val is not None)
        scale, limited_by = (1.0, "") if in_box and self._training_box_inside() \
            else self._limit_pose(flat)
        values = flat.reshape(self.n_samples_, N_VARIABLES)
        if cohort is not None:  # a pooled cohort's levels, after the range-of-motion policy
            values = values + self._offset(cohort)
        duration = math.exp(self.duration_intercept_ + float(x @ self.duration_coef_))
        inputs = {"age": a, "sex": "F" if g else "M", "height_m": h, "weight_kg": w,
                  "bmi": b, "speed_m_s": v}
        band = self.band(cohort)
        return Cycle(values=values, stride_duration_s=duration, inputs=inputs,
                     observed=self.observed_.copy(),
                     band=None if band is None else band.half_width.copy(),
                     band_level=None if band is None else band.level,
                     contact=self.contact_.predict(x),
                     rom_scale=scale, rom_limited_by=limited_by)

    def _training_box_inside(self) -> bool:
        """Whether every input inside the training ranges gives a pose inside the table.

        Each value of the cycle is affine in the inputs, so over the box of training ranges
        (both sexes) it is extreme at a corner: the 2^5 corners decide.
        """
        safe = getattr(self, "_box_safe", None)
        if safe is None:
            spans = [self.input_ranges_.get(f, (0.0, 0.0)) for f in CONTINUOUS_INPUTS]
            # a square term (the mixed model's speed) may peak inside its range: a grid
            spans = [np.linspace(*r, 9) if j in self._squared else r
                     for j, r in enumerate(spans)]
            corners = np.array(np.meshgrid(*spans, (0.0, 1.0), indexing="ij")).reshape(5, -1).T
            flat = self.synthesize(corners * self._kept_mask).reshape(len(corners), -1)
            limiter = RomLimiter(self.n_samples_)
            safe = self._box_safe = all(limiter.inside(f) for f in flat)
        return safe

    def _limit_pose(self, flat: np.ndarray) -> tuple[float, str]:
        """The range-of-motion policy on one flat cycle, in place (model/_rom.py)."""
        limiter = getattr(self, "_rom", None)
        if limiter is None or len(limiter.lo) != flat.size:
            limiter = self._rom = RomLimiter(self.n_samples_)
        if limiter.inside(flat):
            return 1.0, ""
        mean = self.pca_.mean_.ravel()
        s, j = limiter.scale(flat, mean)
        name = VARIABLES[j % N_VARIABLES]
        before = float(flat[j])
        flat[:] = np.clip(mean + s * (flat - mean), limiter.lo, limiter.hi)
        lo, hi = limiter.lo[j], limiter.hi[j]
        warnings.warn(f"the predicted pose leaves the range of motion ({name} = {before:.1f} "
                      f"deg at phase {j // N_VARIABLES / self.n_samples_:.2f}; limits {lo:g} to "
                      f"{hi:g} deg): the PC scores are shrunk to {100 * s:.0f} % of their "
                      "predicted deviation from the mean cycle", RangeOfMotionWarning,
                      stacklevel=3)
        return s, name

    def limit_range_of_motion(self, cycles: np.ndarray):
        """The range-of-motion policy of :meth:`cycle` on cycles from :meth:`predict`.

        Returns ``(limited cycles, scale per cycle)``
        (see :func:`biomotion.model._rom.limit_range_of_motion`).
        """
        return limit_range_of_motion(cycles, self.pca_.mean_)

    def _warn_unused(self, given: dict) -> None:
        """UnusedInputWarning for each given input whose factor the model dropped."""
        factor = {"age": "age", "sex": "gender", "weight_kg": "weight_kg", "bmi": "weight_kg"}
        for name, value in given.items():
            f = factor[name]
            if value is None or f in self.factors_:
                continue
            reason = next((m for m in self.notices_ if m.startswith(
                ("sex", "gender") if f == "gender" else f)), "the factor is not in the model")
            warnings.warn(f"{name}={value!r} is not used by this model ({reason})",
                          UnusedInputWarning, stacklevel=4)

    # ------------------------------------------------------------ report
    def gender_table(self, mixed: bool = False) -> pd.DataFrame:
        """The gender effect per retained PC at trial level and at runner level.

        The paper's Table 2 (``regression_.anova_table()``) tests gender over
        the n trials; here it stands beside the test on the residuals
        averaged per runner (see :func:`biomotion.gender_tests`), and,
        with ``mixed=True``, statsmodels' MixedLM with a runner random
        intercept.

        Returns
        -------
        DataFrame
            One row per PC: ``PC``, the columns of :func:`gender_tests`, and
            ``in_model`` (the PC has gender terms ``a, b``).  Empty when the
            model has no gender factor.
        """
        _check_fitted(self, "affine_coef_")
        reg = self.regression_
        table = getattr(reg, "gender_table_", pd.DataFrame())  # none for regression="mixed"
        if mixed and "p_mixed" not in table and not table.empty:
            data = reg.__dict__.get("_gender_data")
            if data is None:
                raise ValueError("the MixedLM needs the training residuals, which a loaded "
                                 "model does not keep; refit the generator on its cohort")
            table = gender_tests(*data, mixed=True)
        if table.empty:
            return table
        out = table.copy()
        out.insert(0, "PC", [f"PC{c}" for c in out["component"]])
        out["in_model"] = reg.b_ != 0
        return out

    @property
    def n_components_(self) -> int:
        _check_fitted(self, "pca_")
        return self.pca_.n_components_

    def summary(self) -> str:
        """Retained PCs, explained variance, PLS components per PC, gender PCs, notices."""
        _check_fitted(self, "affine_coef_")
        k = self.n_components_
        how = (f"parallel analysis, {self.parallel_.n_iter} iterations, quantile "
               f"{self.parallel_.quantile:g}, {self.parallel_.method}"
               if self.parallel_ is not None else "fixed")
        if self.parallel_ is not None:
            how += f", null: {self.parallel_.null}"
        lines = [
            "BioMotionGenerator",
            f"  observations: {self.pca_.n_observations_}, samples per stride: "
            f"{self.n_samples_}, observed variables: {int(self.observed_.sum())}/72",
            f"  factors: {', '.join(self.factors_) or 'none'}",
            f"  retained PCs: {k} ({how}), explaining "
            f"{100 * self.pca_.explained_variance_ratio_.sum():.2f} % of the variance"
            + (" of the standardised W" if self.pa_method == "correlation" else ""),
        ]
        lines += self._mixed_summary() if self.regression == "mixed" else self._pls_summary()
        how = ("the mixed model of log(stride_duration_s) (speed within runners, runner "
               "inputs shrunk)" if self.regression == "mixed" else
               "OLS of log(stride_duration_s) on the factors")
        lines.append(f"  stride duration: {how}, R^2 = {self.duration_r2_:.3f} (in sample; "
                     "validate() scores it on held-out trials)")
        lines += [f"  notice: {m}" for m in self.notices_]
        return "\n".join(lines)

    def _pls_summary(self) -> list[str]:
        reg = self.regression_
        gender_pcs = [f"PC{j + 1}" for j in np.flatnonzero(reg.b_ != 0)]
        table = getattr(reg, "gender_table_", pd.DataFrame())

        def significant(column):
            if column not in table:
                return "not computed"
            p = table[column].to_numpy(dtype=float)
            return ", ".join(f"PC{j + 1}" for j in np.flatnonzero(p < self.alpha)) or "none"

        test_name = {"trial": "trial-level ANOVA (the paper's Table 2)",
                     "runner": "runner-level test (residuals averaged per runner)",
                     "mixed": "MixedLM with a runner random intercept"}
        lines = [
            "  step 5: PLS per PC with the gender model (regression='pls'; the paper's method "
            "is the 'paper' preset)",
            "  PLS components per PC: " + (", ".join(
                f"PC{j + 1}={c}" for j, c in enumerate(reg.n_pls_components_)) or "-")
            + ("" if self.pls_scale else " (inputs centred, not scaled)"),
        ]
        if "gender" in self.factors_:
            lines += [
                f"  gender significant (p < {self.alpha:g}), trial level (n - 2 df, Table 2): "
                f"{significant('p_trial')}",
                f"  gender significant (p < {self.alpha:g}), runner level (R - 2 df): "
                f"{significant('p_runner')}",
            ]
            if "p_mixed" in table:
                lines.append(f"  gender significant (p < {self.alpha:g}), MixedLM: "
                             f"{significant('p_mixed')}")
            lines.append(f"  gender terms (eq. 5) on: {', '.join(gender_pcs) or 'none'} "
                         f"(decided by the {test_name[self.gender_test]})")
        return lines

    def _mixed_summary(self) -> list[str]:
        lines = [
            "  step 5: mixed model (regression='mixed', the 'mixed' preset; the paper's method "
            "is the 'paper' preset): speed effects within runners, runner-level inputs "
            "shrunk, every PC",
        ]
        if len(self.cohorts_) > 1:
            lines.append(f"  pooled cohorts: {', '.join(self.cohorts_)} (frame and PCA: "
                         f"{self.cohorts_[0]}); each variable fitted on the cohorts that "
                         "measured it")
        for m in self.mixed_choice_:
            penalty = m["penalty"]
            choice = (f"speed effect of degree {m['degree']}, "
                      + ("bilateral symmetry" if m["symmetric"] else "no symmetry") + ", "
                      + ("runner-level inputs dropped" if penalty is None
                         else f"runner-level inputs shrunk (ridge penalty {penalty:g})"))
            where = (f"{m['n_variables']} variables of {' + '.join(m['cohorts'])}: "
                     if len(self.cohorts_) > 1 else "")
            lines.append(f"  {where}chosen by {m['cv']} CV on this cohort "
                         f"({m['n_runners']} runners): {choice}")
        if self.band_ is not None:
            lines.append(f"  prediction band: {100 * self.band_.level:g} % per sample, from "
                         f"{self.band_.n_residuals} held-out strides of {self.band_.n_runners} "
                         "runners")
        else:
            lines.append("  prediction band: none (too few runners to cross-validate)")
        return lines
