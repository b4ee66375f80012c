"""The model's inputs as numbers: one sex coder and one design matrix.

Every place where a runner's description becomes model inputs (a cohort
table, an observations table, the generator, the mixed model, validation and
its baselines, the command line and the app) goes through this module, so
they accept and reject the same spellings and use the same column order.

**Sex.**  ``"M"`` / ``"F"``, ``"male"`` / ``"female"`` or ``"man"`` /
``"woman"``, in any case and with surrounding spaces, and the numbers 0 (man)
and 1 (woman) given as numbers (a text ``"1"`` is not a sex).  Unknown is
``None``, NaN or an empty text.

**Design matrix.**  Columns :data:`INPUT_COLUMNS`: ``age, height_m,
weight_kg, speed_m_s, gender`` (gender 0 = man, 1 = woman, the paper's eq. 5);
unknown or non-numeric values are NaN.
"""

from __future__ import annotations

import math
import numbers

import numpy as np
import pandas as pd

__all__ = ["INPUT_COLUMNS", "SEX_SPELLINGS", "sex_label", "gender_codes", "design_matrix"]

#: The model inputs in the column order of every design matrix (gender: 0 = man, 1 = woman).
INPUT_COLUMNS: tuple[str, ...] = ("age", "height_m", "weight_kg", "speed_m_s", "gender")
#: Accepted spellings of sex (compared after ``strip().lower()``) and their label.
SEX_SPELLINGS: dict[str, str] = {"m": "M", "male": "M", "man": "M",
                                 "f": "F", "female": "F", "woman": "F"}
#: What an error about sex says was expected.
SEX_EXPECTED = "'M' or 'F' (also male/female, man/woman, any case; or 0 = man, 1 = woman)"


def _unknown(value) -> bool:
    if value is None:
        return True
    if isinstance(value, str):
        return not value.strip()
    try:
        return bool(pd.isna(value))
    except (TypeError, ValueError):  # a list or another container: not a sex either
        return False


def sex_label(value) -> str | None:
    """``"M"`` or ``"F"`` for an accepted spelling, ``None`` when unknown.

    Raises
    ------
    ValueError
        Any other value (the message names it and the accepted spellings).
    """
    if _unknown(value):
        return None
    if isinstance(value, str):
        label = SEX_SPELLINGS.get(value.strip().lower())
    elif isinstance(value, (numbers.Number, np.bool_)) and not isinstance(value, complex):
        label = {0.0: "M", 1.0: "F"}.get(float(value))
    else:
        label = None
    if label is None:
        raise ValueError(f"sex={value!r}; expected {SEX_EXPECTED}")
    return label


def gender_codes(values, source: str = "sex") -> np.ndarray:
    """Sex values -> gender codes 0 (man) / 1 (woman), NaN when unknown.

    Parameters
    ----------
    values : scalar or array_like
    source : str
        The input's name in the error message.

    Returns
    -------
    ndarray of float, shape (m,)

    Raises
    ------
    ValueError
        A value that is no accepted spelling, naming it and its row.
    """
    cells = np.atleast_1d(np.asarray(values, dtype=object))
    out = np.empty(len(cells))
    for i, v in enumerate(cells):
        try:
            label = sex_label(v)
        except ValueError:
            where = f" (row {i})" if len(cells) > 1 else ""
            raise ValueError(f"{source}={v!r}{where}; expected {SEX_EXPECTED}") from None
        out[i] = math.nan if label is None else float(label == "F")
    return out


def design_matrix(meta) -> np.ndarray:
    """The inputs (m, 5) of :data:`INPUT_COLUMNS` from a table of runners' descriptions.

    Parameters
    ----------
    meta : DataFrame or mapping of str to array_like
        ``age``, ``height_m``, ``weight_kg``, ``speed_m_s`` and ``sex`` (or a
        numeric ``gender`` column); missing columns give NaN.

    Returns
    -------
    ndarray, shape (m, 5)
        Unknown or non-numeric values are NaN; unknown sex is NaN.

    Raises
    ------
    ValueError
        A sex that is no accepted spelling (see :func:`gender_codes`).
    """
    frame = meta if isinstance(meta, pd.DataFrame) else pd.DataFrame(dict(meta))
    out = np.full((len(frame), len(INPUT_COLUMNS)), np.nan)
    for j, name in enumerate(INPUT_COLUMNS[:4]):
        if name in frame:
            out[:, j] = pd.to_numeric(frame[name], errors="coerce").to_numpy(dtype=float)
    if "gender" in frame:
        out[:, 4] = pd.to_numeric(frame["gender"], errors="coerce").to_numpy(dtype=float)
    elif "sex" in frame:
        out[:, 4] = gender_codes(frame["sex"].to_numpy(dtype=object))
    return out
