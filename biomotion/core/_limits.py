"""Bounds on every size a user controls (docs/security.md lists them).

A number from a command line, a table or a model file that sets how much is
computed or allocated is checked against these bounds before anything is
computed, so a typo or a hostile file ends in a clear error rather than in
memory exhaustion or a run that never ends.  The bounds are generous for real
use (the paper: 50 samples, 1000 parallel-analysis iterations, 18 runners,
120 Hz).
"""

from __future__ import annotations

import math

__all__ = ["LIMITS"]

#: Written motions: frame rate (Hz) of ``generate`` and ``Cycle.to_motion``.
MIN_FPS, MAX_FPS = 10.0, 1000.0
#: Looped cycles of one written motion.
MAX_CYCLES = 1000
#: Frames of one written motion (about 69 min at 120 Hz; 300 MB of BVH text).
MAX_FRAMES = 500_000
#: Frames of one trial that is read (BVH, .mot): about 14 min at 120 Hz; checked from the
#: header and while the frame lines are read, before any array is made.
MAX_READ_FRAMES = 100_000
#: Rows of one cohort table (a lab's cohort has hundreds; counted while the CSV is read).
MAX_COHORT_ROWS = 10_000
#: Members of an uploaded zip, and bytes of its central directory, both read from the
#: end-of-central-directory record before the directory is parsed.
MAX_ZIP_MEMBERS = 5000
MAX_ZIP_DIRECTORY_BYTES = 4 * 2**20
#: Server CPU seconds steps 1-3 of one uploaded cohort may take in the app, and the
#: estimated server CPU one click may ask for (an on-request validation beyond it is refused
#: with its estimate and the command that runs it offline).
MAX_UPLOAD_CPU_S = MAX_REQUEST_CPU_S = 60.0
#: Samples per normalised stride (N).
MIN_SAMPLES, MAX_SAMPLES = 4, 1000
#: Horn's parallel-analysis iterations.
MAX_PA_ITERATIONS = 20_000
#: Runners of a simulated lab.
MAX_RUNNERS = 200
#: Random seeds (numpy accepts any non-negative integer; 32 bits is plenty).
MAX_SEED = 2**32 - 1
#: Sampled individuals of one ``BioMotionGenerator.sample`` call (10,000 cycles of 50 x 72:
#: 288 MB).
MAX_INDIVIDUALS = 10_000
#: Runners of one crowd written by ``biomotion crowd`` (one BVH file each).
MAX_CROWD = 1000
#: Principal components and observations a model file may declare.
MAX_COMPONENTS = 2000
MAX_OBSERVATIONS = 1_000_000
#: Cohorts a pooled model may hold.
MAX_COHORTS = 16
#: Bytes of all the arrays of a model file, from their headers (before reading).
MAX_MODEL_BYTES = 1 << 30
#: Characters of a model file's JSON metadata.
MAX_META_CHARS = 1 << 22
#: Bytes of one CSV or text table read (cohort, observations, angle table).
MAX_TABLE_BYTES = 1 << 30
#: Largest |value| of a motion or stride variable (deg or m): beyond it the numbers are not motion.
MAX_ABS_VALUE = 1e6
#: The app's quiz tally (biomotion_app/_class_tally.py): class codes one server keeps, and
#: guesses counted per code (a class of 40 playing 250 rounds each).
MAX_CLASS_CODES = 64
MAX_CLASS_GUESSES = 10_000
#: The app's worker pool (biomotion_app/_work_pool.py): computations waiting in all (a class of
#: 60, each with one), and waiting or running per session (a page asks for one at a time).
MAX_JOBS_WAITING = 64
MAX_JOBS_PER_SESSION = 4
#: Plausible stride durations (s) a model may predict (a sprint ~0.5 s, a jog ~0.8 s).
MIN_STRIDE_S, MAX_STRIDE_S = 0.2, 3.0

#: name -> (low, high, unit, what it bounds): the table of docs/security.md.
LIMITS: dict[str, tuple[float, float, str, str]] = {
    "fps": (MIN_FPS, MAX_FPS, "Hz", "frame rate of a written motion (generate --fps)"),
    "cycles": (1, MAX_CYCLES, "cycles", "looped cycles of a written motion (generate --cycles)"),
    "frames": (1, MAX_FRAMES, "frames", "frames of one written motion (cycles x stride x fps)"),
    "read_frames": (1, MAX_READ_FRAMES, "frames", "frames of one trial read (BVH Frames: "
                    "line and frame lines, .mot rows)"),
    "cohort_rows": (1, MAX_COHORT_ROWS, "rows", "rows of one cohort table (each file once; "
                    "a static_file named by several rows is read once)"),
    "zip_members": (0, MAX_ZIP_MEMBERS, "members", "members of an uploaded zip (app), from "
                    "its end-of-central-directory record"),
    "zip_directory_bytes": (0, MAX_ZIP_DIRECTORY_BYTES, "bytes", "central directory of an "
                            "uploaded zip (app), from its end-of-central-directory record"),
    "upload_cpu_s": (0, MAX_UPLOAD_CPU_S, "s", "server CPU time of steps 1-3 of one uploaded "
                     "cohort (app)"),
    "request_cpu_s": (0, MAX_REQUEST_CPU_S, "s", "estimated server CPU time of one click in "
                      "the app (an on-request validation)"),
    "jobs_waiting": (0, MAX_JOBS_WAITING, "jobs", "computations waiting for the app's worker "
                     "processes (more: the server says it is busy)"),
    "jobs_per_session": (1, MAX_JOBS_PER_SESSION, "jobs", "computations of one app session "
                         "waiting or running"),
    "samples": (MIN_SAMPLES, MAX_SAMPLES, "samples", "samples per normalised stride "
                "(cycles --samples; an observations table's variable@sample columns)"),
    "pa_iterations": (1, MAX_PA_ITERATIONS, "iterations",
                      "parallel-analysis iterations (fit/validate --pa-iterations)"),
    "runners": (1, MAX_RUNNERS, "runners", "runners of a simulated lab (simulate --runners)"),
    "seed": (0, MAX_SEED, "", "random seed (--seed)"),
    "individuals": (1, MAX_INDIVIDUALS, "individuals",
                    "sampled individuals of one call (gen.sample n=)"),
    "crowd": (1, MAX_CROWD, "runners", "runners of a crowd (crowd --n)"),
    "components": (0, MAX_COMPONENTS, "PCs", "principal components a model file declares"),
    "observations": (1, MAX_OBSERVATIONS, "observations", "observations a model file declares"),
    "cohorts": (1, MAX_COHORTS, "cohorts", "cohorts a pooled model file declares"),
    "model_bytes": (0, MAX_MODEL_BYTES, "bytes", "arrays of a model file, from their npz headers"),
    "meta_chars": (0, MAX_META_CHARS, "characters", "a model file's JSON metadata"),
    "table_bytes": (0, MAX_TABLE_BYTES, "bytes", "one CSV/text table read"),
    "stride_s": (MIN_STRIDE_S, MAX_STRIDE_S, "s", "stride duration a model predicts"),
    "class_codes": (1, MAX_CLASS_CODES, "codes", "class codes the app's quiz tally keeps "
                    "(the least recently used is dropped)"),
    "class_guesses": (1, MAX_CLASS_GUESSES, "guesses", "quiz guesses counted per class code"),
    "abs_value": (0, MAX_ABS_VALUE, "deg or m", "|value| of a motion, stride or observation "
                  "variable"),
}


def check_limit(name: str, value, what: str | None = None) -> float:
    """``value`` if it lies inside :data:`LIMITS[name] <LIMITS>`, else a ValueError.

    Parameters
    ----------
    name : str
        A key of :data:`LIMITS`.
    value : float
    what : str, optional
        How the value is named in the message (default: ``name``), e.g. ``"--fps"``.

    Raises
    ------
    ValueError
        Naming ``what``, the value and the bounds (also for NaN and infinities).
    """
    low, high, unit, _ = LIMITS[name]
    try:
        x = float(value)
    except (TypeError, ValueError):
        x = math.nan
    if not (math.isfinite(x) and low <= x <= high):
        raise ValueError(f"{what or name} {value!r} is outside {low:g}-{high:g} {unit}".rstrip()
                         + " (the bound is in docs/security.md)")
    return value
