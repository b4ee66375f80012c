"""ValidationResults on disk: one ``.npz`` of plain arrays and a JSON member, never pickle.

A validation takes seconds to minutes and its result is the same for everyone who
asks with the same data and settings; the app keeps the bundled cohorts' runs in
the data cache (``biomotion cache --warm`` fills it) and reads them back here.

The file holds every field of :class:`ValidationResults` exactly: numeric and
boolean table columns and the prediction arrays as arrays (bit for bit), text
columns and the small fields in the JSON member ``meta``.  It is written
atomically (a temporary file renamed over the target), so a reader never sees
half a file, and several server processes may share the folder.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from ..core._atomic import atomic_write
from ._results import ValidationResults

__all__ = ["save_validation", "load_validation"]

#: Version of the layout; a file of another version is refused (and recomputed by callers).
FORMAT = 1
_FRAMES = ("per_observation", "per_curve", "duration", "band_coverage")
_ARRAYS = ("predictions", "samples")


def _encode_frame(name: str, df: pd.DataFrame, arrays: dict) -> dict:
    """Columns of ``df``: numeric and boolean ones into ``arrays``, the others as JSON."""
    columns = []
    for j, col in enumerate(df.columns):
        values = df[col]
        if values.dtype.kind in "biuf":
            arrays[f"{name}__{j}"] = values.to_numpy()
            columns.append({"name": col, "array": True})
        else:
            cells = [None if v is None or (isinstance(v, float) and np.isnan(v)) else
                     (v.item() if isinstance(v, np.generic) else v) for v in values]
            columns.append({"name": col, "array": False, "values": cells,
                            "dtype": str(values.dtype)})
    return {"columns": columns, "rows": len(df)}


def _decode_frame(name: str, spec: dict, arrays) -> pd.DataFrame:
    data = {}
    for j, col in enumerate(spec["columns"]):
        if col["array"]:
            data[col["name"]] = arrays[f"{name}__{j}"]
        else:
            values = [np.nan if v is None else v for v in col["values"]]
            data[col["name"]] = pd.Series(values, dtype=col["dtype"]
                                          if col["dtype"] != "object" else object)
    return pd.DataFrame(data, index=pd.RangeIndex(spec["rows"]))


def save_validation(results: ValidationResults, path) -> Path:
    """Write ``results`` to ``path`` (``.npz``) atomically; returns the path."""
    path = Path(path)
    arrays: dict[str, np.ndarray] = {}
    meta = {"format": FORMAT, "protocol": results.protocol, "n_folds": int(results.n_folds),
            "excluded": dict(results.excluded), "notes": list(results.notes),
            "n_subjects": int(results.n_subjects), "moving_sd_deg": float(results.moving_sd_deg),
            "flat_variables": list(results.flat_variables), "models": list(results.models),
            "labels": dict(results.labels), "baselines": list(results.baselines),
            "seconds": {k: float(v) for k, v in results.seconds.items()},
            "n_fold_arrays": len(results.folds)}
    for name in _FRAMES:
        meta[name] = _encode_frame(name, getattr(results, name), arrays)
    for name in _ARRAYS:
        mapping = getattr(results, name)
        meta[name] = list(mapping)
        for j, values in enumerate(mapping.values()):
            arrays[f"{name}__{j}"] = np.asarray(values)
    for j, fold in enumerate(results.folds):
        arrays[f"fold__{j}"] = np.asarray(fold)
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode("utf-8"), dtype=np.uint8)
    with atomic_write(path, "wb") as handle:
        np.savez(handle, **arrays)
    return path


def load_validation(path) -> ValidationResults:
    """The :class:`ValidationResults` that :func:`save_validation` wrote.

    Raises
    ------
    ValueError
        Not such a file, or one of another format version.
    """
    path = Path(path)
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    try:
        meta = json.loads(arrays["meta"].tobytes().decode("utf-8"))
    except (KeyError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path.name}: not a stored validation ({exc})") from None
    if meta.get("format") != FORMAT:
        raise ValueError(f"{path.name}: stored validation format {meta.get('format')!r}; "
                         f"expected {FORMAT}")
    frames = {name: _decode_frame(name, meta[name], arrays) for name in _FRAMES}
    mappings = {name: {m: arrays[f"{name}__{j}"] for j, m in enumerate(meta[name])}
                for name in _ARRAYS}
    return ValidationResults(
        protocol=meta["protocol"], n_folds=meta["n_folds"], excluded=meta["excluded"],
        folds=tuple(arrays[f"fold__{j}"] for j in range(meta["n_fold_arrays"])),
        notes=tuple(meta["notes"]), n_subjects=meta["n_subjects"],
        moving_sd_deg=meta["moving_sd_deg"], flat_variables=tuple(meta["flat_variables"]),
        models=tuple(meta["models"]), labels=meta["labels"],
        baselines=tuple(meta["baselines"]), seconds=meta["seconds"], **frames, **mappings)
