"""Interactive validation (issue 13, item 6): `validate` at paper size, against floors.

Run from the repository root::

    python benchmarks/bench_validation.py              # loo and loso, simulated lab
    python benchmarks/bench_validation.py --matched    # also the data-dependent null (~1 min)
    python benchmarks/bench_validation.py -o out.json  # table on stdout, JSON report to a file

Targets: ``validate(obs, "loo")`` <= 1 s and ``validate(obs, "loso")`` <= 0.5 s on
the simulated lab (105 observations x 50 samples x 72 variables, 18 runners) on
2 cores.  Each time is the best of ``--repeat`` runs, "cold" with the parallel
analysis's random curves simulated afresh (a first request for a cohort),
"warm" with them remembered (every later one).  The floor, measured in the same
run, is the one step no fold can skip: an eigen-decomposition of the fold's
n x n Gram matrix (LAPACK ``syevd`` through numpy), summed over the folds.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
import warnings

import numpy as np

import biomotion as bm
from report import emit_json, write_json  # benchmarks/, beside this script

TARGETS = {"loo": 1.0, "loso": 0.5}


def _best(fn, repeat: int) -> float:
    return _best_with_cpu(fn, repeat)[0]


def _best_with_cpu(fn, repeat: int) -> tuple[float, float]:
    """Best wall time of ``repeat`` runs, and the process CPU time of that run."""
    runs = []
    for _ in range(repeat):
        start, cpu = time.perf_counter(), time.process_time()
        fn()
        runs.append((time.perf_counter() - start, time.process_time() - cpu))
    return min(runs)


def _floor(obs, protocol: str, repeat: int) -> float:
    flat = obs.W.reshape(len(obs), -1)
    grams = []
    for train, _ in bm.folds(obs, protocol):
        Xc = flat[train] - flat[train].mean(axis=0)
        grams.append(Xc @ Xc.T)
    return _best(lambda: [np.linalg.eigh(G) for G in grams], repeat)


def run(repeat: int = 5, matched: bool = False) -> dict:
    obs, _ = bm.load_observations("simulated-lab")
    rows = []
    cases = [("pls-runner", p) for p in ("loo", "loso")] + [("paper", "loo"), ("paper", "loso")]
    if matched:
        cases.append(("matched", "loso"))
    for preset, protocol in cases:
        def once(cold):
            if cold:
                bm.clear_random_curves()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                bm.validate(obs, protocol, preset=preset)

        reps = 1 if preset == "matched" else repeat
        cold, cold_cpu = _best_with_cpu(lambda: once(True), reps)
        warm, warm_cpu = _best_with_cpu(lambda: once(False), reps)
        floor = _floor(obs, protocol, repeat)
        target = TARGETS[protocol] if preset != "matched" else None
        rows.append({"preset": preset, "protocol": protocol, "cold_s": cold, "warm_s": warm,
                     "cold_cpu_s": cold_cpu, "warm_cpu_s": warm_cpu,
                     "floor_s": floor, "cold_x_floor": cold / floor,
                     "warm_x_floor": warm / floor, "target_s": target,
                     "met": None if target is None else bool(cold <= target)})
    return {
        "benchmark": "validate at paper size (simulated lab, 105 observations)",
        "machine": {"python": platform.python_version(), "numpy": np.__version__,
                    "cpus": os.cpu_count(), "load_average": os.getloadavg()},
        "repeat": repeat,
        "results": rows,
    }


def _table(report: dict) -> str:
    lines = [f"{'preset':11}{'protocol':9}{'cold s':>9}{'warm s':>9}{'cpu s':>8}{'floor s':>9}"
             f"{'x floor':>9}{'target':>8}  met"]
    for r in report["results"]:
        target = "-" if r["target_s"] is None else f"{r['target_s']:g} s"
        met = "-" if r["met"] is None else ("yes" if r["met"] else "NO")
        lines.append(f"{r['preset']:11}{r['protocol']:9}{r['cold_s']:9.3f}{r['warm_s']:9.3f}"
                     f"{r['warm_cpu_s']:8.3f}{r['floor_s']:9.3f}{r['cold_x_floor']:9.1f}"
                     f"{target:>8}  {met}")
    load = ", ".join(f"{x:.1f}" for x in report["machine"]["load_average"])
    lines.append(f"(best of {report['repeat']}; cold = random curves simulated afresh; cpu = "
                 "process CPU time of the warm run, both threads; "
                 f"load average {load}; {report['machine']['cpus']} CPUs)")
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--matched", action="store_true",
                        help="also time the 'matched' preset (a null simulated per fold)")
    parser.add_argument("--json", action="store_true", help="JSON on stdout instead")
    parser.add_argument("-o", "--output", help="also write the JSON report here")
    args = parser.parse_args(argv)
    report = run(args.repeat, args.matched)
    if args.json:
        emit_json(report, args.output)
        return
    print(_table(report))
    write_json(report, args.output)


if __name__ == "__main__":
    main()
