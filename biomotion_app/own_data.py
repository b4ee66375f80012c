"""Your own data: upload a cohort (zip of BVH/.mot trials + metadata CSV) and use it everywhere.

Uploads are confined (docs/security.md): a cohort table may name only files
inside its upload, and no message shows a server path.  Reading a cohort
folder already on the server is off unless the server's operator sets
``BIOMOTION_APP_FOLDERS`` to a folder: then paths typed in the box are
resolved inside that folder and nowhere else.
"""

from __future__ import annotations

import os
import shutil
import warnings
from pathlib import Path

import pandas as pd
import streamlit as st

import biomotion as bm
from biomotion.core._table_checks import RowWarning
from biomotion_app import _shared as sh
from biomotion_app import _upload, _upload_space
from biomotion_app._markdown import literal
from biomotion_app.data import report_frame

RESULT = "own_data_result"  # session key: outcome of the last check, shown by the page
#: Server setting: the folder whose cohorts the "folder on this machine" box may read.
FOLDERS_ENV = "BIOMOTION_APP_FOLDERS"


def server_folders() -> Path | None:
    """The folder the server's operator opened to the box (``$BIOMOTION_APP_FOLDERS``), or None."""
    text = os.environ.get(FOLDERS_ENV, "").strip()
    return Path(text).expanduser().resolve() if text else None


def _outcome(ok: bool, message: str, problems: pd.DataFrame | None = None,
             report: pd.DataFrame | None = None, notes: tuple[str, ...] = ()) -> None:
    st.session_state[RESULT] = {"ok": ok, "message": message, "problems": problems,
                                "report": report, "notes": notes}


def _try_cohort(csv_path: Path, label: str) -> bool:
    """Validate a cohort CSV and its trials; register it only when it yields observations.

    Returns whether it was registered."""
    src = f"csv:{csv_path}"
    try:
        # a row whose speed or height is somewhat off its trial is a warning naming the row:
        # shown with the outcome (steps 1-3 run here, in the callback, the first time)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", RowWarning)
            sh.cohort(src)  # confined: every trial file must lie inside the CSV's folder
            obs, report = sh.observations(src, sh.N_SAMPLES)
    except bm.CohortError as exc:
        sh.cohort.clear()
        _outcome(False, f"{exc.source}: the metadata table has {len(exc.problems)} problem(s); "
                 "the cohort in use is unchanged.", sh.problems_table(exc))
        return False
    except bm.DataError as exc:
        _outcome(False, f"{exc}; the cohort in use is unchanged.")
        return False
    except OSError as exc:  # its message would carry a server path
        _outcome(False, f"the cohort's files cannot be read ({exc.strerror or 'error'}); the "
                 "cohort in use is unchanged.")
        return False
    frame = report_frame(report)
    bad = frame[frame["status"] != "kept"] if "status" in frame.columns else frame.iloc[:0]
    if obs.n_observations < 4:
        _outcome(False, f"only {obs.n_observations} usable observation(s) (the model needs at "
                 "least 4); the cohort in use is unchanged.", report=bad)
        return False
    sh.add_user_cohort(label, str(csv_path))
    notes = tuple(dict.fromkeys(sh.public_text(str(w.message)) for w in caught
                                if issubclass(w.category, RowWarning)))
    _outcome(True, f"'{label}' is now the cohort in use: {obs.n_observations} observations"
             + (f"; {len(bad)} trial(s) skipped (see below)." if len(bad) else "."),
             report=bad if len(bad) else None, notes=notes)
    return True


def check_upload() -> None:
    """Button callback: check the uploaded files, then the cohort they make."""
    zip_file = st.session_state.get("own_zip")
    csv_file = st.session_state.get("own_csv")
    if zip_file is None:
        _outcome(False, "Choose a .zip of trials first.")
        return
    label = (st.session_state.get("own_label") or "").strip() or Path(zip_file.name).stem
    why = _upload.name_problem(label)
    if why:
        _outcome(False, f"The name for this cohort: {why}; the cohort in use is unchanged.")
        return
    label = f"upload: {label}"
    space = sh.upload_space()
    try:
        csv_path = _upload.unpack(zip_file.getvalue(), zip_file.name,
                                  None if csv_file is None else csv_file.getvalue(),
                                  "cohort.csv" if csv_file is None else csv_file.name,
                                  space=space)
    except _upload.UploadError as exc:
        _outcome(False, f"{exc}; the cohort in use is unchanged.", exc.to_frame())
        return
    if _try_cohort(csv_path, label):
        st.session_state.pop(sh.EXPIRED, None)
    else:  # a rejected cohort keeps no folder (nor any quota) on the server
        shutil.rmtree(_upload.upload_folder(csv_path, space.folder), ignore_errors=True)


def remove_uploads() -> None:
    """Button callback: delete this session's uploads and forget their cohorts."""
    space = sh.upload_space()
    users = st.session_state.get(sh.USER_COHORTS, {})
    kept = {k: v for k, v in users.items() if not (v.startswith("csv:") and space.owns(v[4:]))}
    space.remove()
    st.session_state[sh.USER_COHORTS] = kept
    if st.session_state.get(sh.COHORT_KEY) not in kept:
        st.session_state[sh.COHORT_KEY] = sh.DEFAULT_COHORT
    _outcome(True, f"Removed {len(users) - len(kept)} upload(s) of yours from the server.")


def _server_path(base: Path, text: str) -> tuple[Path | None, str]:
    """The cohort CSV a path typed in the server-folder box names, or None and why not.

    The text is checked as a zip member's name is (no control or bidi characters, bounded
    lengths: :func:`biomotion_app._upload.name_problem`) before the file system sees it, and
    every file-system error becomes a message, never Streamlit's error page.
    """
    shown = _upload.shown_name(text) if text else "(empty)"
    why = _upload.name_problem(text)
    if why:
        return None, (f"{shown}: {why}; give a short path relative to the folder this server "
                      "shares.")
    try:
        path = (base / text).resolve()
        if not path.is_relative_to(base):
            return None, (f"{shown}: outside the folder this server shares; give a path "
                          "relative to it.")
        if path.is_dir():
            csvs = sorted(path.glob("*.csv"))
            if len(csvs) != 1:
                return None, (f"{shown}: {len(csvs)} CSV files; expected exactly one cohort "
                              "CSV (or give the CSV's path).")
            path = csvs[0]
        if not path.is_file():
            return None, (f"{shown}: not found; expected a folder or a cohort CSV (relative "
                          "to the folder this server shares).")
    except (OSError, ValueError, RuntimeError) as exc:  # ENAMETOOLONG, a symlink loop
        return None, (f"{shown}: cannot be opened on this server "
                      f"({getattr(exc, 'strerror', None) or type(exc).__name__}).")
    return path, ""


def use_folder() -> None:
    """Button callback: a cohort CSV inside the server folder opened by the operator."""
    base = server_folders()
    if base is None:
        _outcome(False, "Reading folders on the server is turned off (the server's operator "
                 f"can turn it on with {FOLDERS_ENV}).")
        return
    path, why = _server_path(base, (st.session_state.get("own_path") or "").strip())
    if path is None:
        _outcome(False, why)
        return
    _try_cohort(path, f"folder: {path.parent.name}/{path.name}")


def render() -> None:
    st.title("Your own data")
    sh.cohort_caption()
    sh.guide(
        "Your own motion capture run through the same method: steps 1-3 on every trial, then "
        "every page of the app on your cohort (pick it in the sidebar).",
        "Export one representative trial per runner and speed from your lab as BVH or "
        "OpenSim `.mot`, write the metadata CSV, and upload both. Then compare your PCA and "
        "validation with the bundled cohorts.",
        "Steps 1-3 expect a standing period at the start of each trial (for the angular "
        "offsets) and several steady strides; a trial without them is reported and skipped. "
        "With fewer than about 20 runners, leave-one-runner-out figures are rough.")
    st.markdown(
        "Upload a **zip of trials** (`.bvh`, OpenSim `.mot`, or time-normalised angle tables "
        "`.csv`/`.tsv`/`.txt` as `biomotion.read_angle_table` reads them) and a **metadata "
        "CSV** with one row per trial and the columns `subject, trial, file, sex, age, "
        "height_m, weight_kg, speed_m_s` (`sex` M or F). `file` is relative to the metadata "
        "CSV's folder: the zip's root for a CSV uploaded beside the zip; for a CSV inside "
        "the zip, the folder it sits in (and no file outside that folder is opened). "
        f"Limit {_upload.MAX_UPLOAD_BYTES // 2**20} MB. Every problem is listed by file and "
        "row; a bad upload never replaces the cohort in use.")
    c1, c2 = st.columns(2)
    c1.file_uploader("Trials (.zip)", type=["zip"], key="own_zip")
    c2.file_uploader("Metadata (.csv, optional when inside the zip)", type=["csv"],
                     key="own_csv")
    st.text_input("Name for this cohort (optional)", key="own_label")
    c1, c2 = st.columns(2)
    c1.button("Check and use", key="own_check", type="primary", on_click=check_upload)
    if any(v.startswith("csv:") and sh.upload_space().owns(v[4:])
           for v in st.session_state.get(sh.USER_COHORTS, {}).values()):
        c2.button("Remove my uploads", key="own_remove", on_click=remove_uploads,
                  help="Deletes your uploaded cohorts from the server now")
    st.caption(f"Your uploads are yours: kept in a folder of this session only, up to "
               f"{_upload_space.SESSION_QUOTA_BYTES // 2**20} MB unpacked, and removed after "
               f"{_upload_space.IDLE_S / 3600:g} h without use.")
    if server_folders() is not None:  # off unless the server's operator turns it on
        with st.expander("Or use a cohort folder on this server"):
            st.text_input("Folder or cohort CSV, relative to the folder the server shares",
                          key="own_path")
            st.button("Use this folder", key="own_use_path", on_click=use_folder)
    result = st.session_state.get(RESULT)
    if result:
        # the message quotes file names, labels and cells: shown as written, never as markup
        (st.success if result["ok"] else st.error)(literal(result["message"]))
        for note in result.get("notes", ()):
            st.warning(literal(note))
        if result["problems"] is not None and len(result["problems"]):
            sh.show_table(result["problems"], "upload_problems", "own_problems")
        if result["report"] is not None and len(result["report"]):
            st.warning("Trials not used:")
            sh.show_table(result["report"], "upload_skipped", "own_skipped")


if __name__ == "__main__":
    sh.run_page(render)
