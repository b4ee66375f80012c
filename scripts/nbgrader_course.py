"""Set up an nbgrader course folder for the lessons, so that nbgrader grades them unedited.

nbgrader (https://nbgrader.readthedocs.io) reads an assignment's instructor notebooks from
``<course>/source/<assignment>/``; this script copies each lesson there (lesson
``NN_*.ipynb`` becomes the assignment ``lessonN``) and writes ``<course>/nbgrader_config.py``
with the stubs of ``scripts/student_notebooks.py``, so that ``nbgrader generate_assignment``
makes the same student version as that script.  Then, from the course folder::

    nbgrader generate_assignment lesson5      # release/lesson5/: what students get
    # students' notebooks go to submitted/<student id>/lesson5/
    nbgrader autograde lesson5                # runs them, with the hidden tests restored
    nbgrader formgrader, or the Formgrader in JupyterLab's nbgrader menu: the written answers
    nbgrader generate_feedback lesson5

Usage (from the repository root)::

    python scripts/nbgrader_course.py COURSE                    # every lesson
    python scripts/nbgrader_course.py COURSE notebooks/05_does_it_work.ipynb

An existing source notebook (perhaps edited since) is never replaced unless
``--replace`` is given; an existing ``nbgrader_config.py`` is kept.
"""

from __future__ import annotations

import argparse
import re
import shutil
import sys
from pathlib import Path

from biomotion import atomic_write

sys.path.insert(0, str(Path(__file__).resolve().parent))
import student_notebooks  # noqa: E402 (this folder's sibling script)


def assignment_name(path: Path) -> str:
    """``05_does_it_work.ipynb`` -> ``lesson5``."""
    match = re.match(r"(\d\d)_", path.name)
    if not match:
        raise ValueError(f"{path.name}: expected a lesson named NN_*.ipynb")
    return f"lesson{int(match.group(1))}"


def set_up(course: Path, paths, replace: bool = False) -> list[Path]:
    """Copy the lessons into ``course/source/lessonN/`` and write the config; returns the
    notebooks written.  Raises FileExistsError (nothing written) for a source notebook that
    exists when ``replace`` is False."""
    targets = {Path(p): course / "source" / assignment_name(Path(p)) / Path(p).name for p in paths}
    existing = [t for t in targets.values() if t.exists()]
    if existing and not replace:
        raise FileExistsError(f"{existing[0]} exists (edited since?); give --replace to "
                              "replace it with the lesson")
    for src, dest in targets.items():
        dest.parent.mkdir(parents=True, exist_ok=True)
        with atomic_write(dest, "wb") as out, open(src, "rb") as inp:
            shutil.copyfileobj(inp, out)
    config = course / "nbgrader_config.py"
    if not config.exists():
        with atomic_write(config) as out:
            out.write(student_notebooks.nbgrader_config())
    return list(targets.values())


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("course", type=Path, help="the nbgrader course folder (made if absent)")
    parser.add_argument("notebooks", nargs="*", type=Path,
                        help="lessons (default: notebooks/NN_*.ipynb)")
    parser.add_argument("--replace", action="store_true",
                        help="replace source notebooks that exist already")
    args = parser.parse_args(argv)
    paths = args.notebooks or sorted(student_notebooks.NOTEBOOKS.glob("[0-9][0-9]_*.ipynb"))
    try:
        written = set_up(args.course, paths, args.replace)
    except (ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for dest in written:
        print(f"wrote {dest}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
