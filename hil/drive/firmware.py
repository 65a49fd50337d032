"""The generated firmware, loaded: the drive's planner and player are the C that msic-codegen wrote.

:class:`Firmware` builds a header image into a shared object
(:func:`msic_codegen.verify.sil.build_firmware`, the host's C compiler) and calls it
through ``ctypes``: the table's CRC as the C computes it, ``plan(d)`` (the
C ``<p>_plan``: 0, or the planner's error code), ``next()`` (one setpoint of
``<p>_move_next`` per drive cycle) and ``stop()`` (``<p>_move_stop``: the shaped stop).
The Python planner (:mod:`msic_codegen.planner.stages`) is only the reference the tests
compare with.
"""

from __future__ import annotations

import ctypes
import functools
import tempfile
import zlib

import numpy as np

from msic.types import IntArray

__all__ = ["FACTORY_RANGE", "Firmware", "factory_header"]

FACTORY_RANGE = (0.005, 1.5)
"""The distance range, m, of the firmware a virtual drive is built with before any table is
downloaded (its "flash": msic-codegen's planner for the built-in crane at 1 kHz)."""


@functools.lru_cache(maxsize=1)
def factory_header() -> str:
    """The header the virtual drive's own firmware is built from when an image arrives before
    any header: ``msic-codegen --rate 1000 --units counts --distance-range 0.005,1.5`` (the
    built-in crane).  An image for another rate, scale or number of steps is refused by it.

    Returns
    -------
    str
    """
    from msic_codegen.design.service import generate
    from msic_codegen.spec.table_spec import TableSpec

    return generate(TableSpec(rate=1000, units="counts", distance_range=FACTORY_RANGE)).text


class Firmware:
    """One loaded firmware image (its own folder, removed by :meth:`close`).

    Parameters
    ----------
    image : bytes
        A generated header with a planner, UTF-8.

    Raises
    ------
    TableError
        Not a table with a planner, or it does not compile.
    InputError
        No C compiler.
    """

    def __init__(self, image: bytes) -> None:
        from msic_codegen.verify.sil import build_firmware

        self.image = bytes(image)
        self.image_crc = zlib.crc32(self.image)
        self._dir = tempfile.TemporaryDirectory(prefix="msic-fw-")
        lib = ctypes.CDLL(str(build_firmware(self.image.decode("utf-8", errors="replace"),
                                             self._dir.name)))
        i32, u32, i64 = ctypes.c_int32, ctypes.c_uint32, ctypes.c_int64
        for name, res, args in (
                ("fw_crc_computed", u32, []), ("fw_crc_declared", u32, []),
                ("fw_dist_min", i32, []), ("fw_dist_max", i32, []), ("fw_rate", u32, []),
                ("fw_plan", ctypes.c_int, [i32]), ("fw_ticks", u32, []), ("fw_q", i64, []),
                ("fw_next", ctypes.c_int, [ctypes.POINTER(i32), ctypes.POINTER(i32),
                                           ctypes.POINTER(i64), ctypes.POINTER(i64)]),
                ("fw_play", i64, [i32, ctypes.POINTER(i32), u32]),
                ("fw_stop", ctypes.c_int, [ctypes.POINTER(u32), ctypes.POINTER(u32),
                                           ctypes.POINTER(i32)])):
            fn = getattr(lib, name)
            fn.restype, fn.argtypes = res, args
        self._lib = lib
        self._loader = getattr(lib, "fw_load_image", None)     # (a header without a schedule)
        if self._loader is not None:
            self._loader.restype = ctypes.c_int
            self._loader.argtypes = [ctypes.c_char_p, u32]
        self.loaded_image: bytes | None = None
        self._sp = (i32(), i32(), i64(), i64())
        self.crc = int(lib.fw_crc_declared())
        self.dist_min, self.dist_max = int(lib.fw_dist_min()), int(lib.fw_dist_max())
        self.rate = int(lib.fw_rate())

    @property
    def crc_ok(self) -> bool:
        """The table's data hashes, in C, to the CRC the header declares."""
        return int(self._lib.fw_crc_computed()) == self.crc

    def plan(self, distance: int) -> int:
        """Plan a move of ``distance`` counts: 0, or the C planner's error code.

        Parameters
        ----------
        distance : int
            D, counts.

        Returns
        -------
        int
        """
        return int(self._lib.fw_plan(int(distance)))

    @property
    def ticks(self) -> int:
        """The planned move's ticks (setpoints 0..ticks)."""
        return int(self._lib.fw_ticks())

    def next(self) -> int | None:
        """The planned move's next position setpoint (counts), None after the last.

        Returns
        -------
        int or None
        """
        p, vi, vf, a = self._sp
        if not self._lib.fw_next(ctypes.byref(p), ctypes.byref(vi), ctypes.byref(vf),
                                 ctypes.byref(a)):
            return None
        return int(p.value)

    def load_image(self, image: bytes) -> bool:
        """Load a binary table image into the firmware (the C ``<p>_load_image``): True, its
        stages planned on from now; False, refused, the stages in use kept.

        Parameters
        ----------
        image : bytes
            An image of ``msic-codegen --image``.

        Returns
        -------
        bool
        """
        if self._loader is None or len(image) >= 2**32:
            return False
        ok = int(self._loader(bytes(image), len(image))) == 0
        if ok:
            self.loaded_image = bytes(image)
        return ok

    def stop(self) -> tuple[int, int, int] | None:
        """Stop the planned move, shaped (the C ``<p>_move_stop``): its start tick, last tick
        and rest position (counts from the move's start); None if it is not a sealed move.

        Returns
        -------
        (int, int, int) or None
        """
        s, t, e = ctypes.c_uint32(), ctypes.c_uint32(), ctypes.c_int32()
        if self._lib.fw_stop(ctypes.byref(s), ctypes.byref(t), ctypes.byref(e)) != 0:
            return None
        return int(s.value), int(t.value), int(e.value)

    def play(self, distance: int) -> IntArray:
        """Every position setpoint of the move of ``distance`` counts, in one C call.

        Parameters
        ----------
        distance : int
            D, counts.

        Returns
        -------
        ndarray of int32
            Empty when the planner refuses ``distance``.
        """
        rc = self.plan(distance)
        if rc:
            return np.zeros(0, np.int32)
        buf = np.empty(self.ticks + 1, dtype=np.int32)
        n = int(self._lib.fw_play(int(distance),
                                  buf.ctypes.data_as(ctypes.POINTER(ctypes.c_int32)), buf.size))
        return buf[:max(n, 0)]

    def close(self) -> None:
        """Unload (as far as ctypes can) and remove the build folder."""
        self._lib = None
        self._dir.cleanup()
