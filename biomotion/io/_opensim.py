"""OpenSim / SIMM ``.mot`` joint-coordinate files mapped onto the canonical skeleton.

The mapping (table in ``docs/importers.md``) assumes the coordinate names and
joint axes of the gait2392 family of OpenSim models (gait2392, Hamner 2010
full-body, Rajagopal 2016): ground, pelvis, hip and lumbar joints are
``CustomJoint`` s whose three rotations are body-fixed about Z, X, Y, the
canonical order, so those angles copy over without conversion.  The left side
of those models has its frontal and axial axes mirrored (``-X``, ``-Y``), so a
positive coordinate is the same anatomical motion on both sides; the canonical
left ``.x`` and ``.y`` are plain Euler angles about ``+X`` and ``+Y`` and so
take the opposite sign.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.spatial.transform import Rotation

from ..core._errors import DataError
from ..core._limits import MAX_READ_FRAMES
from ..core._ground import _FOOT_POINTS, foot_points
from ..core._motion import Motion
from ..core._skeleton import N_VARIABLES, VARIABLES, Skeleton
from ._plausibility import check_angle_units, check_frame_time

__all__ = ["read_mot", "read_mot_table", "MOT_MAPPING", "LUMBAR_SEGMENTS", "NEUTRAL_VALUES", "SUBTALAR_AXIS",
           "ARM_RETARGET_DEG",
           "HIP_CENTRE_OFFSET", "LEG_COORDINATES", "floor_height"]

#: Spine segments sharing the single OpenSim lumbar joint, pelvis to thorax.
LUMBAR_SEGMENTS: tuple[str, ...] = ("L5", "L3", "T12", "T8")

#: gait2392's right subtalar axis in the calcaneus frame; the left one mirrors
#: X and Y.  Projected onto the foot's axes (small-angle approximation).
SUBTALAR_AXIS: tuple[float, float, float] = (0.78717961, 0.60474746, -0.12094949)


def _side_rows() -> list[tuple[str, str, float]]:
    rows = []
    for suffix, side, mirror in (("_r", "Right", 1.0), ("_l", "Left", -1.0)):
        rows += [
            (f"hip_flexion{suffix}", f"{side}UpperLeg.z", 1.0),
            (f"hip_adduction{suffix}", f"{side}UpperLeg.x", mirror),
            (f"hip_rotation{suffix}", f"{side}UpperLeg.y", mirror),
            (f"knee_angle{suffix}", f"{side}LowerLeg.z", 1.0),
            (f"ankle_angle{suffix}", f"{side}Foot.z", 1.0),
            (f"mtp_angle{suffix}", f"{side}Toe.z", 1.0),
            (f"arm_flex{suffix}", f"{side}UpperArm.z", 1.0),
            (f"arm_add{suffix}", f"{side}UpperArm.x", mirror),
            (f"arm_rot{suffix}", f"{side}UpperArm.y", mirror),
            (f"elbow_flex{suffix}", f"{side}ForeArm.z", 1.0),
            (f"pro_sup{suffix}", f"{side}ForeArm.y", mirror),
            (f"wrist_flex{suffix}", f"{side}Hand.z", 1.0),
            (f"wrist_dev{suffix}", f"{side}Hand.x", mirror),
        ]
    return rows


#: One-to-one copies: (OpenSim coordinate, canonical variable, sign).  The
#: lumbar joint (split over :data:`LUMBAR_SEGMENTS`) and the subtalar joint
#: (projected onto ``Foot.x``/``.y``/``.z``) are handled separately.
MOT_MAPPING: tuple[tuple[str, str, float], ...] = tuple(
    [
        ("pelvis_tx", "Pelvis.tx", 1.0),
        ("pelvis_ty", "Pelvis.ty", 1.0),
        ("pelvis_tz", "Pelvis.tz", 1.0),
        ("pelvis_tilt", "Pelvis.z", 1.0),
        ("pelvis_list", "Pelvis.x", 1.0),
        ("pelvis_rotation", "Pelvis.y", 1.0),
    ]
    + _side_rows()
)

#: Coordinate values that correspond to the canonical rest pose (0).  The
#: forearm's ``pro_sup`` is 90 deg with the palm facing the thigh in the
#: gait2392-family arm (Hamner's runners hold it at 55-137 deg, centred on 90);
#: the canonical rest pose has that neutral forearm, so it is re-zeroed there.
NEUTRAL_VALUES: dict[str, float] = {"pro_sup_r": 90.0, "pro_sup_l": 90.0}

#: Retargeting of the gait2392-family (Holzbaur 2005) arm onto the canonical skeleton (deg,
#: added to ``UpperArm.x`` and ``UpperArm.y``, mirrored on the left).  The canonical
#: shoulders are Winter's biacromial ones (0.1295 H from the midline, the Holzbaur
#: shoulder 0.094 H) and its arm is straight, so the same coordinates put the hands
#: 0.037-0.040 H further from the trunk; these offsets, fitted by least squares to the
#: Holzbaur arm's hand positions over the 32 Hamner trials, bring them back to within
#: 0.0045 H (RMS).  Refit: ``scripts/fit_arm_retarget.py`` (card: calibration/arms.json).
ARM_RETARGET_DEG: dict[str, float] = {"adduction": 1.3, "internal_rotation": 12.3}

#: Midpoint of the two hip joint centres in the pelvis frame of the gait2392-family
#: models (hip joints at (-0.0707, -0.0661, +-0.0835) m from the pelvis origin),
#: for the generic model's stature :data:`_MODEL_HEIGHT_M`; scaled with body height.
HIP_CENTRE_OFFSET: tuple[float, float, float] = (-0.0707, -0.0661, 0.0)
#: Stature of the unscaled generic gait2392 model (m), the reference of the scaling.
_MODEL_HEIGHT_M = 1.80
#: Coordinates step 1 needs: without the legs there are no foot strikes.
LEG_COORDINATES: tuple[str, ...] = tuple(f"{c}{s}" for s in ("_r", "_l")
                                         for c in ("hip_flexion", "knee_angle", "ankle_angle"))
_PELVIS_ANGLES = ("pelvis_tilt", "pelvis_list", "pelvis_rotation")
_LUMBAR = ("lumbar_extension", "lumbar_bending", "lumbar_rotation")
_TRANSLATIONS = ("_tx", "_ty", "_tz")
_STEP_TOLERANCE = 0.01


def _parse_header(lines: list[str], source: str) -> tuple[int, dict[str, str]]:
    """Index of the ``endheader`` line and the ``key=value`` pairs before it."""
    fields: dict[str, str] = {}
    for i, line in enumerate(lines):
        text = line.strip()
        if text.lower() == "endheader":
            return i, fields
        if "=" in text:
            key, _, value = text.partition("=")
            fields[key.strip().lower()] = value.strip()
    raise DataError(
        "no 'endheader' line; expected an OpenSim/SIMM .mot header ending in a line "
        "'endheader', then a line of column labels starting with 'time'",
        source,
    )


def _parse_table(lines: list[str], start: int, source: str) -> tuple[list[str], np.ndarray, list[int]]:
    """Column labels and the numeric table after the header (file line numbers kept)."""
    k = start
    while k < len(lines) and not lines[k].strip():
        k += 1
    if k >= len(lines):
        raise DataError("no column labels after 'endheader'; expected a line starting "
                        "with 'time'", source, f"line {start + 1}")
    labels = lines[k].split()
    if labels[0].lower() != "time":
        raise DataError(f"first column label is {labels[0]!r}; expected 'time' "
                        "(the line after 'endheader' holds the column labels)",
                        source, f"line {k + 1}")
    dupes = sorted({c for c in labels if labels.count(c) > 1})
    if dupes:
        raise DataError(f"duplicate column labels {dupes}; expected unique coordinate names",
                        source, f"line {k + 1}")
    rows, line_numbers = [], []
    for n, line in enumerate(lines[k + 1:], start=k + 2):
        cells = line.split()
        if not cells:
            continue
        if len(cells) != len(labels):
            raise DataError(f"{len(cells)} values; expected {len(labels)} (one per column label)",
                            source, f"line {n}")
        try:
            row = [float(c) for c in cells]
        except ValueError:
            bad = next(j for j, c in enumerate(cells) if not _is_float(c))
            raise DataError(f"non-numeric value {cells[bad]!r} in column {labels[bad]!r}; "
                            "expected a number", source, f"line {n}") from None
        finite = [math.isfinite(v) for v in row]
        if not all(finite):
            bad = finite.index(False)
            raise DataError(f"non-finite value {cells[bad]!r} in column {labels[bad]!r}; expected "
                            "a finite number (fill gaps before import)", source, f"line {n}")
        rows.append(row)
        line_numbers.append(n)
        if len(rows) > MAX_READ_FRAMES:
            raise DataError(f"more than {MAX_READ_FRAMES} frames; a trial read may have at most "
                            f"{MAX_READ_FRAMES} (docs/security.md): cut the trial to its "
                            "running part", source, f"line {n}")
    if len(rows) < 2:
        raise DataError(f"{len(rows)} data row(s); expected at least 2 frames", source)
    return labels, np.array(rows), line_numbers


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _frame_time(time: np.ndarray, line_numbers: list[int], source: str) -> float:
    """Median time step; every step must be within 1 % of it (uniform sampling)."""
    steps = np.diff(time)
    dt = float(np.median(steps))
    if not dt > 0:
        raise DataError(f"median time step {dt!r} s; expected increasing times", source)
    bad = np.flatnonzero(np.abs(steps - dt) > _STEP_TOLERANCE * dt)
    if bad.size:
        j = int(bad[0])
        raise DataError(
            f"time step {steps[j]:.6g} s from t={time[j]:.6g} to t={time[j + 1]:.6g} differs from "
            f"the median step {dt:.6g} s by more than 1%; expected uniform sampling "
            f"({bad.size} irregular step(s); resample or split the trial)",
            source, f"line {line_numbers[j + 1]}",
        )
    return dt


def _split_lumbar(angles: np.ndarray, n_parts: int) -> np.ndarray:
    """Equal exact parts of the lumbar rotation: ``n_parts`` copies compose to it.

    Parameters
    ----------
    angles : ndarray, shape (n_frames, 3)
        Extension (Z), bending (X), rotation (Y), degrees, body-fixed Z-X-Y.

    Returns
    -------
    ndarray, shape (n_frames, 3)
        Z, X, Y Euler angles (deg) of the ``1/n_parts`` power of that rotation.
    """
    whole = Rotation.from_euler("ZXY", angles, degrees=True)
    part = Rotation.from_rotvec(whole.as_rotvec() / n_parts)
    return part.as_euler("ZXY", degrees=True)


def _read_motion_table(path, expected: str):
    """Header fields, column labels, numeric table and file line numbers of an OpenSim motion file.

    Shared by :func:`read_mot` and :func:`biomotion.read_grf`; ``expected``
    names the kind of file in the "not found" error.
    """
    path = Path(path)
    source = str(path)
    if not path.is_file():
        raise DataError(f"file not found (resolved: {path.resolve()}); expected {expected}", source)
    try:
        lines = path.read_text(encoding="utf-8", errors="strict").splitlines()
    except UnicodeDecodeError as exc:
        raise DataError(f"not a text file ({exc.reason} at byte {exc.start}); expected an "
                        "OpenSim .mot text file", source) from None
    end, fields = _parse_header(lines, source)
    labels, table, line_numbers = _parse_table(lines, end + 1, source)
    return source, fields, labels, table, line_numbers


def read_mot_table(path) -> pd.DataFrame:
    """The numeric table of an OpenSim motion file as written, before any mapping.

    The columns are the file's labels (``time`` then the coordinates, in the
    file's own units: see its ``inDegrees`` header line), checked as
    :func:`read_mot` checks them; :func:`read_mot` maps the same table onto
    the canonical skeleton.

    Returns
    -------
    DataFrame, shape (n_frames, n_columns)

    Raises
    ------
    DataError
        Missing or unreadable file, or a bad header or cell (with its line).
    """
    _, _, labels, table, _ = _read_motion_table(path, "an OpenSim .mot file")
    return pd.DataFrame(table, columns=labels)


def _hip_centre(values: np.ndarray, height_m: float) -> np.ndarray:
    """Root translation moved from the OpenSim pelvis origin to the hip-centre midpoint.

    The canonical root is the midpoint of the hip joints (the legs hang from
    it with no offset), while OpenSim's ``pelvis_t*`` locate the pelvis
    origin, about 6.6 cm above and 7 cm in front of it; the offset turns with
    the pelvis (``pelvis_tilt/list/rotation``, body-fixed Z-X-Y).
    """
    offset = np.array(HIP_CENTRE_OFFSET) * height_m / _MODEL_HEIGHT_M
    pelvis = Rotation.from_euler("ZXY", values[:, 3:6], degrees=True)
    return values[:, :3] + pelvis.apply(offset)


def floor_height(values: np.ndarray, skeleton: Skeleton) -> float:
    """Height of the floor the feet stand on, from the feet at mid-stance (m).

    Mid-stance is taken where a foot passes beneath the hips: the midpoint of
    its heel and toe tip crosses the hip centre backwards along the pelvis'
    forward axis (in swing the foot moves forwards relative to the body, in
    stance backwards).  The floor is the median, over those instants of both
    feet, of the foot's lowest point (heel, toe joint or toe tip).

    Parameters
    ----------
    values : ndarray, shape (n_frames, 72)
        Canonical motion (root translation as :meth:`Skeleton.global_transforms` takes it).
    skeleton : Skeleton

    Returns
    -------
    float
        NaN when no foot passes beneath the hips (no stance in the trial).
    """
    rot, pos = skeleton.global_transforms(values)
    points = foot_points(skeleton, (rot, pos))
    forward = rot[:, 0, :, 0].copy()
    forward[:, 1] = 0.0
    forward /= np.maximum(np.linalg.norm(forward, axis=1, keepdims=True), 1e-12)
    heights = []
    for side in ("Right", "Left"):
        heel, tip = points[f"{side}Heel"], points[f"{side}ToeTip"]
        low = np.min([points[f"{side}{p}"][:, 1] for p in _FOOT_POINTS], axis=0)
        along = np.einsum("ij,ij->i", 0.5 * (heel + tip) - pos[:, 0], forward)
        k = np.flatnonzero((along[:-1] > 0) & (along[1:] <= 0))
        frac = along[k] / (along[k] - along[k + 1])
        heights.append(low[k] + frac * (low[k + 1] - low[k]))
    heights = np.concatenate(heights)
    return float(np.median(heights)) if len(heights) else float("nan")


def _check_row_count(fields: dict, time: np.ndarray, line_numbers: list[int], source: str
                     ) -> None:
    """Fewer rows than the header's ``nRows``: a gap in the middle (named by its lines and
    times) or a file that ends early."""
    expected = fields.get("nrows", fields.get("datarows"))
    if expected is None or not (expected.isascii() and expected.isdigit()) \
            or len(time) >= int(expected):
        return
    missing = int(expected) - len(time)
    steps = np.diff(time)
    dt = float(np.median(steps)) if len(steps) else 0.0
    j = int(np.argmax(steps)) if len(steps) else 0
    if dt > 0 and steps[j] > (1 + _STEP_TOLERANCE) * dt:
        raise DataError(
            f"{len(time)} data rows but the header says nRows={expected}: a gap between "
            f"t={time[j]:.6g} and t={time[j + 1]:.6g} s (line {line_numbers[j]} to line "
            f"{line_numbers[j + 1]}) where about {round(steps[j] / dt) - 1} rows of "
            f"{dt:.6g} s are missing; expected every frame (fill or split the trial)",
            source, f"line {line_numbers[j + 1]}")
    raise DataError(f"{len(time)} data rows but the header says nRows={expected}; the file "
                    f"ends early at t={time[-1]:.6g} s, line {line_numbers[-1]} ({missing} "
                    "rows missing at the end: truncated?)", source)


def _place(values: np.ndarray, height_m: float, ground: str, source: str) -> Skeleton:
    """Put the root of ``values`` (in place) on the canonical skeleton of ``height_m``: the
    hip-centre midpoint, as a displacement from the rest pose, on the floor by the feet
    (``ground="feet"``, after :func:`_check_legs`); returns the skeleton."""
    skeleton = Skeleton.from_height(height_m)
    values[:, :3] = _hip_centre(values, height_m) - skeleton.offsets[0]
    if ground == "feet":
        floor = floor_height(values, skeleton)
        if np.isfinite(floor):
            _check_legs(floor, skeleton, height_m, source)
            values[:, 1] -= floor
    return skeleton


def _check_legs(floor: float, skeleton: Skeleton, height_m: float, source: str) -> None:
    """The body height given must fit the trial, within the hard bound of
    :data:`~biomotion.core._table_checks.TRIAL_TOLERANCE`: the feet at mid-stance
    (``floor``, m above y = 0 when the skeleton's legs are too short) put the trial's hip
    height at ``hip + floor``, against the skeleton's ``hip`` (Winter's 0.530 H)."""
    from ..core._table_checks import TRIAL_TOLERANCE  # noqa: PLC0415

    hip = float(skeleton.offsets[0][1])
    implied = height_m * (hip + floor) / hip
    hard = TRIAL_TOLERANCE["height_m"][1]
    if implied <= 0 or abs(height_m / implied - 1) > hard:
        side = "above" if floor > 0 else "below"
        raise DataError(f"on a {height_m:g} m skeleton the feet at mid-stance lie "
                        f"{abs(floor):.2f} m {side} the floor: this trial's legs fit a body "
                        f"of about {implied:.2f} m; expected a body height (height_m) within "
                        f"{100 * hard:g} % of it: check the height given", source)


def read_mot(path, *, height_m: float | None = None, ground: str = "feet") -> Motion:
    """Read an OpenSim/SIMM ``.mot`` joint-coordinate file into the canonical skeleton.

    Parameters
    ----------
    path : str or Path
        A ``.mot`` (or ``.sto``) file: header up to a line ``endheader``, then
        whitespace-separated columns with ``time`` (s) first.  Angles are
        degrees unless the header says ``inDegrees=no``.
    height_m : float, optional
        Body height (m).  When given, the body is placed on the canonical
        skeleton of that height (attached as ``Motion.skeleton``): the root
        moves from OpenSim's pelvis origin to the hip-joint-centre midpoint
        (:data:`HIP_CENTRE_OFFSET`, scaled with height, turning with the
        pelvis), and ``Pelvis.tx/ty/tz`` become its displacement from the rest
        position (``Skeleton.offsets[0]``), the root convention of
        :func:`biomotion.read_bvh` and forward kinematics.  When omitted,
        ``Pelvis.t*`` are OpenSim's pelvis origin, unchanged.
    ground : {"feet", "model"}
        With ``height_m``: ``"feet"`` (default) then checks the height
        against the feet and corrects it, so that the feet at mid-stance
        stand on ``y = 0`` (:func:`floor_height`; the canonical proportions
        need not match the subject's scaled model); ``"model"`` keeps the
        placement from the hip-centre offset alone.

    Returns
    -------
    Motion
        ``values`` shape (n_frames, 72) in :data:`biomotion.VARIABLES` order,
        ``frame_time`` the median time step.  ``observed`` is True for
        variables fed by a column of the file that is not 0 in every frame
        (a coordinate locked in the model, e.g. subtalar, mtp and wrists in
        Hamner & Delp 2013, is not a measurement).  Segments without an
        OpenSim counterpart (Neck, Head, shoulders) hold 0 (neutral).

    Raises
    ------
    DataError
        Missing file, malformed header, a row with the wrong number of values
        or a non-numeric / non-finite cell (line named), fewer than 2 frames,
        non-uniform sampling (steps varying by more than 1 %), a time step
        outside 0.001-1 s (e.g. milliseconds), no known coordinate columns,
        a missing leg coordinate (:data:`LEG_COORDINATES`), angles whose range
        contradicts ``inDegrees`` (radians labelled as degrees, or the
        reverse), or fewer rows than the header's ``nRows``.

    Notes
    -----
    ``Pelvis.tx/ty/tz`` are OpenSim's pelvis origin in the ground frame (m),
    unchanged; on a treadmill they barely travel.  The lumbar joint is split
    over L5, L3, T12 and T8 into four equal rotations whose composition is the
    OpenSim lumbar rotation exactly.  See ``docs/importers.md`` for the full
    mapping, signs and approximations.
    """
    if ground not in ("feet", "model"):
        raise ValueError(f"ground={ground!r}; expected 'feet' or 'model'")
    source, fields, labels, table, line_numbers = _read_motion_table(path, "an OpenSim .mot file")
    _check_row_count(fields, table[:, 0], line_numbers, source)
    in_degrees = fields.get("indegrees", "yes").lower()
    if in_degrees not in ("yes", "no"):
        raise DataError(f"inDegrees={in_degrees!r}; expected 'yes' or 'no'", source)
    columns = {name: table[:, j] for j, name in enumerate(labels)}
    angles = [name for name in labels[1:] if not name.endswith(_TRANSLATIONS)]
    if in_degrees == "no":
        for name in angles:
            columns[name] = np.degrees(columns[name])
    frame_time = _frame_time(columns[labels[0]], line_numbers, source)
    check_frame_time(frame_time, source, f"line {line_numbers[1]}", what="time step")
    missing = [c for c in LEG_COORDINATES if c not in columns]
    if missing and any(c in columns for c, _, _ in MOT_MAPPING):
        raise DataError(f"no leg coordinate(s) {missing}; expected {list(LEG_COORDINATES)}: "
                        "foot strikes are found from the legs", source)
    if angles:
        check_angle_units(np.column_stack([columns[a] for a in angles]), angles, source,
                          declared="degrees" if in_degrees == "yes" else "radians",
                          world=_PELVIS_ANGLES,
                          fix=(" (set 'inDegrees=no' in the header if the file holds radians)"
                               if in_degrees == "yes" else
                               " (set 'inDegrees=yes' in the header if the file holds degrees)"))

    n = len(table)
    values = np.zeros((n, N_VARIABLES))
    observed = np.zeros(N_VARIABLES, bool)
    used = 0

    def measured(name: str) -> bool:
        return name in columns and bool(np.any(columns[name] != 0.0))

    for name, var, sign in MOT_MAPPING:
        if name in columns:
            used += 1
            j = VARIABLES.index(var)
            values[:, j] = sign * (columns[name] - NEUTRAL_VALUES.get(name, 0.0))
            observed[j] |= measured(name)
    for suffix, side, mirror in (("_r", "Right", 1.0), ("_l", "Left", -1.0)):
        for coord, axis, key in (("arm_add", "x", "adduction"),
                                 ("arm_rot", "y", "internal_rotation")):
            if measured(f"{coord}{suffix}"):
                values[:, VARIABLES.index(f"{side}UpperArm.{axis}")] += \
                    mirror * ARM_RETARGET_DEG[key]
    if any(name in columns for name in _LUMBAR):
        used += 1
        lumbar = np.column_stack([columns.get(name, np.zeros(n)) for name in _LUMBAR])
        part = _split_lumbar(lumbar, len(LUMBAR_SEGMENTS))
        any_measured = any(measured(name) for name in _LUMBAR)
        for seg in LUMBAR_SEGMENTS:
            for k, axis in enumerate("zxy"):
                j = VARIABLES.index(f"{seg}.{axis}")
                values[:, j] = part[:, k]
                observed[j] = any_measured
    for suffix, side, mirror in (("_r", "Right", 1.0), ("_l", "Left", -1.0)):
        name = f"subtalar_angle{suffix}"
        if name in columns:
            used += 1
            ux, uy, uz = SUBTALAR_AXIS
            theta = columns[name]
            for axis, weight in (("x", mirror * ux), ("y", mirror * uy), ("z", uz)):
                j = VARIABLES.index(f"{side}Foot.{axis}")
                values[:, j] += weight * theta
                observed[j] |= measured(name)
    if used == 0:
        raise DataError(
            f"none of the columns {labels[1:6]}... is a known OpenSim coordinate; expected "
            "gait2392-style names such as 'pelvis_tilt', 'hip_flexion_r', 'knee_angle_r'",
            source,
        )
    skeleton = None if height_m is None else _place(values, height_m, ground, source)
    return Motion(values, frame_time, observed, skeleton=skeleton, source=source,
                  start_time=float(columns[labels[0]][0]))
