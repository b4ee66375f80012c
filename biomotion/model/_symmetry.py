"""Bilateral symmetry: the left foot's stride, mirrored, as a second look at the same pattern.

Beyond the paper.  A stride from right foot strike to right foot strike also
holds the left foot's stride, half a cycle later.  Seen in a mirror (left and
right swapped, frontal and axial angles and the lateral displacement
negated, frame conventions of docs/architecture.md), it is a right-foot
stride of the same runner.  The population's pattern is symmetric even where
a runner's is not, so averaging each training stride with its mirror halves
the noise of the estimated mean pattern and of the speed effects.  Each
stride keeps its own level of each variable (the mean over its samples):
left/right differences in level are often systematic (a model's or a lab's,
e.g. the elbows of Hamner & Delp 2013 differ by 11 deg on average) and are not
part of the shape that symmetry shares.  The transform is row by row, so it
never mixes one runner's data into another's (cross-validation stays honest).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..core._skeleton import VARIABLES

__all__ = ["mirror_cycles", "symmetrise", "left_strike_phases"]


def _mirror_map() -> tuple[np.ndarray, np.ndarray]:
    pos = {v: i for i, v in enumerate(VARIABLES)}
    index = np.arange(len(VARIABLES))
    sign = np.ones(len(VARIABLES))
    for i, name in enumerate(VARIABLES):
        segment, axis = name.split(".")
        other = segment.replace("Right", "\0").replace("Left", "Right").replace("\0", "Left")
        index[i] = pos[f"{other}.{axis}"]
        if axis in ("x", "y", "tz"):
            sign[i] = -1.0
    return index, sign


#: ``mirrored[..., j] = MIRROR_SIGN[j] * values[..., MIRROR_INDEX[j]]``.
MIRROR_INDEX, MIRROR_SIGN = _mirror_map()


def _shift(W: np.ndarray, samples) -> np.ndarray:
    """Periodic shift along axis -2 by a (fractional) number of samples: out[t] = W[t + s].

    ``samples``: one shift, or one per leading row of ``W`` (shape (n,) for W (n, N, p)).
    """
    N = W.shape[-2]
    s = np.asarray(samples, dtype=float)
    if s.ndim == 0 and float(s).is_integer():
        return np.roll(W, -int(s), axis=-2)
    k = np.fft.rfftfreq(N) * N
    phase = np.exp(2j * np.pi * np.multiply.outer(s, k) / N)[..., :, None]  # (..., K, 1)
    return np.fft.irfft(np.fft.rfft(W, axis=-2) * phase, n=N, axis=-2)


def mirror_cycles(W, left_strike_phase: float = 0.5) -> np.ndarray:
    """The left foot's strides, mirrored into right-foot strides.

    Parameters
    ----------
    W : ndarray, shape (..., N, 72)
        Strides from right foot strike (phase 0).
    left_strike_phase : float or ndarray of shape (n,)
        Phase of the left foot strike within the stride (0.5 for a symmetric
        gait; each stride's own where it is measured, see
        :func:`left_strike_phases`); the mirrored stride starts there.  A
        fractional number of samples is shifted by Fourier interpolation.

    Returns
    -------
    ndarray, same shape
    """
    W = np.asarray(W, dtype=float)
    phase = np.asarray(left_strike_phase, dtype=float)
    if not np.all((0 < phase) & (phase < 1)):
        raise ValueError(f"left_strike_phase={left_strike_phase!r}; expected a fraction of the "
                         "stride in (0, 1)")
    return _shift(W[..., MIRROR_INDEX] * MIRROR_SIGN, phase * W.shape[-2])


def left_strike_phases(meta, n: int | None = None) -> np.ndarray:
    """Each stride's left-strike phase for :func:`symmetrise`, shape (n,).

    The stride's own measured ``left_strike_phase``; where it is unknown, the
    mean of the same runner's measured strides; else 0.5.  Never another
    runner's, so that symmetrising a cross-validation's training rows uses
    nothing of the held-out runner's.
    """
    n = len(meta) if n is None else n
    if meta is None or "left_strike_phase" not in meta:
        return np.full(n, 0.5)
    phase = pd.to_numeric(meta["left_strike_phase"], errors="coerce").to_numpy(float)
    ok = np.isfinite(phase) & (phase > 0) & (phase < 1)
    runner = pd.Series(np.where(ok, phase, np.nan)).groupby(
        np.asarray(meta["subject"].astype(str))).transform("mean").to_numpy(float)
    return np.where(ok, phase, np.where(np.isfinite(runner), runner, 0.5))


def symmetrise(W, observed, weight: float = 0.5, left_strike_phase: float = 0.5) -> np.ndarray:
    """Average strides with their mirrors, keeping each stride's level of each variable.

    Parameters
    ----------
    W : ndarray, shape (n, N, 72)
    observed : ndarray of bool, shape (72,)
        Only variables observed on both sides are averaged; the others are
        returned unchanged.
    weight : float
        Weight of the mirrored stride, 0 (none) to 0.5 (full symmetry).
    left_strike_phase : float or ndarray of shape (n,)
        See :func:`mirror_cycles`.

    Returns
    -------
    ndarray, shape (n, N, 72)
    """
    W = np.asarray(W, dtype=float)
    if not 0 <= weight <= 0.5:
        raise ValueError(f"weight={weight!r}; expected 0 (no symmetry) to 0.5 (full symmetry)")
    observed = np.asarray(observed, dtype=bool)
    both = observed & observed[MIRROR_INDEX]
    M = mirror_cycles(W, left_strike_phase)
    M = M - M.mean(axis=-2, keepdims=True) + W.mean(axis=-2, keepdims=True)
    out = W.copy()
    out[..., both] = (1 - weight) * W[..., both] + weight * M[..., both]
    return out
