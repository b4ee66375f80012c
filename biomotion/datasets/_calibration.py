"""The running-cycle model calibrated from real data (Hamner & Delp 2013).

The simulated lab (:mod:`biomotion.datasets._simulation`) draws its kinematics from a
:class:`CycleModel`: a mean stride that changes smoothly with running speed,
plus between-runner and between-trial variance modes.  It is fitted once by
``scripts/calibrate_hamner.py`` from the treadmill trials of Hamner SR, Delp SL
(2013), J Biomech 46(4):780-787, doi:10.1016/j.jbiomech.2012.11.024, and stored
as derived statistics in ``data/calibration/hamner2013.npz`` (never the raw
files).

Model, per normalised sample ``p`` (S phases) and variable ``j`` (72):

``m(p, j; v) = c0 + c1 (v - v_ref) + c2 (v - v_ref)^2`` inside the calibrated
speed range ``[v_lo, v_hi]``; outside it the curve continues along the tangent
at the nearer end (linear extrapolation, so no quadratic blow-up at 6-7 m/s).

A runner's style is ``sum_k z_k sd_k U_k`` with ``z_k ~ N(0, 1)`` and ``U_k``
the principal modes of the runner-mean residuals (runner x speed means minus
``m``, averaged over each runner's speeds); a trial adds ``sum_l u_l tsd_l T_l``
from the within-runner residuals, and each stride ``sum_m e_m ssd_m E_m`` from
the single strides' deviations from their trial mean.  Translations are stored divided by the
runner's height (``Pelvis.ty / H`` etc.) so they scale to any body size.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, fields
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..core._errors import DataError
from ..core._atomic import atomic_write
from ..core._skeleton import N_VARIABLES, VARIABLES
from ._paths import package_data

__all__ = ["CycleModel", "fit_cycle_model", "load_cycle_model", "effect_cycle", "stance_peaks",
           "trial_mean_strides", "speed_curve", "realism_table",
           "EFFECTS", "DEFAULT_CALIBRATION"]

_READ_LOCK = threading.Lock()

#: The calibration file shipped with the package.
DEFAULT_CALIBRATION = package_data() / "calibration" / "hamner2013.npz"

_TRANSLATIONS = slice(0, 3)


@dataclass(frozen=True, eq=False)
class CycleModel:
    """Mean running stride as a function of speed, with variance modes.

    Parameters
    ----------
    coef : ndarray, shape (3, S, 72)
        Quadratic coefficients ``c0, c1, c2`` in ``(v - v_ref)`` (deg; m/H
        for the translations).
    v_ref, v_lo, v_hi : float
        Reference speed and calibrated speed range (m/s).
    observed : ndarray of bool, shape (72,)
        Variables measured in the calibration data (others are 0).
    runner_modes : ndarray, shape (K, S, 72)
        Unit-norm modes ``U_k`` of between-runner variation.
    runner_sd : ndarray, shape (K,)
        Standard deviation of the runner scores on each mode.
    trial_modes : ndarray, shape (L, S, 72)
        Unit-norm modes ``T_l`` of within-runner (trial-to-trial) variation.
    trial_sd : ndarray, shape (L,)
    stride_modes : ndarray, shape (M, S, 72)
        Unit-norm modes of stride-to-stride variation within a trial.
    stride_sd : ndarray, shape (M,)
    freq_coef : ndarray, shape (3,)
        Stride frequency (Hz) quadratic in ``(v - v_ref)``; same extrapolation.
    freq_runner_sd : float
        Between-runner SD of ``log`` stride frequency at a given speed.
    contact_coef : ndarray, shape (3, 4)
        Force-plate contact events as phases (fractions of a stride) after
        phase 0 (the heel's most forward position, Zeni et al. 2008): right
        touchdown, right toe-off, left touchdown, left toe-off; quadratic
        coefficients in ``(v - v_ref)``, linear outside the calibrated range
        (see :meth:`contact_phases`).
    duty_runner_sd : float
        Between-runner SD of log duty factor (contact time / stride) at a given speed.
    ref_height_m : float
        Mean height of the calibration runners (m).
    speeds : ndarray, shape (n_speeds,)
        The calibration speeds (m/s).
    speed_means : ndarray, shape (n_speeds, S, 72)
        Mean stride over runners at each calibration speed.
    speed_sd : ndarray, shape (n_speeds, S, 72)
        Between-runner SD of the runner-mean strides at each speed.
    n_runners : int
    source : str
    """

    coef: np.ndarray
    v_ref: float
    v_lo: float
    v_hi: float
    observed: np.ndarray
    runner_modes: np.ndarray
    runner_sd: np.ndarray
    trial_modes: np.ndarray
    trial_sd: np.ndarray
    stride_modes: np.ndarray
    stride_sd: np.ndarray
    freq_coef: np.ndarray
    freq_runner_sd: float
    contact_coef: np.ndarray
    duty_runner_sd: float
    ref_height_m: float
    speeds: np.ndarray
    speed_means: np.ndarray
    speed_sd: np.ndarray
    n_runners: int
    source: str = ""

    @property
    def n_samples(self) -> int:
        return self.coef.shape[1]

    def _poly(self, c: np.ndarray, speed) -> np.ndarray:
        """Evaluate a quadratic in ``(v - v_ref)`` with linear extrapolation; c shape (3, ...)."""
        v = np.asarray(speed, dtype=float)
        clipped = np.clip(v, self.v_lo, self.v_hi)
        d = clipped - self.v_ref
        shape = v.shape + (1,) * (c.ndim - 1)
        d_ = d.reshape(shape)
        value = c[0] + c[1] * d_ + c[2] * d_ ** 2
        slope = c[1] + 2.0 * c[2] * d_
        return value + slope * (v - clipped).reshape(shape)

    def mean_cycle(self, speed) -> np.ndarray:
        """Mean stride at a speed (or speeds).

        Parameters
        ----------
        speed : float or ndarray, shape (n,)
            Running speed (m/s).

        Returns
        -------
        ndarray, shape (S, 72) or (n, S, 72)
            Degrees; translations divided by height.
        """
        return self._poly(self.coef, speed)

    def stride_frequency(self, speed) -> np.ndarray:
        """Mean stride frequency (Hz, strides per second) at a speed."""
        return self._poly(self.freq_coef, speed)

    def contact_phases(self, speed) -> np.ndarray:
        """Right touchdown, right toe-off, left touchdown, left toe-off after phase 0.

        Returns
        -------
        ndarray, shape (4,) or (n, 4)
            Fractions of the stride (force plates of the calibration trials).
        """
        return self._poly(self.contact_coef, speed)

    def contact_lag(self, speed) -> np.ndarray:
        """Touchdown phase after phase 0 at a speed (force plates)."""
        return self.contact_phases(speed)[..., 0]

    def save(self, path) -> None:
        """Write an ``.npz`` file (no pickle) atomically."""
        arrays = {f.name: np.asarray(getattr(self, f.name)) for f in fields(self)}
        arrays["variables"] = np.asarray(VARIABLES)
        with atomic_write(path, "wb") as fh:
            np.savez_compressed(fh, **arrays)


def load_cycle_model(path=None) -> CycleModel:
    """Read a :class:`CycleModel` written by :meth:`CycleModel.save`.

    Parameters
    ----------
    path : str or Path, optional
        Default: the committed ``data/calibration/hamner2013.npz``.

    Raises
    ------
    DataError
        Missing file, or arrays of the wrong shape / variable list.
    """
    path = Path(DEFAULT_CALIBRATION if path is None else path)
    if not path.is_file():
        raise DataError("calibration file not found; expected the file written by "
                        "scripts/calibrate_hamner.py (data/calibration/hamner2013.npz)", path)
    stat = path.stat()
    # Validation fits its folds in threads, and each fit reads the calibration: read a file
    # once (CPython 3.11's npy-header parser, ast.literal_eval, is not thread-safe).
    with _READ_LOCK:
        return _read_cycle_model(str(path.resolve()), stat.st_mtime_ns, stat.st_size)


@lru_cache(maxsize=8)
def _read_cycle_model(path: str, mtime_ns: int, size: int) -> CycleModel:
    """The CycleModel in ``path`` (its arrays read-only: one instance is shared)."""
    with np.load(path, allow_pickle=False) as data:
        if tuple(str(v) for v in data["variables"]) != VARIABLES:
            raise DataError("calibration variables differ from biomotion.VARIABLES; rerun "
                            "scripts/calibrate_hamner.py", path)
        kwargs = {}
        for f in fields(CycleModel):
            value = data[f.name]
            kwargs[f.name] = value.item() if value.ndim == 0 else value
    kwargs["n_runners"] = int(kwargs["n_runners"])
    kwargs["source"] = str(kwargs["source"])
    for value in kwargs.values():
        if isinstance(value, np.ndarray):
            value.setflags(write=False)
    model = CycleModel(**kwargs)
    if model.coef.ndim != 3 or model.coef.shape[0] != 3 or model.coef.shape[2] != N_VARIABLES:
        raise DataError(f"coef has shape {model.coef.shape}; expected (3, S, {N_VARIABLES})", path)
    return model


def _modes(residuals: np.ndarray, dof: int, max_modes: int, share: float):
    """Principal modes of residuals (n, S, 72): unit-norm modes and score SDs."""
    n, s, v = residuals.shape
    flat = residuals.reshape(n, s * v)
    _, sing, vt = np.linalg.svd(flat - flat.mean(axis=0), full_matrices=False)
    var = sing ** 2
    keep = int(np.searchsorted(np.cumsum(var) / var.sum(), share) + 1)
    keep = max(1, min(keep, max_modes, len(sing)))
    sd = sing[:keep] / np.sqrt(max(dof, 1))
    return vt[:keep].reshape(keep, s, v), sd


def fit_cycle_model(strides: np.ndarray, speeds, runners, frequencies, heights, *,
                    stride_residuals=None, n_trials: int | None = None,
                    contact_phases=None, v_ref: float = 3.5,
                    max_runner_modes: int = 6, max_trial_modes: int = 4, share: float = 0.95,
                    source: str = "") -> CycleModel:
    """Fit the speed model and variance modes to runner x speed mean strides.

    Parameters
    ----------
    strides : ndarray, shape (n, S, 72)
        Mean normalised stride of each runner at each speed (translations
        already divided by the runner's height).
    speeds : array_like, shape (n,)
        Speed of each mean stride (m/s).
    runners : array_like, shape (n,)
        Runner label of each mean stride.
    frequencies : array_like, shape (n,)
        Mean stride frequency (Hz) of each runner at each speed.
    heights : array_like, shape (n,)
        Runner heights (m).
    stride_residuals : ndarray, shape (m, S, 72), optional
        Each single stride minus its trial's mean stride (all trials pooled).
    n_trials : int, optional
        Trials behind ``stride_residuals`` (degrees of freedom ``m - n_trials``).
    contact_phases : array_like, shape (n, 4), optional
        Each trial's force-plate right touchdown, right toe-off, left
        touchdown and left toe-off as phases after the stride-cutting event
        (NaN when unknown); default none (touchdown at 0, no toe-offs).
    v_ref : float
        Centre of the quadratic (m/s).
    max_runner_modes, max_trial_modes : int
        Upper bounds on the number of modes kept.
    share : float
        Modes are kept until they explain this share of the residual variance.

    Returns
    -------
    CycleModel
    """
    X = np.asarray(strides, dtype=float)
    v = np.asarray(speeds, dtype=float)
    runners = np.asarray(runners)
    f = np.asarray(frequencies, dtype=float)
    d = v - v_ref
    design = np.column_stack([np.ones_like(d), d, d ** 2])
    n, s, nv = X.shape
    coef = np.linalg.lstsq(design, X.reshape(n, -1), rcond=None)[0].reshape(3, s, nv)
    freq_coef = np.linalg.lstsq(design, f, rcond=None)[0]
    observed = np.any(np.abs(X) > 0, axis=(0, 1))
    model_args = dict(v_ref=float(v_ref), v_lo=float(v.min()), v_hi=float(v.max()))
    empty_modes, empty_sd = np.zeros((0, s, nv)), np.zeros(0)
    tmp = CycleModel(coef, observed=observed, runner_modes=empty_modes,
                     runner_sd=empty_sd, trial_modes=empty_modes, trial_sd=empty_sd,
                     stride_modes=empty_modes, stride_sd=empty_sd,
                     freq_coef=freq_coef, freq_runner_sd=0.0, contact_coef=np.zeros((3, 4)),
                     duty_runner_sd=0.0,
                     ref_height_m=0.0,
                     speeds=np.zeros(0),
                     speed_means=np.zeros((0, s, nv)), speed_sd=np.zeros((0, s, nv)), n_runners=0,
                     **model_args)
    resid = X - tmp.mean_cycle(v)
    labels = np.unique(runners)
    runner_mean = np.stack([resid[runners == r].mean(axis=0) for r in labels])
    runner_modes, runner_sd = _modes(runner_mean, len(labels) - 1, max_runner_modes, share)
    within = resid - runner_mean[np.searchsorted(labels, runners)]
    trial_modes, trial_sd = _modes(within, n - len(labels), max_trial_modes, share)
    contact_coef, duty_sd = np.zeros((3, 4)), 0.0
    if contact_phases is not None:
        ph = np.asarray(contact_phases, dtype=float).reshape(n, 4)
        ok = np.isfinite(ph).all(axis=1)
        contact_coef = np.linalg.lstsq(design[ok], ph[ok], rcond=None)[0]
        duty = np.log(0.5 * (ph[:, 1] - ph[:, 0] + ph[:, 3] - ph[:, 2]))
        fitted = design @ contact_coef
        duty_resid = duty - np.log(0.5 * (fitted[:, 1] - fitted[:, 0] + fitted[:, 3] - fitted[:, 2]))
        per_runner = [duty_resid[ok & (runners == r)].mean() for r in np.unique(runners[ok])]
        duty_sd = float(np.std(per_runner, ddof=1))
    if stride_residuals is None:
        stride_modes, stride_sd = empty_modes, empty_sd
    else:
        r = np.asarray(stride_residuals, dtype=float)
        stride_modes, stride_sd = _modes(r, len(r) - (n_trials or 0), max_trial_modes, share)
    log_f_resid = np.log(f) - np.log(tmp.stride_frequency(v))
    runner_f = np.array([log_f_resid[runners == r].mean() for r in labels])
    uniq = np.unique(v)
    means = np.stack([X[v == u].mean(axis=0) for u in uniq])
    sds = np.stack([X[v == u].std(axis=0, ddof=1) for u in uniq])
    return CycleModel(coef, observed=observed, runner_modes=runner_modes, runner_sd=runner_sd,
                      trial_modes=trial_modes, trial_sd=trial_sd, stride_modes=stride_modes,
                      stride_sd=stride_sd, freq_coef=freq_coef,
                      freq_runner_sd=float(runner_f.std(ddof=1)), contact_coef=contact_coef,
                      duty_runner_sd=duty_sd,
                      ref_height_m=float(np.mean(heights)), speeds=uniq, speed_means=means,
                      speed_sd=sds, n_runners=len(labels), source=source, **model_args)


# --- Factor effects planted on the cycle ------------------------------------------------------
#: Effects of sex, age, BMI and height on the running cycle (see the data card for sources).
#: Angles in degrees at the peak of a smooth bump; "per_year" relative to age 31 (the paper's
#: mean age), "per_bmi" relative to BMI 25 (assumption), height relative to the calibration mean.
EFFECTS: dict[str, float] = {
    # Women: greater peak hip adduction and internal rotation in stance (Ferber, Davis &
    # Williams 2003, Clin Biomech 18:350-357; magnitudes: our choice, of the order of the
    # ~3.7 deg stance adduction difference at 4 m/s reported in a 2020 study, see card).
    "female_peak_hip_adduction_deg": 4.0,
    "female_peak_hip_internal_rotation_deg": 4.0,
    # Age: Fukuchi & Duarte 2008 (J Sports Sci 26:1447-1454), 31 vs 70 years at 3.1 m/s:
    # stance knee flexion/extension range 33 vs 26 deg, stride length 2.23 vs 1.97 m,
    # linearised over ~39 years.
    "age_stance_knee_flexion_deg_per_year": -7.0 / 39.0,
    "age_stride_length_fraction_per_year": (1.97 / 2.23 - 1.0) / 39.0,
    # BMI: ASSUMPTION (no source used): heavier runners land with a little more knee flexion.
    "bmi_stance_knee_flexion_deg_per_unit": 0.25,
    # Height: ASSUMPTION, stride length ~ height**0.3 at a given speed; weak on purpose because
    # Cavanagh & Kram 1989 (MSSE 21:467-479) found stride variables only weakly related to
    # anthropometry (|r| <= 0.36, not significant).
    "height_stride_length_exponent": 0.3,
}
#: Shape of the bumps carrying the effects (fractions of the cycle): flat at 1 within
#: ``BUMP_FLAT`` of the mean cycle's peak, so a runner whose own peak comes a little earlier or
#: later still gets the full effect, then a cosine taper over ``BUMP_TAPER``.
BUMP_FLAT, BUMP_TAPER = 0.08, 0.12


def _bump(phase: np.ndarray, centre: float) -> np.ndarray:
    """Flat-top bump (Tukey window) of height 1 around ``centre``, periodic in phase."""
    dist = np.abs((phase - centre + 0.5) % 1.0 - 0.5)
    taper = np.clip((dist - BUMP_FLAT) / BUMP_TAPER, 0.0, 1.0)
    return 0.5 * (1.0 + np.cos(np.pi * taper))


def _peak_phase(curve: np.ndarray, lo: float, hi: float, sign: float) -> float:
    n = len(curve)
    idx = np.arange(int(lo * n), int(hi * n))
    return float(idx[np.argmax(sign * curve[idx % n])] / n)


def effect_cycle(model: CycleModel, *, female: bool, age: float, bmi: float) -> np.ndarray:
    """The planted factor effects as an additive cycle.

    Parameters
    ----------
    model : CycleModel
        Supplies the phases of the stance peaks (mean cycle at ``v_ref``).
    female : bool
    age : float
        Years.
    bmi : float
        kg/m^2.

    Returns
    -------
    ndarray, shape (S, 72)
        Degrees to add to the runner's cycle (translations 0).
    """
    s = model.n_samples
    p = np.arange(s) / s
    mean = model.mean_cycle(model.v_ref)
    out = np.zeros((s, N_VARIABLES))
    col = VARIABLES.index
    knee_delta = (EFFECTS["age_stance_knee_flexion_deg_per_year"] * (age - 31.0)
                  + EFFECTS["bmi_stance_knee_flexion_deg_per_unit"] * (bmi - 25.0))
    for side, stance, mirror in (("Right", (0.0, 0.45), 1.0), ("Left", (0.5, 0.95), -1.0)):
        if female:
            for axis, key in (("x", "female_peak_hip_adduction_deg"),
                              ("y", "female_peak_hip_internal_rotation_deg")):
                j = col(f"{side}UpperLeg.{axis}")
                centre = _peak_phase(mean[:, j], *stance, mirror)
                out[:, j] += mirror * EFFECTS[key] * _bump(p, centre)
        j = col(f"{side}LowerLeg.z")  # knee flexion is negative: more flexion = more negative
        centre = _peak_phase(mean[:, j], *stance, -1.0)
        out[:, j] -= knee_delta * _bump(p, centre)
    return out


def stance_peaks(cycle: np.ndarray) -> dict[str, float]:
    """Peak right hip adduction, hip internal rotation and knee flexion in stance (deg).

    Parameters
    ----------
    cycle : ndarray, shape (S, 72)
        A normalised stride, right touchdown at phase 0.

    Returns
    -------
    dict
        ``peak_hip_adduction_deg`` and ``peak_hip_internal_rotation_deg`` (max over
        phases 0-0.35), ``peak_knee_flexion_deg`` (positive = flexed, over phases
        0-0.30: stance ends near 0.3-0.4 of the stride, and the swing's larger
        knee flexion must stay out of the window even at sprint speeds).
    """
    n = len(cycle)
    hip, knee = slice(0, int(round(0.35 * n))), slice(0, int(round(0.30 * n)))
    col = VARIABLES.index
    return {
        "peak_hip_adduction_deg": float(cycle[hip, col("RightUpperLeg.x")].max()),
        "peak_hip_internal_rotation_deg": float(cycle[hip, col("RightUpperLeg.y")].max()),
        "peak_knee_flexion_deg": float(-cycle[knee, col("RightLowerLeg.z")].min()),
    }


# --- Realism check: simulated cohort vs real cohort ---------------------------------------------

def trial_mean_strides(cohort, n_samples: int = 50):
    """Mean of every steady stride of each trial (step 1 as the pipeline runs it).

    A less noisy real reference than one representative stride per trial.

    Parameters
    ----------
    cohort : Cohort
        Trials readable as :class:`~biomotion.Motion` (e.g. ``read_hamner``).
    n_samples : int
        N.

    Returns
    -------
    means : ndarray, shape (n_trials, n_samples, 72)
    meta : DataFrame
        ``subject, speed_m_s, n_strides`` per trial.
    """
    import pandas as pd  # noqa: PLC0415

    from ..steps._normalisation import normalise_stride  # noqa: PLC0415
    from ..steps._strides import analyse_strides  # noqa: PLC0415

    means, rows = [], []
    for i in range(len(cohort)):
        row = cohort.meta.iloc[i]
        motion = cohort.load_trial(i)
        speed = float(row["speed_m_s"])
        a = analyse_strides(motion, height_m=float(row["height_m"]), speed_m_s=speed,
                            n_samples=n_samples)
        steady = a.candidates[a.candidates["steady"]]
        strides = [normalise_stride(motion, r.start_s, r.end_s, n_samples)[0]
                   for r in steady.itertuples()]
        means.append(np.mean(strides, axis=0))
        rows.append({"subject": row["subject"], "speed_m_s": speed, "n_strides": len(strides)})
    return np.stack(means), pd.DataFrame(rows)


def speed_curve(observations, speeds):
    """Per sample and variable a quadratic in speed fitted to observations.

    Returns
    -------
    at : ndarray, shape (len(speeds), N, 72)
        The fitted mean cycles at ``speeds``.
    residuals : ndarray, shape (n, N, 72)
    """
    v = observations.meta["speed_m_s"].to_numpy(float)
    design = lambda x: np.column_stack([np.ones_like(x), x - 3.5, (x - 3.5) ** 2])  # noqa: E731
    flat = observations.W.reshape(len(v), -1)
    coef = np.linalg.lstsq(design(v), flat, rcond=None)[0]
    at = design(np.asarray(speeds, float)) @ coef
    return (at.reshape((len(speeds),) + observations.W.shape[1:]),
            (flat - design(v) @ coef).reshape(observations.W.shape))


def realism_table(simulated, real, real_means, real_meta, variables, speeds=(2.0, 3.0, 4.0, 5.0)):
    """Simulated vs real mean cycles and spreads, one row per variable and speed.

    Parameters
    ----------
    simulated : Observations
        The simulated cohort after steps 1-3.
    real : Observations
        The real cohort after steps 1-3 (one representative stride per trial).
    real_means, real_meta
        From :func:`trial_mean_strides` on the same real cohort.
    variables : sequence of str
    speeds : sequence of float
        Real belt speeds compared.

    Returns
    -------
    DataFrame
        ``variable, speed_m_s, rms_diff_deg`` (simulated quadratic-in-speed mean
        vs the mean over runners of their all-strides trial means),
        ``real_spread_deg`` (SD over runners of the representative strides at
        that speed, RMS over samples), ``sim_spread_deg`` (SD of the residuals
        of the simulated quadratic fit, RMS over samples).
    """
    import pandas as pd  # noqa: PLC0415

    at, resid = speed_curve(simulated, speeds)
    rv = real.meta["speed_m_s"].to_numpy(float)
    mv = real_meta["speed_m_s"].to_numpy(float)
    rows = []
    for k, s in enumerate(speeds):
        ref = real_means[np.isclose(mv, s)].mean(axis=0)
        single = real.W[np.isclose(rv, s)]
        for name in variables:
            j = VARIABLES.index(name)
            rows.append({
                "variable": name, "speed_m_s": s,
                "rms_diff_deg": float(np.sqrt(np.mean((at[k, :, j] - ref[:, j]) ** 2))),
                "real_spread_deg": float(np.sqrt(np.mean(single[:, :, j].std(0, ddof=1) ** 2))),
                "sim_spread_deg": float(np.sqrt(np.mean(resid[:, :, j].std(0, ddof=1) ** 2))),
            })
    return pd.DataFrame(rows)
