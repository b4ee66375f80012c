"""Steps 4-5 and synthesis: PCA of W, Horn's parallel analysis, PLS with the gender model, the generator, model files.

Step 5 is a strategy (:class:`Step5`, one subclass per regression in
:data:`REGRESSIONS`).  Beyond the paper: the mixed model (speed effects within runners, runner inputs
shrunk), bilateral symmetry, prediction bands, and pooled cohorts.

Public names are re-exported here and by :mod:`biomotion`."""

from . import (_pca, _parallel, _regression, _presets, _contact, _rom, _inputs, _cycle,
               _step5, _regressions, _style, _generator, _ramp, _crowd, _persistence, _mixed,
               _symmetry, _masked_pca, _bands, _pooling, _mixed_cycles)
from ._pca import *  # noqa: F401,F403
from ._parallel import *  # noqa: F401,F403
from ._regression import *  # noqa: F401,F403
from ._presets import *  # noqa: F401,F403
from ._contact import *  # noqa: F401,F403
from ._rom import *  # noqa: F401,F403
from ._inputs import *  # noqa: F401,F403
from ._cycle import *  # noqa: F401,F403
from ._step5 import *  # noqa: F401,F403
from ._regressions import *  # noqa: F401,F403
from ._style import *  # noqa: F401,F403
from ._generator import *  # noqa: F401,F403
from ._ramp import *  # noqa: F401,F403
from ._crowd import *  # noqa: F401,F403
from ._persistence import *  # noqa: F401,F403
from ._mixed import *  # noqa: F401,F403
from ._symmetry import *  # noqa: F401,F403
from ._masked_pca import *  # noqa: F401,F403
from ._bands import *  # noqa: F401,F403
from ._pooling import *  # noqa: F401,F403
from ._mixed_cycles import *  # noqa: F401,F403

_MODULES = (_pca, _parallel, _regression, _presets, _contact, _rom, _inputs, _cycle, _step5,
            _regressions, _style, _generator, _ramp, _crowd, _persistence, _mixed, _symmetry,
            _masked_pca, _bands, _pooling, _mixed_cycles)
__all__ = sorted(name for module in _MODULES for name in module.__all__)
