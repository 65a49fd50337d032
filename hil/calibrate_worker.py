"""The calibration's design step in a process of its own, over pipes.

Identification and design hold the interpreter for seconds on a slow host; in
the stream's process that starves the stream thread and the drive's watchdog
faults.  A :class:`concurrent.futures.ProcessPoolExecutor` would do, but it
needs POSIX semaphores (``/dev/shm``), which small systems (the emulated
SocketCAN guest here) lack, so this is a child Python on two pipes: pickled
``(args)`` in, pickled ``("ok", result)`` or ``("error", exception)`` out.
"""

from __future__ import annotations

import pickle
import subprocess
import sys
from typing import Any

__all__ = ["DesignWorker", "READY", "main"]

READY = b"R"


class DesignWorker:
    """A child process running :func:`msic_hil.calibrate_design.design_from_record`.

    ``background``: at the lowest priority (nice 19), for a stream in real time; a stream
    in virtual time (the in-process drive, as fast as it answers) has no deadline, and a
    niced child would wait for it (seen: 112 s for a 4 s design on a loaded host)."""

    def __init__(self, timeout: float = 300.0, background: bool = True) -> None:
        cmd = [sys.executable, "-m", "msic_hil.calibrate_worker"]
        self.proc = subprocess.Popen(cmd + ([] if background else ["--foreground"]),
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        self.timeout = timeout

    def ready(self) -> None:
        """Until the child has imported and run everything once (a warm-up design): on a host
        whose file system is slow (the emulated guest's) an import stalls every process, so
        none may happen once the stream runs.

        Raises
        ------
        RuntimeError
            The child did not come up.
        """
        assert self.proc.stdout is not None
        import select

        r, _, _ = select.select([self.proc.stdout], [], [], self.timeout)
        if not r or self.proc.stdout.read(1) != READY:
            raise RuntimeError(f"the design worker did not start within {self.timeout:g} s")

    def run(self, *args: Any) -> Any:
        """The function's result for ``args``, or its exception raised here.

        Raises
        ------
        RuntimeError
            The worker died.
        """
        assert self.proc.stdin is not None and self.proc.stdout is not None
        pickle.dump(args, self.proc.stdin)
        self.proc.stdin.flush()
        try:
            status, value = pickle.load(self.proc.stdout)
        except EOFError:
            raise RuntimeError(f"the design worker died (exit {self.proc.wait()})") from None
        if status == "error":
            raise value
        return value

    def close(self) -> None:
        """End the child (it exits on the closed pipe)."""
        if self.proc.stdin is not None:
            self.proc.stdin.close()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
        if self.proc.stdout is not None:
            self.proc.stdout.close()

    def __enter__(self) -> DesignWorker:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def main() -> None:
    """The child: one job per pickled request until stdin closes."""
    import os

    # background work: on a host with few cores the stream and the drive come first (its
    # imports alone are 20 s of CPU in the emulated guest, where they starved the stream)
    if hasattr(os, "nice") and "--foreground" not in sys.argv:
        os.nice(19)
    from msic_hil.calibrate_design import design_from_record, warm_up

    out = sys.stdout.buffer
    try:
        warm_up()
    except Exception:           # a warm-up is only a warm-up: the real job reports its own
        pass
    out.write(READY)
    out.flush()
    while True:
        try:
            args = pickle.load(sys.stdin.buffer)
        except EOFError:
            return
        try:
            reply: tuple[str, Any] = ("ok", design_from_record(*args))
        except Exception as exc:      # sent back and raised in the parent
            reply = ("error", exc)
        pickle.dump(reply, out)
        out.flush()


if __name__ == "__main__":
    main()
