"""Generator page: inputs -> a looping 3-D runner, its curves over the cohort, BVH/CSV export."""

from __future__ import annotations

import warnings

import numpy as np
import streamlit as st

import biomotion as bm
from biomotion_app import _shared as sh

#: Slider limits (wider than any cohort, so extrapolation can be tried and is flagged).
LIMITS = {"age": (5.0, 90.0, 1.0), "height_m": (1.20, 2.20, 0.01),
          "weight_kg": (30.0, 150.0, 0.5), "bmi": (14.0, 40.0, 0.1),
          "speed_m_s": (1.5, 7.5, 0.05)}
LABELS = {"age": "Age (years)", "height_m": "Height (m)", "weight_kg": "Weight (kg)",
          "bmi": "BMI (kg/m²)", "speed_m_s": "Speed (m/s)"}
KEYS = {name: f"gen_{name}" for name in LIMITS}
CURVES = ["RightUpperLeg.z", "RightLowerLeg.z", "RightFoot.z", "Pelvis.ty"]


def _clip(name: str, value: float) -> float:
    lo, hi, step = LIMITS[name]
    return float(np.clip(round(value / step) * step, lo, hi))


def set_defaults(src: str) -> None:
    """Start from the cohort's median runner (only where the user has not chosen yet)."""
    if all(k in st.session_state for k in (*KEYS.values(), "gen_sex", "gen_mass_mode")):
        return  # every rerun after the first: no copy of the cohort's observations
    meta = sh.observations(src, sh.N_SAMPLES)[0].meta
    medians = meta[["age", "height_m", "weight_kg", "speed_m_s"]].astype(float).median()
    medians["bmi"] = medians["weight_kg"] / medians["height_m"] ** 2
    for name, key in KEYS.items():
        if key not in st.session_state:
            value = medians.get(name)
            st.session_state[key] = _clip(name, value if np.isfinite(value) else 30.0)
    st.session_state.setdefault("gen_sex", "F" if (meta["sex"] == "F").mean() > 0.5 else "M")
    st.session_state.setdefault("gen_mass_mode", "weight")


def random_runner(src: str) -> None:
    """Button callback: a cohort runner's inputs with a little jitter (plausible by design)."""
    meta = sh.observations(src, sh.N_SAMPLES)[0].meta
    rng = np.random.default_rng()
    row = meta.iloc[int(rng.integers(len(meta)))]
    jitter = {"age": 3.0, "height_m": 0.03, "weight_kg": 3.0, "speed_m_s": 0.2}
    for name, sd in jitter.items():
        value = float(row[name]) if np.isfinite(float(row[name])) else 30.0
        st.session_state[KEYS[name]] = _clip(name, value + rng.normal(0, sd))
    st.session_state[KEYS["bmi"]] = _clip(
        "bmi", st.session_state[KEYS["weight_kg"]] / st.session_state[KEYS["height_m"]] ** 2)
    st.session_state["gen_sex"] = str(row["sex"]) if row["sex"] in ("M", "F") else "M"


def inputs(src: str, ranges: dict) -> dict:
    """The input widgets; returns the keyword arguments of ``BioMotionGenerator.cycle``."""
    set_defaults(src)
    st.button("Random runner", key="gen_random", on_click=random_runner, args=(src,),
              icon=":material/casino:",
              help="Inputs of a runner drawn from the cohort, slightly jittered")
    sex = st.radio("Sex", ["M", "F"], key="gen_sex", horizontal=True,
                   format_func={"M": "man", "F": "woman"}.get)
    mode = st.radio("Body mass as", ["weight", "bmi"], key="gen_mass_mode", horizontal=True,
                    format_func={"weight": "weight (kg)", "bmi": "BMI"}.get)
    values = {}
    for name in ("age", "height_m", "weight_kg", "bmi", "speed_m_s"):
        if name == "weight_kg" and mode != "weight" or name == "bmi" and mode != "bmi":
            continue
        lo, hi, step = LIMITS[name]
        values[name] = st.slider(LABELS[name], lo, hi, step=step, key=KEYS[name])
        if name in ranges:
            a, b = ranges[name]
            st.caption(f"training range {a:.3g} – {b:.3g}")
    return {"sex": sex, **values}


def downloads(cycle) -> None:
    c1, c2 = st.columns(2)
    n_cycles = c1.number_input("Cycles", 1, 50, 4, 1, key="gen_cycles")
    fps = c2.number_input("Frame rate (fps)", 10, 480, 120, 10, key="gen_fps")
    st.download_button(
        "Download BVH", data=lambda: bm.bvh_string(cycle.to_motion(int(n_cycles), float(fps))),
        file_name="runner.bvh", mime="text/plain", key="gen_bvh", on_click="ignore",
        type="primary")
    st.download_button("Download cycle as CSV", data=lambda: bm.csv_text(cycle.to_frame()),
                       file_name="runner_cycle.csv", mime="text/csv", key="gen_csv",
                       on_click="ignore")
    sh.dictionary_button(["phase", *bm.VARIABLES], "runner_cycle", "gen_csv")  # to_frame's


def render() -> None:
    st.title("Generator")
    sh.cohort_caption()
    sh.guide(
        "A new runner synthesised from five numbers: age, sex, height, weight (or BMI) and "
        "speed, looping at the cadence the model predicts for them, with its joint curves "
        "over the cohort's mean ± 1 SD. The BVH plays in Blender, MotionBuilder or any "
        "BVH viewer.",
        "Change only the speed, from 2 to 5 m/s: what happens to the knee in swing, to the "
        "cadence, to the arms? Then keep the speed and change the height. Press *Random "
        "runner* for someone like the cohort.",
        "Outside the training range (the captions under the sliders) the model extrapolates "
        "a straight line and warns you. The model predicts the *average* runner for those "
        "inputs: real runners differ from it by their own style (see *Validation*).")
    src = sh.source()
    runner(src, sh.current_generator())


# A fragment: moving an input reruns only this part of the page, as in the browser.
@sh.fragment
def runner(src: str, gen) -> None:
    controls, view = st.columns([1, 3])
    with controls:
        kwargs = inputs(src, gen.input_ranges_)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            cycle = gen.cycle(age=kwargs.get("age"), sex=kwargs["sex"],
                              height_m=kwargs["height_m"], speed_m_s=kwargs["speed_m_s"],
                              weight_kg=kwargs.get("weight_kg"), bmi=kwargs.get("bmi"))
        for message in dict.fromkeys(str(w.message) for w in caught):
            st.warning(message)
        downloads(cycle)
    with view:
        stride = cycle.stride_duration_s
        m1, m2, m3 = st.columns(3)
        m1.metric("Stride duration", f"{stride:.3f} s")
        m2.metric("Cadence", f"{120.0 / stride:.0f} steps/min")
        m3.metric("BMI", f"{cycle.inputs['bmi']:.1f}")
        view = sh.runner_view("gen")
        motion = bm.Motion(cycle.values, stride / cycle.n_samples, source="generator")
        fig = bm.fig_skeleton_animation(motion, height_m=cycle.inputs["height_m"],
                                        figure_height=680, **view)
        sh.show_figure(fig, "runner", "gen_runner", png=False)
        st.caption(f"One cycle of {cycle.n_samples} frames at {1000 * motion.frame_time:.1f} ms "
                   f"each (the predicted cadence). {sh.RUNNER_CAPTION}")
        variables = st.multiselect("Curves", bm.VARIABLES, default=CURVES, key="gen_curves",
                                   format_func=sh.variable_option)
        if variables:
            mean, sd = sh.spread(src, sh.N_SAMPLES)
            sh.show_figure(bm.fig_cycle_with_spread(cycle.values, variables, mean, sd),
                           "runner_curves", "gen_curves_fig")


if __name__ == "__main__":
    sh.run_page(render)
