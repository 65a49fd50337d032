"""A header is accepted only as msic-codegen writes it: regenerated from its own values, compared.

The drive builds a downloaded header into its firmware and ``validate --compile``
builds one into a harness: C from a file or from the bus.  A CRC covers the table
data, not the code around it, so a valid table with a function added (say an
``__attribute__((constructor))``) would pass the CRC and run.  Here the header's
values (its macros, tables and the one comment line of options no macro carries,
:func:`msic_codegen.design.service.recorded_options`) are read back into a
:class:`~msic_codegen.design.service.TableSpec`, the generator runs again and its text
is compared with the file: every character but the numeric literals byte for byte,
so anything not written by this generator (code, a directive, a comment) is a
difference, named by its first line; a number in the code only within floating-point
noise of the regenerated one (the design's last bits depend on the CPU's SIMD kernels:
a header written on one machine is checked on another), one in a comment freely.
Nothing of the file's own text reaches the output except through a parsed
number or a registry's name.  An optimal table (``--quantize optimal``) keeps its
own parsed steps as its design (``generate(..., stored=)``): solving its LPs again
would take up to a minute and, with HiGHS's time limits, need not give the same
ticks on a loaded machine; the validator's checks judge those steps on their own.

Pure functions; nothing here writes a file or compiles.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from msic.errors import MsicError, TableError
from msic_codegen.design.service import generate
from msic_codegen.header.reader import HEADER_ALLOWED, parse_header
from msic_codegen.header.render import OPTIONS_LABEL
from msic_codegen.spec.table import DriveTable
from msic_codegen.spec.table_spec import PlantModes, TableSpec
from msic_codegen.spec.version import __version__

__all__ = ["NUMBER_RTOL", "Regenerated", "difference", "parse_options", "regenerate",
           "regenerated_problem", "spec_of"]

_OPTIONS = re.compile(rf"^ \* {{3}}{OPTIONS_LABEL} {{{21 - len(OPTIONS_LABEL)}}}(.*)$", re.M)
_TUPLES = {"--zvd-modes": ("zvd_modes", int), "--ei-modes": ("ei_modes", int),
           "--band": ("band", float), "--distance-range": ("distance_range", float)}
_SCALARS = {"--stage-gain": "stage_gain", "--schedule-bound": "schedule_bound"}
_AXES = {"--schedule": "schedule", "--schedule-l": "schedule_l"}
_PLANT = {"--h-over-w": "h_over_w", "--l-over-h": "l_over_h"}
_WORDS = {"--bound-modes": "bound_modes"}
_CHOSEN = {"--plant-modes": "auto"}
"""Options recorded with one value only: the crane model's modes chosen by the rule."""
"""Options whose value is a word (a registry's name, checked by TableSpec)."""
_SHOWN = 100
"""Characters of a differing line a message shows."""


def _problem(hint: str) -> TableError:
    return TableError("header", "<text>", HEADER_ALLOWED, hint)


def parse_options(text: str) -> dict[str, str]:
    """The header's recorded options line (``other options``), as name -> value text.

    Parameters
    ----------
    text : str
        A header's text.

    Returns
    -------
    dict
        Option name (``--h-over-w``, ...) to its value's text, in the line's order; empty
        without the line.

    Raises
    ------
    TableError
        Two lines, a line that is not ``--name value`` pairs, or a name msic-codegen does
        not record (or twice).
    """
    lines = _OPTIONS.findall(text)
    if len(lines) > 1:
        raise _problem(f"{len(lines)} '{OPTIONS_LABEL}' lines: msic-codegen writes one")
    tokens = lines[0].split(" ") if lines else []
    if len(tokens) % 2:
        raise _problem(f"the '{OPTIONS_LABEL}' line is not --name value pairs")
    known = {**_TUPLES, **_SCALARS, **_AXES, **_PLANT, **_WORDS, **_CHOSEN}
    out: dict[str, str] = {}
    for name, value in zip(tokens[::2], tokens[1::2], strict=True):
        if name not in known or name in out:
            raise _problem(f"the '{OPTIONS_LABEL}' line has {name[:40]!r}, not an option "
                           "msic-codegen records (or twice)")
        if name in _CHOSEN and value != _CHOSEN[name]:
            raise _problem(f"the '{OPTIONS_LABEL}' line has {name} {value[:40]!r}: msic-codegen "
                           f"records only {name} {_CHOSEN[name]}")
        out[name] = value
    return out


def _number(name: str, text: str, kind: type) -> Any:
    try:
        return kind(text)
    except ValueError:
        raise _problem(f"{name} {text[:40]!r} is not a number") from None


def spec_of(tab: DriveTable, text: str, split: tuple[str, str] | None = None) -> TableSpec:
    """The generator's inputs that a parsed header records.

    Parameters
    ----------
    tab : DriveTable
        The table (:func:`msic_codegen.header.reader.parse_header` of ``text``).
    text : str
        The header's text (for the recorded options line).
    split : (str, str), optional
        (header name, source name) of a split library.

    Returns
    -------
    TableSpec

    Raises
    ------
    TableError
        An options line that is not one msic-codegen writes.
    MsicError
        Values the generator refuses (a hand-made table).
    """
    opts = parse_options(text)
    kw: dict[str, Any] = {}
    for name, value in opts.items():
        if name in _TUPLES:
            field, kind = _TUPLES[name]
            kw[field] = tuple(_number(name, v, kind) for v in value.split(","))
        elif name in _SCALARS:
            kw[_SCALARS[name]] = _number(name, value, float)
        elif name in _WORDS:
            kw[_WORDS[name]] = value
        elif name in _AXES:
            parts = value.split(",")
            if len(parts) != 3:
                raise _problem(f"{name} {value[:40]!r} is not LO,HI,POINTS")
            kw[_AXES[name]] = (_number(name, parts[0], float), _number(name, parts[1], float),
                               _number(name, parts[2], int))
    if "distance_range" in kw and len(kw["distance_range"]) != 2:
        raise _problem("--distance-range is not MIN,MAX")
    if "band" in kw and len(kw["band"]) != 2:
        raise _problem("--band is not LO,HI")
    on_plant = tab.eta_max > 0 or tab.theta_max > 0 or tab.schedule is not None
    # chosen by the rule: chosen again (another choice shows as a byte difference)
    n = None if "--plant-modes" in opts else len(tab.freqs)
    if on_plant:
        # the crane model's modes: the bounds and the schedule need the model, not its freqs
        h = tab.plant_h_over_w if tab.schedule is None else PlantModes.h_over_w
        lv = tab.plant_l_over_h if tab.schedule is None else PlantModes.l_over_h
        h = _number("--h-over-w", opts["--h-over-w"], float) if "--h-over-w" in opts else h
        lv = _number("--l-over-h", opts["--l-over-h"], float) if "--l-over-h" in opts else lv
        kw["plant"] = PlantModes(h, lv, n)
    elif "--h-over-w" in opts or "--l-over-h" in opts:
        # designed from the crane model at these ratios (the header records them so that a
        # stream simulates that crane): the same modes again from the model
        h = _number("--h-over-w", opts.get("--h-over-w", str(PlantModes.h_over_w)), float)
        lv = _number("--l-over-h", opts.get("--l-over-h", str(PlantModes.l_over_h)), float)
        kw["plant"] = PlantModes(h, lv, n)
    elif n is None:
        kw["plant"] = PlantModes(n_modes=None)
    else:
        kw["freqs"], kw["zetas"] = tab.freqs, tab.zetas
    return TableSpec(
        rate=tab.rate, a_max=tab.a_max, v_max=tab.v_max, distance=tab.distance,
        robust=tab.robust, fmt=tab.format, units=tab.units, dtype=tab.dtype,
        counts_per_m=tab.counts_per_m, prefix=tab.prefix, quantize=tab.quantize,
        j_max=tab.j_max if tab.j_max > 0 else None,
        eta_max=tab.eta_max if tab.eta_max > 0 else None,
        theta_max=tab.theta_max if tab.theta_max > 0 else None, split=split, **kw)


@dataclass(frozen=True)
class Regenerated:
    """What the generator writes for a header's values: the header and the split source."""

    spec: TableSpec
    text: str
    source: str | None


def regenerate(text: str, split: tuple[str, str] | None = None) -> Regenerated:
    """The header (and source) msic-codegen writes for the values of the header ``text``.

    Parameters
    ----------
    text : str
        A header; for a split library, merged with its source
        (:func:`msic_codegen.header.reader.header_text`).
    split : (str, str), optional
        (header name, source name) of a split library.

    Returns
    -------
    Regenerated

    Raises
    ------
    TableError
        Not a drive table of this version of msic-codegen, or values it does not regenerate.
    """
    tab, _, problems = parse_header(text)
    if problems:
        raise _problem(problems[0])
    if tab.version != __version__:
        raise _problem(f"written by msic-codegen {tab.version[:40]!r}, this is {__version__}: "
                       "generate it again with this version")
    try:
        spec = spec_of(tab, text, split)
        made = generate(spec, stored=tab)
    except TableError:
        raise
    except MsicError as exc:
        raise _problem(f"its values are not a table msic-codegen writes ({exc})") from None
    return Regenerated(spec, made.text, made.source)


_NUMBER = re.compile(r"(?<![\w.])(?:0[xX][0-9a-fA-F]+|(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)"
                     r"[uUlLfF]*(?![\w.])")
_COMMENT = re.compile(r"/\*.*?\*/|//[^\n]*", re.S)
NUMBER_RTOL = 1e-9
"""How far a number in the code may stand from the one regenerated: the design's floating
point is not the same to the last bit on every CPU (numpy picks its SIMD kernels by what
the processor has: a header written on an AVX-512 host and regenerated in a guest without
it differs in the last bits of its doubles, and so in its CRC)."""


def _value(tok: str) -> float:
    t = tok.rstrip("uUlLfF")
    return float(int(t, 16)) if t[:2] in ("0x", "0X") else float(t)


def _same_number(a: str, b: str, in_comment: bool, crc_line: bool) -> bool:
    """Two numeric literals at the same place: the same, or apart by floating-point noise
    only (anything in a comment, which is never compiled; any CRC, which the header's own
    check ties to its data)."""
    if a == b or in_comment or crc_line:
        return True
    x, y = _value(a), _value(b)
    return abs(x - y) <= NUMBER_RTOL * max(abs(x), abs(y))


def _numbers(text: str) -> tuple[str, list[tuple[str, bool, bool, int]]]:
    """The text with every numeric literal as ``#``, and the literals (text, in a comment,
    on a CRC line, line number)."""
    spans = [m.span() for m in _COMMENT.finditer(text)]
    out: list[tuple[str, bool, bool, int]] = []
    lines = text.splitlines(keepends=True)
    starts = [0]
    for ln in lines:
        starts.append(starts[-1] + len(ln))
    j = 0
    for m in _NUMBER.finditer(text):
        while j < len(spans) and spans[j][1] <= m.start():
            j += 1
        in_comment = j < len(spans) and spans[j][0] <= m.start()
        line = int(np.searchsorted(starts, m.start(), side="right")) - 1
        out.append((m.group(), in_comment, "CRC32" in lines[line], line))
    return _NUMBER.sub("#", text), out


def difference(name: str, got: str, want: str) -> str | None:
    """The first line where ``got`` differs from ``want`` (None: what msic-codegen writes).

    Every character but the numeric literals must be the same, so nothing the generator
    did not write (code, a directive, a comment) passes.  A number in the code may differ
    from the regenerated one only by floating-point noise (:data:`NUMBER_RTOL`, relative;
    a CRC any, as the header's own CRC check ties it to the data); one in a comment may
    differ (a residual at 1e-15 is rounding noise, and a comment is never compiled).

    Parameters
    ----------
    name : str
        The file, for the message.
    got, want : str
        Its text and what msic-codegen writes.

    Returns
    -------
    str or None
    """
    if got == want:
        return None
    (sa, na), (sb, nb) = _numbers(got), _numbers(want)
    if sa == sb and len(na) == len(nb):
        for (x, cx, rx, line), (y, cy, ry, _) in zip(na, nb, strict=True):
            if not _same_number(x, y, cx and cy, rx and ry):
                return (f"{name} line {line + 1} has {x[:40]} where msic-codegen writes "
                        f"{y[:40]} for the header's values (more than floating-point noise)")
        return None
    a, b = got.splitlines(keepends=True), want.splitlines(keepends=True)
    for i in range(max(len(a), len(b))):
        x = a[i] if i < len(a) else "<end of file>"
        y = b[i] if i < len(b) else "<end of file>"
        if _NUMBER.sub("#", x) != _NUMBER.sub("#", y):
            return (f"{name} line {i + 1} is {x[:_SHOWN]!r} where msic-codegen writes "
                    f"{y[:_SHOWN]!r} for the header's values")
    return f"{name} differs from what msic-codegen writes in its line ends"


def regenerated_problem(header: str, source: str | None = None, *, header_name: str = "header",
                        source_name: str | None = None) -> str | None:
    """Why a header (or a split pair) is not byte for byte what msic-codegen writes for it.

    Parameters
    ----------
    header : str
        The header's own text.
    source : str, optional
        The split library's source text.
    header_name, source_name : str
        Their file names (the split pair names each other).

    Returns
    -------
    str or None
        None when the files are exactly what the generator writes for their values;
        else the reason, naming the first differing line.
    """
    from msic_codegen.header.reader import merge_source

    split = None
    merged = header
    if source is not None:
        split = (Path(header_name).name, Path(source_name or "").name)
        try:
            merged = merge_source(header, source, source_name or "source")
        except TableError as exc:
            return exc.hint or str(exc)
    try:
        made = regenerate(merged, split)
    except TableError as exc:
        return exc.hint or str(exc)
    except Exception as exc:    # noqa: BLE001 - a hostile file must be refused, not crash the drive
        return f"its values do not regenerate a table ({type(exc).__name__}: {exc})"
    diff = difference(header_name, header, made.text)
    if diff is None and source is not None:
        diff = difference(source_name or "source", source, made.source or "")
    return diff
