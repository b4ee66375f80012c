"""Make the student versions of the classroom notebooks: solutions out, outputs cleared.

The instructor notebooks (``notebooks/*.ipynb``) are the source; edit them in
JupyterLab like any notebook.  A solution is a region of a cell between two lines,
as in nbgrader::

    ### BEGIN SOLUTION
    ...the answer...
    ### END SOLUTION

In a code cell the region becomes ``# YOUR CODE HERE`` (at the indentation of the
``BEGIN`` line); in a markdown cell, ``YOUR ANSWER HERE``.  Lines outside the region
(a prompt, starter code) stay.  Every output and execution count is cleared.  These
are nbgrader's ``ClearSolutions`` markers and stubs, except that the code stub does
not ``raise NotImplementedError``, so a student notebook runs top to bottom.

Usage (from the repository root)::

    python scripts/student_notebooks.py                 # notebooks/*.ipynb -> notebooks/student/
    python scripts/student_notebooks.py -o handout/ notebooks/03_pca_parallel_analysis.ipynb

A marker without its partner (or a region inside a region) is an error naming the
notebook, the cell and the line; nothing is written then.
"""

from __future__ import annotations

import argparse
import copy
import sys
from pathlib import Path

import nbformat

from biomotion.core._atomic import atomic_write  # the project's one atomic writer

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"
BEGIN = "### BEGIN SOLUTION"
END = "### END SOLUTION"
CODE_STUB = "# YOUR CODE HERE"
TEXT_STUB = "YOUR ANSWER HERE"


class SolutionMarkerError(ValueError):
    """Unbalanced ``### BEGIN SOLUTION`` / ``### END SOLUTION`` lines."""


def _clear_cell(source: str, stub: str, where: str) -> tuple[str, int]:
    out, regions, start = [], 0, None
    for number, line in enumerate(source.splitlines(), start=1):
        marker = line.strip()
        if marker == BEGIN:
            if start is not None:
                raise SolutionMarkerError(
                    f"{where}, line {number}: '{BEGIN}' inside the region opened at line "
                    f"{start}; expected '{END}' first")
            start = number
            out.append(line[:len(line) - len(line.lstrip())] + stub)
        elif marker == END:
            if start is None:
                raise SolutionMarkerError(f"{where}, line {number}: '{END}' without a "
                                          f"'{BEGIN}' above it")
            start, regions = None, regions + 1
        elif start is None:
            out.append(line)
    if start is not None:
        raise SolutionMarkerError(f"{where}, line {start}: '{BEGIN}' is never closed; "
                                  f"expected a line '{END}' below it")
    return "\n".join(out), regions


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
        A region that is not closed, closed twice or nested, naming the cell and line.
    """
    student = copy.deepcopy(nb)
    total = 0
    for index, cell in enumerate(student.cells):
        where = f"{name}: cell {index + 1} (id {cell.get('id', '?')})"
        if cell.cell_type in ("code", "markdown"):
            stub = CODE_STUB if cell.cell_type == "code" else TEXT_STUB
            cell.source, regions = _clear_cell(cell.source, stub, where)
            total += regions
        if cell.cell_type == "code":
            cell.outputs, cell.execution_count = [], None
    return student, total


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
