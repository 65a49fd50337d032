"""The drive's sensor objects as a real sensor reads them: the crane's outputs plus white noise.

A real inclinometer and level probe are not exact: ``DriveConfig.sensor_noise``
gives each a Gaussian white noise of its own standard deviation (swing angle in
rad, wall elevation in m; default none, the simulator's exact outputs).  One
draw per SYNC cycle and sensor, the same value however often the object is read
in that cycle (TPDO and SDO agree), a function of ``DriveConfig.noise_seed`` and
the cycle alone (:func:`keyed_normal`), so a run is reproducible whatever the host's
scheduling did.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from msic_hil.drive.axis import Axis, DriveConfig

__all__ = ["NOISE_BLOCK", "Sensors", "keyed_normal", "noise_pair"]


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


NOISE_BLOCK = 1024
"""Draws of one keyed generator: the noise of cycle ``c`` is row ``c % NOISE_BLOCK`` of the
block keyed by ``(seed, c // NOISE_BLOCK)``."""


def keyed_normal(seed: int, index: int, width: int,
                 cache: dict[int, np.ndarray] | None = None) -> np.ndarray:
    """Standard normal draws for sample ``index``, a function of ``(seed, index)`` alone.

    A generator drawn in turn gives sample k whatever number came before it: how many
    cycles ran before a move (the host's scheduling, in virtual time) would change every
    draw after them.  Keyed by the index, the noise of a sample is the same on any host.

    Parameters
    ----------
    seed : int
    index : int
        The sample's (a drive cycle, a logger's sample number).
    width : int
        Draws per sample.
    cache : dict, optional
        Blocks already drawn (the caller's; one block kept).

    Returns
    -------
    ndarray
        ``(width,)``.
    """
    block, row = divmod(int(index), NOISE_BLOCK)
    got = None if cache is None else cache.get(block)
    if got is None:
        key = 2 * block if block >= 0 else -2 * block - 1     # a seed word is >= 0
        got = np.random.default_rng([int(seed) & 0xFFFFFFFF, key, width]).standard_normal(
            (NOISE_BLOCK, width))
        if cache is not None:
            cache.clear()
            cache[block] = got
    return got[row]


class Sensors:
    """Swing angle (0x2000) and wall elevation (0x2001) as the drive's sensors report them."""

    def __init__(self, cfg: DriveConfig, axis: Axis, cycle: Callable[[], int]) -> None:
        self.std = np.asarray(cfg.sensor_noise, dtype=float)
        self.axis, self.cycle = axis, cycle
        self.seed = int(cfg.noise_seed)
        self._blocks: dict[int, np.ndarray] = {}

    def read(self, which: int) -> float:
        """Sensor ``which`` (0: swing angle rad, 1: wall elevation m) in this cycle."""
        value = self.axis.outputs()[which]
        if not self.std.any():
            return value
        noise = keyed_normal(self.seed, self.cycle(), 2, self._blocks)
        return value + float(self.std[which] * noise[which])
