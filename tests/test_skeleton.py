"""The canonical skeleton: names, hierarchy, Winter's proportions, forward kinematics."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

import biomotion as bm
from biomotion import PARENTS, SEGMENTS, VARIABLES, Skeleton

H = 1.80


def _pose(**angles):
    """Motion values (1, 72) with the given variables set, e.g. RightLowerLeg_z=-90."""
    v = np.zeros((1, bm.N_VARIABLES))
    for name, value in angles.items():
        v[0, bm.variable_index(name.replace("_", "."))] = value
    return v


def _joint(pos, seg):
    return pos[..., SEGMENTS.index(seg), :]


def test_variable_names_unique_and_ordered():
    assert len(VARIABLES) == 72 == bm.N_VARIABLES
    assert len(set(VARIABLES)) == 72
    assert VARIABLES[:3] == ("Pelvis.tx", "Pelvis.ty", "Pelvis.tz")
    assert VARIABLES[3:6] == ("Pelvis.z", "Pelvis.x", "Pelvis.y")
    assert VARIABLES[-1] == "LeftToe.y"
    assert bm.variable_index("RightLowerLeg.x") == 3 + 3 * SEGMENTS.index("RightLowerLeg") + 1


def test_unknown_variable_raises_with_the_valid_names():
    with pytest.raises(KeyError, match="unknown motion variable 'RightKnee.z'.*Pelvis.tx"):
        bm.variable_index("RightKnee.z")


def test_parents_come_before_children():
    assert len(SEGMENTS) == 23 == len(set(SEGMENTS))
    assert set(PARENTS) == set(SEGMENTS)
    roots = [s for s in SEGMENTS if PARENTS[s] is None]
    assert roots == ["Pelvis"] == [SEGMENTS[0]]
    for i, seg in enumerate(SEGMENTS[1:], 1):
        assert SEGMENTS.index(PARENTS[seg]) < i, seg
    # The paper's chains (issue 2, item 2).
    assert [PARENTS[s] for s in ("L5", "L3", "T12", "T8", "Neck", "Head")] == [
        "Pelvis", "L5", "L3", "T12", "T8", "Neck"]
    for side in ("Right", "Left"):
        assert PARENTS[f"{side}Shoulder"] == "T8"
        assert PARENTS[f"{side}UpperLeg"] == "Pelvis"
        assert PARENTS[f"{side}Toe"] == f"{side}Foot"


def test_rest_pose_heights_are_winters_fractions():
    pos = Skeleton.from_height(H).forward_kinematics(np.zeros((1, 72)))[0]
    for side, sign in (("Right", 1), ("Left", -1)):
        assert_allclose(_joint(pos, f"{side}UpperLeg")[1], 0.530 * H, atol=1e-12)  # hip
        assert_allclose(_joint(pos, f"{side}LowerLeg")[1], 0.285 * H, atol=1e-12)  # knee
        assert_allclose(_joint(pos, f"{side}Foot")[1], 0.039 * H, atol=1e-12)  # ankle
        assert_allclose(_joint(pos, f"{side}UpperArm")[1], 0.818 * H, atol=1e-12)  # shoulder
        assert_allclose(_joint(pos, f"{side}UpperArm")[2], sign * 0.259 / 2 * H, atol=1e-12)
        assert_allclose(_joint(pos, f"{side}UpperLeg")[2], sign * 0.191 / 2 * H, atol=1e-12)
        # Elbow and wrist: upper arm 0.186 H and forearm 0.146 H below the shoulder.
        assert_allclose(_joint(pos, f"{side}ForeArm")[1], (0.818 - 0.186) * H, atol=1e-12)
        assert_allclose(_joint(pos, f"{side}Hand")[1], (0.818 - 0.186 - 0.146) * H, atol=1e-12)
    assert_allclose(_joint(pos, "Head")[1], 0.870 * H, atol=1e-12)  # chin
    skel = Skeleton.from_height(H)
    assert_allclose(skel.height, H, atol=1e-12)
    assert_allclose(skel.sole_height(), 0.0, atol=1e-12)


def test_rest_pose_feet_point_forward_and_arms_hang():
    skel = Skeleton.from_height(H)
    pos = skel.forward_kinematics(np.zeros((1, 72)))[0]
    toe = _joint(pos, "RightToe") - _joint(pos, "RightFoot")
    assert toe[0] > 0 and toe[2] == 0  # forward is +X
    arm = _joint(pos, "RightHand") - _joint(pos, "RightUpperArm")
    assert_allclose(arm[[0, 2]], 0.0, atol=1e-12)
    assert arm[1] < 0
    assert _joint(pos, "RightUpperLeg")[2] > 0  # right is +Z


def test_knee_flexion_of_90_deg_puts_the_ankle_behind_the_knee():
    skel = Skeleton.from_height(H)
    pos = skel.forward_kinematics(_pose(RightLowerLeg_z=-90.0))[0]
    knee = _joint(pos, "RightLowerLeg")
    shank = 0.285 * H - 0.039 * H
    assert_allclose(_joint(pos, "RightFoot"), knee + [-shank, 0.0, 0.0], atol=1e-12)
    assert_allclose(knee, [0.0, 0.285 * H, 0.0955 * H], atol=1e-12)
    # The other leg is untouched.
    assert_allclose(_joint(pos, "LeftFoot"), [0.0, 0.039 * H, -0.0955 * H], atol=1e-12)


def test_hip_flexion_and_abduction_signs():
    skel = Skeleton.from_height(H)
    thigh = 0.245 * H
    pos = skel.forward_kinematics(_pose(RightUpperLeg_z=90.0))[0]
    assert_allclose(_joint(pos, "RightLowerLeg") - _joint(pos, "RightUpperLeg"),
                    [thigh, 0.0, 0.0], atol=1e-12)  # flexion brings the knee forward
    pos = skel.forward_kinematics(_pose(RightUpperLeg_x=-30.0))[0]
    knee = _joint(pos, "RightLowerLeg") - _joint(pos, "RightUpperLeg")
    assert_allclose(knee, [0.0, -thigh * np.cos(np.radians(30)), thigh * np.sin(np.radians(30))],
                    atol=1e-12)  # negative .x (abduction) moves the right knee outwards (+Z)


def test_root_translation_moves_every_joint():
    skel = Skeleton.from_height(H)
    rest = skel.forward_kinematics(np.zeros((1, 72)))[0]
    moved = skel.forward_kinematics(_pose(Pelvis_tx=1.5, Pelvis_ty=0.1, Pelvis_tz=-0.2))[0]
    assert_allclose(moved - rest, np.broadcast_to([1.5, 0.1, -0.2], rest.shape), atol=1e-12)


def test_rotation_matrices_are_intrinsic_zxy():
    z, x, y = 30.0, -20.0, 50.0
    rz = Rotation.from_rotvec([0, 0, np.radians(z)]).as_matrix()
    rx = Rotation.from_rotvec([np.radians(x), 0, 0]).as_matrix()
    ry = Rotation.from_rotvec([0, np.radians(y), 0]).as_matrix()
    assert_allclose(bm.rotation_matrices(np.array([z, x, y])), rz @ rx @ ry, atol=1e-12)


@pytest.mark.parametrize("order", ["zxy", "xyz", "yzx", "zyx", "xzy", "yxz", "zxz"])
def test_rotation_matrices_agree_with_scipy_for_any_order_and_shape(rng, order):
    angles = rng.uniform(-400.0, 400.0, size=(7, 5, 3))
    expected = Rotation.from_euler(order.upper(), angles.reshape(-1, 3), degrees=True)
    assert_allclose(bm.rotation_matrices(angles, order),
                    expected.as_matrix().reshape(7, 5, 3, 3), atol=1e-12)
    assert bm.rotation_matrices(angles[0, 0], order).shape == (3, 3)


@pytest.mark.parametrize("order", ["zx", "zxw", "zxyz"])
def test_rotation_matrices_name_a_bad_order(order):
    with pytest.raises(ValueError, match=f"order='{order}'; expected three of the axes"):
        bm.rotation_matrices(np.zeros(3), order)


def test_vectorised_fk_equals_a_per_frame_loop(rng):
    skel = Skeleton.from_height(1.62)
    values = rng.normal(0.0, 25.0, size=(40, 72))
    values[:, :3] = rng.normal(0.0, 0.2, size=(40, 3))
    before = values.copy()
    rot, pos = skel.global_transforms(values)
    for f in range(values.shape[0]):
        r1, p1 = skel.global_transforms(values[f])
        assert_allclose(pos[f], p1[0], atol=1e-12)
        assert_allclose(rot[f], r1[0], atol=1e-12)
    assert np.array_equal(values, before)  # input unchanged
    # Bone lengths are kept by any pose.
    for seg in SEGMENTS[1:]:
        j, p = SEGMENTS.index(seg), SEGMENTS.index(PARENTS[seg])
        assert_allclose(np.linalg.norm(pos[:, j] - pos[:, p], axis=1),
                        np.linalg.norm(skel.offsets[j]), atol=1e-12)


def test_landmarks_heel_and_toe_tip_on_the_ground_at_rest():
    lm = Skeleton.from_height(H).landmarks(np.zeros((1, 72)))
    for side, sign in (("Right", 1), ("Left", -1)):
        assert_allclose(lm[f"{side}Heel"][0], [-0.040 * H, 0.0, sign * 0.0955 * H], atol=1e-12)
        assert_allclose(lm[f"{side}ToeTip"][0], [0.112 * H, 0.0, sign * 0.0955 * H], atol=1e-12)


def test_wrong_number_of_columns_raises():
    with pytest.raises(ValueError, match="motion has 71 columns; expected 72"):
        Skeleton.from_height(H).forward_kinematics(np.zeros((3, 71)))


@pytest.mark.parametrize("height", [175.0, 0.3, -1.0, float("nan"), 3.0])
def test_bad_height_raises(height):
    with pytest.raises(ValueError, match="outside 0.5-2.6 m; give the body height in metres"):
        Skeleton.from_height(height)


def test_lengths_scale_with_height():
    a, b = Skeleton.from_height(1.5), Skeleton.from_height(1.8)
    assert_allclose(b.offsets, a.offsets * 1.8 / 1.5, atol=1e-12)
    assert_allclose(b.heel, a.heel * 1.8 / 1.5, atol=1e-12)
