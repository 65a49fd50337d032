"""Where ``msic-hil calibrate`` reads the load's motion: the drive's TPDOs, or an external log.

Both answer the planner in stream time (tick ``k`` at ``k / rate`` s):

- :class:`BusSource`: the sensor objects the drive sends each cycle (TPDO2, TPDO3),
  one sample a tick, NaN where a frame was lost;
- :class:`CsvSource`: an external sensor's live CSV (:class:`~msic_hil.calibrate.csv_tail.CsvTail`)
  on its own clock and rate.  Its delay (the log's time of stream tick 0) is not
  known; :meth:`CsvSource.free_record` bounds it from when the log was read (the log
  cannot be ahead of the drive, and trails it by at most ``lag_s``) and the design
  worker finds it in those bounds (:func:`msic.plant.identification.clock_align.align_clock`).
  Until then no window can be read.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from msic.errors import InputError
from msic_hil.calibrate.csv_tail import CsvTail
from msic_hil.master.stream.stops import StreamStopped

__all__ = ["BusSource", "CsvSource", "FreeRecord"]

PRE_ROLL_S = 0.5
"""Log seconds before the earliest possible start of the move kept in the fit's span: the
load at rest there pins where the move began."""


class FreeRecord:
    """The free response after the excitation and the whole span from rest, as recorded."""

    def __init__(self, t: np.ndarray, y: np.ndarray, span_t: np.ndarray, span_y: np.ndarray,
                 delay_range: tuple[float, float] | None, noise_gain: float = 1.0) -> None:
        self.t, self.y = t, y
        """Free response: times from its first sample, s; signals (S, n)."""
        self.span_t, self.span_y = span_t, span_y
        """The move and its free response: the source's clock (stream s, or the log's from
        its first sample: a Unix time's digits would leave no room for a delay's steps)."""
        self.delay_range = delay_range
        """Bounds of the log's time of stream tick 0 on ``span_t``'s clock (None: the
        stream's)."""
        self.noise_gain = noise_gain
        """What resampling the free response did to white noise (1: not resampled)."""


class BusSource:
    """The drive's sensor objects, sampled each tick (the stream's own clock)."""

    kind = "drive"

    def __init__(self, br: Any, names: tuple[str, ...], rate: float,
                 wait: Any) -> None:
        self.br, self.names, self.rate, self._wait = br, names, rate, wait

    def window(self, first: int, last: int) -> tuple[np.ndarray, np.ndarray]:
        """Stream ticks first..last: times (stream s) and signals (S, n), NaN where lost."""
        self._wait(self.br, last)
        ticks = np.arange(first, last + 1)
        y = np.vstack([self.br.sensor(("swing", "slosh")[i], ticks)
                       for i in range(len(self.names))])
        return ticks / self.rate, y

    def latest_tick(self) -> int:
        """The last stream tick whose samples are in (those of tick t are in once the
        feedback of tick t + 1 is: its TPDO1 follows t's sensor TPDOs on the bus)."""
        br = self.br
        return int(min(br.fb.last_cycle - (br.stream_cycle0 or 0) - 1, br.tick))

    def free_record(self, K: int, n_rec: int) -> FreeRecord:
        """Ticks K+1..K+n_rec (the free response) and 1..K+n_rec (the span, lost ones left
        out).

        Raises
        ------
        StreamStopped
            A sample of the free response was lost.
        """
        _, y = self.window(K + 1, K + n_rec)
        for n, row in zip(self.names, y, strict=True):
            if not np.all(np.isfinite(row)):
                raise StreamStopped(f"{int(np.sum(~np.isfinite(row)))} {n} samples of the "
                                    "record were lost (bus errors): record again")
        ts, ys = self.window(1, K + n_rec)
        ok = np.all(np.isfinite(ys), axis=0)
        return FreeRecord(np.arange(n_rec) / self.rate, y, ts[ok], ys[:, ok], None)

    def to_json(self) -> dict[str, Any]:
        return {"source": self.kind}


class CsvSource:
    """An external sensor's live CSV log, its clock found from the data.

    Parameters
    ----------
    tail : CsvTail
    br : SegmentBridge
    rate : float
        Stream ticks per second.
    lag_s : float
        The most the log may trail the drive (its logger's write latency), s.
    timeout : float
        Seconds to wait for the log to reach a window's end.
    """

    kind = "csv"

    def __init__(self, tail: CsvTail, br: Any, rate: float, lag_s: float,
                 timeout: float) -> None:
        self.tail, self.br, self.rate = tail, br, rate
        self.names = tail.names
        self.lag_s, self.timeout = lag_s, timeout
        self.delay: float | None = None
        """The log's time of stream tick 0, its own clock."""
        self._t0 = 0.0                    # the log's first time: what its fits count from
        self._d: float | None = None      # the delay from it
        self.delay_std: float | None = None
        self.delay_range: tuple[float, float] | None = None
        self.contrast: float | None = None
        self.log_rate: float | None = None
        self.resampled = False
        """The free response was put on a uniform grid (the log's stamps are irregular)."""
        self.rate_error = 0.0
        """The log clock's seconds per stream second, minus 1 (found with the delay)."""
        self.rate_error_std: float | None = None

    def _read_until(self, t_log: float) -> tuple[np.ndarray, np.ndarray]:
        try:
            t, y = self.tail.wait_until(t_log, self.timeout, abort=lambda: self.br.stopped)
        except TimeoutError as exc:
            raise StreamStopped(str(exc)) from None
        if not (t.size and t[-1] >= t_log):
            raise StreamStopped("the stream stopped while waiting for the CSV log")
        return t, y

    def aligned(self, delay: float, std: float | None, contrast: float, rate: float = 0.0,
                rate_std: float | None = None) -> None:
        """The design worker's delay (on :class:`FreeRecord`'s clock), its error, the
        alignment's contrast, and the log clock's rate error and its error."""
        self._d, self.delay_std, self.contrast = delay, std, contrast
        self.delay = self._t0 + delay
        self.rate_error, self.rate_error_std = rate, rate_std

    def stream_time(self, t_rel: np.ndarray) -> np.ndarray:
        """Stream seconds of log times counted from its first sample (:class:`FreeRecord`)."""
        assert self._d is not None
        return (t_rel - self._d) / (1.0 + self.rate_error)

    def _log_time(self, stream_s: float) -> float:
        assert self._d is not None
        return self._t0 + self._d + stream_s * (1.0 + self.rate_error)

    def window(self, first: int, last: int) -> tuple[np.ndarray, np.ndarray]:
        """The log's samples within stream ticks first..last, times on the stream's clock."""
        if self._d is None:
            raise RuntimeError("the log's clock is not aligned yet")
        t, y = self._read_until(self._log_time(last / self.rate))
        ts = self.stream_time(t - self._t0)
        m = (ts >= first / self.rate - 1e-9) & (ts <= last / self.rate + 1e-9)
        return ts[m], y[:, m]

    def latest_tick(self) -> int:
        if self._d is None:
            raise RuntimeError("the log's clock is not aligned yet")
        t, _ = self.tail.read()
        return int(min(math.floor(self.stream_time(t[-1:] - self._t0)[0] * self.rate + 1e-9),
                       self.br.tick))

    def free_record(self, K: int, n_rec: int) -> FreeRecord:
        """The log's free response after the excitation, the span from before it, and the
        bounds of the delay, from the log as it stands once the drive is past the record.

        Raises
        ------
        InputError
            The log has (almost) no samples: no logger writes it; or too few after the
            latest the excitation could have ended (``csv-lag``).
        """
        before = self.br.tick
        t, y = self.tail.read()
        after = self.br.tick
        if t.size < 16:
            raise InputError("csv", str(self.tail.path), f"a log the sensor writes while the "
                             f"session runs (it has {t.size} samples after the excitation and "
                             f"its {n_rec / self.rate:g} s record: is the logger writing?)")
        self._t0 = float(t[0])
        t = t - self._t0
        # the log is never ahead of the drive: its last sample is at a stream tick <= now
        # (on a clock up to 2000 ppm fast: the joint fit's bound on its rate); and never
        # behind it by more than lag_s
        lo = t[-1] - (after + 2) / self.rate * (1 + 2e-3)
        hi = t[-1] - before / self.rate + self.lag_s
        self.delay_range = (float(lo + self._t0), float(hi + self._t0))
        self.log_rate = float((t.size - 1) / (t[-1] - t[0])) if t[-1] > t[0] else None
        free = t >= hi + K / self.rate
        length = float(t[-1] - hi - K / self.rate)
        if np.sum(free) < 16 or length < 0.5 * n_rec / self.rate:
            raise InputError("csv-lag", f"{self.lag_s:g} s", "a latency that leaves at least "
                             f"half the record ({0.5 * n_rec / self.rate:g} s) of free "
                             f"response in the log (it leaves {max(length, 0):.3g} s)",
                             "record longer (--record) or bound the logger's latency tighter")
        span = t >= lo - PRE_ROLL_S
        tf, yf, gain = _uniform(t[free], y[:, free])
        self.resampled = gain != 1.0
        # the fits that take the motion as known use the log's own instants (span)
        return FreeRecord(tf - tf[0], yf, t[span], y[:, span], (float(lo), float(hi)), gain)

    def to_json(self) -> dict[str, Any]:
        return {"source": self.kind, "path": str(self.tail.path), "columns": list(self.names),
                "delay_s": self.delay, "delay_std_s": self.delay_std,
                "delay_range_s": None if self.delay_range is None else list(self.delay_range),
                "contrast": self.contrast, "log_rate_hz": self.log_rate,
                "resampled": self.resampled, "clock_rate_ppm": self.rate_error * 1e6,
                "clock_rate_std_ppm": None if self.rate_error_std is None
                else self.rate_error_std * 1e6}


def _uniform(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """The samples as they are where their stamps are uniform (as ``make_record`` requires),
    else linearly interpolated onto a uniform grid of their mean spacing (an operating
    system's logger samples late by varying amounts); and the interpolation's gain on white
    noise, rms of sqrt(f^2 + (1 - f)^2) over the weights (1 where none): a fit's residual on
    the grid is the log's noise times it."""
    from msic.plant.identification.record import UNIFORM_TOL

    d = np.diff(t)
    dt = (t[-1] - t[0]) / max(t.size - 1, 1)
    if t.size < 2 or np.max(np.abs(d - dt)) <= 0.5 * UNIFORM_TOL * dt:
        return t, y, 1.0
    grid = t[0] + np.arange(t.size) * dt
    i = np.clip(np.searchsorted(t, grid, side="right") - 1, 0, t.size - 2)
    f = np.clip((grid - t[i]) / (t[i + 1] - t[i]), 0.0, 1.0)
    gain = float(np.sqrt(np.mean(f**2 + (1 - f) ** 2)))
    return grid, np.vstack([np.interp(grid, t, row) for row in y]), gain
