"""A runner's five inputs, checked: the training cohort's design, and every prediction's.

At fit, :func:`design_from_meta` turns the observations' meta into the design
(n, 5) of :data:`FACTORS` (the column order of :data:`biomotion.INPUT_COLUMNS`,
coded by :func:`biomotion.design_matrix`), names every missing or invalid
value, and decides which factors the model keeps (one that does not vary is
dropped; unknown ages are imputed).  At prediction, :func:`check_design`
(arrays) and :func:`check_one` (one runner, in plain Python: a cycle costs
microseconds) refuse impossible values, warn outside the training range
(:class:`ExtrapolationWarning`) and about inputs the model does not use
(:class:`~biomotion.UnusedInputWarning`).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd

from ..core._design import INPUT_COLUMNS, design_matrix, gender_codes, sex_label
from ..core._errors import CohortError, Problem
from ._rom import UnusedInputWarning

__all__ = ["ExtrapolationWarning", "FACTORS", "CONTINUOUS_INPUTS", "INPUT_LIMITS"]

#: All five factors: the continuous inputs X of eq. (4) then gender (0 = man, 1 = woman).
FACTORS: tuple[str, ...] = INPUT_COLUMNS
#: Continuous inputs X of eq. (4), in the column order of the affine map.
CONTINUOUS_INPUTS: tuple[str, ...] = FACTORS[:4]
#: Physically possible values (exclusive lower, inclusive upper) and their units.
INPUT_LIMITS: dict[str, tuple[float, float, str]] = {
    "age": (-1e-12, 120.0, "years"), "height_m": (0.0, 2.6, "m"),
    "weight_kg": (0.0, 650.0, "kg"), "bmi": (0.0, 200.0, "kg/m^2"),
    "speed_m_s": (0.0, 12.0, "m/s"),
}
# The input a user gives for each factor that its warnings name.
_GIVEN = {"age": "age", "sex": "gender", "weight_kg": "weight_kg", "bmi": "weight_kg"}


class ExtrapolationWarning(UserWarning):
    """An input lies outside the range of the cohort the generator was fitted on."""


def impossible(name: str, value: float, row: int | None = None):
    """Raise the ValueError for a physically impossible input."""
    lo, hi, unit = INPUT_LIMITS[name]
    where = f" (row {row})" if row is not None else ""
    low = "0 <=" if name == "age" else "0 <"
    raise ValueError(f"{name}={value!r}{where} is impossible: expected {low} {name} <= {hi:g} "
                     f"{unit}; give {name} in {unit}")


def _checked(name: str, value) -> float:
    v = float(value)
    lo, hi, _ = INPUT_LIMITS[name]
    if not (lo < v <= hi):  # also rejects NaN
        impossible(name, v)
    return v


# ---------------------------------------------------------------------------- fit

def design_from_meta(meta: pd.DataFrame) -> tuple[np.ndarray, list[str], list[str]]:
    """The training design (n, 5), the notices, and the factors kept.

    Raises
    ------
    CohortError
        Every missing or invalid value, by row and column.
    """
    n = len(meta)
    problems: list[Problem] = []
    notices: list[str] = []
    design = design_matrix(meta.drop(columns=["sex", "gender"], errors="ignore"))
    for j, name in enumerate(CONTINUOUS_INPUTS):
        bad = ~np.isfinite(design[:, j])
        if name == "age" and bad.all():
            notices.append("age is unknown for every observation: the age factor is "
                           "dropped from the model")
            continue
        if name == "age" and bad.any():
            notices.append(f"age is unknown for {int(bad.sum())} of {n} observations "
                           f"(rows {np.flatnonzero(bad)[:10].tolist()}): imputed with "
                           f"the mean age {np.nanmean(design[:, j]):.1f}")
            design[:, j] = np.where(bad, np.nanmean(design[:, j]), design[:, j])
            continue
        problems += [Problem(i, name, meta[name].iloc[i], "a finite number")
                     for i in np.flatnonzero(bad)]
    sexes = []
    for i, v in enumerate(meta["sex"]):
        try:
            sexes.append(sex_label(v))
        except ValueError:
            problems.append(Problem(i, "sex", v, "'M' or 'F'"))
            sexes.append(None)
    if problems:
        raise CohortError(problems, source="observations meta")
    unknown_sex = np.array([s is None for s in sexes])
    design[:, 4] = [float(s == "F") for s in sexes]
    if unknown_sex.any():
        # a gender model needs every runner's sex; the other factors still fit
        notices.append(f"sex is unknown for {int(unknown_sex.sum())} of {n} observations: "
                       "the gender factor is dropped and its input is ignored")
    kept = []
    for j, name in enumerate(FACTORS):
        if name == "age" and not np.isfinite(design[:, 0]).all():
            design[:, 0] = 0.0  # dropped: a finite column with a zero coefficient
            continue
        if name == "gender" and unknown_sex.any():
            continue
        if np.ptp(design[:, j]) == 0:
            what = ("only one sex" if name == "gender" else
                    f"{name} = {design[0, j]:g} for every observation")
            notices.append(f"{name} does not vary in this cohort ({what}): the factor is "
                           "dropped from the model and its input is ignored")
            continue
        kept.append(name)
    return design, notices, kept


def input_ranges(design: np.ndarray, factors) -> dict[str, tuple[float, float]]:
    """Training range of each kept continuous input, and of the BMI."""
    ranges = {name: (float(design[:, j].min()), float(design[:, j].max()))
              for j, name in enumerate(CONTINUOUS_INPUTS) if name in factors}
    if "height_m" in factors or "weight_kg" in factors:
        bmi = design[:, 2] / design[:, 1] ** 2
        ranges["bmi"] = (float(bmi.min()), float(bmi.max()))
    return ranges


def box_grid(ranges: dict, squared=()) -> np.ndarray:
    """Designs (g, 5) spanning the training box: its 2^5 corners (both sexes).

    Each value of a cycle (or a log stride duration) is affine in the inputs, so
    over the box it is extreme at a corner; an input with a square term
    (``squared``: column indices) may peak inside its range, so it is gridded.
    """
    spans = [ranges.get(f, (0.0, 0.0)) for f in CONTINUOUS_INPUTS]
    spans = [np.linspace(*r, 9) if j in squared else r for j, r in enumerate(spans)]
    return np.array(np.meshgrid(*spans, (0.0, 1.0), indexing="ij")).reshape(5, -1).T


# ---------------------------------------------------------------------------- predict

def warn_range(ranges: dict, name: str, values, stacklevel: int = 4) -> None:
    """ExtrapolationWarning for the first of ``values`` outside the training range of ``name``.

    ``stacklevel`` counts from the caller (1), as :func:`warnings.warn`'s does: the default
    reaches the user's ``predict`` call through check_design and design.
    """
    rng = ranges.get(name)
    if values is None or rng is None:
        return
    lo, hi = rng
    out = (values < lo) | (values > hi)
    if np.any(out):
        v = np.atleast_1d(values)[np.flatnonzero(np.atleast_1d(out))[0]]
        unit = INPUT_LIMITS[name][2]
        warnings.warn(f"{name}={v:g} is outside the training range {lo:g}-{hi:g} {unit}; "
                      "the model extrapolates", ExtrapolationWarning, stacklevel=stacklevel + 1)


def warn_unused(factors, notices, given: dict, stacklevel: int = 4) -> None:
    """UnusedInputWarning for each given input (age, sex, weight_kg, bmi) whose factor the
    model dropped."""
    for name, value in given.items():
        f = _GIVEN[name]
        if value is None or f in factors:
            continue
        reason = next((m for m in notices if m.startswith(
            ("sex", "gender") if f == "gender" else f)), "the factor is not in the model")
        warnings.warn(f"{name}={value!r} is not used by this model ({reason})",
                      UnusedInputWarning, stacklevel=stacklevel + 1)


def check_design(inputs, factors, ranges: dict) -> np.ndarray:
    """Checked inputs as the design (m, 5) of :data:`FACTORS` (dropped factors 0).

    Parameters
    ----------
    inputs : DataFrame or dict of array_like
        ``age``, ``sex`` (see :func:`biomotion.sex_label`; or ``gender`` 0/1),
        ``height_m``, ``speed_m_s`` and one of ``weight_kg`` or ``bmi``.
        Dropped factors may be omitted.
    factors : sequence of str
        The factors the model kept.
    ranges : dict
        The training ranges (``input_ranges_``) for extrapolation warnings.

    Raises
    ------
    ValueError
        Impossible values, or both/neither of weight and BMI.
    """
    cols = ({k: inputs[k].to_numpy() for k in inputs.columns} if isinstance(inputs, pd.DataFrame)
            else {k: inputs[k] for k in inputs.keys()})
    lengths = {len(np.atleast_1d(v)) for v in cols.values()}
    m = max(lengths) if lengths else 1
    if len(lengths - {1, m}) or not lengths:
        raise ValueError(f"inputs have different lengths {sorted(lengths)}; expected "
                         "arrays of one common length")

    def get(name, required):
        v = cols.get(name)
        if v is None:
            if required:
                raise ValueError(f"input {name!r} is missing; give {name} (the model uses "
                                 f"the factors {list(factors)})")
            return None
        arr = np.broadcast_to(np.asarray(v, dtype=float), (m,)).copy()
        if not required and np.isnan(arr).all():
            return None  # e.g. unknown ages for a model without an age factor
        lo, hi, _ = INPUT_LIMITS[name]
        bad = ~(np.isfinite(arr) & (arr > lo) & (arr <= hi))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            impossible(name, float(arr[i]), i if m > 1 else None)
        return arr

    has_w, has_b = cols.get("weight_kg") is not None, cols.get("bmi") is not None
    if has_w == has_b:
        raise ValueError("give exactly one of weight_kg or bmi (got "
                         f"{'both' if has_w else 'neither'}); bmi = weight_kg / height_m^2")
    age = get("age", "age" in factors)
    height = get("height_m", True)
    speed = get("speed_m_s", True)
    if has_w:
        weight = get("weight_kg", True)
        warn_range(ranges, "weight_kg", weight)
    else:
        bmi = get("bmi", True)
        warn_range(ranges, "bmi", bmi)
        weight = bmi * height**2
    for name, arr in (("age", age), ("height_m", height), ("speed_m_s", speed)):
        warn_range(ranges, name, arr)
    g = _gender(cols, factors, m)
    X = np.zeros((m, 5))
    for j, arr in enumerate((age, height, weight, speed, g)):
        if FACTORS[j] in factors and arr is not None:
            X[:, j] = arr
    return X


def _gender(cols: dict, factors, m: int) -> np.ndarray | None:
    sex = cols.get("sex", cols.get("gender"))
    if sex is None and "gender" in factors:
        raise ValueError("input 'sex' is missing; give 'M' or 'F' (or 0 = man, 1 = woman)")
    if sex is None:
        return None
    codes = np.broadcast_to(gender_codes(sex), (m,))
    if "gender" not in factors:
        return None  # unused by this model: unknown is fine, a wrong code was refused
    if np.isnan(codes).any():
        i = int(np.flatnonzero(np.isnan(codes))[0])
        raise ValueError(f"input 'sex' is unknown{f' (row {i})' if m > 1 else ''}; give 'M' "
                         "or 'F' (the model has a gender factor)")
    return codes


def check_one(factors, ranges: dict, notices, age, sex, height_m, speed_m_s, weight_kg=None,
              bmi=None) -> tuple[np.ndarray, dict]:
    """One runner's checked inputs: the design row (5,) and the inputs.

    The scalar twin of :func:`check_design` (the same checks and warnings, in
    plain Python).

    Returns
    -------
    x : ndarray, shape (5,)
        Dropped factors 0.
    inputs : dict
        age, sex ("M"/"F"), height_m, weight_kg, bmi, speed_m_s.
    """
    if (weight_kg is None) == (bmi is None):
        raise ValueError("give exactly one of weight_kg or bmi (got "
                         f"{'neither' if weight_kg is None else 'both'}); "
                         "bmi = weight_kg / height_m^2")
    h = _checked("height_m", height_m)
    v = _checked("speed_m_s", speed_m_s)
    if weight_kg is not None:
        w = _checked("weight_kg", weight_kg)
        b = w / h**2
    else:
        b = _checked("bmi", bmi)
        w = b * h**2
    if age is None and "age" in factors:
        raise ValueError("input 'age' is missing; give age in years (the model uses "
                         f"the factors {list(factors)})")
    unknown_age = age is None or (isinstance(age, float) and math.isnan(age))
    a = None if unknown_age and "age" not in factors else _checked("age", age)
    label = sex_label(sex)  # raises the error naming a wrong value
    if label is None and "gender" in factors:
        raise ValueError("input 'sex' is missing; give 'M' or 'F' (the model uses the "
                         f"factors {list(factors)})")
    g = float(label == "F")
    for name, val in (("age", a), ("height_m", h), ("speed_m_s", v),
                      ("weight_kg", w) if weight_kg is not None else ("bmi", b)):
        r = ranges.get(name)
        if r is not None and val is not None and not r[0] <= val <= r[1]:
            warn_range(ranges, name, np.array([val]), stacklevel=3)  # the user's cycle() call
    warn_unused(factors, notices, {"age": None if unknown_age else age,
                                   "sex": None if label is None else sex,
                                   "weight_kg": weight_kg, "bmi": bmi}, stacklevel=3)
    x = np.array([a or 0.0, h, w, v, g]) * np.array([f in factors for f in FACTORS], float)
    inputs = {"age": a, "sex": "F" if g else "M", "height_m": h, "weight_kg": w, "bmi": b,
              "speed_m_s": v}
    return x, inputs


def in_box(X: np.ndarray, ranges: dict) -> np.ndarray:
    """Whether each design row's continuous inputs all lie in their training ranges, (m,)."""
    X = np.atleast_2d(X)
    inside = np.ones(len(X), bool)
    for j, name in enumerate(CONTINUOUS_INPUTS):
        if (r := ranges.get(name)) is not None:
            inside &= (X[:, j] >= r[0]) & (X[:, j] <= r[1])
    return inside
