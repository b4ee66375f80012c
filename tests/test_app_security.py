"""The app on a shared server: uploads confined, the server-folder box off unless enabled."""

from __future__ import annotations

import io
import tempfile

import pandas as pd

from test_app import app, good_upload, rejected, simulated, upload  # noqa: F401 (fixtures)


def _shown(at) -> str:
    texts = [e.value for e in at.error] + [e.value for e in at.success]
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
