"""The app on a shared server: uploads confined, the server-folder box off unless enabled."""

from __future__ import annotations

import io
import re
import tempfile

import pandas as pd
import pytest

from biomotion_app._markdown import WORD_JOINER
from _app import app, rejected, upload


def _read(markdown: str) -> str:
    """The text a markdown source shows: the app escapes data (``\\:`` shows ``:``) and
    splits links with invisible word joiners (biomotion_app/_markdown.py)."""
    return re.sub(r"\\([!-/:-@\[-`{-~])", r"\1", markdown).replace(WORD_JOINER, "")


def _shown(at) -> str:
    texts = [_read(e.value) for e in at.error] + [_read(e.value) for e in at.success]
    texts += [d.value.to_csv() for d in at.dataframe]
    return "\n".join(texts)


def test_server_folder_box_is_off_by_default(monkeypatch):
    monkeypatch.delenv("BIOMOTION_APP_FOLDERS", raising=False)
    at = app("own_data")
    assert "own_path" not in [t.key for t in at.text_input]
    assert "own_use_path" not in [b.key for b in at.button]


def test_server_folder_box_reads_only_inside_its_folder(monkeypatch, tmp_path, good_upload):
    shared = tmp_path / "shared"
    shared.mkdir()
    (tmp_path / "secret").mkdir()
    (tmp_path / "secret" / "cohort.csv").write_bytes(good_upload[1])
    monkeypatch.setenv("BIOMOTION_APP_FOLDERS", str(shared))
    at = app("own_data")
    at.text_input(key="own_path").set_value("../secret").run()
    at.button(key="own_use_path").click().run()
    assert not at.exception
    shown = _shown(at)
    assert "../secret: outside the folder this server shares" in shown
    assert str(tmp_path) not in shown
    assert at.session_state["cohort"] == "simulated-lab"


def test_upload_table_naming_server_files_is_refused_without_paths(good_upload):
    zip_bytes, csv = good_upload
    table = pd.read_csv(io.BytesIO(csv))
    table.loc[0, "file"] = "../../../../etc/passwd.bvh"
    table.loc[1, "file"] = "/etc/hostname.bvh"
    at = upload(app("own_data"), zip_bytes, table.to_csv(index=False).encode())
    problems = rejected(at, "../../../../etc/passwd.bvh", "/etc/hostname.bvh",
                        "inside the cohort table's folder")
    assert set(problems["row"]) >= {2, 3}
    shown = _shown(at)
    assert tempfile.gettempdir() not in shown and "biomotion-uploads" not in shown


def test_server_folder_box_uses_a_cohort_inside_its_folder(monkeypatch, tmp_path, good_upload):
    from biomotion_app import _upload

    shared = tmp_path / "shared"
    csv_path = _upload.unpack(good_upload[0], "c.zip", good_upload[1], root=shared)
    monkeypatch.setenv("BIOMOTION_APP_FOLDERS", str(shared))
    at = app("own_data")
    at.text_input(key="own_path").set_value(csv_path.parent.name).run()
    at.button(key="own_use_path").click().run()
    assert not at.exception and not at.error, [e.value for e in at.error]
    assert at.session_state["cohort"] == f"folder: {csv_path.parent.name}/cohort.csv"
    assert str(tmp_path) not in _shown(at)


# --------------------------------------------------------------------------- issue 25

HOSTILE = "x** ![p](https://evil.example/t.png) [login](javascript:alert(1)) **"
#: Markup a markdown source must not hold unescaped: an image or link opening, an autolink.
_MARKUP = re.compile(r"(?<!\\)!(?<!\\)\[|(?<!\\)\]\(|https?://|www\.|(?<!\\)<")


@pytest.mark.parametrize("typed, why", [
    ("a\x00b", "NUL character"), ("x" * 5000, "name too long"), ("x/" * 3000, "name too long"),
    ("a\u202eb", "U+202E"), ("\x1b[2J", "control character U+001B")])
def test_server_folder_box_names_a_bad_path_without_an_error_page(monkeypatch, tmp_path,
                                                                  typed, why):
    monkeypatch.setenv("BIOMOTION_APP_FOLDERS", str(tmp_path))
    at = app("own_data")
    at.text_input(key="own_path").set_value(typed).run()
    at.button(key="own_use_path").click().run()
    assert not at.exception, [e.value for e in at.exception]
    shown = _shown(at)
    assert why in shown and "give a short path relative to the folder" in shown, shown
    assert len(shown) < 400 and str(tmp_path) not in shown
    assert at.session_state["cohort"] == "simulated-lab"


def test_server_folder_box_survives_a_file_system_error(monkeypatch, tmp_path):
    (tmp_path / "loop").symlink_to(tmp_path / "loop")
    monkeypatch.setenv("BIOMOTION_APP_FOLDERS", str(tmp_path))
    at = app("own_data")
    at.text_input(key="own_path").set_value("loop/cohort.csv").run()
    at.button(key="own_use_path").click().run()
    assert not at.exception, [e.value for e in at.exception]
    assert "loop/cohort.csv: cannot be opened on this server" in _shown(at) or \
        "loop/cohort.csv: outside" in _shown(at), _shown(at)


@pytest.mark.parametrize("how", ["label", "zip name"])
def test_a_hostile_cohort_name_renders_no_markup(good_upload, how):
    """Issue 25: a label or zip name rendered an external image and a link in
    st.success and in every page's cohort caption."""
    name = HOSTILE if how == "label" else HOSTILE.replace("/", "")  # a file name has no /
    at = app("own_data")
    if how == "label":
        at.text_input(key="own_label").set_value(name).run()
    at = upload(at, *good_upload, zip_name=f"{name}.zip" if how == "zip name"
                else "cohort.zip")
    assert not at.exception and not at.error, [e.value for e in at.error]
    assert at.session_state["cohort"] == f"upload: {name}"
    message = at.success[0].value
    assert name in _read(message) and not _MARKUP.search(message), message
    at.switch_page("biomotion_app/data.py").run()
    assert not at.exception and not at.error
    caption = next(c.value for c in at.caption if c.value.startswith("Cohort in use"))
    assert name in _read(caption) and not _MARKUP.search(caption), caption


def test_an_upload_named_with_a_bidi_override_is_refused(good_upload):
    rejected(upload(app("own_data"), *good_upload, zip_name="cohort\u202epiz.zip"),
             "U+202E")
    at = app("own_data")
    at.text_input(key="own_label").set_value("lab\u202e").run()
    at = upload(at, *good_upload)
    assert at.session_state["cohort"] == "simulated-lab"
    assert "U+202E" in _shown(at)


def test_upload_page_says_where_file_paths_resolve():
    at = app("own_data")
    text = " ".join(m.value for m in at.markdown)
    assert "`file` is relative to the metadata CSV's folder" in text
    assert "for a CSV inside the zip, the folder it sits in" in text
    assert "angle tables" in text


def test_subject_names_reach_figures_as_text():
    """Issue 25: a subject named <a href=...> became a link in the plotly legend and hover."""
    import biomotion as bm
    from _cohorts import synthetic

    obs = synthetic(n_subjects=2, speeds=(3.0,), n_samples=8)
    meta = obs.meta.assign(subject=['<a href="https://evil.example">x</a>', "S&<b>1</b>"])
    obs = bm.Observations(obs.W, meta, obs.observed)
    for color_by in ("subject", None):
        spec = bm.fig_angle_curves(obs, color_by=color_by).to_dict()
        texts = [t["name"] for t in spec["data"]] + [t["hovertext"] for t in spec["data"]]
        assert all("<" not in t for t in texts), texts
        assert any("&lt;a href=" in t for t in texts) and any("S&amp;&lt;b&gt;" in t
                                                                for t in texts)
    motion = bm.Motion(obs.W[0], 0.01, source="trials/<a href='x'>run<br>.bvh")
    title = bm.fig_strides(motion, [0.1]).to_dict()["layout"]["title"]["text"]
    assert "&lt;a href='x'&gt;run&lt;br&gt;.bvh" in title and "<" not in title


PAYLOADS = [HOSTILE, "<https://evil.example>", "www.evil.example/x", "mail a@evil.example",
            ":red[red] :material/home: :smile: $x^2$", "- list", "1. ordered", "# heading",
            "`code` ~~strike~~ | a | b |", "<img src=x onerror=alert(1)>",
            "[a]: https://evil.example\n[a]", "trials/S01_T1.bvh", "a\\b\\\\c \\*"]
_PAGE = """
import json, sys
import streamlit as st
sys.path.insert(0, {root!r})
import biomotion as bm
from biomotion_app._markdown import literal
for k, p in enumerate(json.loads({payloads!r})):
    with st.container(key=f"raw{{k}}"):
        st.markdown(p)
    with st.container(key=f"lit{{k}}"):
        st.caption(f"Cohort in use: **{{literal(p)}}**")
        st.success(literal(p))
"""
_COUNT = """(n) => Array.from({length: n}, (_, k) => Object.fromEntries(['raw', 'lit'].map(w => {
  const e = document.querySelector(`.st-key-${w}${k}`);
  return [w, {markup: e.querySelectorAll('img, a, code, li, h1, h2, h3, del, table, .katex, '
                                         + 'span[role=img], [style*=color]').length,
              text: e.innerText}];
})))"""


@pytest.mark.browser
def test_streamlit_shows_escaped_data_as_written_in_a_real_browser(tmp_path):
    """What the page does with literal(): in Chromium, each payload renders markup raw
    (so the check can fail) and none escaped, and reads as written."""
    import json
    import os
    import socket
    import subprocess
    import sys
    import time
    import urllib.request
    from pathlib import Path

    chromium = "/usr/bin/chromium"
    if not Path(chromium).exists():
        pytest.skip(f"{chromium} not found")
    from playwright.sync_api import sync_playwright

    root = str(Path(__file__).resolve().parents[1])
    page_py = tmp_path / "page.py"
    page_py.write_text(_PAGE.format(root=root, payloads=json.dumps(PAYLOADS)))
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = subprocess.Popen([sys.executable, "-m", "streamlit", "run", str(page_py),
                             "--server.headless", "true", "--server.port", str(port),
                             "--browser.gatherUsageStats", "false"], cwd=tmp_path,
                            env={**os.environ}, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                urllib.request.urlopen(f"http://127.0.0.1:{port}/_stcore/health", timeout=2)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.3)
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium,
                                        args=["--no-sandbox", "--disable-gpu"])
            page = browser.new_page()
            page.goto(f"http://127.0.0.1:{port}")
            page.wait_for_selector(f".st-key-lit{len(PAYLOADS) - 1} [data-testid=stAlert]",
                                   timeout=90000)
            time.sleep(1.0)
            shown = page.evaluate(_COUNT, len(PAYLOADS))
            browser.close()
    finally:
        proc.terminate()
        proc.wait(10)
    from biomotion_app._markdown import WORD_JOINER

    raw_markup = 0
    for payload, got in zip(PAYLOADS, shown):
        raw_markup += got["raw"]["markup"] > 0
        assert got["lit"]["markup"] == 0, (payload, got)
        text = got["lit"]["text"].replace(WORD_JOINER, "")
        assert text.count(payload.replace("\n", " ")) == 2, (payload, text)  # caption, alert
    assert raw_markup >= 9, shown  # the payloads are markup when not escaped


@pytest.mark.browser
def test_plotly_shows_data_names_as_text_in_a_real_browser(tmp_path):
    """The HTML download of a figure whose subjects are named with HTML: no link, the
    names read as written (and the unescaped spec does make a link)."""
    from pathlib import Path

    import biomotion as bm
    from _cohorts import synthetic

    chromium = "/usr/bin/chromium"
    if not Path(chromium).exists():
        pytest.skip(f"{chromium} not found")
    from playwright.sync_api import sync_playwright

    names = ['<a href="https://evil.example">x</a>', "<b>S2</b>"]
    obs = synthetic(n_subjects=2, speeds=(3.0,), n_samples=8)
    obs = bm.Observations(obs.W, obs.meta.assign(subject=names), obs.observed)
    fig = bm.fig_angle_curves(obs, color_by="subject")
    raw = fig.to_dict()
    for trace, name in zip(raw["data"], names):
        trace["name"] = name
    import plotly.io as pio

    (tmp_path / "escaped.html").write_text(fig.to_html(include_plotlyjs=True))
    (tmp_path / "raw.html").write_text(pio.to_html(raw, include_plotlyjs=True))
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium,
                                    args=["--no-sandbox", "--disable-gpu"])
        page = browser.new_page()
        legends = {}
        for which in ("escaped", "raw"):
            page.goto((tmp_path / f"{which}.html").as_uri())
            page.wait_for_selector(".legendtext", timeout=30000)
            legends[which] = page.evaluate(
                "() => [document.querySelectorAll('svg a').length, "
                "Array.from(document.querySelectorAll('.legendtext')).map(e => e.textContent)]")
        browser.close()
    assert legends["escaped"] == [0, names], legends
    assert legends["raw"][0] >= 1, legends  # plotly renders the unescaped name as a link


def test_a_row_somewhat_off_its_trial_is_shown_with_the_upload(good_upload):
    """The warning naming the row reaches the visitor, not only the server's log."""
    table = pd.read_csv(io.BytesIO(good_upload[1]))
    table.loc[1, "speed_m_s"] = round(table.loc[1, "speed_m_s"] * 1.15, 2)
    at = upload(app("own_data"), good_upload[0], table.to_csv(index=False).encode())
    assert not at.exception and not at.error, [e.value for e in at.error]
    shown = [_read(w.value) for w in at.warning]
    row = f"row 3 ({table.loc[1, 'subject']} {table.loc[1, 'trial']})"
    assert any(row in w and "speed_m_s" in w and "% apart" in w for w in shown), shown
    assert not any(tempfile.gettempdir() in w for w in shown)
