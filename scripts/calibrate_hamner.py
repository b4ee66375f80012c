"""Calibrate the simulated lab's running-cycle model from Hamner & Delp (2013).

Run once from the repository root (reads ../shared/datasets/hamner2013-running):

    python scripts/calibrate_hamner.py [--data DIR] [--out biomotion/datasets/data/calibration]

Writes ``hamner2013.npz`` (derived statistics only, ``allow_pickle=False``) and
``hamner2013.json`` (a card: citation, method, figures).  The raw files are
never copied.  Per trial: right heel-forward events from the kinematics (Zeni
et al. 2008, ``biomotion.detect_foot_strikes(method="zeni")``), every full
stride between them normalised to 100 samples (``biomotion.normalise_stride``);
per runner x speed the mean stride; the touchdown after each event from the
trial's force plates (``grf/``, ``biomotion.force_plate_events``); then
:func:`biomotion.datasets._calibration.fit_cycle_model`.

Hamner SR, Delp SL (2013). Muscle contributions to fore-aft and vertical body
mass center accelerations over a range of running speeds. J Biomech
46(4):780-787. doi:10.1016/j.jbiomech.2012.11.024
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd

import biomotion
from biomotion.datasets._calibration import fit_cycle_model
from biomotion.core._atomic import atomic_write
from biomotion.steps._normalisation import normalise_stride

ROOT = Path(__file__).resolve().parents[1]
N_SAMPLES = 100
CITATION = ("Hamner SR, Delp SL (2013). Muscle contributions to fore-aft and vertical body mass "
            "center accelerations over a range of running speeds. J Biomech 46(4):780-787. "
            "doi:10.1016/j.jbiomech.2012.11.024")


def contact_lag(grf_path: Path, zeni: np.ndarray) -> float:
    """Median delay (fraction of a stride) from the Zeni event to the force-plate touchdown."""
    truth = biomotion.force_plate_events(biomotion.read_grf(grf_path)).right_s
    if len(zeni) < 2 or not len(truth):
        return np.nan
    stride = float(np.median(np.diff(zeni)))
    lags = [truth[truth >= z].min() - z for z in zeni
            if (truth >= z).any() and truth[truth >= z].min() - z < 0.25 * stride]
    return float(np.median(lags) / stride) if lags else np.nan


def trial_strides(path: Path, height_m: float, grf_path: Path):
    """Normalised strides (k, 100, 72), durations (k,), observed mask and contact lag."""
    motion = biomotion.read_mot(path, height_m=height_m)
    # Strides are cut at Zeni's event (heel most forward): a purely kinematic event the
    # simulator can place exactly; the touchdown delay after it is stored separately.
    strikes = np.asarray(biomotion.detect_foot_strikes(motion, height_m=height_m,
                                                       method="zeni").right_s, float)
    strides, durations = [], []
    for t0, t1 in zip(strikes[:-1], strikes[1:]):
        stride, duration = normalise_stride(motion, t0, t1, N_SAMPLES)
        stride[:, 1] -= stride[:, 1].mean()  # absolute height: the simulator sets ground contact
        stride[:, :3] /= height_m
        strides.append(stride)
        durations.append(duration)
    return (np.stack(strides), np.array(durations), motion.observed,
            contact_lag(grf_path, strikes))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path,
                        default=ROOT.parent / "shared" / "datasets" / "hamner2013-running")
    parser.add_argument("--out", type=Path, default=ROOT / "biomotion" / "datasets" / "data" / "calibration")
    args = parser.parse_args(argv)
    subjects = pd.read_csv(args.data / "subjects.csv").set_index("subject")
    rows, means, observed = [], [], np.zeros(len(biomotion.VARIABLES), bool)
    stride_resid = []
    for path in sorted((args.data / "ik").glob("subject*_run*_ik_coords.mot")):
        match = re.match(r"(subject\d+)_run(\d+)_ik_coords", path.stem)
        subject, speed = match.group(1), int(match.group(2)) / 100.0
        height = float(subjects.loc[subject, "height_m"])
        grf = args.data / "grf" / path.name.replace("_ik_coords", "_grf_forces")
        strides, durations, obs, lag = trial_strides(path, height, grf)
        observed |= obs
        means.append(strides.mean(axis=0))
        stride_resid.append(strides - strides.mean(axis=0))
        rows.append(dict(subject=subject, speed_m_s=speed, height_m=height, n_strides=len(strides),
                         stride_duration_s=float(durations.mean()),
                         stride_duration_sd_s=float(durations.std(ddof=1)),
                         stride_frequency_hz=float(1.0 / durations.mean()),
                         contact_lag_fraction=lag))
        print(f"{path.name}: {len(strides)} strides, {durations.mean():.3f} s", file=sys.stderr)
    table = pd.DataFrame(rows)
    X = np.stack(means)
    X[:, :, ~observed] = 0.0
    R = np.concatenate(stride_resid)
    R[:, :, ~observed] = 0.0
    model = fit_cycle_model(X, table.speed_m_s, table.subject, table.stride_frequency_hz,
                            table.height_m, stride_residuals=R, n_trials=len(table),
                            contact_lags=table.contact_lag_fraction.to_numpy(),
                            source=CITATION)
    args.out.mkdir(parents=True, exist_ok=True)
    model.save(args.out / "hamner2013.npz")
    resid = X - model.mean_cycle(table.speed_m_s.to_numpy())
    ang = np.array([not v.startswith("Pelvis.t") for v in biomotion.VARIABLES]) & observed
    card = {
        "name": "hamner2013 running-cycle calibration",
        "source": CITATION,
        "data": "../shared/datasets/hamner2013-running (not copied; derived statistics only)",
        "terms": "Raw data open access, license text unconfirmed: only these derived statistics "
                 "are committed.",
        "method": {
            "strides": "right heel-forward event to the next (biomotion.detect_foot_strikes, "
                       "method='zeni', Zeni et al. 2008); each stride cubic-spline normalised "
                       f"to {N_SAMPLES} samples",
            "contact_lag": "per trial the median delay from the Zeni event to the force-plate "
                           "touchdown (biomotion.force_plate_events: vertical force through 20 N "
                           "after >= 50 ms unloaded), as a fraction of the stride; the model keeps "
                           "a least-squares line in speed over the 32 trials",
            "runner_speed_mean": "mean of the strides of each trial (one trial per runner x speed)",
            "speed_model": "per sample and variable a quadratic in (v - 3.5 m/s), least squares "
                           "over the 32 runner x speed means; outside 2-5 m/s linear along the "
                           "tangent at the nearer end",
            "runner_modes": "PCA of the runner-mean residuals (after the speed model), modes "
                            "kept to 95 % of variance, at most 6; SD = singular value / "
                            "sqrt(n_runners - 1)",
            "trial_modes": "PCA of the within-runner residuals, at most 4 modes",
            "stride_modes": "PCA of single strides minus their trial mean, at most 4 modes",
            "translations": "divided by runner height; Pelvis.ty minus its stride mean",
            "stride_frequency": "1 / mean stride duration; quadratic in speed, same extrapolation",
        },
        "figures": {
            "n_trials": int(len(table)), "n_runners": int(model.n_runners),
            "speeds_m_s": model.speeds.tolist(),
            "strides_per_trial": [int(table.n_strides.min()), int(table.n_strides.max())],
            "stride_frequency_hz_by_speed": table.groupby("speed_m_s")
            .stride_frequency_hz.mean().round(3).to_dict(),
            "runner_mode_sd": model.runner_sd.round(3).tolist(),
            "trial_mode_sd": model.trial_sd.round(3).tolist(),
            "stride_mode_sd": model.stride_sd.round(3).tolist(),
            "freq_runner_sd_log": round(model.freq_runner_sd, 4),
            "contact_lag_fraction_by_speed": {str(v): round(float(model.contact_lag(v)), 4)
                                              for v in model.speeds},
            "speed_model_rms_residual_deg": float(np.sqrt(np.mean(resid[:, :, ang] ** 2))),
        },
        "observed_variables": [v for v, o in zip(biomotion.VARIABLES, observed) if o],
        "trials": table.round(4).to_dict(orient="records"),
    }
    with atomic_write(args.out / "hamner2013.json") as fh:
        json.dump(card, fh, indent=1)
    print(json.dumps(card["figures"], indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
