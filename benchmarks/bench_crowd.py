"""Sampled individuals (issue 21): as varied as real runners, hard to tell from them, physical.

Run from the repository root::

    python benchmarks/bench_crowd.py                 # every cohort, about 5 minutes
    python benchmarks/bench_crowd.py --quick         # 1 sample seed, 20 physics runners
    python benchmarks/bench_crowd.py -o crowd.json   # the table, and the JSON report

Per cohort (simulated-lab; hamner2013, skipped without ../shared; bmc-ric)
and model (the ``mixed`` default and the ``paper`` preset), one
leave-one-runner-out validation with ``sample_seed`` gives each held-out
observation a sampled counterpart from the fold that held its runner out
(one individual per held-out runner, a new stride draw per observation;
``biomotion.validate``), and beside it the conditional mean (the held-out
prediction).  Measured on those, against the real held-out strides:

- C2ST: ``biomotion.c2st`` (random forest, 300 trees, on 10 PCA features of
  the 50 x 72 cycle, runner-grouped 6-fold CV; 0.5 is indistinguishable),
  for sample seeds 0-4 (mean and range) and for the conditional mean;
- not a copy: ``biomotion.nearest_distance_ratio`` (median over observations
  of the distance to the nearest other runner's real stride, sampled over
  real, in the cohort's first 10 PCs);
- spread: ``biomotion.spread_ratio`` over the moving angles' curve samples
  (residual SD around each set's own speed trend, sampled over real);
- ``biomotion.energy_test`` (999 permutations);

then the physics of 50 sampled individuals per model fitted on the whole
cohort (inputs by ``biomotion.crowd_inputs`` over its training ranges, speeds
2.5-5.5 m/s as in ``bench_physics.py``), beside the average runner at the same
inputs,
written as 4-cycle BVH files at 120 fps, read back by pybvh
(``independent_fk.py``) and measured by ``biomotion.contact_report`` against
the targets of ``bench_physics.py``; a speed ramp (3 -> 4.5 m/s over 8
cycles, one sampled individual) measured the same way, with the largest joint
step at a cycle boundary over the largest elsewhere; and the speed of 1,000
sampled cycles and of a 20-runner crowd of 4-cycle BVH files.
Targets (issue 21): C2ST 0.40-0.60 on the simulated lab; nearest ratio >=
0.8; spread median 0.8-1.2 and within +-30 % for >= 70 % of the cells;
1,000 cycles <= 1 s; the crowd <= 3 s.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

import biomotion as bm  # noqa: E402
from independent_fk import pybvh_points  # noqa: E402  (benchmarks/, beside this script)
from report import write_json  # noqa: E402
from bench_physics import TARGETS, contact_worst, force_plate, rom_violations  # noqa: E402

COHORTS = ("simulated-lab", "hamner2013", "bmc-ric")
MODELS = {"generator": "mixed", "paper": "paper"}
PHYSICS_COHORTS = ("simulated-lab", "hamner2013")
#: Speeds of the physics runners: bench_physics.py's grid, where the average runner's targets
#: are set (below 2.5 m/s the average runner's own stances already slide).
PHYSICS_SPEEDS = (2.5, 5.5)


def realism(obs, seeds) -> dict:
    """Every realism figure of the two models on one cohort (leave-one-runner-out)."""
    from biomotion import MOVING_SD_DEG, scoring_masks

    groups = obs.meta["subject"].astype(str).to_numpy()
    both = np.r_[groups, groups]
    speed = obs.meta["speed_m_s"].to_numpy(float)
    _, moving, _ = scoring_masks(obs, obs, MOVING_SD_DEG)
    angles = moving & ~np.isin(bm.VARIABLES, bm.TRANSLATION_VARIABLES)
    runs = [bm.validate(obs, "loso", compare=("paper",), baselines={}, sample_seed=s)
            for s in seeds]
    out = {}
    for name, preset in MODELS.items():
        samples, mean = runs[0].samples[name], runs[0].predictions[name]
        c2 = [bm.c2st(obs.W, r.samples[name], both).accuracy[0] for r in runs]
        out[preset] = {
            "c2st_sampled": c2, "c2st_sampled_mean": float(np.mean(c2)),
            "c2st_conditional_mean": float(bm.c2st(obs.W, mean, both).accuracy[0]),
            "nearest": bm.nearest_distance_ratio(obs.W, samples, groups).iloc[0].to_dict(),
            "nearest_conditional_mean":
                float(bm.nearest_distance_ratio(obs.W, mean, groups, n_boot=10).median_ratio[0]),
            "spread": bm.spread_ratio(obs.W, samples, speed, groups, cells=angles
                                      ).iloc[0].to_dict(),
            "spread_conditional_mean": float(bm.spread_ratio(
                obs.W, mean, speed, groups, cells=angles, n_boot=10).median_ratio[0]),
            "energy": bm.energy_test(obs.W, samples, groups=groups).iloc[0].to_dict(),
            "energy_conditional_mean": bm.energy_test(obs.W, mean, groups=groups
                                                      ).iloc[0].to_dict(),
        }
    return out


def measure_file(path: Path, height: float, speed: float) -> dict:
    """The physics of one written BVH file, read back by pybvh."""
    points, dt = pybvh_points(path, height)
    report = bm.contact_report(points, frame_time=dt)
    stance = report[report["kind"] == "stance"]
    full = stance.dropna(subset=["stride_s"])
    acc = report["flight_com_acc_g"].dropna()
    contact_fp, flight_fp = force_plate(speed)
    return {"slide_fraction": float(stance["slide_fraction"].abs().mean()),
            "floor_mid_m": float(stance["floor_mid_m"].abs().max()),
            "lowest_m": float(report["lowest_m"].min()),
            "contact_rel": float(stance["contact_time_s"].median() / contact_fp - 1.0),
            "flight_points": float(full["flight_fraction"].median() - flight_fp),
            "acc_rel_worst": float((acc - 1.0).abs().max()) if len(acc) else np.nan,
            "rom_violations": rom_violations(path)}


def physics(gen, n: int, seed: int, folder: Path, sampled: bool = True) -> dict:
    """Physics of ``n`` sampled runners (or, ``sampled=False``, of the average runner at the
    same inputs: the control)."""
    table = bm.crowd_inputs(gen, n, seed, speed=PHYSICS_SPEEDS)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cycles = (gen.sample(table, seed=seed) if sampled else
                  [gen.cycle(age=row.get("age"), **{k: row[k] for k in table.columns
                                                    if k != "age"})
                   for _, row in table.iterrows()])
    rows = []
    for i, cycle in enumerate(cycles):
        path = folder / f"runner_{i}.bvh"
        cycle.to_bvh(path, n_cycles=4, fps=120.0)
        rows.append({**measure_file(path, cycle.inputs["height_m"], cycle.inputs["speed_m_s"]),
                     "rom_scale": cycle.rom_scale})
    df = pd.DataFrame(rows)
    return {"runners": n, "sampled": sampled,
            "speeds_m_s": [float(table.speed_m_s.min()), float(table.speed_m_s.max())],
            **contact_worst(df),
            "shrunk_to_rom": int((df.rom_scale < 1).sum()),
            # the share of runners meeting each target
            "share_ok": {
                "slide": float((df.slide_fraction <= TARGETS["slide_fraction"]).mean()),
                "floor": float(((df.floor_mid_m <= TARGETS["floor_mid_m"])
                                & (df.lowest_m >= TARGETS["lowest_m"])).mean()),
                "contact": float((df.contact_rel.abs() <= TARGETS["contact_rel"]).mean()),
                "flight": float((df.flight_points.abs() <= TARGETS["flight_points"]).mean()),
                "acc": float((df.acc_rel_worst.fillna(0) <= TARGETS["acc_rel"]).mean())},
            "contact_rel_sd": float(df.contact_rel.std())}


def ramp(gen, folder: Path) -> dict:
    """One sampled individual from 3 to 4.5 m/s over 8 cycles, as one BVH."""
    inputs = {"age": 30.0, "sex": "F", "height_m": 1.70, "weight_kg": 62.0}
    kept = {k: v for k, v in inputs.items() if not (k == "age" and "age" not in gen.factors_)}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        motion = bm.speed_ramp(gen, np.linspace(3.0, 4.5, 8), style=bm.Style(7), **kept)
    path = folder / "ramp.bvh"
    bm.write_bvh(motion, path)
    points, dt = pybvh_points(path, 1.70)
    report = bm.contact_report(points, frame_time=dt)
    stance = report[report["kind"] == "stance"]
    pos = np.stack([p for k, p in points.items() if k != "COM"], axis=1)
    step = np.linalg.norm(np.diff(pos, axis=0), axis=2).max(axis=1)  # (n - 1,)
    # the frames where a right foot strike (a whole cycle coordinate) falls
    times = np.arange(len(step)) * dt
    strikes = report[(report["kind"] == "stance") & (report["side"] == "right")]["touchdown_s"]
    near = np.zeros(len(step), bool)
    for t in strikes:
        near |= np.abs(times - t) < 2 * dt
    ratio = float(step[near].max() / np.percentile(step[~near], 99)) if near.any() else np.nan
    return {"frames": motion.n_frames, "stances": int(len(stance)),
            "slide_fraction_max": float(stance["slide_fraction"].abs().max()),
            "floor_mid_abs_max_m": float(stance["floor_mid_m"].abs().max()),
            "lowest_m_min": float(report["lowest_m"].min()),
            "contact_first_last_s": [float(stance["contact_time_s"].iloc[0]),
                                     float(stance["contact_time_s"].iloc[-1])],
            "acc_rel_worst": float((report["flight_com_acc_g"].dropna() - 1).abs().max()),
            "boundary_step_over_p99_step": ratio}


def speed(gen) -> dict:
    one = {"age": 30.0, "sex": "F", "height_m": 1.70, "weight_kg": 62.0, "speed_m_s": 3.5}
    one = {k: v for k, v in one.items() if not (k == "age" and "age" not in gen.factors_)}
    best = np.inf
    for _ in range(5):
        start = time.perf_counter()
        gen.sample(one, n=1000, seed=1)
        best = min(best, time.perf_counter() - start)
    crowd = np.inf
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(3):
            start = time.perf_counter()
            table = bm.crowd_inputs(gen, 20, 3)
            for i, cycle in enumerate(gen.sample(table, seed=3)):
                cycle.to_bvh(Path(tmp) / f"r{i}.bvh", n_cycles=4, fps=120.0)
            crowd = min(crowd, time.perf_counter() - start)
    return {"sample_1000_s": best, "crowd_20_bvh_s": crowd}


def table(result: dict) -> str:
    lines = []
    for cohort, block in result["cohorts"].items():
        for preset, r in block["realism"].items():
            c2 = r["c2st_sampled"]
            lines.append(
                f"{cohort:>13} {preset:>5}: C2ST sampled {r['c2st_sampled_mean']:.3f} "
                f"({min(c2):.3f}-{max(c2):.3f}), conditional mean {r['c2st_conditional_mean']:.3f}"
                f"; nearest ratio {r['nearest']['median_ratio']:.2f} "
                f"[{r['nearest']['ci_low']:.2f}, {r['nearest']['ci_high']:.2f}] (mean "
                f"{r['nearest_conditional_mean']:.2f}); spread {r['spread']['median_ratio']:.2f} "
                f"[{r['spread']['ci_low']:.2f}, {r['spread']['ci_high']:.2f}], "
                f"{100 * r['spread']['share_within']:.0f} % within +-30 % (mean "
                f"{r['spread_conditional_mean']:.2f}); energy {r['energy']['energy_distance']:.2f}"
                f" p = {r['energy']['p_value']:.3f} (mean p = "
                f"{r['energy_conditional_mean']['p_value']:.3f})")
        for preset, p in block.get("physics", {}).items():
            lines.append(
                f"{cohort:>13} {preset:>5}: physics of {p['runners']} "
                f"{'sampled runners' if p['sampled'] else 'average runners (control)'} at "
                f"{p['speeds_m_s'][0]:.1f}-{p['speeds_m_s'][1]:.1f} m/s: slide max "
                f"{100 * p['slide_fraction_max']:.2f} % (<= 3), mid-stance floor max "
                f"{100 * p['floor_mid_abs_max_m']:.2f} cm (<= 1), lowest "
                f"{100 * p['lowest_m_min']:.2f} cm (>= -1), contact {100 * p['contact_rel_min']:+.1f}"
                f" to {100 * p['contact_rel_max']:+.1f} % (+-10), flight "
                f"{100 * p['flight_points_min']:+.1f} to {100 * p['flight_points_max']:+.1f} points "
                f"(+-5), flight accel. worst {100 * p['acc_rel_worst']:.1f} % (<= 15), angles "
                f"beyond ROM {p['rom_violations']} ({p['shrunk_to_rom']} runners shrunk); share "
                "of runners meeting each target: "
                + ", ".join(f"{k} {100 * v:.0f} %" for k, v in p["share_ok"].items())
                + f"; contact time SD across runners {100 * p['contact_rel_sd']:.1f} %")
        if "ramp" in block:
            r = block["ramp"]
            lines.append(
                f"{cohort:>13} ramp 3->4.5 m/s, 8 cycles: {r['stances']} stances, slide max "
                f"{100 * r['slide_fraction_max']:.2f} %, floor max "
                f"{100 * r['floor_mid_abs_max_m']:.2f} cm, lowest {100 * r['lowest_m_min']:.2f} cm,"
                f" contact {r['contact_first_last_s'][0]:.3f} -> {r['contact_first_last_s'][1]:.3f}"
                f" s, flight accel. worst {100 * r['acc_rel_worst']:.1f} %, boundary step / p99 "
                f"step {r['boundary_step_over_p99_step']:.2f}")
        if "speed" in block:
            s = block["speed"]
            lines.append(f"{cohort:>13} speed: 1,000 sampled cycles {s['sample_1000_s']:.3f} s "
                         f"(<= 1), 20-runner crowd of 4-cycle BVH files {s['crowd_20_bvh_s']:.2f} "
                         "s (<= 3)")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one sample seed, 20 runners")
    parser.add_argument("-o", "--output", help="also write the JSON report here")
    parser.add_argument("--cohorts", nargs="+", default=list(COHORTS))
    args = parser.parse_args(argv)
    seeds = [0] if args.quick else list(range(5))
    start = time.perf_counter()
    result = {"cohorts": {}}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for cohort in args.cohorts:
            try:
                obs, _ = bm.load_observations(cohort)
            except Exception as exc:  # hamner2013 without ../shared
                print(f"{cohort}: skipped ({exc})", file=sys.stderr)
                continue
            block = {"realism": realism(obs, seeds)}
            if cohort in PHYSICS_COHORTS:
                block["physics"] = {}
                with tempfile.TemporaryDirectory() as tmp:
                    for preset in MODELS.values():
                        gen = bm.BioMotionGenerator.from_preset(preset).fit(obs)
                        n = 20 if args.quick else 50
                        block["physics"][preset] = physics(gen, n, 11, Path(tmp))
                        block["physics"][f"{preset} (average runner)"] = physics(
                            gen, n, 11, Path(tmp), sampled=False)
                        if preset == "mixed":
                            block["ramp"] = ramp(gen, Path(tmp))
                            if cohort == "simulated-lab":
                                block["speed"] = speed(gen)
            result["cohorts"][cohort] = block
    result["seconds"] = round(time.perf_counter() - start, 1)
    result["targets"] = {"c2st": [0.40, 0.60], "nearest_ratio_min": 0.8,
                         "spread_median": [0.8, 1.2], "spread_share_within_min": 0.7,
                         "sample_1000_s": 1.0, "crowd_20_bvh_s": 3.0, "physics": TARGETS}
    print(table(result))
    write_json(result, args.output, default=float)
    return 0


if __name__ == "__main__":
    sys.exit(main())
