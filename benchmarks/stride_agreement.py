"""Foot strikes and toe-offs from kinematics against force plates (Hamner & Delp 2013).

Usage (from the repository root, about 2 minutes)::

    python benchmarks/stride_agreement.py [--hamner ../shared/datasets/hamner2013-running] [--json OUT.json]

For each of the 32 shared trials, the events of every kinematic method
(``biomotion.STRIKE_METHODS``) are matched with the force-plate events of the
same trial (``biomotion.force_plate_events`` on ``grf/``: vertical force
through 20 N after >= 50 ms unloaded), both feet, within 0.1 s.  Errors are
found minus true, in frames of the trial (100 or 120 Hz) and in ms.  Printed:
per method and event, the median and 95th percentile of the absolute error
and the median signed error (bias), overall and per speed.

The default method's two parameters (``strike_fraction`` of
``"heel-speed"`` and the toe-off ``toe_clearance_s``) are then
cross-validated leave-one-runner-out: for each runner, the value on a grid
with the smallest median absolute error on the other seven runners is applied
to the held-out one; the held-out errors, pooled, are the figure for runners
the parameter never saw.  Trials whose force-plate events cannot be found are
reported and skipped.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

import biomotion as bm
from report import emit_json, hamner_arguments

FRACTIONS = np.round(np.arange(0.30, 0.701, 0.05), 2)
CLEARANCES_S = np.round(np.arange(0.003, 0.0111, 0.001), 3)


def _stats(frames: pd.Series, fps: pd.Series) -> dict:
    ok = frames.notna()
    e, ms = frames[ok].to_numpy(), (frames[ok] / fps[ok] * 1000).to_numpy()
    if not len(e):
        return {"matched": 0, "missed": int((~ok).sum())}
    return {"matched": int(len(e)), "missed": int((~ok).sum()),
            "median_abs_frames": float(np.median(np.abs(e))),
            "p95_abs_frames": float(np.percentile(np.abs(e), 95)),
            "median_bias_frames": float(np.median(e)),
            "median_abs_ms": float(np.median(np.abs(ms))),
            "p95_abs_ms": float(np.percentile(np.abs(ms), 95)),
            "median_bias_ms": float(np.median(ms))}


def collect(folder: Path) -> tuple[pd.DataFrame, list[str]]:
    """One row per true event and variant: subject, speed, fps, variant, event, error (frames)."""
    cohort = bm.read_hamner(folder)
    rows, skipped = [], []
    for i in range(len(cohort)):
        meta = cohort.meta.iloc[i]
        name = f"{meta.subject}_{meta.trial}"
        try:
            truth = bm.force_plate_events(bm.read_grf(folder / "grf" / f"{name}_grf_forces.mot"))
            motion = cohort.load_trial(i)
        except bm.DataError as exc:
            skipped.append(f"{name}: {exc}")
            continue
        kw = dict(height_m=float(meta.height_m), speed_m_s=float(meta.speed_m_s))
        variants = {m: bm.detect_foot_strikes(motion, method=m, **kw) for m in bm.STRIKE_METHODS}
        variants.update({f"fraction={f}": bm.detect_foot_strikes(motion, strike_fraction=f, **kw)
                         for f in FRACTIONS})
        variants.update({f"clearance={c}": bm.detect_foot_strikes(motion, toe_clearance_s=c, **kw)
                         for c in CLEARANCES_S})
        for variant, found in variants.items():
            e = bm.event_errors(found, truth)
            rows.append(e.assign(subject=meta.subject, speed_m_s=float(meta.speed_m_s),
                                 fps=motion.fps, variant=variant,
                                 error_frames=e.error_s * motion.fps))
    return pd.concat(rows, ignore_index=True), skipped


def _table(df: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    out = [{**dict(zip(by, key if isinstance(key, tuple) else (key,))),
            **_stats(g.error_frames, g.fps)} for key, g in df.groupby(by, sort=False)]
    return pd.DataFrame(out)


def loro(df: pd.DataFrame, event: str, prefix: str, grid) -> tuple[dict, pd.DataFrame]:
    """Leave-one-runner-out: per held-out runner the grid value best on the others."""
    d = df[(df.event == event) & df.variant.str.startswith(prefix)]

    def best(train):
        score = train.groupby("variant").error_frames.apply(lambda e: np.nanmedian(np.abs(e)))
        return score.idxmin()

    held, chosen = [], {}
    for runner in sorted(d.subject.unique()):
        pick = best(d[d.subject != runner])
        chosen[runner] = float(pick.split("=")[1])
        held.append(d[(d.subject == runner) & (d.variant == pick)])
    held = pd.concat(held)
    return {"chosen_per_runner": chosen, "chosen_on_all_runners": float(best(d).split("=")[1]),
            **_stats(held.error_frames, held.fps)}, held


def main(argv=None) -> int:
    args = hamner_arguments(__doc__.splitlines()[0], argv)
    if args is None:
        return 1
    df, skipped = collect(args.hamner)
    methods = df[df.variant.isin(bm.STRIKE_METHODS)]
    overall = _table(methods, ["event", "variant"])
    per_speed = _table(methods, ["event", "variant", "speed_m_s"])
    strike_loro, strike_held = loro(df, "strike", "fraction=", FRACTIONS)
    off_loro, off_held = loro(df, "toe_off", "clearance=", CLEARANCES_S)
    fmt = {"float_format": lambda x: f"{x:.2f}", "index": False}
    print(f"{df.subject.nunique()} runners, {len(df.groupby(['subject', 'speed_m_s']))} trials; "
          f"skipped: {skipped or 'none'}\n")
    print("All methods, both feet (frames; bias = median of found minus true):")
    print(overall.to_string(**fmt))
    print("\nPer speed:")
    print(per_speed.to_string(**fmt))
    for title, res, held in (("heel-speed strike_fraction", strike_loro, strike_held),
                             ("toe_clearance_s", off_loro, off_held)):
        print(f"\nLeave-one-runner-out, {title}: chosen {res['chosen_per_runner']}; "
              f"on all runners (the library's default): {res['chosen_on_all_runners']}")
        print(_table(held.assign(all="all"), ["all"]).to_string(**fmt))
        print(_table(held, ["speed_m_s"]).to_string(**fmt))
    summary = {
        "trials": int(len(df.groupby(["subject", "speed_m_s"]))), "skipped": skipped,
        "match_window_s": 0.1,
        "methods": overall.to_dict(orient="records"),
        "per_speed": per_speed.to_dict(orient="records"),
        "loro_strike_fraction": {**strike_loro, "grid": FRACTIONS.tolist(),
                                 "per_speed": _table(strike_held, ["speed_m_s"]).to_dict(orient="records")},
        "loro_toe_clearance_s": {**off_loro, "grid": CLEARANCES_S.tolist(),
                                 "per_speed": _table(off_held, ["speed_m_s"]).to_dict(orient="records")},
    }
    emit_json(summary, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
