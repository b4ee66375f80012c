"""Plausibility checks on imported motion: units of time and angle, sampling.

A file can be well formed and still wrong in a way no parser notices: angles
in radians under a degrees label, times in milliseconds, a frame time of a
minute.  Each would pass silently into a plausible-looking but meaningless
observation, so the readers (:func:`biomotion.read_bvh`,
:func:`biomotion.read_mot`) call these checks and raise a
:class:`~biomotion.DataError` naming the file, the value and the fix.
"""

from __future__ import annotations

import numpy as np

from ..core._errors import DataError

__all__ = ["FRAME_TIME_RANGE_S"]

#: Accepted seconds per frame of motion capture: 1000 Hz to 1 Hz.
FRAME_TIME_RANGE_S: tuple[float, float] = (1e-3, 1.0)
#: Radians-as-degrees: every rotation lies within +-pi and some joint still
#: moves by at least this much (0.8 rad = 46 deg, less than a running knee's
#: range; in degrees it would be a body that barely moves, with every angle
#: under 3.2 deg).
_RADIAN_RANGE = 0.8


def check_frame_time(frame_time: float, source: str, location: str = "",
                     what: str = "frame time") -> None:
    """Raise when seconds per frame lie outside :data:`FRAME_TIME_RANGE_S`.

    Parameters
    ----------
    frame_time : float
        Seconds per frame (BVH ``Frame Time``, or the step of a ``time`` column).
    source, location : str
        File and place named in the error.
    what : str
        How the value is called in the message.

    Raises
    ------
    DataError
        With a hint when the value looks like milliseconds.
    """
    lo, hi = FRAME_TIME_RANGE_S
    # 1e-9 relative slack: 1/1000 written as 0.001 must pass
    if lo * (1 - 1e-9) <= frame_time <= hi * (1 + 1e-9):
        return
    hint = ""
    if hi < frame_time <= 1000 * hi:
        hint = (f"; this looks like milliseconds ({frame_time:g} ms = {frame_time / 1000:g} s, "
                f"{1000 / frame_time:.4g} Hz): give times in seconds")
    raise DataError(f"{what} {frame_time:.6g} s ({1 / frame_time:.4g} Hz); expected "
                    f"{lo:g}-{hi:g} s per frame (1000 Hz to 1 Hz){hint}", source, location)


def check_angle_units(angles: np.ndarray, names, source: str, *, declared: str = "degrees",
                      world=(), fix: str = "") -> None:
    """Raise when the angles' range contradicts their declared unit.

    Parameters
    ----------
    angles : ndarray, shape (n_frames, k)
        Measured rotations, converted to degrees from the declared unit
        (columns that are 0 in every frame, locked coordinates, are ignored).
    names : sequence of str, length k
        Column names, for the message.
    source : str
    declared : {"degrees", "radians"}
        The unit the file declared.
    world : sequence of str
        Columns that are world orientations rather than joint angles (the
        pelvis), left out of the full-turn test: a runner may turn round.
    fix : str
        How to correct the file, appended to the message.

    Raises
    ------
    DataError
        ``declared="degrees"``: every rotation lies within +-pi while one
        moves by at least 0.8 (radians read as degrees).
        ``declared="radians"``: a joint angle sweeps more than a full turn
        (360 deg) after conversion (degrees read as radians).
    """
    angles = np.asarray(angles, dtype=float)
    moving = np.any(angles != 0.0, axis=0)
    if not moving.any() or len(angles) < 2:
        return
    names = [n for n, m in zip(names, moving) if m]
    block = angles[:, moving]
    spread = np.ptp(block, axis=0)
    if declared == "degrees":
        biggest = float(np.abs(block).max())
        k = int(np.argmax(spread))
        if biggest <= np.pi and spread[k] >= _RADIAN_RANGE:
            raise DataError(
                f"the angles look like radians labelled as degrees: every rotation lies within "
                f"+-pi (largest |value| {biggest:.3f}) while {names[k]!r} moves by "
                f"{spread[k]:.3f}, which in degrees would be a body that barely moves; expected "
                f"degrees{fix}", source)
    elif declared == "radians":
        joints = [j for j, n in enumerate(names) if n not in set(world)]
        if not joints:
            return
        k = max(joints, key=lambda j: spread[j])
        if spread[k] > 360.0:
            raise DataError(
                f"the angles look like degrees labelled as radians: after conversion "
                f"{names[k]!r} sweeps {spread[k]:.0f} deg, more than a full turn, which no joint "
                f"does; expected radians{fix}", source)
    else:
        raise ValueError(f"declared={declared!r}; expected 'degrees' or 'radians'")
