"""Research helper: Hamner & Delp (2013) strides cut at force-plate events.

Phase-1 stand-in for the steps branch (issue 9), which makes force-plate
accurate foot strikes the default and adds toe-off phases to every
observation.  Here the events come straight from the treadmill force plates
(``grf/*.mot``, 1000 Hz, same clock as the IK files): a foot strike is the
vertical force rising through 20 N after >= 50 ms unloaded, a toe-off the
force falling through it (SOURCE.md).  Only used by the benchmark scripts.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

import biomotion as bm
from biomotion.core._motion import META_COLUMNS, Observations
from biomotion.steps._cleaning import align_heading, correct_offsets
from biomotion.steps._normalisation import normalise_stride
from biomotion.steps._strides import representative

_THRESHOLD_N = 20.0
_MIN_UNLOADED_S = 0.05
EVENT_COLUMNS = ("toe_off_phase", "left_strike_phase", "left_toe_off_phase", "contact_time_s")


def read_grf(path) -> pd.DataFrame:
    """The force file as a DataFrame (``time`` then the force columns)."""
    lines = Path(path).read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.strip() == "endheader") + 1
    from io import StringIO

    return pd.read_csv(StringIO("\n".join(lines[start:])), sep=r"\s+")


def force_events(t: np.ndarray, fy: np.ndarray):
    """(strikes, toe_offs) times (s) of one foot's vertical force, interpolated at 20 N."""
    loaded = fy > _THRESHOLD_N
    up = np.flatnonzero(~loaded[:-1] & loaded[1:])
    down = np.flatnonzero(loaded[:-1] & ~loaded[1:])

    def cross(i):
        return t[i] + (_THRESHOLD_N - fy[i]) / (fy[i + 1] - fy[i]) * (t[i + 1] - t[i])

    strikes = np.array([cross(i) for i in up])
    offs = np.array([cross(i) for i in down])
    # a strike counts after >= 50 ms of unloading (rejects flicker at threshold)
    keep = [k for k, s in enumerate(strikes)
            if (offs[offs < s].size and s - offs[offs < s].max() >= _MIN_UNLOADED_S)]
    return strikes[keep], offs


def _phase(events: np.ndarray, t0: float, t1: float) -> float:
    inside = events[(events > t0) & (events < t1)]
    return float((inside[0] - t0) / (t1 - t0)) if inside.size else np.nan


def load(n_samples: int = 50, cut: str = "force"):
    """Hamner observations with force-plate event phases in meta.

    Parameters
    ----------
    cut : {"force", "kinematic"}
        ``"force"``: strides cut at force-plate right strikes (the
        representative steady stride, chosen as the pipeline does);
        ``"kinematic"``: today's pipeline strides, events located inside them.

    Returns
    -------
    Observations (the pipeline's kept trials), meta with :data:`EVENT_COLUMNS`.
    """
    obs, report = bm.load_observations("hamner2013", n_samples=n_samples)
    cohort = bm.load_cohort("hamner2013")
    kept = report.table[report.table["status"] == "kept"].reset_index(drop=True)
    from biomotion.datasets._paths import shared_datasets
    root = shared_datasets() / "hamner2013-running"
    W, metas = [], []
    for k, rec in kept.iterrows():
        i = int(np.flatnonzero((cohort.meta["subject"] == rec.subject)
                               & (cohort.meta["trial"] == rec.trial))[0])
        row = cohort.meta.iloc[i]
        grf = read_grf(root / "grf" / f"{rec.subject}_{rec.trial}_grf_forces.mot")
        t = grf["time"].to_numpy()
        rs, ro = force_events(t, grf["R_ground_force_vy"].to_numpy())
        ls, lo = force_events(t, grf["L_ground_force_vy"].to_numpy())
        meta = obs.meta.iloc[k].to_dict()
        if cut == "kinematic":
            t0 = float(rec.chosen_start_s)
            t1 = t0 + float(rec.stride_duration_s)
            W.append(obs.W[k])
        else:
            motion = cohort.load_trial(i)
            motion, _ = correct_offsets(motion)
            motion, _ = align_heading(motion)
            lo_t, hi_t = motion.start_time, motion.start_time + (motion.n_frames - 1) * motion.frame_time
            s = rs[(rs >= lo_t) & (rs <= hi_t)]
            dur = np.diff(s)
            ok = np.flatnonzero(np.abs(dur / np.median(dur) - 1) <= 0.25)
            strides = np.stack([normalise_stride(motion, s[j], s[j + 1], n_samples)[0] for j in ok])
            best, _ = representative(strides, np.array(
                [not v.startswith("Pelvis.t") for v in bm.VARIABLES]) & motion.observed)
            t0, t1 = float(s[ok[best]]), float(s[ok[best] + 1])
            W.append(strides[best])
            meta["stride_duration_s"] = t1 - t0
        off = _phase(ro, t0, t1)
        meta.update(toe_off_phase=off, left_strike_phase=_phase(ls, t0, t1),
                    left_toe_off_phase=_phase(lo, t0, t1), contact_time_s=off * (t1 - t0))
        metas.append(meta)
    meta = pd.DataFrame(metas, columns=list(META_COLUMNS) + list(EVENT_COLUMNS))
    return Observations(np.stack(W), meta, obs.observed)
