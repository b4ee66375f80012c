"""One synthesised running cycle: its values, timing, band, and how it becomes a motion.

A :class:`Cycle` is what :meth:`BioMotionGenerator.cycle` returns: the
predicted N x 72 cycle with its stride duration, contact phases, prediction
band and range-of-motion outcome.  :meth:`Cycle.to_motion` loops it into a
timed :class:`~biomotion.Motion` whose feet obey the ground, and
:meth:`Cycle.to_bvh` / :meth:`Cycle.to_csv` write it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from ..core._csv import write_csv
from ..core._foot_lock import cycle_sampler, lock_cycle
from ..core._ground import ContactPhases
from ..core._limits import check_limit
from ..core._motion import Motion
from ..core._skeleton import N_VARIABLES, VARIABLES, Skeleton
from ..steps._cleaning import ROM_LIMITS
from ._contact import ContactModel

if TYPE_CHECKING:
    from ._style import Style

__all__ = ["Cycle"]


@dataclass(frozen=True, eq=False)
class Cycle:
    """One synthesised running cycle.

    Attributes
    ----------
    values : ndarray, shape (N, 72)
        Canonical variables at phases 0, 1/N, ..., (N-1)/N (right foot strike at
        0); ``Pelvis.tx`` detrended (forward position minus steady progression).
        These are the model's prediction; a motion made from the cycle
        (:meth:`to_motion`, :meth:`to_bvh`) locks the feet under the model's
        pelvis path by leg inverse kinematics (docs/model.md).
    stride_duration_s : float
    inputs : dict
        age, sex, height_m, weight_kg, bmi, speed_m_s.
    observed : ndarray of bool, shape (72,)
        Variables the training cohort measured (others hold the rest pose).
    band : ndarray, shape (N, 72), or None
        Half-width of the pointwise prediction band: a new runner with these
        inputs has about ``band_level`` of their measured samples within
        ``values +- band`` (a cross-validated residual band from
        leave-one-runner-out residuals; docs/validation.md).  None when the
        model has no band (the ``pls`` regression).
    curve_band : ndarray, shape (N, 72), or None
        Half-width of the whole-curve band: about ``band_level`` of a new
        runner's curves lie wholly within ``values +- curve_band`` (wider than
        the pointwise band, which promises nothing about a whole curve).
    band_level : float or None
        The bands' intended coverage (e.g. 0.9).
    contact : ContactPhases or None
        Predicted contact phases (right touchdown at 0; toe-off, left strike
        and left toe-off as fractions of the stride; ``contact.source`` says
        whether from the cohort's observations or the force-plate fallback).
        ``None``: the force-plate means at the cycle's speed.
    rom_scale : float
        Range-of-motion policy (docs/model.md): the share of the predicted
        deviation from the mean cycle ``w0`` that was kept, 1.0 when every
        angle was within :data:`biomotion.ROM_LIMITS`; below 1 the PC scores
        were shrunk towards the mean until the first joint reached its limit.
    rom_limited_by : str
        The variable that reached its limit (``""`` when ``rom_scale`` is 1).
    style : Style or None
        A sampled individual (:meth:`BioMotionGenerator.sample`, ``cycle(...,
        style=)``): who it is (``style.seed``, ``style.index``); None for the
        conditional mean, the average runner with these inputs.
    mean_values : ndarray, shape (N, 72), or None
        A sampled individual's conditional mean (the average runner with the
        same inputs), around which the prediction band lies; None otherwise.
    """

    values: np.ndarray
    stride_duration_s: float
    inputs: dict
    observed: np.ndarray
    band: np.ndarray | None = None
    band_level: float | None = None
    curve_band: np.ndarray | None = None
    contact: ContactPhases | None = None
    rom_scale: float = 1.0
    rom_limited_by: str = ""
    style: Style | None = None
    mean_values: np.ndarray | None = None
    _strides: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __getstate__(self) -> dict:
        # The solved strides are a cache holding a spline closure, which cannot be
        # pickled (Streamlit's st.cache_data pickles what it stores): a copy solves
        # them again when asked.
        return {**self.__dict__, "_strides": {}}

    @property
    def n_samples(self) -> int:
        return self.values.shape[0]

    @property
    def sampled(self) -> bool:
        """Whether this is a sampled individual (not the average runner)."""
        return self.style is not None

    @property
    def _centre(self) -> np.ndarray:
        # the band is about where new runners lie around the average runner
        return self.values if self.mean_values is None else self.mean_values

    @property
    def lower(self) -> np.ndarray | None:
        """Lower edge of the prediction band, shape (N, 72) (None without a band); for a
        sampled individual, around its conditional mean."""
        return None if self.band is None else self._centre - self.band

    @property
    def upper(self) -> np.ndarray | None:
        """Upper edge of the prediction band, shape (N, 72) (None without a band); for a
        sampled individual, around its conditional mean."""
        return None if self.band is None else self._centre + self.band

    @property
    def contact_time_s(self) -> float:
        """Right foot's contact time (s) of the motion made from this cycle."""
        return self.contact_phases().right_toe_off * self.stride_duration_s

    def contact_phases(self) -> ContactPhases:
        """The contact of the motion made from this cycle (:meth:`to_motion`).

        :attr:`contact` (the force-plate means at the cycle's speed when it is
        None), a stance whose foot the legs cannot hold to the predicted toe-off
        ending earlier (:attr:`biomotion.core._foot_lock.LockedStride.phases`).
        """
        return self._locked(self.stride_duration_s).phases

    def _locked(self, stride_s: float, height_m: float | None = None):
        """The stride solved with its feet locked (:func:`lock_cycle`), kept per stride
        duration and height: the page's timing and its motion are one solve.  (A cycle
        belongs to one request: this memo is not shared state of a fitted model.)"""
        height = float(self.inputs["height_m"] if height_m is None else height_m)
        key = (round(float(stride_s), 12), height)
        if key not in self._strides:
            predicted = self.contact if self.contact is not None else ContactModel() \
                .fit_fallback(np.array([self.inputs["speed_m_s"]]), False).predict(np.zeros(5))
            self._strides.clear()  # one at a time: a cycle is played at one rate or two
            self._strides[key] = lock_cycle(self.values, predicted, stride_s,
                                            float(self.inputs["speed_m_s"]),
                                            Skeleton.from_height(height), limits=ROM_LIMITS)
        return self._strides[key]

    def to_frame(self) -> pd.DataFrame:
        """N rows: ``phase``, the 72 named variables, then the bands.

        With a band, each observed variable ``v`` adds ``v_pointwise_lower`` and
        ``v_pointwise_upper`` (the pointwise band's edges at ``band_level``, e.g.
        the 5th and 95th percentiles of a 90 % band), then, with a whole-curve
        band, ``v_wholecurve_lower`` and ``v_wholecurve_upper``; for a sampled
        individual, around its conditional mean (the average runner).
        """
        df = pd.DataFrame(self.values, columns=list(VARIABLES))
        df.insert(0, "phase", np.arange(self.n_samples) / self.n_samples)
        widths = {"pointwise": self.band, "wholecurve": self.curve_band}
        band = {}
        for name in self.frame_columns()[1 + N_VARIABLES:]:
            variable, kind, side = name.rsplit("_", 2)
            j = VARIABLES.index(variable)
            sign = -1.0 if side == "lower" else 1.0
            band[name] = self._centre[:, j] + sign * widths[kind][:, j]
        return pd.concat([df, pd.DataFrame(band, index=df.index)], axis=1) if band else df

    def frame_columns(self) -> list[str]:
        """The columns of :meth:`to_frame` (and of its CSV), without building it."""
        kinds = [k for k, w in (("pointwise", self.band), ("wholecurve", self.curve_band))
                 if w is not None]
        band = [f"{v}_{kind}_{side}" for kind in kinds
                for v, seen in zip(VARIABLES, self.observed) if seen
                for side in ("lower", "upper")]
        return ["phase", *VARIABLES, *band]

    def to_csv(self, path) -> None:
        """Write :meth:`to_frame` atomically (with the band's columns when there is one)."""
        write_csv(self.to_frame(), path)

    def n_frames(self, n_cycles: int = 4, fps: float = 120.0) -> int:
        """Frames of :meth:`to_motion`: ``round(n_cycles * stride_duration_s * fps)``, at
        least 2."""
        return max(2, int(round(n_cycles * self.stride_duration_s * fps)))

    def to_motion(self, n_cycles: int = 4, fps: float = 120.0,
                  height_m: float | None = None, root: str = "contact") -> Motion:
        """Loop the cycle into a timed motion whose feet obey the ground.

        The joint angles are the cycle's, resampled with a periodic cubic
        spline (and held within :data:`biomotion.ROM_LIMITS` between samples).
        The frame count is :meth:`n_frames` and exactly ``n_cycles`` cycles fill
        it, so the last frame runs seamlessly into the first (the stride lasts up
        to half a frame per loop longer or shorter than predicted).
        ``root="contact"`` (the default) locks the feet on the floor under the
        model's own pelvis path (:func:`biomotion.core._foot_lock.lock_cycle`):
        the root follows the predicted ``Pelvis.tx/ty/tz``, advancing exactly
        ``speed_m_s``, its centre of mass ballistic in each flight; in each stance
        (the phases of :meth:`contact_phases`) the stance foot rolls on the floor
        without sliding while hip, knee and ankle are moved to it by leg inverse
        kinematics, the corrections blending in and out around touchdown and
        toe-off (``biomotion.joint_corrections`` says by how much).
        ``root="model"`` instead adds ``speed * t`` to the predicted (detrended)
        ``Pelvis.tx`` and keeps every curve as predicted (the paper's output, for
        comparison).  Root translations are displacements from the rest-pose
        pelvis position, the convention of strides and :class:`Motion`
        (docs/architecture.md); the skeleton is scaled to ``height_m`` (default:
        the cycle's input height).

        Returns
        -------
        Motion, values shape (n_frames, 72)
        """
        if int(n_cycles) < 1 or not (np.isfinite(fps) and fps > 0):
            raise ValueError(f"n_cycles={n_cycles!r}, fps={fps!r}; expected n_cycles >= 1 "
                             "and a positive frame rate")
        if root not in ("contact", "model"):
            raise ValueError(f"root={root!r}; expected 'contact' (feet locked on the floor) or "
                             "'model' (the predicted curves untouched)")
        height = float(self.inputs["height_m"] if height_m is None else height_m)
        skeleton = Skeleton.from_height(height)
        speed = float(self.inputs["speed_m_s"])
        n_frames = self.n_frames(n_cycles, fps)
        check_limit("frames", n_frames, "the frame count (n_cycles x stride x fps)")
        k, phase = np.divmod(np.arange(n_frames) * n_cycles / n_frames, 1.0)
        if root == "model":
            values = cycle_sampler(self.values, ROM_LIMITS)(phase)
            values[:, 0] += speed * np.arange(n_frames) / fps
        else:
            played = n_frames / (n_cycles * fps)  # the stride the file plays
            values = self._locked(played, height).frames(k + phase)
        return Motion(values, frame_time=1.0 / fps, observed=self.observed, skeleton=skeleton,
                      source="biomotion generator")

    def to_bvh(self, path, n_cycles: int = 4, fps: float = 120.0) -> None:
        """Write :meth:`to_motion` as BVH (via :func:`biomotion.write_bvh`, atomic)."""
        from ..io._bvh import write_bvh

        write_bvh(self.to_motion(n_cycles=n_cycles, fps=fps), path)
