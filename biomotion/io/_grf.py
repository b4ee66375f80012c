"""Force-plate ground reaction forces from OpenSim/SIMM motion files.

The ground truth for step 1: users with force plates (an instrumented
treadmill, or plates in a runway) can read them with :func:`read_grf` and find
the events with :func:`biomotion.force_plate_events`.  The layout is the one
OpenSim's external loads use: a header ending in ``endheader``, then columns
with ``time`` (s) first and, per foot, the force components
``R_ground_force_vx/vy/vz`` and ``L_ground_force_vx/vy/vz`` (N; ``vy``
vertical).  The names ``ground_force_r_v*`` / ``ground_force_l_v*`` are read
too; any other column (centre of pressure, torques) is ignored.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core._errors import DataError
from ._opensim import _read_motion_table

__all__ = ["GroundReactionForces", "read_grf", "GRF_COLUMNS"]

#: Accepted column names of the force components, per foot: (x, y, z) with y vertical.
GRF_COLUMNS: dict[str, tuple[tuple[str, str, str], ...]] = {
    side: tuple(tuple(pattern.format(s=s, c=c) for c in "xyz") for pattern in patterns)
    for side, s, patterns in (
        ("right", "r", ("R_ground_force_v{c}", "ground_force_{s}_v{c}")),
        ("left", "l", ("L_ground_force_v{c}", "ground_force_{s}_v{c}")),
    )
}
#: Force plates sample at 100 Hz to 100 kHz: a step outside is another unit.
_STEP_RANGE_S = (1e-5, 1e-2)


@dataclass(frozen=True, eq=False)
class GroundReactionForces:
    """Ground reaction forces of both feet.

    Attributes
    ----------
    time : ndarray, shape (n,)
        Seconds, strictly increasing, on the file's clock.
    right, left : ndarray, shape (n, 3)
        Force on each foot (N): forward, vertical, lateral (``vx, vy, vz``).
    source : str
    """

    time: np.ndarray
    right: np.ndarray
    left: np.ndarray
    source: str = ""

    @property
    def sample_rate_hz(self) -> float:
        return float(1.0 / np.median(np.diff(self.time)))


def _side_columns(labels: list[str], side: str, source: str) -> tuple[str, str, str]:
    for names in GRF_COLUMNS[side]:
        if all(n in labels for n in names):
            return names
    expected = " or ".join(str(list(n)) for n in GRF_COLUMNS[side])
    raise DataError(f"no {side}-foot force columns among {labels[1:8]}{'...' if len(labels) > 8 else ''}; "
                    f"expected {expected} (N, vy vertical)", source)


def read_grf(path) -> GroundReactionForces:
    """Read force-plate ground reaction forces of both feet.

    Parameters
    ----------
    path : str or Path
        An OpenSim/SIMM motion file (``.mot``/``.sto``) with ``time`` and the
        force columns of :data:`GRF_COLUMNS`.

    Returns
    -------
    GroundReactionForces

    Raises
    ------
    DataError
        Missing file, malformed header or table (line named), missing force
        columns of either foot, times that do not increase (line named), or a
        time step outside 0.01 ms-10 ms (e.g. milliseconds for seconds).
    """
    source, _, labels, table, line_numbers = _read_motion_table(
        path, "a force-plate file (OpenSim .mot)")
    names = {side: _side_columns(labels, side, source) for side in ("right", "left")}
    time = table[:, 0]
    steps = np.diff(time)
    if (steps <= 0).any():
        j = int(np.flatnonzero(steps <= 0)[0])
        raise DataError(f"time {time[j + 1]:.6g} s does not come after {time[j]:.6g} s; expected "
                        "strictly increasing times", source, f"line {line_numbers[j + 1]}")
    step = float(np.median(steps))
    lo, hi = _STEP_RANGE_S
    if not lo <= step <= hi:
        hint = " (milliseconds? give seconds)" if step >= 0.5 else ""
        raise DataError(f"time step {step:.6g} s ({1 / step:.4g} Hz); expected {lo:g}-{hi:g} s, "
                        f"force plates sampling at 100 Hz to 100 kHz{hint}", source,
                        f"line {line_numbers[1]}")
    col = {name: j for j, name in enumerate(labels)}
    return GroundReactionForces(
        time=time, source=source,
        **{side: table[:, [col[n] for n in names[side]]] for side in ("right", "left")})
