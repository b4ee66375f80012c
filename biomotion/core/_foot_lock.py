"""Feet locked on the floor by leg inverse kinematics, under the model's own pelvis path.

What animators and motion-capture cleanup tools do to a motion whose feet
skate: keep the body's path and move the legs to the planted feet, not the
other way round.  :func:`lock_feet` takes poses whose root translation is the
path the model learned from real runners, the contact of each foot, and:

1. **the pelvis path** is made consistent with the floor and with flight.
   Vertically, in stance, the root moves only as far as the floor needs: up
   where the stance foot's heel or ball would go through it, down where
   nothing of the foot would reach it (a toe tip the rigid foot points into
   the floor bends instead, :func:`~biomotion.core._ground.bent_toe`); in
   each flight the whole-body centre of mass (de Leva 1996) follows the
   parabola of ``-g`` between its take-off and touchdown heights.
   Horizontally the centre of mass moves at a constant velocity in each
   flight (the least-squares line through the model's path), and the stance
   between two flights takes a cubic Hermite correction that joins those
   lines in position and velocity, so the path stays smooth;
2. **each stance foot is locked**: its ankle target rolls the foot's own
   orientation (the model's) on the floor without slip about its lowest point
   (heel, ball, then the bent toe's tip), at the place on the floor nearest,
   in least squares over the stance, to where the model puts the foot; a leg
   inverse-kinematics solve (:func:`biomotion.core._leg_ik.solve_leg`) moves
   hip and knee to reach it, and the ankle keeps the foot's orientation;
3. **the corrections blend** in over ``blend_s`` before touchdown and out over
   ``blend_s`` after toe-off (a smoothstep, no pop); a swing foot whose heel or
   ball would come near the floor is lifted clear of it;
4. the legs' changed mass distribution moves the centre of mass a little, so
   steps 1-3 run again with it (``iterations``).

The contact is the caller's: the written motion's stances are exactly those
(its feet are on the floor from touchdown to toe-off and off it otherwise).
:func:`lock_cycle` does this for one periodic stride played as a timed
motion: the function any motion writer calls (``Cycle.to_motion``, the
simulated lab on whole trials through :func:`lock_feet`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline

from ._ground import (_FOOT_POINTS, GRAVITY, ContactPhases, _runs, bent_toe, foot_points,
                      toe_tip_vectors)
from ._leg_ik import leg_lengths, leg_pose, solve_leg
from ._skeleton import SEGMENTS, VARIABLES, Skeleton

__all__ = ["lock_feet", "lock_cycle", "cycle_sampler", "LockedStride", "LEG_VARIABLES"]

#: Corrections blend in before touchdown and out after toe-off over this time (s).
BLEND_S = 0.08
#: A swing foot's heel and ball stay at least ``CLEARANCE_M_S`` x (time from contact), up to
#: ``CLEARANCE_M``, above the floor.
CLEARANCE_M_S, CLEARANCE_M = 0.4, 0.003
#: The pelvis moves at most this far (m) up or down from the model's path to let the stance
#: legs hold their feet; beyond, a knee bends more, or a foot that cannot be reached
#: leaves the floor where it is.
PELVIS_ROOM_M = 0.02
#: A stance foot the legs cannot hold within this height (m) of the floor has left it.
LEAVE_M = 0.002
#: A flight's horizontal velocity is the model's over the flight and this margin either side (s).
FLIGHT_MARGIN_S = 0.05
#: A stance knee bends or straightens at most this much from the model's to hold its foot;
#: beyond, the pelvis moves up or down (deg).
KNEE_BAND_DEG = 2.0
_SIDES = ("Right", "Left")
#: The variables the locking changes (hip, knee, ankle and toe of both legs).
LEG_VARIABLES: tuple[str, ...] = tuple(
    f"{side}{seg}.{axis}" for side in _SIDES for seg in ("UpperLeg", "LowerLeg", "Foot", "Toe")
    for axis in "zxy")


class _Foot:
    """One foot's geometry relative to the root (world orientation), from forward kinematics."""

    def __init__(self, side: str, values: np.ndarray, rot: np.ndarray, pos: np.ndarray,
                 skeleton: Skeleton, band_deg: float):
        self.side = side
        self.j = SEGMENTS.index(f"{side}UpperLeg")
        foot, toe = self.j + 2, self.j + 3
        self.R = rot[:, foot]
        self.hip, self.ankle = pos[:, self.j], pos[:, foot]
        self.heel = np.einsum("nij,j->ni", self.R, skeleton.heel[_SIDES.index(side)])
        self.ball = pos[:, toe] - self.ankle
        self.tip_site = skeleton.end_sites[f"{side}Toe"]
        self.tip = pos[:, toe] + rot[:, toe] @ self.tip_site - self.ankle
        self.toe_col = 3 + 3 * toe
        self.toe_zxy = values[:, self.toe_col:self.toe_col + 3]
        self.tip_w = toe_tip_vectors(self.toe_zxy, self.tip_site)
        # hip-to-ankle lengths with the knee bent or straightened by the band, or the model's
        self.length = dict(zip(("bent", "model", "straight"),
                               leg_lengths(values, side, skeleton, (-band_deg, 0.0, band_deg))))

    def hold(self, on: np.ndarray, ankle_y: np.ndarray, t: np.ndarray) -> None:
        """Prepare the stances ``on`` (n,): height windows, swing clearance, rolling paths.

        ``lo``, ``hi``: the ankle heights at which the foot touches the floor without
        entering it, from the one that puts the rigid part's lowest point (heel or ball)
        on the floor to the one that puts the rigid toe tip there (in between, the toe
        bends to keep its tip on the floor: a foot rolling off its toes); NaN out of
        stance.  ``clear``: the height the heel and ball keep above the floor, 0 in stance
        and rising off it in swing.  ``ankle_y``: the model's ankle heights (m), for
        :meth:`roll_at`.
        """
        self.on, self.runs = on, _runs(on)
        rigid = np.minimum(self.heel[:, 1], self.ball[:, 1])
        self.lo = np.where(on, -rigid, np.nan)
        self.hi = np.where(on, -np.minimum(rigid, self.tip[:, 1]), np.nan)
        self.clear = np.where(on, 0.0, np.minimum(CLEARANCE_M_S * _time_from_contact(t, on),
                                                  CLEARANCE_M))
        self.roll_at(ankle_y)

    def roll_at(self, ankle_y: np.ndarray, held: bool = False) -> None:
        """``roll`` (n, 2): the ankle's horizontal path in each stance from its first sample.

        The foot rolls its own orientation on the floor without slip about its lowest
        point: heel, ball, or the toe's tip as bent for the ankle at ``ankle_y`` (n,), held
        inside the window (or, ``held``, the stance samples' heights only); NaN out of
        stance.
        """
        self.roll = np.full((len(self.on), 2), np.nan)
        on = self.on
        R = self.R[on]
        y = ankle_y if held else np.clip(ankle_y[on], self.lo[on], self.hi[on])
        w = self.tip_w[on]
        theta = np.radians(bent_toe(R, y + self.ball[on, 1], self.toe_zxy[on], self.tip_site,
                                    w=w))
        c, s = np.cos(theta), np.sin(theta)  # tip - ball = R_foot Rz(theta) w
        turned = np.column_stack([c * w[:, 0] - s * w[:, 1], s * w[:, 0] + c * w[:, 1], w[:, 2]])
        tip = np.full_like(self.tip, np.nan)
        tip[on] = self.ball[on] + np.einsum("mij,mj->mi", R, turned)
        pts = np.stack([self.heel, self.ball, tip], axis=1)
        for p, q in self.runs:
            # over each step the point lowest at its end stays put
            lowest = np.argmin(pts[p + 1:q, :, 1], axis=1)
            step = np.arange(p, q - 1)
            moved = pts[step + 1, lowest] - pts[step, lowest]
            self.roll[p:q] = np.vstack([np.zeros((1, 3)), -np.cumsum(moved, axis=0)])[:, [0, 2]]

    def plant(self, root: np.ndarray, lowest: np.ndarray) -> np.ndarray:
        """The ankle's horizontal target (n, 2) in stance (NaN out of it): the rolling path
        planted where the model's foot is, in least squares over each stance with weights
        falling from 1 at touchdown to 0 at toe-off (a leg reaching out nearly straight at
        touchdown has little room, so the stance's slip is taken up as it goes), and never
        out of the leg's reach at touchdown, the root lowered to ``lowest`` (n,)."""
        ankle = (self.ankle + root)[:, [0, 2]]
        hip = self.hip + root
        xz = np.full_like(ankle, np.nan)
        for p, q in self.runs:
            w = 1.0 - np.linspace(0.0, 1.0, q - p)
            xz[p:q] = self.roll[p:q] + w @ (ankle[p:q] - self.roll[p:q]) / w.sum()
            # no further from the hip at touchdown than the leg, the pelvis lowered, reaches
            out = xz[p] - hip[p, [0, 2]]
            down = self.hip[p, 1] + lowest[p] - self.lo[p]
            most = np.sqrt(max(self.length["straight"][p] ** 2 - down ** 2, 0.0))
            far = np.hypot(*out)
            if far > most:
                xz[p:q] -= out * (1.0 - most / far)
        return xz


def _hermite(s: np.ndarray, d0, v0, d1, v1, T: float) -> np.ndarray:
    """Cubic with values d0, d1 and slopes v0, v1 at s = 0 and s = T, shape (len(s), k)."""
    u = (s / T)[:, None]
    h00, h10 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u
    h01, h11 = -2 * u**3 + 3 * u**2, u**3 - u**2
    return h00 * d0 + h10 * T * v0 + h01 * d1 + h11 * T * v1


def _flights(contact: np.ndarray):
    """The complete flights: (take-off sample, touchdown sample), both in contact."""
    n = len(contact)
    return [(a - 1, b) for a, b in _runs(~contact.any(axis=1)) if a > 0 and b < n]


def _ballistic(root: np.ndarray, k: np.ndarray, t: np.ndarray, contact: np.ndarray,
               g: float) -> np.ndarray:
    """``root`` (n, 3) with each flight replaced so the centre of mass ``root + k`` flies:
    from its take-off to its touchdown position in a straight line horizontally, on the
    parabola of ``-g`` vertically (stance samples as given)."""
    c = root + k
    out = root.copy()
    for i0, i1 in _flights(contact):
        s = t[i0:i1 + 1] - t[i0]
        T = s[-1]
        path = c[i0] + (c[i1] - c[i0]) * (s / T)[:, None]
        path[:, 1] += 0.5 * g * s * (T - s)
        out[i0 + 1:i1] = path[1:-1] - k[i0 + 1:i1]
    return out


def ballistic_flights(values: np.ndarray, times: np.ndarray, skeleton: Skeleton, *,
                      g: float = GRAVITY, tol_m: float = LEAVE_M) -> np.ndarray:
    """``values`` (n, 72) with the root moved in every flight the poses themselves show so
    the centre of mass flies (:func:`_ballistic`); stance samples as given.

    For poses assembled after a lock (e.g. blended between two locked strides, whose
    flights differ): a frame is in flight where neither foot's heel, ball or toe tip is
    within ``tol_m`` of the floor (``y = 0``).
    """
    values = np.asarray(values, dtype=float)
    transforms = skeleton.global_transforms(values)
    points = foot_points(skeleton, transforms)
    contact = np.column_stack([
        np.min([points[side + p][:, 1] for p in _FOOT_POINTS], axis=0)
        <= tol_m for side in _SIDES])
    k = skeleton.centre_of_mass(transforms=transforms) - values[:, :3]
    out = values.copy()
    out[:, :3] = _ballistic(values[:, :3], k, np.asarray(times, dtype=float), contact, g)
    return out


def _root_path(root: np.ndarray, k: np.ndarray, t: np.ndarray, contact: np.ndarray,
               g: float) -> np.ndarray:
    """Root translations (n, 3) from the model's ``root``, its centre of mass ``root + k``
    ballistic in flight and smooth through stance.

    Each flight's horizontal velocity is the model's centre of mass's over the flight and
    :data:`FLIGHT_MARGIN_S` either side (a short flight's own samples would make it, and
    so the stance corrections either side, hang on millimetres), its line through the
    flight's mean position; the stance between two flights takes the cubic Hermite
    correction that meets those lines in position and velocity at take-off and
    touchdown.  Flights at either end of the series (no take-off or no touchdown inside
    it) keep the model's path.
    """
    c = root + k
    slope = np.gradient(c[:, [0, 2]], t, axis=0)
    out = c[:, [0, 2]].copy()
    n = len(t)
    ends = {}  # stance sample at a flight's end -> the flight line's value and slope there
    for i0, i1 in _flights(contact):
        w0 = np.searchsorted(t, t[i0] - FLIGHT_MARGIN_S)
        w1 = min(np.searchsorted(t, t[i1] + FLIGHT_MARGIN_S, side="right"), n) - 1
        rate = (out[w1] - out[w0]) / (t[w1] - t[w0])
        s = t[i0:i1 + 1]
        line = out[i0:i1 + 1].mean(axis=0) + (s - s.mean())[:, None] * rate
        ends[i0], ends[i1] = (line[0], rate), (line[-1], rate)
    for p, q in _runs(contact.any(axis=1)):
        i, j = p, q - 1
        d0, v0 = ((ends[i][0] - out[i], ends[i][1] - slope[i]) if i in ends
                  else (np.zeros(2), np.zeros(2)))
        d1, v1 = ((ends[j][0] - out[j], ends[j][1] - slope[j]) if j in ends
                  else (np.zeros(2), np.zeros(2)))
        if j == i:
            out[i] += 0.5 * (d0 + d1)
        else:
            out[i:j + 1] += _hermite(t[i:j + 1] - t[i], d0, v0, d1, v1, t[j] - t[i])
    smooth = root.copy()
    smooth[:, [0, 2]] = out - k[:, [0, 2]]
    return _ballistic(smooth, k, t, contact, g)


def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _pelvis_shift(feet, root, targets, contact, room) -> np.ndarray:
    """How far (m) the pelvis moves up from ``root`` so each stance knee stays within
    the band of the model's while its foot is held at ``targets`` (n, 2).

    For each stance foot the pelvis heights that let the ankle reach its target (at a
    height anywhere in its window) with the knee in the band form an interval; the
    shift is the one nearest 0 in all of them, or, when they do not meet, the lowest
    pelvis any straightened knee reaches (the other knee bends more); and it stays within
    ``room`` (n, 2): the lowest and highest shifts allowed.
    """
    n = len(root)
    low, high = np.full(n, -np.inf), np.full(n, np.inf)
    for f, foot in enumerate(feet):
        on = contact[:, f]
        h2 = np.sum((targets[f][on] - (foot.hip[on] + root[on])[:, [0, 2]]) ** 2, axis=1)
        hip_y = foot.hip[on, 1] + root[on, 1]
        v = [np.sqrt(np.maximum(foot.length[ext][on] ** 2 - h2, 0.0))
             for ext in ("bent", "straight")]
        low[on] = np.maximum(low[on], v[0] + foot.lo[on] - hip_y)
        high[on] = np.minimum(high[on], v[1] + foot.hi[on] - hip_y)
    shift = np.clip(np.where(low <= high, np.clip(0.0, low, high), high), room[:, 0], room[:, 1])
    return np.where(contact.any(axis=1), shift, 0.0)


def _stance_ankle(foot: _Foot, root, target) -> np.ndarray:
    """The ankle's target (m, 3) at the stance samples, relative to the root: the planted
    ``target`` (n, 2), at the height in the window nearest the model's knee, or higher
    where the knee straightened by the band does not reach it (the foot
    then leaves the floor where it is)."""
    on = foot.on
    h2 = np.sum((target[on] - (foot.hip[on] + root[on])[:, [0, 2]]) ** 2, axis=1)
    hip_y = foot.hip[on, 1] + root[on, 1]
    v, reach = (np.sqrt(np.maximum(foot.length[ext][on] ** 2 - h2, 0.0))
                for ext in ("model", "straight"))
    y = np.maximum(np.clip(hip_y - v, foot.lo[on], foot.hi[on]), hip_y - reach)
    foot.leaves = np.zeros(len(on), bool)
    foot.leaves[on] = y > foot.hi[on] + LEAVE_M
    return np.column_stack([target[on, 0], y, target[on, 1]]) - root[on]


def _blend(dq: np.ndarray, runs, t: np.ndarray, blend_s: float) -> None:
    """Blend each stance's corrections ``dq`` (n, k) in before its touchdown and out after its
    toe-off (smoothstep over ``blend_s``, at most 45 % of the swing either side), in place."""
    for r, (p, q) in enumerate(runs):
        if p > 0:
            gap = t[p] - t[runs[r - 1][1] - 1] if r > 0 else np.inf
            tau = min(blend_s, 0.45 * gap)
            dq[:p] += _smoothstep((t[:p] - (t[p] - tau)) / tau)[:, None] * dq[p]
        if q < len(t):
            gap = t[runs[r + 1][0]] - t[q - 1] if r + 1 < len(runs) else np.inf
            tau = min(blend_s, 0.45 * gap)
            dq[q:] += _smoothstep(((t[q - 1] + tau) - t[q:]) / tau)[:, None] * dq[q - 1]


def _correct_leg(foot: _Foot, values, rot, root, target, t, blend_s, skeleton):
    """The leg's corrected angles (n, 9) and its pose (:func:`leg_pose`).

    In stance the leg solve holds the ankle at its target with the foot's orientation
    the model's; the corrections blend in and out in joint space around the stance; a
    swing foot whose heel or ball would come nearer the floor than its clearance is
    lifted to it by a second solve.
    """
    col = 3 + 3 * foot.j
    model = values[:, col:col + 9]
    R_pelvis = rot[:, 0]
    on = foot.on
    dq = np.zeros_like(model)
    dq[on] = solve_leg(model[on], R_pelvis[on], rot[on, foot.j], foot.R[on], foot.hip[on],
                       _stance_ankle(foot, root, target), skeleton, foot.side) - model[on]
    _blend(dq, foot.runs, t, blend_s)
    angles = model + dq
    # the model's own pose where nothing moved (mid-swing), solved again where it did
    j = foot.j
    pose = {"thigh": rot[:, j].copy(), "shank": rot[:, j + 1].copy(), "foot": foot.R.copy(),
            "knee": foot.hip + rot[:, j] @ skeleton.offsets[j + 1], "ankle": foot.ankle.copy(),
            "ball": foot.ankle + foot.ball}
    moved = np.flatnonzero(np.abs(dq).max(axis=1) > 0.0)
    again = leg_pose(angles[moved], R_pelvis[moved], foot.hip[moved], skeleton, foot.side)
    for key in pose:
        pose[key][moved] = again[key]
    heel = np.einsum("nij,j->ni", pose["foot"], skeleton.heel[_SIDES.index(foot.side)])
    rigid = pose["ankle"][:, 1] + root[:, 1] + np.minimum(
        heel[:, 1], (pose["ball"] - pose["ankle"])[:, 1])
    low = np.flatnonzero(foot.clear - rigid > 1e-9)
    if len(low):
        lift = pose["ankle"][low] + np.outer(foot.clear[low] - rigid[low], [0.0, 1.0, 0.0])
        angles[low] = solve_leg(angles[low], R_pelvis[low], pose["thigh"][low],
                                pose["foot"][low], foot.hip[low], lift, skeleton, foot.side)
        again = leg_pose(angles[low], R_pelvis[low], foot.hip[low], skeleton, foot.side)
        for key in pose:
            pose[key][low] = again[key]
    return angles, pose


def _time_from_contact(t: np.ndarray, on: np.ndarray) -> np.ndarray:
    """Time (s) from each sample to the nearest sample in contact (inf with none)."""
    if not on.any():
        return np.full(len(t), np.inf)
    tc = t[on]
    k = np.clip(np.searchsorted(tc, t), 1, len(tc) - 1) if len(tc) > 1 else np.zeros(len(t), int)
    return np.minimum(np.abs(t - tc[k]), np.abs(t - tc[np.maximum(k - 1, 0)]))


def lock_feet(values: np.ndarray, times: np.ndarray, contact: np.ndarray, skeleton: Skeleton,
              *, transforms=None, g: float = GRAVITY, blend_s: float = BLEND_S,
              knee_band_deg: float = KNEE_BAND_DEG, pelvis_room_m: float = PELVIS_ROOM_M,
              iterations: int = 2, return_contact: bool = False):
    """Poses with a ballistic pelvis path from the model's and the stance feet locked on the floor.

    Parameters
    ----------
    values : ndarray, shape (n, 72)
        Poses whose ``Pelvis.tx/ty/tz`` are the model's root path (displacements
        from the rest-pose pelvis position, forward progression included).
    times : ndarray, shape (n,)
        Increasing sample times (s).
    contact : ndarray of bool, shape (n, 2)
        Right and left foot on the floor at each sample (touchdown to toe-off
        inclusive).
    skeleton : Skeleton
    transforms : tuple, optional
        :meth:`Skeleton.global_transforms` of ``values`` with the root
        translation zero (saves the forward kinematics when the caller has them).
    g : float
        Gravity (m/s^2).
    blend_s : float
        Corrections blend in before touchdown and out after toe-off over this
        time (s), at most 45 % of the foot's swing.
    knee_band_deg, pelvis_room_m : float
        A stance knee bends or straightens at most ``knee_band_deg`` from the
        model's to hold its foot; beyond, the pelvis moves up to
        ``pelvis_room_m`` from the model's path (three times that down while a
        foot lands, over the first half of its planned stance); beyond that, a
        foot that cannot be reached after the first quarter of its stance
        leaves the floor there (so does, with ``lock_cycle``'s ``limits``, one
        held only with a hip, knee or ankle angle beyond its range).
    iterations : int
        Passes of the root path and the leg solve with the centre of mass the
        legs' corrections move.
    return_contact : bool
        Also return the contact the motion has: ``contact``, each stance
        ended where its foot could not be held to its toe-off.

    Returns
    -------
    ndarray, shape (n, 72)
        ``values`` with the root path and the hip, knee, ankle and toe angles
        of :data:`LEG_VARIABLES` changed; every other column as given; with
        ``return_contact``, the pair ``(values, contact)``.

    Raises
    ------
    ValueError
        Mismatched shapes.
    """
    values = np.asarray(values, dtype=float)
    t = np.asarray(times, dtype=float)
    contact = np.asarray(contact, dtype=bool)
    n = len(values)
    if values.ndim != 2 or values.shape[1] != len(VARIABLES) or t.shape != (n,) \
            or contact.shape != (n, 2) or n < 2:
        raise ValueError(f"values {values.shape}, times {t.shape}, contact {contact.shape}; "
                         "expected (n, 72), (n,), (n, 2) with n >= 2")
    lock = _Lock(values, t, contact, skeleton, transforms, g, blend_s, knee_band_deg,
                 pelvis_room_m)
    for _ in range(max(int(iterations), 1)):
        lock.step()
    return (lock.result(), lock.contact) if return_contact else lock.result()


class _Lock:
    """The state of :func:`lock_feet` between its passes (so a caller can tie it, e.g.
    make a periodic stride's neighbours copies of it)."""

    def __init__(self, values, t, contact, skeleton, transforms, g, blend_s,
                 band_deg=KNEE_BAND_DEG, room_m=PELVIS_ROOM_M, limits=None):
        if transforms is None:
            rel = values.copy()
            rel[:, :3] = 0.0
            transforms = skeleton.global_transforms(rel)
        self.values, self.t, self.contact, self.skeleton = values, t, contact, skeleton
        self.g, self.blend_s, self.room_m = g, blend_s, room_m
        self.rot, self.pos = transforms
        self.feet = [_Foot(side, values, self.rot, self.pos, skeleton, band_deg)
                     for side in _SIDES]
        #: the model's root path, with the pelvis heights the stance legs need
        self.base = values[:, :3].copy()
        self.planned = np.array(contact, dtype=bool)
        #: the joint ranges the legs' angles stay in (a motion writer clips to them, so a
        #: foot held only beyond them would leave the floor where the clip moves it)
        self.low, self.high = np.full(len(VARIABLES), -np.inf), np.full(len(VARIABLES), np.inf)
        for name, (lo, hi) in (limits or {}).items():
            self.low[VARIABLES.index(name)], self.high[VARIABLES.index(name)] = lo, hi
        self.set_contact(contact)
        self.out = values.copy()
        #: the segments' transforms with the legs as corrected (the centre of mass's)
        self.moved = transforms

    def set_contact(self, contact: np.ndarray) -> None:
        """Hold the feet in these stances (n, 2)."""
        self.contact = np.array(contact, dtype=bool)
        # the first half of each planned stance (not of the stance as held: a stance ended
        # early would lose the room that held its foot there, and the foot would leave the
        # floor before the release point, hovering in a 'stance' whose root is not ballistic)
        self.landing = np.zeros(len(self.contact), bool)
        for f, foot in enumerate(self.feet):
            foot.hold(self.contact[:, f], foot.ankle[:, 1] + self.values[:, 1], self.t)
            foot.beyond = np.zeros(len(self.t), bool)
            for p, q in _runs(self.planned[:, f]):
                self.landing[p:(p + q) // 2] = True

    def _plan(self, k):
        """The root path and the feet's targets for the centre of mass offsets ``k``."""
        t, contact = self.t, self.contact
        root = _root_path(self.base, k, t, contact, self.g)
        # how far the pelvis may move from the model's path (a landing foot cannot leave
        # the floor to be reached: it may pull it three times as far down)
        drop = np.where(self.landing, 3.0, 1.0) * self.room_m
        lowest = self.values[:, 1] - drop
        targets = [foot.plant(root, lowest) for foot in self.feet]
        # the pelvis height the stance legs need, then the flights between those heights
        room = np.column_stack([lowest, self.values[:, 1] + self.room_m]) - root[:, [1, 1]]
        self.base[:, 1] += _pelvis_shift(self.feet, root, targets, contact, room)
        root = self.root = _root_path(self.base, k, t, contact, self.g)
        # the toes bend for the ankle heights this pelvis gives, and the feet roll on them
        for foot, target in zip(self.feet, targets):
            foot.roll_at(_stance_ankle(foot, root, target)[:, 1] + root[foot.on, 1], held=True)
        targets = [foot.plant(root, lowest) for foot in self.feet]
        for foot, target in zip(self.feet, targets):
            _stance_ankle(foot, root, target)  # where each foot leaves the floor early
        return root, targets

    def _released(self) -> np.ndarray:
        """The contact with each stance ended where, after the first quarter of the planned
        stance (the landing, which no stance ends in), its foot leaves or is held only with
        a leg angle beyond its range (:meth:`_solve_legs`)."""
        out = self.contact.copy()
        n = len(out)
        standing = self.planned.all(axis=1)
        for f, foot in enumerate(self.feet):
            for a, b in _runs(self.planned[:, f]):
                if b >= n or b - a < 4 or standing[a:b].any():
                    continue
                first = a + (b - a) // 4
                gone = (foot.leaves | foot.beyond)[first:b]
                early = np.flatnonzero(gone & out[first:b, f])
                if len(early):
                    out[first + early[0]:b, f] = False
        return out

    def step(self) -> None:
        """One pass: the root path, the feet planted, the pelvis height, the leg solves.

        A stance foot the legs cannot hold to its toe-off (the pelvis moved as far as it
        may, or a leg angle beyond its range) leaves the floor there: its stance ends, and
        the pass plans and solves again.
        """
        k = self.skeleton.centre_of_mass(transforms=self.moved)
        for _ in range(3):  # a stance that ends earlier changes the flight, and so the plan
            root, targets = self._plan(k)
            legs = self._solve_legs(root, targets)
            released = self._released()
            if not (released != self.contact).any():
                break
            self.set_contact(released)
        rot, rot2, pos2 = self.rot, self.rot.copy(), self.pos.copy()
        for foot, (angles, pose) in zip(self.feet, legs):
            col, j = 3 + 3 * foot.j, foot.j
            self.out[:, col:col + 9] = angles
            rot2[:, j], rot2[:, j + 1], rot2[:, j + 2] = pose["thigh"], pose["shank"], pose["foot"]
            # the toe keeps its angles on the foot
            rot2[:, j + 3] = pose["foot"] @ np.swapaxes(foot.R, 1, 2) @ rot[:, j + 3]
            pos2[:, j + 1:j + 4] = np.stack([pose["knee"], pose["ankle"], pose["ball"]], axis=1)
        self.moved = (rot2, pos2)

    def _solve_legs(self, root, targets) -> list:
        """Each leg's corrected angles and pose (:func:`_correct_leg`); marks ``beyond``,
        the stance samples whose hip, knee or ankle angle is outside its range."""
        legs = []
        for foot, target in zip(self.feet, targets):
            angles, pose = _correct_leg(foot, self.values, self.rot, root, target, self.t,
                                        self.blend_s, self.skeleton)
            cols = slice(3 + 3 * foot.j, 12 + 3 * foot.j)
            outside = (angles < self.low[cols]) | (angles > self.high[cols])
            foot.beyond = foot.on & outside.any(axis=1)
            legs.append((angles, pose))
        return legs

    def result(self) -> np.ndarray:
        """The poses, the toes bent off the floor."""
        out = self.out.copy()
        rot2, pos2 = self.moved
        # the stances on the root the legs were solved for; the flights ballistic for the
        # legs as solved
        out[:, :3] = _ballistic(self.root, self.skeleton.centre_of_mass(transforms=self.moved),
                                self.t, self.contact, self.g)
        for foot in self.feet:
            ball_y = pos2[:, foot.j + 3, 1] + out[:, 1]
            out[:, foot.toe_col] = bent_toe(rot2[:, foot.j + 2], ball_y, foot.toe_zxy,
                                            foot.tip_site, floor_y=foot.clear, w=foot.tip_w)
        return out


def cycle_sampler(cycle: np.ndarray, limits=None):
    """The stride's poses at any phases: a periodic cubic spline, held inside ``limits``.

    Parameters
    ----------
    cycle : ndarray, shape (N, 72)
        The stride at phases ``0, 1/N, ..., (N-1)/N``.
    limits : mapping of str to (float, float), optional
        Variable -> (low, high), e.g. :data:`biomotion.ROM_LIMITS` (the table
        holds between samples too).

    Returns
    -------
    callable
        ``sample(phase)``: phases in [0, 1), shape (n,) -> poses (n, 72).  It pickles
        (a locked stride holds one, and the app's caches and process pools copy them).
    """
    N = len(cycle)
    spline = CubicSpline(np.arange(N + 1) / N, np.vstack([cycle, cycle[:1]]), axis=0,
                         bc_type="periodic")
    return _Sampler(spline, dict(limits) if limits else None)


@dataclass(frozen=True, eq=False)
class _Sampler:
    """A periodic spline of a stride, clipped to ``limits``: see :func:`cycle_sampler`."""

    spline: CubicSpline
    limits: dict | None

    def __call__(self, phase) -> np.ndarray:
        return _within(self.spline(phase), self.limits)


def _within(values: np.ndarray, limits) -> np.ndarray:
    """``values`` (n, 72) clipped in place to ``limits`` (variable -> (low, high))."""
    if limits:
        cols = [VARIABLES.index(name) for name in limits]
        lo, hi = np.array(list(limits.values()), dtype=float).T
        values[:, cols] = np.clip(values[:, cols], lo, hi)
    return values


@dataclass(frozen=True, eq=False)
class LockedStride:
    """One periodic stride solved by :func:`lock_cycle`: ask it for any frames.

    Attributes
    ----------
    phases : ContactPhases
        The contact the motion has: the one asked for, each stance ended where
        its foot could not be held to the asked toe-off (its foot leaves early).
    stride_s, speed_m_s : float
    """

    phases: ContactPhases
    stride_s: float
    speed_m_s: float
    knots: np.ndarray = field(repr=False)
    change: np.ndarray = field(repr=False)
    sample: object = field(repr=False)
    limits: object = field(repr=False, default=None)

    def frames(self, frame_phase) -> np.ndarray:
        """Poses (n_frames, 72) at each frame's phase counted in strides (``k + phase``).

        The stride's angles (periodic cubic spline) with the legs' corrections, the root
        path advancing ``speed * stride`` per stride; periodic, so any number of strides
        loop seamlessly.  The corrections are interpolated linearly between the solved
        samples (a few milliseconds apart: a planted foot moves by micrometres between
        them).
        """
        lap, frac = np.divmod(np.asarray(frame_phase, dtype=float), 1.0)
        out = self.sample(frac)
        out[:, :3] = 0.0
        for j in np.flatnonzero(np.any(self.change != 0.0, axis=0)):
            out[:, j] += np.interp(frac, self.knots, self.change[:, j])
        out[:, 0] += self.speed_m_s * self.stride_s * (lap + frac)
        return _within(out, self.limits)  # the corrections too (inputs far off any cohort)


def _pivot_phases(grid, rot, pos, on, skeleton: Skeleton) -> np.ndarray:
    """The phases in stance ``on`` (m, 2) at which each foot's heel and the lower of its
    ball and (rigid) toe tip are level: where the foot's lowest point passes from one to
    the other, found by linear interpolation between the ``grid`` samples (m,)."""
    out = []
    for f, side in enumerate(_SIDES):
        foot = SEGMENTS.index(f"{side}Foot")
        heel = np.einsum("nij,j->ni", rot[:, foot], skeleton.heel[f])[:, 1]
        tip = pos[:, foot + 1] + rot[:, foot + 1] @ skeleton.end_sites[f"{side}Toe"]
        d = heel - np.minimum(pos[:, foot + 1, 1], tip[:, 1]) + pos[:, foot, 1]
        cross = np.flatnonzero((np.sign(d[:-1]) != np.sign(d[1:])) & on[:-1, f] & on[1:, f])
        out.append(grid[cross] + (grid[cross + 1] - grid[cross]) * d[cross]
                   / (d[cross] - d[cross + 1]))
    return np.concatenate(out)


def _solve_grid(sample, phases: ContactPhases, n_grid: int, skeleton: Skeleton):
    """The phases (m,) at which :func:`lock_cycle` solves the stride, its poses there (m, 72)
    and their transforms (root at the origin).

    ``n_grid`` uniform phases, and samples close around the contact events, where the
    foot's motion turns, and around the instants a stance foot's weight passes from heel
    to forefoot or back (:func:`_pivot_phases`): the written frames interpolate the
    corrections between samples, and across such an instant a fast foot slap would lift
    the foot off the floor in between.
    """
    events = np.array([0.0, phases.right_toe_off, phases.left_strike, phases.left_toe_off])
    near = (events[:, None] + [[-0.004, -0.002, 0.0, 0.002, 0.004]]).ravel() % 1.0
    grid = np.append(np.linspace(0.0, 1.0, n_grid + 1)[:-1], near)
    for pivots in (True, False):
        grid = np.unique(np.round(grid, 9))
        grid = grid[np.append(True, np.diff(grid) > 1e-6)]  # no two samples at one instant
        # each event itself, not rounded: a touchdown rounded to just before its event is
        # a swing sample, and the foot would land only at the next one (1 mm up between)
        grid[np.abs(grid[:, None] - events[None]).argmin(axis=0)] = events
        base = sample(grid)
        rel = base.copy()
        rel[:, :3] = 0.0
        rot, pos = skeleton.global_transforms(rel)
        if pivots:
            at = _pivot_phases(grid, rot, pos, phases.contact(grid), skeleton)
            grid = np.append(grid, (at[:, None] + [[-0.001, 0.0, 0.001]]).ravel() % 1.0)
    return grid, base, rot, pos


def lock_cycle(cycle: np.ndarray, phases: ContactPhases, stride_s: float, speed_m_s: float,
               skeleton: Skeleton, *, limits=None, n_grid: int = 150, g: float = GRAVITY,
               blend_s: float = BLEND_S, iterations: int = 2) -> LockedStride:
    """One periodic stride as a motion: the model's pelvis path, its feet locked on the floor.

    :func:`lock_feet` on three strides in a row, each pass tying the first and last to
    the middle one, so the middle one is solved as a periodic stride.

    Parameters
    ----------
    cycle : ndarray, shape (N, 72)
        The stride at phases ``0, 1/N, ..., (N-1)/N`` (right touchdown at 0),
        ``Pelvis.tx`` detrended (forward position minus the steady progression).
    phases : ContactPhases
        Its contact (the motion's stances are these, a stance whose foot cannot be
        held to its toe-off ending earlier: :attr:`LockedStride.phases`).
    stride_s : float
        Stride duration (s) as played.
    speed_m_s : float
        Mean forward speed: each stride advances ``speed * stride_s``.
    skeleton : Skeleton
    limits : mapping of str to (float, float), optional
        Variable -> (low, high): the stride is held inside it between its
        samples, and so are the legs' corrections (e.g. :data:`biomotion.ROM_LIMITS`).
    n_grid : int
        Uniform samples per stride at which the motion is solved (the contact
        events are added to them).
    g, blend_s, iterations
        As for :func:`lock_feet`.

    Returns
    -------
    LockedStride
    """
    sample = cycle_sampler(cycle, limits)
    grid, base, rot, pos = _solve_grid(sample, phases, int(n_grid), skeleton)
    m = len(grid)
    L = speed_m_s * stride_s
    tiled = np.tile(base, (3, 1))
    phase3 = np.tile(grid, 3) + np.repeat([-1.0, 0.0, 1.0], m)
    tiled[:, 0] += L * phase3
    state = _Lock(tiled, phase3 * stride_s, phases.contact(phase3), skeleton,
                  (np.tile(rot, (3, 1, 1, 1)), np.tile(pos, (3, 1, 1))), g, blend_s,
                  limits=limits)
    for _ in range(max(int(iterations), 1)):
        state.step()
        # the neighbours are the middle stride again, so it is solved as a periodic one
        for a in (state.base[:, 1:], state.out[:, 3:], *state.moved):
            a[:m] = a[2 * m:] = a[m:2 * m]
        contact = state.contact.copy()
        contact[:m] = contact[2 * m:] = contact[m:2 * m]
        if (contact != state.contact).any():
            state.set_contact(contact)
    mid = state.result()[m:2 * m]
    change = mid - base
    change[:, 0] = mid[:, 0] - L * grid  # the root minus the steady progression
    change[:, 1:3] = mid[:, 1:3]
    # one more knot at phase 1 (= phase 0 of the next stride) closes the loop
    held = state.contact[m:2 * m]
    right = np.flatnonzero(held[:, 0] & (grid < phases.left_strike))
    left = np.flatnonzero(held[:, 1] & (grid >= phases.left_strike))
    kept = ContactPhases(grid[right[-1]], phases.left_strike, grid[left[-1]],
                         source=phases.source)
    return LockedStride(kept, float(stride_s), float(speed_m_s), np.append(grid, 1.0),
                        np.vstack([change, change[:1]]), sample,
                        dict(limits) if limits else None)  # a plain dict pickles
