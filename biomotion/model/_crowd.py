"""A crowd: sampled individuals with drawn inputs, their table and their files.

``biomotion crowd`` and the app's crowd both go through here: the runners'
inputs drawn uniformly in ranges (:func:`crowd_inputs`), one sampled
individual each (``gen.sample(table, seed=s)``: runner ``i`` is ``Style(s, i)``),
a table of who each one is (:func:`crowd_table`) and the BVH files with it
in one zip archive (:func:`crowd_zip`).
"""

from __future__ import annotations

import io
import zipfile

import numpy as np
import pandas as pd

__all__ = ["crowd_inputs", "crowd_table", "crowd_zip"]

#: What a crowd's table holds per runner.
CROWD_COLUMNS = ("runner", "file", "seed", "individual", "age", "sex", "height_m",
                 "weight_kg", "bmi", "speed_m_s", "stride_duration_s", "rom_scale")


def _span(value, training, default) -> tuple[float, float]:
    """``value`` (a number or (low, high)), else the training range, else ``default``."""
    if value is not None:
        return (float(value), float(value)) if np.ndim(value) == 0 else \
            (float(value[0]), float(value[1]))
    return tuple(training) if training is not None else default


def crowd_inputs(gen, n: int, seed: int, *, speed=None, height=None, weight=None, age=None,
                 sex: str = "mixed") -> pd.DataFrame:
    """The runners' inputs, drawn uniformly in ranges: a table of ``n`` rows.

    Parameters
    ----------
    gen : BioMotionGenerator
        Fitted; a range left out is its training range (``input_ranges_``).
    n, seed : int
        Runners, and the seed (drawn from ``SeedSequence(seed, spawn_key=(1,))``,
        apart from the styles' draws).
    speed, height, weight, age : float or (low, high), optional
        Without ``weight`` the BMI is drawn from the training BMI range and the
        weight follows from the height (a plausible build at any height).
    sex : {"mixed", "F", "M"}
        Each runner a woman or a man at random, or all the same.
    """
    if sex not in ("mixed", "F", "M"):
        raise ValueError(f"sex={sex!r}; expected 'mixed', 'F' or 'M'")
    ranges = gen.input_ranges_
    rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(1,)))

    def draw(span):
        return rng.uniform(span[0], span[1], n) if span[1] > span[0] else np.full(n, span[0])

    table = pd.DataFrame({
        "speed_m_s": draw(_span(speed, ranges.get("speed_m_s"), (3.0, 4.5))),
        "height_m": draw(_span(height, ranges.get("height_m"), (1.6, 1.9)))})
    table["weight_kg"] = (draw(_span(weight, None, None)) if weight is not None else
                          draw(_span(None, ranges.get("bmi"), (20.0, 24.0)))
                          * table["height_m"] ** 2)
    if age is not None or "age" in gen.factors_:
        table["age"] = draw(_span(age, ranges.get("age"), (30.0, 30.0)))
    table["sex"] = (np.where(rng.random(n) < 0.5, "F", "M") if sex == "mixed"
                    else np.full(n, sex))
    return table


def file_names(n: int) -> list[str]:
    """``runner_001.bvh`` ... (at least three digits, as many as ``n`` needs)."""
    width = max(3, len(str(n)))
    return [f"runner_{i + 1:0{width}d}.bvh" for i in range(n)]


def crowd_table(cycles) -> pd.DataFrame:
    """Who each sampled runner is: :data:`CROWD_COLUMNS`, one row per cycle."""
    rows = [{"runner": i + 1, "file": name, "seed": c.style.seed, "individual": c.style.index,
             **c.inputs, "stride_duration_s": c.stride_duration_s, "rom_scale": c.rom_scale}
            for i, (c, name) in enumerate(zip(cycles, file_names(len(cycles))))]
    return pd.DataFrame(rows, columns=list(CROWD_COLUMNS))


def crowd_zip(cycles, n_cycles: int = 4, fps: float = 120.0) -> bytes:
    """A zip archive of one BVH per runner (``n_cycles`` looped cycles) and crowd.csv."""
    from ..core._csv import csv_text
    from ..io._bvh import bvh_string

    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        for cycle, name in zip(cycles, file_names(len(cycles))):
            archive.writestr(name, bvh_string(cycle.to_motion(n_cycles=n_cycles, fps=fps)))
        archive.writestr("crowd.csv", csv_text(crowd_table(cycles)))
    return buffer.getvalue()
