"""Motion that obeys the ground: locked feet, contact report, contact timing, limits.

The generated motions are checked with the project's kinematics and, written
as BVH, with pybvh's and bvhio's (``benchmarks/independent_fk.py``, on the path through
tests/conftest.py).
"""

import warnings

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

import biomotion as bm
from biomotion import (GRAVITY, ContactPhases, RangeOfMotionWarning, UnusedInputWarning,
                       contact_report, joint_corrections)

from _cohorts import synthetic_cohort
from independent_fk import bvhio_points, pybvh_points


@pytest.fixture(scope="module")
def lab_generator():
    obs, _ = bm.load_observations("simulated-lab")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return bm.BioMotionGenerator(regression="pls", pa_iterations=200).fit(obs)


@pytest.fixture(scope="module")
def runner(lab_generator):
    return lab_generator.cycle(age=30, sex="F", height_m=1.68, weight_kg=60, speed_m_s=3.5)


# ------------------------------------------------------------------ contact phases

def test_contact_phases_validate_and_limit():
    p = ContactPhases(0.36, 0.5, 0.86, source="test")
    assert p.duty_factor == pytest.approx(0.36)
    assert p.flight_fraction == pytest.approx(0.28)
    assert_allclose(p.contact([0.0, 0.2, 0.4, 0.6, 0.9, 1.0]),
                    [[1, 0], [1, 0], [0, 0], [0, 1], [0, 0], [1, 0]])
    for bad in ((0.6, 0.5, 0.9), (0.3, 0.5, 1.2), (np.nan, 0.5, 0.9), (0.0, 0.5, 0.9)):
        with pytest.raises(ValueError, match="expected 0 < right_toe_off < left_strike"):
            ContactPhases(*bad)
    # a regression pushed past running (walking-like duty factors) is made valid
    q = ContactPhases.limited(0.58, 0.52, 1.1)
    assert q.left_strike - q.right_toe_off >= 0.02 - 1e-12 and q.left_toe_off <= 0.98
    assert ContactPhases.limited(np.nan, 0.5, 0.8).right_toe_off == 0.05


# ------------------------------------------------------------------ the written motion

def test_generated_motion_obeys_the_ground_by_our_and_independent_kinematics(runner, tmp_path):
    motion = runner.to_motion(n_cycles=4, fps=120.0)
    ours = contact_report(motion)
    assert (ours.kind == "stance").all()
    path = tmp_path / "run.bvh"
    bm.write_bvh(motion, path)
    points, dt = pybvh_points(path, 1.68)
    theirs = contact_report(points, frame_time=dt)
    assert_allclose(theirs.drop(columns=["side", "kind"]).to_numpy(float),
                    ours.drop(columns=["side", "kind"]).to_numpy(float), atol=1e-5,
                    rtol=1e-5, equal_nan=True)
    assert len(ours) >= 7 and set(ours.side) == {"right", "left"}
    assert (ours.slide_fraction < 0.03).all()
    assert (ours.floor_mid_m.abs() < 0.01).all() and (ours.lowest_m > -0.01).all()
    flights = ours.flight_com_acc_g.dropna()
    assert len(flights) >= 6 and (abs(flights - 1.0) < 0.15).all()
    # the contact the cycle reports: each stance's first and last contact frame within a
    # frame of its touchdown and toe-off (a count of frames, contact_time_s, can differ from
    # the duration by a frame at each end: the events fall between frames)
    held = runner.contact_phases()
    played = motion.n_frames / 4 / 120.0
    for side, start, end in (("right", 0.0, held.right_toe_off),
                             ("left", held.left_strike, held.left_toe_off)):
        rows = ours[ours.side == side]
        k = np.round(rows.touchdown_s / played - start)
        for first, event in ((rows.touchdown_s, start), (rows.toe_off_s, end)):
            assert (np.abs(first - (k + event) * played) <= 1.0 / 120.0 + 1e-9).all(), (side, rows)
        assert (np.abs(rows.contact_time_s - (end - start) * played) <= 2.0 / 120.0).all()
    other = bvhio_points(path, 1.68)
    if other is not None:  # bvhio installed (requirements-test.txt)
        third = contact_report(other[0], frame_time=other[1])
        assert_allclose(third.contact_time_s, ours.contact_time_s)
        assert_allclose(third.floor_mid_m, ours.floor_mid_m, atol=1e-5)


def test_root_model_keeps_the_paper_output_and_contact_moves_only_legs_and_root(runner):
    locked = runner.to_motion(n_cycles=1, fps=60.0)
    paper = runner.to_motion(n_cycles=1, fps=60.0, root="model")
    legs = [bm.VARIABLES.index(v) for v in bm.LEG_VARIABLES]
    others = np.setdiff1d(np.arange(3, 72), legs)
    assert_allclose(locked.values[:, others], paper.values[:, others])
    assert np.abs(locked.values[:, legs] - paper.values[:, legs]).max() > 0.5
    # the pelvis path is the model's, made ballistic: centimetres, not decimetres, apart
    assert np.abs(locked.values[:, 1:3] - paper.values[:, 1:3]).max() < 0.04
    # what the report says the locking cost
    locked, paper = (runner.to_motion(n_cycles=2, fps=60.0, root=r) for r in ("contact", "model"))
    report = contact_report(locked, model=paper)
    assert set(report.side) == {"right", "left"}
    assert (report[["hip_change_deg", "knee_change_deg", "ankle_change_deg"]] > 0).all().all()
    table = joint_corrections(locked, paper)
    assert list(table.variable) == list(bm.LEG_VARIABLES)
    d = locked.values[:, legs] - paper.values[:, legs]
    assert_allclose(table.max_deg, np.abs(d).max(axis=0))
    assert_allclose(table.rms_deg, np.sqrt((d ** 2).mean(axis=0)))
    knee = report[report.side == "right"].knee_change_deg.max()
    j = bm.VARIABLES.index("RightLowerLeg.z")
    assert knee <= np.abs(locked.values[:, j] - paper.values[:, j]).max() + 1e-12
    with pytest.raises(ValueError, match="expected the same \\(n_frames, 72\\) frames"):
        joint_corrections(locked, paper.values[:-1])
    with pytest.raises(ValueError, match="pass angles="):
        contact_report(bm.evaluation._physics._points_of(locked, None, None)[0],
                       frame_time=locked.frame_time, model=paper)


# ------------------------------------------------------------------ contact report

def test_contact_report_on_a_hand_made_hop():
    """Two feet that touch the floor in turn; positions built by hand, events known."""
    dt, n = 0.01, 200
    t = np.arange(n) * dt
    pts = {}
    i = np.arange(n)
    right = (i % 80) < 30  # contact 0.3 s every 0.8 s
    left = ((i - 40) % 80) < 30
    for side, on in (("Right", right), ("Left", left)):
        y = np.where(on, 0.0, 0.05)
        x = np.where(on, 0.0, 0.0) + 2.0 * t * ~on  # a planted foot does not move
        base = np.column_stack([x, y, np.zeros(n)])
        for p, dx in (("Heel", 0.0), ("Ball", 0.12), ("ToeTip", 0.17)):
            pts[side + p] = base + [dx, 0.0, 0.0]
    com = np.column_stack([2.0 * t, 1.0 - 0.5 * GRAVITY * ((t % 0.4) - 0.2) ** 2, 0 * t])
    pts["COM"] = com
    rep = contact_report(pts, frame_time=dt)
    assert list(rep.columns) == list(bm.CONTACT_REPORT_COLUMNS)
    assert_allclose(rep.contact_time_s, 0.3)
    assert_allclose(rep.slide_fraction, 0.0, atol=1e-12)
    assert_allclose(rep.stride_s.dropna(), 0.8)
    assert_allclose(rep.flight_fraction.dropna(), 0.25, atol=1e-12)


def test_body_report_on_a_hand_made_runner():
    """A pelvis that surges, sways and bobs by known amounts over 0.7 s strides."""
    dt, T, n = 0.005, 0.7, 600
    t = np.arange(n) * dt
    w = 2 * np.pi * t / T
    pelvis = np.column_stack([3.0 * t + 0.01 * np.sin(w), 0.9 + 0.04 * np.cos(2 * w),
                              0.015 * np.sin(w)])
    pts = {"Pelvis": pelvis, "COM": pelvis}
    for side, z in (("Right", 0.07), ("Left", -0.06)):
        for p in ("Heel", "Ball", "ToeTip"):
            pts[side + p] = np.column_stack([3.0 * t, np.zeros(n), np.full(n, z)])
    right = [(k * T, k * T + 0.25) for k in range(5)]
    left = [(k * T + 0.35, k * T + 0.6) for k in range(5)]
    rep = bm.body_report(pts, frame_time=dt, stances={"right": right, "left": left},
                         cutoff_hz=50.0)
    assert list(rep.columns) == list(bm.BODY_REPORT_COLUMNS) and len(rep) == 4
    assert_allclose(rep.speed_m_s, 3.0, rtol=1e-9)
    assert_allclose(rep.sway_m, 0.03, rtol=1e-3)  # 2 x 1.5 cm across the travel
    assert_allclose(rep.vertical_range_m, 0.08, rtol=1e-3)
    surge = 2 * np.pi * 0.01 / T / 3.0  # the forward speed's amplitude over its mean
    assert_allclose(rep.speed_min_ratio, 1 - surge, atol=2e-3)
    assert_allclose(rep.speed_max_ratio, 1 + surge, atol=2e-3)
    assert_allclose(rep.step_width_m, 0.13, atol=1e-12)
    with pytest.raises(ValueError, match="points lack \\['Pelvis'\\]"):
        bm.body_report({k: v for k, v in pts.items() if k != "Pelvis"}, frame_time=dt)


def test_contact_report_bad_input():
    with pytest.raises(ValueError, match="points lack"):
        contact_report({"COM": np.zeros((3, 3))}, frame_time=0.01)
    pts = {f"{s}{p}": np.zeros((4, 3)) for s in ("Right", "Left")
           for p in ("Heel", "Ball", "ToeTip")}
    pts["COM"] = np.zeros((4, 3))
    with pytest.raises(ValueError, match="frame_time=None"):
        contact_report(pts)
    pts["COM"] = np.zeros((5, 3))
    with pytest.raises(ValueError, match="expected one \\(n_frames, 3\\)"):
        contact_report(pts, frame_time=0.01)
    with pytest.raises(ValueError, match="pass height_m"):
        contact_report(bm.Motion(np.zeros((3, 72)), 0.01))


# ------------------------------------------------------------------ range of motion

def test_no_pose_beyond_the_range_of_motion_at_any_input(lab_generator):
    lo = np.array([a for a, _ in bm.ROM_LIMITS.values()])
    hi = np.array([b for _, b in bm.ROM_LIMITS.values()])
    cols = [bm.VARIABLES.index(v) for v in bm.ROM_LIMITS]
    shrunk = 0
    for speed in (0.3, 2.0, 6.0, 8.0, 12.0):
        for height in (1.0, 1.75, 2.5):
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                c = lab_generator.cycle(age=90, sex="F", height_m=height, speed_m_s=speed,
                                        bmi=35)
            motion = c.to_motion(n_cycles=1, fps=200.0)
            a = motion.values[:, cols]
            assert (a >= lo - 1e-9).all() and (a <= hi + 1e-9).all(), (speed, height)
            if c.rom_scale < 1:
                shrunk += 1
                assert c.rom_limited_by in bm.ROM_LIMITS
                assert any(issubclass(w.category, RangeOfMotionWarning)
                           and c.rom_limited_by in str(w.message) for w in caught)
    assert shrunk >= 3  # sprinting far past the cohort folds the knee beyond its range


def test_inputs_inside_the_range_are_untouched(lab_generator):
    inputs = dict(age=30.0, sex="M", height_m=1.78, weight_kg=72.0, speed_m_s=3.5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        c = lab_generator.cycle(**inputs)
    assert c.rom_scale == 1.0 and c.rom_limited_by == ""
    assert_allclose(c.values, lab_generator.predict({k: [v] for k, v in inputs.items()})[0])


def test_limit_range_of_motion_on_a_batch(lab_generator):
    inputs = {"age": [30, 30], "sex": ["M", "M"], "height_m": [1.8, 1.8],
              "weight_kg": [70, 70], "speed_m_s": [3.5, 11.0]}
    batch = lab_generator.predict(inputs, range_of_motion=False)
    limited, scale = lab_generator.limit_range_of_motion(batch)
    assert scale[0] == 1.0 and scale[1] < 1.0
    assert_allclose(limited[0], batch[0])
    mean = lab_generator.pca_.mean_
    assert_allclose(limited[1], mean + scale[1] * (batch[1] - mean))
    # predict applies the same policy by default, as cycle() does
    assert_allclose(lab_generator.predict(inputs), limited)
    one = lab_generator.cycle(30, "M", 1.8, 11.0, weight_kg=70)
    assert_allclose(one.values, limited[1], atol=1e-12) and one.rom_scale == scale[1]


# ------------------------------------------------------------------ unused inputs

def test_unused_inputs_warn(lab_generator):
    obs, _ = bm.load_observations("simulated-lab")
    men = obs.meta.index[obs.meta.sex == "M"]
    only_men = bm.Observations(obs.W[men], obs.meta.loc[men].reset_index(drop=True),
                               obs.observed)
    no_age = bm.Observations(obs.W, obs.meta.assign(age=np.nan), obs.observed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        men_model = bm.BioMotionGenerator(regression="pls", pa_iterations=100).fit(only_men)
        ageless = bm.BioMotionGenerator(regression="pls", pa_iterations=100).fit(no_age)
    with pytest.warns(UnusedInputWarning, match="sex='F' is not used by this model .*only one sex"):
        men_model.cycle(age=30, sex="F", height_m=1.7, speed_m_s=3.5, weight_kg=65)
    with pytest.warns(UnusedInputWarning, match="age=30 is not used by this model .*unknown"):
        ageless.cycle(age=30, sex="F", height_m=1.7, speed_m_s=3.5, weight_kg=65)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnusedInputWarning)
        ageless.cycle(age=None, sex="F", height_m=1.7, speed_m_s=3.5, weight_kg=65)
        lab_generator.cycle(age=30, sex="F", height_m=1.7, speed_m_s=3.5, weight_kg=65)
    with pytest.raises(ValueError, match="input 'sex' is missing"):
        lab_generator.cycle(age=30, sex=None, height_m=1.7, speed_m_s=3.5, weight_kg=65)


# ------------------------------------------------------------------ contact timing

def test_contact_timing_is_fitted_from_observed_phases():
    obs = synthetic_cohort(n_subjects=10, seed=11)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gen = bm.BioMotionGenerator(regression="pls", pa_iterations=100).fit(obs)
    assert gen.contact_.source_ == "observations"
    assert not any("contact" in m for m in gen.notices_)
    meta = obs.meta
    for v in (2.5, 4.5):
        rows = meta[np.isclose(meta.speed_m_s, v)]
        c = gen.cycle(age=float(rows.age.iloc[0]), sex=rows.sex.iloc[0],
                      height_m=float(rows.height_m.iloc[0]), speed_m_s=v,
                      weight_kg=float(rows.weight_kg.iloc[0]))
        assert c.contact.right_toe_off == pytest.approx(rows.toe_off_phase.iloc[0], abs=0.01)
        assert c.contact.left_strike == pytest.approx(rows.left_strike_phase.iloc[0], abs=0.01)
        assert c.contact.source == "observations"


def test_cohort_without_contact_phases_falls_back_on_force_plates_with_a_notice(tmp_path):
    obs = synthetic_cohort(n_subjects=6, seed=12)
    meta = obs.meta.drop(columns=["toe_off_phase", "left_strike_phase", "left_toe_off_phase"])
    with pytest.warns(UserWarning, match="no contact phases .*Hamner & Delp \\(2013\\) force"):
        gen = bm.BioMotionGenerator(regression="pls", pa_iterations=100).fit(bm.Observations(obs.W, meta,
                                                                           obs.observed))
    c = gen.cycle(age=30, sex="F", height_m=1.66, speed_m_s=3.5, weight_kg=60)
    # the force-plate means of the calibration (8 runners): a duty factor of 0.38 at 3.5 m/s
    from biomotion.datasets._calibration import load_cycle_model
    td, to, ls, lo = load_cycle_model().contact_phases(3.5)
    assert c.contact.duty_factor == pytest.approx(0.5 * (to - td + lo - ls), abs=0.005)
    assert 0.36 < c.contact.duty_factor < 0.40
    assert c.contact.left_strike == pytest.approx(0.50, abs=0.02)
    path = tmp_path / "model.npz"
    bm.save_generator(gen, path)
    again = bm.load_generator(path)
    assert again.contact_.source_ == gen.contact_.source_
    c2 = again.cycle(age=30, sex="F", height_m=1.66, speed_m_s=3.5, weight_kg=60)
    assert c2.contact == c.contact


# ------------------------------------------------------------------ the simulated lab

def test_simulated_lab_trials_stand_on_the_floor():
    cohort = bm.load_cohort("simulated-lab")
    import json

    truth = json.loads((cohort.path(0).parents[1] / "truth.json").read_text())
    by_file = {t["file"]: t for t in truth["trials"]}
    reports = []
    for i in range(0, len(cohort), 5):
        row = cohort.meta.iloc[i]
        t = by_file[str(row["file"])]
        # the speed range; slower, the kinematics leave no room for a flight
        # (docs/simulation.md)
        if t["expected"] != "kept" or row["speed_m_s"] < 2.5:
            continue
        motion = bm.read_bvh(cohort.path(i))
        # the body: the recording without its planted segment offsets
        body = motion.values.copy()
        for seg, off in t["offsets_deg"].items():
            j = 3 + 3 * bm.SEGMENTS.index(seg)
            body[:, j:j + 3] -= off
        rep = contact_report(bm.Motion(body, motion.frame_time),
                             height_m=float(row["height_m"]))
        rep = rep[rep.kind == "stance"]
        lo, hi = t["steady_zone_s"]
        steady = rep[(rep.touchdown_s >= lo) & (rep.toe_off_s <= hi)]
        reports.append(steady)
        # the planted touchdowns are the file's: every steady stance starts at one
        planted = np.array(t["right_foot_strikes_s"])
        right = steady[steady.side == "right"].touchdown_s.to_numpy()
        assert np.abs(right[:, None] - planted[None]).min(axis=1).max() < 1.5 / 120.0
    df = pd.concat(reports)
    assert len(df) > 40
    assert df.slide_fraction.mean() < 0.03
    assert df.floor_mid_m.abs().max() < 0.01 and df.lowest_m.min() > -0.01
