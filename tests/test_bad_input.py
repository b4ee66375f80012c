"""The bad-input corpus (issue 12): hostile and broken input, as a careless user or an attacker.

A table of crafted cases over BVH, OpenSim .mot, angle tables, cohort CSVs,
observation tables, model files, command-line arguments and uploads.  Each
command-line case runs ``biomotion.cli.main`` in-process and asserts:

- exit status 2, and a message on stderr naming the file, line, row or
  argument and the value (the case's ``needles``);
- no traceback (strict mode, set in conftest.py, also turns any bug into a
  test failure with its traceback);
- no partial file: the case's folder holds exactly the files it held before;
- input files unchanged (same bytes).

An upload case asserts an :class:`UploadError` (or, for a table inside an
upload, a located cohort error) naming the member, with nothing left in the
upload folder and no server path in any message.  Property-based tests
(hypothesis) cover the parsers and validators beyond the table.

The cases on a real OpenSim trial (radians labelled degrees, times in ms, no
leg coordinates) skip without ``../shared/datasets``.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import io
import json
import os
import warnings
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import biomotion as bm
from biomotion.datasets._paths import package_data
from biomotion.cli import main
from conftest import SHARED
from _cohorts import running_trial, synthetic

# --------------------------------------------------------------------------- base files

@pytest.fixture(scope="module")
def base(tmp_path_factory) -> dict[str, bytes]:
    """Good inputs, as bytes: every case starts from these and breaks one thing."""
    folder = tmp_path_factory.mktemp("base")
    motion, _ = running_trial(speeds=3.0, n_strides=6)
    bm.write_bvh(motion, folder / "run.bvh")
    rows = [[i * 0.01, -10.0, 30.0 + 0.1 * i, 4.0, -40.0 - 0.1 * i, 0.95, 8.0, 5.0, 20.0,
             -30.0, 4.0] for i in range(60)]
    mot = ("trial\nnRows=60\nnColumns=11\ninDegrees=yes\nendheader\n"
           "time\tpelvis_tilt\thip_flexion_r\thip_adduction_l\tknee_angle_r\tpelvis_ty\t"
           "lumbar_extension\tankle_angle_r\thip_flexion_l\tknee_angle_l\tankle_angle_l\n"
           + "".join("\t".join(f"{v:g}" for v in r) + "\n" for r in rows))
    table = {"stride": np.repeat([0, 1, 2], 20), "sample": np.tile(np.arange(20), 3),
             "duration_s": np.repeat([0.72, 0.73, 0.71], 20)}
    phase = np.tile(np.arange(20) / 20, 3)
    table["RightUpperLeg.z"] = 20 * np.sin(2 * np.pi * phase)
    table["RightLowerLeg.z"] = -40 - 30 * np.sin(2 * np.pi * phase)
    strides = pd.DataFrame(table).to_csv(index=False)
    cohort = ("subject,trial,file,sex,age,height_m,weight_kg,speed_m_s\n"
              "S01,t1,run.bvh,F,30,1.75,65,3.0\n")
    table_cohort = ("subject,trial,file,sex,age,height_m,weight_kg,speed_m_s\n"
                    "S01,t1,strides.csv,F,30,1.75,65,3.0\n")
    obs = synthetic(n_subjects=6, speeds=(2.5, 3.5, 4.5), n_samples=16)
    obs.to_csv(folder / "obs.csv")
    gen = bm.BioMotionGenerator(regression="pls", pa_iterations=20).fit(obs)
    bm.save_generator(gen, folder / "model.npz")
    hamner = SHARED / "hamner2013-running" / "ik" / "subject01_run200_ik_coords.mot"
    return {"run.bvh": (folder / "run.bvh").read_bytes(), "trial.mot": mot.encode(),
            "hamner.mot": hamner.read_bytes() if hamner.is_file() else None,
            "strides.csv": strides.encode(), "cohort.csv": cohort.encode(),
            "table_cohort.csv": table_cohort.encode(),
            "obs.csv": (folder / "obs.csv").read_bytes(),
            "model.npz": (folder / "model.npz").read_bytes()}


def _zip(members: dict, **kwargs) -> bytes:
    """A zip archive of ``{name or ZipInfo: data}`` (a repeated name is written twice)."""
    buf = io.BytesIO()
    with warnings.catch_warnings(), zipfile.ZipFile(buf, "w", **kwargs) as z:
        warnings.simplefilter("ignore", UserWarning)  # "Duplicate name": wanted here
        for name, data in members.items():
            z.writestr(name, data)
    return buf.getvalue()


def _snapshot(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            if p.is_file() else "dir" for p in sorted(folder.rglob("*"))}


@dataclass
class Case:
    """One command-line case: the files it writes, the command, what the message must name."""

    id: str
    argv: list[str]
    needles: tuple[str, ...]
    files: Callable[[Path, dict], None] = field(default=lambda d, b: None)
    marks: tuple = ()


def _param(case: Case):
    return pytest.param(case, id=case.id, marks=case.marks)


def run_case(case: Case, folder: Path, base: dict, capsys) -> str:
    case.files(folder, base)
    before = _snapshot(folder)
    argv = [a.replace("{d}", str(folder)) for a in case.argv]
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 2, f"exit {code}; stdout: {out[-500:]!r}; stderr: {err[-500:]!r}"
    assert "Traceback" not in err and "Traceback" not in out
    assert "error:" in err, err
    for needle in case.needles:
        needle = needle.replace("{d}", str(folder))
        assert needle in err, f"{needle!r} not in: {err}"
    assert _snapshot(folder) == before, "a file was written, changed or removed"
    return err


# --------------------------------------------------------------------------- BVH

def _bvh_lines(base) -> list[str]:
    return base["run.bvh"].decode().split("\n")


def _motion_at(lines: list[str]) -> int:
    return lines.index("MOTION")


def bvh(id: str, mutate, *needles: str, marks=(), args=("--height", "1.75"), name="run.bvh"):
    """A case: the good BVH changed by ``mutate(lines) -> lines or bytes``, through ``strides``."""
    def files(d: Path, b: dict) -> None:
        out = mutate(_bvh_lines(b))
        (d / name).write_bytes(out if isinstance(out, bytes) else "\n".join(out).encode())
    return Case(f"bvh-{id}", ["strides", f"{{d}}/{name}", *args], (name, *needles), files, marks)


def _set(index_of, text):
    """Replace the line found by ``index_of(lines)`` with ``text``."""
    def mutate(lines):
        lines = list(lines)
        lines[index_of(lines)] = text
        return lines
    return mutate


def _frames(lines):
    return _motion_at(lines) + 1


def _frame_time(lines):
    return _motion_at(lines) + 2


def _first_frame(lines):
    return _motion_at(lines) + 3


def _cell(row, col: int, value: str, sep: str | None = None):
    """Line ``row`` (an index, or a function of the lines) with cell ``col`` set to ``value``."""
    def mutate(lines):
        lines = list(lines)
        i = row(lines) if callable(row) else row
        cells = lines[i].split(sep)
        cells[col] = value
        lines[i] = (sep or " ").join(cells)
        return lines
    return mutate


def _nested(depth: int):
    def mutate(lines):
        head = ["HIERARCHY", "ROOT Pelvis", "{", "OFFSET 0 0 0",
                "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"]
        for k in range(depth):
            head += [f"JOINT J{k}", "{", "OFFSET 0 1 0", "CHANNELS 3 Zrotation Xrotation Yrotation"]
        head += ["End Site", "{", "OFFSET 0 1 0", "}"] + ["}"] * (depth + 1)
        values = " ".join(["0"] * (6 + 3 * depth))
        return head + ["MOTION", "Frames: 2", "Frame Time: 0.01", values, values]
    return mutate


BVH_CASES = [
    bvh("empty", lambda lines: b"", "expected"),
    bvh("blank", lambda lines: ["", "   ", ""], "expected"),
    bvh("nul-byte", lambda lines: b"HIERARCHY\x00\nROOT", "NUL byte"),
    bvh("binary", lambda lines: bytes(range(256)) * 4, "NUL byte"),
    bvh("no-hierarchy", lambda lines: ["HIERARCHYX"] + lines[1:], "line 1", "HIERARCHYX"),
    bvh("text-file", lambda lines: ["hello world", "this is not a bvh"], "line 1", "hello"),
    bvh("root-without-name", _set(lambda ls: 1, "ROOT"), "line 2", "without a name"),
    bvh("no-brace", _set(lambda ls: 2, "OFFSET 0 0 0"), "line 3"),
    bvh("offset-two-numbers", _set(lambda ls: 3, "\tOFFSET 0.0 0.0"), "line"),
    bvh("offset-text", _set(lambda ls: 3, "\tOFFSET 0.0 abc 0.0"), "abc", "line 4"),
    bvh("offset-nan", _set(lambda ls: 3, "\tOFFSET 0.0 nan 0.0"), "nan", "line 4"),
    bvh("offset-inf", _set(lambda ls: 3, "\tOFFSET inf 0 0"), "inf", "line 4"),
    bvh("channels-count-7", _set(lambda ls: 4, "\tCHANNELS 7 Xposition Yposition Zposition "
                                 "Zrotation Xrotation Yrotation"), "line"),
    bvh("channels-negative", _set(lambda ls: 4, "\tCHANNELS -1"), "-1", "line 5"),
    bvh("channels-text", _set(lambda ls: 4, "\tCHANNELS six Xposition"), "six", "line 5"),
    bvh("channels-huge", _set(lambda ls: 4, "\tCHANNELS 99999999 Xposition"), "line"),
    bvh("channel-unknown", _set(lambda ls: 4, "\tCHANNELS 6 Xposition Yposition Zposition "
                                "Zrotation Xrotation Wrotation"), "Wrotation", "line 5"),
    bvh("channel-twice", _set(lambda ls: 4, "\tCHANNELS 6 Xposition Xposition Zposition "
                              "Zrotation Xrotation Yrotation"), "Xposition", "line 5"),
    bvh("joint-without-name", _set(lambda ls: 5, "\tJOINT"), "line 6", "without a name"),
    bvh("missing-close-brace", lambda ls: ls[:_motion_at(ls) - 1] + ls[_motion_at(ls):],
        "line"),
    bvh("extra-close-brace", lambda ls: ls[:_motion_at(ls)] + ["}"] + ls[_motion_at(ls):],
        "line"),
    bvh("no-motion", lambda ls: ls[:_motion_at(ls)], "MOTION"),
    bvh("motion-extra-word", _set(_motion_at, "MOTION now"), "'now'"),
    bvh("frames-missing", lambda ls: ls[:_frames(ls)] + ls[_frames(ls) + 1:], "Frames:"),
    bvh("frames-text", _set(_frames, "Frames: many"), "many", "Frames"),
    bvh("frames-negative", _set(_frames, "Frames: -5"), "-5", "Frames"),
    bvh("frames-zero", _set(_frames, "Frames: 0"), "Frames: 0"),
    bvh("frames-float", _set(_frames, "Frames: 1e9"), "1e9"),
    bvh("frames-too-many", _set(_frames, "Frames: 999999999"), "999999999", "at most 100000 frames"),
    bvh("frames-too-few", _set(_frames, "Frames: 10"), "Frames: 10"),
    bvh("frame-time-missing", lambda ls: ls[:_frame_time(ls)] + ls[_frame_time(ls) + 1:],
        "Frame Time"),
    bvh("frame-time-text", _set(_frame_time, "Frame Time: fast"), "fast", "Frame Time"),
    bvh("frame-time-zero", _set(_frame_time, "Frame Time: 0"), "Frame Time: 0"),
    bvh("frame-time-negative", _set(_frame_time, "Frame Time: -0.01"), "-0.01"),
    bvh("frame-time-nan", _set(_frame_time, "Frame Time: nan"), "nan"),
    bvh("frame-time-inf", _set(_frame_time, "Frame Time: inf"), "inf"),
    bvh("frame-time-tiny", _set(_frame_time, "Frame Time: 1e-300"), "1e-300", "line 139"),
    bvh("frame-time-huge", _set(_frame_time, "Frame Time: 1e6"), "Frame Time: 1e+06",
        "line 139"),
    bvh("frame-time-ms", _set(_frame_time, "Frame Time: 10"), "Frame Time: 10",
        "milliseconds"),
    bvh("frame-short", lambda ls: _set(_first_frame, " ".join(ls[_first_frame(ls)].split()[:-1]))(
        ls), "71 values", "expected 72"),
    bvh("frame-long", lambda ls: _set(_first_frame, ls[_first_frame(ls)] + " 0.0")(ls),
        "73 values", "expected 72"),
    bvh("frame-text", _cell(_first_frame, 10, "abc"), "abc", "column 11"),
    bvh("frame-nan", _cell(_first_frame, 5, "nan"), "nan", "column 6"),
    bvh("frame-inf", _cell(_first_frame, 0, "-inf"), "inf", "column 1"),
    bvh("frame-overflow", _cell(_first_frame, 3, "1e400"), "column 4"),
    bvh("frame-comma-decimal", _cell(_first_frame, 7, "0,5"), "0,5", "column 8"),
    bvh("truncated-lines", lambda ls: ls[:-100], "truncated"),
    bvh("truncated-mid-line", lambda ls: ls[:-2] + [ls[-2][: len(ls[-2]) // 2]], "values",
        "expected 72"),
    bvh("one-frame", lambda ls: ls[:_frames(ls)] + ["Frames: 1"] + ls[_frame_time(ls):
                                                                     _first_frame(ls) + 1],
        "1 frames"),
    bvh("ten-frames", lambda ls: ls[:_frames(ls)] + ["Frames: 10"] + ls[_frame_time(ls):
                                                                       _first_frame(ls) + 10],
        "too short"),
    bvh("standing-still", lambda ls: ls[:_first_frame(ls)] + [ls[_first_frame(ls)]] * (
        len(ls) - _first_frame(ls) - 1) + [""], "run.bvh"),
    bvh("huge-values", lambda ls: ls[:_first_frame(ls)] + [" ".join(["1e300"] * 72)] * (
        len(ls) - _first_frame(ls) - 1) + [""], "1e+300", "line 140, column 1"),
    bvh("metres-not-cm", lambda ls: ls, "length_unit", args=("--length-unit", "m")),
    bvh("mm-unit-on-cm", lambda ls: ls, "length_unit", args=("--length-unit", "mm")),
    bvh("no-known-joints", lambda ls: [line.replace("JOINT ", "JOINT Bone_") for line in ls],
        "found 0 right and 0 left foot strike"),
    bvh("nested-5000", _nested(5000), "run.bvh"),
    Case("bvh-missing", ["strides", "{d}/missing.bvh"], ("missing.bvh", "not found")),
    Case("bvh-folder", ["strides", "{d}/folder.bvh"], ("folder.bvh", "not found"),
         lambda d, b: (d / "folder.bvh").mkdir()),
    Case("bvh-wrong-extension", ["strides", "{d}/run.txt"], ("run.txt", "'.txt'"),
         lambda d, b: (d / "run.txt").write_bytes(b["run.bvh"])),
]


# --------------------------------------------------------------------------- .mot

def mot(id: str, mutate, *needles: str, marks=()):
    """A case: the good .mot's lines changed by ``mutate``, through ``strides``."""
    def files(d: Path, b: dict) -> None:
        out = mutate(b["trial.mot"].decode().split("\n"))
        (d / "trial.mot").write_bytes(out if isinstance(out, bytes) else "\n".join(out).encode())
    return Case(f"mot-{id}", ["strides", "{d}/trial.mot", "--height", "1.75"],
                ("trial.mot", *needles), files, marks)


def _mot_cell(k, col, value):  # data row k: file line k + 7 (5 header lines, the labels)
    return _cell(6 + k, col, value, "\t")


def real_mot(id: str, columns, *needles: str):
    """A case on a real Hamner trial: ``columns(labels, table) -> (labels, table)``."""
    def files(d: Path, b: dict) -> None:
        if b.get("hamner.mot") is None:
            pytest.skip("needs the Hamner & Delp (2013) data in ../shared/datasets")
        lines = b["hamner.mot"].decode().splitlines()
        end = next(i for i, x in enumerate(lines) if x.strip().lower() == "endheader")
        labels = lines[end + 1].split()
        table = np.array([x.split() for x in lines[end + 2:] if x.strip()], dtype=float)
        labels, table = columns(labels, table)
        body = ["\t".join(labels)] + ["\t".join(f"{v:.6g}" for v in row) for row in table]
        (d / "trial.mot").write_text("\n".join(lines[:end + 1] + body) + "\n")
    return Case(f"mot-{id}", ["strides", "{d}/trial.mot", "--height", "1.8", "--speed", "2.0"],
                ("trial.mot", *needles), files)


def _radians(labels, table):
    table = table.copy()
    for j, name in enumerate(labels):
        if name != "time" and name not in ("pelvis_tx", "pelvis_ty", "pelvis_tz"):
            table[:, j] = np.radians(table[:, j])
    return labels, table


def _no_legs(labels, table):
    keep = [j for j, n in enumerate(labels) if n == "time" or n.startswith(("pelvis", "lumbar"))]
    return [labels[j] for j in keep], table[:, keep]


MOT_CASES = [
    real_mot("radians-labelled-degrees", _radians, "radians labelled as degrees"),
    real_mot("time-in-ms", lambda labels, t: (labels, t * np.r_[1000.0, np.ones(t.shape[1] - 1)]),
             "time step 10 s", "milliseconds"),
    real_mot("no-leg-coordinates", _no_legs, "no leg coordinate(s)", "hip_flexion_r"),
    mot("empty", lambda ls: b"", "endheader"),
    mot("binary", lambda ls: b"\xff\xfe\x00\x01" * 100, "not a text file"),
    mot("no-endheader", lambda ls: [x for x in ls if x != "endheader"], "endheader"),
    mot("header-only", lambda ls: ls[:5], "column labels"),
    mot("labels-only", lambda ls: ls[:6], "0 data row"),
    mot("one-row", lambda ls: ls[:7], "1 data row"),
    mot("first-label-not-time", _set(lambda ls: 5, "frame\tpelvis_tilt\thip_flexion_r\t"
                                     "hip_adduction_l\tknee_angle_r\tpelvis_ty\tlumbar_extension"),
        "'frame'", "line 6"),
    mot("duplicate-label", _set(lambda ls: 5, "time\tpelvis_tilt\tpelvis_tilt\thip_adduction_l\t"
                                "knee_angle_r\tpelvis_ty\tlumbar_extension"), "pelvis_tilt",
        "line 6"),
    mot("row-short", lambda ls: _set(lambda x: 10, "\t".join(ls[10].split("\t")[:-1]))(ls),
        "10 values", "line 11"),
    mot("row-long", lambda ls: _set(lambda x: 12, ls[12] + "\t1.0")(ls), "12 values", "line 13"),
    mot("cell-text", _mot_cell(3, 2, "abc"), "'abc'", "hip_flexion_r", "line 10"),
    mot("cell-nan", _mot_cell(4, 4, "nan"), "'nan'", "knee_angle_r", "line 11"),
    mot("cell-inf", _mot_cell(5, 1, "inf"), "'inf'", "line 12"),
    mot("cell-comma", _mot_cell(6, 3, "4,0"), "'4,0'", "line 13"),
    mot("time-text", _mot_cell(2, 0, "t"), "'t'", "line 9"),
    mot("time-decreasing", lambda ls: ls[:6] + ls[6:66][::-1] + ls[66:], "increasing"),
    mot("time-repeated", _mot_cell(10, 0, "0.09"), "time step", "line 17"),
    mot("time-jump", _mot_cell(30, 0, "0.5"), "time step", "line 37"),
    mot("nrows-more", _set(lambda ls: 1, "nRows=600"), "nRows=600", "truncated"),
    mot("in-degrees-maybe", _set(lambda ls: 3, "inDegrees=maybe"), "'maybe'"),
    mot("no-known-columns", lambda ls: ls[:5] + ["time\tfoo\tbar"] + [
        f"{i * 0.01:g}\t1\t2" for i in range(60)], "foo"),
    mot("short-trial", lambda ls: ls, "too short"),
    Case("mot-missing", ["strides", "{d}/nothing.mot"], ("nothing.mot", "not found")),
    mot("crlf-and-bad-cell", lambda ls: "\r\n".join(_mot_cell(1, 1, "x")(ls)).encode(),
        "'x'", "line 8"),
    mot("blank-lines-then-bad", lambda ls: ls[:8] + ["", "", ""] + _mot_cell(2, 1, "oops")(ls)[8:],
        "'oops'", "line 12"),
    mot("latin1", lambda ls: ("\n".join(ls) + "caf\xe9").encode("latin-1"), "not a text file"),
    mot("huge-values", lambda ls: ls[:6] + ["\t".join([f"{i * 0.01:g}"] + ["1e300"] * 6)
                                            for i in range(60)], "trial.mot"),
    # issue 25: rows missing in the middle are a gap (where), not "truncated"
    mot("gap-in-the-middle", lambda ls: ls[:26] + ls[46:], "nRows=60", "a gap between t=0.19 "
        "and t=0.4 s", "line 26 to line 27", "about 20 rows"),
    real_mot("gap-of-60-rows", lambda labels, t: (labels, np.delete(t, range(200, 260), 0)),
             "nRows=", "a gap between", "about 60 rows"),
    dataclasses.replace(real_mot("height-the-legs-do-not-fit", lambda labels, t: (labels, t),
                                 "1.2 m skeleton", "legs fit a body of about 1.8"),
                        argv=["strides", "{d}/trial.mot", "--height", "1.2"]),
]


# --------------------------------------------------------------------------- angle tables

def table(id: str, mutate, *needles: str, name: str = "strides.csv", marks=()):
    """A case: the good stride table changed by ``mutate``, through ``cycles`` on a cohort."""
    def files(d: Path, b: dict) -> None:
        out = mutate(b["strides.csv"].decode().split("\n"))
        (d / name).write_bytes(out if isinstance(out, bytes) else "\n".join(out).encode())
        (d / "cohort.csv").write_bytes(b["table_cohort.csv"].replace(b"strides.csv",
                                                                     name.encode()))
    return Case(f"table-{id}", ["cycles", "{d}/cohort.csv", "-o", "{d}/out.csv"],
                (name, *needles), files, marks)


def _tcell(k, col, value):  # row k of the stride table: file line k + 2
    return _cell(1 + k, col, value, ",")


def _bmc(rows=101, strides=2, mutate=None):
    def make(lines):
        cols = {"Time": np.arange(rows) * 100.0 / (rows - 1)}
        for k in range(1, strides + 1):
            for joint, z in (("Hip", 20.0), ("Knee", -30.0), ("Ankle", 5.0)):
                cols[f"{joint}_Z_{k}"] = z + np.sin(np.arange(rows) / 10)
                cols[f"{joint}_X_{k}"] = np.zeros(rows)
                cols[f"{joint}_Y_{k}"] = np.zeros(rows)
        df = pd.DataFrame(cols)
        if mutate:
            df = mutate(df)
        return df.to_csv(sep="\t", index=False).encode()
    return make


TABLE_CASES = [
    table("empty", lambda ls: b"", "empty"),
    table("header-only", lambda ls: ls[:1], "no data rows"),
    table("no-stride-column", lambda ls: [",".join(x.split(",")[1:]) for x in ls], "layout"),
    table("unknown-variable", lambda ls: [ls[0].replace("RightLowerLeg.z", "Knee")] + ls[1:],
          "'Knee'"),
    table("duplicate-column", lambda ls: [ls[0].replace("RightLowerLeg.z", "RightUpperLeg.z")]
          + ls[1:], "RightUpperLeg.z", "more than once"),
    table("cell-text", _tcell(4, 3, "abc"), "'abc'", "line 6"),
    table("cell-empty", _tcell(7, 4, ""), "line 9", "RightLowerLeg.z"),
    table("cell-nan", _tcell(9, 3, "nan"), "line 11"),
    table("cell-inf", _tcell(2, 4, "inf"), "line 4"),
    table("sample-out-of-order", _tcell(3, 1, "7"), "stride 0", "line 2"),
    table("stride-shorter", lambda ls: ls[:25] + ls[26:], "stride 1", "samples"),
    table("duration-negative", _tcell(0, 2, "-0.7"), "-0.7", "line 2"),
    table("duration-ms", _tcell(0, 2, "720"), "720", "milliseconds"),
    table("duration-huge", _tcell(0, 2, "1e9"), "1e+09", "line 2"),
    table("extra-cells", lambda ls: _set(lambda x: 5, ls[5] + ",1,2")(ls), "line 6", "cells"),
    table("unterminated-quote", lambda ls: _set(lambda x: 5, '"' + ls[5])(ls), "line"),
    table("blank-lines-then-bad", lambda ls: ls[:3] + ["", ""] + _tcell(4, 3, "bad")(ls)[3:],
          "'bad'", "line 8"),
    table("quoted-multiline-then-bad", lambda ls: [ls[0]] + ['"0\n",0,0.72,0,-40'] +
          _tcell(3, 3, "bad")(ls)[2:], "'bad'", "line 6"),
    table("nul", lambda ls: b"stride,sample\x00", "NUL byte"),
    table("knee-hyperextended", lambda ls: _tcell(45, 4, "-170")(_tcell(25, 4, "-170")(
        _tcell(5, 4, "-170")(ls))), "range of motion", "-170"),
    table("bmc-time-decreasing", _bmc(mutate=lambda df: df.assign(Time=df.Time[::-1].values)),
          "'Time'", name="r_angs.txt"),
    table("bmc-time-range", _bmc(mutate=lambda df: df.assign(Time=df.Time / 2)), "'Time' runs",
          name="r_angs.txt"),
    table("bmc-missing-knee", _bmc(mutate=lambda df: df.drop(columns=["Knee_Y_2"])),
          "Knee_Y_2", name="r_angs.txt"),
    table("bmc-cell-text", _bmc(mutate=lambda df: df.astype(object).where(
        ~((df.index == 17).reshape(-1, 1) & (df.columns == "Hip_Z_1")), "x")), "'x'", "line 19",
          name="r_angs.txt"),
    table("bmc-unexpected-column", _bmc(mutate=lambda df: df.assign(Pelvis_Z_1=0.0)),
          "Pelvis_Z_1", name="r_angs.txt"),
    table("bmc-two-rows", _bmc(rows=2), ">= 3 rows", name="r_angs.txt"),
    table("bmc-uneven-time", _bmc(mutate=lambda df: df.assign(
        Time=np.r_[0, np.sort(np.random.default_rng(0).uniform(0, 100, 99)), 100])),
          "equally spaced", name="r_angs.txt"),
    table("bmc-knee-hyperextended", _bmc(mutate=lambda df: df.assign(
        Knee_Z_1=-200.0, Knee_Z_2=-200.0)), "range of motion", name="r_angs.txt"),
    table("unknown-layout", lambda ls: ["a,b,c", "1,2,3"], "unknown table layout"),
    table("tsv-as-csv", lambda ls: [x.replace(",", "\t") for x in ls], "layout"),
]


# --------------------------------------------------------------------------- cohort CSVs

COHORT_HEADER = "subject,trial,file,sex,age,height_m,weight_kg,speed_m_s"
GOOD_ROW = "S01,t1,run.bvh,F,30,1.75,65,3.0"


def cohort(id: str, rows, *needles: str, header: str = COHORT_HEADER, extra=None, args=(),
           raw: bytes | None = None, marks=()):
    """A case: a cohort CSV (``header`` + ``rows``) beside the good BVH, through ``cycles``."""
    def files(d: Path, b: dict) -> None:
        (d / "run.bvh").write_bytes(b["run.bvh"])
        (d / "run2.bvh").write_bytes(b["run.bvh"])  # a second row's own trial
        text = raw if raw is not None else ("\n".join([header, *rows]) + "\n").encode()
        (d / "cohort.csv").write_bytes(text)
        if extra:
            extra(d, b)
    return Case(f"cohort-{id}", ["cycles", "{d}/cohort.csv", "-o", "{d}/out.csv", *args],
                ("cohort.csv", *needles), files, marks)


def _row(**cells) -> str:
    values = dict(zip(COHORT_HEADER.split(","), GOOD_ROW.split(",")))
    values.update(cells)
    return ",".join(values[c] for c in COHORT_HEADER.split(","))


COHORT_CASES = [
    cohort("empty", [], "empty", raw=b""),
    cohort("header-only", [], "no rows"),
    cohort("binary", [], "NUL byte", raw=b"\x00\x01\x02"),
    cohort("missing-columns", ["S01,t1,run.bvh"], "missing: sex, age",
           header="subject,trial,file"),
    cohort("duplicate-column", [GOOD_ROW + ",F"], "each column name once",
           header=COHORT_HEADER + ",sex"),
    cohort("extra-cells", [GOOD_ROW + ",oops"], "line 2", "9 cells"),
    cohort("unterminated-quote", ['S01,"t1,run.bvh,F,30,1.75,65,3.0'], "line 2", "parse"),
    *[cohort(f"{col}-{label}", [_row(**{col: value})], "row 2", repr(value)[1:-1] if value
             else col, f"'{col}'")
      for col, cases in {
          "age": {"text": "thirty", "negative": "-1", "200": "200", "nan": "nan", "inf": "inf"},
          "height_m": {"cm": "175", "mm": "1750", "zero": "0", "negative": "-1.7",
                       "text": "tall", "empty": "", "huge": "1e300"},
          "weight_kg": {"grams": "65000", "zero": "0", "text": "heavy", "empty": "",
                        "negative": "-65"},
          "speed_m_s": {"kmh": "15", "negative": "-2", "zero": "0", "text": "quick",
                        "inf": "inf"},
          "sex": {"x": "X", "number": "1", "empty": "", "formula": "=1+1"},
          "subject": {"empty": ""}, "trial": {"empty": ""}, "file": {"empty": ""},
      }.items() for label, value in cases.items()],
    cohort("duplicate-trial", [GOOD_ROW, GOOD_ROW], "row 3", "S01/t1", "line 2"),
    cohort("age-partly-empty", [GOOD_ROW, _row(trial="t2", file="run2.bvh", age="")], "row 3",
           "'age'",
           "whole column"),
    cohort("file-missing", [_row(file="nope.bvh")], "row 2", "nope.bvh", "existing file"),
    cohort("file-wrong-type", [_row(file="notes.docx")], "row 2", "notes.docx", ".bvh"),
    cohort("file-absolute-missing", [_row(file="/nonexistent/x.bvh")], "row 2",
           "/nonexistent/x.bvh"),
    cohort("file-is-folder", [_row(file="sub.bvh")], "row 2", "sub.bvh",
           extra=lambda d, b: (d / "sub.bvh").mkdir()),
    cohort("file-name-too-long", [_row(file="x" * 5000 + ".bvh")], "row 2", "xxxx"),
    cohort("blank-lines-then-bad", ["", "", GOOD_ROW.replace("t1", "t0"), "",
                                    _row(trial="t2", file="run2.bvh", height_m="175")],
           "row 6", "'175'"),
    cohort("quoted-multiline-then-bad", ['S01,"first\nline",run.bvh,F,30,1.75,65,3.0',
                                         _row(trial="t2", file="run2.bvh", age="old")],
           "row 4", "'old'"),
    cohort("bom-then-bad", [], "row 2", "'X'",
           raw=("\ufeff" + COHORT_HEADER + "\n" + _row(sex="X") + "\n").encode()),
    cohort("crlf-then-bad", [], "row 3", "'abc'",
           raw=(COHORT_HEADER + "\r\n" + GOOD_ROW + "\r\n"
                + _row(trial="t2", file="run2.bvh", age="abc") + "\r\n").encode()),
    cohort("many-problems", [_row(age="x"), _row(trial="t2", file="run2.bvh", sex="Q"),
                             _row(trial="t3", file="none.bvh")], "3 problem(s)", "row 2",
           "row 3", "row 4"),
    cohort("static-missing", [_row() + ",none.bvh"], "row 2", "none.bvh", "static_file",
           header=COHORT_HEADER + ",static_file"),
    cohort("confine-dotdot", [_row(file="../outside.bvh")], "row 2", "../outside.bvh",
           "inside the cohort table's folder", args=("--confine",),
           extra=lambda d, b: None),
    cohort("confine-absolute", [_row(file="/etc/passwd.bvh")], "row 2", "/etc/passwd.bvh",
           "inside", args=("--confine",)),
    cohort("confine-symlink", [_row(file="link.bvh")], "row 2", "link.bvh", "inside",
           args=("--confine",), extra=lambda d, b: (d / "link.bvh").symlink_to(
               d.parent / "elsewhere.bvh")),
    cohort("only-trial-broken", [_row(file="bad.bvh")], "no trial kept", "bad.bvh",
           extra=lambda d, b: (d / "bad.bvh").write_text("HIERARCHY\nROOT Pelvis\n{\n")),
    cohort("only-trial-table-bad", [_row(file="t.csv")], "no trial kept", "t.csv",
           extra=lambda d, b: (d / "t.csv").write_text("stride,sample,Head.z\n0,0,x\n")),
    Case("cohort-missing", ["cycles", "{d}/nope.csv", "-o", "{d}/out.csv"],
         ("nope.csv", "not found")),
    # issue 25: inconsistent data, named
    *[cohort(f"subject-{col}-differs", [GOOD_ROW, _row(trial="t2", file="run2.bvh", **{col: v})],
             "row 3", f"one {col} for subject 'S01'", *shown)
      for col, v, shown in (("sex", "M", ("F on row 2", "M on row 3")),
                            ("age", "70", ("30 years on row 2", "70 years on row 3")),
                            ("height_m", "1.20", ("1.75 m on row 2", "1.2 m on row 3")),
                            ("weight_kg", "95", ("within 3 kg", "95 kg on row 3")))],
    cohort("file-twice-two-subjects", [GOOD_ROW, _row(subject="S02", sex="M")], "row 3",
           "run.bvh", "row 2 names it too"),
    cohort("file-four-times", [_row(trial=f"t{k}") for k in range(4)], "3 problem(s)",
           "row 3", "row 4", "row 5", "row 2 names it too"),
    cohort("file-twice-through-dot", [GOOD_ROW, _row(trial="t2", file="./run.bvh")], "row 3",
           "./run.bvh", "row 2 names it too"),
    cohort("file-twice-through-symlink", [GOOD_ROW, _row(trial="t2", file="link.bvh")],
           "row 3", "link.bvh", "row 2 names it too",
           extra=lambda d, b: (d / "link.bvh").symlink_to(d / "run.bvh")),
    cohort("subject-bidi", [_row(subject="S\u202e10S")], "row 2", "U+202E", "'subject'"),
    cohort("file-bidi", [_row(file="run\u202ehvb.bvh")], "row 2", "U+202E", "'file'"),
    cohort("subject-latin1", [], "line 2", "not UTF-8", "0xe9",
           raw=(COHORT_HEADER + "\n").encode() + "S\xe9b,t1,run.bvh,F,30,1.75,65,3.0\n".encode(
               "latin-1")),
    cohort("speed-twice-the-motion", [_row(speed_m_s="6.0")], "no trial kept", "row 2 (S01 t1)",
           "speed_m_s 6", "runs at 3.0", "within 30 %"),
    cohort("height-vs-skeleton", [_row(height_m="1.20")], "no trial kept", "row 2 (S01 t1)",
           "height_m 1.2", "1.75 m tall", "within 20 %"),
]


# --------------------------------------------------------------------------- observation tables

def obs_case(id: str, mutate, *needles: str, marks=()):
    """A case: the good observations table (a DataFrame of str) changed, through ``fit``."""
    def files(d: Path, b: dict) -> None:
        df = pd.read_csv(io.BytesIO(b["obs.csv"]), dtype=str, keep_default_na=False)
        out = mutate(df)
        (d / "obs.csv").write_bytes(out if isinstance(out, bytes)
                                    else out.to_csv(index=False).encode())
    return Case(f"obs-{id}", ["fit", "{d}/obs.csv", "-o", "{d}/m.npz", "--pa-iterations", "5"],
                ("obs.csv", *needles), files, marks)


def _ocell(row: int, col: str, value: str):
    def mutate(df):
        df = df.copy()
        df.loc[row, col] = value
        return df
    return mutate


OBS_CASES = [
    obs_case("only-first-and-last-sample", lambda df: df[[c for c in df.columns if "@" not in c
                                                          or c.endswith(("@0", "@15"))]],
             "missing @1", "nothing is filled in"),
    obs_case("one-sample-missing", lambda df: df.drop(columns=["Head.z@7"]), "Head.z",
             "missing @7"),
    obs_case("height-cm", _ocell(3, "height_m", "175"), "row 5", "'175'", "centimetres"),
    obs_case("weight-grams", _ocell(0, "weight_kg", "70000"), "row 2", "grams"),
    obs_case("speed-kmh", _ocell(1, "speed_m_s", "14"), "row 3", "km/h"),
    obs_case("age-negative", _ocell(2, "age", "-3"), "row 4", "'-3'"),
    obs_case("stride-ms", _ocell(4, "stride_duration_s", "700"), "row 6", "milliseconds"),
    obs_case("sex-x", _ocell(5, "sex", "X"), "row 7", "'X'"),
    obs_case("subject-empty", _ocell(6, "subject", ""), "row 8", "subject"),
    obs_case("height-empty", _ocell(7, "height_m", ""), "row 9", "height_m"),
    obs_case("height-text", _ocell(8, "height_m", "tall"), "row 10", "'tall'"),
    obs_case("value-text", _ocell(2, "Pelvis.z@3", "abc"), "row 4", "'abc'", "Pelvis.z@3"),
    obs_case("value-empty", _ocell(9, "RightFoot.x@0", ""), "row 11", "RightFoot.x@0"),
    obs_case("value-inf", _ocell(1, "L5.z@2", "inf"), "row 3", "L5.z@2"),
    obs_case("value-nan", _ocell(0, "L5.z@2", "nan"), "row 2", "L5.z@2"),
    obs_case("value-huge", _ocell(3, "Neck.x@1", "1e300"), "row 5", "Neck.x@1", "1e+300"),
    obs_case("unknown-variable", lambda df: df.rename(columns={"Head.z@0": "Tail.z@0"}),
             "'Tail.z@0'"),
    obs_case("sample-not-number", lambda df: df.rename(columns={"Head.z@0": "Head.z@zero"}),
             "'Head.z@zero'"),
    obs_case("sample-huge", lambda df: df.assign(**{"Head.z@100000000": "0"}), "@100000000",
             "N = 100000001"),
    obs_case("sample-negative", lambda df: df.rename(columns={"Head.z@0": "Head.z@-1"}),
             "'Head.z@-1'"),
    obs_case("samples-too-few", lambda df: df[[c for c in df.columns if "@" not in c or
                                               c.split("@")[1] in ("0", "1")]], "N = 2"),
    obs_case("duplicate-column", lambda df: df.rename(columns={"Head.z@1": "Head.z@0"}),
             "Head.z@0", "more than once"),
    obs_case("missing-meta", lambda df: df.drop(columns=["stride_duration_s", "weight_kg"]),
             "weight_kg", "missing metadata"),
    obs_case("no-rows", lambda df: df.iloc[:0], "no observations"),
    obs_case("blank-lines-then-bad", lambda df: (lambda text: (
        "\n".join(text.split("\n")[:3] + ["", "", ""] + text.split("\n")[3:])).encode())(
        _ocell(4, "age", "old")(df).to_csv(index=False)), "row 9", "'old'"),
    obs_case("quoted-multiline-then-bad", lambda df: _ocell(5, "sex", "Q")(
        _ocell(0, "trial", "a\nb")(df)), "row 8", "'Q'"),
    obs_case("nul", lambda df: b"subject,trial\x00", "NUL byte"),
    obs_case("one-observation", lambda df: df.iloc[:1], "at least 2 observations; got 1"),
    obs_case("constant-rows", lambda df: pd.concat([df.iloc[:1]] * 6, ignore_index=True).assign(
        subject=[f"S{i}" for i in range(6)]), "p=0"),
]


# --------------------------------------------------------------------------- model files

def _npz(arrays: dict) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _model_arrays(b: dict) -> dict:
    with np.load(io.BytesIO(b["model.npz"]), allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def model(id: str, mutate, *needles: str, marks=()):
    """A case: the good model file changed by ``mutate(arrays, meta) -> bytes or None``."""
    def files(d: Path, b: dict) -> None:
        arrays = _model_arrays(b)
        meta = json.loads(str(arrays["meta"]))
        out = mutate(arrays, meta)
        if out is None:
            arrays["meta"] = np.array(json.dumps(meta))
            out = _npz(arrays)
        (d / "m.npz").write_bytes(out)
    return Case(f"model-{id}", ["generate", "--model", "{d}/m.npz", "--age", "30", "--sex", "F",
                                "--height", "1.75", "--weight", "65", "--speed", "3.5", "-o",
                                "{d}/run.bvh"], ("m.npz", *needles), files, marks)


def _meta(**changes):
    def mutate(arrays, meta):
        for key, value in changes.items():
            target = meta
            *path, last = key.split("__")
            for part in path:
                target = target[part]
            if value is _DELETE:
                del target[last]
            else:
                target[last] = value
    return mutate


_DELETE = object()


def _raw_member(name: str, header: dict, data: bytes = b"") -> Callable:
    """Add (or replace) a member with a hand-written npy header (never read as a whole)."""
    def mutate(arrays, meta):
        arrays["meta"] = np.array(json.dumps(meta))
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w") as z:
            for k, v in arrays.items():
                if k == name:
                    continue
                member = io.BytesIO()
                np.lib.format.write_array(member, np.asarray(v), allow_pickle=False)
                z.writestr(f"{k}.npy", member.getvalue())
            member = io.BytesIO()
            np.lib.format.write_array_header_1_0(member, header)
            z.writestr(f"{name}.npy", member.getvalue() + data)
        return buf.getvalue()
    return mutate


def _array(name: str, value):
    def mutate(arrays, meta):
        arrays[name] = value(arrays[name]) if callable(value) else value
    return mutate


MODEL_CASES = [
    model("csv-as-model", lambda a, m: b"subject,trial\nS01,t1\n", "not a complete zip"),
    model("empty", lambda a, m: b"", "not a complete zip"),
    model("text", lambda a, m: b"hello", "not a complete zip"),
    model("pickle", lambda a, m: b"\x80\x04\x95" + b"\x00" * 40, "not a complete zip"),
    model("truncated", lambda a, m: _npz(a)[:5000], "not a complete zip"),
    model("zip-not-npz", lambda a, m: _zip({"x.txt": b"hi"}), "no 'meta' entry"),
    model("no-meta", lambda a, m: _npz({k: v for k, v in a.items() if k != "meta"}),
          "no 'meta' entry"),
    model("meta-not-text", lambda a, m: _npz({**a, "meta": np.zeros(3)}), "entry 'meta'"),
    model("meta-object", _raw_member("meta", {"descr": "|O", "fortran_order": False,
                                              "shape": ()}), "entry 'meta'"),
    model("meta-huge-header", _raw_member("meta", {"descr": "<U999999999",
                                                   "fortran_order": False, "shape": ()}),
          "entry 'meta'", "<U999999999"),
    model("meta-not-json", lambda a, m: _npz({**a, "meta": np.array("{not json")}),
          "damaged metadata"),
    model("meta-list", lambda a, m: _npz({**a, "meta": np.array("[1, 2]")}), "an object"),
    # issue 25: Python's JSON decoder recurses per level; the depth is refused before it
    model("meta-nested-200000-deep",
          lambda a, m: _npz({**a, "meta": np.array('{"a":' + "[" * 200000 + "]" * 200000 + "}")}),
          "200001 levels deep", "at most 32"),
    # brackets inside strings are text, not nesting: this fails the schema, not the depth bound
    model("meta-brackets-in-a-string",
          lambda a, m: _npz({**a, "meta": np.array('{"format": "' + "[" * 100 + '"}')}),
          "'" + "[" * 100),
    model("format-other", _meta(format="something"), "'something'"),
    model("version-minus-1", _meta(format_version=-1), "format_version = -1"),
    model("version-zero", _meta(format_version=0), "format_version = 0"),
    model("version-newer", _meta(format_version=99), "format_version 99", "upgrade"),
    model("version-string", _meta(format_version="1"), "format_version = '1'"),
    model("version-bool", _meta(format_version=True), "format_version = True"),
    model("version-float", _meta(format_version=1.5), "format_version = 1.5"),
    model("unknown-key", _meta(extra_key=1), "extra_key"),
    model("missing-key", _meta(notices=_DELETE), "notices"),
    model("parameters-list", _meta(parameters=[1, 2]), "parameters"),
    model("parameters-unknown", _meta(parameters__colour="red"), "colour"),
    model("n-components-text", _meta(parameters__n_components="many"), "n_components"),
    model("pa-iterations-huge", _meta(parameters__pa_iterations=10**9), "pa_iterations",
          "1000000000"),
    model("random-state-negative", _meta(parameters__random_state=-1), "random_state"),
    model("alpha-two", _meta(parameters__alpha=2.0), "alpha"),
    model("select-inputs-text", _meta(parameters__select_inputs="yes"), "select_inputs"),
    model("factor-unknown", _meta(factors=["age", "shoe_size"]), "shoe_size"),
    model("factor-twice", _meta(factors=["age", "age"]), "factors"),
    model("notices-not-list", _meta(notices="hello"), "notices"),
    model("input-ranges-text", _meta(input_ranges="wide"), "input_ranges"),
    model("input-range-reversed", _meta(input_ranges__age=[50, 20]), "input_ranges.age"),
    model("input-range-inf", _meta(input_ranges__height_m=[1.5, float("inf")]),
          "input_ranges.height_m"),
    model("variables-other", _meta(variables=["a", "b"]), "variable list"),
    model("n-samples-zero", _meta(n_samples=0), "n_samples = 0"),
    model("n-samples-huge", _meta(n_samples=10**6), "n_samples = 1000000"),
    model("duration-intercept-20", _meta(duration_intercept=20.0), "predicts strides",
          "duration_intercept 20"),
    model("duration-intercept-minus-20", _meta(duration_intercept=-20.0), "predicts strides"),
    model("duration-intercept-text", _meta(duration_intercept="x"), "duration_intercept"),
    model("duration-intercept-inf", _meta(duration_intercept=float("inf")),
          "duration_intercept"),
    model("duration-intercept-list", _meta(duration_intercept=[1]), "duration_intercept"),
    model("total-variance-negative", _meta(total_variance=-1.0), "total_variance"),
    model("parallel-text", _meta(parallel="yes"), "parallel"),
    model("V-header-huge", _raw_member("V", {"descr": "<f8", "fortran_order": False,
                                             "shape": (100000, 100000)}), "'V'"),
    model("V-shape-wrong", _array("V", lambda v: v[:, :10]), "'V'", "shape"),
    model("V-complex", _array("V", lambda v: v.astype(complex)), "'V'", "dtype"),
    model("V-object", _raw_member("V", {"descr": "|O", "fortran_order": False,
                                        "shape": (2, 1152)}), "'V'", "dtype"),
    model("w0-nan", _array("w0", lambda v: np.where(np.arange(v.size).reshape(v.shape) == 5,
                                                    np.nan, v)), "'w0'", "nan"),
    model("affine-inf", _array("affine_coef", lambda v: np.where(v == v.flat[0], np.inf, v)),
          "'affine_coef'", "inf"),
    model("affine-missing", lambda a, m: _npz({k: v for k, v in a.items()
                                               if k != "affine_coef"}), "'affine_coef'"),
    model("observed-none", _array("observed", lambda v: np.zeros_like(v)), "'observed'"),
    model("observed-float", _array("observed", lambda v: v.astype(float)), "'observed'"),
    model("data-truncated", _raw_member("x_mean", {"descr": "<f8", "fortran_order": False,
                                                   "shape": (4,)}, b"\x00" * 8), "'x_mean"),
    model("anova-terms-short", _meta(anova_terms=["gender"]), "anova_terms"),
    # issue 25: counts and factor lists the arrays contradict
    model("n-pls-components-negative", _array("n_pls_components", lambda v: np.full_like(v, -5)),
          "'n_pls_components' holds -5", "expected 0 to 4"),
    model("n-pls-components-huge", _array("n_pls_components",
                                          lambda v: np.full(v.shape, 2**64 - 1, np.uint64)),
          "holds 18446744073709551615", "expected 0 to 4"),
    model("factors-empty", _meta(factors=[]), "entry 'factors' lists []",
          "'affine_coef' uses age, height_m, weight_kg, speed_m_s too"),
    model("absurd-values", _array("affine_intercept", lambda v: v + 1e200), "absurd"),
    Case("model-missing", ["generate", "--model", "{d}/none.npz", "--age", "30", "--sex", "F",
                           "--height", "1.75", "--weight", "65", "--speed", "3.5", "-o",
                           "{d}/run.bvh"], ("none.npz", "not found")),
]


# --------------------------------------------------------------------------- command-line arguments

GEN = ["generate", "--model", "{d}/model.npz", "--age", "30", "--sex", "F", "--height", "1.75",
       "--weight", "65", "--speed", "3.5", "-o", "{d}/run.bvh"]


def _with(argv: list[str], flag: str, value: str) -> list[str]:
    argv = list(argv)
    if flag in argv:
        argv[argv.index(flag) + 1] = value
    else:
        argv += [flag, value]
    return argv


def _model_file(d: Path, b: dict) -> None:
    (d / "model.npz").write_bytes(b["model.npz"])


def _obs_file(d: Path, b: dict) -> None:
    (d / "obs.csv").write_bytes(b["obs.csv"])


def _cohort_files(d: Path, b: dict) -> None:
    (d / "run.bvh").write_bytes(b["run.bvh"])
    (d / "cohort.csv").write_bytes(b["cohort.csv"])


def _report_is_a_trial(d: Path, b: dict) -> None:
    _cohort_files(d, b)
    (d / "x_report.csv").write_bytes(b["strides.csv"])
    with open(d / "cohort.csv", "a") as fh:
        fh.write("S02,t2,x_report.csv,M,30,1.8,70,3.0\n")


def _two_tables(d: Path, b: dict) -> None:
    _obs_file(d, b)
    synthetic(n_subjects=3, speeds=(3.0,), n_samples=12).to_csv(d / "obs12.csv")


def _obs_and_cohort(d: Path, b: dict) -> None:
    _obs_file(d, b)
    _cohort_files(d, b)


def _static_cohort(d: Path, b: dict) -> None:
    _cohort_files(d, b)
    (d / "still.bvh").write_bytes(b["run.bvh"])
    (d / "static.csv").write_text(f"{COHORT_HEADER},static_file\n{GOOD_ROW},still.bvh\n")


def _link_to_trial(d: Path, b: dict) -> None:
    _cohort_files(d, b)
    (d / "link.csv").symlink_to(d / "run.bvh")


def _link_to_cohort(d: Path, b: dict) -> None:
    _cohort_files(d, b)
    (d / "link.csv").symlink_to(d / "cohort.csv")


def _hard_link_to_model(d: Path, b: dict) -> None:
    _model_file(d, b)
    os.link(d / "model.npz", d / "same.bvh")


def _dangling_link(d: Path, b: dict) -> None:
    _model_file(d, b)
    (d / "dangling.bvh").symlink_to(d / "nowhere" / "x.bvh")


def _fifo(d: Path, b: dict) -> None:
    _model_file(d, b)
    os.mkfifo(d / "pipe.bvh")


def _thesis(d: Path, b: dict) -> None:
    (d / "thesis" / "sub").mkdir(parents=True)
    (d / "thesis" / "thesis.docx").write_bytes(b"PK my thesis")
    (d / "thesis" / "sub" / "raw.bvh").write_bytes(b["run.bvh"])


def _fake_lab(d: Path, b: dict) -> None:
    _thesis(d, b)
    (d / "thesis" / "truth.json").write_text('{"simulated": "yes", "trials": []}')


_BMC = package_data() / "bmc-ric"  # the repository's data/ or the installed package data


def cli(id: str, argv: list[str], *needles: str, files=_model_file):
    return Case(f"cli-{id}", argv, needles, files)


FIT = ["fit", "{d}/obs.csv", "-o", "{d}/m.npz", "--pa-iterations", "5"]
CYCLES = ["cycles", "{d}/cohort.csv", "-o", "{d}/out.csv"]
ARG_CASES = [
    *[cli(f"generate{flag}-{value}", _with(GEN, flag, value), f"argument {flag}", value)
      for flag, values in {
          "--fps": ["0", "-1", "nan", "inf", "0.001", "1e6", "abc"],
          "--cycles": ["0", "-1", "1000000", "2.5", "abc"],
          "--height": ["168", "0", "-1", "nan", "1750", "3"],
          "--weight": ["0", "70000", "nan", "-65"],
          "--speed": ["-2", "0", "50", "15"],
          "--age": ["-1", "200", "abc"],
      }.items() for value in values],
    cli("generate--bmi-500", [a for a in GEN if a not in ("--weight", "65")] + ["--bmi", "500"],
        "argument --bmi", "500"),
    cli("generate--sex-X", _with(GEN, "--sex", "X"), "--sex", "'X'"),
    cli("generate-too-many-frames", GEN + ["--cycles", "1000", "--fps", "1000"], "--cycles 1000",
        "--fps 1000", "frames"),
    cli("generate-output-is-model", _with(GEN, "-o", "{d}/model.npz"), "-o", "model.npz",
        "never overwrites an input"),
    cli("generate-output-folder-missing", _with(GEN, "-o", "{d}/nodir/run.bvh"), "-o",
        "nodir", "does not exist"),
    cli("generate-output-is-folder", _with(GEN, "-o", "{d}"), "-o", "is a folder"),
    cli("generate-no-model-flag", [a for a in GEN if a not in ("--model", "{d}/model.npz")],
        "--model"),
    *[cli(f"fit{flag}-{value}", _with(FIT, flag, value), f"argument {flag}", value,
          files=_obs_file)
      for flag, values in {"--pa-iterations": ["0", "-5", "100000000", "abc"],
                           "--alpha": ["0", "1", "2", "nan"],
                           "--seed": ["-1", str(2**40), "abc"]}.items() for value in values],
    cli("fit-output-is-input", _with(FIT, "-o", "{d}/obs.csv"), "-o", "obs.csv",
        "never overwrites an input", files=_obs_file),
    cli("fit-output-folder-missing", _with(FIT, "-o", "{d}/nodir/m.npz"), "nodir",
        "does not exist", files=_obs_file),
    cli("fit-pls-cv-bogus", FIT + ["--pls-cv", "bogus"], "--pls-cv", "bogus", files=_obs_file),
    cli("fit-unknown-cohort", ["fit", "no-such-cohort", "-o", "{d}/m.npz"], "no-such-cohort",
        "not found", files=_obs_file),
    *[cli(f"cycles--samples-{value}", _with(CYCLES, "--samples", value), "argument --samples",
          value, files=_cohort_files) for value in ("0", "3", "100000000", "abc", "2.5")],
    *[cli(f"cycles--tolerance-{value}", _with(CYCLES, "--tolerance", value),
          "argument --tolerance", value, files=_cohort_files) for value in ("0", "1", "-1")],
    cli("cycles-output-is-cohort", _with(CYCLES, "-o", "{d}/cohort.csv"), "-o", "cohort.csv",
        "the cohort table", files=_cohort_files),
    cli("cycles-output-is-trial", _with(CYCLES, "-o", "{d}/run.bvh"), "-o", "run.bvh",
        "never overwrites an input", files=_cohort_files),
    cli("cycles-report-is-output", CYCLES + ["--report", "{d}/out.csv"], "--report",
        "same file as -o", files=_cohort_files),
    cli("cycles-report-is-cohort", CYCLES + ["--report", "{d}/cohort.csv"], "--report",
        "cohort.csv", files=_cohort_files),
    cli("cycles-report-folder-missing", CYCLES + ["--report", "{d}/nodir/r.csv"], "--report",
        "nodir", "does not exist", files=_cohort_files),
    cli("cycles-default-report-is-a-trial", ["cycles", "{d}/cohort.csv", "-o", "{d}/x.csv"],
        "--report", "x_report.csv", "never overwrites an input", files=_report_is_a_trial),
    cli("cycles-length-unit-bogus", CYCLES + ["--length-unit", "furlong"],
        "argument --length-unit", "furlong", files=_cohort_files),
    cli("cycles-length-unit-zero", CYCLES + ["--length-unit", "0"], "argument --length-unit",
        files=_cohort_files),
    cli("strides--speed--2", ["strides", "{d}/run.bvh", "--speed", "-2"], "argument --speed",
        "-2", files=_cohort_files),
    cli("strides--height-168", ["strides", "{d}/run.bvh", "--height", "168"],
        "argument --height", "168", "centimetres", files=_cohort_files),
    cli("strides--tolerance-5", ["strides", "{d}/run.bvh", "--tolerance", "5"],
        "argument --tolerance", "5", files=_cohort_files),
    cli("strides--method-foo", ["strides", "{d}/run.bvh", "--method", "foo"],
        "argument --method", "foo", files=_cohort_files),
    *[cli(f"simulate{flag}-{value}", ["simulate", "-o", "{d}/lab", flag, value],
          f"argument {flag}", value)
      for flag, values in {"--runners": ["0", "-1", "1000000", "abc"],
                           "--women": ["-1", "x"], "--seed": ["-1", "1e3"]}.items()
      for value in values],
    cli("simulate-women-over-runners", ["simulate", "-o", "{d}/lab", "--runners", "2",
                                        "--women", "5"], "--women 5", "--runners 2"),
    cli("simulate-output-is-file", ["simulate", "-o", "{d}/model.npz"], "model.npz",
        "folder exists"),
    cli("simulate-parent-missing", ["simulate", "-o", "{d}/no/lab"], "-o", "does not exist"),
    cli("validate-protocol-bogus", ["validate", "{d}/obs.csv", "--protocol", "kfold"],
        "argument --protocol", "kfold", files=_obs_file),
    cli("validate-holdout-missing", ["validate", "{d}/obs.csv", "--holdout", "{d}/none.csv",
                                     "--pa-iterations", "5"], "none.csv", "not found",
        files=_obs_file),
    cli("validate-holdout-other-n", ["validate", "{d}/obs.csv", "--holdout", "{d}/obs12.csv",
                                     "--pa-iterations", "5"], "--holdout", "obs12.csv",
        "12 samples per stride", files=_two_tables),
    cli("unknown-command", ["dance"], "argument COMMAND", "dance"),
    cli("no-command", [], "COMMAND"),
    cli("cache-unknown-flag", ["cache", "--purge"], "--purge"),
    # issue 25: strict numbers (Python's int() and float() take these)
    *[cli(f"generate{flag}-{label}", _with(GEN, flag, value), f"argument {flag}", repr(value))
      for flag, label, value in (("--cycles", "underscore", "4_0"),
                                 ("--cycles", "arabic-indic", "\u0664"),
                                 ("--cycles", "fullwidth", "\uff14"),
                                 ("--fps", "underscore", "1_20"),
                                 ("--height", "arabic-indic", "\u0661.\u0667\u0665"),
                                 ("--speed", "devanagari", "\u0969"),
                                 ("--weight", "exponent-inf", "1e999"))],
    cli("fit--seed-underscore", _with(FIT, "--seed", "1_0"), "argument --seed", "'1_0'",
        files=_obs_file),
    cli("generate-bmi-from-height-and-weight",
        _with(_with(GEN, "--height", "0.5"), "--weight", "300"), "--height 0.5",
        "--weight 300", "BMI of 1200", "8-80"),
    cli("generate-mass-from-height-and-bmi",
        [a for a in _with(GEN, "--height", "2.5") if a not in ("--weight", "65")]
        + ["--bmi", "80"], "--height 2.5", "--bmi 80", "body mass of 500", "20-300 kg"),
    # issue 25: every input of the command, resolved through links, is refused as an output
    cli("fit-output-is-a-trial", ["fit", "{d}/cohort.csv", "-o", "{d}/run.bvh"], "-o",
        "file 'run.bvh' of the cohort table", "never overwrites an input", files=_cohort_files),
    cli("fit-output-is-a-pool-with-table", FIT + ["--pool-with", "{d}/obs12.csv", "-o",
                                                 "{d}/obs12.csv"],
        "-o", "the --pool-with table", "never overwrites an input", files=_two_tables),
    cli("fit-output-is-a-trial-of-a-pool-with-table",
        FIT + ["--pool-with", "{d}/cohort.csv", "-o", "{d}/run.bvh"], "-o",
        "file 'run.bvh' of the --pool-with table", files=_obs_and_cohort),
    cli("fit-output-is-a-static-trial", ["fit", "{d}/static.csv", "-o", "{d}/still.bvh"],
        "static_file 'still.bvh'", files=_static_cohort),
    cli("fit-output-inside-a-bundled-cohort", ["fit", "bmc-ric", "-o", f"{_BMC}/m.npz"],
        "-o", "inside the data folder of the bundled cohort 'bmc-ric'"),
    cli("cycles-output-is-a-link-to-a-trial", _with(CYCLES, "-o", "{d}/link.csv"),
        "-o", "link.csv", "file 'run.bvh'", files=_link_to_trial),
    cli("cycles-output-is-a-link-to-the-cohort", _with(CYCLES, "--report", "{d}/link.csv"),
        "--report", "the cohort table", files=_link_to_cohort),
    cli("generate-output-is-a-hard-link-to-the-model", _with(GEN, "-o", "{d}/same.bvh"),
        "-o", "the --model file", files=_hard_link_to_model),
    # issue 25: outputs that are no regular file
    cli("generate-output-is-a-device", _with(GEN, "-o", "/dev/null"), "-o /dev/null",
        "a character device, not a regular file"),
    cli("generate-output-is-a-dangling-link", _with(GEN, "-o", "{d}/dangling.bvh"),
        "dangling.bvh", "symbolic link to a missing file", files=_dangling_link),
    cli("generate-output-is-a-pipe", _with(GEN, "-o", "{d}/pipe.bvh"), "pipe.bvh",
        "a named pipe", files=_fifo),
    # issue 25: --overwrite replaces only a folder simulate wrote
    cli("simulate-overwrite-a-foreign-folder", ["simulate", "-o", "{d}/thesis", "--overwrite",
                                               "--runners", "2"],
        "thesis", "no truth.json of a simulated lab", "replaces only a folder a simulated lab "
        "wrote", files=_thesis),
    cli("simulate-overwrite-a-fake-lab", ["simulate", "-o", "{d}/thesis", "--overwrite",
                                          "--runners", "2"],
        "thesis", "truth.json is not a simulated lab's", files=_fake_lab),
]


CLI_CASES = BVH_CASES + MOT_CASES + TABLE_CASES + COHORT_CASES + OBS_CASES + MODEL_CASES + \
    ARG_CASES


@pytest.mark.parametrize("case", [_param(c) for c in CLI_CASES])
def test_bad_input_exits_2_with_a_located_message(case, base, tmp_path, capsys):
    run_case(case, tmp_path, base, capsys)


# --------------------------------------------------------------------------- outputs

def _lab_marker(folder: Path) -> None:
    """What simulate's overwrite check reads as a lab it wrote (no trials)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "truth.json").write_text('{"simulated": true, "trials": []}')
    (folder / "cohort.csv").write_text(COHORT_HEADER + "\n")
    (folder / "README.md").write_text("a lab\n")


@pytest.mark.parametrize("target, cwd", [(".", "lab"), ("..", "lab/S01"), ("lab", "lab")])
def test_simulate_never_replaces_the_current_folder(tmp_path, monkeypatch, capsys, target, cwd):
    """``-o . --overwrite`` once failed with Errno 16 and left a ``..old-*`` folder behind."""
    _lab_marker(tmp_path / "lab")
    (tmp_path / "lab" / "S01").mkdir()
    monkeypatch.chdir(tmp_path / cwd)
    before = _snapshot(tmp_path)
    target = str(tmp_path / "lab") if target == "lab" else target
    assert main(["simulate", "-o", target, "--overwrite", "--runners", "2"]) == 2
    err = capsys.readouterr().err
    assert "is the current folder (or holds it), which is never replaced" in err, err
    assert _snapshot(tmp_path) == before  # no ..old-* or .tmp-* folder either


def test_simulate_overwrites_only_its_own_lab(tmp_path, capsys):
    lab = tmp_path / "lab"
    assert main(["simulate", "-o", str(lab), "--runners", "2", "--seed", "1"]) == 0
    first = _snapshot(lab)
    assert main(["simulate", "-o", str(lab), "--runners", "2", "--overwrite"]) == 0
    assert _snapshot(lab) != first and (lab / "truth.json").is_file()
    (lab / "S01" / "notes.txt").write_text("mine")
    before = _snapshot(tmp_path)
    capsys.readouterr()
    assert main(["simulate", "-o", str(lab), "--runners", "2", "--overwrite"]) == 2
    assert "it holds 'S01/notes.txt', which a simulated lab does not write" in \
        capsys.readouterr().err
    assert _snapshot(tmp_path) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["lab"]


def test_an_output_keeps_its_mode(base, tmp_path, capsys):
    (tmp_path / "model.npz").write_bytes(base["model.npz"])
    private = tmp_path / "private.csv"
    private.write_text("old")
    private.chmod(0o600)
    assert main([a.replace("{d}", str(tmp_path)) for a in _with(GEN, "-o", "{d}/private.csv")]
                ) == 0
    assert private.read_text() != "old" and (private.stat().st_mode & 0o777) == 0o600


def test_a_symbolic_link_output_is_written_through(base, tmp_path, capsys):
    (tmp_path / "model.npz").write_bytes(base["model.npz"])
    (tmp_path / "real").mkdir()
    (tmp_path / "real" / "run.bvh").write_text("old")
    (tmp_path / "real" / "run.bvh").chmod(0o640)
    link = tmp_path / "link.bvh"
    link.symlink_to(tmp_path / "real" / "run.bvh")
    assert main([a.replace("{d}", str(tmp_path)) for a in _with(GEN, "-o", str(link))]) == 0
    assert link.is_symlink() and link.resolve() == tmp_path / "real" / "run.bvh"
    assert (tmp_path / "real" / "run.bvh").read_text().startswith("HIERARCHY")
    assert ((tmp_path / "real" / "run.bvh").stat().st_mode & 0o777) == 0o640
    assert sorted(p.name for p in (tmp_path / "real").iterdir()) == ["run.bvh"]  # no temp file


@pytest.mark.parametrize("kind", ["fifo", "dangling-link", "folder"])
def test_atomic_write_refuses_what_is_not_a_regular_file(tmp_path, kind):
    from biomotion.core._atomic import atomic_write

    path = tmp_path / "out.csv"
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "folder":
        path.mkdir()
    else:
        path.symlink_to(tmp_path / "missing.csv")
    with pytest.raises(OSError, match="out.csv: is (a named pipe|a symbolic link to a missing "
                                      "file|a folder)"):
        with atomic_write(path) as fh:
            fh.write("x")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv"]


# --------------------------------------------------------------------------- uploads

def _patched(data: bytes, old: bytes, new: bytes, count: int = -1) -> bytes:
    assert old in data
    return data.replace(old, new, count)


def _flag_encrypted(data: bytes) -> bytes:
    # set bit 0 of the general-purpose flags in the local (PK\3\4) and central (PK\1\2) headers
    out = bytearray(data)
    for sig, offset in ((b"PK\x03\x04", 6), (b"PK\x01\x02", 8)):
        i = out.find(sig)
        while i >= 0:
            out[i + offset] |= 0x1
            i = out.find(sig, i + 4)
    return bytes(out)


def _compression(data: bytes, method: int) -> bytes:
    out = bytearray(data)
    for sig, offset in ((b"PK\x03\x04", 8), (b"PK\x01\x02", 10)):
        i = out.find(sig)
        while i >= 0:
            out[i + offset:i + offset + 2] = method.to_bytes(2, "little")
            i = out.find(sig, i + 4)
    return bytes(out)


def _symlink_zip() -> bytes:
    info = zipfile.ZipInfo("trials/link.bvh")
    info.external_attr = (0o120777 << 16)
    return _zip({info: "/etc/passwd", "trials/a.bvh": "x"})


def _understated() -> bytes:
    """A member whose headers declare 10 bytes but whose data are 1000 (stored)."""
    data = _zip({"trials/a.bvh": b"A" * 1000})
    return data.replace((1000).to_bytes(4, "little") * 2, (10).to_bytes(4, "little") * 2)


GOOD_CSV = (COHORT_HEADER + "\nS01,t1,trials/a.bvh,F,30,1.75,65,3.0\n").encode()


@dataclass
class Upload:
    id: str
    zip: Callable[[dict], bytes]
    needles: tuple[str, ...]
    csv: bytes | None = GOOD_CSV
    zip_name: str = "cohort.zip"
    csv_name: str = "cohort.csv"
    limit: int | None = None


UPLOAD_CASES = [
    Upload("not-a-zip", lambda b: b"this is not a zip", ("not a readable zip",)),
    Upload("empty", lambda b: b"", ("not a readable zip",)),
    Upload("wrong-name", lambda b: _zip({"trials/a.bvh": b["run.bvh"]}), ("not a .zip",),
           zip_name="cohort.rar"),
    Upload("encrypted", lambda b: _flag_encrypted(_zip({"trials/a.bvh": b["run.bvh"]})),
           ("trials/a.bvh", "encrypted")),
    Upload("compression-unknown", lambda b: _compression(_zip({"trials/a.bvh": b"x" * 100}), 99),
           ("trials/a.bvh", "compression method 99")),
    Upload("compression-ppmd", lambda b: _compression(_zip({"trials/a.bvh": b"x" * 100}), 98),
           ("trials/a.bvh", "compression method 98")),
    Upload("bad-crc", lambda b: _patched(_zip({"trials/a.bvh": b"A" * 500}), b"A" * 500,
                                         b"B" + b"A" * 499), ("trials/a.bvh", "CRC")),
    Upload("corrupt-deflate", lambda b: (lambda z: z[:60] + bytes(200) + z[260:])(
        _zip({"trials/a.bvh": b["run.bvh"]}, compression=zipfile.ZIP_DEFLATED)),
           ("trials/a.bvh", "damaged")),
    Upload("understated-size", lambda b: _understated(), ("trials/a.bvh", "damaged")),
    Upload("name-too-long", lambda b: _zip({"trials/" + "a" * 300 + ".bvh": b"x"}),
           ("name too long",)),
    Upload("path-too-long", lambda b: _zip({"/".join(["d" * 50] * 12) + "/a.bvh": b"x"}),
           ("name too long",)),
    Upload("file-then-folder", lambda b: _zip({"trials/a.bvh": b"x", "trials/a.bvh/b.bvh": b"y"}),
           ("trials/a.bvh/b.bvh", "also a file")),
    Upload("file-then-folder-root", lambda b: _zip({"trials": b"x", "trials/a.bvh": b"y"}),
           ("trials/a.bvh", "'trials'")),
    Upload("duplicate-member", lambda b: _zip({"trials/a.bvh": b"x", zipfile.ZipInfo(
        "trials/a.bvh"): b"y"}), ("trials/a.bvh", "twice")),
    Upload("dotdot", lambda b: _zip({"../evil.bvh": b"x", "trials/a.bvh": b"y"}),
           ("../evil.bvh", "'..'")),
    Upload("dotdot-nested", lambda b: _zip({"trials/../../evil.bvh": b"x"}), ("'..'",)),
    Upload("absolute", lambda b: _zip({"/etc/evil.bvh": b"x", "trials/a.bvh": b"y"}),
           ("/etc/evil.bvh", "absolute path")),
    Upload("windows-absolute", lambda b: _zip({"C:/evil.bvh": b"x"}), ("absolute path",)),
    Upload("backslash", lambda b: _zip({"trials\\..\\..\\evil.bvh": b"x"}), ("'..'",)),
    Upload("backslash-plain", lambda b: _zip({"trials\\a.bvh": b"x"}), ("backslash",)),
    Upload("symlink", lambda b: _symlink_zip(), ("trials/link.bvh", "symbolic link")),
    Upload("too-many-members", lambda b: _zip({f"t/{i}.bvh": b"" for i in range(5001)}),
           ("5001 members",)),
    Upload("over-limit", lambda b: _zip({"trials/a.bvh": b["run.bvh"]}), ("over the",),
           limit=1000),
    Upload("unpacks-over-limit", lambda b: _zip({"trials/a.bvh": b"0" * 50000},
                                                compression=zipfile.ZIP_DEFLATED),
           ("unpacks to",), limit=20000),
    Upload("csv-not-csv", lambda b: _zip({"trials/a.bvh": b"x"}), ("not a .csv",),
           csv_name="cohort.xlsx"),
    Upload("no-csv", lambda b: _zip({"trials/a.bvh": b"x"}), ("0 CSV files",), csv=None),
    Upload("two-csvs", lambda b: _zip({"trials/a.bvh": b"x", "a.csv": b"", "b.csv": b""}),
           ("2 CSV files",), csv=None),
    Upload("no-trials", lambda b: _zip({"readme.txt": b"hi"}), ("no trial",)),
    Upload("only-hidden", lambda b: _zip({".DS_Store": b"x", "__MACOSX/a.bvh": b"y"}),
           ("no trial",)),
    Upload("wrong-types", lambda b: _zip({"trials/a.bvh": b"x", "run.exe": b"MZ"}),
           ("run.exe", "unsupported file type")),
    Upload("cohort-csv-twice", lambda b: _zip({"trials/a.bvh": b"x", "cohort.csv": b"a"}),
           ("cohort.csv", "also holds")),
    # issue 25: names that read as other names
    Upload("member-bidi", lambda b: _zip({"trials/a\u202ehvb.bvh": b"x"}),
           ("U+202E", "bidirectional control character")),
    Upload("member-isolate", lambda b: _zip({"trials/a.bvh": b"x", "b\u2067.bvh": b"y"}),
           ("U+2067",)),
    Upload("member-control", lambda b: _zip({"trials/a\x1b[31m.bvh": b"x"}),
           ("U+001B", "control character")),
    Upload("zip-name-bidi", lambda b: _zip({"trials/a.bvh": b["run.bvh"]}),
           ("U+202E", "unsafe file name"), zip_name="cohort\u202epiz.zip"),
    Upload("csv-name-bidi", lambda b: _zip({"trials/a.bvh": b["run.bvh"]}),
           ("U+202E", "unsafe file name"), csv_name="meta\u202evsc.csv"),
    Upload("no-trial-but-notes", lambda b: _zip({"notes.txt": b"a,b\n1,2\n",
                                                 "cohort.csv": GOOD_CSV}), ("no trial",),
           csv=None),
    Upload("two-cohort-tables", lambda b: _zip({"trials/a.bvh": b"x", "a.csv": GOOD_CSV,
                                                "b.csv": GOOD_CSV}), ("2 CSV files",),
           csv=None),
]


@pytest.mark.parametrize("case", [pytest.param(c, id=f"upload-{c.id}") for c in UPLOAD_CASES])
def test_bad_upload_is_refused_and_leaves_nothing(case, base, tmp_path):
    from biomotion_app import _upload

    root = tmp_path / "uploads"
    with pytest.raises(_upload.UploadError) as err:
        _upload.unpack(case.zip(base), case.zip_name, case.csv, case.csv_name, limit=case.limit,
                       root=root)
    table = err.value.to_frame()
    text = table.to_csv()
    for needle in case.needles:
        assert needle in text, text
    assert not root.exists() or not any(root.iterdir()), list(root.rglob("*"))
    assert str(tmp_path) not in text


def _angle_tables(n: int = 4) -> tuple[dict, str]:
    """Zip members of ``n`` BMC-RIC runners' angle tables and their cohort table."""
    folder = _BMC
    meta = pd.read_csv(folder / "metadata.csv").head(n)
    members = {f"angles/{f}": (folder / "angles" / f).read_bytes() for f in meta["Filename"]}
    rows = [f"{r.ID},treadmill,angles/{r.Filename},M,{r.Age},{r.Height / 100:.3f},{r.Mass},"
            f"{r.Speed}" for r in meta.itertuples()]
    return members, "\n".join([COHORT_HEADER, *rows]) + "\n"


@pytest.mark.parametrize("where", ["beside", "inside", "in-a-subfolder"])
def test_a_zip_of_angle_tables_is_a_cohort(tmp_path, where):
    """Issue 25: a zip of angle tables only was refused ("holds no trial"); a CSV in a zip
    subfolder names files relative to its own folder, as the page says."""
    from biomotion_app import _upload

    members, table = _angle_tables()
    if where == "in-a-subfolder":
        members = {f"study/{k}": v for k, v in members.items()}
        members["study/cohort.csv"] = table.encode()
    elif where == "inside":
        members["cohort.csv"] = table.encode()
    csv_path = _upload.unpack(_zip(members), "bmc.zip", table.encode() if where == "beside"
                              else None, root=tmp_path / "uploads")
    assert csv_path.name == "cohort.csv"
    cohort = bm.read_cohort(csv_path, confine=True)
    assert isinstance(cohort.load_trial(0), bm.StrideSet)
    obs, report = bm.extract_observations(cohort)
    assert obs.n_observations == 4 and list(report.table["status"]) == ["kept"] * 4


def _uploaded(base, root: Path, csv_text: str, members: dict | None = None) -> Path:
    from biomotion_app import _upload

    members = members or {"trials/a.bvh": base["run.bvh"]}
    return _upload.unpack(_zip(members), "c.zip", csv_text.encode(), root=root)


@pytest.mark.parametrize("file_cell, needle", [
    ("../../../../etc/passwd.bvh", "inside the cohort table's folder"),
    ("/etc/passwd.bvh", "inside the cohort table's folder"),
    ("~/secret.bvh", "an existing file (relative to the cohort table's folder)"),
    ("trials/../../other/a.bvh", "inside the cohort table's folder"),
    ("trials/missing.bvh", "an existing file (relative to the cohort table's folder)"),
], ids=["dotdot", "absolute", "home", "sibling-upload", "missing"])
def test_table_inside_an_upload_is_confined(base, tmp_path, file_cell, needle):
    root = tmp_path / "uploads"
    csv_path = _uploaded(base, root, f"{COHORT_HEADER}\nS01,t1,{file_cell},F,30,1.75,65,3.0\n")
    with pytest.raises(bm.CohortError) as err:
        bm.read_cohort(csv_path, confine=True)
    message = str(err.value)
    assert "row 2" in message and file_cell in message and needle in message
    assert str(root) not in message and str(tmp_path) not in message


def test_broken_trial_in_an_upload_is_named_without_a_server_path(base, tmp_path):
    root = tmp_path / "uploads"
    csv_path = _uploaded(base, root, f"{COHORT_HEADER}\nS01,t1,trials/a.bvh,F,30,1.75,65,3.0\n"
                         "S01,t2,trials/b.bvh,F,30,1.75,65,3.0\n",
                         {"trials/a.bvh": base["run.bvh"], "trials/b.bvh": b"HIERARCHY\nROOT"})
    obs, report = bm.extract_observations(bm.read_cohort(csv_path, confine=True))
    failed = report.table[report.table["status"] == "failed"]
    assert list(failed["file"]) == ["trials/b.bvh"]
    reason = failed["reason"].iloc[0]
    assert reason.startswith("trials/b.bvh: ") and str(root) not in reason


# --------------------------------------------------------------------------- correct accepts

def test_valid_variants_are_accepted(base, tmp_path, capsys):
    """What the corpus must not break: CRLF, BOM, tabs, blank lines, quoted cells, absolute paths."""
    (tmp_path / "run.bvh").write_bytes(base["run.bvh"].replace(b"\n", b"\r\n"))
    (tmp_path / "sub").mkdir()
    rows = [COHORT_HEADER, "", f'"S01", "t1",{tmp_path / "run.bvh"},F,,1.75 ,65,\t3.0', "",
            'S01,"t\n2",run2.bvh,F,,1.75,65,3.0']
    (tmp_path / "sub" / "cohort.csv").write_bytes(("\ufeff" + "\r\n".join(rows)).encode())
    (tmp_path / "run.bvh").rename(tmp_path / "sub" / "run.bvh")
    (tmp_path / "sub" / "run2.bvh").write_bytes(base["run.bvh"])  # one file, one row
    (tmp_path / "sub" / "cohort.csv").write_text(
        (tmp_path / "sub" / "cohort.csv").read_text(encoding="utf-8-sig").replace(
            str(tmp_path / "run.bvh"), str(tmp_path / "sub" / "run.bvh")), encoding="utf-8-sig")
    assert main(["cycles", str(tmp_path / "sub" / "cohort.csv"), "-o",
                 str(tmp_path / "out.csv")]) == 0, capsys.readouterr().err
    obs = bm.Observations.read_csv(tmp_path / "out.csv")
    assert list(obs.meta["trial"]) == ["t1", "t\n2"] and obs.meta["age"].isna().all()


def test_unused_member_with_a_huge_header_is_never_read(base, tmp_path, capsys):
    arrays = _model_arrays(base)
    data = _raw_member("unused", {"descr": "<f8", "fortran_order": False,
                                  "shape": (100000, 100000)})(arrays, json.loads(str(
                                      arrays["meta"])))
    (tmp_path / "m.npz").write_bytes(data)
    gen = bm.load_generator(tmp_path / "m.npz")  # would need 74.5 GiB if it were read
    assert gen.n_samples_ == 16


def test_formula_cells_are_escaped_in_every_written_csv(base, tmp_path, capsys):
    (tmp_path / "run.bvh").write_bytes(base["run.bvh"])
    (tmp_path / "bad.bvh").write_text("=HYPERLINK(1)")
    (tmp_path / "cohort.csv").write_text(
        f"{COHORT_HEADER}\n\"=HYPERLINK(\"\"http://x\"\")\",+t1,run.bvh,F,30,1.75,65,3.0\n"
        "@S02,-t2,bad.bvh,M,30,1.8,70,3.0\n")
    assert main(["cycles", str(tmp_path / "cohort.csv"), "-o", str(tmp_path / "out.csv")]) == 0
    for name in ("out.csv", "out_report.csv"):
        table = pd.read_csv(tmp_path / name, dtype=str, keep_default_na=False)
        for col in ("subject", "trial"):
            for cell in table[col]:
                assert not cell.startswith(bm.FORMULA_PREFIXES), (name, cell)
                assert cell.startswith("'"), (name, cell)
    report = pd.read_csv(tmp_path / "out_report.csv", dtype=str, keep_default_na=False)
    assert report.loc[1, "subject"] == "'@S02" and report.loc[1, "trial"] == "'-t2"
    assert report["n_strides"].iloc[0].isdigit()  # counts are whole numbers, not 10.0


# --------------------------------------------------------------------------- the pipeline

def test_any_failure_of_one_trial_is_reported_and_skipped(base, tmp_path, monkeypatch):
    """A bug in one trial's processing: reported and skipped in use, loud in strict mode."""
    from biomotion.steps import _pipeline

    (tmp_path / "run.bvh").write_bytes(base["run.bvh"])
    (tmp_path / "run2.bvh").write_bytes(base["run.bvh"])
    (tmp_path / "cohort.csv").write_text(f"{COHORT_HEADER}\nS01,t1,run.bvh,F,30,1.75,65,3.0\n"
                                         "S01,t2,run2.bvh,F,30,1.75,65,3.0\n")
    cohort_ = bm.read_cohort(tmp_path / "cohort.csv")
    real = _pipeline._process_motion

    def buggy(motion, row, *args):
        if row["trial"] == "t2":
            raise TypeError("unsupported operand")  # a programming error, not bad data
        return real(motion, row, *args)

    monkeypatch.setattr(_pipeline, "_process_motion", buggy)
    with pytest.raises(TypeError, match="unsupported operand"):
        bm.extract_observations(cohort_)  # strict mode (conftest): the bug is loud
    monkeypatch.setenv(bm.STRICT_ENV, "0")
    obs, report = bm.extract_observations(cohort_)
    assert len(obs) == 1 and list(report.table["status"]) == ["kept", "failed"]
    assert "unexpected TypeError" in report.table["reason"].iloc[1]


def test_an_overflowing_frame_time_is_one_located_failed_trial(base, tmp_path, capsys):
    """Frame Time 1e-300 once ended a whole run in OverflowError (now: a bug only in strict mode)."""
    (tmp_path / "run.bvh").write_bytes(base["run.bvh"])
    (tmp_path / "tiny.bvh").write_bytes(base["run.bvh"].replace(b"Frame Time: 0.01",
                                                               b"Frame Time: 1e-300"))
    (tmp_path / "cohort.csv").write_text(f"{COHORT_HEADER}\nS01,t1,run.bvh,F,30,1.75,65,3.0\n"
                                         "S01,t2,tiny.bvh,F,30,1.75,65,3.0\n")
    assert main(["cycles", str(tmp_path / "cohort.csv"), "-o", str(tmp_path / "o.csv")]) == 0
    report = pd.read_csv(tmp_path / "o_report.csv")
    assert list(report["status"]) == ["kept", "failed"]
    reason = report["reason"].iloc[1]
    assert "tiny.bvh: line 139: Frame Time: 1e-300 s" in reason


def test_an_overflowing_trial_is_skipped_outside_strict_mode(base, tmp_path, monkeypatch):
    monkeypatch.setenv(bm.STRICT_ENV, "0")
    (tmp_path / "run.bvh").write_bytes(base["run.bvh"])
    (tmp_path / "tiny.bvh").write_bytes(base["run.bvh"].replace(b"Frame Time: 0.01",
                                                               b"Frame Time: 1e-300"))
    (tmp_path / "cohort.csv").write_text(f"{COHORT_HEADER}\nS01,t1,run.bvh,F,30,1.75,65,3.0\n"
                                         "S01,t2,tiny.bvh,F,30,1.75,65,3.0\n")
    obs, report = bm.extract_observations(bm.read_cohort(tmp_path / "cohort.csv"))
    assert len(obs) == 1 and list(report.table["status"]) == ["kept", "failed"]


def test_cli_reports_a_bug_without_a_traceback(base, tmp_path, monkeypatch, capsys):
    """Outside strict mode a bug ends in one message and status 70, never a traceback."""
    from biomotion.cli import _data

    def boom(args):
        raise AttributeError("'NoneType' object has no attribute 'x'")

    (tmp_path / "run.bvh").write_bytes(base["run.bvh"])
    monkeypatch.setattr(_data, "_strides", boom)
    with pytest.raises(AttributeError):
        main(["strides", str(tmp_path / "run.bvh")])  # strict mode (conftest): loud
    monkeypatch.setenv(bm.STRICT_ENV, "0")
    code = main(["strides", str(tmp_path / "run.bvh")])
    err = capsys.readouterr().err
    assert code == 70 and "internal error (AttributeError" in err and "Traceback" not in err


# --------------------------------------------------------------------------- properties

_SETTINGS = settings(max_examples=60, deadline=None,
                     suppress_health_check=[HealthCheck.function_scoped_fixture])
_cells = st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"),
                 max_size=12)


@_SETTINGS
@given(column=st.sampled_from(["age", "height_m", "weight_kg", "speed_m_s", "sex", "subject"]),
       value=_cells)
def test_any_cohort_cell_is_accepted_or_named(tmp_path, base, column, value):
    folder = tmp_path / hashlib.sha1(f"{column}{value}".encode()).hexdigest()[:10]
    folder.mkdir(exist_ok=True)
    (folder / "run.bvh").write_bytes(base["run.bvh"])
    df = pd.DataFrame([dict(zip(COHORT_HEADER.split(","), GOOD_ROW.split(",")))])
    df[column] = value
    df.to_csv(folder / "c.csv", index=False, quoting=csv.QUOTE_ALL)
    try:
        bm.read_cohort(folder / "c.csv")
    except bm.CohortError as exc:
        assert any(p.column == column.strip() and p.row == 2 for p in exc.problems) or \
            all(p.row is None for p in exc.problems), str(exc)


@_SETTINGS
@given(line=st.integers(0, 200), text=_cells)
def test_any_bvh_line_is_read_or_named(tmp_path, base, line, text):
    lines = _bvh_lines(base)
    lines[line % len(lines)] = text
    path = tmp_path / "p.bvh"
    path.write_text("\n".join(lines), encoding="utf-8")
    try:
        bm.read_bvh(path)
    except bm.DataError as exc:
        assert str(path) in str(exc)


@_SETTINGS
@given(value=st.one_of(st.none(), st.booleans(), st.integers(-10**20, 10**20),
                       st.floats(allow_nan=True, allow_infinity=True), _cells,
                       st.lists(st.integers(), max_size=3),
                       st.dictionaries(_cells, st.integers(), max_size=2)),
       key=st.sampled_from(["format_version", "n_samples", "n_observations", "total_variance",
                            "duration_intercept", "duration_r2", "factors", "notices",
                            "input_ranges", "parallel", "anova_terms", "parameters",
                            "regression"]))
def test_any_model_metadata_value_is_loaded_or_named(tmp_path, base, key, value):
    arrays = _model_arrays(base)
    meta = json.loads(str(arrays["meta"]))
    meta[key] = value
    arrays["meta"] = np.array(json.dumps(meta))
    path = tmp_path / "m.npz"
    path.write_bytes(_npz(arrays))
    try:
        bm.load_generator(path)
    except bm.DataError as exc:
        assert "m.npz" in str(exc) and "allow_pickle" not in str(exc)


@pytest.mark.slow  # 60 observation tables written and read
@_SETTINGS
@given(column=st.sampled_from(["height_m", "sex", "Pelvis.z@3", "stride_duration_s", "age"]),
       value=_cells)
def test_any_observation_cell_is_read_or_named(tmp_path, base, column, value):
    df = pd.read_csv(io.BytesIO(base["obs.csv"]), dtype=str, keep_default_na=False)
    df.loc[2, column] = value
    path = tmp_path / "o.csv"
    df.to_csv(path, index=False, quoting=csv.QUOTE_ALL)
    try:
        bm.Observations.read_csv(path)
    except bm.CohortError as exc:
        assert any(p.row == 4 and p.column == column for p in exc.problems), str(exc)
    except bm.DataError as exc:
        assert "o.csv" in str(exc) and ("row 4" in str(exc) or "header" in str(exc)), str(exc)


@settings(max_examples=200, deadline=None)
@given(text=st.text(max_size=20))
def test_escaped_cells_never_start_a_formula(text):
    out = bm.escape_formulas(pd.DataFrame({"a": [text]}))["a"].iloc[0]
    assert not out.lstrip(" ").startswith(bm.FORMULA_PREFIXES) or out.startswith("'")
    assert out in (text, "'" + text)


def test_every_text_of_a_table_is_escaped():
    """Issue 25: categorical columns, a string index, index and column names came out raw."""
    bad = "=HYPERLINK(\"http://x\")"
    df = pd.DataFrame({"cat": pd.Categorical([bad, "ok", bad]),
                       "str": pd.array(["+1", "-x", "@y"], dtype="string"),
                       "obj": [bad, 3, None], "num": [-1.5, 2.0, 3.0], bad: ["a", "b", "c"]},
                      index=pd.Index(["@idx", "i2", "-i3"], name="=name"))
    df.columns.name = "+cols"
    for index in (False, True):
        rows = list(csv.reader(io.StringIO(bm.csv_text(df, index=index), newline="")))
        cells = [c for row in rows for c in row if c not in ("-1.5",)]  # a number stays one
        assert not [c for c in cells if c.lstrip(" ").startswith(bm.FORMULA_PREFIXES)], rows
        assert ("'" + bad) in rows[0] and rows[1][int(index)] == "'" + bad
        assert (["'=name", "'@idx"] == [rows[0][0], rows[1][0]]) == index
    multi = df.set_index("str", append=True)
    rows = list(csv.reader(io.StringIO(bm.csv_text(multi, index=True), newline="")))
    assert rows[1][:2] == ["'@idx", "'+1"] and rows[0][:2] == ["'=name", "str"]
    assert df["cat"].dtype == "category" and df.index[0] == "@idx"  # the input is not changed


@settings(max_examples=100, deadline=None)
@given(values=st.lists(_cells, min_size=1, max_size=4), index=st.booleans())
def test_any_categorical_or_index_text_is_escaped(values, index):
    df = pd.DataFrame({"c": pd.Categorical(values)}, index=pd.Index(values, name=values[0]))
    rows = list(csv.reader(io.StringIO(bm.csv_text(df, index=index), newline="")))
    for cell in (c for row in rows for c in row):
        assert not cell.lstrip(" ").startswith(bm.FORMULA_PREFIXES) or cell.startswith("'")


@settings(max_examples=200, deadline=None)
@given(text=st.text(max_size=12), integer=st.booleans())
def test_numbers_are_ascii_digits_only(text, integer):
    """Issue 25: int("4_0") is 40 and int("\u0664") is 4; the command line takes neither."""
    import argparse
    import re

    from biomotion.cli._args import bounded

    parse = bounded("cycles" if integer else "fps", integer=integer)
    pattern = r"[+-]?[0-9]+" if integer else r"[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?"
    try:
        parse(text)
    except argparse.ArgumentTypeError as exc:
        assert repr(text) in str(exc) or "outside" in str(exc) or "digits" in str(exc)
    else:
        assert re.fullmatch(pattern, text.strip()), text


@settings(max_examples=100, deadline=None)
@given(text=st.text(max_size=12))
def test_any_fps_argument_is_parsed_or_named(text):
    import argparse

    from biomotion.cli._args import bounded

    parse = bounded("fps", integer=False)
    try:
        x = parse(text)
    except argparse.ArgumentTypeError as exc:
        assert "expected" in str(exc) or "outside" in str(exc) or "not a number" in str(exc)
    else:
        assert 10 <= x <= 1000


def test_trials_of_a_confined_cohort_carry_no_server_path(base, tmp_path):
    root = tmp_path / "uploads"
    csv_path = _uploaded(base, root, GOOD_CSV.decode())
    trial = bm.read_cohort(csv_path, confine=True).load_trial(0)
    assert trial.source == "trials/a.bvh"
    with pytest.raises(bm.DataError) as err:
        bm.analyse_strides(trial.with_values(trial.values[:30]), height_m=1.75)
    assert str(err.value).startswith("trials/a.bvh: ") and str(root) not in str(err.value)


def test_security_doc_states_every_limit():
    """docs/security.md's table of limits is the one the code enforces."""
    import re

    doc = (Path(__file__).resolve().parents[1] / "docs" / "security.md").read_text()
    rows = dict((m[0], (float(m[1]), float(m[2]))) for m in
                re.findall(r"^\| `(\w+)` \| ([\d.]+) \| ([\d.]+) \|", doc, re.M))
    assert rows == {k: (float(lo), float(hi)) for k, (lo, hi, _, _) in bm.LIMITS.items()}
