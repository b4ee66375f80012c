"""What the Validation page shows, built once per set of runs: the tables and sentences of
every model beside every baseline, and one model's detail, from the runs' reports
(:func:`biomotion_app._shared.validation_report`).

They depend only on the runs shown (their :func:`biomotion_app._shared.validation_key`), so
:func:`page_content` builds them once per server and set of runs (``st.cache_data``: every
session gets its own copy), and a rerun of the page only draws them; the predicted runner
of the side-by-side view is kept per run and observation (:func:`played_prediction`).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import streamlit as st

import biomotion as bm
from biomotion_app import _shared as sh

#: (metric of ``sh.VALIDATION_METRICS``, column heading) of the table of every model: RMSE,
#: the accuracy figure, first; the paper's SEM and ICCs beside it.
HEADLINE = (("rmse_per_curve_deg", "RMSE per curve (deg)"),
            ("sem_per_curve_deg", "SEM per curve (deg, the paper's Fig. 5)"),
            ("icc_per_curve", "ICC per curve"),
            ("icc_per_observation", "ICC per observation (Fig. 4, all angles)"))
#: (column of ``report["groups"]``, heading) of the table per joint group.
GROUP_METRICS = (("rmse", "RMSE"), ("sem", "SEM"), ("icc", "ICC"))
FLAT = (("sem_per_curve_deg_flat", "SEM, flat curves (deg)"),
        ("rmse_per_curve_deg_flat", "RMSE, flat curves (deg)"),
        ("sem_per_curve_deg_all", "SEM, all angles (deg)"))


def generator_label(preset: str) -> str:
    return f"generator, {preset} preset"


def model_rows(reports: dict[str, dict]) -> list[tuple[str, str, str]]:
    """(row label, preset of the run that scored it, model name in that run) of each row:
    every preset's generator, then the baselines of the first run (every run scores them
    on the same folds)."""
    first = next(iter(reports))
    return ([(generator_label(p), p, "generator") for p in reports]
            + [(bm.VALIDATION_MODELS[b], first, b) for b in bm.BASELINES])


def headline_table(reports: dict[str, dict]) -> pd.DataFrame:
    """Every model beside every baseline: the mean RMSE, SEM and ICC per moving curve and
    the paper's ICC per observation (``res.table``), one row per model."""
    rows = []
    for label, preset, model in model_rows(reports):
        tables = reports[preset]["tables"]
        rows.append({"model": label, **{head: tables[metric].loc[model, "mean"]
                                        for metric, head in HEADLINE}})
    return pd.DataFrame(rows)


def comparison_table(reports: dict[str, dict]) -> pd.DataFrame:
    """Each preset's generator against each baseline (``res.comparisons()``): the RMSE
    ratio, its 95 % interval over runners, the runners on which it is lower, the sign test
    and Wilcoxon p, and the verdict (``better`` only where the interval excludes 1)."""
    rows = []
    for preset, report in reports.items():
        table = report["comparisons"]
        for r in table[table["model"] == "generator"].itertuples():
            rows.append({"model": generator_label(preset),
                         "against": bm.VALIDATION_MODELS.get(r.reference, r.reference),
                         "RMSE ratio": r.ratio, "95 % interval, low": r.ci_low,
                         "95 % interval, high": r.ci_high,
                         "runners lower": f"{r.n_better} of {r.n_runners}",
                         "sign test p": r.sign_p, "Wilcoxon p": r.wilcoxon_p,
                         "verdict": r.verdict})
    return pd.DataFrame(rows)


def comparison_text(table: pd.DataFrame) -> str:
    """One sentence per model: which baselines it is better than, worse than, and
    indistinguishable from (by the interval over runners)."""
    parts = []
    for model, part in table.groupby("model", sort=False):
        said = {v: [a.removeprefix("baseline: ") for a in part.loc[part["verdict"] == v,
                                                                   "against"]]
                for v in ("better", "indistinguishable", "worse")}
        words = [f"{what} {', '.join(names)}" for what, names in
                 (("better than", said["better"]), ("worse than", said["worse"]),
                  ("indistinguishable from", said["indistinguishable"])) if names]
        parts.append(f"**{model}**: " + "; ".join(words))
    return ("By RMSE on the held-out runners, with the interval over runners: "
            + ". ".join(parts) + ".")


def group_table(reports: dict[str, dict]) -> pd.DataFrame:
    """Mean SEM, ICC and RMSE per moving curve of each joint group (``bm.JOINT_GROUPS``),
    one row per model; a group the cohort does not measure is left empty."""
    rows = []
    for label, preset, model in model_rows(reports):
        groups = reports[preset]["groups"]
        mine = groups[groups["model"] == model].set_index("group")
        row = {"model": label}
        for column, head in GROUP_METRICS:
            unit = "" if column == "icc" else " (deg)"
            row.update({f"{head} {g}{unit}": mine[column].get(g, np.nan)
                        for g in bm.JOINT_GROUPS})
        rows.append(row)
    return pd.DataFrame(rows)


def coverage_table(reports: dict[str, dict]) -> pd.DataFrame:
    """Share (%) of the held-out runners' measured samples (pointwise band) or whole curves
    (whole-curve band) inside each model's 90 % bands (``res.band_coverage``), over the
    moving angles with its 95 % interval over runners and the runners' range, then by
    joint group; one row per model with bands and kind (none for the PLS presets)."""
    rows = []
    for preset, report in reports.items():
        cov = report["coverage"]
        cov = cov[cov["model"] == "generator"]
        for kind, part in cov.groupby("kind", sort=False):
            by = part.set_index("group")
            moving = by.loc["moving"]
            rows.append({"model": generator_label(preset), "band": kind,
                         "moving": 100 * moving["coverage"],
                         "95 % interval, low": 100 * moving["ci_low"],
                         "95 % interval, high": 100 * moving["ci_high"],
                         "runners, min": 100 * moving["runner_min"],
                         "runners, max": 100 * moving["runner_max"],
                         **{g: 100 * by["coverage"].get(g, np.nan)
                            for g in ("all", *bm.JOINT_GROUPS)}})
    return pd.DataFrame(rows)


def observation_icc_text(reports: dict[str, dict]) -> str:
    """What the paper's ICC per observation can and cannot tell apart, read from this run."""
    first = next(iter(reports.values()))["tables"]["icc_per_observation"]["mean"]
    models = [f"{p} {r['tables']['icc_per_observation'].loc['generator', 'mean']:.3f}"
              for p, r in reports.items()]
    return ("**The paper's ICC per observation** (Fig. 4: one ICC over all of an "
            f"observation's angles) is {', '.join(models)} here, and "
            f"**{first['mean_cycle']:.3f} for the mean cycle**, the same curve for everybody. "
            "It can tell a prediction from noise; it cannot tell a model from the mean cycle, "
            "because the large differences between the joints' mean levels (knee near -40 "
            "deg, wrist near 0) make it high for any curve of the right shape. Compare models "
            "by RMSE per curve against the baselines, with the intervals over runners, under "
            "leave-one-runner-out.")


def duration_table(durations: dict[str, pd.DataFrame]) -> pd.DataFrame:
    """Stride-duration accuracy on the held-out trials: every preset's generator, then
    the duration baselines (``bm.DURATION_MODELS``); empty without measured durations."""
    rows = []
    first = next(iter(durations.values()))
    for preset, table in durations.items():
        rows += [{"model": generator_label(preset), **r} for r in
                 table[table["model"] == "generator"].drop(columns="model").to_dict("records")]
    for model, label in bm.DURATION_MODELS.items():
        if model != "generator":
            rows += [{"model": label, **r} for r in
                     first[first["model"] == model].drop(columns="model").to_dict("records")]
    return pd.DataFrame(rows, columns=["model", "n", "r2", "rmse_ms", "mae_ms"])


def flat_table(reports: dict[str, dict]) -> pd.DataFrame:
    """The flat curves' SEM and RMSE (and the SEM over all angles), one row per model."""
    rows = []
    for label, preset, model in model_rows(reports):
        means = reports[preset]["stats"].set_index(["metric", "model"])["mean"]
        rows.append({"model": label, **{head: means.get((key, model), np.nan)
                                        for key, head in FLAT}})
    return pd.DataFrame(rows)


def flat_text(res) -> str:
    """How many curves are the headline, and which are kept apart (by name)."""
    angles = res.per_curve.loc[(res.per_curve["model"] == "generator")
                               & (res.per_curve["kind"] == "angle"), "variable"].nunique()
    flat = [bm.variable_name(v).lower() for v in res.flat_variables]
    text = (f"**{angles - len(flat)} of the {angles} scored angles move** (SD >= "
            f"{res.moving_sd_deg:g} deg across the cohort): the table is over them.")
    if flat:
        text += (f" The **{len(flat)} nearly flat curves** are kept apart, below: an error on a "
                 "curve that hardly moves still gets a small SEM, which would pull the "
                 f"headline down ({', '.join(flat[:5])}{', ...' if len(flat) > 5 else ''}).")
    return text


def duration_text(table: pd.DataFrame) -> str:
    """One sentence: each generator's stride duration beside the speed-only model."""
    if table.empty:
        return ("Stride duration is not scored: this cohort has no measured stride durations "
                "(the generator takes its cadence from the Hamner & Delp calibration).")
    base = table[table["model"] == bm.DURATION_MODELS["speed_only"]].iloc[0]
    parts = [f"{row.model}: R² {row.r2:.2f}, RMSE {row.rmse_ms:.0f} ms"
             for row in table[table["model"] != base["model"]].itertuples()]
    best = table.loc[table["rmse_ms"].idxmin(), "model"]
    return ("Predicted stride duration of the held-out trials: " + "; ".join(parts)
            + f"; the speed-only model: R² {base['r2']:.2f}, RMSE {base['rmse_ms']:.0f} ms. "
            + ("Here the speed-only model is the most accurate: the other inputs do not help "
               "predict the held-out durations."
               if best == base["model"] else f"Most accurate: {best}."))


def icc_comparison(stats: pd.DataFrame) -> str:
    """One sentence: the mean cycle's ICC beside the model's, read from this run."""
    stats = stats.set_index(["metric", "model"])
    icc = {m: stats.loc[("icc_per_observation", m), "mean"] for m in ("generator", "mean_cycle")}
    rmse = {m: stats.loc[("rmse_per_curve_deg", m), "mean"] for m in ("generator", "mean_cycle")}
    return (f"The **mean cycle** (the same curve for everybody, no model at all) scores a mean "
            f"ICC of **{icc['mean_cycle']:.3f}** on the same folds, against "
            f"**{icc['generator']:.3f}** for the model: an ICC over a whole observation is "
            "dominated by the shape every runner shares, so it can hardly tell the two apart. "
            f"The RMSE over the moving curves separates them better ({rmse['generator']:.2f} deg "
            f"for the model, {rmse['mean_cycle']:.2f} deg for the mean cycle).")


def coverage_text(coverage: pd.DataFrame, protocol: str) -> str:
    """One sentence per band: its coverage over the moving angles with the interval."""
    parts = [f"{row['model']}, {row['band']} band: **{row['moving']:.1f} %** "
             f"(95 % interval over runners {row['95 % interval, low']:.1f}-"
             f"{row['95 % interval, high']:.1f} %; runners {row['runners, min']:.0f}-"
             f"{row['runners, max']:.0f} %)" for row in coverage.to_dict("records")]
    note = ("" if protocol != "loo" else " Leaving one observation out, the model has seen "
            "the runner's other trials, so bands built for new runners cover more.")
    return "; ".join(parts) + "." + note


def page_content(runs: dict[str, tuple]) -> dict:
    """:func:`_page_content` of the runs ``{preset: validation settings}`` (the arguments of
    :func:`biomotion_app._shared.validation_report`, one run per preset, in the page's
    order), built once per server and set of runs (by their validation keys).  Call after
    the runs are done (``validation_run``)."""
    keys = tuple(sh.validation_key(*args) for args in runs.values())
    return _page_content(keys, tuple(runs.values()))


@st.cache_data(show_spinner=False, max_entries=32)
def _page_content(keys: tuple, _runs: tuple) -> dict:
    """Everything the Validation page draws from its runs, rounded as shown: ``flat_text``,
    ``headline``, ``comparisons``, ``comparison_text``, ``observation_icc_text``,
    ``groups``, ``coverage`` (and ``coverage_text``), ``durations`` (and
    ``duration_text``), ``flat`` (the flat curves' table, and ``flat_names``: their names),
    ``observations`` ({observation: "i: subject / trial"}) and ``detail``: {preset:
    ``summary``, ``stats`` (models by their labels), ``icc_text``, ``icc`` (the generator's
    ICC per observation), ``sem`` and ``rmse`` (per moving curve), ``worst`` (the ten
    worst observations) and ``order`` (every observation, worst first)}.  ``_runs`` (not
    hashed: ``keys`` is) are the settings of each run."""
    reports = {args[3]: sh.validation_report(*args) for args in _runs}
    res = sh.validation(*_runs[0])
    comparisons = comparison_table(reports)
    coverage = coverage_table(reports)
    durations = duration_table({p: r["duration"] for p, r in reports.items()})
    meta = sh.observations(*_runs[0][:2])[0].meta
    return {
        "flat_text": flat_text(res), "headline": headline_table(reports).round(3),
        "comparisons": comparisons.round(3), "comparison_text": comparison_text(comparisons),
        "observation_icc_text": observation_icc_text(reports),
        "groups": group_table(reports).round(3),
        "coverage": coverage.round(1),
        "coverage_text": coverage_text(coverage, res.protocol) if len(coverage) else "",
        "durations": durations.round(3), "duration_text": duration_text(durations),
        "flat": flat_table(reports).round(3),
        "flat_names": pd.DataFrame({"variable": list(res.flat_variables),
                                    "name": [bm.variable_name(v) for v in res.flat_variables]}),
        "observations": {i: f"{i}: {s} / {t}"
                         for i, (s, t) in enumerate(zip(meta["subject"], meta["trial"]))},
        "detail": {args[3]: _detail(reports[args[3]], sh.validation(*args)) for args in _runs},
    }


def _detail(report: dict, res) -> dict:
    """One model's part of :func:`_page_content` (``detail``)."""
    stats = report["stats"]
    gen_obs = res.per_observation[res.per_observation["model"] == "generator"]
    moving = res.per_curve[(res.per_curve["model"] == "generator")
                           & (res.per_curve["kind"] == "angle") & res.per_curve["moving"]]
    worst = report["worst"]
    return {"summary": report["summary"],
            "stats": stats.assign(model=stats["model"].map(bm.VALIDATION_MODELS)),
            "icc_text": icc_comparison(stats), "icc": gen_obs["icc"].to_numpy(),
            "sem": moving["sem"].to_numpy(), "rmse": moving["rmse"].to_numpy(),
            "worst": worst.head(10).round(3),
            "order": worst["observation"].astype(int).tolist()}


def played_prediction(args: tuple, i: int, stride_s: float) -> bm.Motion:
    """The held-out prediction of observation ``i`` in the run of ``args`` (the arguments
    of :func:`biomotion_app._shared.validation_run`) as the 3-D runner plays it
    (``sh.synthesised_motion``: its feet locked on the floor), at a stride of
    ``stride_s``; made once per run, observation and stride."""
    return _played_prediction(sh.validation_key(*args), int(i), float(stride_s), args)


@st.cache_data(show_spinner=False, max_entries=64)
def _played_prediction(key: tuple, i: int, stride_s: float, _args: tuple) -> bm.Motion:
    obs = sh.observations(*_args[:2])[0]
    row = obs.meta.iloc[i]
    return sh.synthesised_motion(sh.validation(*_args).predictions["generator"][i], stride_s,
                                 float(row["height_m"]), float(row["speed_m_s"]), obs.observed)
