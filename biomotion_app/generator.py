"""Generator page: inputs -> a looping 3-D runner, its curves over the cohort, BVH/CSV export."""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
import streamlit as st

import biomotion as bm
from biomotion_app import _shared as sh
from biomotion_app._jobs import VIEW_CYCLES
from biomotion_app._markdown import literal
from biomotion_app._progress_cache import progress_bar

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


def unused_reason(gen, factor: str) -> str:
    """Why the fitted model has no ``factor`` (its notice), or "" when it has it."""
    if factor in gen.factors_:
        return ""
    starts = ("sex", "gender") if factor == "gender" else (factor,)
    return next((m for m in gen.notices_ if m.startswith(starts)),
                "the factor is not in the model")


def inputs(src: str, gen) -> dict:
    """The input widgets; returns the keyword arguments of ``BioMotionGenerator.cycle``.

    An input the model does not use (its factor was dropped: one sex in the cohort,
    unknown ages) is greyed out and given as None, so the model is not asked to use
    it (the library would warn, ``UnusedInputWarning``)."""
    set_defaults(src)
    ranges = gen.input_ranges_
    st.button("Random runner", key="gen_random", on_click=random_runner, args=(src,),
              icon=":material/casino:",
              help="Inputs of a runner drawn from the cohort, slightly jittered")
    no_sex = unused_reason(gen, "gender")
    sex = st.radio("Sex", ["M", "F"], key="gen_sex", horizontal=True,
                   format_func={"M": "man", "F": "woman"}.get, disabled=bool(no_sex),
                   help=f"Not used by this model: {no_sex}" if no_sex else None)
    if no_sex:
        st.caption(f"sex: not used by this model ({no_sex.split(':')[0]})")
    mode = st.radio("Body mass as", ["weight", "bmi"], key="gen_mass_mode", horizontal=True,
                    format_func={"weight": "weight (kg)", "bmi": "BMI"}.get)
    values = {}
    for name in ("age", "height_m", "weight_kg", "bmi", "speed_m_s"):
        if name == "weight_kg" and mode != "weight" or name == "bmi" and mode != "bmi":
            continue
        lo, hi, step = LIMITS[name]
        unused = unused_reason(gen, "age") if name == "age" else ""
        values[name] = st.slider(LABELS[name], lo, hi, step=step, key=KEYS[name],
                                 disabled=bool(unused),
                                 help=f"Not used by this model: {unused}" if unused else None)
        if unused:
            st.caption(f"age: not used by this model ({unused.split(':')[0]})")
            values[name] = None
        elif name in ranges:
            a, b = ranges[name]
            st.caption(f"training range {a:.3g} – {b:.3g}")
    return {"sex": None if no_sex else sex, **values}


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
                       on_click="ignore",
                       help="phase, the 72 variables" + (
                           ", then each observed variable's pointwise and whole-curve "
                           "prediction bands (v_pointwise_lower, v_pointwise_upper, "
                           "v_wholecurve_lower, v_wholecurve_upper)"
                           if cycle.band is not None else ""))
    sh.dictionary_button(cycle.frame_columns(), "runner_cycle", "gen_csv")


def band_text(cycle, coverage) -> str:
    """What the shaded band around the predicted curves is, with its measured coverage
    (``sh.band_coverage``: None when not measured yet, empty when there is none)."""
    if cycle.band is None:
        return ("This model gives no prediction band (the paper's method predicts the "
                "average runner only; the *mixed* preset has one).")
    level = f"{100 * cycle.band_level:g} %"
    text = (f"Shaded around the predicted curves: the **pointwise {level} prediction band**, "
            "a cross-validated band from leave-one-runner-out residuals: about "
            f"{level} of a new runner's samples lie inside it, sample by sample; a whole curve "
            "can leave it somewhere while most of its samples are inside (the wider "
            f"whole-curve band, in the CSV, holds {level} of whole curves)")
    if coverage is not None and ("pointwise", "moving") in coverage.index:
        point, whole = (coverage.loc[(k, "moving")] for k in ("pointwise", "whole-curve"))
        return (text + f". On this cohort it **covers {100 * point['coverage']:.1f} % of "
                f"held-out runners' samples** (95 % interval over runners "
                f"{100 * point['ci_low']:.1f}-{100 * point['ci_high']:.1f} %), and the "
                f"whole-curve band {100 * whole['coverage']:.1f} % of their curves "
                "(moving angles, leave-one-runner-out validation with these settings; per "
                "joint group on the *Validation* page).")
    return (text + ". Its coverage of held-out runners is measured by the leave-one-runner-out "
            "validation (*Validation* page, or the button below).")


def rom_text(cycle) -> str:
    """The range-of-motion policy's effect on this cycle, in words."""
    if cycle.rom_scale >= 1.0:
        return ("Every angle is within the range-of-motion table: the pose is the model's "
                "prediction (kept at 100 %).")
    name = cycle.rom_limited_by
    lo, hi = bm.ROM_LIMITS[name]
    return (f"**Pose kept at {100 * cycle.rom_scale:.0f} %**: {bm.variable_name(name).lower()} "
            f"at its range-of-motion limit ({lo:g} to {hi:g} deg). The predicted deviation "
            "from the mean runner is shrunk until no angle leaves the table (docs/model.md); "
            "the curves below show the prediction before and after.")


def contact_text(cycle) -> str:
    """Where the cycle's contact timing comes from."""
    source = cycle.contact_phases().source
    if source == "observations":
        return ("Contact timing predicted from the inputs, by a model fitted on the cohort's "
                "own toe-offs.")
    return f"Contact timing from {source} at this speed: the cohort has no toe-offs."


def physics_table(report: pd.DataFrame) -> pd.DataFrame:
    """The stance rows of ``bm.contact_report`` in readable units."""
    rows = report[report["kind"] == "stance"]
    return pd.DataFrame({
        "foot": rows["side"], "touchdown (s)": rows["touchdown_s"],
        "contact (ms)": 1000 * rows["contact_time_s"],
        "flight (% of stride)": 100 * rows["flight_fraction"],
        "slide (% of speed)": 100 * rows["slide_fraction"],
        "floor at mid-stance (cm)": 100 * rows["floor_mid_m"],
        "lowest point (cm)": 100 * rows["lowest_m"],
        "flight acceleration (g)": rows["flight_com_acc_g"],
        "hip change (deg)": rows["hip_change_deg"],
        "knee change (deg)": rows["knee_change_deg"],
        "ankle change (deg)": rows["ankle_change_deg"],
    }).reset_index(drop=True)


def corrections_table(table: pd.DataFrame) -> pd.DataFrame:
    """``bm.joint_corrections`` of the legs' hip, knee and ankle angles, readable."""
    table = table[~table["variable"].str.contains("Toe")]
    return pd.DataFrame({"angle": table["name"], "RMS change (deg)": table["rms_deg"],
                         "largest change (deg)": table["max_deg"]}).reset_index(drop=True)


def physics_text(table: pd.DataFrame, cycle, played_s: float, frame_s: float) -> str:
    """What :func:`physics_table` says, beside the contact the page reports for ``cycle``
    (its stride played in ``played_s`` s, frames of ``frame_s`` s)."""
    if table.empty:
        return "No complete stance in this motion: choose at least two cycles."
    contact = table["contact (ms)"]
    acc = table["flight acceleration (g)"].dropna()
    low = max(0.0, -table["lowest point (cm)"].min())
    falls = (f"{acc.iloc[0]:.3f} g" if np.ptp(acc) < 5e-4 else f"{acc.min():.3f}-{acc.max():.3f} g"
             ) if len(acc) else ""
    held, predicted = cycle.contact_phases(), cycle.contact
    shorter = (predicted is not None
               and held.right_toe_off < predicted.right_toe_off - 1e-9)
    ms = 1000 * held.right_toe_off * played_s
    changes = table[["hip change (deg)", "knee change (deg)", "ankle change (deg)"]].max()
    off = float(np.abs(table.loc[table["foot"] == "right", "contact (ms)"] - ms).max()) \
        if (table["foot"] == "right").any() else 0.0
    agree = ("within a frame" if off <= 1000 * frame_s + 0.01
             else f"{off:.0f} ms apart: the file counts whole frames of {1000 * frame_s:.1f} ms")
    return (f"{len(table)} stances: the stance foot slides at most "
            f"{table['slide (% of speed)'].abs().max():.2f} % of the running speed, its lowest "
            f"point at mid-stance is within {table['floor at mid-stance (cm)'].abs().max():.2f} "
            f"cm of the floor, no frame goes more than {low:.2f} cm below it"
            + (f", and in flight the centre of mass falls at {falls} (1 g = free fall)"
               if falls else "")
            + f". A stance lasts {contact.min():.0f}-{contact.max():.0f} ms in the file, the "
            f"contact time above ({ms:.0f} ms, {agree})"
            + (f"; the legs cannot hold the foot to the predicted toe-off "
               f"({1000 * predicted.right_toe_off * played_s:.0f} ms), so it leaves a little "
               "earlier" if shorter else "")
            + f". Holding the feet moved the legs' angles by at most {changes.max():.1f} deg "
            "from the model's curves (hip, knee, ankle; table below).")


def render() -> None:
    st.title("Generator")
    sh.cohort_caption()
    sh.guide(
        "A new runner synthesised from five numbers: age, sex, height, weight (or BMI) and "
        "speed, looping at the cadence the model predicts for them, with its joint curves "
        "over the cohort's mean ± 1 SD. Its pelvis follows the model's own path (free fall in "
        "flight) and its legs hold each stance foot on the floor, as in the BVH file, which "
        "plays in Blender, MotionBuilder or any BVH viewer; the physics check below reads it "
        "back.",
        "Change only the speed, from 2 to 5 m/s: what happens to the knee in swing, to the "
        "cadence, to the contact time and the flight? Then keep the speed and change the "
        "height. Push the speed to 7.5 m/s: the default (mixed) model usually keeps the pose "
        "inside the range of motion (\"kept at 100 %\"); choose the *paper* method in the "
        "sidebar's model settings, whose straight-line speed effect can bend a knee past its "
        "range there, and watch for the range-of-motion note. Press *Random runner* for "
        "someone like the cohort.",
        "Outside the training range (the captions under the sliders) the model extrapolates "
        "its fitted trend and warns you; past a joint's range of motion it shrinks the pose "
        "instead. A greyed-out input is one this model does not use. The model predicts the "
        "*average* runner for those inputs: real runners differ from it by their own style; "
        "the shaded prediction band (the *mixed* model's) says by how much, and *Validation* "
        "measures how often it holds. *An individual* adds such a style, drawn from how the "
        "cohort's runners differ from the prediction: a plausible new runner, not a "
        "prediction of anyone in particular.")
    src = sh.source()
    runner(src, sh.current_generator())


# A fragment: moving an input reruns only this part of the page, as in the browser.
@sh.fragment
def runner(src: str, gen) -> None:
    controls, view = st.columns([1, 3])
    with controls:
        kwargs = inputs(src, gen)
        style = who(gen)
        shown = sh.generator_view(gen, {"age": kwargs.get("age"), "sex": kwargs["sex"],
                                        "height_m": kwargs["height_m"],
                                        "speed_m_s": kwargs["speed_m_s"],
                                        "weight_kg": kwargs.get("weight_kg"),
                                        "bmi": kwargs.get("bmi")},
                                  None if style is None else style.seed)
        cycle = shown["cycle"]
        for message in shown["messages"]:
            st.warning(literal(message))
        downloads(cycle)
    with view:
        stride = cycle.stride_duration_s
        phases = cycle.contact_phases()
        m1, m2, m3 = st.columns(3)
        m1.metric("Stride duration", f"{stride:.3f} s")
        m2.metric("Cadence", f"{120.0 / stride:.0f} steps/min")
        m3.metric("BMI", f"{cycle.inputs['bmi']:.1f}")
        m4, m5, m6 = st.columns(3)
        m4.metric("Contact time", f"{1000 * cycle.contact_time_s:.0f} ms",
                  help="Right foot, touchdown to toe-off, as the written file has it: the "
                       "predicted contact, ended earlier where the legs cannot hold the "
                       "foot to the predicted toe-off")
        m5.metric("Duty factor", f"{phases.duty_factor:.2f}",
                  help="Contact time over stride duration (mean of the two feet)")
        m6.metric("Flight", f"{100 * phases.flight_fraction:.0f} %",
                  help="Share of the stride with both feet off the ground (its two flights)")
        st.caption(contact_text(cycle))
        (st.warning if cycle.rom_scale < 1 else st.caption)(rom_text(cycle))
        view_kw = sh.runner_view("gen")
        fig = bm.fig_skeleton_animation(shown["loop"], height_m=cycle.inputs["height_m"],
                                        figure_height=680, **view_kw)
        sh.show_figure(fig, "runner", "gen_runner", png=False)
        st.caption(f"One cycle at the predicted cadence ({1000 * stride:.0f} ms). "
                   f"{sh.RUNNER_CAPTION}")
        physics_section(cycle, shown)
        crowd_section(src, kwargs, cycle)
        variables = st.multiselect("Curves", bm.VARIABLES, default=CURVES, key="gen_curves",
                                   format_func=sh.variable_option)
        if variables:
            mean, sd = sh.spread(src, sh.N_SAMPLES)
            others = {}
            if cycle.sampled:
                others["the average runner (same inputs)"] = cycle.mean_values
            if cycle.rom_scale < 1 and not cycle.sampled:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # the same warnings as above
                    asked = {k: [cycle.inputs[k]] for k in ("age", "sex", "height_m",
                                                              "weight_kg", "speed_m_s")}
                    others["as predicted, before the range-of-motion limit"] = \
                        gen.predict(asked)[0]
            band = None if cycle.band is None else (cycle.lower, cycle.upper)
            sh.show_figure(bm.fig_cycle_with_spread(
                cycle.values, variables, mean, sd, others=others, band=band,
                band_name=f"{100 * (cycle.band_level or 0):g} % prediction band"),
                "runner_curves", "gen_curves_fig")
        band_section(src, cycle)


WHO = {"average": "the average runner", "individual": "an individual"}


def new_runner() -> None:
    """Button callback: another sampled individual (a fresh seed)."""
    st.session_state["gen_style_seed"] = int(np.random.default_rng().integers(1_000_000))


def who(gen) -> "bm.Style | None":
    """Whom to show: the average runner for the inputs (None) or a sampled individual."""
    choice = st.radio("Runner", list(WHO), key="gen_who", horizontal=True,
                      format_func=WHO.get,
                      help="The average runner is the model's prediction for the inputs; an "
                           "individual is a plausible new runner with the same inputs and a "
                           "style of their own (drawn from how the cohort's runners differ "
                           "from the prediction). The same seed is the same person at every "
                           "input.")
    if choice == "average":
        return None
    if not gen.style_.available:
        st.caption("This model has no style model (too few runners): only the average.")
        return None
    c1, c2 = st.columns([1, 1])
    seed = c1.number_input("Seed", 0, bm.LIMITS["seed"][1], 0, 1, key="gen_style_seed")
    c2.button("New runner", key="gen_new_runner", on_click=new_runner,
              icon=":material/person_add:", help="Another individual (a new seed)")
    return bm.Style(int(seed))


def crowd_text(cycles) -> str:
    """What the crowd is, in words."""
    shrunk = sum(c.rom_scale < 1 for c in cycles)
    return (f"{len(cycles)} sampled individuals with the inputs on the left (seed "
            f"{cycles[0].style.seed}, individuals 0-{len(cycles) - 1}): the same age, sex, "
            "height, weight and speed, each with a style of their own. They are plausible "
            "new runners, not predictions of particular people."
            + (f" {shrunk} of them reached the range-of-motion table and were shrunk towards "
               "the mean." if shrunk else "")
            + " Each loops a whole number of its strides over 4 s, so cadences are shown "
            "within a few per cent.")


def crowd_section(src: str, kwargs: dict, cycle) -> None:
    """A crowd of sampled individuals side by side, with a zip of their BVH files."""
    st.subheader("A crowd")
    if not st.toggle("Show a crowd of individuals with these inputs", key="gen_crowd_on"):
        return
    c1, c2 = st.columns([1, 1])
    n = c1.slider("Runners", 2, 20, 8, 1, key="gen_crowd_n")
    display = c2.radio("Display", ["points", "skeleton"], key="gen_crowd_display",
                       horizontal=True,
                       format_func={"skeleton": "skeleton", "points": "point lights"}.get)
    seed = cycle.style.seed if cycle.sampled else 0
    cycles, loops = sh.crowd(src, sh.N_SAMPLES, *sh.model_settings(),
                             tuple(sorted(kwargs.items())), seed, n)
    fig = bm.fig_crowd_animation(loops, display=display, figure_height=560)
    sh.show_figure(fig, "crowd", "gen_crowd", png=False)
    st.caption(crowd_text(cycles))
    st.download_button("Download the crowd (zip: BVH files and crowd.csv)",
                       data=lambda: bm.crowd_zip(cycles), file_name="crowd.zip",
                       mime="application/zip", key="gen_crowd_zip", on_click="ignore")


def measure_coverage(key: tuple) -> None:
    """Button callback: run the leave-one-runner-out validation of ``key`` on the next run."""
    st.session_state["gen_measure"] = key


def band_section(src: str, cycle) -> None:
    """The band's caption, with its coverage once the validation of these settings ran."""
    preset, pa, seed = sh.model_settings()
    key = (src, sh.N_SAMPLES, preset, pa, seed)
    if cycle.band is not None and st.session_state.get("gen_measure") == key:
        progress, done = progress_bar("Leave-one-runner-out validation")
        sh.validation(src, sh.N_SAMPLES, "loso", preset, pa, seed, progress)
        done()
    coverage = sh.band_coverage(*key)
    st.caption(band_text(cycle, coverage))
    if cycle.band is not None and coverage is None:
        st.button("Measure the band's coverage on held-out runners", key="gen_coverage",
                  icon=":material/fact_check:", on_click=measure_coverage, args=(key,),
                  help="Runs the leave-one-runner-out validation of this model (seconds; "
                       "the Validation page then shows it at once)")


def physics_section(cycle, view: dict) -> None:
    """``bm.contact_report`` of three cycles of the motion the BVH holds, and what holding
    its feet cost (``bm.joint_corrections`` against the model's own curves), from
    :func:`biomotion_app._jobs.runner_view`."""
    st.subheader("Does the file obey the ground?")
    written, n_cycles = view["written"], VIEW_CYCLES
    report = physics_table(view["report"])
    played = written.n_frames * written.frame_time / n_cycles
    st.markdown(physics_text(report, cycle, played, written.frame_time))
    st.caption(f"`bm.contact_report` on three cycles of `cycle.to_motion` at {written.fps:.0f} "
               "fps (every cycle of the file is the same; its frame rate only samples them), "
               "read by forward kinematics: one row per stance. Slide: the stance foot's "
               "horizontal speed at mid-stance over the running speed; flight acceleration: "
               "the centre of mass's vertical acceleration over -g; hip, knee, ankle change: "
               "the most the stance leg's angles were moved from the model's curves to hold "
               "the foot on the floor (the pelvis follows the model's own path).")
    sh.show_table(report.round(3), "runner_physics", "gen_physics")
    st.caption("How far the file's leg angles are from the model's curves over the three "
               "cycles (`bm.joint_corrections`; the toes also bend, as real toes do, where "
               "the rigid foot would point them into the floor):")
    sh.show_table(corrections_table(view["corrections"]).round(2), "runner_corrections",
                  "gen_corrections")


if __name__ == "__main__":
    sh.run_page(render)
