"""The validation figures of README and docs/validation.md cannot go stale silently.

They are written by ``python benchmarks/validation_table.py --write`` from
``docs/figures/validation.json``.  Here: the docs hold exactly what the JSON renders,
and a cheap part of the JSON (the simulated lab under leave-one-runner-out: the mixed
model against the baselines, and its bands) is recomputed by the library as it is now.
"""

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

import biomotion as bm

validation_table = pytest.importorskip("validation_table")  # benchmarks/, via conftest

ROOT = Path(__file__).resolve().parents[1]
STORED = json.loads((ROOT / "docs" / "figures" / "validation.json").read_text())["runs"]


def test_the_docs_show_what_the_stored_figures_render():
    doc = (ROOT / "docs" / "validation.md").read_text()
    i = doc.index(validation_table.BEGIN)
    j = doc.index(validation_table.END) + len(validation_table.END)
    assert doc[i:j] == validation_table.block(STORED), \
        "docs/validation.md is stale: run python benchmarks/validation_table.py --render"
    readme = (ROOT / "README.md").read_text().splitlines()
    assert validation_table.readme_row(STORED) in readme, \
        "README's validation row is stale: run python benchmarks/validation_table.py --render"


def test_the_stored_figures_cover_every_cohort_with_intervals():
    loso = {r["cohort"]: r for r in STORED if r["protocol"] == "loso"}
    assert set(loso) == {"hamner2013", "simulated-lab", "bmc-ric"}
    for run in loso.values():
        pairs = {(c["model"], c["reference"]) for c in run["comparisons"]}
        assert {("generator", b) for b in bm.BASELINES} <= pairs
        assert all(c["ci_low"] <= c["ratio"] <= c["ci_high"] for c in run["comparisons"])
        kinds = {c["kind"] for c in run["band_coverage"] if c["group"] == "moving"}
        assert kinds == {"pointwise", "whole-curve"}


@pytest.mark.slow
def test_a_cheap_part_of_the_stored_figures_recomputes():
    stored = next(r for r in STORED if r["cohort"] == "simulated-lab" and r["protocol"] == "loso")
    obs, _ = bm.load_observations("simulated-lab")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = bm.validate(obs, "loso", preset="mixed")
    stats = res.stats().set_index(["metric", "model"])["mean"]
    rows = {r["model"]: r for r in stored["rows"]}
    for model in ("generator", *bm.BASELINES):
        assert_allclose(stats[("rmse_per_curve_deg", model)], rows[model]["rmse"], rtol=1e-9,
                        err_msg=model)
    now = res.comparisons().set_index(["model", "reference"])
    for c in stored["comparisons"]:
        if c["model"] == "generator" and c["reference"] in bm.BASELINES:
            row = now.loc[("generator", c["reference"])]
            assert_allclose([row["ratio"], row["ci_low"], row["ci_high"]],
                            [c["ratio"], c["ci_low"], c["ci_high"]], rtol=1e-9)
            assert row["verdict"] == c["verdict"]
    cover = res.band_coverage.set_index(["kind", "group"])["coverage"]
    for c in stored["band_coverage"]:
        if c["model"] == "generator":
            assert_allclose(cover[(c["kind"], c["group"])], c["coverage"], rtol=1e-9)
    assert np.isfinite(list(cover)).all()
