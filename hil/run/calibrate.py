"""``msic-hil calibrate`` as a service: a frozen :class:`CalibrateSpec` (built and checked
by the CLI) run by :func:`run_calibration` on a bus or with the virtual drive in this
process (:func:`msic_hil.run.session.on_bus`), to a :class:`CalibrateRun`.

Importing this module loads no CANopen stack: the session is imported by
:func:`run_calibration`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from msic_hil.calibrate.result import CalibrateOptions
from msic_hil.drive.axis import DriveConfig
from msic_hil.master.commission.options import BridgeOptions
from msic_hil.master.stream.stops import Interrupt
from msic_hil.master.summary.report import Summary
from msic_hil.protocol.busopen import BusChoice
from msic_hil.run.session import on_bus

__all__ = ["CalibrateRun", "CalibrateSpec", "run_calibration"]


@dataclass(frozen=True)
class CalibrateSpec:
    """Everything one calibration session is, checked before anything moves."""

    o: CalibrateOptions
    options: BridgeOptions
    drive: DriveConfig
    """The in-process drive's configuration."""
    plant: Any
    """The in-process drive's crane (None on a bus)."""
    od: Any
    """The drive's object dictionary (its EDS)."""
    choice: BusChoice
    eds: str | None = None
    """The EDS file the in-process drive serves [its own]."""
    tail: Any = None
    """``--csv``: the external log's :class:`~msic_hil.calibrate.csv_tail.CsvTail`."""
    csv_lag: float = 2.0
    response_timeout: float = 5.0
    sensor_log: Any = None
    """``--drive-sensor-log``: the in-process drive's sensor log (closed by :meth:`close`)."""

    def close(self) -> None:
        """Close the sensor log, if there is one (every path, once the session is over)."""
        if self.sensor_log is not None:
            self.sensor_log.close()


@dataclass(frozen=True)
class CalibrateRun:
    """A session's outcome: the calibration, the stream's summary, the bridge."""

    result: Any
    """The :class:`~msic_hil.calibrate.result.Calibration` (complete when the summary has
    no ``stop_reason``)."""
    summary: Summary
    bridge: Any


def run_calibration(spec: CalibrateSpec, interrupt: Interrupt,
                    progress: Callable[[str], None] | None = None,
                    drive: Callable[..., Any] | None = None) -> CalibrateRun:
    """Run the session on the bus ``spec.choice`` names (or with the drive in this process).

    Parameters
    ----------
    spec : CalibrateSpec
        The session.
    interrupt : Interrupt
        Set by a stop signal: the stream stops at a clean point.
    progress : callable, optional
        Told each phase as it ends.
    drive : callable, optional
        Makes the in-process drive [:class:`~msic_hil.drive.embedded.EmbeddedDrive`].

    Returns
    -------
    CalibrateRun
        The calibration, the stream's summary and the bridge.

    Raises
    ------
    BusFailed
        The bus failed under the session.
    KeyboardInterrupt
        A stop signal during the design worker's start-up: nothing moved.
    """
    from msic_hil.calibrate.session import run_session
    from msic_hil.calibrate.sources import CsvSource

    if drive is None:
        from msic_hil.drive.embedded import EmbeddedDrive

        drive = EmbeddedDrive
    make = drive
    tail, lag = spec.tail, spec.csv_lag
    source = None if tail is None else (
        lambda br: CsvSource(tail, br, spec.o.rate, lag, spec.response_timeout + lag))

    def embedded() -> Any:
        emb = make(spec.drive, spec.plant, channel=spec.choice.channel, eds=spec.eds)
        if spec.sensor_log is not None:
            emb.drive.loggers.append(spec.sensor_log)
        return emb

    def run(bus: Any, _emb: Any) -> CalibrateRun:
        return CalibrateRun(*run_session(bus, spec.o, spec.options, spec.od, progress, source,
                                         interrupt=interrupt))

    return on_bus(spec.choice, embedded, run)
