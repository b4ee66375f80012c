"""Validations kept on disk, keyed by what determines them (not by the seed that produced them).

A validation's result is fixed by the observations, the protocol, the preset and
its parameters, the sampled-individuals seed and the code; the parallel analysis's
seed and iteration count change it only through the number of principal
components each fold retains (:func:`biomotion.fold_components`).  So the key of
a preset whose step 5 works per PC holds those counts instead of the seed: two
seeds that retain the same PCs share one stored result.  A preset that predicts
from every PC (the mixed model) depends on neither; a preset whose
parallel-analysis null is simulated from each fold's data (``matched``) keeps its
seed in the key (its counts cost as much as the validation).

Files live in the data cache (``<cache>/<version>-<code hash>/validations/``,
``biomotion cache`` lists and clears it) as :func:`save_validation` writes them:
atomic, no pickle, shareable by several server processes.
"""

from __future__ import annotations

import functools
import hashlib
import json
import zipfile
from pathlib import Path

from ..core._motion import Observations
from ._results import ValidationResults
from ._results_io import FORMAT, load_validation, save_validation
from ._validation import data_hash, fold_components, validate

__all__ = ["validation_identity", "stored_validate", "seed_dependence"]

#: Parameters that reach a validation only through each fold's retained count.
_PA_ONLY = ("random_state", "pa_iterations")


@functools.lru_cache(maxsize=1)
def _code_hash() -> str:
    """The version and the code of the model and the validation (what a stored run used)."""
    from .. import __version__  # noqa: PLC0415 (package import order)
    from ..datasets._registry import code_digest  # noqa: PLC0415

    return code_digest(hashlib.sha256(__version__.encode()), ("model", "evaluation")
                       ).hexdigest()[:16]


def validation_identity(obs: Observations, protocol: str = "loso", *, preset: str,
                        generator_params: dict | None = None, sample_seed: int | None = None,
                        components: tuple[int, ...] | None = None) -> dict:
    """What determines ``validate(obs, protocol, preset=..., generator_params=...,
    sample_seed=...)``: a plain dict (its JSON is the key of a stored run).

    ``components``: :func:`fold_components` of these settings when already known.
    """
    from ..model._presets import preset_params  # noqa: PLC0415

    given = dict(generator_params or {})
    fixed = {k: v for k, v in sorted(given.items()) if k not in _PA_ONLY}
    identity = {"format": FORMAT, "code": _code_hash(), "data": data_hash(obs),
                "protocol": protocol, "preset": preset, "params": fixed,
                "sample_seed": sample_seed}
    decided_by = seed_dependence({**preset_params(preset), **given})
    if decided_by == "none":
        return identity
    if decided_by == "seed":
        identity["params"] = {k: v for k, v in sorted(given.items())}
        return identity
    if components is None:
        components = fold_components(obs, protocol, preset=preset, generator_params=given)
    identity["components"] = list(map(int, components))
    return identity


def seed_dependence(params: dict) -> str:
    """How the parallel analysis's seed and iterations reach a validation with these
    generator parameters: ``"none"`` (step 5 predicts from every PC: they change
    nothing), ``"seed"`` (a data-driven null or a fixed count: they key the run
    themselves) or ``"components"`` (only through the PCs each fold retains)."""
    from ..model._regressions import step5_class  # noqa: PLC0415

    if not step5_class(params).per_pc:
        return "none"
    if params.get("pa_null", "identity") != "identity" or params.get(
            "n_components", "parallel") != "parallel":
        return "seed"
    return "components"


def _folder() -> Path:
    from ..datasets._paths import cache_dir  # noqa: PLC0415
    from ..datasets._registry import _cache_key  # noqa: PLC0415

    return cache_dir() / _cache_key() / "validations"


def stored_validate(obs: Observations, protocol: str = "loso", *, preset: str,
                    generator_params: dict | None = None, sample_seed: int | None = None,
                    components: tuple[int, ...] | None = None, progress=None,
                    folder: Path | None = None) -> tuple[ValidationResults, bool]:
    """:func:`validate`, read from the store when it holds this run, else computed and
    stored.

    Returns
    -------
    results, stored
        The validation, and whether it was read from the store (False: computed now).
    """
    identity = validation_identity(obs, protocol, preset=preset,
                                   generator_params=generator_params,
                                   sample_seed=sample_seed, components=components)
    folder = _folder() if folder is None else Path(folder)
    name = hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()[:32]
    path = folder / f"{name}.npz"
    if path.is_file():
        try:
            return load_validation(path), True
        except (ValueError, OSError, KeyError, EOFError, zipfile.BadZipFile):
            pass  # damaged or of another format: computed again and replaced
    results = validate(obs, protocol, preset=preset, generator_params=generator_params,
                       progress=progress, sample_seed=sample_seed)
    folder.mkdir(parents=True, exist_ok=True)
    save_validation(results, path)
    return results, False
