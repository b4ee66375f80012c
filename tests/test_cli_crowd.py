"""``biomotion generate --sample`` and ``--speed A:B``, ``biomotion crowd``, the range parsers."""

import argparse
import zipfile

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings, strategies as st

import biomotion as bm
from biomotion.cli import main
from biomotion.cli._args import body_range
from biomotion.core._body_values import value_problem

from test_validation import synthetic

BODY = ["--age", "30", "--sex", "F", "--height", "1.7", "--weight", "62"]


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    folder = tmp_path_factory.mktemp("crowd")
    cohort = folder / "observations.csv"
    synthetic(n_subjects=6, speeds=(2.5, 3.5, 4.5), n_samples=16).to_csv(cohort)
    path = folder / "model.npz"
    assert main(["fit", str(cohort), "-o", str(path), "--pa-iterations", "20"]) == 0
    return path


def _run(capsys, argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_generate_sample_is_a_reproducible_individual(model, tmp_path, capsys):
    paths = [tmp_path / f"{k}.bvh" for k in ("a", "b", "c", "mean")]
    for path, extra in zip(paths, (["--sample", 7], ["--sample", 7], ["--sample", 8], [])):
        code, out, err = _run(capsys, ["generate", "--model", model, *BODY, "--speed", "3.5",
                                       *extra, "-o", path])
        assert code == 0, err
        assert ("a sampled individual (seed" in out) == bool(extra)
    a, b, c, mean = (bm.read_bvh(p).values for p in paths)
    np.testing.assert_allclose(a, b, rtol=0, atol=0)
    assert np.abs(a - c).max() > 0.1 and np.abs(a - mean).max() > 0.1
    gen = bm.load_generator(model)
    cycle = gen.cycle(age=30, sex="F", height_m=1.7, weight_kg=62, speed_m_s=3.5,
                      style=bm.Style(7))
    np.testing.assert_allclose(a, cycle.to_motion().values, atol=2e-4)  # file precision


def test_generate_sample_csv_has_the_mean_csv_columns(model, tmp_path, capsys):
    sampled, mean = tmp_path / "s.csv", tmp_path / "m.csv"
    code, out, err = _run(capsys, ["generate", "--model", model, *BODY, "--speed", "3.5",
                                   "--sample", "3", "--individual", "2", "-o", sampled])
    assert code == 0, err
    assert "seed 3, individual 2" in out
    assert _run(capsys, ["generate", "--model", model, *BODY, "--speed", "3.5", "-o",
                         mean])[0] == 0
    s, m = pd.read_csv(sampled), pd.read_csv(mean)
    assert list(s.columns) == list(m.columns)
    assert not np.allclose(s["RightLowerLeg.z"], m["RightLowerLeg.z"])
    # the band is the average runner's, wherever the individual lies
    np.testing.assert_allclose(s["RightLowerLeg.z_pointwise_lower"], m["RightLowerLeg.z_pointwise_lower"], atol=1e-9)


def test_generate_a_speed_ramp(model, tmp_path, capsys):
    path = tmp_path / "ramp.bvh"
    code, out, err = _run(capsys, ["generate", "--model", model, *BODY, "--speed", "3:4.5",
                                   "--cycles", "8", "--sample", "2", "--fps", "60", "-o", path])
    assert code == 0, err
    assert "8 cycles from 3 to 4.5 m/s" in out
    motion = bm.read_bvh(path)
    gen = bm.load_generator(model)
    strides = [gen.predict_duration(pd.DataFrame([{"age": 30, "sex": "F", "height_m": 1.7,
                                                   "weight_kg": 62, "speed_m_s": v}]))[0]
               for v in np.linspace(3, 4.5, 8)]
    assert abs(motion.n_frames / 60 - sum(strides)) < 0.5 * np.ptp(strides) + 0.05
    assert _run(capsys, ["generate", "--model", model, *BODY, "--speed", "4.5:3", "-o",
                         tmp_path / "down.bvh"])[0] == 0  # slowing down too


@pytest.mark.parametrize("extra, match", [
    (["--speed", "3:4", "-o", "{tmp}/r.csv"], "--speed 3:4 writes a runner who changes speed"),
    (["--speed", "3", "--sample", "-1", "-o", "{tmp}/r.bvh"], "argument --sample: -1 is outside"),
    (["--speed", "3", "--sample", "x", "-o", "{tmp}/r.bvh"], "argument --sample: 'x' is not"),
    (["--speed", "3", "--individual", "2", "-o", "{tmp}/r.bvh"], "--individual 2 needs --sample"),
    (["--speed", "3:", "-o", "{tmp}/r.bvh"], "argument --speed: ''"),
    (["--speed", "3:40", "-o", "{tmp}/r.bvh"], "argument --speed: 40; expected m/s"),
    (["--speed", "1:2:3", "-o", "{tmp}/r.bvh"], "argument --speed: '1:2:3'; expected LOW:HIGH"),
])
def test_generate_refuses_bad_values_naming_the_option(model, tmp_path, capsys, extra, match):
    argv = ["generate", "--model", model, *BODY, *[a.format(tmp=tmp_path) for a in extra]]
    code, out, err = _run(capsys, argv)
    assert code == 2 and match in err, err


def test_crowd_writes_files_table_and_zip(model, tmp_path, capsys):
    out_dir = tmp_path / "crowd"
    code, out, err = _run(capsys, ["crowd", "--model", model, "--n", "5", "--seed", "4",
                                   "--speed", "3:4", "--sex", "mixed", "--cycles", "2",
                                   "--fps", "60", "-o", out_dir, "--zip"])
    assert code == 0, err
    table = pd.read_csv(out_dir / "crowd.csv")
    assert list(table.columns) == list(bm.model._crowd.CROWD_COLUMNS)
    assert list(table["file"]) == [f"runner_{i:03d}.bvh" for i in range(1, 6)]
    assert (table["seed"] == 4).all() and list(table["individual"]) == list(range(5))
    assert table["speed_m_s"].between(3, 4).all()
    assert set(table["sex"]) <= {"F", "M"}
    with zipfile.ZipFile(out_dir / "crowd.zip") as archive:
        assert sorted(archive.namelist()) == sorted([*table["file"], "crowd.csv"])
    # runner 3 again with generate: the same person
    row = table.iloc[2]
    again = tmp_path / "again.bvh"
    argv = ["generate", "--model", model, "--age", row["age"], "--sex", row["sex"], "--height",
            row["height_m"], "--weight", row["weight_kg"], "--speed", row["speed_m_s"],
            "--sample", 4, "--individual", 2, "--cycles", 2, "--fps", 60, "-o", again]
    assert _run(capsys, argv)[0] == 0
    np.testing.assert_allclose(bm.read_bvh(again).values,
                               bm.read_bvh(out_dir / row["file"]).values, atol=1e-3)
    # the same seed, the same crowd
    second = tmp_path / "second"
    assert _run(capsys, ["crowd", "--model", model, "--n", "5", "--seed", "4", "--speed",
                         "3:4", "--cycles", "2", "--fps", "60", "-o", second])[0] == 0
    pd.testing.assert_frame_equal(pd.read_csv(second / "crowd.csv"), table)


def test_crowd_refuses_bad_values_and_never_overwrites(model, tmp_path, capsys):
    full = tmp_path / "full"
    full.mkdir()
    (full / "keep.txt").write_text("mine")
    cases = [
        (["--n", "0", "-o", tmp_path / "a"], "argument --n: 0 is outside 1-1000 runners"),
        (["--n", "1001", "-o", tmp_path / "a"], "argument --n: 1001 is outside"),
        (["--n", "2.5", "-o", tmp_path / "a"], "argument --n: '2.5' is not a whole number"),
        (["--n", "3", "--seed", "-2", "-o", tmp_path / "a"], "argument --seed: -2 is outside"),
        (["--n", "3", "--height", "1.9:1.6", "-o", tmp_path / "a"],
         "argument --height: 1.9:1.6; expected LOW:HIGH with LOW <= HIGH"),
        (["--n", "3", "--weight", "60:9000", "-o", tmp_path / "a"], "argument --weight: 9000"),
        (["--n", "3", "--sex", "X", "-o", tmp_path / "a"], "argument --sex: invalid choice"),
        (["--n", "3", "-o", full], "is not empty; expected a new (or empty) folder"),
        (["--n", "3", "-o", model], "that is the --model file"),
        (["--n", "3", "-o", tmp_path / "no" / "such"], "folder"),
        (["--n", "1000", "--cycles", "1000", "-o", tmp_path / "a"], "frames in all; at most"),
    ]
    for extra, match in cases:
        code, out, err = _run(capsys, ["crowd", "--model", model, *extra])
        assert code == 2 and match in err, (extra, err)
    assert (full / "keep.txt").read_text() == "mine"
    assert not (tmp_path / "a").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary left


@settings(max_examples=200, deadline=None)
@given(st.floats(0.1, 11.9), st.floats(0.1, 11.9))
def test_speed_ranges_parse_or_are_refused(a, b):
    parse = body_range("speed_m_s")
    text = f"{a!r}:{b!r}"
    if a <= b:
        assert parse(text) == (a, b)
    else:
        with pytest.raises(argparse.ArgumentTypeError, match="LOW <= HIGH"):
            parse(text)
    assert body_range("speed_m_s", ordered=False)(text) == (a, b)
    assert parse(repr(a)) == a


@settings(max_examples=300, deadline=None)
@given(st.text(max_size=20))
def test_any_text_is_a_range_or_a_clear_error(text):
    for column in ("height_m", "weight_kg", "age", "speed_m_s"):
        try:
            out = body_range(column)(text)
        except argparse.ArgumentTypeError as exc:
            assert str(exc)
            continue
        values = out if isinstance(out, tuple) else (out,)
        assert all(value_problem(column, v) is None for v in values)
        assert values == tuple(sorted(values))
