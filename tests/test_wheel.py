"""The wheel works away from the clone: package data, the README's library example, the CLI.

A user who runs ``pip install biomotion`` (a wheel, not ``-e``) has no repository
beside the package.  This test builds the wheel from the repository's tracked files,
installs it into a fresh virtual environment and runs, from a folder outside the
clone and with an empty cache: the README's library example (taken from README.md,
so the two cannot drift apart), then ``biomotion fit``, ``simulate`` and
``generate``.

Dependencies are not downloaded again: the fresh environment is created without
them, the wheel is installed with ``--no-deps``, and a ``.pth`` file appends this
test environment's ``site-packages`` (numpy, pandas, ...) to its path.  A ``.pth``
entry adds a folder to ``sys.path`` without running the ``.pth`` files inside it,
so the editable install of the clone stays invisible (checked below: biomotion is
imported from the fresh environment).  ``venv --system-site-packages`` would not do:
it exposes the base interpreter's packages, not this environment's.  Building the
wheel is the one step that may use the network, for the build backend
(``setuptools>=77``, pip's isolated build), as ``pip install -e .`` does.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import sysconfig
import time
import zipfile
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # builds and installs a wheel

ROOT = Path(__file__).resolve().parents[1]
#: Generous bound for one step on a busy 2-core machine (build ~15 s, README example ~15 s).
STEP_LIMIT_S = 300


def _run(cmd, cwd, env, what):
    start = time.perf_counter()
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=STEP_LIMIT_S)
    assert proc.returncode == 0, (f"{what} failed (exit {proc.returncode}):\n"
                                  f"{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    print(f"{what}: {time.perf_counter() - start:.1f} s")
    return proc


def _tracked_files() -> list[str]:
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True,
                             check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout: the wheel is built from the tracked files")
    return [f for f in out.decode().split("\0") if f and (ROOT / f).is_file()]


def readme_library_example() -> str:
    """The first ``python`` code block of README.md's "The library" section."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## The library", 1)[1]
    match = re.search(r"```python\n(.*?)```", section, re.S)
    assert match, "README.md: no ```python block under '## The library'"
    return match.group(1)


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(python, biomotion script, environment, folder outside the clone, wheel path)."""
    work = tmp_path_factory.mktemp("wheel")
    src = work / "src"
    for name in _tracked_files():  # a clean checkout: nothing untracked gets into the wheel
        dest = src / name
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name, dest)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(work / "dist"),
          str(src)], work, env, "build the wheel")
    wheel = next((work / "dist").glob("biomotion-*.whl"))

    venv = work / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], work, env, "create the venv")
    python = venv / "bin" / "python"
    site = Path(subprocess.run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               capture_output=True, text=True, check=True).stdout.strip())
    ours = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    (site / "zz_test_dependencies.pth").write_text("\n".join(sorted(ours)) + "\n")
    _run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps",
          "--no-index", "-q", str(wheel)], work, env, "install the wheel")

    elsewhere = work / "elsewhere"
    elsewhere.mkdir()
    env.update(BIOMOTION_CACHE=str(work / "cache"), BIOMOTION_SHARED_DATA=str(work / "no-shared"))
    return python, venv / "bin" / "biomotion", env, elsewhere, wheel


def test_wheel_ships_the_data_and_nothing_else(installed):
    *_, wheel = installed
    names = set(zipfile.ZipFile(wheel).namelist())
    # data/ in the repository is biomotion/datasets/data/ in the wheel (pyproject.toml)
    tracked_data = [f"biomotion/datasets/{f}" for f in _tracked_files() if f.startswith("data/")]
    assert tracked_data, "no bundled data found in the repository"
    missing = sorted(set(tracked_data) - names)
    assert not missing, f"package data missing from the wheel: {missing[:5]}"
    assert not [n for n in names if n.startswith(("tests/", "scripts/", "notebooks/", "docs/"))]


def test_wheel_holds_the_library_only(installed):
    """One top-level package, biomotion, with every module of the clone: the app
    (biomotion_app/) runs from the repository and is not installed."""
    *_, wheel = installed
    names = zipfile.ZipFile(wheel).namelist()
    top = {n.split("/", 1)[0] for n in names if ".dist-info/" not in n}
    assert top == {"biomotion"}, top
    modules = [f for f in _tracked_files() if f.startswith("biomotion/") and f.endswith(".py")]
    missing = sorted(set(modules) - set(names))
    assert not missing, f"modules missing from the wheel: {missing[:5]}"


def test_imports_from_the_wheel_not_the_clone(installed):
    python, _, env, elsewhere, _ = installed
    code = ("import biomotion as bm; print(bm.__file__); "
            "print(bm.list_cohorts().set_index('name').location['bmc-ric'])")
    proc = _run([python, "-c", code], elsewhere, env, "import")
    for location in map(Path, proc.stdout.split()):  # the package, then its bundled data
        assert python.parent.parent in location.parents, location
        assert ROOT not in location.parents
    assert Path(proc.stdout.split()[1]).match("biomotion/datasets/data/bmc-ric")


def test_readme_library_example_runs_outside_the_clone(installed):
    python, _, env, elsewhere, _ = installed
    script = elsewhere / "readme_example.py"
    script.write_text(readme_library_example())
    proc = _run([python, script.name], elsewhere, env, "README library example")
    assert "BioMotionGenerator" in proc.stdout  # gen.summary() printed
    assert (elsewhere / "run.bvh").read_text().startswith("HIERARCHY")


def test_cli_fit_simulate_generate_outside_the_clone(installed):
    _, biomotion, env, elsewhere, _ = installed
    _run([biomotion, "fit", "simulated-lab", "-o", "model.npz"], elsewhere, env, "biomotion fit")
    _run([biomotion, "generate", "--model", "model.npz", "--age", "30", "--sex", "F",
          "--height", "1.68", "--weight", "60", "--speed", "3.5", "--cycles", "2", "-o", "run2.bvh"],
         elsewhere, env, "biomotion generate")
    assert (elsewhere / "run2.bvh").read_text().startswith("HIERARCHY")
    _run([biomotion, "simulate", "-o", "lab", "--runners", "2", "--women", "1"],
         elsewhere, env, "biomotion simulate")
    assert (elsewhere / "lab" / "cohort.csv").is_file()
    assert len(list((elsewhere / "lab").rglob("*.bvh"))) >= 12  # six trials per runner
