"""Named sets of generator parameters: the paper's method, the default, and others.

Every statistical choice of :class:`BioMotionGenerator` is an explicit
parameter; a preset names one consistent set of them, so that "the paper's
method" (what the app's paper pages explain) stays reproducible while the
default moves on.  A preset is one entry of :data:`PRESETS`; adding a model is
adding an entry.  :data:`DEFAULT_PRESET` is the constructor's defaults, and
what the command line, the app and :func:`biomotion.validate` use unless told
otherwise.

Use ``BioMotionGenerator.from_preset("paper")``, ``validate(obs, "loso",
preset="paper")`` or ``biomotion fit --preset paper``.  (The ``pls-runner``
preset was called ``default`` before the mixed model became the default.)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import pandas as pd

__all__ = ["Preset", "PRESETS", "DEFAULT_PRESET", "preset_params", "list_presets"]


@dataclass(frozen=True)
class Preset:
    """A named set of :class:`BioMotionGenerator` parameters.

    Attributes
    ----------
    name : str
    description : str
        One sentence: what the preset is for.
    params : dict
        Constructor parameters it sets (the others keep their defaults).
    """

    name: str
    description: str
    params: dict = field(default_factory=dict)


#: Every preset by name.
PRESETS: dict[str, Preset] = {p.name: p for p in (
    Preset("mixed",
           "beyond the paper, and the default (docs/validation.md for how it compares): a "
           "mixed model of the cycles with speed effects within runners and the runner-level "
           "inputs (height, weight, age, sex) shrunk, its penalty, the degree of the speed "
           "effect and bilateral symmetry chosen by leave-one-runner-out CV on the cohort in "
           "use, with a 90 % prediction band",
           {"regression": "mixed"}),
    Preset("paper",
           "the paper's method as published: covariance PCA with Horn's parallel analysis "
           "against i.i.d. N(0, 1) data (1000 iterations, 95th percentile), PLS on "
           "standardised inputs with components by leave-one-out R^2, and gender terms where "
           "the trial-level ANOVA of Table 2 is significant",
           {"n_components": "parallel", "pa_iterations": 1000, "pa_quantile": 0.95,
            "pa_method": "covariance", "pa_null": "identity", "max_pls_components": None,
            "r2_threshold": 0.01, "alpha": 0.05, "pls_cv": "loo", "select_inputs": False,
            "gender_test": "trial", "pls_scale": True, "random_state": 0,
            "regression": "pls"}),
    Preset("pls-runner",
           "the paper's method with gender terms only where a runner-level test (residuals "
           "averaged per runner) is significant: sex varies between runners, not between a "
           "runner's trials",
           {"regression": "pls", "gender_test": "runner"}),
    Preset("matched",
           "as pls-runner, with a parallel-analysis null that matches the raw-unit PCA "
           "(normal data with the observed column variances, 200 iterations); it is "
           "simulated from the data, so every validation fold simulates it again",
           {"regression": "pls", "pa_null": "variances", "pa_iterations": 200,
            "gender_test": "runner"}),
)}

#: The preset of the constructor's defaults, the command line, the app and ``validate``.
DEFAULT_PRESET = "mixed"


def preset_params(name: str) -> dict:
    """The constructor parameters of preset ``name`` (a fresh dict).

    Raises
    ------
    ValueError
        Unknown name (the message lists the presets).
    """
    if name not in PRESETS:
        raise ValueError(f"preset {name!r} is unknown; expected one of {sorted(PRESETS)}")
    return dict(PRESETS[name].params)


def list_presets() -> pd.DataFrame:
    """Tidy table of the presets: ``name``, ``description``, ``params``."""
    return pd.DataFrame([{"name": p.name, "description": p.description, "params": dict(p.params)}
                         for p in PRESETS.values()])
