"""read_mot: real Hamner & Delp (2013) trials and synthetic bad input."""

import re

import numpy as np
import pytest
from numpy.testing import assert_allclose

import biomotion as bm
from biomotion.io._opensim import _split_lumbar

V = bm.VARIABLES

HEADER = "trial\nnRows={n}\nnColumns={c}\n{extra}endheader\n"


def write_mot(path, columns, rows, extra="", n_rows=None, legs=True):
    """A small .mot; with ``legs``, the leg coordinates read_mot requires are added (as 0)."""
    if legs and columns and columns[0] == "time":
        extra_legs = [c for c in bm.LEG_COORDINATES if c not in columns]
        columns = list(columns) + extra_legs
        rows = [list(r) + [0.0] * len(extra_legs) for r in rows]
    lines = [HEADER.format(n=len(rows) if n_rows is None else n_rows, c=len(columns), extra=extra)]
    lines.append("\t".join(columns) + "\n")
    lines += ["\t".join(str(v) for v in row) + "\n" for row in rows]
    path.write_text("".join(lines))
    return path


def small_rows(n=5, dt=0.01):
    # time, pelvis_tilt, hip_flexion_r, hip_adduction_l, knee_angle_r, pelvis_ty, lumbar_extension
    return [[i * dt, -10.0, 30.0 + i, 4.0, -40.0 - i, 1.0, 8.0] for i in range(n)]


COLS = ["time", "pelvis_tilt", "hip_flexion_r", "hip_adduction_l", "knee_angle_r", "pelvis_ty",
        "lumbar_extension"]


def col(motion, name):
    return motion.values[:, V.index(name)]


# ---------------------------------------------------------------- synthetic, good


def test_mapping_signs_and_mask(tmp_path):
    m = bm.read_mot(write_mot(tmp_path / "a.mot", COLS, small_rows()))
    assert m.values.shape == (5, 72)
    assert_allclose(m.frame_time, 0.01, rtol=1e-12)
    assert_allclose(col(m, "Pelvis.z"), -10.0)
    assert_allclose(col(m, "RightUpperLeg.z"), 30.0 + np.arange(5))
    # left frontal angle: OpenSim's mirrored axis -> canonical sign flip
    assert_allclose(col(m, "LeftUpperLeg.x"), -4.0)
    assert_allclose(col(m, "RightLowerLeg.z"), -40.0 - np.arange(5))
    assert_allclose(col(m, "Pelvis.ty"), 1.0)
    # lumbar extension about Z only: an equal quarter on each spine level
    for seg in ("L5", "L3", "T12", "T8"):
        assert_allclose(col(m, f"{seg}.z"), 2.0, atol=1e-9)
        assert_allclose(col(m, f"{seg}.x"), 0.0, atol=1e-9)
    assert m.observed[V.index("RightUpperLeg.z")]
    assert not m.observed[V.index("Head.z")]
    assert not m.observed[V.index("RightUpperArm.z")]  # column absent
    assert_allclose(col(m, "Head.z"), 0.0)


def test_in_degrees_no_converts_angles_not_translations(tmp_path):
    rows = [[i * 0.01, np.radians(-10.0), 0.5, 0.1, -0.7, 1.0, 0.0] for i in range(4)]
    m = bm.read_mot(write_mot(tmp_path / "r.mot", COLS, rows, extra="inDegrees=no\n"))
    assert_allclose(col(m, "Pelvis.z"), -10.0, rtol=1e-12)
    assert_allclose(col(m, "RightUpperLeg.z"), np.degrees(0.5), rtol=1e-12)
    assert_allclose(col(m, "Pelvis.ty"), 1.0)


def test_locked_coordinate_is_not_observed(tmp_path):
    cols = ["time", "knee_angle_r", "mtp_angle_r", "subtalar_angle_r"]
    rows = [[i * 0.01, -20.0 - i, 0.0, 0.0] for i in range(4)]
    m = bm.read_mot(write_mot(tmp_path / "l.mot", cols, rows))
    assert m.observed[V.index("RightLowerLeg.z")]
    assert not m.observed[V.index("RightToe.z")]
    assert not m.observed[V.index("RightFoot.x")]


def test_subtalar_projection_signs(tmp_path):
    cols = ["time", "subtalar_angle_r", "subtalar_angle_l"]
    rows = [[i * 0.01, 10.0, 10.0] for i in range(3)]
    m = bm.read_mot(write_mot(tmp_path / "s.mot", cols, rows))
    ux, uy, uz = bm.SUBTALAR_AXIS
    assert_allclose(col(m, "RightFoot.x"), 10 * ux)
    assert_allclose(col(m, "RightFoot.y"), 10 * uy)
    assert_allclose(col(m, "LeftFoot.x"), -10 * ux)
    assert_allclose(col(m, "LeftFoot.z"), 10 * uz)


def test_lumbar_split_composes_exactly(rng):
    angles = rng.uniform(-30, 30, size=(20, 3))
    part = _split_lumbar(angles, 4)
    whole = bm.rotation_matrices(angles)
    q = bm.rotation_matrices(part)
    assert_allclose(q @ q @ q @ q, whole, atol=1e-10)


def test_raw_table_is_the_file_as_written(tmp_path):
    table = bm.read_mot_table(write_mot(tmp_path / "a.mot", COLS, small_rows(), legs=False))
    assert list(table.columns) == COLS
    assert_allclose(table.to_numpy(), np.array(small_rows()))
    with pytest.raises(bm.DataError, match="file not found"):
        bm.read_mot_table(tmp_path / "nope.mot")


def test_input_file_unchanged(tmp_path):
    p = write_mot(tmp_path / "a.mot", COLS, small_rows())
    before = p.read_bytes()
    bm.read_mot(p)
    assert p.read_bytes() == before


# ---------------------------------------------------------------- synthetic, bad


def test_missing_file(tmp_path):
    with pytest.raises(bm.DataError, match="file not found"):
        bm.read_mot(tmp_path / "nope.mot")


def test_no_endheader(tmp_path):
    p = tmp_path / "h.mot"
    p.write_text("trial\nnRows=2\ntime\tknee_angle_r\n0\t1\n0.01\t2\n")
    with pytest.raises(bm.DataError, match="no 'endheader' line"):
        bm.read_mot(p)


def test_first_label_not_time(tmp_path):
    p = write_mot(tmp_path / "t.mot", ["frame", "knee_angle_r"], [[0, 1], [1, 2]])
    with pytest.raises(bm.DataError, match=r"line 5: first column label is 'frame'"):
        bm.read_mot(p)


def test_non_numeric_cell_names_line_and_column(tmp_path):
    rows = small_rows()
    rows[2][4] = "abc"
    p = write_mot(tmp_path / "n.mot", COLS, rows)
    # header 4 lines + labels on line 5: data row index 2 is on line 8
    with pytest.raises(bm.DataError, match=r"line 8: non-numeric value 'abc' in column 'knee_angle_r'"):
        bm.read_mot(p)


def test_nan_cell(tmp_path):
    rows = small_rows()
    rows[1][2] = "nan"
    p = write_mot(tmp_path / "nan.mot", COLS, rows)
    with pytest.raises(bm.DataError, match=r"line 7: non-finite value 'nan' in column 'hip_flexion_r'"):
        bm.read_mot(p)


def test_wrong_value_count(tmp_path):
    rows = small_rows()
    rows[3] = rows[3][:-2]
    p = write_mot(tmp_path / "w.mot", COLS, rows, legs=False)
    with pytest.raises(bm.DataError, match=r"line 9: 5 values; expected 7"):
        bm.read_mot(p)


def test_truncated_against_nrows(tmp_path):
    p = write_mot(tmp_path / "tr.mot", COLS, small_rows(), n_rows=50)
    with pytest.raises(bm.DataError, match="5 data rows but the header says nRows=50"):
        bm.read_mot(p)


def test_too_few_frames(tmp_path):
    p = write_mot(tmp_path / "one.mot", COLS, small_rows(1))
    with pytest.raises(bm.DataError, match="1 data row"):
        bm.read_mot(p)


def test_irregular_sampling(tmp_path):
    rows = small_rows(6)
    for r in rows[4:]:
        r[0] += 0.003  # one step of 0.013 s against a median of 0.01 s
    p = write_mot(tmp_path / "irr.mot", COLS, rows)
    with pytest.raises(bm.DataError, match=r"line 10: time step 0\.013 s .* more than 1%"):
        bm.read_mot(p)


def test_unknown_columns(tmp_path):
    p = write_mot(tmp_path / "u.mot", ["time", "foo", "bar"], [[0, 1, 2], [0.01, 1, 2]], legs=False)
    with pytest.raises(bm.DataError, match="known OpenSim coordinate"):
        bm.read_mot(p)


def test_bad_in_degrees(tmp_path):
    p = write_mot(tmp_path / "d.mot", COLS, small_rows(), extra="inDegrees=maybe\n")
    with pytest.raises(bm.DataError, match=re.escape("inDegrees='maybe'")):
        bm.read_mot(p)


# ---------------------------------------------------------------- real data


@pytest.mark.shared
def test_all_hamner_trials(hamner_dir):
    files = sorted((hamner_dir / "ik").glob("*.mot"))
    assert len(files) == 32
    for f in files:
        m = bm.read_mot(f)
        subject = f.name[:9]
        expected_fps = 120.0 if subject in ("subject02", "subject17") else 100.0
        assert_allclose(m.fps, expected_fps, rtol=1e-3, err_msg=f.name)
        assert 3.5 <= m.n_frames * m.frame_time <= 6.5, f.name
        knee = col(m, "RightLowerLeg.z")
        hip = col(m, "RightUpperLeg.z")
        # knee flexion is negative in the canonical frame; swing peak 75-150 deg
        assert 75 <= -knee.min() <= 150, (f.name, knee.min())
        assert knee.max() < 5, f.name
        assert hip.max() > 20, f.name
        # upper arm swings about a hanging mean (not flipped to 180)
        assert abs(col(m, "RightUpperArm.z").mean()) < 45, f.name
        # mirrored frontal convention: both hips adducted on average -> opposite canonical signs
        # (arms abducted: right .x < 0, left .x > 0)
        assert col(m, "RightUpperArm.x").mean() < 0 < col(m, "LeftUpperArm.x").mean(), f.name
        # treadmill: root forward travel stays within 0.3 m
        assert np.ptp(col(m, "Pelvis.tx")) < 0.3, f.name
        assert 0.8 < col(m, "Pelvis.ty").mean() < 1.2, f.name
        assert not m.observed[V.index("Head.z")] and m.observed[V.index("T8.z")]
        # subtalar and mtp are locked (all 0) in these files
        assert not m.observed[V.index("RightToe.z")]


def test_height_places_the_hip_centre_at_its_rest_height(tmp_path):
    """With a height the root is the hip-centre midpoint, turned with the pelvis, minus its rest height."""
    p = write_mot(tmp_path / "a.mot", COLS, small_rows())
    m = bm.read_mot(p, height_m=1.8, ground="model")
    rest = bm.Skeleton.from_height(1.8).offsets[0, 1]
    # pelvis_tilt -10 deg about Z turns the offset (-0.0707, -0.0661) m (generic 1.80 m model)
    a = np.radians(-10.0)
    dx = np.cos(a) * -0.0707 - np.sin(a) * -0.0661
    dy = np.sin(a) * -0.0707 + np.cos(a) * -0.0661
    assert_allclose(col(m, "Pelvis.ty"), 1.0 + dy - rest, atol=1e-12)
    assert_allclose(col(m, "Pelvis.tx"), dx, atol=1e-12)
    assert m.skeleton is not None and m.skeleton.height == pytest.approx(1.8)
    # scaled with the body: half the height, half the offset
    small = bm.read_mot(p, height_m=0.9, ground="model")
    assert_allclose(col(small, "Pelvis.tx"), dx / 2, atol=1e-12)
    assert bm.read_mot(p).skeleton is None
    with pytest.raises(ValueError, match="ground"):
        bm.read_mot(p, height_m=1.8, ground="floor")
    assert_allclose(col(m, "RightUpperLeg.z"), col(bm.read_mot(p), "RightUpperLeg.z"))


def test_arms_are_retargeted_onto_the_canonical_shoulders(tmp_path):
    """Hamner's arm coordinates get the fitted adduction/rotation offsets (mirrored)."""
    import json

    from biomotion.datasets._calibration import DEFAULT_CALIBRATION
    from biomotion.io._opensim import ARM_RETARGET_DEG

    card = json.loads((DEFAULT_CALIBRATION.parent / "arms.json").read_text())
    for key, value in ARM_RETARGET_DEG.items():
        assert value == pytest.approx(card["offsets_deg"][key], abs=0.05)
    assert card["rms_distance_H"]["after"] < 0.25 * card["rms_distance_H"]["before"]
    path = tmp_path / "arm.mot"
    legs = [f"{c}_{s}" for s in "rl" for c in ("hip_flexion", "knee_angle", "ankle_angle")]
    header = "\t".join(["time", *legs, "arm_add_r", "arm_rot_l", "arm_flex_r"])
    rows = "".join(f"{t:.2f}\t" + "\t".join(["10"] * 6) + f"\t5\t3\t{20 + k}\n"
                   for k, t in enumerate((0.0, 0.01)))
    path.write_text("Coordinates\nversion=1\nnRows=2\nnColumns=10\ninDegrees=yes\n"
                    f"endheader\n{header}\n{rows}")
    m = bm.read_mot(path)
    col = bm.VARIABLES.index
    assert_allclose(m.values[:, col("RightUpperArm.x")], 5 + ARM_RETARGET_DEG["adduction"])
    assert_allclose(m.values[:, col("LeftUpperArm.y")],
                    -(3 + ARM_RETARGET_DEG["internal_rotation"]))
    assert_allclose(m.values[:, col("RightUpperArm.z")], [20, 21])
    # a coordinate that is not in the file gets no offset
    assert_allclose(m.values[:, col("LeftUpperArm.x")], 0.0)
