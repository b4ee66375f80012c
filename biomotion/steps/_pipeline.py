"""Steps 1-3 of the method on a cohort: one representative normalised stride per trial.

For each trial (one cohort row): load; correct angular offsets (static trial
or leading quiet standing); align the heading; find foot strikes, the steady
strides and the representative stride; check the joint ranges of motion over
every steady stride; normalise.  Pre-normalised tables (:class:`StrideSet`)
skip strike detection, offsets and heading.  A trial that fails is reported
and skipped, never silently dropped; a trial with a non-physiological angle is
rejected with the joint, frame and value.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ._cleaning import ROM_LIMITS, align_heading, check_range_of_motion, correct_offsets
from ..core._csv import write_csv
from ..core._errors import DATA_ERRORS, DataError, raise_if_bug
from ..core._limits import check_limit
from ..core._motion import CONTACT_COLUMNS, META_COLUMNS, Observations
from ._normalisation import resample_strides
from ..core._skeleton import N_VARIABLES, VARIABLES
from ._strides import STRIDE_CHOICES, _middle, analyse_strides, representative

__all__ = ["extract_observations", "CleaningReport", "REPORT_COLUMNS"]

REPORT_COLUMNS: tuple[str, ...] = (
    "subject", "trial", "file", "status", "reason", "offset_reference", "max_abs_offset_deg",
    "heading_deg", "n_strides", "n_steady", "chosen_stride", "chosen_start_s",
    "stride_duration_s", "speed_m_s", *CONTACT_COLUMNS, "rom_variable", "rom_frame",
    "rom_value_deg",
)
_ROT = np.array([not v.startswith("Pelvis.t") for v in VARIABLES])


#: Report columns that count or index (whole numbers, empty where not applicable).
_INTEGER_COLUMNS = ("n_strides", "n_steady", "chosen_stride", "rom_frame")


def _range(values, fmt: str, unit: str, missing: str) -> str:
    v = pd.to_numeric(values, errors="coerce").dropna()
    if not len(v):
        return missing
    low, high = v.min(), v.max()
    return f"{low:{fmt}}-{high:{fmt}} {unit}" if low != high else f"{low:{fmt}} {unit}"


@dataclass(frozen=True, eq=False)
class CleaningReport:
    """What steps 1-3 did to each trial.

    Attributes
    ----------
    table : DataFrame
        One row per cohort row, columns :data:`REPORT_COLUMNS`; ``status`` is
        ``"kept"``, ``"rejected"`` (range of motion) or ``"failed"`` (could not
        be loaded or processed; ``reason`` holds the error message).  Counts
        and indices (``n_strides, n_steady, chosen_stride, rom_frame``) are
        whole numbers (pandas ``Int64``, empty where not applicable).
    """

    table: pd.DataFrame

    def __post_init__(self):
        table = self.table.copy()
        for col in _INTEGER_COLUMNS:
            if col in table.columns:
                table[col] = pd.array(pd.to_numeric(table[col], errors="coerce").round(),
                                      dtype="Int64")
        object.__setattr__(self, "table", table)

    def counts(self) -> dict:
        return {s: int((self.table["status"] == s).sum()) for s in ("kept", "rejected", "failed")}

    def __repr__(self) -> str:
        c = self.counts()
        return (f"CleaningReport({len(self.table)} trials: {c['kept']} kept, "
                f"{c['rejected']} rejected, {c['failed']} failed)")

    def summary(self) -> str:
        """Readable text: counts, then every rejected or failed trial with its reason."""
        c = self.counts()
        lines = [f"Cleaning report: {len(self.table)} trial(s): {c['kept']} kept, "
                 f"{c['rejected']} rejected (range of motion), {c['failed']} failed"]
        kept = self.table[self.table["status"] == "kept"]
        if len(kept):
            heading = np.abs(pd.to_numeric(kept["heading_deg"], errors="coerce"))
            offset = pd.to_numeric(kept["max_abs_offset_deg"], errors="coerce").abs().max()
            lines.append(
                "  kept: stride duration "
                + _range(kept["stride_duration_s"], ".3f", "s",
                         "not recorded (time-normalised tables)")
                + "; max |offset| " + (f"{offset:.2f} deg" if np.isfinite(offset) else "n/a")
                + "; |heading| "
                + (f"up to {heading.max():.1f} deg" if heading.notna().any()
                   else "not applicable (pre-normalised tables)"))
        for r in self.table[self.table["status"] != "kept"].itertuples():
            lines.append(f"  {r.status}: {r.subject} {r.trial} ({r.file}): {r.reason}")
        return "\n".join(lines)

    def to_csv(self, path) -> None:
        """Write the table atomically, text cells escaped against formula injection."""
        write_csv(self.table, path)


def _read_static(path, length_unit="cm"):
    ext = path.suffix.lower()
    if ext == ".bvh":
        from ..io._bvh import read_bvh
        return read_bvh(path, length_unit=length_unit)
    if ext == ".mot":
        from ..io._opensim import read_mot
        return read_mot(path)
    raise DataError(f"static trial type {ext!r} not supported; expected .bvh or .mot", str(path))


def _static_reader(length_unit="cm"):
    """``read(path)``: :func:`_read_static` once per file (its motion or its error), however
    many rows of a cohort name that standing trial (docs/security.md)."""
    done: dict = {}

    def read(path):
        if path not in done:
            try:
                done[path] = (_read_static(path, length_unit), None)
            except (DataError, OSError) as exc:
                done[path] = (None, exc)
        motion, error = done[path]
        if error is not None:
            raise error
        return motion

    return read


def _worst(violations: pd.DataFrame) -> pd.Series:
    excess = np.maximum(violations["low"] - violations["value"],
                        violations["value"] - violations["high"])
    return violations.iloc[int(np.argmax(excess.to_numpy()))]


def _rom_reason(violations: pd.DataFrame) -> str:
    w = _worst(violations)
    where = f"frame {int(w.frame)}" + (f" ({w.time_s:.3f} s)" if np.isfinite(w.time_s) else "")
    if "stride" in violations.columns:
        where = f"stride {int(w.stride)}, sample {int(w.frame)}"
    return (f"{len(violations)} angle sample(s) outside the range of motion; worst: {w.joint} "
            f"({w.variable}) = {w.value:.1f} deg at {where}; expected {w.low:.0f} to "
            f"{w.high:.0f} deg (limits: docs/steps.md)")


def _process_motion(motion, row, cohort, i, n_samples, speed_tolerance, rom_limits, rec,
                    stride_choice="median", read_static=None):
    static = cohort.static_path(i) if hasattr(cohort, "static_path") else None
    read_static = read_static or _static_reader(getattr(cohort, "length_unit", "cm"))
    reference = read_static(static) if static is not None else None
    motion, offsets = correct_offsets(motion, reference=reference)
    rec["offset_reference"] = offsets.name
    rec["max_abs_offset_deg"] = float(np.abs(offsets).max())
    motion, heading = align_heading(motion)
    rec["heading_deg"] = heading
    belt = row.get("speed_m_s")
    belt = None if belt is None or not np.isfinite(float(belt)) else float(belt)
    analysis = analyse_strides(motion, height_m=float(row["height_m"]), speed_m_s=belt,
                               speed_tolerance=speed_tolerance, n_samples=n_samples,
                               stride_choice=stride_choice)
    c = analysis.candidates
    rec.update(n_strides=len(c), n_steady=int(c["steady"].sum()), chosen_stride=analysis.chosen,
               chosen_start_s=float(c.loc[analysis.chosen, "start_s"]),
               stride_duration_s=analysis.stride_duration_s,
               speed_m_s=belt if belt is not None else analysis.steady_speed_m_s,
               **{k: float(c.loc[analysis.chosen, k]) for k in CONTACT_COLUMNS})
    steady = c[c["steady"]]
    first = int(np.floor(motion.frame_at(steady["start_s"].min())))
    last = int(np.ceil(motion.frame_at(steady["end_s"].max())))
    frames = np.arange(first, min(last, motion.n_frames - 1) + 1)
    violations = check_range_of_motion(motion.values[frames], motion.observed, limits=rom_limits,
                                       times=motion.times[frames])
    violations["frame"] += first  # trial frame numbers, as the report promises
    return analysis.stride, violations, analysis.reason, motion.observed


def _process_strides(strides, row, n_samples, rom_limits, rec, stride_choice="median"):
    """A table of separately cut strides: each stride is checked on its own.

    Unlike a raw trial (one recording: a glitch anywhere rejects it), the
    strides of a pre-normalised table are separate measurements, so a stride
    outside the range of motion is dropped and the representative stride is
    chosen among the others; the trial is rejected only when none is left.
    """
    W = resample_strides(strides, n_samples)
    # the samples as the table holds them (a report's "sample" is the table's own)
    rows = [check_range_of_motion(w, strides.observed, limits=rom_limits).assign(stride=k)
            for k, w in enumerate(strides.values)]
    violations = pd.concat(rows, ignore_index=True)
    clean = np.setdiff1d(np.arange(len(W)), violations["stride"].unique())
    speed = row.get("speed_m_s")
    rec.update(offset_reference="none (pre-normalised table)", max_abs_offset_deg=0.0,
               heading_deg=np.nan, n_strides=len(W), n_steady=len(clean),
               chosen_start_s=np.nan, speed_m_s=np.nan if speed is None else float(speed))
    if not len(clean):
        return W[0], violations, "", strides.observed
    pick, _ = representative(W[clean], _ROT & strides.observed)
    best = int(clean[pick])
    if stride_choice == "middle":  # strides of a table are in recorded order
        k = np.arange(len(W), dtype=float)
        steady = np.isin(np.arange(len(W)), clean)
        best = _middle(k, k + 1, steady)
    durations = np.asarray(strides.durations, dtype=float)
    rec.update(chosen_stride=best, stride_duration_s=float(durations[best]))
    dropped = len(W) - len(clean)
    how = ("the nearest the middle of the table's strides" if stride_choice == "middle"
           else "the closest to the median normalised stride")
    reason = (f"stride {best} of {len(W)} is {how} of the {len(clean)} inside the range of "
              "motion (pre-normalised table: no strike detection; frames are samples)")
    if dropped:
        reason += f"; {dropped} stride(s) dropped: {_rom_reason(violations)}"
    return W[best], violations.iloc[:0], reason, strides.observed


def _failure(exc: BaseException, cohort) -> str:
    """The report's reason for a trial that raised ``exc``."""
    public = getattr(cohort, "public", str)
    if isinstance(exc, DATA_ERRORS):
        return public(str(exc) or type(exc).__name__)
    return public(f"unexpected {type(exc).__name__} while processing this trial: {exc} "
                  "(a bug in biomotion: please report it with this file)")


def extract_observations(cohort, *, n_samples: int = 50, speed_tolerance: float = 0.1,
                         rom_limits=ROM_LIMITS, on_error: str = "skip",
                         stride_choice: str = "median", progress=None):
    """Run steps 1-3 on every trial of a cohort.

    Parameters
    ----------
    cohort : Cohort
        Rows with ``subject, trial, file, sex, age, height_m, weight_kg,
        speed_m_s`` (speed may be NaN: measured from root travel).
    n_samples : int
        N, samples per normalised stride (4-1000, docs/security.md).
    speed_tolerance : float
        Steady strides: speed within this fraction of the trial's steady speed.
    rom_limits : mapping of str to (float, float)
        Joint range-of-motion limits (deg), default :data:`ROM_LIMITS`.
    on_error : {"skip", "raise"}
        ``"skip"``: a trial that fails in any way (bad data, or even a bug) is
        reported (status ``"failed"``, the error as ``reason``) and skipped;
        ``"raise"``: re-raise its error.  In strict mode
        (``$BIOMOTION_STRICT``, set by the test suite) an exception that is
        not a :class:`DataError` or ``OSError`` -- a bug -- propagates even
        with ``"skip"``.
    stride_choice : {"median", "middle"}
        Representative stride: closest to the median stride (default) or in
        the middle of the running sequence, the paper's choice
        (:func:`analyse_strides`).
    progress : callable(done, total), optional
        Called after each trial (e.g. a progress line).

    Returns
    -------
    observations : Observations
        W with shape (n_kept, n_samples, 72); meta has :data:`META_COLUMNS`
        (``speed_m_s`` measured where the cohort's is NaN) and
        :data:`CONTACT_COLUMNS` (the chosen stride's contact phases; NaN for
        pre-normalised tables).
    report : CleaningReport

    Raises
    ------
    DataError
        When no trial is kept (the report is in the message).
    ValueError
        Bad arguments (checked before any trial is read).
    """
    if on_error not in ("skip", "raise"):
        raise ValueError(f"on_error={on_error!r}; expected 'skip' or 'raise'")
    if stride_choice not in STRIDE_CHOICES:
        raise ValueError(f"stride_choice={stride_choice!r}; expected one of {STRIDE_CHOICES}")
    if not isinstance(n_samples, (int, np.integer)):
        raise ValueError(f"n_samples={n_samples!r}; expected a whole number of samples")
    check_limit("samples", n_samples, "n_samples")
    if not 0 < float(speed_tolerance) < 1:
        raise ValueError(f"speed_tolerance={speed_tolerance!r}; expected a fraction in (0, 1)")
    records, strides, metas, observed = [], [], [], np.zeros(N_VARIABLES, bool)
    read_static = _static_reader(getattr(cohort, "length_unit", "cm"))
    for i in range(len(cohort)):
        row = cohort.meta.iloc[i]
        rec = {c: np.nan for c in REPORT_COLUMNS}
        rec.update(subject=row["subject"], trial=row["trial"], file=row["file"])
        try:
            trial = cohort.load_trial(i)
            if hasattr(trial, "frame_time"):
                out = _process_motion(trial, row, cohort, i, n_samples, speed_tolerance,
                                      rom_limits, rec, stride_choice, read_static)
            else:
                out = _process_strides(trial, row, n_samples, rom_limits, rec, stride_choice)
        except Exception as exc:  # noqa: BLE001 - one trial's failure never sinks a cohort
            if on_error == "raise":
                raise
            raise_if_bug(exc)
            rec.update(status="failed", reason=_failure(exc, cohort))
            records.append(rec)
            if progress is not None:
                progress(i + 1, len(cohort))
            continue
        stride, violations, reason, obs = out
        if len(violations):
            worst = _worst(violations)
            rec.update(status="rejected", reason=_rom_reason(violations),
                       rom_variable=worst.variable, rom_frame=int(worst.frame),
                       rom_value_deg=float(worst.value))
        else:
            rec.update(status="kept", reason=reason)
            strides.append(stride)
            observed |= obs
            meta = {c: row.get(c, np.nan) for c in META_COLUMNS}
            meta.update(speed_m_s=rec["speed_m_s"], stride_duration_s=rec["stride_duration_s"],
                        **{c: rec[c] for c in CONTACT_COLUMNS})
            metas.append(meta)
        records.append(rec)
        if progress is not None:
            progress(i + 1, len(cohort))
    report = CleaningReport(pd.DataFrame(records, columns=list(REPORT_COLUMNS)))
    if not strides:
        raise DataError(f"no trial kept out of {len(cohort)}:\n{report.summary()}",
                        getattr(cohort, "source", "") or getattr(cohort, "name", ""))
    obs = Observations(np.stack(strides),
                       pd.DataFrame(metas, columns=list(META_COLUMNS + CONTACT_COLUMNS)), observed)
    return obs, report
