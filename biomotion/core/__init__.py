"""The shared data model: the canonical skeleton and its 72 variables, motions and observations, root motion from ground contact, errors, atomic writes, CSV escaping, size limits, the model inputs as numbers.

Public names are re-exported here and by :mod:`biomotion`."""

from . import (_errors, _skeleton, _motion, _names, _ground, _foot_lock, _csv, _limits,
               _design, _atomic)
from ._errors import *  # noqa: F401,F403
from ._skeleton import *  # noqa: F401,F403
from ._motion import *  # noqa: F401,F403
from ._names import *  # noqa: F401,F403
from ._ground import *  # noqa: F401,F403
from ._foot_lock import *  # noqa: F401,F403
from ._csv import *  # noqa: F401,F403
from ._limits import *  # noqa: F401,F403
from ._design import *  # noqa: F401,F403
from ._atomic import *  # noqa: F401,F403

__all__ = sorted(name for module in (_errors, _skeleton, _motion, _names, _ground, _foot_lock,
                                     _csv, _limits, _design, _atomic)
                 for name in module.__all__)
