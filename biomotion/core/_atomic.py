"""Atomic file writing: a reader never sees a half-written file.

The rules (docs/security.md, "Outputs and errors"):

- the data go to a temporary file beside the output, renamed over it at the
  end; on any failure the temporary file is removed and the output untouched;
- an existing output keeps its permission bits (a file chmodded 600 stays 600);
  a new one gets the mode a plain ``open()`` would give it (``0666 & ~umask``);
- a symbolic link is written *through*: its target is replaced (atomically, the
  temporary file beside the target) and the link is kept, as editors do; a
  link whose target does not exist is refused (it would create a file the
  user never named);
- an output that exists and is not a regular file (a folder, a device such as
  ``/dev/stdout`` on a terminal or ``/dev/null``, a pipe, a socket) is refused:
  renaming over it would replace the device node itself.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from pathlib import Path

__all__ = ["atomic_write", "output_problem", "write_target"]

_KINDS = ((stat.S_ISDIR, "a folder"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a named pipe"),
          (stat.S_ISSOCK, "a socket"))


def _kind(mode: int) -> str:
    return next((name for test, name in _KINDS if test(mode)), "a special file")


def write_target(path) -> Path:
    """The file a write to ``path`` replaces: ``path``, or the target of a symbolic link.

    Raises
    ------
    OSError
        When the output cannot be written as a regular file: a folder, a
        device, a pipe or a socket, or a symbolic link to a missing file
        (:func:`output_problem`).  The message names the path, what it is and
        the fix.
    """
    why = output_problem(path)
    if why:
        raise OSError(f"{path}: {why}")
    path = Path(path)
    return path.resolve() if path.is_symlink() else path


def output_problem(path) -> str | None:
    """Why ``path`` cannot be an output written by :func:`atomic_write`, or None."""
    path = Path(path)
    try:
        info = os.lstat(path)
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as exc:  # a name too long, a NUL byte
        return f"cannot be examined ({getattr(exc, 'strerror', None) or exc})"
    if stat.S_ISLNK(info.st_mode):
        try:
            info = os.stat(path)
        except FileNotFoundError:
            return ("is a symbolic link to a missing file; biomotion writes through a link only "
                    "to an existing file: give the target's own path")
        except OSError as exc:
            return f"is a symbolic link that cannot be followed ({exc.strerror or exc})"
    if not stat.S_ISREG(info.st_mode):
        return (f"is {_kind(info.st_mode)}, not a regular file; biomotion writes only regular "
                "files: give a file name")
    return None


@contextlib.contextmanager
def atomic_write(path, mode: str = "w", **kwargs):
    """Open a temporary file beside ``path``; rename it over ``path`` on success.

    On an exception the temporary file is removed and ``path`` is untouched.
    ``kwargs`` go to :func:`open` (e.g. ``newline=""``, ``encoding``).  See the
    module docstring for existing files, symbolic links and devices.
    """
    target = write_target(path)
    directory = target.parent if str(target.parent) else Path(".")
    if not directory.is_dir():
        raise FileNotFoundError(f"{path}: folder {directory} does not exist; create it first")
    if "b" not in mode:
        kwargs.setdefault("encoding", "utf-8")
    try:
        keep = stat.S_IMODE(os.stat(target).st_mode)
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        keep = 0o666 & ~umask
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, mode, **kwargs) as handle:
            os.chmod(tmp, keep)  # mkstemp makes it private (0600)
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
