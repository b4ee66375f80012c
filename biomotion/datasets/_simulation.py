"""The simulated running lab: a cohort with the design of Baydal-Bertomeu et al. (2016).

:class:`SimulationPlan` draws the participants (Table 1 of the paper, per sex)
and the protocol (six trials per runner at runner-specific speeds, artefacts);
:func:`simulate_lab` synthesises every trial from the cycle model calibrated
on Hamner & Delp (2013) (:mod:`biomotion.datasets._calibration`) and writes one BVH per
trial, ``cohort.csv``, ``truth.json`` and a data card ``README.md``.  All
choices and their sources are listed in ``data/simulated-lab/README.md``.

Everything is deterministic for a seed: each random draw uses its own stream
``default_rng([seed, purpose, runner, trial])``, so one trial does not depend
on the order in which others are made.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.interpolate import CubicSpline
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from ..io._bvh import write_bvh
from ..steps._cleaning import ROM_LIMITS
from ._calibration import EFFECTS, CycleModel, effect_cycle, load_cycle_model, stance_peaks
from ..core._errors import DataError
from ..core._foot_lock import lock_feet
from ..core._ground import _FOOT_POINTS, _runs, foot_points
from ..core._atomic import atomic_write
from ..core._csv import write_csv
from ._lab_plan import CORRIDOR, TABLE1, SimulationPlan, _rng
from ..core._motion import Motion
from ..core._skeleton import N_VARIABLES, SEGMENTS, VARIABLES, Skeleton

__all__ = ["SimulationResult", "simulate_lab"]

_UPPER_SPINE = ("Pelvis", "L5", "L3", "T12", "T8")
#: Clean simulated cycles stay this far inside the range-of-motion limits (deg).
_ROM_SAFETY_DEG = 1.0
_STANDING_S = (1.0, 1.5)
_OFFSET_SD_DEG, _OFFSET_SHARE = 3.0, 0.35
_HEADING_SD_DEG = 8.0
_NOISE_DEG = 0.15
#: The lab's bodies hold their force-plate contact with more pelvis room than a generated
#: cycle's (its kinematics are the calibration's mean shapes on the canonical skeleton, which
#: a short or fast runner's legs cannot sweep under the body in that time).  A wider knee
#: band (6 deg) held the contact no longer and moved the mean ankle cycle 3.1 deg from the
#: real runners' at 5 m/s, so the knee keeps the default band.
_LOCK_PELVIS_ROOM_M = 0.04
#: ... faded in over this time (s) as the runner sets off, and out as they stop.
_LOCK_FADE_S = 0.3


# --- one trial --------------------------------------------------------------------------------

def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _timeline(v: float, standing_s: float, fps: float):
    """Times, speed, forward distance of a trial on the corridor (uniform accel/decel)."""
    acc, const, dec = CORRIDOR["accelerate_m"], CORRIDOR["constant_m"], CORRIDOR["decelerate_m"]
    t_acc, t_const, t_dec = 2 * acc / v, const / v, 2 * dec / v
    end = standing_s + t_acc + t_const + t_dec + 0.5
    t = np.arange(int(np.ceil(end * fps)) + 1) / fps
    tau = t - standing_s
    speed = np.select([tau < 0, tau < t_acc, tau < t_acc + t_const, tau < t_acc + t_const + t_dec],
                      [0.0, v * tau / t_acc, v, v * (1 - (tau - t_acc - t_const) / t_dec)], 0.0)
    x = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) / fps)])
    steady = (standing_s + t_acc, standing_s + t_acc + t_const)
    return t, speed, x, steady


def _runner_style(model: CycleModel, seed: int, runner: int, person: dict,
                  speeds) -> tuple[np.ndarray, float]:
    """A runner's cycle deviation (style modes + planted effects) and log stride-frequency offset.

    Style scores are redrawn (up to 200 times) until the runner's cycle at each of their
    trial speeds stays :data:`_ROM_SAFETY_DEG` inside the joint ranges of the cleaning step:
    the simulated runners are healthy, so only the planted glitches are non-physiological.
    """
    rng = _rng(seed, "style", runner)
    effects = effect_cycle(model, female=person["sex"] == "F", age=person["age"],
                           bmi=person["bmi"])
    cycles = model.mean_cycle(np.asarray(speeds, float))
    for _ in range(200):
        z = np.clip(rng.standard_normal(len(model.runner_sd)), -3.0, 3.0)
        style = np.tensordot(z * model.runner_sd, model.runner_modes, axes=1) + effects
        log_f = float(np.clip(rng.standard_normal(), -2, 2) * model.freq_runner_sd)
        if _inside_rom(cycles + style):
            break
    return style, log_f


def _inside_rom(cycles: np.ndarray, safety: float = None) -> bool:
    safety = _ROM_SAFETY_DEG if safety is None else safety
    for name, (low, high) in ROM_LIMITS.items():
        x = cycles[..., VARIABLES.index(name)]
        if x.min() < low + safety or x.max() > high - safety:
            return False
    return True


def _within_rom(values: np.ndarray, safety: float) -> None:
    """Clip the range-of-motion variables ``safety`` deg inside their limits, in place."""
    for name, (low, high) in ROM_LIMITS.items():
        j = VARIABLES.index(name)
        np.clip(values[:, j], low + safety, high - safety, out=values[:, j])


def _stride_scores(rng, phase: np.ndarray, sd: np.ndarray) -> np.ndarray:
    """Per-frame stride-mode scores, shape (n_frames, M): one draw per stride, blended.

    Stride k's draw holds at its start; across the stride it blends into stride k+1's with a
    smoothstep weight, rescaled so the score variance stays sd**2 at every phase.
    """
    k = np.floor(phase).astype(int)
    draws = np.clip(rng.standard_normal((k.max() + 2, len(sd))), -2.0, 2.0) * sd
    w = _smoothstep(phase - k)[:, None]
    return ((1 - w) * draws[k] + w * draws[k + 1]) / np.sqrt((1 - w) ** 2 + w ** 2)


def _strike_phase(cycle: np.ndarray, skeleton: Skeleton) -> float:
    """Phase of the right heel's most forward position relative to the pelvis, in [-0.5, 0.5).

    The calibration cut every real stride at that event (Zeni et al. 2008, via
    ``biomotion.detect_foot_strikes``), so it is the model's definition of foot strike.
    """
    flat = np.array(cycle)
    flat[:, :3] = 0.0
    heel = skeleton.landmarks(flat)["RightHeel"][:, 0] - skeleton.forward_kinematics(flat)[:, 0, 0]
    n = len(heel)
    k = int(np.argmax(heel))
    left, mid, right = heel[(k - 1) % n], heel[k], heel[(k + 1) % n]
    curv = left - 2 * mid + right
    delta = 0.5 * (left - right) / curv if curv < 0 else 0.0
    return float(((k + delta) / n + 0.5) % 1.0 - 0.5)


def _neck_head(values: np.ndarray) -> None:
    """Neck and head counter-rotate pelvis + spine (halves each) to keep the gaze level."""
    for axis in "zxy":
        total = sum(values[:, VARIABLES.index(f"{s}.{axis}")] for s in _UPPER_SPINE)
        for seg in ("Neck", "Head"):
            values[:, VARIABLES.index(f"{seg}.{axis}")] = -0.5 * total


def _apply_heading(values: np.ndarray, heading_deg: float) -> None:
    turn = Rotation.from_euler("Y", heading_deg, degrees=True)
    values[:, :3] = turn.apply(values[:, :3])
    pelvis = turn * Rotation.from_euler("ZXY", values[:, 3:6], degrees=True)
    values[:, 3:6] = np.unwrap(pelvis.as_euler("ZXY", degrees=True), period=360.0, axis=0)


def _clean_trial(model, person, trial, rng, *, seed, runner, fps, speeds):
    """Clean kinematics of one trial (before offsets, heading and artefacts)."""
    H, v = float(person["height_m"]), float(trial["speed_m_s"])
    standing = float(rng.uniform(*_STANDING_S))
    t, speed, x, steady = _timeline(v, standing, fps)
    style, log_f = _runner_style(model, seed, runner, person, speeds)
    trial_z = np.clip(rng.standard_normal(len(model.trial_sd)), -1.5, 1.5)
    style = style + np.tensordot(trial_z * model.trial_sd, model.trial_modes, axes=1)
    age_sl = 1.0 + EFFECTS["age_stride_length_fraction_per_year"] * (person["age"] - 31.0)
    sl_factor = (H / model.ref_height_m) ** EFFECTS["height_stride_length_exponent"] * age_sl
    # Shape speed: the cycle never goes below the slowest calibrated shape of this runner.
    v_shape = np.maximum(speed, min(v, model.v_lo))
    freq = model.stride_frequency(v_shape) * np.exp(log_f) / sl_factor
    running = t >= standing
    phase = np.concatenate([[0.0], np.cumsum(0.5 * (freq[1:] + freq[:-1]) / fps)])
    phase = np.where(running, phase - np.interp(standing, t, phase), 0.0)
    gait = _smoothstep(speed / (0.6 * v))
    skeleton = Skeleton.from_height(H)
    ref = model.mean_cycle(v) + style
    ref[:, :3] *= H
    # Phase 0 must be this runner's foot strike: style modes mix runners' curves and can move
    # the heel's most-forward instant (the calibration's strike event) off phase 0.
    shift = _strike_phase(ref, skeleton)
    ref = np.roll(ref, -int(round(shift * model.n_samples)), axis=0)
    # Periodic splines of the speed coefficients and the style, evaluated at each frame's phase.
    s = model.n_samples
    stack = np.concatenate([model.coef, style[None], model.stride_modes], axis=0)
    stack = np.concatenate([stack, stack[:, :1]], axis=1)
    spline = CubicSpline(np.arange(s + 1) / s, stack, axis=1, bc_type="periodic")
    c = np.moveaxis(spline((phase + shift) % 1.0), 1, 0)  # (n, 4 + M, 72)
    lo, hi = model.v_lo, model.v_hi
    vc = np.clip(v_shape, lo, hi)[:, None]
    d = vc - model.v_ref
    cycle = (c[:, 0] + c[:, 1] * d + c[:, 2] * d ** 2
             + (c[:, 1] + 2 * c[:, 2] * d) * (v_shape[:, None] - vc) + c[:, 3])
    cycle += np.einsum("nm,nmj->nj", _stride_scores(rng, phase, model.stride_sd), c[:, 4:])
    values = gait[:, None] * cycle
    # the root: the model's pelvis path (per unit height) on the corridor's progression;
    # made ballistic in flight and consistent with the floor when the feet are locked (_lock)
    values[:, :3] *= H
    values[:, 0] += x
    _neck_head(values)
    noise = gaussian_filter1d(rng.standard_normal((len(t), N_VARIABLES - 3)), 4.0, axis=0)
    values[:, 3:] += _NOISE_DEG * noise / max(noise.std(), 1e-12)
    info = dict(t=t, phase=phase, steady=steady, standing=standing, running=running &
                (speed > 0), v=v, v_shape=v_shape, freq=freq, ref=ref, x=x, skeleton=skeleton)
    return values, info


def _contact(model: CycleModel, clean: dict, duty: float) -> np.ndarray:
    """Right and left foot on the floor at each frame, shape (n, 2) bool.

    Running: the force-plate phases of the calibration at the frame's shape speed (touchdown,
    toe-off, left touchdown, left toe-off after the heel-forward event that starts each
    stride), the contact times scaled by the runner's ``duty``.  Standing: both feet.
    """
    ph = model.contact_phases(clean["v_shape"])  # (n, 4)
    ph[:, 1] = ph[:, 0] + duty * (ph[:, 1] - ph[:, 0])
    ph[:, 3] = ph[:, 2] + duty * (ph[:, 3] - ph[:, 2])
    frac = clean["phase"] % 1.0
    right = (frac >= ph[:, 0]) & (frac <= ph[:, 1])
    left = ((frac >= ph[:, 2]) & (frac <= ph[:, 3])) | (frac <= ph[:, 3] - 1.0)
    standing = ~clean["running"]
    return np.column_stack([right | standing, left | standing])


def _lock(values: np.ndarray, clean: dict, contact: np.ndarray):
    """The trial's body: the model's pelvis path, the stance feet locked on the floor.

    The calibration's ``Pelvis.ty`` is relative to its stride mean, so the path is first
    set on the floor (:func:`_on_floor`); each planned stance ends, at the latest, where
    the rigid foot starts to rise (:func:`_lift_off`); then
    :func:`biomotion.core._foot_lock.lock_feet` holds the feet at that contact.  Returns
    the poses and the contact they have (a stance whose foot could not be held to its
    toe-off ends earlier).
    """
    skeleton = clean["skeleton"]
    rel = values.copy()
    rel[:, :3] = 0.0
    transforms = skeleton.global_transforms(rel)
    points = foot_points(skeleton, transforms)
    lowest = np.column_stack([np.min([points[f"{side}{p}"][:, 1] for p in _FOOT_POINTS], axis=0)
                              for side in ("Right", "Left")])
    contact = _lift_off(contact, lowest)
    values = values.copy()
    values[:, 1] -= _on_floor(values[:, 1], clean["t"], contact, skeleton, transforms)
    locked, contact = lock_feet(values, clean["t"], contact, skeleton, transforms=transforms,
                                pelvis_room_m=_LOCK_PELVIS_ROOM_M, return_contact=True)
    # standing still, the feet stand where the pose puts them (holding a straight leg's foot
    # to the millimetre would swing its knee by degrees); the locking fades in as the runner
    # sets off and out as they stop
    t, moving = clean["t"], clean["running"]
    start, stop = t[moving][0], t[moving][-1]
    w = _smoothstep((t - start) / _LOCK_FADE_S) * _smoothstep((stop - t) / _LOCK_FADE_S)
    return values + w[:, None] * (locked - values), contact


def _lift_off(contact: np.ndarray, lowest: np.ndarray) -> np.ndarray:
    """Each stance with a take-off ends where the rigid foot starts to rise towards the hips.

    A force plate reads toe-off some 20 ms after the canonical skeleton's rigid foot (rigid
    toes) begins to lift, while shoe and toes carry a little load: the calibration's phases
    are force plates', its kinematics a rigid foot's, and step 1 of the method finds a
    toe-off from kinematics as a real rigid-foot model shows it (calibrated on these force
    plates, docs/steps.md).  A body held on the floor to the force-plate toe-off would
    show it later.  The stance ends at the minimum, over its second half, of the foot's
    lowest point relative to the root (``lowest``, shape (n, 2)), when that comes first.
    """
    out = contact.copy()
    n = len(contact)
    standing = contact.all(axis=1)
    for f in range(2):
        for a, b in _runs(contact[:, f]):
            if b >= n or b - a < 4 or standing[a:b].any():
                continue
            mid = (a + b) // 2
            out[mid + int(np.argmin(lowest[mid:b, f])) + 1:b, f] = False
    return out


def _on_floor(root_y, t, contact, skeleton, transforms) -> np.ndarray:
    """How high (m) the model's feet are above the floor at each frame, from mid-stance.

    At the middle of each planned stance (and of each standing spell) the lowest point of
    the stance foot, on the root path ``root_y``; linearly between those instants.
    """
    points = foot_points(skeleton, transforms)
    instants, heights = [], []
    for f, side in enumerate(("Right", "Left")):
        low = np.min([points[f"{side}{p}"][:, 1] for p in _FOOT_POINTS], axis=0) + root_y
        for a, b in _runs(contact[:, f]):
            instants.append(t[(a + b) // 2])
            heights.append(low[(a + b) // 2])
    order = np.argsort(instants)
    return np.interp(t, np.asarray(instants)[order], np.asarray(heights)[order])


def _add_offsets(values: np.ndarray, rng) -> dict:
    """Segment offsets of the recording (constant for the trial), added in place; returns them."""
    offsets = {}
    for j, seg in enumerate(SEGMENTS[1:], start=1):
        if rng.uniform() < _OFFSET_SHARE:
            off = np.clip(rng.normal(0.0, _OFFSET_SD_DEG, 3), -8, 8).round(2)
            values[:, 3 + 3 * j:6 + 3 * j] += off
            offsets[seg] = off.tolist()
    return offsets


def _events(contact: np.ndarray, t: np.ndarray, standing: np.ndarray) -> dict:
    """Touchdown and toe-off times (s) of each foot: the first and last frame of a stance."""
    out = {}
    for f, side in enumerate(("right", "left")):
        d = np.diff(contact[:, f].astype(int))
        on, off = np.flatnonzero(d == 1) + 1, np.flatnonzero(d == -1)
        out[f"{side}_foot_strikes_s"] = np.round(t[on[~standing[on - 1]]], 4).tolist()
        out[f"{side}_toe_offs_s"] = np.round(t[off[~standing[off]]], 4).tolist()
    return out


def synthesise_trial(model: CycleModel, person: dict, trial: dict, *, seed: int, runner: int,
                     index: int, fps: float, speeds=()):
    """Kinematics of one recording and its ground truth.

    Parameters
    ----------
    model : CycleModel
    person : dict
        A row of :attr:`SimulationPlan.participants`.
    trial : dict
        A row of :attr:`SimulationPlan.trials`.
    seed, runner, index : int
        Random streams.
    fps : float
    speeds : sequence of float
        All the runner's trial speeds (m/s): the style is checked against joint ranges there.

    Returns
    -------
    values : ndarray, shape (n_frames, 72)
    truth : dict
    """
    # The body: its feet locked on the floor at the planned contact, under the model's
    # pelvis path.  What the recording adds to it: segment offsets (constant for the trial,
    # so the file's feet sit where the offset segments put them) and a heading.  A healthy
    # runner's recording stays inside the joint ranges: if the trial- and stride-level draws
    # push it out, they are redrawn (new stream), at most 20 times.
    duty = float(np.exp(np.clip(_rng(seed, "contact", runner).standard_normal(), -2.0, 2.0)
                        * model.duty_runner_sd))
    for attempt in range(20):
        rng = _rng(seed, "trial", runner, index, attempt)
        values, clean = _clean_trial(model, person, trial, rng, seed=seed, runner=runner,
                                     fps=fps, speeds=speeds)
        values, contact = _lock(values, clean, _contact(model, clean, duty))
        _within_rom(values, safety=1.0)  # a leg's corrections near a limit stop short of it
        offsets = _add_offsets(values, rng)
        if _inside_rom(values[None], safety=0.5):
            break
    t, phase, steady, standing, running = (clean[k] for k in
                                           ("t", "phase", "steady", "standing", "running"))
    v, v_shape, freq, ref = clean["v"], clean["v_shape"], clean["freq"], clean["ref"]
    heading = float(np.clip(rng.normal(0.0, _HEADING_SD_DEG), -20, 20).round(2))
    _apply_heading(values, heading)
    # Phase 0 is the heel's most forward instant (how the calibration cut strides); the
    # force-plate contact phases follow it.
    events_k = np.arange(1, int(np.floor(phase[running].max())) + 1)
    heel_t = np.interp(events_k, phase[running], t[running])
    events = _events(contact, t, ~clean["running"])
    truth = {
        "subject": person["subject"], "trial": trial["trial"], "file": trial["file"],
        "speed_m_s": v, "standing_s": round(standing, 4), "heading_deg": heading,
        "offsets_deg": offsets, "steady_zone_s": [round(steady[0], 4), round(steady[1], 4)],
        "stride_frequency_hz": round(float(np.interp(v, v_shape, freq)), 4),
        "right_foot_strikes_s": events["right_foot_strikes_s"],
        "right_toe_offs_s": events["right_toe_offs_s"],
        "left_foot_strikes_s": events["left_foot_strikes_s"],
        "left_toe_offs_s": events["left_toe_offs_s"],
        "duty_factor_scale": round(duty, 4),
        "right_heel_forward_s": np.round(heel_t, 4).tolist(),
        "true_stance_peaks_deg": {k: round(val, 3) for k, val in stance_peaks(
            np.roll(ref, -int(round(float(model.contact_lag(v)) * model.n_samples)), axis=0)).items()},
        "clean_draw_attempts": attempt + 1,
        "artefact": trial["artefact"], "detail": trial["detail"],
    }
    if trial["artefact"] == "glitch":
        j = VARIABLES.index(trial["detail"])
        sign = 1.0 if rng.uniform() < 0.5 else -1.0
        # Over the steady zone and one stride either side: step 1 may pick any steady stride.
        stride_s = 1.0 / truth["stride_frequency_hz"]
        spikes = np.arange(steady[0] - stride_s, steady[1] + stride_s, 0.2)
        frames = np.concatenate([np.round(ts * fps).astype(int) + np.arange(3) for ts in spikes])
        frames = frames[(frames >= 0) & (frames < len(values))]
        values[frames, j] += sign * 150.0
        truth["glitch_frames"] = frames.tolist()
    if trial["artefact"] == "stopped-early":
        stop = int(np.searchsorted(phase, 0.75))  # before the first full stride
        values = values[:stop]
        truth["stopped_at_s"] = round(stop / fps, 4)
    return values, truth


def _corrupt(path: Path, artefact: str, truth: dict, fps: float) -> None:
    """Damage a written BVH the way a failed recording is damaged."""
    lines = path.read_text().splitlines(keepends=True)
    first = next(i for i, line in enumerate(lines) if line.startswith("Frame Time")) + 1
    n = len(lines) - first
    if artefact == "truncated":  # the writer died mid-file: a frame line cut in half
        cut = first + int(0.55 * n)
        lines = lines[:cut] + [lines[cut][: len(lines[cut]) // 2]]
        truth["truncated_after_frame"] = cut - first
    elif artefact == "dropout":  # the receiver lost every sensor for 0.5 s in the steady zone
        start = first + int(truth["steady_zone_s"][0] * fps)
        width = lines[start].count(" ") + 1
        for k in range(start, start + int(0.5 * fps)):
            lines[k] = " ".join(["nan"] * width) + "\n"
        truth["dropout_frames"] = [start - first, start - first + int(0.5 * fps)]
    path.write_text("".join(lines))


_OUTCOME = {
    "": ("kept", ""),
    "glitch": ("rejected", "non-physiological angle (step 3c, range of motion)"),
    "truncated": ("rejected", "unreadable BVH: truncated file"),
    "dropout": ("rejected", "unreadable BVH: non-finite values (sensor dropout)"),
    "stopped-early": ("rejected", "step 1: fewer than two right foot strikes (no full stride)"),
}


@dataclass(frozen=True)
class SimulationResult:
    """What :func:`simulate_lab` wrote.

    Attributes
    ----------
    out_dir, cohort_csv, truth_json, data_card : Path
    plan : SimulationPlan
    n_planned : int
        Planned trials (6 per runner).
    n_recordings : int
        Rows of the cohort CSV (planned trials plus clean repeats).
    expected_observations : int
        Recordings that should survive steps 1-3.
    """

    out_dir: Path
    cohort_csv: Path
    truth_json: Path
    data_card: Path
    plan: SimulationPlan
    n_planned: int
    n_recordings: int
    expected_observations: int

    def summary(self) -> str:
        """Readable text: runners, trials, the artefacts planted and what steps 1-3 should keep."""
        people = self.plan.participants
        counts = self.plan.trials.artefact.value_counts().to_dict()
        repeats = self.n_recordings - self.n_planned
        planted = ", ".join(f"{n} {name}" for name, n in sorted(counts.items()) if name)
        per_runner = self.n_planned // max(len(people), 1)
        return "\n".join([
            f"simulated lab in {self.out_dir}: {len(people)} runners "
            f"({int((people['sex'] == 'F').sum())} women), {per_runner} speeds each: "
            f"{self.n_planned} planned trials",
            f"  {self.n_recordings} recordings: the {self.n_planned} planned plus {repeats} "
            "clean repeat(s) of the glitched trials (re-run, as a lab does)",
            f"  planted problems: {planted or 'none'}; {counts.get('', 0)} clean recordings",
            f"  expected after steps 1-3: {self.expected_observations} observations (glitched "
            "recordings rejected, failed recordings skipped)",
        ])


def _prepare(out_dir, overwrite: bool) -> Path:
    """The checked output folder of :func:`simulate_lab`.

    ``overwrite`` replaces only an empty folder or one this function's lab
    wrote, holding nothing else: its ``truth.json`` (``"simulated": true``) is
    the marker, and every file in it must be ``cohort.csv``, ``truth.json``,
    ``README.md`` or a trial ``truth.json`` lists.  The current folder and its
    parents are never replaced.
    """
    out = Path(out_dir).expanduser()
    if out.exists() and not overwrite:
        raise DataError("folder exists; expected a new folder (pass overwrite=True, or "
                        "--overwrite, to replace it)", out)
    if out.exists() and not out.is_dir():
        raise DataError("exists and is not a folder; expected a folder path", out)
    if out.exists():
        if Path.cwd().resolve().is_relative_to(out.resolve()):
            raise DataError("is the current folder (or holds it), which is never replaced; "
                            "expected the lab's own folder (e.g. -o lab)", out)
        why = _not_a_lab(out)
        if why:
            raise DataError(f"{why}; overwrite=True (--overwrite) replaces only a folder a "
                            "simulated lab wrote, holding nothing else: choose a new folder",
                            out)
    parent = out.resolve().parent
    if not parent.is_dir():
        raise DataError(f"parent folder {parent} does not exist; create it first", out)
    if not os.access(parent, os.W_OK | os.X_OK):
        raise DataError(f"parent folder {parent} is not writable; expected a writable folder", out)
    return out


#: Largest truth.json read to decide whether a folder is a simulated lab (200 runners: ~5 MB).
_MAX_TRUTH_BYTES = 64 * 2**20


def _not_a_lab(folder: Path) -> str | None:
    """Why ``folder`` is not a lab :func:`simulate_lab` wrote (or holds more), or None
    (an empty folder holds nothing to lose)."""
    marker = folder / "truth.json"
    try:
        if next(folder.iterdir(), None) is None:
            return None
        if not marker.is_file() or marker.stat().st_size > _MAX_TRUTH_BYTES:
            return "it has no truth.json of a simulated lab"
        truth = json.loads(marker.read_text(encoding="utf-8"))
        files = {str(t["file"]) for t in truth["trials"]} if truth.get("simulated") is True \
            else None
    except (OSError, ValueError, TypeError, KeyError, RecursionError):
        files = None
    if files is None:
        return "its truth.json is not a simulated lab's"
    ours = files | {"cohort.csv", "truth.json", "README.md"}
    folders = {str(Path(f).parent) for f in ours}
    for path in folder.rglob("*"):  # stops at the first stranger
        name = path.relative_to(folder).as_posix()
        if path.is_symlink() or not (name in ours or (path.is_dir() and name in folders)):
            return f"it holds {name!r}, which a simulated lab does not write"
    return None


def simulate_lab(out_dir, *, seed: int = 0, n_runners: int = 18, n_women: int = 9,
                 overwrite: bool = False, fps: float = 120.0, n_failed: int = 3,
                 n_glitched: int = 3, calibration=None, progress=None) -> SimulationResult:
    """Simulate the paper's running lab and write the cohort.

    Parameters
    ----------
    out_dir : str or Path
        New folder for the cohort (written in a temporary folder beside it and
        renamed at the end, so it never exists half-written).
    seed : int
        Every random draw derives from it: same seed, same files.
    n_runners, n_women : int
        Cohort size and number of women (default 18 and 9, as the paper).
    overwrite : bool
        Replace an existing ``out_dir``.
    fps : float
        Frame rate (Hz); the paper's inertial system ran at 120 Hz.
    n_failed : int
        Failed recordings (truncated file, recording stopped early, sensor
        dropout, in turn): the paper lost 3 of 108.
    n_glitched : int
        Recordings with non-physiological spikes, each followed by a clean repeat.
    calibration : str or Path, optional
        Cycle-model file; default ``data/calibration/hamner2013.npz``.
    progress : callable(done, total), optional
        Called after each recording is written.

    Returns
    -------
    SimulationResult

    Raises
    ------
    ValueError
        Invalid counts or seed (nothing written).
    DataError
        ``out_dir`` exists (and not ``overwrite``) or cannot be written.
    """
    plan = SimulationPlan.draw(seed, n_runners, n_women, fps=fps, n_failed=n_failed,
                               n_glitched=n_glitched)
    out = _prepare(out_dir, overwrite)
    model = load_cycle_model(calibration)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.resolve().parent))
    try:
        tmp.chmod(0o755)
        truths = []
        people = {p["subject"]: (i, p) for i, p in
                  enumerate(plan.participants.to_dict(orient="records"))}
        for index, trial in enumerate(plan.trials.to_dict(orient="records")):
            runner, person = people[trial["subject"]]
            speeds = plan.trials.speed_m_s[plan.trials.subject == trial["subject"]].to_numpy()
            values, truth = synthesise_trial(model, person, trial, seed=plan.seed, runner=runner,
                                             index=index, fps=plan.fps, speeds=speeds)
            path = tmp / trial["file"]
            path.parent.mkdir(exist_ok=True)
            motion = Motion(values, 1.0 / plan.fps, source=trial["file"])
            write_bvh(motion, path, skeleton=Skeleton.from_height(person["height_m"]),
                      precision=4)
            if trial["artefact"] in ("truncated", "dropout"):
                _corrupt(path, trial["artefact"], truth, plan.fps)
            truth["expected"], truth["reason"] = _OUTCOME[trial["artefact"]]
            truths.append(truth)
            if progress is not None:
                progress(index + 1, len(plan.trials))
        _write_tables(tmp, plan, truths, model)
        if out.exists():
            trash = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.resolve().parent))
            os.replace(out, trash / out.name)
            os.replace(tmp, out)
            shutil.rmtree(trash, ignore_errors=True)
        else:
            os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return SimulationResult(out, out / "cohort.csv", out / "truth.json", out / "README.md", plan,
                            plan.n_planned, len(plan.trials), plan.expected_observations)


def _write_tables(folder: Path, plan: SimulationPlan, truths: list[dict], model) -> None:
    people = plan.participants.set_index("subject")
    cohort = plan.trials[["subject", "trial", "file"]].copy()
    for col in ("sex", "age", "height_m", "weight_kg"):
        cohort[col] = cohort.subject.map(people[col])
    cohort["speed_m_s"] = plan.trials.speed_m_s
    write_csv(cohort, folder / "cohort.csv")
    truth = {
        "simulated": True, "seed": plan.seed, "fps": plan.fps,
        "n_planned": plan.n_planned, "n_recordings": len(plan.trials),
        "expected_observations": plan.expected_observations,
        "effects": dict(EFFECTS), "calibration": model.source,
        "participants": plan.participants.to_dict(orient="records"),
        "trials": truths,
    }
    with atomic_write(folder / "truth.json") as fh:
        json.dump(truth, fh, indent=1)
    with atomic_write(folder / "README.md") as fh:
        fh.write(data_card(plan))


def _moments(people: pd.DataFrame) -> str:
    lines = ["| sex | variable | Table 1 mean (sd) [min-max] | simulated mean (sd) [min-max] |",
             "|---|---|---|---|"]
    for sex, group in people.groupby("sex"):
        for col, (mean, sd, lo, hi) in TABLE1[sex].items():
            x = group[col].to_numpy(float)
            sim_sd = x.std(ddof=1) if len(x) > 1 else float("nan")
            lines.append(f"| {sex} | {col} | {mean:g} ({sd:g}) [{lo:g}-{hi:g}] | "
                         f"{x.mean():.3f} ({sim_sd:.3f}) [{x.min():g}-{x.max():g}] |")
    return "\n".join(lines)


def data_card(plan: SimulationPlan) -> str:
    """The cohort folder's README: what is simulated, how, and the realised sample."""
    counts = plan.trials.artefact.replace("", "clean").value_counts().to_dict()
    effects = "\n".join(f"- `{k}` = {v:.4g}" for k, v in EFFECTS.items())
    return f"""# Simulated running lab (SIMULATED DATA, not measurements)

Made by `biomotion.simulate_lab(seed={plan.seed}, n_runners={len(plan.participants)}, \
n_women={int((plan.participants.sex == "F").sum())}, fps={plan.fps:g})`, biomotion
{_version()}.  The design copies Baydal-Bertomeu et al. (2016) PeerJ Comput Sci 2:e102; the
kinematics come from a cycle model calibrated on Hamner & Delp (2013) J Biomech
46(4):780-787, doi:10.1016/j.jbiomech.2012.11.024 (derived statistics only).  Full description,
sources and assumptions: `data/simulated-lab/README.md` in the biomotion repository.

## Files
- `cohort.csv`: one row per recording (`subject, trial, file, sex, age, height_m, weight_kg,
  speed_m_s`), the data layer's schema; `file` is relative to this folder.
- `S??/S??_T?.bvh`: one BVH per recording, canonical 23-segment hierarchy, {plan.fps:g} Hz, cm.
- `truth.json`: per recording the true right foot strikes (s), steady zone, heading error,
  segment offsets, artefact and expected outcome of steps 1-3; the planted factor effects.

## Recordings
{plan.n_planned} planned trials (6 per runner), {len(plan.trials)} recordings: {counts}.
Expected observations after steps 1-3: {plan.expected_observations}.

## Participants vs Table 1
{_moments(plan.participants)}

## Planted effects
{effects}
"""


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version  # noqa: PLC0415
    try:
        return version("biomotion")
    except PackageNotFoundError:
        return "(not installed)"
