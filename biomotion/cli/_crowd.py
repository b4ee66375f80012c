"""``biomotion crowd``: N sampled individuals, one BVH file each, their inputs in crowd.csv."""

from __future__ import annotations

import os
import tempfile
import zipfile
from pathlib import Path

from ._args import UsageError, body_range, bounded, check_outputs

__all__: list[str] = []


def register(subparsers) -> None:
    """Add ``crowd`` to the CLI parser."""
    p = subparsers.add_parser(
        "crowd", help="write a crowd of sampled individuals (one BVH each, crowd.csv)",
        description="Draw N runners: inputs uniform in the given ranges (default: the "
        "model's training ranges; weight from the training BMI range when --weight is not "
        "given), each a sampled individual with a style of their own (seed S, individual "
        "i; 'biomotion generate --sample S --individual i' with the same inputs writes the "
        "same runner). Writes runner_001.bvh ... and crowd.csv (each runner's inputs and "
        "seed) into a new folder, and crowd.zip of them with --zip.")
    p.add_argument("--model", required=True, type=Path, metavar="MODEL")
    p.add_argument("--n", required=True, type=bounded("crowd"), metavar="N",
                   help="runners (the bound is in docs/security.md)")
    p.add_argument("--seed", type=bounded("seed"), default=0, help="random seed (default 0)")
    for flag, column, unit in (("--speed", "speed_m_s", "m/s"), ("--height", "height_m", "m"),
                               ("--weight", "weight_kg", "kg"), ("--age", "age", "years")):
        p.add_argument(flag, type=body_range(column), metavar="A:B",
                       help=f"range of the runners' {flag[2:]} ({unit}; one value for all)")
    p.add_argument("--sex", choices=("F", "M", "mixed"), default="mixed",
                   help="every runner a woman, a man, or each at random (default mixed; a "
                   "model without a gender factor ignores it)")
    p.add_argument("--cycles", type=bounded("cycles"), default=4,
                   help="looped cycles per file (default 4)")
    p.add_argument("--fps", type=bounded("fps", integer=False), default=120.0,
                   help="frame rate (default 120)")
    p.add_argument("-o", "--output", required=True, type=Path, metavar="DIR",
                   help="new folder for the crowd (must not exist, or be empty)")
    p.add_argument("--zip", action="store_true", help="also write crowd.zip in the folder")
    p.set_defaults(func=_run)


def _target(out: Path) -> None:
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise UsageError(f"-o {out}: {'is a file' if not out.is_dir() else 'is not empty'}; "
                         "expected a new (or empty) folder for the crowd")


def _run(args) -> int:
    import warnings

    from ..core._csv import write_csv
    from ..core._limits import MAX_FRAMES
    from ..model._crowd import crowd_inputs, crowd_table
    from ..model._persistence import load_generator
    from ..model._rom import RangeOfMotionWarning

    check_outputs([("-o", args.output)], [("the --model file", args.model)], folder=True)
    _target(args.output)
    gen = load_generator(args.model)
    table = crowd_inputs(gen, args.n, args.seed, speed=args.speed, height=args.height,
                         weight=args.weight, age=args.age, sex=args.sex)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RangeOfMotionWarning)  # the summary below says it
        cycles = gen.sample(table, seed=args.seed)
    frames = [c.n_frames(args.cycles, args.fps) for c in cycles]
    if sum(frames) > MAX_FRAMES:
        raise UsageError(f"--n {args.n} x --cycles {args.cycles} at --fps {args.fps:g} makes "
                         f"{sum(frames)} frames in all; at most {MAX_FRAMES} (docs/security.md):"
                         " fewer runners, cycles or a lower frame rate")
    table = crowd_table(cycles)
    parent = args.output.parent if str(args.output.parent) else Path(".")
    tmp = Path(tempfile.mkdtemp(prefix=f".{args.output.name}-", dir=parent))
    try:
        for cycle, name in zip(cycles, table["file"]):
            cycle.to_bvh(tmp / name, n_cycles=args.cycles, fps=args.fps)
        write_csv(table, tmp / "crowd.csv")
        if args.zip:
            with zipfile.ZipFile(tmp / "crowd.zip", "w", zipfile.ZIP_DEFLATED) as archive:
                for name in (*table["file"], "crowd.csv"):
                    archive.write(tmp / name, name)
        if args.output.is_dir():
            args.output.rmdir()  # empty (checked): the finished folder takes its place
        os.replace(tmp, args.output)
    except BaseException:
        for f in tmp.iterdir():
            f.unlink()
        tmp.rmdir()
        raise
    shrunk = sum(c.rom_scale < 1 for c in cycles)
    print(f"wrote {args.output}: {args.n} runners (seed {args.seed}), {args.cycles} cycles "
          f"each at {args.fps:g} fps, crowd.csv" + (", crowd.zip" if args.zip else "")
          + (f"; {shrunk} of them shrunk to the range of motion (rom_scale in crowd.csv)"
             if shrunk else ""))
    return 0
