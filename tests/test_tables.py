"""read_angle_table / StrideSet: BMC-RIC tables and the generic layout."""

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

import biomotion as bm

V = bm.VARIABLES
RIGHT_LEG = [f"{s}.{a}" for s in ("RightUpperLeg", "RightLowerLeg", "RightFoot") for a in "zxy"]


def bmc_table(path, n_strides=2, rows=101, z=-20.0, x=0.0, y=0.0):
    cols = {"Time": np.arange(rows) * 100.0 / (rows - 1)}
    for k in range(1, n_strides + 1):
        for joint in ("Hip", "Knee", "Ankle"):
            cols[f"{joint}_Z_{k}"] = np.full(rows, z)
            cols[f"{joint}_X_{k}"] = np.full(rows, x)
            cols[f"{joint}_Y_{k}"] = np.full(rows, y)
    pd.DataFrame(cols).to_csv(path, sep="\t", index=False)
    return path


def col(strides, name):
    return strides.values[:, :, V.index(name)]


# ------------------------------------------------------------- conventions


def test_single_axis_angles_negate():
    # RIC frames: x anterior, y up, z right; R = (Rz Rx Ry)^T, so a lone angle flips sign
    for axis in range(3):
        ang = np.zeros(3)
        ang[axis] = 25.0
        out = bm.bmc_ric_to_canonical(np.array([ang[0]]), np.array([ang[1]]), np.array([ang[2]]))
        assert_allclose(out[0], -ang, atol=1e-9)


def test_conversion_is_the_inverse_rotation(rng):
    zxy = rng.uniform(-40, 40, size=(30, 3))
    out = bm.bmc_ric_to_canonical(zxy[:, 0], zxy[:, 1], zxy[:, 2])
    assert_allclose(bm.rotation_matrices(out), np.swapaxes(bm.rotation_matrices(zxy), 1, 2),
                    atol=1e-10)


def test_bmc_layout_maps_right_leg(tmp_path):
    s = bm.read_angle_table(bmc_table(tmp_path / "X01angs.txt", n_strides=3, z=-30.0))
    assert s.values.shape == (3, 100, 72)
    assert_allclose(s.phases[:2], [0.0, 0.01])
    assert sorted(np.array(V)[s.observed]) == sorted(RIGHT_LEG)
    assert_allclose(col(s, "RightUpperLeg.z"), 30.0, atol=1e-9)  # file Hip_Z -30 = flexion 30
    assert_allclose(col(s, "LeftUpperLeg.z"), 0.0)
    assert np.isnan(s.durations).all()


def test_unwrap_keeps_curves_continuous():
    z = np.linspace(170, 190, 21)
    z = (z + 180) % 360 - 180  # wraps from +179 to -179
    out = bm.bmc_ric_to_canonical(z, np.zeros(21), np.zeros(21))
    assert np.abs(np.diff(out[:, 0])).max() < 2


def test_generic_layout_round_trip(tmp_path):
    rows = []
    for k in range(2):
        for s in range(4):
            rows.append({"stride": k, "sample": s, "duration_s": 0.7 + k / 10,
                         "RightLowerLeg.z": -10.0 * s, "Pelvis.ty": 0.9})
    p = tmp_path / "g.csv"
    pd.DataFrame(rows).to_csv(p, index=False)
    s = bm.read_angle_table(p)
    assert s.values.shape == (2, 4, 72)
    assert_allclose(col(s, "RightLowerLeg.z")[1], [0, -10, -20, -30])
    assert_allclose(s.durations, [0.7, 0.8])
    assert s.observed.sum() == 2


def test_stride_set_is_read_only(tmp_path):
    s = bm.read_angle_table(bmc_table(tmp_path / "a.txt"))
    with pytest.raises(ValueError):
        s.values[0, 0, 0] = 1.0


# ------------------------------------------------------------- bad input


def test_missing_file(tmp_path):
    with pytest.raises(bm.DataError, match="file not found"):
        bm.read_angle_table(tmp_path / "none.txt")


def _set_cell(path, line_index: int, column: int, value: str):
    """Replace one tab-separated cell of a table file (0-based line and column)."""
    lines = path.read_text().splitlines()
    cells = lines[line_index].split("\t")
    cells[column] = value
    lines[line_index] = "\t".join(cells)
    path.write_text("\n".join(lines) + "\n")
    return path


def test_non_numeric_cell(tmp_path):
    p = _set_cell(bmc_table(tmp_path / "a.txt"), 5, 4, "oops")
    with pytest.raises(bm.DataError, match=r"line 6: non-numeric value 'oops' in column 'Knee_Z_1'"):
        bm.read_angle_table(p)


def test_empty_cell(tmp_path):
    p = _set_cell(bmc_table(tmp_path / "a.txt"), 3, 2, "")
    with pytest.raises(bm.DataError, match=r"line 4: missing or non-finite value in column 'Hip_X_1'"):
        bm.read_angle_table(p)


def test_incomplete_stride_columns(tmp_path):
    p = bmc_table(tmp_path / "a.txt", n_strides=2)
    df = pd.read_csv(p, sep="\t").drop(columns=["Ankle_Y_2"])
    df.to_csv(p, sep="\t", index=False)
    with pytest.raises(bm.DataError, match=r"missing columns \['Ankle_Y_2'\]"):
        bm.read_angle_table(p)


def test_bad_time_column(tmp_path):
    p = bmc_table(tmp_path / "a.txt", rows=51)
    df = pd.read_csv(p, sep="\t")
    df["Time"] = np.arange(51)
    df.to_csv(p, sep="\t", index=False)
    with pytest.raises(bm.DataError, match=r"'Time' runs 0\.\.50"):
        bm.read_angle_table(p)


def test_unknown_layout(tmp_path):
    p = tmp_path / "u.csv"
    p.write_text("a,b\n1,2\n")
    with pytest.raises(bm.DataError, match="unknown table layout"):
        bm.read_angle_table(p)


def test_generic_unequal_strides(tmp_path):
    p = tmp_path / "g.csv"
    p.write_text("stride,sample,RightLowerLeg.z\n0,0,1\n0,1,2\n0,2,3\n1,0,1\n1,1,2\n")
    with pytest.raises(bm.DataError, match="stride 1 has 2 samples; expected 3"):
        bm.read_angle_table(p)


def test_generic_unknown_variable(tmp_path):
    p = tmp_path / "g.csv"
    p.write_text("stride,sample,Knee\n0,0,1\n0,1,2\n")
    with pytest.raises(bm.DataError, match=r"unknown columns \['Knee'\]"):
        bm.read_angle_table(p)


# ------------------------------------------------------------- real data


@pytest.mark.slow
@pytest.mark.shared
def test_bmc_ric_tables(bmc_ric_dir):
    files = sorted((bmc_ric_dir / "angles").glob("*angs.txt"))
    assert len(files) == 46
    stance_adduction = 0
    for f in files:
        s = bm.read_angle_table(f)
        assert s.values.shape[1:] == (100, 72) and 13 <= s.n_strides <= 81, f.name
        assert s.observed.sum() == 9
        mean = s.mean_stride()
        knee = mean[:, V.index("RightLowerLeg.z")]
        # knee flexion negative, swing peak 60-130 deg, small flexion at foot strike
        assert 60 < -knee.min() < 130 and -35 < knee[0] < 5, f.name
        hip_x = mean[:, V.index("RightUpperLeg.x")]
        # read as the right limb, the hip adducts (+x) in stance (first ~35 % of the cycle)
        stance_adduction += int(np.argmax(hip_x) < 35)
    assert stance_adduction >= 42  # measured: 44 of 46
