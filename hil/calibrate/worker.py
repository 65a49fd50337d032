"""The calibration's design step in a process of its own, over pipes.

Identification and design hold the interpreter for seconds on a slow host; in
the stream's process that starves the stream thread and the drive's watchdog
faults.  A :class:`concurrent.futures.ProcessPoolExecutor` would do, but it
needs POSIX semaphores (``/dev/shm``), which small systems (the emulated
SocketCAN guest here) lack, so this is a child Python: pickled ``(args)`` in on
its stdin, pickled ``("ok", result)`` or ``("error", exception)`` out on a pipe
of its own (a length-prefixed frame on an inherited descriptor, ``--reply-fd``).
Its fd 1 and fd 2 are another pipe, read here: a native library that prints
(LAPACK's ``xerbla`` writes to fd 1) cannot corrupt a reply, and what it printed
is kept as :attr:`DesignWorker.output`, shown as a warning.

The child runs in a session of its own and ignores SIGINT: Ctrl-C to the
terminal's process group reaches the session's process alone, which stops the
stream and ends the child (:meth:`DesignWorker.close`).
"""

from __future__ import annotations

import os
import pickle
import select
import signal
import struct
import subprocess
import sys
import time
from collections.abc import Callable
from typing import Any

__all__ = ["OUTPUT_KEPT", "READY", "DesignWorker", "WorkerAborted", "main"]

READY = b"R"
OUTPUT_KEPT = 4000
"""Characters of the child's own printing kept (the rest is counted)."""
_POLL_S = 0.05
"""A wait for the child looks at its abort condition this often (SIGINT within 1 s)."""
_HEAD = struct.Struct("<Q")


class WorkerAborted(Exception):
    """The wait for the worker was abandoned (the session is stopping); the child is ended."""


class DesignWorker:
    """A child process running :func:`msic_hil.calibrate.design.design_from_record`.

    ``background``: at the lowest priority (nice 19), for a stream in real time; a stream
    in virtual time (the in-process drive, as fast as it answers) has no deadline, and a
    niced child would wait for it (seen: 112 s for a 4 s design on a loaded host).
    ``job``: the function run, as ``"module:name"`` (tests run others)."""

    def __init__(self, timeout: float = 300.0, background: bool = True,
                 job: str = "msic_hil.calibrate.design:design_from_record") -> None:
        r, w = os.pipe()
        cmd = [sys.executable, "-m", "msic_hil.calibrate.worker", "--reply-fd", str(w),
               "--job", job] + ([] if background else ["--foreground"])
        try:
            # fd 1 and 2 of the child: the capture pipe (Popen dup2s it onto both)
            self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                         stderr=subprocess.STDOUT, pass_fds=(w,),
                                         start_new_session=True)
        finally:
            os.close(w)
        self._reply = r
        assert self.proc.stdout is not None
        self._capture = self.proc.stdout.fileno()
        os.set_blocking(self._capture, False)
        self.timeout = timeout
        self._text = bytearray()
        self._dropped = 0
        self._busy = False
        self._capture_open = True
        self.output: list[str] = []
        """What the child printed (its own or a native library's output), one entry per
        job (and one for its start-up), taken by :meth:`take_output`."""

    # ---- the child's printing ------------------------------------------------------
    def _drain(self) -> None:
        while True:
            try:
                chunk = os.read(self._capture, 65536)
            except BlockingIOError:
                return
            except OSError:
                chunk = b""
            if not chunk:
                self._capture_open = False
                return
            room = max(OUTPUT_KEPT - len(self._text), 0)
            self._text += chunk[:room]
            self._dropped += max(len(chunk) - room, 0)

    def _collect(self) -> None:
        self._drain()
        text = self._text.decode("utf-8", errors="replace").strip()
        if text:
            more = f" (and {self._dropped} bytes more)" if self._dropped else ""
            self.output.append(" / ".join(ln.strip() for ln in text.splitlines()
                                          if ln.strip()) + more)
        self._text, self._dropped = bytearray(), 0

    def take_output(self) -> list[str]:
        """What the child printed since the last call (each entry one job's)."""
        out, self.output = self.output, []
        return out

    # ---- replies ---------------------------------------------------------------------
    def _wait_reply(self, timeout: float | None, abort: Callable[[], bool] | None) -> None:
        """Until the reply pipe is readable, draining the capture meanwhile (a child that
        prints more than a pipe holds would otherwise block)."""
        end = None if timeout is None else time.monotonic() + timeout
        while True:
            # (a dead child's reply pipe reads EOF: readable, so this ends)
            fds = [self._reply] + ([self._capture] if self._capture_open else [])
            r, _, _ = select.select(fds, [], [], _POLL_S)
            if self._capture in r:
                self._drain()
            if self._reply in r:
                return
            if abort is not None and abort():
                self.kill()
                raise WorkerAborted("the session stopped while the design worker ran")
            if end is not None and time.monotonic() > end:
                raise RuntimeError(f"the design worker did not answer within {timeout:g} s")

    def _read_exact(self, n: int) -> bytes:
        buf = bytearray()
        while len(buf) < n:
            chunk = os.read(self._reply, n - len(buf))
            if not chunk:
                raise EOFError
            buf += chunk
        return bytes(buf)

    def _receive(self) -> Any:
        size = _HEAD.unpack(self._read_exact(_HEAD.size))[0]
        return pickle.loads(self._read_exact(size))

    def ready(self, abort: Callable[[], bool] | None = None) -> None:
        """Until the child has imported and run everything once (a warm-up design): on a host
        whose file system is slow (the emulated guest's) an import stalls every process, so
        none may happen once the stream runs.

        Raises
        ------
        RuntimeError
            The child did not come up.
        WorkerAborted
            ``abort()`` became true first.
        """
        self._wait_reply(self.timeout, abort)
        try:
            got = self._read_exact(1)
        except EOFError:
            got = b""
        self._collect()
        if got != READY:
            raise RuntimeError(f"the design worker did not start (exit {self.proc.poll()}"
                               + (f": {self.output[-1][:300]}" if self.output else "") + ")")

    def run(self, *args: Any, abort: Callable[[], bool] | None = None) -> Any:
        """The function's result for ``args``, or its exception raised here.

        Parameters
        ----------
        *args
            The job's arguments (pickled).
        abort : callable, optional
            Polled while waiting: true ends the child and raises :class:`WorkerAborted`.

        Raises
        ------
        RuntimeError
            The worker died.
        WorkerAborted
            ``abort()`` became true first.
        """
        assert self.proc.stdin is not None
        self._busy = True
        try:
            pickle.dump(args, self.proc.stdin)
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError):
            raise RuntimeError(f"the design worker died (exit {self.proc.wait()})") from None
        self._wait_reply(None, abort)
        try:
            status, value = self._receive()
        except EOFError:
            self._collect()
            said = f": {self.output[-1][:300]}" if self.output else ""
            raise RuntimeError(f"the design worker died (exit {self.proc.wait()}){said}") \
                from None
        self._busy = False
        self._collect()
        if status == "error":
            raise value
        return value

    def kill(self) -> None:
        """End the child now (a job it runs is abandoned)."""
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()
        self._busy = False

    def close(self) -> None:
        """End the child: at once if a job was abandoned, else on its closed stdin."""
        if self._busy:
            self.kill()
        if self.proc.stdin is not None:
            try:
                self.proc.stdin.close()
            except OSError:
                pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self._drain()
        if self.proc.stdout is not None:
            self.proc.stdout.close()
        os.close(self._reply)

    def __enter__(self) -> DesignWorker:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _send(fd: int, obj: Any) -> None:
    data = pickle.dumps(obj)
    os.write(fd, _HEAD.pack(len(data)))
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


def _flush_native() -> None:
    """C stdio's buffers into the capture before a reply: a native library's printf on a
    pipe is block-buffered and would otherwise show up jobs later, or never."""
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


def _arg(name: str, default: str | None = None) -> str | None:
    argv = sys.argv
    return argv[argv.index(name) + 1] if name in argv[:-1] else default


def main() -> None:
    """The child: one job per pickled request until stdin closes."""
    import importlib

    # Ctrl-C is the session's to handle (it stops the stream, then ends this process)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    reply = int(_arg("--reply-fd") or "-1")
    if reply < 0:
        sys.exit("msic_hil.calibrate.worker: --reply-fd FD is required (run by DesignWorker)")
    # background work: on a host with few cores the stream and the drive come first (its
    # imports alone are 20 s of CPU in the emulated guest, where they starved the stream)
    if hasattr(os, "nice") and "--foreground" not in sys.argv:
        os.nice(19)
    module, _, name = (_arg("--job") or "msic_hil.calibrate.design:design_from_record") \
        .partition(":")
    job = getattr(importlib.import_module(module), name)
    if module == "msic_hil.calibrate.design":
        from msic_hil.calibrate.design import warm_up

        try:
            warm_up()
        except Exception:       # a warm-up is only a warm-up: the real job reports its own
            pass
    sys.stdout.flush()
    _flush_native()
    os.write(reply, READY)
    while True:
        try:
            args = pickle.load(sys.stdin.buffer)
        except EOFError:
            return
        try:
            result: tuple[str, Any] = ("ok", job(*args))
        except Exception as exc:      # sent back and raised in the parent
            result = ("error", exc)
        sys.stdout.flush()
        sys.stderr.flush()
        _flush_native()
        try:
            _send(reply, result)
        except (pickle.PicklingError, TypeError, AttributeError) as exc:
            _send(reply, ("error", RuntimeError(f"the design's result could not be sent: "
                                                f"{exc}")))


if __name__ == "__main__":
    main()
