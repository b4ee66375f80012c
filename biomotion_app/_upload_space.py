"""Where the app keeps uploads: one private folder per session, idle expiry, disk quotas.

No Streamlit here, so the rules are testable on their own.

- **Root.**  ``$BIOMOTION_UPLOADS`` when the server's operator sets it (created
  with mode 0700 if missing), else a fresh private folder made once per server
  process with :func:`tempfile.mkdtemp` (mode 0700, an unpredictable name) and
  removed when the process exits.
- **One folder per session.**  A session gets a random id
  (:func:`new_session_id`); its uploads are extracted under
  ``<root>/s-<id>/``.  Another session's uploads never remove it.
- **Idle expiry.**  Every page run of a session with uploads marks its folder
  as used (:meth:`UploadSpace.touch`); a session folder unused for
  :data:`IDLE_S` seconds is removed when any session next uploads
  (:func:`remove_idle`).  The page of a session that comes back later says so.
- **Quotas.**  An upload is refused, before anything is written, when its
  unpacked size would take the session over :data:`SESSION_QUOTA_BYTES` or all
  sessions together over :data:`TOTAL_QUOTA_BYTES`.
"""

from __future__ import annotations

import atexit
import functools
import os
import re
import secrets
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

#: Server setting: the folder that holds the sessions' upload folders.
UPLOADS_ENV = "BIOMOTION_UPLOADS"
#: A session's uploads are removed once it has been idle this long (seconds).
IDLE_S = 2 * 3600
#: Unpacked bytes one session may keep on the server (several uploads of the limit).
SESSION_QUOTA_BYTES = 200 * 2**20
#: Unpacked bytes all sessions together may keep (a class of 60 at about 80 MB each).
TOTAL_QUOTA_BYTES = 5 * 2**30
_SESSION = re.compile(r"^s-[0-9a-f]{32}$")  # the session folders this module makes


def new_session_id() -> str:
    """A random id for a session's upload folder (128 bits: not guessable)."""
    return secrets.token_hex(16)


@functools.lru_cache(maxsize=1)
def _private_root() -> Path:
    root = Path(tempfile.mkdtemp(prefix="biomotion-uploads-")).resolve()  # mode 0700
    atexit.register(shutil.rmtree, root, ignore_errors=True)
    return root


def upload_root() -> Path:
    """The folder of every session's uploads: ``$BIOMOTION_UPLOADS``, else this process's
    private temporary folder (see the module docstring)."""
    text = os.environ.get(UPLOADS_ENV, "").strip()
    if not text:
        return _private_root()
    root = Path(text).expanduser().resolve()
    root.mkdir(mode=0o700, parents=True, exist_ok=True)
    return root


def folder_bytes(folder: Path) -> int:
    """Bytes of the files under ``folder`` (0 when it is missing)."""
    total = 0
    for dirpath, _, files in os.walk(folder):
        for name in files:
            try:
                total += os.lstat(os.path.join(dirpath, name)).st_size
            except OSError:  # removed meanwhile
                pass
    return total


def _session_folders(root: Path) -> list[Path]:
    try:
        return [p for p in root.iterdir()
                if _SESSION.match(p.name) and p.is_dir() and not p.is_symlink()]
    except OSError:
        return []


def remove_idle(root: Path, *, now: float | None = None, idle_s: float = IDLE_S) -> list[Path]:
    """Delete the session folders under ``root`` unused for more than ``idle_s`` seconds.

    Only folders this module made (``s-<32 hex digits>``) are touched, and only for
    idleness: how many other sessions uploaded never matters.  Returns those removed.
    """
    now = time.time() if now is None else now
    removed = []
    for folder in _session_folders(root):
        try:
            idle = now - folder.stat().st_mtime
        except OSError:
            continue
        if idle > idle_s:
            shutil.rmtree(folder, ignore_errors=True)
            removed.append(folder)
    return removed


def _mb(n: float) -> str:
    return f"{n / 2**20:.0f} MB"


@dataclass(frozen=True)
class UploadSpace:
    """One session's share of the upload root.

    Parameters
    ----------
    root : Path
        :func:`upload_root`.
    session : str
        :func:`new_session_id` of the session.
    """

    root: Path
    session: str
    session_quota: int = SESSION_QUOTA_BYTES
    total_quota: int = TOTAL_QUOTA_BYTES
    idle_s: float = IDLE_S

    @property
    def folder(self) -> Path:
        """The session's folder (it may not exist yet, or may have been removed)."""
        return self.root / f"s-{self.session}"

    def touch(self) -> None:
        """Mark the session's uploads as used now (never creates the folder)."""
        try:
            os.utime(self.folder)
        except OSError:  # not created yet, or removed for idleness
            pass

    def quota_problem(self, incoming: int) -> str | None:
        """Why an upload of ``incoming`` unpacked bytes does not fit, or None."""
        mine = folder_bytes(self.folder)
        if mine + incoming > self.session_quota:
            return (f"it unpacks to {_mb(incoming)} and your earlier uploads already take "
                    f"{_mb(mine)} of the {_mb(self.session_quota)} each visitor may keep on "
                    "this server; remove them ('Remove my uploads') or upload a smaller cohort")
        everyone = folder_bytes(self.root)
        if everyone + incoming > self.total_quota:
            return (f"the server's upload space ({_mb(self.total_quota)} for everyone) is "
                    "full; try again later or ask the server's operator")
        return None

    def prepare(self) -> Path:
        """Remove idle sessions' folders, then make (and mark as used) this session's."""
        remove_idle(self.root, idle_s=self.idle_s)
        self.folder.mkdir(mode=0o700, parents=True, exist_ok=True)
        self.touch()
        return self.folder

    def owns(self, path: str | Path) -> bool:
        """Whether ``path`` lies inside this session's folder."""
        return Path(path).resolve().is_relative_to(self.folder.resolve())

    def remove(self) -> None:
        """Delete every upload of this session."""
        shutil.rmtree(self.folder, ignore_errors=True)
