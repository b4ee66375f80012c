"""Row checks shared by the cohort table and the observations table: who ran, and which trial.

Both tables have one row per trial (a cohort row, or the observation steps 1-3
made of it), so both need the same two rules:

- **identity**: ``subject`` and ``trial`` are non-empty, and no (subject,
  trial) appears twice (it would be the same recording counted twice);
- **one runner, one description**: a subject's ``sex``, ``age``, ``height_m``
  and ``weight_kg`` agree across their rows, within :data:`SUBJECT_TOLERANCE`
  (a runner measured on two days may differ by a little; M and F, or 29 and
  70 years, is a typo or two runners under one name).
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import pandas as pd

from ._errors import Problem

__all__ = ["BIDI_CONTROLS", "RowWarning", "SUBJECT_TOLERANCE", "TRIAL_TOLERANCE",
           "bidi_problem", "identity_problems", "subject_problems"]

#: How far a subject's rows may differ (same units as the columns; sex must be equal):
#: a birthday between sessions, a stadiometer's repeatability, day-to-day body mass.
SUBJECT_TOLERANCE: dict[str, float] = {"sex": 0.0, "age": 1.0, "height_m": 0.02,
                                       "weight_kg": 3.0}
class RowWarning(UserWarning):
    """A row's value somewhat off what its trial measures (beyond the soft bound of
    :data:`TRIAL_TOLERANCE`): the message names the table's row."""


#: (soft, hard) relative tolerance between a row's value and its trial's own measurement
#: (``Cohort.load_trial``): beyond soft a warning naming the row, beyond hard an error (the
#: trial is reported and skipped).  Speed: an overground trial's root travel (the simulated
#: lab's 100 clean overground trials lie within -1.3 % to +1.7 % of their table speed), so
#: 10 % is step 1's steady-stride tolerance.  Height: a BVH skeleton's standing height; 5 %
#: allows another rig's proportions, beyond 20 % it is another runner (or the length unit is
#: wrong).  A ``.mot`` trial's feet are checked against the hard bound by ``read_mot``.
TRIAL_TOLERANCE: dict[str, tuple[float, float]] = {"speed_m_s": (0.10, 0.30),
                                                   "height_m": (0.05, 0.20)}
_UNITS = {"height_m": "m", "weight_kg": "kg"}


#: Characters no name needs and that can disguise one: bidirectional embeddings,
#: overrides, isolates and marks (U+202E shows "abc\u202egpj.exe" as "abcexe.jpg").
BIDI_CONTROLS = frozenset("\u061c\u200e\u200f\u202a\u202b\u202c\u202d\u202e"
                          "\u2066\u2067\u2068\u2069")


def bidi_problem(text: str) -> str | None:
    """What a name's bidirectional control characters are (:data:`BIDI_CONTROLS`), or None."""
    found = sorted({f"U+{ord(c):04X}" for c in text if c in BIDI_CONTROLS})
    if not found:
        return None
    return (f"bidirectional control character {', '.join(found)} (it can make a name read as "
            "another)")


def _text(value) -> str:
    """A cell as stripped text ('' for an empty or missing cell)."""
    if value is None or (isinstance(value, float) and np.isnan(value)) or value is pd.NA:
        return ""
    return str(value).strip()


def identity_problems(subjects, trials, line: Callable[[int], int]
                      ) -> tuple[list[str], list[str], list[Problem]]:
    """Stripped ``subject`` and ``trial`` cells, and the problems of the pair.

    Parameters
    ----------
    subjects, trials : sequence
        The two columns, one cell per row.
    line : callable
        ``line(i)``: the file line of row ``i`` (the row numbers of the messages).

    Returns
    -------
    subjects, trials : list of str
        Stripped text, ``""`` for an empty cell.
    problems : list of Problem
        An empty cell (``a non-empty subject``), a bidirectional control character
        (:data:`BIDI_CONTROLS`), and a (subject, trial) already on an earlier row
        (naming that row).
    """
    problems: list[Problem] = []
    columns = {"subject": [_text(v) for v in subjects], "trial": [_text(v) for v in trials]}
    for name, cells in columns.items():
        problems += [Problem(line(i), name, "", f"a non-empty {name}")
                     for i, cell in enumerate(cells) if not cell]
        problems += [Problem(line(i), name, cell, f"a {name} without a {why}")
                     for i, cell in enumerate(cells) if (why := bidi_problem(cell))]
    seen: dict[tuple[str, str], int] = {}
    for i, key in enumerate(zip(columns["subject"], columns["trial"])):
        if "" in key:
            continue
        if key in seen:
            problems.append(Problem(line(i), "trial", f"{key[0]}/{key[1]}",
                                    f"a unique (subject, trial); also on line {seen[key]}"))
        else:
            seen[key] = line(i)
    return columns["subject"], columns["trial"], problems


def _shown(column: str, value) -> str:
    if column == "sex":
        return str(value)
    unit = _UNITS.get(column) or ("year" if value == 1 else "years")
    return f"{float(value):g} {unit}"


def _disagreement(subject: str, column: str, values: list, rows: list[int]) -> Problem | None:
    """One problem when a subject's known ``values`` of ``column`` differ beyond tolerance."""
    known = [(v, r) for v, r in zip(values, rows) if not pd.isna(v)]
    if len(known) < 2:
        return None
    first = known[0][0]
    tol = SUBJECT_TOLERANCE[column]
    off = [(v, r) for v, r in known
           if (v != first if column == "sex" else abs(float(v) - float(first)) > tol + 1e-9)]
    if not off:
        return None
    groups: dict[str, list[int]] = {}
    for v, r in known:
        groups.setdefault(_shown(column, v), []).append(r)
    listed = "; ".join(f"{v} on row{'s' if len(rs) > 1 else ''} {', '.join(map(str, rs[:6]))}"
                       + (", ..." if len(rs) > 6 else "") for v, rs in list(groups.items())[:5])
    within = "" if column == "sex" else f", within {_shown(column, tol)}"
    value = off[0][0] if column == "sex" else float(off[0][0])
    return Problem(off[0][1], column, value,
                   f"one {column} for subject {subject!r} in all their rows{within} ({listed}): "
                   "correct the typo, or give two runners two subject names")


def subject_problems(meta: pd.DataFrame, line: Callable[[int], int]) -> list[Problem]:
    """A subject's sex, age, height and weight must agree across their rows.

    Parameters
    ----------
    meta : DataFrame
        Checked cells: ``subject`` as text, ``sex`` as "M"/"F" or NaN, the
        numbers as floats (NaN when unknown or already reported).
    line : callable
        ``line(i)``: the file line of row ``i``.

    Returns
    -------
    list of Problem
        One per subject and column that disagree (:data:`SUBJECT_TOLERANCE`),
        on the first row that departs from the subject's first, naming every
        value with its rows.
    """
    if "subject" not in meta.columns:
        return []
    columns = [c for c in SUBJECT_TOLERANCE if c in meta.columns]
    problems = []
    for subject, where in meta.groupby("subject", sort=False).indices.items():
        if not subject or len(where) < 2:
            continue
        lines = [line(int(i)) for i in where]
        for column in columns:
            found = _disagreement(str(subject), column,
                                  list(meta[column].to_numpy()[where]), lines)
            if found:
                problems.append(found)
    return problems
