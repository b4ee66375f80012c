"""Real or synthetic? A point-light quiz: a measured stride beside a sampled individual's.

In the spirit of biological-motion perception studies (Johansson 1973): people
recognise a runner from 15 moving dots, and can often tell a real one from a
synthetic one.  The synthetic stride is a sampled individual (a style of its
own added to the prediction) for the same runner's age, sex, height, weight
and speed, from a model fitted without that runner (leave one runner out),
so neither the average shape nor the runner itself gives the answer away;
both strides get their root translation from the same derivation (stance
foot planted, ballistic flight), so the root does not either.  The score is
what people make of the model's realism: near 50 % (chance) the two cannot
be told apart, and the page gives the one-sided binomial p-value of the score
against guessing.  An optional class code pools a class's guesses on the
server (``_class_tally``), so a teacher can show the class's score.
"""

from __future__ import annotations

import numpy as np
import streamlit as st
from scipy import stats

import biomotion as bm
from biomotion_app import _shared as sh
from biomotion_app._class_tally import class_code, server_tally
from biomotion_app._markdown import literal
from biomotion_app._progress_cache import progress_bar

ROUND = "quiz_round"  # session key: {"source", "observation", "real": 0 or 1, "guess"}
SCORE = "quiz_score"  # session key: {"right": int, "total": int}
CLASS = "quiz_class"  # widget key: the class code typed (optional)
SIDES = ("A", "B")
#: The chance of a right guess when the two strides cannot be told apart.
CHANCE = 0.5
CURVES = ["RightUpperLeg.z", "RightLowerLeg.z", "RightFoot.z", "RightUpperArm.z"]
#: What a cohort must observe for its point lights to move like a person: the
#: sagittal angles of both hips, knees, ankles, shoulders and elbows.
LIMBS = tuple(f"{side}{part}.z" for side in ("Right", "Left")
              for part in ("UpperLeg", "LowerLeg", "Foot", "UpperArm", "ForeArm"))


def full_body(observed) -> bool:
    """Whether a cohort's observed variables (72,) include every angle of :data:`LIMBS`."""
    return all(observed[bm.VARIABLES.index(v)] for v in LIMBS)


def new_round(src: str, n_observations: int) -> None:
    """Draw an observation and which side shows the real stride (also a button callback)."""
    rng = np.random.default_rng()
    st.session_state[ROUND] = {"source": src, "observation": int(rng.integers(n_observations)),
                               "real": int(rng.integers(2)), "guess": None}


def guess(side: int) -> None:
    """Button callback: score a guess once per round, and in the class tally when a
    valid class code is typed."""
    current = st.session_state[ROUND]
    if current["guess"] is not None:
        return
    current["guess"] = side
    right = side == current["real"]
    score = st.session_state.setdefault(SCORE, {"right": 0, "total": 0})
    score["total"] += 1
    score["right"] += int(right)
    try:
        code = class_code(st.session_state.get(CLASS))
    except ValueError:
        code = None  # the page shows why; the guess counts for the session only
    if code:
        server_tally().add(code, right)  # a full code counts no more; the page says so


def p_value(right: int, total: int) -> float:
    """One-sided binomial p-value: the chance of ``right`` or more of ``total`` by guessing."""
    return float(stats.binomtest(right, total, CHANCE, alternative="greater").pvalue)


def score_text(score: dict) -> str:
    """``"7 of 10 (70 %), p = 0.17"``: the score and its p-value against chance."""
    if not score["total"]:
        return "no guess yet"
    return (f"{score['right']} of {score['total']} ({100 * score['right'] / score['total']:.0f} %), "
            f"p = {p_value(score['right'], score['total']):.2g}")


def class_panel() -> str | None:
    """The class-code box and the class's pooled score; the valid code, or None."""
    typed = st.text_input("Class code (optional)", key=CLASS, max_chars=24,
                          help="Your teacher's code: your guesses (right or not, nothing "
                               "else) are added to the class's score on this server.")
    try:
        code = class_code(typed)
    except ValueError as exc:
        st.error(literal(str(exc)))  # it quotes what was typed
        return None
    if code:
        tally = server_tally().counts(code)
        c1, c2 = st.columns([3, 1])
        c1.metric(f"Class {code}", score_text(tally))
        c2.button("Refresh", key="quiz_class_refresh")
        if tally["total"] >= bm.LIMITS["class_guesses"][1]:
            st.info(f"The class {code} has {tally['total']} guesses, the most one code counts; "
                    "new guesses count for your own score only.")
    return code


def render() -> None:
    st.title("Real or synthetic?")
    sh.cohort_caption()
    sh.guide(
        "Two runners as point lights: one is a measured stride from the cohort, the other "
        "a sampled individual for the same person's age, sex, height, weight and speed: a "
        "plausible new runner with a style of their own, from a model that never saw that "
        "runner (leave one runner out). Both play at the measured stride duration, with "
        "their height over the floor derived the same way from their feet, in random order.",
        "Watch a few loops, from the side and from the front, and guess which one is real. "
        "Then read the curves: where does the model differ? Play ten rounds; type your "
        "teacher's class code to add your guesses to the class's score.",
        "Around 50 % (chance) means people cannot tell the model from the real thing; a "
        "score well above it means the model misses something people see. The p-value beside "
        "the score is the chance of doing at least that well by guessing: with 10 pairs, 7 "
        "right has p = 0.17, which guessing does often; pool the class's guesses (a class "
        "code) before concluding. The synthetic "
        "runner is not the measured person: it is another plausible runner with the same "
        "inputs, so its curves differ from the real one's about as much as two real runners' "
        "do.")
    src = sh.source()
    obs = sh.observations(src, sh.N_SAMPLES)[0]
    if not full_body(obs.observed):
        missing = [bm.variable_name(v) for v in LIMBS if not obs.observed[bm.VARIABLES.index(v)]]
        st.info(f"This cohort does not observe the whole body (no {', '.join(missing[:4]).lower()}"
                f"{'...' if len(missing) > 4 else ''}), so its point lights would not move like "
                "a person. Pick a cohort with full-body data in the sidebar (the simulated lab, "
                "Hamner 2013).")
        return
    if st.session_state.get(ROUND, {}).get("source") != src \
            or st.session_state[ROUND]["observation"] >= obs.n_observations:
        new_round(src, obs.n_observations)
    current = st.session_state[ROUND]
    progress, done = progress_bar("Fitting the model without each runner")
    res = sh.validation(src, sh.N_SAMPLES, "loso", *sh.model_settings(), progress)
    done()

    i = current["observation"]
    real, synthetic = obs.W[i], res.samples["generator"][i]
    stride = float(sh.stride_seconds(obs.meta.iloc[[i]])[0])
    height = float(obs.meta["height_m"].iloc[i])
    speed = float(obs.meta["speed_m_s"].iloc[i])
    # Both strides are played as the generator writes a BVH file (the model's pelvis path,
    # the stance feet locked on the floor): a measured body beside a derived one would give
    # the answer away.
    motions = [sh.synthesised_motion(values, stride, height, speed, obs.observed)
               for values in (real, synthetic)]
    shown = motions if current["real"] == 0 else motions[::-1]
    score = st.session_state.get(SCORE, {"right": 0, "total": 0})
    m1, m2 = st.columns(2)
    m1.metric("Your score", score_text(score),
              help=f"Chance is {100 * CHANCE:.0f} %; p is the one-sided binomial p-value: the chance "
                   "of at least this many right by guessing.")
    dot = m2.slider("Dot size (px)", 2, 16, 7, 1, key="quiz_dot")
    class_panel()
    columns = st.columns(2)
    for k, (col, motion) in enumerate(zip(columns, shown)):
        with col:
            fig = bm.fig_skeleton_animation(motion, display="points", dot_size=float(dot),
                                            height_m=height, figure_height=560,
                                            labels=[SIDES[k]], contacts=False)
            sh.show_figure(fig, f"quiz_{SIDES[k]}", f"quiz_{SIDES[k]}", png=False)
            st.button(f"{SIDES[k]} is real", key=f"quiz_guess_{SIDES[k]}", on_click=guess,
                      args=(k,), disabled=current["guess"] is not None,
                      width="stretch")
    st.caption("Press play on both; the buttons at the bottom right switch the view.")
    if current["guess"] is None:
        return
    who = f"{obs.meta['subject'].iloc[i]} / {obs.meta['trial'].iloc[i]}"
    answer = f"{SIDES[current['real']]} was the measured stride ({who})."
    if current["guess"] == current["real"]:
        st.success(f"Right: {literal(answer)}")  # it names the runner
    else:
        st.warning(f"Not this time: {literal(answer)}")
    mean, sd = sh.spread(src, sh.N_SAMPLES)
    sh.show_figure(bm.fig_cycle_with_spread(real, CURVES, mean, sd, name="real (measured)",
                                            others={"synthetic (sampled individual)":
                                                    synthetic}),
                   "quiz_curves", "quiz_curves")
    st.button("Next pair", key="quiz_next", type="primary", on_click=new_round,
              args=(src, obs.n_observations))


if __name__ == "__main__":
    sh.run_page(render)
