"""``biomotion cache``: where generated data are kept, how big, clearing them, and filling
the store of validations (``--warm``) that the app reads instead of recomputing."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

__all__: list[str] = []

#: Entries biomotion writes in its cache: ``<version>-<12 hex digits of the code hash>``.
_ENTRY = re.compile(r"^\d[\w.+]*-[0-9a-f]{12}$")
#: What an entry holds (datasets/_registry.py): the simulated lab, the observations, and the
#: temporary folders of a simulation under way (``.simulated-lab.tmp-*``, ``...old-*``).
_CONTENTS = re.compile(r"^(simulated-lab|observations|validations|"
                       r"\.simulated-lab\.(tmp|old)-\w+)$")
#: What ``--warm`` precomputes: the app's methods and protocols at its default settings
#: (biomotion_app/_shared.py: 1000 parallel-analysis iterations, seed 0, 50 samples, the
#: sampled individuals of seed 0). The matched preset (minutes to half an hour) is left out.
WARM_PRESETS = ("mixed", "pls-runner", "paper")
WARM_PROTOCOLS = ("loso", "loo")
_WARM_SETTINGS = {"pa_iterations": 1000, "random_state": 0}
_WARM_N, _WARM_SAMPLE_SEED = 50, 0


def _ours(entry: Path) -> bool:
    """An entry biomotion wrote: its name, and only what biomotion puts in one (so a folder
    of the user's that happens to match the name is never removed)."""
    if not (entry.is_dir() and not entry.is_symlink() and _ENTRY.match(entry.name)):
        return False
    try:
        return all(_CONTENTS.match(p.name) for p in entry.iterdir())
    except OSError:
        return False


def register(subparsers) -> None:
    """Add ``cache`` to the CLI parser."""
    p = subparsers.add_parser(
        "cache", help="show (or clear) the cache of generated data",
        description="Show the cache folder (the simulated lab's trials and the cohorts' "
        "normalised strides, one entry per version of the data code), its size, and with "
        "--clear remove biomotion's entries from it. The folder is $BIOMOTION_CACHE, else "
        "$XDG_CACHE_HOME/biomotion, else ~/.cache/biomotion; everything in it is made again "
        "on demand. --warm computes and stores the validations the app shows (each bundled "
        "cohort available here, each of its methods and protocols at its default settings), "
        "so that every session reads them at once.")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--clear", action="store_true",
                       help="remove biomotion's cache entries (nothing else in the folder)")
    group.add_argument("--warm", action="store_true",
                       help="precompute the app's validations of the bundled cohorts (minutes)")
    p.add_argument("--cohort", action="append", default=None, metavar="NAME",
                   help="with --warm: only this bundled cohort (repeatable; default: all "
                        "available)")
    p.set_defaults(func=_run)


def _size(path: Path) -> int:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file() and not f.is_symlink())


def _mb(n: int) -> str:
    return f"{n / 2**20:.1f} MB"


def _warm(cohorts: list[str] | None) -> int:
    """Compute (or find) the stored validation of each cohort, preset and protocol."""
    import time  # noqa: PLC0415

    from ..datasets._registry import list_cohorts, load_observations  # noqa: PLC0415
    from ..evaluation._store import stored_validate  # noqa: PLC0415

    table = list_cohorts()
    available = list(table.loc[table["available"].astype(bool), "name"])
    unknown = sorted(set(cohorts or ()) - set(table["name"]))
    if unknown:
        print(f"error: --cohort {unknown[0]!r} is not a bundled cohort; expected one of "
              f"{', '.join(table['name'])}")
        return 2
    names = [n for n in (cohorts or available) if n in available]
    for name in sorted(set(cohorts or ()) - set(available)):
        print(f"  {name}: not available on this machine (skipped)")
    for name in names:
        obs = load_observations(name, n_samples=_WARM_N)[0]
        for protocol in WARM_PROTOCOLS:
            for preset in WARM_PRESETS:
                start = time.perf_counter()
                _, stored = stored_validate(obs, protocol, preset=preset,
                                            generator_params=dict(_WARM_SETTINGS),
                                            sample_seed=_WARM_SAMPLE_SEED)
                took = time.perf_counter() - start
                print(f"  {name} {protocol} {preset}: "
                      + ("already stored" if stored else f"computed and stored ({took:.1f} s)"),
                      flush=True)
    print(f"{len(names)} cohort(s) warm; 'biomotion cache' shows the folder")
    return 0


def _run(args) -> int:
    from ..datasets._paths import cache_dir  # noqa: PLC0415
    from ..datasets._registry import _cache_key  # noqa: PLC0415

    if args.warm:
        return _warm(args.cohort)
    if args.cohort:
        print("error: --cohort is for --warm")
        return 2
    folder = cache_dir()
    entries = sorted(p for p in folder.iterdir() if _ours(p)) if folder.is_dir() else []
    current = _cache_key()
    print(f"cache: {folder}" + ("" if folder.is_dir() else " (not created yet)"))
    total = 0
    for entry in entries:
        size = _size(entry)
        total += size
        print(f"  {entry.name}: {_mb(size)}" + (" (current)" if entry.name == current else
                                                 " (older version: unused)"))
    if not args.clear:
        print(f"{len(entries)} entr{'y' if len(entries) == 1 else 'ies'}, {_mb(total)}; "
              "'biomotion cache --clear' removes them")
        return 0
    for entry in entries:
        shutil.rmtree(entry)
    print(f"removed {len(entries)} entr{'y' if len(entries) == 1 else 'ies'} ({_mb(total)}); "
          "they are made again on demand")
    return 0
