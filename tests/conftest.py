"""Shared fixtures: the real data sets in ../shared (skipped where absent), private temp files,
the app tests' cohort and upload; the tests' sys.path (the clone's app, benchmarks/)."""

import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import biomotion as bm

ROOT = Path(__file__).resolve().parents[1]
# The one place the tests edit sys.path.  The app (biomotion_app/) is not in the installed
# package: it runs from the repository, where `streamlit run app.py` finds it beside app.py,
# so the tests import it from the clone.  benchmarks/ holds the independent forward
# kinematics (benchmarks/independent_fk.py) that tests and benchmarks share.
sys.path.insert(0, str(ROOT))
sys.path.append(str(ROOT / "benchmarks"))
# Strict mode: a bug (an exception that is not bad data) fails a test loudly, even where
# biomotion reports and skips a failure in use (one trial of a cohort, the CLI; docs/security.md).
os.environ.setdefault("BIOMOTION_STRICT", "1")
# The app's heavy work runs in worker processes (biomotion_app._work_pool) on a server; the
# in-process app tests run it in the page's thread instead, where they patch and count calls.
# tests/test_work_pool.py tests the pool, and the browser tests' servers start with one.
os.environ.setdefault("BIOMOTION_WORKERS", "0")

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


# ------------------------------------------------ the app's tests (tests/_app.py drives it)

@pytest.fixture(scope="module")
def simulated():
    """The bundled simulated lab, as a cohort (its trials generated on first use)."""
    return bm.load_cohort("simulated-lab")


@pytest.fixture(scope="module")
def good_upload(simulated):
    """Eight trials of four simulated runners, as an upload (zip + CSV)."""
    from _app import make_zip  # noqa: PLC0415 (imports streamlit, for the app's tests only)

    rows = simulated.meta.groupby("subject").head(2).head(8)
    members, table = {}, []
    for i, row in rows.iterrows():
        name = f"trials/{Path(row['file']).name}"
        members[name] = simulated.path(i).read_bytes()
        table.append({**row.to_dict(), "file": name})
    return make_zip(members), pd.DataFrame(table).to_csv(index=False).encode()
