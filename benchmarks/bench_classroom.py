"""A class on one server: N concurrent sessions over Streamlit's websocket protocol.

Starts one ``streamlit run app.py`` (or uses ``--url``, e.g. several servers
behind a proxy) and opens N sessions against it, each speaking Streamlit's own
protocol as a browser tab does: protobuf ``BackMsg`` rerun requests on
``/_stcore/stream`` (widget states, page, fragment id) and ``ForwardMsg``
replies until ``script_finished``.  A latency is the time from sending the
request to receiving ``script_finished``: the server's whole work (script,
figures, serialisation, sending), not the browser's drawing.  Any exception or
error element in a reply fails the run.

Scenarios, all N sessions at once:

1. **open**: every session opens the Generator page (the model is warm: one
   session fitted it before the class);
2. **slider**: every session moves the Generator's speed and height sliders
   ``--moves`` times (a fragment rerun each), with a think time drawn
   uniformly from ``--think`` seconds between moves;
3. **validation, same settings**: every session opens the Validation page
   with the default settings at once (on a cold server one computes, the
   others wait for its result; with the validations stored on disk by
   ``biomotion cache --warm`` every session reads them);
4. **validation, each its own settings**: every session first sets its own
   random seed in the sidebar (a validation is keyed by the PCs each fold
   retains, so a seed that retains the same PCs reads the stored run; the
   parallel analysis that tells runs per seed).

A cold run: remove ``validations/`` from the current cache entry
(``biomotion cache`` names it) before starting; with ``--moves 0`` the class
opens Validation seconds after the server's first page view (no slider phase
in which the server reads or computes its opening runs).

Targets (issue 24, 20 users): slider move p95 <= 250 ms; validation with the
shared settings p95 <= 2 s, each with their own seed p95 <= 5 s.  The server CPU
and peak memory count the server processes and their worker pools.

    python benchmarks/bench_classroom.py [--users 20] [--moves 15] [--servers 1] [--json out.json]

The server CPU time per event is reported beside the latencies: on a machine
shared with other jobs the latencies inflate, the CPU cost much less.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import random
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import numpy as np

from report import emit_json

ROOT = Path(__file__).resolve().parents[1]

TARGET_SLIDER_P95_MS = 250.0
TARGET_SHARED_VALIDATION_S = 2.0
TARGET_OWN_VALIDATION_S = 5.0


class Session:
    """One browser tab's worth of Streamlit protocol over a websocket."""

    def __init__(self, url: str):
        self.url = url.replace("http", "ws", 1).rstrip("/") + "/_stcore/stream"
        self.widgets: dict[str, tuple[str, str, str]] = {}  # label -> (id, kind, fragment)
        self.pages: dict[str, str] = {}  # url pathname -> page script hash
        self.page = ""  # url pathname of the page in view ("" = the default page)
        self.ws = None

    async def connect(self) -> None:
        import websockets

        self.ws = await websockets.connect(self.url, subprotocols=["streamlit"], max_size=None,
                                           open_timeout=60, ping_interval=None)

    async def close(self) -> None:
        await self.ws.close()

    async def rerun(self, *, page: str | None = None, widgets: dict | None = None,
                    fragment: str = "") -> float:
        """Send one rerun request; wait for its end; return the latency (s).

        ``widgets``: label -> value of the widgets to change (slider or number input).
        """
        from streamlit.proto.BackMsg_pb2 import BackMsg
        from streamlit.proto.ForwardMsg_pb2 import ForwardMsg

        msg = BackMsg()
        state = msg.rerun_script
        self.page = page = page or self.page  # a rerun stays on the page in view
        if page in self.pages:
            state.page_script_hash = self.pages[page]
        else:
            state.page_name = page
        state.fragment_id = fragment
        for label, value in (widgets or {}).items():
            wid, kind, _ = self.widgets[label]
            w = state.widget_states.widgets.add()
            w.id = wid
            if kind == "slider":
                w.double_array_value.data.append(float(value))
            else:
                w.int_value = int(value)
        start = time.perf_counter()
        await self.ws.send(msg.SerializeToString())
        problems = []
        while True:
            reply = ForwardMsg()
            reply.ParseFromString(await self.ws.recv())
            kind = reply.WhichOneof("type")
            if kind == "script_finished":
                if reply.script_finished in (ForwardMsg.FINISHED_SUCCESSFULLY,
                                             ForwardMsg.FINISHED_FRAGMENT_RUN_SUCCESSFULLY):
                    break
                if reply.script_finished == ForwardMsg.FINISHED_WITH_COMPILE_ERROR:
                    raise RuntimeError("the app did not compile")
            elif kind == "navigation":
                self.pages = {p.url_pathname: p.page_script_hash for p in reply.navigation.app_pages}
            elif kind == "delta" and reply.delta.WhichOneof("type") == "new_element":
                problems += self._read_element(reply.delta.new_element, reply.delta.fragment_id)
        elapsed = time.perf_counter() - start
        if problems:
            raise RuntimeError(f"the app showed: {problems}")
        return elapsed

    def _read_element(self, element, fragment: str) -> list[str]:
        kind = element.WhichOneof("type")
        if kind in ("slider", "number_input"):
            el = getattr(element, kind)
            self.widgets[el.label] = (el.id, kind, fragment)
        elif kind == "exception":
            return [f"{element.exception.type}: {element.exception.message}"]
        elif kind == "alert" and element.alert.format == element.alert.ERROR:
            return [element.alert.body]
        return []


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(options: tuple[str, ...] = (), workers: int | None = None
                 ) -> tuple[subprocess.Popen, str]:
    """A ``streamlit run app.py`` on a free port, with ``workers`` worker processes
    (``$BIOMOTION_WORKERS``; None: the app's default)."""
    port = _free_port()
    log = tempfile.TemporaryFile()
    proc = subprocess.Popen(
        [sys.executable, "-m", "streamlit", "run", "app.py", "--server.headless", "true",
         "--server.port", str(port), "--server.address", "127.0.0.1", *options], cwd=ROOT,
        env={**os.environ, "PYTHONUNBUFFERED": "1",
             **({} if workers is None else {"BIOMOTION_WORKERS": str(workers)})},
        stdout=log, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while True:
        try:
            with urllib.request.urlopen(f"{url}/_stcore/health", timeout=2):
                return proc, url
        except OSError:
            if time.monotonic() > deadline:
                proc.kill()
                raise
            time.sleep(0.3)


def _describe(values_s: list[float]) -> dict:
    v = 1000 * np.asarray(values_s)
    if not len(v):  # --moves 0
        return {"n": 0, "median_ms": float("nan"), "p95_ms": float("nan"),
                "max_ms": float("nan")}
    return {"n": len(v), "median_ms": float(np.median(v)),
            "p95_ms": float(np.percentile(v, 95)), "max_ms": float(v.max())}


def _family(pid: int) -> list[int]:
    """A process and its descendants (the server's worker pool), from /proc (Linux)."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        for task in Path(f"/proc/{p}/task").glob("*/children"):
            todo += [int(c) for c in task.read_text().split()]
    return out


def _cpu_seconds(pids: list[int]) -> float:
    """User + system CPU time (s) of processes and their worker processes, from /proc
    (Linux); a worker that has exited is no longer counted."""
    total = 0
    for pid in (p for root in pids for p in _family(root)):
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        except FileNotFoundError:
            continue
        total += int(fields[11]) + int(fields[12])  # utime, stime
    return total / os.sysconf("SC_CLK_TCK")


def _peak_rss_mb(pids: list[int]) -> dict[str, float]:
    """Peak resident memory (MB, VmHWM) of each server process and of its largest worker."""
    out = {}
    for k, root in enumerate(pids):
        peaks = []
        for pid in _family(root):
            try:
                status = Path(f"/proc/{pid}/status").read_text()
            except FileNotFoundError:
                continue
            kb = next((int(line.split()[1]) for line in status.splitlines()
                       if line.startswith("VmHWM:")), 0)
            peaks.append((pid == root, kb / 1024))
        out[f"server_{k}"] = max((m for is_root, m in peaks if is_root), default=float("nan"))
        out[f"server_{k}_largest_worker"] = max((m for is_root, m in peaks if not is_root),
                                                default=float("nan"))
    return out


async def classroom(urls: list[str], pids: list[int], users: int, moves: int,
                    think: tuple[float, float], seed: int) -> dict:
    rng = random.Random(seed)
    warm = []
    for url in urls:  # fits the model on each server: the teacher's first look
        teacher = Session(url)
        await teacher.connect()
        start = time.perf_counter()
        await teacher.rerun(page="generator")
        warm.append(time.perf_counter() - start)
        await teacher.close()

    sessions = [Session(urls[k % len(urls)]) for k in range(users)]  # sticky, round robin
    await asyncio.gather(*(s.connect() for s in sessions))
    opened = await asyncio.gather(*(s.rerun(page="generator") for s in sessions))
    cpu = {"start": _cpu_seconds(pids) if pids else float("nan")}

    # Each move a value drawn on the slider's grid (speed 2.5-5.5 m/s by 0.05, height
    # 1.55-1.95 m by 0.01), so that students rarely ask for the same motion at once: the
    # server shares a motion asked for by several sessions while it is computed.
    asked = set()

    async def student(s: Session, k: int) -> list[float]:
        times, now = [], {"Speed (m/s)": 3.0, "Height (m)": 1.75}
        for i in range(moves):
            await asyncio.sleep(rng.uniform(*think))
            label = "Speed (m/s)" if i % 2 == 0 else "Height (m)"
            now[label] = (round(2.5 + 0.05 * rng.randrange(61), 2) if i % 2 == 0
                          else round(1.55 + 0.01 * rng.randrange(41), 2))
            repeats.append(tuple(now.values()) in asked)
            asked.add(tuple(now.values()))
            _, _, fragment = s.widgets[label]
            times.append(await s.rerun(widgets={label: now[label]}, fragment=fragment))
        return times

    repeats = []

    moved = await asyncio.gather(*(student(s, k) for k, s in enumerate(sessions)))
    slider = [t for times in moved for t in times]
    cpu["slider"] = _cpu_seconds(pids) if pids else float("nan")

    same = await asyncio.gather(*(s.rerun(page="validation") for s in sessions))
    cpu["same"] = _cpu_seconds(pids) if pids else float("nan")

    # Each sets its seed in the sidebar, on the Validation page: that rerun validates.
    async def own(s: Session, k: int) -> float:
        return await s.rerun(widgets={"Random seed": 1000 + k})

    distinct = await asyncio.gather(*(own(s, k) for k, s in enumerate(sessions)))
    cpu["own"] = _cpu_seconds(pids) if pids else float("nan")
    memory = _peak_rss_mb(pids) if pids else {}
    await asyncio.gather(*(s.close() for s in sessions))
    return {"users": users, "servers": len(urls), "teacher_first_generator_s": warm,
            "open_generator": _describe(opened), "slider_move": _describe(slider),
            "validation_same_settings": _describe(same),
            "validation_own_settings": _describe(distinct),
            # Server CPU (all processes) per event: what the load costs, whatever else runs.
            "server_cpu_per_slider_move_ms": 1000 * (cpu["slider"] - cpu["start"])
            / max(len(slider), 1),
            "slider_moves_repeating_an_earlier_motion": float(np.mean(repeats or [0.0])),
            "server_cpu_validation_same_settings_s": cpu["same"] - cpu["slider"],
            "server_cpu_validation_own_settings_s": cpu["own"] - cpu["same"],
            "peak_memory_mb": memory}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--users", type=int, default=20)
    parser.add_argument("--moves", type=int, default=15, help="slider moves per user")
    parser.add_argument("--think", type=float, nargs=2, default=(1.0, 4.0),
                        metavar=("MIN", "MAX"), help="seconds between a user's moves")
    parser.add_argument("--url", help="use this running server (e.g. a proxy) instead")
    parser.add_argument("--servers", type=int, default=1,
                        help="start this many server processes; sessions are spread over "
                             "them round robin, as a proxy with sticky sessions would")
    parser.add_argument("--workers", type=int,
                        help="worker processes per server (BIOMOTION_WORKERS; default the "
                             "app's: one per core, at most 4)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--server-option", action="append", default=[], metavar="NAME=VALUE",
                        help="a streamlit option for the servers it starts, e.g. "
                             "server.fileWatcherType=none (repeatable)")
    parser.add_argument("--json", help="also write the results to this file")
    args = parser.parse_args(argv)
    procs, urls = [], [args.url] if args.url else []
    try:
        for _ in range(0 if args.url else args.servers):
            proc, url = start_server(tuple(f"--{o}" for o in args.server_option),
                                     args.workers)
            procs.append(proc)
            urls.append(url)
        result = asyncio.run(classroom(urls, [p.pid for p in procs], args.users, args.moves,
                                       tuple(args.think), args.seed))
    finally:
        for proc in procs:
            proc.terminate()
            proc.wait(10)
    result.update({"think_s": list(args.think), "cpus": os.cpu_count(),
                   "workers_per_server": args.workers,
                   "load_average": list(os.getloadavg()),
                   "targets": {"slider_p95_ms": TARGET_SLIDER_P95_MS,
                               "validation_same_settings_p95_s": TARGET_SHARED_VALIDATION_S,
                               "validation_own_settings_p95_s": TARGET_OWN_VALIDATION_S}})
    s, v1, v2 = (result[k] for k in ("slider_move", "validation_same_settings",
                                     "validation_own_settings"))
    result["targets_met"] = {
        "slider_p95": s["p95_ms"] <= TARGET_SLIDER_P95_MS,
        "validation_same_settings": v1["p95_ms"] / 1000 <= TARGET_SHARED_VALIDATION_S,
        "validation_own_settings": v2["p95_ms"] / 1000 <= TARGET_OWN_VALIDATION_S}
    print(f"{args.users} users on {len(urls)} server(s); load average {os.getloadavg()[0]:.1f}")
    print(f"{'measure':40}{'median':>10}{'p95':>10}{'max':>10}{'target':>12}")
    for key, target in (("open_generator", ""), ("slider_move", "p95<=250ms"),
                        ("validation_same_settings", "p95<=2s"),
                        ("validation_own_settings", "p95<=5s")):
        r = result[key]
        print(f"{key:40}{r['median_ms']:>8.0f}ms{r['p95_ms']:>8.0f}ms{r['max_ms']:>8.0f}ms"
              f"{target:>12}")
    print(f"server CPU per slider move {result['server_cpu_per_slider_move_ms']:.0f} ms "
          f"({100 * result['slider_moves_repeating_an_earlier_motion']:.0f} % of the moves "
          "asked for a motion asked for before); "
          f"per validation phase {result['server_cpu_validation_same_settings_s']:.1f} s "
          f"(same settings), {result['server_cpu_validation_own_settings_s']:.1f} s (own)")
    if result["peak_memory_mb"]:
        print("peak memory (MB): " + ", ".join(f"{k} {v:.0f}"
                                               for k, v in result["peak_memory_mb"].items()))
    emit_json(result, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
