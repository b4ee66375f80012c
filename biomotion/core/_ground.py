"""The ground a running motion stands on: contact phases, foot points, the toes' bend.

- :class:`ContactPhases`: one stride's touchdowns and toe-offs as fractions
  of it (right touchdown at 0), valid for running (a flight after each
  stance);
- :func:`foot_points`: heel, ball (toe joint) and toe tip of both feet, the
  points a foot touches the floor with;
- :func:`bent_toe`: the toe flexion that keeps a toe tip off the floor (a
  rigid foot pitched heel-up points its tip into the floor; real toes bend
  at the metatarsophalangeal joint instead).

How a motion's feet are held on this floor: :mod:`biomotion.core._foot_lock`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._skeleton import SEGMENTS, Skeleton, rotation_matrices

__all__ = ["GRAVITY", "ContactPhases"]

#: Standard gravity (m/s^2).
GRAVITY = 9.80665
#: Each flight lasts at least this fraction of the stride (see ContactPhases.limited).
MIN_FLIGHT = 0.02
_FOOT_POINTS = ("Heel", "Ball", "ToeTip")
#: Largest toe extension used to keep a toe tip off the floor (deg).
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


def toe_tip_vectors(toe_zxy: np.ndarray, tip: np.ndarray) -> np.ndarray:
    """The toe tip's offset turned by the toe's own x and y angles (n, 3): the tip is then
    ``ball + R_foot @ Rz(toe z) @ w``."""
    return np.einsum("nij,j->ni", rotation_matrices(
        np.column_stack([np.zeros(len(toe_zxy)), toe_zxy[:, 1:]])), tip)


def bent_toe(R_foot: np.ndarray, ball_y: np.ndarray, toe_zxy: np.ndarray, tip: np.ndarray,
             max_deg: float = MAX_TOE_DEG, floor_y=0.0, w: np.ndarray | None = None
             ) -> np.ndarray:
    """Toe flexion (``<Side>Toe.z``, deg) that keeps the toe tip on or above the floor.

    Where the tip is above ``floor_y`` the toe keeps its own angle; where it
    would be below, the flexion is raised (the toe extends) to the smallest
    angle that puts the tip at ``floor_y``, ``max_deg`` at most.

    Parameters
    ----------
    R_foot : ndarray, shape (n, 3, 3)
        The foot's global rotation.
    ball_y : ndarray, shape (n,)
        Height of the toe joint (m).
    toe_zxy : ndarray, shape (n, 3)
        The toe's own angles (deg).
    tip : ndarray, shape (3,)
        The toe's end site (m, toe frame).
    max_deg : float
    floor_y : float or ndarray, shape (n,)
        The lowest height the tip may take (m; 0: the floor).
    w : ndarray, shape (n, 3), optional
        :func:`toe_tip_vectors` of ``toe_zxy`` and ``tip``, when the caller has them.

    Returns
    -------
    ndarray, shape (n,)
    """
    # tip - ball = R_foot Rz(theta) w, w the tip offset turned by the toe's own x, y angles;
    # its height is A cos(theta) + B sin(theta) + R_foot[1, 2] w_z
    w = toe_tip_vectors(toe_zxy, tip) if w is None else w
    R = R_foot
    A = R[:, 1, 0] * w[:, 0] + R[:, 1, 1] * w[:, 1]
    B = R[:, 1, 1] * w[:, 0] - R[:, 1, 0] * w[:, 1]
    C = floor_y - ball_y - R[:, 1, 2] * w[:, 2]
    theta = np.radians(toe_zxy[:, 0])
    out = toe_zxy[:, 0].astype(float).copy()
    below = A * np.cos(theta) + B * np.sin(theta) < C - 1e-9
    if below.any():
        # above the floor for theta in (phi - delta, phi + delta), delta = acos(C / amp):
        # extending the toe (raising theta) enters that interval at phi - delta
        amp = np.hypot(A, B)
        root = np.arctan2(B, A) - np.arccos(np.clip(C / amp, -1.0, 1.0))
        turn = (root - theta + 1e-9) % (2 * np.pi) - 1e-9  # the first such angle above theta
        out[below] = np.minimum(np.degrees(theta + turn)[below], max_deg)
    return out
