"""Shared parts of the benchmark scripts: the Hamner force-plate arguments and the JSON
report, printed and optionally saved.

Imported as ``from report import ...``: a script run as ``python benchmarks/NAME.py``
has its own folder on ``sys.path``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def hamner_arguments(description: str, argv=None) -> argparse.Namespace | None:
    """``--hamner FOLDER`` (default: the shared Hamner & Delp data) and ``--json PATH``;
    None, after saying so, when the folder has no force plates (``grf/``) to measure by."""
    from biomotion import shared_datasets

    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--hamner", type=Path,
                        default=shared_datasets() / "hamner2013-running")
    parser.add_argument("--json", type=Path, help="also write the summary JSON here")
    args = parser.parse_args(argv)
    if not (args.hamner / "grf").is_dir():
        print(f"{args.hamner / 'grf'} not found: no force plates, nothing to measure")
        return None
    return args


def write_json(result: dict, path=None, **dumps) -> str:
    """``result`` as indented JSON (``json.dumps`` options in ``dumps``), written
    atomically to ``path`` when one is given."""
    from biomotion import atomic_write

    text = json.dumps(result, indent=2, **dumps)
    if path:
        with atomic_write(path) as fh:
            fh.write(text + "\n")
    return text


def emit_json(result: dict, path=None, **dumps) -> str:
    """Print ``result`` as indented JSON and, when ``path`` is given, write it atomically."""
    text = write_json(result, path, **dumps)
    print(text)
    return text
