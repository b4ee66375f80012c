"""Validation: agreement metrics (ICC, SEM), the leave-one-out protocols with their baselines, and the physics of a motion (contact report).

Public names are re-exported here and by :mod:`biomotion`."""

from . import _metrics, _physics, _validation
from ._metrics import *  # noqa: F401,F403
from ._physics import *  # noqa: F401,F403
from ._validation import *  # noqa: F401,F403

__all__ = sorted(name for module in (_metrics, _physics, _validation) for name in module.__all__)
