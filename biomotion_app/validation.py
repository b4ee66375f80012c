"""Validation page: the models beside their baselines over the moving curves, RMSE per joint
group, stride duration, then one model in detail (Figs. 4-5, worst cases).

Every model listed is validated on the same folds: the generator of each preset in
``_shared.INTERACTIVE_PRESETS`` at once, on every setting change; any other preset of
``bm.PRESETS`` on request (a button), since it may take minutes.  The baselines are the
library's (``bm.VALIDATION_MODELS``), scored in every run on the same folds.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import streamlit as st

import biomotion as bm
from biomotion_app import _shared as sh
from biomotion_app._progress_cache import progress_bar

PROTOCOLS = {"loso": "Leave one runner out (all of a runner's trials)",
             "loo": "Leave one observation out (the paper)"}
CURVES = ["RightUpperLeg.z", "RightLowerLeg.z", "RightFoot.z", "Pelvis.ty"]
#: (metric of ``ValidationResults.stats``, column heading) of the headline table.
HEADLINE = (("sem_per_curve_deg", "SEM (deg)"), ("rmse_per_curve_deg", "RMSE (deg)"),
            ("icc_per_curve", "ICC per curve"),
            ("icc_per_observation", "ICC per observation (Fig. 4, all angles)"))
FLAT = (("sem_per_curve_deg_flat", "SEM, flat curves (deg)"),
        ("rmse_per_curve_deg_flat", "RMSE, flat curves (deg)"),
        ("sem_per_curve_deg_all", "SEM, all angles (deg)"))
#: Why a preset is validated only on request (presets not listed get a general note).
SLOW = {"matched": "its parallel-analysis null is simulated from the data, so every fold "
                   "simulates it again (200 iterations, about a second per fold): roughly half "
                   "a minute leaving one runner out, several minutes leaving one observation "
                   "out on the simulated lab"}


def generator_label(preset: str) -> str:
    return f"generator, {preset} preset"


def on_request_presets() -> list[str]:
    """The presets validated only when asked for: every one not run at once."""
    return [p for p in bm.list_presets()["name"] if p not in sh.INTERACTIVE_PRESETS]


def _models(stats: dict[str, pd.DataFrame]):
    """(label, stats table, model name) of each row: every preset's generator, then the
    baselines of the first run (every run scores them on the same folds)."""
    first = next(iter(stats.values()))
    rows = [(generator_label(p), table, "generator") for p, table in stats.items()]
    return rows + [(label, first, m) for m, label in bm.VALIDATION_MODELS.items()
                   if m != "generator"]


def model_table(stats: dict[str, pd.DataFrame], metrics) -> pd.DataFrame:
    """Mean of each (metric, heading) for every model row of :func:`_models`."""
    rows = []
    for label, table, model in _models(stats):
        means = table.set_index(["metric", "model"])["mean"]
        rows.append({"model": label, **{head: means.get((key, model), np.nan)
                                        for key, head in metrics}})
    return pd.DataFrame(rows)


def headline_table(stats: dict[str, pd.DataFrame]) -> pd.DataFrame:
    """The headline over moving curves and the RMSE per joint group, one row per model."""
    groups = tuple((f"rmse_deg_{g}", f"RMSE {g} (deg)") for g in bm.JOINT_GROUPS)
    return model_table(stats, HEADLINE + groups)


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


def run(src: str, protocol: str, preset: str, pa: int, seed: int):
    """One preset's validation, with a progress bar while it runs."""
    progress, done = progress_bar(f"Refitting the folds ({preset} preset)")
    res = sh.validation(src, sh.N_SAMPLES, protocol, preset, pa, seed, progress)
    done()
    return res


def comparison_section(reports: dict[str, dict], res, buttons=lambda: None) -> None:
    st.subheader("Every model on the same folds: moving curves")
    st.markdown(flat_text(res))
    stats = {p: r["stats"] for p, r in reports.items()}
    sh.show_table(headline_table(stats).round(3), "validation_headline", "val_headline")
    st.caption("Means over the held-out observations' moving angle curves (SEM, RMSE, ICC "
               "per curve) and over the observations (ICC per observation, all angles, the "
               "paper's Fig. 4). RMSE per joint group: the moving curves of the hips, knees, "
               "ankles (and toes), trunk (pelvis to head) and arms. Lower is better for SEM "
               "and RMSE.")
    buttons()
    st.subheader("Stride duration")
    durations = duration_table({p: r["duration"] for p, r in reports.items()})
    st.markdown(duration_text(durations))
    if not durations.empty:
        sh.show_table(durations.round(3), "validation_duration", "val_duration")
    if res.flat_variables:
        with st.expander(f"The {len(res.flat_variables)} flat curves, apart"):
            names = pd.DataFrame({"variable": list(res.flat_variables),
                                  "name": [bm.variable_name(v) for v in res.flat_variables]})
            sh.show_table(model_table(stats, FLAT).round(3), "validation_flat", "val_flat")
            sh.show_table(names, "flat_curves", "val_flat_names")


REQUESTED = "val_requested"  # session key: validation keys asked for with a button


def request(key: tuple) -> None:
    """Button callback: validate this key (an on-request preset) from the next run on."""
    st.session_state[REQUESTED] = st.session_state.get(REQUESTED, set()) | {key}


def requested_results(src: str, protocol: str, pa: int, seed: int) -> dict:
    """{preset: results} of the on-request presets asked for, now or before (on this
    server, with these settings)."""
    out = {}
    for preset in on_request_presets():
        key = sh.validation_key(src, sh.N_SAMPLES, protocol, preset, pa, seed)
        if key in st.session_state.get(REQUESTED, set()) or sh.validation_done(*key):
            out[preset] = run(src, protocol, preset, pa, seed)
    return out


def request_buttons(src: str, protocol: str, pa: int, seed: int, shown) -> None:
    """A button, and why it is one, for each on-request preset not shown yet."""
    for preset in on_request_presets():
        if preset in shown:
            continue
        key = sh.validation_key(src, sh.N_SAMPLES, protocol, preset, pa, seed)
        c1, c2 = st.columns([1, 2])
        c1.button(f"Validate the {preset} preset too", key=f"val_run_{preset}",
                  icon=":material/hourglass_top:", on_click=request, args=(key,))
        c2.caption(f"*{sh.preset_label(preset)}*: not run at once, because "
                   f"{SLOW.get(preset, 'it may take minutes')}.")


def detail_section(src: str, protocol: str, pa: int, seed: int, presets: list[str],
                   results: dict, obs) -> None:
    st.subheader("One model in detail")
    current = sh.model_settings()[0]
    preset = st.selectbox("Model", presets, index=presets.index(current) if current in presets
                          else 0, key="val_model", format_func=generator_label)
    res = results[preset]
    report = sh.validation_report(src, sh.N_SAMPLES, protocol, preset, pa, seed)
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
                   "root from contact, as the generator writes it. " + sh.RUNNER_CAPTION)
    with c2:
        sh.show_figure(bm.fig_cycle_with_spread(predicted, CURVES, name="predicted",
                                                others={"measured": measured}),
                       f"obs{i}_curves", "val_curves")


def render() -> None:
    st.title("Validation")
    sh.cohort_caption()
    sh.guide(
        "Each fold refits the whole generator (PCA, parallel analysis, PLS, gender model) "
        "without the held-out data, predicts it from its age, sex, height, weight and speed, "
        "and scores the prediction beside two baselines fitted on the same rows: for the "
        "paper's method and the default, over the curves that move, per joint group, and "
        "for the stride duration.",
        "Switch the protocol: leaving one *observation* out lets the model see the same "
        "runner's other speeds, leaving one *runner* out does not. Compare the paper's "
        "method with the default, then open the worst observation and compare its measured "
        "and predicted curves.",
        "A high ICC does not mean a good model: the mean cycle scores nearly the same (see "
        "beside the histograms). Judge by RMSE against the baselines, joint by joint, and by "
        "leave-one-runner-out, which is what a new runner would get. Flat curves are kept "
        "apart: their small errors say little.")
    protocol = st.radio("Protocol", list(PROTOCOLS), format_func=PROTOCOLS.get,
                        key="val_protocol", horizontal=True)
    src = sh.source()
    _, pa, seed = sh.model_settings()
    obs = sh.observations(src, sh.N_SAMPLES)[0]
    results = {p: run(src, protocol, p, pa, seed) for p in sh.INTERACTIVE_PRESETS}
    results.update(requested_results(src, protocol, pa, seed))
    reports = {p: sh.validation_report(src, sh.N_SAMPLES, protocol, p, pa, seed)
               for p in results}
    first = results[sh.INTERACTIVE_PRESETS[0]]
    comparison_section(reports, first,
                       lambda: request_buttons(src, protocol, pa, seed, results))
    detail_section(src, protocol, pa, seed, list(results), results, obs)


if __name__ == "__main__":
    sh.run_page(render)
