"""The results of a validation: tidy tables, summary statistics and a readable summary.

:func:`biomotion.validate` computes; :class:`ValidationResults` holds what it
found (one row per model and held-out observation or curve) and derives every
figure from it: :meth:`~ValidationResults.stats`, :meth:`~ValidationResults.table`,
:meth:`~ValidationResults.summary`, :meth:`~ValidationResults.to_json`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import pandas as pd

from ._baselines import BASELINES
from ._scoring import JOINT_GROUPS, MOVING_SD_DEG
from ._uncertainty import N_BOOTSTRAP, paired_ratios

__all__ = ["ValidationResults", "PAPER_VALIDATION", "VALIDATION_MODELS", "DURATION_MODELS"]

#: The paper's validation figures (leave-one-out, 105 observations).
PAPER_VALIDATION: dict[str, dict[str, float]] = {
    "icc_per_observation": {"mean": 0.91, "sd": 0.04, "p5": 0.829, "p95": 0.971},
    "sem_per_curve_deg": {"mean": 4.16, "sd": 6.80, "p5": 0.41, "p95": 14.23},
}

#: Predictors every :func:`validate` scores by default: the generator and its three
#: baselines (models added with ``compare=`` or ``pool_with=`` are named by their preset).
VALIDATION_MODELS: dict[str, str] = {
    "generator": "generator",
    **{name: baseline.label for name, baseline in BASELINES.items()},
}

#: Stride-duration predictors compared by :func:`validate`.
DURATION_MODELS: dict[str, str] = {
    "generator": "generator (log-linear on the factors)",
    "speed_only": "baseline: log-linear on speed only",
}


def _describe(values) -> dict[str, float]:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return {"n": 0, "mean": np.nan, "sd": np.nan, "p5": np.nan, "p95": np.nan}
    p5, p95 = np.percentile(v, [5, 95])
    return {"n": int(v.size), "mean": float(v.mean()),
            "sd": float(v.std(ddof=1)) if v.size > 1 else np.nan,
            "p5": float(p5), "p95": float(p95)}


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
        Models with a prediction band (the mixed model): one row per model,
        ``kind`` (``pointwise``: the share of the held-out runners' measured
        angle samples inside the band; ``whole-curve``: the share of whole
        curves inside it) and ``group`` (all scored angles ``all``, the moving
        ones ``moving``, each joint group's moving angles), with the coverage
        and its 95 % interval over runners.
    baselines : tuple of str
        The baselines' names in the ``model`` columns (default :data:`BASELINES`).
    seconds : dict of str to float
        Fitting and predicting time of each model, summed over the folds (s;
        folds run in parallel threads, so the sum exceeds the wall time).
    samples : dict of ndarray (m, N, 72)
        ``validate(..., sample_seed=s)``: each generator's sampled individual
        for each held-out observation ``o`` (``Style(s, o)``), drawn from the
        style model of the fold that held it out; empty otherwise.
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
    baselines: tuple = tuple(BASELINES)
    seconds: dict = field(default_factory=dict, repr=False)
    samples: dict = field(default_factory=dict, repr=False)

    @property
    def n_observations(self) -> int:
        return int((self.per_observation["model"] == self.models[0]).sum())

    def table(self, metric: str = "rmse_per_curve_deg") -> pd.DataFrame:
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
            raise ValueError(f"metric {metric!r}; expected one of "
                             f"{sorted(stats['metric'].unique())}")
        out = pd.DataFrame({"label": [self.labels[m] for m in self.models],
                            "mean": part["mean"].to_numpy()}, index=list(self.models))
        for b in self.baselines:
            out[f"vs_{b}"] = out["mean"] / out.loc[b, "mean"]
        return out

    def comparisons(self, metric: str = "rmse_per_curve_deg", n_boot: int = N_BOOTSTRAP,
                    level: float = 0.95, seed: int = 0) -> pd.DataFrame:
        """Every model against every baseline (and the generator against the other models),
        with runner-level uncertainty (:func:`biomotion.paired_ratios`).

        Parameters
        ----------
        metric : str
            An error metric of :meth:`stats` (``rmse_...`` or ``sem_...``; lower is
            better), default the headline RMSE per moving curve.
        n_boot, level, seed :
            Bootstrap resamples of the held-out runners, the interval's level, the seed.

        Returns
        -------
        DataFrame
            One row per pair: ``model, reference, ratio, ci_low, ci_high, n_runners,
            n_better, n_worse, sign_p, wilcoxon_p, verdict`` and ``metric``.
        """
        spec = {key: rest for key, _, *rest in _METRICS}.get(metric)
        if spec is None or not metric.startswith(("rmse", "sem")):
            raise ValueError(f"metric {metric!r}; expected an error metric of stats() "
                             "(rmse_... or sem_...: lower is better)")
        # The default resamples (what summary() and the app show) are drawn once per
        # metric; other settings each time (the memo stays bounded by the metrics).
        memo = self._comparisons if (n_boot, level, seed) == (N_BOOTSTRAP, 0.95, 0) else {}
        if metric not in memo:
            frame = self.per_observation if spec[0] == "obs" else self.per_curve
            frame = frame[["subject", spec[1]]]  # only what is summed: a take of 2 columns
            parts = {m: frame.iloc[self._positions[spec[0], spec[2]][m]] for m in self.models}
            by_runner = {m: p.groupby("subject", sort=False)[spec[1]] for m, p in parts.items()}
            sums = pd.DataFrame({m: g.sum() for m, g in by_runner.items()})
            counts = pd.DataFrame({m: g.count() for m, g in by_runner.items()})
            others = [m for m in self.models if m not in self.baselines]
            pairs = [(m, b) for m in others for b in self.baselines]
            pairs += [(self.models[0], m) for m in others[1:]]
            memo[metric] = paired_ratios(sums, counts, pairs, n_boot, level, seed).assign(
                metric=metric)
        return memo[metric].copy()

    @cached_property
    def _comparisons(self) -> dict[str, pd.DataFrame]:
        return {}  # metric -> comparisons() with the default resamples

    def _values(self, model: str, table: str, column: str, subset: str | None) -> pd.Series:
        df = self.per_observation if table == "obs" else self.per_curve
        if column not in df:
            return pd.Series(dtype=float)
        return df[column].iloc[self._positions[table, subset][model]]

    @cached_property
    def _positions(self) -> dict[tuple[str, str | None], dict[str, np.ndarray]]:
        """{(table, subset): {model: row positions, ascending}} of every selection of
        ``_METRICS`` (which :meth:`histogram` and :meth:`comparisons` use too), found once
        per results object: comparing the string columns of the per-curve table (some
        60,000 rows) takes milliseconds each time, and every figure needs a selection."""
        out = {}
        for table in ("obs", "curve"):
            df = self.per_observation if table == "obs" else self.per_curve
            by_model = df.groupby("model", sort=False, observed=True).indices
            empty = np.zeros(0, dtype=np.intp)
            for subset in {subset for _, _, t, _, subset in _METRICS if t == table}:
                rows = _subset_rows(df, subset)
                out[table, subset] = {m: by_model[m][rows[by_model[m]]] if m in by_model
                                      else empty for m in self.models}
        return out

    def stats(self) -> pd.DataFrame:
        """Tidy summary: one row per (metric, model) with n, mean, sd, p5, p95."""
        return self._stats.copy()

    @cached_property
    def _stats(self) -> pd.DataFrame:
        # Computed once per results object; stats() hands out copies of it.
        rows, columns = [], {}
        for key, _, table, column, subset in _METRICS:
            df = self.per_observation if table == "obs" else self.per_curve
            if (table, column) not in columns:
                columns[table, column] = (df[column].to_numpy(dtype=float) if column in df
                                          else None)
            values = columns[table, column]
            for model in self.models:
                picked = np.zeros(0) if values is None else \
                    values[self._positions[table, subset][model]]
                rows.append({"metric": key, "model": model, **_describe(picked)})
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
        full = self.stats()
        means = dict(zip(zip(full["metric"], full["model"]), full["mean"]))
        width = max(len(label) for label in (*self.labels.values(),
                                             *DURATION_MODELS.values())) + 2

        def cell(metric, model):
            v = means[metric, model]
            return f"{v:>10.3f}" if np.isfinite(v) else f"{'-':>10}"

        def rows(columns):
            return [f"  {self.labels[m]:{width}}" + "".join(cell(k, m) for k in columns)
                    for m in self.models]

        head = [("rmse_per_curve_deg", "RMSE deg"), ("sem_per_curve_deg", "SEM deg"),
                ("icc_per_curve", "ICC curve"), ("icc_per_observation", "ICC obs")]
        p = PAPER_VALIDATION
        lines = self._summary_header() + [
            "", "Headline, moving angles (means).  RMSE is the accuracy figure; SEM is the "
            "paper's (Fig. 5: the error left",
            "after removing what the ICC credits as agreement; it can be small for a curve "
            "that is wrong by an offset); ICC obs = Fig. 4 over all angles",
            f"  {'':{width}}" + "".join(f"{h:>10}" for _, h in head),
            *rows([k for k, _ in head]),
            f"  {'paper (loo, 105 obs.)':{width}}{'-':>10}{p['sem_per_curve_deg']['mean']:>10.3f}"
            f"{'-':>10}{p['icc_per_observation']['mean']:>10.3f}"]
        lines += self._comparison_lines(width)
        for metric, what in (("rmse", "RMSE"), ("sem", "SEM")):
            lines += ["", f"{what} per joint group, moving angles, deg (mean per curve)",
                      f"  {'':{width}}" + "".join(f"{g:>10}" for g in JOINT_GROUPS),
                      *rows([f"{metric}_deg_{g}" for g in JOINT_GROUPS])]
        lines += self._band_lines(width) + self._duration_lines(width)
        lines += self._metric_blocks(full, width) + self._note_lines()
        return "\n".join(lines)

    def _summary_header(self) -> list[str]:
        names = {"loo": "leave-one-out", "loso": "leave-one-subject-out",
                 "external": "external (fit on one cohort, evaluated on another)"}
        kinds = self.per_curve[self.per_curve["model"] == self.models[0]]
        angle_vars = kinds.loc[kinds["kind"] == "angle", "variable"].unique()
        n_trans = kinds.loc[kinds["kind"] == "translation", "variable"].nunique()
        n_flat = len(self.flat_variables)
        return [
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

    def _comparison_lines(self, width: int) -> list[str]:
        table = self.comparisons()
        if table.empty:
            return []
        n = int(table["n_runners"].iloc[0])
        lines = ["", f"RMSE of each model / each reference, 95 % interval from {N_BOOTSTRAP} "
                 f"bootstrap resamples of the {n} held-out runners",
                 "(percentile: optimistic with few runners); the runners on which it is lower, "
                 "sign test and Wilcoxon p over runners",
                 f"  {'':{width}}{'ratio':>7}{'95 % interval':>17}{'lower':>7}{'sign p':>8}"
                 f"{'Wilc. p':>8}  verdict"]
        for model, part in table.groupby("model", sort=False):
            lines.append(f"  {self.labels[model]}")
            for r in part.itertuples():
                ref = "/ " + self.labels[r.reference].removeprefix("baseline: ")
                lines.append(f"    {ref[:width - 2]:{width - 2}}{r.ratio:>7.3f}  "
                             f"[{r.ci_low:.3f}, {r.ci_high:.3f}]{r.n_better:>4}/{n:<2}"
                             f"{r.sign_p:>8.3f}{r.wilcoxon_p:>8.3f}  {r.verdict}")
        return lines

    def _band_lines(self, width: int) -> list[str]:
        cov = self.band_coverage
        if not len(cov):
            return []
        lines = ["", "Prediction bands (cross-validated residual bands, 90 %): share of the "
                 "held-out runners' measured samples",
                 "(pointwise) or whole curves (whole-curve) inside, moving angles; 95 % "
                 "interval over runners; targets >= 88 % and 85-95 %",
                 f"  {'':{width}}{'kind':>12}{'coverage':>10}{'95 % interval':>18}"
                 f"{'runners':>16}"]
        for r in cov[cov["group"] == "moving"].itertuples():
            lines.append(f"  {self.labels[r.model]:{width}}{r.kind:>12}{100 * r.coverage:>9.1f}%"
                         f"   [{100 * r.ci_low:.1f}, {100 * r.ci_high:.1f}]"
                         f"   {100 * r.runner_min:.0f}-{100 * r.runner_max:.0f} %")
        return lines

    def _duration_lines(self, width: int) -> list[str]:
        dur = self.duration_stats()
        if not len(dur):
            return ["", "Stride duration: not scored (no measured durations)"]
        lines = ["", "Stride duration, held-out trials",
                 f"  {'':{width}}{'n':>7}{'R^2':>10}{'RMSE ms':>10}{'MAE ms':>10}"]
        for row in dur.itertuples():
            lines.append(f"  {DURATION_MODELS[row.model]:{width}}{row.n:>7}{row.r2:>10.3f}"
                         f"{row.rmse_ms:>10.1f}{row.mae_ms:>10.1f}")
        return lines

    def _metric_blocks(self, full: pd.DataFrame, width: int) -> list[str]:
        lines = []
        by_metric = dict(tuple(full.groupby("metric", sort=False)))
        for key, heading, *_ in _METRICS:
            part = by_metric[key]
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
        return lines

    def _note_lines(self) -> list[str]:
        if not self.notes:
            return []
        lines = ["", f"{len(self.notes)} distinct warning(s) while fitting the folds:"]
        lines += [f"  - {note}" for note in self.notes[:10]]
        if len(self.notes) > 10:
            lines.append(f"  ... and {len(self.notes) - 10} more (in .notes)")
        return lines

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
            "comparisons": records(self.comparisons()),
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


def _subset_rows(df: pd.DataFrame, subset: str | None) -> np.ndarray:
    """Boolean row mask of a subset of ``_METRICS`` (None: every row)."""
    if subset is None:
        return np.ones(len(df), dtype=bool)
    kind = (df["kind"] == ("translation" if subset == "translation" else "angle")).to_numpy(bool)
    if subset in ("angle", "translation"):
        return kind
    moving = df["moving"].to_numpy(bool)
    if subset == "moving":
        return kind & moving
    if subset == "flat":
        return kind & ~moving
    if subset.startswith("group:"):
        return kind & moving & (df["group"] == subset[6:]).to_numpy(bool)
    raise ValueError(f"subset {subset!r}; expected None, angle, translation, moving, flat "
                     "or group:<name>")


def _short_list(names, limit: int = 6) -> str:
    names = list(names)
    return ", ".join(names[:limit]) + (f", ... ({len(names) - limit} more)"
                                       if len(names) > limit else "")
