"""Unpacking an uploaded cohort (a zip of trials plus a metadata CSV) safely.

No Streamlit here, so the checks are testable on their own.  Every problem of
the archive is collected (file, row, what is wrong, the fix) before anything
is written: a member whose path is absolute, contains ``..``, a control or
bidirectional character (:func:`name_problem`), is a link, is too long, repeats
another, is both a file and a folder, is encrypted or uses a compression
method Python cannot read is refused; so is an uploaded file whose own name
has such characters.  Trials are ``.bvh`` and ``.mot`` files and the
time-normalised angle tables :func:`biomotion.read_angle_table` reads
(``.csv``/``.tsv``/``.txt`` with an angle table's header); the metadata CSV is
the one beside the zip, else the zip's one CSV with ``subject, trial, file``
columns, and its ``file`` paths are relative to its own folder.  The members are then
extracted one by one into a fresh folder inside the session's own upload
folder (:mod:`biomotion_app._upload_space`: private, per session, removed
after the session's idle time, never because others uploaded, with per-session
and total quotas checked before anything is written); any failure while
extracting (damaged data, a bad CRC, a member larger than it declared, a
file-system error) removes that folder and becomes one upload error, so a
failed upload leaves nothing behind.  Nothing is unpickled, and no message
shows a server path.
"""

from __future__ import annotations

import csv
import errno
import hashlib
import io
import shutil
import stat
import struct
import tempfile
import unicodedata
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

import pandas as pd

from biomotion.core._limits import MAX_ZIP_DIRECTORY_BYTES, MAX_ZIP_MEMBERS
from biomotion.core._table_checks import bidi_problem
from biomotion_app._upload_space import UploadSpace, new_session_id, upload_root

#: Largest upload accepted (bytes), also ``server.maxUploadSize`` in .streamlit/config.toml.
MAX_UPLOAD_BYTES = 50 * 1024 * 1024
#: Members of one zip (a cohort of a few hundred trials has well under this), and bytes of
#: its central directory: both read from the end-of-central-directory record first.
MAX_MEMBERS, MAX_DIRECTORY_BYTES = MAX_ZIP_MEMBERS, MAX_ZIP_DIRECTORY_BYTES
_EOCD = struct.Struct("<4s4H2LH")  # end of central directory (APPNOTE 4.3.16)
_EOCD64_LOCATOR = struct.Struct("<4sLQL")  # zip64 end of central directory locator (4.3.15)
_EOCD64 = struct.Struct("<4sQ2H2L4Q")  # zip64 end of central directory record (4.3.14)
#: Longest member path (characters) and path component (UTF-8 bytes; most file systems: 255).
MAX_PATH_CHARS, MAX_NAME_BYTES = 512, 255
TRIAL_SUFFIXES = (".bvh", ".mot")
#: Time-normalised angle tables (``biomotion.read_angle_table``): a trial when its header
#: has an angle table's layout, else the metadata CSV (a ``.csv``) or notes.
TABLE_SUFFIXES = (".csv", ".tsv", ".txt")
#: Other members a cohort zip may carry (notes).
OTHER_SUFFIXES = (".md",)
#: Bytes of a member read to tell an angle table from the metadata CSV (its header line).
_HEADER_BYTES = 1 << 16
_COHORT_HEADER = {"subject", "trial", "file"}
_TRIALS = "trials (.bvh, .mot, or angle tables .csv/.tsv/.txt)"
_COMPRESSION = {zipfile.ZIP_STORED: "stored", zipfile.ZIP_DEFLATED: "deflate",
                zipfile.ZIP_BZIP2: "bzip2", zipfile.ZIP_LZMA: "lzma"}
_REZIP = "re-create the zip (e.g. 'zip -r cohort.zip folder') and upload it again"


def _mb(n: float) -> str:
    return f"{n / 2**20:.3g} MB"


@dataclass(frozen=True)
class UploadProblem:
    """One problem of an upload: where, what, and how to fix it."""

    file: str
    row: str
    problem: str
    fix: str


class UploadError(ValueError):
    """All the problems of an upload."""

    def __init__(self, problems: list[UploadProblem]):
        self.problems = list(problems)
        super().__init__(f"{len(self.problems)} problem(s) in the upload")

    def to_frame(self) -> pd.DataFrame:
        return pd.DataFrame([p.__dict__ for p in self.problems],
                            columns=["file", "row", "problem", "fix"])


def name_problem(name: str) -> str | None:
    """What is wrong with the characters or lengths of a file name or path, or None.

    Refused: NUL and other control characters, bidirectional controls
    (``biomotion.core._table_checks.BIDI_CONTROLS``), more than :data:`MAX_PATH_CHARS`
    characters or a folder or file name over :data:`MAX_NAME_BYTES` bytes of UTF-8.  Used for zip members, the
    uploaded files' own names and the path typed in the server-folder box.
    """
    if "\x00" in name:
        return "NUL character in the name"
    bidi = bidi_problem(name)
    if bidi:
        return f"{bidi} in the name"
    control = sorted({f"U+{ord(c):04X}" for c in name if unicodedata.category(c) == "Cc"})
    if control:
        return f"control character {', '.join(control)} in the name"
    parts = PurePosixPath(name.replace("\\", "/")).parts
    if len(name) > MAX_PATH_CHARS or any(len(p.encode("utf-8")) > MAX_NAME_BYTES for p in parts):
        return (f"name too long (at most {MAX_PATH_CHARS} characters, {MAX_NAME_BYTES} bytes "
                "per folder or file name)")
    return None


def _unsafe(name: str) -> str | None:
    """Why a member path could escape the extraction folder or not be extracted, or None."""
    if name.startswith(("/", "\\")) or (len(name) > 1 and name[1] == ":"):
        return "absolute path"
    parts = PurePosixPath(name.replace("\\", "/")).parts
    if ".." in parts:
        return "path contains '..'"
    if "\\" in name:
        return "backslash in the path (a Windows path separator)"
    return name_problem(name)


def _skipped(name: str) -> bool:
    # Folders, macOS resource forks and hidden files carry no trial.
    parts = PurePosixPath(name).parts
    return name.endswith("/") or parts[0] == "__MACOSX" or parts[-1].startswith(".")


def shown_name(name: str) -> str:
    """A name short enough for a message (the middle of a long one left out)."""
    return name if len(name) <= 80 else name[:60] + "..." + name[-15:]


def _member_problem(info: zipfile.ZipInfo) -> tuple[str, str] | None:
    """(problem, fix) that stops a member from being extracted, or None."""
    name = info.filename
    why = _unsafe(name)
    if why:
        return f"unsafe member path ({why})", "use short paths relative to the zip's root"
    if stat.S_ISLNK(info.external_attr >> 16):
        return "symbolic link", "zip the files themselves"
    if info.flag_bits & 0x1:
        return "encrypted (password-protected) member", "zip the files without a password"
    if info.compress_type not in _COMPRESSION:
        return (f"compression method {info.compress_type} is not supported (only "
                f"{', '.join(_COMPRESSION.values())})", _REZIP)
    return None


def _kind(archive: zipfile.ZipFile, info: zipfile.ZipInfo) -> str | None:
    """``"trial"``, ``"cohort"`` (a metadata CSV), ``"csv"`` (another CSV), ``"other"``
    (notes), or None (a type no upload holds), from the name and, for a table, its header."""
    suffix = PurePosixPath(info.filename).suffix.lower()
    if suffix in TRIAL_SUFFIXES:
        return "trial"
    if suffix in OTHER_SUFFIXES:
        return "other"
    if suffix not in TABLE_SUFFIXES:
        return None
    from biomotion.io._tables import table_layout  # noqa: PLC0415

    try:
        with archive.open(info) as member:  # the header line only: the data are read later
            head = member.read(_HEADER_BYTES).decode("utf-8-sig", errors="replace")
    except (zipfile.BadZipFile, zlib.error, EOFError, RuntimeError, NotImplementedError,
            OSError, ValueError):
        head = ""  # a damaged member: its extraction says so
    line = head.splitlines()[0] if head.strip() else ""
    cells = next(csv.reader([line], delimiter="," if suffix == ".csv" else "\t"), [])
    if table_layout(cells):
        return "trial"
    if suffix == ".csv":
        return "cohort" if _COHORT_HEADER <= {c.strip() for c in cells} else "csv"
    return "other"


def directory_size(data: bytes) -> tuple[int, int] | None:
    """(entries, central-directory bytes) a zip declares in its end-of-central-directory
    record (zip64 when it points to one), read from the last 64 KiB only, or None when no
    such record is found (then :mod:`zipfile` says what is wrong).

    Cheap whatever the zip holds: nothing of the directory itself is read, so a
    directory of a million entries is refused before :mod:`zipfile` parses it.
    """
    # the record zipfile itself uses: at the very end when there is no comment, else
    # the last signature in the tail (zipfile._EndRecData)
    at = len(data) - _EOCD.size
    if at < 0 or data[at:at + 4] != b"PK\x05\x06" or data[-2:] != b"\0\0":
        at = data.rfind(b"PK\x05\x06", max(0, len(data) - _EOCD.size - 0xFFFF))
        if at < 0 or len(data) - at < _EOCD.size:
            return None
    _, _, _, _, entries, size, _, _ = _EOCD.unpack_from(data, at)
    # zip64: a locator just before, and its record just before the locator
    loc = at - _EOCD64_LOCATOR.size
    where = loc - _EOCD64.size
    if where >= 0 and data[loc:loc + 4] == b"PK\x06\x07" \
            and data[where:where + 4] == b"PK\x06\x06":
        entries, size = _EOCD64.unpack_from(data, where)[7:9]
    return entries, size


def _directory_problem(data: bytes) -> str | None:
    """Why the zip's declared directory is too large to parse, or None."""
    declared = directory_size(data)
    if declared is None:
        return None
    entries, size = declared
    if entries > MAX_MEMBERS:
        return f"{entries} members; at most {MAX_MEMBERS}"
    if size > MAX_DIRECTORY_BYTES:
        return f"a central directory of {_mb(size)}; at most {_mb(MAX_DIRECTORY_BYTES)}"
    return None


def check_zip(data: bytes, zip_name: str, has_csv: bool, limit: int) -> tuple[
        zipfile.ZipFile | None, list[zipfile.ZipInfo], list[UploadProblem], str | None]:
    """Open the zip and list its problems.

    Returns
    -------
    archive, members, problems, metadata
        The open zip (None when unreadable), the members to extract, every
        problem, and the member that is the metadata CSV (None when it is
        uploaded beside the zip, or missing).
    """
    problems: list[UploadProblem] = []
    if not zip_name.lower().endswith(".zip"):
        problems.append(UploadProblem(zip_name, "", "not a .zip file",
                                      f"upload one .zip holding the {_TRIALS}"))
        return None, [], problems, None
    if len(data) > limit:
        problems.append(UploadProblem(zip_name, "", f"{_mb(len(data))} is over the "
                                      f"{_mb(limit)} limit",
                                      "upload fewer or shorter trials"))
        return None, [], problems, None
    too_big = _directory_problem(data)
    if too_big:
        problems.append(UploadProblem(zip_name, "", f"{too_big} (docs/security.md)",
                                      "upload fewer files"))
        return None, [], problems, None
    try:
        archive = zipfile.ZipFile(io.BytesIO(data))
        infos = archive.infolist()
    except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, ValueError, EOFError,
            NotImplementedError) as exc:
        problems.append(UploadProblem(zip_name, "", "not a readable zip archive "
                                      f"({type(exc).__name__}: {exc})", _REZIP))
        return None, [], problems, None
    if len(infos) > MAX_MEMBERS:
        problems.append(UploadProblem(zip_name, "", f"{len(infos)} members; at most "
                                      f"{MAX_MEMBERS}", "upload fewer files"))
        return None, [], problems, None
    members, trials, csvs, total = [], 0, [], 0
    files = {info.filename for info in infos if not info.filename.endswith("/")}
    seen: set[str] = set()
    for info in infos:
        name = info.filename
        why = _member_problem(info)
        if why:
            problems.append(UploadProblem(shown_name(name), "", *why))
            continue
        if _skipped(name):
            continue
        if name in seen:
            problems.append(UploadProblem(name, "", "appears twice in the zip",
                                          "keep one copy of each file"))
            continue
        seen.add(name)
        folders = ["/".join(PurePosixPath(name).parts[:k])
                   for k in range(1, len(PurePosixPath(name).parts))]
        clash = next((f for f in folders if f in files), None)
        if clash is not None:
            problems.append(UploadProblem(name, "", f"its folder {clash!r} is also a file in "
                                          "the zip", "rename the file or the folder"))
            continue
        kind = _kind(archive, info)
        if kind is None:
            suffix = PurePosixPath(name).suffix.lower()
            problems.append(UploadProblem(
                name, "", f"unsupported file type {suffix or '(none)'!r}",
                f"keep only {_TRIALS} and the metadata CSV"))
            continue
        trials += kind == "trial"
        csvs += [(name, kind)] if kind in ("cohort", "csv") else []
        total += info.file_size
        members.append(info)
    problems += _totals(zip_name, total, limit, trials, problems)
    metadata = _metadata(zip_name, csvs, has_csv, problems)
    return archive, members, problems, metadata


def _totals(zip_name: str, total: int, limit: int, trials: int,
            problems: list[UploadProblem]) -> list[UploadProblem]:
    found = []
    if total > limit:
        found.append(UploadProblem(zip_name, "", f"unpacks to {_mb(total)}, over the "
                                   f"{_mb(limit)} limit", "upload fewer or shorter trials"))
    if trials == 0 and not any(p.problem.startswith("unsafe") for p in problems):
        found.append(UploadProblem(zip_name, "", f"the zip holds no trial ({_TRIALS})",
                                   "put the trial files named in the metadata CSV in it"))
    return found


def _metadata(zip_name: str, csvs: list[tuple[str, str]], has_csv: bool,
              problems: list[UploadProblem]) -> str | None:
    """The zip's metadata CSV when none is uploaded beside it: its one cohort table
    (``subject, trial, file`` columns), else its one CSV (whose reader then says what is
    wrong with it)."""
    if has_csv:
        return None
    tables = [name for name, kind in csvs if kind == "cohort"] or [name for name, _ in csvs]
    if len(tables) != 1:
        problems.append(UploadProblem(
            zip_name, "", f"{len(tables)} CSV files in the zip and no metadata CSV uploaded",
            "upload the metadata CSV beside the zip, or put exactly one cohort CSV in the zip"))
        return None
    return tables[0]


def _extraction_problem(exc: BaseException) -> str:
    """A member's extraction failure in words (never the server path an OSError carries)."""
    if isinstance(exc, zipfile.BadZipFile):
        return f"damaged data ({exc})"
    if isinstance(exc, (zlib.error, EOFError)):
        return "damaged compressed data"
    if isinstance(exc, NotImplementedError):
        return "compression method not supported"
    if isinstance(exc, RuntimeError):
        return "encrypted (password-protected) member"
    if isinstance(exc, OSError):
        if exc.errno == errno.ENAMETOOLONG:
            return "name too long for the server's file system"
        if exc.errno in (errno.EEXIST, errno.ENOTDIR, errno.EISDIR):
            return "a file and a folder (or two files) share this name"
        if exc.errno == errno.ENOSPC:
            return "the server has no space left for this upload"
        return f"cannot be written on the server ({exc.strerror or type(exc).__name__})"
    return f"{type(exc).__name__}: {exc}"


def _extract(archive: zipfile.ZipFile, info: zipfile.ZipInfo, dest: Path) -> Path:
    target = (dest / info.filename).resolve()
    if dest not in target.parents:  # belt and braces after _unsafe()
        raise UploadError([UploadProblem(info.filename, "", "member escapes the folder",
                                         "use paths relative to the zip's root")])
    target.parent.mkdir(parents=True, exist_ok=True)
    written = 0
    with archive.open(info) as src, open(target, "xb") as out:
        while chunk := src.read(1 << 20):
            written += len(chunk)
            if written > info.file_size:  # the header understated the size
                raise zipfile.BadZipFile("member is larger than the zip declares")
            out.write(chunk)
    return target


def upload_folder(csv_path: Path, base: Path) -> Path:
    """The extraction folder (a child of ``base``) that holds an upload's metadata CSV."""
    return base / Path(csv_path).resolve().relative_to(base.resolve()).parts[0]


def unpack(zip_data: bytes, zip_name: str, csv_data: bytes | None = None,
           csv_name: str = "cohort.csv", *, limit: int | None = None,
           root: Path | None = None, space: UploadSpace | None = None) -> Path:
    """Check and extract an uploaded cohort; returns the path of its metadata CSV.

    Parameters
    ----------
    zip_data, zip_name : bytes, str
        The uploaded zip.
    csv_data, csv_name : bytes or None, str
        A metadata CSV uploaded beside it (placed at the zip's root); without
        one, the zip must hold exactly one CSV.
    limit : int, optional
        Size limit in bytes (default :data:`MAX_UPLOAD_BYTES`).
    root : Path, optional
        Parent of the extraction folders, with no quota (tests, scripts).
    space : UploadSpace, optional
        The session's upload space (the app): the extraction folder goes in its
        folder, after its quotas are checked and idle sessions' folders removed.
        Without ``root`` or ``space``: a space of its own in
        :func:`~biomotion_app._upload_space.upload_root`.

    Raises
    ------
    UploadError
        Every problem found; nothing is left on disk then.
    """
    limit = MAX_UPLOAD_BYTES if limit is None else limit
    problems: list[UploadProblem] = []
    if csv_data is not None:
        if not csv_name.lower().endswith(".csv"):
            problems.append(UploadProblem(csv_name, "", "the metadata file is not a .csv",
                                          "upload the cohort table as comma-separated values"))
        elif len(csv_data) > limit:
            problems.append(UploadProblem(csv_name, "", "over the size limit",
                                          "a metadata CSV has one short row per trial"))
    for name in (zip_name, *([csv_name] if csv_data is not None else [])):
        why = name_problem(name)
        if why:
            problems.append(UploadProblem(shown_name(name), "", f"unsafe file name ({why})",
                                          "rename the file and upload it again"))
    archive, members, zip_problems, metadata = check_zip(zip_data, zip_name,
                                                         csv_data is not None, limit)
    problems += zip_problems
    if root is None and space is None:
        space = UploadSpace(upload_root(), new_session_id())
    if not problems and space is not None:
        why = space.quota_problem(sum(i.file_size for i in members) + len(csv_data or b""))
        if why:
            problems.append(UploadProblem(zip_name, "", f"over the upload quota: {why}",
                                          "remove earlier uploads, or upload fewer trials"))
    if problems:
        raise UploadError(problems)
    digest = hashlib.sha256(zip_data + (csv_data or b"")).hexdigest()[:16]
    if space is not None:
        base = space.prepare()
    else:
        base = root
        base.mkdir(mode=0o700, parents=True, exist_ok=True)
    dest = Path(tempfile.mkdtemp(prefix=f"{digest}-", dir=base)).resolve()
    csv_path = None
    info = None
    try:
        for info in members:
            target = _extract(archive, info, dest)
            if info.filename == metadata:
                csv_path = target
        if csv_data is not None:
            info = None
            csv_path = dest / "cohort.csv"
            if csv_path.exists():
                raise UploadError([UploadProblem(csv_name, "", "the zip also holds a "
                                                 "'cohort.csv' at its root",
                                                 "rename that file or leave the metadata "
                                                 "CSV out of the upload")])
            csv_path.write_bytes(csv_data)
    except UploadError:
        shutil.rmtree(dest, ignore_errors=True)
        raise
    except (zipfile.BadZipFile, zipfile.LargeZipFile, zlib.error, EOFError, RuntimeError,
            NotImplementedError, OSError, ValueError) as exc:
        shutil.rmtree(dest, ignore_errors=True)
        where = csv_name if info is None else shown_name(info.filename)
        raise UploadError([UploadProblem(where, "", f"cannot be extracted: "
                                         f"{_extraction_problem(exc)}", _REZIP)]) from None
    except BaseException:
        shutil.rmtree(dest, ignore_errors=True)
        raise
    return csv_path
