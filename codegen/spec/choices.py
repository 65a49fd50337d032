"""The code generator's choices, one registry each: the options, the header and the reader
read them from here.

- :data:`TABLE_FORMATS`: ``steps`` (the m step amplitudes A_k of Eq. 2 and their
  tick counts, played by an integrating routine), ``samples`` (one setpoint per
  tick), ``both``;
- :data:`UNITS`: ``si`` (m, m/s, m/s^2) or ``counts`` (drive counts);
- :data:`TABLE_TYPES`: ``float`` (IEEE double) or ``int32`` (integer playback);
- :data:`QUANTIZE_MODES`: how the step times meet the drive's tick grid.

The robust variants (zv, zvd, ei) are :data:`msic.core.robust.ROBUST_VARIANTS`.
A new choice is one entry here plus what builds and plays it
(:mod:`msic_codegen.spec.table`, the templates).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["DEFAULT_TYPE", "QUANTIZE_MODES", "TABLE_FORMATS", "TABLE_TYPES", "UNITS", "Choice",
           "choice_help", "header_note"]


@dataclass(frozen=True)
class Choice:
    """One value of an option: its option help and the note the header carries (may be empty)."""

    help: str
    header: str = ""


TABLE_FORMATS: dict[str, Choice] = {
    "steps": Choice("m amplitudes + tick counts + integrating player"),
    "samples": Choice("one setpoint per tick (position, velocity, acceleration)"),
    "both": Choice(""),
}
"""What the header holds (``--format``, ``<P>_FORMAT``)."""

UNITS: dict[str, Choice] = {
    "si": Choice("m, m/s, m/s^2", "m, m/s, m/s^2"),
    "counts": Choice("drive counts (--counts-per-m)", "drive counts (COUNTS_PER_M per metre)"),
}
"""Position units of the table (``--units``, ``<P>_UNITS``)."""

TABLE_TYPES: dict[str, Choice] = {
    "float": Choice("IEEE double"),
    "int32": Choice("counts, integer playback"),
}
"""C type of the table (``--type``, ``<P>_TYPE``)."""

DEFAULT_TYPE: dict[str, str] = {"si": "float", "counts": "int32"}
"""The table type when none is given, per unit."""

QUANTIZE_MODES: dict[str, Choice] = {
    "exact": Choice("steps re-solved on whole ticks (zero vibration on the grid)",
                    "steps solved on whole ticks"),
    "round": Choice("continuous step times rounded (for comparison only)",
                    "continuous steps rounded"),
    "optimal": Choice("not an MSIC but the optimal digital command (per-tick LP, "
                      "msic.grid.optimal), the shortest command at rest on the grid (zv or zvd "
                      "on every mode; seconds for zvd)", "per-tick LP"),
}
"""How the steps meet the tick grid (``--quantize``, ``<P>_QUANTIZE``), see msic.grid.quantize."""


def choice_help(registry: dict[str, Choice]) -> str:
    """The registry as one line of option help: ``name: help; ...; name.``

    Parameters
    ----------
    registry : dict of str to Choice
        One of this module's registries.

    Returns
    -------
    str
        The help text.
    """
    return "; ".join(f"{k}: {c.help}" if c.help else k for k, c in registry.items()) + "."


def header_note(registry: dict[str, Choice]) -> str:
    """The registry as the comment of its header macro: ``name: note; ...``.

    Parameters
    ----------
    registry : dict of str to Choice
        One of this module's registries.

    Returns
    -------
    str
        The comment text.
    """
    return "; ".join(f"{k}: {c.header}" for k, c in registry.items())
