"""Motion that obeys the ground: root from contact, contact report, contact timing, limits.

The generated motions are checked with the project's kinematics and, written
as BVH, with pybvh's and bvhio's (``benchmarks/_independent_fk.py``).
"""

import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

import biomotion as bm
from biomotion import (GRAVITY, ContactPhases, RangeOfMotionWarning, UnusedInputWarning,
                       contact_report, plant_cycle, plant_feet)

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from _independent_fk import bvhio_points, pybvh_points  # noqa: E402


@pytest.fixture(scope="module")
def lab_generator():
    obs, _ = bm.load_observations("simulated-lab")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return bm.BioMotionGenerator(pa_iterations=200).fit(obs)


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


# ------------------------------------------------------------------ plant_feet

def _standing(n=30):
    values = np.zeros((n, 72))
    values[:, bm.VARIABLES.index("RightUpperLeg.z")] = 5 * np.sin(np.linspace(0, 3, n))
    return values


def test_double_support_stands_on_the_floor_without_sliding():
    sk = bm.Skeleton.from_height(1.8)
    values = plant_feet(_standing(), np.arange(30) / 100, np.ones((30, 2), bool), sk)
    marks = sk.landmarks(values)
    low = np.minimum(marks["RightHeel"][:, 1], marks["LeftHeel"][:, 1])
    assert_allclose(low, 0.0, atol=1e-12)
    assert np.isfinite(values).all()


def test_plant_feet_rejects_bad_shapes_and_a_series_starting_in_flight():
    sk = bm.Skeleton.from_height(1.8)
    with pytest.raises(ValueError, match="expected \\(n, 72\\), \\(n,\\), \\(n, 2\\)"):
        plant_feet(np.zeros((5, 72)), np.arange(4), np.ones((5, 2), bool), sk)
    contact = np.ones((5, 2), bool)
    contact[0] = False
    with pytest.raises(ValueError, match="start and end in stance"):
        plant_feet(np.zeros((5, 72)), np.arange(5), contact, sk)


def test_plant_cycle_stance_pinned_flight_ballistic_and_exact_speed(runner):
    sk = bm.Skeleton.from_height(1.68)
    T = runner.stride_duration_s
    phases = runner.contact_phases()
    grid, values = plant_cycle(runner.values, phases, T, 3.5, sk, n_grid=800)
    assert_allclose(values[-1, 0] - values[0, 0], 3.5 * T, rtol=1e-12)
    assert_allclose(values[-1, 1:3], values[0, 1:3], atol=1e-12)
    t = grid * T
    rot, pos = sk.global_transforms(values)
    com = sk.centre_of_mass(transforms=(rot, pos))
    from biomotion.core._ground import foot_points
    pts = foot_points(sk, (rot, pos))
    stacks = [np.stack([pts[side + p] for p in ("Heel", "Ball", "ToeTip")], axis=1)
              for side in ("Right", "Left")]
    low = np.stack([s[:, :, 1].min(axis=1) for s in stacks], axis=1)
    assert low.min() > -0.002  # never through the floor (the guard's tolerance)
    on = np.abs(low) < 1e-7  # the derived contact: a foot's lowest point on the floor
    # it is the predicted one, ended where the rigid foot starts to lift (lift-off)
    planned = phases.contact(grid)
    assert not (on & ~planned).any()
    assert np.mean(on != planned) < 0.08
    # flight: the centre of mass on a parabola of -g, horizontally at a constant velocity
    flight = ~on.any(axis=1)
    h = np.diff(t)
    inner = flight[1:-1] & flight[:-2] & flight[2:]
    acc = 2 * ((com[2:, 1] - com[1:-1, 1]) / h[1:] - (com[1:-1, 1] - com[:-2, 1]) / h[:-1]) \
        / (h[1:] + h[:-1])
    assert inner.sum() > 50
    assert_allclose(acc[inner], -GRAVITY, rtol=1e-3)
    vx = np.diff(com[:, 0]) / h
    steps = flight[:-1] & flight[1:]
    d = np.diff(np.concatenate([[0], steps.astype(int), [0]]))
    for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)):
        assert np.ptp(vx[a:b]) < 1e-6  # one constant velocity per flight
    # stance: the point the foot rolls on does not move horizontally
    for f in range(2):
        steps = np.flatnonzero(on[:-1, f] & on[1:, f] & ~on[1:, 1 - f])
        k = np.argmin(stacks[f][steps + 1, :, 1], axis=1)
        d = stacks[f][steps + 1, k][:, [0, 2]] - stacks[f][steps, k][:, [0, 2]]
        assert np.abs(d).max() < 1e-6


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
                    equal_nan=True)
    assert len(ours) >= 7 and set(ours.side) == {"right", "left"}
    assert (ours.slide_fraction < 0.03).all()
    assert (ours.floor_mid_m.abs() < 0.01).all() and (ours.lowest_m > -0.01).all()
    flights = ours.flight_com_acc_g.dropna()
    assert len(flights) >= 6 and (abs(flights - 1.0) < 0.15).all()
    # contact time: the predicted one, or up to 10 % shorter where the rigid foot lifts first
    planned = runner.contact_phases().right_toe_off * motion.n_frames / 4 / 120.0
    right = ours[ours.side == "right"].contact_time_s
    assert ((right <= planned + 1.5 / 120.0) & (right >= 0.9 * planned - 1 / 120.0)).all(), \
        (right, planned)
    other = bvhio_points(path, 1.68)
    if other is not None:  # bvhio installed (requirements-test.txt)
        third = contact_report(other[0], frame_time=other[1])
        assert_allclose(third.contact_time_s, ours.contact_time_s)
        assert_allclose(third.floor_mid_m, ours.floor_mid_m, atol=1e-5)


def test_root_model_keeps_the_paper_output_and_contact_differs(runner):
    planted = runner.to_motion(n_cycles=1, fps=60.0)
    paper = runner.to_motion(n_cycles=1, fps=60.0, root="model")
    assert_allclose(planted.values[:, 3:], paper.values[:, 3:])
    assert np.abs(planted.values[:, 1] - paper.values[:, 1]).max() > 0.005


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
    batch = lab_generator.predict({"age": [30, 30], "sex": ["M", "M"], "height_m": [1.8, 1.8],
                                   "weight_kg": [70, 70], "speed_m_s": [3.5, 11.0]})
    limited, scale = lab_generator.limit_range_of_motion(batch)
    assert scale[0] == 1.0 and scale[1] < 1.0
    assert_allclose(limited[0], batch[0])
    mean = lab_generator.pca_.mean_
    assert_allclose(limited[1], mean + scale[1] * (batch[1] - mean))


# ------------------------------------------------------------------ unused inputs

def test_unused_inputs_warn(lab_generator):
    obs, _ = bm.load_observations("simulated-lab")
    men = obs.meta.index[obs.meta.sex == "M"]
    only_men = bm.Observations(obs.W[men], obs.meta.loc[men].reset_index(drop=True),
                               obs.observed)
    no_age = bm.Observations(obs.W, obs.meta.assign(age=np.nan), obs.observed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        men_model = bm.BioMotionGenerator(pa_iterations=100).fit(only_men)
        ageless = bm.BioMotionGenerator(pa_iterations=100).fit(no_age)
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
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from test_generator import synthetic_cohort

    obs = synthetic_cohort(n_subjects=10, seed=11)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gen = bm.BioMotionGenerator(pa_iterations=100).fit(obs)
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
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from test_generator import synthetic_cohort

    obs = synthetic_cohort(n_subjects=6, seed=12)
    meta = obs.meta.drop(columns=["toe_off_phase", "left_strike_phase", "left_toe_off_phase"])
    with pytest.warns(UserWarning, match="no contact phases .*Hamner & Delp \\(2013\\) force"):
        gen = bm.BioMotionGenerator(pa_iterations=100).fit(bm.Observations(obs.W, meta,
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
        rep = contact_report(motion, height_m=float(row["height_m"]))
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
