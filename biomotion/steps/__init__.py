"""Steps 1-3 of the method: stride selection, time normalisation, cleaning, and the pipeline that chains them on a cohort.

Public names are re-exported here and by :mod:`biomotion`."""

from . import _strides, _force_plates, _normalisation, _cleaning, _pipeline
from ._strides import *  # noqa: F401,F403
from ._force_plates import *  # noqa: F401,F403
from ._normalisation import *  # noqa: F401,F403
from ._cleaning import *  # noqa: F401,F403
from ._pipeline import *  # noqa: F401,F403

__all__ = sorted(name for module in (_strides, _force_plates, _normalisation, _cleaning, _pipeline) for name in module.__all__)
