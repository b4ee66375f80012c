"""Does a motion obey the ground, and how far did that move it from the model?

:func:`contact_report` reads only positions: the heel, ball and toe tip of
each foot and the whole-body centre of mass, from a :class:`Motion` (the
project's forward kinematics) or from any other reader's (e.g. pybvh's
forward kinematics of a written BVH file, as ``benchmarks/bench_physics.py``
does), so the figures need not trust the code that made the motion.

A foot is **in contact** while its lowest point is within ``contact_tol_m``
of the floor; a **stance** is a run of contact frames, from touchdown to
toe-off, and **flight** is any frame with neither foot in contact.

:func:`joint_corrections` says what holding the feet on the floor cost: per
leg angle, the RMS and largest change of a written motion from the model's
own curves (``Cycle.to_motion(root="model")``, the same frames untouched).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..core._foot_lock import LEG_VARIABLES
from ..core._ground import _FOOT_POINTS, GRAVITY, _runs, foot_points
from ..core._motion import Motion
from ..core._names import variable_name
from ..core._skeleton import SEGMENTS, VARIABLES, Skeleton

__all__ = ["contact_report", "body_report", "joint_corrections", "CONTACT_REPORT_COLUMNS",
           "BODY_REPORT_COLUMNS", "FOOT_LANDMARKS"]

#: Points read for each foot (prefixed ``Right``/``Left``), plus ``"COM"``.
FOOT_LANDMARKS: tuple[str, ...] = _FOOT_POINTS  # the points core._ground.foot_points builds
#: Columns of :func:`contact_report`, in order.
CONTACT_REPORT_COLUMNS: tuple[str, ...] = (
    "side", "kind", "touchdown_s", "toe_off_s", "contact_time_s", "stride_s", "duty_factor",
    "flight_fraction", "slide_m_s", "slide_fraction", "floor_mid_m", "lowest_m",
    "flight_com_acc_m_s2", "flight_com_acc_g", "flight_speed_ratio",
    "hip_change_deg", "knee_change_deg", "ankle_change_deg",
)
#: Columns of :func:`body_report`, in order.
BODY_REPORT_COLUMNS: tuple[str, ...] = (
    "start_s", "end_s", "speed_m_s", "speed_min_ratio", "speed_max_ratio", "sway_m",
    "vertical_range_m", "step_width_m",
)
#: The joints of a leg whose change from the model :func:`contact_report` gives per stance.
_STANCE_JOINTS = {"hip": "UpperLeg", "knee": "LowerLeg", "ankle": "Foot"}


def _points_of(source, frame_time, height_m, joints=()):
    """Foot points, the centre of mass and the named ``joints`` (n, 3) of a motion or mapping."""
    if isinstance(source, Motion):
        skeleton = source.skeleton or (Skeleton.from_height(height_m) if height_m else None)
        if skeleton is None:
            raise ValueError("the motion carries no skeleton; pass height_m (m) to scale one")
        transforms = skeleton.global_transforms(source.values)
        points = foot_points(skeleton, transforms)
        points["COM"] = skeleton.centre_of_mass(transforms=transforms)
        for name in joints:
            points[name] = transforms[1][:, SEGMENTS.index(name)]
        return points, source.frame_time
    needed = [f"{side}{p}" for side in ("Right", "Left") for p in FOOT_LANDMARKS] + ["COM",
                                                                                   *joints]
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
                   mid_stance: tuple[float, float] = (0.25, 0.75),
                   model=None, angles=None) -> pd.DataFrame:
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
    model : Motion or ndarray, shape (n_frames, 72), optional
        The model's own curves at the same frames (e.g.
        ``cycle.to_motion(root="model")``): each stance then reports how far
        its leg's hip, knee and ankle angles were moved from them.
    angles : ndarray, shape (n_frames, 72), optional
        The motion's angles when ``source`` is positions (a Motion has its own).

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
          running: about 1);
        - ``hip_change_deg``, ``knee_change_deg``, ``ankle_change_deg``: with
          ``model``, the largest change of the stance leg's joint angles (any
          axis, any frame of the contact) from the model's curves; NaN without.

    Raises
    ------
    ValueError
        Missing points, inconsistent shapes, or no frame time.
    """
    points, dt = _points_of(source, frame_time, height_m)
    com = points["COM"]
    n = len(com)
    change = None if model is None else _angle_change(source, model, angles, n)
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
            if change is not None:
                for joint, seg in _STANCE_JOINTS.items():
                    j = VARIABLES.index(f"{side}{seg}.z")
                    row[f"{joint}_change_deg"] = float(change[a:b, j:j + 3].max())
            rows.append(row)
    df = pd.DataFrame(rows, columns=list(CONTACT_REPORT_COLUMNS))
    return df.sort_values("touchdown_s", kind="stable").reset_index(drop=True)


def _angle_change(source, model, angles, n: int) -> np.ndarray:
    """|written - model| per frame and variable (n, 72), with the shapes checked."""
    written = source.values if isinstance(source, Motion) else angles
    if written is None:
        raise ValueError("model given with positions but no angles; pass angles= (the "
                         "motion's (n_frames, 72) values) or a Motion")
    written = np.asarray(written, dtype=float)
    reference = np.asarray(model.values if isinstance(model, Motion) else model, dtype=float)
    if written.shape != (n, len(VARIABLES)) or reference.shape != written.shape:
        raise ValueError(f"angles {written.shape} and model {reference.shape}; expected "
                         f"({n}, {len(VARIABLES)}), the motion's frames")
    return np.abs(written - reference)


def joint_corrections(motion, model, variables=LEG_VARIABLES) -> pd.DataFrame:
    """How far a written motion's angles are from the model's own curves, per variable.

    Parameters
    ----------
    motion : Motion or ndarray, shape (n_frames, 72)
        The motion as written (e.g. ``cycle.to_motion()``, or a BVH file's
        angles read back by another reader).
    model : Motion or ndarray, shape (n_frames, 72)
        The model's curves at the same frames (``cycle.to_motion(root="model")``).
    variables : sequence of str
        The angles compared (default: hip, knee, ankle and toes of both legs,
        the ones the foot locking changes).

    Returns
    -------
    DataFrame
        One row per variable: ``variable``, ``name`` (e.g. "Right knee
        flexion/extension"), ``rms_deg`` and ``max_deg`` (RMS and largest
        absolute change over the frames).

    Raises
    ------
    ValueError
        Unknown variables, or the two motions' shapes differ.
    """
    a = np.asarray(motion.values if isinstance(motion, Motion) else motion, dtype=float)
    b = np.asarray(model.values if isinstance(model, Motion) else model, dtype=float)
    if a.ndim != 2 or a.shape != b.shape or a.shape[1] != len(VARIABLES):
        raise ValueError(f"motion {a.shape} and model {b.shape}; expected the same "
                         f"(n_frames, {len(VARIABLES)}) frames")
    unknown = [v for v in variables if v not in VARIABLES]
    if unknown:
        raise ValueError(f"unknown variables {unknown}; expected names of biomotion.VARIABLES")
    cols = [VARIABLES.index(v) for v in variables]
    d = a[:, cols] - b[:, cols]
    return pd.DataFrame({"variable": list(variables),
                         "name": [variable_name(v) for v in variables],
                         "rms_deg": np.sqrt(np.mean(d ** 2, axis=0)),
                         "max_deg": np.abs(d).max(axis=0)})


def body_report(source, *, frame_time: float | None = None, height_m: float | None = None,
                stances=None, cutoff_hz: float = 10.0) -> pd.DataFrame:
    """Per stride: how the pelvis moves (surge, sway, bob) and how wide the steps are.

    Parameters
    ----------
    source : Motion or mapping
        As for :func:`contact_report`, the mapping with a ``"Pelvis"`` point too
        (the root joint, e.g. pybvh's).
    frame_time, height_m
        As for :func:`contact_report`.
    stances : mapping, optional
        ``{"right": [(touchdown_s, toe_off_s), ...], "left": [...]}`` (s, the
        motion's clock from its first frame), e.g. force-plate events; default:
        the stances of :func:`contact_report` of ``source``.
    cutoff_hz : float
        The forward speed is the pelvis' forward position, low-passed by a
        zero-lag 4th-order Butterworth filter at this frequency (the usual
        treatment of measured kinematics), then differentiated.

    Returns
    -------
    DataFrame
        One row per stride, right touchdown to the next, columns
        :data:`BODY_REPORT_COLUMNS`: ``start_s``, ``end_s``; ``speed_m_s``, the
        pelvis' mean ground speed (net travel over time), and
        ``speed_min_ratio``, ``speed_max_ratio``, its lowest and highest
        forward speed over the stride divided by that mean; ``sway_m`` and
        ``vertical_range_m``, the range of its lateral and vertical position
        (lateral: across the stride's net travel); ``step_width_m``, the
        lateral distance between the ball (toe joint) of the right foot in its
        stance and the left foot in the next (mean positions; NaN without one).
    """
    from scipy.signal import butter, filtfilt  # noqa: PLC0415

    points, dt = _points_of(source, frame_time, height_m, joints=("Pelvis",))
    if stances is None:
        report = contact_report(points, frame_time=dt)
        report = report[report.kind == "stance"]
        stances = {side: list(zip(report[report.side == side].touchdown_s,
                                  report[report.side == side].toe_off_s))
                   for side in ("right", "left")}
    pelvis = points["Pelvis"]
    n = len(pelvis)
    b, a = butter(4, cutoff_hz * 2 * dt)
    rows = []
    right = sorted(stances.get("right", []))
    for (t0, off), (t1, _) in zip(right[:-1], right[1:]):
        i0, i1 = int(round(t0 / dt)), int(round(t1 / dt))
        if i0 < 0 or i1 >= n or i1 - i0 < 4:
            continue
        travel = pelvis[i1, [0, 2]] - pelvis[i0, [0, 2]]
        forward = travel / max(np.hypot(*travel), 1e-12)
        side = np.array([-forward[1], forward[0]])  # horizontal, across the travel
        along = pelvis[:, [0, 2]] @ forward
        speed = np.gradient(filtfilt(b, a, along) if n > 3 * max(len(a), len(b)) else along, dt)
        mean = np.hypot(*travel) / (t1 - t0)
        lateral = pelvis[i0:i1 + 1, [0, 2]] @ side
        rows.append({"start_s": t0, "end_s": t1, "speed_m_s": mean,
                     "speed_min_ratio": speed[i0:i1 + 1].min() / mean,
                     "speed_max_ratio": speed[i0:i1 + 1].max() / mean,
                     "sway_m": float(np.ptp(lateral)),
                     "vertical_range_m": float(np.ptp(pelvis[i0:i1 + 1, 1])),
                     "step_width_m": _step_width(points, stances, t0, off, t1, dt, side)})
    return pd.DataFrame(rows, columns=list(BODY_REPORT_COLUMNS))


def _step_width(points, stances, t0, off, t1, dt, side) -> float:
    """Lateral distance (m) between the right ball in the stance at ``t0`` and the left ball
    in the first left stance starting before ``t1``."""
    left = [s for s in stances.get("left", []) if t0 < s[0] < t1]
    if not left:
        return np.nan

    def mean_ball(name, a, b):
        i, j = int(round(a / dt)), int(round(b / dt)) + 1
        return points[name][i:j, [0, 2]].mean(axis=0) @ side

    return float(abs(mean_ball("RightBall", t0, off) - mean_ball("LeftBall", *left[0])))
