"""Latency of the Streamlit app, server side (not a timed test).

Measures, with ``streamlit.testing.v1.AppTest`` driving the real ``app.py``:

1. **rerun latency** after a slider move on the Generator and PCA explorer
   pages, with the default cohort and model warm in the caches: the time the
   script thread spends on the rerun (``ScriptRunner._run_script``, which
   includes building and serialising every element, but not AppTest's own
   bookkeeping or the browser's drawing).  The sliders sit in
   ``st.fragment`` sections, so a move reruns that section, as a browser
   session does (AppTest >= 1.68 reruns fragments the same way); the full
   page rerun (any other widget, or a page switch) is reported beside it;
2. **first page load with a cold cache**: a fresh Python process (empty
   Streamlit caches) runs the first page (Data) once.  The simulated lab's
   strides come from the committed bundle (``data/simulated-lab/bundle``), so
   the first page needs no simulation; run with ``BIOMOTION_CACHE`` set to an
   empty folder to measure a fresh machine.

Targets (issue 5): rerun p95 <= 100 ms, cold first load <= 5 s.

    python benchmarks/bench_app.py [--moves 40] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from report import emit_json

ROOT = Path(__file__).resolve().parents[1]
# AppTest runs app.py by its path and, as `streamlit run` does, puts its folder on sys.path,
# so the app's pages (biomotion_app/, not installed) are found beside it.
APP = ROOT / "app.py"

# (page file, slider key, values cycled through)
SLIDERS = {
    "generator": [("gen_height_m", (1.60, 1.70, 1.80, 1.75)),
                  ("gen_speed_m_s", (2.5, 3.0, 3.5, 4.0))],
    "pca": [("pca_s0", (1.0, -1.0, 2.0, 0.5)), ("pca_s1", (0.5, -2.0, 1.5, 0.0))],
}
#: Cases measured: (label, page, radio choices set first).  The Generator page also with a
#: sampled individual instead of the average runner (issue 21).
CASES = (("generator", "generator", {}),
         ("generator, an individual", "generator", {"gen_who": "individual"}),
         ("pca", "pca", {}))
TARGET_RERUN_MS = 100.0
TARGET_COLD_S = 5.0


def _timed_script_runs() -> list[float]:
    """Patch ScriptRunner so every script run's duration (s) is appended to a list."""
    from streamlit.runtime.scriptrunner import script_runner

    durations: list[float] = []
    original = script_runner.ScriptRunner._run_script

    def timed(self, *args, **kwargs):
        start = time.perf_counter()
        try:
            return original(self, *args, **kwargs)
        finally:
            durations.append(time.perf_counter() - start)

    script_runner.ScriptRunner._run_script = timed
    return durations


def rerun_latency(moves: int) -> dict:
    from streamlit.testing.v1 import AppTest

    durations = _timed_script_runs()
    at = AppTest.from_file(str(APP), default_timeout=900)
    at.run()
    out = {}
    for label, page, radios in CASES:
        sliders = SLIDERS[page]
        at.switch_page(f"biomotion_app/{page}.py").run()
        for key, value in radios.items():
            at.radio(key=key).set_value(value).run()
        assert not at.exception, [e.value for e in at.exception]
        for key, values in sliders:  # warm every figure path once
            at.slider(key=key).set_value(values[0]).run()
        durations.clear()
        walls = []
        for i in range(moves):
            key, values = sliders[i % len(sliders)]
            start = time.perf_counter()
            at.slider(key=key).set_value(values[(i // len(sliders)) % len(values)]).run()
            walls.append(time.perf_counter() - start)
            if at.exception or at.error:
                raise RuntimeError(f"{page}: {[e.value for e in [*at.exception, *at.error]]}")
        ms = 1000 * np.array(durations)
        durations.clear()
        for _ in range(max(5, moves // 4)):  # no widget change: the whole page reruns
            at.run()
        full = 1000 * np.array(durations)
        out[label] = {"moves": moves, "median_ms": float(np.median(ms)),
                     "p95_ms": float(np.percentile(ms, 95)), "max_ms": float(ms.max()),
                     "apptest_wall_median_ms": float(1000 * np.median(walls)),
                     "full_page_rerun_median_ms": float(np.median(full)),
                     "full_page_rerun_p95_ms": float(np.percentile(full, 95))}
    return out


def _cold_child() -> None:
    """Child process: one cold run of the first page; prints JSON."""
    from streamlit.testing.v1 import AppTest

    durations = _timed_script_runs()
    at = AppTest.from_file(str(APP), default_timeout=900)
    start = time.perf_counter()
    at.run()
    wall = time.perf_counter() - start
    print(json.dumps({"script_s": durations[-1], "wall_s": wall,
                      "errors": [e.value for e in [*at.exception, *at.error]]}))


def cold_first_load() -> dict:
    import biomotion as bm

    start = time.perf_counter()
    bm.load_observations("simulated-lab")  # disk caches (generated once per machine)
    prepare = time.perf_counter() - start
    runs = []
    for _ in range(2):
        proc = subprocess.run([sys.executable, __file__, "--cold-child"], capture_output=True,
                              text=True, cwd=ROOT, check=True)
        runs.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    return {"disk_cache_prepare_s": prepare, "runs": runs,
            "script_s": max(r["script_s"] for r in runs)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--moves", type=int, default=40, help="slider moves per page")
    parser.add_argument("--json", help="also write the results to this file")
    parser.add_argument("--cold-child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.cold_child:
        _cold_child()
        return 0
    cold = cold_first_load()
    rerun = rerun_latency(args.moves)
    print(f"{'measure':46}{'median':>10}{'p95':>10}{'max':>10}{'target':>10}")
    for page, r in rerun.items():
        print(f"{'rerun after slider move: ' + page:46}{r['median_ms']:>8.0f}ms"
              f"{r['p95_ms']:>8.0f}ms{r['max_ms']:>8.0f}ms{'<=100ms':>10}")
        print(f"{'full page rerun: ' + page:46}{r['full_page_rerun_median_ms']:>8.0f}ms"
              f"{r['full_page_rerun_p95_ms']:>8.0f}ms{'':>10}{'':>10}")
    print(f"{'first page load, cold cache (Data)':46}{'':>10}{'':>10}"
          f"{cold['script_s']:>9.2f}s{'<=5s':>10}")
    ok = (all(r["p95_ms"] <= TARGET_RERUN_MS for r in rerun.values())
          and cold["script_s"] <= TARGET_COLD_S)
    result = {"rerun": rerun, "cold_first_load": cold, "targets_met": ok,
              "targets": {"rerun_p95_ms": TARGET_RERUN_MS, "cold_first_load_s": TARGET_COLD_S}}
    emit_json(result, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
