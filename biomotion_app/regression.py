"""Regression page: LOO R^2 curves (Fig. 3), the gender ANOVA (Table 2), the coefficients,
and what they mean in degrees: how each input moves a joint's curve."""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
import streamlit as st

import biomotion as bm
from biomotion_app import _shared as sh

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
    unit = "m" if variable.startswith("Pelvis.t") else "deg"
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


def effects_section(gen, meta: pd.DataFrame) -> None:
    st.subheader("What B means, in degrees")
    c1, c2 = st.columns([2, 3])
    variable = c1.selectbox("Variable", bm.VARIABLES, index=bm.VARIABLES.index("RightLowerLeg.z"),
                            key="reg_variable", format_func=sh.variable_option)
    ref = reference_runner(meta)
    curves, table = input_effects(gen, ref, variable)
    unit = "m" if variable.startswith("Pelvis.t") else "deg"
    c2.markdown(
        f"The change of **{bm.variable_name(variable).lower()}** for each input change, "
        f"everything else held at the cohort's median runner ({ref['sex']}, "
        f"{ref['height_m']:.2f} m, {ref['weight_kg']:.0f} kg, {ref['speed_m_s']:.2f} m/s). "
        f"The curve's extreme is {table.attrs['peak_value']:.1f} {unit} at "
        f"{table.attrs['peak_pct']:.0f} % of the stride. The model is linear, so the same "
        "change holds for any runner.")
    if not curves:
        st.info("This model uses none of the inputs (no PC kept): nothing moves the curve.")
        return
    sh.show_figure(bm.fig_input_effects(curves, variable), f"effects_{variable}",
                   "reg_effects")
    sh.show_table(table.round(3), f"effects_{variable}", "reg_effects_table")


def render() -> None:
    st.title("Regression")
    sh.cohort_caption()
    sh.guide(
        "Each kept PC score is regressed by PLS on age, height, weight and speed (eq. 4), with "
        "the number of PLS components chosen by leave-one-out R² (Fig. 3); a gender model on "
        "the residuals (eq. 5) is kept where its ANOVA is significant (Table 2). Below, what "
        "the coefficients mean in degrees of a joint.",
        "Pick the right knee: how many degrees of flexion do 10 cm of height or 1 m/s of speed "
        "add at its extreme? Which PCs have an R² near 0, i.e. are individual style that body "
        "and speed cannot predict?",
        "B is in PC-score units per year, metre, kg or m/s: not readable alone, so read the "
        "effects in degrees. The p-values are computed on the training data, from repeated "
        "strides of the same runners (not independent) and over many PCs at once "
        "(no correction): treat them as a screen, not a test.")
    gen = sh.current_generator()
    reg = gen.regression_
    k = gen.n_components_
    st.write(f"The generator keeps **{k}** PC(s) (parallel analysis).")
    for notice in gen.notices_:
        st.info(notice)
    st.code(gen.summary(), language=None)
    if k == 0:
        st.warning("No component retained: the model is the mean cycle, there is nothing "
                   "to regress.")
        return
    effects_section(gen, sh.observations(sh.source(), sh.N_SAMPLES)[0].meta)
    st.subheader("Leave-one-out R² per PC (paper's Fig. 3)")
    sh.show_figure(bm.fig_r2_curves(reg.r2_curves_, reg.n_pls_components_), "r2_curves",
                   "reg_r2")
    st.subheader("Gender ANOVA on the PLS residuals (paper's Table 2)")
    anova = reg.anova_table()
    if len(anova):
        st.caption("signif: *** p < 0.001, ** p < 0.01, * p < 0.05 (uncorrected; see *Watch "
                   "out* above)")
        sh.show_table(anova, "gender_anova", "reg_anova")
    else:
        st.info("Only one sex in this cohort: no gender model.")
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
               "a, b: the gender model of eq. (5), zero where not significant. The effects "
               "above carry them into degrees.")
    sh.show_table(coef, "coefficients", "reg_coef", index=True)


if __name__ == "__main__":
    sh.run_page(render)
