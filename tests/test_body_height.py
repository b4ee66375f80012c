"""Bodies at the right height: read_mot on the Hamner trials, and the BVH a model fitted on
them writes, read back with an independent reader (pybvh) and its own forward kinematics."""

import numpy as np
import pybvh
import pytest

import biomotion as bm
from biomotion.core._skeleton import SEGMENTS


def _lowest_foot(skeleton, values):
    """Per foot, the lowest of heel, toe joint and toe tip (m), each shape (n_frames,)."""
    rot, pos = skeleton.global_transforms(values)
    marks = skeleton.landmarks(transforms=(rot, pos))
    return {side: np.minimum.reduce([marks[f"{side}Heel"][:, 1], marks[f"{side}ToeTip"][:, 1],
                                     pos[:, SEGMENTS.index(f"{side}Toe"), 1]])
            for side in ("Right", "Left")}


def test_floor_height_on_a_planted_stance():
    """Synthetic running with feet on y = 0 in stance: the floor is found at 0, and moved."""
    from _cohorts import running_trial

    m, _ = running_trial(treadmill=True)
    assert bm.floor_height(m.values, m.skeleton) == pytest.approx(0.0, abs=0.005)
    up = m.values.copy()
    up[:, 1] += 0.07
    assert bm.floor_height(up, m.skeleton) == pytest.approx(0.07, abs=0.005)
    still = np.zeros((20, 72))
    assert np.isnan(bm.floor_height(still, m.skeleton))  # no foot passes beneath the hips


def test_hamner_feet_on_the_floor_at_mid_stance(hamner_dir):
    """All 32 trials: per trial, the median over the force plates' stances of the lowest foot
    point at mid-stance (halfway from strike to toe-off) lies within 1.5 cm of the floor."""
    cohort = bm.read_hamner(hamner_dir)
    medians = []
    for i in range(len(cohort)):
        meta = cohort.meta.iloc[i]
        m = cohort.load_trial(i)
        assert m.skeleton.height == pytest.approx(float(meta.height_m), rel=0.02)
        truth = bm.force_plate_events(bm.read_grf(
            hamner_dir / "grf" / f"{meta.subject}_{meta.trial}_grf_forces.mot"))
        low = _lowest_foot(m.skeleton, m.values)
        mids = []
        for side, key in (("Right", "right"), ("Left", "left")):
            for strike in getattr(truth, f"{key}_s"):
                off, _ = truth.contact_time(key, strike)
                mid = 0.5 * (strike + off)
                if np.isfinite(mid) and m.times[0] <= mid <= m.times[-1]:
                    mids.append(np.interp(mid, m.times, low[side]))
        medians.append(np.median(mids))
    medians = np.array(medians)
    assert np.abs(medians).max() <= 0.015, medians.round(4)


@pytest.fixture(scope="module")
def hamner_generator(hamner_dir):
    obs, _ = bm.load_observations("hamner2013")
    return bm.BioMotionGenerator(regression="pls", pa_iterations=100, random_state=0).fit(obs), obs


@pytest.mark.parametrize("height_m, speed", [(1.75, 3.5), (1.62, 2.5), (1.88, 4.5)])
def test_written_bvh_stands_on_the_floor(hamner_generator, tmp_path, height_m, speed):
    gen, obs = hamner_generator
    cycle = gen.cycle(age=30, sex="M", height_m=height_m, weight_kg=70, speed_m_s=speed)
    path = tmp_path / "run.bvh"
    cycle.to_bvh(path, n_cycles=2, fps=120)
    other = pybvh.read_bvh_file(path, world_up="+y")
    pos = other.node_positions() / 100  # cm -> m, pybvh's own forward kinematics
    idx = other.node_index
    phase = (np.arange(other.frame_count) * other.frame_time / cycle.stride_duration_s) % 1.0
    # mid-stance of each foot, from the contact phases the observations keep
    meta = obs.meta
    right_mid = 0.5 * meta.toe_off_phase.mean()
    left_mid = 0.5 * (meta.left_strike_phase + meta.left_toe_off_phase).mean()
    lows = []
    for side, mid in (("Right", right_mid), ("Left", left_mid)):
        foot = np.min([pos[:, idx[n], 1] for n in
                       (f"{side}Foot", f"{side}Toe", f"EndSite{side}Toe")], axis=0)
        near = np.abs((phase - mid + 0.5) % 1.0 - 0.5) * cycle.stride_duration_s <= 0.5 / 120
        lows += list(foot[near])
    assert np.abs(np.median(lows)) <= 0.015, np.round(lows, 4)
    # standing height by pybvh's rest pose: head top above the lowest foot point
    rest = other.rest_pose_positions() / 100
    standing = rest[idx["EndSiteHead"], 1] - rest[:, 1].min()
    assert standing == pytest.approx(height_m, rel=0.02)
    # and in the running motion the head never rises above the runner's height
    assert pos[:, idx["EndSiteHead"], 1].max() <= height_m * 1.02
