"""Realism check of the simulated lab against the real Hamner & Delp (2013) data.

    python scripts/realism_check.py [--seed 0] [--json out.json]

Both cohorts go through the same steps 1-3 (biomotion.extract_observations, N = 50).
The Hamner trials are run without the range-of-motion check (their OpenSim forearm
pro_sup sits near 90-110 deg, outside the canonical +-95 deg limit; see docs/simulation.md).
Figures printed (and used in docs/simulation.md):

1. mean cycles at 2, 3, 4, 5 m/s: simulated (per sample a quadratic in speed fitted to the 105
   simulated observations, evaluated there) vs real (mean over the 8 runners of each trial's
   mean of all steady strides, cut by the same step 1); RMS difference per variable (deg);
2. between-runner spread: real = SD over the 8 runners at each speed, RMS over samples;
   simulated = SD of the residuals of that quadratic fit (all observations), RMS over samples;
3. steps 1-3 on the default cohort: kept / rejected / failed, each against the planted truth;
4. foot strikes: chosen stride start vs the nearest planted right foot strike;
5. planted sex effect: women minus men, mean of the runners' peak stance hip adduction
   (raw, and as the sex coefficient of an OLS on sex, speed and speed^2 over observations);
6. the pelvis path (issue 22): each observation's range of Pelvis.tx, ty and tz (forward
   surge, bob, sway; cm), simulated beside the Hamner observations (median, min-max).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

import biomotion
from biomotion import realism_table, stance_peaks, trial_mean_strides

ROOT = Path(__file__).resolve().parents[1]
HAMNER = ROOT.parent / "shared" / "datasets" / "hamner2013-running"
SPEEDS = (2.0, 3.0, 4.0, 5.0)
COMPARED = ("RightUpperLeg.z", "RightLowerLeg.z", "RightFoot.z", "LeftUpperLeg.z",
            "LeftLowerLeg.z", "LeftFoot.z", "RightUpperLeg.x", "RightUpperLeg.y", "Pelvis.z",
            "Pelvis.x", "Pelvis.y", "L5.z", "RightUpperArm.z", "RightForeArm.z")


def pipeline_checks(folder: Path, obs, report) -> dict:
    truth = json.loads((folder / "truth.json").read_text())
    t = pd.DataFrame(truth["trials"])
    merged = report.table.merge(t[["subject", "trial", "artefact", "expected",
                                   "right_foot_strikes_s", "true_stance_peaks_deg"]],
                                on=["subject", "trial"])
    outcome = pd.crosstab(merged.artefact.replace("", "clean"), merged.status)
    kept = merged[merged.status == "kept"]
    err = [np.min(np.abs(np.array(s) - c)) for s, c in zip(kept.right_foot_strikes_s,
                                                          kept.chosen_start_s)]
    peaks = pd.DataFrame([stance_peaks(w) for w in obs.W])
    peaks["subject"], peaks["sex"] = obs.meta.subject.to_numpy(), obs.meta.sex.to_numpy()
    per_runner = peaks.groupby(["subject", "sex"]).peak_hip_adduction_deg.mean().reset_index()
    diff = per_runner.groupby("sex").peak_hip_adduction_deg.mean()
    true_peaks = pd.DataFrame(list(kept.true_stance_peaks_deg))
    true_peaks["subject"] = kept.subject.to_numpy()
    true_peaks["sex"] = true_peaks.subject.map(
        {p["subject"]: p["sex"] for p in truth["participants"]})
    tdiff = true_peaks.groupby(["subject", "sex"]).peak_hip_adduction_deg.mean() \
        .reset_index().groupby("sex").peak_hip_adduction_deg.mean()
    # Same comparison at equal speed: women run slower here and adduction grows with speed.
    v = obs.meta.speed_m_s.to_numpy(float)
    female = (peaks.sex == "F").to_numpy(float)
    X = np.column_stack([np.ones_like(v), female, v, v ** 2])
    beta = np.linalg.lstsq(X, peaks.peak_hip_adduction_deg.to_numpy(), rcond=None)[0]
    per_trial = np.abs(peaks.peak_hip_adduction_deg.to_numpy()
                       - true_peaks.peak_hip_adduction_deg.to_numpy())
    return {
        "counts": report.counts(), "outcome_by_artefact": outcome.to_dict(),
        "all_as_expected": bool((merged.status.replace("failed", "rejected")
                                 == merged.expected).all()),
        "strike_error_s": {"median": float(np.median(err)), "max": float(np.max(err))},
        "female_minus_male_peak_hip_adduction_deg": {
            "planted": truth["effects"]["female_peak_hip_adduction_deg"],
            "true_realised": float(tdiff["F"] - tdiff["M"]),
            "recovered": float(diff["F"] - diff["M"]),
            "recovered_speed_adjusted": float(beta[1])},
        "per_trial_peak_hip_adduction_abs_error_deg": {"median": float(np.median(per_trial)),
                                                       "max": float(np.max(per_trial))},
    }


def pelvis_ranges(simulated, real) -> dict:
    """Per observation, the range (cm) of each pelvis translation: median and min-max."""
    out = {}
    for j, name in enumerate(("Pelvis.tx", "Pelvis.ty", "Pelvis.tz")):
        for label, obs in (("simulated", simulated), ("hamner", real)):
            r = 100 * np.ptp(obs.W[:, :, j], axis=1)
            out[f"{name} {label}"] = {"median": float(np.median(r)), "min": float(r.min()),
                                      "max": float(r.max())}
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        res = biomotion.simulate_lab(Path(tmp) / "lab", seed=args.seed)
        obs, report = biomotion.extract_observations(biomotion.read_cohort(res.cohort_csv))
        out = pipeline_checks(res.out_dir, obs, report)
    print(json.dumps(out, indent=1))
    if HAMNER.is_dir():
        hamner = biomotion.read_hamner(HAMNER)
        real, _ = biomotion.extract_observations(hamner, rom_limits={})
        means, meta = trial_mean_strides(hamner)
        table = realism_table(obs, real, means, meta, COMPARED, SPEEDS)
        print(table.pivot(index="variable", columns="speed_m_s", values="rms_diff_deg")
              .loc[list(COMPARED)].round(2).to_string())
        spread = table.groupby("variable")[["real_spread_deg", "sim_spread_deg"]].mean()
        print(spread.loc[list(COMPARED)].round(2).to_string())
        out["realism"] = table.to_dict(orient="records")
        out["pelvis_range_cm"] = pelvis_ranges(obs, real)
        print(json.dumps(out["pelvis_range_cm"], indent=1))
    else:
        print(f"{HAMNER} absent: realism figures skipped", file=sys.stderr)
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
