"""What a drive table is asked to be: the plant's modes, the table's spec, as recorded.

:class:`TableSpec` is the code generator's input (validated on construction: each field
named in its error); :class:`PlantModes` the crane model a spec may take its modes from
(h/W, l/H: a :class:`msic.plant.model.spec.PlantSpec` and how many of its modes the design uses);
:func:`recorded_options` the header's line of the few inputs no macro carries, so that
the header can be regenerated from its own values (:mod:`msic_codegen.design.regenerate`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

from msic.core.nominal import NOMINAL_A_MAX, NOMINAL_DISTANCE, NOMINAL_V_MAX
from msic.core.robust import ROBUST_VARIANTS
from msic.errors import InputError, check_choice, check_positive
from msic.grid.stages import DEFAULT_GAIN
from msic.grid.tick_timing import check_nyquist, check_rate
from msic.io.spec import DesignSpec
from msic.plant.model.spec import DEFAULT_H_OVER_W, DEFAULT_L_OVER_H, DEFAULT_N_SLOSH, PlantSpec
from msic_codegen.encoding.counts import check_position_scale
from msic_codegen.spec.choices import (
    BOUND_MODES,
    DEFAULT_BOUND_MODES,
    DEFAULT_TYPE,
    QUANTIZE_MODES,
    TABLE_FORMATS,
    TABLE_TYPES,
    UNITS,
    quantize_mode,
)
from msic_codegen.spec.table_bounds import check_bounds

if TYPE_CHECKING:
    from msic.core.design import DesignModes
    from msic.plant.model.slosh_model import ModalModel
    from msic.studies.still import ModeChoice

__all__ = ["DEFAULT_TIME_LIMIT", "MAX_SCHEDULE_POINTS", "PLANT_SLOSH_MODES", "PlantModes",
           "TableSpec", "option_number", "recorded_options"]

PLANT_SLOSH_MODES = DEFAULT_N_SLOSH
"""The crane model kept in full (swing + 6 sloshing modes), as msic.plant.model.simulate uses it."""
MAX_SCHEDULE_POINTS = 256
"""Operating points a schedule may have in all (h points x l points)."""
DEFAULT_TIME_LIMIT = 60.0
"""Seconds the optimal command's LP bisection may take when no limit is given."""



@dataclass(frozen=True)
class PlantModes:
    """The crane model's ``n_modes`` lowest modes at ``h/W``, ``l/H`` (what a designer models):
    a :class:`msic.plant.model.spec.PlantSpec` of the ratios, and how many of its modes the
    design uses."""

    h_over_w: float = DEFAULT_H_OVER_W
    l_over_h: float = DEFAULT_L_OVER_H
    n_modes: int | None = None
    """None (the default, ``--plant-modes auto``): chosen by :mod:`msic.studies.still`'s rule
    when a :class:`TableSpec` is made from the crane model."""

    def __post_init__(self) -> None:
        if self.n_modes is not None and not 1 <= self.n_modes <= PLANT_SLOSH_MODES + 1:
            raise InputError("plant_modes", self.n_modes,
                             f"1 to {PLANT_SLOSH_MODES + 1} modes of the crane model")

    @property
    def plant_spec(self) -> PlantSpec:
        """The crane at these ratios, its model kept in full (``PLANT_SLOSH_MODES``)."""
        return PlantSpec.from_ratios(self.h_over_w, self.l_over_h, PLANT_SLOSH_MODES)

    def model(self) -> ModalModel:
        """The modal model (:mod:`msic.plant.model.slosh_model`), cut to ``n_modes`` (all of
        its modes while ``n_modes`` is None: not chosen yet).

        Returns
        -------
        ModalModel
            Its freqs (rad/s), zetas, participations.

        Raises
        ------
        DesignError
            A ratio outside the range the crane model covers.
        """
        return self.plant_spec.model(self.n_modes or PLANT_SLOSH_MODES + 1)


@dataclass(frozen=True)
class TableSpec:
    """Everything a drive table is generated from, validated on construction.

    ``freqs`` (rad/s) None: the modes of ``plant``; ``zetas`` None: the plant's
    damping, or 0.  ``dtype`` None: :data:`msic_codegen.spec.choices.DEFAULT_TYPE` of the
    units.  ``time_limit`` None: :data:`DEFAULT_TIME_LIMIT` (a limit given is only
    allowed with ``quantize='optimal'``).  ``j_max`` m/s^3, None: no jerk limit.

    Raises
    ------
    InputError
        A value out of range or a combination that does not go together.
    DesignError
        Modes the designer refuses, or above the Nyquist frequency.
    """

    rate: int = 1000
    freqs: tuple[float, ...] | None = None
    zetas: tuple[float, ...] | None = None
    plant: PlantModes = PlantModes()
    a_max: float = NOMINAL_A_MAX
    v_max: float = NOMINAL_V_MAX
    distance: float = NOMINAL_DISTANCE
    robust: str = "zv"
    zvd_modes: tuple[int, ...] | None = None
    band: tuple[float, float] = (-0.3, 0.5)
    ei_modes: tuple[int, ...] | None = None
    fmt: str = "steps"
    units: str = "si"
    dtype: str | None = None
    counts_per_m: float = 1e6
    prefix: str = "msic"
    quantize: str = "exact"
    time_limit: float | None = None
    j_max: float | None = None
    eta_max: float | None = None
    theta_max: float | None = None
    """Bounds on |eta| (m) and |theta| (rad) at every tick, on the crane model's modes."""
    split: tuple[str, str] | None = None
    """(header name, source name): the tables in a source of their own (``--split``)."""
    distance_range: tuple[float, float] | None = None
    """(MIN, MAX) |distance|, m: a run-time planner for any distance between (``int32`` only)."""
    stage_gain: float = DEFAULT_GAIN
    """The planner's stages: ``sum |A_k| dtau / v`` at most this (``msic.grid.stages``)."""
    schedule: tuple[float, float, int] | None = None
    """(LO, HI, POINTS) of h/W: the planner's stages at each grid point (``--schedule``)."""
    schedule_l: tuple[float, float, int] | None = None
    """(LO, HI, POINTS) of l/H [the plant's l/H only]."""
    schedule_bound: float = 0.05
    """The largest residual between grid points the schedule may leave (1: unshaped)."""
    bound_modes: str = DEFAULT_BOUND_MODES
    """The modes ``eta_max`` / ``theta_max`` hold on (``all`` or ``designed``: BOUND_MODES)."""
    modes: DesignModes = field(init=False, repr=False, compare=False)
    """The designer's modes (Eq. 6 rows), resolved and checked below Nyquist on construction."""
    mode_choice: ModeChoice | None = field(init=False, repr=False, compare=False)
    """How many of the crane model's modes were chosen (``plant.n_modes`` None), else None."""

    def __post_init__(self) -> None:
        def put(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        mode = quantize_mode(self.quantize)
        if self.time_limit is not None and not mode.lp:
            raise InputError("time_limit", self.time_limit,
                             "a time limit only with --quantize optimal")
        put("rate", check_rate(self.rate))
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]{0,30}", self.prefix or ""):
            raise InputError("prefix", self.prefix, "a C identifier (letters, digits, _; not "
                             "starting with a digit; at most 31 characters)")
        if self.j_max is not None:
            put("j_max", check_positive("j_max", self.j_max, "m/s^3"))
            if not mode.lp:
                raise InputError("j_max", self.j_max, "a jerk limit only with --quantize "
                                 "optimal (an MSIC's acceleration jumps at every step)")
        for name, value in check_bounds(self).items():
            put(name, value)
        for name, value, registry in (("format", self.fmt, TABLE_FORMATS),
                                      ("units", self.units, UNITS),
                                      ("quantize", self.quantize, QUANTIZE_MODES),
                                      ("robust", self.robust, ROBUST_VARIANTS),
                                      ("bound_modes", self.bound_modes, BOUND_MODES)):
            check_choice(name, value, registry)
        put("dtype", self.dtype or DEFAULT_TYPE[self.units])
        check_choice("type", self.dtype, TABLE_TYPES)
        if self.dtype == "int32" and self.units != "counts":
            raise InputError("type", self.dtype, "float with --units si (int32 tables are "
                             "drive counts: add --units counts --counts-per-m N)")
        put("a_max", check_positive("a_max", self.a_max, "m/s^2"))
        put("v_max", check_positive("v_max", self.v_max, "m/s"))
        put("distance", check_positive("distance", self.distance, "m"))
        put("mode_choice", None)
        if self.plant.n_modes is None and self.freqs is None:
            choice = _choose(self)
            put("plant", replace(self.plant, n_modes=choice.n_modes))
            put("mode_choice", choice)
        dm = self.design_spec().modes()
        check_nyquist(self.rate, dm.freqs)
        put("modes", dm)
        put("counts_per_m", check_position_scale(self.counts_per_m, self.distance))
        if self.time_limit is not None:
            put("time_limit", check_positive("time_limit", self.time_limit, "s"))
        if self.distance_range is not None:
            lo, hi = self.distance_range
            text = f"{lo:g},{hi:g}"
            if self.dtype != "int32" or not mode.planner:
                raise InputError("distance_range", text, "a planner in drive counts: "
                                 "--units counts (int32) with --quantize exact")
            if not (lo > 0 and hi >= lo and hi < float("inf")):
                raise InputError("distance_range", text, "MIN,MAX in m with 0 < MIN <= MAX "
                                 "(|distance|; the planner takes either sign)")
        if self.schedule is not None or self.schedule_l is not None:
            if self.distance_range is None:
                raise InputError("schedule", self.schedule or self.schedule_l,
                                 "a schedule of the planner: add --distance-range MIN,MAX")
            if self.freqs is not None:
                raise InputError("schedule", self.schedule or self.schedule_l,
                                 "the crane model's modes (a schedule recomputes them at each "
                                 "h/W, l/H), not --freqs / --from")
            put("schedule_bound", check_positive("schedule_bound", self.schedule_bound,
                                                 "(fraction of an unshaped move's residual)"))
            counts = [int(a[2]) for a in (self.schedule, self.schedule_l) if a is not None]
            if counts and counts[0] * (counts[1] if len(counts) > 1 else 1) > MAX_SCHEDULE_POINTS:
                raise InputError("schedule", "x".join(map(str, counts)) + " points",
                                 f"at most {MAX_SCHEDULE_POINTS} operating points in all (each "
                                 "is designed and stored; the bound is checked between them)")

    def design_spec(self) -> DesignSpec:
        """The designer's inputs (:class:`msic.io.spec.DesignSpec`), the plant's modes resolved.

        Returns
        -------
        DesignSpec
            Frequencies, damping, robust variant and its options.

        Raises
        ------
        DesignError
            The crane model's ratios out of range.
        """
        f, z = self.freqs, self.zetas
        if f is None:
            model = self.plant.model()
            f = tuple(float(w) for w in model.freqs)
            if z is None:
                z = tuple(float(x) for x in model.zetas)
        return DesignSpec(f, z, self.robust, self.zvd_modes, self.band, self.ei_modes)


def _choose(spec: TableSpec) -> ModeChoice:
    """The crane model's modes a table of ``spec`` is designed from (:mod:`msic.studies.still`).

    Each candidate is the tick-exact MSIC of the spec's robust variant at its rate (an
    optimal table is chosen for as its exact twin: the LP then runs once, on the modes
    chosen); what cannot be designed is skipped or ends the search as
    :func:`msic.studies.still.choose_modes` says.
    """
    from msic.studies.still import choose_on_grid

    model = spec.plant.plant_spec.model(PLANT_SLOSH_MODES + 1)
    f = tuple(float(w) for w in model.freqs)
    z = tuple(float(x) for x in model.zetas) if spec.zetas is None else None

    def modes_of(n: int) -> DesignModes:
        zn = z[:n] if z is not None else spec.zetas
        return DesignSpec(f[:n], zn, spec.robust, spec.zvd_modes, spec.band,
                          spec.ei_modes).modes()

    return choose_on_grid(model, spec.a_max, spec.v_max, spec.distance, spec.rate, modes_of)


def option_number(x: float) -> str:
    """A float as the header records an option: the shortest text that reads back the same.

    Parameters
    ----------
    x : float
        The value.

    Returns
    -------
    str
        ``repr`` without a trailing ``.0`` (``1`` for 1.0, ``0.005``).
    """
    s = repr(float(x))
    return s[:-2] if s.endswith(".0") else s


def recorded_options(spec: TableSpec) -> str:
    """The options the header's macros and tables do not carry, as ``msic-codegen`` takes them.

    With these, the macros and the tables, the header's inputs are complete:
    :mod:`msic_codegen.design.regenerate` writes the header again from them, byte for byte.
    Options at their defaults are left out, so most headers record none.

    Parameters
    ----------
    spec : TableSpec
        The inputs.

    Returns
    -------
    str
        ``--name value`` pairs, space-separated (empty: none).
    """
    def nums(values: Any) -> str:
        return ",".join(str(v) if isinstance(v, int) else option_number(v) for v in values)

    defaults = TableSpec.__dataclass_fields__
    items: list[tuple[str, str]] = []
    if spec.zvd_modes is not None:
        items.append(("--zvd-modes", nums(spec.zvd_modes)))
    if spec.robust == "ei" and spec.band != defaults["band"].default:
        items.append(("--band", nums(spec.band)))
    if spec.ei_modes is not None:
        items.append(("--ei-modes", nums(spec.ei_modes)))
    if spec.distance_range is not None:
        items.append(("--distance-range", nums(spec.distance_range)))
        if spec.stage_gain != DEFAULT_GAIN:
            items.append(("--stage-gain", option_number(spec.stage_gain)))
    for name, axis in (("--schedule", spec.schedule), ("--schedule-l", spec.schedule_l)):
        if axis is not None:
            items.append((name, nums((axis[0], axis[1], int(axis[2])))))
    scheduled = spec.schedule is not None or spec.schedule_l is not None
    if scheduled and spec.schedule_bound != defaults["schedule_bound"].default:
        items.append(("--schedule-bound", option_number(spec.schedule_bound)))
    # the crane the modes came from: a schedule's default point and the axis not scheduled,
    # or the crane a stream simulates for the table (bounded tables carry PLANT_ macros)
    on_macros = spec.eta_max is not None or spec.theta_max is not None
    if scheduled or (spec.freqs is None and not on_macros):
        for name, value, default in (("--h-over-w", spec.plant.h_over_w, PlantModes.h_over_w),
                                     ("--l-over-h", spec.plant.l_over_h, PlantModes.l_over_h)):
            if value != default:
                items.append((name, option_number(value)))
    if spec.bound_modes != DEFAULT_BOUND_MODES:
        items.append(("--bound-modes", spec.bound_modes))
    if spec.mode_choice is not None:
        # the modes were chosen by the rule: choosing again gives the same ones (and the
        # header's note on them)
        items.append(("--plant-modes", "auto"))
    return " ".join(f"{k} {v}" for k, v in items)


