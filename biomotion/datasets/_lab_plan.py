"""The simulated lab's study design: participants and protocol (the paper's Table 1).

:class:`SimulationPlan` draws the participants (per sex: age, height, BMI and
weight from truncated normals with Table 1's mean, SD, min and max) and the
protocol (six trials per runner at runner-specific speeds, which trials carry
which artefact).  :mod:`biomotion.datasets._simulation` turns a plan into trials.
Every random draw uses its own stream ``default_rng([seed, purpose, ...])``.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.special import ndtr, ndtri

__all__ = ["SimulationPlan", "TABLE1", "SPEED_PRIORS", "CORRIDOR", "TRIAL_NAMES"]

#: Table 1 of the paper: (mean, sd, min, max) per sex.
TABLE1: dict[str, dict[str, tuple[float, float, float, float]]] = {
    "M": {"age": (32.0, 5.1, 26.0, 40.0), "weight_kg": (86.712, 16.813, 59.0, 118.0),
          "height_m": (1.779, 0.086, 1.630, 1.910), "bmi": (27.263, 4.118, 21.914, 33.412)},
    "F": {"age": (30.5, 8.472, 21.0, 44.0), "weight_kg": (74.596, 17.535, 50.0, 108.0),
          "height_m": (1.675, 0.087, 1.550, 1.780), "bmi": (26.362, 4.747, 19.257, 34.473)},
}
#: Runner-specific speeds (m/s): (mean, sd, min, max) of truncated normals (assumptions, card).
SPEED_PRIORS: dict[str, dict[str, tuple[float, float, float, float]]] = {
    "M": {"min": (2.0, 0.15, 1.7, 2.4), "normal": (3.1, 0.3, 2.5, 3.8),
          "max": (5.6, 0.4, 4.6, 6.5)},
    "F": {"min": (1.9, 0.15, 1.6, 2.3), "normal": (2.9, 0.3, 2.3, 3.6),
          "max": (5.0, 0.4, 4.2, 6.0)},
}
#: The 20 m corridor (m): acceleration, two constant-speed zones, deceleration.
CORRIDOR: dict[str, float] = {"accelerate_m": 5.0, "constant_m": 10.0, "decelerate_m": 5.0}
#: Trial order of the paper's protocol.
TRIAL_NAMES: tuple[str, ...] = ("T1", "T2", "T3", "T4", "T5", "T6")
_TRIAL_KIND = ("normal", "maximum", "normal-max 1/3", "normal-max 2/3", "minimum", "min-normal")
_FAILURES = ("truncated", "stopped-early", "dropout")
_GLITCH_VARS = ("RightForeArm.x", "LeftForeArm.x", "RightHand.y", "LeftHand.y", "Head.y")
_STREAM = {"people": 1, "speeds": 2, "artefacts": 3, "style": 4, "trial": 5, "contact": 6}


def _rng(seed: int, purpose: str, *keys: int) -> np.random.Generator:
    return np.random.default_rng([seed, _STREAM[purpose], *keys])


def _tn(rng, mean, sd, lo, hi, size=None):
    """Truncated normal by inverse CDF (scipy.stats.truncnorm is ~100x slower per call)."""
    a, b = ndtr((lo - mean) / sd), ndtr((hi - mean) / sd)
    return mean + sd * ndtri(a + (b - a) * rng.uniform(size=size))


def _check_request(seed, n_runners, n_women, fps, n_failed, n_glitched) -> None:
    for name, value in (("seed", seed), ("n_runners", n_runners), ("n_women", n_women),
                        ("n_failed", n_failed), ("n_glitched", n_glitched)):
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise ValueError(f"{name}={value!r}; expected a whole number")
    if seed < 0:
        raise ValueError(f"seed={seed}; expected a non-negative whole number")
    if n_runners < 1:
        raise ValueError(f"n_runners={n_runners}; expected at least 1 runner")
    if not 0 <= n_women <= n_runners:
        raise ValueError(f"n_women={n_women} with n_runners={n_runners}; expected "
                         f"0 <= n_women <= n_runners")
    if n_failed < 0 or n_glitched < 0 or n_failed + n_glitched > 6 * n_runners:
        raise ValueError(f"n_failed={n_failed}, n_glitched={n_glitched}; expected non-negative "
                         f"counts with n_failed + n_glitched <= {6 * n_runners} planned trials")
    if not (isinstance(fps, numbers.Real) and np.isfinite(fps) and 30 <= fps <= 1000):
        raise ValueError(f"fps={fps!r}; expected a frame rate in 30-1000 Hz (the paper: 120)")


def _draw_person(rng, sex: str) -> dict:
    t = TABLE1[sex]
    for _ in range(1000):  # BMI and height drawn, weight = BMI * h^2 kept within Table 1
        h = float(_tn(rng, *t["height_m"]))
        bmi = float(_tn(rng, *t["bmi"]))
        w = bmi * h * h
        if t["weight_kg"][2] <= w <= t["weight_kg"][3]:
            break
    h, w = round(h, 3), round(w, 1)
    return {"sex": sex, "age": round(float(_tn(rng, *t["age"]))), "height_m": h,
            "weight_kg": w, "bmi": round(w / h ** 2, 2)}


def _mismatch(people: pd.DataFrame) -> float:
    """Distance of the per-sex sample moments from Table 1 (0 = exact)."""
    score = 0.0
    for sex, group in people.groupby("sex"):
        if len(group) < 3:
            continue
        for col, (mean, sd, _, _) in TABLE1[sex].items():
            x = group[col].to_numpy(float)
            spread = max(x.std(ddof=1), 1e-3 * sd)  # equal values (rounded ages) are allowed
            score += ((x.mean() - mean) / sd) ** 2 + np.log(spread / sd) ** 2
    return score


@dataclass(frozen=True)
class SimulationPlan:
    """Participants and trials of one simulated lab, before any kinematics.

    Attributes
    ----------
    participants : DataFrame
        ``subject, sex, age, height_m, weight_kg, bmi, v_min, v_normal, v_max``.
    trials : DataFrame
        One row per recording (planned trials plus repeats), in recording
        order: ``subject, trial, kind, speed_m_s, artefact, detail, file``.
        ``artefact`` is ``""``, ``"glitch"`` (non-physiological spikes; a
        clean repeat follows as ``<trial>r``), or a failure
        (``"truncated"``, ``"stopped-early"``, ``"dropout"``).
    seed : int
    fps : float
    """

    participants: pd.DataFrame
    trials: pd.DataFrame
    seed: int
    fps: float

    @classmethod
    def draw(cls, seed: int = 0, n_runners: int = 18, n_women: int = 9, *, fps: float = 120.0,
             n_failed: int = 3, n_glitched: int = 3, n_candidates: int = 200) -> "SimulationPlan":
        """Draw a plan.

        Participants: per sex, age, height and BMI from truncated normals with
        Table 1's mean, SD, min and max, weight = BMI x height^2 (redrawn
        until within Table 1's weight range); of ``n_candidates`` candidate
        cohorts the one whose per-sex means and SDs are closest to Table 1 is
        kept.  Speeds: see :data:`SPEED_PRIORS`; the six trials follow the
        paper's order.

        Raises
        ------
        ValueError
            Non-integer seed or counts, 0 runners, more women than runners.
        """
        _check_request(seed, n_runners, n_women, fps, n_failed, n_glitched)
        sexes = ["F"] * n_women + ["M"] * (n_runners - n_women)
        order = _rng(seed, "people", 0).permutation(n_runners)
        sexes = [sexes[i] for i in order]
        best, best_score = None, np.inf
        for c in range(n_candidates):
            rng = _rng(seed, "people", 1, c)
            people = pd.DataFrame([_draw_person(rng, s) for s in sexes])
            score = _mismatch(people)
            if score < best_score:
                best, best_score = people, score
        people = best
        people.insert(0, "subject", [f"S{i + 1:02d}" for i in range(n_runners)])
        speeds = []
        for i, sex in enumerate(sexes):
            rng = _rng(seed, "speeds", i)
            p = SPEED_PRIORS[sex]
            speeds.append({k: round(float(_tn(rng, *p[k])), 2) for k in ("min", "normal", "max")})
        for k in ("min", "normal", "max"):
            people[f"v_{k}"] = [s[k] for s in speeds]
        rows = []
        for person in people.itertuples():
            vmin, vn, vmax = person.v_min, person.v_normal, person.v_max
            planned = (vn, vmax, vn + (vmax - vn) / 3, vn + 2 * (vmax - vn) / 3, vmin,
                       (vmin + vn) / 2)
            for name, kind, v in zip(TRIAL_NAMES, _TRIAL_KIND, planned):
                rows.append({"subject": person.subject, "trial": name, "kind": kind,
                             "speed_m_s": round(float(v), 2), "artefact": "", "detail": ""})
        trials = pd.DataFrame(rows)
        rng = _rng(seed, "artefacts", 0)
        picked = _spread_pick(rng, trials, n_failed + n_glitched)
        for k, idx in enumerate(picked):
            if k < n_failed:
                trials.loc[idx, "artefact"] = _FAILURES[k % len(_FAILURES)]
            else:
                trials.loc[idx, "artefact"] = "glitch"
                trials.loc[idx, "detail"] = _GLITCH_VARS[int(rng.integers(len(_GLITCH_VARS)))]
        out = []
        for row in trials.to_dict(orient="records"):
            out.append(row)
            if row["artefact"] == "glitch":  # the paper repeated such measurements
                out.append({**row, "trial": row["trial"] + "r", "artefact": "",
                            "detail": f"clean repeat of {row['trial']}"})
        trials = pd.DataFrame(out)
        trials["file"] = [f"{s}/{s}_{t}.bvh" for s, t in zip(trials.subject, trials.trial)]
        return cls(people.reset_index(drop=True), trials.reset_index(drop=True), int(seed),
                   float(fps))

    @property
    def n_planned(self) -> int:
        return 6 * len(self.participants)

    @property
    def expected_observations(self) -> int:
        """Recordings that should survive steps 1-3: all but the failed and glitched ones."""
        return int((self.trials.artefact == "").sum())


def _spread_pick(rng, trials: pd.DataFrame, k: int) -> list[int]:
    """``k`` trial rows, on as many different runners as possible."""
    subjects = list(rng.permutation(trials.subject.unique()))
    picked = []
    while len(picked) < k:
        for s in subjects:
            free = [i for i in trials.index[trials.subject == s] if i not in picked]
            if free and len(picked) < k:
                picked.append(int(rng.choice(free)))
    return picked
