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
import sys
from pathlib import Path

from ..core._limits import LIMITS
from ..core._body_values import value_problem

__all__: list[str] = []


class UsageError(ValueError):
    """Arguments that cannot work together (named in the message); exit status 2."""


def _float(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"{text!r}; expected a finite number")
    return x


def bounded(limit: str, *, integer: bool = True, low: float | None = None):
    """An argparse type: a number inside :data:`LIMITS[limit] <biomotion.core._limits.LIMITS>`
    (``low`` overrides its lower bound)."""
    floor, high, unit, _ = LIMITS[limit]
    low = floor if low is None else low

    def parse(text: str):
        if integer:
            try:
                x = int(text)
            except ValueError:
                raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        else:
            x = _float(text)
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
    try:
        x = float(text)
    except ValueError:
        x = math.nan
    if not (math.isfinite(x) and 1e-4 <= x <= 10):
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


def check_outputs(outputs: list[tuple[str, Path]], inputs: list[tuple[str, Path]],
                  *, folder: bool = False) -> None:
    """Refuse outputs that would overwrite an input or each other, or cannot be written.

    Parameters
    ----------
    outputs : list of (option, path)
        E.g. ``[("-o", Path("cycles.csv")), ("--report", ...)]``.
    inputs : list of (what, path)
        Files the command reads (e.g. ``("the cohort table", Path("c.csv"))``).
    folder : bool
        The outputs are folders to create (``simulate -o``).

    Raises
    ------
    UsageError
        Naming the option, the path and what to do instead.
    """
    for k, (flag, out) in enumerate(outputs):
        for what, inp in inputs:
            if _same(out, inp):
                raise UsageError(f"{flag} {out}: that is {what}; an output never overwrites an "
                                 "input: choose another file")
        for other_flag, other in outputs[:k]:
            if _same(out, other):
                raise UsageError(f"{flag} {out}: the same file as {other_flag}; give two "
                                 "different files")
        parent = out.parent if str(out.parent) else Path(".")
        if not parent.is_dir():
            raise UsageError(f"{flag} {out}: folder {parent} does not exist; create it first")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise UsageError(f"{flag} {out}: folder {parent} is not writable")
        if not folder and out.is_dir():
            raise UsageError(f"{flag} {out}: is a folder; expected a file name")
