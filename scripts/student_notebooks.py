"""Make the student versions of the classroom notebooks: solutions and hidden tests out.

The instructor notebooks (``notebooks/*.ipynb``) are the source; edit them in
JupyterLab like any notebook.  A solution is a region of a cell between two lines,
as in nbgrader::

    ### BEGIN SOLUTION
    ...the answer...
    ### END SOLUTION

In a code cell the region becomes ``# YOUR CODE HERE`` (at the indentation of the
``BEGIN`` line); in a markdown cell, ``YOUR ANSWER HERE``.  Lines outside the region
(a prompt, starter code) stay.  An autograder test cell keeps its visible lines and
loses its ``### BEGIN HIDDEN TESTS`` ... ``### END HIDDEN TESTS`` region.  Every
output and execution count is cleared.

The cells carry nbgrader's metadata (``cell.metadata["nbgrader"]``: solution,
grade with points, locked), and this script follows it as ``nbgrader
generate_assignment`` does (``ClearSolutions``, ``ClearHiddenTests``,
``LockCells``): a solution region only in a solution cell, hidden tests only in a
grade cell, a solution cell without a region replaced whole by the stub, locked
cells made non-editable.  Its stubs are nbgrader's, except that the code stub does not
``raise NotImplementedError``, so a student notebook runs top to bottom;
:func:`nbgrader_config` gives nbgrader the same stubs (``scripts/nbgrader_course.py``).

Usage (from the repository root)::

    python scripts/student_notebooks.py                 # notebooks/*.ipynb -> notebooks/student/
    python scripts/student_notebooks.py -o handout/ notebooks/03_pca_parallel_analysis.ipynb

A marker without its partner, a region inside a region, a marker in a cell whose
metadata does not allow it, or a line that nbgrader would read as a marker (it
contains ``BEGIN SOLUTION``, say, but is not the marker line) is an error naming the
notebook, the cell and the line; nothing is written then.
"""

from __future__ import annotations

import argparse
import copy
import sys
from pathlib import Path

import nbformat

from biomotion import atomic_write  # the project's one atomic writer

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"
BEGIN = "### BEGIN SOLUTION"
END = "### END SOLUTION"
BEGIN_TESTS = "### BEGIN HIDDEN TESTS"
END_TESTS = "### END HIDDEN TESTS"
CODE_STUB = "# YOUR CODE HERE"
TEXT_STUB = "YOUR ANSWER HERE"
#: How to mark a cell in JupyterLab (the property inspector's cell metadata), for the errors.
_HOW = ('give the cell nbgrader metadata (JupyterLab: the cell\'s metadata in the property '
        'inspector), e.g. "nbgrader": {"solution": true, "grade": false, "locked": false, '
        '"grade_id": "a-unique-id", "schema_version": 3}; markdown answers also need '
        '"grade": true and "points"')


class SolutionMarkerError(ValueError):
    """Unbalanced or misplaced solution / hidden-test markers."""


def nbgrader_role(cell) -> dict:
    """The cell's nbgrader flags (solution, grade, locked: False when absent)."""
    meta = cell.get("metadata", {}).get("nbgrader", {})
    return {k: bool(meta.get(k, False)) for k in ("solution", "grade", "locked")}


def _clear(source: str, begin: str, end: str, stub: str | None, where: str) -> tuple[str, int]:
    """``source`` with every ``begin`` ... ``end`` region replaced by ``stub`` (None: removed)."""
    out, regions, start = [], 0, None
    for number, line in enumerate(source.splitlines(), start=1):
        marker = line.strip()
        if marker == begin:
            if start is not None:
                raise SolutionMarkerError(
                    f"{where}, line {number}: '{begin}' inside the region opened at line "
                    f"{start}; expected '{end}' first")
            start = number
            if stub is not None:
                out.append(line[:len(line) - len(line.lstrip())] + stub)
        elif marker == end:
            if start is None:
                raise SolutionMarkerError(f"{where}, line {number}: '{end}' without a "
                                          f"'{begin}' above it")
            start, regions = None, regions + 1
        elif begin[4:] in line or end[4:] in line:
            # nbgrader takes any line holding the words for a marker
            raise SolutionMarkerError(
                f"{where}, line {number}: {line.strip()!r} holds a marker's words but is not "
                f"the line '{begin}' or '{end}'; nbgrader would read it as a marker: reword it")
        elif start is None:
            out.append(line)
    if start is not None:
        raise SolutionMarkerError(f"{where}, line {start}: '{begin}' is never closed; "
                                  f"expected a line '{end}' below it")
    return "\n".join(out), regions


def _lock(cell, role: dict) -> None:
    """The editable/deletable flags nbgrader's ``LockCells`` sets (its defaults)."""
    if role["solution"]:
        cell.metadata["deletable"] = False
    elif role["grade"] or role["locked"]:
        cell.metadata["deletable"] = False
        cell.metadata["editable"] = False


def student_version(nb: nbformat.NotebookNode, name: str = "notebook"
                    ) -> tuple[nbformat.NotebookNode, int]:
    """The student copy of an instructor notebook, and how many solution regions it cleared.

    Parameters
    ----------
    nb : NotebookNode
        The instructor notebook (not modified).
    name : str
        How errors name the notebook (e.g. its file name).

    Raises
    ------
    SolutionMarkerError
        A region that is not closed, closed twice or nested, or a marker in a cell whose
        nbgrader metadata does not allow it, naming the cell and line.
    """
    student = copy.deepcopy(nb)
    total = 0
    for index, cell in enumerate(student.cells):
        where = f"{name}: cell {index + 1} (id {cell.get('id', '?')})"
        role = nbgrader_role(cell)
        if cell.cell_type in ("code", "markdown"):
            stub = CODE_STUB if cell.cell_type == "code" else TEXT_STUB
            source, regions = _clear(cell.source, BEGIN, END, stub, where)
            if regions and not role["solution"]:
                raise SolutionMarkerError(f"{where}: a solution region in a cell that is not "
                                          f"an nbgrader solution cell; {_HOW}")
            if role["solution"] and not regions:
                source = stub  # nbgrader: a solution cell without a region is all solution
            source, tests = _clear(source, BEGIN_TESTS, END_TESTS, None, where)
            if tests and not role["grade"]:
                raise SolutionMarkerError(f"{where}: hidden tests in a cell that is not an "
                                          "nbgrader grade cell (autograder tests)")
            cell.source, total = source, total + regions
        _lock(cell, role)
        if cell.cell_type == "code":
            cell.outputs, cell.execution_count = [], None
    return student, total


def nbgrader_config() -> str:
    """An ``nbgrader_config.py`` whose stubs are this script's (so both make the same
    student version) and whose execution limit fits the lessons."""
    return (
        "# nbgrader settings for the biomotion lessons (written by scripts/nbgrader_course.py).\n"
        "c = get_config()  # noqa: F821 (nbgrader's config loader defines it)\n"
        "# The stubs of scripts/student_notebooks.py: a student notebook runs top to bottom.\n"
        f"c.ClearSolutions.code_stub = {{'python': {CODE_STUB!r}}}\n"
        f"c.ClearSolutions.text_stub = {TEXT_STUB!r}\n"
        "# A lesson's longest cell (a validation) takes up to a minute on a busy machine.\n"
        "c.Execute.timeout = 300\n")


def write_student_versions(paths, out_dir: Path) -> dict[Path, int]:
    """Write the student version of every notebook in ``paths`` into ``out_dir``.

    Every notebook is converted before anything is written, so a marker error
    leaves ``out_dir`` as it was.  Returns the written paths and their region counts.
    """
    converted = {}
    for path in map(Path, paths):
        nb = nbformat.read(path, as_version=4)
        converted[out_dir / path.name] = student_version(nb, path.name)
    out_dir.mkdir(parents=True, exist_ok=True)
    for dest, (nb, _) in converted.items():
        with atomic_write(dest) as handle:
            nbformat.write(nb, handle)
    return {dest: regions for dest, (_, regions) in converted.items()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("notebooks", nargs="*", type=Path,
                        help="instructor notebooks (default: notebooks/*.ipynb)")
    parser.add_argument("-o", "--output", type=Path, default=NOTEBOOKS / "student",
                        help="folder for the student versions (default: notebooks/student)")
    args = parser.parse_args(argv)
    paths = args.notebooks or sorted(NOTEBOOKS.glob("*.ipynb"))
    if not paths:
        print(f"error: no notebooks found in {NOTEBOOKS}", file=sys.stderr)
        return 2
    same = [p for p in paths if p.resolve().parent == args.output.resolve()]
    if same:
        print(f"error: {same[0]} is in the output folder; a student version never "
              "overwrites its instructor notebook", file=sys.stderr)
        return 2
    try:
        written = write_student_versions(paths, args.output)
    except (ValueError, OSError) as exc:  # marker errors, unreadable JSON, missing files
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for dest, regions in written.items():
        print(f"wrote {dest} ({regions} solution region(s) cleared)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
