"""The canonical 23-segment skeleton, its 72 motion variables and forward kinematics.

Coordinate frame (global and, in the rest pose, every segment's local frame):
``+X`` forward (the running direction), ``+Y`` up, ``+Z`` to the runner's right.
This is OpenSim's ground frame, so OpenSim joint coordinates map onto it with
their own signs (see ``docs/conventions.md``).

Each segment has three Euler angles in degrees, relative to its parent (the
pelvis: relative to the global frame), applied as intrinsic rotations in the
order Z, X, Y (``R = Rz @ Rx @ Ry``), which is the BVH channel order
``Zrotation Xrotation Yrotation`` of Xsens MVN files and the order of OpenSim's
hip (flexion about Z, adduction about X, rotation about Y).  For the right
side, a positive ``.z`` is flexion of the hip and dorsiflexion of the ankle
(knee flexion is negative), a positive ``.x`` is adduction and a positive ``.y``
internal rotation; on the left side ``.x`` and ``.y`` change sign.

Segment lengths scale with body height H by the proportions of Winter (2009),
*Biomechanics and Motor Control of Human Movement*, 4th ed., Fig. 4.1 (after
Drillis & Contini 1966).  Winter gives one trunk length (hip to shoulder,
0.288 H); its split into the five spine levels below is our documented
assumption, not a published table.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "SEGMENTS",
    "PARENTS",
    "ROTATION_AXES",
    "TRANSLATION_VARIABLES",
    "VARIABLES",
    "N_VARIABLES",
    "Skeleton",
    "variable_index",
    "rotation_matrices",
    "centre_of_mass_from_points",
]

#: The 23 segments, parents before children (Xsens MVN names).
SEGMENTS: tuple[str, ...] = (
    "Pelvis", "L5", "L3", "T12", "T8", "Neck", "Head",
    "RightShoulder", "RightUpperArm", "RightForeArm", "RightHand",
    "LeftShoulder", "LeftUpperArm", "LeftForeArm", "LeftHand",
    "RightUpperLeg", "RightLowerLeg", "RightFoot", "RightToe",
    "LeftUpperLeg", "LeftLowerLeg", "LeftFoot", "LeftToe",
)

#: Parent of each segment (``None`` for the root).
PARENTS: dict[str, str | None] = {
    "Pelvis": None, "L5": "Pelvis", "L3": "L5", "T12": "L3", "T8": "T12",
    "Neck": "T8", "Head": "Neck",
    "RightShoulder": "T8", "RightUpperArm": "RightShoulder",
    "RightForeArm": "RightUpperArm", "RightHand": "RightForeArm",
    "LeftShoulder": "T8", "LeftUpperArm": "LeftShoulder",
    "LeftForeArm": "LeftUpperArm", "LeftHand": "LeftForeArm",
    "RightUpperLeg": "Pelvis", "RightLowerLeg": "RightUpperLeg",
    "RightFoot": "RightLowerLeg", "RightToe": "RightFoot",
    "LeftUpperLeg": "Pelvis", "LeftLowerLeg": "LeftUpperLeg",
    "LeftFoot": "LeftLowerLeg", "LeftToe": "LeftFoot",
}

#: Euler order of the canonical rotations (intrinsic, BVH channel order).
ROTATION_AXES: str = "zxy"

#: Root translation (m): forward, vertical, lateral (right).
TRANSLATION_VARIABLES: tuple[str, ...] = ("Pelvis.tx", "Pelvis.ty", "Pelvis.tz")

#: The 72 motion variables, in the column order used everywhere.
VARIABLES: tuple[str, ...] = TRANSLATION_VARIABLES + tuple(
    f"{seg}.{axis}" for seg in SEGMENTS for axis in ROTATION_AXES
)
N_VARIABLES: int = len(VARIABLES)

_PARENT_INDEX = np.array(
    [-1 if PARENTS[s] is None else SEGMENTS.index(PARENTS[s]) for s in SEGMENTS]
)

# Joint offsets from the parent joint in the rest pose, as fractions of
# height H (Winter 2009, Fig. 4.1: hip 0.530 H, knee 0.285 H, ankle 0.039 H,
# shoulder 0.818 H, chin 0.870 H, shoulder width 0.259 H, hip width 0.191 H,
# upper arm 0.186 H, forearm 0.146 H, hand 0.108 H, foot length 0.152 H).
# Left segments mirror the right ones in Z.
_OFFSETS_H: dict[str, tuple[float, float, float]] = {
    "Pelvis": (0.0, 0.530, 0.0),
    "L5": (0.0, 0.050, 0.0),
    "L3": (0.0, 0.050, 0.0),
    "T12": (0.0, 0.050, 0.0),
    "T8": (0.0, 0.060, 0.0),
    "Neck": (0.0, 0.078, 0.0),
    "Head": (0.0, 0.052, 0.0),
    "RightShoulder": (0.0, 0.060, 0.030),
    "RightUpperArm": (0.0, 0.018, 0.0995),
    "RightForeArm": (0.0, -0.186, 0.0),
    "RightHand": (0.0, -0.146, 0.0),
    "RightUpperLeg": (0.0, 0.0, 0.0955),
    "RightLowerLeg": (0.0, -0.245, 0.0),
    "RightFoot": (0.0, -0.246, 0.0),
    "RightToe": (0.080, -0.039, 0.0),
}
# End sites (BVH "End Site") of the leaf segments, as fractions of H.
_END_SITES_H: dict[str, tuple[float, float, float]] = {
    "Head": (0.0, 0.130, 0.0),
    "RightHand": (0.0, -0.108, 0.0),
    "RightToe": (0.032, 0.0, 0.0),
}
# Heel point in the foot frame (not a joint): used for foot-strike detection.
_HEEL_H = (-0.040, -0.039, 0.0)

# Segment masses (fraction of body mass) and centre-of-mass positions (fraction
# of the way from the proximal to the distal point), after de Leva (1996),
# J Biomech 29:1223-1230, Table 4 (males).  The trunk's three parts map onto
# Pelvis->L3 (lower), L3->T8 (middle) and T8->Neck (upper); the head+neck
# segment runs from the neck joint to the head's end site; the foot from the
# heel to the toe tip.  (proximal, distal, mass fraction, COM fraction); a
# distal name ending in "@site" is that segment's end site.
_MASSES = (
    ("Pelvis", "L3", 0.1117, 0.6115),
    ("L3", "T8", 0.1633, 0.4502),
    ("T8", "Neck", 0.1596, 0.7001),
    ("Neck", "Head@site", 0.0694, 0.5002),
) + tuple(
    row
    for side in ("Right", "Left")
    for row in (
        (f"{side}UpperArm", f"{side}ForeArm", 0.0271, 0.5772),
        (f"{side}ForeArm", f"{side}Hand", 0.0162, 0.4574),
        (f"{side}Hand", f"{side}Hand@site", 0.0061, 0.7900),
        (f"{side}UpperLeg", f"{side}LowerLeg", 0.1416, 0.4095),
        (f"{side}LowerLeg", f"{side}Foot", 0.0433, 0.4459),
        (f"{side}Heel", f"{side}ToeTip", 0.0137, 0.4415),
    )
)


def centre_of_mass_from_points(points) -> np.ndarray:
    """Whole-body centre of mass from named points (de Leva 1996, males), shape (n, 3).

    Parameters
    ----------
    points : mapping of str to ndarray, shape (n, 3)
        The joint centres by segment name (``"Pelvis"``, ``"L3"``, ...), the
        end sites ``"Head@site"``, ``"RightHand@site"``, ``"LeftHand@site"``,
        and ``"RightHeel"``, ``"RightToeTip"``, ``"LeftHeel"``,
        ``"LeftToeTip"``: e.g. from another reader's forward kinematics of a
        BVH file in the canonical hierarchy.
    """
    total = sum(m for _, _, m, _ in _MASSES)
    return sum(m * ((1 - f) * np.asarray(points[a]) + f * np.asarray(points[b]))
               for a, b, m, f in _MASSES) / total


def _mirror(table: dict[str, tuple[float, float, float]]) -> dict[str, tuple[float, float, float]]:
    out = dict(table)
    for name, (x, y, z) in table.items():
        if name.startswith("Right"):
            out["Left" + name[len("Right"):]] = (x, y, -z)
    return out


def variable_index(name: str) -> int:
    """Column of a motion variable, e.g. ``variable_index("RightLowerLeg.z")``.

    Raises
    ------
    KeyError
        With the list of valid names when ``name`` is not one of them.
    """
    try:
        return VARIABLES.index(name)
    except ValueError:
        raise KeyError(
            f"unknown motion variable {name!r}; expected one of the 72 names "
            f"'Pelvis.tx', ..., 'LeftToe.y' (see biomotion.VARIABLES)"
        ) from None


def rotation_matrices(angles_deg: np.ndarray, order: str = ROTATION_AXES) -> np.ndarray:
    """Rotation matrices of intrinsic Euler angles.

    Parameters
    ----------
    angles_deg : ndarray, shape (..., 3)
        Angles in degrees, in the order of ``order``.
    order : str
        Axes, e.g. ``"zxy"`` meaning ``R = Rz @ Rx @ Ry`` (BVH convention).

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    angles_deg = np.asarray(angles_deg, dtype=float)
    if len(order) != 3 or set(order.lower()) - set("xyz"):
        raise ValueError(f"order={order!r}; expected three of the axes 'x', 'y', 'z', "
                         "e.g. 'zxy'")
    # The product of the three elementary rotations, built in closed form: scipy's
    # Rotation.from_euler goes through quaternions and was most of the time of
    # forward kinematics (a 300-frame motion: 5 ms of its 6 ms).
    rad = np.deg2rad(angles_deg)
    cos, sin = np.cos(rad), np.sin(rad)
    out = None
    for k, axis in enumerate(order.lower()):
        c, s = cos[..., k], sin[..., k]
        i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
        m = np.zeros(angles_deg.shape[:-1] + (3, 3))
        m[..., "xyz".index(axis), "xyz".index(axis)] = 1.0
        m[..., i, i] = c
        m[..., j, j] = c
        m[..., i, j] = -s
        m[..., j, i] = s
        out = m if out is None else out @ m
    return out


@dataclass(frozen=True)
class Skeleton:
    """Segment offsets of the canonical hierarchy.

    Parameters
    ----------
    offsets : ndarray, shape (23, 3)
        Each joint's position relative to its parent joint in the rest pose (m);
        the root's row is its rest position above the ground.
    end_sites : dict of str to ndarray, shape (3,)
        End-site offsets of leaf segments (m).
    heel : ndarray, shape (2, 3)
        Heel points in the right and left foot frames (m).
    """

    offsets: np.ndarray
    end_sites: dict
    heel: np.ndarray

    @classmethod
    def from_height(cls, height_m: float = 1.75) -> "Skeleton":
        """Skeleton scaled to a body height by Winter's proportions."""
        if not np.isfinite(height_m) or not 0.5 <= height_m <= 2.6:
            raise ValueError(
                f"height_m={height_m!r} is outside 0.5-2.6 m; give the body height in metres"
            )
        table = _mirror(_OFFSETS_H)
        offsets = np.array([table[s] for s in SEGMENTS]) * height_m
        sites = {k: np.array(v) * height_m for k, v in _mirror(_END_SITES_H).items()}
        heel = np.array([_HEEL_H, (_HEEL_H[0], _HEEL_H[1], -_HEEL_H[2])]) * height_m
        return cls(offsets=offsets, end_sites=sites, heel=heel)

    @property
    def height(self) -> float:
        """Standing height implied by the offsets (m): ground to head top."""
        head = SEGMENTS.index("Head")
        chain = [head]
        while _PARENT_INDEX[chain[-1]] >= 0:
            chain.append(_PARENT_INDEX[chain[-1]])
        top = sum(self.offsets[i, 1] for i in chain) + self.end_sites["Head"][1]
        return float(top - self.sole_height())

    def sole_height(self) -> float:
        """Lowest rest-pose point (heel or toe tip) relative to the ground plane y=0."""
        pos = self.forward_kinematics(np.zeros((1, N_VARIABLES)))[0]
        foot = SEGMENTS.index("RightFoot")
        toe = SEGMENTS.index("RightToe")
        return float(min(pos[foot, 1] + self.heel[0, 1], pos[toe, 1]))

    def global_transforms(self, motion_values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Global rotations and positions of every segment.

        Parameters
        ----------
        motion_values : ndarray, shape (n_frames, 72)
            Canonical motion variables (translations m, rotations deg).

        Returns
        -------
        rotations : ndarray, shape (n_frames, 23, 3, 3)
        positions : ndarray, shape (n_frames, 23, 3)
            Joint centres in metres, global frame.
        """
        values = np.atleast_2d(np.asarray(motion_values, dtype=float))
        if values.shape[-1] != N_VARIABLES:
            raise ValueError(
                f"motion has {values.shape[-1]} columns; expected {N_VARIABLES} (biomotion.VARIABLES)"
            )
        n = values.shape[0]
        local = rotation_matrices(values[:, 3:].reshape(n, len(SEGMENTS), 3))
        rot = np.empty_like(local)
        pos = np.empty((n, len(SEGMENTS), 3))
        for j, parent in enumerate(_PARENT_INDEX):
            if parent < 0:
                rot[:, j] = local[:, j]
                pos[:, j] = self.offsets[j] + values[:, :3]
            else:
                rot[:, j] = rot[:, parent] @ local[:, j]
                pos[:, j] = pos[:, parent] + rot[:, parent] @ self.offsets[j]
        return rot, pos

    def forward_kinematics(self, motion_values: np.ndarray) -> np.ndarray:
        """Joint centres (m) for each frame, shape (n_frames, 23, 3)."""
        return self.global_transforms(motion_values)[1]

    def landmarks(self, motion_values: np.ndarray | None = None, *,
                  transforms: tuple[np.ndarray, np.ndarray] | None = None) -> dict[str, np.ndarray]:
        """Heel and toe-tip positions of both feet, each shape (n_frames, 3).

        ``transforms`` (the output of :meth:`global_transforms`) saves
        recomputing the kinematics when the caller already has them.
        """
        return self._points(*(transforms or self.global_transforms(motion_values)))

    def centre_of_mass(self, motion_values: np.ndarray | None = None, *,
                       transforms: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """Whole-body centre of mass (m), shape (n_frames, 3).

        Segment masses and centre-of-mass positions of de Leva (1996, males),
        on the canonical segments (see ``_MASSES``): an estimate good to a few
        centimetres, used for its vertical acceleration at foot strike.
        ``transforms`` as for :meth:`landmarks`.
        """
        rot, pos = transforms or self.global_transforms(motion_values)
        points = self._points(rot, pos)
        for j, name in enumerate(SEGMENTS):
            points[name] = pos[:, j]
            if name in self.end_sites:
                points[f"{name}@site"] = pos[:, j] + rot[:, j] @ self.end_sites[name]
        return centre_of_mass_from_points(points)

    def _points(self, rot: np.ndarray, pos: np.ndarray) -> dict[str, np.ndarray]:
        out = {}
        for k, side in enumerate(("Right", "Left")):
            foot = SEGMENTS.index(f"{side}Foot")
            toe = SEGMENTS.index(f"{side}Toe")
            out[f"{side}Heel"] = pos[:, foot] + rot[:, foot] @ self.heel[k]
            out[f"{side}ToeTip"] = pos[:, toe] + rot[:, toe] @ self.end_sites[f"{side}Toe"]
        return out
