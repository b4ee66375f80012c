"""Driving the app in the tests: a session on a page, an upload, a refused upload.

Shared by tests/test_app.py and tests/test_app_security.py; their fixtures of the
simulated lab and a good upload are in tests/conftest.py.
"""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import pandas as pd
from streamlit.testing.v1 import AppTest

APP = str(Path(__file__).resolve().parents[1] / "app.py")


def app(page: str | None = None) -> AppTest:
    """A fresh session of app.py, run once (on ``page`` when given: a file in biomotion_app/)."""
    at = AppTest.from_file(APP, default_timeout=300)
    at.session_state["model_pa_iterations"] = 50
    at.run()
    if page:
        at.switch_page(f"biomotion_app/{page}.py").run()
    return at


def make_zip(members: dict) -> bytes:
    """A zip archive of ``{member name: bytes}``."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for name, data in members.items():
            z.writestr(name, data)
    return buf.getvalue()


def upload(at: AppTest, zip_bytes: bytes | None, csv_bytes: bytes | None = None,
           zip_name: str = "cohort.zip") -> AppTest:
    """Upload a zip of trials and a cohort table on the own-data page, then check them."""
    if zip_bytes is not None:
        at.file_uploader(key="own_zip").set_value((zip_name, zip_bytes, "application/zip"))
    if csv_bytes is not None:
        at.file_uploader(key="own_csv").set_value(("meta.csv", csv_bytes, "text/csv"))
    at.run()
    return at.button(key="own_check").click().run()


def rejected(at: AppTest, *needles: str) -> pd.DataFrame | None:
    """Assert the upload was refused with every needle shown, the cohort unchanged; its table."""
    assert not at.exception, [e.value for e in at.exception]
    assert at.session_state["cohort"] == "simulated-lab"  # never replaced by a bad upload
    assert at.error, "expected an error message"
    shown = " ".join(e.value for e in at.error)
    assert "unchanged" in shown
    table = at.dataframe[0].value if len(at.dataframe) else None
    text = shown + ("" if table is None else table.to_csv())
    for needle in needles:
        assert needle in text, text
    return table
