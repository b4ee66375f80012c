"""Regression page: LOO R^2 curves (Fig. 3), the gender ANOVA (Table 2), the coefficients,
and what they mean in degrees: how each input moves a joint's curve."""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
import streamlit as st

import biomotion as bm
from biomotion_app import _shared as sh
from biomotion_app._markdown import literal

#: (input, change, label) of the effects shown in the inputs' own units.
CHANGES = (("height_m", 0.10, "height +10 cm"), ("weight_kg", 10.0, "weight +10 kg"),
           ("speed_m_s", 1.0, "speed +1 m/s"), ("age", 10.0, "age +10 years"))


def reference_runner(meta: pd.DataFrame) -> dict:
    """The cohort's median runner (its most common sex), as ``BioMotionGenerator.cycle`` inputs."""
    med = meta[["age", "height_m", "weight_kg", "speed_m_s"]].astype(float).median()
    sex = "F" if (meta["sex"] == "F").mean() > 0.5 else "M"
    age = float(med["age"]) if np.isfinite(med["age"]) else None
    return {"age": age, "sex": sex, "height_m": float(med["height_m"]),
            "weight_kg": float(med["weight_kg"]), "speed_m_s": float(med["speed_m_s"])}


def input_effects(gen, ref: dict, variable: str) -> tuple[dict, pd.DataFrame]:
    """Change of one variable's curve for each input change, all else as in ``ref``.

    The model is linear in its inputs (eq. 4-6), so the change is the same for
    any reference runner: B and b carried through the components V into the
    variable's unit.  Returns the curves (label -> (N,)) and a table with the
    change at the reference curve's extreme and the largest change anywhere.
    """
    j = bm.VARIABLES.index(variable)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a step may leave the training range: same slope
        base = gen.cycle(**ref).values[:, j]
        changes = [(name, ref[name] + step, label) for name, step, label in CHANGES
                   if ref.get(name) is not None]
        curves = {label: gen.cycle(**{**ref, name: value}).values[:, j] - base
                  for name, value, label in changes}
        if "gender" in gen.factors_:
            other = "M" if ref["sex"] == "F" else "F"
            sign = 1.0 if other == "F" else -1.0
            curves["woman instead of man"] = sign * (gen.cycle(**{**ref, "sex": other})
                                                     .values[:, j] - base)
    peak = int(np.argmax(np.abs(base)))
    unit = sh.variable_unit(variable)
    rows = []
    for label, y in curves.items():
        worst = int(np.argmax(np.abs(y)))
        rows.append({"input change": label, f"at the curve's extreme ({unit})": y[peak],
                     f"largest change ({unit})": y[worst],
                     "largest at (% of stride)": 100.0 * worst / len(y)})
    table = pd.DataFrame(rows)
    table.attrs["peak_pct"] = 100.0 * peak / len(base)
    table.attrs["peak_value"] = float(base[peak])
    return curves, table


def linearity_text(gen) -> str:
    """Whether an input change moves the curve the same from any runner."""
    squared = [f for f, q in zip(bm.FACTORS, gen.quadratic_coef_) if np.any(q != 0)]
    if not squared:
        return "The model is linear, so the same change holds for any runner."
    names = ", ".join(n.split("_")[0] for n in squared)
    return (f"The model is linear in every input but {names}, whose effect its "
            "cross-validation made quadratic: that change depends on where it starts "
            "(try another runner on the Generator); the others hold for any runner.")


def effects_section(gen, meta: pd.DataFrame) -> None:
    st.subheader("What B means, in degrees" if gen.step5_.per_pc
                 else "What the inputs mean, in degrees")
    c1, c2 = st.columns([2, 3])
    variable = c1.selectbox("Variable", bm.VARIABLES, index=bm.VARIABLES.index("RightLowerLeg.z"),
                            key="reg_variable", format_func=sh.variable_option)
    ref = reference_runner(meta)
    curves, table = input_effects(gen, ref, variable)
    unit = sh.variable_unit(variable)
    c2.markdown(
        f"The change of **{bm.variable_name(variable).lower()}** for each input change, "
        f"everything else held at the cohort's median runner ({ref['sex']}, "
        f"{ref['height_m']:.2f} m, {ref['weight_kg']:.0f} kg, {ref['speed_m_s']:.2f} m/s). "
        f"The curve's extreme is {table.attrs['peak_value']:.1f} {unit} at "
        f"{table.attrs['peak_pct']:.0f} % of the stride. " + linearity_text(gen))
    if not curves:
        st.info("This model uses none of the inputs (no PC kept): nothing moves the curve.")
        return
    sh.show_figure(bm.fig_input_effects(curves, variable), f"effects_{variable}",
                   "reg_effects")
    sh.show_table(table.round(3), f"effects_{variable}", "reg_effects_table")


#: Columns of ``gen.gender_table()`` the page shows (MixedLM's added when asked for).
GENDER_COLUMNS = ["PC", "b", "p_trial", "p_runner", "runner_icc", "in_model"]
TEST_NAMES = {"trial": "the trial-level ANOVA (the paper's Table 2)",
              "runner": "the runner-level test (residuals averaged per runner)",
              "mixed": "the mixed model (a runner random intercept)"}


def gender_text(table: pd.DataFrame, gen, preset: str, n_obs: int, n_runners: int) -> str:
    """What the two tests find on this cohort, and which one decides the model's terms."""
    def found(column):
        pcs = table.loc[table[column] < gen.alpha, "PC"].tolist()
        return ", ".join(pcs) or "no PC"

    icc = table["runner_icc"].median()
    terms = ", ".join(table.loc[table["in_model"], "PC"]) or "no PC"
    text = (f"At the {100 * gen.alpha:g} % level the trial-level ANOVA finds gender on "
            f"**{found('p_trial')}**; the runner-level test on **{found('p_runner')}**")
    if "p_mixed" in table:
        text += f"; the mixed model on **{found('p_mixed')}**"
    return (text + f". The {n_obs} trials come from {n_runners} runners, and sex varies "
            "between runners, not between a runner's trials: a runner's trials are nearly "
            f"copies (median runner ICC {icc:.2f}: the share of the residual variance that lies "
            "between runners), so the trial-level test counts each runner several times and "
            "its p-values are too small. The runner-level test compares the runners' mean "
            f"residuals instead ({n_runners} - 2 degrees of freedom). This model "
            f"(preset *{preset}*) takes its gender terms (eq. 5) from "
            f"{TEST_NAMES.get(gen.gender_test, gen.gender_test)}: on {terms}.")


def gender_section(gen, obs, settings: tuple[str, int, int]) -> None:
    """The gender tests of ``gen``, the generator of ``settings`` (preset, iterations, seed)."""
    st.subheader("Gender: the paper's Table 2 beside a runner-level test")
    anova = gen.regression_.anova_table()
    if not len(anova):
        st.info("Only one sex in this cohort (or sex unknown): no gender model.")
        return
    table = gen.gender_table()
    mixed = st.toggle("Add a mixed model (statsmodels MixedLM, runner random intercept)",
                      key="reg_mixed", help="One MixedLM per PC on the training residuals: "
                                            "about a second")
    columns = list(GENDER_COLUMNS)
    if mixed:
        table = sh.mixed_gender_table(sh.source(), sh.N_SAMPLES, *settings)
        columns.insert(4, "p_mixed")
    st.markdown(gender_text(table, gen, settings[0], obs.n_observations,
                            obs.meta["subject"].nunique()))
    c1, c2 = st.columns(2)
    with c1:
        st.caption("**Trial level** (the paper's Table 2): one-way ANOVA of each PC's PLS "
                   "residuals on gender over every trial. signif: *** p < 0.001, ** p < 0.01, "
                   "* p < 0.05 (uncorrected).")
        sh.show_table(anova, "gender_anova", "reg_anova")
    with c2:
        st.caption("**Both levels** (`gen.gender_table()`): b, women minus men (PC-score "
                   "units); p_trial, the ANOVA on the left; p_runner, the same on the runners' "
                   "mean residuals; runner_icc, the share of the residual variance between "
                   "runners; in_model, the PC has gender terms."
                   + (" p_mixed: MixedLM's Wald test." if mixed else ""))
        sh.show_table(table[columns], "gender_tests", "reg_gender")


def presets_note() -> None:
    preset = sh.model_settings()[0]
    st.markdown(f"Method: **{sh.preset_label(preset)}**, {sh.preset_descriptions()[preset]}. "
                "Switch it in the sidebar's *Model settings*; every page uses the same model.")
    with st.expander("The presets (`bm.list_presets()`)"):
        presets = bm.list_presets().assign(params=lambda t: t["params"].map(
            lambda d: ", ".join(f"{k}={v}" for k, v in d.items()) or "(the constructor's defaults)"))
        sh.show_table(presets, "presets", "reg_presets")


def mixed_choice_table(gen) -> pd.DataFrame:
    """What the mixed model's cross-validation chose, one row per block of variables."""
    rows = [{"variables": m["n_variables"], "cohorts": " + ".join(m["cohorts"]) or "this one",
             "runners": m["n_runners"], "chosen by": m["cv"],
             "speed effect degree": m["degree"],
             "bilateral symmetry": "yes" if m["symmetric"] else "no",
             "runner inputs": ("dropped" if m["penalty"] is None
                               else f"shrunk (ridge penalty {m['penalty']:g})")}
            for m in gen.mixed_choice_]
    return pd.DataFrame(rows)


def mixed_section(gen) -> None:
    """Step 5 of the model in use when it is the mixed model (no PLS, no gender ANOVA)."""
    st.subheader("Step 5 of this model: the mixed model")
    st.markdown(
        "Beyond the paper: each sample of the cycle is regressed on the inputs with the "
        "**speed effect estimated within runners** (each runner ran at several speeds) and "
        "the **runner-level inputs** (height, weight, age, sex) **shrunk** towards zero, "
        "since a few runners cannot pin them down. The penalty, the speed effect's degree "
        "and bilateral symmetry are chosen by leave-one-runner-out cross-validation on this "
        "cohort; the same residuals give the 90 % prediction band that the Generator draws.")
    sh.show_table(mixed_choice_table(gen), "mixed_choice", "reg_mixed_choice")


def pls_sections(gen, obs, settings: tuple[str, int, int]) -> None:
    """The paper's step 5 on ``gen`` (a PLS generator): Fig. 3, Table 2, the coefficients."""
    reg = gen.regression_
    k = gen.n_components_
    st.subheader("Leave-one-out R² per PC (paper's Fig. 3)")
    sh.show_figure(bm.fig_r2_curves(reg.r2_curves_, reg.n_pls_components_), "r2_curves",
                   "reg_r2")
    gender_section(gen, obs, settings)
    st.subheader("Coefficients")
    names = [f for f in bm.CONTINUOUS_INPUTS if f in gen.factors_]
    pcs = [f"PC{j + 1}" for j in range(k)]
    coef = pd.DataFrame(reg.B_, index=pcs, columns=[f"B[{n}]" for n in names])
    coef.insert(0, "PLS components", reg.n_pls_components_)
    coef["a (men)"] = reg.a_
    coef["b (women - men)"] = reg.b_
    coef["gender p"] = reg.gender_pvalues_
    coef.index.name = "PC"
    st.caption("B: PLS coefficients of eq. (4), PC-score units per year, m, kg or m/s; "
               "a, b: the gender model of eq. (5), zero where not significant (gender p: the "
               "p-value of the test that decides it). The effects above carry them into "
               "degrees.")
    sh.show_table(coef, "coefficients", "reg_coef", index=True)


def render() -> None:
    st.title("Regression")
    sh.cohort_caption()
    sh.guide(
        "The paper's step 5: each kept PC score is regressed by PLS on age, height, weight "
        "and speed (eq. 4), with the number of PLS components chosen by leave-one-out R² "
        "(Fig. 3); a gender model on the residuals (eq. 5) is kept where a test finds "
        "gender: the paper's trial-level ANOVA (Table 2) or a runner-level test. With the "
        "*mixed* model (the app's default) you first see what it does instead, then the "
        "paper's fit step by step. Below, what the inputs mean in degrees of a joint.",
        "Pick the right knee: how many degrees of flexion do 10 cm of height or 1 m/s of speed "
        "add at its extreme? Which PCs have an R² near 0, i.e. are individual style that body "
        "and speed cannot predict? Compare the two gender tests, then switch the method to "
        "*pls-runner* and *paper* in the sidebar and watch the gender terms change.",
        "B is in PC-score units per year, metre, kg or m/s: not readable alone, so read the "
        "effects in degrees. The p-values are computed on the training data and over many "
        "PCs at once (no correction); the trial-level ones also count a runner's repeated "
        "trials as independent: treat them as a screen, not a test.")
    gen = sh.current_generator()
    presets_note()
    for notice in gen.notices_:
        st.info(literal(notice))
    st.code(gen.summary(), language=None)
    obs = sh.observations(sh.source(), sh.N_SAMPLES)[0]
    settings, note = sh.step_by_step_settings()
    if not gen.step5_.per_pc:
        mixed_section(gen)
        effects_section(gen, obs.meta)
        st.header("The paper's step 5, step by step")
        st.info(note)
        gen = sh.generator(sh.source(), sh.N_SAMPLES, *settings)
    k = gen.n_components_
    st.write(f"The generator keeps **{k}** PC(s) (parallel analysis).")
    if k == 0:
        st.warning("No component retained: the model is the mean cycle, there is nothing "
                   "to regress.")
        return
    if not note:
        effects_section(gen, obs.meta)
    pls_sections(gen, obs, settings)


if __name__ == "__main__":
    sh.run_page(render)
