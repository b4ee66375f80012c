"""CSV tables: read with the file line of every row, written escaped against formula injection.

Reading: the standard :mod:`csv` module parses the file, so a row keeps the
line it starts on in the file even after blank lines or a quoted cell that
spans lines; every error names that line.  Writing: a text cell that a
spreadsheet would run as a formula (it begins with ``= + - @``, a tab or a
carriage return, OWASP's "CSV injection" guidance; also their full-width
forms) is prefixed with a single quote, so it is shown as text.  Every CSV the
command line and the app write goes through :func:`write_csv` or
:func:`csv_text`.
"""

from __future__ import annotations

import csv
import gzip
import io
from pathlib import Path

import numpy as np
import pandas as pd

from ._atomic import atomic_write
from ._errors import DataError
from ._limits import MAX_TABLE_BYTES

__all__ = ["write_csv", "csv_text", "escape_formulas", "FORMULA_PREFIXES"]

#: First characters that make a spreadsheet treat a cell as a formula (OWASP).
FORMULA_PREFIXES: tuple[str, ...] = ("=", "+", "-", "@", "\t", "\r",
                                     "\uff1d", "\uff0b", "\uff0d", "\uff20")
_SEPARATORS = {",": "comma", "\t": "tab", ";": "semicolon"}


def _text(path: Path, what: str) -> str:
    src = str(path)
    if not path.is_file():
        raise DataError(f"{what} not found (resolved: {path.resolve()}); expected an existing "
                        "file", src)
    size = path.stat().st_size
    if size > MAX_TABLE_BYTES:
        raise DataError(f"{size} bytes; a {what} may have at most {MAX_TABLE_BYTES} "
                        "(docs/security.md)", src)
    try:
        if path.suffix.lower() == ".gz":
            with gzip.open(path, "rb") as fh:
                raw = fh.read(MAX_TABLE_BYTES + 1)
            if len(raw) > MAX_TABLE_BYTES:
                raise DataError(f"unpacks to more than {MAX_TABLE_BYTES} bytes; a {what} may "
                                "have at most that (docs/security.md)", src)
        else:
            raw = path.read_bytes()
    except (gzip.BadGzipFile, EOFError) as exc:
        raise DataError(f"damaged gzip file ({exc}); expected a .csv.gz table", src) from None
    nul = raw.find(b"\x00")
    if nul >= 0:
        raise DataError(f"not a text file (NUL byte at offset {nul}); expected a {what} "
                        "as text", src)
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        # Latin-1 / Windows-1252 would decode anything, right or wrong: refuse and say where
        line = raw.count(b"\n", 0, exc.start) + 1
        column = exc.start - (raw.rfind(b"\n", 0, exc.start) + 1) + 1
        raise DataError(f"not UTF-8 text (byte 0x{raw[exc.start]:02x} at byte {column} of the "
                        "line: a name saved as Latin-1 or Windows-1252?); expected a UTF-8 "
                        f"{what}: save it as 'CSV UTF-8' (or re-encode it as UTF-8)", src,
                        f"line {line}") from None


def read_table(path, *, sep: str = ",", what: str = "table", skip_initial_space: bool = True,
               max_rows: int | None = None) -> tuple[pd.DataFrame, np.ndarray]:
    """A delimited text table as strings, with the file line of each row.

    Parameters
    ----------
    path : str or Path
        The file (``.gz`` is decompressed).
    sep : str
        Cell separator.
    what : str
        What the table is, for messages (e.g. ``"cohort table"``).
    skip_initial_space : bool
        Drop spaces after a separator.
    max_rows : int, optional
        Refuse a table with more rows than this, counted while it is read.

    Returns
    -------
    table : DataFrame
        One column per header cell (names as written, duplicates kept), one
        row per non-blank record; cells are ``str``, empty cells NaN.  Rows
        with fewer cells than the header are padded with NaN.
    lines : ndarray of int, shape (n_rows,)
        The file line each row starts on (the header's line is
        ``lines[0] - 1`` or earlier).

    Raises
    ------
    DataError
        Missing, over-large, binary or empty file; a quote left open; a row
        with more (non-empty) cells than the header; each naming the line.
    """
    path = Path(path)
    src = str(path)
    text = _text(path, what)
    reader = csv.reader(io.StringIO(text, newline=""), delimiter=sep,
                        skipinitialspace=skip_initial_space, strict=True)
    records, lines, end = [], [], 0
    try:
        for record in reader:
            start, end = end + 1, reader.line_num
            if not record or (len(record) == 1 and not record[0].strip()):
                continue  # a blank line
            records.append(record)
            lines.append(start)
            if max_rows is not None and len(records) > max_rows + 1:
                raise DataError(f"more than {max_rows} rows; a {what} may have at most "
                                f"{max_rows} (docs/security.md)", src, f"line {start}")
    except csv.Error as exc:
        raise DataError(f"cannot parse the {what} ({exc}); expected "
                        f"{_SEPARATORS.get(sep, repr(sep))}-separated values",
                        src, f"line {end + 1}") from None
    if not records:
        raise DataError(f"empty {what}; expected a header line and one row per record", src)
    header = [str(c) for c in records[0]]
    width = len(header)
    rows = []
    for record, line in zip(records[1:], lines[1:]):
        if len(record) > width:
            if any(c.strip() for c in record[width:]):
                raise DataError(f"{len(record)} cells; expected {width}, one per header column "
                                "(a separator inside a cell needs quotes)", src, f"line {line}")
            record = record[:width]
        rows.append(record + [""] * (width - len(record)))
    frame = pd.DataFrame(rows, columns=header, dtype=object) if rows else \
        pd.DataFrame(columns=header, dtype=object)
    frame = frame.mask(frame == "")
    return frame, np.array(lines[1:], dtype=int)


def numbers(table: pd.DataFrame, source: str, where) -> np.ndarray:
    """A table of text cells as floats; the first cell that is not a number is named.

    ``where(i)`` says where row ``i`` is (e.g. ``"line 12"``).  Empty cells
    become NaN (the caller decides whether they may be empty).
    """
    try:
        return table.to_numpy(dtype=float)
    except (TypeError, ValueError):
        pass
    for col in table.columns:
        converted = pd.to_numeric(table[col], errors="coerce")
        bad = converted.isna() & table[col].notna()
        if bad.any():
            i = int(np.flatnonzero(bad.to_numpy())[0])
            raise DataError(f"non-numeric value {table[col].iloc[i]!r} in column {col!r}; "
                            "expected a number", source, where(i))
    raise DataError("the table is not numeric", source)  # pragma: no cover - guarded above


def _escape(value):
    if isinstance(value, str) and value.lstrip(" ").startswith(FORMULA_PREFIXES):
        return "'" + value
    return value


def _text_like(dtype) -> bool:
    # object (mixed), pandas' string dtypes and categorical columns can hold text
    return (dtype == object or pd.api.types.is_string_dtype(dtype)
            or isinstance(dtype, pd.CategoricalDtype))


def _escape_index(index: pd.Index) -> pd.Index:
    """An index (or columns) with text labels, level by level, and its names escaped."""
    if isinstance(index, pd.MultiIndex):
        levels = [_escape_index(index.get_level_values(k)) for k in range(index.nlevels)]
        return pd.MultiIndex.from_arrays(levels, names=[_escape(n) for n in index.names])
    if _text_like(index.dtype):
        return pd.Index([_escape(v) for v in index], name=_escape(index.name), dtype=object)
    return index.rename(_escape(index.name))


def escape_formulas(df: pd.DataFrame) -> pd.DataFrame:
    """A copy whose text cannot run as spreadsheet formulas: every text cell (object,
    string and categorical columns), the column names, the index labels and the
    index and column names, level by level for a MultiIndex.

    Text beginning (after spaces) with one of :data:`FORMULA_PREFIXES` gets a
    leading ``'``; numbers are left alone (a negative number is a number, not
    a formula).
    """
    out = df.copy()
    for k in range(out.shape[1]):
        column = out.iloc[:, k]
        if _text_like(column.dtype):
            # as object: escaping a categorical's labels could merge two of them
            out.isetitem(k, column.astype(object).map(_escape))
    out.columns = _escape_index(out.columns)
    out.index = _escape_index(out.index)
    return out


def csv_text(df: pd.DataFrame, *, index: bool = False) -> str:
    """The table as escaped CSV text (for downloads)."""
    return escape_formulas(df).to_csv(index=index)


def write_csv(df: pd.DataFrame, path, *, index: bool = False) -> None:
    """Write the table as escaped CSV, atomically."""
    with atomic_write(path, newline="") as fh:
        escape_formulas(df).to_csv(fh, index=index)
