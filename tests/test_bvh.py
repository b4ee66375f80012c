"""BVH reading and writing: round trips, mixed channel orders, an independent
parser (pybvh), other hierarchies (CMU, Mixamo) and every bad-input case."""

from pathlib import Path

import numpy as np
import pybvh
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

import biomotion as bm
from biomotion import SEGMENTS, DataError, Motion, Skeleton

DATA = Path(__file__).parent / "data"
CMU = DATA / "cmu_tiny.bvh"
MIXAMO = DATA / "mixamo_tiny.bvh"
MIXED = DATA / "mixed_orders.bvh"


def _random_motion(rng, n=30, frame_time=1 / 120, skeleton=None) -> Motion:
    values = rng.normal(0.0, 20.0, size=(n, 72))
    values[:, 3:] = np.clip(values[:, 3:], -85.0, 85.0)
    values[:, :3] = rng.normal(0.0, 0.3, size=(n, 3))
    return Motion(values, frame_time, skeleton=skeleton, source="synthetic")


def _col(name):
    return bm.variable_index(name)


# ------------------------------------------------------------------ round trips

@pytest.mark.parametrize("unit", ["cm", "m", "mm", "in"])
def test_round_trip_values_frame_time_and_skeleton(tmp_path, rng, unit):
    skel = Skeleton.from_height(1.62)
    motion = _random_motion(rng, skeleton=skel)
    before = motion.values.copy()
    path = tmp_path / "trip.bvh"
    bm.write_bvh(motion, path, length_unit=unit)
    back = bm.read_bvh(path, length_unit=unit)
    assert_allclose(back.values, motion.values, rtol=0, atol=1e-6)
    assert abs(back.frame_time - motion.frame_time) < 1e-12
    assert back.observed.all()
    assert back.source == str(path)
    assert back.skeleton is not None
    assert_allclose(back.skeleton.offsets, skel.offsets, atol=1e-6)
    assert_allclose(back.skeleton.heel, skel.heel, atol=1e-6)
    for seg, site in skel.end_sites.items():
        assert_allclose(back.skeleton.end_sites[seg], site, atol=1e-6)
    assert np.array_equal(motion.values, before)
    assert list(tmp_path.iterdir()) == [path]  # the atomic write left no temporary file


def test_bvh_string_is_what_write_bvh_writes(tmp_path, rng):
    motion = _random_motion(rng, n=5)
    path = tmp_path / "a.bvh"
    bm.write_bvh(motion, path, precision=4)
    assert path.read_text(encoding="utf-8") == bm.bvh_string(motion, precision=4)


def test_written_layout_channels_end_sites_and_frame_time(rng):
    motion = _random_motion(rng, n=7, frame_time=1 / 60)
    lines = bm.bvh_string(motion).splitlines()
    channels = [ln.strip() for ln in lines if ln.strip().startswith("CHANNELS")]
    assert channels[0] == "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"
    assert set(channels[1:]) == {"CHANNELS 3 Zrotation Xrotation Yrotation"}
    assert len(channels) == 23
    assert sum(ln.strip() == "End Site" for ln in lines) == 5
    assert "Frames: 7" in lines
    assert float(lines[lines.index("Frames: 7") + 1].split(":")[1]) == pytest.approx(1 / 60, abs=1e-12)
    assert len(lines) == lines.index("Frames: 7") + 2 + 7


def test_default_skeleton_is_the_motions_own(rng):
    skel = Skeleton.from_height(1.5)
    motion = _random_motion(rng, n=2, skeleton=skel)
    assert bm.bvh_string(motion) == bm.bvh_string(motion.with_values(motion.values), skeleton=skel)
    assert bm.bvh_string(motion) != bm.bvh_string(motion, skeleton=Skeleton.from_height(1.75))


def test_write_rejects_bad_arguments(tmp_path, rng):
    motion = _random_motion(rng, n=2)
    with pytest.raises(ValueError, match="precision=0; expected a whole number of decimals"):
        bm.bvh_string(motion, precision=0)
    with pytest.raises(ValueError, match="length_unit='ft'; expected one of"):
        bm.bvh_string(motion, length_unit="ft")
    with pytest.raises(TypeError, match="expected a biomotion.Motion"):
        bm.bvh_string(motion.values)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        bm.write_bvh(motion, tmp_path / "missing" / "a.bvh")


# ------------------------------------------------------------------ mixed channel orders

def _file_rows(path):
    lines = Path(path).read_text().splitlines()
    start = lines.index("Frame Time: 0.01") + 1
    return np.array([[float(v) for v in ln.split()] for ln in lines[start:]])


def test_mixed_channel_orders_are_honoured():
    motion = bm.read_bvh(MIXED)
    rows = _file_rows(MIXED)
    assert motion.skeleton is not None  # canonical hierarchy and rest pose
    assert_allclose(motion.frame_time, 0.01)
    # Expected canonical angles from each joint's own order, by scipy.
    cols = {"Pelvis": (3, "YXZ"), "LeftUpperLeg": (3 + 3 * SEGMENTS.index("LeftUpperLeg"), "YXZ"),
            "RightLowerLeg": (3 + 3 * SEGMENTS.index("RightLowerLeg"), "XYZ"),
            "RightUpperArm": (3 + 3 * SEGMENTS.index("RightUpperArm"), "XZY")}
    for seg, (col, order) in cols.items():
        expected = Rotation.from_euler(order, rows[:, col:col + 3], degrees=True).as_euler(
            "ZXY", degrees=True)
        got = motion.values[:, [_col(f"{seg}.z"), _col(f"{seg}.x"), _col(f"{seg}.y")]]
        assert_allclose(got, expected, atol=1e-9, err_msg=seg)
    # Joints left in Z X Y are copied.
    assert_allclose(motion.values[0, [_col("T8.z"), _col("T8.x"), _col("T8.y")]], [1, 2, 3],
                    atol=1e-9)
    assert_allclose(motion.values[1, _col("RightLowerLeg.z")], -90.0, atol=1e-9)
    # Root: position channels are the world position in cm; 92.75 cm is the rest height.
    assert_allclose(motion.values[:, :3], [[0, 0, 0], [0.125, -0.0275, -0.015], [0.25, -0.0125, 0.005]],
                    atol=1e-9)


def test_mixed_orders_read_write_read(tmp_path):
    first = bm.read_bvh(MIXED)
    bm.write_bvh(first, tmp_path / "again.bvh")
    second = bm.read_bvh(tmp_path / "again.bvh")
    assert_allclose(second.values, first.values, atol=1e-6)
    assert second.frame_time == first.frame_time
    # Same poses: joint positions agree too.
    skel = Skeleton.from_height(1.75)
    assert_allclose(skel.forward_kinematics(second.values), skel.forward_kinematics(first.values),
                    atol=1e-6)


# ------------------------------------------------------------------ independent parser

def test_pybvh_reads_our_file_with_the_same_channels_and_joint_positions(tmp_path, rng):
    skel = Skeleton.from_height(1.8)
    motion = _random_motion(rng, n=25, frame_time=1 / 100, skeleton=skel)
    path = tmp_path / "ours.bvh"
    bm.write_bvh(motion, path)
    other = pybvh.read_bvh_file(path, world_up="+y")
    assert other.joint_names == list(SEGMENTS)
    assert other.euler_orders == ["ZXY"] * 23
    assert other.frame_count == motion.n_frames
    assert other.frame_time == pytest.approx(motion.frame_time, abs=1e-9)
    # Channel values: angles (pybvh holds radians) and the root's world position (cm).
    assert_allclose(np.degrees(other.joint_angles).reshape(25, -1), motion.values[:, 3:], atol=1e-6)
    assert_allclose(other.root_pos / 100, skel.offsets[0] + motion.values[:, :3], atol=1e-8)
    # Forward kinematics by pybvh's own code equals ours.
    names = other.node_index
    theirs = other.node_positions() / 100
    ours = skel.forward_kinematics(motion.values)
    for j, seg in enumerate(SEGMENTS):
        assert_allclose(theirs[:, names[seg]], ours[:, j], atol=1e-6, err_msg=seg)


def test_pybvh_writes_a_file_we_read_back(tmp_path, rng):
    """The other direction: a file written by pybvh reads as the same motion."""
    motion = _random_motion(rng, n=10)
    ours = tmp_path / "ours.bvh"
    bm.write_bvh(motion, ours)
    theirs = tmp_path / "theirs.bvh"
    pybvh.write_bvh_file(pybvh.read_bvh_file(ours, world_up="+y"), theirs)
    back = bm.read_bvh(theirs)
    assert_allclose(back.values, motion.values, atol=2e-6)
    assert back.frame_time == pytest.approx(motion.frame_time, abs=1e-9)


def test_frame_time_makes_it_play_at_the_right_speed(tmp_path, rng):
    # 3 s at 120 Hz must last 3 s in another reader.
    motion = _random_motion(rng, n=360, frame_time=1 / 120)
    path = tmp_path / "speed.bvh"
    bm.write_bvh(motion, path)
    other = pybvh.read_bvh_file(path, world_up="+y")
    assert other.frame_count * other.frame_time == pytest.approx(3.0, abs=1e-9)
    assert bm.read_bvh(path).times[-1] == pytest.approx(359 / 120, abs=1e-9)


# ------------------------------------------------------------------ other hierarchies

def _source_bone_directions(path, pairs, W):
    """Unit vectors between source joints by pybvh's FK, in canonical axes."""
    other = pybvh.read_bvh_file(path, world_up="+y")
    pos = other.node_positions()
    idx = other.node_index
    out = {}
    for key, (a, b) in pairs.items():
        d = pos[:, idx[b]] - pos[:, idx[a]]
        out[key] = (d / np.linalg.norm(d, axis=1, keepdims=True)) @ W.T
    return out


def _canonical_bone_directions(values, pairs):
    pos = Skeleton.from_height(1.75).forward_kinematics(values)
    out = {}
    for key, (a, b) in pairs.items():
        d = pos[:, SEGMENTS.index(b)] - pos[:, SEGMENTS.index(a)]
        out[key] = d / np.linalg.norm(d, axis=1, keepdims=True)
    return out


# Source facing +Z with its right towards -X: canonical X = source Z, canonical Z = -source X.
FACING_Z = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])


def test_cmu_style_file_maps_onto_the_canonical_segments():
    motion = bm.read_bvh(CMU)
    assert motion.skeleton is None and motion.source == str(CMU)
    assert motion.frame_time == pytest.approx(0.008333)
    v = motion.values
    # Frame 1: right knee flexed 90 deg about the lateral axis, hips 10 cm forward.
    assert_allclose(v[1, _col("RightLowerLeg.z")], -90.0, atol=1e-9)
    assert_allclose(v[1, :3], [0.10, 0.0, 0.0], atol=1e-9)
    # Frame 2: the body turned 90 deg to its left about the vertical.
    assert_allclose(v[2, _col("Pelvis.y")], 90.0, atol=1e-9)
    # T12 has no CMU joint: neutral and unobserved; everything else observed.
    unobserved = [n for n, o in zip(bm.VARIABLES, motion.observed) if not o]
    assert unobserved == ["T12.z", "T12.x", "T12.y"]
    assert_allclose(v[:, [_col("T12.z"), _col("T12.x"), _col("T12.y")]], 0.0)


CMU_BONES = {
    "RightUpperArm": (("RightArm", "RightForeArm"), ("RightUpperArm", "RightForeArm")),
    "LeftForeArm": (("LeftForeArm", "LeftHand"), ("LeftForeArm", "LeftHand")),
    "RightThigh": (("RightUpLeg", "RightLeg"), ("RightUpperLeg", "RightLowerLeg")),
    "RightShank": (("RightLeg", "RightFoot"), ("RightLowerLeg", "RightFoot")),
    "LeftFoot": (("LeftFoot", "LeftToeBase"), ("LeftFoot", "LeftToe")),
    "Trunk": (("Spine", "Neck"), ("L3", "Neck")),
    "Hips": (("LeftUpLeg", "RightUpLeg"), ("LeftUpperLeg", "RightUpperLeg")),
}


def test_cmu_global_bone_directions_are_preserved():
    """T-pose arms and the +Z facing are corrected: bones point where the source's point."""
    motion = bm.read_bvh(CMU)
    src = _source_bone_directions(CMU, {k: a for k, (a, _) in CMU_BONES.items()}, FACING_Z)
    can = _canonical_bone_directions(motion.values, {k: b for k, (_, b) in CMU_BONES.items()})
    for key in CMU_BONES:
        assert_allclose(can[key], src[key], atol=1e-9, err_msg=key)
    # Frame 1 has the arms hanging: in the canonical skeleton that is close to the rest pose.
    assert_allclose(can["RightUpperArm"][1], [0.0, -1.0, 0.0], atol=1e-9)


def test_mixamo_style_file_maps_onto_the_canonical_segments():
    motion = bm.read_bvh(MIXAMO)
    v = motion.values
    assert motion.skeleton is None
    assert_allclose(v[1, _col("LeftLowerLeg.z")], -90.0, atol=1e-9)
    # Hips 1 cm lower and 5 cm towards the character's right (+Z in our frame).
    assert_allclose(v[1, :3], [0.0, -0.01, 0.05], atol=1e-9)
    assert_allclose(v[0, :3], 0.0, atol=1e-9)  # rest height read from the hierarchy
    pairs = {"RightUpperArm": (("mixamorig:RightArm", "mixamorig:RightForeArm"),
                               ("RightUpperArm", "RightForeArm")),
             "LeftShank": (("mixamorig:LeftLeg", "mixamorig:LeftFoot"),
                           ("LeftLowerLeg", "LeftFoot")),
             "Chest": (("mixamorig:Spine2", "mixamorig:Neck"), ("T8", "Neck"))}
    src = _source_bone_directions(MIXAMO, {k: a for k, (a, _) in pairs.items()}, FACING_Z)
    can = _canonical_bone_directions(v, {k: b for k, (_, b) in pairs.items()})
    for key in pairs:
        assert_allclose(can[key], src[key], atol=1e-9, err_msg=key)
    assert [n for n, o in zip(bm.VARIABLES, motion.observed) if not o] == ["T12.z", "T12.x", "T12.y"]


def test_strict_tables_and_dict_mappings():
    assert_allclose(bm.read_bvh(CMU, mapping="cmu").values, bm.read_bvh(CMU).values)
    assert_allclose(bm.read_bvh(MIXAMO, mapping="mixamo").values, bm.read_bvh(MIXAMO).values)
    with pytest.raises(DataError, match=r"cmu_tiny.bvh: joint names \['Hips', 'LHipJoint'.*"
                                        r"are not 'mvn' names; expected names from \['Head', 'L3'"):
        bm.read_bvh(CMU, mapping="mvn")
    with pytest.raises(DataError, match=r"\['mixamorig:Spine2', 'mixamorig:HeadTop_End'.*"
                                        r"are not 'cmu' names"):
        bm.read_bvh(MIXAMO, mapping="cmu")
    # A dict maps the listed joints and composes the others into their children.
    only_legs = bm.read_bvh(CMU, mapping={"Hips": "Pelvis", "RightUpLeg": "RightUpperLeg",
                                          "RightLeg": "RightLowerLeg", "LeftUpLeg": "LeftUpperLeg"})
    assert only_legs.observed.sum() == 3 + 12
    assert_allclose(only_legs.values[1, _col("RightLowerLeg.z")], -90.0, atol=1e-9)
    with pytest.raises(DataError, match=r"mapping names joints \['RightKnee'\] that the file"):
        bm.read_bvh(CMU, mapping={"Hips": "Pelvis", "RightKnee": "RightLowerLeg"})
    with pytest.raises(DataError, match=r"mapping targets \{'Hips': 'Hip'\} are not canonical"):
        bm.read_bvh(CMU, mapping={"Hips": "Hip"})
    # Without a right-left pair the facing is unknown: +X forward is assumed, with a warning.
    with pytest.warns(UserWarning, match="cannot tell which way the file's skeleton faces"):
        bm.read_bvh(CMU, mapping={"Hips": "Pelvis", "RightUpLeg": "RightUpperLeg"})
    with pytest.raises(DataError, match="no joint maps to 'Pelvis'"):
        bm.read_bvh(CMU, mapping={"RightLeg": "RightLowerLeg"})
    with pytest.raises(DataError, match="'Spine' and 'Spine1' both map to 'T8'"):
        bm.read_bvh(CMU, mapping={"Hips": "Pelvis", "Spine": "T8", "Spine1": "T8"})
    with pytest.raises(ValueError, match="mapping='vicon'; expected 'auto', one of"):
        bm.read_bvh(CMU, mapping="vicon")


# ------------------------------------------------------------------ bad input

@pytest.fixture
def good_text(rng):
    return bm.bvh_string(_random_motion(rng, n=4), precision=3)


def _write(tmp_path, text, name="bad.bvh"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _line_of(text, prefix):
    return next(i for i, ln in enumerate(text.splitlines(), 1) if ln.strip().startswith(prefix))


def test_missing_hierarchy(tmp_path, good_text):
    path = _write(tmp_path, good_text.replace("HIERARCHY\n", "HIERARCY\n", 1))
    with pytest.raises(DataError, match=r"bad.bvh: line 1: found 'HIERARCY'; expected 'HIERARCHY'"):
        bm.read_bvh(path)
    with pytest.raises(DataError, match="empty file"):
        bm.read_bvh(_write(tmp_path, "\n\n"))


def test_missing_motion(tmp_path, good_text):
    path = _write(tmp_path, good_text[:good_text.index("MOTION")])
    with pytest.raises(DataError, match=r"bad.bvh: line \d+: no MOTION section after the hierarchy"):
        bm.read_bvh(path)


def test_truncated_hierarchy(tmp_path, good_text):
    cut = good_text[:good_text.index("JOINT RightUpperLeg")]
    with pytest.raises(DataError, match=r"file ends inside joint Pelvis \(opened at line 2\) before "
                                        r"'MOTION'.*truncated"):
        bm.read_bvh(_write(tmp_path, cut))


def test_wrong_channel_count(tmp_path, good_text):
    text = good_text.replace("CHANNELS 3 Zrotation Xrotation Yrotation",
                             "CHANNELS 2 Zrotation Xrotation Yrotation", 1)
    line = _line_of(text, "CHANNELS 2")
    with pytest.raises(DataError, match=rf"line {line}: CHANNELS of 'L5' declares 2 channels but "
                                        r"lists 3"):
        bm.read_bvh(_write(tmp_path, text))
    text = good_text.replace("Zrotation Xrotation Yrotation", "Zrotation Xrotation Wrotation", 1)
    with pytest.raises(DataError, match=r"unknown channel 'Wrotation'"):
        bm.read_bvh(_write(tmp_path, text))


def test_non_numeric_offset(tmp_path, good_text):
    text = good_text.replace("OFFSET 0.000 8.750 0.000", "OFFSET 0.000 8,75 0.000", 1)
    line = _line_of(text, "OFFSET 0.000 8,75")
    with pytest.raises(DataError, match=rf"line {line}: OFFSET of 'L5': '8,75' is not a number"):
        bm.read_bvh(_write(tmp_path, text))


def _frame_lines(text):
    """All lines, and ``first``: the 0-based index of frame 1 = the 1-based line of frame 0."""
    lines = text.splitlines()
    first = _line_of(text, "Frame Time:") + 1
    return lines, first


def test_non_numeric_value_names_line_and_column(tmp_path, good_text):
    lines, first = _frame_lines(good_text)
    values = lines[first].split()  # the second frame, file line first + 1
    values[7] = "abc"
    lines[first] = " ".join(values)
    with pytest.raises(DataError, match=rf"bad.bvh: line {first + 1}, column 8: value 'abc' is not "
                                        r"a number \(channel 'L5 Xrotation'\)"):
        bm.read_bvh(_write(tmp_path, "\n".join(lines)))


def test_nan_value(tmp_path, good_text):
    lines, first = _frame_lines(good_text)
    values = lines[first + 2].split()
    values[0] = "nan"
    lines[first + 2] = " ".join(values)
    with pytest.raises(DataError, match=rf"line {first + 3}, column 1: non-finite value nan "
                                        r"\(channel 'Pelvis Xposition'\)"):
        bm.read_bvh(_write(tmp_path, "\n".join(lines)))


@pytest.mark.parametrize("change, count", [(-1, 71), (+1, 73)])
def test_frame_line_with_too_few_or_many_values(tmp_path, good_text, change, count):
    lines, first = _frame_lines(good_text)
    values = lines[first + 1].split()
    values = values[:-1] if change < 0 else values + ["1.0"]
    lines[first + 1] = " ".join(values)
    with pytest.raises(DataError, match=rf"line {first + 2}: frame line has {count} values; "
                                        r"expected 72"):
        bm.read_bvh(_write(tmp_path, "\n".join(lines)))


def test_zero_frames(tmp_path, good_text):
    lines, first = _frame_lines(good_text)
    text = "\n".join(lines[:first - 1]).replace("Frames: 4", "Frames: 0")
    with pytest.raises(DataError, match=rf"line {first - 2}: Frames: 0: the file has no motion"):
        bm.read_bvh(_write(tmp_path, text))


def test_frames_count_not_matching_lines(tmp_path, good_text):
    lines, first = _frame_lines(good_text)
    with pytest.raises(DataError, match=rf"line {first - 2}: 'Frames: 4' but 3 frame lines follow "
                                        rf"\(lines {first}-{first + 2}\)"):
        bm.read_bvh(_write(tmp_path, "\n".join(lines[:-1])))
    text = good_text.replace("Frames: 4", "Frames: 3")
    with pytest.raises(DataError, match=rf"'Frames: 3' but more frame lines follow \(line "
                                        rf"{first + 3} would be frame 4\)"):
        bm.read_bvh(_write(tmp_path, text))
    text = good_text.replace("Frames: 4", "Frames: four")
    with pytest.raises(DataError, match="Frames: 'four' is not a whole number"):
        bm.read_bvh(_write(tmp_path, text))


def test_bad_frame_time(tmp_path, good_text):
    lines, first = _frame_lines(good_text)
    lines[first - 2] = "Frame Time: 0"
    with pytest.raises(DataError, match=rf"line {first - 1}: Frame Time: 0.0; expected a positive"):
        bm.read_bvh(_write(tmp_path, "\n".join(lines)))


def test_not_a_text_file(tmp_path):
    path = tmp_path / "binary.bvh"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR")
    with pytest.raises(DataError, match=r"binary.bvh: not a text file \(NUL byte at offset 8\)"):
        bm.read_bvh(path)


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.bvh: BVH file not found"):
        bm.read_bvh(tmp_path / "nope.bvh")


def test_wrong_length_unit_is_caught(tmp_path, rng):
    path = tmp_path / "mm.bvh"
    bm.write_bvh(_random_motion(rng, n=2), path, length_unit="mm")
    with pytest.raises(DataError, match=r"rest pose is 17.5 m tall with 0.01 m per file unit.*"
                                        r"length_unit='mm' would fit"):
        bm.read_bvh(path)
    assert_allclose(bm.read_bvh(path, length_unit=0.001).skeleton.height, 1.75, atol=1e-6)


def test_second_root_and_duplicate_names(tmp_path, good_text):
    head = good_text[:good_text.index("MOTION")]
    body = head[len("HIERARCHY\n"):]
    with pytest.raises(DataError, match="a second ROOT"):
        bm.read_bvh(_write(tmp_path, head + body + good_text[good_text.index("MOTION"):]))
    text = good_text.replace("JOINT L3", "JOINT L5", 1)
    line = [i for i, ln in enumerate(text.splitlines(), 1) if ln.strip() == "JOINT L5"][1]
    with pytest.raises(DataError, match=rf"line {line}: joint name 'L5' used twice"):
        bm.read_bvh(_write(tmp_path, text))
