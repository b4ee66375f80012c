"""Beyond the paper, step 5 by the mixed model of the cycles (``regression="mixed"``).

:class:`MixedCycleModel` regresses the flattened cycles (every PC kept) on the
inputs: speed effects within runners, runner-level inputs shrunk, the penalty,
the speed effect's degree and bilateral symmetry chosen by
leave-one-runner-out CV, a prediction band from the same CV's residuals; it
fits pooled cohorts too.  Its map is ``c + x @ A + (x ** 2) @ Q`` (Q: the
speed effect's square term).
"""

from __future__ import annotations

import re

import numpy as np

from ..core._errors import DataError
from ..core._limits import MAX_COHORTS, MAX_OBSERVATIONS
from ..core._skeleton import N_VARIABLES
from ._bands import PredictionBand
from ._inputs import FACTORS
from ._step5 import Step5

__all__ = ["MixedStep5"]

#: The widest band half-width a model file may hold (deg, or m for the root): a 90 % band
#: wider than a whole turn is a damaged file, and 1e300 would reach the CSV's band edges.
MAX_BAND_HALF_WIDTH = 360.0
_CHOICE_KEYS = ("cohorts", "n_variables", "degree", "symmetric", "penalty", "n_runners", "cv")
_BAND_KEYS = ("cohort", "level", "multiplier", "n_residuals", "n_runners")


class MixedStep5(Step5):
    """The mixed model (the ``mixed`` preset): every PC, speed within runners, a band.

    Fitted attributes beyond :class:`Step5`'s: ``choice_`` (list of dict),
    what its cross-validation chose per block of variables measured by the
    same cohorts: cohorts, n_variables, degree, symmetric, penalty (None: the
    runner inputs dropped), n_runners, cv.
    """

    name = "mixed"
    label = "mixed model"
    per_pc = False
    pools = True
    within_runners = True
    params = ("band_level",)
    arrays = {"cohort_offsets": ("C", N_VARIABLES), "band_half_width": ("W", "N", N_VARIABLES)}
    duration_text = ("the mixed model of log(stride_duration_s) (speed within runners, runner "
                     "inputs shrunk)")

    def fit(self, data, design, factors, pca) -> "MixedStep5":
        from ._mixed_cycles import MixedCycleModel

        inputs = design * np.array([f in factors for f in FACTORS], dtype=float)
        model = self.model_ = MixedCycleModel(band_level=self.band_level).fit(data, inputs=inputs)
        self.cohorts_ = model.cohorts_
        self.bands_ = dict(model.bands_)
        self.cohort_offsets_ = model.offsets_.copy()
        self.observed_ = model.observed_.any(axis=0)
        self.choice_ = []
        for variables, reg in model.blocks_:
            cohorts = [name for c, name in enumerate(self.cohorts_)
                       if model.observed_[c][variables].all()]
            self.choice_.append({
                "cohorts": cohorts, "n_variables": int(variables.sum()),
                "degree": int(reg.degree_), "symmetric": reg.transform_ == "symmetric",
                "penalty": float(reg.penalty_) if np.isfinite(reg.penalty_) else None,
                "n_runners": int(reg.n_groups_),
                "cv": ("leave-one-runner-out" if reg.n_groups_ <= reg.max_folds
                       else f"{reg.max_folds}-fold grouped")})
        self.affine_ = model.affine()
        return self

    def held_out_deviations(self, data, design, factors, pca):
        """The mixed model's own leave-one-runner-out residuals (the cross-validation that
        chose its penalty, degree and symmetry: refits at the chosen values), projected on
        the retained PCs; the reference cohort's rows when pooled."""
        from ._pooling import PooledCohorts

        residuals = getattr(self.model_, "cv_residuals_", None)
        if residuals is None:
            return None
        rows = (data.cohort == 0) if isinstance(data, PooledCohorts) else \
            np.ones(len(data.meta), bool)
        R = residuals[rows]
        measured = self.model_.observed_[0]
        if not np.isfinite(R[..., measured]).all():
            return None  # too few runners for the cross-validation
        flat = np.nan_to_num(R).reshape(int(rows.sum()), -1)
        D = (flat / pca._scale_flat()) @ pca.components_.T
        return D, data.meta["subject"].astype(str).to_numpy()[rows]

    def summary_lines(self, gen) -> list[str]:
        lines = [
            "  step 5: mixed model (regression='mixed', the 'mixed' preset; the paper's method "
            "is the 'paper' preset): speed effects within runners, runner-level inputs "
            "shrunk, every PC",
        ]
        if len(self.cohorts_) > 1:
            lines.append(f"  pooled cohorts: {', '.join(self.cohorts_)} (frame and PCA: "
                         f"{self.cohorts_[0]}); each variable fitted on the cohorts that "
                         "measured it")
        for m in self.choice_:
            penalty = m["penalty"]
            choice = (f"speed effect of degree {m['degree']}, "
                      + ("bilateral symmetry" if m["symmetric"] else "no symmetry") + ", "
                      + ("runner-level inputs dropped" if penalty is None
                         else f"runner-level inputs shrunk (ridge penalty {penalty:g})"))
            where = (f"{m['n_variables']} variables of {' + '.join(m['cohorts'])}: "
                     if len(self.cohorts_) > 1 else "")
            lines.append(f"  {where}chosen by {m['cv']} CV on this cohort "
                         f"({m['n_runners']} runners): {choice}")
        band = self.bands_.get(self.cohorts_[0])
        if band is not None:
            lines.append(f"  prediction band: {100 * band.level:g} % per sample, from "
                         f"{band.n_residuals} held-out strides of {band.n_runners} runners")
        else:
            lines.append("  prediction band: none (too few runners to cross-validate)")
        return lines

    # ------------------------------------------------------------ model file
    def to_file(self, gen) -> tuple[dict, dict]:
        bands = list(self.bands_.items())
        widths = (np.stack([b.half_width for _, b in bands]) if bands else
                  np.zeros((0, gen.n_samples_, N_VARIABLES)))
        meta = {"anova_terms": [], "gender_table_columns": [],
                "mixed": {"cohorts": list(self.cohorts_), "choice": self.choice_,
                          "bands": [{"cohort": name, "level": b.level,
                                     "multiplier": b.multiplier, "n_residuals": b.n_residuals,
                                     "n_runners": b.n_runners,
                                     "curve_multiplier": b.curve_multiplier}
                                    for name, b in bands]}}
        return {"cohort_offsets": self.cohort_offsets_, "band_half_width": widths}, meta

    @classmethod
    def from_file(cls, params, arrays, meta, observed) -> "MixedStep5":
        out = cls(**{k: params[k] for k in cls.params})
        mixed = meta["mixed"]
        out.model_ = None  # the fitted MixedCycleModel is not stored: refit to inspect it
        out.affine_ = None
        out.observed_ = np.asarray(observed, bool).copy()
        out.cohorts_ = tuple(mixed["cohorts"])
        out.cohort_offsets_ = arrays["cohort_offsets"]
        out.choice_ = [dict(block) for block in mixed["choice"]]
        out.bands_ = {}
        for info, width in zip(mixed["bands"], arrays["band_half_width"]):
            q = float(info["multiplier"])
            out.bands_[info["cohort"]] = PredictionBand(
                level=float(info["level"]), half_width=width,
                scale=width / q if q > 0 else np.zeros_like(width), multiplier=q,
                n_residuals=int(info["n_residuals"]), n_runners=int(info["n_runners"]),
                curve_multiplier=info.get("curve_multiplier"))  # format 3: none
        return out

    @staticmethod
    def check_file(arrays, meta, source) -> None:
        mixed = meta["mixed"]
        if arrays["cohort_offsets"].shape[0] != len(mixed["cohorts"]) or \
                arrays["band_half_width"].shape[0] != len(mixed["bands"]):
            raise DataError(f"cohort_offsets has {arrays['cohort_offsets'].shape[0]} rows and "
                            f"band_half_width {arrays['band_half_width'].shape[0]} for "
                            f"{len(mixed['cohorts'])} cohorts and {len(mixed['bands'])} "
                            "bands; expected one per entry", source)
        width = arrays["band_half_width"]
        if width.size and (width.min() < 0 or width.max() > MAX_BAND_HALF_WIDTH):
            bad = width.min() if width.min() < 0 else width.max()
            raise DataError(f"entry 'band_half_width' holds {bad:g}; expected widths from 0 to "
                            f"{MAX_BAND_HALF_WIDTH:g} (deg or m): the file is damaged, refit "
                            "and save it again", source)

    @staticmethod
    def check_meta(c, block, version: int) -> None:
        """The ``mixed`` block: the cohorts, the CV's choices and the bands (format 4: with
        the whole-curve multiplier)."""
        m = c.dict("mixed", block, ("cohorts", "choice", "bands"))
        names = c.strings("mixed.cohorts", m["cohorts"], MAX_COHORTS, 64)
        if not names or len(set(names)) != len(names):
            c.fail("mixed.cohorts", names, "distinct cohort names, at least one")
        if not isinstance(m["choice"], list) or not 1 <= len(m["choice"]) <= 2**MAX_COHORTS:
            c.fail("mixed.choice", m["choice"], "a list of the blocks' choices")
        for i, choice in enumerate(m["choice"]):
            _check_choice(c, f"mixed.choice[{i}]", choice, names)
        if not isinstance(m["bands"], list) or len(m["bands"]) > len(names):
            c.fail("mixed.bands", m["bands"], "a list of at most one band per cohort")
        for i, band in enumerate(m["bands"]):
            where = f"mixed.bands[{i}]"
            c.dict(where, band, _BAND_KEYS + (("curve_multiplier",) if version >= 4 else ()))
            c.choice(f"{where}.cohort", band["cohort"], names)
            c.number(f"{where}.level", band["level"], 0, 1, open_low=True, open_high=True)
            c.number(f"{where}.multiplier", band["multiplier"], 0, 1e6)
            c.integer(f"{where}.n_residuals", band["n_residuals"], 2, MAX_OBSERVATIONS)
            c.integer(f"{where}.n_runners", band["n_runners"], 1, MAX_OBSERVATIONS)
            if version >= 4:
                c.number(f"{where}.curve_multiplier", band["curve_multiplier"], 0, 1e6, none=True)


def _check_choice(c, where: str, block, names) -> None:
    c.dict(where, block, _CHOICE_KEYS)
    c.strings(f"{where}.cohorts", block["cohorts"], MAX_COHORTS, 64, names)
    c.integer(f"{where}.n_variables", block["n_variables"], 1, N_VARIABLES)
    c.integer(f"{where}.degree", block["degree"], 1, 2)
    if not isinstance(block["symmetric"], bool):
        c.fail(f"{where}.symmetric", block["symmetric"], "true or false")
    c.number(f"{where}.penalty", block["penalty"], 0, 1e300, none=True)
    c.integer(f"{where}.n_runners", block["n_runners"], 1, MAX_OBSERVATIONS)
    if not (isinstance(block["cv"], str)
            and re.fullmatch(r"leave-one-runner-out|[0-9]{1,4}-fold grouped", block["cv"])):
        c.fail(f"{where}.cv", block["cv"], "'leave-one-runner-out' or 'K-fold grouped'")
