"""Plausibility checks on input: angle and time units, frame time, leg coordinates.

Each check raises a DataError naming the file; in a cohort the trial is
reported as failed and the others are kept.
"""

import re

import numpy as np
import pytest

import biomotion as bm
from biomotion.io._plausibility import check_angle_units, check_frame_time
from _cohorts import running_trial

HEADER = "subject,trial,file,sex,age,height_m,weight_kg,speed_m_s\n"
COLS = ["time", "pelvis_tilt", "pelvis_ty", *bm.LEG_COORDINATES]


def write_mot(path, time, angles_deg, extra="", columns=COLS):
    """A .mot whose angle columns follow a running-like pattern in the given unit."""
    rows = [[t, a[0], 1.0, *a[1:]] for t, a in zip(time, angles_deg)]
    lines = [f"trial\n{extra}endheader\n", "\t".join(columns) + "\n"]
    lines += ["\t".join(f"{v:.8g}" for v in r[:len(columns)]) + "\n" for r in rows]
    path.write_text("".join(lines))
    return path


def running_angles(n=200, dt=0.01):
    """pelvis_tilt, then hip/knee/ankle right and left (deg), shape (n, 7)."""
    phase = 2 * np.pi * np.arange(n) * dt / 0.72
    right = np.column_stack([20 + 25 * np.sin(phase), -60 + 55 * np.cos(phase),
                             5 + 15 * np.sin(phase)])
    left = np.column_stack([20 + 25 * np.sin(phase + np.pi), -60 + 55 * np.cos(phase + np.pi),
                            5 + 15 * np.sin(phase + np.pi)])
    return np.column_stack([np.full(n, 8.0), right, left])


def test_good_mot_passes(tmp_path):
    t = np.arange(200) * 0.01
    m = bm.read_mot(write_mot(tmp_path / "ok.mot", t, running_angles()))
    assert m.fps == pytest.approx(100)
    rad = bm.read_mot(write_mot(tmp_path / "rad.mot", t, np.radians(running_angles()),
                                extra="inDegrees=no\n"))
    np.testing.assert_allclose(rad.values, m.values, atol=1e-6)


def test_radians_labelled_as_degrees(tmp_path):
    t = np.arange(200) * 0.01
    p = write_mot(tmp_path / "rad.mot", t, np.radians(running_angles()))
    with pytest.raises(bm.DataError, match=r"rad\.mot: the angles look like radians labelled as "
                       r"degrees: .*'knee_angle_r' moves by 1\.9.*inDegrees=no"):
        bm.read_mot(p)


def test_degrees_labelled_as_radians(tmp_path):
    t = np.arange(200) * 0.01
    p = write_mot(tmp_path / "deg.mot", t, running_angles(), extra="inDegrees=no\n")
    with pytest.raises(bm.DataError, match=r"deg\.mot: the angles look like degrees labelled as "
                       r"radians: .*'knee_angle_r' sweeps \d+ deg, more than a full turn"):
        bm.read_mot(p)


@pytest.mark.parametrize("dt, match", [
    (10.0, r"ms\.mot: line 5: time step 10 s .*looks like milliseconds \(10 ms = 0\.01 s"),
    (2.0, r"ms\.mot: line 5: time step 2 s \(0\.5 Hz\); expected 0\.001-1 s per frame"),
    (0.0002, r"ms\.mot: line 5: time step 0\.0002 s \(5000 Hz\); expected 0\.001-1 s"),
])
def test_mot_time_step_outside_range(tmp_path, dt, match):
    p = write_mot(tmp_path / "ms.mot", np.arange(200) * dt, running_angles())
    with pytest.raises(bm.DataError, match=match):
        bm.read_mot(p)


def test_mot_without_leg_coordinates(tmp_path):
    cols = ["time", "pelvis_tilt", "pelvis_ty", "hip_flexion_r", "knee_angle_r"]
    p = write_mot(tmp_path / "arms.mot", np.arange(200) * 0.01, running_angles(), columns=cols)
    with pytest.raises(bm.DataError, match=re.escape(
            "arms.mot: no leg coordinate(s) ['ankle_angle_r', 'hip_flexion_l', 'knee_angle_l', "
            "'ankle_angle_l']")):
        bm.read_mot(p)


def _bvh(tmp_path, name="run.bvh", **kw):
    motion, _ = running_trial(n_strides=3, **kw)
    return bm.write_bvh(motion, tmp_path / name) or tmp_path / name, motion


@pytest.mark.parametrize("frame_time, match", [
    ("8.33333", r"line \d+: Frame Time: 8\.33333 s .*looks like milliseconds"),
    ("0.0005", r"line \d+: Frame Time: 0\.0005 s \(2000 Hz\); expected 0\.001-1 s"),
    ("1.5", r"line \d+: Frame Time: 1\.5 s"),
])
def test_bvh_frame_time_outside_range(tmp_path, frame_time, match):
    path, _ = _bvh(tmp_path)
    text = re.sub(r"Frame Time: .*", f"Frame Time: {frame_time}", path.read_text())
    path.write_text(text)
    with pytest.raises(bm.DataError, match=r"run\.bvh: " + match):
        bm.read_bvh(path)


def test_bvh_in_radians(tmp_path):
    path, motion = _bvh(tmp_path)
    rad = motion.values.copy()
    rad[:, 3:] = np.radians(rad[:, 3:])
    bm.write_bvh(motion.with_values(rad), tmp_path / "rad.bvh")
    with pytest.raises(bm.DataError, match=r"rad\.bvh: the angles look like radians labelled as "
                       r"degrees.*convert the file"):
        bm.read_bvh(tmp_path / "rad.bvh")
    assert bm.read_bvh(path).n_frames == motion.n_frames  # the degrees original passes


def test_checks_on_plain_arrays():
    check_frame_time(0.001, "f")  # 1000 Hz: the bound itself passes
    check_frame_time(1.0, "f")
    with pytest.raises(bm.DataError, match="expected 0.001-1 s"):
        check_frame_time(1.01, "f")
    still = np.zeros((50, 3))  # a motionless body, all angles 0: nothing to judge
    check_angle_units(still, ["a", "b", "c"], "f")
    small = np.column_stack([np.linspace(-3, 3, 50), np.full(50, 2.0)])  # deg, a slight sway
    with pytest.raises(bm.DataError, match="radians labelled as degrees"):
        check_angle_units(small, ["a", "b"], "f")
    check_angle_units(small * 0.1, ["a", "b"], "f")  # moves by < 0.8: passes
    turning = np.column_stack([np.linspace(0, 720, 50), np.full(50, 10.0)])
    check_angle_units(turning, ["pelvis_rotation", "knee"], "f", declared="radians",
                      world=("pelvis_rotation",))  # a runner turning round twice
    with pytest.raises(bm.DataError, match="'pelvis_rotation' sweeps 720 deg"):
        check_angle_units(turning, ["pelvis_rotation", "knee"], "f", declared="radians")
    with pytest.raises(ValueError, match="declared"):
        check_angle_units(small, ["a", "b"], "f", declared="grads")


def test_one_implausible_trial_does_not_sink_a_cohort(tmp_path):
    good, _ = running_trial(speeds=3.0)
    bm.write_bvh(good, tmp_path / "good.bvh")
    second, _ = running_trial(speeds=3.2, stride_s=0.7)
    bm.write_bvh(second, tmp_path / "second.bvh")
    rad = good.values.copy()
    rad[:, 3:] = np.radians(rad[:, 3:])
    bm.write_bvh(good.with_values(rad), tmp_path / "radians.bvh")
    ms = (tmp_path / "good.bvh").read_text().replace("Frame Time: 0.01", "Frame Time: 10")
    (tmp_path / "ms.bvh").write_text(ms)
    write_mot(tmp_path / "legless.mot", np.arange(200) * 0.01, running_angles(),
              columns=COLS[:5])
    rows = [("s1", "good.bvh"), ("s2", "second.bvh"), ("s3", "radians.bvh"), ("s4", "ms.bvh"),
            ("s5", "legless.mot")]
    (tmp_path / "cohort.csv").write_text(HEADER + "".join(
        f"{s},t1,{f},M,30,1.75,70,\n" for s, f in rows))
    obs, report = bm.extract_observations(bm.read_cohort(tmp_path / "cohort.csv"))
    t = report.table.set_index("subject")
    assert t["status"].to_dict() == {"s1": "kept", "s2": "kept", "s3": "failed", "s4": "failed",
                                     "s5": "failed"}
    assert "look like radians" in t.loc["s3", "reason"]
    assert "milliseconds" in t.loc["s4", "reason"]
    assert "no leg coordinate" in t.loc["s5", "reason"]
    assert len(obs) == 2
