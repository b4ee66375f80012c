"""Cohorts: a metadata table (one row per trial), validated, and its trials loaded.

CSV schema (``docs/importers.md``): ``subject, trial, file, sex, age,
height_m, weight_kg, speed_m_s`` plus any extra columns (kept; e.g.
``static_file``).  ``file`` paths are relative to the CSV's folder (absolute
paths work too).  Validation collects every problem into one
:class:`biomotion.CohortError`; rows are numbered as lines of the CSV file
with the header as line 1.
"""

from __future__ import annotations

import dataclasses
import functools
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator

import numpy as np
import pandas as pd

from ..core._csv import read_table
from ..core._limits import MAX_COHORT_ROWS
from ..core._errors import CohortError, DataError, Problem
from ..core._body_values import value_problem
from ..core._design import SEX_EXPECTED, sex_label
from ..core._table_checks import (TRIAL_TOLERANCE, RowWarning, bidi_problem,
                                   identity_problems, subject_problems)

__all__ = ["Cohort", "read_cohort", "read_hamner", "read_bmc_ric", "COHORT_COLUMNS",
           "TRIAL_EXTENSIONS"]

#: Required columns of a cohort table, in order.
COHORT_COLUMNS: tuple[str, ...] = (
    "subject", "trial", "file", "sex", "age", "height_m", "weight_kg", "speed_m_s",
)
#: Trial file types :meth:`Cohort.load_trial` can read.
TRIAL_EXTENSIONS: tuple[str, ...] = (".bvh", ".mot", ".txt", ".tsv", ".csv")

_ROW_NOTE = "rows are CSV lines, header = line 1"
#: Window of the root-travel speed (s): over a stride of every running speed.
_TRAVEL_WINDOW_S = 1.5


def _blank(value) -> bool:
    return value is None or (isinstance(value, float) and np.isnan(value)) or (
        isinstance(value, str) and not value.strip())


def _number(value):
    """float(value), NaN for blank, None when not a number."""
    if _blank(value):
        return np.nan
    try:
        out = float(str(value).strip())
    except ValueError:
        return None
    return out if np.isfinite(out) else None


def _range_problem(column: str, x: float) -> str | None:
    """What is wrong with a plausible-unit value, or None."""
    why = value_problem(column, x)
    if why and column == "speed_m_s" and not why.endswith("km/h: divide by 3.6"):
        why += " (or empty: measured from root travel)"
    return why


#: Numeric columns of a cohort table (plausible values: core/_body_values.py).
_NUMBER_COLUMNS = ("age", "height_m", "weight_kg", "speed_m_s")


def _validate(df: pd.DataFrame, root: Path, allow_unknown_sex: bool, lines, confine: bool
              ) -> tuple[pd.DataFrame, list[Problem], list[str]]:
    """The checked table, every problem (:class:`Problem`) and the notices.

    Each rule is one small check below; all run, so every problem of a table
    is reported at once (a table without its columns, or without rows, stops
    early: nothing else can be checked).
    """
    def line(i: int) -> int:
        # the file line of row i (a frame without lines: header on line 1, no blank lines)
        return int(lines[i]) if lines is not None else i + 2

    df = df.copy()
    df.columns = [str(c).strip() for c in df.columns]
    problems, complete = _column_problems(df)
    if not complete:
        return df, problems, []
    out = df.copy()
    notices: list[str] = []
    for check in (_identity, functools.partial(_sexes, allow_unknown_sex=allow_unknown_sex),
                  *(functools.partial(_numbers, column=c) for c in _NUMBER_COLUMNS),
                  functools.partial(_files, root=root, confine=confine)):
        found, noticed = check(df, out, line)
        problems += found
        notices += noticed
    problems += subject_problems(out, line)
    return out, problems, notices


def _column_problems(df: pd.DataFrame) -> tuple[list[Problem], bool]:
    """Missing or repeated columns, no rows; and whether the rows can be checked."""
    problems = []
    missing = [c for c in COHORT_COLUMNS if c not in df.columns]
    if missing:
        problems.append(Problem(None, None, missing, f"the columns {list(COHORT_COLUMNS)}; "
                                f"missing: {', '.join(missing)}"))
    dupes = sorted({c for c in df.columns if list(df.columns).count(c) > 1})
    if dupes:
        problems.append(Problem(None, None, dupes, "each column name once"))
    elif len(df) == 0:
        problems.append(Problem(None, None, "no rows", "one row per trial"))
    return problems, not dupes and len(df) > 0


def _identity(df, out, line) -> tuple[list[Problem], list[str]]:
    """subject and trial non-empty and unique together (core/_table_checks.py); file non-empty."""
    problems = []
    if {"subject", "trial"} <= set(df.columns):
        out["subject"], out["trial"], problems = identity_problems(df["subject"], df["trial"],
                                                                   line)
    if "file" in df.columns:
        out["file"] = ["" if _blank(v) else str(v).strip() for v in df["file"]]
        problems += [Problem(line(i), "file", "", "a non-empty file")
                     for i, v in enumerate(df["file"]) if _blank(v)]
    return problems, []


def _sexes(df, out, line, allow_unknown_sex: bool) -> tuple[list[Problem], list[str]]:
    """sex as "M"/"F" (any accepted spelling: core/_design.py); empty only when allowed."""
    if "sex" not in df.columns:
        return [], []
    problems, labels = [], []
    for i, v in enumerate(df["sex"]):
        try:
            label = sex_label(v)
        except ValueError:
            problems.append(Problem(line(i), "sex", v, SEX_EXPECTED))
            label = ""
        if label is None and not allow_unknown_sex:
            problems.append(Problem(line(i), "sex", "", "'M' or 'F'"))
        labels.append(label or np.nan)
    out["sex"] = pd.Series(labels, index=df.index, dtype=object)
    unknown = int(out["sex"].isna().sum()) if allow_unknown_sex else 0
    notices = [f"sex unknown for {unknown} row(s): a model fitted on this cohort cannot use "
               "gender unless those rows are dropped"] if unknown else []
    return problems, notices


def _numbers(df, out, line, column: str) -> tuple[list[Problem], list[str]]:
    """A plausible number (core/_body_values.py); which columns may be empty, and when."""
    if column not in df.columns:
        return [], []
    problems, values = [], []
    for i, v in enumerate(df[column]):
        x = _number(v)
        why = "a number" if x is None else (None if np.isnan(x) else _range_problem(column, x))
        if why:
            problems.append(Problem(line(i), column, v, why))
        values.append(np.nan if why else x)  # NaN: reported (or empty), compared with nothing
    out[column] = np.array(values, dtype=float)
    blank = np.flatnonzero([_blank(v) for v in df[column]])
    if not len(blank):
        return problems, []
    if column in ("height_m", "weight_kg"):
        return problems + [Problem(line(i), column, "", f"a number ({column})") for i in blank], []
    if column == "age" and len(blank) == len(df):
        return problems, ["age is empty for every row: age is unknown (NaN) in this cohort"]
    if column == "age":
        return problems + [Problem(line(i), "age", "", "a number (age may be empty only for "
                                   "the whole column)") for i in blank], []
    return problems, [f"speed_m_s empty for {len(blank)} row(s): it will be measured from root "
                      "travel (not possible for treadmill trials)"]


def _files(df, out, line, root: Path, confine: bool) -> tuple[list[Problem], list[str]]:
    """file and static_file: inside the folder when confined, existing, a trial type; and no
    trial file named by two rows (one recording is one observation)."""
    problems, first_row = [], {}
    for column in ("file", "static_file"):
        if column not in df.columns:
            continue
        for i, v in enumerate(out[column] if column == "file" else df[column]):
            if _blank(v):
                continue
            p = _resolve(root, str(v).strip(), confine)
            why = _file_problem(str(v), p, column, confine)
            if why:
                problems.append(Problem(line(i), column, v, why))
            elif column == "file" and p in first_row:
                problems.append(Problem(line(i), column, v, "a trial file no other row names "
                                        f"(row {first_row[p]} names it too: one recording is "
                                        "one observation)"))
            elif column == "file":
                first_row[p] = line(i)
    return problems, []


def _file_problem(cell: str, p: Path | None, column: str, confine: bool) -> str | None:
    if bidi_problem(cell):
        return f"a file name without a {bidi_problem(cell)}"
    if p is None:
        return "a path inside the cohort table's folder (files outside it are not opened here)"
    if column == "file" and p.suffix.lower() not in TRIAL_EXTENSIONS:
        return f"a file ending in {', '.join(TRIAL_EXTENSIONS)}"
    if not _is_file(p):
        where = "relative to the cohort table's folder" if confine else f"resolved: {p}"
        return f"an existing file ({where})"
    return None


def _travel_speed(motion) -> float | None:
    """An overground trial's running speed from its root travel (m/s); None on a treadmill.

    The horizontal root speed over :data:`_TRAVEL_WINDOW_S` windows (a stride or more, so
    the speed's swing within a stride averages out), at its 90th percentile: the steady
    part of a trial that also stands, speeds up and slows down.
    """
    if not motion.is_overground():
        return None
    xz = np.asarray(motion.values)[:, [0, 2]]
    w = int(min(motion.n_frames - 1, max(1, round(_TRAVEL_WINDOW_S / motion.frame_time))))
    speed = np.hypot(*(xz[w:] - xz[:-w]).T) / (w * motion.frame_time)
    return float(np.quantile(speed, 0.9))


def _is_file(p: Path) -> bool:
    try:
        return p.is_file()
    except (OSError, ValueError):  # e.g. a name too long for the file system
        return False


def _resolve(root: Path, name: str, confine: bool = False) -> Path | None:
    """The file a cohort cell names; None when ``confine`` and it lies outside ``root``.

    The confinement rule (docs/security.md): a confined cohort (an upload in
    the app, or ``--confine`` on the command line) opens only files whose
    resolved path (symbolic links followed) is inside its table's folder; an
    unconfined one (the library's and command line's default: the user's own
    tables) also follows absolute paths, ``~`` and ``..``.
    """
    try:
        if confine:
            p = (root / name).resolve()
            return p if p.is_relative_to(root) else None
        p = Path(name).expanduser()
        return (p if p.is_absolute() else root / p).resolve()
    except (OSError, ValueError, RuntimeError):  # NUL byte, symlink loop
        return None if confine else root / name


@dataclass(frozen=True, eq=False)
class Cohort:
    """A validated cohort table and the folder its file paths are relative to.

    Parameters
    ----------
    meta : DataFrame
        One row per trial: :data:`COHORT_COLUMNS` (``sex`` "M"/"F", or NaN
        when unknown and allowed; ``age``/``speed_m_s`` may be NaN) plus any
        extra columns.
    root : Path
        Folder of the CSV; relative ``file`` paths resolve against it.
    name : str
        Label for reports.
    notices : tuple of str
        Non-fatal remarks from validation (e.g. age unknown for all rows).
    confine : bool
        Open only files inside ``root`` (see :func:`read_cohort`), and name
        files in messages relative to it (never a server path).
    length_unit : str or float
        Unit of the BVH trials' offsets and positions (:func:`biomotion.read_bvh`).
    source : str
        Where the table came from, for messages (the CSV's path; its name when confined).
    lines : tuple of int
        The file line of each row (``row N`` in messages; default ``i + 2``).

    Build with :func:`read_cohort` or :meth:`from_frame`, which validate.
    """

    meta: pd.DataFrame
    root: Path
    name: str = ""
    notices: tuple[str, ...] = field(default=())
    confine: bool = False
    length_unit: str | float = "cm"
    source: str = ""
    lines: tuple[int, ...] = field(default=())

    @classmethod
    def from_frame(cls, meta: pd.DataFrame, root, name: str = "", *,
                   allow_unknown_sex: bool = False, source: str = "", confine: bool = False,
                   lines=None, length_unit: str | float = "cm") -> "Cohort":
        """Validate a metadata table and build a cohort.

        Parameters
        ----------
        meta : DataFrame
            The table (not modified).
        root : str or Path
            Folder that relative ``file`` paths are relative to.
        name : str
            Label for reports.
        allow_unknown_sex : bool
            Accept empty ``sex`` (kept as NaN, with a notice).
        source : str
            Origin for messages (default: ``name``).
        confine : bool
            Refuse every ``file``/``static_file`` outside ``root``.
        lines : array_like of int, optional
            The file line of each row (default: row ``i`` on line ``i + 2``).
        length_unit : str or float
            Unit of the BVH trials (default ``"cm"``).

        Raises
        ------
        CohortError
            Every problem found, each with row (CSV line, header = line 1),
            column, value and what was expected.
        """
        root = Path(root).expanduser().resolve()
        where = f"{source or name or 'cohort table'} ({_ROW_NOTE})"
        if not root.is_dir():
            shown = root.name if confine else str(root)
            raise CohortError([Problem(None, None, shown, "an existing cohort folder")], where)
        clean, problems, notices = _validate(meta, root, allow_unknown_sex, lines, confine)
        if problems:
            # table-level problems first, then by line (stable: column order within a line)
            raise CohortError(sorted(problems, key=lambda p: p.row or 0), where)
        lines = tuple(range(2, len(clean) + 2)) if lines is None else tuple(map(int, lines))
        return cls(clean.reset_index(drop=True), root, name, tuple(notices), confine,
                   length_unit, source or name, lines)

    def __len__(self) -> int:
        return len(self.meta)

    def __repr__(self) -> str:
        subjects = self.meta["subject"].nunique() if "subject" in self.meta else 0
        return (f"Cohort({self.name or 'unnamed'!r}: {len(self)} trials, {subjects} subjects"
                f"{', confined' if self.confine else ''})")

    def _file(self, i: int, column: str) -> Path:
        p = _resolve(self.root, str(self.meta[column].iloc[i]).strip(), self.confine)
        if p is None:  # validated already; a frame edited afterwards must not escape
            raise DataError(f"{column} {self.meta[column].iloc[i]!r} lies outside the cohort "
                            "table's folder; expected a path inside it", self.name,
                            f"row {i}")
        return p

    def path(self, i: int) -> Path:
        """Resolved trial file of row ``i`` (0-based position)."""
        return self._file(i, "file")

    def static_path(self, i: int) -> Path | None:
        """Resolved ``static_file`` of row ``i``, or None when absent or empty."""
        if "static_file" not in self.meta.columns or _blank(self.meta["static_file"].iloc[i]):
            return None
        return self._file(i, "static_file")

    def public(self, text: str) -> str:
        """``text`` with this cohort's folder removed from paths when confined.

        A confined cohort is an upload on a shared server: its messages name
        files relative to the upload, never by their server path.
        """
        text = str(text)
        if not self.confine:
            return text
        root = str(self.root)
        return text.replace(root + "/", "").replace(root, ".")

    def load_trial(self, i: int):
        """Read row ``i``'s trial: ``.bvh`` -> read_bvh, ``.mot`` -> read_mot,
        ``.txt``/``.tsv``/``.csv`` -> read_angle_table.

        Returns
        -------
        Motion or StrideSet

        Raises
        ------
        DataError
            From the reader, naming the file (relative to the cohort's folder
            when confined).
        """
        if not 0 <= i < len(self):
            raise IndexError(f"trial {i} out of range: the cohort has {len(self)} rows")
        try:
            trial = self._load(i)
            self._check_trial(i, trial)
            if self.confine:  # later messages about the trial name it by its public path
                trial = dataclasses.replace(trial, source=self.public(trial.source))
            return trial
        except (DataError, OSError) as exc:
            if not self.confine:
                raise
            if isinstance(exc, DataError):
                raise DataError(self.public(exc.message), self.public(exc.source),
                                exc.location) from None
            raise DataError(f"cannot read the trial ({self.public(exc.strerror or exc)})",
                            self.public(str(self.meta['file'].iloc[i]))) from None

    def row_name(self, i: int) -> str:
        """How messages name row ``i``: ``row N`` (its file line), subject and trial."""
        line = self.lines[i] if i < len(self.lines) else i + 2
        return f"row {line} ({self.meta['subject'].iloc[i]} {self.meta['trial'].iloc[i]})"

    def _check_trial(self, i: int, trial) -> None:
        """The row's speed and height against what the trial measures: a DataError beyond
        the hard bound of :data:`~biomotion.core._table_checks.TRIAL_TOLERANCE` (the trial
        is then reported and skipped), a warning naming the row beyond the soft one."""
        if not hasattr(trial, "frame_time"):
            return  # a table of strides: no root travel, no skeleton
        # a .mot trial stands on a skeleton of the row's height (read_mot checks its feet)
        own_skeleton = trial.skeleton is not None and self.path(i).suffix.lower() == ".bvh"
        measured = {"speed_m_s": (_travel_speed(trial), "the motion runs at", "m/s", ""),
                    "height_m": (trial.skeleton.height if own_skeleton else None,
                                 "the trial's skeleton is", "m tall",
                                 " (or the trial's length unit: length_unit, --length-unit)")}
        for column, (value, what, unit, hint) in measured.items():
            given = float(self.meta[column].iloc[i])
            if value is None or not (np.isfinite(given) and np.isfinite(value) and value > 0):
                continue
            soft, hard = TRIAL_TOLERANCE[column]
            off = abs(given / value - 1)
            text = (f"{self.row_name(i)}: {column} {given:g} but {what} {value:.2f} {unit} "
                    f"({100 * off:.0f} % apart)")
            if off > hard:
                raise DataError(f"{text}; expected within {100 * hard:g} %: correct the "
                                f"cohort table's {column}{hint}", trial.source)
            if off > soft:
                warnings.warn(f"{self.public(trial.source)}: {text}, more than {100 * soft:g} "
                              f"%: check the cohort table's {column}; the table's value is "
                              "kept as the runner's", RowWarning, stacklevel=3)

    def _load(self, i: int):
        path = self.path(i)
        ext = path.suffix.lower()
        if ext == ".bvh":
            from ._bvh import read_bvh  # lazy: optional dependency chain
            return read_bvh(path, length_unit=self.length_unit)
        if ext == ".mot":
            from ._opensim import read_mot
            # root translation as a displacement from the rest pose, like read_bvh
            return read_mot(path, height_m=float(self.meta["height_m"].iloc[i]))
        if ext in (".txt", ".tsv", ".csv"):
            from ._tables import read_angle_table
            return read_angle_table(path)
        raise DataError(f"unsupported trial file type {ext!r}; expected one of "
                        f"{', '.join(TRIAL_EXTENSIONS)}", str(path))

    def trials(self) -> Iterator[tuple[pd.Series, Callable[[], object]]]:
        """Each row with a zero-argument loader, so a caller can skip bad trials."""
        for i in range(len(self)):
            yield self.meta.iloc[i], functools.partial(self.load_trial, i)


def read_cohort(csv_path, *, allow_unknown_sex: bool = False, confine: bool = False,
                length_unit: str | float = "cm") -> Cohort:
    """Read and validate a cohort CSV.

    Parameters
    ----------
    csv_path : str or Path
        Comma-separated table with a header line (see :data:`COHORT_COLUMNS`).
    allow_unknown_sex : bool
        Accept empty ``sex`` cells (NaN).
    confine : bool
        The confinement rule (docs/security.md).  ``False`` (default, the
        user's own tables): ``file`` paths may be absolute or lead outside the
        CSV's folder (``../raw/run1.bvh``, ``~/data/...``).  ``True`` (uploads,
        anyone else's table on a shared machine): every resolved path, symbolic
        links followed, must lie inside the CSV's folder; messages name the
        table by its file name and trials relative to its folder.
    length_unit : str or float
        Unit of the BVH trials' offsets (``"cm"``, ``"m"``, ``"mm"``, ``"in"``).

    Returns
    -------
    Cohort
        ``root`` is the CSV's folder, ``name`` its stem.

    Raises
    ------
    CohortError
        Every problem of the table at once, by file line (blank lines and
        quoted multi-line cells counted).
    DataError
        Missing or unparseable file.
    """
    path = Path(csv_path)
    source = path.name if confine else str(path)
    if not path.is_file():
        where = "" if confine else f" (resolved: {path.resolve()})"
        raise DataError(f"cohort file not found{where}; expected a CSV with "
                        f"columns {', '.join(COHORT_COLUMNS)}", source)
    try:
        df, lines = read_table(path, what="cohort table", max_rows=MAX_COHORT_ROWS)
    except DataError as exc:
        raise DataError(exc.message, source, exc.location) from None
    return Cohort.from_frame(df, path.parent, path.stem, allow_unknown_sex=allow_unknown_sex,
                             source=source, confine=confine, lines=lines,
                             length_unit=length_unit)


_HAMNER_FILE = re.compile(r"^(subject\d+)_run(\d+)_ik_coords\.mot$")


def read_hamner(folder) -> Cohort:
    """The Hamner & Delp (2013) folder as a cohort, in one call.

    Metadata come from ``subjects.csv`` (sex, mass, height) and the file names
    ``ik/subjectXX_runSSS_ik_coords.mot`` (belt speed SSS cm/s); age is not
    recorded (NaN, with a notice).

    Raises
    ------
    DataError
        No ``subjects.csv`` or no matching ``.mot`` files.
    CohortError
        A file's subject missing from ``subjects.csv``, or other bad metadata.
    """
    folder = Path(folder)
    info_path = folder / "subjects.csv"
    if not info_path.is_file():
        raise DataError(f"no subjects.csv in {folder.resolve()}; expected the Hamner & Delp "
                        "(2013) folder", str(folder))
    info = pd.read_csv(info_path, dtype=str).set_index("subject")
    files = sorted(p for p in (folder / "ik").glob("*.mot") if _HAMNER_FILE.match(p.name))
    if not files:
        raise DataError("no ik/subjectXX_runSSS_ik_coords.mot files", str(folder))
    rows = []
    for p in files:
        subject, speed = _HAMNER_FILE.match(p.name).groups()
        known = subject in info.index
        rows.append({
            "subject": subject, "trial": f"run{speed}", "file": f"ik/{p.name}",
            "sex": info.at[subject, "sex"] if known else "",
            "age": np.nan,
            "height_m": info.at[subject, "height_m"] if known else "",
            "weight_kg": info.at[subject, "mass_kg"] if known else "",
            "speed_m_s": int(speed) / 100.0,
        })
    return Cohort.from_frame(pd.DataFrame(rows), folder, "hamner2013",
                             source=f"{info_path} + file names")


def read_bmc_ric(folder) -> Cohort:
    """The BMC-RIC folder (46 treadmill runners, ~2.5 m/s) as a cohort.

    ``metadata.csv`` gives speed, age, height (cm, converted to m) and mass.
    Sex: BMC runners are men (inferred via ``bmc_to_rbds_match.csv``: each BMC
    runner matches one RBDS subject by age, height and mass, all men); RIC
    runners' sex is not published, so it is left unknown (NaN), not guessed.
    Extra columns: ``group`` (BMC/RIC) and ``rbds_subject``.
    """
    folder = Path(folder)
    meta_path = folder / "metadata.csv"
    if not meta_path.is_file():
        raise DataError(f"no metadata.csv in {folder.resolve()}; expected the BMC-RIC folder",
                        str(folder))
    meta = pd.read_csv(meta_path)
    match_path = folder / "bmc_to_rbds_match.csv"
    match = pd.read_csv(match_path).set_index("BMC_ID") if match_path.is_file() else None
    rows = []
    for _, r in meta.iterrows():
        rid = str(r["ID"])
        matched = match is not None and rid in match.index
        rows.append({
            "subject": rid, "trial": "treadmill", "file": f"angles/{r['Filename']}",
            "sex": match.at[rid, "RBDSinfo_Gender"] if matched else "",
            "age": r["Age"], "height_m": float(r["Height"]) / 100.0, "weight_kg": r["Mass"],
            "speed_m_s": r["Speed"], "group": r["Group"],
            "rbds_subject": match.at[rid, "RBDS_subject_matched_on_age_height_mass"]
            if matched else "",
        })
    return Cohort.from_frame(pd.DataFrame(rows), folder, "bmc-ric", allow_unknown_sex=True,
                             source=str(meta_path))
