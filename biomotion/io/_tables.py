"""Time-normalised angle tables (many strides, already cut and resampled).

Two layouts are read by :func:`read_angle_table`:

* **BMC-RIC** (Fukuchi, Duarte & Ferber; files ``*angs.txt``): a ``Time``
  column (0..100 % of the gait cycle) then nine columns per stride ``k``:
  ``Hip_Z_k, Hip_X_k, Hip_Y_k, Knee_Z_k, ..., Ankle_Y_k`` (deg).  These are
  the right limb's joint angles of the Running Injury Clinic's 3D GAIT
  convention: every segment frame has x anterior, y up, z to the subject's
  right (left limb not mirrored), and a joint's angles are the Cardan angles
  of ``R = (Rz(Z) Rx(X) Ry(Y))^T`` (proximal to distal).  They are converted
  exactly to the canonical Z-X-Y angles; the result is close to
  ``(-Z, -X, -Y)``.  Evidence for the limb and axes: ``docs/importers.md``.
* **Generic** (``.csv`` / ``.tsv`` / ``.txt``): columns ``stride``, ``sample``
  and any canonical variable names (e.g. ``RightLowerLeg.z``), optionally
  ``duration_s``; one row per stride and sample.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.spatial.transform import Rotation

from ..core._csv import numbers, read_table
from ..core._errors import DataError
from ..core._body_values import value_problem
from ..core._motion import observed_mask
from ..core._skeleton import N_VARIABLES, VARIABLES

__all__ = ["StrideSet", "read_angle_table", "BMC_RIC_MAPPING", "bmc_ric_to_canonical"]

#: BMC-RIC joint -> canonical right-leg segment.
BMC_RIC_MAPPING: dict[str, str] = {
    "Hip": "RightUpperLeg",
    "Knee": "RightLowerLeg",
    "Ankle": "RightFoot",
}

_BMC_COLUMN = re.compile(r"^(Hip|Knee|Ankle)_([ZXY])_(\d+)$")


@dataclass(frozen=True, eq=False)
class StrideSet:
    """Strides that are already time-normalised.

    Parameters
    ----------
    values : ndarray, shape (k, S, 72)
        ``k`` strides, ``S`` samples each at phases ``0, 1/S, ..., (S-1)/S``
        (the periodic end point, phase 1, is not stored), canonical variables
        in :data:`biomotion.VARIABLES` order (deg; translations m).
    observed : ndarray of bool, shape (72,)
        Variables measured by the source; the others hold the neutral pose (0).
    source : str
        Where the strides came from, for messages.
    durations : ndarray, shape (k,), optional
        Stride durations (s); NaN where the source does not give them
        (BMC-RIC tables do not).
    """

    values: np.ndarray
    observed: np.ndarray
    source: str = ""
    durations: np.ndarray = field(default=None)

    def __post_init__(self):
        values = np.array(self.values, dtype=float)
        if values.ndim != 3 or values.shape[2] != N_VARIABLES or values.shape[1] < 2:
            raise DataError(f"stride values have shape {values.shape}; expected "
                            f"(k, S >= 2, {N_VARIABLES})", self.source)
        if not np.isfinite(values).all():
            k, s, j = np.argwhere(~np.isfinite(values))[0]
            raise DataError(f"non-finite value in {VARIABLES[j]}; expected finite numbers",
                            self.source, f"stride {k}, sample {s}")
        observed = observed_mask(self.observed, self.source)
        durations = (np.full(values.shape[0], np.nan) if self.durations is None
                     else np.array(self.durations, dtype=float))
        if durations.shape != (values.shape[0],):
            raise DataError(f"durations have shape {durations.shape}; expected ({values.shape[0]},)",
                            self.source)
        for arr in (values, durations):
            arr.setflags(write=False)
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "observed", observed)
        object.__setattr__(self, "durations", durations)

    @property
    def n_strides(self) -> int:
        return self.values.shape[0]

    @property
    def n_samples(self) -> int:
        return self.values.shape[1]

    @property
    def phases(self) -> np.ndarray:
        """Stride phase of each sample, shape (S,): ``arange(S) / S``."""
        return np.arange(self.n_samples) / self.n_samples

    def __len__(self) -> int:
        return self.n_strides

    def __repr__(self) -> str:
        return (f"StrideSet({self.n_strides} strides x {self.n_samples} samples, "
                f"{int(self.observed.sum())} of {N_VARIABLES} variables observed"
                + (f", from {Path(self.source).name!r}" if self.source else "") + ")")

    def summary(self) -> str:
        """Readable text: size, observed variables, stride durations."""
        known = self.durations[np.isfinite(self.durations)]
        durations = (f"{known.min():.3f}-{known.max():.3f} s" if known.size
                     else "not recorded (a time-normalised table)")
        names = [v for v, o in zip(VARIABLES, self.observed) if o]
        shown = ", ".join(names) if len(names) <= 9 else f"{', '.join(names[:6])}, ... ({len(names)})"
        return "\n".join([repr(self), f"  stride durations: {durations}",
                          f"  observed variables: {shown}"])

    def mean_stride(self) -> np.ndarray:
        """Mean over strides, shape (S, 72)."""
        return self.values.mean(axis=0)


def bmc_ric_to_canonical(z: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Canonical Z-X-Y angles of a joint given in the RIC 3D GAIT convention.

    Parameters
    ----------
    z, x, y : ndarray, same shape (...)
        The file's ``_Z``, ``_X``, ``_Y`` angles (deg); the relative rotation
        is ``(Rz(z) Rx(x) Ry(y))^T`` in frames x anterior, y up, z right.

    Returns
    -------
    ndarray, shape (..., 3)
        Canonical ``.z, .x, .y`` (deg), unwrapped along the last input axis
        so a curve does not jump by 360.
    """
    z, x, y = (np.asarray(a, dtype=float) for a in (z, x, y))
    shape = z.shape
    forward = Rotation.from_euler("ZXY", np.column_stack([z.ravel(), x.ravel(), y.ravel()]),
                                  degrees=True)
    out = forward.inv().as_euler("ZXY", degrees=True).reshape(shape + (3,))
    if len(shape) >= 1:
        out = np.unwrap(out, period=360.0, axis=-2)
    return out


def _numeric_frame(df: pd.DataFrame, source: str, lines) -> np.ndarray:
    """The table as floats; the first bad cell is named by file line and column."""
    return numbers(df, source, lambda i: f"line {lines[i]}")


def _check_finite(table: np.ndarray, columns, source: str, lines) -> None:
    bad = ~np.isfinite(table)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise DataError(f"missing or non-finite value in column {columns[j]!r}; expected a "
                        "number (drop the stride or fill the gap)", source, f"line {lines[i]}")


def _read_bmc_ric(df: pd.DataFrame, source: str, lines) -> StrideSet:
    columns = list(df.columns[1:])
    parsed = [_BMC_COLUMN.match(str(c)) for c in columns]
    unknown = [c for c, m in zip(columns, parsed) if m is None]
    if unknown:
        raise DataError(f"unexpected columns {unknown[:5]}; expected 'Hip_Z_1', ..., "
                        "'Ankle_Y_k' (nine per stride)", source, "line 1")
    strides = sorted({int(m.group(3)) for m in parsed})
    needed = [f"{j}_{a}_{k}" for k in strides for j in BMC_RIC_MAPPING for a in "ZXY"]
    missing = [c for c in needed if c not in columns]
    if missing:
        raise DataError(f"missing columns {missing[:9]}; expected nine columns per stride "
                        "(Hip, Knee, Ankle x Z, X, Y)", source, "line 1")
    table = _numeric_frame(df, source, lines)
    _check_finite(table, list(df.columns), source, lines)
    time = table[:, 0]
    if len(time) < 3 or not np.all(np.diff(time) > 0):
        raise DataError(f"'Time' column must increase over >= 3 rows (found {len(time)} rows); "
                        "expected 0..100 % of the gait cycle", source)
    if not (abs(time[0]) < 1e-9 and abs(time[-1] - 100.0) < 1e-6):
        raise DataError(f"'Time' runs {time[0]:g}..{time[-1]:g}; expected 0..100 % of the gait "
                        "cycle", source)
    steps = np.diff(time)
    if np.ptp(steps) > 1e-6 * 100:
        raise DataError("'Time' is not equally spaced; expected uniform % of the gait cycle",
                        source)
    # drop the closing row (100 %): the project's strides store phases [0, 1)
    n_samples = len(time) - 1
    values = np.zeros((len(strides), n_samples, N_VARIABLES))
    observed = np.zeros(N_VARIABLES, bool)
    index = {c: i for i, c in enumerate(df.columns)}
    for k_pos, k in enumerate(strides):
        for joint, segment in BMC_RIC_MAPPING.items():
            z, x, y = (table[:, index[f"{joint}_{a}_{k}"]] for a in "ZXY")
            canon = bmc_ric_to_canonical(z, x, y)[:-1]
            for a, axis in enumerate("zxy"):
                j = VARIABLES.index(f"{segment}.{axis}")
                values[k_pos, :, j] = canon[:, a]
                observed[j] = True
    return StrideSet(values, observed, source)


def _read_generic(df: pd.DataFrame, source: str, lines) -> StrideSet:
    variables = [c for c in df.columns if c not in ("stride", "sample", "duration_s")]
    unknown = [c for c in variables if c not in VARIABLES]
    if unknown:
        raise DataError(f"unknown columns {unknown[:5]}; expected 'stride', 'sample', optional "
                        "'duration_s' and canonical variable names such as 'RightLowerLeg.z' "
                        "(see biomotion.VARIABLES)", source, "line 1")
    if not variables:
        raise DataError("no variable columns; expected canonical names such as "
                        "'RightLowerLeg.z'", source, "line 1")
    table = _numeric_frame(df, source, lines)
    cols = list(df.columns)
    _check_finite(table, cols, source, lines)
    stride = table[:, cols.index("stride")]
    sample = table[:, cols.index("sample")]
    ids = list(dict.fromkeys(stride.tolist()))
    n_samples = None
    values = np.zeros((len(ids), 0, N_VARIABLES))
    blocks, durations = [], []
    for sid in ids:
        rows = np.flatnonzero(stride == sid)
        s = sample[rows]
        expected = np.arange(len(rows))
        if not np.array_equal(s, expected):
            raise DataError(f"stride {sid:g}: samples {s[:5].tolist()}...; expected 0, 1, ..., "
                            f"{len(rows) - 1} in order", source, f"line {lines[rows[0]]}")
        if n_samples is None:
            n_samples = len(rows)
        elif len(rows) != n_samples:
            raise DataError(f"stride {sid:g} has {len(rows)} samples; expected {n_samples} like "
                            "the first stride", source, f"line {lines[rows[0]]}")
        block = np.zeros((n_samples, N_VARIABLES))
        for v in variables:
            block[:, VARIABLES.index(v)] = table[rows, cols.index(v)]
        blocks.append(block)
        duration = table[rows[0], cols.index("duration_s")] if "duration_s" in cols else np.nan
        why = value_problem("stride_duration_s", duration) if np.isfinite(duration) else None
        if why:
            raise DataError(f"stride {sid:g}: duration_s {duration:g}; expected {why}", source,
                            f"line {lines[rows[0]]}")
        durations.append(duration)
    values = np.stack(blocks)
    observed = np.isin(np.array(VARIABLES), variables)
    return StrideSet(values, observed, source, np.array(durations))


def table_layout(columns) -> str | None:
    """Which layout :func:`read_angle_table` reads a table with these header cells as:
    ``"bmc-ric"`` (``Time`` then ``Hip_Z_1``...), ``"generic"`` (``stride``, ``sample``)
    or None (not an angle table)."""
    columns = [str(c).strip() for c in columns]
    if columns and columns[0] == "Time" and any(_BMC_COLUMN.match(c) for c in columns[1:]):
        return "bmc-ric"
    if {"stride", "sample"} <= set(columns):
        return "generic"
    return None


def read_angle_table(path) -> StrideSet:
    """Read a table of time-normalised strides into the canonical skeleton.

    Parameters
    ----------
    path : str or Path
        A BMC-RIC ``*angs.txt`` file (tab separated, ``Time`` then nine
        columns per stride) or a generic table (``stride``, ``sample``,
        canonical variable columns; comma separated for ``.csv``, tab for
        ``.tsv``/``.txt``).

    Returns
    -------
    StrideSet
        ``values`` shape (k, S, 72).  For BMC-RIC, S = 100 (the 101-row table
        without its closing 100 % row) and only the nine right-leg variables
        ``RightUpperLeg/RightLowerLeg/RightFoot .z .x .y`` are observed.

    Raises
    ------
    DataError
        Missing file, unknown layout or columns, non-numeric or missing cells
        (file line and column named), a bad ``Time`` column, strides of
        unequal length.
    """
    path = Path(path)
    source = str(path)
    if not path.is_file():
        raise DataError(f"file not found (resolved: {path.resolve()}); expected an angle table",
                        source)
    sep = "," if path.suffix.lower() == ".csv" else "\t"
    df, lines = read_table(path, sep=sep, what="angle table", skip_initial_space=False)
    df.columns = [str(c).strip() for c in df.columns]
    dupes = sorted({c for c in df.columns if list(df.columns).count(c) > 1})
    if dupes:
        raise DataError(f"columns {dupes[:5]} appear more than once; expected each column once",
                        source, "header")
    if len(df) == 0:
        raise DataError("no data rows after the header", source)
    layout = table_layout(df.columns)
    if layout == "bmc-ric":
        return _read_bmc_ric(df, source, lines)
    if layout == "generic":
        return _read_generic(df, source, lines)
    raise DataError(f"unknown table layout (columns {list(df.columns[:4])}...); expected BMC-RIC "
                    "('Time', 'Hip_Z_1', ...) or generic ('stride', 'sample', canonical names)",
                    source, "line 1")
