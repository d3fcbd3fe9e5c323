"""Reading a text file a user named, bounded: a regular file of at most ``limit`` bytes.

``/dev/zero`` named as a config or a map used to be read until memory ran out; a device, a pipe
or an oversize file is now one line naming it, before a byte is read.
"""

from __future__ import annotations

import stat
from pathlib import Path

from companion.errors import InputError


def read_bounded(path: Path, limit: int, error: type[InputError]) -> bytes:
    """The bytes of ``path``, or ``error`` with one line saying why it cannot be read."""
    try:
        info = path.stat()
        if not stat.S_ISREG(info.st_mode):
            raise error(f"{path}: not a regular file")
        if info.st_size > limit:
            raise error(f"{path}: {info.st_size} bytes, more than the {limit} this reads")
        with path.open("rb") as f:
            data = f.read(limit + 1)
    except OSError as exc:
        raise error(f"{path}: cannot read ({exc.strerror})") from None
    if len(data) > limit:  # grew while being read
        raise error(f"{path}: more than the {limit} bytes this reads")
    return data
