"""Step 1 of the method: foot strikes, toe-offs, the constant-speed part, the representative stride.

Foot strikes come from kinematics alone (no force plates), from the heel and
toe-tip landmarks of forward kinematics (:meth:`Skeleton.landmarks`), by one
of four methods (accuracy against force plates: ``docs/steps.md``):

``"heel-speed"`` (default)
    Touchdown is where the heel's forward speed over the ground has fallen
    a fraction :data:`STRIKE_FRACTION` (0.45, nearly halfway) of the way
    from the body's speed to the ground's.
    At Zeni's event (below) the heel moves with the pelvis; in stance it
    stands on the ground, which moves backwards relative to the body at the
    running speed (the belt speed on a treadmill, the root's speed over the
    ground overground).  The ground brakes the landing heel, and the middle
    of that braking, where its deceleration peaks, is the moment of contact:
    after each Zeni event, touchdown is the first instant at which the
    heel's forward velocity relative to the pelvis falls through
    ``-STRIKE_FRACTION * U(t)``, with ``U`` the ground's speed relative to
    the body (the root's forward speed averaged over one stride, plus the
    belt speed on a treadmill: given, or measured from the toe tips in
    stance, which move with the belt).  One first derivative of a landmark,
    no ground level: it works on treadmill and overground trials, BVH and
    ``.mot``, and on feet that float above ``y = 0``.
``"zeni"``
    Zeni, Richards & Higginson (2008), Gait & Posture 27:710-714: a foot
    strike is a maximum of the heel's forward position relative to the pelvis,
    along the running direction.  It needs no ground level and no
    derivative; in running it comes before touchdown while the swing leg
    retracts.
``"velocity"``
    A foot-velocity method in the family compared for running by Handsaker
    et al. (2016, J Biomech 49:4128-4133): windowed on each swing (from the
    apex of the foot's lowest point to shortly after it nears its stance
    height), touchdown is the first instant the downward velocity of the heel
    or of the toe tip (whichever comes first) falls below 10 % of its peak
    descent speed, i.e. the foot's fall is arrested by the ground.  It uses
    the vertical channel only.
``"contact"``
    Zeni's events shifted by one lag per trial and foot: the median, over the
    trial's strikes, of the time from Zeni's event to the onset of the
    ground-contact rise of the whole-body centre of mass's vertical
    acceleration (de Leva 1996 masses, :meth:`Skeleton.centre_of_mass`).  In
    flight that acceleration is -g; contact force lifts it, and the onset is
    where the tangent at the steepest point of the rise through -g/2 meets
    -g.  Where fewer than half of a foot's strikes show an onset after a
    flight (no flight phase, or motion that is not dynamically consistent)
    the lag is 0; when that holds for both feet the method reports ``"zeni"``.

**Toe-offs** (every method): after each strike, the foot leaves the ground
where its toe tip (the last point of the foot on the ground) first rises
above its lowest point of that stance by a clearance proportional to the
running speed, ``TOE_CLEARANCE_S * U`` (at least 5 mm).  The foot lifts off
with a speed that grows with the running speed, so a fixed height would be
crossed late at a jog and early at a sprint; a clearance proportional to
``U`` is crossed a similar time after lift-off at every speed.

Zeni's events are refined below the frame by a parabola through the peak
frame and its neighbours, threshold crossings by linear interpolation.  A
stride runs from one right foot strike to the next.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy.ndimage import uniform_filter1d
from scipy.signal import find_peaks

from ._cleaning import estimate_heading
from ..core._errors import DataError
from ._normalisation import normalise_stride
from ..core._skeleton import Skeleton, VARIABLES

__all__ = ["FootStrikes", "StrideAnalysis", "detect_foot_strikes", "analyse_strides",
           "STRIKE_METHODS", "STRIDE_CHOICES", "STRIKE_FRACTION", "TOE_CLEARANCE_S"]

STRIKE_METHODS: tuple[str, ...] = ("heel-speed", "contact", "zeni", "velocity")
#: How the representative stride is picked: closest to the median stride, or
#: in the middle of the running sequence (the paper's choice).
STRIDE_CHOICES: tuple[str, ...] = ("median", "middle")
#: ``"heel-speed"`` touchdown: the fraction of the way from the body's speed
#: to the ground's that the heel's speed over the ground has fallen.  Chosen
#: on a grid against the force plates of the 8 Hamner runners, checked
#: leave-one-runner-out (benchmarks/stride_agreement.py, docs/steps.md).
STRIKE_FRACTION = 0.45
#: Toe-off: the toe tip rises above its stance low by this time (s) times the
#: ground's speed relative to the body (8 ms: 2.8 cm at 3.5 m/s).  Chosen and
#: checked as :data:`STRIKE_FRACTION`.
TOE_CLEARANCE_S = 0.008
#: The smallest toe-off clearance (m), for slow or standing motion.
_MIN_CLEARANCE_M = 0.005
#: A toe tip below this percentile of its height is in stance (belt-speed estimate).
_STANCE_PERCENTILE = 30
#: Shortest time between two strikes of one foot (s): a stride at a sprint is ~0.55 s.
_MIN_STRIDE_S = 0.35
#: Longest running stride (s): a slow jog lasts ~0.8 s, a walk ~1.1 s.  Longer
#: means missed strikes, which the median rule below cannot see when every
#: "stride" is a missed one (e.g. 2 strikes found in a 7 s trial).
_MAX_STRIDE_S = 2.0
#: Steady strides must also last within this fraction of the median duration
#: (a missed strike makes a double-length "stride").
_DURATION_TOLERANCE = 0.25
#: Touchdown of the "velocity" method: the downward speed falls below this
#: fraction of its peak in the final descent of the swing.
_ARREST = 0.1
_ROT = np.array([not v.startswith("Pelvis.t") for v in VARIABLES])
#: Standard gravity (m/s^2): the centre of mass's vertical acceleration in flight.
_G = 9.80665
#: The contact rise ("contact") and the heel's braking ("heel-speed") are sought
#: this long (s) after each Zeni event.
_CONTACT_WINDOW_S = 0.2
#: Flight check before a contact onset (s).
_FLIGHT_S = 0.05


@dataclass(frozen=True)
class FootStrikes:
    """Foot strikes and toe-offs of both feet.

    Attributes
    ----------
    right_frames, left_frames : ndarray of int, shape (k,)
        Frame of each detected strike (for force plates: the sample).
    right_s, left_s : ndarray of float, shape (k,)
        Refined (sub-frame) strike times (s), on the motion's own clock.
    method : str
    source : str
    right_toe_offs_s, left_toe_offs_s : ndarray of float, shape (m,)
        Toe-off times (s); from kinematics, each after a strike of the same
        foot (from force plates also one before the first strike).
    """

    right_frames: np.ndarray
    left_frames: np.ndarray
    right_s: np.ndarray
    left_s: np.ndarray
    method: str
    source: str = ""
    right_toe_offs_s: np.ndarray = field(default_factory=lambda: np.empty(0))
    left_toe_offs_s: np.ndarray = field(default_factory=lambda: np.empty(0))

    def to_frame(self) -> pd.DataFrame:
        """Tidy table: ``side, event ("strike"/"toe_off"), frame, time_s`` sorted by time.

        ``frame`` is the strike's frame, missing (``<NA>``) for toe-offs.
        """
        parts = []
        for side, f, t, off in (("right", self.right_frames, self.right_s, self.right_toe_offs_s),
                                ("left", self.left_frames, self.left_s, self.left_toe_offs_s)):
            parts.append(pd.DataFrame({"side": side, "event": "strike",
                                       "frame": pd.array(f, dtype="Int64"), "time_s": t}))
            parts.append(pd.DataFrame({"side": side, "event": "toe_off",
                                       "frame": pd.array([pd.NA] * len(off), dtype="Int64"),
                                       "time_s": np.asarray(off, float)}))
        df = pd.concat(parts, ignore_index=True)
        return df.sort_values("time_s", kind="stable").reset_index(drop=True)

    def contact_time(self, side: str, strike_s: float) -> tuple[float, float]:
        """Toe-off after a strike, and the contact time (s); NaN when none is found.

        The toe-off counts when it comes before the foot's next strike.
        ``side`` is ``"right"`` or ``"left"``.
        """
        if side not in ("right", "left"):
            raise ValueError(f"side={side!r}; expected 'right' or 'left'")
        strikes = self.right_s if side == "right" else self.left_s
        offs = self.right_toe_offs_s if side == "right" else self.left_toe_offs_s
        later = strikes[strikes > strike_s + 1e-9]
        end = later.min() if len(later) else np.inf
        after = offs[(offs > strike_s) & (offs < end)]
        if not len(after):
            return float("nan"), float("nan")
        return float(after.min()), float(after.min() - strike_s)


def _skeleton_for(motion, height_m):
    if motion.skeleton is not None:
        return motion.skeleton
    if height_m is None:
        raise DataError("no skeleton in the motion and no height given; expected "
                        "height_m (body height in metres) to scale the canonical skeleton",
                        motion.source)
    return Skeleton.from_height(height_m)


def _refine(signal: np.ndarray, peaks: np.ndarray) -> np.ndarray:
    """Sub-frame peak positions (frames) by a parabola through each peak and its neighbours."""
    out = peaks.astype(float)
    inner = (peaks > 0) & (peaks < len(signal) - 1)
    p = peaks[inner]
    left, mid, right = signal[p - 1], signal[p], signal[p + 1]
    curvature = left - 2 * mid + right
    with np.errstate(divide="ignore", invalid="ignore"):
        delta = np.where(curvature < 0, 0.5 * (left - right) / curvature, 0.0)
    out[inner] = p + np.clip(delta, -0.5, 0.5)
    return out


def _zeni(landmarks, root, forward, fps):
    """Frames and refined frames of heel-forward maxima per side."""
    out = {}
    for side in ("Right", "Left"):
        rel = (landmarks[f"{side}Heel"] - root) @ forward
        spread = np.percentile(rel, 95) - np.percentile(rel, 5)
        peaks, _ = find_peaks(rel, prominence=max(0.3 * spread, 1e-6),
                              distance=max(1, int(_MIN_STRIDE_S * fps)))
        out[side] = (peaks, _refine(rel, peaks))
    return out


def _velocity(landmarks, fps):
    """Touchdown where the foot's downward velocity is arrested (heel or toe, first)."""
    out = {}
    for side in ("Right", "Left"):
        heights = [landmarks[f"{side}{p}"][:, 1] for p in ("Heel", "ToeTip")]
        low = np.minimum(*heights)
        floor, top = np.percentile(low, 5), np.percentile(low, 95)
        apexes, _ = find_peaks(low, prominence=max(0.3 * (top - floor), 1e-6),
                               distance=max(1, int(_MIN_STRIDE_S * fps)))
        velocity = [np.gradient(y) * fps for y in heights]
        grounds = [np.percentile(y, 5) for y in heights]
        frames, times = [], []
        for a in apexes:
            near = np.flatnonzero(low[a:] <= floor + 0.1 * (top - floor))
            if not len(near):
                continue
            stop = min(a + near[0] + int(0.1 * fps) + 1, len(low))
            found = []
            for y, v, ground in zip(heights, velocity, grounds):
                seg = v[a:stop]
                fastest = int(np.argmin(seg))
                threshold = _ARREST * seg[fastest]  # negative: a fraction of the peak descent
                # arrested near the ground, not a pause in the air (the toe of a
                # heel striker often stops falling a few cm up before the heel lands)
                after = np.flatnonzero((seg[fastest:] >= threshold)
                                       & (y[a + fastest:stop] <= ground + 0.05 * (top - floor)))
                if seg[fastest] < 0 and len(after):
                    k = a + fastest + after[0]
                    # linear interpolation of the threshold crossing between k-1 and k
                    frac = (threshold - v[k - 1]) / (v[k] - v[k - 1]) if v[k] != v[k - 1] else 1.0
                    found.append((k - 1 + frac, k))
            if found:
                t, k = min(found)
                # several apexes (e.g. small bumps while standing) can lead to one
                # touchdown: keep the first of strikes closer than a stride
                if not times or t - times[-1] >= _MIN_STRIDE_S * fps:
                    frames.append(k)
                    times.append(t)
        out[side] = (np.array(frames, int), np.array(times, float))
    return out


def _contact_onsets(accel: np.ndarray, events: np.ndarray, fps: float) -> np.ndarray:
    """Onset (frames) of the contact rise of the vertical COM acceleration after each event.

    The rise is the first upward crossing of -g/2 that stays above it for 3
    frames; its onset is where the tangent at the steepest step within 3
    frames of the crossing meets -g.  NaN where there is no such rise, or
    where the 0.05 s before the onset are not a flight (mean acceleration
    outside -1.5 g to -0.5 g): then the motion does not obey ballistic flight, e.g.
    hand-made or simulated kinematics, and its acceleration says nothing of
    contact.
    """
    out = np.full(len(events), np.nan)
    n = len(accel)
    for i, event in enumerate(events):
        start = max(int(np.floor(event)) + 1, 1)
        stop = min(int(event + _CONTACT_WINDOW_S * fps), n - 3)
        for k in range(start, stop):
            if accel[k - 1] < -_G / 2 <= accel[k] and (accel[k:k + 3] > -_G / 2).all():
                steps = range(max(k - 3, 0), min(k + 3, n - 1))
                j = max(steps, key=lambda q: accel[q + 1] - accel[q])
                slope = accel[j + 1] - accel[j]
                onset = j + (-_G - accel[j]) / slope if slope > 0 else np.nan
                before = accel[max(int(onset - _FLIGHT_S * fps), 0):int(onset)] \
                    if np.isfinite(onset) and onset >= 1 else np.empty(0)
                if len(before) and -1.5 * _G <= before.mean() <= -0.5 * _G:
                    out[i] = onset
                break
    return out


def _contact(skeleton, transforms, motion, zeni) -> tuple[dict, str]:
    """Zeni events shifted by each foot's median lag to the COM-acceleration onset."""
    fps = motion.fps
    height = skeleton.centre_of_mass(transforms=transforms)[:, 1]
    accel = np.gradient(np.gradient(height)) * fps * fps
    out, found_any = {}, False
    for side, (frames, refined) in zeni.items():
        lags = _contact_onsets(accel, refined, fps) - refined
        valid = np.isfinite(lags)
        # a trial whose strikes mostly lack a flight is not dynamically consistent
        usable = valid.sum() >= max(1, 0.5 * len(lags))
        lag = float(np.median(lags[valid])) if usable else 0.0
        found_any |= bool(usable)
        shifted = refined + lag
        keep = (shifted >= 0) & (shifted <= motion.n_frames - 1)
        out[side] = (np.rint(shifted[keep]).astype(int), shifted[keep])
    return out, ("contact" if found_any else "zeni")


def _ground_speed(landmarks, root, forward, fps, treadmill: bool, belt_m_s, stride_frames):
    """Speed (m/s) of the ground relative to the body at each frame, shape (n_frames,).

    The root's forward velocity averaged over one stride, plus the belt speed
    on a treadmill (given, or measured: in stance the toe tips move with the
    belt, so their forward velocity while low is minus the belt speed).
    """
    along = np.gradient(root @ forward) * fps
    body = uniform_filter1d(along, size=max(1, int(round(stride_frames))), mode="nearest")
    if not treadmill:
        return body
    if belt_m_s is None or not np.isfinite(belt_m_s):
        stance = []
        for side in ("Right", "Left"):
            tip = landmarks[f"{side}ToeTip"]
            low = tip[:, 1] <= np.percentile(tip[:, 1], _STANCE_PERCENTILE)
            stance.append((np.gradient(tip @ forward) * fps)[low])
        belt_m_s = -float(np.median(np.concatenate(stance)))
    return body + belt_m_s


def _heel_speed(landmarks, root, forward, fps, zeni, ground, fraction):
    """After each Zeni event, where the heel's relative velocity falls through -fraction*U."""
    out = {}
    for side, (_, refined) in zeni.items():
        rel = np.gradient((landmarks[f"{side}Heel"] - root) @ forward) * fps
        d = rel + fraction * ground  # > 0 before the crossing
        frames, times = [], []
        for e in refined:
            start = max(int(np.floor(e)) + 1, 1)
            stop = min(int(e + _CONTACT_WINDOW_S * fps) + 1, len(d))
            k = next((k for k in range(start, stop) if d[k - 1] > 0 >= d[k]), None)
            if k is None:
                continue
            t = k - 1 + d[k - 1] / (d[k - 1] - d[k])
            frames.append(int(np.rint(t)))
            times.append(t)
        out[side] = (np.array(frames, int), np.array(times, float))
    return out


def _toe_offs(landmarks, found, n_frames, clearance_s, ground):
    """Toe-off (refined frames) after each strike: the toe tip rises ``clearance_s * U`` above its stance low."""
    out = {}
    for side, (_, strikes) in found.items():
        tip = landmarks[f"{side}ToeTip"][:, 1]
        offs = []
        for i, s in enumerate(strikes):
            a = int(np.ceil(s))
            b = int(np.floor(strikes[i + 1])) if i + 1 < len(strikes) else n_frames - 1
            if b - a < 2:
                continue
            k = a + int(np.argmin(tip[a:b + 1]))
            level = tip[k] + max(clearance_s * abs(ground[k]), _MIN_CLEARANCE_M)
            j = next((j for j in range(k + 1, b + 1) if tip[j] >= level), None)
            if j is not None:
                offs.append(j - 1 + (level - tip[j - 1]) / (tip[j] - tip[j - 1]))
        out[side] = np.array(offs, float)
    return out


def detect_foot_strikes(motion, *, height_m: float | None = None, method: str = "heel-speed",
                        speed_m_s: float | None = None, strike_fraction: float = STRIKE_FRACTION,
                        toe_clearance_s: float = TOE_CLEARANCE_S) -> FootStrikes:
    """Foot strikes and toe-offs of both feet from kinematics alone.

    Parameters
    ----------
    motion : Motion
        The trial, ``values`` shape (n_frames, 72).
    height_m : float, optional
        Body height (m) to scale the canonical skeleton when the motion has none.
    method : {"heel-speed", "contact", "zeni", "velocity"}
        See the module docstring.  ``FootStrikes.method`` says which method
        gave the events (``"contact"`` falls back to ``"zeni"``).
    speed_m_s : float, optional
        Treadmill belt speed (m/s), part of the ground's speed relative to
        the body on a treadmill (no root travel); measured from the feet when
        omitted.  Ignored overground, where the ground stands still.
    strike_fraction : float
        ``"heel-speed"``: fraction in (0, 1) of the heel's braking from the
        body's speed to the ground's at which touchdown is placed
        (:data:`STRIKE_FRACTION`).
    toe_clearance_s : float
        Toe-off: rise of the toe tip above its stance low, as a time (s)
        times the ground's speed relative to the body (:data:`TOE_CLEARANCE_S`).

    Returns
    -------
    FootStrikes
    """
    if method not in STRIKE_METHODS:
        raise ValueError(f"method={method!r}; expected one of {STRIKE_METHODS}")
    if not 0 < strike_fraction < 1:
        raise ValueError(f"strike_fraction={strike_fraction!r}; expected a fraction in (0, 1)")
    if not 0 < toe_clearance_s < 0.1:
        raise ValueError(f"toe_clearance_s={toe_clearance_s!r}; expected seconds in (0, 0.1), "
                         f"e.g. {TOE_CLEARANCE_S}")
    skeleton = _skeleton_for(motion, height_m)
    if motion.n_frames < 5:
        raise DataError(f"trial has {motion.n_frames} frames; expected at least one stride "
                        "(two right foot strikes)", motion.source)
    transforms = skeleton.global_transforms(motion.values)
    landmarks = skeleton.landmarks(transforms=transforms)
    heading, how = estimate_heading(motion)
    h = np.radians(heading)
    forward = np.array([np.cos(h), 0.0, -np.sin(h)])
    root = transforms[1][:, 0]
    zeni = _zeni(landmarks, root, forward, motion.fps)
    stride = [np.diff(r) for _, r in zeni.values() if len(r) > 1]
    stride_frames = float(np.median(np.concatenate(stride))) if stride else motion.fps
    ground = _ground_speed(landmarks, root, forward, motion.fps, how != "root travel",
                           speed_m_s, stride_frames)
    if method == "velocity":
        found = _velocity(landmarks, motion.fps)
    elif method == "contact":
        found, method = _contact(skeleton, transforms, motion, zeni)
    elif method == "heel-speed":
        found = _heel_speed(landmarks, root, forward, motion.fps, zeni, ground, strike_fraction)
    else:
        found = zeni
    offs = _toe_offs(landmarks, found, motion.n_frames, toe_clearance_s, ground)
    dt, t0 = motion.frame_time, motion.start_time
    return FootStrikes(found["Right"][0], found["Left"][0], t0 + found["Right"][1] * dt,
                       t0 + found["Left"][1] * dt, method, motion.source,
                       t0 + offs["Right"] * dt, t0 + offs["Left"] * dt)


@dataclass(frozen=True)
class StrideAnalysis:
    """Step 1 result for one trial.

    Attributes
    ----------
    strikes : FootStrikes
    candidates : DataFrame
        One row per right-to-right stride: ``start_s, end_s, duration_s,
        speed_m_s, steady, distance_to_median, contact_time_s,
        toe_off_phase, left_strike_phase, left_toe_off_phase, chosen``.
        ``contact_time_s`` is the right foot's (strike to toe-off); the
        phases are times from the stride's start as fractions of its
        duration: the right toe-off and the left strike in the stride (in
        [0, 1)), and the left toe-off ending that left stance (it may pass
        1 when the left stance ends after the stride; the periodic cycle has
        it at the value minus 1); NaN where the event was not found.
    chosen : int
        Row of the representative stride in ``candidates``.
    steady_speed_m_s : float
        The trial's steady speed (measured, or the belt speed on a treadmill;
        NaN when a treadmill speed was not given).
    treadmill : bool
        The root does not travel (belt speed used, all strides speed-steady).
    stride : ndarray, shape (n_samples, 72)
        The chosen stride, time-normalised (:func:`normalise_stride`).
    stride_duration_s : float
    reason : str
        Why the winner won, in words.
    stride_choice : str
        How the winner was picked (:data:`STRIDE_CHOICES`).
    """

    strikes: FootStrikes
    candidates: pd.DataFrame
    chosen: int
    steady_speed_m_s: float
    treadmill: bool
    stride: np.ndarray
    stride_duration_s: float
    reason: str
    stride_choice: str = "median"

    def summary(self) -> str:
        """Readable report of the strikes, the candidates and the choice."""
        fmt = lambda a: ", ".join(f"{x:.3f}" for x in a) or "-"  # noqa: E731
        lines = [
            f"Stride analysis: {self.strikes.source or 'motion'} (method {self.strikes.method})",
            f"right foot strikes (s): {fmt(self.strikes.right_s)}",
            f"left foot strikes (s):  {fmt(self.strikes.left_s)}",
            f"right toe-offs (s):     {fmt(self.strikes.right_toe_offs_s)}",
            f"left toe-offs (s):      {fmt(self.strikes.left_toe_offs_s)}",
            f"steady speed: {self.steady_speed_m_s:.3f} m/s"
            + (" (treadmill belt speed)" if self.treadmill else " (root travel)"),
            self.candidates.to_string(float_format=lambda x: f"{x:.3f}"),
            f"chosen: stride {self.chosen}, duration {self.stride_duration_s:.3f} s",
            f"reason: {self.reason}",
        ]
        return "\n".join(lines)


def _root_xz(motion, t: np.ndarray, forward_xz: np.ndarray) -> np.ndarray:
    """Forward root position at times ``t`` (linear interpolation between frames)."""
    along = motion.values[:, [0, 2]] @ forward_xz
    return np.interp(t, motion.times, along)


def representative(strides: np.ndarray, mask: np.ndarray) -> tuple[int, np.ndarray]:
    """Index of the stride closest to the median stride, and every stride's distance.

    Parameters
    ----------
    strides : ndarray, shape (k, N, 72)
    mask : ndarray of bool, shape (72,)
        Variables compared (observed angles).

    Returns
    -------
    best : int
    distance : ndarray, shape (k,)
        RMS difference (deg) from the per-sample median over the masked variables.
    """
    median = np.median(strides[:, :, mask], axis=0)
    distance = np.sqrt(((strides[:, :, mask] - median) ** 2).mean(axis=(1, 2)))
    return int(np.argmin(distance)), distance


def _contact_phases(strikes: FootStrikes, t0: np.ndarray, t1: np.ndarray) -> pd.DataFrame:
    """Right contact time and the contact phases of each stride ``[t0, t1)``."""
    rows = []
    for a, b in zip(t0, t1):
        duration = b - a
        off, contact = strikes.contact_time("right", a)
        left = strikes.left_s[(strikes.left_s >= a) & (strikes.left_s < b)]
        left_strike = left.min() if len(left) else np.nan
        left_off = strikes.contact_time("left", left_strike)[0] if len(left) else np.nan
        rows.append({"contact_time_s": contact, "toe_off_phase": (off - a) / duration,
                     "left_strike_phase": (left_strike - a) / duration,
                     "left_toe_off_phase": (left_off - a) / duration})
    return pd.DataFrame(rows, columns=["contact_time_s", "toe_off_phase", "left_strike_phase",
                                       "left_toe_off_phase"], dtype=float)


def _middle(starts: np.ndarray, ends: np.ndarray, steady: np.ndarray) -> int:
    """The steady stride nearest the middle of the running sequence (the paper's choice)."""
    centre = 0.5 * (starts.min() + ends.max())
    idx = np.flatnonzero(steady)
    return int(idx[np.argmin(np.abs(0.5 * (starts[idx] + ends[idx]) - centre))])


def analyse_strides(motion, *, height_m: float | None = None, speed_m_s: float | None = None,
                    speed_tolerance: float = 0.1, n_samples: int = 50,
                    method: str = "heel-speed", stride_choice: str = "median") -> StrideAnalysis:
    """Foot strikes, steady strides and the most representative stride of a trial.

    Parameters
    ----------
    motion : Motion
        The trial (heading need not be aligned).
    height_m : float, optional
        Body height (m) when the motion carries no skeleton.
    speed_m_s : float, optional
        Treadmill belt speed; ignored when the root travels (overground).
    speed_tolerance : float
        A stride is steady when its speed is within this fraction of the
        steady speed (median speed of the middle half of the strides), and its
        duration within 25 % of the median duration.
    n_samples : int
        N of the normalised strides compared.
    method : str
        Foot-strike method (:func:`detect_foot_strikes`).
    stride_choice : {"median", "middle"}
        ``"median"`` (default): the steady stride closest to the per-sample
        median of the steady strides; ``"middle"``: the steady stride nearest
        the middle of the running sequence (first to last right foot strike),
        as the paper picks it.

    Returns
    -------
    StrideAnalysis
    """
    if not 0 < speed_tolerance < 1:
        raise ValueError(f"speed_tolerance={speed_tolerance!r}; expected a fraction in (0, 1)")
    if stride_choice not in STRIDE_CHOICES:
        raise ValueError(f"stride_choice={stride_choice!r}; expected one of {STRIDE_CHOICES}")
    strikes = detect_foot_strikes(motion, height_m=height_m, method=method, speed_m_s=speed_m_s)
    starts = strikes.right_s
    if len(starts) < 2:
        raise DataError(
            f"trial too short for one stride: found {len(starts)} right and "
            f"{len(strikes.left_s)} left foot strike(s) in "
            f"{motion.n_frames * motion.frame_time:.2f} s; expected at least two right foot strikes", motion.source)
    t0, t1 = starts[:-1], starts[1:]
    duration = t1 - t0
    heading, how = estimate_heading(motion)
    h = np.radians(heading)
    treadmill = how != "root travel"
    forward_xz = np.array([np.cos(h), -np.sin(h)])
    speed = (_root_xz(motion, t1, forward_xz) - _root_xz(motion, t0, forward_xz)) / duration
    n = len(t0)
    middle = slice(n // 4, n - n // 4) if n >= 4 else slice(0, n)
    regular = ((np.abs(duration / np.median(duration) - 1) <= _DURATION_TOLERANCE)
               & (duration <= _MAX_STRIDE_S))
    if treadmill:
        steady_speed = float(speed_m_s) if speed_m_s is not None else float("nan")
        steady = regular.copy()
        speed = np.full(n, steady_speed)
    else:
        steady_speed = float(np.median(speed[middle]))
        steady = regular & (np.abs(speed - steady_speed) <= speed_tolerance * abs(steady_speed))
    if not steady.any():
        raise DataError(
            f"no steady stride: {n} stride(s) with speeds {np.round(speed, 2).tolist()} m/s and "
            f"durations {np.round(duration, 3).tolist()} s; expected at least one within "
            f"{speed_tolerance:.0%} of the steady speed {steady_speed:.2f} m/s, within 25% of the "
            f"median duration and at most {_MAX_STRIDE_S:g} s (a longer one means missed foot "
            "strikes)", motion.source)
    idx = np.flatnonzero(steady)
    strides = np.stack([normalise_stride(motion, t0[i], t1[i], n_samples)[0] for i in idx])
    mask = _ROT & motion.observed
    best, dist = representative(strides, mask)
    if stride_choice == "middle":
        best = int(np.flatnonzero(idx == _middle(t0, t1, steady))[0])
    chosen = int(idx[best])
    distance = np.full(n, np.nan)
    distance[idx] = dist
    candidates = pd.concat([pd.DataFrame({
        "start_s": t0, "end_s": t1, "duration_s": duration, "speed_m_s": speed,
        "steady": steady, "distance_to_median": distance}), _contact_phases(strikes, t0, t1)],
        axis=1)
    candidates["chosen"] = np.arange(n) == chosen
    reason = _reason(candidates, chosen, steady_speed, speed_tolerance, treadmill, stride_choice)
    return StrideAnalysis(strikes, candidates, chosen, steady_speed, treadmill, strides[best],
                          float(duration[chosen]), reason, stride_choice)


def _reason(c: pd.DataFrame, chosen: int, v: float, tol: float, treadmill: bool,
            choice: str = "median") -> str:
    n_steady = int(c["steady"].sum())
    row = c.loc[chosen]
    if choice == "middle":
        text = (f"stride {chosen} ({row.start_s:.3f}-{row.end_s:.3f} s) is, of {n_steady} steady "
                f"stride(s), the nearest the middle of the running sequence (the paper's "
                f"choice; RMS {row.distance_to_median:.2f} deg from their median normalised "
                "stride)")
    else:
        text = (f"stride {chosen} ({row.start_s:.3f}-{row.end_s:.3f} s) is, of {n_steady} steady "
                f"stride(s), the closest to their median normalised stride (RMS "
                f"{row.distance_to_median:.2f} deg over the observed angles)")
    others = c[c["steady"] & ~c["chosen"]].sort_values("distance_to_median")
    if len(others) and choice == "median":
        text += (f"; runner-up stride {others.index[0]} at "
                 f"{others.iloc[0].distance_to_median:.2f} deg")
    dropped = len(c) - n_steady
    if treadmill:
        text += "; treadmill (no root travel): every regular stride counts as steady"
    else:
        text += f"; steady speed {v:.2f} m/s (median of the middle strides), tolerance {tol:.0%}"
    if dropped:
        text += f"; {dropped} stride(s) dropped as not steady"
    return text
