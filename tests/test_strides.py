"""Step 1: foot strikes, steady strides, the representative stride."""

from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from biomotion import DataError, Motion, VARIABLES
from biomotion.steps._strides import analyse_strides, detect_foot_strikes
from _cohorts import running_trial


def _errors_frames(found, truth, fps):
    """Each detected strike minus the nearest true one (frames)."""
    return np.array([(t - truth[np.argmin(np.abs(truth - t))]) * fps for t in found])


@pytest.mark.parametrize("method", ["zeni", "velocity"])
@pytest.mark.parametrize("kw", [{}, {"fps": 120.0, "stride_s": 0.65}, {"treadmill": True},
                                {"heading_deg": -40.0}])
def test_strikes_exact_on_synthetic(method, kw):
    m, truth = running_trial(**kw)
    fs = detect_foot_strikes(m, method=method)
    for found, true in ((fs.right_s, truth["right_s"]), (fs.left_s, truth["left_s"])):
        err = _errors_frames(found, true, m.fps)
        assert np.abs(err).max() <= 1.0
        # the velocity method needs a swing apex before a strike: the first may be missed
        assert len(found) >= len(true) - 1
    assert_allclose(fs.right_frames, np.round(fs.right_s * m.fps), atol=1)


def test_zeni_subframe_refinement():
    m, truth = running_trial()
    err = _errors_frames(detect_foot_strikes(m, method="zeni").right_s, truth["right_s"], m.fps)
    assert np.abs(err).max() < 0.1


def test_strikes_table_and_unknown_method():
    m, _ = running_trial(n_strides=3)
    df = detect_foot_strikes(m).to_frame()
    assert list(df.columns) == ["side", "event", "frame", "time_s"]
    assert df["time_s"].is_monotonic_increasing
    assert set(df["event"]) == {"strike", "toe_off"}
    assert df.loc[df["event"] == "toe_off", "frame"].isna().all()
    assert df.loc[df["event"] == "strike", "frame"].notna().all()
    with pytest.raises(ValueError, match="method"):
        detect_foot_strikes(m, method="forceplate")


def test_steady_part_excludes_acceleration_and_deceleration():
    speeds = [1.8, 2.5, 3.0, 3.0, 3.05, 2.98, 3.0, 2.4]
    m, truth = running_trial(speeds=speeds, standing_s=1.0)
    # the synthetic heel's forward maximum is its touchdown: Zeni's events are exact here
    a = analyse_strides(m, speed_tolerance=0.1, method="zeni")
    c = a.candidates
    assert a.steady_speed_m_s == pytest.approx(3.0, abs=0.05)
    # strides start at the true right strikes (the ramp's first one is not listed)
    assert_allclose(c["start_s"], truth["right_s"][:-1], atol=0.01)
    assert_allclose(c["speed_m_s"], speeds[1:], atol=0.01)
    assert c["steady"].tolist() == [False, True, True, True, True, True, False]
    assert c["steady"][a.chosen] and c["chosen"].sum() == 1
    assert a.stride.shape == (50, len(VARIABLES))
    assert a.stride_duration_s == pytest.approx(0.7234, abs=1e-3)
    assert "steady speed 3.00" in a.reason and "dropped" in a.reason
    assert "chosen: stride" in a.summary()


def test_representative_is_closest_to_median():
    m, _ = running_trial(n_strides=7)
    values = m.values.copy()
    # knee bumps of -3..+3 deg, stride 3 untouched: the median stride is the clean one
    starts = analyse_strides(m).candidates["start_s"].to_numpy()
    t = m.times
    j = VARIABLES.index("RightLowerLeg.z")
    for k, s in enumerate(starts):
        inside = (t >= s) & (t < s + 0.72)
        values[inside, j] += (k - 3) * np.sin(np.pi * (t[inside] - s) / 0.72)
    a = analyse_strides(m.with_values(values))
    assert a.chosen == 3
    assert a.candidates["distance_to_median"].idxmin() == 3


def test_treadmill_uses_belt_speed():
    m, _ = running_trial(treadmill=True)
    a = analyse_strides(m, speed_m_s=3.5)
    assert a.treadmill and a.steady_speed_m_s == 3.5
    assert a.candidates["steady"].all()
    assert np.isnan(analyse_strides(m).steady_speed_m_s)


def test_too_short_for_one_stride():
    m, _ = running_trial(n_strides=1)
    short = m.with_values(m.values[:60])
    with pytest.raises(DataError, match=r"too short for one stride: found 1 right"):
        analyse_strides(short)


def test_no_steady_stride():
    m, _ = running_trial(speeds=[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0])
    with pytest.raises(DataError, match="no steady stride"):
        analyse_strides(m, speed_tolerance=0.05)


def test_a_stride_longer_than_running_is_refused():
    # every "stride" two seconds or more: strikes were missed, not a slow runner
    m, _ = running_trial(stride_s=2.4, n_strides=3)
    with pytest.raises(DataError, match=r"no steady stride.*at most 2 s .*missed foot strikes"):
        analyse_strides(m, method="zeni")
    ok, _ = running_trial(stride_s=0.9, n_strides=3)
    assert analyse_strides(ok, method="zeni").stride_duration_s == pytest.approx(0.9, abs=0.02)


def test_missing_height_and_standing_still():
    still = Motion(np.zeros((300, len(VARIABLES))), 0.01, source="still.bvh")
    with pytest.raises(DataError, match="height_m"):
        detect_foot_strikes(still)
    with pytest.raises(DataError, match="still.bvh.*found 0 right"):
        analyse_strides(still, height_m=1.7)


def test_bad_tolerance():
    m, _ = running_trial(n_strides=3)
    with pytest.raises(ValueError, match="speed_tolerance"):
        analyse_strides(m, speed_tolerance=1.5)


def test_real_hamner_trial(hamner_dir):
    from biomotion import read_mot

    m = read_mot(hamner_dir / "ik" / "subject01_run300_ik_coords.mot")
    a = analyse_strides(m, height_m=1.768, speed_m_s=3.0)
    v = detect_foot_strikes(m, height_m=1.768, method="velocity")
    assert a.treadmill and len(a.candidates) >= 4
    durations = a.candidates["duration_s"]
    assert durations.between(0.6, 0.85).all()  # 3 m/s running strides
    # the two methods find the same strides, a few frames apart (docs/steps.md)
    matched = [np.min(np.abs(v.right_s - t)) for t in a.strikes.right_s]
    assert np.median(matched) * m.fps < 10


def test_contact_onset_known_answer():
    """The tangent onset recovers a contact planted in a ballistic acceleration signal."""
    from scipy.ndimage import gaussian_filter1d

    from biomotion.steps._strides import _G, _contact_onsets

    fps, onset = 100.0, 40.3
    t = np.arange(100.0)
    # flight at -g, then a steep linear force rise (one body weight per 3 frames)
    # to a plateau, smoothed as a filtered kinematic signal would be
    accel = np.where(t < onset, -_G, np.minimum(-_G + (t - onset) * _G / 3, 1.5 * _G))
    accel = gaussian_filter1d(accel, 0.7)
    found = _contact_onsets(accel, np.array([30.0]), fps)
    assert_allclose(found, [onset], atol=0.5)
    # no flight before the rise (acceleration near 0 g): not a contact onset
    assert np.isnan(_contact_onsets(accel + _G, np.array([30.0]), fps)).all()


def test_contact_falls_back_to_zeni_without_flight():
    # the synthetic trials are kinematic only (no ballistic flight phase)
    m, _ = running_trial()
    contact = detect_foot_strikes(m, method="contact")
    zeni = detect_foot_strikes(m, method="zeni")
    assert contact.method == "zeni"
    assert_allclose(contact.right_s, zeni.right_s)


def test_contact_on_real_hamner_trials(hamner_dir):
    """On real running the centre-of-mass dynamics move Zeni's events later, to touchdown."""
    from biomotion import read_hamner

    cohort = read_hamner(hamner_dir)
    lags, gaps = [], []
    for i in range(len(cohort)):
        m = cohort.load_trial(i)
        height = float(cohort.meta["height_m"].iloc[i])
        contact = detect_foot_strikes(m, height_m=height, method="contact")
        zeni = detect_foot_strikes(m, height_m=height, method="zeni")
        velocity = detect_foot_strikes(m, height_m=height, method="velocity")
        assert contact.method == "contact"
        lags.append(np.median(contact.right_s - zeni.right_s) * m.fps)
        stride = np.median(np.diff(contact.right_s))
        gaps += [np.min(np.abs(velocity.right_s - t)) * m.fps for t in contact.right_s
                 if np.min(np.abs(velocity.right_s - t)) < 0.25 * stride]
    # swing-leg retraction: Zeni's maxima come 2-8 frames before touchdown
    assert 2 < min(lags) and max(lags) < 8
    # the foot's vertical velocity (no shared signal) agrees: measured median 1.32 frames
    assert np.median(gaps) <= 2.0


def test_times_are_in_the_motions_own_time_base():
    """A trial whose clock starts at 5 s reports strikes and strides 5 s later, nothing else."""
    m, _ = running_trial(treadmill=True)
    late = replace(m, start_time=5.0)
    a, b = analyse_strides(m, speed_m_s=3.0), analyse_strides(late, speed_m_s=3.0)
    assert_allclose(b.strikes.right_s, a.strikes.right_s + 5.0, atol=1e-9)
    assert_allclose(b.candidates["start_s"], a.candidates["start_s"] + 5.0, atol=1e-9)
    assert b.chosen == a.chosen
    assert_allclose(b.stride, a.stride, atol=1e-9)
    assert_allclose(b.strikes.right_frames, a.strikes.right_frames)


def test_real_hamner_strikes_use_the_files_clock(hamner_dir):
    from biomotion import read_mot

    path = hamner_dir / "ik" / "subject01_run300_ik_coords.mot"
    lines = path.read_text().splitlines()
    end = [line.strip() for line in lines].index("endheader")
    first = float(lines[end + 2].split()[0])  # after the column labels
    m = read_mot(path, height_m=1.768)
    assert first > 0 and m.start_time == first
    relative = detect_foot_strikes(replace(m, start_time=0.0), height_m=1.768)
    strikes = detect_foot_strikes(m, height_m=1.768)
    assert_allclose(strikes.right_s, relative.right_s + first, atol=1e-9)
    assert strikes.right_s.min() >= first


def test_toe_offs_and_contact_phases_on_synthetic():
    """Synthetic running with stance duty 0.35: contact phases from the events, both feet."""
    m, truth = running_trial(speeds=3.0)
    a = analyse_strides(m, method="zeni")
    s = a.strikes
    assert len(s.right_toe_offs_s) >= len(s.right_s) - 1
    c = a.candidates
    for col in ("contact_time_s", "toe_off_phase", "left_strike_phase", "left_toe_off_phase"):
        assert c[col].notna().all(), col
    assert_allclose(c["contact_time_s"], c["toe_off_phase"] * c["duration_s"], rtol=1e-12)
    # the stance foot is planted until phase 0.35; the synthetic foot then lifts slowly, so
    # its toe tip clears the floor by the toe-off clearance a little later, before mid-stride
    assert c["toe_off_phase"].between(0.35, 0.5).all()
    assert_allclose(c["left_strike_phase"], 0.5, atol=0.01)  # left leg half a stride later
    assert_allclose(c["left_toe_off_phase"] - c["left_strike_phase"], c["toe_off_phase"],
                    atol=0.02)  # a symmetric gait
    first, contact = s.contact_time("right", s.right_s[0])
    assert first == s.right_toe_offs_s[s.right_toe_offs_s > s.right_s[0]].min()
    assert contact == pytest.approx(first - s.right_s[0])
    assert np.isnan(s.contact_time("right", m.times[-1])[1])  # no toe-off after the end


def test_heel_speed_strikes_follow_zeni_by_the_heel_braking():
    """heel-speed = Zeni's event moved to where the heel's relative velocity reaches -0.45 U."""
    from biomotion.steps._strides import STRIKE_FRACTION

    m, _ = running_trial(treadmill=True)
    zeni = detect_foot_strikes(m, method="zeni")
    heel = detect_foot_strikes(m, speed_m_s=3.0)
    assert heel.method == "heel-speed" and len(heel.right_s) == len(zeni.right_s)
    lag = heel.right_s - zeni.right_s
    assert (lag > 0).all() and np.ptp(lag) < 0.2 / m.fps  # one lag: the same every stride
    # at each event, the heel's velocity relative to the pelvis is -STRIKE_FRACTION * belt
    lm = m.skeleton.landmarks(m.values)
    rel = np.gradient(lm["RightHeel"][:, 0] - m.values[:, 0]) * m.fps
    at = np.interp((heel.right_s - m.start_time) * m.fps, np.arange(m.n_frames), rel)
    # (the first event is at the trial's edge, where the one-stride speed average is one-sided)
    assert_allclose(at[1:], -STRIKE_FRACTION * 3.0, atol=0.02)
    # later fraction, later strike; belt speed measured from the feet when not given
    later = detect_foot_strikes(m, speed_m_s=3.0, strike_fraction=0.7)
    assert (later.right_s > heel.right_s).all()
    measured = detect_foot_strikes(m)
    assert_allclose(measured.right_s, heel.right_s, atol=1.0 / m.fps)
    with pytest.raises(ValueError, match="strike_fraction"):
        detect_foot_strikes(m, strike_fraction=1.2)
    with pytest.raises(ValueError, match="toe_clearance_s"):
        detect_foot_strikes(m, toe_clearance_s=0.0)


def test_stride_choice_middle():
    speeds = [1.8, 2.5, 3.0, 3.0, 3.05, 2.98, 3.0, 2.4]
    m, _ = running_trial(speeds=speeds, standing_s=1.0)
    median = analyse_strides(m)
    middle = analyse_strides(m, stride_choice="middle")
    c = middle.candidates
    centre = 0.5 * (c["start_s"].min() + c["end_s"].max())
    steady = c[c["steady"]]
    expected = (0.5 * (steady["start_s"] + steady["end_s"]) - centre).abs().idxmin()
    assert middle.chosen == expected and middle.stride_choice == "middle"
    assert "middle of the running sequence" in middle.reason
    assert median.stride_choice == "median"
    numbers = ["start_s", "end_s", "duration_s", "speed_m_s", "contact_time_s", "toe_off_phase"]
    assert_allclose(c[numbers], median.candidates[numbers])
    assert (c["steady"] == median.candidates["steady"]).all()
    with pytest.raises(ValueError, match="stride_choice"):
        analyse_strides(m, stride_choice="first")
