"""Root motion from contact: planted feet in stance, ballistic flight between.

The joint angles of a motion say how the body is bent; where the body is
follows from them and from the ground.  Given the poses of a motion and which
foot touches the floor at each instant, :func:`plant_feet` derives the root
(pelvis) translation of every sample:

- **stance** (one or both feet on the floor): the stance foot's contact
  point, a rolling pivot (the lowest of heel, ball and toe tip), stays on the
  floor (``y = 0``) and does not slide: between two samples the root moves by
  minus the pivot's motion relative to the root, so the foot rolls from heel
  to ball to toe tip about whichever point is lowest;
- **flight** (no foot on the floor): the whole-body centre of mass (de Leva
  1996, :meth:`Skeleton.centre_of_mass`) moves ballistically: vertically the
  parabola of acceleration ``-g`` between the take-off and touchdown heights
  that the neighbouring stances impose, horizontally at a constant velocity;
- **foot placement**: the horizontal flight velocities are the free
  parameters.  Over each ``span`` (e.g. a stride) they are chosen so the root
  travels exactly the requested displacement, with the smallest squared
  jumps between each flight's velocity and the centre of mass's velocity at
  the take-off and touchdown around it;
- **the kinematics have the last word**: a stance ends, at the latest, where
  the rigid foot starts to rise towards the hips (a force plate's toe-off
  comes some 20 ms later, while shoe and toes carry a little load); a foot
  whose heel or ball the body would put through the floor is on the floor
  there; a toe tip that would enter it bends (the toe joint extends).

:func:`plant_cycle` applies it to one periodic stride (right touchdown at
phase 0, the contact phases of a :class:`ContactPhases`), which is how
synthesised cycles become motions whose feet obey the ground
(``Cycle.to_motion``); the simulated lab uses :func:`plant_feet` on whole
trials.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._skeleton import SEGMENTS, Skeleton, rotation_matrices

__all__ = ["GRAVITY", "ContactPhases", "plant_feet", "plant_cycle"]

#: Standard gravity (m/s^2).
GRAVITY = 9.80665
#: Each flight lasts at least this fraction of the stride (see ContactPhases.limited).
MIN_FLIGHT = 0.02
_FOOT_POINTS = ("Heel", "Ball", "ToeTip")
#: Largest toe extension the derivation uses to keep a toe tip off the floor (deg).
MAX_TOE_DEG = 70.0



@dataclass(frozen=True)
class ContactPhases:
    """Contact events of one running stride, as fractions of it (right touchdown at 0).

    Parameters
    ----------
    right_toe_off : float
        Right toe-off (the right stance is ``[0, right_toe_off]``).
    left_strike, left_toe_off : float
        Left touchdown and toe-off (the left stance is ``[left_strike, left_toe_off]``).
    source : str
        Where the phases come from (for reports).

    Running has two flights per stride: ``0 < right_toe_off < left_strike <
    left_toe_off < 1``; anything else raises ``ValueError``.
    """

    right_toe_off: float
    left_strike: float
    left_toe_off: float
    source: str = ""

    def __post_init__(self):
        p = (self.right_toe_off, self.left_strike, self.left_toe_off)
        if not 0.0 < p[0] < p[1] < p[2] < 1.0:  # also false for NaN
            raise ValueError(
                f"contact phases right_toe_off={p[0]!r}, left_strike={p[1]!r}, "
                f"left_toe_off={p[2]!r}; expected 0 < right_toe_off < left_strike < "
                "left_toe_off < 1 (fractions of the stride after the right touchdown, "
                "with a flight after each stance)")

    @classmethod
    def limited(cls, right_toe_off: float, left_strike: float, left_toe_off: float,
                source: str = "", min_flight: float = MIN_FLIGHT) -> "ContactPhases":
        """Phases made valid for running: each flight at least ``min_flight`` of the stride.

        The left strike is kept (clipped to 0.3-0.7), and a toe-off that
        comes too late for the flight after it is moved earlier; used for
        predicted phases, which a regression can push past the running range
        (e.g. at walking speeds).
        """
        def clip(x, lo, hi):
            x = float(x)
            return lo if not x >= lo else min(x, hi)  # NaN -> lo

        ls = clip(left_strike, 0.3, 0.7)
        return cls(clip(right_toe_off, 0.05, ls - min_flight), ls,
                   clip(left_toe_off, ls + 0.05, 1.0 - min_flight), source)

    @property
    def duty_factor(self) -> float:
        """Mean contact time of the two feet as a fraction of the stride."""
        return 0.5 * (self.right_toe_off + self.left_toe_off - self.left_strike)

    @property
    def flight_fraction(self) -> float:
        """Time with neither foot on the floor, as a fraction of the stride."""
        return 1.0 - self.right_toe_off - (self.left_toe_off - self.left_strike)

    def contact(self, phase) -> np.ndarray:
        """Right and left foot in contact at the phases, shape (n, 2) bool (inclusive ends)."""
        p = np.asarray(phase, dtype=float)
        frac = p - np.floor(p)
        right = (frac <= self.right_toe_off) | np.isclose(frac, 0.0) | np.isclose(frac, 1.0)
        left = (frac >= self.left_strike) & (frac <= self.left_toe_off)
        return np.column_stack([right, left])


def foot_points(skeleton: Skeleton, transforms) -> dict[str, np.ndarray]:
    """Heel, ball (toe joint) and toe tip of both feet, each shape (n, 3) (m).

    Parameters
    ----------
    skeleton : Skeleton
    transforms : tuple
        The output of :meth:`Skeleton.global_transforms`.
    """
    marks = skeleton.landmarks(transforms=transforms)
    pos = transforms[1]
    out = {}
    for side in ("Right", "Left"):
        out[f"{side}Heel"] = marks[f"{side}Heel"]
        out[f"{side}Ball"] = pos[:, SEGMENTS.index(f"{side}Toe")]
        out[f"{side}ToeTip"] = marks[f"{side}ToeTip"]
    return out


def _runs(flag: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs ``[start, stop)`` of True."""
    d = np.diff(np.concatenate([[0], flag.astype(int), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def plant_feet(values: np.ndarray, times: np.ndarray, contact: np.ndarray,
               skeleton: Skeleton, spans=(), *, g: float = GRAVITY,
               floor_tol_m: float = 0.002, max_extend: int = 8,
               lift_off: bool = True, return_contact: bool = False):
    """Poses with the root translation that plants the stance feet and makes flights ballistic.

    Parameters
    ----------
    values : ndarray, shape (n, 72)
        Poses (their root translation is ignored).
    times : ndarray, shape (n,)
        Increasing sample times (s).
    contact : ndarray of bool, shape (n, 2)
        Right and left foot on the floor at each sample.  The first and last
        samples must have a foot on the floor.
    skeleton : Skeleton
    spans : sequence of (i0, i1, dx, dz)
        Over samples ``i0..i1`` the root moves ``dx`` forward and ``dz`` to
        the right (m); the flights inside a span share the correction.  A
        flight in no span keeps the velocity that best matches its take-off
        and touchdown.
    g : float
        Gravity (m/s^2).
    floor_tol_m, max_extend :
        A foot off the floor whose heel or ball the derived body would put
        more than ``floor_tol_m`` below it is on the floor there: its contact
        is extended and the root derived again, at most ``max_extend`` times.
        A toe tip that would go below the floor bends instead (the toe joint
        extends, :data:`MAX_TOE_DEG` at most).
    lift_off : bool
        End each stance, at the latest, where the rigid foot starts to rise
        towards the hips (:func:`_lift_off`): a stance planned from force
        plates lasts about 20 ms longer than a rigid foot can stay down.
    return_contact : bool
        Also return the contact the motion has (after lift-off and the guard).

    Returns
    -------
    ndarray, shape (n, 72)
        ``values`` with ``Pelvis.tx, Pelvis.ty, Pelvis.tz`` derived
        (displacements from the rest-pose pelvis position, as :class:`Motion`
        holds them; ``Pelvis.tx`` = 0 at the first sample) and the toes'
        extension where the floor needs it; with ``return_contact`` the pair
        ``(values, contact)``.

    Raises
    ------
    ValueError
        Mismatched shapes, or no foot on the floor at either end.
    """
    values = np.asarray(values, dtype=float)
    t = np.asarray(times, dtype=float)
    contact = np.asarray(contact, dtype=bool)
    n = len(values)
    if values.ndim != 2 or t.shape != (n,) or contact.shape != (n, 2) or n < 2:
        raise ValueError(f"values {values.shape}, times {t.shape}, contact {contact.shape}; "
                         "expected (n, 72), (n,), (n, 2) with n >= 2")
    if not (contact[0].any() and contact[-1].any()):
        raise ValueError("no foot on the floor at the first or last sample; expected the "
                         "series to start and end in stance")
    out = values.copy()
    out[:, :3] = 0.0
    transforms = skeleton.global_transforms(out)
    points = foot_points(skeleton, transforms)
    k = skeleton.centre_of_mass(transforms=transforms)  # relative to the root
    # per foot its three points relative to the root, (n, 3 points, xyz)
    feet = [np.stack([points[side + p] for p in _FOOT_POINTS], axis=1)
            for side in ("Right", "Left")]
    lowest = np.stack([f[:, :, 1].min(axis=1) for f in feet], axis=1)  # (n, 2)
    body = np.stack([f[:, :2, 1].min(axis=1) for f in feet], axis=1)  # heel or ball

    def solve(contact):
        # stance: the lowest contact point on the floor
        ry = -np.where(contact, lowest, np.inf).min(axis=1)
        shared = contact[:-1] & contact[1:]
        stance_step = shared.any(axis=1)
        # a flight is a run of steps sharing no foot: samples a (take-off) to b (touchdown);
        # its centre of mass follows the parabola of -g between the two stance heights
        flights = _runs(~stance_step)
        for a, b in flights:
            T = t[b] - t[a]
            c_a, c_b = ry[a] + k[a, 1], ry[b] + k[b, 1]
            s = t[a:b + 1] - t[a]
            ry[a:b + 1] = c_a + (c_b - c_a) * s / T + 0.5 * g * s * (T - s) - k[a:b + 1, 1]

        # horizontal, stance: minus the pivot's motion (rolling without slip); the pivot of a
        # step is the foot's lowest point at its end; in double support the lower foot is
        # the one on the floor: it pins, the other moves
        pin = shared.copy()
        both = shared.all(axis=1)
        lower = lowest[1:, 0] <= lowest[1:, 1]
        pin[both, 0], pin[both, 1] = lower[both], ~lower[both]
        idx = np.arange(n - 1)
        step = np.zeros((n - 1, 2))
        for f in range(2):
            low = np.argmin(feet[f][1:, :, 1], axis=1)
            d = (feet[f][idx + 1, low] - feet[f][idx, low])[:, [0, 2]]
            step -= np.where(pin[:, f:f + 1], d, 0.0)
        # horizontal, flight: the centre of mass at a constant velocity u; without a span, u is
        # the mean of its velocities at take-off and touchdown (the smallest squared jumps)
        k_h = k[:, [0, 2]]
        u = np.zeros((len(flights), 2))
        for j, (a, b) in enumerate(flights):
            ends = []
            if a > 0 and stance_step[a - 1]:
                ends.append((step[a - 1] + k_h[a] - k_h[a - 1]) / (t[a] - t[a - 1]))
            if b < n - 1 and stance_step[b]:
                ends.append((step[b] + k_h[b + 1] - k_h[b]) / (t[b + 1] - t[b]))
            u[j] = np.mean(ends, axis=0) if ends else 0.0
        duration = np.array([t[b] - t[a] for a, b in flights])

        def integrate(u):
            incr = np.where(stance_step[:, None], step, 0.0)
            for (a, b), uj in zip(flights, u):
                incr[a:b] = uj * np.diff(t[a:b + 1])[:, None] - np.diff(k_h[a:b + 1], axis=0)
            return np.vstack([np.zeros((1, 2)), np.cumsum(incr, axis=0)])

        # a span's displacement gap, shared by its flights: the smallest sum of du_j^2 with
        # sum T_j du_j = gap is du_j = gap T_j / sum T^2
        horiz = integrate(u)
        extra = np.zeros((n - 1, 2))
        for i0, i1, dx, dz in spans:
            gap = np.array([dx, dz]) - (horiz[i1] - horiz[i0])
            inside = [j for j, (a, b) in enumerate(flights) if a >= i0 and b <= i1]
            if inside:
                w = duration[inside]
                u[inside] += gap[None, :] * (w / (w**2).sum())[:, None]
                continue
            # no flight (walking-like double support): the feet slide, in double support
            # if there is some, else over the whole span
            where = np.arange(i0, i1)
            both_in = where[shared[where].all(axis=1)]
            where = both_in if len(both_in) else where
            extra[where] += gap / max(len(where), 1)
        horiz = integrate(u) + np.vstack([np.zeros((1, 2)), np.cumsum(extra, axis=0)])
        return ry, horiz

    if lift_off:
        contact = _lift_off(contact, lowest)
    # A foot that the derived body would push below the floor is on the floor: its stance
    # starts earlier or ends later (the kinematics decide, not the planned phases).
    for _ in range(max_extend):
        ry, horiz = solve(contact)
        below = (ry[:, None] + body < -floor_tol_m) & ~contact  # a toe tip bends instead
        if not below.any():
            break
        contact = contact | below
    out[:, 0], out[:, 1], out[:, 2] = horiz[:, 0], ry, horiz[:, 1]
    _keep_toes_above_floor(out, skeleton)
    return (out, contact) if return_contact else out


def _lift_off(contact: np.ndarray, lowest: np.ndarray) -> np.ndarray:
    """Each stance with a take-off ends where the rigid foot starts to rise towards the hips.

    A force plate reads the end of a stance some 20 ms after the canonical skeleton's
    rigid foot (rigid toes) begins to lift, while the shoe and toes carry a little
    load; a rigid foot held on the floor that long would pull the body down.  The
    stance ends at the minimum, over its second half, of the foot's lowest point
    relative to the root (``lowest``, shape (n, 2)), when that comes first.
    """
    out = contact.copy()
    n = len(contact)
    standing = contact.all(axis=1)
    for f in range(2):
        for a, b in _runs(contact[:, f]):
            if b >= n or b - a < 4 or standing[a:b].any():
                continue
            mid = (a + b) // 2
            out[mid + int(np.argmin(lowest[mid:b, f])) + 1:b, f] = False
    return out


def _keep_toes_above_floor(values: np.ndarray, skeleton: Skeleton,
                           max_deg: float = MAX_TOE_DEG) -> None:
    """Extend each toe joint just enough that its tip does not go below the floor (in place).

    A rigid foot pitched heel-up, leaving the floor or about to land, can point its toe tip
    into the floor; real toes bend at the metatarsophalangeal joint instead.  Where the tip
    would be below ``y = 0`` the toe's flexion (``<Side>Toe.z``) is raised to the smallest
    angle that puts it on the floor (at most ``max_deg``); elsewhere the toe keeps its own.
    """
    rot, pos = skeleton.global_transforms(values)
    for side in ("Right", "Left"):
        toe = SEGMENTS.index(f"{side}Toe")
        col = 3 + 3 * toe
        # tip - ball = R_foot Rz(theta) w, w the tip offset turned by the toe's own x, y angles
        R = rot[:, toe - 1]
        w = np.einsum("nij,j->ni", rotation_matrices(
            np.column_stack([np.zeros(len(values)), values[:, col + 1:col + 3]])),
            skeleton.end_sites[f"{side}Toe"])
        A = R[:, 1, 0] * w[:, 0] + R[:, 1, 1] * w[:, 1]
        B = R[:, 1, 1] * w[:, 0] - R[:, 1, 0] * w[:, 1]
        C = -pos[:, toe, 1] - R[:, 1, 2] * w[:, 2]
        theta = np.radians(values[:, col])
        below = A * np.cos(theta) + B * np.sin(theta) < C - 1e-9  # tip below the floor
        if not below.any():
            continue
        # above the floor for theta in (phi - delta, phi + delta), delta = acos(C / amp):
        # extending the toe (raising theta) enters that interval at phi - delta
        amp = np.hypot(A, B)
        root = np.arctan2(B, A) - np.arccos(np.clip(C / amp, -1.0, 1.0))
        turn = (root - theta + 1e-9) % (2 * np.pi) - 1e-9  # the first such angle above theta
        root = theta + turn
        values[below, col] = np.minimum(np.degrees(root[below]), max_deg)


def plant_cycle(cycle: np.ndarray, phases: ContactPhases, stride_s: float, speed_m_s: float,
                skeleton: Skeleton, *, n_grid: int = 400):
    """One periodic stride whose feet obey the ground (:func:`plant_feet`).

    Parameters
    ----------
    cycle : ndarray, shape (N, 72)
        The stride at phases ``0, 1/N, ..., (N-1)/N`` (right touchdown at 0).
    phases : ContactPhases
    stride_s : float
        Stride duration (s).
    speed_m_s : float
        Mean forward speed: the root advances ``speed * stride_s`` per stride.
    skeleton : Skeleton
    flex_toes : bool
        See :func:`plant_feet`.
    n_grid : int
        Uniform samples per stride (the contact events are added to them).

    Returns
    -------
    grid : ndarray, shape (M,)
        Phases from 0 to 1 inclusive.
    values : ndarray, shape (M, 72)
        The poses at those phases with the derived root translation; ``values[-1]`` is ``values[0]`` moved ``speed * stride_s``
        forward.  ``Pelvis.tx`` minus the steady progression and ``Pelvis.tz``
        have zero mean over the stride.
    """
    from scipy.interpolate import CubicSpline

    N = len(cycle)
    spline = CubicSpline(np.arange(N + 1) / N, np.vstack([cycle, cycle[:1]]), axis=0,
                         bc_type="periodic")
    events = [phases.right_toe_off, phases.left_strike, phases.left_toe_off]
    grid = np.union1d(np.linspace(0.0, 1.0, int(n_grid) + 1), events)
    contact = phases.contact(grid)
    contact[-1] = (True, False)  # phase 1 is the next right touchdown
    L = speed_m_s * stride_s
    values = plant_feet(spline(grid % 1.0), grid * stride_s, contact, skeleton,
                        spans=[(0, len(grid) - 1, L, 0.0)])
    # centre: forward position minus the steady progression, and lateral position, mean 0
    w = np.diff(grid)
    for j, trend in ((0, L * grid), (2, 0.0 * grid)):
        y = values[:, j] - trend
        values[:, j] -= np.sum(w * 0.5 * (y[1:] + y[:-1]))
    return grid, values
