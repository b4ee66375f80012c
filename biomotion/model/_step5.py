"""Step 5 as a strategy: how the five inputs become a cycle, once the PCA is fitted.

:class:`BioMotionGenerator` fits the PCA of W and its parallel analysis (step
4), the stride duration and the contact timing, and keeps the
range-of-motion policy, the bands and persistence; everything that differs
between the paper's step 5 and the mixed model lives in one :class:`Step5`
subclass each (:data:`biomotion.REGRESSIONS`, by the generator's
``regression`` parameter).  A fitted step 5 is the affine (and square) map

``cycle = c + x @ A + (x ** 2) @ Q``

of the design row ``x`` (:data:`biomotion.INPUT_COLUMNS`), with what it
chose, its summary lines, its band and its part of the model file.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import pandas as pd

from ..core._skeleton import N_VARIABLES

__all__ = ["Step5"]


class Step5:
    """The interface of a step-5 strategy (a subclass per regression).

    Class attributes
    ----------------
    name : str
        The generator's ``regression`` value that selects it.
    label : str
        A readable name (validation tables).
    per_pc : bool
        Whether it regresses the scores of the retained PCs (the paper) or
        predicts from every component (then the PCA's cut is only shown).
    pools : bool
        Whether it can fit several cohorts pooled (:func:`biomotion.pool_cohorts`).
    within_runners : bool
        Whether the stride duration is fitted with speed effects within
        runners (the mixed model's) instead of OLS.
    params : tuple of str
        The generator parameters it reads.

    Fitted attributes (after :meth:`fit` or :meth:`from_file`)
    ----------------------------------------------------------
    affine_ : tuple (c (P,), A (5, P), Q (5, P))
        The map, P = N * 72 (sample-major); ``None`` after loading (the
        generator keeps the map it stored).
    observed_ : ndarray of bool, shape (72,)
        Variables measured (by any pooled cohort).
    cohorts_ : tuple of str
        ``("",)`` for one cohort.
    cohort_offsets_ : ndarray, shape (n_cohorts, 72)
        Each cohort's level minus the reference cohort's.
    bands_ : dict of str to PredictionBand
        Prediction bands by cohort (empty when the strategy has none).
    model_ : object or None
        The fitted regression itself (``ScoreRegression``, ``MixedCycleModel``;
        None when loaded from a file that does not store it).
    """

    name: ClassVar[str] = ""
    label: ClassVar[str] = ""
    per_pc: ClassVar[bool] = True
    pools: ClassVar[bool] = False
    within_runners: ClassVar[bool] = False
    params: ClassVar[tuple[str, ...]] = ()
    #: Arrays of its part of the model file (name -> shape spec, see ``_model_schema``).
    arrays: ClassVar[dict[str, tuple]] = {}

    def __init__(self, **params):
        unknown = set(params) - set(self.params)
        if unknown:
            raise TypeError(f"{type(self).__name__} takes {self.params}; got {sorted(unknown)}")
        self.__dict__.update(params)

    @classmethod
    def for_generator(cls, gen) -> "Step5":
        """An unfitted strategy with the generator's parameters."""
        return cls(**{name: getattr(gen, name) for name in cls.params})

    def fit(self, data, design: np.ndarray, factors, pca) -> "Step5":
        """Fit on the observations (or pooled cohorts) given the fitted PCA; returns self.

        Parameters
        ----------
        data : Observations or PooledCohorts
        design : ndarray, shape (n, 5)
            The checked training inputs (dropped factors 0).
        factors : list of str
            The factors kept.
        pca : MotionPCA
            Step 4, truncated to the retained components.
        """
        raise NotImplementedError

    def _single_cohort(self, observed: np.ndarray) -> None:
        self.observed_ = np.asarray(observed, bool).copy()
        self.cohorts_ = ("",)
        self.cohort_offsets_ = np.zeros((1, N_VARIABLES))
        self.bands_ = {}

    def held_out_deviations(self, data, design: np.ndarray, factors, pca):
        """Each training stride's deviation from the prediction of this step 5 refitted
        without its runner (leave-one-runner-out, the choices made on all runners kept), in
        the scores of ``pca`` (the retained PCs or more, the generator's style PCs):
        ``(D (n', s), runner of each row (n',))``, or None when the strategy cannot (then
        the style model uses in-sample deviations).

        Same arguments as :meth:`fit`; pooled cohorts give the reference cohort's rows.
        """
        return None

    def scores(self, gen, X: np.ndarray) -> np.ndarray:
        """PC scores alpha_hat (m, k) of checked designs ``X`` (m, 5)."""
        return gen.pca_.transform(gen.synthesize(X))

    def summary_lines(self, gen) -> list[str]:
        """Lines of :meth:`BioMotionGenerator.summary` about step 5."""
        raise NotImplementedError

    #: How the stride duration was fitted, for the summary.
    duration_text: ClassVar[str] = "OLS of log(stride_duration_s) on the factors"

    def gender_table(self, mixed: bool = False) -> pd.DataFrame:
        """The gender effect per retained PC (empty when the strategy has no gender model)."""
        return pd.DataFrame()

    def to_file(self, gen) -> tuple[dict, dict]:
        """(arrays, metadata) of its part of the model file (``gen``: the fitted generator)."""
        raise NotImplementedError

    @classmethod
    def from_file(cls, params: dict, arrays: dict, meta: dict, observed: np.ndarray) -> "Step5":
        """The fitted strategy back from a model file's arrays and metadata."""
        raise NotImplementedError

    @staticmethod
    def check_file(arrays: dict, meta: dict, source: str) -> None:
        """Raise DataError when its arrays disagree with the metadata."""

    @staticmethod
    def check_meta(c, block, version: int) -> None:
        """Check its block of the file's metadata (``meta["mixed"]``, null when it has none)
        with the schema's checker ``c``; ``version``: the file's format version."""
        if block is not None:
            c.fail("mixed", block, "null for this regression")
