"""Validation: agreement metrics (ICC, SEM), fold plans, scoring, baselines, the protocols and their results, the physics of a motion (contact report), and the realism of sampled runners (two-sample tests).

Public names are re-exported here and by :mod:`biomotion`."""

from . import (_metrics, _folds, _scoring, _baselines, _uncertainty, _results, _validation,
               _physics, _realism, _results_io, _store)
from ._metrics import *  # noqa: F401,F403
from ._folds import *  # noqa: F401,F403
from ._scoring import *  # noqa: F401,F403
from ._baselines import *  # noqa: F401,F403
from ._uncertainty import *  # noqa: F401,F403
from ._results import *  # noqa: F401,F403
from ._validation import *  # noqa: F401,F403
from ._physics import *  # noqa: F401,F403
from ._realism import *  # noqa: F401,F403
from ._results_io import *  # noqa: F401,F403
from ._store import *  # noqa: F401,F403

__all__ = sorted(name for module in (_metrics, _folds, _scoring, _baselines, _uncertainty,
                                     _results, _validation, _physics, _realism, _results_io,
                                     _store)
                 for name in module.__all__)
