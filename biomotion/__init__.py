"""biomotion: synthesise human running from age, sex, height, weight and speed.

An implementation of Baydal-Bertomeu et al. (2016), "A PCA-based bio-motion
generator to synthesize new patterns of human running", PeerJ Computer
Science 2:e102.

The package is laid out as the method is (``docs/architecture.md``):

- :mod:`biomotion.core`: the canonical skeleton, motions, observations, errors;
- :mod:`biomotion.io`: BVH, OpenSim ``.mot``, angle tables, cohort tables;
- :mod:`biomotion.steps`: steps 1-3 (strides, time normalisation, cleaning);
- :mod:`biomotion.model`: steps 4-5 (PCA, parallel analysis, PLS) and synthesis;
- :mod:`biomotion.evaluation`: ICC, SEM and the validation protocols;
- :mod:`biomotion.datasets`: bundled cohorts, calibration, the simulated lab;
- :mod:`biomotion.plots`: plotly figures of each step (the app, the notebooks).

Every public name is re-exported here; each subpackage lists its own in
``__all__``, implemented in private modules, one module per idea.  The
figures are imported on first use (``bm.fig_strides``, ``biomotion.plots``),
so that ``import biomotion`` needs neither plotly nor streamlit.
"""

__version__ = "0.1.0"

from . import core, io, steps, model, evaluation, datasets  # noqa: E402
from .core import *  # noqa: F401,F403,E402
from .io import *  # noqa: F401,F403,E402
from .steps import *  # noqa: F401,F403,E402
from .model import *  # noqa: F401,F403,E402
from .evaluation import *  # noqa: F401,F403,E402
from .datasets import *  # noqa: F401,F403,E402

#: ``biomotion.plots.__all__``, named here so that plotly is imported only when a
#: figure is first asked for (PEP 562); tests/test_plots.py checks the two agree.
_PLOTS = ("fig_angle_curves", "fig_strides", "fig_explained_variance", "fig_parallel_analysis",
          "fig_r2_curves", "fig_histogram", "fig_skeleton_animation", "fig_cycle_with_spread",
          "fig_input_effects", "fig_crowd_animation", "skeleton_points", "foot_contacts",
          "CAMERAS", "PrebuiltFigure")

__all__ = sorted(
    [name for module in (core, io, steps, model, evaluation, datasets) for name in module.__all__]
    + list(_PLOTS)
)


def __getattr__(name: str):
    if name == "plots" or name in _PLOTS:
        from importlib import import_module  # noqa: PLC0415

        try:
            plots = import_module(".plots", __name__)  # imports plotly
        except ImportError as exc:
            if exc.name is None or not exc.name.startswith("plotly"):
                raise
            raise ImportError(f"biomotion.{name} draws with plotly, which cannot be imported "
                              f"here ({exc}); install it (pip install plotly) for the figures: "
                              "the rest of biomotion works without it", name=exc.name) from exc
        return plots if name == "plots" else getattr(plots, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_PLOTS) | {"plots"})
