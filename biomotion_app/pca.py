"""PCA explorer: explained variance, PC-score sliders driving a runner, each PC's effect."""

from __future__ import annotations

import numpy as np
import streamlit as st

import biomotion as bm
from biomotion_app import _shared as sh

N_SLIDERS = 5
CURVES = ["RightUpperLeg.z", "RightLowerLeg.z", "RightFoot.z", "Pelvis.ty"]


def score_sliders(n: int) -> np.ndarray:
    """One slider per PC (in SD units); returns the chosen values, shape (n,)."""
    cols = st.columns(n)
    return np.array([cols[k].slider(f"PC{k + 1} (SD)", -3.0, 3.0, 0.0, 0.1, key=f"pca_s{k}")
                     for k in range(n)])


def cycle_motion(values: np.ndarray, body: dict) -> bm.Motion:
    """A reconstructed stride (N, 72) as a looping Motion of N frames over one stride, its
    feet locked on the floor as the generator writes it (``body``: the cohort's mean stride
    duration, height and speed, and its observed variables)."""
    return sh.synthesised_motion(values, body["stride_s"], body["height_m"],
                                 body["speed_m_s"], body["observed"])


def components_text(obs, pca, kept: int) -> str:
    """How the PCA's components relate to the ones the generator keeps, from this cohort."""
    ratio = pca.explained_variance_ratio_
    why = (" (one fewer than the observations: centring the data uses up one)"
           if pca.n_components_ == obs.n_observations - 1 else "")
    return (f"W has {obs.n_observations} observations x {obs.n_samples} samples x 72 "
            f"variables. The PCA finds **{pca.n_components_} components**{why}, ordered by "
            f"the variance they explain. Parallel analysis keeps the first **{kept}**, which explain "
            f"**{100 * ratio[:kept].sum():.1f} %** of the variance; the other "
            f"{pca.n_components_ - kept} share the remaining {100 * ratio[kept:].sum():.1f} % "
            "and are no larger than in random data of the same size (see *Parallel analysis*). "
            "The dashed line marks the cut. Scores are in SD units of each PC across the cohort.")


def render() -> None:
    st.title("PCA explorer")
    sh.cohort_caption()
    sh.guide(
        "Every stride is the mean runner w0 plus a weighted sum of principal components "
        "(PCs). The sliders set the weights (scores) of the first five; the runner and its "
        "curves follow. Below, one PC at a time at mean - k SD, mean and mean + k SD, and "
        "what its scores correlate with.",
        "Move PC1 from -3 to +3 and watch the knee and the arms: what does it change? Find "
        "the PC that correlates most with speed (the table below), and look at it from the "
        "side view.",
        "A PC is a statistical direction, not an anatomical one: one PC can move many joints "
        "at once, and its sign is arbitrary. About 1 stride in 20 lies beyond 2 SD on a PC "
        "with normal scores, and almost none beyond 3 SD: out there a runner is rarer than "
        "any in the cohort, and may look impossible.")
    src = sh.source()
    obs = sh.observations(src, sh.N_SAMPLES)[0]
    pca = sh.full_pca(src, sh.N_SAMPLES)
    gen = sh.current_generator()
    kept = gen.n_components_
    st.markdown(components_text(obs, pca, kept))
    if not gen.step5_.per_pc:
        st.caption(f"The model in use (*{sh.model_settings()[0]}*) predicts from every "
                   "component, not only the kept ones (truncating did not help on runners it "
                   "never saw): the cut shown is the paper's step 4, which its *paper* and "
                   "*pls-runner* presets use.")
    sh.show_figure(bm.fig_explained_variance(pca.explained_variance_ratio_, n_retained=kept),
                   "explained_variance", "pca_ev")
    body = {"stride_s": float(sh.stride_seconds(obs.meta).mean()),
            "height_m": float(obs.meta["height_m"].mean()),
            "speed_m_s": float(obs.meta["speed_m_s"].astype(float).median()),
            "observed": obs.observed}

    st.subheader("Move the first PC scores")
    view = sh.runner_view("pca")
    scrub(src, pca, body, view)
    pc_effect(src, pca, body, view, kept)


# Fragments: a slider move reruns only its own section, as in the browser.
@sh.fragment
def scrub(src: str, pca, body: dict, view: dict) -> None:
    n = min(N_SLIDERS, pca.n_components_)
    s = score_sliders(n)
    w = pca.inverse_transform(s * np.sqrt(pca.explained_variance_[:n]))[0]
    left, right = st.columns([3, 2])
    with left:
        fig = bm.fig_skeleton_animation(cycle_motion(w, body), height_m=body["height_m"],
                                        title="w0 + sum(score x SD x V)", **view)
        sh.show_figure(fig, "pca_runner", "pca_runner", png=False)
        st.caption(sh.RUNNER_CAPTION)
    with right:
        mean, spread_sd = sh.spread(src, sh.N_SAMPLES)
        variables = st.multiselect("Curves", bm.VARIABLES, default=CURVES, key="pca_curves",
                                   format_func=sh.variable_option)
        if variables:
            sh.show_figure(bm.fig_cycle_with_spread(w, variables, mean, spread_sd,
                                                    name="scrubbed", n_cols=1),
                           "pca_curves", "pca_curves")


@sh.fragment
def pc_effect(src: str, pca, body: dict, view: dict, kept: int) -> None:
    st.subheader("One PC at a time: mean - k SD, mean, mean + k SD")
    c0, c1 = st.columns(2)
    pc = c0.selectbox("Principal component", list(range(1, min(10, pca.n_components_) + 1)),
                      key="pca_pc", format_func=lambda k: f"PC{k}" + (" (kept)" if k <= kept
                                                                      else " (not kept)"))
    k = c1.slider("k (SD)", 0.5, 3.0, 2.0, 0.5, key="pca_k")
    step = np.zeros((3, pc))
    step[:, pc - 1] = np.array([-k, 0.0, k]) * np.sqrt(pca.explained_variance_[pc - 1])
    cycles = pca.inverse_transform(step)
    share = 100 * pca.explained_variance_ratio_[pc - 1]
    fig = bm.fig_skeleton_animation([cycle_motion(c, body) for c in cycles],
                                    labels=[f"-{k:g} SD", "mean", f"+{k:g} SD"],
                                    height_m=body["height_m"], figure_height=520,
                                    title=f"PC{pc}: {share:.1f} % of the variance", **view)
    sh.show_figure(fig, f"pc{pc}_effect", "pca_effect", png=False)
    st.write(f"What PC{pc} correlates with (Pearson r of the scores with each input):")
    corr = sh.score_correlations(src, sh.N_SAMPLES, min(10, pca.n_components_))
    sh.show_table(corr.round(3), "pc_correlations", "pca_corr", index=True)


if __name__ == "__main__":
    sh.run_page(render)
