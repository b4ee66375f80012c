"""Anatomical names of the 72 variables: what a person reads instead of a code.

``RightLowerLeg.z`` is the right knee's flexion/extension, and flexion is
negative in the canonical frame (docs/architecture.md), the opposite of the
clinical convention.  This table says so for every variable, once, for every
place a person reads a variable: figure axes, app widgets, CSV data
dictionaries and the notebooks.

Sign conventions follow from the frame (``+X`` forward, ``+Y`` up, ``+Z``
right) and the Z-X-Y Euler angles of each segment relative to its parent.  On
the right side a positive ``.x`` is adduction and a positive ``.y`` internal
rotation; the left side's ``.x`` and ``.y`` are the same Euler angles, so there
they mean abduction and external rotation.  Where the anatomical direction of
a sign depends on an importer's convention rather than on geometry (wrist,
forearm), the row says whose convention it is.

Relation to the ISB recommendations (Wu et al. 2002, 2005) and the joint
coordinate system of Grood & Suntay (1983): the ``.z`` (flexion) axis is the
proximal segment's medio-lateral axis, ``.y`` the distal segment's long axis
and ``.x`` the floating axis between them, as in those conventions; the
Z-X-Y Euler order is the Cardan sequence that corresponds to them for the hip
and knee.  What differs is the sign of knee flexion (negative here, positive
clinically) and the left-side mirroring above.
"""

from __future__ import annotations

from functools import lru_cache

import pandas as pd

from ._skeleton import VARIABLES

__all__ = ["variable_table", "variable_label", "variable_name"]

_SIDES = ("Right", "Left")

# (segment without side, axis) -> (joint, motion, positive direction on the
# right side, on the left side).  A motion with one direction for both sides
# (flexion) has the same text twice.
_LIMB = {
    ("UpperLeg", "z"): ("hip", "flexion/extension", "flexion", "flexion"),
    ("UpperLeg", "x"): ("hip", "ab/adduction", "adduction", "abduction"),
    ("UpperLeg", "y"): ("hip", "internal/external rotation", "internal rotation",
                        "external rotation"),
    ("LowerLeg", "z"): ("knee", "flexion/extension", "extension, - = flexion",
                        "extension, - = flexion"),
    ("LowerLeg", "x"): ("knee", "ab/adduction (varus/valgus)", "adduction (varus)",
                        "abduction (valgus)"),
    ("LowerLeg", "y"): ("knee", "internal/external rotation", "internal rotation",
                        "external rotation"),
    ("Foot", "z"): ("ankle", "dorsi/plantarflexion", "dorsiflexion", "dorsiflexion"),
    ("Foot", "x"): ("ankle", "inversion/eversion", "inversion", "eversion"),
    ("Foot", "y"): ("ankle", "internal/external rotation (toe-in/out)", "toe-in", "toe-out"),
    ("Toe", "z"): ("toes", "extension/flexion", "extension (toes up)", "extension (toes up)"),
    ("Toe", "x"): ("toes", "inversion/eversion", "inversion", "eversion"),
    ("Toe", "y"): ("toes", "toe-in/out", "toe-in", "toe-out"),
    ("Shoulder", "z"): ("shoulder girdle", "axial rotation", "top rolls back", "top rolls back"),
    ("Shoulder", "x"): ("shoulder girdle", "elevation/depression", "depression", "elevation"),
    ("Shoulder", "y"): ("shoulder girdle", "protraction/retraction", "protraction",
                        "retraction"),
    ("UpperArm", "z"): ("shoulder", "flexion/extension", "flexion", "flexion"),
    ("UpperArm", "x"): ("shoulder", "ab/adduction", "adduction", "abduction"),
    ("UpperArm", "y"): ("shoulder", "internal/external rotation", "internal rotation",
                        "external rotation"),
    ("ForeArm", "z"): ("elbow", "flexion/extension", "flexion", "flexion"),
    ("ForeArm", "x"): ("elbow", "frontal (carrying angle)", "adduction", "abduction"),
    ("ForeArm", "y"): ("forearm", "pronation/supination", "pronation", "supination"),
    ("Hand", "z"): ("wrist", "flexion/extension", "flexion", "flexion"),
    ("Hand", "x"): ("wrist", "radial/ulnar deviation", "OpenSim wrist_dev",
                    "minus OpenSim wrist_dev"),
    ("Hand", "y"): ("wrist", "axial rotation", "internal rotation", "external rotation"),
}

# Midline segments: (joint, {axis: (motion, positive direction)}).
_SPINE_AXES = {"z": ("flexion/extension", "extension"),
               "x": ("lateral bending", "bending to the right"),
               "y": ("axial rotation", "turning to the left")}
_MIDLINE = {"L5": "lumbar L5", "L3": "lumbar L3", "T12": "thoracolumbar T12",
            "T8": "thoracic T8", "Neck": "neck", "Head": "head on neck"}

#: Notes a reader needs beside the sign, by segment (without side) or code.
_NOTES = {
    "L5": "from an OpenSim .mot, L5, L3, T12 and T8 each carry a quarter of its one lumbar joint",
    "LowerLeg.z": "knee flexion is negative here; clinical tables report it positive",
    "ForeArm.y": "0 = neutral, palm facing the thigh; sign of OpenSim's pro_sup",
    "Hand": "signs of OpenSim's wrist_flex and wrist_dev",
    "Pelvis.tx": "in a stride: forward position minus the steady progression",
    "Pelvis.ty": "0 = the standing (rest-pose) pelvis height",
    "Pelvis.tz": "in a stride: lateral position minus its stride mean",
}
_PELVIS = {
    "Pelvis.tx": ("pelvis", "forward displacement", "m", "forward"),
    "Pelvis.ty": ("pelvis", "vertical displacement from standing height", "m", "up"),
    "Pelvis.tz": ("pelvis", "lateral displacement", "m", "to the right"),
    "Pelvis.z": ("pelvis", "tilt", "deg", "posterior tilt"),
    "Pelvis.x": ("pelvis", "obliquity (list)", "deg", "right side down"),
    "Pelvis.y": ("pelvis", "rotation (heading)", "deg", "turned to the left"),
}


def _row(code: str) -> dict:
    segment, axis = code.split(".")
    if code in _PELVIS:
        joint, motion, unit, positive = _PELVIS[code]
        side = ""
    elif segment in _MIDLINE:
        joint, (motion, positive), unit, side = _MIDLINE[segment], _SPINE_AXES[axis], "deg", ""
    else:
        side = next(s for s in _SIDES if segment.startswith(s))
        joint, motion, right, left = _LIMB[(segment[len(side):], axis)]
        positive, unit = (right if side == "Right" else left), "deg"
    name = f"{side} {joint} {motion}".strip()
    name = name[0].upper() + name[1:]
    bare = segment[len(side):]
    note = _NOTES.get(code, _NOTES.get(f"{bare}.{axis}", _NOTES.get(bare, "")))
    if segment in ("L3", "T12", "T8"):
        note = _NOTES["L5"]
    return {"code": code, "segment": segment, "axis": axis, "side": side.lower(),
            "joint": joint, "motion": motion, "name": name, "unit": unit,
            "positive": positive, "label": f"{name} ({unit}, + = {positive})", "note": note}


@lru_cache(maxsize=1)
def _table() -> pd.DataFrame:
    return pd.DataFrame([_row(code) for code in VARIABLES])


def variable_table() -> pd.DataFrame:
    """One row per variable, in :data:`VARIABLES` order.

    Returns
    -------
    DataFrame
        ``code`` (e.g. ``RightLowerLeg.z``), ``segment``, ``axis``, ``side``
        (``right``, ``left`` or empty), ``joint`` (``knee``), ``motion``
        (``flexion/extension``), ``name`` (``Right knee flexion/extension``),
        ``unit`` (``deg`` or ``m``), ``positive`` (what a positive value
        means), ``label`` (name, unit and sign, for an axis title) and
        ``note`` (what else a reader needs, or empty).  A new copy each call.
    """
    return _table().copy()


@lru_cache(maxsize=1)
def _rows() -> dict[str, dict]:
    # Pages and reports name variables on every rerun: a dict lookup, not a table scan.
    return {row["code"]: row for row in _table().to_dict("records")}


def _lookup(code: str) -> dict:
    row = _rows().get(code)
    if row is None:
        raise KeyError(f"unknown variable {code!r}; expected one of biomotion.VARIABLES, "
                       "e.g. 'RightLowerLeg.z'")
    return row


def variable_name(code: str) -> str:
    """Plain name of a variable, e.g. ``'Right knee flexion/extension'``."""
    return str(_lookup(code)["name"])


def variable_label(code: str) -> str:
    """Name, unit and sign, e.g. ``'Right knee flexion/extension (deg, + = extension,
    - = flexion)'``: an axis title a student can read."""
    return str(_lookup(code)["label"])
