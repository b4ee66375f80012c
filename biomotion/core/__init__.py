"""The shared data model: the canonical skeleton and its 72 variables, motions and observations, root motion from ground contact, errors, atomic writes, CSV escaping, size limits.

Public names are re-exported here and by :mod:`biomotion`."""

from . import _errors, _skeleton, _motion, _names, _ground, _csv, _limits
from ._errors import *  # noqa: F401,F403
from ._skeleton import *  # noqa: F401,F403
from ._motion import *  # noqa: F401,F403
from ._names import *  # noqa: F401,F403
from ._ground import *  # noqa: F401,F403
from ._csv import *  # noqa: F401,F403
from ._limits import *  # noqa: F401,F403

__all__ = sorted(name for module in (_errors, _skeleton, _motion, _names, _ground, _csv, _limits)
                 for name in module.__all__)
