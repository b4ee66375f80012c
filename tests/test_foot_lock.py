"""Feet locked on the floor by leg inverse kinematics under the model's pelvis path (issue 22).

The leg solve and its helpers are checked against forward kinematics; the
locking on a synthesised runner against the ground (our kinematics here;
tests/test_ground.py reads the written BVH with pybvh and bvhio).
"""

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

import biomotion as bm
from biomotion import GRAVITY, LEG_VARIABLES, joint_corrections, lock_cycle, lock_feet
from biomotion.core._ground import bent_toe, foot_points
from biomotion.core._leg_ik import euler_zxy, leg_lengths, leg_pose, solve_leg


@pytest.fixture(scope="module")
def runner():
    obs, _ = bm.load_observations("simulated-lab")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gen = bm.BioMotionGenerator(pa_iterations=200).fit(obs)
    return gen.cycle(age=30, sex="F", height_m=1.68, weight_kg=60, speed_m_s=3.5)


def _leg(values, side):
    j = bm.SEGMENTS.index(f"{side}UpperLeg")
    return slice(3 + 3 * j, 12 + 3 * j)


# ------------------------------------------------------------------ the leg solve

@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-179, 179), min_size=1, max_size=1),
       st.floats(-89, 89), st.floats(-179, 179))
def test_euler_zxy_inverts_rotation_matrices(z, x, y):
    angles = np.array([[z[0], x, y]])
    assert_allclose(euler_zxy(bm.rotation_matrices(angles)), angles, atol=1e-7)


def _poses(n=40, seed=0):
    rng = np.random.default_rng(seed)
    values = np.zeros((n, 72))
    values[:, 3:] = rng.normal(0.0, 6.0, (n, 69))
    for side in ("Right", "Left"):
        values[:, 3 + 3 * bm.SEGMENTS.index(f"{side}LowerLeg")] = rng.uniform(-70, -40, n)
    return values, rng


@pytest.mark.parametrize("side", ["Right", "Left"])
def test_solve_leg_reaches_the_target_and_keeps_the_foot_orientation(side):
    sk = bm.Skeleton.from_height(1.7)
    values, rng = _poses()
    rot, pos = sk.global_transforms(values)
    j = bm.SEGMENTS.index(f"{side}UpperLeg")
    target = pos[:, j + 2] + rng.normal(0.0, 0.02, (len(values), 3))  # reachable: knee bent
    cols = _leg(values, side)
    angles = solve_leg(values[:, cols], rot[:, 0], rot[:, j], rot[:, j + 2], pos[:, j],
                       target, sk, side)
    moved = values.copy()
    moved[:, cols] = angles
    rot2, pos2 = sk.global_transforms(moved)
    assert_allclose(pos2[:, j + 2], target, atol=1e-10)
    assert_allclose(rot2[:, j + 2], rot[:, j + 2], atol=1e-10)  # the foot turns as the model's
    assert_allclose(angles[:, 4:6], values[:, cols][:, 4:6])  # the knee's own x, y kept
    # the leg's own forward kinematics agrees with the skeleton's
    pose = leg_pose(angles, rot[:, 0], pos[:, j], sk, side)
    assert_allclose(pose["ankle"], pos2[:, j + 2], atol=1e-12)
    assert_allclose(pose["ball"], pos2[:, j + 3], atol=1e-12)
    assert_allclose(pose["foot"], rot2[:, j + 2], atol=1e-12)


def test_solve_leg_out_of_reach_straightens_the_knee_towards_the_target():
    sk = bm.Skeleton.from_height(1.7)
    values, _ = _poses(5)
    rot, pos = sk.global_transforms(values)
    j = bm.SEGMENTS.index("RightUpperLeg")
    far = pos[:, j] + 2.0 * (pos[:, j + 2] - pos[:, j])  # twice the leg's length away
    angles = solve_leg(values[:, _leg(values, "Right")], rot[:, 0], rot[:, j], rot[:, j + 2],
                       pos[:, j], far, sk, "Right")
    ankle = leg_pose(angles, rot[:, 0], pos[:, j], sk, "Right")["ankle"]
    reach = np.linalg.norm(ankle - pos[:, j], axis=1)
    longest = leg_lengths(values, "Right", sk, [180.0])[0]
    assert_allclose(reach, longest, rtol=1e-9)  # as long as the leg gets
    direction = (far - pos[:, j]) / np.linalg.norm(far - pos[:, j], axis=1, keepdims=True)
    assert_allclose((ankle - pos[:, j]) / reach[:, None], direction, atol=1e-9)


def test_leg_lengths_are_the_hip_to_ankle_distances():
    sk = bm.Skeleton.from_height(1.8)
    values, _ = _poses(10, seed=3)
    pos = sk.forward_kinematics(values)
    j = bm.SEGMENTS.index("LeftUpperLeg")
    now, bent = leg_lengths(values, "Left", sk, [0.0, -5.0])
    assert_allclose(now, np.linalg.norm(pos[:, j + 2] - pos[:, j], axis=1), rtol=1e-12)
    flexed = values.copy()
    flexed[:, 3 + 3 * (j + 1)] -= 5.0
    pos = sk.forward_kinematics(flexed)
    assert_allclose(bent, np.linalg.norm(pos[:, j + 2] - pos[:, j], axis=1), rtol=1e-12)


def test_bent_toe_lifts_a_tip_below_the_floor_onto_it_and_leaves_the_others():
    sk = bm.Skeleton.from_height(1.75)
    values = np.zeros((3, 72))
    foot = bm.SEGMENTS.index("RightFoot")
    toe = foot + 1
    values[:, 3 + 3 * foot] = -30.0  # plantarflexed: the rigid tip points down
    rot, pos = sk.global_transforms(values)
    ball = pos[0, toe, 1]
    tip = (pos[0, toe] + rot[0, toe] @ sk.end_sites["RightToe"])[1]
    # the ball 1 cm above the floor (the rigid tip in it), then 2 and 3 cm above the tip
    values[:, 1] = [0.01 - ball, 0.02 - tip, 0.03 - tip]
    rot, pos = sk.global_transforms(values)
    zxy = values[:, 3 + 3 * toe:6 + 3 * toe]
    tip_y = (pos[:, toe] + rot[:, toe] @ sk.end_sites["RightToe"])[:, 1]
    for floor in (0.0, 0.01):
        theta = bent_toe(rot[:, foot], pos[:, toe, 1], zxy, sk.end_sites["RightToe"],
                         floor_y=floor)
        bent = values.copy()
        bent[:, 3 + 3 * toe] = theta
        r2, p2 = sk.global_transforms(bent)
        new_y = (p2[:, toe] + r2[:, toe] @ sk.end_sites["RightToe"])[:, 1]
        low = tip_y < floor
        assert low.tolist() == [True, False, False]
        assert_allclose(new_y[low], floor, atol=1e-9)
        assert_allclose(theta[~low], zxy[~low, 0])
        assert (theta[low] > 0).all()  # the toe extends


# ------------------------------------------------------------------ lock_feet

def test_a_standing_pose_already_on_the_floor_is_left_as_it_is():
    sk = bm.Skeleton.from_height(1.8)
    values = np.zeros((30, 72))
    out = lock_feet(values, np.arange(30) / 100, np.ones((30, 2), bool), sk)
    assert_allclose(out, values, atol=1e-9)


def test_a_standing_leg_that_swings_keeps_its_foot_planted():
    """The model's right hip swings the foot forwards and back while both feet are down."""
    sk = bm.Skeleton.from_height(1.8)
    n = 40
    values = np.zeros((n, 72))
    values[:, bm.VARIABLES.index("RightUpperLeg.z")] = 6.0 * np.sin(np.linspace(0, 3, n))
    out = lock_feet(values, np.arange(n) / 100, np.ones((n, 2), bool), sk)
    marks = foot_points(sk, sk.global_transforms(out))
    for side in ("Right", "Left"):
        low = np.minimum(marks[f"{side}Heel"][:, 1], marks[f"{side}Ball"][:, 1])
        assert_allclose(low, 0.0, atol=1e-9)
        assert np.ptp(marks[f"{side}Heel"][:, [0, 2]], axis=0).max() < 1e-9
    # the pelvis only comes down, a little, where the straight leg swings out of reach
    assert_allclose(out[:, [0, 2]], 0.0, atol=1e-12)
    assert -0.01 < out[:, 1].min() <= out[:, 1].max() <= 1e-12


def test_lock_feet_rejects_bad_shapes():
    sk = bm.Skeleton.from_height(1.8)
    with pytest.raises(ValueError, match="expected \\(n, 72\\), \\(n,\\), \\(n, 2\\)"):
        lock_feet(np.zeros((5, 72)), np.arange(4), np.ones((5, 2), bool), sk)
    with pytest.raises(ValueError, match="expected \\(n, 72\\)"):
        lock_feet(np.zeros((5, 70)), np.arange(5), np.ones((5, 2), bool), sk)


# ------------------------------------------------------------------ lock_cycle

@pytest.fixture(scope="module")
def locked(runner):
    """Two strides of the runner at 240 fps, what the model has there, and its contact."""
    sk = bm.Skeleton.from_height(1.68)
    T = runner.stride_duration_s
    stride = lock_cycle(runner.values, runner.contact, T, 3.5, sk)
    n = 240
    phase = np.arange(2 * n) / n  # two strides, n frames each
    values = stride.frames(phase)
    model = bm.core._foot_lock.cycle_sampler(runner.values)(phase % 1.0)
    return sk, T, phase, values, model, stride.phases


def test_the_loop_is_periodic_and_the_pelvis_advances_at_the_asked_speed(locked):
    sk, T, phase, values, _, phases = locked
    n = len(phase) // 2
    assert_allclose(values[n:, 0] - values[:n, 0], 3.5 * T, rtol=1e-12)
    assert_allclose(values[n:, 1:], values[:n, 1:], atol=1e-12)


def test_only_the_legs_and_the_root_change(locked):
    _, _, _, values, model, _ = locked
    legs = [bm.VARIABLES.index(v) for v in LEG_VARIABLES]
    other = np.setdiff1d(np.arange(3, 72), legs)
    assert_allclose(values[:, other], model[:, other], atol=1e-12)


def test_stance_feet_roll_without_slip_exactly_in_their_stances(runner, locked):
    sk, T, phase, values, _, phases = locked
    # the contact the cycle reports is the motion's: the predicted one, a foot the legs
    # cannot hold to its predicted toe-off leaving a little earlier
    assert phases == runner.contact_phases()
    assert phases.left_strike == runner.contact.left_strike
    for held, predicted in ((phases.right_toe_off, runner.contact.right_toe_off),
                            (phases.left_toe_off - phases.left_strike,
                             runner.contact.left_toe_off - runner.contact.left_strike)):
        assert 0.85 * predicted < held <= predicted
    pts = foot_points(sk, sk.global_transforms(values))
    contact = phases.contact(phase)
    for f, side in enumerate(("Right", "Left")):
        feet = np.stack([pts[side + p] for p in ("Heel", "Ball", "ToeTip")], axis=1)
        low = feet[:, :, 1].min(axis=1)
        on = contact[:, f]
        assert np.abs(low[on]).max() < 1e-3  # on the floor (interpolated between solves)
        # off the floor (its clearance, to a millimetre) a 120 fps frame from contact
        away = ~on & (np.abs(phase[:, None] - phase[on][None]).min(axis=1) * T > 1 / 120)
        assert low[away].min() > 0.001
        # the point the foot rolls on stays put: under 1 % of the speed on average
        steps = np.flatnonzero(on[:-1] & on[1:])
        k = np.argmin(feet[steps + 1, :, 1], axis=1)
        d = np.linalg.norm((feet[steps + 1, k] - feet[steps, k])[:, [0, 2]], axis=1)
        assert d.sum() / (len(steps) * T / 240) < 0.01 * 3.5


def test_flights_are_ballistic(locked):
    sk, T, phase, values, _, phases = locked
    com = sk.centre_of_mass(values)
    flying = ~phases.contact(phase).any(axis=1)
    t = phase * T
    d = np.diff(np.concatenate([[0], flying.astype(int), [0]]))
    flights = list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))
    assert len(flights) == 4
    for a, b in flights:  # a parabola of -g, horizontally a straight line
        assert_allclose(2 * np.polyfit(t[a:b], com[a:b, 1], 2)[0], -GRAVITY, rtol=0.01)
        line = np.polyval(np.polyfit(t[a:b], com[a:b, 0], 1), t[a:b])
        assert np.abs(com[a:b, 0] - line).max() < 2e-4


def test_the_pelvis_follows_the_model_and_the_legs_stay_the_models(runner, locked):
    sk, T, phase, values, model, _ = locked
    n = len(phase) // 2
    sway = np.ptp(sk.forward_kinematics(values[:n])[:, 0, 2])
    assert sway < 0.05  # real runners 1.2-4.6 cm (issue 22)
    # the pelvis bobs as the model's does, within the 2 cm it may move to hold the feet
    assert abs(np.ptp(values[:n, 1]) - np.ptp(model[:n, 1])) < 0.02
    table = joint_corrections(values, model)
    joints = table[~table.variable.str.contains("Toe")]
    assert (joints.rms_deg < 2.0).all() and (joints.max_deg < 5.0).all(), joints


def test_a_cycle_with_its_locked_strides_pickles_and_moves_the_same(runner):
    """The app's data caches and process pools copy cycles by pickling them (in memory only):
    a cycle that has locked its strides, range-of-motion limits included, must survive."""
    import pickle

    motion = runner.to_motion(n_cycles=2, fps=120)
    back = pickle.loads(pickle.dumps(runner))
    assert_allclose(back.to_motion(n_cycles=2, fps=120).values, motion.values, atol=0)


def _contact_rows(values, sk, dt):
    return bm.contact_report(bm.Motion(values, frame_time=dt, skeleton=sk))


def test_a_foot_held_only_beyond_a_joints_range_leaves_and_the_flight_stays_ballistic(runner):
    """The writer holds every angle inside its range (``limits``): a stance foot the legs
    hold only with the ankle beyond it must leave the floor there, not hover or sink under
    a clipped ankle while its 'stance' root is not ballistic."""
    sk = bm.Skeleton.from_height(1.68)
    T = runner.stride_duration_s
    limits = {"RightFoot.z": (-65.0, 20.0)}  # the average runner's stance ankle reaches 28.6
    stride = lock_cycle(runner.values, runner.contact, T, 3.5, sk, limits=limits)
    n = 240
    phase = np.arange(4 * n) / n
    values = stride.frames(phase)
    assert values[:, bm.VARIABLES.index("RightFoot.z")].max() <= 20.0
    held = stride.phases
    assert held.right_toe_off < 0.85 * runner.contact.right_toe_off  # ended early
    pts = foot_points(sk, sk.global_transforms(values))
    low = np.min([pts["Right" + p][:, 1] for p in ("Heel", "Ball", "ToeTip")], axis=0)
    assert np.abs(low[held.contact(phase)[:, 0]]).max() < 1e-3  # on the floor while held
    report = _contact_rows(values, sk, T / n)
    assert (report.kind == "stance").all()
    assert_allclose(report.flight_com_acc_g.dropna(), 1.0, atol=0.02)


@pytest.mark.parametrize("n_grid", [40, 150])
def test_a_held_foot_never_lifts_between_the_solved_samples(runner, n_grid):
    """The written frames interpolate the corrections between solved samples: the foot
    must not lift off the floor between them (a 2 mm contact test would split the stance).
    Two samples see to it: one where the foot's weight passes from heel to forefoot (a fast
    foot slap lifted it 2.4 mm on a sampled runner, 1.4 mm here on 40 samples), and each
    touchdown sample exactly at its event (rounded to just before it, it was a swing
    sample and the foot landed a sample later, 1.0 mm up in between)."""
    sk = bm.Skeleton.from_height(1.68)
    stride = lock_cycle(runner.values, runner.contact, runner.stride_duration_s, 3.5, sk,
                        n_grid=n_grid)
    phase = np.arange(2000) / 2000
    pts = foot_points(sk, sk.global_transforms(stride.frames(phase)))
    contact = stride.phases.contact(phase)
    for f, side in enumerate(("Right", "Left")):
        low = np.min([pts[side + p][:, 1] for p in ("Heel", "Ball", "ToeTip")], axis=0)
        assert low[contact[:, f]].max() < 1e-3


@pytest.fixture(scope="module")
def crowd_model():
    """The model benchmarks/bench_crowd.py samples its physics runners from."""
    obs, _ = bm.load_observations("simulated-lab")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return bm.BioMotionGenerator.from_preset("mixed").fit(obs)


#: Sampled runners of benchmarks/bench_crowd.py (``crowd_inputs(gen, 50, 11)``, runner ``i``
#: ``Style(11, i)``), inputs rounded, whose written flights were 99 % and 64 % off g: held
#: stance feet hovered where the writer clipped an ankle beyond its range, and a stance ended
#: early lost the pelvis room that held its foot to mid-stance.
FAILED_RUNNERS = {38: dict(age=34.3, sex="M", height_m=1.643, weight_kg=71.5, speed_m_s=5.06),
                  40: dict(age=27.8, sex="F", height_m=1.595, weight_kg=53.9, speed_m_s=3.19)}


@pytest.mark.slow  # the model's fit, 4-7 s
@pytest.mark.parametrize("index", sorted(FAILED_RUNNERS))
def test_sampled_runners_written_flights_are_ballistic(crowd_model, index):
    cycle = crowd_model.cycle(**FAILED_RUNNERS[index], style=bm.Style(11, index))
    report = bm.contact_report(cycle.to_motion(n_cycles=4, fps=120.0))
    # every contact a stance (none split into a touch and a stance, none hovering away)
    assert (report.kind == "stance").all(), report[["side", "kind", "contact_time_s"]]
    acc = report.flight_com_acc_g.dropna()
    assert len(acc) == 7
    assert np.abs(acc - 1.0).max() <= 0.15, acc.tolist()
