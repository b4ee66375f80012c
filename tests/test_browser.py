"""Real-browser test: one student's whole session in headless Debian chromium (Playwright).

Starts ``streamlit run app.py`` on a free localhost port and drives Debian's
``/usr/bin/chromium`` with Playwright for Python (``executable_path``: no
browser download).  One browser session, as a student in class would:

- visits every page twice, through the sidebar (the same Streamlit session);
- moves the PCA explorer's and the Generator's sliders;
- runs parallel analysis twice with the same settings (a revisit once raised
  ``CacheReplayClosureError``);
- runs validation (at once, then again on a protocol change);
- plays a round of the *Real or synthetic?* quiz;
- downloads the Generator's BVH and parses it with pybvh;
- switches cohorts: simulated-lab, bmc-ric, and hamner2013 where present.

After every step no element may show an exception or an error, the page may
name no server folder, and the server's log may hold no traceback.  A
screenshot of every step is kept under ``artifacts/screenshots/`` (CI keeps
them as artefacts).
"""

from __future__ import annotations

import os
import re
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import pandas as pd
import pytest

import biomotion as bm
from biomotion_app import PAGES  # the app in this clone (tests/conftest.py)
from biomotion_app._shared import preset_label

pytestmark = [pytest.mark.browser, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = "/usr/bin/chromium"
SHOTS = ROOT / "artifacts" / "screenshots"

TITLES = [title for _, title, _ in PAGES]
#: Pages that draw plotly charts once they have rendered (for the wait).
CHARTS = {"Data", "PCA explorer", "Parallel analysis", "Regression", "Validation", "Generator",
          "Real or synthetic?"}
FLAGS = ["--no-sandbox", "--disable-gpu", "--use-gl=swiftshader", "--enable-unsafe-swiftshader",
         "--disable-background-networking", "--disable-component-update", "--no-first-run"]
TIMEOUT_S = 180

STATE_JS = """() => {
  const q = s => Array.from(document.querySelectorAll(s));
  return {
    title: q('h1').map(e => e.innerText),
    running: q('[data-testid="stStatusWidget"]').map(e => e.innerText).join(' '),
    exceptions: q('[data-testid="stException"]').map(e => e.innerText),
    errors: q('[data-testid="stAlertContentError"]').map(e => e.innerText),
    charts: q('.js-plotly-plot').length,
    loading: q('[data-testid="stSkeleton"]').length
      + q('[data-testid="stSpinner"]').length + q('[data-testid="stProgress"]').length
      + q('[data-stale="true"]').length,  // elements of a rerun still under way
    text: document.body.textContent,
  };
}"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_http(url: str, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while True:
        try:
            with urllib.request.urlopen(url, timeout=2):
                return
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.3)


def _server_folders() -> set[str]:
    import biomotion as bm

    return {str(bm.cache_dir()), str(ROOT), str(Path.home()), tempfile.gettempdir()}


@pytest.fixture(scope="module")
def server():
    if not Path(CHROMIUM).exists():
        pytest.skip(f"{CHROMIUM} not found (CI installs Debian's chromium package)")
    port = _free_port()
    log = tempfile.TemporaryFile()
    proc = subprocess.Popen(
        [sys.executable, "-m", "streamlit", "run", "app.py", "--server.headless", "true",
         "--server.port", str(port), "--server.address", "127.0.0.1",
         "--browser.gatherUsageStats", "false"], cwd=ROOT,
        # A server as deployed, with its worker pools (one worker each: the tests' setting
        # of BIOMOTION_WORKERS=0 is for the in-process app tests).
        env={**os.environ, "BIOMOTION_WORKERS": "1", "PYTHONUNBUFFERED": "1"}, stdout=log,
        stderr=subprocess.STDOUT)
    try:
        _wait_http(f"http://127.0.0.1:{port}/_stcore/health", 60)
        yield f"http://127.0.0.1:{port}", log
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()


class Student:
    """One browser tab on the app, with the checks made after every step."""

    def __init__(self, page, log, folders: set[str]):
        self.page, self.log, self.folders, self.step = page, log, folders, 0
        self.cohort = "simulated-lab"
        self.method = "mixed"  # the app's default

    def settle(self, title: str, what: str, charts: bool | None = None,
               expect: str = "") -> dict:
        """Wait until the page shows ``title`` (and charts, by default on the pages in
        CHARTS, and the text ``expect``) and the script has finished; check; screenshot.

        ``expect`` is for a step whose rerun may start late on a busy machine: the old
        page, finished, would otherwise pass for the new one."""
        charts = title in CHARTS if charts is None else charts
        deadline = time.monotonic() + TIMEOUT_S
        state, stable = {}, 0
        time.sleep(0.3)  # let the rerun start
        while time.monotonic() < deadline:
            state = self.page.evaluate(STATE_JS)
            done = (title in state["title"] and not state["running"] and not state["loading"]
                    and (state["charts"] > 0 or not charts) and expect in state["text"])
            stable = stable + 1 if done else 0
            if stable >= 3 or state["exceptions"] or state["errors"]:
                break
            time.sleep(0.4)
        self.step += 1
        name = re.sub(r"[^a-z0-9]+", "_",
                      f"{self.step:02d} {self.cohort} {self.method} {what}".lower())
        self.page.screenshot(path=str(SHOTS / f"{name.strip('_')}.png"), full_page=True)
        where = f"step {self.step} ({self.cohort}, {self.method}, {what})"
        assert not state["exceptions"], f"{where}: {state['exceptions']}"
        assert not state["errors"], f"{where}: {state['errors']}"
        assert stable >= 3, f"{where}: not rendered in {TIMEOUT_S} s: {state['title']}"
        for folder in self.folders:
            assert folder + "/" not in state["text"], f"{where}: shows a path under {folder}"
        self.log.seek(0)
        log = self.log.read().decode(errors="replace")
        assert "Traceback" not in log, f"{where}: the server logged\n{log[-3000:]}"
        return state

    def shoot_chart(self, what: str, index: int = 0) -> None:
        """A screenshot of one chart alone (the page's own scrolling hides most charts
        from a full-page screenshot): e.g. the 3-D runner, to see its feet on the floor."""
        chart = self.page.locator('[data-testid="stPlotlyChart"]').nth(index)
        chart.scroll_into_view_if_needed()
        name = re.sub(r"[^a-z0-9]+", "_", f"{self.step:02d} {self.cohort} {what}".lower())
        chart.screenshot(path=str(SHOTS / f"{name.strip('_')}.png"))

    def visit(self, title: str, charts: bool | None = None) -> dict:
        self.page.locator('[data-testid="stSidebarNav"]').get_by_text(title, exact=True).click()
        return self.settle(title, title, charts)

    def nudge_slider(self, label: str, presses: int, title: str) -> None:
        slider = self.page.locator('[data-testid="stSlider"]').filter(has_text=label)
        thumb = slider.first.get_by_role("slider")
        thumb.focus()
        shown = slider.first.get_by_test_id("stSliderThumbValue")
        before = shown.inner_text()
        for _ in range(presses):
            thumb.press("ArrowRight")
        assert shown.inner_text() != before, f"{label} did not move from {before}"
        time.sleep(1.0)  # the slider sends its value after a pause; let that rerun start
        self.settle(title, f"{title} slider {label}")

    def download(self, button: str, path: Path, key: str | None = None) -> None:
        """Click a download button (by its label, or by its widget ``key`` when several
        share a label) and save the file.  A rerun that lands just after the click
        replaces the button and its file, as for any user, so try twice."""
        for attempt in range(2):
            try:
                with self.page.expect_download(timeout=30_000) as info:
                    (self.page.locator(f".st-key-{key} button") if key else
                     self.page.get_by_role("button", name=button)).click()
                info.value.save_as(path)
                return
            except Exception:  # noqa: BLE001 - playwright's TimeoutError; retried once
                if attempt:
                    raise
                self.settle(self.page.locator("h1").first.inner_text(), f"retry {button}")

    def choose_method(self, label: str, title: str) -> None:
        """Pick the sidebar's model method (its option label) in *Model settings*."""
        box = self.page.locator('[data-testid="stSidebar"] [data-testid="stSelectbox"]').filter(
            has_text="Method (preset)")
        if not box.is_visible():
            self.page.locator('[data-testid="stSidebar"]').get_by_text("Model settings").click()
        self._pick(box, label)
        self.method = label.split()[0]
        self.settle(title, f"{title} method {self.method}")

    def choose_cohort(self, name: str, title: str) -> None:
        self._pick(self.page.locator('[data-testid="stSidebar"] [data-testid="stSelectbox"]').first,
                   name)
        self.cohort = name
        self.settle(title, f"{title} after switching")

    def _pick(self, box, option: str) -> None:
        """Open a selectbox and click one of its options.  A rerun that lands just after the
        click closes the list again, as for any user, so open it up to three times."""
        for attempt in range(3):
            box.click()
            item = self.page.get_by_role("option", name=option, exact=True)
            try:
                item.wait_for(state="visible", timeout=15_000)
            except Exception:  # noqa: BLE001 - playwright's TimeoutError; opened again
                if attempt == 2:
                    raise
                continue
            item.click()
            return


def journey_pass(student: Student, tmp_path: Path, n: int) -> None:
    """Every page once, with the page's main interaction."""
    p = student.page
    for title in TITLES:
        state = student.visit(title)
        if title == "PCA explorer":
            student.nudge_slider("PC1 (SD)", 5, title)
        elif title == "Parallel analysis":
            p.get_by_role("button", name="Run", exact=True).click()
            state = student.settle(title, f"{title} run", expect="Components retained")
            assert "Components retained" in state["text"]
        elif title == "Validation":
            assert "leave-one-subject-out" in state["text"]
            path = tmp_path / f"validation_{n}.csv"
            student.download("CSV", path, key="val_headline_csv")
            table = pd.read_csv(path)
            # Every model beside every baseline, under leave-one-runner-out.
            assert list(table["model"]) == [
                "generator, mixed preset", "generator, pls-runner preset",
                "generator, paper preset", *(bm.VALIDATION_MODELS[b] for b in bm.BASELINES)]
            assert {"RMSE per curve (deg)", "SEM per curve (deg, the paper's Fig. 5)",
                    "ICC per curve"} <= set(table.columns)
            # ... and each generator against each baseline, with its interval over runners.
            path = tmp_path / f"validation_comparisons_{n}.csv"
            student.download("CSV", path, key="val_comparisons_csv")
            ratios = pd.read_csv(path)
            assert set(ratios["against"]) >= {bm.VALIDATION_MODELS[b] for b in bm.BASELINES}
            assert (ratios["95 % interval, low"] <= ratios["RMSE ratio"]).all()
            assert set(ratios["verdict"]) <= {"better", "worse", "indistinguishable"}
            assert "cannot tell a model from the mean cycle" in state["text"]
            if n == 1:
                p.get_by_text("Leave one observation out (the paper)").click()
                state = student.settle(title, f"{title} loo", expect="leave-one-out")
                assert "leave-one-out" in state["text"]
        elif title == "Generator":
            student.shoot_chart("generator runner")
            student.nudge_slider("Speed (m/s)", 4, title)
            path = tmp_path / f"runner_{n}.bvh"
            student.download("Download BVH", path)
            import pybvh

            bvh = pybvh.read_bvh_file(path, world_up="+y")
            assert bvh.frame_count > 10 and len(bvh.joint_names) == 23
            path = tmp_path / f"runner_{n}.csv"
            student.download("Download cycle as CSV", path)
            cycle = pd.read_csv(path)
            band = [c for c in cycle.columns if c.endswith(("_pointwise_lower", "_pointwise_upper"))]
            if student.method == "mixed":  # the 90 % band of every variable, both edges
                assert len(band) == 2 * 72 and "RightLowerLeg.z_pointwise_upper" in band
                assert (cycle["RightLowerLeg.z_pointwise_lower"] < cycle["RightLowerLeg.z"]).all()
                assert "pointwise 90 % prediction band" in state["text"]
                assert "from leave-one-runner-out residuals" in state["text"]
            else:
                assert not band and "gives no prediction band" in state["text"]
        elif title == "Real or synthetic?":
            p.get_by_role("button", name="A is real").click()
            state = student.settle(title, f"{title} guess", expect="was the measured stride")
            assert "was the measured stride" in state["text"]
            p.get_by_role("button", name="Next pair").click()
            student.settle(title, f"{title} next pair")


def test_a_student_session(server, tmp_path):
    from playwright.sync_api import sync_playwright

    url, log = server
    SHOTS.mkdir(parents=True, exist_ok=True)
    for old in SHOTS.glob("*.png"):
        old.unlink()
    available = bm.list_cohorts()
    cohorts = [c for c in ("bmc-ric", "hamner2013")
               if bool(available.set_index("name").loc[c, "available"])]
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 1000},
                                    accept_downloads=True)
            page.set_default_timeout(TIMEOUT_S * 1000)
            student = Student(page, log, _server_folders())
            page.goto(url)
            student.settle("Data", "first load")
            journey_pass(student, tmp_path, 1)
            journey_pass(student, tmp_path, 2)
            # The paper's method, one switch away: every page twice with it too.
            student.visit("Data")
            student.choose_method(preset_label("paper"), "Data")
            journey_pass(student, tmp_path, 3)
            journey_pass(student, tmp_path, 4)
            student.visit("Data")
            student.choose_method(preset_label("mixed"), "Data")
            for cohort in cohorts:
                student.visit("Data")
                student.choose_cohort(cohort, "Data")
                for title in ("PCA explorer", "Regression", "Validation", "Generator",
                              "Real or synthetic?"):
                    lower_limbs = title == "Real or synthetic?" and cohort == "bmc-ric"
                    state = student.visit(title, charts=False if lower_limbs else None)
                    if title == "Generator":
                        student.shoot_chart("generator runner")
                    if lower_limbs:
                        assert "does not observe the whole body" in state["text"]
        finally:
            browser.close()
