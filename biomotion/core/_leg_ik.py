"""Analytic leg inverse kinematics: the ankle reaches a target, the foot keeps its orientation.

:func:`solve_leg` is the two-bone solve animators and motion-capture cleanup
tools use to lock a foot (e.g. Kovar, Schreiner & Gleicher 2002, "Footskate
cleanup for motion capture editing"):

1. the knee flexion (``<Side>LowerLeg.z``) is the one that puts the ankle at
   the target's distance from the hip (law of cosines on the thigh and shank,
   with the knee's own small ab/adduction and rotation kept);
2. the thigh turns by the smallest rotation that points the hip-to-ankle line
   at the target, so the knee stays in the plane the model bends it in
   (``<Side>UpperLeg.z/x/y``);
3. the ankle (``<Side>Foot.z/x/y``) takes whatever rotation keeps the foot's
   orientation in the world what the model made it.

Everything is vectorised over samples; the angles come back nearest the
model's (no 360 deg jumps).
"""

from __future__ import annotations

import numpy as np

from ._skeleton import SEGMENTS, Skeleton, rotation_matrices

__all__: list[str] = []


def euler_zxy(R: np.ndarray) -> np.ndarray:
    """Intrinsic Z-X-Y angles (deg) of rotation matrices, ``R = Rz @ Rx @ Ry``.

    Parameters
    ----------
    R : ndarray, shape (..., 3, 3)

    Returns
    -------
    ndarray, shape (..., 3)
        ``(z, x, y)`` in degrees, x in [-90, 90], the inverse of
        :func:`biomotion.rotation_matrices` with its default order.
    """
    z = np.arctan2(-R[..., 0, 1], R[..., 1, 1])
    x = np.arcsin(np.clip(R[..., 2, 1], -1.0, 1.0))
    y = np.arctan2(-R[..., 2, 0], R[..., 2, 2])
    return np.degrees(np.stack([z, x, y], axis=-1))


def _nearest_turn(angle: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """``angle`` plus the multiple of 360 deg that brings it nearest ``ref``."""
    return angle + 360.0 * np.round((ref - angle) / 360.0)


def _smallest_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotations (m, 3, 3) taking unit vectors ``a`` to ``b`` (m, 3) about ``a x b``."""
    k = np.cross(a, b)
    c = np.einsum("ij,ij->i", a, b)
    K = np.zeros((len(a), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = k[:, 2], -k[:, 1], k[:, 0]
    # Rodrigues with sin and 1 - cos folded in: I + K + K^2 / (1 + c); a and b never
    # point opposite ways here (a leg correction is a few degrees)
    return np.eye(3) + K + K @ K / np.maximum(1.0 + c, 1e-9)[:, None, None]


def _knee_terms(knee_zxy: np.ndarray, o1: np.ndarray, o2: np.ndarray):
    """The hip-to-ankle distance as a function of knee flexion theta,
    ``D^2 = base + 2 (P cos(theta) + Q sin(theta))``, the knee's own ab/adduction and
    rotation (``knee_zxy[:, 1:]``) kept; ``o1``, ``o2``: hip to knee, knee to ankle."""
    u = np.einsum("mij,j->mi", rotation_matrices(
        np.column_stack([np.zeros(len(knee_zxy)), knee_zxy[:, 1:]])), o2)
    P = o1[0] * u[:, 0] + o1[1] * u[:, 1]
    Q = o1[1] * u[:, 0] - o1[0] * u[:, 1]
    base = o1 @ o1 + np.einsum("ij,ij->i", u, u) + 2.0 * o1[2] * u[:, 2]
    return base, P, Q


def leg_lengths(values: np.ndarray, side: str, skeleton: Skeleton,
                extend_deg=(0.0,)) -> list[np.ndarray]:
    """Hip-to-ankle distances (m) with the knee ``extend_deg`` straighter than the model's.

    A negative extension bends it more; a knee never straightens past straight.

    Parameters
    ----------
    values : ndarray, shape (m, 72)
    side : {"Right", "Left"}
    skeleton : Skeleton
    extend_deg : sequence of float

    Returns
    -------
    list of ndarray, shape (m,)
        One per extension.
    """
    j_shank = SEGMENTS.index(f"{side}LowerLeg")
    col = 3 + 3 * j_shank
    base, P, Q = _knee_terms(values[:, col:col + 3], skeleton.offsets[j_shank],
                             skeleton.offsets[j_shank + 1])
    straight = np.arctan2(Q, P)  # the knee angle of the longest leg
    model = np.radians(values[:, col])
    out = []
    for ext in extend_deg:
        theta = np.minimum(model + np.radians(ext), np.maximum(model, straight))
        out.append(np.sqrt(np.maximum(base + 2.0 * (P * np.cos(theta) + Q * np.sin(theta)),
                                      0.0)))
    return out


def solve_leg(angles: np.ndarray, R_pelvis: np.ndarray, R_thigh: np.ndarray,
              R_foot: np.ndarray, hip: np.ndarray, ankle: np.ndarray,
              skeleton: Skeleton, side: str) -> np.ndarray:
    """Hip, knee and ankle angles that put the ankle at ``ankle``, the foot's orientation kept.

    Parameters
    ----------
    angles : ndarray, shape (m, 9)
        The leg's angles to start from: ``.z, .x, .y`` of ``<Side>UpperLeg``,
        ``<Side>LowerLeg`` and ``<Side>Foot`` (deg).
    R_pelvis, R_thigh, R_foot : ndarray, shape (m, 3, 3)
        Global rotations of the pelvis, and of the thigh and foot at ``angles``.
    hip : ndarray, shape (m, 3)
        The hip joint's position (m), in the frame of ``ankle``.
    ankle : ndarray, shape (m, 3)
        Ankle targets (m).
    skeleton : Skeleton
    side : {"Right", "Left"}

    Returns
    -------
    ndarray, shape (m, 9)
        The new angles: the knee's ab/adduction and rotation as given; where
        the target is out of reach, as near as a straight or folded knee gets.
    """
    j_shank = SEGMENTS.index(f"{side}LowerLeg")
    o1 = skeleton.offsets[j_shank]  # hip -> knee, thigh frame
    o2 = skeleton.offsets[j_shank + 1]  # knee -> ankle, shank frame
    # |o1 + Rz(theta) u|^2 = D^2  <=>  P cos(theta) + Q sin(theta) = C
    base, P, Q = _knee_terms(angles[:, 3:6], o1, o2)
    reach = ankle - hip
    C = 0.5 * (np.einsum("ij,ij->i", reach, reach) - base)
    phi = np.arctan2(Q, P)
    delta = np.arccos(np.clip(C / np.hypot(P, Q), -1.0, 1.0))
    model = np.radians(angles[:, 3])
    options = np.stack([phi + delta, phi - delta], axis=1)
    options += 2 * np.pi * np.round((model[:, None] - options) / (2 * np.pi))
    pick = np.argmin(np.abs(options - model[:, None]), axis=1)
    out = angles.copy()
    out[:, 3] = np.degrees(options[np.arange(len(angles)), pick])
    L_knee = rotation_matrices(out[:, 3:6])
    leg = np.einsum("mij,mj->mi", R_thigh, o1 + np.einsum("mij,j->mi", L_knee, o2))
    aim = reach / np.maximum(np.linalg.norm(reach, axis=1, keepdims=True), 1e-12)
    thigh = _smallest_rotation(leg / np.linalg.norm(leg, axis=1, keepdims=True), aim) @ R_thigh
    out[:, :3] = _nearest_turn(euler_zxy(np.swapaxes(R_pelvis, 1, 2) @ thigh), angles[:, :3])
    ankle_local = np.swapaxes(thigh @ L_knee, 1, 2) @ R_foot
    out[:, 6:] = _nearest_turn(euler_zxy(ankle_local), angles[:, 6:])
    return out


def leg_pose(angles: np.ndarray, R_pelvis: np.ndarray, hip: np.ndarray, skeleton: Skeleton,
             side: str) -> dict:
    """Forward kinematics of one leg from the hip: rotations and joint positions.

    Parameters
    ----------
    angles : ndarray, shape (m, 9)
        ``.z, .x, .y`` of ``<Side>UpperLeg``, ``<Side>LowerLeg``, ``<Side>Foot`` (deg).
    R_pelvis : ndarray, shape (m, 3, 3)
    hip : ndarray, shape (m, 3)
    skeleton : Skeleton
    side : {"Right", "Left"}

    Returns
    -------
    dict
        ``thigh``, ``shank``, ``foot`` (m, 3, 3) global rotations; ``knee``,
        ``ankle``, ``ball`` (m, 3) positions (the toe joint is the ball).
    """
    j = SEGMENTS.index(f"{side}UpperLeg")
    local = rotation_matrices(angles.reshape(len(angles), 3, 3))
    thigh = R_pelvis @ local[:, 0]
    shank = thigh @ local[:, 1]
    foot = shank @ local[:, 2]
    knee = hip + thigh @ skeleton.offsets[j + 1]
    ankle = knee + shank @ skeleton.offsets[j + 2]
    return {"thigh": thigh, "shank": shank, "foot": foot, "knee": knee, "ankle": ankle,
            "ball": ankle + foot @ skeleton.offsets[j + 3]}
