"""The paper's step 5: PLS per retained PC score, then the gender model (eqs. 3-6).

``alpha_hat = Y0 + a - B X0 + B x + b g`` per PC (:class:`ScoreRegression`),
and the cycle ``w0 + alpha_hat V`` (eq. 2): every step is linear, so the
strategy collapses to the affine map ``c + x @ A`` with ``A = [B | b]^T V``
and ``c = w0 + (Y0 + a - B X0) V``.
"""

from __future__ import annotations

import copy

import numpy as np
import pandas as pd

from ..core._errors import DataError
from ._inputs import CONTINUOUS_INPUTS
from ._regression import ScoreRegression, gender_tests
from ._step5 import Step5

__all__ = ["PLSStep5"]

_ANOVA_COLUMNS = ("component", "df", "sum_sq", "mean_sq", "F", "PR(>F)")
_TESTS = {"trial": "trial-level ANOVA (the paper's Table 2)",
          "runner": "runner-level test (residuals averaged per runner)",
          "mixed": "MixedLM with a runner random intercept"}


def _continuous(factors) -> list[int]:
    return [j for j, f in enumerate(CONTINUOUS_INPUTS) if f in factors]


class PLSStep5(Step5):
    """PLS per PC with the gender model (``regression="pls"``, the paper's method)."""

    name = "pls"
    label = "PCA + PLS + gender"
    per_pc = True
    params = ("max_pls_components", "r2_threshold", "alpha", "pls_cv", "select_inputs",
              "gender_test", "pls_scale")
    arrays = {"B": ("k", "c"), "x_mean": ("c",), "intercept": ("k",), "a": ("k",),
              "b": ("k",), "n_pls_components": ("k",), "r2_curves": ("k", "m"),
              "gender_pvalues": ("k",), **{f"anova_{c}": ("t",) for c in _ANOVA_COLUMNS}}

    def fit(self, data, design, factors, pca) -> "PLSStep5":
        scores = pca._scores if hasattr(pca, "_scores") else pca.transform(data.W)  # alpha
        self.factors_ = list(factors)
        cont = _continuous(factors)
        self.model_ = ScoreRegression(
            self.max_pls_components, self.r2_threshold, self.alpha,
            cv="group" if self.pls_cv == "subject" else "loo",
            select_inputs=self.select_inputs, gender_test=self.gender_test,
            scale=self.pls_scale,
        ).fit(design[:, cont], design[:, 4] if "gender" in factors else None, scores,
              data.meta["subject"].astype(str).to_numpy())
        reg, k = self.model_, pca.n_components_
        Bfull = np.zeros((k, 5))
        Bfull[:, cont] = reg.B_
        Bfull[:, 4] = reg.b_
        const = reg.intercept_ + reg.a_ - reg.B_ @ reg.x_mean_  # eq. (6), first bracket
        V = pca.loadings_  # V in the data's units (eq. 2), standardised PCA or not
        A = Bfull.T @ V
        self.affine_ = (pca.mean_.ravel() + const @ V, A, np.zeros_like(A))
        self._single_cohort(data.observed)
        return self

    def held_out_deviations(self, data, design, factors, pca):
        """Scores minus eq. (6) refitted without each runner: PLS coefficients, X0, Y0 and the
        gender terms ``a, b`` again on the other runners, with the number of PLS components
        per PC and the PCs with gender terms as chosen on all of them.  ``pca`` may hold
        more PCs than the retained ones: eq. (6) predicts 0 on those, so their deviations
        are the scores."""
        reg = self.model_
        groups = data.meta["subject"].astype(str).to_numpy()
        if len(np.unique(groups)) < 2:
            return None
        every = pca._scores if hasattr(pca, "_scores") else pca.transform(data.W)
        scores = every[:, :reg.B_.shape[0]]
        X = design[:, _continuous(factors)]
        g = design[:, 4] if "gender" in factors else np.zeros(len(X))
        gendered = np.nan_to_num(reg.gender_pvalues_, nan=1.0) < reg.alpha
        D = np.empty_like(scores)
        fold = copy.copy(reg)  # the fitted choices; coefficients replaced per runner
        for runner in np.unique(groups):
            held = groups == runner
            Xt, Yt, gt = X[~held], scores[~held], g[~held]
            fold.x_mean_, fold.intercept_ = Xt.mean(axis=0), Yt.mean(axis=0)
            B = fold._coefficients(Xt, Yt, reg.inputs_used_)
            a = b = np.zeros(scores.shape[1])
            if gendered.any() and (gt == 0).any() and (gt == 1).any():
                E = Yt - fold.intercept_ - (Xt - fold.x_mean_) @ B.T
                m0, m1 = E[gt == 0].mean(axis=0), E[gt == 1].mean(axis=0)
                a, b = np.where(gendered, m0, 0.0), np.where(gendered, m1 - m0, 0.0)
            pred = (fold.intercept_ + a - B @ fold.x_mean_ + X[held] @ B.T
                    + g[held][:, None] * b)
            D[held] = scores[held] - pred
        return np.hstack([D, every[:, D.shape[1]:]]), groups

    def scores(self, gen, X):
        """Eq. (6)."""
        return self.model_.predict(X[:, _continuous(self.factors_)], X[:, 4])

    def gender_table(self, mixed: bool = False) -> pd.DataFrame:
        """The gender effect per PC at trial and runner level (see BioMotionGenerator)."""
        reg = self.model_
        table = getattr(reg, "gender_table_", pd.DataFrame())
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

    def summary_lines(self, gen) -> list[str]:
        reg = self.model_
        table = getattr(reg, "gender_table_", pd.DataFrame())

        def significant(column):
            if column not in table:
                return "not computed"
            p = table[column].to_numpy(dtype=float)
            return ", ".join(f"PC{j + 1}" for j in np.flatnonzero(p < self.alpha)) or "none"

        lines = [
            "  step 5: PLS per PC with the gender model (regression='pls'; the paper's method "
            "is the 'paper' preset)",
            "  PLS components per PC: " + (", ".join(
                f"PC{j + 1}={c}" for j, c in enumerate(reg.n_pls_components_)) or "-")
            + ("" if self.pls_scale else " (inputs centred, not scaled)"),
        ]
        if "gender" in self.factors_:
            gender_pcs = [f"PC{j + 1}" for j in np.flatnonzero(reg.b_ != 0)]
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
                         f"(decided by the {_TESTS[self.gender_test]})")
        return lines

    # ------------------------------------------------------------ model file
    def to_file(self, gen) -> tuple[dict, dict]:
        reg = self.model_
        table = getattr(reg, "gender_table_", pd.DataFrame())
        arrays = {"B": reg.B_, "x_mean": reg.x_mean_, "intercept": reg.intercept_, "a": reg.a_,
                  "b": reg.b_, "n_pls_components": reg.n_pls_components_,
                  "r2_curves": reg.r2_curves_, "gender_pvalues": reg.gender_pvalues_}
        for col in table.columns:
            arrays[f"gender_table_{col}"] = table[col].to_numpy(dtype=float)
        for col in _ANOVA_COLUMNS:
            arrays[f"anova_{col}"] = reg.anova_[col].to_numpy(dtype=float)
        meta = {"gender_table_columns": list(table.columns),
                "anova_terms": reg.anova_["term"].tolist(), "mixed": None}
        return arrays, meta

    @classmethod
    def from_file(cls, params, arrays, meta, observed) -> "PLSStep5":
        out = cls(**{k: params[k] for k in cls.params})
        reg = ScoreRegression(**{"gender_test": params["gender_test"],
                                 "scale": params["pls_scale"], **meta["regression"]})
        for name in ("B", "x_mean", "intercept", "a", "b", "r2_curves"):
            setattr(reg, f"{name}_", arrays[name])
        reg.n_pls_components_ = arrays["n_pls_components"].astype(int)
        reg.gender_pvalues_ = arrays["gender_pvalues"]
        anova = pd.DataFrame({c: arrays[f"anova_{c}"] for c in _ANOVA_COLUMNS})
        anova.insert(1, "term", meta["anova_terms"])
        anova["component"] = anova["component"].astype(int)
        reg.anova_ = anova
        columns = meta.get("gender_table_columns")
        tables = {f"gender_table_{c}": arrays[f"gender_table_{c}"] for c in columns or ()}
        if columns is None:  # format 1, before the runner-level test: Table 2's p-values only
            columns = ["component", "p_trial"] if len(anova) else []
            tables = {"gender_table_component": anova.loc[anova.term == "gender", "component"],
                      "gender_table_p_trial": anova.loc[anova.term == "gender", "PR(>F)"]}
        reg.gender_table_ = pd.DataFrame({c: np.asarray(tables[f"gender_table_{c}"], dtype=float)
                                          for c in columns})
        for col in ("component", "df_trial", "n_runners", "df_runner"):  # counts as floats
            if col in reg.gender_table_:
                reg.gender_table_[col] = reg.gender_table_[col].astype(int)
        out.model_ = reg
        out.factors_ = list(meta["factors"])
        out.affine_ = None
        out._single_cohort(observed)
        return out

    @staticmethod
    def check_file(arrays, meta, source) -> None:
        if len(meta["anova_terms"]) != len(arrays["anova_component"]):
            raise DataError(f"{len(meta['anova_terms'])} anova_terms for "
                            f"{len(arrays['anova_component'])} ANOVA rows; expected one per "
                            "row", source)
        n_inputs = arrays["B"].shape[1]
        n_pls = arrays["n_pls_components"]
        if n_pls.size and (n_pls.min() < 0 or n_pls.max() > n_inputs):
            bad = n_pls[(n_pls < 0) | (n_pls > n_inputs)][0]
            raise DataError(f"entry 'n_pls_components' holds {bad}; expected 0 to {n_inputs} "
                            "(the PLS inputs): the file is damaged, refit and save it again",
                            source)
        continuous = [f for f in meta["factors"] if f != "gender"]
        if len(meta["factors"]) and len(arrays["x_mean"]) != len(continuous):
            raise DataError(f"x_mean has {len(arrays['x_mean'])} entries for the factors "
                            f"{meta['factors']}; expected one per continuous factor", source)

