"""The planner's binary table image (issue 28 item 4): what a drive loads without reflashing.

A header with a run-time planner (``--distance-range``) carries its stages as C arrays;
``msic-codegen --image FILE`` writes the same data as a versioned little-endian image a
drive can take over its bus or from a file, without a compiler:

====== ======================= ==============================================================
offset field                   meaning
====== ======================= ==============================================================
0      u32 ``magic``           :data:`IMAGE_MAGIC` (the bytes ``MSTB``)
4      u16 ``version``         :data:`IMAGE_VERSION`
6      u16 ``fixed``           bytes of this fixed part (:data:`FIXED_BYTES`)
8      u32 ``prefix_hash``     FNV-1a of the C prefix: an image for ``axis2`` is not ``msic``'s
12     u32 ``rate_hz``         ticks per second the stages are for
16     f64 ``counts_per_m``    the position scale the stages are for
24     f64 ``a_max``           m/s^2 the stages keep (informative: the drive keeps its own)
32     f64 ``v_max``           m/s, likewise
40     u32 ``m``               steps per stage
44     u32 ``stages``          stored stages
48     i32 ``dist_min``        counts
52     i32 ``dist_max``        counts
56     u32 ``n_freqs``         design frequencies (the modes, then EI's virtual ones)
60     u32 ``total``           bytes of the whole image, CRC included
64     u32[stages]             ``stage_n``: ticks per step
...    i64[stages]             ``stage_vlim``: velocity limits, 2^-16 count/tick
...    i64[stages * m]         ``stage_b``: the integer shapes, row-major
...    f64[n_freqs] x 2        design frequencies (rad/s) and damping ratios (for validation)
total-4 u32 ``crc32``          CRC-32 (zlib's) of every byte before it
====== ======================= ==============================================================

No padding: every field at its offset.  A schedule's tables (``--schedule``) are not in
version 1: such an image is refused by name.  :func:`table_image` writes it,
:func:`read_image` reads one back with every field checked (the C loader
``<p>_load_image`` makes the same checks, and those of the build it loads into: its prefix,
rate, counts per metre and steps per stage).

Pure functions and frozen dataclasses; nothing here does I/O.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass

from msic.errors import TableError
from msic_codegen.planner.stages import StageTables

__all__ = ["FIXED_BYTES", "IMAGE_MAGIC", "IMAGE_VERSION", "ImageTable", "prefix_hash",
           "read_image", "table_image"]

IMAGE_MAGIC = 0x4254534D
"""``b"MSTB"`` read as a little-endian u32."""
IMAGE_VERSION = 1
FIXED_BYTES = 64
_FIXED = struct.Struct("<IHHIIdddIIiiII")


@dataclass(frozen=True)
class ImageTable:
    """What an image holds."""

    prefix_hash: int
    rate: int
    counts_per_m: float
    a_max: float
    v_max: float
    stages: StageTables
    freqs: tuple[float, ...]
    zetas: tuple[float, ...]
    schedule: None = None
    """No schedule in version 1 (the planner checks read it)."""


def prefix_hash(prefix: str) -> int:
    """FNV-1a (32 bits) of the C prefix's ASCII bytes.

    Parameters
    ----------
    prefix : str
        The ``--prefix`` (lower case, as the C names use it).

    Returns
    -------
    int
    """
    h = 2166136261
    for b in prefix.encode("ascii"):
        h = ((h ^ b) * 16777619) & 0xFFFFFFFF
    return h


def table_image(st: StageTables, prefix: str, rate: int, counts_per_m: float, a_max: float,
                v_max: float, freqs: tuple[float, ...], zetas: tuple[float, ...]) -> bytes:
    """The image of a planner's stages (the module docstring's layout).

    Parameters
    ----------
    st : StageTables
        The stages, as the header stores them (one operating point).
    prefix : str
        The C prefix.
    rate : int
        Hz.
    counts_per_m, a_max, v_max : float
        The scale and the limits the stages are for.
    freqs, zetas : tuple of float
        The design frequencies (rad/s) and their damping ratios.

    Returns
    -------
    bytes

    Raises
    ------
    TableError
        A schedule's stages (not in version 1).
    """
    if st.points > 1:
        raise TableError("image", f"{st.points} operating points", "a table without "
                         f"--schedule (image version {IMAGE_VERSION} holds one point)")
    k = len(st.ns)
    body = b"".join((struct.pack(f"<{k}I", *st.ns), struct.pack(f"<{k}q", *st.vlim),
                     struct.pack(f"<{k * st.m}q", *st.shapes),
                     struct.pack(f"<{len(freqs)}d", *freqs),
                     struct.pack(f"<{len(zetas)}d", *zetas)))
    total = FIXED_BYTES + len(body) + 4
    head = _FIXED.pack(IMAGE_MAGIC, IMAGE_VERSION, FIXED_BYTES, prefix_hash(prefix), int(rate),
                       float(counts_per_m), float(a_max), float(v_max), st.m, k, st.dist_min,
                       st.dist_max, len(freqs), total)
    data = head + body
    return data + struct.pack("<I", zlib.crc32(data))


def read_image(data: bytes, source: str = "image") -> ImageTable:
    """An image read back, every field checked.

    Parameters
    ----------
    data : bytes
        The image.
    source : str
        Where it came from (for the errors).

    Returns
    -------
    ImageTable

    Raises
    ------
    TableError
        Too short, a wrong magic word, version or size, a CRC that does not match, or a
        field out of its range (named).
    """
    def bad(field: str, value: object, allowed: str) -> TableError:
        return TableError(field, value, f"{allowed} ({source})")

    if len(data) < FIXED_BYTES + 4:
        raise bad("image", f"{len(data)} bytes", f"at least {FIXED_BYTES + 4} bytes")
    (magic, version, fixed, phash, rate, cpm, a_max, v_max, m, k, d_min, d_max, nf,
     total) = _FIXED.unpack_from(data)
    if magic != IMAGE_MAGIC:
        raise bad("magic", f"0x{magic:08X}", f"0x{IMAGE_MAGIC:08X} (MSTB)")
    if version != IMAGE_VERSION or fixed != FIXED_BYTES:
        raise bad("version", f"{version} ({fixed}-byte header)",
                  f"version {IMAGE_VERSION} with a {FIXED_BYTES}-byte header")
    if total != len(data):
        raise bad("total", total, f"the image's own length, {len(data)} bytes")
    crc = struct.unpack_from("<I", data, len(data) - 4)[0]
    if zlib.crc32(data[:-4]) != crc:
        raise bad("crc32", f"0x{crc:08X}", f"0x{zlib.crc32(data[:-4]):08X}, the CRC-32 of "
                  "the bytes before it")
    if not (1 <= m <= 1024 and 1 <= k <= 1024 and 0 <= nf <= 1024):
        raise bad("m", f"m={m}, stages={k}, n_freqs={nf}", "1..1024 steps and stages")
    need = FIXED_BYTES + 4 * k + 8 * k + 8 * k * m + 16 * nf + 4
    if need != total:
        raise bad("total", total, f"{need} bytes for m={m}, stages={k}, n_freqs={nf}")
    off = FIXED_BYTES
    ns = struct.unpack_from(f"<{k}I", data, off)
    off += 4 * k
    vlim = struct.unpack_from(f"<{k}q", data, off)
    off += 8 * k
    shapes = struct.unpack_from(f"<{k * m}q", data, off)
    off += 8 * k * m
    freqs = struct.unpack_from(f"<{nf}d", data, off)
    zetas = struct.unpack_from(f"<{nf}d", data, off + 8 * nf)
    if not 1 <= d_min <= d_max:
        raise bad("dist_min", f"{d_min}..{d_max}", "1 <= dist_min <= dist_max counts")
    if rate < 1 or not cpm > 0 or not a_max > 0 or not v_max > 0:
        raise bad("rate", f"rate={rate}, counts_per_m={cpm}, a_max={a_max}, v_max={v_max}",
                  "positive")
    for j in range(k):
        b = shapes[j * m:(j + 1) * m]
        if not (1 <= ns[j] <= 2**24 and 1 <= vlim[j] <= 2**46 and sum(b) > 0
                and max(abs(x) for x in b) <= min(2**52, 2**62 // d_max)):
            raise bad("stage", j, "1..2^24 ticks per step, a velocity limit 1..2^46, steps "
                      "within 2^52 (and b D within 2^62) and a positive shape sum")
        n, bs = ns[j], sum(b)
        n_max = max(m * n, -(-(d_max << 16) // vlim[j]))
        ratio = -(-max(abs(x) for x in b) // (n * bs))
        if n_max * n * bs > 2**60 or vlim[j] > 2**46 // max(ratio, 1):
            raise bad("stage", j, "a longest move whose unit N n B is within 2^60 and an "
                      "acceleration within 2^30 count/tick^2 (the planner's integers)")
    return ImageTable(phash, rate, cpm, a_max, v_max,
                      StageTables(m, tuple(ns), tuple(shapes), tuple(vlim), d_min, d_max),
                      tuple(freqs), tuple(zetas))
