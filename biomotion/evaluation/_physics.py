"""Does a motion obey the ground?  Contact, slide, floor and flight, measured per stance.

:func:`contact_report` reads only positions: the heel, ball and toe tip of
each foot and the whole-body centre of mass, from a :class:`Motion` (the
project's forward kinematics) or from any other reader's (e.g. pybvh's
forward kinematics of a written BVH file, as ``benchmarks/bench_physics.py``
does), so the figures need not trust the code that made the motion.

A foot is **in contact** while its lowest point is within ``contact_tol_m``
of the floor; a **stance** is a run of contact frames, from touchdown to
toe-off, and **flight** is any frame with neither foot in contact.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..core._ground import _FOOT_POINTS, GRAVITY, _runs, foot_points
from ..core._motion import Motion
from ..core._skeleton import Skeleton

__all__ = ["contact_report", "CONTACT_REPORT_COLUMNS", "FOOT_LANDMARKS"]

#: Points read for each foot (prefixed ``Right``/``Left``), plus ``"COM"``.
FOOT_LANDMARKS: tuple[str, ...] = _FOOT_POINTS  # the points core._ground.foot_points builds
#: Columns of :func:`contact_report`, in order.
CONTACT_REPORT_COLUMNS: tuple[str, ...] = (
    "side", "kind", "touchdown_s", "toe_off_s", "contact_time_s", "stride_s", "duty_factor",
    "flight_fraction", "slide_m_s", "slide_fraction", "floor_mid_m", "lowest_m",
    "flight_com_acc_m_s2", "flight_com_acc_g", "flight_speed_ratio",
)


def _points_of(source, frame_time, height_m):
    if isinstance(source, Motion):
        skeleton = source.skeleton or (Skeleton.from_height(height_m) if height_m else None)
        if skeleton is None:
            raise ValueError("the motion carries no skeleton; pass height_m (m) to scale one")
        transforms = skeleton.global_transforms(source.values)
        points = foot_points(skeleton, transforms)
        points["COM"] = skeleton.centre_of_mass(transforms=transforms)
        return points, source.frame_time
    needed = [f"{side}{p}" for side in ("Right", "Left") for p in FOOT_LANDMARKS] + ["COM"]
    missing = [k for k in needed if k not in source]
    if missing:
        raise ValueError(f"points lack {missing}; expected a Motion or a mapping with "
                         f"{needed} (arrays of shape (n_frames, 3), metres)")
    if frame_time is None or not (np.isfinite(frame_time) and frame_time > 0):
        raise ValueError(f"frame_time={frame_time!r}; expected the seconds between frames "
                         "when points are given")
    points = {k: np.asarray(source[k], dtype=float) for k in needed}
    n = {v.shape for v in points.values()}
    if len(n) != 1 or next(iter(n))[1:] != (3,):
        raise ValueError(f"point arrays have shapes {sorted(n)}; expected one (n_frames, 3)")
    return points, float(frame_time)


def contact_report(source, *, frame_time: float | None = None, height_m: float | None = None,
                   floor_m: float = 0.0, contact_tol_m: float = 0.002,
                   min_stance_s: float = 0.06,
                   mid_stance: tuple[float, float] = (0.25, 0.75)) -> pd.DataFrame:
    """Per stance: contact time, slide, floor clearance, flight and its ballistics.

    Parameters
    ----------
    source : Motion or mapping
        A motion (its skeleton, or one scaled to ``height_m``), or positions
        (m, shape (n_frames, 3), +Y up) named ``RightHeel``, ``RightBall``,
        ``RightToeTip``, ``LeftHeel``, ``LeftBall``, ``LeftToeTip`` and
        ``COM`` (:data:`FOOT_LANDMARKS`).
    frame_time : float
        Seconds between frames (with positions; a Motion has its own).
    height_m : float, optional
        Body height for a motion without a skeleton.
    floor_m : float
        Floor height (m).
    contact_tol_m : float
        A foot is in contact while its lowest point is at most this far above
        the floor (default 2 mm).
    min_stance_s : float
        Contacts shorter than this (default 60 ms; running stances last 0.2-0.35
        s) are touches, e.g. a swing foot's toe grazing the floor: reported
        as rows of kind ``"touch"``, never counted as stances.
    mid_stance : (float, float)
        The part of each contact (fractions of its frames) over which slide and
        floor clearance are averaged.

    Returns
    -------
    DataFrame
        One row per complete contact (one that starts and ends inside the
        motion), columns :data:`CONTACT_REPORT_COLUMNS`:

        - ``side`` ("right"/"left"), ``kind`` ("stance" or "touch", see
          ``min_stance_s``; the stride, flight and acceleration columns are
          NaN for touches), ``touchdown_s``, ``toe_off_s`` (first and last
          contact frame), ``contact_time_s`` (contact frames x frame time);
        - ``stride_s`` (to the same foot's next stance; NaN for the last
          stance of a foot), ``duty_factor`` = contact / stride,
          ``flight_fraction``: share of that stride with neither foot in contact;
        - ``slide_m_s``: horizontal speed of the foot's contact point,
          averaged over the frame-to-frame steps of mid-stance: over each
          step, the displacement of the point (heel, ball or toe tip) that is
          lowest at its end, the point a rolling foot bears its weight on;
          ``slide_fraction``: the same over the motion's mean forward speed
          (net horizontal travel of the centre of mass / duration);
        - ``floor_mid_m``: height of the foot's lowest point above the floor,
          averaged over mid-stance; ``lowest_m``: the lowest point of either
          foot from this touchdown to the next stance of either foot;
        - ``flight_com_acc_m_s2``: vertical acceleration of the centre of mass
          in the flight after this stance (twice the leading coefficient of a
          least-squares parabola through its flight frames; NaN when the
          flight has fewer than 4 frames), ``flight_com_acc_g`` the same over
          -g (1 = ballistic);
        - ``flight_speed_ratio``: horizontal speed of the centre of mass over
          that flight divided by its mean over the stance before it (real
          running: about 1).

    Raises
    ------
    ValueError
        Missing points, inconsistent shapes, or no frame time.
    """
    points, dt = _points_of(source, frame_time, height_m)
    com = points["COM"]
    n = len(com)
    t = np.arange(n) * dt
    feet = {side: np.stack([points[side + p] for p in FOOT_LANDMARKS], axis=1)
            for side in ("Right", "Left")}
    low_idx = {s: np.argmin(f[:, :, 1], axis=1) for s, f in feet.items()}
    low = {s: f[np.arange(n), low_idx[s], 1] - floor_m for s, f in feet.items()}
    contact = {s: low[s] <= contact_tol_m for s in feet}
    airborne = ~(contact["Right"] | contact["Left"])
    duration = max(t[-1], dt)
    speed = float(np.hypot(*(com[-1, [0, 2]] - com[0, [0, 2]])) / duration)
    lowest_any = np.minimum(low["Right"], low["Left"])
    runs = {side: [(a, b, (b - a) * dt >= min_stance_s) for a, b in _runs(contact[side])
                   if a > 0 and b < n] for side in feet}
    stance_starts = sorted(a for side in feet for a, _, st in runs[side] if st)
    rows = []
    for side, f in feet.items():
        # the contact point's velocity over each frame-to-frame step: the point lowest at
        # the end of the step (a rolling foot bears its weight on it), forward differences
        pivot = np.append(low_idx[side][1:], low_idx[side][-1])
        ahead = np.vstack([f[1:], f[-1:]])
        vel = (ahead[np.arange(n), pivot] - f[np.arange(n), pivot]) / dt  # (n, 3)
        stances = [a for a, _, st in runs[side] if st]
        for a, b, is_stance in runs[side]:
            m = b - a
            lo = a + int(np.floor(mid_stance[0] * m))
            hi = max(lo + 1, a + int(np.ceil(mid_stance[1] * m)))
            mid = np.arange(lo, hi)
            steps = mid[mid < b - 1]  # steps that end inside the contact
            v = vel[steps if len(steps) else mid]
            slide = float(np.mean(np.hypot(v[:, 0], v[:, 2])))
            later = [i for i in stance_starts if i > a]
            end = later[0] if later else n
            row = {"side": side.lower(), "kind": "stance" if is_stance else "touch",
                   "touchdown_s": t[a], "toe_off_s": t[b - 1], "contact_time_s": m * dt,
                   "slide_m_s": slide, "slide_fraction": slide / speed if speed > 0 else np.nan,
                   "floor_mid_m": float(np.mean(low[side][mid])),
                   "lowest_m": float(lowest_any[a:end].min())}
            if is_stance:
                nxt = next((i for i in stances if i > a), None)
                stride = (nxt - a) * dt if nxt is not None else np.nan
                row.update(stride_s=stride,
                           duty_factor=m * dt / stride if nxt is not None else np.nan,
                           flight_fraction=(float(airborne[a:nxt].sum() * dt / stride)
                                            if nxt is not None else np.nan))
                # the flight after this stance: airborne frames up to the next stance
                fl = np.arange(b, end)
                fl = fl[airborne[fl]]
                if len(fl) >= 4:
                    acc = float(2.0 * np.polyfit(t[fl], com[fl, 1], 2)[0])
                    v_fl = np.hypot(*np.polyfit(t[fl], com[fl][:, [0, 2]], 1)[0])
                    d = com[b - 1, [0, 2]] - com[a, [0, 2]]
                    v_st = np.hypot(*d) / max((b - 1 - a) * dt, dt)
                    row.update(flight_com_acc_m_s2=acc, flight_com_acc_g=-acc / GRAVITY,
                               flight_speed_ratio=float(v_fl / v_st) if v_st > 0 else np.nan)
            rows.append(row)
    df = pd.DataFrame(rows, columns=list(CONTACT_REPORT_COLUMNS))
    return df.sort_values("touchdown_s", kind="stable").reset_index(drop=True)
