"""Data subcommands of the biomotion CLI: ``strides`` (step 1 on one trial) and
``cycles`` (steps 1-3 on a cohort)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..core._errors import DataError
from ..steps._strides import STRIDE_CHOICES, STRIKE_METHODS
from ._args import (add_length_unit, add_progress, body, bounded, check_outputs, fraction,
                    progress)

__all__: list[str] = []


def register(subparsers) -> None:
    """Add ``strides`` and ``cycles`` to the CLI parser."""
    p = subparsers.add_parser(
        "strides", help="foot strikes, candidate strides and the representative one of a trial",
        description="Step 1 on one trial (.bvh or .mot): foot-strike and toe-off times of "
        "both feet, the candidate strides with their contact times, the chosen one, its "
        "duration and the steady speed.")
    p.add_argument("trial_file", metavar="TRIAL_FILE", type=Path)
    p.add_argument("--height", type=body("height_m"), default=None,
                   help="body height in m (needed when the file carries no skeleton; "
                   "default 1.75 with a warning)")
    p.add_argument("--speed", type=body("speed_m_s"), default=None,
                   help="treadmill belt speed in m/s (overground speed is measured)")
    p.add_argument("--tolerance", type=fraction, default=0.1,
                   help="steady strides: speed within this fraction of the steady speed")
    p.add_argument("--method", choices=STRIKE_METHODS, default=STRIKE_METHODS[0],
                   help="foot-strike method (default %(default)s; docs/steps.md)")
    add_stride_option(p)
    add_length_unit(p)
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=_strides)

    c = subparsers.add_parser(
        "cycles", help="steps 1-3 on a cohort: one normalised stride per trial",
        description="Run stride selection, time normalisation and cleaning on every trial "
        "of a cohort CSV; write one observation per row (metadata + variable@sample). "
        "A trial that fails is reported and skipped.")
    c.add_argument("cohort", metavar="COHORT.csv", type=Path)
    c.add_argument("-o", "--output", required=True, type=Path, help="observations CSV to write")
    c.add_argument("--samples", type=bounded("samples"), default=50,
                   help="samples per stride (N, default 50)")
    c.add_argument("--tolerance", type=fraction, default=0.1,
                   help="steady strides: speed within this fraction of the steady speed")
    c.add_argument("--report", type=Path, default=None,
                   help="cleaning report CSV (default: OUT with suffix _report.csv)")
    add_stride_option(c)
    add_cohort_options(c)
    add_progress(c)
    c.set_defaults(func=_cycles)


def add_stride_option(parser) -> None:
    """``--stride {median,middle}``: how step 1 picks the representative stride."""
    parser.add_argument("--stride", choices=STRIDE_CHOICES, default="median",
                        help="representative stride: the steady stride closest to their "
                        "median (default) or the one in the middle of the running sequence "
                        "(the paper's choice)")


def add_cohort_options(parser) -> None:
    """``--length-unit`` and ``--confine``: how a cohort table's trials are read."""
    add_length_unit(parser)
    parser.add_argument("--confine", action="store_true",
                        help="open only trial files inside the cohort CSV's folder (for a "
                        "table someone else wrote; docs/security.md)")


def read_cohort_args(path: Path, args=None):
    """The cohort of ``path`` read with the command's ``--length-unit`` and ``--confine``."""
    from ..io._cohort import read_cohort

    if args is None:
        return read_cohort(path)
    return read_cohort(path, confine=args.confine, length_unit=args.length_unit)


def _json_value(x):
    """A JSON-ready value: numpy scalars as Python numbers, NaN and inf as null."""
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if np.isfinite(x) else None
    return x


def _read_trial(path: Path, height_m: float | None = None, length_unit="cm"):
    if not path.is_file():
        raise DataError(f"trial file not found ({path.resolve()}); expected an existing "
                        ".bvh or .mot file", str(path))
    ext = path.suffix.lower()
    if ext == ".bvh":
        from ..io._bvh import read_bvh
        return read_bvh(path, length_unit=length_unit)
    if ext == ".mot":
        from ..io._opensim import read_mot
        return read_mot(path, height_m=height_m)
    raise DataError(f"unsupported trial type {ext!r}; expected .bvh or .mot (time-normalised "
                    "tables have no foot strikes to find)", str(path))


#: Below this a --speed is no running speed (a brisk walk is about 1.5 m/s).
_SLOWEST_RUN_M_S = 0.5


def _unused_options(args, motion) -> None:
    """Warn, by name, about an option this trial cannot use (it would be ignored silently)."""
    import warnings

    ext = args.trial_file.suffix.lower()
    if args.height is not None and ext == ".bvh" and motion.skeleton is not None:
        warnings.warn(f"--height {args.height:g} is not used: the BVH file has its own "
                      f"skeleton ({motion.skeleton.height:.2f} m tall)")
    if ext == ".mot" and args.length_unit != "cm":
        warnings.warn(f"--length-unit {args.length_unit} is not used: a .mot file is in metres")


def _strides(args) -> int:
    import warnings

    from ..steps._cleaning import align_heading
    from ..steps._strides import analyse_strides

    motion = _read_trial(args.trial_file, args.height, args.length_unit)
    height = args.height
    if height is None and motion.skeleton is None:
        warnings.warn("no --height given and the file has no skeleton: using 1.75 m")
        height = 1.75
    _unused_options(args, motion)
    motion, heading = align_heading(motion)
    a = analyse_strides(motion, height_m=height, speed_m_s=args.speed,
                        speed_tolerance=args.tolerance, method=args.method,
                        stride_choice=args.stride)
    if args.speed is not None and not a.treadmill:
        warnings.warn(f"--speed {args.speed:g} is not used: this trial is overground (its "
                      f"root travels), so its speed is measured ({a.steady_speed_m_s:.2f} m/s); "
                      "--speed is a treadmill's belt speed")
    elif args.speed is not None and args.speed < _SLOWEST_RUN_M_S:
        warnings.warn(f"--speed {args.speed:g} m/s is slower than any running (below "
                      f"{_SLOWEST_RUN_M_S:g} m/s); is it in the right unit?")
    if args.json:
        # every number at full precision (shortest round-trip repr), NaN as null
        s = a.strikes
        out = {
            "file": str(args.trial_file), "method": s.method, "stride_choice": a.stride_choice,
            "heading_deg": heading, "treadmill": a.treadmill,
            "right_foot_strikes_s": s.right_s, "left_foot_strikes_s": s.left_s,
            "right_toe_offs_s": s.right_toe_offs_s, "left_toe_offs_s": s.left_toe_offs_s,
            "candidates": a.candidates.to_dict(orient="records"),
            "chosen": a.chosen, "stride_duration_s": a.stride_duration_s,
            "steady_speed_m_s": a.steady_speed_m_s, "reason": a.reason,
        }
        out = {k: [_json_value(x) for x in v] if isinstance(v, np.ndarray) else
               [{c: _json_value(x) for c, x in row.items()} for row in v] if k == "candidates"
               else _json_value(v) for k, v in out.items()}
        print(json.dumps(out, indent=2, allow_nan=False))
    else:
        print(a.summary())
    return 0


def _cycles(args) -> int:
    from ..steps._pipeline import extract_observations

    report_path = args.report or args.output.with_name(args.output.stem + "_report.csv")
    cohort = read_cohort_args(args.cohort, args)
    check_outputs([("-o", args.output), ("--report", report_path)],
                  [("the cohort table", args.cohort)])  # and its trials
    obs, report = extract_observations(cohort, n_samples=args.samples,
                                       speed_tolerance=args.tolerance, stride_choice=args.stride,
                                       progress=progress(args, "trial"))
    obs.to_csv(args.output)
    report.to_csv(report_path)
    print(report.summary())
    print(f"wrote {obs.n_observations} observation(s) x {obs.n_samples} samples to "
          f"{args.output}; report in {report_path}")
    return 0
