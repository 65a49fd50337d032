"""The C loader of table images, as a harness printed it, checked (issue 28 item 4).

The harness (``templates/harness.c.j2``) loads each image of :func:`image_cases` in turn
with ``<p>_load_image`` and prints ``il CASE CODE``, then plans and plays each distance of
:func:`image_distances` on the stages in use (``ie D TICKS HASH``); first it plans a move,
plays half of it, loads an image and plays the rest (``iq D TICKS HASH``: the move planned
before a load is played as planned).  :func:`check_images` judges those lines against the
Python planner on the stages each load should leave in use: a valid image's, or the ones
before a refused image.

Pure functions; nothing here does I/O.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import replace

from msic_codegen.planner.image import FIXED_BYTES, table_image
from msic_codegen.planner.stages import (
    PLAN_OK,
    StageTables,
    plan_counts,
    play_counts,
    setpoint_hash,
)
from msic_codegen.spec.table import DriveTable

__all__ = ["ERR_IMAGE", "check_images", "image_cases", "image_distances", "image_lines"]

ERR_IMAGE = 6
"""``<P>_ERR_IMAGE``: a table image refused, the stages in use kept."""


def _image(tab: DriveTable, st: StageTables) -> bytes:
    return table_image(st, tab.prefix, tab.rate, tab.counts_per_m, tab.a_max, tab.v_max,
                       (*tab.freqs, *tab.virtual), (*tab.zetas, *tab.virtual_zetas))


def _recrc(data: bytearray) -> bytes:
    data[-4:] = struct.pack("<I", zlib.crc32(bytes(data[:-4])))
    return bytes(data)


def other_stages(st: StageTables) -> StageTables:
    """Valid stages unlike the header's: its middle stage alone (a longer move than the
    header's best on most distances: the plans tell which stages are in use).

    Parameters
    ----------
    st : StageTables

    Returns
    -------
    StageTables
    """
    j = len(st.ns) // 2
    return replace(st, ns=st.ns[j:j + 1], shapes=st.shapes[j * st.m:(j + 1) * st.m],
                   vlim=st.vlim[j:j + 1])


def image_cases(tab: DriveTable) -> list[tuple[str, bytes, StageTables | None]]:
    """``(name, image, stages it puts in use or None)``: a valid image of other stages, then
    that one with a bit flipped, truncated, of version 2, of another prefix, with a stage of
    0 ticks per step (the last four with their CRC made right: each refused by its field),
    then the header's own.

    Parameters
    ----------
    tab : DriveTable
        The header's table (with ``stages``).

    Returns
    -------
    list of (str, bytes, StageTables or None)
    """
    st = tab.stages
    assert st is not None
    other = other_stages(st)
    good = _image(tab, other)
    flip = bytearray(good)
    flip[-5] ^= 0x04                    # a design frequency's byte: only the CRC sees it
    version = bytearray(good)
    version[4] = 2
    prefix = bytearray(good)
    prefix[8] ^= 1
    ticks = bytearray(good)
    ticks[FIXED_BYTES:FIXED_BYTES + 4] = b"\0\0\0\0"
    return [("other", good, other), ("flipped", bytes(flip), None),
            ("truncated", good[:-9], None), ("version", _recrc(version), None),
            ("prefix", _recrc(prefix), None), ("ticks", _recrc(ticks), None),
            ("own", _image(tab, st), st)]


def image_distances(st: StageTables) -> list[int]:
    """The distances planned after each load.

    Parameters
    ----------
    st : StageTables

    Returns
    -------
    list of int
    """
    return [st.dist_min, -st.dist_max, (st.dist_min + st.dist_max) // 3]


def _move_line(tag: str, st: StageTables, d: int) -> str:
    p = plan_counts(st, d)
    pb = play_counts(p)
    return f"{tag} {d} {p.ticks} {setpoint_hash(pb):08X}"


def image_lines(tab: DriveTable) -> list[str]:
    """The image lines the harness would print, from the Python planner (same format).

    Parameters
    ----------
    tab : DriveTable

    Returns
    -------
    list of str
    """
    st = tab.stages
    assert st is not None
    out = [_move_line("iq", st, st.dist_max)]
    used = st
    for i, (_, _, puts) in enumerate(image_cases(tab)):
        used = puts or used
        out.append(f"il {i} {PLAN_OK if puts is not None else ERR_IMAGE}")
        out += [_move_line("ie", used, d) for d in image_distances(st)]
    return out


def check_images(lines: list[str], tab: DriveTable) -> list[str]:
    """What differs between the harness's image lines and the Python planner's.

    Parameters
    ----------
    lines : list of str
        The harness's output.
    tab : DriveTable

    Returns
    -------
    list of str
        Reasons (empty: every load and every move as expected).
    """
    got = [ln for ln in lines if ln[:3] in ("il ", "ie ", "iq ")]
    want = image_lines(tab)
    if got == want:
        return []
    names = [name for name, _, _ in image_cases(tab)]
    for g, w in zip(got + [""] * len(want), want, strict=False):
        if g != w:
            where = f"image {names[int(w.split()[1])]}" if w.startswith("il ") else w.split()[0]
            return [f"table images: {where}: the harness printed '{g}' where the Python "
                    f"planner gives '{w}'"]
    return [f"table images: {len(got)} lines where {len(want)} were expected"]
