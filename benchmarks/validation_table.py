"""Every validation figure of README and docs/validation.md, from one command.

    python benchmarks/validation_table.py --write          # run, then rewrite the figures
    python benchmarks/validation_table.py                  # run, tables on stdout
    python benchmarks/validation_table.py --render         # rewrite from the stored JSON only
    python benchmarks/validation_table.py --cohorts simulated-lab --protocols loso

For each cohort and protocol, one ``biomotion.validate`` run fits the ``mixed``
generator (the default), every other preset (``matched`` under loso only: its null
is simulated in every fold) and every baseline of ``bm.BASELINES`` on the same
folds; for the two real cohorts the mixed model is also fitted pooled with the
other one (``pool_with=``).  Under loso two more predictors check the design
choices made while looking at these cohorts: the mixed model with its
cross-validated choices (degree, symmetry, penalty) *frozen* at what the CV chose
on each other cohort, scored like a baseline.

Reported: RMSE per moving curve (the accuracy figure), the paper's SEM and
ICCs, every model against every baseline with a paired bootstrap interval over
runners (``results.comparisons()``), and both prediction bands' coverage with
their intervals.  The JSON goes to ``docs/figures/validation.json``; ``--write``
replaces the block between ``<!-- validation-table: begin -->`` and ``<!--
validation-table: end -->`` in docs/validation.md and README's validation row, and
``tests/test_docs_figures.py`` checks both against the JSON and recomputes a cheap
part of it.  ``hamner2013`` needs ../shared/datasets.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import time
import warnings
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small products: threads only contend

import numpy as np  # noqa: E402
from sklearn.base import BaseEstimator  # noqa: E402

import biomotion as bm  # noqa: E402
from report import write_json  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ROOT / "docs" / "figures" / "validation.json"
DOC, README = ROOT / "docs" / "validation.md", ROOT / "README.md"
BEGIN, END = "<!-- validation-table: begin -->", "<!-- validation-table: end -->"
README_ROW = "| Real and simulated runners, leave-one-runner-out |"
COHORTS = ("hamner2013", "simulated-lab", "bmc-ric")
POOL = {"hamner2013": "bmc-ric", "bmc-ric": "hamner2013"}
NAMES = {"generator": "mixed (default)", "generator+pooled": "mixed, pooled"}
GROUPS = ("hip", "knee", "ankle", "trunk", "arms")


class FrozenMixed(BaseEstimator):
    """The mixed model of the cycles with its CV's choices fixed (no choice on the folds)."""

    def __init__(self, degree=1, symmetric=False, penalty=None, source=""):
        self.degree = degree
        self.symmetric = symmetric
        self.penalty = penalty
        self.source = source

    @property
    def label(self):
        return f"mixed, choices frozen on {self.source}"

    def fit(self, obs):
        penalty = np.inf if self.penalty is None else self.penalty
        if self.symmetric:  # as the mixed model's symmetric transform: the training strides
            W = bm.symmetrise(obs.W, obs.observed, 0.5, bm.left_strike_phases(obs.meta))
            obs = bm.Observations(W, obs.meta, obs.observed)
        self.model_ = bm.MixedCycleModel(penalties=(penalty,), degrees=(self.degree,),
                                         symmetry=False).fit(obs)
        return self

    def predict(self, meta):
        return self.model_.predict(meta)


def frozen_from(name: str, obs) -> FrozenMixed:
    """The choices the mixed model's CV makes on a whole cohort, frozen."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gen = bm.BioMotionGenerator().fit(obs)
    choice = max(gen.mixed_choice_, key=lambda c: c["n_variables"])
    return FrozenMixed(choice["degree"], choice["symmetric"], choice["penalty"], name)


def run(cohort: str, protocol: str, observations: dict) -> dict:
    """One validate run as plain data: headline rows, comparisons, band coverage."""
    obs = observations[cohort]
    other = POOL.get(cohort)
    pool = {other: observations[other]} if other in observations else None
    compare = tuple(p for p in bm.PRESETS
                    if p != "mixed" and (p != "matched" or protocol == "loso"))
    baselines = dict(bm.BASELINES)
    if protocol == "loso":
        baselines.update({f"frozen_{name}": frozen_from(name, o)
                          for name, o in observations.items() if name != cohort})
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = bm.validate(obs, protocol, preset="mixed", compare=compare, pool_with=pool,
                          baselines=baselines)
    seconds = time.perf_counter() - t0
    stats = res.stats().set_index(["metric", "model"])["mean"]
    rows = [{"model": m, "label": res.labels[m],
             **{key: float(stats[(metric, m)]) for key, metric in (
                 ("rmse", "rmse_per_curve_deg"), ("sem", "sem_per_curve_deg"),
                 ("icc_curve", "icc_per_curve"), ("icc_observation", "icc_per_observation"),
                 ("sem_all", "sem_per_curve_deg_all"))},
             **{f"rmse_{g}": float(stats[(f"rmse_deg_{g}", m)]) for g in GROUPS}}
            for m in res.models]
    records = lambda df: json.loads(df.to_json(orient="records"))  # noqa: E731
    return {"cohort": cohort, "protocol": protocol, "n_folds": res.n_folds,
            "n_observations": res.n_observations, "n_runners": res.n_subjects,
            "seconds": seconds, "rows": rows, "baselines": list(res.baselines),
            "comparisons": records(res.comparisons()),
            "band_coverage": records(res.band_coverage)}


# ----------------------------------------------------------------------------- rendering

def _f(x, digits=3):
    return "-" if x is None or not np.isfinite(x) else f"{x:.{digits}f}"


def _name(run_: dict, model: str) -> str:
    label = next(r["label"] for r in run_["rows"] if r["model"] == model)
    return NAMES.get(model, label.removeprefix("baseline: "))


def headline_table(runs: list[dict]) -> list[str]:
    lines = ["| cohort | protocol | model | RMSE moving, deg | SEM moving, deg (the paper's) "
             "| ICC per curve | ICC per observation | RMSE hip / knee / ankle / trunk / arms |",
             "|---|---|---|---|---|---|---|---|"]
    for run_ in runs:
        for r in run_["rows"]:
            bold = "**" if r["model"] == "generator" else ""
            groups = " / ".join(_f(r[f"rmse_{g}"], 2) for g in GROUPS)
            lines.append(f"| {run_['cohort']} | {run_['protocol']} | "
                         f"{bold}{_name(run_, r['model'])}{bold} | {bold}{_f(r['rmse'])}{bold} | "
                         f"{_f(r['sem'])} | "
                         f"{_f(r['icc_curve'])} | {_f(r['icc_observation'])} | {groups} |")
    return lines


def comparison_table(runs: list[dict]) -> list[str]:
    lines = ["| cohort | model | / reference | RMSE ratio | 95 % interval over runners "
             "| lower on | sign test p | Wilcoxon p | verdict |",
             "|---|---|---|---|---|---|---|---|---|"]
    for run_ in runs:
        if run_["protocol"] != "loso":
            continue
        n = run_["n_runners"]
        for c in run_["comparisons"]:
            if c["model"] not in ("generator", "paper"):
                continue
            lines.append(f"| {run_['cohort']} | {_name(run_, c['model'])} | "
                         f"{_name(run_, c['reference'])} | {_f(c['ratio'])} | "
                         f"[{_f(c['ci_low'])}, {_f(c['ci_high'])}] | {c['n_better']} of {n} | "
                         f"{_f(c['sign_p'])} | {_f(c['wilcoxon_p'])} | {c['verdict']} |")
    return lines


def band_table(runs: list[dict]) -> list[str]:
    lines = ["| cohort | protocol | model | band | moving angles | 95 % interval over runners "
             "| runners | hip | knee | ankle | trunk | arms |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for run_ in runs:
        by = {}
        for c in run_["band_coverage"]:
            by.setdefault((c["model"], c["kind"]), {})[c["group"]] = c
        for (model, kind), cov in by.items():
            m = cov["moving"]
            cells = " | ".join(f"{100 * cov[g]['coverage']:.1f} %" if g in cov else "-"
                               for g in GROUPS)
            lines.append(f"| {run_['cohort']} | {run_['protocol']} | {_name(run_, model)} | "
                         f"{kind} | **{100 * m['coverage']:.1f} %** | [{100 * m['ci_low']:.1f}, "
                         f"{100 * m['ci_high']:.1f}] % | {100 * m['runner_min']:.0f}-"
                         f"{100 * m['runner_max']:.0f} % | {cells} |")
    return lines


def block(runs: list[dict]) -> str:
    """The generated part of docs/validation.md."""
    return "\n".join([
        BEGIN,
        "",
        "*Generated by `python benchmarks/validation_table.py --write` from "
        "`docs/figures/validation.json`; do not edit by hand.*",
        "",
        "**Every model beside every baseline** (means over the moving angle curves):", "",
        *headline_table(runs), "",
        "**Each comparison with its interval over runners** (leave-one-runner-out; RMSE "
        "ratio of the model to the reference; 2000 paired bootstrap resamples of the "
        "held-out runners; *better* or *worse* only where the interval excludes 1).  The "
        "`frozen on` rows are the mixed model with its cross-validated choices fixed at "
        "what its CV chose on the other cohort (a check of the design on a cohort it was "
        "not chosen on):", "",
        *comparison_table(runs), "",
        "**Prediction bands**: share of the held-out runners' measured samples (pointwise "
        "band) or whole curves (whole-curve band) inside the 90 % bands (targets: >= 88 % "
        "and 85-95 %):", "",
        *band_table(runs), "",
        END])


def readme_row(runs: list[dict]) -> str:
    """README's validation row, from the leave-one-runner-out runs."""
    parts, bands, paper = [], [], []
    for run_ in (r for r in runs if r["protocol"] == "loso"):
        rows = {r["model"]: r for r in run_["rows"]}
        cmp = {c["reference"]: c for c in run_["comparisons"] if c["model"] == "generator"}
        strongest = min((b for b in run_["baselines"] if b in bm.BASELINES),
                        key=lambda b: rows[b]["rmse"])
        mean, best = cmp["mean_cycle"], cmp[strongest]
        parts.append(f"{run_['cohort']}: RMSE {_f(rows['generator']['rmse'])} deg, "
                     f"{_f(mean['ratio'])} x the mean cycle [{_f(mean['ci_low'])}, "
                     f"{_f(mean['ci_high'])}]; {_f(best['ratio'])} x the strongest simple "
                     f"baseline ({_name(run_, strongest)}) [{_f(best['ci_low'])}, "
                     f"{_f(best['ci_high'])}]: {best['verdict']}")
        cov = {(c["kind"], c["group"]): c["coverage"] for c in run_["band_coverage"]
               if c["model"] == "generator"}
        bands.append(f"{run_['cohort']} {100 * cov[('pointwise', 'moving')]:.1f} / "
                     f"{100 * cov[('whole-curve', 'moving')]:.1f} %")
        pls = next(c for c in run_["comparisons"]
                   if c["model"] == "paper" and c["reference"] == "least_squares_speed")
        paper.append(f"{run_['cohort']} {pls['verdict']} ({_f(pls['ratio'])} [{_f(pls['ci_low'])}, "
                     f"{_f(pls['ci_high'])}])")
    return (f"{README_ROW} the default `mixed` model, intervals over runners: "
            + "; ".join(parts) + ". Prediction bands (pointwise / whole-curve, 90 %): "
            + ", ".join(bands) + " of held-out runners' samples / curves. The paper's "
            "PLS against least squares on speed: " + "; ".join(paper) + ". One command: "
            "`python benchmarks/validation_table.py --write` | [docs/validation.md]"
            "(docs/validation.md) |")


def rewrite(runs: list[dict]) -> None:
    """Replace the generated block of docs/validation.md and README's validation row."""
    text = DOC.read_text()
    i, j = text.index(BEGIN), text.index(END) + len(END)
    _write(DOC, text[:i] + block(runs) + text[j:])
    readme = README.read_text()
    new, n = re.subn(rf"^{re.escape(README_ROW)}.*$", lambda _: readme_row(runs), readme,
                     flags=re.M)
    if n != 1:
        raise SystemExit(f"README.md: expected one line starting {README_ROW!r}; found {n}")
    _write(README, new)


def _write(path: Path, text: str) -> None:
    with bm.atomic_write(path) as fh:
        fh.write(text)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cohorts", nargs="+", default=list(COHORTS), choices=COHORTS)
    parser.add_argument("--protocols", nargs="+", default=["loso", "loo"],
                        choices=("loso", "loo"))
    parser.add_argument("--write", action="store_true",
                        help="store the JSON in docs/figures and rewrite the docs' figures")
    parser.add_argument("--render", action="store_true",
                        help="rewrite the docs' figures from the stored JSON, without running")
    parser.add_argument("-o", "--output", help="also write the JSON report here")
    args = parser.parse_args(argv)
    if args.render:
        rewrite(json.loads(FIGURES.read_text())["runs"])
        return
    needed = set(args.cohorts) | {POOL[c] for c in args.cohorts if c in POOL}
    if "loso" in args.protocols:
        needed |= set(COHORTS) if (bm.shared_datasets() / "hamner2013-running").is_dir() \
            else set(COHORTS) - {"hamner2013"}
    observations = {}
    for name in sorted(needed):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            observations[name] = bm.load_observations(name)[0]
    runs = [run(c, p, observations) for c in args.cohorts for p in args.protocols]
    print(block(runs))
    report = {"runs": runs, "biomotion": bm.__version__}
    write_json(report, args.output)
    if args.write:
        FIGURES.parent.mkdir(parents=True, exist_ok=True)
        write_json(report, str(FIGURES))
        rewrite(runs)


if __name__ == "__main__":
    sys.exit(main())
