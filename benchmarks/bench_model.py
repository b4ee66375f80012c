"""Benchmarks of the generator (issue 3, item 8): not tests, figures to compare.

Run from the repository root::

    python benchmarks/bench_model.py            # full run (paper size, 1,000, 20,000 obs)
    python benchmarks/bench_model.py --quick    # paper size and 1,000 only, fewer repeats
    python benchmarks/bench_model.py --json     # JSON on stdout instead of the table
    python benchmarks/bench_model.py -o bench.json   # table on stdout, JSON to a file

Every figure is printed beside a *floor* measured in the same run on the same
machine (fit vs one SVD of W; synthesis vs one matrix-vector product of the
affine map's size; BVH export vs formatting the same numbers with numpy), so
the ratios are comparable across machines even when the seconds are not.
The cohorts are synthetic and seeded (see :func:`synthetic_cohort`).
"""

from __future__ import annotations

import argparse
import io
import json
import os
import platform
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

import biomotion
from biomotion import BioMotionGenerator, Observations, validate
from report import write_json

N_SAMPLES = 50
SPEEDS = (2.5, 3.0, 3.5, 4.0, 4.5, 5.0)


def synthetic_cohort(n_obs: int, n_samples: int = N_SAMPLES, seed: int = 0) -> Observations:
    """Seeded synthetic cohort, W of shape (n_obs, n_samples, 72).

    Runners of both sexes each run at the six speeds of the paper's protocol;
    every cycle is a smooth mean cycle plus input effects (age, height,
    weight, speed, sex) on 12 smooth components, a per-runner style on 20
    more, and white noise.  The paper's size is 105 = 18 runners x 6 speeds
    minus three failed trials.
    """
    rng = np.random.default_rng(seed)
    n_subjects = -(-n_obs // len(SPEEDS))
    phase = 2 * np.pi * np.arange(n_samples) / n_samples
    harmonics = np.concatenate([[np.sin(h * phase), np.cos(h * phase)] for h in range(1, 6)])
    basis = rng.normal(size=(40, harmonics.shape[0])) @ harmonics        # (40, N)
    comps = np.einsum("rh,hn,rv->rnv", rng.normal(size=(40, 1)), basis,
                      rng.normal(size=(40, 72))).reshape(40, -1)          # (40, N*72)
    comps /= np.linalg.norm(comps, axis=1, keepdims=True) / 60
    mean = (rng.normal(0, 15, (72, harmonics.shape[0])) @ harmonics).T.ravel()
    sex = rng.integers(0, 2, n_subjects)
    height = 1.62 + 0.14 * (1 - sex) + rng.normal(0, 0.06, n_subjects)
    weight = 22.5 * height ** 2 + rng.normal(0, 5, n_subjects)
    age = rng.uniform(18, 55, n_subjects)
    subj = np.repeat(np.arange(n_subjects), len(SPEEDS))[:n_obs]
    speed = np.tile(SPEEDS, n_subjects)[:n_obs]
    if n_obs == 105:  # the paper's three failed measurements
        keep = np.setdiff1d(np.arange(108), [17, 52, 88])
        subj = np.repeat(np.arange(18), 6)[keep]
        speed = np.tile(SPEEDS, 18)[keep]
    x = np.column_stack([(age[subj] - 35) / 10, (height[subj] - 1.72) / 0.09,
                         (weight[subj] - 67) / 9, (speed - 3.75) / 0.85, sex[subj]])
    scores = np.empty((len(subj), 40))
    scores[:, :12] = x @ rng.normal(0, 1, (5, 12)) * np.geomspace(3, 0.5, 12)
    scores[:, 12:32] = rng.normal(size=(n_subjects, 20))[subj] * np.geomspace(2, 0.3, 20)
    scores[:, 32:] = rng.normal(size=(len(subj), 8)) * 0.2
    W = scores @ comps
    W += mean
    W += rng.normal(0, 0.5, W.shape)
    W = W.reshape(len(subj), n_samples, 72)
    W[:, :, :3] *= 0.01                       # root translations in m, not deg
    W[:, :, 1] += 0.95
    # angles inside the range-of-motion table, as in a cohort step 3 cleaned (else every
    # synthesis would also pay for the table's shrink): one scale for all angles, each
    # limited one centred in its range
    cols = [biomotion.VARIABLES.index(v) for v in biomotion.ROM_LIMITS]
    lo, hi = np.array(list(biomotion.ROM_LIMITS.values())).T
    W[:, :, cols] -= W[:, :, cols].mean(axis=(0, 1))
    W[:, :, 3:] *= min(1.0, float(np.min(0.45 * (hi - lo)
                                        / np.abs(W[:, :, cols]).max(axis=(0, 1)))))
    W[:, :, cols] += 0.5 * (lo + hi)
    meta = pd.DataFrame({
        "subject": [f"R{s:05d}" for s in subj], "trial": [f"v{v:.1f}" for v in speed],
        "sex": np.where(sex[subj] == 1, "F", "M"), "age": age[subj],
        "height_m": height[subj], "weight_kg": weight[subj], "speed_m_s": speed,
        "stride_duration_s": 0.82 - 0.045 * speed,
    })
    return Observations(W, meta)


def best(fn, repeat: int = 5, number: int = 1) -> float:
    """Best mean seconds per call over ``repeat`` runs of ``number`` calls."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t0) / number)
    return min(times)


def svd_floor(obs: Observations, repeat: int) -> float:
    w = obs.W.reshape(obs.n_observations, -1)
    return best(lambda: np.linalg.svd(w - w.mean(0), full_matrices=False), repeat)


def row(name, size, seconds, target, floor_name=None, floor=None, **extra) -> dict:
    return {"benchmark": name, "size": size, "seconds": seconds, "target_s": target,
            "meets_target": None if target is None else bool(seconds <= target),
            "floor": floor_name, "floor_s": floor,
            "ratio_to_floor": None if not floor else seconds / floor, **extra}


def bench_fit(obs: Observations, repeat: int, pa_iterations: int = 1000) -> tuple[dict, object]:
    gen = None

    def fit():
        nonlocal gen
        gen = BioMotionGenerator.from_preset("pls-runner", pa_iterations=pa_iterations).fit(obs)

    seconds = best(fit, repeat)
    return row("fit (PA %d iterations)" % pa_iterations, f"{obs.n_observations} obs",
               seconds, 2.0 if obs.n_observations <= 105 else None,
               "one SVD of W", svd_floor(obs, repeat),
               n_components=int(getattr(gen, "n_components_", -1))), gen


def bench_loo(obs: Observations) -> dict:
    t0 = time.perf_counter()
    res = validate(obs, "loo")
    seconds = time.perf_counter() - t0
    floor = svd_floor(obs.subset(np.arange(1, obs.n_observations)), 3) * obs.n_observations
    icc = res.stats().set_index(["metric", "model"]).loc[("icc_per_observation", "generator")]
    return row("validate loo (full refits)", f"{obs.n_observations} folds", seconds, 10.0,
               "one SVD of W per fold", floor, icc_mean=float(icc["mean"]))


def _inputs(gen, n: int, seed: int = 1) -> pd.DataFrame:
    """``n`` random inputs inside the training ranges (no extrapolation warnings)."""
    rng = np.random.default_rng(seed)
    r = gen.input_ranges_
    return pd.DataFrame({"age": rng.uniform(*r["age"], n), "sex": rng.choice(["M", "F"], n),
                         "height_m": rng.uniform(*r["height_m"], n),
                         "weight_kg": rng.uniform(*r["weight_kg"], n),
                         "speed_m_s": rng.uniform(*r["speed_m_s"], n)})


def bench_synthesis(gen, repeat: int) -> list[dict]:
    # Floors: the affine map is a (6, N * 72) matrix (5 inputs + intercept).
    M = np.random.default_rng(2).normal(size=(6, N_SAMPLES * 72))
    x = np.ones(6)
    mv = best(lambda: x @ M, repeat, 2000)
    one = _inputs(gen, 1)
    kw = {k: one[k].iloc[0] for k in one.columns}
    rows = [row("synthesis: cycle(...) (one)", "1 cycle",
                best(lambda: gen.cycle(**kw), repeat, 500), 20e-6,
                "one mat-vec (6 x 3600)", mv)]
    rows.append(row("synthesis: predict(1-row frame)", "1 cycle",
                    best(lambda: gen.predict(one), repeat, 200), None,
                    "one mat-vec (6 x 3600)", mv))
    batch = _inputs(gen, 10_000)
    X = np.ones((10_000, 6))
    mm = best(lambda: X @ M, repeat)
    rows.append(row("synthesis: predict(10,000 rows)", "10,000 cycles",
                    best(lambda: gen.predict(batch), repeat), 0.1,
                    "one mat-mat (10000x6 @ 6x3600)", mm))
    return rows


def bench_bvh(gen, repeat: int) -> dict:
    one = _inputs(gen, 1)
    cycle = gen.cycle(**{k: one[k].iloc[0] for k in one.columns})
    n_cycles = int(np.ceil(10.0 / cycle.stride_duration_s))
    motion = cycle.to_motion(n_cycles=n_cycles, fps=120)
    frames = motion.values[: 1200]
    motion = motion.with_values(frames)

    def floor():
        np.savetxt(io.StringIO(), frames, fmt="%.6f")

    return row("BVH export 10 s @ 120 Hz", f"{len(frames)} frames",
               best(lambda: biomotion.bvh_string(motion), repeat), 0.05,
               "np.savetxt of the same frames", best(floor, repeat))


def _vm(key: str) -> float | None:
    """VmRSS / VmHWM of this process in MB (Linux), else None."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith(key + ":"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return None


def child_fit(n_obs: int) -> dict:
    """Fit at ``n_obs`` observations in this (fresh) process; time and peak memory."""
    import resource

    obs = synthetic_cohort(n_obs)
    data_mb = _vm("VmRSS")
    t0 = time.perf_counter()
    gen = BioMotionGenerator.from_preset("pls-runner", pa_iterations=1000).fit(obs)
    seconds = time.perf_counter() - t0
    peak = _vm("VmHWM") or resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    floor = svd_floor(obs, 1)
    return row("fit (PA 1000 iterations)", f"{n_obs} obs", seconds, 60.0,
               "one SVD of W", floor, n_components=int(getattr(gen, "n_components_", -1)),
               peak_rss_mb=peak, rss_after_data_mb=data_mb, target_peak_mb=4096,
               meets_memory=bool(peak is not None and peak <= 4096),
               data_mb=obs.W.nbytes / 2 ** 20)


def run_child(n_obs: int, timeout_s: float = 900.0) -> dict:
    """:func:`child_fit` in a fresh process, so its peak memory is the fit's own."""
    try:
        out = subprocess.run([sys.executable, __file__, "--child-fit", str(n_obs)],
                             capture_output=True, text=True, check=False, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return row("fit (PA 1000 iterations)", f"{n_obs} obs", float("nan"), 60.0,
                   error=[f"did not finish within {timeout_s:.0f} s"])
    if out.returncode != 0:
        return row("fit (PA 1000 iterations)", f"{n_obs} obs", float("nan"), 60.0,
                   error=out.stderr.strip().splitlines()[-1:] or ["failed"])
    return json.loads(out.stdout)


def _blas_threads() -> list:
    from threadpoolctl import threadpool_info

    return [(i.get("internal_api"), i.get("num_threads")) for i in threadpool_info()
            if i.get("user_api") == "blas"]


def format_table(rows: list[dict]) -> str:
    head = f"{'benchmark':34}{'size':>15}{'time':>11}{'target':>9}{'ok':>4}" \
           f"{'floor':>11}{'x floor':>9}  floor is"
    lines = [head, "-" * len(head)]
    for r in rows:
        def t(s):
            if s is None or not np.isfinite(s):
                return "-"
            if s < 1e-3:
                return f"{s * 1e6:.1f} us"
            return f"{s * 1e3:.1f} ms" if s < 1 else f"{s:.2f} s"
        ok = {None: "", True: "yes", False: "NO"}[r.get("meets_target")]
        ratio = r.get("ratio_to_floor")
        lines.append(f"{r['benchmark']:34}{r['size']:>15}{t(r['seconds']):>11}"
                     f"{t(r['target_s']):>9}{ok:>4}{t(r.get('floor_s')):>11}"
                     f"{'-' if ratio is None else f'{ratio:.1f}':>9}  {r.get('floor') or ''}")
        if "peak_rss_mb" in r:
            lines.append(f"{'':34}{'peak RSS':>15}{r['peak_rss_mb']:>9.0f} MB  (target 4096 MB, "
                         f"W itself {r['data_mb']:.0f} MB)")
        if "error" in r:
            lines.append(f"{'':34}error: {r['error']}")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="paper size and 1,000 only, fewer repeats (no 20,000 fit)")
    parser.add_argument("--json", action="store_true", help="JSON on stdout, no table")
    parser.add_argument("-o", "--output", help="also write the JSON to this file")
    parser.add_argument("--child-fit", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    # Synthetic inputs sit inside the training ranges; the folds of loo do not
    # (a held-out extreme speed), and their warnings are not what is measured.
    warnings.simplefilter("ignore")
    if args.child_fit:
        print(json.dumps(child_fit(args.child_fit)))
        return 0
    repeat = 2 if args.quick else 5
    rows = []
    paper = synthetic_cohort(105)
    fit_row, gen = bench_fit(paper, repeat)
    rows.append(fit_row)
    rows.append(bench_loo(paper))
    rows += bench_synthesis(gen, repeat)
    rows.append(bench_bvh(gen, repeat))
    rows.append(bench_fit(synthetic_cohort(1000), min(repeat, 2))[0])
    if not args.quick:
        rows.append(run_child(20_000))
    report = {"machine": {"python": platform.python_version(), "numpy": np.__version__,
                          "platform": platform.platform(), "cpus": os.cpu_count(),
                          "load_average": os.getloadavg(),
                          "blas_threads": _blas_threads()},
              "quick": args.quick, "results": rows}
    text = write_json(report, args.output)
    print(text if args.json else format_table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
