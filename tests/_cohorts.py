"""Synthetic data with known structure, shared by the tests: trials and cohorts.

- :func:`running_trial`: a running trial with known foot strikes, built by forward
  kinematics (below);
- :func:`synthetic`: a small cohort of cycles linear in the inputs, plus a runner's
  style and noise (the validation and CLI tests);
- :func:`synthetic_cohort`: a cohort with six planted modes, stride durations and
  contact phases, every angle inside the range-of-motion table (the generator tests).

Each is seeded: the same arguments give the same data.

Every angle is a smooth periodic function of the stride phase ``phi`` (right
foot strike at ``phi = 0``; the left leg runs half a stride later) whose slope
is zero at its own foot strike (pelvis angles: at both strikes), so the
heel's forward excursion relative to the pelvis peaks exactly at the strike
(the Zeni event).
The pelvis height is then built so the feet really meet the ground: during a
foot's stance (a fraction ``duty`` of the stride from its strike) the root
height keeps that foot's lowest point on ``y = 0``; in flight it follows a
cubic that leaves toe-off with the stance velocity and lands with a downward
speed ``land_speed``, so the foot stops abruptly at the strike (the
acceleration event).  Both methods therefore have the same true event time.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicHermiteSpline
from scipy.spatial.transform import Rotation

import pandas as pd

from biomotion import ROM_LIMITS, VARIABLES, Motion, Observations, Skeleton

IX = {v: i for i, v in enumerate(VARIABLES)}


def _c(phi, k):
    return np.cos(2 * np.pi * k * phi)


def _curve(knots, values):
    """Periodic C1 curve through ``values`` at ``knots`` with zero slope at every knot.

    Zero slope at phase 0 makes every leg angle stationary at the strike, so
    the heel's forward excursion relative to the pelvis peaks exactly there.
    """
    spline = CubicHermiteSpline(np.r_[knots, 1.0], np.r_[values, values[0]],
                                np.zeros(len(knots) + 1))
    return lambda phi: spline(np.mod(phi, 1.0))


_HIP = _curve([0, 0.45], [30.0, -12.0])
_KNEE = _curve([0, 0.15, 0.35, 0.68], [15.0, 40.0, 22.0, 105.0])  # flexion (+)
_ANKLE = _curve([0, 0.15, 0.38, 0.7], [0.0, 20.0, -22.0, 0.0])
_ABD = _curve([0, 0.2, 0.6], [0.0, 4.0, -3.0])


def pose(phi: np.ndarray) -> np.ndarray:
    """Running pose (translations 0) at stride phases ``phi``, shape (n, 72)."""
    phi = np.asarray(phi, dtype=float)
    v = np.zeros((len(phi), len(VARIABLES)))
    for side, p, s in (("Right", phi, 1.0), ("Left", phi + 0.5, -1.0)):
        v[:, IX[f"{side}UpperLeg.z"]] = _HIP(p)
        v[:, IX[f"{side}UpperLeg.x"]] = s * _ABD(p)
        v[:, IX[f"{side}UpperLeg.y"]] = s * 0.5 * _ABD(p)
        v[:, IX[f"{side}LowerLeg.z"]] = -_KNEE(p)
        v[:, IX[f"{side}Foot.z"]] = _ANKLE(p)
        v[:, IX[f"{side}Foot.x"]] = s * 0.3 * _ABD(p)
        v[:, IX[f"{side}Toe.z"]] = 10 - 10 * _c(p, 1)
        v[:, IX[f"{side}UpperArm.z"]] = -25 * _c(p, 1)
        v[:, IX[f"{side}UpperArm.x"]] = s * -8.0
        v[:, IX[f"{side}ForeArm.z"]] = 80 + 5 * _c(p, 2)
    v[:, IX["Pelvis.z"]] = 2 * _c(phi, 2)
    v[:, IX["Pelvis.x"]] = 3 * _c(phi, 1)
    v[:, IX["Pelvis.y"]] = 5 * _c(phi, 1)
    v[:, IX["T8.z"]] = -5 + 2 * _c(phi, 2)
    v[:, IX["L5.y"]] = -4 * _c(phi, 1)
    return v


def _lowest(skeleton, phi, side):
    lm = skeleton.landmarks(pose(phi))
    return np.minimum(lm[f"{side}Heel"][:, 1], lm[f"{side}ToeTip"][:, 1])


def root_height(skeleton, phi, duty=0.35, land_speed=0.6, stride_s=0.7234):
    """Pelvis.ty at phases ``phi`` that puts the stance foot on the ground."""
    phi = np.mod(np.asarray(phi, dtype=float), 1.0)
    eps = 1e-5

    def stance(side, p):
        return -_lowest(skeleton, np.atleast_1d(p), side)

    def slope(side, p):
        return (stance(side, p + eps) - stance(side, p - eps)) / (2 * eps)

    land = -land_speed * stride_s  # d ty / d phi at touchdown
    y = np.empty_like(phi)
    for off, side, other in ((0.0, "Right", "Left"), (0.5, "Left", "Right")):
        on = (phi >= off) & (phi < off + duty)
        y[on] = stance(side, phi[on])
        a, b = off + duty, off + 0.5
        flight = (phi >= a) & (phi < b)
        spline = CubicHermiteSpline([a, b], [stance(side, a)[0], stance(other, b % 1.0)[0]],
                                    [slope(side, a)[0], land])
        y[flight] = spline(phi[flight])
    return y


def running_trial(*, fps=100.0, stride_s=0.7234, n_strides=8, speeds=3.0, treadmill=False,
                  height_m=1.75, standing_s=0.0, first_strike_s=0.1337, heading_deg=0.0,
                  offsets=None, duty=0.35, land_speed=0.6, ramp_s=0.5):
    """A running trial and its true right/left foot strike times (s).

    ``speeds``: one speed (m/s) or one per stride (acceleration, deceleration).
    ``standing_s``: leading quiet standing in the rest pose, then a smooth
    ``ramp_s`` blend into running; strikes inside the ramp are not listed as truth.
    ``offsets``: ``{variable: deg}`` added to every frame (a sensor offset).
    ``heading_deg``: the whole trial turned about +Y (running along
    ``(cos h, 0, -sin h)``).
    """
    skeleton = Skeleton.from_height(height_m)
    run0 = standing_s + first_strike_s
    total = run0 + n_strides * stride_s + 0.25
    t = np.arange(int(round(total * fps)) + 1) / fps
    phi = (t - run0) / stride_s
    env = np.clip((t - standing_s) / ramp_s, 0, 1) if standing_s > 0 else np.ones_like(t)
    env = env * env * (3 - 2 * env)  # smoothstep: no jerk at the start
    values = env[:, None] * pose(phi)
    rest_height = -skeleton.sole_height()
    values[:, IX["Pelvis.ty"]] = (env * root_height(skeleton, phi, duty, land_speed, stride_s)
                                  + (1 - env) * rest_height)
    speeds = np.broadcast_to(np.asarray(speeds, dtype=float), (n_strides,))
    k = np.clip(np.floor(phi).astype(int), 0, n_strides - 1)
    v = np.where(treadmill, 0.0, speeds[k]) * env
    x = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) / fps)])
    values[:, IX["Pelvis.tx"]] = x + 0.01 * _c(phi, 2) * env
    values[:, IX["Pelvis.tz"]] = 0.02 * _c(phi, 1) * env
    for name, deg in (offsets or {}).items():
        values[:, IX[name]] += deg
    if heading_deg:
        turn = Rotation.from_euler("Y", heading_deg, degrees=True)
        values[:, :3] = turn.apply(values[:, :3])
        pel = turn * Rotation.from_euler("ZXY", values[:, 3:6], degrees=True)
        values[:, 3:6] = pel.as_euler("ZXY", degrees=True)
    strikes = run0 + stride_s * np.arange(n_strides + 1)
    t_ok = standing_s + ramp_s if standing_s > 0 else 0.0
    right = strikes[(strikes >= t_ok) & (strikes <= t[-1])]
    left = strikes[:-1] + 0.5 * stride_s
    left = left[(left >= t_ok) & (left <= t[-1])]
    motion = Motion(values, 1.0 / fps, skeleton=skeleton, source="synthetic")
    return motion, {"right_s": right, "left_s": left, "stride_s": stride_s}


def synthetic(n_subjects=6, speeds=(2.5, 3.5, 4.5), n_samples=16, noise=0.3, seed=0,
              style=1.0):
    """Cohort whose cycles are linear in the inputs plus a subject style and noise."""
    rng = np.random.default_rng(seed)
    phase = 2 * np.pi * np.arange(n_samples) / n_samples
    basis = np.stack([np.sin(h * phase + rng.uniform(0, 2 * np.pi))
                      for h in (1, 2, 3) for _ in range(2)])          # (6, N)
    mean = rng.normal(0, 10, (basis.shape[0], 72)).T @ basis         # (72, N)
    effects = rng.normal(0, 4, (4, 72, basis.shape[0])) @ basis      # (inputs, 72, N)
    styles = rng.normal(0, style, (n_subjects, 72, basis.shape[0])) @ basis
    rows, cycles = [], []
    for s in range(n_subjects):
        sex = "MF"[s % 2]
        height = 1.62 + 0.2 * rng.random() + (0.08 if sex == "M" else 0)
        weight = 22 * height ** 2 + rng.normal(0, 3)
        age = 20 + 30 * rng.random()
        for t, v in enumerate(speeds):
            x = np.array([(age - 35) / 10, (height - 1.75) / 0.1, (weight - 68) / 8, v - 3.5])
            cycle = mean + np.tensordot(x, effects, 1) + styles[s]
            cycle = cycle + rng.normal(0, noise, cycle.shape)
            cycle[:3] *= 0.01                                        # translations in m
            cycle[1] += 1.0
            cycles.append(cycle.T)
            rows.append({"subject": f"S{s:02d}", "trial": f"run{t}", "sex": sex, "age": age,
                         "height_m": height, "weight_kg": weight, "speed_m_s": v,
                         "stride_duration_s": 0.75 - 0.05 * v})
    return Observations(np.array(cycles), pd.DataFrame(rows))


#: Samples per cycle of :func:`synthetic_cohort` by default.
COHORT_SAMPLES = 20


def synthetic_cohort(n_subjects=12, speeds=(2.5, 3.0, 3.5, 4.0, 4.5), seed=0, sexes="MF",
                     N=COHORT_SAMPLES):
    """Cycles = base + speed, sex, height effects + 3 personal-style modes + noise.

    Six planted modes of variation (orthogonal-ish random patterns), unit noise;
    stride duration log-linear in speed and height; contact phases (toe-offs, left
    strike) linear in speed.  The last 9 variables are unobserved (0); every angle
    lies within the range-of-motion table.
    """
    rng = np.random.default_rng(seed)
    contact_rng = np.random.default_rng([seed, 1])  # own stream: the cycles stay as they were
    phase = np.arange(N) / N
    base = 20 * np.sin(2 * np.pi * phase[:, None] + np.arange(72)[None, :])
    modes = rng.standard_normal((6, N, 72))
    W, rows = [], []
    for s in range(n_subjects):
        sex = sexes[s % len(sexes)]
        height = rng.normal(1.76 if sex == "M" else 1.64, 0.06)
        weight = 22.5 * height**2 + rng.normal(0, 4)
        style = rng.standard_normal(3) * 4
        age = rng.uniform(20, 50)
        for v in speeds:
            cyc = (base + 5 * (v - 3.5) * modes[0] + 6 * (sex == "F") * modes[1]
                   + 50 * (height - 1.7) * modes[2]
                   + np.tensordot(style, modes[3:], axes=1) + rng.normal(0, 1, (N, 72)))
            cyc[:, 63:] = 0.0
            W.append(cyc)
            to = 0.37 - 0.02 * (v - 3.5) + contact_rng.normal(0, 0.005)
            ls = 0.5 + contact_rng.normal(0, 0.005)
            rows.append(dict(subject=f"S{s:02d}", trial=f"{v:.1f}", sex=sex, age=age,
                             height_m=height, weight_kg=weight, speed_m_s=v,
                             stride_duration_s=np.exp(-0.2 - 0.1 * (v - 3.5)
                                                      + 0.3 * (height - 1.7)
                                                      + rng.normal(0, 0.005)),
                             toe_off_phase=to, left_strike_phase=ls, left_toe_off_phase=ls + to))
    W = np.array(W)
    # Every angle inside the range-of-motion table, as in a cohort step 3 cleaned: the whole
    # cohort is scaled by one factor (the planted structure and its PCA are unchanged) and
    # each limited variable centred in its range.
    cols = [VARIABLES.index(name) for name in ROM_LIMITS]
    lo, hi = np.array(list(ROM_LIMITS.values())).T
    spread = np.maximum(np.abs(W[:, :, cols]).max(axis=(0, 1)), 1e-12)  # unobserved: 0
    W *= min(1.0, float(np.min(0.45 * (hi - lo) / spread)))
    W[:, :, cols] += 0.5 * (lo + hi)
    observed = np.ones(72, bool)
    observed[63:] = False
    W[:, :, ~observed] = 0.0
    return Observations(W, pd.DataFrame(rows), observed)
