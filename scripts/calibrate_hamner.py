"""Calibrate the simulated lab's running-cycle model from Hamner & Delp (2013).

Run once from the repository root (reads ../shared/datasets/hamner2013-running):

    python scripts/calibrate_hamner.py [--data DIR] [--out data/calibration]

Writes ``hamner2013.npz`` (derived statistics only, ``allow_pickle=False``) and
``hamner2013.json`` (a card: citation, method, figures).  The raw files are
never copied.  Per trial: right foot strikes from the kinematics (step 1,
``biomotion.detect_foot_strikes``), every full stride normalised to 100
samples (``biomotion.normalise_stride``); per runner x speed the mean stride;
then :func:`biomotion.fit_cycle_model`.  The contact phases
(touchdowns and toe-offs of both feet after each heel-forward event) come from the
trials' force plates (``grf/``, ``biomotion.force_plate_events``); only their
per-trial medians enter the model.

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
from biomotion import atomic_write, fit_cycle_model, normalise_stride

ROOT = Path(__file__).resolve().parents[1]
N_SAMPLES = 100
PHASE_COLUMNS = ("touchdown_phase", "toe_off_phase", "left_strike_phase", "left_toe_off_phase")
CITATION = ("Hamner SR, Delp SL (2013). Muscle contributions to fore-aft and vertical body mass "
            "center accelerations over a range of running speeds. J Biomech 46(4):780-787. "
            "doi:10.1016/j.jbiomech.2012.11.024")


def contact_phases(grf_path: Path, zeni: np.ndarray) -> np.ndarray:
    """Median phases (fractions of the stride after Zeni's event) of the force-plate events.

    Per stride between two Zeni events: the right touchdown, the right toe-off after it, the
    left touchdown after that and the left toe-off after that; shape (4,) (NaN if none).
    """
    events = biomotion.force_plate_events(biomotion.read_grf(grf_path))
    rs, ro = events.right_s, events.right_toe_offs_s
    ls, lo = events.left_s, events.left_toe_offs_s
    rows = []
    for a, b in zip(zeni[:-1], zeni[1:]):
        T = b - a
        td = rs[(rs > a - 0.1 * T) & (rs < a + 0.5 * T)]
        if not len(td):
            continue
        events = [td[0]]
        for series in (ro, ls, lo):
            later = series[series > events[-1]]
            events.append(later[0] if len(later) else np.nan)
        rows.append((np.array(events) - a) / T)
    return np.nanmedian(rows, axis=0) if rows else np.full(4, np.nan)


def trial_strides(path: Path, height_m: float):
    """Normalised strides (k, 100, 72), durations (k,), observed mask and Zeni events (s)."""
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
    return np.stack(strides), np.array(durations), motion.observed, strikes


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path,
                        default=ROOT.parent / "shared" / "datasets" / "hamner2013-running")
    parser.add_argument("--out", type=Path, default=ROOT / "data" / "calibration")
    args = parser.parse_args(argv)
    subjects = pd.read_csv(args.data / "subjects.csv").set_index("subject")
    rows, means, observed = [], [], np.zeros(len(biomotion.VARIABLES), bool)
    stride_resid = []
    for path in sorted((args.data / "ik").glob("subject*_run*_ik_coords.mot")):
        match = re.match(r"(subject\d+)_run(\d+)_ik_coords", path.stem)
        subject, speed = match.group(1), int(match.group(2)) / 100.0
        height = float(subjects.loc[subject, "height_m"])
        strides, durations, obs, zeni = trial_strides(path, height)
        grf = args.data / "grf" / path.name.replace("_ik_coords", "_grf_forces")
        phases = contact_phases(grf, zeni)
        observed |= obs
        means.append(strides.mean(axis=0))
        stride_resid.append(strides - strides.mean(axis=0))
        rows.append(dict(subject=subject, speed_m_s=speed, height_m=height, n_strides=len(strides),
                         stride_duration_s=float(durations.mean()),
                         stride_duration_sd_s=float(durations.std(ddof=1)),
                         stride_frequency_hz=float(1.0 / durations.mean()),
                         touchdown_phase=phases[0], toe_off_phase=phases[1],
                         left_strike_phase=phases[2], left_toe_off_phase=phases[3]))
        print(f"{path.name}: {len(strides)} strides, {durations.mean():.3f} s", file=sys.stderr)
    table = pd.DataFrame(rows)
    X = np.stack(means)
    X[:, :, ~observed] = 0.0
    R = np.concatenate(stride_resid)
    R[:, :, ~observed] = 0.0
    model = fit_cycle_model(X, table.speed_m_s, table.subject, table.stride_frequency_hz,
                            table.height_m, stride_residuals=R, n_trials=len(table),
                            contact_phases=table[list(PHASE_COLUMNS)].to_numpy(),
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
            "contact_phases": "force plates (grf/, same clock; biomotion.force_plate_events): "
                              "touchdown = vertical force rising through 20 N after >= 50 ms "
                              "unloaded, toe-off = falling through 20 N; per stride between two Zeni events the phases of "
                              "the right touchdown, right toe-off, left touchdown and left "
                              "toe-off after the first event, median per trial; a quadratic in "
                              "speed over the 32 trials (linear outside 2-5 m/s); between-runner "
                              "SD of log duty factor",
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
            "contact_phases_by_speed": {
                str(v): dict(zip(("touchdown", "toe_off", "left_strike", "left_toe_off"),
                                 np.round(model.contact_phases(v), 4).tolist()))
                for v in model.speeds},
            "contact_time_s_by_speed": {
                str(v): round(float(np.diff(model.contact_phases(v)[:2])[0]
                                    / model.stride_frequency(v)), 4) for v in model.speeds},
            "duty_runner_sd_log": round(model.duty_runner_sd, 4),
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
