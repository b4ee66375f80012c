"""Physics of the BVH files the project writes (issue 10): feet, contact, flight, poses, arms.

Run from the repository root::

    python benchmarks/bench_physics.py               # both models, the whole grid, the lab
    python benchmarks/bench_physics.py --quick       # a 2 x 4 x 3 grid, no simulated-lab trials
    python benchmarks/bench_physics.py --json        # the JSON report on stdout
    python benchmarks/bench_physics.py -o out.json   # table on stdout, JSON to a file

Every figure comes from a written BVH file read back by pybvh and posed by
pybvh's own forward kinematics (``benchmarks/_independent_fk.py``; the heel,
which is not a joint, is added to pybvh's topology at the skeleton's heel
offset); bvhio, when installed, repeats a few cells as a cross-check.  The
measures are ``biomotion.contact_report`` on those positions.

Grid: sex x speeds 2.5-5.5 m/s (0.5 steps) x heights 1.55-1.95 m (0.1 steps),
age 30, BMI 22, 4 cycles at 120 fps, for generators fitted on
``simulated-lab`` and on ``hamner2013`` (skipped without ../shared), of the
library's default preset (``mixed``; ``--preset default`` for PCA + PLS).  Targets
(issue 10, "Done when"):

- stance-foot slide <= 3 % of the running speed, averaged over mid-stance;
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

The simulated lab's raw trials are measured the same way (slide and floor)
over their steady zones and over every stance.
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
sys.path.insert(0, str(HERE))

import biomotion as bm  # noqa: E402
from _independent_fk import bvhio_points, pybvh_points  # noqa: E402
from _report import emit_json, write_json  # noqa: E402

#: Force-plate contact of real runners (issue 10's table: Hamner et al., 10 runners):
#: speed (m/s) -> contact time (s), stride (s), flight fraction of the stride.
FORCE_PLATES = {2.0: (0.334, 0.742, 0.10), 3.0: (0.273, 0.716, 0.24),
                4.0: (0.238, 0.677, 0.30), 5.0: (0.218, 0.622, 0.30)}
TARGETS = {"slide_fraction": 0.03, "floor_mid_m": 0.01, "lowest_m": -0.01,
           "contact_rel": 0.10, "flight_points": 0.05, "acc_rel": 0.15, "speed_rel": 0.005,
           "seam_ratio": 1.005}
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


def cell(gen, sex, speed, height, folder: Path, bvhio: bool = False) -> dict:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cycle = gen.cycle(age=30.0, sex=sex, height_m=height, weight_kg=22.0 * height**2,
                          speed_m_s=speed)
    path = folder / f"{sex}_{speed:g}_{height:g}.bvh"
    cycle.to_bvh(path, n_cycles=N_CYCLES, fps=FPS)
    points, dt = pybvh_points(path, height)
    report = bm.contact_report(points, frame_time=dt)
    n = len(points["COM"])
    played = n * dt / N_CYCLES
    v = root_speed(points["Pelvis"][:, 0], dt, played)
    ct_fp, ff_fp = force_plate(speed)
    full = report.dropna(subset=["stride_s"])
    acc = report["flight_com_acc_g"].dropna()
    row = {
        "sex": sex, "speed_m_s": speed, "height_m": height, "stances": len(report),
        "slide_fraction": float(report["slide_fraction"].mean()),
        "floor_mid_m": float(report["floor_mid_m"].abs().max()),
        "lowest_m": float(report["lowest_m"].min()),
        "contact_time_s": float(report["contact_time_s"].median()),
        "contact_fp_s": ct_fp,
        "contact_rel": float(report["contact_time_s"].median() / ct_fp - 1.0),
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


def simulated_lab() -> dict:
    """Slide and floor of the simulated lab's raw trials (steady zones and every stance)."""
    cohort = bm.load_cohort("simulated-lab")
    truth = json.loads((cohort.path(0).parents[1] / "truth.json").read_text())
    by_file = {t["file"]: t for t in truth["trials"]}
    steady, every = [], []
    for i in range(len(cohort)):
        row = cohort.meta.iloc[i]
        t = by_file[str(row["file"])]
        if t["expected"] != "kept":
            continue
        points, dt = pybvh_points(cohort.path(i), float(row["height_m"]))
        rep = bm.contact_report(points, frame_time=dt)
        rep["speed_m_s"] = float(row["speed_m_s"])
        lo, hi = t["steady_zone_s"]
        every.append(rep)
        steady.append(rep[(rep.touchdown_s >= lo) & (rep.toe_off_s <= hi)])
    out = {"trials": len(steady), "zones": []}
    bands = ((0.0, 2.5), (2.5, 3.5), (3.5, 4.5), (4.5, 99.0))
    for name, reps in (("steady", steady), ("whole trial", every)):
        df = pd.concat(reps)
        for lo, hi in bands:
            d = df[(df.speed_m_s > lo) & (df.speed_m_s <= hi)]
            st = d[d.kind == "stance"]
            out["zones"].append({
                "zone": name, "speeds_m_s": [lo, min(hi, 6.0)], "stances": len(st),
                "touches": int((d.kind == "touch").sum()),
                "slide_fraction_mean": float(st.slide_fraction.mean()),
                "stances_over_3pct": float((st.slide_fraction > 0.03).mean()),
                "floor_mid_abs_max_m": float(st.floor_mid_m.abs().max()),
                "lowest_m": float(d.lowest_m.min()),
                "flight_fraction_median": float(st.flight_fraction.median())})
    return out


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
            "worst": worst(df), "extreme_inputs": extremes}


def worst(df: pd.DataFrame) -> dict:
    return {
        "slide_fraction_max": float(df.slide_fraction.max()),
        "floor_mid_abs_max_m": float(df.floor_mid_m.max()),
        "lowest_m_min": float(df.lowest_m.min()),
        "contact_rel_min": float(df.contact_rel.min()),
        "contact_rel_max": float(df.contact_rel.max()),
        "flight_points_min": float(df.flight_points.min()),
        "flight_points_max": float(df.flight_points.max()),
        "acc_rel_worst": float(df.acc_rel_worst.max()),
        "speed_rel_abs_max": float(df.speed_rel.abs().max()),
        "seam_ratio_max": float(df.seam_ratio.max()),
        "rom_violations": int(df.rom_violations.sum()),
        "flight_speed_ratio_median": float(df.flight_speed_ratio.median()),
        "flight_speed_ratio_max": float(df.flight_speed_ratio.max()),
        "hand_min_H": float(df.hand_min_H.min()), "hand_max_H": float(df.hand_max_H.max()),
        "bvhio_max_diff": float(df["bvhio_max_diff"].max()) if "bvhio_max_diff" in df else None,
    }


def table(result: dict) -> str:
    lines = []
    real = result.get("hands_real_range_H")
    for block in result["models"]:
        w = block["worst"]
        lines += [f"== {block['model']}, {block['preset']} preset ({len(block['cells'])} cells; "
                  f"contact timing from {block['contact_timing']})",
                  f"slide (mid-stance, / speed)     max {100 * w['slide_fraction_max']:.2f} %"
                  f"   (target <= 3 %)",
                  f"lowest point at mid-stance      max |{100 * w['floor_mid_abs_max_m']:.2f}| cm"
                  f"   (target <= 1 cm)",
                  f"lowest frame                    {100 * w['lowest_m_min']:.2f} cm"
                  f"   (target >= -1 cm)",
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
    lab = result.get("simulated_lab")
    if lab:
        lines.append(f"== simulated lab raw trials ({lab['trials']} kept trials; stances, touches "
                     "= contacts under 60 ms)")
        for z in lab["zones"]:
            lo, hi = z["speeds_m_s"]
            lines.append(f"{z['zone']:>11} {lo:.1f}-{hi:.1f} m/s: {z['stances']:4d} stances "
                         f"({z['touches']} touches), slide mean {100 * z['slide_fraction_mean']:.2f}"
                         f" %, {100 * z['stances_over_3pct']:.1f} % of stances over 3 %, "
                         f"mid-stance floor max |{100 * z['floor_mid_abs_max_m']:.2f}| cm, lowest "
                         f"{100 * z['lowest_m']:.2f} cm, flight {100 * z['flight_fraction_median']:.0f} %")
    return "\n".join(lines)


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
    blocks = [b for b in (model_block(m, args.quick, True, args.preset) for m in args.models)
              if b]
    arms = bm.datasets._calibration.DEFAULT_CALIBRATION.parent / "arms.json"
    result = {"models": blocks,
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
