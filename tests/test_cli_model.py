"""``biomotion fit``, ``generate`` and ``validate``."""

import json

import numpy as np
import pytest

from biomotion import BASELINES, Observations, read_bvh
from biomotion.cli import main

from _cohorts import synthetic


@pytest.fixture(scope="module")
def cohort_csv(tmp_path_factory):
    path = tmp_path_factory.mktemp("cohort") / "observations.csv"
    synthetic(n_subjects=6, speeds=(2.5, 3.5, 4.5), n_samples=16).to_csv(path)
    return path


@pytest.fixture(scope="module")
def model(cohort_csv, tmp_path_factory):
    path = tmp_path_factory.mktemp("model") / "model.npz"
    assert main(["fit", str(cohort_csv), "-o", str(path), "--pa-iterations", "20"]) == 0
    return path


def _run(capsys, argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_fit_prints_the_model(cohort_csv, tmp_path, capsys):
    path = tmp_path / "m.npz"
    code, out, err = _run(capsys, ["fit", cohort_csv, "-o", path, "--pa-iterations", "20"])
    assert code == 0, err
    assert path.exists()
    assert "18 observations, 6 subjects" in out
    low = out.lower()
    # the default preset is the mixed model; the paper's method is one switch away
    for needle in ("variance", "mixed model", "leave-one-runner-out cv", "prediction band",
                   "'paper' preset"):
        assert needle in low, needle
    code, out, err = _run(capsys, ["fit", cohort_csv, "-o", tmp_path / "paper.npz",
                                   "--preset", "paper", "--pa-iterations", "20"])
    assert code == 0, err
    for needle in ("component", "variance", "pls", "gender"):
        assert needle in out.lower(), needle


def test_generate_bvh_and_csv(model, tmp_path, capsys):
    bvh = tmp_path / "run.bvh"
    code, out, err = _run(capsys, ["generate", "--model", model, "--age", 30, "--sex", "F",
                                   "--height", 1.68, "--weight", 60, "--speed", 3.5,
                                   "--cycles", 2, "--fps", 60, "-o", bvh])
    assert code == 0, err
    assert "2 cycles at 60 fps" in out
    motion = read_bvh(bvh)
    assert motion.fps == pytest.approx(60)
    csv = tmp_path / "cycle.csv"
    code, out, err = _run(capsys, ["generate", "--model", model, "--age", 30, "--sex", "male",
                                   "--height", 1.8, "--bmi", 22, "--speed", 3.0, "-o", csv])
    assert code == 0, err
    assert csv.read_text().count("\n") >= 16


def test_validate_text_and_json(cohort_csv, capsys):
    code, out, err = _run(capsys, ["validate", cohort_csv, "--protocol", "loso",
                                   "--pa-iterations", "20"])
    assert code == 0, err
    assert "leave-one-subject-out" in out and "baseline: least squares" in out
    for preset in ("paper", "pls-runner", "matched"):  # every other preset, by default
        assert f"{preset} preset (PCA + PLS + gender)" in out
    assert "generator (mixed preset: mixed model)" in out and "Prediction band" in out
    code, out, err = _run(capsys, ["validate", cohort_csv, "--json", "--pa-iterations", "20",
                                   "--compare"])
    assert code == 0, err
    data = json.loads(out)
    assert data["n_folds"] == 6 and data["protocol"] == "loso"  # the default protocol
    assert {r["model"] for r in data["stats"]} == {"generator", *BASELINES}
    assert {r["reference"] for r in data["comparisons"]} == set(BASELINES)
    code, out, err = _run(capsys, ["validate", cohort_csv, "--compare", "fancy"])
    assert code == 2 and "unknown preset" in err


@pytest.mark.parametrize("argv,message", [
    (["validate", "--compare", "fancy"], "--compare fancy: unknown preset"),
    (["validate", "--preset", "paper", "--compare", "pls-runner", "--pool-with", "bmc-ric"],
     "--pool-with needs the mixed model"),
    (["fit", "--preset", "paper", "--pool-with", "bmc-ric", "-o", "m.npz"],
     "--pool-with needs the mixed model"),
])
def test_argument_errors_come_before_any_data_is_read(tmp_path, capsys, argv, message):
    missing = tmp_path / "no_such_cohort.csv"  # reading it would be another error
    argv = [argv[0], missing, *[tmp_path / a if a.endswith(".npz") else a for a in argv[1:]]]
    code, out, err = _run(capsys, argv)
    assert code == 2 and message in err and "no_such_cohort" not in err


def test_validate_holdout(cohort_csv, tmp_path, capsys):
    other = tmp_path / "other.csv"
    synthetic(n_subjects=2, n_samples=16, seed=5).to_csv(other)
    code, out, err = _run(capsys, ["validate", cohort_csv, "--holdout", other,
                                   "--pa-iterations", "20", "--json"])
    assert code == 0, err
    assert json.loads(out)["protocol"] == "external"


def test_missing_file(tmp_path, capsys):
    missing = tmp_path / "nope.csv"
    code, _, err = _run(capsys, ["fit", missing, "-o", tmp_path / "m.npz"])
    assert code == 2
    assert "nope.csv" in err and "file not found" in err
    assert "Traceback" not in err


@pytest.mark.parametrize("flag,value,needle", [
    ("--sex", "X", "--sex 'X'; expected M or F"),
    ("--height", "-1.7", "height"),
    ("--speed", "0", "speed"),
    ("--cycles", "0", "argument --cycles: 0 is outside 1-1000"),
])
def test_generate_bad_inputs(model, tmp_path, capsys, flag, value, needle):
    args = {"--age": "30", "--sex": "F", "--height": "1.68", "--weight": "60",
            "--speed": "3.5", "--cycles": "4"}
    args[flag] = value
    out_path = tmp_path / "run.bvh"
    argv = ["generate", "--model", str(model), "-o", str(out_path)]
    for k, v in args.items():
        argv += [k, v]
    code, _, err = _run(capsys, argv)
    assert code == 2
    assert needle in err.lower() if needle.islower() else needle in err
    assert not out_path.exists()


def test_bad_model_file(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a model")
    code, _, err = _run(capsys, ["generate", "--model", bad, "--age", 30, "--sex", "F",
                                 "--height", 1.68, "--weight", 60, "--speed", 3.5,
                                 "-o", tmp_path / "x.bvh"])
    assert code == 2 and "bad.npz" in err


def test_observations_table_is_read_as_is(cohort_csv):
    from biomotion.cli._model import read_observations

    obs = read_observations(cohort_csv)
    assert isinstance(obs, Observations) and obs.W.shape == (18, 16, 72)
    np.testing.assert_allclose(obs.W, Observations.read_csv(cohort_csv).W)


@pytest.mark.shared
def test_validate_hamner_loso(hamner_dir, capsys):
    code, out, err = _run(capsys, ["validate", "hamner2013", "--protocol", "loso", "--json",
                                   "--pa-iterations", "50", "--compare", "paper"])
    assert code == 0, err
    data = json.loads(out)
    assert data["n_folds"] == 8 and data["n_subjects"] == 8
    assert all(v == "unobserved" for v in data["excluded"].values())
    sem = {r["model"]: r["mean"] for r in data["stats"] if r["metric"] == "sem_per_curve_deg"}
    assert set(sem) == {"generator", "paper", *BASELINES}
    assert {r["model"] for r in data["band_coverage"]} == {"generator"}
    assert {r["kind"] for r in data["band_coverage"]} == {"pointwise", "whole-curve"}
    # an interval over the 8 runners on every ratio
    assert all(r["n_runners"] == 8 and r["ci_low"] <= r["ratio"] <= r["ci_high"]
               for r in data["comparisons"])
    assert all(0 < v < 20 for v in sem.values())


def test_fit_with_the_paper_preset(cohort_csv, tmp_path, capsys):
    from biomotion import load_generator

    path = tmp_path / "paper.npz"
    code, out, err = _run(capsys, ["fit", cohort_csv, "-o", path, "--preset", "paper",
                                   "--pa-iterations", "20"])
    assert code == 0, err
    gen = load_generator(path)
    assert (gen.gender_test, gen.pa_null, gen.pa_iterations) == ("trial", "identity", 20)
    assert "trial-level ANOVA" in out
    code, out, err = _run(capsys, ["fit", cohort_csv, "-o", path, "--preset", "fancy"])
    assert code == 2 and "invalid choice: 'fancy'" in err


def test_generate_needs_age_and_sex_only_when_the_model_uses_them(model, cohort_csv, tmp_path,
                                                                    capsys):
    base = ["generate", "--model", model, "--height", 1.68, "--weight", 60, "--speed", 3.5,
            "-o", tmp_path / "run.bvh"]
    code, _, err = _run(capsys, base + ["--sex", "F"])
    assert code == 2 and "--age is missing; this model uses the age factor" in err
    code, _, err = _run(capsys, base + ["--age", 30])
    assert code == 2 and "--sex is missing; this model uses the gender factor" in err
    # a model of men only: --sex is accepted but reported as unused
    men = Observations.read_csv(cohort_csv)
    keep = np.flatnonzero(men.meta["sex"].to_numpy() == "M")
    only = Observations(men.W[keep], men.meta.iloc[keep].reset_index(drop=True), men.observed)
    table = tmp_path / "men.csv"
    only.to_csv(table)
    men_model = tmp_path / "men.npz"
    assert main(["fit", str(table), "-o", str(men_model), "--pa-iterations", "20"]) == 0
    capsys.readouterr()
    argv = ["generate", "--model", men_model, "--age", 30, "--height", 1.8, "--weight", 75,
            "--speed", 3.5, "-o", tmp_path / "man.bvh"]
    code, _, err = _run(capsys, argv + ["--sex", "F"])
    assert code == 0, err
    assert "warning: sex='F' is not used by this model" in err
    code, _, err = _run(capsys, argv)  # without --sex: no warning about it
    assert code == 0 and "sex=" not in err
