"""Synthesised motion as the app's 3-D views play it: in place, as on a treadmill.

Plain functions of biomotion objects (no Streamlit), so the server's worker
processes (:mod:`biomotion_app._jobs`) run them too; the pages reach them as
``_shared.in_place`` and so on.
"""

from __future__ import annotations

import numpy as np

import biomotion as bm


def in_place(cycle, n_cycles: int = 1, frames_per_sample: int = 1
             ) -> tuple[bm.Motion, bm.Motion]:
    """A synthesised cycle as the 3-D runner plays it, and the motion it comes from.

    ``cycle.to_motion`` (as in the BVH: the model's pelvis path, stance feet locked on the floor,
    ballistic flights) of ``n_cycles`` cycles at ``frames_per_sample`` frames per stride
    sample; ``n_cycles * frames_per_sample * N`` frames hold exactly ``n_cycles`` cycles, so
    the first ``frames_per_sample * N`` are one cycle that loops seamlessly.  Returns
    (that cycle seen as on a treadmill: the steady progression ``speed * t`` taken out, so
    the runner loops in place and the floor runs back under it; the whole motion).
    """
    n = int(frames_per_sample) * cycle.n_samples
    motion = cycle.to_motion(n_cycles=n_cycles, fps=n / cycle.stride_duration_s)
    values = motion.values[:n].copy()
    values[:, 0] -= float(cycle.inputs["speed_m_s"]) * motion.frame_time * np.arange(n)
    return (bm.Motion(values, motion.frame_time, motion.observed, skeleton=motion.skeleton,
                      source=motion.source), motion)


def synthesised_motion(values: np.ndarray, stride_s: float, height_m: float,
                       speed_m_s: float, observed: np.ndarray) -> bm.Motion:
    """A synthesised stride (N, 72) that is not a :class:`biomotion.Cycle` (a PCA
    reconstruction, a held-out prediction) played as :func:`in_place` plays a cycle; its
    contact timing is the force plates' at that speed (``Cycle.contact=None``)."""
    speed = float(speed_m_s) if np.isfinite(speed_m_s) and speed_m_s > 0 else 3.0
    cycle = bm.Cycle(values=np.asarray(values, float), stride_duration_s=float(stride_s),
                     inputs={"height_m": float(height_m), "speed_m_s": speed},
                     observed=np.asarray(observed, bool))
    return in_place(cycle)[0]


def crowd_loop(cycles, window_s: float = 4.0, fps: float = 30.0) -> list[bm.Motion]:
    """Sampled runners as the crowd view plays them: each in place, the same frames.

    Each runner holds a whole number of its strides in about ``window_s`` (its cadence
    off by at most half a stride over the window, a few per cent), at the same frame count
    and frame time, so the crowd loops together without a jump.
    """
    n_frames = int(round(window_s * fps))
    out = []
    for cycle in cycles:
        k = max(1, int(round(window_s / cycle.stride_duration_s)))
        motion = cycle.to_motion(n_cycles=k, fps=n_frames / (k * cycle.stride_duration_s))
        values = motion.values.copy()
        values[:, 0] -= float(cycle.inputs["speed_m_s"]) * motion.frame_time \
            * np.arange(motion.n_frames)
        out.append(bm.Motion(values, 1.0 / fps, motion.observed, skeleton=motion.skeleton,
                             source=motion.source))
    return out
