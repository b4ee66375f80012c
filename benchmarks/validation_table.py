"""The table of docs/validation.md: every model x cohort x protocol, beside the baselines.

    python benchmarks/validation_table.py                  # markdown tables on stdout
    python benchmarks/validation_table.py -o table.json    # and the JSON report
    python benchmarks/validation_table.py --cohorts hamner2013 --protocols loso

For each cohort and protocol, one ``biomotion.validate`` run fits every preset
(the ``mixed`` generator and ``paper``, ``default``, ``matched``) and the three
baselines on the same folds; for the two real cohorts the mixed model is also
fitted pooled with the other one (``pool_with=``).  Reported: the headline
per-curve SEM over the moving angles, its ratio to each baseline, the SEM over
all angles, and the mixed model's prediction-band coverage of the held-out
runners' measured samples.  ``hamner2013`` needs ../shared/datasets.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small products: threads only contend

from _report import write_json  # noqa: E402  (benchmarks/, beside this script)
import biomotion as bm  # noqa: E402

COHORTS = ("hamner2013", "simulated-lab", "bmc-ric")
POOL = {"hamner2013": "bmc-ric", "bmc-ric": "hamner2013"}


def run(cohort: str, protocol: str, observations: dict) -> dict:
    """One validate run; its headline table and band coverage as plain data."""
    obs = observations[cohort]
    other = POOL.get(cohort)
    pool = {other: observations[other]} if other in observations else None
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = bm.validate(obs, protocol, preset="mixed",
                          compare=tuple(p for p in bm.PRESETS if p != "mixed"), pool_with=pool)
    seconds = time.perf_counter() - t0
    moving = res.table("sem_per_curve_deg")
    every = res.table("sem_per_curve_deg_all")
    rows = []
    for model in res.models:
        rows.append({"model": model, "label": res.labels[model],
                     "sem_moving": float(moving.loc[model, "mean"]),
                     **{k: float(v) for k, v in moving.loc[model].items() if k.startswith("vs_")},
                     "sem_all": float(every.loc[model, "mean"])})
    coverage = res.band_coverage
    return {"cohort": cohort, "protocol": protocol, "n_folds": res.n_folds,
            "n_observations": res.n_observations, "n_runners": res.n_subjects,
            "seconds": seconds, "rows": rows,
            "band_coverage": json.loads(coverage.to_json(orient="records"))}


def markdown(report: list[dict]) -> str:
    """The docs' tables from the runs."""
    names = {"generator": "mixed (default)", "generator+pooled": "mixed, pooled"}
    lines = ["| cohort | protocol | model | SEM moving, deg | / mean cycle | "
             "/ least squares, speed | / least squares, all | SEM all angles, deg |",
             "|---|---|---|---|---|---|---|---|"]
    for run_ in report:
        for r in run_["rows"]:
            lines.append(
                f"| {run_['cohort']} | {run_['protocol']} | {names.get(r['model'], r['model'])} "
                f"| {r['sem_moving']:.3f} | {r['vs_mean_cycle']:.3f} | "
                f"{r['vs_least_squares_speed']:.3f} | {r['vs_least_squares']:.3f} | "
                f"{r['sem_all']:.3f} |")
    lines += ["", "| cohort | protocol | model | band coverage, all angles | hip | knee | ankle "
              "| trunk | arms |", "|---|---|---|---|---|---|---|---|---|"]
    for run_ in report:
        by = {}
        for c in run_["band_coverage"]:
            by.setdefault(c["model"], {})[c["group"]] = c["coverage"]
        for model, cov in by.items():
            cells = " | ".join(f"{100 * cov[g]:.1f} %" if g in cov else "-"
                               for g in ("all", "hip", "knee", "ankle", "trunk", "arms"))
            lines.append(f"| {run_['cohort']} | {run_['protocol']} | "
                         f"{names.get(model, model)} | {cells} |")
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cohorts", nargs="+", default=list(COHORTS), choices=COHORTS)
    parser.add_argument("--protocols", nargs="+", default=["loso", "loo"],
                        choices=("loso", "loo"))
    parser.add_argument("-o", "--output", help="also write the JSON report here")
    args = parser.parse_args(argv)
    needed = set(args.cohorts) | {POOL[c] for c in args.cohorts if c in POOL}
    observations = {}
    for name in needed:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            observations[name] = bm.load_observations(name)[0]
    report = [run(c, p, observations) for c in args.cohorts for p in args.protocols]
    print(markdown(report))
    write_json({"runs": report, "biomotion": bm.__version__}, args.output)


if __name__ == "__main__":
    sys.exit(main())
