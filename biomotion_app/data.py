"""Data page: the cohort's participants and trials, Fig. 1, stride detection, cleaning."""

from __future__ import annotations

import pandas as pd
import streamlit as st

import biomotion as bm
from biomotion_app import _shared as sh
from biomotion_app._markdown import literal

KEY_VARIABLES = ("RightUpperLeg.z", "RightLowerLeg.z", "RightFoot.z", "Pelvis.ty",
                 "RightUpperArm.z", "Pelvis.z")


def report_frame(report) -> pd.DataFrame:
    """The cleaning report as a table (one row per trial)."""
    table = getattr(report, "table", None)
    if not isinstance(table, pd.DataFrame):
        raise ValueError(f"cannot tabulate the cleaning report {type(report).__name__}")
    return table


def observation_labels(meta: pd.DataFrame) -> list[str]:
    return [f"{i}: {s} / {t}" for i, (s, t) in enumerate(zip(meta["subject"], meta["trial"]))]


def curves_section(src: str, obs) -> None:
    st.subheader("Joint angles against % of the stride (paper's Fig. 1)")
    c1, c2 = st.columns([1, 2])
    variable = c1.selectbox("Variable", bm.VARIABLES, key="data_variable",
                            index=bm.VARIABLES.index("RightLowerLeg.z"),
                            format_func=sh.variable_option)
    labels = observation_labels(obs.meta)
    chosen = c2.multiselect("Observations (empty: all)", labels, key="data_rows",
                            max_selections=200)
    rows = [labels.index(x) for x in chosen] or None
    sh.show_figure(bm.fig_angle_curves(obs, variable, rows=rows), f"curves_{variable}",
                   "data_curves")


def trial_section(src: str) -> None:
    st.subheader("A raw trial: foot strikes, candidate strides and the chosen one (step 1)")
    if not sh.trials_on_disk(src) and not st.toggle(
            "Load the raw trials", key="data_load_raw",
            help="The simulated lab's BVH trials (about 80 MB) are generated once on this "
                 "machine, in about 10 s; the analysis pages use the bundled strides."):
        st.caption("The raw trials of this cohort are not on this machine yet.")
        return
    table = sh.cohort_table(src)
    labels = [f"{i}: {s} / {t}" for i, (s, t) in enumerate(zip(table["subject"],
                                                                 table["trial"]))]
    c1, c2 = st.columns([2, 1])
    pick = c1.selectbox("Trial", labels, key="data_trial")
    variable = c2.selectbox("Variable", bm.VARIABLES, key="data_trial_variable",
                            index=bm.VARIABLES.index("RightFoot.z"),
                            format_func=sh.variable_option)
    index = labels.index(pick)
    loaded, analysis, problem = sh.trial(src, index)
    if not isinstance(loaded, bm.Motion):
        st.info("This cohort ships time-normalised strides (no raw trial to segment); "
                f"{getattr(loaded, 'n_strides', '?')} stride(s) in this file.")
        return
    if analysis is None:
        st.warning(f"No stride could be taken from this trial: {literal(problem)}")
        sh.show_figure(bm.fig_strides(loaded, [], None, variable), "trial", "data_trial_fig")
        return
    fig = bm.fig_strides(loaded, analysis.strikes.right_s, analysis.candidates, variable,
                         left_strikes_s=analysis.strikes.left_s)
    sh.show_figure(fig, f"trial_{index}", "data_trial_fig")
    st.write(f"**Chosen stride:** {literal(analysis.reason)}.")
    sh.show_table(analysis.candidates, f"candidates_{index}", "data_candidates")


def render() -> None:
    st.title("Data")
    sh.cohort_caption()
    sh.guide(
        "The cohort's runners and trials; every kept observation (one stride, 50 samples of "
        "72 joint angles and pelvis displacements) against % of the stride, as in the "
        "paper's Fig. 1; one raw trial with its foot strikes and the stride chosen from it; "
        "and what the cleaning kept, rejected and why.",
        "Pick the right knee (curves coloured by sex): do women and men differ? Open a raw "
        "trial and check that the chosen stride sits in the steady part. Find a rejected "
        "trial in the cleaning report and read its reason.",
        "Signs follow the model's frame, not the clinic: knee flexion is *negative* here. "
        "The simulated lab is simulated (its truth is known); BMC-RIC and Hamner are real. "
        "Normalisation aligns the right foot strike only: other events still vary in phase.")
    src = sh.source()
    table = sh.cohort_table(src)
    st.subheader("Participants and trials")
    c1, c2, c3 = st.columns(3)
    c1.metric("Participants", int(table["subject"].nunique()))
    c2.metric("Trials", len(table))
    obs, report = sh.observations(src, sh.N_SAMPLES)
    c3.metric("Observations kept", obs.n_observations)
    sh.show_table(table, "cohort", "data_cohort", height=250)
    curves_section(src, obs)
    trial_section(src)
    st.subheader("Cleaning report (step 3: offsets, heading, range of motion)")
    frame = report_frame(report)
    if "status" in frame.columns:
        counts = frame["status"].value_counts()
        st.write(", ".join(f"**{n}** {literal(s)}" for s, n in counts.items()))
        bad = frame[frame["status"] != "kept"]
        if len(bad):
            st.warning(f"{len(bad)} trial(s) not used; the reasons are in the table.")
    sh.show_table(frame, "cleaning_report", "data_report", height=300)


if __name__ == "__main__":
    sh.run_page(render)
