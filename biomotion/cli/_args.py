"""Checked command-line values: bounded numbers, body measurements, outputs, progress.

Every number a user types is checked when it is parsed (``argparse`` then
names the option: ``argument --fps: 1e+06 is outside 10-1000 Hz``), against
the bounds of :mod:`biomotion.core._limits` or the plausible ranges of
:mod:`biomotion.core._body_values`; outputs are checked before any work starts,
so a run never writes one file and then fails on the next, and never
overwrites one of its inputs.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
from pathlib import Path

from ..core._limits import LIMITS
from ..core._body_values import value_problem

__all__: list[str] = []


class UsageError(ValueError):
    """Arguments that cannot work together (named in the message); exit status 2."""


#: A number as the command line accepts it: ASCII digits, an optional sign, decimal point
#: and exponent; no underscores (Python's ``int("4_0")`` is 40) and no other scripts' digits
#: (``int("\u0664")`` is 4).
_DECIMAL = re.compile(r"[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?")
_INTEGER = re.compile(r"[+-]?[0-9]+")
_NOT_FINITE = {"nan", "+nan", "-nan", "inf", "+inf", "-inf", "infinity", "+infinity",
               "-infinity"}


def _float(text: str) -> float:
    stripped = text.strip()  # str.strip also drops separators (U+001C-001F) float() keeps
    if stripped.lower() in _NOT_FINITE:
        raise argparse.ArgumentTypeError(f"{text!r}; expected a finite number")
    if not _DECIMAL.fullmatch(stripped):
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a number; expected ASCII digits with an optional sign, decimal "
            "point and exponent (e.g. 1.75 or 1e3; no underscores)")
    x = float(stripped)
    if not math.isfinite(x):  # 1e999
        raise argparse.ArgumentTypeError(f"{text!r}; expected a finite number")
    return x


def _int(text: str) -> int:
    if not _INTEGER.fullmatch(text.strip()):
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a whole number; expected ASCII digits with an optional sign "
            "(e.g. 40; no underscores, no decimal point)")
    if len(text.strip()) > 30:  # beyond every bound (and Python's 4300-digit limit)
        raise argparse.ArgumentTypeError(f"{text[:12]}... has {len(text.strip())} digits; "
                                         "expected a number inside its bound")
    return int(text.strip())


def bounded(limit: str, *, integer: bool = True, low: float | None = None):
    """An argparse type: a number inside :data:`LIMITS[limit] <biomotion.core._limits.LIMITS>`
    (``low`` overrides its lower bound)."""
    floor, high, unit, _ = LIMITS[limit]
    low = floor if low is None else low

    def parse(text: str):
        x = _int(text) if integer else _float(text)
        if not low <= x <= high:
            raise argparse.ArgumentTypeError(
                f"{text} is outside {low:g}-{high:g} {unit}".rstrip()
                + " (the bound is in docs/security.md)")
        return x

    parse.__name__ = limit
    return parse


def body(column: str):
    """An argparse type: a plausible ``age``/``height_m``/``weight_kg``/``bmi``/``speed_m_s``."""
    def parse(text: str) -> float:
        x = _float(text)
        why = value_problem(column, x)
        if why:
            raise argparse.ArgumentTypeError(f"{text}; expected {why}")
        return x

    parse.__name__ = column
    return parse


def body_range(column: str, *, single: bool = True, ordered: bool = True):
    """An argparse type: ``LOW:HIGH`` of plausible ``column`` values (see :func:`body`), or
    one value (when ``single``) returned as a float; a range is a tuple ``(low, high)``
    (``FROM:TO`` in either order unless ``ordered``)."""
    one = body(column)

    def parse(text: str):
        parts = str(text).split(":")
        if len(parts) == 1 and single:
            return one(parts[0])
        if len(parts) != 2:
            raise argparse.ArgumentTypeError(
                f"{text!r}; expected LOW:HIGH (e.g. 3:4.5)" + (" or one value" if single else ""))
        low, high = one(parts[0]), one(parts[1])
        if ordered and low > high:
            raise argparse.ArgumentTypeError(f"{text}; expected LOW:HIGH with LOW <= HIGH")
        return (low, high)

    parse.__name__ = f"{column} range"
    return parse


def fraction(text: str) -> float:
    """An argparse type: a number in (0, 1)."""
    x = _float(text)
    if not 0 < x < 1:
        raise argparse.ArgumentTypeError(f"{text}; expected a fraction between 0 and 1")
    return x


def length_unit(text: str):
    """An argparse type: a BVH length unit name or metres per unit."""
    from ..io._bvh import LENGTH_UNITS  # noqa: PLC0415

    if text in LENGTH_UNITS:
        return text
    x = float(text) if _DECIMAL.fullmatch(text.strip()) else math.nan
    if not 1e-4 <= x <= 10:
        raise argparse.ArgumentTypeError(
            f"{text!r}; expected one of {', '.join(sorted(LENGTH_UNITS))} or metres per unit "
            "(0.0001-10)")
    return x


def add_length_unit(parser) -> None:
    parser.add_argument("--length-unit", type=length_unit, default="cm", metavar="UNIT",
                        help="unit of BVH offsets and positions: cm (default), m, mm, in, or "
                        "metres per unit")


def add_progress(parser) -> None:
    parser.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                        help="show progress on stderr (default: only when stderr is a terminal)")


def progress(args, label: str):
    """A ``(done, total)`` callback printing ``label done/total`` on stderr, or None.

    Shown with ``--progress``, or by default when stderr is a terminal.
    """
    show = args.progress if args.progress is not None else sys.stderr.isatty()
    if not show:
        return None

    def report(done: int, total: int) -> None:
        end = "\n" if done == total else ""
        print(f"\r{label} {done}/{total}", end=end, file=sys.stderr, flush=True)

    return report


def _same(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (a.exists() and b.exists() and a.samefile(b))
    except (OSError, ValueError, RuntimeError):
        return False


def _inside(path: Path, folder: Path) -> bool:
    try:
        return path.resolve().is_relative_to(folder.resolve())
    except (OSError, ValueError, RuntimeError):
        return False


def _header(path: Path) -> list[str]:
    """The header cells of a (possibly gzipped) CSV table; [] when it cannot be read."""
    import csv  # noqa: PLC0415
    import gzip  # noqa: PLC0415

    try:
        opener = gzip.open if path.suffix.lower() == ".gz" else open
        with opener(path, "rt", encoding="utf-8-sig", errors="replace", newline="") as fh:
            first = fh.readline(1 << 20)
        return [c.strip() for c in next(csv.reader([first]), [])]
    except (OSError, EOFError, csv.Error):
        return []


def _expand(what: str, path: Path) -> list[tuple[str, Path, bool]]:
    """``(what, path, is_folder)`` of an input and of what it names: a cohort table's
    trials and static trials; a bundled cohort's name stands for its data folder."""
    from ..datasets._registry import COHORT_NAMES, _location  # noqa: PLC0415
    from ..io._cohort import read_cohort  # noqa: PLC0415

    if not path.is_file():
        return [(f"the data folder of the bundled cohort {str(path)!r}",
                 _location(str(path)), True)] if str(path) in COHORT_NAMES else []
    found = [(what, path, False)]
    header = _header(path)
    if "file" not in header or any("@" in c for c in header):
        return found  # an observations table (or no cohort: its reader says so)
    cohort = read_cohort(path)
    for i in range(len(cohort)):
        for column, trial in (("file", cohort.path(i)), ("static_file", cohort.static_path(i))):
            if trial is not None:
                found.append((f"{column} {cohort.meta[column].iloc[i]!r} of {what}", trial,
                              False))
    return found


def check_outputs(outputs: list[tuple[str, Path]], inputs: list[tuple[str, Path]],
                  *, folder: bool = False) -> None:
    """Refuse outputs that would overwrite an input or each other, or cannot be written.

    Parameters
    ----------
    outputs : list of (option, path)
        E.g. ``[("-o", Path("cycles.csv")), ("--report", ...)]``.
    inputs : list of (what, path)
        What the command reads (e.g. ``("the cohort table", Path("c.csv"))``).  A
        cohort table stands for itself and every trial (and static trial) it
        names; the name of a bundled cohort (``Path("hamner2013")``) for its
        data folder, inside which no output may go.  Paths are compared after
        resolving symbolic links (and as the same file, for hard links).
    folder : bool
        The outputs are folders to create (``simulate -o``): none may hold an input.

    Raises
    ------
    UsageError
        Naming the option, the path and what to do instead.
    """
    from ..core._atomic import write_target  # noqa: PLC0415

    expanded = [found for what, path in inputs for found in _expand(what, Path(path))]
    for k, (flag, out) in enumerate(outputs):
        for what, inp, data_folder in expanded:
            if data_folder:
                if _inside(out, inp):
                    raise UsageError(f"{flag} {out}: inside {what}; an output never goes "
                                     "there: choose a folder of your own")
            elif _same(out, inp):
                raise UsageError(f"{flag} {out}: that is {what}; an output never overwrites an "
                                 f"input: choose another {'folder' if folder else 'file'}")
            elif folder and _inside(inp, out):
                raise UsageError(f"{flag} {out}: that holds {what}; an output never replaces "
                                 "an input: choose another folder")
        for other_flag, other in outputs[:k]:
            if _same(out, other):
                raise UsageError(f"{flag} {out}: the same file as {other_flag}; give two "
                                 "different files")
        if not folder:
            try:  # a folder, device, pipe or dangling link is refused; a link is its target
                out = write_target(out)
            except OSError as exc:
                raise UsageError(f"{flag} {exc}") from None
        parent = out.parent if str(out.parent) else Path(".")
        if not parent.is_dir():
            raise UsageError(f"{flag} {out}: folder {parent} does not exist; create it first")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise UsageError(f"{flag} {out}: folder {parent} is not writable")


def check_body(args) -> None:
    """A BMI or body mass derived from ``--height`` and ``--weight`` or ``--bmi`` must be as
    plausible as one typed (docs/security.md): 0.5 m and 300 kg is a BMI of 1200."""
    height = getattr(args, "height", None)
    if height is None:
        return
    for flag, value, column, derived, unit in (
            ("--weight", getattr(args, "weight", None), "bmi", "a BMI", "kg/m^2"),
            ("--bmi", getattr(args, "bmi", None), "weight_kg", "a body mass", "kg")):
        if value is None:
            continue
        x = value / height ** 2 if column == "bmi" else value * height ** 2
        why = value_problem(column, x)
        if why:
            raise UsageError(f"--height {height:g} with {flag} {value:g} gives {derived} of "
                             f"{x:.4g} {unit}; expected {why}: check both values")
