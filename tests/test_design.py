"""The one sex coder and the one design matrix (core/_design.py)."""

import warnings

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, strategies as st
from numpy.testing import assert_allclose, assert_array_equal

import biomotion as bm
from biomotion.core._design import SEX_SPELLINGS

SPELLINGS = [*SEX_SPELLINGS, "M", "F", " Female ", "WOMAN", "Man\t"]


@pytest.mark.parametrize("text", SPELLINGS)
def test_every_spelling_in_any_case_gives_its_label(text):
    assert bm.sex_label(text) == SEX_SPELLINGS[text.strip().lower()]


@pytest.mark.parametrize("value,label", [(0, "M"), (1, "F"), (0.0, "M"), (1.0, "F"),
                                         (np.int64(1), "F"), (True, "F")])
def test_numbers_0_and_1_are_codes(value, label):
    assert bm.sex_label(value) == label


@pytest.mark.parametrize("value", [None, np.nan, "", "   ", pd.NA])
def test_unknown_is_none(value):
    assert bm.sex_label(value) is None


@pytest.mark.parametrize("value", ["1", "0", "x", "mf", "femme", 2, 0.5, -1, [1], "Ｍ"])
def test_anything_else_is_refused_naming_the_value(value):
    with pytest.raises(ValueError, match=r"sex=.*expected 'M' or 'F'"):
        bm.sex_label(value)


@given(st.text(max_size=12))
def test_text_is_a_label_exactly_when_it_is_a_listed_spelling(text):
    key = text.strip().lower()
    if not text.strip():
        assert bm.sex_label(text) is None
    elif key in SEX_SPELLINGS:
        assert bm.sex_label(text) == SEX_SPELLINGS[key]
    else:
        with pytest.raises(ValueError, match="expected 'M' or 'F'"):
            bm.sex_label(text)


def test_gender_codes_names_the_row_of_a_bad_value():
    assert_allclose(bm.gender_codes(["m", "F", None]), [0, 1, np.nan])
    with pytest.raises(ValueError, match=r"sex='x' \(row 2\)"):
        bm.gender_codes(["M", "F", "x"])


def test_design_matrix_has_the_documented_column_order():
    meta = pd.DataFrame({"sex": ["F", "male"], "speed_m_s": [3.0, 4.0], "age": [30, None],
                         "weight_kg": [60, 80], "height_m": [1.6, 1.8], "subject": ["a", "b"]})
    X = bm.design_matrix(meta)
    assert bm.INPUT_COLUMNS == ("age", "height_m", "weight_kg", "speed_m_s", "gender")
    assert_allclose(X, [[30, 1.6, 60, 3.0, 1], [np.nan, 1.8, 80, 4.0, 0]])
    # a numeric gender column wins over sex; missing columns are NaN
    X = bm.design_matrix({"gender": [1, 0], "speed_m_s": [3, "fast"]})
    assert_array_equal(np.isnan(X), [[True, True, True, False, False],
                                     [True, True, True, True, False]])
    assert_allclose(X[:, 4], [1, 0])


# ------------------------------------------------------------------ every entry point agrees

ACCEPTED = ["M", "f", " Female ", "WOMAN", "man"]
REFUSED = ["x", "1", "mf", "Ｍ"]  # a text "1" is not a sex; a fullwidth M is not an M


@pytest.fixture(scope="module")
def lab():
    obs, _ = bm.load_observations("simulated-lab")
    gen = bm.BioMotionGenerator(regression="pls", pa_iterations=20).fit(obs)
    return obs, gen


@pytest.fixture(scope="module")
def model_file(lab, tmp_path_factory):
    path = tmp_path_factory.mktemp("model") / "lab.npz"
    bm.save_generator(lab[1], path)
    return path


def _cohort_csv(folder, sex):
    (folder / "t.bvh").write_text("")  # only its existence is checked when the table is read
    table = folder / "cohort.csv"
    table.write_text("subject,trial,file,sex,age,height_m,weight_kg,speed_m_s\n"
                     f"S1,T1,t.bvh,{sex},30,1.75,70,3.5\n", encoding="utf-8")
    return table


def _entry_points(lab, model_file, folder, text):
    """Each entry point's answer for one sex text: its label, or the error it raised."""
    obs, gen = lab
    frame = obs.subset(np.arange(2)).to_frame().assign(sex=text)
    runner = {"age": [30.0], "sex": [text], "height_m": [1.75], "weight_kg": [70.0],
              "speed_m_s": [3.5]}
    out = {}
    calls = {
        "cycle": lambda: gen.cycle(30, text, 1.75, 3.5, weight_kg=70).inputs["sex"],
        "predict": lambda: gen.predict(runner).shape,
        "design_matrix": lambda: bm.design_matrix(runner)[0, 4],
        "read_cohort": lambda: bm.read_cohort(_cohort_csv(folder, text)).meta["sex"].iloc[0],
        "observations table": lambda: bm.Observations.from_frame(frame).meta["sex"].iloc[0],
    }
    for name, call in calls.items():
        try:
            out[name] = ("ok", call())
        except (ValueError, bm.CohortError) as exc:
            out[name] = ("refused", str(exc))
    from biomotion.cli import main

    code = main(["generate", "--model", str(model_file), "--age", "30", "--sex", text,
                 "--height", "1.75", "--weight", "70", "--speed", "3.5",
                 "-o", str(folder / "run.csv")])
    out["cli generate --sex"] = ("ok" if code == 0 else "refused", code)
    return out


@pytest.mark.parametrize("text", ACCEPTED + REFUSED)
def test_every_entry_point_accepts_and_refuses_the_same_spellings(text, lab, model_file,
                                                                 tmp_path, capsys):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # extrapolation notes of the CLI and the cycle
        answers = _entry_points(lab, model_file, tmp_path, text)
    capsys.readouterr()
    verdicts = {name: verdict for name, (verdict, _) in answers.items()}
    expected = "ok" if text in ACCEPTED else "refused"
    assert set(verdicts.values()) == {expected}, answers
    if expected == "ok":
        label = bm.sex_label(text)
        assert answers["cycle"][1] == answers["read_cohort"][1] == \
            answers["observations table"][1] == label
        assert answers["design_matrix"][1] == float(label == "F")
    else:
        assert all("sex" in str(detail) for name, (_, detail) in answers.items()
                   if name != "cli generate --sex")
