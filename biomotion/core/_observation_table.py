"""The observations table (``biomotion cycles``' output) checked cell by cell before use.

A wide table, one row per observation: :data:`META_COLUMNS` then
``variable@sample`` for every sample of each observed variable.  Nothing is
filled in: a missing sample, a text in a number column or a height in
centimetres is an error naming the file line, the column and the value.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ._csv import numbers
from ._errors import CohortError, DataError, Problem
from ._limits import MAX_ABS_VALUE, MAX_SAMPLES, MIN_SAMPLES
from ._body_values import value_problem
from ._motion import CONTACT_COLUMNS
from ._skeleton import N_VARIABLES, VARIABLES

__all__: list[str] = []

_SEX = {"m": "M", "male": "M", "man": "M", "f": "F", "female": "F", "woman": "F"}
#: Metadata that may be unknown (NaN): age (some data sets), stride duration and
#: contact phases (time-normalised tables).
_MAY_BE_EMPTY = ("age", "stride_duration_s", *CONTACT_COLUMNS)
_NUMBERS = ("age", "height_m", "weight_kg", "speed_m_s", "stride_duration_s")
_VARIABLE_INDEX = {v: j for j, v in enumerate(VARIABLES)}


def _sample_columns(columns, source: str) -> tuple[list[str], list[tuple[int, int]], int]:
    sample_cols = [c for c in columns if "@" in c]
    if not sample_cols:
        raise DataError("no 'variable@sample' columns; expected the output of "
                        "'biomotion cycles'", source, "header")
    parsed = []
    for c in sample_cols:
        var, _, s = c.rpartition("@")
        if var not in _VARIABLE_INDEX or not (s.isascii() and s.isdigit()):
            raise DataError(f"column {c!r} is not 'variable@sample' with a known variable "
                            "(biomotion.VARIABLES) and a sample number", source, "header")
        parsed.append((_VARIABLE_INDEX[var], int(s)))
    n_samples = max(s for _, s in parsed) + 1
    if not MIN_SAMPLES <= n_samples <= MAX_SAMPLES:
        raise DataError(f"the sample columns run to @{n_samples - 1}: N = {n_samples} samples "
                        f"per stride; expected {MIN_SAMPLES}-{MAX_SAMPLES} (docs/security.md)",
                        source, "header")
    seen: dict[int, set[int]] = {}
    for (j, s), c in zip(parsed, sample_cols):
        if s in seen.setdefault(j, set()):
            raise DataError(f"column {c!r} repeats sample {s} of {VARIABLES[j]}", source, "header")
        seen[j].add(s)
    for j, samples in seen.items():
        if len(samples) != n_samples:
            missing = sorted(set(range(n_samples)) - samples)
            shown = ", ".join(map(str, missing[:5])) + (", ..." if len(missing) > 5 else "")
            raise DataError(f"{VARIABLES[j]} has {len(samples)} of the {n_samples} samples "
                            f"0-{n_samples - 1} (missing @{shown}); expected every sample of "
                            "each observed variable (nothing is filled in)", source, "header")
    return sample_cols, parsed, n_samples


def _numbers(df: pd.DataFrame, cols: list[str], source: str, line) -> np.ndarray:
    values = numbers(df[cols], source, lambda i: f"row {line(i)}")
    bad = ~np.isfinite(values) | (np.abs(values) > MAX_ABS_VALUE)
    if bad.any():
        i, k = np.argwhere(bad)[0]
        shown = "empty" if np.isnan(values[i, k]) else repr(float(values[i, k]))
        raise DataError(f"value {shown} in column {cols[k]!r}; expected a finite number of "
                        f"magnitude at most {MAX_ABS_VALUE:g} (deg or m)", source,
                        f"row {line(i)}")
    return values


def _check_meta(meta: pd.DataFrame, source: str, line) -> pd.DataFrame:
    problems: list[Problem] = []
    out = meta.copy()
    for col in ("subject", "trial"):
        cells = []
        for i, v in enumerate(meta[col]):
            if pd.isna(v) or not str(v).strip():
                problems.append(Problem(line(i), col, "", f"a non-empty {col}"))
            cells.append("" if pd.isna(v) else str(v).strip())
        out[col] = cells
    sexes = []
    for i, v in enumerate(meta["sex"]):
        if pd.isna(v) or not str(v).strip():
            sexes.append(np.nan)  # unknown (e.g. BMC-RIC's RIC runners)
        elif str(v).strip().lower() in _SEX:
            sexes.append(_SEX[str(v).strip().lower()])
        else:
            problems.append(Problem(line(i), "sex", v, "'M' or 'F' (or empty when unknown)"))
            sexes.append(np.nan)
    out["sex"] = pd.Series(sexes, index=meta.index, dtype=object)
    for col in _NUMBERS + tuple(c for c in CONTACT_COLUMNS if c in meta.columns):
        x = pd.to_numeric(meta[col], errors="coerce").to_numpy(dtype=float)
        for i, v in enumerate(meta[col]):
            blank = pd.isna(v) or (isinstance(v, str) and not v.strip())
            if blank:
                if col not in _MAY_BE_EMPTY:
                    problems.append(Problem(line(i), col, "", f"a number ({col})"))
            elif not np.isfinite(x[i]):
                problems.append(Problem(line(i), col, v, "a finite number"))
            else:
                why = value_problem(col, x[i])
                if why:
                    problems.append(Problem(line(i), col, v, why))
        out[col] = x
    if problems:
        raise CohortError(problems, f"{source} (rows are file lines)" if source else "")
    return out


def check_observation_frame(df: pd.DataFrame, source: str = "", lines=None
                            ) -> tuple[np.ndarray, pd.DataFrame, np.ndarray]:
    """(W (n, N, 72), meta, observed (72,)) of a checked observations table.

    See :meth:`biomotion.Observations.from_frame`.
    """
    def line(i: int) -> int:
        return int(lines[i]) if lines is not None else i + 2

    columns = [str(c).strip() for c in df.columns]
    dupes = sorted({c for c in columns if columns.count(c) > 1})
    if dupes:
        raise DataError(f"columns {dupes} appear more than once; expected each column once",
                        source, "header")
    df = df.set_axis(columns, axis=1)
    sample_cols, parsed, n_samples = _sample_columns(columns, source)
    missing = [c for c in ("subject", "trial", "sex") + _NUMBERS if c not in columns]
    if missing:
        raise DataError(f"missing metadata columns {missing}; expected subject, trial, sex, "
                        "age, height_m, weight_kg, speed_m_s, stride_duration_s (the output "
                        "of 'biomotion cycles')", source, "header")
    if len(df) == 0:
        raise DataError("no observations (only a header); expected one row per observation",
                        source)
    values = _numbers(df, sample_cols, source, line)
    W = np.zeros((len(df), n_samples, N_VARIABLES))
    observed = np.zeros(N_VARIABLES, bool)
    js = np.array([j for j, _ in parsed])
    ss = np.array([s for _, s in parsed])
    W[:, ss, js] = values
    observed[js] = True
    meta = _check_meta(df[[c for c in columns if "@" not in c]].reset_index(drop=True),
                       source, line)
    extra = [c for c in meta.columns if c not in ("subject", "trial", "sex") + _NUMBERS
             + CONTACT_COLUMNS]
    for c in extra:  # other columns: numbers where every cell is one, else text
        converted = pd.to_numeric(meta[c], errors="coerce")
        if converted.notna().sum() == meta[c].notna().sum():
            meta[c] = converted
    return W, meta, observed
