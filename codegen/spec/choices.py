"""The code generator's choices, one registry each: the options, the header and the reader
read them from here.

- :data:`TABLE_FORMATS`: ``steps`` (the m step amplitudes A_k of Eq. 2 and their
  tick counts, played by an integrating routine), ``samples`` (one setpoint per
  tick), ``both``;
- :data:`UNITS`: ``si`` (m, m/s, m/s^2) or ``counts`` (drive counts);
- :data:`TABLE_TYPES`: ``float`` (IEEE double) or ``int32`` (integer playback);
- :data:`BOUND_MODES`: which modes ``--eta-max`` / ``--theta-max`` hold on (``all``: the
  wall, every mode of the crane model and of the crane with :data:`WALL_GUARD_MODES` more
  sloshing modes; ``model``: the model's modes alone; ``designed``: the designed modes only);
- :data:`QUANTIZE_MODES`: how the step times meet the drive's tick grid, each entry a
  :class:`QuantizeMode` that also carries what the spec, the design, the header and the
  validator ask of it (its options, the quantization it is compared with, its header
  text, its checks), so none of them compares the name.

The robust variants (zv, zvd, ei) are :data:`msic.core.robust.ROBUST_VARIANTS`.
A new choice is one entry here plus what builds and plays it
(:mod:`msic_codegen.spec.table`, the templates).
"""

from __future__ import annotations

from dataclasses import dataclass

from msic.grid.optimal_options import WALL_GUARD_MODES as _GUARD

__all__ = ["BOUND_MODES", "DEFAULT_BOUND_MODES", "DEFAULT_TYPE", "GUARD_TOL", "QUANTIZE_MODES",
           "TABLE_FORMATS", "TABLE_TYPES", "UNITS", "UNKNOWN_QUANTIZE", "Choice", "QuantizeMode",
           "WALL_GUARD_MODES", "choice_help", "header_note", "quantize_mode"]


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

BOUND_MODES: dict[str, Choice] = {
    "all": Choice("the wall: every mode of the crane model (swing + all its sloshing modes), "
                  "designed for or not, and of the same crane with 2 more "
                  "sloshing modes (a guard against the model's truncation), at every tick of "
                  "the whole move",
                  "every mode of the crane model (PLANT_SLOSH_MODES sloshing + swing) and of "
                  "the crane with 2 more sloshing modes"),
    "model": Choice("every mode of the crane model, no guard (two more sloshing modes may "
                    "exceed the bound: 10-30 % at tight bounds)",
                    "every mode of the crane model (PLANT_SLOSH_MODES sloshing + swing)"),
    "designed": Choice("the designed modes only (the modes above them may exceed the bound)",
                       "the designed modes only"),
}
"""The modes ``--eta-max`` / ``--theta-max`` hold on (``--bound-modes``; the header's options
line records a value other than :data:`DEFAULT_BOUND_MODES`)."""

WALL_GUARD_MODES = _GUARD
"""Sloshing modes beyond the crane model that ``--bound-modes all`` bounds too
(:data:`msic.grid.optimal_options.WALL_GUARD_MODES`)."""
GUARD_TOL = 1e-3
"""Relative tolerance of the guard check: the LP holds the guard model's coefficients on the
model's frequencies, which the truncation moves by ~1e-6 (1e-5 of the peak seen)."""

DEFAULT_BOUND_MODES = "all"
"""The bound is on the wall (issue 27)."""

@dataclass(frozen=True)
class QuantizeMode(Choice):
    """One ``--quantize`` value: its help and header note, and what the code asks of it.

    The defaults are the tick-exact MSIC's answers where no flag is set (a name not in
    :data:`QUANTIZE_MODES`, not yet checked, reads :data:`UNKNOWN_QUANTIZE`: these).
    """

    alt: str = "exact"
    """The other quantization a table is compared with: its residuals (``residual_<alt>``),
    the validator's reference design and its ``T_<alt>``."""
    ends_exactly: bool = True
    """The move ends exactly at the distance, at rest (as
    :data:`msic.grid.tick_timing.ENDS_EXACTLY`; the header's int32 player says so)."""
    lp: bool = False
    """The optimal digital command, solved by per-tick LPs (``quantize_optimal``), not an MSIC:
    it alone takes ``--time-limit``, ``--j-max`` and ``--eta-max`` / ``--theta-max``."""
    stores_steps: bool = False
    """Regenerating a header keeps its stored steps (an LP's answer is not solved again)."""
    planner: bool = False
    """Takes the run-time planner (``--distance-range``, with int32 counts)."""
    equal_steps: bool = False
    """Every step the same whole number of ticks (the validator's ``ticks`` check)."""
    cost_bound: bool = False
    """Held to the grid cost bound ``ceil(T rate) + m`` (the validator's ``time_cost`` verdict)."""
    shortest: bool = False
    """The shortest command at rest on the grid: the validator's ``optimal`` check (no longer
    than the tick-exact MSIC), the header's cost line against the continuous MSIC."""
    preamble: tuple[str, ...] = ()
    """What the header's comment says first about the table."""
    title: str = "multi-step input command (MSIC)"
    """What the header's first line calls the table."""
    command: str = "MSIC-{robust}"
    """The command's name, ``{robust}`` the robust variant in capitals."""
    command_label: str = "robust variant"
    """The design record's label of that name."""
    source: str = "Alshaya et al., MSIC, Eq. 2-8"
    """Where the design comes from (the header's generator line)."""


QUANTIZE_MODES: dict[str, QuantizeMode] = {
    "exact": QuantizeMode("steps re-solved on whole ticks (zero vibration on the grid)",
                          "steps solved on whole ticks", alt="round", planner=True,
                          equal_steps=True, cost_bound=True),
    "round": QuantizeMode(
        "continuous step times rounded (for comparison only)", "continuous steps rounded",
        ends_exactly=False,
        preamble=("QUANTIZE=round: the continuous step times rounded to ticks, for comparison",
                  "only; this table is not zero-vibration and does not end exactly at the",
                  "distance.", "")),
    "optimal": QuantizeMode(
        "not an MSIC but the optimal digital command (per-tick LP, msic.grid.optimal), the "
        "shortest command at rest on the grid (zv or zvd on every mode; seconds for zvd)",
        "per-tick LP", lp=True, stores_steps=True, shortest=True,
        preamble=("QUANTIZE=optimal: the optimal digital command, not an MSIC: per-tick",
                  "accelerations from linear programs on this grid, the fewest ticks of any",
                  "command at this rate that leaves the modes at rest within a_max and v_max;",
                  "its runs of equal acceleration are the steps.", ""),
        title="optimal digital command (per-tick LP on the drive's grid)",
        command="optimal digital ({robust} rows)", command_label="command",
        source="the optimal digital command, msic.grid.optimal; the MSIC of Alshaya et al. "
               "for reference"),
}
"""How the steps meet the tick grid (``--quantize``, ``<P>_QUANTIZE``), see msic.grid.quantize."""

UNKNOWN_QUANTIZE = QuantizeMode("")
"""The entry :func:`quantize_mode` gives a name not in :data:`QUANTIZE_MODES` (every flag
off): a spec checks its options against it before it checks the name itself."""


def quantize_mode(name: str) -> QuantizeMode:
    """The registry's entry for a ``--quantize`` value.

    Parameters
    ----------
    name : str
        A key of :data:`QUANTIZE_MODES`, or a name not yet checked.

    Returns
    -------
    QuantizeMode
        Its entry, or :data:`UNKNOWN_QUANTIZE`.
    """
    return QUANTIZE_MODES.get(name, UNKNOWN_QUANTIZE)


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
