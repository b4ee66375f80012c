"""Commit-sized outputs of the default simulated lab (seed 0, 18 runners, N = 50).

Writes ``data/simulated-lab/bundle/``: ``cohort.csv`` (the metadata table),
``observations.csv.gz`` (steps 1-3: the paper's W), ``report.csv`` (the
cleaning report) and ``key.txt`` (package version + calibration hash: the
bundle is used only while it matches).  The raw BVH trials (~80 MB) are not
committed; ``load_cohort("simulated-lab")`` generates them on first use.

Usage (from the repository root; about 30 s)::

    python scripts/bundle_simulated_lab.py
"""

from __future__ import annotations

import os
import sys
import tempfile


def main() -> int:
    with tempfile.TemporaryDirectory() as cache:
        os.environ["BIOMOTION_CACHE"] = cache  # a fresh run, not a cached one
        import biomotion
        from biomotion import SIMULATED_LAB_BUNDLE as BUNDLE, atomic_write, data_key

        cohort = biomotion.load_cohort("simulated-lab")
        obs, report = biomotion.extract_observations(cohort, n_samples=50)
        BUNDLE.mkdir(parents=True, exist_ok=True)
        with atomic_write(BUNDLE / "cohort.csv", newline="") as fh:
            cohort.meta.to_csv(fh, index=False)
        with atomic_write(BUNDLE / "observations.csv.gz", "wb") as fh:
            # mtime=0: the same strides give the same bytes (no noise in the history)
            obs.to_frame().to_csv(fh, index=False, compression={"method": "gzip", "mtime": 0},
                                  float_format="%.6f")
        # messages name files by their cohort-relative path, not the temporary cache
        table = report.table.assign(
            reason=report.table["reason"].str.replace(f"{cohort.root}/", "", regex=False))
        with atomic_write(BUNDLE / "report.csv", newline="") as fh:
            table.to_csv(fh, index=False)
        with atomic_write(BUNDLE / "key.txt") as fh:
            fh.write(data_key() + "\n")
        print(report.summary())
        print(f"wrote {BUNDLE} ({len(obs)} observations)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
