"""Step 3: offsets, heading, range of motion."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from biomotion import DataError, Motion, VARIABLES
from biomotion.steps._cleaning import (
    ROM_LIMITS, align_heading, check_range_of_motion, correct_offsets, estimate_heading,
    find_standing_period, rom_table,
)
from _cohorts import running_trial

IX = {v: i for i, v in enumerate(VARIABLES)}
PLANTED = {"RightUpperLeg.z": 4.5, "LeftFoot.x": -3.25, "T8.y": 2.0, "Pelvis.z": -7.0}


def test_planted_offsets_recovered_from_standing_period():
    m, _ = running_trial(standing_s=1.0, offsets=PLANTED)
    before = m.values.copy()
    corrected, offsets = correct_offsets(m)
    assert offsets.name.startswith("standing 0.000-")
    for name, deg in PLANTED.items():
        assert offsets[name] == pytest.approx(deg, abs=1e-6)
    others = offsets.drop(list(PLANTED))
    assert_allclose(others.to_numpy(), 0, atol=1e-6)
    clean, _ = running_trial(standing_s=1.0)
    assert_allclose(corrected.values, clean.values, atol=1e-6)
    assert_allclose(m.values, before, rtol=0, atol=0)


def test_offsets_from_static_reference():
    m, _ = running_trial(offsets=PLANTED)
    static = Motion(np.tile(np.array([PLANTED.get(v, 0.0) for v in VARIABLES]), (60, 1)), 0.01,
                    source="static.bvh")
    _, offsets = correct_offsets(m, reference=static)
    assert offsets["LeftFoot.x"] == pytest.approx(-3.25, abs=1e-9)
    assert "static.bvh" in offsets.name


def test_no_standing_period_leaves_motion_unchanged():
    m, _ = running_trial()
    assert find_standing_period(m) is None
    out, offsets = correct_offsets(m)
    assert out is m
    assert offsets.name == "none" and (offsets == 0).all()


def test_standing_period_too_short_is_not_used():
    m, _ = running_trial(standing_s=0.55)  # 0.55 s minus the 0.2 s trim < 0.5 s
    assert find_standing_period(m) is None


def test_bad_standing_s():
    m, _ = running_trial()
    with pytest.raises(DataError, match="standing_s"):
        correct_offsets(m, standing_s=100.0)


@pytest.mark.parametrize("heading", [30.0, -75.0, 160.0])
def test_planted_heading_recovered_overground(heading):
    m, _ = running_trial(heading_deg=heading)
    aligned, found = align_heading(m)
    # the 2 cm lateral sway over a non-whole number of strides biases the
    # least-squares travel direction by ~1e-3 deg
    assert found == pytest.approx(heading, abs=0.01)
    ref, _ = running_trial()
    # root travel and pelvis orientation back to the unrotated trial
    assert_allclose(aligned.values[:, :3], ref.values[:, :3], atol=5e-3)
    assert_allclose(aligned.values[:, 3:6], ref.values[:, 3:6], atol=0.01)
    assert_allclose(aligned.values[:, 6:], ref.values[:, 6:], atol=1e-9)  # joints are relative


def test_heading_from_pelvis_yaw_on_treadmill():
    m, _ = running_trial(treadmill=True, heading_deg=12.0)
    heading, how = estimate_heading(m)
    assert how == "pelvis yaw"
    # the synthetic pelvis yaw is 5 cos(phase): its mean over whole strides is ~0
    assert heading == pytest.approx(12.0, abs=0.5)


def test_rom_table_is_complete_and_mirrored():
    t = rom_table()
    assert set(t["variable"]) == set(ROM_LIMITS)
    assert ROM_LIMITS["RightLowerLeg.z"] == (-150.0, 15.0)  # AAOS knee 0-135, 15 deg margin
    lo, hi = ROM_LIMITS["RightUpperLeg.x"]
    assert ROM_LIMITS["LeftUpperLeg.x"] == (-hi, -lo)
    assert not any(v.startswith("Pelvis") for v in ROM_LIMITS)


def test_clean_trial_has_no_violation():
    m, _ = running_trial()
    assert check_range_of_motion(m.values, m.observed).empty


def test_planted_glitch_is_reported_with_joint_frame_value():
    m, _ = running_trial()
    values = m.values.copy()
    values[123, IX["RightLowerLeg.z"]] = 40.0  # knee hyperextended by 40 deg: a sensor glitch
    before = values.copy()
    v = check_range_of_motion(values, m.observed, times=m.times)
    assert len(v) == 1
    row = v.iloc[0]
    assert (row.variable, row.joint, row.frame) == ("RightLowerLeg.z", "right knee", 123)
    assert row.value == 40.0 and row.high == 15.0
    assert row.time_s == pytest.approx(1.23)
    assert_allclose(values, before, rtol=0, atol=0)  # never clipped


def test_unobserved_and_custom_limits():
    values = np.zeros((5, len(VARIABLES)))
    values[2, IX["RightFoot.z"]] = -80
    observed = np.ones(len(VARIABLES), bool)
    observed[IX["RightFoot.z"]] = False
    assert check_range_of_motion(values, observed).empty
    v = check_range_of_motion(values, limits={"RightFoot.z": (-90, 0)})
    assert v.empty
    nan = values.copy()
    nan[1, IX["RightFoot.z"]] = np.nan
    assert check_range_of_motion(nan).frame.tolist() == [1, 2]  # NaN is out of range too


def test_rom_bad_shape():
    with pytest.raises(ValueError, match="expected"):
        check_range_of_motion(np.zeros((4, 10)))
