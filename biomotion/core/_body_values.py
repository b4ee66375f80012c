"""Plausible values of a runner's metadata, with a hint when the unit looks wrong.

One table for every place a person's age, height, weight or speed comes in: a
cohort CSV, an observations table and the command line's ``--height``,
``--weight``, ``--age`` and ``--speed``.
"""

from __future__ import annotations

__all__: list[str] = []


def value_problem(column: str, x: float) -> str | None:
    """What a finite value of ``column`` should be instead, or None when plausible.

    ``column`` is one of ``age`` (years), ``height_m``, ``weight_kg``,
    ``speed_m_s``, ``bmi``, ``stride_duration_s`` or a contact column
    (``toe_off_phase``, ``left_strike_phase``, ``left_toe_off_phase``,
    ``contact_time_s``); other names are not checked.
    """
    if column == "height_m":
        if 100 <= x <= 250:
            return "metres; this looks like centimetres: give metres, e.g. 1.75"
        if 1000 <= x <= 2500:
            return "metres; this looks like millimetres: give metres, e.g. 1.75"
        if not 0.5 <= x <= 2.5:
            return "a body height of 0.5-2.5 m"
    elif column == "weight_kg":
        if 20_000 <= x <= 300_000:
            return "kilograms; this looks like grams: give kilograms, e.g. 70"
        if not 20 <= x <= 300:
            return "a body mass of 20-300 kg"
    elif column == "bmi":
        if not 8 <= x <= 80:
            return "a body-mass index of 8-80 kg/m^2"
    elif column == "age":
        if not 3 <= x <= 110:
            return "an age of 3-110 years"
    elif column == "speed_m_s":
        if 12 < x <= 45:
            return "m/s in (0, 12]; this looks like km/h: divide by 3.6"
        if not 0 < x <= 12:
            return "a running speed in (0, 12] m/s"
    elif column in ("toe_off_phase", "left_strike_phase", "left_toe_off_phase"):
        if not 0 <= x <= 2:
            return "a fraction of the stride in [0, 2]"
    elif column == "contact_time_s":
        if not 0 < x <= 3:
            return "a foot contact time in (0, 3] s"
    elif column == "stride_duration_s":
        if 200 <= x <= 3000:
            return "seconds; this looks like milliseconds: divide by 1000"
        if not 0.2 <= x <= 3.0:
            return "a stride duration of 0.2-3 s"
    return None
