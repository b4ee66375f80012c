"""Where the data live: the bundled data, the shared real data, the cache."""

from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path

__all__ = ["cache_dir", "shared_datasets"]


def package_data() -> Path:
    """The bundled cohorts and the calibration.

    In an installed wheel they are package data, ``biomotion/datasets/data``
    (read through :mod:`importlib.resources`); in a clone, and so in an
    editable install, they are the repository's top-level ``data/``, which
    the build maps there (pyproject.toml).  The wheel's copy is recognised by
    its ``README.md``, so a folder left behind at the old place in a clone
    is not taken for it.
    """
    shipped = files("biomotion.datasets") / "data"
    if shipped.joinpath("README.md").is_file():
        # Installed as plain files: a real folder on disk.
        return Path(str(shipped))
    return Path(__file__).resolve().parents[2] / "data"


def shared_datasets() -> Path:
    """The real data read in place (``hamner2013-running`` among them).

    ``$BIOMOTION_SHARED_DATA`` when set; otherwise ``../shared/datasets``
    beside a clone of the repository.
    """
    base = os.environ.get("BIOMOTION_SHARED_DATA")
    if base:
        return Path(base).expanduser()
    return Path(__file__).resolve().parents[3] / "shared" / "datasets"


def cache_dir() -> Path:
    """The user cache folder for generated data (not created here).

    ``$BIOMOTION_CACHE``, else ``$XDG_CACHE_HOME/biomotion``, else
    ``~/.cache/biomotion``.
    """
    base = os.environ.get("BIOMOTION_CACHE")
    if base:
        return Path(base).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg).expanduser() if xdg else Path.home() / ".cache") / "biomotion"
