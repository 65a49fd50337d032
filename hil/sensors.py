"""The drive's sensor objects as a real sensor reads them: the crane's outputs plus white noise.

A real inclinometer and level probe are not exact: ``DriveConfig.sensor_noise``
gives each a Gaussian white noise of its own standard deviation (swing angle in
rad, wall elevation in m; default none, the simulator's exact outputs).  One
draw per SYNC cycle and sensor, the same value however often the object is read
in that cycle (TPDO and SDO agree), from a generator seeded by
``DriveConfig.noise_seed``, so a run is reproducible.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .axis import Axis, DriveConfig

__all__ = ["Sensors", "noise_pair"]


def noise_pair(text: str | None) -> tuple[float, float]:
    """``--sensor-noise THETA,ETA`` as two standard deviations (None: no noise).

    Parameters
    ----------
    text : str, optional

    Returns
    -------
    (float, float)

    Raises
    ------
    InputError
        Not two numbers.
    """
    if text is None:
        return (0.0, 0.0)
    from msic.errors import InputError
    from msic.io.spec import parse_floats

    vals = parse_floats("sensor-noise", text)
    if len(vals) != 2:
        raise InputError("sensor-noise", text, "two standard deviations THETA,ETA (rad, m)")
    return (vals[0], vals[1])


class Sensors:
    """Swing angle (0x2000) and wall elevation (0x2001) as the drive's sensors report them."""

    def __init__(self, cfg: DriveConfig, axis: Axis, cycle: Callable[[], int]) -> None:
        self.std = np.asarray(cfg.sensor_noise, dtype=float)
        self.axis, self.cycle = axis, cycle
        self._rng = np.random.default_rng(cfg.noise_seed)
        self._drawn_for: int | None = None
        self._noise = np.zeros(2)

    def read(self, which: int) -> float:
        """Sensor ``which`` (0: swing angle rad, 1: wall elevation m) in this cycle."""
        value = self.axis.outputs()[which]
        if not self.std.any():
            return value
        c = self.cycle()
        if c != self._drawn_for:
            self._noise = self.std * self._rng.standard_normal(2)
            self._drawn_for = c
        return value + float(self._noise[which])
