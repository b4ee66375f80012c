"""Bodies at the right height: imported Hamner trials and BVH written by a model fitted on them.

Usage (from the repository root, about 30 s; needs ../shared/datasets/hamner2013-running)::

    python benchmarks/body_height.py [--json OUT.json]

1. ``read_mot`` on the 32 trials, placed by the hip-joint-centre offset alone
   (``ground="model"``) and then checked against the feet (``ground="feet"``,
   the default): per trial, the median over the force plates' stances (both
   feet) of the lowest foot point (heel, toe joint or toe tip) at mid-stance,
   halfway from strike to toe-off; and the imported skeleton's standing height
   against the subject's.
2. A generator fitted on ``hamner2013`` writes BVH (2 cycles, 120 Hz) for three
   bodies; pybvh reads them back and its forward kinematics give the lowest
   foot point (foot, toe joints, toe end site) at each foot's mid-stance (from
   the observations' mean contact phases), the standing height of its rest pose
   (head end site above the lowest point) and the highest head top while running.
"""

from __future__ import annotations

import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

import biomotion as bm
from biomotion import SEGMENTS
from report import emit_json, hamner_arguments

BODIES = ((1.75, 3.5), (1.62, 2.5), (1.88, 4.5))


def imported(folder: Path) -> pd.DataFrame:
    cohort = bm.read_hamner(folder)
    rows = []
    for i in range(len(cohort)):
        meta = cohort.meta.iloc[i]
        truth = bm.force_plate_events(bm.read_grf(
            folder / "grf" / f"{meta.subject}_{meta.trial}_grf_forces.mot"))
        row = {"subject": meta.subject, "trial": meta.trial, "height_m": float(meta.height_m)}
        for ground in ("model", "feet"):
            m = bm.read_mot(cohort.path(i), height_m=float(meta.height_m), ground=ground)
            rot, pos = m.skeleton.global_transforms(m.values)
            marks = m.skeleton.landmarks(transforms=(rot, pos))
            mids = []
            for side, key in (("Right", "right"), ("Left", "left")):
                low = np.minimum.reduce([marks[f"{side}Heel"][:, 1], marks[f"{side}ToeTip"][:, 1],
                                         pos[:, SEGMENTS.index(f"{side}Toe"), 1]])
                for strike in getattr(truth, f"{key}_s"):
                    mid = 0.5 * (strike + truth.contact_time(key, strike)[0])
                    if np.isfinite(mid) and m.times[0] <= mid <= m.times[-1]:
                        mids.append(np.interp(mid, m.times, low))
            row[f"mid_stance_low_m_{ground}"] = float(np.median(mids))
            row["standing_height_m"] = m.skeleton.height
        rows.append(row)
    return pd.DataFrame(rows)


def written() -> pd.DataFrame:
    import pybvh

    obs, _ = bm.load_observations("hamner2013")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gen = bm.BioMotionGenerator.from_preset("pls-runner").fit(obs)
        cycles = [(h, v, gen.cycle(age=30, sex="M", height_m=h, weight_kg=70, speed_m_s=v))
                  for h, v in BODIES]
    meta = obs.meta
    mids = {"Right": 0.5 * meta.toe_off_phase.mean(),
            "Left": 0.5 * (meta.left_strike_phase + meta.left_toe_off_phase).mean()}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for h, v, cycle in cycles:
            path = Path(tmp) / "run.bvh"
            cycle.to_bvh(path, n_cycles=2, fps=120)
            other = pybvh.read_bvh_file(path, world_up="+y")
            pos, idx = other.node_positions() / 100, other.node_index
            phase = (np.arange(other.frame_count) * other.frame_time
                     / cycle.stride_duration_s) % 1.0
            lows = []
            for side, mid in mids.items():
                foot = np.min([pos[:, idx[n], 1] for n in
                               (f"{side}Foot", f"{side}Toe", f"EndSite{side}Toe")], axis=0)
                near = np.abs((phase - mid + 0.5) % 1.0 - 0.5) * cycle.stride_duration_s
                lows += list(foot[near <= 0.5 / 120])
            rest = other.rest_pose_positions() / 100
            rows.append({"height_m": h, "speed_m_s": v,
                         "mid_stance_low_m": float(np.median(lows)),
                         "standing_height_m": float(rest[idx["EndSiteHead"], 1] - rest[:, 1].min()),
                         "max_head_top_m": float(pos[:, idx["EndSiteHead"], 1].max())})
    return pd.DataFrame(rows)


def main(argv=None) -> int:
    args = hamner_arguments(__doc__.splitlines()[0], argv)
    if args is None:
        return 1
    a = imported(args.hamner)
    b = written()
    fmt = {"float_format": lambda x: f"{x:.4f}", "index": False}
    print(a.to_string(**fmt))
    print(b.to_string(**fmt))
    summary = {"imported": {
        ground: {"min_m": float(a[f"mid_stance_low_m_{ground}"].min()),
                 "median_m": float(a[f"mid_stance_low_m_{ground}"].median()),
                 "max_m": float(a[f"mid_stance_low_m_{ground}"].max())}
        for ground in ("model", "feet")},
        "standing_height_max_rel_error": float((a.standing_height_m / a.height_m - 1).abs().max()),
        "written_bvh": b.to_dict(orient="records")}
    emit_json(summary, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
