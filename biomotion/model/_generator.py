"""The fitted bio-motion generator: (age, sex, height, weight, speed) -> running cycle.

Fitting chains step 4 (PCA of W, components chosen by parallel analysis) and
step 5, a strategy of :data:`biomotion.REGRESSIONS` (the paper's PLS per PC
score with the gender model, or the mixed model).  Every step is linear (the
mixed model's speed effect may be quadratic), so the fitted generator
collapses to one map of the design row ``x`` (:data:`biomotion.INPUT_COLUMNS`),
``cycle = c + x @ A + (x ** 2) @ Q``; for the paper's step 5 ``A = [B | b]^T V_c``
and ``c = w0 + (Y0 + a - B X0) V_c`` (eq. 6 then eq. 2).  It is computed once
at fit and used for every prediction.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from sklearn.base import BaseEstimator

from ..core._motion import Observations
from ..core._skeleton import N_VARIABLES
from ._contact import fit_contact
from ._cycle import Cycle
from ._duration import fit_log_duration
from ._inputs import (FACTORS, box_grid, check_design, check_one,
                      design_from_meta, in_box, input_ranges)
from ._parallel import PA_NULLS, ParallelAnalysisResult, _varying_columns, compare_with_random
from ._pca import MotionPCA, _check_fitted
from ._presets import preset_params
from ._regression import GENDER_TESTS
from ._regressions import DEFAULT_REGRESSION, REGRESSIONS
from ._rom import RomLimiter, limit_pose, limit_range_of_motion
from ._sampling import fit_style, sample_individuals, style_offset, styled
from ._style import MAX_STYLE_COMPONENTS, Style

__all__ = ["BioMotionGenerator"]


def _check_params(gen) -> None:
    """The parameters' values, checked before a fit (scikit-learn checks them in fit too)."""
    checks = (("pls_cv", ("loo", "subject"), "'loo' (the paper) or 'subject'"),
              ("pa_null", PA_NULLS, f"one of {PA_NULLS}"),
              ("pa_method", ("covariance", "correlation"), "'covariance' or 'correlation'"),
              ("gender_test", GENDER_TESTS, f"one of {GENDER_TESTS}"),
              ("regression", tuple(REGRESSIONS),
               "'mixed' (beyond the paper) or 'pls' (the paper)"))
    for name, allowed, expected in checks:
        if getattr(gen, name) not in allowed:
            raise ValueError(f"{name}={getattr(gen, name)!r}; expected {expected}")
    if gen.pa_method == "correlation" and gen.pa_null == "variances":
        raise ValueError("pa_null='variances' with pa_method='correlation': a correlation "
                         "PCA does not see the column variances; use pa_null='identity'")
    sc = gen.style_components
    if sc not in ("all", "retained") and (isinstance(sc, bool) or not isinstance(sc, int)
                                          or not 1 <= sc <= MAX_STYLE_COMPONENTS):
        raise ValueError(f"style_components={sc!r}; expected 'all', 'retained' or a number "
                         f"of PCs 1-{MAX_STYLE_COMPONENTS}")
    if not (isinstance(gen.band_level, (int, float)) and 0 < gen.band_level < 1):
        raise ValueError(f"band_level={gen.band_level!r}; expected a coverage in (0, 1), "
                         "e.g. 0.9")


def _step4(gen, obs, gram, pa_reference, notices: list) -> tuple:
    """Step 4 onto the generator (``pca_``, ``parallel_``, ``explained_variance_ratio_``);
    returns the full decomposition and the retained count."""
    pca = MotionPCA(scale=gen.pa_method == "correlation")
    full = pca._decompose(obs.W, gram=gram)
    k, gen.parallel_ = _retained(gen.n_components, full, obs.W, gen.get_params(), pa_reference)
    if k == 0:
        notices.append("parallel analysis retained no component: the model is the mean "
                       "cycle w0")
        warnings.warn(notices[-1], UserWarning, stacklevel=4)
    gen.explained_variance_ratio_ = full.explained_variance_ratio()  # every component
    gen.pca_ = MotionPCA(n_components=k, scale=pca.scale)._finish(full, k)
    return full, k


def _retained(n_components, decomposition, W, params: dict, pa_reference):
    """(k, ParallelAnalysisResult or None): step 4's count, fixed or by parallel analysis."""
    n = len(W)
    if not isinstance(n_components, str):
        k = int(n_components)
        if not 1 <= k <= decomposition.rank:
            raise ValueError(f"n_components={n_components!r}; expected 1 to "
                             f"{decomposition.rank} for {n} observations")
        return k, None
    if n_components != "parallel":
        raise ValueError(f"n_components={n_components!r}; expected 'parallel' or a positive "
                         "integer")
    flat = W.reshape(n, -1)
    varying = _varying_columns(flat)
    p = int(varying.sum())
    # The PCA already has the observed curve: no second decomposition.  For a correlation
    # PCA the correlation eigenvalues are the variances of its (standardised) scores.
    ratios = decomposition.explained_variance_ratio()
    correlation = params["pa_method"] == "correlation"
    curve = ratios * decomposition.total if correlation else ratios
    observed = np.zeros(min(n - 1, p))
    r = min(len(observed), decomposition.rank)
    observed[:r] = curve[:r]
    result = compare_with_random(
        observed, n, p, n_iter=params["pa_iterations"], quantile=params["pa_quantile"],
        random_state=params["random_state"], method=params["pa_method"],
        reference=pa_reference, null=params["pa_null"],
        data=None if params["pa_null"] == "identity" else flat[:, varying])
    return min(result.n_retained, decomposition.rank), result


class BioMotionGenerator(BaseEstimator):
    """The bio-motion generator: steps 4 and 5, synthesis by eq. 6.

    The constructor's defaults are the ``mixed`` preset (:data:`biomotion.DEFAULT_PRESET`),
    as in the command line, the app and :func:`biomotion.validate`;
    ``from_preset("paper")`` is the paper's method exactly.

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
        The paper's raw-unit PCA, or a correlation PCA with a parallel analysis
        of that same PCA (:func:`parallel_analysis`).
    pa_null : {"identity", "variances", "permutation"}
        The parallel analysis's random data: i.i.d. N(0, 1) (the paper's; exact
        fast path), normal with the observed column variances, or permuted
        columns (the last two cost seconds per fit; docs/model.md).
    pls_cv : {"loo", "subject"}
        Each PC's PLS components by its leave-one-observation-out R^2 (the
        paper) or leave-one-subject-out R^2 (docs/model.md).
    select_inputs : bool
        Beyond the paper: choose per PC which inputs enter its PLS model.
    gender_test : {"runner", "trial", "mixed"}
        The test that decides the gender terms (eq. 5): on the PLS residuals
        averaged per runner, the paper's trial-level ANOVA (Table 2), or a
        MixedLM with a runner random intercept (:meth:`gender_table`).
    pls_scale : bool
        Standardise the inputs inside PLS (the paper's preset) or only centre them.
    regression : {"mixed", "pls"}
        Step 5, a strategy of :data:`biomotion.REGRESSIONS`: the mixed model
        (:class:`MixedCycleModel`; beyond the paper, from every component, with
        bands) or the paper's PLS per PC with the gender model.  Step 4 (``pca_``,
        ``parallel_``) is fitted either way.
    band_level : float
        Coverage of the mixed model's prediction bands (``band_``, ``Cycle.band``).
    style_components : "all", "retained" or int
        The PCs of the style model of sampled individuals (:meth:`sample`): every
        component (at most ``MAX_STYLE_COMPONENTS``, the default), the retained
        ones, or that many (docs/model.md).

    Presets: :meth:`from_preset` (``"paper"`` is the paper's method exactly,
    ``"mixed"`` the constructor's defaults; see :data:`biomotion.PRESETS`).

    Attributes
    ----------
    pca_ : MotionPCA
        Truncated to the retained components (``w0 = pca_.mean_``, ``V = pca_.components_``).
    step5_ : Step5
        The fitted step-5 strategy (its map, choices, bands, summary lines).
    regression_ : ScoreRegression or MixedCycleModel or None
        ``B``, ``a``, ``b`` per retained PC (``pls``), or the mixed model
        (None when loaded from a file: refit to inspect it).
    band_, bands_ : PredictionBand or None, dict of str to PredictionBand
        The prediction band in the reference cohort's frame, and by cohort
        (None and {} for ``pls``).
    mixed_choice_ : list of dict
        ``regression="mixed"`` only: what its cross-validation chose, per block
        of variables measured by the same cohorts (see :class:`MixedStep5`).
    cohorts_, cohort_offsets_ : tuple of str, ndarray (n_cohorts, 72)
        Cohorts fitted (one ``""`` unless pooled with :func:`pool_cohorts`)
        and their levels relative to the first.
    parallel_ : ParallelAnalysisResult or None
    explained_variance_ratio_ : ndarray, shape (n_obs - 1,)
        Of all PCs (the observed curve of Fig. 2).
    factors_, notices_ : list of str
        Factors kept (of :data:`FACTORS`); dropped or imputed factors.
    input_ranges_ : dict of str to (min, max)
        Training range of age, height_m, weight_kg, bmi, speed_m_s.
    affine_intercept_, affine_coef_, quadratic_coef_ : ndarray, (P,), (5, P), (5, P)
        c, A and Q of ``cycle = c + x @ A + (x ** 2) @ Q`` (P = N * 72; rows of
        A and Q by :data:`biomotion.INPUT_COLUMNS`, zero when dropped; Q is zero
        unless the mixed model's speed effect is quadratic).
    duration_intercept_, duration_coef_, duration_r2_ : float, ndarray (5,), float
        ``log(stride_duration_s) = duration_intercept_ + x @ duration_coef_``
        (``model._duration``) and its in-sample R^2.
    style_, style_loadings_ : StyleModel, ndarray (s, N * 72)
        How runners deviate from the conditional mean (what :meth:`sample`
        draws from; docs/model.md), and its PCs in data units.
    observed_ : ndarray of bool, shape (72,)
    n_samples_ : int
    """

    def __init__(self, n_components="parallel", pa_iterations: int = 1000,
                 pa_quantile: float = 0.95, max_pls_components: int | None = None,
                 r2_threshold: float = 0.01, alpha: float = 0.05, random_state: int = 0,
                 pa_method: str = "covariance", pls_cv: str = "loo",
                 select_inputs: bool = False, pa_null: str = "identity",
                 gender_test: str = "runner", pls_scale: bool = True,
                 regression: str = DEFAULT_REGRESSION, band_level: float = 0.9,
                 style_components="all"):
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
        self.style_components = style_components

    @classmethod
    def from_preset(cls, name: str, **overrides) -> "BioMotionGenerator":
        """An unfitted generator with the parameters of preset ``name`` (a key of
        :data:`biomotion.PRESETS`), and ``overrides`` on top."""
        return cls(**{**preset_params(name), **overrides})

    # ------------------------------------------------------------------ fit
    def fit(self, obs, pa_reference: ParallelAnalysisResult | None = None
            ) -> "BioMotionGenerator":
        """Fit on a cohort's observations.

        Parameters
        ----------
        obs : Observations or PooledCohorts
            W (n, N, 72) and meta (age, sex, height_m, weight_kg, speed_m_s,
            stride_duration_s).  Several cohorts pooled by
            :func:`biomotion.pool_cohorts` need a step 5 that pools
            (``regression="mixed"``); the PCA (``pca_``) is then the first
            (reference) cohort's and the cycles are in its frame
            (``cycle(..., cohort=...)`` for another's).
        pa_reference : ParallelAnalysisResult, optional
            Reuse its random curves (see :func:`parallel_analysis`), e.g. across
            leave-one-out refits.

        Returns
        -------
        self
        """
        return self._fit(obs, pa_reference)

    def _fit(self, obs, pa_reference=None, gram: np.ndarray | None = None,
             style: bool = True):
        """:meth:`fit`; ``gram``: the centred W's Gram matrix (validation folds cut it out of
        the cohort's instead of recomputing it); ``style=False``: no style model (a
        validation fold that samples no individual skips its refits)."""
        from ._pooling import PooledCohorts

        _check_params(self)
        step5 = REGRESSIONS[self.regression].for_generator(self)
        data = obs
        if isinstance(obs, PooledCohorts):
            if not step5.pools:
                raise ValueError("pooled cohorts need regression='mixed' (the 'mixed' preset): "
                                 "the paper's PLS has no way to honour each cohort's variables")
            obs, gram = obs.reference(), None
        if not isinstance(obs, Observations):
            raise TypeError(f"obs is a {type(obs).__name__}; expected biomotion.Observations")
        design, notices, kept = design_from_meta(data.meta)
        for msg in notices:
            warnings.warn(msg, UserWarning, stacklevel=3)
        full, k = _step4(self, obs, gram, pa_reference, notices)
        self.factors_, self.notices_ = kept, notices
        self.n_samples_ = obs.n_samples
        self._adopt(step5.fit(data, design, kept, self.pca_))
        self.observed_ = step5.observed_.copy()
        fit_style(self, step5, data, obs, design, full, k, fitted=style)
        self.duration_intercept_, self.duration_coef_, self.duration_r2_, note = \
            fit_log_duration(data.meta, design, kept, step5.within_runners)
        if note:
            warnings.warn(note, stacklevel=3)
            self.notices_.append(note)
        self.input_ranges_ = input_ranges(design, kept)
        self.contact_, note = fit_contact(data.meta, design, kept)
        if note:
            self.notices_.append(note)
        c, A, Q = step5.affine_
        self._set_affine(A, c, Q)
        return self

    def _set_affine(self, coef: np.ndarray, intercept: np.ndarray,
                    quadratic: np.ndarray | None = None) -> None:
        """The map, and what follows from it alone (at fit and when a model file is read)."""
        self.affine_coef_ = coef
        self.affine_intercept_ = intercept
        self.quadratic_coef_ = np.zeros_like(coef) if quadratic is None else quadratic
        # inputs with a square term (the mixed model's speed, at degree 2)
        self._squared = np.flatnonzero(np.abs(self.quadratic_coef_).max(axis=1) > 0)
        # [design, design[squared]**2, 1] @ [A; Q; c] writes each output value
        # once (the batch is memory-bound: 10,000 cycles are 288 MB).
        self._affine_aug = np.vstack([coef, self.quadratic_coef_[self._squared], intercept])
        self._kept_mask = np.array([f in self.factors_ for f in FACTORS], dtype=float)
        self._rom = RomLimiter(self.n_samples_)
        # Whether every input inside the training box gives a pose inside the table (each
        # value is affine in the inputs, or gridded where squared): cycle()'s fast path.
        grid = box_grid(self.input_ranges_, self._squared) * self._kept_mask
        flat = self.synthesize(grid).reshape(len(grid), -1)
        self._box_safe = all(self._rom.inside(f) for f in flat)

    # ------------------------------------------------------------ predict
    def design(self, inputs) -> np.ndarray:
        """Checked inputs (a DataFrame or dict of age, sex, height_m, speed_m_s and
        weight_kg or bmi) as the design (m, 5) of :data:`biomotion.INPUT_COLUMNS`;
        ValueError for impossible values (see ``model._inputs.check_design``)."""
        _check_fitted(self, "affine_coef_")
        return check_design(inputs, self.factors_, self.input_ranges_)

    def synthesize(self, design: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Cycles (m, N, 72) of a checked design (m, 5) (rows of :data:`INPUT_COLUMNS`) by
        ``c + d @ A + d**2 @ Q``: no input checks, no range-of-motion policy.  ``out``: an
        (m, N * 72) buffer to write into (a large batch is memory-bound: reusing a buffer
        saves the page faults of a fresh allocation)."""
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

    def predict(self, inputs, cohort: str | None = None,
                range_of_motion: bool = True, styles=None) -> np.ndarray:
        """Cycles for the inputs (see :meth:`design`), shape (m, N, 72).

        ``cohort``: a pooled cohort's frame (levels; default the first's).
        ``range_of_motion``: the policy of :meth:`cycle` (the default: a cycle that
        would leave :data:`biomotion.ROM_LIMITS` is shrunk towards the mean cycle,
        silently here) or the model's raw output (False).  ``styles``: one
        :class:`Style` per row, sampled individuals instead of the conditional mean.
        """
        X = self.design(inputs)
        if styles is None:
            cycles = self._limited(X, range_of_motion)
        else:
            cycles = styled(self, X, styles, range_of_motion)[0]
        return cycles + self._offset(cohort) if cohort is not None else cycles

    def sample(self, inputs, n: int | None = None, seed: int = 0,
               cohort: str | None = None) -> list[Cycle]:
        """Sampled individuals for the inputs: runners as varied as the cohort's.

        Individual ``i`` has the style ``Style(seed, i)`` (a runner-level and a
        stride-to-stride deviation drawn from :attr:`style_`) added to the
        conditional mean of its inputs, then the range-of-motion policy (each
        cycle's ``rom_scale`` says what it did).  The same seed gives the same
        individuals; ``cycle(..., style=c.style)`` is the same person at other
        inputs.  A plausible new runner, not a prediction of a particular person
        (docs/model.md).

        Parameters
        ----------
        inputs : dict or DataFrame
            One runner (a dict of scalars, as :meth:`cycle`'s keywords), or one
            row per individual (see :meth:`design`).
        n : int, optional
            Individuals (1 to ``LIMITS["individuals"]``); default one per row; with
            one runner's inputs, ``n`` individuals share them.
        seed : int
            0 to ``LIMITS["seed"]`` high.
        cohort : str, optional
            A pooled cohort's frame (see :meth:`predict`).

        Returns
        -------
        list of Cycle
            ``cycle.style`` says who each one is; ``cycle.mean_values`` is the
            average runner with the same inputs.
        """
        _check_fitted(self, "affine_coef_")
        return sample_individuals(self, inputs, n, seed, cohort)

    def _limited(self, X: np.ndarray, range_of_motion: bool) -> np.ndarray:
        """Cycles of checked designs, with the range-of-motion policy when asked."""
        cycles = self.synthesize(X)
        if not range_of_motion or (self._box_safe and in_box(X, self.input_ranges_).all()):
            return cycles
        return self.limit_range_of_motion(cycles)[0]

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
        self._offset(cohort)  # checks the name
        return self.bands_.get(self.cohorts_[0] if cohort is None else cohort)

    def predict_scores(self, inputs) -> np.ndarray:
        """PC scores alpha_hat, shape (m, c): eq. (6) for ``pls``; the projection of the
        predicted cycles on the retained PCs for ``mixed``."""
        return self.step5_.scores(self, self.design(inputs))

    def predict_duration(self, inputs) -> np.ndarray:
        """Stride durations (s), shape (m,)."""
        return np.exp(self.duration_intercept_ + self.design(inputs) @ self.duration_coef_)

    def predict_with_duration(self, inputs, range_of_motion: bool = True):
        """Cycles (m, N, 72) as :meth:`predict`, and stride durations (s, (m,))."""
        X = self.design(inputs)
        return self._limited(X, range_of_motion), np.exp(self.duration_intercept_
                                                         + X @ self.duration_coef_)

    def cycle(self, age, sex, height_m, speed_m_s, weight_kg=None, bmi=None,
              cohort: str | None = None, style: Style | None = None) -> Cycle:
        """One synthesised cycle, with its predicted stride duration and (``mixed``) its band.

        The range-of-motion policy applies (docs/model.md): a pose that would
        leave :data:`biomotion.ROM_LIMITS` is shrunk towards the mean cycle,
        with a :class:`~biomotion.RangeOfMotionWarning` naming the joint.
        ``cohort``: a pooled cohort's frame (see :meth:`predict`).  ``style``: a
        sampled individual (:class:`Style`, e.g. ``sample(...)[0].style``) instead
        of the average runner: the same style at other inputs is the same person.
        """
        _check_fitted(self, "affine_coef_")
        x, inputs = check_one(self.factors_, self.input_ranges_, self.notices_, age, sex,
                              height_m, speed_m_s, weight_kg, bmi)
        flat = self.synthesize(x).reshape(-1)  # a fresh row: limit_pose writes into it
        mean = None if style is None else flat.copy()
        if style is not None:
            flat += style_offset(self, style)
        fast = style is None and self._box_safe and in_box(x, self.input_ranges_)[0]
        scale, limited_by = ((1.0, "") if fast
                             else limit_pose(self._rom, flat, self.pca_.mean_.ravel()))
        values = flat.reshape(self.n_samples_, N_VARIABLES)
        if mean is not None:
            self._rom.limit(mean, self.pca_.mean_.ravel())
            mean = mean.reshape(self.n_samples_, N_VARIABLES) + self._offset(cohort)
        if cohort is not None:  # a pooled cohort's levels, after the range-of-motion policy
            values = values + self._offset(cohort)
        band = self.band(cohort)
        return Cycle(values=values,
                     stride_duration_s=math.exp(self.duration_intercept_
                                                + float(x @ self.duration_coef_)),
                     inputs=inputs, observed=self.observed_.copy(),
                     band=None if band is None else band.half_width.copy(),
                     band_level=None if band is None else band.level,
                     curve_band=None if band is None or band.curve_multiplier is None
                     else band.curve_half_width,
                     contact=self.contact_.predict(x), rom_scale=scale,
                     rom_limited_by=limited_by, style=style, mean_values=mean)

    def limit_range_of_motion(self, cycles: np.ndarray):
        """The policy of :meth:`cycle` on raw cycles (``predict(..., range_of_motion=False)``):
        ``(limited cycles, scale per cycle)`` (:func:`biomotion.limit_range_of_motion`)."""
        return limit_range_of_motion(cycles, self.pca_.mean_)

    def _adopt(self, step5) -> None:
        """The fitted step 5 and what the generator shows of it (at fit and load)."""
        self.step5_ = step5
        self.regression_ = step5.model_  # None when loaded from a file: refit to inspect it
        self.cohorts_, self.cohort_offsets_ = step5.cohorts_, step5.cohort_offsets_
        self.bands_ = step5.bands_
        self.band_ = step5.bands_.get(step5.cohorts_[0])
        if hasattr(step5, "choice_"):
            self.mixed_choice_ = step5.choice_

    @property
    def n_components_(self) -> int:
        _check_fitted(self, "pca_")
        return self.pca_.n_components_

    # ------------------------------------------------------------ report
    def gender_table(self, mixed: bool = False):
        """The gender effect per retained PC at trial and runner level (step 5's table).

        The paper's Table 2 (``regression_.anova_table()``) tests gender over the n
        trials; here it stands beside the test on the residuals averaged per runner
        (:func:`biomotion.gender_tests`) and, with ``mixed=True``, statsmodels' MixedLM
        with a runner random intercept.  One row per PC: ``PC``, the columns of
        :func:`gender_tests` and ``in_model`` (the PC has gender terms ``a, b``); empty
        without a gender factor or a gender model.
        """
        _check_fitted(self, "affine_coef_")
        return self.step5_.gender_table(mixed)

    def summary(self) -> str:
        """Retained PCs, explained variance, step 5's choices, stride duration, notices."""
        _check_fitted(self, "affine_coef_")
        lines = ["BioMotionGenerator", *_step4_lines(self), *self.step5_.summary_lines(self),
                 *self.style_.summary_lines(self.n_components_),
                 f"  stride duration: {self.step5_.duration_text}, R^2 = "
                 f"{self.duration_r2_:.3f} (in sample; validate() scores it on held-out trials)"]
        return "\n".join(lines + [f"  notice: {m}" for m in self.notices_])


def _step4_lines(gen) -> list[str]:
    """The summary's lines about the cohort and step 4."""
    pa = gen.parallel_
    how = ("fixed" if pa is None else f"parallel analysis, {pa.n_iter} iterations, quantile "
           f"{pa.quantile:g}, {pa.method}, null: {pa.null}")
    return [f"  observations: {gen.pca_.n_observations_}, samples per stride: "
            f"{gen.n_samples_}, observed variables: {int(gen.observed_.sum())}/72",
            f"  factors: {', '.join(gen.factors_) or 'none'}",
            f"  retained PCs: {gen.n_components_} ({how}), explaining "
            f"{100 * gen.pca_.explained_variance_ratio_.sum():.2f} % of the variance"
            + (" of the standardised W" if gen.pa_method == "correlation" else "")]
