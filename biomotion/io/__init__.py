"""Input and output: BVH, OpenSim .mot, time-normalised angle tables, cohort tables.

Public names are re-exported here and by :mod:`biomotion`."""

from . import _bvh, _opensim, _grf, _plausibility, _tables, _cohort
from ._bvh import *  # noqa: F401,F403
from ._opensim import *  # noqa: F401,F403
from ._grf import *  # noqa: F401,F403
from ._plausibility import *  # noqa: F401,F403
from ._tables import *  # noqa: F401,F403
from ._cohort import *  # noqa: F401,F403

__all__ = sorted(name for module in (_bvh, _opensim, _grf, _plausibility, _tables, _cohort) for name in module.__all__)
