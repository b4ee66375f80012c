"""Step 3 of the method: cleaning (angular offsets, heading, non-physiological angles).

(a) :func:`correct_offsets`: the paper removed "the difference between the
initial angle observed and the expected angle of the body segment" in the
standing posture.  The expected standing posture is the canonical rest pose
(all rotations 0), so the offsets are the mean angles over a standing
reference: a static trial, or the trial's own leading quiet-standing period.
(b) :func:`align_heading`: rotate the trial about the vertical so that
running is along ``+X``.
(c) :func:`check_range_of_motion`: flag angles outside joint ranges of motion
from a cited table (:func:`rom_table`); an observation with a violation is
rejected by the pipeline, never clipped.
"""

from __future__ import annotations

from types import MappingProxyType

import numpy as np
import pandas as pd
from scipy.ndimage import uniform_filter1d
from scipy.spatial.transform import Rotation

from ..core._errors import DataError
from ..core._skeleton import N_VARIABLES, ROTATION_AXES, VARIABLES

__all__ = [
    "correct_offsets", "find_standing_period", "estimate_heading", "align_heading",
    "check_range_of_motion", "rom_table", "ROM_LIMITS", "ROM_MARGIN_DEG",
]

#: Quiet standing: smoothed angular speed of every rotation below this (deg/s).
STILL_DEG_S = 20.0
#: Minimum standing period (s) accepted as a reference (docs/architecture.md).
MIN_STANDING_S = 0.5
#: Seconds dropped at the end of a detected standing period: motion starts
#: gradually, so the last "still" frames already carry some of it.
STANDING_TRIM_S = 0.2
#: Margin (deg) added on each side of the published ranges: they are passive
#: goniometric ranges, while running angles come from IK or inertial sensors
#: with their own axis definitions and soft-tissue error, and loaded
#: dorsiflexion in stance exceeds passive dorsiflexion.
ROM_MARGIN_DEG = 15.0

_ROT = np.array([not v.startswith("Pelvis.t") for v in VARIABLES])
_PELVIS_YAW = VARIABLES.index("Pelvis.y")
_PELVIS_ROT = slice(3, 6)


def _rotation_mask(observed) -> np.ndarray:
    mask = _ROT & np.asarray(observed, bool)
    mask[_PELVIS_YAW] = False  # facing direction: step 3b's job, not a sensor offset
    return mask


def find_standing_period(motion) -> tuple[int, int] | None:
    """Leading quiet-standing frames ``[0, stop)``, or ``None`` if shorter than 0.5 s.

    A frame is still while the angular speed of every observed rotation
    (smoothed over 0.1 s) stays below 20 deg/s; the last 0.2 s before motion
    starts are dropped.
    """
    rot = motion.values[:, _rotation_mask(motion.observed)]
    if rot.shape[1] == 0 or motion.n_frames < 3:
        return None
    width = max(1, int(round(0.1 / motion.frame_time)))
    smooth = uniform_filter1d(np.unwrap(rot, period=360.0, axis=0), width, axis=0, mode="nearest")
    speed = np.abs(np.diff(smooth, axis=0)).max(axis=1) / motion.frame_time
    moving = np.flatnonzero(speed >= STILL_DEG_S)
    onset = moving[0] if len(moving) else motion.n_frames
    stop = onset - int(round(STANDING_TRIM_S / motion.frame_time))
    if stop * motion.frame_time < MIN_STANDING_S:
        return None
    return 0, int(stop)


def correct_offsets(motion, *, reference=None, standing_s: float | None = None):
    """Subtract angular offsets measured in a standing reference posture.

    Parameters
    ----------
    motion : Motion
        The trial, ``values`` shape (n_frames, 72).
    reference : Motion, optional
        A static (standing) trial of the same subject: offsets are its mean angles.
    standing_s : float, optional
        Use the first ``standing_s`` seconds of the trial as the standing
        period instead of detecting it (:func:`find_standing_period`).

    Returns
    -------
    motion : Motion
        Corrected copy (rotations only; translations untouched).  Unchanged
        when there is neither a reference nor a standing period.
    offsets : Series, index VARIABLES (deg)
        Mean standing angle minus the rest pose (0) per variable; 0 where not
        corrected (translations, unobserved variables, ``Pelvis.y``: the
        facing direction is aligned by :func:`align_heading`).  Its ``name``
        says which reference was used, ``"none"`` when none.
    """
    mask = _rotation_mask(motion.observed)
    if reference is not None:
        standing, label = reference.values, f"static reference {reference.source or ''}".strip()
        mask &= np.asarray(reference.observed, bool)
    else:
        if standing_s is not None:
            stop = int(round(standing_s / motion.frame_time))
            if not (0 < stop <= motion.n_frames):
                raise DataError(f"standing_s={standing_s!r} s; expected a period within the "
                                f"trial (0-{motion.n_frames * motion.frame_time:.3f} s)",
                                motion.source)
            period = (0, stop)
        else:
            period = find_standing_period(motion)
        if period is None:
            return motion, pd.Series(np.zeros(N_VARIABLES), index=list(VARIABLES), name="none")
        standing = motion.values[period[0]:period[1]]
        begin, end = motion.start_time + np.array(period) * motion.frame_time
        label = f"standing {begin:.3f}-{end:.3f} s"
    offsets = np.zeros(N_VARIABLES)
    offsets[mask] = np.unwrap(standing[:, mask], period=360.0, axis=0).mean(axis=0)
    return (motion.with_values(motion.values - offsets),
            pd.Series(offsets, index=list(VARIABLES), name=label))


def estimate_heading(motion) -> tuple[float, str]:
    """Running direction as a rotation about ``+Y`` from ``+X`` (deg) and how it was found.

    A heading ``h`` means running along ``(cos h, 0, -sin h)``.  Overground
    (root travel >= 0.3 m/s): the least-squares horizontal velocity of the
    root.  Treadmill: the mean horizontal direction of the pelvis' forward axis.
    """
    if motion.is_overground():
        velocity = motion.travel_velocity()
        return float(np.degrees(np.arctan2(-velocity[1], velocity[0]))), "root travel"
    forward = Rotation.from_euler(ROTATION_AXES.upper(), motion.values[:, _PELVIS_ROT],
                                  degrees=True).apply([1.0, 0.0, 0.0])
    fx, fz = forward[:, 0].mean(), forward[:, 2].mean()
    return float(np.degrees(np.arctan2(-fz, fx))), "pelvis yaw"


def align_heading(motion):
    """Rotate the whole trial about the vertical so that running is along ``+X``.

    Parameters
    ----------
    motion : Motion

    Returns
    -------
    motion : Motion
        Root translation rotated about the world origin by ``-heading``; the
        pelvis orientation re-expressed as ``Ry(-heading) @ R`` in Z, X, Y
        Euler angles (unwrapped over time).  Joint angles are relative and unchanged.
    heading_deg : float
        The heading that was removed (see :func:`estimate_heading`).
    """
    heading, _ = estimate_heading(motion)
    turn = Rotation.from_euler("Y", -heading, degrees=True)
    values = np.array(motion.values)
    values[:, :3] = turn.apply(values[:, :3])
    pelvis = turn * Rotation.from_euler(ROTATION_AXES.upper(), values[:, _PELVIS_ROT],
                                        degrees=True)
    values[:, _PELVIS_ROT] = np.unwrap(pelvis.as_euler(ROTATION_AXES.upper(), degrees=True),
                                       period=360.0, axis=0)
    return motion.with_values(values), heading


# (segment, axis, low, high, joint, motion at low / high, basis).  Right side,
# canonical signs (docs/architecture.md); basis "AAOS" = American Academy of
# Orthopaedic Surgeons (1965) average ranges as tabulated in Norkin & White,
# Measurement of Joint Motion (appendix); "assumed" = no published value for
# this axis of our segment, a documented allowance.
_TABLE = (
    ("UpperLeg", "z", -30, 120, "hip", "extension / flexion", "AAOS"),
    ("UpperLeg", "x", -45, 30, "hip", "abduction / adduction", "AAOS"),
    ("UpperLeg", "y", -45, 45, "hip", "external / internal rotation", "AAOS"),
    ("LowerLeg", "z", -135, 0, "knee", "flexion / extension", "AAOS"),
    ("LowerLeg", "x", -10, 10, "knee", "valgus / varus", "assumed"),
    ("LowerLeg", "y", -30, 30, "knee", "external / internal rotation", "assumed"),
    ("Foot", "z", -50, 20, "ankle", "plantarflexion / dorsiflexion", "AAOS"),
    ("Foot", "x", -15, 35, "ankle", "eversion / inversion (subtalar)", "AAOS"),
    ("Foot", "y", -30, 30, "ankle", "abduction / adduction of the foot", "assumed"),
    ("Toe", "z", -45, 70, "mtp", "flexion / extension (first MTP)", "AAOS"),
    ("Toe", "x", -20, 20, "mtp", "frontal", "assumed"),
    ("Toe", "y", -20, 20, "mtp", "axial", "assumed"),
    ("Shoulder", "z", -30, 30, "shoulder girdle", "sagittal", "assumed"),
    ("Shoulder", "x", -30, 30, "shoulder girdle", "frontal", "assumed"),
    ("Shoulder", "y", -30, 30, "shoulder girdle", "axial", "assumed"),
    ("UpperArm", "z", -60, 180, "shoulder", "extension / flexion", "AAOS"),
    ("UpperArm", "x", -180, 45, "shoulder", "abduction / adduction", "AAOS (adduction assumed)"),
    ("UpperArm", "y", -90, 70, "shoulder", "external / internal rotation", "AAOS"),
    ("ForeArm", "z", 0, 150, "elbow", "extension / flexion", "AAOS"),
    ("ForeArm", "x", -10, 10, "elbow", "frontal (carrying angle)", "assumed"),
    ("ForeArm", "y", -80, 80, "forearm", "pronation / supination", "AAOS"),
    ("Hand", "z", -80, 80, "wrist", "flexion / extension (larger of 80, 70)", "AAOS"),
    ("Hand", "x", -30, 30, "wrist", "radial / ulnar deviation (larger of 20, 30)", "AAOS"),
    ("Hand", "y", -10, 10, "wrist", "axial", "assumed"),
)
_SPINE = (
    (("L5", "L3", "T12", "T8"), "thoracolumbar spine", (-80, 25), (-35, 35), (-45, 45)),
    (("Neck", "Head"), "cervical spine", (-45, 45), (-45, 45), (-60, 60)),
)


def rom_table(margin_deg: float = ROM_MARGIN_DEG) -> pd.DataFrame:
    """Joint range-of-motion limits in the canonical variables.

    Parameters
    ----------
    margin_deg : float
        Added on each side of the published range.

    Returns
    -------
    DataFrame
        One row per limited variable: ``variable, joint, motion, published_low,
        published_high, low, high, basis`` (deg).  Left ``.x``/``.y`` are the
        mirrored right ranges; spine rows apply the whole-region range to every
        level (our split of one published range over several segments is not
        published, so each level is only held to the total).  The pelvis is
        not a joint (world orientation): not limited.
    """
    rows = []
    for seg, axis, low, high, joint, motion, basis in _TABLE:
        for side in ("Right", "Left"):
            lo, hi, what = low, high, motion
            if side == "Left" and axis in "xy":  # mirrored: the motions swap ends too
                lo, hi, what = -high, -low, " / ".join(reversed(motion.split(" / ")))
            rows.append((f"{side}{seg}.{axis}", f"{side.lower()} {joint}", what, lo, hi, basis))
    for segs, joint, *ranges in _SPINE:
        for seg in segs:
            for axis, (lo, hi) in zip("zxy", ranges):
                what = {"z": "flexion / extension", "x": "lateral bending",
                        "y": "axial rotation"}[axis]
                rows.append((f"{seg}.{axis}", joint, what, lo, hi, "AAOS (whole region)"))
    df = pd.DataFrame(rows, columns=["variable", "joint", "motion", "published_low",
                                     "published_high", "basis"])
    df.insert(5, "low", df["published_low"] - margin_deg)
    df.insert(6, "high", df["published_high"] + margin_deg)
    order = {v: i for i, v in enumerate(VARIABLES)}
    return df.sort_values("variable", key=lambda s: s.map(order)).reset_index(drop=True)


#: ``variable -> (low, high)`` (deg) from :func:`rom_table` with the default margin.
ROM_LIMITS = MappingProxyType({
    r.variable: (float(r.low), float(r.high)) for r in rom_table().itertuples()
})
_JOINT = MappingProxyType(dict(zip(rom_table()["variable"], rom_table()["joint"])))


def check_range_of_motion(values, observed=None, *, limits=ROM_LIMITS, times=None) -> pd.DataFrame:
    """Angles outside the joint ranges of motion (never clipped).

    Parameters
    ----------
    values : array_like, shape (n_frames, 72)
        Canonical variables (deg for rotations).
    observed : array_like of bool, shape (72,), optional
        Only observed variables are checked (default all).
    limits : mapping of str to (float, float)
        ``variable -> (low, high)`` in degrees, default :data:`ROM_LIMITS`.
    times : array_like, shape (n_frames,), optional
        Frame times (s) for the ``time_s`` column (NaN when not given).

    Returns
    -------
    DataFrame
        One row per violating frame and variable: ``variable, joint, frame,
        time_s, value, low, high``; empty when all angles are in range.
    """
    values = np.asarray(values, dtype=float)
    if values.ndim != 2 or values.shape[1] != N_VARIABLES:
        raise ValueError(f"values have shape {values.shape}; expected (n_frames, {N_VARIABLES})")
    observed = np.ones(N_VARIABLES, bool) if observed is None else np.asarray(observed, bool)
    times = np.full(len(values), np.nan) if times is None else np.asarray(times, dtype=float)
    rows = []
    for name, (low, high) in limits.items():
        j = VARIABLES.index(name)
        if not observed[j]:
            continue
        bad = np.flatnonzero(~((values[:, j] >= low) & (values[:, j] <= high)))
        rows += [(name, _JOINT.get(name, name.split(".")[0]), int(f), float(times[f]),
                  float(values[f, j]), float(low), float(high)) for f in bad]
    df = pd.DataFrame(rows, columns=["variable", "joint", "frame", "time_s", "value", "low",
                                     "high"])
    return df.sort_values(["frame", "variable"], kind="stable").reset_index(drop=True)

