"""Per runner: the physics of ``bench_crowd.py``'s sampled individuals, to find the failing ones.

Run from the repository root::

    python benchmarks/crowd_runners.py simulated-lab            # mixed preset, 50 runners
    python benchmarks/crowd_runners.py hamner2013 --preset paper -o runners.csv

The runners are ``bench_crowd.py``'s (``bm.crowd_inputs(gen, n, 11)`` at 2.5-5.5 m/s,
runner ``i`` the style ``Style(11, i)``), written as 4-cycle BVH files at 120 fps and read
back by pybvh.  One row per runner: its inputs, the worst flight acceleration (|a/g - 1|),
the contact time against the force plates, and ``held_over_predicted``: the written stance
(``Cycle.contact_phases``) over the predicted one (``Cycle.contact``), both feet's geometric
mean.  The summary splits the contact time's spread around its speed trend (SD of the log)
into the part from stances ended early and the part from the predicted timing.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

import biomotion as bm
from biomotion.core._csv import write_csv
from bench_crowd import PHYSICS_SPEEDS, measure_file  # noqa: E402  (benchmarks/)


def _stance_ratio(cycle) -> float:
    held, pred = cycle.contact_phases(), cycle.contact
    right = held.right_toe_off / pred.right_toe_off
    left = (held.left_toe_off - held.left_strike) / (pred.left_toe_off - pred.left_strike)
    return float(np.sqrt(right * left))


def runners(cohort: str, preset: str, n: int, seed: int = 11) -> pd.DataFrame:
    """One row per sampled runner of ``bench_crowd.py``'s physics."""
    obs, _ = bm.load_observations(cohort)
    gen = bm.BioMotionGenerator.from_preset(preset).fit(obs)
    table = bm.crowd_inputs(gen, n, seed, speed=PHYSICS_SPEEDS)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, cycle in enumerate(gen.sample(table, seed=seed)):
            path = Path(tmp) / f"runner_{i}.bvh"
            cycle.to_bvh(path, n_cycles=4, fps=120.0)
            m = measure_file(path, cycle.inputs["height_m"], cycle.inputs["speed_m_s"])
            rows.append({"runner": i, "style": f"Style({seed}, {i})", **table.iloc[i].to_dict(),
                         "acc_rel_worst": m["acc_rel_worst"], "contact_rel": m["contact_rel"],
                         "held_over_predicted": _stance_ratio(cycle)})
    return pd.DataFrame(rows)


def spread(df: pd.DataFrame) -> dict:
    """SD of the log contact time around its linear speed trend: in all, from stances
    ended early, from the predicted timing."""
    def resid(y):
        return y - np.polyval(np.polyfit(df.speed_m_s, y, 1), df.speed_m_s)
    total = np.log1p(df.contact_rel.to_numpy())
    early = np.log(df.held_over_predicted.to_numpy())
    return {"all": float(resid(total).std(ddof=1)), "ended_early": float(resid(early).std(ddof=1)),
            "predicted": float(resid(total - early).std(ddof=1))}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cohort")
    parser.add_argument("--preset", default="mixed")
    parser.add_argument("-n", type=int, default=50)
    parser.add_argument("-o", "--output", help="also write the table here (CSV)")
    args = parser.parse_args(argv)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        df = runners(args.cohort, args.preset, args.n)
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        print(df.round(3).to_string(index=False))
    s = spread(df)
    print(f"flight accel. beyond 15 % of g: {int((df.acc_rel_worst > 0.15).sum())} of {len(df)}"
          f" (worst {100 * df.acc_rel_worst.max():.1f} %); contact {100 * df.contact_rel.min():+.1f}"
          f" to {100 * df.contact_rel.max():+.1f} %; held / predicted median "
          f"{df.held_over_predicted.median():.2f}, min {df.held_over_predicted.min():.2f}; SD of "
          f"log contact around the speed trend {100 * s['all']:.1f} % (stances ended early "
          f"{100 * s['ended_early']:.1f} %, predicted timing {100 * s['predicted']:.1f} %)")
    if args.output:
        write_csv(df, args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
