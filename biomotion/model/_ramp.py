"""A runner who changes speed: one runner's cycles at successive speeds, stitched into one motion.

:func:`speed_ramp` asks the generator for one cycle per speed (the average
runner, or one sampled individual: the same :class:`Style` at every speed,
so the same person), each with the stride duration, contact timing and pose
the model predicts at that speed, and :func:`stitch_cycles` joins them:

1. **each cycle's motion** comes from one solve of the cycle's own locking
   (:func:`planted_cycle`: ``Cycle.to_motion``'s, :func:`biomotion.lock_cycle`:
   the model's pelvis path, ballistic flights, the stance feet locked by leg
   inverse kinematics, ``speed * T`` per stride);
2. **continuous phase**: the motion runs through a cycle coordinate ``s``
   (cycle ``c`` from ``s = c`` to ``c + 1``, its phase ``s - c``) at the rate
   ``ds/dt = 1 / T(s)``, so cadence changes smoothly and every right foot
   strike falls at a whole ``s``;
3. **smooth blending**: between the middles of two consecutive cycles
   (``s = c + 1/2`` to ``c + 3/2``) the pose, the root's excursion about its
   steady progression, the stride duration ``T`` and the speed ``v`` move from
   one cycle's to the next with a smoothstep weight (C1: no pop and no kink
   at a cycle boundary), each cycle's own values at the same phase;
4. **continuous root**: the forward position is the integral of ``v``
   (``dX/ds = v(s) T(s)``, one cycle's ``v T`` per stride where it is
   alone) plus the blended excursion;
5. **ballistic flights**: in each flight the blended poses show (neither
   foot on the floor), the root is moved so the centre of mass flies on the
   parabola of ``-g`` between its take-off and touchdown positions (a blend
   of two flights of different durations does not).

Inside the first and last half cycle the motion is that cycle's alone.  Where
two cycles blend, the stance foot is planted to within the difference
between neighbouring speeds' poses (measured: docs/model.md).
"""

from __future__ import annotations

import numpy as np

from ..core._foot_lock import ballistic_flights
from ..core._limits import check_limit
from ..core._motion import Motion
from ..core._skeleton import VARIABLES, Skeleton
from ..steps._cleaning import ROM_LIMITS

__all__ = ["speed_ramp", "stitch_cycles"]

#: Samples per cycle of the cycle coordinate on which time and position are integrated.
_PER_CYCLE = 400


def planted_cycle(cycle, height_m: float) -> tuple[np.ndarray, np.ndarray]:
    """One cycle's motion over its stride: ``(phases (M,), values (M, 72))``, phases 0 to 1
    inclusive, ``values[-1]`` one stride (``speed * T``) ahead of ``values[0]``.

    The one place the ramp derives a body: the cycle's own locked stride, the solve
    ``Cycle.to_motion`` plays (one :func:`biomotion.lock_cycle` per cycle).
    """
    grid = np.linspace(0.0, 1.0, _PER_CYCLE + 1)
    return grid, cycle._locked(cycle.stride_duration_s, height_m).frames(grid)


def _weights(s: np.ndarray, n: int) -> np.ndarray:
    """Blend weights (len(s), n) of the cycles at cycle coordinates ``s`` (rows sum to 1)."""
    u = np.clip(s - 0.5, 0.0, n - 1.0)
    lo = np.minimum(np.floor(u).astype(int), n - 1)
    f = u - lo
    h = f * f * (3.0 - 2.0 * f)  # smoothstep: C1 at the cycle middles
    w = np.zeros((len(s), n))
    rows = np.arange(len(s))
    w[rows, lo] = 1.0 - h
    hi = np.minimum(lo + 1, n - 1)
    w[rows, hi] += h
    return w


def stitch_cycles(cycles, fps: float = 120.0, height_m: float | None = None) -> Motion:
    """One motion through a runner's cycles in order, with continuous phase, root and angles.

    Parameters
    ----------
    cycles : sequence of Cycle
        The same runner at successive speeds (e.g. ``gen.cycle(..., style=s)``
        at each), each one stride of the motion.
    fps : float
        Frame rate (:data:`biomotion.LIMITS`).
    height_m : float, optional
        Skeleton height (default: the first cycle's input height).

    Returns
    -------
    Motion
        ``round(sum of the blended stride durations * fps)`` frames.
    """
    cycles = list(cycles)
    if not cycles:
        raise ValueError("no cycle to stitch; give at least one Cycle")
    check_limit("cycles", len(cycles), "the number of cycles")
    check_limit("fps", fps, "fps")
    height = float(cycles[0].inputs["height_m"] if height_m is None else height_m)
    skeleton = Skeleton.from_height(height)
    n = len(cycles)
    T = np.array([c.stride_duration_s for c in cycles], dtype=float)
    v = np.array([float(c.inputs["speed_m_s"]) for c in cycles])
    planted = [planted_cycle(c, height) for c in cycles]
    # each cycle's pose at its phases, the forward progression taken out (periodic)
    excursions = []
    for (grid, values), step in zip(planted, v * T):
        e = values.copy()
        e[:, 0] -= step * grid
        excursions.append((grid, e))
    s_grid = np.linspace(0.0, n, _PER_CYCLE * n + 1)
    w_grid = _weights(s_grid, n)
    rate_t = w_grid @ T                      # dt/ds
    rate_x = w_grid @ v * rate_t             # dX/ds
    t_grid = np.concatenate([[0.0], np.cumsum(0.5 * (rate_t[1:] + rate_t[:-1]) * np.diff(s_grid))])
    x_grid = np.concatenate([[0.0], np.cumsum(0.5 * (rate_x[1:] + rate_x[:-1]) * np.diff(s_grid))])
    n_frames = max(2, int(round(t_grid[-1] * fps)))
    check_limit("frames", n_frames, "the frame count (cycles x stride x fps)")
    t = np.arange(n_frames) / fps
    s = np.interp(t, t_grid, s_grid)
    phase = s - np.minimum(np.floor(s), n - 1)
    w = _weights(s, n)
    out = np.zeros((n_frames, len(VARIABLES)))
    for c, (grid, e) in enumerate(excursions):
        rows = w[:, c] > 0
        if rows.any():
            at = np.column_stack([np.interp(phase[rows], grid, e[:, j])
                                  for j in range(e.shape[1])])
            out[rows] += w[rows, c, None] * at
    out[:, 0] += np.interp(s, s_grid, x_grid)
    for name, (lo, hi) in ROM_LIMITS.items():  # the table holds between samples too
        j = VARIABLES.index(name)
        np.clip(out[:, j], lo, hi, out=out[:, j])
    # two locked strides' flights differ where they blend: their mixture does not fly
    out = ballistic_flights(out, t, skeleton)
    return Motion(out, frame_time=1.0 / fps, observed=cycles[0].observed, skeleton=skeleton,
                  source="biomotion generator (speed ramp)")


def speed_ramp(gen, speeds, *, age=None, sex=None, height_m, weight_kg=None, bmi=None,
               style=None, cohort: str | None = None, fps: float = 120.0) -> Motion:
    """One runner over a sequence of speeds, one cycle each, as one motion.

    Parameters
    ----------
    gen : BioMotionGenerator
        Fitted.
    speeds : sequence of float
        The speed (m/s) of each cycle in order, e.g. ``np.linspace(3, 4.5, 8)``.
    age, sex, height_m, weight_kg, bmi :
        The runner, as :meth:`BioMotionGenerator.cycle`.
    style : Style, optional
        A sampled individual (the same person at every speed); default the
        average runner.
    cohort : str, optional
        A pooled cohort's frame.
    fps : float

    Returns
    -------
    Motion
        See :func:`stitch_cycles`; cadence, stride, contact timing and pose
        change with speed as the model predicts.
    """
    speeds = np.atleast_1d(np.asarray(speeds, dtype=float))
    if speeds.ndim != 1 or not len(speeds):
        raise ValueError(f"speeds of shape {speeds.shape}; expected one speed per cycle")
    check_limit("cycles", len(speeds), "the number of speeds (one cycle each)")
    cycles = [gen.cycle(age=age, sex=sex, height_m=height_m, speed_m_s=float(speed),
                        weight_kg=weight_kg, bmi=bmi, cohort=cohort, style=style)
              for speed in speeds]
    return stitch_cycles(cycles, fps=fps, height_m=height_m)
