"""Parallel analysis page: observed vs random eigenvalues and the retained count (Fig. 2)."""

from __future__ import annotations

import pandas as pd
import streamlit as st

import biomotion as bm
from biomotion_app import _shared as sh
from biomotion_app._progress_cache import progress_bar

QUANTILES = (0.5, 0.9, 0.95, 0.99)


def settings() -> tuple[int, float, int]:
    """(iterations, quantile, seed) from a form, applied on 'Run'."""
    with st.form("pa_form"):
        c1, c2, c3 = st.columns(3)
        n_iter = c1.number_input("Iterations (random data sets)", 10, 10000, 1000, 10,
                                 key="pa_iter")
        q = c2.selectbox("Quantile", QUANTILES, index=2, key="pa_quantile",
                         help="0.95 as Hayton et al. recommend; 0.5 is the median, close to "
                              "Horn's original rule (the mean).")
        seed = c3.number_input("Seed", 0, 2**31 - 1, 0, 1, key="pa_seed")
        st.form_submit_button("Run")
    return int(n_iter), float(q), int(seed)


def sensitivity_text(table: pd.DataFrame) -> str:
    """What the settings do to the count on this cohort, read from the grid."""
    counts = sorted(set(table.to_numpy().ravel().tolist()))
    tried = (f"iterations {', '.join(map(str, table.index))} and quantiles "
             f"{', '.join(f'{q:g}' for q in table.columns)}")
    if len(counts) == 1:
        return (f"**On this cohort the count is {counts[0]} for every setting tried** "
                f"({tried}): changing the iterations or the quantile will not move it. The "
                "observed components stand far above or far below the random ones, so only "
                "the data move the count: try another cohort in the sidebar.")
    return (f"On this cohort the count moves between {counts[0]} and {counts[-1]} over {tried} "
            "(table below): the components near the cut are close to the random ones.")


def render() -> None:
    st.title("Parallel analysis")
    sh.cohort_caption()
    sh.guide(
        "Horn's parallel analysis keeps the leading PCs whose explained variance beats the "
        "chosen quantile of the same statistic on random data of the same size (observations "
        "x samples x variables). The green circles are the PCs kept: the paper's Fig. 2.",
        "Find where the observed curve crosses the random one: that is the count. Compare "
        "cohorts: a smaller cohort keeps fewer PCs.",
        "A setting that never moves the count is not a robustness check of the model, just of "
        "the cut: the sentence below says whether the settings move it on this cohort. In the "
        "paper's method the count also decides how many PCs the generator regresses on body "
        "and speed; the *mixed* model (the app's default) uses every PC.")
    src = sh.source()
    n_iter, q, seed = settings()
    grid = sh.parallel_sensitivity(src, sh.N_SAMPLES, seed)
    st.markdown(sensitivity_text(grid))
    progress, done = progress_bar("Random data sets")
    result = sh.parallel(src, sh.N_SAMPLES, n_iter, q, seed, progress)
    done()
    st.metric("Components retained", result.n_retained)
    fig = bm.fig_parallel_analysis(result.observed, result.random, result.n_retained,
                                   quantile=result.quantile, random_mean=result.random_mean,
                                   ylabel="explained-variance ratio (no unit)"
                                   if result.method == "covariance" else "eigenvalue (no unit)")
    sh.show_figure(fig, "parallel_analysis", "pa_fig")
    st.code(result.summary(), language=None)
    sh.show_table(result.to_frame(), "parallel_analysis", "pa_table", height=250)
    st.caption("Retained count for each number of iterations (rows) and quantile (columns), "
               f"seed {seed}:")
    sh.show_table(grid, "parallel_sensitivity", "pa_grid", index=True)


if __name__ == "__main__":
    sh.run_page(render)
