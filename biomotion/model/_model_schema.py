"""What a model file must hold: the JSON metadata's schema and each array's shape.

:func:`biomotion.load_generator` checks a file against this before it builds
anything: the metadata's types, finite ranges, known factors and version
(:func:`check_meta`), then every expected array's dtype and shape from its npz
header alone, before a byte of data is read (:func:`check_header`), then the
values (:func:`check_values`) and what the model predicts over its own training
range (:func:`check_predictions`).  Each error names the entry, the value and
what was expected; a file that fails is never half-used.
"""

from __future__ import annotations

import math

import numpy as np

from ..core._errors import DataError
from ..core._limits import (MAX_COHORTS, MAX_COMPONENTS, MAX_OBSERVATIONS, MAX_PA_ITERATIONS,
                            MAX_SAMPLES,
                            MAX_SEED, MAX_STRIDE_S, MIN_SAMPLES, MIN_STRIDE_S)
from ..core._skeleton import N_VARIABLES, VARIABLES
from ._inputs import FACTORS, INPUT_LIMITS, box_grid
from ._style import MAX_STYLE_COMPONENTS
from ._regressions import REGRESSIONS
from ._parallel import PA_NULLS
from ._regression import GENDER_TESTS

__all__: list[str] = []

ANOVA_COLUMNS = ("component", "df", "sum_sq", "mean_sq", "F", "PR(>F)")
#: Expected arrays and their shapes; a str is a dimension shared by name.
#: N and P = N * 72 come from the metadata, k from V, the others from the first
#: array that has them, each bounded in :data:`_DIMENSIONS`.
#: Step 5's own arrays are its strategy's (``REGRESSIONS[name].arrays``; format 1-2: PLS).
ARRAYS: dict[str, tuple] = {
    "V": ("k", "P"), "w0": ("N", N_VARIABLES), "singular_values": ("k",),
    "explained_variance": ("k",), "pca_explained_variance_ratio": ("k",),
    "explained_variance_ratio": ("d",), "affine_coef": (len(FACTORS), "P"),
    "affine_intercept": ("P",), "duration_coef": (len(FACTORS),), "observed": (N_VARIABLES,),
}
#: Arrays added in format 2 (the PCA's column scale; the runner-level gender table has
#: one array per column named in ``gender_table_columns``, checked in expected_arrays).
ARRAYS_V2: dict[str, tuple] = {"pca_scale": ("N", N_VARIABLES), "contact_coef": (6, 2),
                               "contact_intercept": (2,)}
#: Columns of the gender table (``ScoreRegression.gender_table_``).
GENDER_TABLE_COLUMNS = ("component", "b", "F_trial", "df_trial", "p_trial", "n_runners",
                        "b_runner", "F_runner", "df_runner", "p_runner", "runner_icc",
                        "b_mixed", "z_mixed", "p_mixed")
#: Arrays added in format 3 (the square term of the mixed model's speed effect).
ARRAYS_V3: dict[str, tuple] = {"quadratic_coef": (len(FACTORS), "P")}
#: Arrays added in format 4.  The style model of sampled individuals (``StyleModel``):
#: runner-level and stride-to-stride covariance of the scores on its s PCs, those PCs
#: (rows in data units), with the ``style`` metadata block (:data:`STYLE_KEYS`) and the
#: parameter ``style_components``.  Other format-4 additions go beside it.
ARRAYS_V4_STYLE: dict[str, tuple] = {"style_runner_cov": ("s", "s"),
                                     "style_stride_cov": ("s", "s"),
                                     "style_loadings": ("s", "P")}
#: Entries of the ``style`` metadata block, and the sources a style model may come from.
STYLE_KEYS = ("n_runners", "n_observations", "shrinkage", "source")
STYLE_SOURCES = ("leave-one-runner-out", "in-sample")
#: Arrays present when the model chose its PCs by parallel analysis.
PARALLEL_ARRAYS: dict[str, tuple] = {"pa_observed": ("e",), "pa_random": ("L",),
                                     "pa_random_mean": ("L",)}
#: Arrays every synthesis uses: they must be finite (others may hold NaN, e.g. p-values).
_SYNTHESIS = ("V", "w0", "affine_coef", "affine_intercept", "duration_coef", "B", "x_mean",
              "intercept", "a", "b", "contact_coef", "contact_intercept", "quadratic_coef",
              "cohort_offsets", "band_half_width", *ARRAYS_V4_STYLE)
_DIMENSIONS = {"k": MAX_COMPONENTS, "d": MAX_OBSERVATIONS, "c": len(FACTORS) - 1, "m": 256,
               "t": 4 * MAX_COMPONENTS + 8, "e": MAX_OBSERVATIONS, "L": MAX_OBSERVATIONS,
               "g": MAX_COMPONENTS, "C": MAX_COHORTS, "W": MAX_COHORTS,
               "s": MAX_STYLE_COMPONENTS}
PARAMETERS = ("n_components", "pa_iterations", "pa_quantile", "max_pls_components",
              "r2_threshold", "alpha", "random_state", "pa_method", "pls_cv", "select_inputs")
#: Parameters added in format 2.
PARAMETERS_V2 = ("pa_null", "gender_test", "pls_scale")
#: Parameters added in format 3.
PARAMETERS_V3 = ("regression", "band_level")
#: Parameters added in format 4.
PARAMETERS_V4 = ("style_components",)
_TOP = ("format", "format_version", "parameters", "factors", "notices", "input_ranges",
        "variables", "n_samples", "n_observations", "total_variance", "duration_intercept",
        "duration_r2", "regression", "anova_terms", "parallel")
_TOP_V2 = ("gender_table_columns", "contact_source", "contact_n_fitted")
_TOP_V3 = ("mixed",)
_TOP_V4 = ("style",)
_PA_METHODS = ("covariance", "correlation")
_RANGES = ("age", "height_m", "weight_kg", "bmi", "speed_m_s")


class _Checker:
    """Type and range checks of JSON values, each error naming the entry."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, name: str, value, expected: str):
        shown = repr(value)
        shown = shown if len(shown) <= 80 else shown[:77] + "..."
        raise DataError(f"model metadata {name} = {shown}; expected {expected} (the file is "
                        "damaged or was not written by biomotion: refit and save it again)",
                        self.source)

    def dict(self, name, value, keys, optional=()) -> dict:
        if not isinstance(value, dict):
            self.fail(name, value, "an object")
        missing = [k for k in keys if k not in value and k not in optional]
        unknown = [k for k in value if k not in keys]
        if missing or unknown:
            self.fail(name, sorted(value), f"the entries {list(keys)}"
                      + (f"; missing {missing}" if missing else "")
                      + (f"; unknown {unknown}" if unknown else ""))
        return value

    def integer(self, name, value, low, high, none=False):
        if value is None and none:
            return None
        if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
            self.fail(name, value, f"a whole number {low}-{high}" + (" or null" if none else ""))
        return value

    def number(self, name, value, low, high, *, open_low=False, open_high=False, nan=False,
               none=False):
        if value is None and none:
            return None
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        if ok and nan and isinstance(value, float) and math.isnan(value):
            return value
        inside = ok and math.isfinite(value) and (low < value if open_low else low <= value) \
            and (value < high if open_high else value <= high)
        if not inside:
            self.fail(name, value, f"a finite number in {'(' if open_low else '['}{low:g}, "
                      f"{high:g}{')' if open_high else ']'}" + (" or NaN" if nan else ""))
        return value

    def choice(self, name, value, choices):
        if not isinstance(value, str) or value not in choices:
            self.fail(name, value, f"one of {list(choices)}")
        return value

    def strings(self, name, value, max_items, max_chars, choices=None):
        if not isinstance(value, list) or len(value) > max_items or not all(
                isinstance(v, str) and len(v) <= max_chars for v in value):
            self.fail(name, value, f"a list of at most {max_items} strings")
        if choices is not None:
            unknown = [v for v in value if v not in choices]
            if unknown or len(set(value)) != len(value):
                self.fail(name, value, f"distinct names of {list(choices)}")
        return value


def check_meta(meta, source: str, format_name: str, format_version: int) -> dict:
    """Validate the JSON metadata of a model file (see module docstring); returns it."""
    c = _Checker(source)
    if not isinstance(meta, dict):
        c.fail("(top level)", type(meta).__name__, "an object")
    if meta.get("format") != format_name:
        raise DataError(f"format {meta.get('format')!r}; expected {format_name!r}: not a "
                        "biomotion model", source)
    version = meta.get("format_version")
    if isinstance(version, int) and not isinstance(version, bool) and version > format_version:
        raise DataError(f"format_version {version!r} is newer than this biomotion reads "
                        f"({format_version}); upgrade biomotion", source)
    c.integer("format_version", version, 1, format_version)
    v2, v3, v4 = version >= 2, version >= 3, version >= 4
    c.dict("(top level)", meta, _TOP + (_TOP_V2 if v2 else ()) + (_TOP_V3 if v3 else ())
           + (_TOP_V4 if v4 else ()))
    if v4:
        _check_style(c, meta["style"])
    p = c.dict("parameters", meta["parameters"], PARAMETERS + (PARAMETERS_V2 if v2 else ())
               + (PARAMETERS_V3 if v3 else ()) + (PARAMETERS_V4 if v4 else ()))
    if v4 and p["style_components"] not in ("all", "retained"):
        c.integer("parameters.style_components", p["style_components"], 1,
                  MAX_STYLE_COMPONENTS)
    if v3:
        c.choice("parameters.regression", p["regression"], REGRESSIONS)
        c.number("parameters.band_level", p["band_level"], 0, 1, open_low=True, open_high=True)
        REGRESSIONS[p["regression"]].check_meta(c, meta["mixed"], version)
    if v2:
        c.choice("parameters.pa_null", p["pa_null"], PA_NULLS)
        c.choice("parameters.gender_test", p["gender_test"], GENDER_TESTS)
        if not isinstance(p["pls_scale"], bool):
            c.fail("parameters.pls_scale", p["pls_scale"], "true or false")
        c.strings("gender_table_columns", meta["gender_table_columns"],
                  len(GENDER_TABLE_COLUMNS), 32, GENDER_TABLE_COLUMNS)
        c.strings("contact_source", [meta["contact_source"]], 1, 200)
        c.integer("contact_n_fitted", meta["contact_n_fitted"], 0, MAX_OBSERVATIONS)
    if p["n_components"] != "parallel":
        c.integer("parameters.n_components", p["n_components"], 1, MAX_COMPONENTS)
    c.integer("parameters.pa_iterations", p["pa_iterations"], 1, MAX_PA_ITERATIONS)
    c.number("parameters.pa_quantile", p["pa_quantile"], 0, 1, open_low=True, open_high=True)
    c.integer("parameters.random_state", p["random_state"], 0, MAX_SEED, none=True)
    c.choice("parameters.pa_method", p["pa_method"], _PA_METHODS)
    c.choice("parameters.pls_cv", p["pls_cv"], ("loo", "subject"))
    if not isinstance(p["select_inputs"], bool):
        c.fail("parameters.select_inputs", p["select_inputs"], "true or false")
    for where, block in (("parameters", p),
                         ("regression", c.dict("regression", meta["regression"],
                                               ("max_pls_components", "r2_threshold", "alpha")
                                               + (("gender_test", "scale") if v2 else ())))):
        c.integer(f"{where}.max_pls_components", block["max_pls_components"], 1, 64, none=True)
        c.number(f"{where}.r2_threshold", block["r2_threshold"], 0, 1)
        c.number(f"{where}.alpha", block["alpha"], 0, 1, open_low=True, open_high=True)
    if v2:
        c.choice("regression.gender_test", meta["regression"]["gender_test"], GENDER_TESTS)
        if not isinstance(meta["regression"]["scale"], bool):
            c.fail("regression.scale", meta["regression"]["scale"], "true or false")
    c.strings("factors", meta["factors"], len(FACTORS), 32, FACTORS)
    c.strings("notices", meta["notices"], 100, 2000)
    ranges = meta["input_ranges"]
    if not isinstance(ranges, dict) or not set(ranges) <= set(_RANGES):
        c.fail("input_ranges", ranges, f"an object with entries among {list(_RANGES)}")
    for name, r in ranges.items():
        lo, hi, unit = INPUT_LIMITS[name]
        if not (isinstance(r, list) and len(r) == 2):
            c.fail(f"input_ranges.{name}", r, "[min, max]")
        for v in r:
            c.number(f"input_ranges.{name}", v, max(lo, 0.0), hi)
        if r[0] > r[1]:
            c.fail(f"input_ranges.{name}", r, "min <= max")
    if meta["variables"] != list(VARIABLES):
        raise DataError("the model's variable list differs from biomotion.VARIABLES; it was "
                        "written for another skeleton", source)
    c.integer("n_samples", meta["n_samples"], MIN_SAMPLES, MAX_SAMPLES)
    c.integer("n_observations", meta["n_observations"], 1, MAX_OBSERVATIONS)
    c.number("total_variance", meta["total_variance"], 0, 1e300)
    # log(stride duration) at zero inputs: far outside +-50 no running model gets.
    c.number("duration_intercept", meta["duration_intercept"], -50, 50)
    c.number("duration_r2", meta["duration_r2"], -1, 1, nan=True)
    c.strings("anova_terms", meta["anova_terms"], _DIMENSIONS["t"], 64)
    if meta["parallel"] is not None:
        _check_parallel(c, meta["parallel"], v2)
    return meta


def _check_parallel(c: _Checker, pa: dict, v2: bool) -> None:
    """The parallel analysis's settings and count."""
    c.dict("parallel", pa, ("n_retained", "quantile", "n_iter", "method", "n_observations",
                            "n_variables", "random_state") + (("null",) if v2 else ()))
    if v2:
        c.choice("parallel.null", pa["null"], PA_NULLS)
    c.integer("parallel.n_retained", pa["n_retained"], 0, MAX_OBSERVATIONS)
    c.number("parallel.quantile", pa["quantile"], 0, 1, open_low=True, open_high=True)
    c.integer("parallel.n_iter", pa["n_iter"], 1, MAX_PA_ITERATIONS)
    c.choice("parallel.method", pa["method"], _PA_METHODS)
    c.integer("parallel.n_observations", pa["n_observations"], 1, MAX_OBSERVATIONS)
    c.integer("parallel.n_variables", pa["n_variables"], 1, MAX_SAMPLES * N_VARIABLES)
    c.integer("parallel.random_state", pa["random_state"], 0, MAX_SEED, none=True)




def _check_style(c: _Checker, block) -> None:
    """The style model's block: what it was estimated from."""
    c.dict("style", block, STYLE_KEYS)
    c.integer("style.n_runners", block["n_runners"], 0, MAX_OBSERVATIONS)
    c.integer("style.n_observations", block["n_observations"], 0, MAX_OBSERVATIONS)
    if not isinstance(block["shrinkage"], list) or len(block["shrinkage"]) != 2:
        c.fail("style.shrinkage", block["shrinkage"], "[runner, stride] intensities")
    for v in block["shrinkage"]:
        c.number("style.shrinkage", v, 0, 1)
    c.choice("style.source", block["source"], STYLE_SOURCES)


def style_arrays(gen) -> dict:
    """The style model's arrays in a model file (format 4)."""
    return {"style_runner_cov": gen.style_.runner_cov_,
            "style_stride_cov": gen.style_.stride_cov_, "style_loadings": gen.style_loadings_}


def style_meta(style) -> dict:
    """The style model's metadata block (format 4)."""
    return {"n_runners": style.n_runners_, "n_observations": style.n_observations_,
            "shrinkage": list(style.shrinkage_), "source": style.source_}


def style_from_file(arrays: dict, meta: dict):
    """(StyleModel, its PCs (s, P)) of a file; an empty one (``available`` False) before
    format 4."""
    from ._style import StyleModel

    if "style" not in meta:
        return (StyleModel.empty(f"none (model file format {meta['format_version']})"),
                np.zeros((0, arrays["V"].shape[1])))
    out = StyleModel()
    block = meta["style"]
    out._set(arrays["style_runner_cov"], arrays["style_stride_cov"], block["shrinkage"],
             block["n_runners"], block["n_observations"], block["source"])
    return out, arrays["style_loadings"]


def expected_arrays(meta: dict) -> dict[str, tuple]:
    """The arrays (name -> shape spec) a file with this metadata must hold."""
    out = {**ARRAYS, **(PARALLEL_ARRAYS if meta["parallel"] is not None else {})}
    if meta["format_version"] >= 2:
        out.update(ARRAYS_V2)
        out.update({f"gender_table_{c}": ("g",) for c in meta["gender_table_columns"]})
    if meta["format_version"] >= 3:
        out.update(ARRAYS_V3)
    if meta["format_version"] >= 4:
        out.update(ARRAYS_V4_STYLE)
    out.update(_strategy(meta).arrays)
    return out


def _strategy(meta: dict):
    """The step-5 strategy of a file (formats 1 and 2 are the paper's PLS)."""
    return REGRESSIONS[meta["parameters"].get("regression", "pls")]  # format 1-2: pls


def check_header(name: str, shape: tuple, dtype: np.dtype, spec: tuple, dims: dict,
                 source: str) -> int:
    """Check one array's header against its spec, binding dimensions; returns its bytes."""
    kinds = "b" if name == "observed" else "iu" if name == "n_pls_components" else "fiu"
    if dtype.hasobject or dtype.kind not in kinds or dtype.fields is not None:
        raise DataError(f"entry {name!r} has dtype {dtype}; expected "
                        f"{'booleans' if kinds == 'b' else 'numbers'} (a model file holds no "
                        "Python objects)", source)
    if len(shape) != len(spec):
        raise DataError(f"entry {name!r} has shape {shape}; expected {len(spec)} dimension(s)",
                        source)
    for size, want in zip(shape, spec):
        if isinstance(want, str) and want not in dims:
            if size > _DIMENSIONS[want]:
                raise DataError(f"entry {name!r} has shape {shape}: {size} is over the bound "
                                f"{_DIMENSIONS[want]} (docs/security.md)", source)
            dims[want] = size
        expected = dims[want] if isinstance(want, str) else want
        if size != expected:
            raise DataError(f"entry {name!r} has shape {shape}; expected "
                            f"{tuple(dims.get(w, w) for w in spec)}", source)
    return int(np.prod(shape, dtype=np.int64)) * dtype.itemsize


def check_values(arrays: dict, meta: dict, source: str) -> None:
    """Finite synthesis arrays, no infinities elsewhere, consistent counts."""
    for name, arr in arrays.items():
        if arr.dtype.kind == "b":
            continue
        bad = ~np.isfinite(arr) if name in _SYNTHESIS else np.isinf(arr)
        if bad.any():
            where = tuple(int(i) for i in np.argwhere(bad)[0])
            raise DataError(f"entry {name!r} holds {arr[where]!r} at {where}; expected finite "
                            "numbers: the file is damaged, refit and save it again", source)
    _check_factors(arrays, meta, source)
    _strategy(meta).check_file(arrays, meta, source)
    for name in ("style_runner_cov", "style_stride_cov"):
        if name in arrays:
            _check_covariance(name, arrays[name], source)
    if not arrays["observed"].any():
        raise DataError("entry 'observed' marks no variable as observed; expected at least one",
                        source)


def _check_factors(arrays: dict, meta: dict, source: str) -> None:
    """Every input the coefficients use is a listed factor (an unlisted one is ignored)."""
    for name in ("affine_coef", "quadratic_coef"):
        if name not in arrays:
            continue
        used = [f for f, row in zip(FACTORS, arrays[name]) if np.any(row != 0)]
        missing = [f for f in used if f not in meta["factors"]]
        if missing:
            raise DataError(f"entry 'factors' lists {meta['factors']} but {name!r} uses "
                            f"{', '.join(missing)} too; expected every input the model uses: "
                            "the file is damaged, refit and save it again", source)


def _check_covariance(name: str, S: np.ndarray, source: str) -> None:
    """A covariance matrix: symmetric and positive semi-definite (to rounding)."""
    scale = float(np.abs(S).max()) if S.size else 0.0
    tol = 1e-9 * max(scale, 1e-300)
    if S.size and (np.abs(S - S.T).max() > tol or np.linalg.eigvalsh(S).min() < -1e-7 * scale):
        raise DataError(f"entry {name!r} is not a covariance matrix (symmetric, positive "
                        "semi-definite): the file is damaged, refit and save it again", source)


def check_predictions(gen, source: str) -> None:
    """The stride durations the model predicts over its training range are plausible."""
    grid = box_grid(gen.input_ranges_)
    with np.errstate(over="ignore", invalid="ignore"):
        log_d = gen.duration_intercept_ + (grid * gen._kept_mask) @ gen.duration_coef_
        durations = np.exp(log_d)
        values = gen.synthesize(grid * gen._kept_mask).reshape(len(grid), -1)
    if not (np.isfinite(durations).all() and durations.min() >= MIN_STRIDE_S
            and durations.max() <= MAX_STRIDE_S):
        raise DataError(f"the model predicts strides of {np.nanmin(durations):.3g}-"
                        f"{np.nanmax(durations):.3g} s over its training inputs (duration_"
                        f"intercept {gen.duration_intercept_:g}); expected {MIN_STRIDE_S:g}-"
                        f"{MAX_STRIDE_S:g} s: the file is damaged, refit it", source)
    if not np.isfinite(values).all() or np.abs(values).max() > 1e5:
        raise DataError("the model synthesises non-finite or absurd values (beyond 1e5 deg "
                        "or m) over its training inputs; the file is damaged, refit it", source)
