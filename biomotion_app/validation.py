"""Validation page: ICC per observation and SEM per curve (Figs. 4-5), baselines, worst cases."""

from __future__ import annotations

import pandas as pd
import streamlit as st

import biomotion as bm
from biomotion_app import _shared as sh
from biomotion_app._progress_cache import progress_bar

PROTOCOLS = {"loso": "Leave one runner out (all of a runner's trials)",
             "loo": "Leave one observation out (the paper)"}
CURVES = ["RightUpperLeg.z", "RightLowerLeg.z", "RightFoot.z", "Pelvis.ty"]


def icc_comparison(stats: pd.DataFrame) -> str:
    """One sentence: the mean cycle's ICC beside the model's, read from this run."""
    stats = stats.set_index(["metric", "model"])
    icc = {m: stats.loc[("icc_per_observation", m), "mean"] for m in ("generator", "mean_cycle")}
    sem = {m: stats.loc[("sem_per_curve_deg", m), "mean"] for m in ("generator", "mean_cycle")}
    return (f"The **mean cycle** (the same curve for everybody, no model at all) scores a mean "
            f"ICC of **{icc['mean_cycle']:.3f}** on the same folds, against "
            f"**{icc['generator']:.3f}** for the model: an ICC over a whole observation is "
            "dominated by the shape every runner shares, so it can hardly tell the two apart. "
            f"The SEM separates them better ({sem['generator']:.2f} deg for the model, "
            f"{sem['mean_cycle']:.2f} deg for the mean cycle).")


def results_section(res, report: dict, obs) -> None:
    st.code(report["summary"], language=None)
    stats = report["stats"]
    shown = stats.assign(model=stats["model"].map(bm.VALIDATION_MODELS))
    st.subheader("The model beside its baselines")
    sh.show_table(shown, "validation_stats", "val_stats")
    gen_obs = res.per_observation[res.per_observation["model"] == "generator"]
    gen_curve = res.per_curve[(res.per_curve["model"] == "generator")
                              & (res.per_curve["kind"] == "angle")]
    c1, c2 = st.columns(2)
    with c1:
        sh.show_figure(bm.fig_histogram(gen_obs["icc"], "ICC(2,1) per observation (Fig. 4)",
                                        "ICC (no unit)"), "icc_histogram", "val_icc")
    with c2:
        sh.show_figure(bm.fig_histogram(gen_curve["sem"], "SEM per curve, angles (Fig. 5)",
                                        "SEM (deg)"), "sem_histogram", "val_sem")
    st.info(icc_comparison(stats) + " The paper's ICC 0.91 and SEM 4.16 deg come from its own "
            "18 runners under leave-one-observation-out: a different cohort and a weaker "
            "protocol, so they are not a score to beat.")
    st.subheader("Worst-predicted observations (by RMSE)")
    st.caption("rmse_deg: the mean RMSE of the observation's angle curves, in degrees; "
               "sem_mean: the mean of their SEMs (deg); icc: ICC(2,1) over the observation.")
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
    motions = [bm.Motion(w, stride / len(w)) for w in (measured, predicted)]
    view = sh.runner_view("val")
    c1, c2 = st.columns(2)
    with c1:
        sh.show_figure(bm.fig_skeleton_animation(motions, labels=["measured", "predicted"],
                                                 height_m=height, figure_height=520, **view),
                       f"obs{i}_runners", "val_anim", png=False)
        st.caption(sh.RUNNER_CAPTION)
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
        "and scores the prediction beside two baselines fitted on the same rows.",
        "Switch the protocol: leaving one *observation* out lets the model see the same "
        "runner's other speeds, leaving one *runner* out does not. Then open the worst "
        "observation and compare its measured and predicted curves.",
        "A high ICC does not mean a good model: the mean cycle scores nearly the same (see "
        "beside the histograms). Judge by SEM and RMSE against the baselines, and by "
        "leave-one-runner-out, which is what a new runner would get.")
    protocol = st.radio("Protocol", list(PROTOCOLS), format_func=PROTOCOLS.get,
                        key="val_protocol", horizontal=True)
    src = sh.source()
    pa, seed = sh.model_settings()
    obs = sh.observations(src, sh.N_SAMPLES)[0]
    progress, done = progress_bar("Refitting the folds")
    res = sh.validation(src, sh.N_SAMPLES, protocol, pa, seed, progress)
    done()
    results_section(res, sh.validation_report(src, sh.N_SAMPLES, protocol, pa, seed), obs)


if __name__ == "__main__":
    sh.run_page(render)
