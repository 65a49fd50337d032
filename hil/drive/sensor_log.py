"""An external sensor's live CSV log, as the virtual drive's crane would give one.

A drive without the crane's sensor objects is calibrated from a sensor of the
user's (an inclinometer on the hook, a level probe) that logs to a CSV on its
own clock: its own sample rate, its own time origin, unknown to the drive and
the master.  :class:`SensorLog` is that logger for tests and demos: attached to
the virtual drive it samples the crane's outputs at its own instants (linear
between two drive cycles: at 1 kHz and 60 rad/s the error is ~(w T)^2 / 8 =
5e-4 of the amplitude, well under a sensor's noise), adds its own white noise
and appends ``t,theta,eta`` lines, flushed every ``flush_s`` of its clock.

Its clock reads ``clock0 + (1 + drift_ppm 1e-6) c T`` after the drive's cycle
``c`` (period ``T``): what ``msic-hil calibrate --csv`` must find out itself.
With ``jitter`` its samples are taken late by up to that fraction of a period
(a logger polled by an operating system), each stamped with its true instant:
irregular, as real logs are.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import numpy as np

from msic.errors import InputError, check_positive
from msic_hil.drive.sensors import keyed_normal

__all__ = ["SensorLog", "open_sensor_log", "sensor_log_options"]


class SensorLog:
    """A logger appending ``t,theta,eta`` at ``rate`` Hz of its own clock to ``path``.

    Parameters
    ----------
    path : str or Path
        The CSV (created, or truncated, with its header line).
    rate : float
        Samples per second of the logger's clock.
    clock0 : float
        Its clock's reading at drive cycle 0, s.
    noise : (float, float)
        White noise std of its theta (rad) and eta (m).
    seed : int
        Of the noise (sample ``j``'s is a function of the seed and ``j`` alone).
    drift_ppm : float
        Its clock's rate error against the drive's, parts per million.
    flush_s : float
        Logger seconds between flushes (the log's latency).
    jitter : float
        Each sample late by a fraction of a period in [0, jitter) (a fixed hash of its
        index: reproducible), 0 <= jitter < 1.

    Raises
    ------
    InputError
        A rate, noise or flush interval out of range; a path that cannot be written.
    """

    def __init__(self, path: str | Path, rate: float = 250.0, clock0: float = 0.0,
                 noise: tuple[float, float] = (0.0, 0.0), seed: int = 0,
                 drift_ppm: float = 0.0, flush_s: float = 0.02, jitter: float = 0.0) -> None:
        self.rate = check_positive("sensor-log-rate", rate, "Hz")
        check_positive("flush_s", flush_s, "s")
        if not math.isfinite(clock0):
            raise InputError("sensor-log-clock", clock0, "a finite clock reading, s")
        if not (math.isfinite(drift_ppm) and abs(drift_ppm) < 1e4):
            raise InputError("sensor-log-drift", drift_ppm, "|drift| below 10000 ppm")
        if not 0 <= jitter < 1:
            raise InputError("sensor-log-jitter", jitter, "a fraction of a period in [0, 1)")
        self.jitter = float(jitter)
        std = np.asarray(noise, dtype=float)
        if std.shape != (2,) or not (np.all(np.isfinite(std)) and np.all(std >= 0)):
            raise InputError("sensor-log-noise", list(np.ravel(std)), "two standard "
                             "deviations >= 0: theta (rad), eta (m)")
        self.clock0, self.scale, self.std = float(clock0), 1.0 + drift_ppm * 1e-6, std
        self.flush_s = flush_s
        self.seed = int(seed)
        self._blocks: dict[int, np.ndarray] = {}
        try:
            self._f: IO[str] | None = open(path, "w", encoding="ascii")  # noqa: SIM115
        except OSError as exc:
            raise InputError("sensor-log", str(path), f"a file that can be written ({exc})") \
                from None
        self._f.write("t,theta,eta\n")
        self._f.flush()
        self._prev: tuple[float, float, float] | None = None   # (clock, theta, eta)
        self._next = 0                   # the next sample's index: its instant is j / rate
        self._flushed = -math.inf
        self.samples = 0

    def observe(self, cycle: int, period: float, outputs: tuple[float, float]) -> None:
        """The crane's outputs after drive cycle ``cycle``: the samples due since the last."""
        if self._f is None:
            return
        now = self.clock0 + self.scale * cycle * period
        th, et = outputs
        prev, self._prev = self._prev, (now, th, et)
        if prev is None:
            self._next = math.ceil(now * self.rate - 1e-6)
            return
        last = math.floor(now * self.rate + 1e-6)
        if now <= prev[0] or last < self._next:
            return
        # instants from an integer count: a sum of periods would drift at a Unix clock's
        # magnitude (its ulp is 2.4e-7 s)
        j = np.arange(self._next, last + 1)
        ts = j / self.rate
        if self.jitter:
            # Knuth's multiplicative hash of the index (uint64 wraps: no overflow at a Unix
            # clock's index, ~3e11)
            h = (j.astype(np.uint64) * np.uint64(2654435761)) % np.uint64(4294967296)
            late = h / 4294967296.0 * self.jitter / self.rate
            due = ts + late <= now
            j, ts = j[due], ts[due] + late[due]
            last = int(j[-1]) if j.size else self._next - 1
            if not j.size:
                return
        n = ts.size
        f = np.clip((ts - prev[0]) / (now - prev[0]), 0.0, 1.0)
        y = np.array([prev[1] + f * (th - prev[1]), prev[2] + f * (et - prev[2])])
        if self.std.any():
            # each sample's noise keyed by its index (its instant on the logger's clock),
            # never by how many were drawn before
            y += self.std[:, None] * np.array([keyed_normal(self.seed, int(k), 2,
                                                            self._blocks) for k in j]).T
        self._f.write("".join(f"{t:.6f},{a:.9g},{b:.9g}\n" for t, a, b in zip(ts, *y,
                                                                           strict=True)))
        self.samples += n
        self._next = last + 1
        if now - self._flushed >= self.flush_s:
            self._f.flush()
            self._flushed = now

    def close(self) -> None:
        """Flush and close (every sample taken is in the file)."""
        if self._f is not None:
            self._f.flush()
            self._f.close()
            self._f = None


def open_sensor_log(path: str, rate: float, clock0: float | None, noise: str | None,
                    seed: int = 0, jitter: float = 0.0, drift_ppm: float = 0.0) -> SensorLog:
    """The logger a ``--sensor-log`` option set asks for.

    Parameters
    ----------
    path : str
    rate : float
        Hz.
    clock0 : float, optional
        Its clock's reading at drive cycle 0 [the Unix time now: a PC logger's clock].
    noise : str, optional
        ``THETA,ETA`` standard deviations [none].
    seed : int
    jitter, drift_ppm : float
        As :class:`SensorLog`.

    Returns
    -------
    SensorLog

    Raises
    ------
    InputError
        As :class:`SensorLog`, or noise that is not two numbers.
    """
    import time

    from msic_hil.drive.sensors import noise_pair

    std = noise_pair(noise)
    return SensorLog(path, rate, time.time() if clock0 is None else clock0, std, seed,
                     drift_ppm=drift_ppm, jitter=jitter)


def sensor_log_options(prefix: str, who: str) -> Callable[[Any], Any]:
    """The ``--{prefix}sensor-log*`` click options, one set for every command that runs a
    virtual drive; the command gets ``sensor_log``, ``sensor_log_rate``, ``_clock``,
    ``_noise``, ``_drift``, ``_jitter`` (:func:`open_sensor_log`'s).

    Parameters
    ----------
    prefix : str
        Before each flag (``drive-`` for the in-process drive of ``msic-hil calibrate``).
    who : str
        The help's first words ("Also write", "In-process drive:").

    Returns
    -------
    decorator
    """
    import click

    f = f"--{prefix}sensor-log"
    opts = [
        click.option(f, "sensor_log", default=None, type=click.Path(dir_okay=False),
                     help=f"{who} an external sensor's log of the crane: a live CSV t,theta,eta "
                          "on a clock of its own, written as the drive runs (read by msic-hil "
                          "calibrate --csv; for a drive with no sensor objects, --eds)."),
        click.option(f"{f}-rate", "sensor_log_rate", type=float, default=250.0,
                     show_default=True, help="Its samples per second."),
        click.option(f"{f}-clock", "sensor_log_clock", type=float, default=None,
                     help="Its clock at the drive's first cycle, s [the Unix time]."),
        click.option(f"{f}-noise", "sensor_log_noise", default=None, metavar="THETA,ETA",
                     help="Its white noise std, rad and m [none]."),
        click.option(f"{f}-drift", "sensor_log_drift", type=float, default=0.0,
                     show_default=True, help="Its clock's rate error, ppm."),
        click.option(f"{f}-jitter", "sensor_log_jitter", type=float, default=0.0,
                     show_default=True, help="Each sample late by up to this fraction of its "
                                             "period (stamped as taken: an irregular log)."),
    ]

    def add(cmd: Any) -> Any:
        for o in reversed(opts):
            cmd = o(cmd)
        return cmd

    return add
