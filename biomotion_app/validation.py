"""Validation page: every model beside every baseline on runners it never saw (RMSE first,
the paper's SEM and ICC beside it, per joint group), every comparison with its interval over
runners, the prediction bands' coverage, stride duration, then one model in detail (Figs.
4-5, worst cases).

Every model listed is validated on the same folds: the generator of each preset that runs
at once under the protocol (:func:`instant_presets`), on every setting change; any other
preset of ``bm.PRESETS`` on request (a button), since it may take minutes.  The baselines
are the library's (``bm.BASELINES``), scored in every run on the same folds.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import streamlit as st

import biomotion as bm
from biomotion_app import _shared as sh
from biomotion_app._progress_cache import progress_bar

PROTOCOLS = {"loso": "Leave one runner out (all of a runner's trials): the headline",
             "loo": "Leave one observation out (the paper)"}
CURVES = ["RightUpperLeg.z", "RightLowerLeg.z", "RightFoot.z", "Pelvis.ty"]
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
#: Why a preset is validated only on request, by protocol (presets not listed get a
#: general note).
SLOW = {"matched": "its parallel-analysis null is simulated from the data, so every fold "
                   "simulates it again (200 iterations, about 2 s of server CPU per fold): "
                   "roughly 40 s leaving one runner out on the simulated lab (leaving one "
                   "observation out, about 4 min, is not run here)"}
SLOW_UNDER = {"loo": {"mixed": "its own leave-one-runner-out choice of penalty, degree and "
                               "symmetry is made again in every one of the folds (one per "
                               "observation): about half a minute on the simulated lab, "
                               "against 6 s leaving one runner out"}}


#: Server CPU seconds one validation fold of a preset costs on the simulated lab (105
#: observations; one fit of the preset on 104 of them, one BLAS thread, measured with
#: ``BioMotionGenerator.from_preset(preset).fit``: matched 2.2 s, paper 0.4 s); an estimate
#: scales it by the cohort's observations.
FOLD_CPU_S = {"matched": 2.2}
_FOLD_CPU_N = 105


def estimate_s(preset: str, protocol: str, obs) -> float:
    """Estimated server CPU (s) of one preset's validation under ``protocol`` (0 when no
    per-fold cost of the preset is known: the fast presets)."""
    n_folds = obs.n_observations if protocol == "loo" else obs.meta["subject"].nunique()
    return n_folds * FOLD_CPU_S.get(preset, 0.0) * obs.n_observations / _FOLD_CPU_N


def refusal(preset: str, protocol: str, obs, cohort: str) -> str:
    """Why a click on this validation is refused (over ``bm.LIMITS["request_cpu_s"]``), with
    the command that runs it offline; "" when it is within the budget."""
    budget = bm.LIMITS["request_cpu_s"][1]
    estimate = estimate_s(preset, protocol, obs)
    if estimate <= budget:
        return ""
    where = cohort if not cohort.startswith("csv:") else "your-cohort.csv"
    return (f"*{sh.preset_label(preset)}* under this protocol is not run here: about "
            f"{estimate / 60:.0f} min of server CPU ({estimate:.0f} s estimated), over the "
            f"{budget:g} s one click may use on this shared server. Run it on your own "
            f"machine: `biomotion validate {where} --protocol {protocol} --preset {preset} "
            "--compare`")


def generator_label(preset: str) -> str:
    return f"generator, {preset} preset"


def instant_presets(protocol: str) -> list[str]:
    """The presets validated at once under ``protocol``: the sidebar's, but those slow
    under it (``SLOW_UNDER``)."""
    return [p for p in sh.INTERACTIVE_PRESETS if p not in SLOW_UNDER.get(protocol, {})]


def on_request_presets(protocol: str) -> list[str]:
    """The presets validated only when asked for: every one not run at once."""
    instant = instant_presets(protocol)
    return [p for p in bm.list_presets()["name"] if p not in instant]


def slow_reason(preset: str, protocol: str) -> str:
    return SLOW_UNDER.get(protocol, {}).get(preset) or SLOW.get(preset, "it may take minutes")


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


STORED = "val_stored"  # session key: presets whose shown run was stored, not computed now


def run(src: str, protocol: str, preset: str, pa: int, seed: int):
    """One preset's validation, with a progress bar while it runs; notes in the session
    whether it was a stored run (:func:`biomotion_app._shared.validation_run`)."""
    progress, done = progress_bar(f"Refitting the folds ({preset} preset)")
    res, stored = sh.validation_run(src, sh.N_SAMPLES, protocol, preset, pa, seed, progress)
    done()
    shown = st.session_state.setdefault(STORED, {})
    shown[preset] = stored
    return res


def stored_text(stored: dict[str, bool], preset_pcs: bool) -> str:
    """The caption saying which of the shown runs are stored results."""
    if not any(stored.values()):
        return ""
    names = ", ".join(p for p, s in stored.items() if s)
    why = (" A run is kept by what determines it (cohort, method, protocol and, for the "
           "PLS methods, the PCs each fold retains), so seeds that retain the same PCs share "
           "it." if preset_pcs else "")
    return (f"Stored result ({names}): computed once on this server or ahead of time "
            f"(`biomotion cache --warm`), not recomputed for you.{why}")


def comparison_section(reports: dict[str, dict], res, buttons=lambda: None) -> None:
    st.subheader("Every model beside every baseline, on the same folds")
    st.markdown(flat_text(res))
    sh.show_table(headline_table(reports).round(3), "validation_headline", "val_headline")
    st.caption("Means over the held-out observations' moving angle curves (RMSE, SEM and ICC "
               "per curve) and over the observations (ICC per observation, all angles, the "
               "paper's Fig. 4). RMSE is the accuracy figure; the SEM is the paper's (the "
               "error left after what the ICC counts as agreement: a curve wrong by a "
               "constant offset can have a small SEM). Baselines: the training rows' mean "
               "cycle; least squares on speed, on speed and its square (also on symmetrised "
               "strides); the nearest speeds; a ridge on every input; and the unpenalised "
               "fit on every input. Lower is better for RMSE and SEM, higher for ICC.")
    comparisons = comparison_table(reports)
    st.subheader("Is the difference real? Each comparison with its interval over runners")
    st.markdown(comparison_text(comparisons))
    sh.show_table(comparisons.round(3), "validation_comparisons", "val_comparisons")
    st.caption(f"RMSE ratio: the model's mean RMSE over the baseline's (below 1: lower). The "
               f"interval resamples the held-out runners ({bm.N_BOOTSTRAP} bootstrap "
               "resamples, paired: both models on the same runners); with a few runners a "
               "percentile interval is optimistic, so the sign test and the Wilcoxon test "
               "over the runners' own means are beside it. *better* or *worse* only where the "
               "interval excludes 1; otherwise *indistinguishable*.")
    st.info(observation_icc_text(reports))
    buttons()
    st.subheader("Per joint group")
    sh.show_table(group_table(reports).round(3), "validation_groups", "val_groups")
    st.caption("The moving curves of the hips, knees, ankles (and toes), trunk (pelvis to "
               "head) and arms (shoulder girdles to hands); empty where the cohort does not "
               "measure the group.")
    coverage = coverage_table(reports)
    st.subheader("Prediction bands: coverage on held-out runners")
    if coverage.empty:
        st.markdown("No model validated here has a prediction band (the PLS presets "
                    "predict the average runner only; the *mixed* preset has two).")
    else:
        st.markdown(coverage_text(coverage, res.protocol))
        sh.show_table(coverage.round(1), "validation_band_coverage", "val_coverage")
        st.caption("Pointwise band: % of the held-out runners' measured samples inside it; "
                   "whole-curve band: % of their curves wholly inside it. Both are "
                   "cross-validated residual bands, estimated inside each fold from that "
                   "fold's own leave-one-runner-out residuals, the runner as the unit. "
                   "Moving angles, with the 95 % interval over runners and the runners' "
                   "range, then every scored angle and each joint group. Targets: pointwise "
                   ">= 88 %, whole-curve 85-95 %.")
    st.subheader("Stride duration")
    durations = duration_table({p: r["duration"] for p, r in reports.items()})
    st.markdown(duration_text(durations))
    if not durations.empty:
        sh.show_table(durations.round(3), "validation_duration", "val_duration")
    if res.flat_variables:
        with st.expander(f"The {len(res.flat_variables)} flat curves, apart"):
            names = pd.DataFrame({"variable": list(res.flat_variables),
                                  "name": [bm.variable_name(v) for v in res.flat_variables]})
            sh.show_table(flat_table(reports).round(3), "validation_flat", "val_flat")
            sh.show_table(names, "flat_curves", "val_flat_names")


def coverage_text(coverage: pd.DataFrame, protocol: str) -> str:
    """One sentence per band: its coverage over the moving angles with the interval."""
    parts = [f"{row['model']}, {row['band']} band: **{row['moving']:.1f} %** "
             f"(95 % interval over runners {row['95 % interval, low']:.1f}-"
             f"{row['95 % interval, high']:.1f} %; runners {row['runners, min']:.0f}-"
             f"{row['runners, max']:.0f} %)" for row in coverage.to_dict("records")]
    note = ("" if protocol != "loo" else " Leaving one observation out, the model has seen "
            "the runner's other trials, so bands built for new runners cover more.")
    return "; ".join(parts) + "." + note


REQUESTED = "val_requested"  # session key: validation keys asked for with a button


def request(key: tuple) -> None:
    """Button callback: validate this key (an on-request preset) from the next run on."""
    st.session_state[REQUESTED] = st.session_state.get(REQUESTED, set()) | {key}


def requested_results(src: str, protocol: str, pa: int, seed: int) -> dict:
    """{preset: results} of the on-request presets asked for, now or before (on this
    server, with these settings)."""
    out = {}
    for preset in on_request_presets(protocol):
        key = sh.validation_key(src, sh.N_SAMPLES, protocol, preset, pa, seed)
        if key in st.session_state.get(REQUESTED, set()) or sh.validation_done(
                src, sh.N_SAMPLES, protocol, preset, pa, seed):
            out[preset] = run(src, protocol, preset, pa, seed)
    return out


def request_buttons(src: str, protocol: str, pa: int, seed: int, shown) -> None:
    """A button, and why it is one, for each on-request preset not shown yet; a preset
    whose estimate is over the click budget gets the reason and the offline command."""
    obs = sh.observations(src, sh.N_SAMPLES)[0]
    for preset in on_request_presets(protocol):
        if preset in shown:
            continue
        refused = refusal(preset, protocol, obs, src)
        if refused:
            st.caption(refused)
            continue
        key = sh.validation_key(src, sh.N_SAMPLES, protocol, preset, pa, seed)
        c1, c2 = st.columns([1, 2])
        c1.button(f"Validate the {preset} preset too", key=f"val_run_{preset}",
                  icon=":material/hourglass_top:", on_click=request, args=(key,))
        where = " under this protocol" if preset in sh.INTERACTIVE_PRESETS else ""
        c2.caption(f"*{sh.preset_label(preset)}*: not run at once{where}, because "
                   f"{slow_reason(preset, protocol)}.")


def detail_section(results: dict, reports: dict, obs) -> None:
    st.subheader("One model in detail")
    current = sh.model_settings()[0]
    presets = list(results)
    preset = st.selectbox("Model", presets, index=presets.index(current) if current in presets
                          else 0, key="val_model", format_func=generator_label)
    res, report = results[preset], reports[preset]
    st.code(report["summary"], language=None)
    with st.expander("Every metric, with its SD and percentiles (`res.stats()`)"):
        stats = report["stats"]
        sh.show_table(stats.assign(model=stats["model"].map(bm.VALIDATION_MODELS)),
                      "validation_stats", "val_stats")
    gen_obs = res.per_observation[res.per_observation["model"] == "generator"]
    moving = res.per_curve[(res.per_curve["model"] == "generator")
                           & (res.per_curve["kind"] == "angle") & res.per_curve["moving"]]
    c1, c2, c3 = st.columns(3)
    with c1:
        sh.show_figure(bm.fig_histogram(gen_obs["icc"], "ICC(2,1) per observation (Fig. 4)",
                                        "ICC (no unit)"), "icc_histogram", "val_icc")
    with c2:
        sh.show_figure(bm.fig_histogram(moving["sem"], "SEM per curve, moving angles (Fig. 5)",
                                        "SEM (deg)"), "sem_histogram", "val_sem")
    with c3:
        sh.show_figure(bm.fig_histogram(moving["rmse"], "RMSE per curve, moving angles",
                                        "RMSE (deg)"), "rmse_histogram", "val_rmse")
    st.info(icc_comparison(report["stats"]) + " The paper's ICC 0.91 and SEM 4.16 deg come "
            "from its own 18 runners under leave-one-observation-out: a different cohort and "
            "a weaker protocol, so they are not a score to beat.")
    st.subheader("Worst-predicted observations (by RMSE)")
    st.caption("rmse_deg: the mean RMSE of the observation's moving angle curves, in "
               "degrees; sem_mean: the mean of their SEMs (deg); icc: ICC(2,1) over the "
               "observation.")
    worst = report["worst"]
    sh.show_table(worst.head(10).round(3), "worst_predicted", "val_worst")
    measured_vs_predicted(res, obs, worst)


def measured_vs_predicted(res, obs, ranked: pd.DataFrame) -> None:
    st.subheader("Measured and predicted, side by side")
    order = ranked["observation"].astype(int).tolist()
    labels = {i: f"{i}: {obs.meta['subject'].iloc[i]} / {obs.meta['trial'].iloc[i]}"
              for i in order}
    i = st.selectbox("Observation (worst first)", order, format_func=labels.get,
                     key="val_obs")
    measured = obs.W[i]
    predicted = res.predictions["generator"][i]
    stride = float(sh.stride_seconds(obs.meta.iloc[[i]])[0])
    height = float(obs.meta["height_m"].iloc[i])
    motions = [bm.Motion(measured, stride / len(measured)),
               sh.synthesised_motion(predicted, stride, height,
                                     float(obs.meta["speed_m_s"].iloc[i]), obs.observed)]
    view = sh.runner_view("val")
    c1, c2 = st.columns(2)
    with c1:
        sh.show_figure(bm.fig_skeleton_animation(motions, labels=["measured", "predicted"],
                                                 height_m=height, figure_height=520, **view),
                       f"obs{i}_runners", "val_anim", png=False)
        st.caption("The measured runner keeps its measured root; the predicted one gets its "
                   "feet locked on the floor, as the generator writes it. " + sh.RUNNER_CAPTION)
    with c2:
        sh.show_figure(bm.fig_cycle_with_spread(predicted, CURVES, name="predicted",
                                                others={"measured": measured}),
                       f"obs{i}_curves", "val_curves")


def render() -> None:
    st.title("Validation")
    sh.cohort_caption()
    sh.guide(
        "Each fold refits the whole generator without the held-out runner, predicts their "
        "strides from age, sex, height, weight and speed, and scores them beside simple "
        "baselines fitted on the same rows (the mean cycle; least squares on speed, with its "
        "square; the nearest speeds; a ridge on every input): the mixed model, the paper's "
        "method and pls-runner, over the curves that move, per joint group, with the "
        "prediction bands' coverage and the stride duration.",
        "Read the comparisons: an RMSE ratio below 1 whose interval over runners stays below "
        "1 is a model that predicts runners it never saw better than that baseline; an "
        "interval across 1 means the two are indistinguishable on this cohort. Switch the "
        "protocol: leaving one *observation* out lets the model see the same runner's other "
        "speeds, leaving one *runner* out does not. Then open the worst observation.",
        "A high ICC per observation does not mean a good model: the mean cycle scores nearly "
        "the same (the note under the table). Judge by RMSE per curve (the error in degrees) "
        "against the strongest baseline, with its interval over runners, under "
        "leave-one-runner-out, which is what a new runner would get. The SEM is the paper's "
        "figure. Flat curves are kept apart: their small errors say little.")
    protocol = st.radio("Protocol", list(PROTOCOLS), format_func=PROTOCOLS.get,
                        key="val_protocol", horizontal=True)
    src = sh.source()
    _, pa, seed = sh.model_settings()
    obs = sh.observations(src, sh.N_SAMPLES)[0]
    st.session_state[STORED] = {}
    results = {p: run(src, protocol, p, pa, seed) for p in instant_presets(protocol)}
    results.update(requested_results(src, protocol, pa, seed))
    note = stored_text(st.session_state[STORED], any(not sh.settings_free(p) for p in results))
    if note:
        st.caption(note)
    reports = {p: sh.validation_report(src, sh.N_SAMPLES, protocol, p, pa, seed)
               for p in results}
    first = next(iter(results.values()))
    comparison_section(reports, first,
                       lambda: request_buttons(src, protocol, pa, seed, results))
    detail_section(results, reports, obs)


if __name__ == "__main__":
    sh.run_page(render)
