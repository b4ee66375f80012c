"""Uploads belong to their session (issue 24): a private root, one folder per session,
idle expiry that other sessions' uploads never hasten, per-session and total quotas."""

from __future__ import annotations

import os
import stat
import time

import pytest

import biomotion as bm
from _app import app, upload
from biomotion_app import _upload, _upload_space
from biomotion_app._upload_space import UploadSpace


def _space(root, k: int, **kw) -> UploadSpace:
    return UploadSpace(root, f"{k:032x}", **kw)


def test_sixty_sessions_upload_and_the_first_still_loads(tmp_path, good_upload):
    paths = [_upload.unpack(good_upload[0], "c.zip", good_upload[1], space=_space(tmp_path, k))
             for k in range(60)]
    assert len({p.parent for p in paths}) == 60 and all(p.is_file() for p in paths)
    first = bm.read_cohort(paths[0], confine=True)
    assert isinstance(first.load_trial(0), bm.Motion)
    assert _space(tmp_path, 0).owns(paths[0]) and not _space(tmp_path, 1).owns(paths[0])


def test_idle_sessions_are_removed_and_active_ones_kept(tmp_path, good_upload):
    idle, active = _space(tmp_path, 1), _space(tmp_path, 2)
    idle_csv = _upload.unpack(good_upload[0], "c.zip", good_upload[1], space=idle)
    active_csv = _upload.unpack(good_upload[0], "c.zip", good_upload[1], space=active)
    then = time.time() - _upload_space.IDLE_S - 60
    os.utime(idle.folder, (then, then))
    os.utime(active.folder, (then, then))
    active.touch()  # the active session ran a page since
    not_ours = tmp_path / "s-not-a-session"
    not_ours.mkdir()
    os.utime(not_ours, (then, then))
    _upload.unpack(good_upload[0], "c.zip", good_upload[1], space=_space(tmp_path, 3))
    assert not idle_csv.exists() and not idle.folder.exists()
    assert active_csv.is_file() and not_ours.exists()
    assert _upload_space.remove_idle(tmp_path, now=time.time() + 10) == []


def test_quotas_refuse_before_writing(tmp_path, good_upload):
    size = len(good_upload[1]) + sum(i.file_size for i in
                                     _upload.check_zip(good_upload[0], "c.zip", True,
                                                       10**9)[1])
    mine = _space(tmp_path, 1, session_quota=int(size * 1.5))
    _upload.unpack(good_upload[0], "c.zip", good_upload[1], space=mine)
    with pytest.raises(_upload.UploadError) as err:
        _upload.unpack(good_upload[0], "c.zip", good_upload[1], space=mine)
    problem = err.value.to_frame()["problem"].iloc[0]
    assert "over the upload quota" in problem and "Remove my uploads" in problem
    assert len(list(mine.folder.iterdir())) == 1
    full = _space(tmp_path, 2, total_quota=int(size * 1.5))
    with pytest.raises(_upload.UploadError, match="1 problem"):
        _upload.unpack(good_upload[0], "c.zip", good_upload[1], space=full)
    assert not full.folder.exists()


def test_default_root_is_private_and_unpredictable(monkeypatch, tmp_path):
    monkeypatch.delenv(_upload_space.UPLOADS_ENV, raising=False)
    root = _upload_space.upload_root()
    assert stat.S_IMODE(root.stat().st_mode) == 0o700
    assert root.name.startswith("biomotion-uploads-") and root.name != "biomotion-uploads-"
    chosen = tmp_path / "operator" / "uploads"
    monkeypatch.setenv(_upload_space.UPLOADS_ENV, str(chosen))
    assert _upload_space.upload_root() == chosen.resolve()
    assert stat.S_IMODE(chosen.stat().st_mode) == 0o700


def test_page_says_when_an_upload_expired(monkeypatch, tmp_path, good_upload):
    monkeypatch.setenv(_upload_space.UPLOADS_ENV, str(tmp_path))
    at = upload(app("own_data"), *good_upload)
    assert at.session_state["cohort"] == "upload: cohort", [e.value for e in at.error]
    folder = next(tmp_path.glob("s-*"))
    then = time.time() - _upload_space.IDLE_S - 60
    os.utime(folder, (then, then))
    _upload_space.remove_idle(tmp_path)  # what the next upload of anyone does
    at.run()
    assert not at.exception
    shown = " ".join(w.value for w in at.warning)
    assert "cohort' were removed from the server after 2 h without use" in shown
    assert at.session_state["cohort"] == "simulated-lab"
    assert str(tmp_path) not in shown


def test_rejected_cohort_and_removed_uploads_leave_nothing(monkeypatch, tmp_path, good_upload):
    import io

    import pandas as pd

    monkeypatch.setenv(_upload_space.UPLOADS_ENV, str(tmp_path))
    csv = pd.read_csv(io.BytesIO(good_upload[1])).head(2)  # 2 observations: too few
    at = upload(app("own_data"), good_upload[0], csv.to_csv(index=False).encode())
    assert at.error and at.session_state["cohort"] == "simulated-lab"
    assert not [p for p in tmp_path.rglob("*") if p.is_file()]
    at = upload(at, *good_upload)
    assert at.session_state["cohort"] == "upload: cohort"
    at.button(key="own_remove").click().run()
    assert at.session_state["cohort"] == "simulated-lab"
    assert not [p for p in tmp_path.rglob("*") if p.is_file()]
