"""Mirroring strides: signs checked by forward kinematics, shifts, and symmetrise's guarantees."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from biomotion import SEGMENTS, VARIABLES, Skeleton, mirror_cycles, symmetrise
from biomotion.model._symmetry import MIRROR_INDEX, MIRROR_SIGN


def _swap(name: str) -> str:
    return name.replace("Right", "\0").replace("Left", "Right").replace("\0", "Left")


def test_mirrored_pose_is_the_reflected_skeleton(rng):
    """FK of a mirrored pose = FK of the pose reflected in the sagittal plane, sides swapped."""
    pose = np.zeros((1, len(VARIABLES)))
    pose[0, :3] = [0.05, -0.02, 0.03]
    pose[0, 3:] = rng.uniform(-40, 40, len(VARIABLES) - 3)
    mirrored = pose[:, MIRROR_INDEX] * MIRROR_SIGN
    skeleton = Skeleton.from_height(1.75)
    p = skeleton.forward_kinematics(pose)[0]
    m = skeleton.forward_kinematics(mirrored)[0]
    swap = [SEGMENTS.index(_swap(s)) for s in SEGMENTS]
    assert_allclose(m, p[swap] * [1, 1, -1], atol=1e-12)


def test_mirror_twice_at_half_a_stride_is_the_identity(rng):
    W = rng.normal(size=(3, 50, len(VARIABLES)))
    assert_allclose(mirror_cycles(mirror_cycles(W)), W, atol=1e-12)


def test_fractional_shift_of_a_sinusoid():
    N = 50
    t = np.arange(N) / N
    W = np.zeros((1, N, len(VARIABLES)))
    j = VARIABLES.index("RightUpperLeg.z")
    W[0, :, j] = np.sin(2 * np.pi * t) + 0.3 * np.cos(4 * np.pi * t)
    out = mirror_cycles(W, left_strike_phase=0.43)
    k = VARIABLES.index("LeftUpperLeg.z")
    s = t + 0.43
    assert_allclose(out[0, :, k], np.sin(2 * np.pi * s) + 0.3 * np.cos(4 * np.pi * s), atol=1e-12)


def _symmetric_gait(rng, n=4, N=50):
    """Strides whose left side is the right side half a stride later (with the sign rules)."""
    t = np.arange(N) / N
    a, b, c = rng.normal(size=(3, n, 1, len(VARIABLES)))
    W = a * np.sin(2 * np.pi * t[:, None] + b) + c
    for j, name in enumerate(VARIABLES):
        if name.startswith("Left"):
            W[:, :, j] = MIRROR_SIGN[j] * np.roll(W[:, :, MIRROR_INDEX[j]], -N // 2, axis=1)
    return W


def test_symmetrise_keeps_levels_and_unobserved_variables(rng):
    W = rng.normal(size=(5, 50, len(VARIABLES))) + rng.normal(size=len(VARIABLES)) * 10
    observed = np.ones(len(VARIABLES), bool)
    observed[VARIABLES.index("LeftForeArm.z")] = False
    out = symmetrise(W, observed, weight=0.5)
    assert_allclose(out.mean(axis=1), W.mean(axis=1), atol=1e-12)
    for name in ("LeftForeArm.z", "RightForeArm.z"):  # partner unobserved: untouched
        assert_allclose(out[..., VARIABLES.index(name)], W[..., VARIABLES.index(name)])
    assert not np.allclose(out[..., VARIABLES.index("RightUpperLeg.z")],
                           W[..., VARIABLES.index("RightUpperLeg.z")])
    assert_allclose(symmetrise(W, observed, weight=0.0), W)


def test_a_symmetric_gait_is_unchanged(rng):
    W = _symmetric_gait(rng)
    # the pelvis' own channels are not mirror-symmetric by this construction
    observed = np.array([name.startswith(("Right", "Left")) for name in VARIABLES])
    assert_allclose(symmetrise(W, observed), W, atol=1e-10)


def test_errors(rng):
    W = rng.normal(size=(2, 50, len(VARIABLES)))
    with pytest.raises(ValueError, match="0.5 \\(full symmetry\\)"):
        symmetrise(W, np.ones(len(VARIABLES), bool), weight=0.7)
    with pytest.raises(ValueError, match="left_strike_phase"):
        mirror_cycles(W, left_strike_phase=1.2)


def test_each_stride_is_mirrored_at_its_own_left_strike_phase():
    import pandas as pd

    from biomotion.model._symmetry import left_strike_phases

    meta = pd.DataFrame({"subject": ["a", "a", "b", "c"],
                         "left_strike_phase": [0.48, np.nan, 0.53, np.nan]})
    phases = left_strike_phases(meta)
    # its own; its runner's other stride; its own; no measurement of this runner: 0.5
    np.testing.assert_allclose(phases, [0.48, 0.48, 0.53, 0.5])
    assert (left_strike_phases(meta.drop(columns="left_strike_phase")) == 0.5).all()
    rng = np.random.default_rng(3)
    W = rng.normal(size=(4, 20, 72))
    observed = np.ones(72, bool)
    rows = np.stack([symmetrise(W[i:i + 1], observed, 0.5, p)[0] for i, p in enumerate(phases)])
    np.testing.assert_allclose(symmetrise(W, observed, 0.5, phases), rows, atol=1e-12)
