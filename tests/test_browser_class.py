"""Real-browser test of a class (issue 24): several students at once on one server.

Three browser contexts (three Streamlit sessions) on one ``streamlit run app.py``:
each sets its own random seed in *Model settings* and opens the Validation page
at the same time (the server serves them concurrently); one uploads a cohort, the
others upload theirs after it, and the first then comes back to its cohort: it
still loads (uploads belong to their session, issue 24).  After every step no
element may show an exception or an error, and the server's log may hold no
traceback.  The helpers are tests/test_browser.py's.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from test_browser import CHROMIUM, FLAGS, SHOTS, TIMEOUT_S, Student, _server_folders, server  # noqa: F401

pytestmark = [pytest.mark.browser, pytest.mark.slow]


def _set_seed(student: Student, seed: int) -> None:
    sidebar = student.page.locator('[data-testid="stSidebar"]')
    box = sidebar.locator('[data-testid="stNumberInput"]').filter(has_text="Random seed")
    if not box.is_visible():
        sidebar.get_by_text("Model settings").click()
    field = box.locator("input")
    field.fill(str(seed))
    field.press("Enter")


def _upload(student: Student, zip_path: Path, csv_path: Path) -> None:
    p = student.page
    p.locator(".st-key-own_zip input[type=file]").set_input_files(str(zip_path))
    p.locator(".st-key-own_csv input[type=file]").set_input_files(str(csv_path))
    time.sleep(1.5)  # the uploads finish before the button's rerun
    p.get_by_role("button", name="Check and use").click()
    state = student.settle("Your own data", "upload", expect="is now the cohort in use")
    assert "is now the cohort in use" in state["text"]


def test_a_class_with_own_seeds_and_uploads(server, tmp_path, good_upload):  # noqa: F811 (fixture)
    from playwright.sync_api import sync_playwright

    url, log = server
    SHOTS.mkdir(parents=True, exist_ok=True)
    zip_path, csv_path = tmp_path / "cohort.zip", tmp_path / "cohort.csv"
    zip_path.write_bytes(good_upload[0])
    csv_path.write_bytes(good_upload[1])
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        try:
            students = []
            for k in range(3):
                page = browser.new_context(viewport={"width": 1400, "height": 1000}).new_page()
                page.set_default_timeout(TIMEOUT_S * 1000)
                page.goto(url)
                student = Student(page, log, _server_folders())
                student.cohort = f"student{k}"
                student.settle("Data", "first load")
                students.append(student)
            for k, student in enumerate(students):  # each their own seed, all at once
                _set_seed(student, 100 + k)
            for student in students:
                student.page.locator('[data-testid="stSidebarNav"]').get_by_text(
                    "Validation", exact=True).click()
            for student in students:
                state = student.settle("Validation", "own seed",
                                       expect="leave-one-subject-out")
                assert "leave-one-subject-out" in state["text"]
            for student in students:
                student.visit("Your own data", charts=False)
                _upload(student, zip_path, csv_path)
            first = students[0]
            state = first.visit("Data")
            assert "upload: cohort" in state["text"]  # still this session's cohort
            assert "were removed from the server" not in state["text"]
            first.visit("PCA explorer")
        finally:
            browser.close()
