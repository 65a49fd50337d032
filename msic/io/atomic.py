"""Atomic file output: a temp file beside the target, then ``os.replace``.

A reader never sees a half-written file, and a failure leaves none behind.
Paths are checked before the work starts (:func:`check_output_path`).  Files that
belong together (a header and its source) are written all or nothing
(:func:`atomic_write_files`): every one to a temporary name first, renamed only
when all are written and synced, the old set put back if a rename fails.  A
write that fails (a full disk, a quota) is an :class:`~msic.errors.InputError`
naming the file and the system's reason, never a traceback.
"""

from __future__ import annotations

import io
import os
import tempfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from msic.errors import InputError

__all__ = ["PSEUDO_FS", "atomic_write", "atomic_write_contents", "atomic_write_csv",
           "atomic_write_files", "atomic_write_text", "atomic_write_texts", "check_output_path",
           "os_error"]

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


def os_error(name: str, path: str | os.PathLike[str], exc: OSError, kept: str) -> InputError:
    """A failed write as the one-line error: ``<name>=<path>: <the system's reason> (...)``.

    Parameters
    ----------
    name : str
        The option that named the file.
    path : str or path-like
        The file.
    exc : OSError
        What the system said.
    kept : str
        What is left on disk, for the hint.

    Returns
    -------
    InputError
    """
    reason = exc.strerror or type(exc).__name__
    return InputError(name, str(path), f"a file that can be written: {reason}", kept)


def _temp_beside(p: Path) -> str:
    """A new empty temporary file in ``p``'s folder, with the mode open() would give."""
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp" + p.suffix,
                               dir=p.parent or ".")
    os.close(fd)
    # mkstemp makes 0600; give the file the mode an ordinary open() would (0666 & ~umask)
    umask = os.umask(0)
    os.umask(umask)
    try:
        os.chmod(tmp, 0o666 & ~umask)
    except OSError:
        Path(tmp).unlink(missing_ok=True)
        raise
    return tmp


def _sync_folder(folder: Path) -> None:
    """Make the renames durable (best effort: not every filesystem syncs a folder)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write_files(files: Sequence[tuple[str | os.PathLike[str], Callable[[str], None]]],
                       name: str = "output") -> list[Path]:
    """Write several files all or nothing: each ``write(tmp_path)``, then every rename.

    Each file is written to a temporary name in its own folder; only when every
    one is written are they renamed onto their targets, in order.  If a write
    fails no target is touched; if a rename fails the targets already replaced
    get their old files back (kept as hard links until then), so the old set
    stays whole, or no set where there was none.  No temporary file is left.

    Parameters
    ----------
    files : sequence of (path, callable)
        Each target and the function that writes its whole content to the path given.
    name : str
        The option that named the files, for the error message.

    Returns
    -------
    list of Path
        The targets.

    Raises
    ------
    InputError
        A path that cannot be written (:func:`check_output_path`), or a write or rename
        that failed (a full disk): ``<name>=<path>: a file that can be written: <reason>``.
    """
    targets = [check_output_path(path, name) for path, _ in files]
    temps: list[str] = []
    backups: dict[Path, str] = {}
    done: list[Path] = []
    current = targets[0] if targets else Path()
    try:
        for p, (_, write) in zip(targets, files, strict=True):
            current = p
            temps.append(_temp_beside(p))
            write(temps[-1])
        for p in targets:
            if p.exists() and len(targets) > 1:
                current = p
                backups[p] = _temp_beside(p)
                Path(backups[p]).unlink()
                os.link(p, backups[p])
        for p, tmp in zip(targets, temps, strict=True):
            current = p
            os.replace(tmp, p)
            done.append(p)
    except BaseException as exc:
        for p in reversed(done):         # put the old set back, or remove the new files
            if p in backups:
                os.replace(backups.pop(p), p)
            else:
                p.unlink(missing_ok=True)
        for tmp in (*temps, *backups.values()):
            Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, OSError):
            kept = ("nothing written" if not done and not any(p.exists() for p in targets)
                    else "the files there before are kept")
            raise os_error(name, current, exc, kept) from None
        raise
    for b in backups.values():
        Path(b).unlink(missing_ok=True)
    for folder in {p.parent for p in targets}:
        _sync_folder(folder)
    return targets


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
        ``path`` cannot be written (:func:`check_output_path`), or the write failed
        (an OSError: a full disk), the old file kept; whatever else ``write`` raises
        passes through, the temporary file removed.
    """
    return atomic_write_files([(path, write)], name)[0]


def _text_writer(text: str) -> Callable[[str], None]:
    def _w(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())

    return _w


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
        ``path`` cannot be written, or the write failed (a full disk; the old file kept).
    """
    return atomic_write(path, _text_writer(text), name)


def atomic_write_texts(texts: Sequence[tuple[str | os.PathLike[str], str]],
                       name: str = "output") -> list[Path]:
    """:func:`atomic_write_files` of texts (UTF-8, ``\\n`` line ends, synced): all or none.

    Parameters
    ----------
    texts : sequence of (path, str)
        Each target and its text.
    name : str
        The option that named the files.

    Returns
    -------
    list of Path

    Raises
    ------
    InputError
        A path that cannot be written, or a write that failed (the old files kept).
    """
    return atomic_write_contents(texts, name)


def atomic_write_contents(contents: Sequence[tuple[str | os.PathLike[str], str | bytes]],
                          name: str = "output") -> list[Path]:
    """:func:`atomic_write_files` of texts (as :func:`atomic_write_texts`) and binary contents
    (bytes as they are, synced): all or none.

    Parameters
    ----------
    contents : sequence of (path, str or bytes)
        Each target and its content.
    name : str
        The option that named the files.

    Returns
    -------
    list of Path

    Raises
    ------
    InputError
        A path that cannot be written, or a write that failed (the old files kept).
    """
    return atomic_write_files([(p, _text_writer(c) if isinstance(c, str) else _bytes_writer(c))
                               for p, c in contents], name)


def _bytes_writer(data: bytes) -> Callable[[str], None]:
    def _w(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())

    return _w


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
