"""Containers for motion data: a timed :class:`Motion` and a cohort's normalised
:class:`Observations` (the paper's matrix W)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import pandas as pd

from ._errors import DataError
from ._limits import MAX_ABS_VALUE
from ._skeleton import N_VARIABLES, VARIABLES, Skeleton

__all__ = ["Motion", "Observations", "META_COLUMNS", "CONTACT_COLUMNS", "sample_columns",
           "MIN_TRAVEL_SPEED"]

#: Root travel speed (m/s) below which a trial is taken as treadmill running.
MIN_TRAVEL_SPEED = 0.3

#: Metadata columns of every observation, in order.
META_COLUMNS: tuple[str, ...] = (
    "subject", "trial", "sex", "age", "height_m", "weight_kg", "speed_m_s",
    "stride_duration_s",
)
#: Contact phases of each observation's stride, after :data:`META_COLUMNS`:
#: ``toe_off_phase`` (right toe-off), ``left_strike_phase`` and
#: ``left_toe_off_phase`` (the toe-off ending that left stance; it may pass 1
#: when the stance ends after the stride) as fractions of the stride from its
#: right foot strike, and ``contact_time_s``, the right foot's contact time
#: (s).  NaN where unknown (pre-normalised tables); filled with NaN when a
#: table lacks them.
CONTACT_COLUMNS: tuple[str, ...] = (
    "toe_off_phase", "left_strike_phase", "left_toe_off_phase", "contact_time_s",
)


def observed_mask(observed, source: str = "") -> np.ndarray:
    """A read-only (72,) bool mask of observed variables (``None``: all observed).

    Raises
    ------
    DataError
        When the mask does not have one entry per variable.
    """
    mask = (np.ones(N_VARIABLES, bool) if observed is None
            else np.array(observed, dtype=bool))
    if mask.shape != (N_VARIABLES,):
        raise DataError(f"observed mask has shape {mask.shape}; expected ({N_VARIABLES},)",
                        source)
    mask.setflags(write=False)
    return mask


def sample_columns(n_samples: int, variables=VARIABLES) -> list[str]:
    """Wide-table column names ``variable@sample``, sample-major like ``W.reshape(n, -1)``."""
    return [f"{v}@{s}" for s in range(n_samples) for v in variables]


@dataclass(frozen=True, eq=False)
class Motion:
    """A motion in the canonical skeleton.

    Parameters
    ----------
    values : ndarray, shape (n_frames, 72)
        Canonical variables in the order of :data:`biomotion.VARIABLES`;
        translations in metres, rotations in degrees.
    frame_time : float
        Seconds between frames (BVH ``Frame Time``).
    observed : ndarray of bool, shape (72,), optional
        Which variables the source measured; the others hold a neutral pose.
    skeleton : Skeleton, optional
        Segment offsets read from the source (``None``: scale the canonical
        skeleton from the subject's height).
    source : str
        Where the motion came from, for messages.
    start_time : float
        Time of the first frame (s) in the source's own time base (an OpenSim
        file's ``time`` column need not start at 0); every time biomotion
        reports for this motion (foot strikes, strides) is in that base.
    """

    values: np.ndarray
    frame_time: float
    observed: np.ndarray = field(default=None)
    skeleton: Skeleton | None = None
    source: str = ""
    start_time: float = 0.0

    def __post_init__(self):
        values = np.asarray(self.values, dtype=float)
        if values.ndim != 2 or values.shape[1] != N_VARIABLES:
            raise DataError(
                f"motion values have shape {values.shape}; expected (n_frames, {N_VARIABLES})",
                self.source,
            )
        if not np.isfinite(values).all():
            frame, col = np.argwhere(~np.isfinite(values))[0]
            raise DataError(
                f"non-finite value {values[frame, col]} in {VARIABLES[col]}; "
                "expected finite numbers (fill or drop gaps before import)",
                self.source, f"frame {frame}",
            )
        if np.abs(values).max(initial=0.0) > MAX_ABS_VALUE:
            frame, col = np.argwhere(np.abs(values) > MAX_ABS_VALUE)[0]
            raise DataError(
                f"value {values[frame, col]:g} in {VARIABLES[col]}; expected at most "
                f"{MAX_ABS_VALUE:g} in magnitude (deg or m): these numbers are not a motion",
                self.source, f"frame {frame}",
            )
        if not np.isfinite(self.start_time):
            raise DataError(f"start time {self.start_time!r} s; expected a finite number",
                            self.source)
        if not (np.isfinite(self.frame_time) and self.frame_time > 0):
            raise DataError(
                f"frame time {self.frame_time!r} s; expected a positive number of seconds",
                self.source,
            )
        observed = observed_mask(self.observed, self.source)
        values.setflags(write=False)
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "observed", observed)

    @property
    def n_frames(self) -> int:
        return self.values.shape[0]

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    @property
    def times(self) -> np.ndarray:
        """Time of each frame (s), shape (n_frames,), from :attr:`start_time`."""
        return self.start_time + np.arange(self.n_frames) * self.frame_time

    def travel_velocity(self) -> np.ndarray:
        """The root's least-squares horizontal velocity (m/s), ``(vx, vz)``; zero for one frame.

        Overground running travels (see :data:`MIN_TRAVEL_SPEED`); treadmill running does not.
        """
        if self.n_frames < 2:
            return np.zeros(2)
        return np.polyfit(self.times, self.values[:, [0, 2]], 1)[0]

    def is_overground(self) -> bool:
        """Whether the root travels at :data:`MIN_TRAVEL_SPEED` or more (else a treadmill)."""
        return bool(np.hypot(*self.travel_velocity()) >= MIN_TRAVEL_SPEED)

    def frame_at(self, t) -> np.ndarray:
        """Fractional frame index of time(s) ``t`` (s, the motion's time base)."""
        return (np.asarray(t, dtype=float) - self.start_time) / self.frame_time

    def with_values(self, values: np.ndarray) -> "Motion":
        """A copy with other values (same timing, mask, skeleton and source)."""
        return replace(self, values=values)

    def to_frame(self) -> pd.DataFrame:
        """The motion as a table: ``time`` then the 72 variables."""
        df = pd.DataFrame(self.values, columns=list(VARIABLES))
        df.insert(0, "time", self.times)
        return df


@dataclass(frozen=True, eq=False)
class Observations:
    """Time-normalised observations of a cohort: the paper's matrix W.

    Parameters
    ----------
    W : ndarray, shape (n, N, 72)
        One representative stride per observation, N samples per stride.
    meta : DataFrame, n rows
        At least :data:`META_COLUMNS`; ``sex`` is ``"M"`` or ``"F"``.
        :data:`CONTACT_COLUMNS` are added (NaN) when missing, after
        ``stride_duration_s``.
    observed : ndarray of bool, shape (72,)
        Variables measured in this cohort (others hold a neutral pose).
    """

    W: np.ndarray
    meta: pd.DataFrame
    observed: np.ndarray = field(default=None)

    def __post_init__(self):
        W = np.asarray(self.W, dtype=float)
        if W.ndim != 3 or W.shape[2] != N_VARIABLES:
            raise ValueError(f"W has shape {W.shape}; expected (n, N, {N_VARIABLES})")
        if len(self.meta) != W.shape[0]:
            raise ValueError(f"meta has {len(self.meta)} rows for {W.shape[0]} observations")
        missing = [c for c in META_COLUMNS if c not in self.meta.columns]
        if missing:
            raise ValueError(f"meta lacks columns {missing}; expected {list(META_COLUMNS)}")
        observed = observed_mask(self.observed)
        W.setflags(write=False)
        meta = self.meta.reset_index(drop=True)
        absent = [c for c in CONTACT_COLUMNS if c not in meta.columns]
        if absent:
            meta = meta.copy()
            at = list(meta.columns).index("stride_duration_s") + 1
            for k, c in enumerate(absent):
                meta.insert(at + k, c, np.nan)
        object.__setattr__(self, "W", W)
        object.__setattr__(self, "meta", meta)
        object.__setattr__(self, "observed", observed)

    @property
    def n_observations(self) -> int:
        return self.W.shape[0]

    @property
    def n_samples(self) -> int:
        return self.W.shape[1]

    def __len__(self) -> int:
        return self.n_observations

    def subset(self, index) -> "Observations":
        """Observations at integer positions or a boolean mask."""
        index = np.asarray(index)
        return Observations(self.W[index], self.meta.iloc[index], self.observed)

    def to_frame(self) -> pd.DataFrame:
        """Wide table: metadata columns, then ``variable@sample`` for observed variables."""
        cols = [v for v, o in zip(VARIABLES, self.observed) if o]
        data = self.W[:, :, self.observed].reshape(self.n_observations, -1)
        wide = pd.DataFrame(data, columns=sample_columns(self.n_samples, cols))
        return pd.concat([self.meta.reset_index(drop=True), wide], axis=1)

    def to_csv(self, path) -> None:
        """Write :meth:`to_frame` atomically, text escaped against formula injection."""
        from ._csv import write_csv  # noqa: PLC0415

        write_csv(self.to_frame(), path)

    def __repr__(self) -> str:
        meta = self.meta
        sexes = meta["sex"].value_counts().to_dict()
        unknown = int(meta["sex"].isna().sum())
        by_sex = f"{sexes.get('F', 0)} F, {sexes.get('M', 0)} M" + (
            f", {unknown} sex unknown" if unknown else "")
        return (f"Observations(n={self.n_observations} ({by_sex}), N={self.n_samples} samples, "
                f"{int(self.observed.sum())} of {N_VARIABLES} variables observed, "
                f"{meta['subject'].nunique()} subjects)")

    def summary(self) -> str:
        """Readable text: size, subjects, sexes and the range of each metadata column."""
        meta = self.meta
        lines = [repr(self)]
        for col, unit in (("age", "years"), ("height_m", "m"), ("weight_kg", "kg"),
                          ("speed_m_s", "m/s"), ("stride_duration_s", "s")):
            x = pd.to_numeric(meta[col], errors="coerce").to_numpy(dtype=float)
            known = x[np.isfinite(x)]
            text = (f"{known.min():.4g}-{known.max():.4g} {unit}" if known.size
                    else "not recorded")
            if known.size and known.size < x.size:
                text += f" ({x.size - known.size} unknown)"
            lines.append(f"  {col}: {text}")
        names = [v for v, o in zip(VARIABLES, self.observed) if o]
        shown = ", ".join(names) if len(names) <= 9 else f"{', '.join(names[:6])}, ... ({len(names)})"
        lines.append(f"  observed variables: {shown}")
        return "\n".join(lines)

    @classmethod
    def from_frame(cls, df: pd.DataFrame, source: str = "", lines=None) -> "Observations":
        """Inverse of :meth:`to_frame`; absent variables are neutral (0) and unobserved.

        Parameters
        ----------
        df : DataFrame
            :data:`META_COLUMNS` (extra columns kept) and ``variable@sample``
            columns; every observed variable needs every sample ``0..N-1``.
        source : str
            Origin for messages.
        lines : array_like of int, optional
            The file line of each row (default: row ``i`` on line ``i + 2``).

        Raises
        ------
        DataError
            No, duplicate, unknown or incomplete ``variable@sample`` columns,
            N outside the bounds of docs/security.md, a missing or non-numeric
            value (row = file line, column, value).
        CohortError
            Metadata problems (sex, implausible age/height/weight/speed/stride
            duration, e.g. a height in cm), each with row, column and value.
        """
        from ._observation_table import check_observation_frame  # noqa: PLC0415

        W, meta, observed = check_observation_frame(df, source, lines)
        return cls(W, meta, observed)

    @classmethod
    def read_csv(cls, path) -> "Observations":
        """Read an observations table (the output of ``biomotion cycles``); see :meth:`from_frame`."""
        from ._csv import read_table  # noqa: PLC0415

        df, lines = read_table(path, what="observations table")
        return cls.from_frame(df, source=str(path), lines=lines)
