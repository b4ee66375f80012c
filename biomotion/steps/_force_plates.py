"""Gait events from force plates: the ground truth for step 1.

A foot strike is the vertical ground reaction force of a foot rising through
a small threshold (20 N) after the foot has been unloaded for at least 50 ms;
a toe-off is the force falling through it before such an unloaded spell.  The
unloaded spell keeps noise around the threshold in stance (or a brief
unloading) from counting as an event.  :func:`event_errors` compares events
found in the kinematics with these.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..core._errors import DataError
from ._strides import FootStrikes

__all__ = ["force_plate_events", "event_errors", "FORCE_THRESHOLD_N", "UNLOADED_S"]

#: Vertical force (N) that separates a loaded foot from an unloaded one.
FORCE_THRESHOLD_N = 20.0
#: Shortest unloaded spell (s) between a toe-off and the next strike.
UNLOADED_S = 0.05


def _events(time: np.ndarray, force: np.ndarray, threshold: float, unloaded: float):
    """Strike times, strike samples and toe-off times of one foot."""
    loaded = force > threshold
    n = len(force)
    edges = np.flatnonzero(np.diff(loaded.astype(np.int8)))  # last sample before a change
    falls = [i for i in edges if loaded[i]]       # i loaded, i+1 unloaded
    rises = [i for i in edges if not loaded[i]]   # i unloaded, i+1 loaded

    def crossing(i):
        return time[i] + (force[i] - threshold) / (force[i] - force[i + 1]) * (time[i + 1] - time[i])

    # each unloaded spell runs from a fall (or the record's start) to a rise (or its end)
    starts = ([None] if not loaded[0] else []) + falls
    ends = rises + ([None] if not loaded[-1] else [])
    strikes, strike_samples, offs = [], [], []
    for a, b in zip(starts, ends):
        t_a = time[0] if a is None else crossing(a)
        t_b = time[-1] if b is None else crossing(b)
        if t_b - t_a < unloaded:
            continue
        if a is not None:
            offs.append(t_a)
        if b is not None and b + 1 < n:
            strikes.append(t_b)
            strike_samples.append(b + 1)
    return np.array(strikes), np.array(strike_samples, int), np.array(offs)


def force_plate_events(grf, *, threshold_n: float = FORCE_THRESHOLD_N,
                       unloaded_s: float = UNLOADED_S) -> FootStrikes:
    """Foot strikes and toe-offs of both feet from vertical ground reaction forces.

    Parameters
    ----------
    grf : GroundReactionForces
        From :func:`biomotion.read_grf`.
    threshold_n : float
        Vertical force (N) through which the events are found (default 20 N).
    unloaded_s : float
        The foot must be unloaded (force at or below the threshold) at least
        this long (s) before a strike and after a toe-off (default 0.05 s).

    Returns
    -------
    FootStrikes
        ``method="force-plate"``; times interpolated linearly between samples
        at the threshold; ``right_frames``/``left_frames`` are the first loaded
        sample of each strike.  Events whose unloaded spell is cut by the
        start or end of the record are not reported.

    Raises
    ------
    DataError
        Naming the file, when neither foot has a single strike or toe-off.
    """
    if not threshold_n > 0:
        raise ValueError(f"threshold_n={threshold_n!r}; expected a positive force in N, e.g. 20")
    if not unloaded_s > 0:
        raise ValueError(f"unloaded_s={unloaded_s!r}; expected a positive duration in s, e.g. 0.05")
    found = {side: _events(grf.time, getattr(grf, side)[:, 1], threshold_n, unloaded_s)
             for side in ("right", "left")}
    if not any(len(s) or len(o) for s, _, o in found.values()):
        peak = max(float(np.max(grf.right[:, 1])), float(np.max(grf.left[:, 1])))
        raise DataError(f"no contact: the vertical force never rises through {threshold_n:g} N "
                        f"after {unloaded_s * 1000:g} ms unloaded, nor falls through it (peak "
                        f"{peak:.1f} N); expected foot strikes (vertical force 'vy' in N)",
                        grf.source)
    (rs, rk, ro), (ls, lk, lo) = found["right"], found["left"]
    return FootStrikes(rk, lk, rs, ls, "force-plate", grf.source, ro, lo)


def event_errors(found: FootStrikes, truth: FootStrikes, *, max_gap_s: float = 0.1) -> pd.DataFrame:
    """Each true event and the nearest found event of the same kind and foot.

    Parameters
    ----------
    found, truth : FootStrikes
        E.g. :func:`biomotion.detect_foot_strikes` and :func:`force_plate_events`
        of the same trial (same clock).
    max_gap_s : float
        A found event further than this from a true event does not match it.

    Returns
    -------
    DataFrame
        ``side, event ("strike"/"toe_off"), truth_s, found_s, error_s``
        (found minus true; NaN where nothing matched), sorted by time.
    """
    rows = []
    for side in ("right", "left"):
        for event, f, t in (("strike", getattr(found, f"{side}_s"), getattr(truth, f"{side}_s")),
                            ("toe_off", getattr(found, f"{side}_toe_offs_s"),
                             getattr(truth, f"{side}_toe_offs_s"))):
            f = np.asarray(f, float)
            for true in np.asarray(t, float):
                near = f[np.argmin(np.abs(f - true))] if len(f) else np.nan
                ok = np.isfinite(near) and abs(near - true) <= max_gap_s
                rows.append({"side": side, "event": event, "truth_s": true,
                             "found_s": near if ok else np.nan,
                             "error_s": near - true if ok else np.nan})
    df = pd.DataFrame(rows, columns=["side", "event", "truth_s", "found_s", "error_s"])
    return df.sort_values("truth_s", kind="stable").reset_index(drop=True)
