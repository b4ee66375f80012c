"""BVH reading and writing.

:func:`read_bvh` reads any single-skeleton BVH file with a strict parser whose
errors name the file, the line (and for frame values the column) and what was
expected, then maps its joints onto the canonical 23 segments
(:mod:`biomotion.io._bvh_mapping`).  :func:`write_bvh` and :func:`bvh_string`
write the canonical hierarchy.  Format notes and the joint-name tables are in
``docs/bvh.md``.

The root translation of a :class:`~biomotion.Motion` is the pelvis
displacement from its rest position (``Skeleton.offsets[0]``), so the world
position of the pelvis is ``skeleton.offsets[0] + values[:, :3]`` (what
:meth:`Skeleton.forward_kinematics` computes).  Files written here carry that
world position in the root channels and a zero root ``OFFSET``: readers that
ignore the root offset (Blender, pybvh) and readers that add it agree.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ._bvh_mapping import LENGTH_UNITS, MAPPINGS, to_canonical
from ._plausibility import check_angle_units, check_frame_time
from ..core._errors import DataError
from ..core._atomic import atomic_write
from ..core._limits import MAX_ABS_VALUE, MAX_READ_FRAMES
from ..core._motion import Motion
from ..core._skeleton import PARENTS, SEGMENTS, VARIABLES, Skeleton

__all__ = ["read_bvh", "write_bvh", "bvh_string", "LENGTH_UNITS", "MAPPINGS"]

_CHANNEL = re.compile(r"^([XYZ])(position|rotation)$", re.IGNORECASE)
_LEAVES = ("Head", "RightHand", "LeftHand", "RightToe", "LeftToe")


@dataclass
class BvhJoint:
    """One ``ROOT`` or ``JOINT`` of a parsed file (lengths in file units)."""

    name: str
    parent: int
    offset: np.ndarray
    channels: tuple[str, ...]
    line: int
    first_column: int = 0
    end_sites: list = field(default_factory=list)

    @property
    def rotation_order(self) -> str:
        """Rotation axes in channel order, e.g. ``"ZXY"`` (intrinsic)."""
        return "".join(c[0].upper() for c in self.channels if c.lower().endswith("rotation"))

    def columns(self, kind: str) -> list[int]:
        """Data columns of this joint's ``"position"`` or ``"rotation"`` channels."""
        return [self.first_column + k for k, c in enumerate(self.channels)
                if c.lower().endswith(kind)]


@dataclass
class ParsedBvh:
    """A parsed BVH file: hierarchy, frame time and the raw channel values."""

    joints: list
    frame_time: float
    data: np.ndarray
    source: str


# --------------------------------------------------------------------- reading

def _scale(length_unit) -> float:
    if isinstance(length_unit, str):
        try:
            return LENGTH_UNITS[length_unit]
        except KeyError:
            raise ValueError(f"length_unit={length_unit!r}; expected one of "
                             f"{sorted(LENGTH_UNITS)} or metres per unit as a number") from None
    scale = float(length_unit)
    if not (np.isfinite(scale) and scale > 0):
        raise ValueError(f"length_unit={length_unit!r}; expected a positive number of "
                         "metres per unit")
    return scale


def _read_text(path: Path) -> str:
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: BVH file not found") from None
    nul = raw.find(b"\x00")
    if nul >= 0:
        raise DataError(f"not a text file (NUL byte at offset {nul}); "
                        "expected a BVH text file", str(path))
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        return raw.decode("latin-1")


class _Tokens:
    """Whitespace tokens of the hierarchy, each with its line number."""

    def __init__(self, lines: list[str], source: str):
        self.items = [(tok, no) for no, line in enumerate(lines, 1) for tok in line.split()]
        self.pos = 0
        self.source = source

    def error(self, message: str, line: int | None = None) -> DataError:
        if line is None:
            line = self.items[min(self.pos, len(self.items) - 1)][1] if self.items else 1
        return DataError(message, self.source, f"line {line}")

    def peek(self) -> tuple[str, int] | None:
        return self.items[self.pos] if self.pos < len(self.items) else None

    def next(self, what: str, opened: tuple[str, int] | None = None) -> tuple[str, int]:
        if self.pos >= len(self.items):
            where = (f" inside {opened[0]} (opened at line {opened[1]})" if opened else "")
            last = self.items[-1][1] if self.items else 1
            raise self.error(f"file ends{where} before 'MOTION'; expected {what} "
                             "(truncated file?)", last)
        self.pos += 1
        return self.items[self.pos - 1]

    def expect(self, word: str, opened=None) -> int:
        tok, line = self.next(f"'{word}'", opened)
        if tok != word:
            raise self.error(f"found {tok!r}; expected {word!r}", line)
        return line

    def numbers(self, count: int, what: str, opened) -> np.ndarray:
        out = []
        for _ in range(count):
            tok, line = self.next(f"{count} numbers for {what}", opened)
            try:
                out.append(float(tok))
            except ValueError:
                raise self.error(f"{what}: {tok!r} is not a number; expected {count} numbers",
                                 line) from None
        values = np.array(out)
        if not np.isfinite(values).all():
            raise self.error(f"{what}: non-finite value in {out}; expected finite numbers", line)
        return values


def _parse_channels(tokens: _Tokens, joint_name: str, opened) -> tuple[tuple[str, ...], int]:
    line = tokens.expect("CHANNELS", opened)
    tok, _ = tokens.next("the channel count", opened)
    if not tok.isdigit():
        raise tokens.error(f"CHANNELS of {joint_name!r}: count {tok!r} is not a whole number", line)
    count = int(tok)
    # Names are taken from the rest of the CHANNELS line, so a miscount is caught here
    # rather than shifting every later column.
    names = []
    while (nxt := tokens.peek()) is not None and nxt[1] == line:
        names.append(tokens.next("a channel name")[0])
    if len(names) != count:
        raise tokens.error(f"CHANNELS of {joint_name!r} declares {count} channels but lists "
                           f"{len(names)} ({' '.join(names) or 'none'}); the count must match "
                           "the names", line)
    seen = set()
    for name in names:
        m = _CHANNEL.match(name)
        if m is None:
            raise tokens.error(f"CHANNELS of {joint_name!r}: unknown channel {name!r}; expected "
                               "Xposition, Yposition, Zposition, Xrotation, Yrotation or Zrotation",
                               line)
        key = name.lower()
        if key in seen:
            raise tokens.error(f"CHANNELS of {joint_name!r}: channel {name!r} listed twice", line)
        seen.add(key)
    return tuple(names), line


def _parse_hierarchy(tokens: _Tokens) -> list[BvhJoint]:
    first = tokens.peek()
    if first is None:
        raise DataError("empty file; expected a BVH file starting with 'HIERARCHY'", tokens.source)
    if first[0] != "HIERARCHY":
        raise tokens.error(f"found {first[0]!r}; expected 'HIERARCHY' as the first word of a "
                           "BVH file", first[1])
    tokens.next("HIERARCHY")
    joints: list[BvhJoint] = []
    column = 0
    # Explicit stack instead of recursion: deep hierarchies cannot hit the recursion limit.
    tok, line = tokens.next("'ROOT'")
    if tok != "ROOT":
        raise tokens.error(f"found {tok!r}; expected 'ROOT <name>'", line)
    pending: list[tuple[str, int, int]] = [("ROOT", line, -1)]
    stack: list[int] = []
    while pending or stack:
        if pending:
            kind, line, parent = pending.pop()
            name, _ = tokens.next(f"the name of the {kind}")
            if name in ("{", "}"):
                raise tokens.error(f"{kind} without a name; expected '{kind} <name>'", line)
            if name in {j.name for j in joints}:
                raise tokens.error(f"joint name {name!r} used twice; expected unique names", line)
            opened = (f"{kind} {name}", line)
            tokens.expect("{", opened)
            tokens.expect("OFFSET", opened)
            offset = tokens.numbers(3, f"OFFSET of {name!r}", opened)
            channels, _ = _parse_channels(tokens, name, opened)
            joints.append(BvhJoint(name, parent, offset, channels, line, column))
            column += len(channels)
            stack.append(len(joints) - 1)
            continue
        current = joints[stack[-1]]
        opened = (f"joint {current.name}", current.line)
        tok, line = tokens.next("'JOINT', 'End Site' or '}'", opened)
        if tok == "JOINT":
            pending.append(("JOINT", line, stack[-1]))
        elif tok == "End":
            tokens.expect("Site", opened)
            tokens.expect("{", opened)
            tokens.expect("OFFSET", opened)
            current.end_sites.append(tokens.numbers(3, f"End Site OFFSET of {current.name!r}",
                                                    opened))
            tokens.expect("}", opened)
        elif tok == "}":
            stack.pop()
        elif tok == "MOTION":
            raise tokens.error(f"'MOTION' found while joint {current.name!r} (line "
                               f"{current.line}) is still open; a '}}' is missing", line)
        else:
            raise tokens.error(f"found {tok!r} in joint {current.name!r}; expected 'JOINT', "
                               "'End Site' or '}'", line)
    nxt = tokens.peek()
    if nxt is None:
        raise tokens.error("no MOTION section after the hierarchy; expected 'MOTION' "
                           "(truncated file?)")
    if nxt[0] == "ROOT":
        raise tokens.error("a second ROOT; biomotion reads files with one skeleton", nxt[1])
    if nxt[0] != "MOTION":
        raise tokens.error(f"found {nxt[0]!r} after the hierarchy; expected 'MOTION'", nxt[1])
    return joints


def _header_value(lines: list[str], start: int, label: str, source: str) -> tuple[str, int]:
    """The value after ``label`` on the first non-blank line at or after ``start``."""
    no = start
    while no < len(lines) and not lines[no].strip():
        no += 1
    if no >= len(lines) or not lines[no].strip().startswith(label):
        found = lines[no].strip()[:40] if no < len(lines) else "end of file"
        raise DataError(f"found {found!r}; expected '{label} <value>' in the MOTION section",
                        source, f"line {min(no, len(lines) - 1) + 1}")
    return lines[no].strip()[len(label):].strip(), no


def _parse_motion(lines: list[str], motion_line: int, joints: list[BvhJoint],
                  source: str) -> tuple[float, np.ndarray]:
    rest = lines[motion_line].split()[1:]
    if rest:
        raise DataError(f"unexpected {' '.join(rest)!r} after 'MOTION'", source,
                        f"line {motion_line + 1}")
    text, frames_no = _header_value(lines, motion_line + 1, "Frames:", source)
    where = f"line {frames_no + 1}"
    if not re.fullmatch(r"[+-]?\d+", text):
        raise DataError(f"Frames: {text!r} is not a whole number", source, where)
    n_frames = int(text)
    if n_frames <= 0:
        raise DataError(f"Frames: {n_frames}: the file has no motion; expected at least 1 frame",
                        source, where)
    if n_frames > MAX_READ_FRAMES:
        raise DataError(f"Frames: {n_frames}; a trial read may have at most {MAX_READ_FRAMES} "
                        "frames (docs/security.md): cut the trial to its running part",
                        source, where)
    text, time_no = _header_value(lines, frames_no + 1, "Frame Time:", source)
    try:
        frame_time = float(text)
    except ValueError:
        raise DataError(f"Frame Time: {text!r} is not a number; expected seconds per frame",
                        source, f"line {time_no + 1}") from None
    if not (np.isfinite(frame_time) and frame_time > 0):
        raise DataError(f"Frame Time: {frame_time!r}; expected a positive number of seconds",
                        source, f"line {time_no + 1}")
    check_frame_time(frame_time, source, f"line {time_no + 1}", what="Frame Time:")

    channels = [f"{j.name} {c}" for j in joints for c in j.channels]
    n_channels = len(channels)
    rows = []
    for no, line in enumerate(lines[time_no + 1:], time_no + 2):
        count = len(line.split())
        if not count:
            continue
        if count != n_channels:
            raise DataError(f"frame line has {count} values; expected {n_channels}, one per "
                            "channel declared in the HIERARCHY", source, f"line {no}")
        if len(rows) == n_frames:  # stop reading: more lines than declared
            raise DataError(f"'Frames: {n_frames}' but more frame lines follow (line {no} "
                            f"would be frame {n_frames + 1}); the count must match the lines",
                            source, where)
        rows.append((no, line))
    if len(rows) != n_frames:
        span = f"lines {rows[0][0]}-{rows[-1][0]}" if rows else "none"
        raise DataError(f"'Frames: {n_frames}' but {len(rows)} frame lines follow ({span}); "
                        "the count must match the lines (truncated file?)", source, where)
    if n_channels == 0:
        return frame_time, np.zeros((n_frames, 0))
    try:
        data = np.array(" ".join(line for _, line in rows).split(), dtype=float)
    except ValueError:
        data = None
    if data is None:
        for no, line in rows:
            for col, tok in enumerate(line.split()):
                try:
                    float(tok)
                except ValueError:
                    raise DataError(f"value {tok!r} is not a number (channel "
                                    f"{channels[col]!r}); expected a decimal number",
                                    source, f"line {no}, column {col + 1}") from None
    data = data.reshape(n_frames, n_channels)
    bad = ~np.isfinite(data)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        raise DataError(f"non-finite value {data[row, col]} (channel {channels[col]!r}); "
                        "expected finite numbers (fill gaps before export)",
                        source, f"line {rows[row][0]}, column {col + 1}")
    huge = np.abs(data) > MAX_ABS_VALUE
    if huge.any():
        row, col = np.argwhere(huge)[0]
        raise DataError(f"value {data[row, col]:g} (channel {channels[col]!r}); expected at most "
                        f"{MAX_ABS_VALUE:g} in magnitude: these numbers are not a motion",
                        source, f"line {rows[row][0]}, column {col + 1}")
    return frame_time, data


def parse_bvh(path) -> ParsedBvh:
    """Parse a BVH file without mapping it (raw hierarchy and channel values).

    Raises
    ------
    DataError
        Naming the file, the line (and column) and what is wrong.
    """
    path = Path(path)
    source = str(path)
    lines = _read_text(path).splitlines()
    motion_line = next((no for no, line in enumerate(lines)
                        if line.split()[:1] == ["MOTION"]), len(lines))
    tokens = _Tokens(lines[:motion_line + 1], source)
    joints = _parse_hierarchy(tokens)
    frame_time, data = _parse_motion(lines, motion_line, joints, source)
    return ParsedBvh(joints=joints, frame_time=frame_time, data=data, source=source)


def read_bvh(path, *, mapping="auto", length_unit="cm") -> Motion:
    """Read a BVH file into the canonical skeleton.

    Parameters
    ----------
    path : str or Path
    mapping : {"auto", "mvn", "cmu", "mixamo"} or dict
        How joint names map onto :data:`biomotion.SEGMENTS`.  ``"auto"`` picks
        the table of :data:`MAPPINGS` that knows most of the file's names and
        composes unknown joints into their mapped children; a table name is
        strict (unknown names raise); a dict ``{file joint: segment or None}``
        maps the listed joints and composes the others.
    length_unit : {"cm", "m", "mm", "in"} or float
        Unit of the file's offsets and positions (or metres per unit).  A
        standing adult's root height is about 90 in cm, 0.9 in m, 900 in mm
        and 35 in inches; an implied body height outside 0.5-2.6 m raises.

    Returns
    -------
    Motion
        ``values`` shape (n_frames, 72); segments without a source joint are
        neutral (0) and unobserved.  ``skeleton`` is read from the offsets when
        the file has the canonical hierarchy and rest pose, else ``None``.

    Raises
    ------
    DataError
        Malformed file (file, line, column), unknown joints under a strict
        mapping, an implausible length unit, a ``Frame Time`` outside
        0.001-1 s (e.g. milliseconds), or rotations that look like radians
        (every angle within +-pi while a joint moves by 0.8 or more).
    """
    scale = _scale(length_unit)
    parsed = parse_bvh(path)
    motion = to_canonical(parsed, mapping, scale)
    rot = np.array([not v.startswith("Pelvis.t") for v in VARIABLES]) & motion.observed
    check_angle_units(motion.values[:, rot], [v for v, r in zip(VARIABLES, rot) if r],
                      motion.source, declared="degrees",
                      fix=" (BVH rotations are degrees: convert the file's rotation channels)")
    return motion


# --------------------------------------------------------------------- writing

def _fmt(values, precision: int) -> str:
    return " ".join(f"{v:.{precision}f}" for v in values)


def _hierarchy(skeleton: Skeleton, scale: float, precision: int) -> list[str]:
    children = {s: [c for c in SEGMENTS if PARENTS[c] == s] for s in SEGMENTS}
    lines = ["HIERARCHY"]

    def emit(seg: str, depth: int) -> None:
        pad = "\t" * depth
        j = SEGMENTS.index(seg)
        if PARENTS[seg] is None:
            # World position lives in the channels; see the module docstring.
            lines.extend([f"ROOT {seg}", "{", f"\tOFFSET {_fmt((0.0, 0.0, 0.0), precision)}",
                          "\tCHANNELS 6 Xposition Yposition Zposition "
                          "Zrotation Xrotation Yrotation"])
        else:
            lines.extend([f"{pad}JOINT {seg}", f"{pad}{{",
                          f"{pad}\tOFFSET {_fmt(skeleton.offsets[j] / scale, precision)}",
                          f"{pad}\tCHANNELS 3 Zrotation Xrotation Yrotation"])
        if seg in _LEAVES:
            site = skeleton.end_sites[seg] / scale
            lines.extend([f"{pad}\tEnd Site", f"{pad}\t{{",
                          f"{pad}\t\tOFFSET {_fmt(site, precision)}", f"{pad}\t}}"])
        for child in children[seg]:
            emit(child, depth + 1)
        lines.append(f"{pad}}}")

    emit(SEGMENTS[0], 0)
    return lines


def bvh_string(motion: Motion, *, skeleton: Skeleton | None = None, length_unit="cm",
               precision: int = 6) -> str:
    """The motion as BVH text in the canonical hierarchy.

    Parameters
    ----------
    motion : Motion
        ``values`` shape (n_frames, 72).
    skeleton : Skeleton, optional
        Offsets to write; default ``motion.skeleton`` or
        ``Skeleton.from_height(1.75)``.
    length_unit : {"cm", "m", "mm", "in"} or float
        Unit of offsets and root positions in the file.
    precision : int
        Decimals of every number (6 keeps a round trip within 1e-6).

    Returns
    -------
    str
        Root channels ``Xposition Yposition Zposition Zrotation Xrotation
        Yrotation``, other joints ``Zrotation Xrotation Yrotation``, End Sites
        for the head, hands and toes, ``Frame Time`` = ``motion.frame_time``.
    """
    if not isinstance(motion, Motion):
        raise TypeError(f"motion is a {type(motion).__name__}; expected a biomotion.Motion")
    skeleton = skeleton or motion.skeleton or Skeleton.from_height(1.75)
    if not isinstance(skeleton, Skeleton):
        raise TypeError(f"skeleton is a {type(skeleton).__name__}; expected a biomotion.Skeleton")
    if not (isinstance(precision, (int, np.integer)) and 1 <= precision <= 15):
        raise ValueError(f"precision={precision!r}; expected a whole number of decimals, 1-15")
    scale = _scale(length_unit)
    data = np.array(motion.values, dtype=float)
    data[:, :3] = (skeleton.offsets[0] + data[:, :3]) / scale
    # Rounding first, then adding 0.0, turns -0.0 into 0.0 so no "-0.000000" appears.
    data = np.round(data, precision) + 0.0
    n, width = data.shape
    # One C-level format call for the whole block: ~100x faster than a loop per value.
    row = " ".join([f"%.{precision}f"] * width)
    body = ((row + "\n") * n) % tuple(data.ravel().tolist())
    head = _hierarchy(skeleton, scale, precision)
    head += ["MOTION", f"Frames: {n}", f"Frame Time: {motion.frame_time:.12g}"]
    return "\n".join(head) + "\n" + body


def write_bvh(motion: Motion, path, *, skeleton: Skeleton | None = None, length_unit="cm",
              precision: int = 6) -> None:
    """Write :func:`bvh_string` to ``path`` atomically (same parameters)."""
    text = bvh_string(motion, skeleton=skeleton, length_unit=length_unit, precision=precision)
    with atomic_write(path, newline="\n") as fh:
        fh.write(text)
