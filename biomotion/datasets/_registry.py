"""Bundled cohorts by name: ``load_cohort("simulated-lab" | "bmc-ric" | "hamner2013")``.

- ``simulated-lab``: the default simulated lab (seed 0, 18 runners, 9 women).
  Not committed (~80 MB of BVH): generated on first use (about 10 s) into the
  user cache ``$BIOMOTION_CACHE`` or ``$XDG_CACHE_HOME/biomotion`` or
  ``~/.cache/biomotion``, under a key of the package version and a hash of
  the calibration file and of the data-layer code, so a new calibration or a
  change to steps 1-3 never reuses old files.
- ``bmc-ric``: real data (CC BY 4.0) committed under ``data/bmc-ric``.
- ``hamner2013``: real data read in place from ``../shared/datasets`` (its
  license is unconfirmed, so it is never copied); only when that folder exists.

:func:`load_observations` also caches the output of steps 1-3 (the paper's W
as CSV, plus the cleaning report) so an app does not rerun them at each start.
For the default simulated lab at N = 50 those outputs, and its metadata table
(:func:`cohort_table`), are also committed under ``data/simulated-lab/bundle``
(built by ``scripts/bundle_simulated_lab.py``, checked against a fresh run by
the tests), so a fresh clone shows the lab's analysis at once and simulates the
raw trials only when they are asked for.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import pandas as pd

from ..core._errors import DataError
from ._paths import cache_dir, package_data, shared_datasets

__all__ = ["list_cohorts", "load_cohort", "load_observations", "cohort_table", "cache_dir",
           "shared_datasets", "COHORT_NAMES", "data_key", "SIMULATED_LAB_BUNDLE"]

_DATA = package_data()
#: Committed outputs of the default simulated lab (see the module docstring).
BUNDLE = _DATA / "simulated-lab" / "bundle"
#: The committed steps 1-3 of the default simulated lab (``scripts/bundle_simulated_lab.py``).
SIMULATED_LAB_BUNDLE = BUNDLE
_BUNDLED_N = 50

#: Names accepted by :func:`load_cohort`.
COHORT_NAMES: tuple[str, ...] = ("simulated-lab", "bmc-ric", "hamner2013")

_INFO = {
    "simulated-lab": dict(
        kind="simulated", runners=18, women=9, speeds="6 per runner, ~1.7-6.5 m/s",
        body="full body, 23 segments (BVH, 120 Hz)", license="MIT (generated)",
        citation="simulated; design of Baydal-Bertomeu et al. 2016, kinematics calibrated on "
                 "Hamner & Delp 2013 (data/simulated-lab/README.md)"),
    "bmc-ric": dict(
        kind="real", runners=46, women=None, speeds="1 (~2.5 m/s, treadmill)",
        body="right hip, knee, ankle angles (time-normalised)", license="CC BY 4.0",
        citation="regifukuchi/BMC-RIC-running-biomechanics; Fukuchi, Fukuchi & Duarte 2017 "
                 "PeerJ 5:e3298 (data/bmc-ric/README.md)"),
    "hamner2013": dict(
        kind="real", runners=8, women=0, speeds="4 (2, 3, 4, 5 m/s, treadmill)",
        body="full body OpenSim coordinates (.mot)", license="open access, text unconfirmed",
        citation="Hamner & Delp 2013 J Biomech 46(4):780-787, doi:10.1016/j.jbiomech.2012.11.024"),
}


#: Code that makes the cached trials and observations: a change to any of it
#: (or to the calibration) gives a new cache key.  Paths relative to the package.
_DATA_CODE = ("core", "io", "steps", "datasets/_calibration.py", "datasets/_lab_plan.py",
              "datasets/_simulation.py")


def data_key() -> str:
    """The key of the generated data: the package version and a hash of the code that makes
    the simulated lab's trials and the cached observations (and of the calibration); the
    committed bundle (:data:`SIMULATED_LAB_BUNDLE`) is used only while it carries this key."""
    return _cache_key()


def _cache_key() -> str:
    from .. import __version__  # noqa: PLC0415 (package import order)
    from ._calibration import DEFAULT_CALIBRATION  # noqa: PLC0415

    digest = code_digest(hashlib.sha256(DEFAULT_CALIBRATION.read_bytes()), _DATA_CODE)
    return f"{__version__}-{digest.hexdigest()[:12]}"


def code_digest(digest, names):
    """``digest`` (a hashlib object) updated with the path and bytes of the package's code in
    ``names`` (subpackages or modules, relative to the package), in a fixed order."""
    package = Path(__file__).resolve().parents[1]
    for name in names:
        where = package / name
        for path in sorted(where.rglob("*.py")) if where.is_dir() else [where]:
            digest.update(path.relative_to(package).as_posix().encode())
            digest.update(path.read_bytes())
    return digest


def _location(name: str) -> Path:
    if name == "simulated-lab":
        return cache_dir() / _cache_key() / "simulated-lab"
    if name == "bmc-ric":
        return _DATA / "bmc-ric"
    return shared_datasets() / "hamner2013-running"


def _check_name(name) -> str:
    if name not in COHORT_NAMES:
        raise KeyError(f"unknown cohort {name!r}; expected one of {', '.join(COHORT_NAMES)} "
                       "(see biomotion.list_cohorts())")
    return name


def list_cohorts() -> pd.DataFrame:
    """The named cohorts: ``name, kind, runners, women, speeds, body, license,
    citation, available, on_disk, location`` (``available``: loadable now without
    a download; ``on_disk``: its trial files exist now, so loading reads no more
    than them -- the simulated lab is generated on first use)."""
    rows = []
    for name in COHORT_NAMES:
        where = _location(name)
        on_disk = where.is_dir()
        rows.append({"name": name, **_INFO[name], "available": name == "simulated-lab" or on_disk,
                     "on_disk": on_disk, "location": str(where)})
    return pd.DataFrame(rows)


def _bundled(name: str, n_samples: int) -> bool:
    """Whether the committed bundle answers for this cohort, N and package state."""
    key = BUNDLE / "key.txt"
    return (name == "simulated-lab" and n_samples == _BUNDLED_N and key.is_file()
            and key.read_text().strip() == _cache_key())


def cohort_table(name: str) -> pd.DataFrame:
    """A named cohort's metadata table (one row per trial) without loading trials.

    Returns
    -------
    DataFrame
        ``Cohort.meta`` of :func:`load_cohort`: ``subject, trial, file, sex,
        age, height_m, weight_kg, speed_m_s`` and any extra columns.
    """
    if _bundled(_check_name(name), _BUNDLED_N):
        return pd.read_csv(BUNDLE / "cohort.csv", dtype={"subject": str, "trial": str})
    return load_cohort(name).meta


def _ensure_simulated(folder: Path) -> Path:
    csv = folder / "cohort.csv"
    if csv.is_file():
        return csv
    from ._simulation import simulate_lab  # noqa: PLC0415 (heavy; only on first use)

    folder.parent.mkdir(parents=True, exist_ok=True)
    try:
        simulate_lab(folder)
    except DataError:
        if not csv.is_file():  # another process finished first: its folder is complete
            raise
    return csv


def load_cohort(name: str):
    """A bundled cohort by name, as a :class:`biomotion.Cohort`.

    Parameters
    ----------
    name : {"simulated-lab", "bmc-ric", "hamner2013"}

    Returns
    -------
    Cohort

    Raises
    ------
    KeyError
        Unknown name (the valid names are listed).
    DataError
        ``bmc-ric`` missing from ``data/`` or ``hamner2013`` absent from
        ``../shared/datasets``.
    """
    from ..io._cohort import read_bmc_ric, read_cohort, read_hamner  # noqa: PLC0415

    where = _location(_check_name(name))
    if name == "simulated-lab":
        return read_cohort(_ensure_simulated(where))
    if not where.is_dir():
        hint = ("run scripts/bundle_bmc_ric.py" if name == "bmc-ric" else
                "the Hamner & Delp files are read in place from ../shared/datasets and are "
                "not redistributed; use read_hamner(folder) on your own copy")
        raise DataError(f"cohort {name!r} not found; {hint}", where)
    return read_bmc_ric(where) if name == "bmc-ric" else read_hamner(where)


def load_observations(name: str, n_samples: int = 50):
    """Steps 1-3 on a named cohort, cached: ``(Observations, CleaningReport)``.

    The first call runs :func:`biomotion.extract_observations` and stores the
    observations (CSV, :meth:`Observations.to_csv`) and the report's table in
    the cache; later calls read them back (well under a second).

    Parameters
    ----------
    name : str
        As :func:`load_cohort`.
    n_samples : int
        N, samples per stride (default 50, as the paper).

    Returns
    -------
    observations : Observations
    report : CleaningReport
    """
    from ..core._motion import Observations  # noqa: PLC0415
    from ..steps._pipeline import CleaningReport, extract_observations  # noqa: PLC0415

    _check_name(name)
    if _bundled(name, int(n_samples)):
        table = pd.read_csv(BUNDLE / "report.csv", dtype={"subject": str, "trial": str})
        return Observations.read_csv(BUNDLE / "observations.csv.gz"), CleaningReport(table)
    folder = cache_dir() / _cache_key() / "observations"
    obs_csv = folder / f"{name}-N{int(n_samples)}.csv"
    report_csv = folder / f"{name}-N{int(n_samples)}.report.csv"
    if obs_csv.is_file() and report_csv.is_file():
        table = pd.read_csv(report_csv, dtype={"subject": str, "trial": str})
        return Observations.read_csv(obs_csv), CleaningReport(table)
    observations, report = extract_observations(load_cohort(name), n_samples=n_samples)
    folder.mkdir(parents=True, exist_ok=True)
    observations.to_csv(obs_csv)
    report.to_csv(report_csv)  # written last: its presence marks a complete cache entry
    return observations, report
