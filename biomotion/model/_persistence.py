"""Save and load a fitted :class:`BioMotionGenerator` without pickle.

One ``.npz`` file (``numpy.savez_compressed``; read back with
``allow_pickle=False``) holds the numeric arrays and, in the array ``meta``, a
JSON string: ``format``, ``format_version``, the constructor parameters, the
factors, input ranges, notices and the variable names.  The write is atomic.
"""

from __future__ import annotations

import json
import re
import zipfile
import zlib
from pathlib import Path

import numpy as np

from ..core._errors import DataError
from ._contact import ContactModel
from ._generator import BioMotionGenerator
from ..core._atomic import atomic_write
from ._parallel import ParallelAnalysisResult
from ._pca import MotionPCA, _check_fitted
from ._regressions import REGRESSIONS
from ..core._limits import MAX_META_CHARS, MAX_MODEL_BYTES
from ..core._skeleton import N_VARIABLES, VARIABLES
from ._sampling import set_style
from ._model_schema import (PARAMETERS, PARAMETERS_V2, PARAMETERS_V3, PARAMETERS_V4,
                            check_header, check_meta, check_predictions, check_values,
                            expected_arrays, style_arrays, style_from_file, style_meta)

__all__ = ["save_generator", "load_generator", "FORMAT_VERSION"]

#: Version of the file layout written by :func:`save_generator` (2: the statistical choices
#: pa_null, gender_test, pls_scale, the PCA's column scale, the runner-level gender table
#: and the contact-timing model; 3: the regression (``pls`` or ``mixed``), the square term,
#: and the mixed model's cohorts, choices and prediction bands; 4: each band's whole-curve
#: multiplier, and the style model of sampled individuals, ``style_*`` arrays and the
#: ``style`` metadata block).
FORMAT_VERSION = 4
_FORMAT = "biomotion-generator"
# The schema's deepest member nests 5 levels; Python's JSON decoder recurses once per level,
# so a file nesting thousands deep would end in a RecursionError, not a located refusal.
MAX_META_DEPTH = 32
_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')
# Parameters added in format 2, with the value that format-1 models were fitted with.
_LEGACY_PARAMS = {"pa_null": "identity", "gender_test": "trial", "pls_scale": True,
                  "regression": "pls", "band_level": 0.9, "style_components": "retained"}


def save_generator(gen: BioMotionGenerator, path) -> None:
    """Write a fitted generator to ``path`` (an ``.npz`` file), atomically.

    Parameters
    ----------
    gen : BioMotionGenerator
        Fitted.
    path : str or Path
    """
    _check_fitted(gen, "affine_coef_")
    pca = gen.pca_
    step5_arrays, step5_meta = gen.step5_.to_file(gen)
    arrays = {
        "w0": pca.mean_, "V": pca.components_, "singular_values": pca.singular_values_,
        "explained_variance": pca.explained_variance_,
        "pca_explained_variance_ratio": pca.explained_variance_ratio_,
        "explained_variance_ratio": gen.explained_variance_ratio_,
        "affine_coef": gen.affine_coef_, "affine_intercept": gen.affine_intercept_,
        "quadratic_coef": gen.quadratic_coef_,
        "duration_coef": gen.duration_coef_, "observed": gen.observed_,
        "pca_scale": pca.scale_,
        **gen.contact_.to_arrays(), **step5_arrays, **style_arrays(gen),
    }
    pa = gen.parallel_
    if pa is not None:
        arrays.update(pa_observed=pa.observed, pa_random=pa.random, pa_random_mean=pa.random_mean)
    meta = {
        "format": _FORMAT, "format_version": FORMAT_VERSION,
        "parameters": {k: getattr(gen, k)
                       for k in PARAMETERS + PARAMETERS_V2 + PARAMETERS_V3 + PARAMETERS_V4},
        "factors": list(gen.factors_), "notices": list(gen.notices_),
        "input_ranges": {k: list(v) for k, v in gen.input_ranges_.items()},
        "variables": list(VARIABLES), "n_samples": int(gen.n_samples_),
        "n_observations": int(pca.n_observations_), "total_variance": pca.total_variance_,
        "duration_intercept": gen.duration_intercept_, "duration_r2": gen.duration_r2_,
        "contact_source": gen.contact_.source_, "contact_n_fitted": gen.contact_.n_fitted_,
        "regression": {"max_pls_components": gen.max_pls_components,
                       "r2_threshold": gen.r2_threshold, "alpha": gen.alpha,
                       "gender_test": gen.gender_test, "scale": gen.pls_scale},
        "parallel": None if pa is None else {
            "n_retained": pa.n_retained, "quantile": pa.quantile, "n_iter": pa.n_iter,
            "method": pa.method, "n_observations": pa.n_observations,
            "n_variables": pa.n_variables, "random_state": pa.random_state, "null": pa.null},
        **step5_meta, "style": style_meta(gen.style_),
    }
    arrays = {k: np.asarray(v) for k, v in arrays.items()}
    bad = [k for k, v in arrays.items() if v.dtype == object]
    if bad:  # would need pickle to read back
        raise TypeError(f"model arrays {bad} have dtype object; expected numbers")
    arrays["meta"] = np.array(json.dumps(meta, default=_plain))
    with atomic_write(path, "wb") as fh:
        np.savez_compressed(fh, **arrays)


def _plain(value):
    """numpy scalars -> Python numbers for JSON."""
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot store {type(value).__name__} {value!r} in the model metadata")


def _member(archive: zipfile.ZipFile, name: str, src: str) -> zipfile.ZipInfo:
    try:
        return archive.getinfo(f"{name}.npy")
    except KeyError:
        raise DataError(f"incomplete model file (missing entry {name!r}); refit and save it "
                        "again", src) from None


def _header(archive: zipfile.ZipFile, info: zipfile.ZipInfo, src: str):
    """(shape, dtype) of one .npy member, from its header alone."""
    try:
        with archive.open(info) as fh:
            version = np.lib.format.read_magic(fh)
            if version == (1, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_1_0(fh)
            elif version == (2, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_2_0(fh)
            else:
                raise ValueError(f"npy format version {version}")
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, NotImplementedError,
            RuntimeError, zlib.error) as exc:
        raise DataError(f"entry {info.filename[:-4]!r} has no readable array header "
                        f"({_why(exc)}); the file is damaged or not a biomotion model",
                        src) from None
    return shape, dtype


def _read(archive: zipfile.ZipFile, info: zipfile.ZipInfo, src: str) -> np.ndarray:
    try:
        with archive.open(info) as fh:
            return np.lib.format.read_array(fh, allow_pickle=False)
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, NotImplementedError,
            RuntimeError, zlib.error) as exc:
        raise DataError(f"entry {info.filename[:-4]!r} is damaged ({_why(exc)}); refit and "
                        "save the model again", src) from None


def _why(exc: BaseException) -> str:
    # numpy's own advice for object arrays (to load them with pickle) is never passed on
    text = str(exc)
    return type(exc).__name__ if "pickle" in text.lower() else f"{type(exc).__name__}: {text}"


def load_generator(path) -> BioMotionGenerator:
    """Read a generator written by :func:`save_generator`.

    Nothing is read before it is checked (docs/security.md): the file must be
    a zip archive; the JSON metadata must match the schema (types, finite
    ranges, known factors, a known format version); every expected array's
    dtype and shape, taken from its npz header, must fit the metadata and the
    size bounds before its data are read; members the format does not use are
    never read.  The stride durations the model predicts over its training
    range must be plausible (0.2-3 s).

    Raises
    ------
    DataError
        Missing, damaged or truncated file, a file that is not a biomotion
        model, one written by a newer format version, or one that fails any
        of the checks above (naming the entry and the value).
    """
    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise DataError(f"file not found (resolved: {path.resolve()}); expected a model "
                        "written by save_generator / 'biomotion fit'", src)
    if not zipfile.is_zipfile(path):
        raise DataError("not a model file: not a complete zip archive (the file is damaged, "
                        "truncated or not a .npz model); expected the .npz written by "
                        "save_generator / 'biomotion fit'", src)
    try:
        with zipfile.ZipFile(path) as archive:
            meta = _read_meta(archive, src)
            expected = expected_arrays(meta)
            infos = {name: _member(archive, name, src) for name in expected}
            dims = {"N": meta["n_samples"], "P": meta["n_samples"] * N_VARIABLES}
            total = 0
            for name, spec in expected.items():
                shape, dtype = _header(archive, infos[name], src)
                total += check_header(name, shape, dtype, spec, dims, src)
                if total > MAX_MODEL_BYTES:
                    raise DataError(f"the arrays declare over {MAX_MODEL_BYTES} bytes "
                                    f"(at {name!r}, shape {shape}); bound in docs/security.md",
                                    src)
            arrays = {name: _read(archive, infos[name], src) for name in expected}
    except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, EOFError) as exc:
        raise DataError(f"not a readable model file ({_why(exc)}); the file is damaged, "
                        "truncated or not a .npz model: refit and save it again", src) from None
    check_values(arrays, meta, src)
    try:
        gen = _rebuild(arrays, meta)
    except (KeyError, ValueError, TypeError, IndexError) as exc:
        raise DataError(f"inconsistent model file ({type(exc).__name__}: {exc}); refit and "
                        "save it again", src) from None
    check_predictions(gen, src)
    return gen


def _read_meta(archive: zipfile.ZipFile, src: str) -> dict:
    try:
        info = archive.getinfo("meta.npy")
    except KeyError:
        raise DataError("no 'meta' entry: this .npz is not a biomotion model", src) from None
    shape, dtype = _header(archive, info, src)
    if shape != () or dtype.kind != "U" or dtype.itemsize // 4 > MAX_META_CHARS:
        raise DataError(f"entry 'meta' has shape {shape} and dtype {dtype}; expected one JSON "
                        f"string of at most {MAX_META_CHARS} characters", src)
    text = str(_read(archive, info, src))
    depth = _nesting_depth(text)
    if depth > MAX_META_DEPTH:
        raise DataError(f"entry 'meta' nests arrays and objects {depth} levels deep; a model "
                        f"file's metadata nests at most {MAX_META_DEPTH}: refit and save the "
                        "model again", src)
    try:
        meta = json.loads(text)
    except ValueError as exc:
        raise DataError(f"damaged metadata ({exc}); refit and save the model again", src) \
            from None
    return check_meta(meta, src, _FORMAT, FORMAT_VERSION)


def _nesting_depth(text: str) -> int:
    """How many levels of arrays and objects the JSON ``text`` opens at most (strings skipped)."""
    # Brackets are ASCII, and no byte of a multi-byte UTF-8 character is, so bytes suffice.
    b = np.frombuffer(_JSON_STRING.sub("", text).encode(), dtype=np.uint8)
    step = np.isin(b, (ord("["), ord("{"))).astype(np.int64) - np.isin(b, (ord("]"), ord("}")))
    return int(np.cumsum(step).max(initial=0))


def _rebuild(arrays: dict, meta: dict) -> BioMotionGenerator:
    params = {**_LEGACY_PARAMS, **meta["parameters"]}
    gen = BioMotionGenerator(**params)
    pca = MotionPCA(n_components=int(arrays["V"].shape[0]), scale=gen.pa_method == "correlation")
    pca.mean_ = arrays["w0"]
    pca.components_ = arrays["V"]
    pca.singular_values_ = arrays["singular_values"]
    pca.explained_variance_ = arrays["explained_variance"]
    pca.explained_variance_ratio_ = arrays["pca_explained_variance_ratio"]
    pca.total_variance_ = float(meta["total_variance"])
    pca.n_samples_ = int(meta["n_samples"])
    pca.n_observations_ = int(meta["n_observations"])
    pca.n_components_ = int(arrays["V"].shape[0])
    pca.scale_ = arrays.get("pca_scale", np.ones_like(pca.mean_))  # format 1: unscaled
    gen.pca_ = pca
    gen.explained_variance_ratio_ = arrays["explained_variance_ratio"]
    gen.factors_ = list(meta["factors"])
    gen.notices_ = list(meta["notices"])
    gen.input_ranges_ = {k: tuple(v) for k, v in meta["input_ranges"].items()}
    gen.observed_ = arrays["observed"].astype(bool)
    gen.n_samples_ = int(meta["n_samples"])
    gen.duration_coef_ = arrays["duration_coef"]
    gen.duration_intercept_ = float(meta["duration_intercept"])
    gen.duration_r2_ = float(meta["duration_r2"])
    gen.contact_ = _contact(arrays, meta, gen)
    pa = meta["parallel"]
    gen.parallel_ = None if pa is None else ParallelAnalysisResult(
        observed=arrays["pa_observed"], random=arrays["pa_random"],
        random_mean=arrays["pa_random_mean"], **pa)
    gen._adopt(REGRESSIONS[gen.regression].from_file(params, arrays, meta, gen.observed_))
    gen._set_affine(arrays["affine_coef"], arrays["affine_intercept"],
                    arrays.get("quadratic_coef"))
    set_style(gen, *style_from_file(arrays, meta))
    return gen


def _contact(arrays: dict, meta: dict, gen: BioMotionGenerator) -> ContactModel:
    if "contact_coef" in arrays:
        return ContactModel.from_arrays(arrays["contact_coef"], arrays["contact_intercept"],
                                        meta["contact_source"], meta["contact_n_fitted"])
    # written before contact timing was modelled: the force-plate fallback
    lo, hi = gen.input_ranges_.get("speed_m_s", (3.5, 3.5))
    return ContactModel().fit_fallback(np.array([lo, hi]), "speed_m_s" in gen.factors_)
