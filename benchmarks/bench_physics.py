"""Physics of the BVH files the project writes (issues 10, 22): feet, contact, flight, body, legs.

Run from the repository root::

    python benchmarks/bench_physics.py               # both models, the whole grid, the lab
    python benchmarks/bench_physics.py --quick       # a 2 x 4 x 3 grid, no simulated-lab trials
    python benchmarks/bench_physics.py --json        # the JSON report on stdout
    python benchmarks/bench_physics.py -o out.json   # table on stdout, JSON to a file

Every figure comes from a written BVH file read back by pybvh and posed by
pybvh's own forward kinematics (``benchmarks/independent_fk.py``; the heel,
which is not a joint, is added to pybvh's topology at the skeleton's heel
offset); bvhio, when installed, repeats a few cells as a cross-check.  The
measures are ``biomotion.contact_report`` on those positions.

Grid: sex x speeds 2.5-5.5 m/s (0.5 steps) x heights 1.55-1.95 m (0.1 steps),
age 30, BMI 22, 4 cycles at 120 fps, for generators fitted on
``simulated-lab`` and on ``hamner2013`` (skipped without ../shared), of the
library's default preset (``mixed``; ``--preset default`` for PCA + PLS).  Targets
(issue 10, "Done when"):

- stance-foot slide <= 1 % of the running speed (issue 22; issue 10 asked 3 %), averaged over mid-stance;
- lowest foot point at mid-stance within +-1 cm of the floor, no frame below -1 cm;
- contact time within +-10 % of the force-plate contact times at the same speed
  (the issue's table, Hamner runners, interpolated; extrapolated linearly past
  5 m/s), flight fraction within +-5 points;
- centre-of-mass vertical acceleration in flight within 15 % of g;
- forward speed within 0.5 % of the asked speed; the loop seam no larger
  than the largest step inside the file (ratio <= 1.005);
- no joint angle beyond the range-of-motion table, here also at extreme inputs;
- the hands' lateral distance from the trunk line within the real range
  (Hamner's arm coordinates on the Holzbaur arm, ``calibration/arms.json``).

and, issue 22, the whole body beside real runners measured by the same code in
the same run (the 32 Hamner & Delp 2013 trials in ../shared: each read by the
project's ``.mot`` reader, its belt speed added to the pelvis, written by its
BVH writer and read back by pybvh, its stances from its force plates):

- pelvis sway per stride <= 5 cm and within the real range; forward ground speed
  within 0.80-1.17 x its stride mean; vertical range 5-11 cm; step width (balls of
  the feet in stance) within the real range (``biomotion.body_report``);
- stance slide <= 1 % of speed; contact time with the foot within 1 cm of the floor
  within +-10 % of the force plates; the file's touchdowns and toe-offs (first and last
  contact frame) within one frame of the timing the cycle reports
  (``Cycle.contact_phases``), and so its flight;
- the written leg angles (pybvh's channels) within 2 deg RMS and 5 deg max of the
  model's curves (``Cycle.to_motion(root="model")``, the same frames) per hip, knee
  and ankle channel; the stance knee flexion peak within 2 deg;
- root + locking of a 4-cycle file <= 15 ms (``Cycle.to_motion``, wall time per cell).

The simulated lab's raw trials are measured the same way (slide and floor)
over their steady zones and over every stance, as recorded and as the body (the
planted segment offsets taken out).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent

import biomotion as bm  # noqa: E402
from independent_fk import bvhio_points, pybvh_points  # noqa: E402  (benchmarks/, beside this)
from report import emit_json, write_json  # noqa: E402

#: Force-plate contact of real runners (issue 10's table: Hamner et al., 10 runners):
#: speed (m/s) -> contact time (s), stride (s), flight fraction of the stride.
FORCE_PLATES = {2.0: (0.334, 0.742, 0.10), 3.0: (0.273, 0.716, 0.24),
                4.0: (0.238, 0.677, 0.30), 5.0: (0.218, 0.622, 0.30)}
TARGETS = {"slide_fraction": 0.01, "floor_mid_m": 0.01, "lowest_m": -0.01,
           "contact_rel": 0.10, "flight_points": 0.05, "acc_rel": 0.15, "speed_rel": 0.005,
           "seam_ratio": 1.005, "sway_m": 0.05, "speed_ratio": (0.80, 1.17),
           "vertical_m": (0.05, 0.11), "rms_deg": 2.0, "max_deg": 5.0, "knee_peak_deg": 2.0,
           "lock_ms": 15.0}
HAMNER = bm.shared_datasets() / "hamner2013-running"
#: The leg angles held to the model's curves (hip, knee, ankle; the toes bend freely).
JOINTS = tuple(v for v in bm.LEG_VARIABLES if "Toe" not in v)
SEXES = ("M", "F")
SPEEDS = tuple(np.round(np.arange(2.5, 5.51, 0.5), 2))
HEIGHTS = tuple(np.round(np.arange(1.55, 1.951, 0.1), 2))
N_CYCLES, FPS = 4, 120.0


def force_plate(speed: float) -> tuple[float, float]:
    """Contact time (s) and flight fraction of the table at a speed (linear, extrapolated)."""
    v = np.array(sorted(FORCE_PLATES))
    ct = np.array([FORCE_PLATES[k][0] for k in v])
    ff = np.array([FORCE_PLATES[k][2] for k in v])

    def lin(y):
        if speed > v[-1]:
            return y[-1] + (y[-1] - y[-2]) * (speed - v[-1]) / (v[-1] - v[-2])
        return float(np.interp(speed, v, y))
    return lin(ct), min(lin(ff), ff.max())


def root_speed(x: np.ndarray, dt: float, period: float) -> float:
    """Mean forward speed of a root path: a line plus a periodic part (15 harmonics)."""
    t = np.arange(len(x)) * dt
    cols = [t, np.ones_like(t)]
    for k in range(1, 16):
        w = 2 * np.pi * k * t / period
        cols += [np.cos(w), np.sin(w)]
    return float(np.linalg.lstsq(np.column_stack(cols), x, rcond=None)[0][0])


def seam_ratio(points: dict, step: float) -> float:
    """Largest joint step across the loop seam over the largest step inside the file."""
    pos = np.stack([p for k, p in points.items() if k != "COM"], axis=1)  # (n, k, 3)
    inside = np.linalg.norm(np.diff(pos, axis=0), axis=2).max()
    nxt = pos[0] + np.array([step, 0.0, 0.0])
    return float(np.linalg.norm(nxt - pos[-1], axis=1).max() / inside)


def hand_lateral(path: Path, height: float) -> tuple[float, float]:
    """Min and max over the file of the hands' distance from the trunk's midplane (/ H).

    The mid-hand (half the hand segment) in the thorax (T8) frame, by pybvh's
    forward kinematics; both hands pooled.
    """
    import pybvh

    bvh = pybvh.read_bvh_file(str(path), world_up="+y")
    pos = bvh.node_positions() / 100.0
    idx = bvh.node_index
    _, rot = bvh.to_rotmat()  # local rotations; the thorax frame is their product
    chain = ["Pelvis", "L5", "L3", "T12", "T8"]
    j = {name: i for i, name in enumerate(bvh.joint_names)}
    R = rot[:, j[chain[0]]]
    for seg in chain[1:]:
        R = R @ rot[:, j[seg]]
    out = []
    for side in ("Right", "Left"):
        mid = 0.5 * (pos[:, idx[f"{side}Hand"]] + pos[:, bvh.joint_tips[f"{side}Hand"]])
        rel = np.einsum("nji,nj->ni", R, mid - pos[:, idx["T8"]])
        out.append(np.abs(rel[:, 2]) / height)
    d = np.concatenate(out)
    return float(d.min()), float(d.max())


def rom_violations(path: Path) -> int:
    """Angle samples of the file outside the range-of-motion table (pybvh's channels)."""
    import pybvh

    bvh = pybvh.read_bvh_file(str(path), world_up="+y")
    angles = np.degrees(bvh.joint_angles)  # (n, 23, 3) in each joint's channel order
    names = bvh.joint_names
    count = 0
    for name, (lo, hi) in bm.ROM_LIMITS.items():
        seg, axis = name.split(".")
        k = bvh.euler_orders[names.index(seg)].lower().index(axis)
        a = angles[:, names.index(seg), k]
        count += int(((a < lo - 1e-6) | (a > hi + 1e-6)).sum())
    return count


def pybvh_angles(path: Path) -> np.ndarray:
    """A BVH file's joint angles (n, 72 with the root's 3 translations 0) by pybvh, in
    ``biomotion.VARIABLES`` order (deg)."""
    import pybvh

    bvh = pybvh.read_bvh_file(str(path), world_up="+y")
    angles = np.degrees(bvh.joint_angles)
    out = np.zeros((len(angles), len(bm.VARIABLES)))
    for j, seg in enumerate(bm.SEGMENTS):
        k = bvh.joint_names.index(seg)
        order = bvh.euler_orders[k].lower()
        for axis in "zxy":
            out[:, bm.VARIABLES.index(f"{seg}.{axis}")] = angles[:, k, order.index(axis)]
    return out


def loop_jerk(values: np.ndarray) -> np.ndarray:
    """Largest |second difference| per column of a looping series (n, k): how much the
    per-frame change jumps from one frame to the next (a pop), seam included."""
    a = np.vstack([values[-1:], values, values[:1]])
    return np.abs(np.diff(a, 2, axis=0)).max(axis=0)


def pelvis_acc_g(pelvis_y: np.ndarray, dt: float) -> float:
    """Largest vertical acceleration (in g) of a looping pelvis height (n,), frame to frame."""
    return float(loop_jerk(pelvis_y[:, None])[0] / dt ** 2 / 9.81)


def legs_and_timing(cycle, path: Path, report: pd.DataFrame, dt: float, n: int) -> dict:
    """The written legs against the model's curves, and the file's contact against the
    timing the cycle reports."""
    model = cycle.to_motion(n_cycles=N_CYCLES, fps=FPS, root="model").values
    written = pybvh_angles(path)
    table = bm.joint_corrections(written, model, JOINTS)
    knee = bm.VARIABLES.index("RightLowerLeg.z")
    stances = report[(report.kind == "stance") & (report.side == "right")]
    peaks = [abs(np.max(-written[a:b + 1, knee]) - np.max(-model[a:b + 1, knee]))
             for a, b in zip((stances.touchdown_s / dt).round().astype(int),
                             (stances.toe_off_s / dt).round().astype(int))]
    held, played = cycle.contact_phases(), n * dt / N_CYCLES
    # each stance's first and last contact frame against the reported touchdown and toe-off
    off = []
    for side, start, end in (("right", 0.0, held.right_toe_off),
                             ("left", held.left_strike, held.left_toe_off)):
        rows = report[(report.kind == "stance") & (report.side == side)]
        k = np.round(rows.touchdown_s / played - start)
        off += [np.abs(rows.touchdown_s - (k + start) * played).max(),
                np.abs(rows.toe_off_s - (k + end) * played).max()]
    full = report.dropna(subset=["stride_s"])
    cols = [bm.VARIABLES.index(v) for v in JOINTS]
    return {"rms_deg_max": float(table.rms_deg.max()), "max_deg_max": float(table.max_deg.max()),
            "legs_jerk_deg": float(loop_jerk(written[:, cols]).max()),
            "legs_jerk_model_deg": float(loop_jerk(model[:, cols]).max()),
            "pelvis_acc_model_g": pelvis_acc_g(model[:, 1], dt),
            "worst_joint": str(table.variable[table.max_deg.idxmax()]),
            "knee_peak_deg": float(np.max(peaks)) if peaks else np.nan,
            "timing_frames": float(max(off) / dt),
            "flight_vs_timing": float((full.flight_fraction - held.flight_fraction).abs().max()),
            "held_vs_predicted": (float(held.right_toe_off / cycle.contact.right_toe_off)
                                  if cycle.contact is not None else np.nan)}


def lock_ms(cycle, repeats: int = 3) -> float:
    """Wall time (ms) of ``to_motion`` for a 4-cycle file: the pelvis path and the locking,
    the best of ``repeats`` (the least disturbed by other jobs on a shared machine)."""
    times = []
    for _ in range(repeats):
        cycle._strides.clear()  # no solve kept from an earlier call
        start = time.perf_counter()
        cycle.to_motion(n_cycles=N_CYCLES, fps=FPS)
        times.append(time.perf_counter() - start)
    return 1000 * min(times)


def body_row(points: dict, dt: float, stances=None) -> dict:
    """Worst-stride whole-body figures of ``biomotion.body_report``."""
    body = bm.body_report(points, frame_time=dt, stances=stances)
    return {"sway_m": float(body.sway_m.max()),
            "speed_min_ratio": float(body.speed_min_ratio.min()),
            "speed_max_ratio": float(body.speed_max_ratio.max()),
            "vertical_min_m": float(body.vertical_range_m.min()),
            "vertical_max_m": float(body.vertical_range_m.max()),
            "step_width_m": float(body.step_width_m.median())}


def cell(gen, sex, speed, height, folder: Path, bvhio: bool = False) -> dict:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cycle = gen.cycle(age=30.0, sex=sex, height_m=height, weight_kg=22.0 * height**2,
                          speed_m_s=speed)
    path = folder / f"{sex}_{speed:g}_{height:g}.bvh"
    elapsed = lock_ms(cycle)
    cycle.to_bvh(path, n_cycles=N_CYCLES, fps=FPS)
    points, dt = pybvh_points(path, height)
    report = bm.contact_report(points, frame_time=dt)
    wide = bm.contact_report(points, frame_time=dt, contact_tol_m=0.01)
    n = len(points["COM"])
    played = n * dt / N_CYCLES
    v = root_speed(points["Pelvis"][:, 0], dt, played)
    ct_fp, ff_fp = force_plate(speed)
    stances = report[report.kind == "stance"]
    full = report.dropna(subset=["stride_s"])
    acc = report["flight_com_acc_g"].dropna()
    row = {
        "sex": sex, "speed_m_s": speed, "height_m": height, "stances": len(report),
        # stances (a toe grazing the floor in swing is a touch: counted, not a stance)
        "slide_fraction": float(stances.slide_fraction.mean()),
        "floor_mid_m": float(stances.floor_mid_m.abs().max()),
        "lowest_m": float(report["lowest_m"].min()),
        "touches": int((report.kind == "touch").sum()),
        "contact_time_s": float(stances.contact_time_s.median()),
        "contact_fp_s": ct_fp,
        "contact_rel": float(stances.contact_time_s.median() / ct_fp - 1.0),
        "flight_fraction": float(full["flight_fraction"].median()),
        "flight_fp": ff_fp,
        "flight_points": float(full["flight_fraction"].median() - ff_fp),
        "acc_rel_worst": float((acc - 1.0).abs().max()) if len(acc) else np.nan,
        "flight_speed_ratio": float(report["flight_speed_ratio"].median()),
        "speed_rel": v / speed - 1.0,
        "seam_ratio": seam_ratio(points, speed * played * N_CYCLES),
        "rom_violations": rom_violations(path),
        "rom_scale": cycle.rom_scale,
        "contact_source": cycle.contact.source if cycle.contact else "",
        "warnings": sorted({type(w.message).__name__ for w in caught}),
        "contact_1cm_rel": float(wide[(wide.kind == "stance")].contact_time_s.median() / ct_fp
                                 - 1.0),
        "lock_ms": elapsed,
        "pelvis_acc_g": pelvis_acc_g(points["Pelvis"][:, 1], dt),
        **body_row(points, dt), **legs_and_timing(cycle, path, report, dt, n),
    }
    row["hand_min_H"], row["hand_max_H"] = hand_lateral(path, height)
    if bvhio:
        other = bvhio_points(path, height)
        if other is not None:
            r2 = bm.contact_report(other[0], frame_time=other[1])
            cols = ["slide_fraction", "floor_mid_m", "lowest_m", "contact_time_s",
                    "flight_com_acc_g"]
            row["bvhio_max_diff"] = float(np.nanmax(np.abs(r2[cols].to_numpy()
                                                           - report[cols].to_numpy())))
    return row


def extreme_inputs(gen, folder: Path) -> dict:
    """Range-of-motion violations in files written far outside the training range."""
    rows = []
    for speed in (0.5, 1.0, 7.0, 8.0, 10.0, 12.0):
        for height in (1.2, 1.75, 2.4):
            for sex in SEXES:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    c = gen.cycle(age=70.0, sex=sex, height_m=height,
                                  weight_kg=30.0 * height**2, speed_m_s=speed)
                    path = folder / "extreme.bvh"
                    c.to_bvh(path, n_cycles=1, fps=60.0)
                rows.append({"speed_m_s": speed, "height_m": height, "sex": sex,
                             "rom_violations": rom_violations(path), "rom_scale": c.rom_scale})
    df = pd.DataFrame(rows)
    return {"files": len(df), "files_with_violations": int((df.rom_violations > 0).sum()),
            "rom_scale_min": float(df.rom_scale.min())}


def _lab_reports(cohort, i: int, t: dict, folder: Path):
    """``contact_report`` of a lab trial's file as recorded, and of its body (the planted
    segment offsets taken out, written again and read back by pybvh)."""
    height = float(cohort.meta.iloc[i]["height_m"])
    points, dt = pybvh_points(cohort.path(i), height)
    recorded = bm.contact_report(points, frame_time=dt)
    motion = bm.read_bvh(cohort.path(i))
    values = motion.values.copy()
    for seg, off in t["offsets_deg"].items():
        j = 3 + 3 * bm.SEGMENTS.index(seg)
        values[:, j:j + 3] -= off
    bm.write_bvh(bm.Motion(values, motion.frame_time), folder / "body.bvh",
                 skeleton=bm.Skeleton.from_height(height))
    points, dt = pybvh_points(folder / "body.bvh", height)
    return recorded, bm.contact_report(points, frame_time=dt)


def simulated_lab() -> dict:
    """Slide and floor of the simulated lab's raw trials (steady zones and every stance),
    as recorded and as the body."""
    cohort = bm.load_cohort("simulated-lab")
    truth = json.loads((cohort.path(0).parents[1] / "truth.json").read_text())
    by_file = {t["file"]: t for t in truth["trials"]}
    reports = {"recorded": ([], []), "body": ([], [])}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(len(cohort)):
            t = by_file[str(cohort.meta.iloc[i]["file"])]
            if t["expected"] != "kept":
                continue
            lo, hi = t["steady_zone_s"]
            for kind, rep in zip(reports, _lab_reports(cohort, i, t, Path(tmp))):
                rep["speed_m_s"] = float(cohort.meta.iloc[i]["speed_m_s"])
                reports[kind][0].append(rep[(rep.touchdown_s >= lo) & (rep.toe_off_s <= hi)])
                reports[kind][1].append(rep)
    out = {"trials": len(reports["body"][0]), "zones": []}
    bands = ((0.0, 2.5), (2.5, 3.5), (3.5, 4.5), (4.5, 99.0))
    for kind, (steady, every) in reports.items():
        for name, reps in (("steady", steady), ("whole trial", every)):
            df = pd.concat(reps)
            for lo, hi in bands:
                d = df[(df.speed_m_s > lo) & (df.speed_m_s <= hi)]
                st = d[d.kind == "stance"]
                out["zones"].append({
                    "file": kind, "zone": name, "speeds_m_s": [lo, min(hi, 6.0)],
                    "stances": len(st), "touches": int((d.kind == "touch").sum()),
                    "slide_fraction_mean": float(st.slide_fraction.mean()),
                    "stances_over_1pct": float((st.slide_fraction > 0.01).mean()),
                    "floor_mid_abs_max_m": float(st.floor_mid_m.abs().max()),
                    "lowest_m": float(d.lowest_m.min()),
                    "flight_fraction_median": float(st.flight_fraction.median())})
    return out


def real_runners(folder: Path = HAMNER) -> dict | None:
    """The whole-body figures of the real Hamner trials, measured as the written files are.

    Each trial: the project's ``.mot`` reader at the runner's height, the belt speed
    added to the pelvis (the ground moves under a treadmill runner), written by the
    project's BVH writer and read back by pybvh; its stances from its force plates.
    Returns the range over trials of each trial's median stride.
    """
    if not folder.is_dir():
        return None
    cohort = bm.read_hamner(folder)
    medians = []
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "real.bvh"
        for i in range(len(cohort)):
            row = cohort.meta.iloc[i]
            path, height = cohort.path(i), float(row["height_m"])
            motion = bm.read_mot(path, height_m=height)
            values = motion.values.copy()
            values[:, 0] += float(row["speed_m_s"]) * motion.frame_time * np.arange(len(values))
            bm.write_bvh(bm.Motion(values, motion.frame_time, motion.observed,
                                   skeleton=motion.skeleton), out)
            points, dt = pybvh_points(out, height)
            grf = folder / "grf" / path.name.replace("_ik_coords", "_grf_forces")
            events = bm.force_plate_events(bm.read_grf(grf))
            stances = {side: [(s - motion.start_time, off - motion.start_time)
                              for s in getattr(events, f"{side}_s")
                              for off in [events.contact_time(side, s)[0]] if np.isfinite(off)]
                       for side in ("right", "left")}
            body = bm.body_report(points, frame_time=dt, stances=stances)
            row = body.drop(columns=["start_s", "end_s"]).median()
            # not a loop: the trial's own frames only
            y = points["Pelvis"][:, 1]
            row["pelvis_acc_g"] = float(np.abs(np.diff(y, 2)).max() / dt ** 2 / 9.81)
            medians.append(row)
    df = pd.DataFrame(medians)
    return {"trials": len(df), **{f"{col}_range": [float(df[col].min()), float(df[col].max())]
                                  for col in df.columns}}


def model_block(name: str, quick: bool, bvhio: bool, preset: str) -> dict | None:
    try:
        obs, _ = bm.load_observations(name)
    except Exception as exc:  # hamner2013 without ../shared
        print(f"{name}: skipped ({exc})", file=sys.stderr)
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gen = bm.BioMotionGenerator.from_preset(preset).fit(obs)
    speeds = SPEEDS[::2] if quick else SPEEDS
    heights = HEIGHTS[::2] if quick else HEIGHTS
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for k, (sex, speed, height) in enumerate(
                (s, v, h) for s in SEXES for v in speeds for h in heights):
            rows.append(cell(gen, sex, float(speed), float(height), folder,
                             bvhio=bvhio and k % 12 == 0))
        extremes = extreme_inputs(gen, folder)
    df = pd.DataFrame(rows)
    return {"model": name, "preset": preset, "contact_timing": gen.contact_.source_, "cells": rows,
            "worst": worst(df), "extreme_inputs": extremes, "frame": df}


def contact_worst(df: pd.DataFrame) -> dict:
    """The worst feet, contact and flight figures of a set of files (bench_crowd's too)."""
    return {
        "slide_fraction_max": float(df.slide_fraction.max()),
        "floor_mid_abs_max_m": float(df.floor_mid_m.max()),
        "lowest_m_min": float(df.lowest_m.min()),
        "contact_rel_min": float(df.contact_rel.min()),
        "contact_rel_max": float(df.contact_rel.max()),
        "flight_points_min": float(df.flight_points.min()),
        "flight_points_max": float(df.flight_points.max()),
        "acc_rel_worst": float(df.acc_rel_worst.max()),
        "rom_violations": int(df.rom_violations.sum())}


def worst(df: pd.DataFrame) -> dict:
    return {
        **contact_worst(df),
        "speed_rel_abs_max": float(df.speed_rel.abs().max()),
        "seam_ratio_max": float(df.seam_ratio.max()),
        "flight_speed_ratio_median": float(df.flight_speed_ratio.median()),
        "flight_speed_ratio_max": float(df.flight_speed_ratio.max()),
        "hand_min_H": float(df.hand_min_H.min()), "hand_max_H": float(df.hand_max_H.max()),
        "bvhio_max_diff": float(df["bvhio_max_diff"].max()) if "bvhio_max_diff" in df else None,
        "touches": int(df.touches.sum()),
        "sway_m_max": float(df.sway_m.max()),
        "speed_ratio_range": [float(df.speed_min_ratio.min()), float(df.speed_max_ratio.max())],
        "vertical_range_m": [float(df.vertical_min_m.min()), float(df.vertical_max_m.max())],
        "step_width_m": [float(df.step_width_m.min()), float(df.step_width_m.max())],
        "contact_1cm_rel": [float(df.contact_1cm_rel.min()), float(df.contact_1cm_rel.max())],
        "rms_deg_max": float(df.rms_deg_max.max()), "max_deg_max": float(df.max_deg_max.max()),
        "knee_peak_deg_max": float(df.knee_peak_deg.max()),
        "timing_frames_max": float(df.timing_frames.max()),
        "flight_vs_timing_max": float(df.flight_vs_timing.max()),
        "held_vs_predicted_min": float(df.held_vs_predicted.min()),
        "pelvis_acc_g_max": float(df.pelvis_acc_g.max()),
        "pelvis_acc_model_g_max": float(df.pelvis_acc_model_g.max()),
        "legs_jerk_deg_max": float(df.legs_jerk_deg.max()),
        "legs_jerk_model_deg_max": float(df.legs_jerk_model_deg.max()),
        "lock_ms": [float(df.lock_ms.median()), float(df.lock_ms.quantile(0.95)),
                    float(df.lock_ms.max())],
    }


def misses(df: pd.DataFrame, real: dict | None) -> dict:
    """Per target, the cells (sex, speed, height) that miss it."""
    tests = {
        "slide <= 1 %": df.slide_fraction > TARGETS["slide_fraction"],
        "floor at mid-stance +-1 cm": df.floor_mid_m > TARGETS["floor_mid_m"],
        "no frame below -1 cm": df.lowest_m < TARGETS["lowest_m"],
        "contact (1 cm) +-10 % of force plates": df.contact_1cm_rel.abs() > TARGETS["contact_rel"],
        "contact (2 mm) +-10 % of force plates": df.contact_rel.abs() > TARGETS["contact_rel"],
        "flight acceleration 15 % of g": df.acc_rel_worst > TARGETS["acc_rel"],
        "file timing = reported timing (1 frame)": df.timing_frames > 1.0 + 1e-6,
        "sway <= 5 cm": df.sway_m > TARGETS["sway_m"],
        "forward speed 0.80-1.17": (df.speed_min_ratio < TARGETS["speed_ratio"][0])
        | (df.speed_max_ratio > TARGETS["speed_ratio"][1]),
        "vertical range 5-11 cm": (df.vertical_min_m < TARGETS["vertical_m"][0])
        | (df.vertical_max_m > TARGETS["vertical_m"][1]),
        "leg angles <= 2 deg RMS": df.rms_deg_max > TARGETS["rms_deg"],
        "leg angles <= 5 deg max": df.max_deg_max > TARGETS["max_deg"],
        "stance knee peak <= 2 deg": df.knee_peak_deg > TARGETS["knee_peak_deg"],
        "seam <= 1.005": df.seam_ratio > TARGETS["seam_ratio"],
        "root + locking <= 15 ms": df.lock_ms > TARGETS["lock_ms"],
    }
    if real:
        lo, hi = real["step_width_m_range"]
        tests["step width within the real range"] = (df.step_width_m < lo) | (df.step_width_m > hi)
    return {name: [f"{r.sex} {r.speed_m_s:g} m/s {r.height_m:g} m" for r in df[bad].itertuples()]
            for name, bad in tests.items()}


def table(result: dict) -> str:
    lines = []
    real = result.get("hands_real_range_H")
    for block in result["models"]:
        w = block["worst"]
        lines += [f"== {block['model']}, {block['preset']} preset ({len(block['cells'])} cells; "
                  f"contact timing from {block['contact_timing']})",
                  f"slide (mid-stance, / speed)     max {100 * w['slide_fraction_max']:.2f} %"
                  f"   (target <= 1 %)",
                  f"lowest point at mid-stance      max |{100 * w['floor_mid_abs_max_m']:.2f}| cm"
                  f"   (target <= 1 cm)",
                  f"lowest frame                    {100 * w['lowest_m_min']:.2f} cm"
                  f"   (target >= -1 cm); {w['touches']} swing-foot touches in the grid",
                  f"contact time vs force plates    {100 * w['contact_rel_min']:+.1f} to "
                  f"{100 * w['contact_rel_max']:+.1f} %   (target +-10 %)",
                  f"flight fraction vs force plates {100 * w['flight_points_min']:+.1f} to "
                  f"{100 * w['flight_points_max']:+.1f} points   (target +-5)",
                  f"COM vertical accel. in flight   worst {100 * w['acc_rel_worst']:.2f} % off g"
                  f"   (target <= 15 %)",
                  f"forward speed                   worst {100 * w['speed_rel_abs_max']:.3f} %"
                  f"   (target <= 0.5 %)",
                  f"loop seam / largest step        max {w['seam_ratio_max']:.3f}"
                  f"   (target <= 1.005)",
                  f"angles beyond the ROM table     {w['rom_violations']} in the grid, "
                  f"{block['extreme_inputs']['files_with_violations']} of "
                  f"{block['extreme_inputs']['files']} files at extreme inputs (min scale "
                  f"{block['extreme_inputs']['rom_scale_min']:.2f})",
                  f"flight / stance COM speed       median {w['flight_speed_ratio_median']:.2f}, "
                  f"max {w['flight_speed_ratio_max']:.2f}   (real running ~1; no target)",
                  f"hands from the trunk midplane   {w['hand_min_H']:.3f}-{w['hand_max_H']:.3f} H"
                  + (f"   (real {real[0]:.3f}-{real[1]:.3f} H)" if real else ""),
                  ]
        if w["bvhio_max_diff"] is not None:
            lines.append(f"bvhio vs pybvh, report figures max |diff| {w['bvhio_max_diff']:.2e}")
        lines += body_lines(w, result.get("real_runners"))
        for name, cells in block["misses"].items():
            if cells:
                lines.append(f"  MISSED {name}: {len(cells)} cells ({', '.join(cells[:6])}"
                             + (", ..." if len(cells) > 6 else "") + ")")
    lab = result.get("simulated_lab")
    if lab:
        lines.append(f"== simulated lab raw trials ({lab['trials']} kept trials; stances, touches "
                     "= contacts under 60 ms)")
        for z in lab["zones"]:
            lo, hi = z["speeds_m_s"]
            lines.append(f"{z['file']:>8} {z['zone']:>11} {lo:.1f}-{hi:.1f} m/s: "
                         f"{z['stances']:4d} stances ({z['touches']} touches), slide mean "
                         f"{100 * z['slide_fraction_mean']:.2f} %, "
                         f"{100 * z['stances_over_1pct']:.1f} % of stances over 1 %, "
                         f"mid-stance floor max |{100 * z['floor_mid_abs_max_m']:.2f}| cm, lowest "
                         f"{100 * z['lowest_m']:.2f} cm, flight {100 * z['flight_fraction_median']:.0f} %")
    return "\n".join(lines)


def body_lines(w: dict, real: dict | None) -> list[str]:
    """The issue-22 rows of a model's block, beside the real runners' ranges."""
    def span(key, scale=100.0, fmt=".1f"):
        if not real:
            return ""
        lo, hi = real[key]
        return f"   (real {scale * lo:{fmt}}-{scale * hi:{fmt}})"

    lo_s, hi_s = w["speed_ratio_range"]
    return [
        f"pelvis sway per stride          max {100 * w['sway_m_max']:.1f} cm   (target <= 5)"
        + span("sway_m_range"),
        f"forward speed / stride mean     {lo_s:.2f}-{hi_s:.2f}   (target 0.80-1.17)"
        + (f"   (real {real['speed_min_ratio_range'][0]:.2f}-"
           f"{real['speed_max_ratio_range'][1]:.2f})" if real else ""),
        f"vertical range per stride       {100 * w['vertical_range_m'][0]:.1f}-"
        f"{100 * w['vertical_range_m'][1]:.1f} cm   (target 5-11)" + span("vertical_range_m_range"),
        f"step width (balls in stance)    {100 * w['step_width_m'][0]:.1f}-"
        f"{100 * w['step_width_m'][1]:.1f} cm" + span("step_width_m_range"),
        f"contact (1 cm) vs force plates  {100 * w['contact_1cm_rel'][0]:+.1f} to "
        f"{100 * w['contact_1cm_rel'][1]:+.1f} %   (target +-10 %)",
        f"touchdowns, toe-offs vs reported max {w['timing_frames_max']:.2f} frames, flight "
        f"{100 * w['flight_vs_timing_max']:.1f} points   (target <= 1 frame)",
        f"held / predicted toe-off        min {w['held_vs_predicted_min']:.2f}   (1: held to the "
        "prediction)",
        f"leg angles vs the model's       RMS max {w['rms_deg_max']:.2f}, max {w['max_deg_max']:.2f}"
        f" deg   (target 2, 5); stance knee peak {w['knee_peak_deg_max']:.2f} deg (target 2)",
        f"pelvis vertical acceleration    max {w['pelvis_acc_g_max']:.1f} g   (the model's path "
        f"{w['pelvis_acc_model_g_max']:.1f} g; no target)" + span("pelvis_acc_g_range", 1.0),
        f"legs' frame-to-frame jump       max {w['legs_jerk_deg_max']:.1f} deg   (the model's "
        f"{w['legs_jerk_model_deg_max']:.1f} deg; no target: a pop)",
        f"root + locking, 4 cycles        median {w['lock_ms'][0]:.1f}, p95 {w['lock_ms'][1]:.1f},"
        f" max {w['lock_ms'][2]:.1f} ms   (target <= 15)",
    ]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a smaller grid, no lab trials")
    parser.add_argument("--json", action="store_true", help="JSON on stdout, no table")
    parser.add_argument("-o", "--output", help="also write the JSON to this file")
    parser.add_argument("--models", nargs="+", default=["simulated-lab", "hamner2013"])
    parser.add_argument("--preset", default=bm.DEFAULT_PRESET, choices=list(bm.PRESETS),
                        help="the generators' preset (default: the library's, %(default)s)")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    real = real_runners()  # the reference, measured by the same code in the same run
    blocks = [b for b in (model_block(m, args.quick, True, args.preset) for m in args.models)
              if b]
    for block in blocks:
        block["misses"] = misses(block.pop("frame"), real)
    arms = bm.DEFAULT_CALIBRATION.parent / "arms.json"
    result = {"models": blocks, "real_runners": real,
              "hands_real_range_H": json.loads(arms.read_text())["hand_lateral_range_H"],
              "simulated_lab": None if args.quick else simulated_lab()}
    result["seconds"] = round(time.perf_counter() - start, 1)
    if args.json:
        emit_json(result, args.output)
    else:
        print(table(result))
        write_json(result, args.output, default=float)
    return 0


if __name__ == "__main__":
    sys.exit(main())
