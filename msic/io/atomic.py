"""Atomic file output: a temp file beside the target, then ``os.replace``.

A reader never sees a half-written file, and a failure leaves none behind.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path

from msic.errors import DesignError

PSEUDO_FS = ("/proc", "/sys", "/dev")


def check_output_path(path: str | os.PathLike[str], name: str = "output") -> Path:
    """The target as a Path, or a DesignError if it cannot be written: its folder missing,
    read-only or a kernel pseudo-filesystem, or the target a folder.  Called before the
    work starts, so a long run does not end in a write that fails."""
    p = Path(path)
    folder = p.parent if str(p.parent) else Path(".")
    if not folder.is_dir():
        raise DesignError(name, str(path), "a path in an existing folder "
                          f"({folder} does not exist)")
    if p.is_dir():
        raise DesignError(name, str(path), "a file path, not a folder")
    real = folder.resolve()
    if any(real == Path(v) or Path(v) in real.parents for v in PSEUDO_FS):
        raise DesignError(name, str(path), "a path on a real filesystem",
                          f"{real} is under a kernel pseudo-filesystem")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise DesignError(name, str(path), "a path in a folder this process can write",
                          f"{folder} is read-only or not ours")
    return p


def atomic_write(path: str | os.PathLike[str], write: Callable[[str], None],
                 name: str = "output") -> Path:
    """Call ``write(tmp_path)`` and move the result onto ``path`` only if it succeeded."""
    p = check_output_path(path, name)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp" + p.suffix, dir=p.parent or ".")
    os.close(fd)
    # mkstemp makes 0600; give the file the mode an ordinary open() would (0666 & ~umask)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    try:
        write(tmp)
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return p


def atomic_write_text(path: str | os.PathLike[str], text: str, name: str = "output") -> Path:
    def _w(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())

    return atomic_write(path, _w, name)
