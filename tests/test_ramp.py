"""A runner who changes speed: one motion through cycles at successive speeds."""

import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose

import biomotion as bm
from biomotion.core._foot_lock import KNEE_BAND_DEG

RUNNER = {"age": 30.0, "sex": "F", "height_m": 1.68, "weight_kg": 60.0}
SPEEDS = np.linspace(2.6, 4.4, 6)


@pytest.fixture(scope="module")
def gen():
    """The paper's model of the simulated lab (bundled): cycles that run like people, so
    that the feet can be checked."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        obs, _ = bm.load_observations("simulated-lab")
        return bm.BioMotionGenerator.from_preset("paper", pa_iterations=100).fit(obs)


@pytest.fixture(scope="module")
def motion(gen):
    return bm.speed_ramp(gen, SPEEDS, style=bm.Style(2), **RUNNER)


def test_each_cycle_is_planted_by_one_call_to_the_root_derivation(gen, monkeypatch):
    from biomotion.model import _cycle

    calls = []
    original = _cycle.lock_cycle

    def counting(*args, **kwargs):
        calls.append(args[3])  # the speed
        return original(*args, **kwargs)

    monkeypatch.setattr(_cycle, "lock_cycle", counting)
    bm.speed_ramp(gen, SPEEDS, **RUNNER)
    assert_allclose(calls, SPEEDS)


def test_duration_cadence_and_stride_follow_the_model(gen, motion):
    cycles = [gen.cycle(**RUNNER, speed_m_s=v, style=bm.Style(2)) for v in SPEEDS]
    durations = np.array([c.stride_duration_s for c in cycles])
    assert np.all(np.diff(durations) < 0)  # faster: shorter strides in time
    total = motion.n_frames * motion.frame_time
    # the blend holds the first and last half cycle alone; in between, each stride lasts
    # between its neighbours' durations
    assert durations.sum() - 0.5 * np.ptp(durations) < total < durations.sum() + 0.01
    report = bm.contact_report(motion)
    right = report[(report["kind"] == "stance") & (report["side"] == "right")]
    strides = np.diff(right["touchdown_s"].to_numpy())
    assert np.all(np.diff(strides) < 0.01) and strides[-1] < strides[0]
    # the root advances at the asked speeds: slow at the start, fast at the end
    x = motion.values[:, 0]
    fps = 1 / motion.frame_time
    first = (x[round(durations[0] * fps)] - x[0]) / durations[0]  # over a whole stride
    last = (x[-1] - x[-1 - round(durations[-1] * fps)]) / durations[-1]
    assert first == pytest.approx(SPEEDS[0], rel=0.05)
    assert last == pytest.approx(SPEEDS[-1], rel=0.05)


def test_feet_stay_planted_and_flights_stay_ballistic(motion):
    report = bm.contact_report(motion)
    stance = report[report["kind"] == "stance"]
    assert len(stance) >= 2 * len(SPEEDS) - 2
    assert stance["slide_fraction"].abs().max() < 0.03
    assert stance["floor_mid_m"].abs().max() < 0.01
    acc = report["flight_com_acc_g"].dropna()
    assert ((acc - 1).abs() < 0.15).all()


def test_no_pop_at_a_cycle_boundary(motion):
    """Joint positions move across a cycle boundary (a right strike) as they do at a left
    strike, half a cycle away, where one cycle plays alone: a touchdown stops a foot, so
    both have their peaks, and a pop would make the boundaries' larger."""
    pts = bm.skeleton_points(motion.values, motion.skeleton)
    step = np.linalg.norm(np.diff(pts, axis=0), axis=2).max(axis=1)
    accel = np.linalg.norm(np.diff(pts, 2, axis=0), axis=2).max(axis=1)
    report = bm.contact_report(motion)
    stance = report[report["kind"] == "stance"]

    def near(side):
        mask = np.zeros(len(accel), bool)
        for t in stance[stance["side"] == side]["touchdown_s"]:
            f = int(round(t / motion.frame_time))
            mask[max(f - 3, 0):f + 3] = True
        return mask

    assert step.max() < 1.2 * np.percentile(step, 99)
    assert accel[near("right")].max() < 1.5 * accel[near("left")].max()


def test_angles_are_continuous_and_blend_the_neighbouring_cycles(gen):
    cycles = [gen.cycle(**RUNNER, speed_m_s=v) for v in (3.0, 4.0)]
    motion = bm.stitch_cycles(cycles, fps=240.0)
    knee = bm.VARIABLES.index("RightLowerLeg.z")
    jumps = np.abs(np.diff(motion.values[:, knee]))
    assert jumps.max() < 3 * np.median(jumps) + 1.0
    # inside the first half cycle the motion is the first cycle alone: its locked stride
    first = cycles[0]
    T = first.stride_duration_s
    frames = np.arange(int(0.45 * T * 240))
    locked = first._locked(T, RUNNER["height_m"]).frames(frames / 240 / T)
    assert_allclose(motion.values[frames, knee], locked[:, knee], atol=0.1)  # 401-point grid
    # which is the model's curve but for the stance knee's locking (at most its band)
    n = first.n_samples
    curve = np.interp(frames / 240 / T, np.arange(n + 1) / n,
                      np.r_[first.values[:, knee], first.values[0, knee]])
    assert np.abs(motion.values[frames, knee] - curve).max() < KNEE_BAND_DEG + 0.6


def test_one_speed_matches_the_looped_cycle(gen):
    cycle = gen.cycle(**RUNNER, speed_m_s=3.5)
    ramp = bm.stitch_cycles([cycle] * 3, fps=120.0)
    loop = cycle.to_motion(n_cycles=3, fps=120.0)
    assert abs(ramp.n_frames - loop.n_frames) <= 1
    n = min(ramp.n_frames, loop.n_frames) - 2
    # the same root derivation; the loop stretches 3 strides over its whole frames
    assert_allclose(ramp.values[:n, 1], loop.values[:n, 1], atol=0.01)


def test_bad_ramps_are_named(gen):
    with pytest.raises(ValueError, match="expected one speed per cycle"):
        bm.speed_ramp(gen, [], **RUNNER)
    with pytest.raises(ValueError, match="number of speeds .* outside 1-1000"):
        bm.speed_ramp(gen, np.full(1001, 3.0), **RUNNER)
    with pytest.raises(ValueError, match="speed_m_s=-1"):
        bm.speed_ramp(gen, [3.0, -1.0], **RUNNER)
    with pytest.raises(ValueError, match="no cycle to stitch"):
        bm.stitch_cycles([])
    with pytest.raises(ValueError, match="fps 1 is outside"):
        bm.stitch_cycles([gen.cycle(**RUNNER, speed_m_s=3.0)], fps=1)
