"""Sampled individuals from a fitted generator: its style model applied to its map.

:class:`~biomotion.model._style.StyleModel` (``gen.style_``) says how runners deviate
from the conditional mean, in a space of PCs; here it meets the generator: the style
space is chosen at fit (:func:`fit_style`), a :class:`Style` becomes a deviation of the
cycle (:func:`style_offset`), a batch of styled cycles goes through the range-of-motion
policy (:func:`styled`), and :func:`sample_individuals` is ``gen.sample``.  Nothing here
writes onto a fitted generator but :func:`fit_style` and :func:`set_style` (its fit and
its file).
"""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd

from ..core._design import sex_label
from ..core._skeleton import N_VARIABLES, VARIABLES
from ._cycle import Cycle
from ._pca import MotionPCA
from ._rom import RangeOfMotionWarning
from ._style import MAX_STYLE_COMPONENTS, Style, StyleModel, style_deviations, styles

__all__: list[str] = []


# ---------------------------------------------------------------------------- fit

def fit_style(gen, step5, data, obs, design: np.ndarray, full, k: int, fitted: bool = True
              ) -> None:
    """Fit the generator's style model in its style space (or an empty one: ``fitted=False``,
    a validation fold that samples nobody skips the refits without each runner)."""
    if not fitted:
        set_style(gen, StyleModel.empty("none (fitted without one)"),
                  np.zeros((0, gen.pca_.mean_.size)))
        return
    space = style_space(gen, full, k)
    set_style(gen, StyleModel().fit(*style_deviations(step5, data, obs, design, gen.factors_,
                                                      space)), space.loadings_)


def style_space(gen, full, k: int) -> MotionPCA:
    """The PCs the style model lives in: the retained ones, or more (``style_components``)."""
    choice = gen.style_components
    if choice == "retained":
        return gen.pca_
    s = min(full.rank, MAX_STYLE_COMPONENTS) if choice == "all" else int(choice)
    if not k <= s <= full.rank:
        raise ValueError(f"style_components={choice!r}; expected 'retained', 'all' or "
                         f"{k} (the retained PCs) to {full.rank} components")
    return gen.pca_ if s == k else MotionPCA(n_components=s, scale=gen.pca_.scale)._finish(
        full, s)


def set_style(gen, style: StyleModel, loadings: np.ndarray) -> None:
    """The style model and its PCs (rows, data units) on the generator: deviations as
    cycles are ``[z_u, z_e] @ gen._style_basis`` (at fit and when a model file is read)."""
    gen.style_ = style
    gen.style_loadings_ = loadings
    Lu, Le = style._factors
    gen._style_basis = np.vstack([Lu @ loadings, Le @ loadings])  # (2s, N * 72)


# ---------------------------------------------------------------------------- synthesis

def check_styles(gen, given, m: int) -> list[Style]:
    """One :class:`Style` per input row, and a generator that can sample."""
    given = list(given)
    if len(given) != m:
        raise ValueError(f"{len(given)} styles for {m} input rows; expected one Style per row")
    bad = next((s for s in given if not isinstance(s, Style)), None)
    if bad is not None:
        raise TypeError(f"style {bad!r} is a {type(bad).__name__}; expected a "
                        "biomotion.Style (e.g. Style(seed, index))")
    if not gen.style_.available:
        why = ("it was fitted or read without a style model (a model file of format 3 "
               "or older: refit and save it)" if gen.style_.source_.startswith("none")
               else "its cohort has fewer than two runners or no retained PC")
        raise ValueError(f"this model cannot sample individuals: {why}")
    return given


def style_offset(gen, style: Style) -> np.ndarray:
    """One style's deviation from the conditional mean, a flat cycle (N * 72,)."""
    check_styles(gen, [style], 1)
    return np.hstack(gen.style_.normals([style]))[0] @ gen._style_basis


def styled(gen, X: np.ndarray, given, range_of_motion: bool = True):
    """Sampled individuals' cycles (m, N, 72) for checked designs ``X``, their conditional
    means, and the range-of-motion policy's (scale, binding variable) per row."""
    given = check_styles(gen, given, len(X))
    mean = gen.synthesize(X).reshape(len(X), -1)
    flat = mean + np.hstack(gen.style_.normals(given)) @ gen._style_basis
    limits = [(1.0, "")] * len(X)
    if range_of_motion:
        w0 = gen.pca_.mean_.ravel()
        limits = []
        for row in flat:
            s, j = gen._rom.limit(row, w0)
            limits.append((s, "" if j < 0 else VARIABLES[j % N_VARIABLES]))
        if any(s < 1 for s, _ in limits):
            mean = gen.limit_range_of_motion(mean.reshape(len(X), gen.n_samples_, -1)
                                             )[0].reshape(len(X), -1)
    shape = (len(X), gen.n_samples_, N_VARIABLES)
    return flat.reshape(shape), mean.reshape(shape), limits


def sample_individuals(gen, inputs, n: int | None, seed: int, cohort: str | None
                       ) -> list[Cycle]:
    """``gen.sample`` (see :meth:`BioMotionGenerator.sample`)."""
    table = _input_table(inputs)
    m = len(table)
    count = m if n is None else n
    individuals = styles(count, seed)
    if m not in (1, count):
        raise ValueError(f"n={n!r} individuals for {m} input rows; expected n equal to "
                         "the rows, or one runner's inputs")
    table = table.iloc[np.zeros(count, int)].reset_index(drop=True) if m == 1 else table
    X = gen.design(table)
    values, means, limits = styled(gen, X, individuals)
    offset = gen._offset(cohort)
    durations = np.exp(gen.duration_intercept_ + X @ gen.duration_coef_)
    band = gen.band(cohort)
    widths = {} if band is None else {"band": band.half_width.copy(), "band_level": band.level,
                                      "curve_band": band.curve_half_width}
    observed = gen.observed_.copy()
    out = [Cycle(values=values[i] + offset, stride_duration_s=float(durations[i]),
                 inputs=described, observed=observed, contact=gen.contact_.predict(X[i]),
                 rom_scale=limits[i][0], rom_limited_by=limits[i][1], style=style,
                 mean_values=means[i] + offset, **widths)
           for i, (style, described) in enumerate(zip(individuals, _described(table)))]
    shrunk = sum(s < 1 for s, _ in limits)
    if shrunk:
        warnings.warn(f"{shrunk} of {count} sampled individuals left the range of motion "
                      "and were shrunk towards the mean cycle (their rom_scale and "
                      "rom_limited_by say how far)", RangeOfMotionWarning, stacklevel=3)
    return out


def _input_table(inputs) -> pd.DataFrame:
    """One runner's inputs (a dict of scalars) or a table, as a DataFrame of rows."""
    if isinstance(inputs, pd.DataFrame):
        table = inputs.reset_index(drop=True)
    elif isinstance(inputs, dict):
        lengths = {np.size(v) for v in inputs.values() if v is not None}
        if lengths <= {1}:
            table = pd.DataFrame({k: [v] for k, v in inputs.items() if v is not None})
        else:
            table = pd.DataFrame({k: np.broadcast_to(np.asarray(v, dtype=object),
                                                     (max(lengths),))
                                  for k, v in inputs.items() if v is not None})
    else:
        raise TypeError(f"inputs is a {type(inputs).__name__}; expected a dict (one runner's "
                        "age, sex, height_m, weight_kg or bmi, speed_m_s) or a DataFrame")
    if table.empty:
        raise ValueError("inputs have no rows; expected one runner's inputs or a table")
    return table


def _described(table: pd.DataFrame) -> list[dict]:
    """Each row's inputs as ``Cycle.inputs`` (age, sex, height_m, weight_kg, bmi, speed_m_s)."""
    h = table["height_m"].to_numpy(float)
    w = (table["weight_kg"].to_numpy(float) if "weight_kg" in table
         else table["bmi"].to_numpy(float) * h**2)
    ages = (pd.to_numeric(table["age"], errors="coerce").to_numpy(float) if "age" in table
            else np.full(len(table), np.nan))
    sex = table.get("sex", table.get("gender"))
    labels = [None] * len(table) if sex is None else [sex_label(v) for v in sex]
    return [{"age": None if not np.isfinite(a) else float(a), "sex": label or "M",
             "height_m": float(hh), "weight_kg": float(ww), "bmi": float(ww / hh**2),
             "speed_m_s": float(v)}
            for a, label, hh, ww, v in zip(ages, labels, h, w,
                                           table["speed_m_s"].to_numpy(float))]
