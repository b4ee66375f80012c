"""Command line: ``biomotion SUBCOMMAND ...`` (also ``python -m biomotion``).

Each group of subcommands lives in its own module and registers itself with
:func:`register`; this module only builds the parser and turns errors into a
one-paragraph message (never a raw traceback): bad input or arguments end
with exit status 2; an unexpected exception (a bug) with status 70 and a
request to report it, or, in strict mode (``$BIOMOTION_STRICT``, set by the
test suite), with its traceback.
"""

from __future__ import annotations

import argparse
import sys
import warnings

from . import (_cache as _cli_cache, _crowd as _cli_crowd, _data as _cli_data,
               _model as _cli_model, _sim as _cli_sim)
from ._args import check_body
from ..core._errors import DATA_ERRORS, raise_if_bug

__all__ = ["main", "build_parser"]

_GROUPS = (_cli_data, _cli_sim, _cli_model, _cli_crowd, _cli_cache)
#: Exit status of bad input or arguments (argparse's own), and of a bug (sysexits EX_SOFTWARE).
EXIT_BAD_INPUT, EXIT_BUG = 2, 70


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__  # noqa: PLC0415

    parser = argparse.ArgumentParser(
        prog="biomotion",
        description="Synthesise human running from age, sex, height, weight and speed "
        "(Baydal-Bertomeu et al. 2016).")
    parser.add_argument("--version", action="version", version=f"biomotion {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for group in _GROUPS:
        group.register(sub)
    return parser


def _show_warning(message, category, filename, lineno, file=None, line=None):
    print(f"biomotion: warning: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 ok, 2 bad input, 70 a bug)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a bad argument (already printed)
        return exc.code if isinstance(exc.code, int) else EXIT_BAD_INPUT
    previous = warnings.showwarning
    warnings.showwarning = _show_warning
    try:
        check_body(args)  # a BMI or mass derived from two options, before any work
        return int(args.func(args) or 0)
    except (*DATA_ERRORS, ValueError, KeyError) as exc:
        # DataError and UsageError name the file/argument; ValueError and KeyError are the
        # library's documented errors for a bad value.
        message = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"biomotion: error: {message}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("biomotion: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - a bug: a message, not a traceback
        raise_if_bug(exc)
        print(f"biomotion: internal error ({type(exc).__name__}: {exc}); this is a bug in "
              "biomotion: please report it with the command and its input files (set "
              "BIOMOTION_STRICT=1 to see the traceback)", file=sys.stderr)
        return EXIT_BUG
    finally:
        warnings.showwarning = previous


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
