"""Bundled cohorts by name, the Hamner & Delp calibration and the simulated running lab.

Public names are re-exported here and by :mod:`biomotion`."""

from . import _registry, _calibration, _lab_plan, _simulation
from ._registry import *  # noqa: F401,F403
from ._calibration import *  # noqa: F401,F403
from ._lab_plan import *  # noqa: F401,F403
from ._simulation import *  # noqa: F401,F403

__all__ = sorted(name for module in (_registry, _calibration, _lab_plan, _simulation)
                 for name in module.__all__)
