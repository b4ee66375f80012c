"""Every request bounded (issue 24, item 5): cohort rows, repeated references, frames read,
a zip's central directory from its end record, the app's CPU budget for steps 1-3."""

from __future__ import annotations

import contextlib
import io
import struct
import time
import tracemalloc
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import biomotion as bm
from biomotion.core._limits import MAX_COHORT_ROWS, MAX_READ_FRAMES
from biomotion_app import _upload

DATA = Path(__file__).parent / "data"
HEADER = "subject,trial,file,sex,age,height_m,weight_kg,speed_m_s"


def _eocd64(entries: int, size: int) -> bytes:
    """The last bytes of a zip64 archive declaring ``entries`` members in ``size`` bytes of
    central directory (the directory itself left out: only its end records are read)."""
    record = struct.pack("<4sQ2H2L4Q", b"PK\x06\x06", 44, 45, 45, 0, 0, entries, entries,
                         size, 0)
    locator = struct.pack("<4sLQL", b"PK\x06\x07", 0, 0, 1)
    end = struct.pack("<4s4H2LH", b"PK\x05\x06", 0, 0, 0xFFFF, 0xFFFF, 0xFFFFFFFF,
                      0xFFFFFFFF, 0)
    return b"PK\x03\x04" + bytes(64) + record + locator + end


def test_a_million_entry_directory_is_refused_fast_and_small():
    data = _eocd64(1_000_000, 1_000_000 * 46)
    tracemalloc.start()
    start = time.perf_counter()
    archive, members, problems, _ = _upload.check_zip(data, "big.zip", True, 50 * 2**20)
    took = time.perf_counter() - start
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert archive is None and not members
    assert problems[0].problem == "1000000 members; at most 5000 (docs/security.md)"
    assert took < 1.0 and peak < 50 * 2**20, (took, peak)


def test_directory_bytes_and_a_16_bit_count_are_read_too():
    end = struct.pack("<4s4H2LH", b"PK\x05\x06", 0, 0, 10, 10, 64 * 2**20, 0, 0)
    problems = _upload.check_zip(b"x" * 100 + end, "c.zip", True, 2**30)[2]
    assert "central directory of 64 MB; at most 4 MB" in problems[0].problem
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for k in range(5001):
            z.writestr(f"n{k}.md", b"")
    problems = _upload.check_zip(buf.getvalue(), "many.zip", True, 2**30)[2]
    assert problems[0].problem.startswith("5001 members; at most 5000")


@settings(max_examples=40, deadline=None)
@given(n=st.integers(0, 30), comment=st.binary(max_size=300), zip64=st.booleans())
def test_directory_size_matches_what_zipfile_reads(n, comment, zip64):
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", allowZip64=True) as z:
        for k in range(n):
            with z.open(f"f{k}.md", "w", force_zip64=zip64) as f:
                f.write(b"x" * k)
        z.comment = comment
    data = buf.getvalue()
    try:
        infos = zipfile.ZipFile(io.BytesIO(data)).infolist()
    except zipfile.BadZipFile:  # a comment holding the end signature: zipfile refuses it
        assume(False)
    entries, size = _upload.directory_size(data)
    assert entries == len(infos) == n
    assert size == sum(46 + len(i.filename.encode()) + len(i.extra) + len(i.comment)
                       for i in infos)


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=400))
def test_directory_size_never_fails_on_any_bytes(data):
    out = _upload.directory_size(data)
    assert out is None or all(isinstance(v, int) and v >= 0 for v in out)
    assert out is None or b"PK\x05\x06" in data


def _trial_folder(tmp_path) -> Path:
    (tmp_path / "t.bvh").write_bytes((DATA / "cmu_tiny.bvh").read_bytes())
    return tmp_path


def test_cohort_rows_are_counted_while_reading(tmp_path):
    _trial_folder(tmp_path)
    row = "\nS1,t{},t.bvh,F,30,1.7,60,3.0"
    (tmp_path / "c.csv").write_text(HEADER + "".join(row.format(k)
                                                     for k in range(MAX_COHORT_ROWS + 1)))
    start = time.perf_counter()
    with pytest.raises(bm.DataError, match=rf"line {MAX_COHORT_ROWS + 2}: more than "
                                           rf"{MAX_COHORT_ROWS} rows; a cohort table may"):
        bm.read_cohort(tmp_path / "c.csv", confine=True)
    assert time.perf_counter() - start < 2.0


def test_five_thousand_rows_naming_one_trial_are_refused_quickly(tmp_path):
    _trial_folder(tmp_path)
    row = "\nS{},t1,t.bvh,F,30,1.7,60,3.0"
    (tmp_path / "c.csv").write_text(HEADER + "".join(row.format(k) for k in range(5000)))
    start = time.perf_counter()
    with pytest.raises(bm.CohortError) as err:
        bm.read_cohort(tmp_path / "c.csv", confine=True)
    assert time.perf_counter() - start < 5.0
    assert len(err.value.problems) == 4999
    assert "row 2 names it too" in err.value.problems[0].expected


def _bvh_lines(n_declared: int, n_lines: int) -> str:
    text = (DATA / "cmu_tiny.bvh").read_text()
    head, _, rest = text.partition("Frames:")
    frame_time, frames = rest.split("\n", 2)[1], rest.split("\n", 2)[2].splitlines()
    return (head + f"Frames: {n_declared}\n{frame_time}\n"
            + "\n".join(frames[k % len(frames)] for k in range(n_lines)) + "\n")


def test_a_long_bvh_is_refused_from_its_header(tmp_path):
    path = tmp_path / "long.bvh"
    path.write_text(_bvh_lines(200_000, 10))
    start = time.perf_counter()
    with pytest.raises(bm.DataError, match=rf"Frames: 200000; a trial read may have at most "
                                           rf"{MAX_READ_FRAMES} frames"):
        bm.read_bvh(path)
    assert time.perf_counter() - start < 1.0


def test_bvh_frame_lines_beyond_the_header_stop_the_reading(tmp_path):
    path = tmp_path / "lying.bvh"
    path.write_text(_bvh_lines(3, 200_000))
    with pytest.raises(bm.DataError, match=r"'Frames: 3' but more frame lines follow \(line "
                                           r"\d+ would be frame 4\)"):
        bm.read_bvh(path)


def test_a_long_mot_is_refused_while_reading(tmp_path):
    rows = "\n".join(f"{k / 100:.2f}\t0\t0" for k in range(MAX_READ_FRAMES + 5))
    path = tmp_path / "long.mot"
    path.write_text(f"long\nnRows={MAX_READ_FRAMES + 5}\ninDegrees=yes\nendheader\n"
                    f"time\thip_flexion_r\tknee_angle_r\n{rows}\n")
    with pytest.raises(bm.DataError, match=rf"line {MAX_READ_FRAMES + 6}: more than "
                                           rf"{MAX_READ_FRAMES} frames"):
        bm.read_mot_table(path)


def test_a_static_trial_named_by_many_rows_is_read_once(monkeypatch, simulated):
    from biomotion.steps import _pipeline

    meta = simulated.meta.head(3).copy()
    meta["static_file"] = meta["file"].iloc[0]
    cohort = bm.Cohort.from_frame(meta, simulated.root, "static-once")
    calls = []
    real = _pipeline._read_static
    monkeypatch.setattr(_pipeline, "_read_static",
                        lambda path, unit="cm": calls.append(path) or real(path, unit))
    with contextlib.suppress(bm.DataError):  # a running trial as the "standing" one: rejected
        bm.extract_observations(cohort)
    assert len(calls) == 1


def test_the_app_stops_steps_1_to_3_past_its_cpu_budget():
    from biomotion_app._shared import cpu_budget

    check = cpu_budget(0.05)
    check(1, 10)  # within the budget
    np.linalg.svd(np.random.default_rng(0).normal(size=(600, 600)))
    end = time.thread_time() + 0.1
    while time.thread_time() < end:
        pass
    with pytest.raises(bm.DataError, match=r"steps 1-3 stopped after 2 of 10 trials: this "
                                           r"upload needs more than the 0.05 s of server CPU"):
        check(2, 10)


def test_the_matched_loo_click_is_refused_with_an_estimate_and_the_offline_command(simulated):
    from biomotion_app import validation as page

    obs = bm.load_observations("simulated-lab")[0]
    start = time.perf_counter()
    why = page.refusal("matched", "loo", obs, "simulated-lab")
    assert time.perf_counter() - start < 1.0
    assert "about 4 min of server CPU (231 s estimated), over the 60 s one click" in why
    assert "`biomotion validate simulated-lab --protocol loo --preset matched --compare`" in why
    assert page.refusal("matched", "loso", obs, "simulated-lab") == ""  # 40 s: on request
    assert page.refusal("paper", "loo", obs, "simulated-lab") == ""
    assert "your-cohort.csv" in page.refusal("matched", "loo", obs, "csv:/srv/x/cohort.csv")


@settings(max_examples=60, deadline=None)
@given(rows=st.integers(0, 40), bound=st.integers(1, 30), blank=st.booleans())
def test_a_table_is_refused_exactly_beyond_its_row_bound(tmp_path_factory, rows, bound, blank):
    from biomotion.core._csv import read_table

    path = tmp_path_factory.mktemp("rows") / "t.csv"
    gap = "\n\n" if blank else "\n"  # blank lines are not rows
    path.write_text("a,b" + "".join(f"{gap}{k},x" for k in range(rows)) + "\n")
    if rows > bound:
        with pytest.raises(bm.DataError, match=rf"more than {bound} rows"):
            read_table(path, max_rows=bound)
    else:
        table, lines = read_table(path, max_rows=bound)
        assert len(table) == rows == len(lines)
