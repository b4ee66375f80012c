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

import streamlit as st

import biomotion as bm
from biomotion_app import _shared as sh
from biomotion_app._progress_cache import progress_bar
from biomotion_app._validation_content import generator_label, page_content, played_prediction

PROTOCOLS = {"loso": "Leave one runner out (all of a runner's trials): the headline",
             "loo": "Leave one observation out (the paper)"}
CURVES = ["RightUpperLeg.z", "RightLowerLeg.z", "RightFoot.z", "Pelvis.ty"]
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


def instant_presets(protocol: str) -> list[str]:
    """The presets validated at once under ``protocol``: the sidebar's, but those slow
    under it (``SLOW_UNDER``)."""
    return [p for p in sh.INTERACTIVE_PRESETS if p not in SLOW_UNDER.get(protocol, {})]


def on_request_presets(protocol: str) -> list[str]:
    """The presets validated only when asked for: every one not run at once."""
    instant = instant_presets(protocol)
    return [p for p in sh.preset_descriptions() if p not in instant]  # bm.list_presets order


def slow_reason(preset: str, protocol: str) -> str:
    return SLOW_UNDER.get(protocol, {}).get(preset) or SLOW.get(preset, "it may take minutes")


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


def comparison_section(content: dict, buttons=lambda: None) -> None:
    """Every model beside every baseline, the comparisons, joint groups, bands and stride
    duration, drawn from the runs' :func:`_validation_content.page_content`."""
    st.subheader("Every model beside every baseline, on the same folds")
    st.markdown(content["flat_text"])
    sh.show_table(content["headline"], "validation_headline", "val_headline")
    st.caption("Means over the held-out observations' moving angle curves (RMSE, SEM and ICC "
               "per curve) and over the observations (ICC per observation, all angles, the "
               "paper's Fig. 4). RMSE is the accuracy figure; the SEM is the paper's (the "
               "error left after what the ICC counts as agreement: a curve wrong by a "
               "constant offset can have a small SEM). Baselines: the training rows' mean "
               "cycle; least squares on speed, on speed and its square (also on symmetrised "
               "strides); the nearest speeds; a ridge on every input; and the unpenalised "
               "fit on every input. Lower is better for RMSE and SEM, higher for ICC.")
    st.subheader("Is the difference real? Each comparison with its interval over runners")
    st.markdown(content["comparison_text"])
    sh.show_table(content["comparisons"], "validation_comparisons", "val_comparisons")
    st.caption(f"RMSE ratio: the model's mean RMSE over the baseline's (below 1: lower). The "
               f"interval resamples the held-out runners ({bm.N_BOOTSTRAP} bootstrap "
               "resamples, paired: both models on the same runners); with a few runners a "
               "percentile interval is optimistic, so the sign test and the Wilcoxon test "
               "over the runners' own means are beside it. *better* or *worse* only where the "
               "interval excludes 1; otherwise *indistinguishable*.")
    st.info(content["observation_icc_text"])
    buttons()
    st.subheader("Per joint group")
    sh.show_table(content["groups"], "validation_groups", "val_groups")
    st.caption("The moving curves of the hips, knees, ankles (and toes), trunk (pelvis to "
               "head) and arms (shoulder girdles to hands); empty where the cohort does not "
               "measure the group.")
    st.subheader("Prediction bands: coverage on held-out runners")
    if content["coverage"].empty:
        st.markdown("No model validated here has a prediction band (the PLS presets "
                    "predict the average runner only; the *mixed* preset has two).")
    else:
        st.markdown(content["coverage_text"])
        sh.show_table(content["coverage"], "validation_band_coverage", "val_coverage")
        st.caption("Pointwise band: % of the held-out runners' measured samples inside it; "
                   "whole-curve band: % of their curves wholly inside it. Both are "
                   "cross-validated residual bands, estimated inside each fold from that "
                   "fold's own leave-one-runner-out residuals, the runner as the unit. "
                   "Moving angles, with the 95 % interval over runners and the runners' "
                   "range, then every scored angle and each joint group. Targets: pointwise "
                   ">= 88 %, whole-curve 85-95 %.")
    st.subheader("Stride duration")
    st.markdown(content["duration_text"])
    if not content["durations"].empty:
        sh.show_table(content["durations"], "validation_duration", "val_duration")
    names = content["flat_names"]
    if len(names):
        with st.expander(f"The {len(names)} flat curves, apart"):
            sh.show_table(content["flat"], "validation_flat", "val_flat")
            sh.show_table(names, "flat_curves", "val_flat_names")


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


def detail_section(content: dict, results: dict, runs: dict[str, tuple], obs) -> None:
    """One model in detail: its summary, every metric, Figs. 4-5, its worst observations
    and one of them measured beside predicted."""
    st.subheader("One model in detail")
    current = sh.model_settings()[0]
    presets = list(runs)
    preset = st.selectbox("Model", presets, index=presets.index(current) if current in presets
                          else 0, key="val_model", format_func=generator_label)
    detail = content["detail"][preset]
    st.code(detail["summary"], language=None)
    with st.expander("Every metric, with its SD and percentiles (`res.stats()`)"):
        sh.show_table(detail["stats"], "validation_stats", "val_stats")
    c1, c2, c3 = st.columns(3)
    with c1:
        sh.show_figure(bm.fig_histogram(detail["icc"], "ICC(2,1) per observation (Fig. 4)",
                                        "ICC (no unit)"), "icc_histogram", "val_icc")
    with c2:
        sh.show_figure(bm.fig_histogram(detail["sem"], "SEM per curve, moving angles (Fig. 5)",
                                        "SEM (deg)"), "sem_histogram", "val_sem")
    with c3:
        sh.show_figure(bm.fig_histogram(detail["rmse"], "RMSE per curve, moving angles",
                                        "RMSE (deg)"), "rmse_histogram", "val_rmse")
    st.info(detail["icc_text"] + " The paper's ICC 0.91 and SEM 4.16 deg come "
            "from its own 18 runners under leave-one-observation-out: a different cohort and "
            "a weaker protocol, so they are not a score to beat.")
    st.subheader("Worst-predicted observations (by RMSE)")
    st.caption("rmse_deg: the mean RMSE of the observation's moving angle curves, in "
               "degrees; sem_mean: the mean of their SEMs (deg); icc: ICC(2,1) over the "
               "observation.")
    sh.show_table(detail["worst"], "worst_predicted", "val_worst")
    measured_vs_predicted(results[preset], runs[preset], obs, detail["order"],
                          content["observations"])


def measured_vs_predicted(res, args: tuple, obs, order: list[int],
                          labels: dict[int, str]) -> None:
    """One observation of the run ``res`` (of the settings ``args``; worst first in
    ``order``), measured and predicted: the two runners, and the curves."""
    st.subheader("Measured and predicted, side by side")
    i = st.selectbox("Observation (worst first)", order, format_func=labels.get,
                     key="val_obs")
    measured = obs.W[i]
    stride = float(sh.stride_seconds(obs.meta.iloc[[i]])[0])
    height = float(obs.meta["height_m"].iloc[i])
    predicted = res.predictions["generator"][i]
    motions = [bm.Motion(measured, stride / len(measured)), played_prediction(args, i, stride)]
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
    runs = {p: (src, sh.N_SAMPLES, protocol, p, pa, seed) for p in results}
    content = page_content(runs)
    comparison_section(content, lambda: request_buttons(src, protocol, pa, seed, results))
    detail_section(content, results, runs, obs)


if __name__ == "__main__":
    sh.run_page(render)
