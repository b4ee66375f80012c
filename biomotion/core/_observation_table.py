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
from ._design import SEX_EXPECTED, sex_label
from ._table_checks import identity_problems, subject_problems
from ._motion import CONTACT_COLUMNS
from ._skeleton import N_VARIABLES, VARIABLES

__all__: list[str] = []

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
    """The metadata columns checked: identity and one description per subject
    (:mod:`biomotion.core._table_checks`, shared with the cohort table), sex, numbers."""
    out = meta.copy()
    out["subject"], out["trial"], problems = identity_problems(meta["subject"], meta["trial"],
                                                               line)
    sexes = []
    for i, v in enumerate(meta["sex"]):
        try:
            label = sex_label(v)  # None: unknown (e.g. BMC-RIC's RIC runners)
        except ValueError:
            problems.append(Problem(line(i), "sex", v, f"{SEX_EXPECTED} (or empty when unknown)"))
            label = None
        sexes.append(np.nan if label is None else label)
    out["sex"] = pd.Series(sexes, index=meta.index, dtype=object)
    for col in _NUMBERS + tuple(c for c in CONTACT_COLUMNS if c in meta.columns):
        found, out[col] = _number_column(meta[col], col, line)
        problems += found
    problems += subject_problems(out, line)
    if problems:
        raise CohortError(problems, f"{source} (rows are file lines)" if source else "")
    return out


def _number_column(cells: pd.Series, col: str, line) -> tuple[list[Problem], np.ndarray]:
    """Problems of a number column, and its values (NaN where empty or reported)."""
    x = pd.to_numeric(cells, errors="coerce").to_numpy(dtype=float, copy=True)
    problems = []
    for i, v in enumerate(cells):
        blank = pd.isna(v) or (isinstance(v, str) and not v.strip())
        if blank:
            why = None if col in _MAY_BE_EMPTY else f"a number ({col})"
        else:
            why = "a finite number" if not np.isfinite(x[i]) else value_problem(col, x[i])
        if why:
            problems.append(Problem(line(i), col, "" if blank else v, why))
            x[i] = np.nan
    return problems, x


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
