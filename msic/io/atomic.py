"""Atomic file output: a temp file beside the target, then ``os.replace``.

A reader never sees a half-written file, and a failure leaves none behind.
Paths are checked before the work starts (:func:`check_output_path`).
"""

from __future__ import annotations

import io
import os
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from msic.errors import InputError

__all__ = ["PSEUDO_FS", "atomic_write", "atomic_write_csv", "atomic_write_text",
           "check_output_path"]

PSEUDO_FS = ("/proc", "/sys", "/dev")


def check_output_path(path: str | os.PathLike[str], name: str = "output") -> Path:
    """The target as a Path, checked before the work starts so that a long run does not
    end in a write that fails.

    Parameters
    ----------
    path : str or path-like
        The file to be written.
    name : str
        The option that named it, for the error message.

    Returns
    -------
    Path

    Raises
    ------
    InputError
        Its folder missing, read-only or on a kernel pseudo-filesystem, or the target a folder.
    """
    p = Path(path)
    folder = p.parent if str(p.parent) else Path(".")
    if not folder.is_dir():
        raise InputError(name, str(path), "a path in an existing folder "
                          f"({folder} does not exist)")
    if p.is_dir():
        raise InputError(name, str(path), "a file path, not a folder")
    real = folder.resolve()
    if any(real == Path(v) or Path(v) in real.parents for v in PSEUDO_FS):
        raise InputError(name, str(path), "a path on a real filesystem",
                          f"{real} is under a kernel pseudo-filesystem")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(name, str(path), "a path in a folder this process can write",
                          f"{folder} is read-only or not ours")
    return p


def atomic_write(path: str | os.PathLike[str], write: Callable[[str], None],
                 name: str = "output") -> Path:
    """Call ``write(tmp_path)`` and move the result onto ``path`` only if it succeeded.

    Parameters
    ----------
    path : str or path-like
        The target file.
    write : callable
        Writes the whole file to the temporary path it is given.
    name : str
        The option that named ``path``, for the error message.

    Returns
    -------
    Path
        The target.

    Raises
    ------
    InputError
        ``path`` cannot be written (:func:`check_output_path`); whatever ``write``
        raises passes through, the temporary file removed.
    """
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
    """:func:`atomic_write` of ``text`` (UTF-8, ``\\n`` line ends, synced to disk).

    Parameters
    ----------
    path : str or path-like
    text : str
    name : str
        The option that named ``path``.

    Returns
    -------
    Path

    Raises
    ------
    InputError
        ``path`` cannot be written.
    """
    def _w(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())

    return atomic_write(path, _w, name)


def atomic_write_csv(path: str | os.PathLike[str], columns: Mapping[str, ArrayLike],
                     name: str = "csv") -> Path:
    """Equal-length columns as CSV: a header line of their names, then ``%.10g`` rows.

    Parameters
    ----------
    path : str or path-like
    columns : mapping of str to array
        Column name to its samples, in file order.
    name : str
        The option that named ``path``.

    Returns
    -------
    Path

    Raises
    ------
    InputError
        ``path`` cannot be written.
    """
    buf = io.StringIO()
    buf.write(",".join(columns) + "\n")
    np.savetxt(buf, np.column_stack(list(columns.values())), delimiter=",", fmt="%.10g")
    return atomic_write_text(path, buf.getvalue(), name=name)
