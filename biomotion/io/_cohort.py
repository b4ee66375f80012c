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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator

import numpy as np
import pandas as pd

from ..core._csv import read_table
from ..core._errors import CohortError, DataError, Problem
from ..core._body_values import value_problem

__all__ = ["Cohort", "read_cohort", "read_hamner", "read_bmc_ric", "COHORT_COLUMNS",
           "TRIAL_EXTENSIONS"]

#: Required columns of a cohort table, in order.
COHORT_COLUMNS: tuple[str, ...] = (
    "subject", "trial", "file", "sex", "age", "height_m", "weight_kg", "speed_m_s",
)
#: Trial file types :meth:`Cohort.load_trial` can read.
TRIAL_EXTENSIONS: tuple[str, ...] = (".bvh", ".mot", ".txt", ".tsv", ".csv")

_SEX = {"m": "M", "male": "M", "man": "M", "f": "F", "female": "F", "woman": "F"}
_ROW_NOTE = "rows are CSV lines, header = line 1"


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


def _validate(df: pd.DataFrame, root: Path, allow_unknown_sex: bool, lines, confine: bool
              ) -> tuple[pd.DataFrame, list[Problem], list[str]]:
    def _line(i: int) -> int:
        # the file line of row i (a frame without lines: header on line 1, no blank lines)
        return int(lines[i]) if lines is not None else i + 2

    problems: list[Problem] = []
    notices: list[str] = []
    df = df.copy()
    df.columns = [str(c).strip() for c in df.columns]
    missing = [c for c in COHORT_COLUMNS if c not in df.columns]
    if missing:
        problems.append(Problem(None, None, missing,
                                f"the columns {list(COHORT_COLUMNS)}; missing: {', '.join(missing)}"))
    dupes = sorted({c for c in df.columns if list(df.columns).count(c) > 1})
    if dupes:
        problems.append(Problem(None, None, dupes, "each column name once"))
        return df, problems, notices
    if len(df) == 0:
        problems.append(Problem(None, None, "no rows", "one row per trial"))
        return df, problems, notices
    out = df.copy()
    for col in ("subject", "trial", "file"):
        if col not in df.columns:
            continue
        values = []
        for i, v in enumerate(df[col]):
            if _blank(v):
                problems.append(Problem(_line(i), col, "", f"a non-empty {col}"))
                values.append("")
            else:
                values.append(str(v).strip())
        out[col] = values
    if "sex" in df.columns:
        sexes = []
        for i, v in enumerate(df["sex"]):
            if _blank(v):
                if not allow_unknown_sex:
                    problems.append(Problem(_line(i), "sex", "", "'M' or 'F'"))
                sexes.append(np.nan)
            elif str(v).strip().lower() in _SEX:
                sexes.append(_SEX[str(v).strip().lower()])
            else:
                problems.append(Problem(_line(i), "sex", v,
                                        "'M' or 'F' (also male/female/man/woman/m/f)"))
                sexes.append(np.nan)
        out["sex"] = pd.Series(sexes, index=df.index, dtype=object)
        if allow_unknown_sex and out["sex"].isna().any():
            notices.append(f"sex unknown for {int(out['sex'].isna().sum())} row(s): a model fitted "
                           "on this cohort cannot use gender unless those rows are dropped")
    for col in ("age", "height_m", "weight_kg", "speed_m_s"):
        if col not in df.columns:
            continue
        nums = []
        for i, v in enumerate(df[col]):
            x = _number(v)
            if x is None:
                problems.append(Problem(_line(i), col, v, "a number"))
                nums.append(np.nan)
                continue
            nums.append(x)
            if np.isnan(x):
                continue
            why = _range_problem(col, x)
            if why:
                problems.append(Problem(_line(i), col, v, why))
        out[col] = np.array(nums, dtype=float)
        blank = np.array([_blank(v) for v in df[col]])
        if col in ("height_m", "weight_kg"):
            for i in np.flatnonzero(blank):
                problems.append(Problem(_line(i), col, "", f"a number ({col})"))
        elif col == "age" and blank.any():
            if blank.all():
                notices.append("age is empty for every row: age is unknown (NaN) in this cohort")
            else:
                for i in np.flatnonzero(blank):
                    problems.append(Problem(_line(i), "age", "",
                                            "a number (age may be empty only for the whole column)"))
        elif col == "speed_m_s" and blank.any():
            notices.append(f"speed_m_s empty for {int(blank.sum())} row(s): it will be measured "
                           "from root travel (not possible for treadmill trials)")
    if {"subject", "trial"} <= set(df.columns):
        seen: dict[tuple[str, str], int] = {}
        for i, key in enumerate(zip(out["subject"], out["trial"])):
            if "" in key:
                continue
            if key in seen:
                problems.append(Problem(_line(i), "trial", f"{key[0]}/{key[1]}",
                                        f"a unique (subject, trial); also on line {seen[key]}"))
            else:
                seen[key] = _line(i)
    for col in ("file", "static_file"):
        if col not in df.columns:
            continue
        for i, v in enumerate(out[col] if col == "file" else df[col]):
            if _blank(v):
                continue
            p = _resolve(root, str(v).strip(), confine)
            if p is None:
                problems.append(Problem(_line(i), col, v, "a path inside the cohort table's "
                                        "folder (files outside it are not opened here)"))
            elif col == "file" and p.suffix.lower() not in TRIAL_EXTENSIONS:
                problems.append(Problem(_line(i), col, v,
                                        f"a file ending in {', '.join(TRIAL_EXTENSIONS)}"))
            elif not _is_file(p):
                where = "relative to the cohort table's folder" if confine else f"resolved: {p}"
                problems.append(Problem(_line(i), col, v, f"an existing file ({where})"))
    return out, problems, notices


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

    Build with :func:`read_cohort` or :meth:`from_frame`, which validate.
    """

    meta: pd.DataFrame
    root: Path
    name: str = ""
    notices: tuple[str, ...] = field(default=())
    confine: bool = False
    length_unit: str | float = "cm"
    source: str = ""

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
        return cls(clean.reset_index(drop=True), root, name, tuple(notices), confine,
                   length_unit, source or name)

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
        df, lines = read_table(path, what="cohort table")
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
