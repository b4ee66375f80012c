"""What a fitted generator cannot do: poses beyond the range of motion, inputs it ignores.

**Range-of-motion policy: shrink the scores.**  A linear model extrapolates
without bound: at 8 m/s a model of 2-6 m/s running folds the knee past 170
deg.  No synthesised cycle may hold a joint angle outside the
range-of-motion table of step 3 (:data:`biomotion.ROM_LIMITS`, the same
table that rejects non-physiological observations).  When the predicted
cycle ``w0 + alpha_hat V`` leaves it, the PC scores are shrunk towards the
mean runner, ``w0 + s alpha_hat V``, with ``s`` the largest value in
``[0, 1]`` that keeps every angle at every phase inside its limits (0.5 deg
inside, :data:`MARGIN_DEG`, so that resampling between the samples cannot
cross them; ``Cycle.to_motion`` also clips to the table): the
exact ``s`` at which the first joint touches its limit, computed per
variable and sample in closed form (the cycle is affine in ``s``).  The mean
cycle of a cleaned cohort lies inside the table (the table is a box, so
every average of cycles inside it is too), so ``s`` exists; a value whose mean
is outside (a cohort that step 3 did not clean) is clipped to its limit.  The pose keeps
the direction the inputs push it, only less far; the inputs themselves,
the stride duration and the contact timing stay as asked (the motion still
runs at the asked speed).  Alternatives considered: refusing (an error for
every exploration of the app's sliders) and clamping the inputs to the
training range (it changes what was asked, including the speed, and does not
guarantee the table inside the range).

**Unused inputs.**  A factor the model dropped at fit (one sex, no ages, one
speed, ...) has zero coefficients: its input changes nothing in the pose.
Giving it is not an error (the CLI and the app pass every input) but it is
reported with :class:`UnusedInputWarning`, naming the input and why.
"""

from __future__ import annotations

import warnings

import numpy as np

from ..core._skeleton import N_VARIABLES, VARIABLES
from ..steps._cleaning import ROM_LIMITS

__all__ = ["RangeOfMotionWarning", "UnusedInputWarning"]


#: The shrink stops this far inside the table (deg), so that the periodic spline between
#: the N samples of a cycle (``Cycle.to_motion``) stays inside too.
MARGIN_DEG = 0.5


class RangeOfMotionWarning(UserWarning):
    """A predicted pose left the range-of-motion table and was shrunk towards the mean."""


class UnusedInputWarning(UserWarning):
    """An input was given that the fitted model does not use."""


class RomLimiter:
    """The range-of-motion table as per-sample bounds for cycles of N samples.

    Parameters
    ----------
    n_samples : int
        N.
    limits : mapping of str to (low, high)
        Default :data:`biomotion.ROM_LIMITS`.
    """

    def __init__(self, n_samples: int, limits=ROM_LIMITS, margin_deg: float = MARGIN_DEG):
        lo = np.full(N_VARIABLES, -np.inf)
        hi = np.full(N_VARIABLES, np.inf)
        for name, (a, b) in limits.items():
            j = VARIABLES.index(name)
            lo[j], hi[j] = a + margin_deg, b - margin_deg
        self.lo = np.tile(lo, n_samples)  # (N * 72,), sample-major as the flat cycle
        self.hi = np.tile(hi, n_samples)

    def inside(self, flat: np.ndarray) -> bool:
        """Whether a flat cycle (N * 72,), or every row of a batch (m, N * 72), is inside."""
        return not ((flat < self.lo).any() or (flat > self.hi).any())

    def scale(self, flat: np.ndarray, mean: np.ndarray) -> tuple[float, int]:
        """Largest ``s`` in [0, 1] keeping ``mean + s (flat - mean)`` inside, and the column.

        Returns the binding flat column (-1 when ``s`` is 1).
        """
        d = flat - mean
        with np.errstate(divide="ignore", invalid="ignore"):
            up = np.where(d > 0, (self.hi - mean) / d, np.inf)
            down = np.where(d < 0, (self.lo - mean) / d, np.inf)
        # where the mean itself is outside (a cohort step 3 did not clean) no shrink helps:
        # those values are clipped instead
        bound = np.where((mean < self.lo) | (mean > self.hi), np.inf, np.minimum(up, down))
        j = int(np.argmin(bound))
        s = float(bound[j])
        return (1.0, -1) if s >= 1.0 else (max(s, 0.0), j)

    def limit(self, flat: np.ndarray, mean: np.ndarray) -> tuple[float, int]:
        """The policy on one flat cycle, in place: ``(s, binding column)``, ``(1.0, -1)`` when
        it was inside (see :meth:`scale`; values the mean puts outside are clipped)."""
        if self.inside(flat):
            return 1.0, -1
        s, j = self.scale(flat, mean)
        flat[:] = np.clip(mean + s * (flat - mean), self.lo, self.hi)
        return s, j


def limit_pose(limiter: RomLimiter, flat: np.ndarray, mean: np.ndarray) -> tuple[float, str]:
    """The policy on one synthesised cycle, in place, with a warning naming the joint.

    Returns ``(s, variable)``; ``(1.0, "")`` when the cycle was inside the table.
    """
    before = flat.copy()
    s, j = limiter.limit(flat, mean)
    if j < 0:
        return 1.0, ""
    name = VARIABLES[j % N_VARIABLES]
    warnings.warn(f"the predicted pose leaves the range of motion ({name} = {before[j]:.1f} "
                  f"deg at phase {j // N_VARIABLES / (flat.size // N_VARIABLES):.2f}; limits "
                  f"{limiter.lo[j]:g} to {limiter.hi[j]:g} deg): the PC scores are shrunk to "
                  f"{100 * s:.0f} % of their predicted deviation from the mean cycle",
                  RangeOfMotionWarning, stacklevel=3)
    return s, name


def limit_range_of_motion(cycles: np.ndarray, mean: np.ndarray, limits=ROM_LIMITS):
    """Shrink each cycle towards ``mean`` until it lies within the range-of-motion table.

    Parameters
    ----------
    cycles : ndarray, shape (m, N, 72) or (N, 72)
        Predicted cycles (e.g. ``BioMotionGenerator.predict(..., range_of_motion=False)``).
    mean : ndarray, shape (N, 72)
        The mean cycle ``w0`` (``gen.pca_.mean_``).
    limits : mapping of str to (low, high), optional
        Default :data:`biomotion.ROM_LIMITS`.

    Returns
    -------
    limited : ndarray, same shape as ``cycles``
        ``mean + s (cycle - mean)`` per cycle; angles the mean itself puts
        outside the table (a cohort that was not cleaned) are clipped.
    scale : ndarray, shape (m,)
        ``s`` per cycle (1 where nothing was changed).
    """
    cycles = np.asarray(cycles, dtype=float)
    single = cycles.ndim == 2
    c = cycles[None] if single else cycles
    m, n = c.shape[:2]
    limiter = RomLimiter(n, limits)
    mu = np.asarray(mean, dtype=float).reshape(-1)
    out = c.reshape(m, -1).copy()
    scale = np.array([limiter.limit(row, mu)[0] for row in out])
    out = out.reshape(c.shape)
    return (out[0], scale) if single else (out, scale)
