"""The step-5 strategies by name: the generator's ``regression`` parameter picks one.

Adding a way to do step 5 is adding a :class:`~biomotion.model._step5.Step5`
subclass and an entry here; nothing else in the package branches on the name.
"""

from __future__ import annotations

from ._step5 import Step5
from ._step5_mixed import MixedStep5
from ._step5_pls import PLSStep5

__all__ = ["REGRESSIONS", "step5_class"]

#: Step-5 strategies by the generator's ``regression`` value: the paper's PLS per PC with
#: the gender model (``"pls"``), or the mixed model (``"mixed"``).
REGRESSIONS: dict[str, type[Step5]] = {cls.name: cls for cls in (PLSStep5, MixedStep5)}
#: The constructor's ``regression`` (the ``mixed`` preset's).
DEFAULT_REGRESSION = "mixed"


def step5_class(params: dict) -> type[Step5]:
    """The step-5 strategy a set of generator parameters selects (e.g. a preset's).

    Parameters
    ----------
    params : dict
        :class:`BioMotionGenerator` keyword arguments; without ``regression``,
        the constructor's default.
    """
    name = params.get("regression", DEFAULT_REGRESSION)
    if name not in REGRESSIONS:
        raise ValueError(f"regression={name!r}; expected one of {list(REGRESSIONS)}")
    return REGRESSIONS[name]
