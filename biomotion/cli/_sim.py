"""``biomotion simulate``: write a simulated running-lab cohort (see biomotion.datasets._simulation)."""

from __future__ import annotations

from pathlib import Path

from ._args import UsageError, add_progress, bounded, check_outputs, progress

__all__: list[str] = []


def register(subparsers) -> None:
    """Add ``simulate`` to the CLI parser."""
    p = subparsers.add_parser(
        "simulate", help="simulate the paper's running lab (BVH trials + cohort.csv + truth)",
        description="Simulate a running lab with the design of Baydal-Bertomeu et al. (2016): "
        "six trials per runner at runner-specific speeds on a 20 m corridor, 120 Hz BVH, "
        "kinematics calibrated on Hamner & Delp (2013). Writes cohort.csv, one BVH per trial, "
        "truth.json and a data card README.md into a new folder.")
    p.add_argument("-o", "--output", required=True, type=Path, metavar="DIR",
                   help="new folder for the cohort (must not exist unless --overwrite)")
    p.add_argument("--seed", type=bounded("seed"), default=0, help="random seed (default 0)")
    p.add_argument("--runners", type=bounded("runners"), default=18,
                   help="number of runners (default 18)")
    p.add_argument("--women", type=bounded("runners", low=0), default=None,
                   help="how many of them are women (default: half, rounded down; 9 of 18)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing folder")
    add_progress(p)
    p.set_defaults(func=_run)


def _run(args) -> int:
    from ..datasets._simulation import simulate_lab  # noqa: PLC0415 (keeps `biomotion --help` fast)

    women = args.runners // 2 if args.women is None else args.women
    if women > args.runners:
        raise UsageError(f"--women {women} is more than --runners {args.runners}; expected "
                         f"0-{args.runners}")
    check_outputs([("-o", args.output)], [], folder=True)
    result = simulate_lab(args.output, seed=args.seed, n_runners=args.runners, n_women=women,
                          overwrite=args.overwrite, progress=progress(args, "recording"))
    print(result.summary())
    print(f"cohort: {result.cohort_csv}\ntruth: {result.truth_json}\ndata card: {result.data_card}")
    return 0
