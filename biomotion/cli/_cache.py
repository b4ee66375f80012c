"""``biomotion cache``: where generated data are kept, how big, and clearing them."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

__all__: list[str] = []

#: Entries biomotion writes in its cache: ``<version>-<12 hex digits of the code hash>``.
_ENTRY = re.compile(r"^\d[\w.+]*-[0-9a-f]{12}$")
#: What an entry holds (datasets/_registry.py): the simulated lab, the observations, and the
#: temporary folders of a simulation under way (``.simulated-lab.tmp-*``, ``...old-*``).
_CONTENTS = re.compile(r"^(simulated-lab|observations|\.simulated-lab\.(tmp|old)-\w+)$")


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
        "on demand.")
    p.add_argument("--clear", action="store_true",
                   help="remove biomotion's cache entries (nothing else in the folder)")
    p.set_defaults(func=_run)


def _size(path: Path) -> int:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file() and not f.is_symlink())


def _mb(n: int) -> str:
    return f"{n / 2**20:.1f} MB"


def _run(args) -> int:
    from ..datasets._paths import cache_dir  # noqa: PLC0415
    from ..datasets._registry import _cache_key  # noqa: PLC0415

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
