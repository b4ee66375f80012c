"""Shared fixtures: the real data sets in ../shared (skipped where absent); private temp files."""

import os
import tempfile
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
# Strict mode: a bug (an exception that is not bad data) fails a test loudly, even where
# biomotion reports and skips a failure in use (one trial of a cohort, the CLI; docs/security.md).
os.environ.setdefault("BIOMOTION_STRICT", "1")

SHARED = ROOT.parent / "shared" / "datasets"
HAMNER = SHARED / "hamner2013-running"
BMC_RIC = SHARED / "bmc-ric-running"


def _need(path: Path) -> Path:
    if not path.is_dir():
        pytest.skip(
            f"real data not found at {path}: it lives in ../shared/datasets beside the "
            "repository (present in CI, absent in a fresh clone)"
        )
    return path


@pytest.fixture(scope="session")
def hamner_dir() -> Path:
    """The Hamner & Delp (2013) folder (skips when ../shared is absent)."""
    return _need(HAMNER)


@pytest.fixture(scope="session")
def bmc_ric_dir() -> Path:
    """The BMC-RIC folder (skips when ../shared is absent)."""
    return _need(BMC_RIC)


@pytest.fixture
def rng():
    return np.random.default_rng(20161219)


@pytest.fixture(scope="session", autouse=True)
def private_tmpdir(tmp_path_factory):
    """Temporary files of the whole run go under pytest's own temporary folder.

    The code under test and what it starts (notebook kernels, the app's server and its
    upload folder, the browser's profile) use ``tempfile``; with ``TMPDIR`` and
    ``tempfile.tempdir`` pointing here, a test run leaves no ``biomotion-*`` folders in
    the system's temporary folder (pytest keeps only its last three run folders).
    """
    folder = tmp_path_factory.mktemp("tmpdir")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("TMPDIR", str(folder))
        mp.setattr(tempfile, "tempdir", str(folder))
        yield folder
