"""The code generator as a pure service: a typed spec in, the header text and its summary out.

:func:`generate` designs the MSIC (Alshaya et al., Eq. 2-8: ``m`` steps of
amplitude ``A_k``, the acceleration stage ``tau_a``, cruise at ``v_cruise``,
the whole move ``T``) for the modes ``w_i`` (rad/s) and damping ``zeta_i`` of
a :class:`TableSpec`, puts it on the drive's tick grid
(:mod:`msic.grid.quantize`), encodes it (:mod:`msic_codegen.encoding.counts`), builds the
table (:mod:`msic_codegen.spec.table`) and renders the header (:mod:`msic_codegen.header.render`).
:func:`msic_codegen.verify.checking.validate_header` reads one back and runs every
check.  Neither writes a file or prints; the command line
(:mod:`msic_codegen.cli.main`) only turns options into specs and writes what comes back.

With ``--eta-max`` / ``--theta-max`` the bounds hold, by default (``bound_modes`` ``all``,
:data:`msic_codegen.spec.choices.BOUND_MODES`), on every mode of the crane model
(:class:`msic.grid.optimal_spill.WallBound`), and :attr:`Generated.wall` carries the
wall and swing of the table played through the model with all its modes and with one and
two more sloshing modes (:func:`wall_summary`): whether the wall has converged in the
mode count.

Residuals everywhere are per mode, normalized as the project does:
amplitude * w_i / v_cruise (0: at rest; 1: an unshaped velocity step).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from msic_codegen.design.summary import (
    ContinuousSummary,
    CountsSummary,
    ScheduleSummary,
    TableSummary,
)
from msic_codegen.spec.choices import quantize_mode
from msic_codegen.spec.table_bounds import spill_of, with_bounds
from msic_codegen.spec.table_spec import (
    DEFAULT_TIME_LIMIT,
    TableSpec,
    recorded_options,
)

if TYPE_CHECKING:
    from msic.core.design import DesignModes
    from msic.core.profile import Profile
    from msic.grid.tick_timing import QuantizedDesign
    from msic.studies.still import ModeChoice
    from msic_codegen.spec.table import DriveTable

__all__ = ["WALL_EXTRA_MODES", "Generated", "bound_spill", "crane_model", "generate",
           "as_played", "mode_choice_notes", "wall_summary"]

WALL_EXTRA_MODES = (1, 2, 3, 4)
"""Sloshing modes beyond the model's the summary also plays a bounded table through."""


@dataclass(frozen=True)
class Generated:
    """The header's text, the summary ``--json`` prints (less output, bytes), the source."""

    text: str
    summary: TableSummary
    """Typed; :meth:`TableSummary.to_json` (or the summary itself, a mapping) is the dict."""
    source: str | None = None
    wall: dict[str, Any] | None = None
    """A bounded table's wall figures (:func:`wall_summary`), the keys ``--json`` adds."""


def crane_model(spec: TableSpec, extra: int = 0) -> Any:
    """The spec's crane model with all its modes (swing + ``PLANT_SLOSH_MODES + extra``).

    Parameters
    ----------
    spec : TableSpec
        The inputs (its plant's h/W and l/H).
    extra : int
        Sloshing modes beyond the model's.

    Returns
    -------
    ModalModel
    """
    from msic.plant.model.crane import CraneParams
    from msic.plant.model.slosh_model import modal_model
    from msic_codegen.spec.table_spec import PLANT_SLOSH_MODES

    return modal_model(CraneParams.from_ratios(spec.plant.h_over_w, spec.plant.l_over_h),
                       n_slosh=PLANT_SLOSH_MODES + extra)


def bound_spill(spec: TableSpec) -> Any:
    """The LP's bound of the spec: on every mode of the crane model, or (``bound_modes``
    ``designed``) on the designed modes only; None without a bound.

    Parameters
    ----------
    spec : TableSpec
        The inputs.

    Returns
    -------
    SpillBound, WallBound or None
    """

    if spec.eta_max is None and spec.theta_max is None:
        return None
    if spec.bound_modes == "designed":
        return spill_of(spec)
    from msic.grid.optimal_spill import WallBound
    from msic_codegen.spec.choices import WALL_GUARD_MODES

    guard = crane_model(spec, WALL_GUARD_MODES) if spec.bound_modes == "all" else None
    return WallBound.of_model(crane_model(spec), spec.eta_max, spec.theta_max, guard)


def wall_summary(spec: TableSpec, tab: DriveTable) -> dict[str, Any]:
    """The bounded table's wall and swing on the crane model's modes, and with more modes.

    The table's playback (the accelerations the drive holds per tick) through
    :func:`msic.plant.model.wall.wall_figures` at every tick of the move: on the model with
    all its modes (what the bound holds on), and with one to four more sloshing modes
    (:data:`WALL_EXTRA_MODES`; ``bound_modes`` ``all`` bounds the first two of them too,
    :data:`~msic_codegen.spec.choices.WALL_GUARD_MODES`): where the figures beyond the
    bound's modes agree, the wall has converged in the mode count.

    Parameters
    ----------
    spec : TableSpec
        The inputs (its plant).
    tab : DriveTable
        The table.

    Returns
    -------
    dict
        ``bound_modes``, ``wall_peak_all_modes_m``, ``swing_peak_all_modes_rad``,
        ``wall_residual_all_modes_m``, ``swing_residual_all_modes_rad``, ``n_modes_all``,
        ``wall_peak_plus1_m`` ... ``wall_peak_plus4_m`` (and the swing's ``_plus`` peaks).
    """
    from msic.plant.model.wall import wall_figures

    prof = tab.playback().profile()
    full = wall_figures(crane_model(spec), prof, tab.rate)
    out: dict[str, Any] = {
        "bound_modes": spec.bound_modes,
        "n_modes_all": full.n_modes, "wall_peak_all_modes_m": full.wall_peak,
        "swing_peak_all_modes_rad": full.swing_peak,
        "wall_residual_all_modes_m": full.wall_residual,
        "swing_residual_all_modes_rad": full.swing_residual}
    for k in WALL_EXTRA_MODES:
        more = wall_figures(crane_model(spec, k), prof, tab.rate)
        out[f"wall_peak_plus{k}_m"] = more.wall_peak
        out[f"swing_peak_plus{k}_rad"] = more.swing_peak
    return out


def _rounding_lines(tab: DriveTable) -> list[str]:
    """The planner's note on rounding its setpoints to whole counts (at the default point)."""
    from msic_codegen.planner.rounding import rounding_effects

    st, sc = tab.stages, tab.schedule
    assert st is not None
    point = 0 if sc is None else sc.default
    freqs = tab.freqs if sc is None else sc.modes(point)[0]
    return rounding_effects(st, freqs, tab.rate, tab.a_max, tab.counts_per_m,
                            point).lines()


def _notes(spec: TableSpec, tab: Any, enc: Any, count_res: float | None,
           jerk_peak: float) -> list[str]:
    """The header's resolution and jerk notes (empty when there is nothing to say)."""
    from msic_codegen.spec.bounds import residual_limit

    notes = []
    if count_res is not None:
        notes.append(f"  count rounding: half a count is {100 * count_res:.3g} % of the smallest "
                     "unshaped residual v/w")
    if enc is not None:
        notes.append(f"  int32 steps: 1 unit = {enc.resolution():.2e} of the binding step; "
                     f"residual bound {residual_limit(tab):.2e}")
    out = ["", "Resolution", *notes] if notes else []
    if spec.j_max is not None:
        out += ["", "Jerk", f"  j_max {spec.j_max:.10g} m/s^3; largest |a_(j+1) - a_j| * rate "
                f"{jerk_peak:.10g} m/s^3"]
    return out


def mode_choice_notes(mc: ModeChoice) -> list[str]:
    """The header's note on the modes chosen by ``--plant-modes auto``.

    Parameters
    ----------
    mc : ModeChoice
        The choice (:func:`msic.studies.still.choose_modes`).

    Returns
    -------
    list of str
        Comment lines.
    """
    return ["", "Modes (--plant-modes auto)", *("  " + line for line in mc.lines())]


def as_played(spec: TableSpec, mc: ModeChoice, played: Profile) -> ModeChoice:
    """The choice with the residuals of the table itself (the choice was made on the exact
    MSIC: an optimal table, or count rounding, leaves its own), ``met`` judged on them.

    Parameters
    ----------
    spec : TableSpec
        The inputs (their crane model).
    mc : ModeChoice
        ``spec.mode_choice``.
    played : Profile
        The table written, as the drive plays it (``tab.playback().profile()``).

    Returns
    -------
    ModeChoice
    """
    from dataclasses import replace

    from msic.plant.model.wall import mode_residuals
    from msic.studies.still import LeftOut

    model = crane_model(spec)
    eta, theta = mode_residuals(model, played)
    wall, swing = float(eta.sum()), float(theta.sum())
    met = wall <= mc.fraction * mc.reference_wall_m and swing <= mc.fraction * \
        mc.reference_swing_rad
    left = tuple(LeftOut(i, float(model.freqs[i]), float(eta[i]), float(theta[i]))
                 for i in range(mc.n_modes, model.n_modes))
    return replace(mc, met=met, wall_residual_m=wall, swing_residual_rad=swing, left_out=left)


def _choice_json(spec: TableSpec, mc: ModeChoice, played: Profile) -> dict[str, Any]:
    """The ``mode_choice`` summary: the choice, and the table's residual on the crane model
    with one and two more sloshing modes (``wall_residual_plus1_m``, ...), so a user sees
    how far the figure has converged in the mode count."""
    from msic.plant.model.wall import wall_residual

    out = mc.to_json()
    for k in WALL_EXTRA_MODES:
        wall, swing = wall_residual(crane_model(spec, k), played)
        out[f"wall_residual_plus{k}_m"], out[f"swing_residual_plus{k}_rad"] = wall, swing
    return out


def _stored_design(stored: DriveTable, dm: DesignModes, ref: Any) -> QuantizedDesign:
    """An optimal table's own steps as its design (what :func:`generate` regenerates from)."""
    import numpy as np

    from msic.grid.tick_timing import QuantizedDesign

    return QuantizedDesign(stored.rate, dm, np.asarray(stored.accel, float),
                           tuple(stored.step_lengths), stored.ticks_cruise, stored.v_cruise,
                           stored.a_max, stored.v_max, stored.distance, stored.quantize, "v_max",
                           ref.tau_a, ref.T, stored.j_max)


def generate(spec: TableSpec, progress: Callable[[str], None] | None = None, *,
             stored: DriveTable | None = None) -> Generated:
    """Design, quantize, encode and render the drive table of ``spec``.

    Parameters
    ----------
    spec : TableSpec
        The inputs.
    progress : callable, optional
        Told, a line at a time, of long work (a schedule's grid search).
    stored : DriveTable, optional
        A header read back (:mod:`msic_codegen.design.regenerate`): with ``quantize='optimal'``
        its own steps are the design, not the LP solved again (up to a minute of solving,
        whose path depends on the time left: the same inputs need not give the same
        ticks); everything around them is generated as ever.  The checks of
        ``validate`` judge those steps on their own.

    Returns
    -------
    Generated
        The header text and the JSON summary (every key ``msic-codegen --json``
        prints but ``output`` and ``bytes``; ``warnings`` lists what to warn about).

    Raises
    ------
    MsicError
        Inputs the designer refuses (InputError), or no table as asked (DesignError).
    """
    from msic.core.move import plan_move
    from msic.errors import DesignError
    from msic.grid.quantize import quantize_exact, quantize_optimal, quantize_round
    from msic.grid.tick_timing import sparse_frequencies
    from msic_codegen.encoding.counts import (
        CountsEncoding,
        check_resolution,
        encode_counts,
        target_counts,
    )
    from msic_codegen.header.render import comment_block, render_header, render_library
    from msic_codegen.spec.bounds import jerk_limit, table_jerk
    from msic_codegen.spec.table import build_table

    r, c, distance, units = spec.rate, spec.counts_per_m, spec.distance, spec.units
    dm = spec.modes
    d = target_counts(distance, c) / c if units == "counts" else distance
    ref = plan_move(dm, spec.a_max, spec.v_max, d)
    exact = quantize_exact(dm, r, spec.a_max, spec.v_max, d, reference=ref)
    mode = quantize_mode(spec.quantize)
    reuse = stored if mode.stores_steps else None
    if reuse is not None:
        qd = _stored_design(reuse, dm, ref)
        alt = exact
    elif mode.lp:
        qd = quantize_optimal(dm, r, spec.a_max, spec.v_max, d, reference=ref,
                              time_limit=spec.time_limit or DEFAULT_TIME_LIMIT, j_max=spec.j_max,
                              spill=bound_spill(spec))
        alt = exact
    else:
        designs = {"exact": exact, "round": quantize_round(ref, r, spec.a_max)}
        qd, alt = designs[spec.quantize], designs[mode.alt]
    modes_w = dm.freqs[:dm.n_modes]
    count_res = enc = None
    if units == "counts":
        count_res = check_resolution(c, modes_w, qd.v_cruise)
    if spec.dtype == "int32":
        enc = encode_counts(qd, c) if reuse is None else CountsEncoding(
            c, reuse.q_scale, tuple(int(a) for a in reuse.accel_table), reuse.target_counts)
    tab = build_table(qd, units=units, dtype=spec.dtype, fmt=spec.fmt, prefix=spec.prefix,
                      robust=spec.robust, counts_per_m=c, encoding=enc,
                      accel_table=None if reuse is None or spec.dtype == "int32" else
                      tuple(float(a) for a in reuse.accel_table))
    tab = with_bounds(tab, spec)
    stage_set = None
    if spec.distance_range is not None:
        from msic.grid.stages import choose_stages
        from msic_codegen.planner.stages import encode_stages
        from msic_codegen.spec.table import replace_table

        if spec.schedule is None and spec.schedule_l is None:
            stage_set = choose_stages(dm, r, spec.a_max, spec.v_max, *spec.distance_range,
                                      gain_max=spec.stage_gain)
            tab = replace_table(tab, stages=encode_stages(stage_set, c, spec.a_max,
                                                          spec.v_max))
        else:
            from msic_codegen.design.schedule import design_schedule

            stage_set, stages, sched = design_schedule(spec, progress)
            tab = replace_table(tab, stages=stages, schedule=sched)
    res, amp = tab.residual()
    alt_res, _ = build_table(alt).residual()
    warnings = [f"{w:.6g} rad/s has only {s:.3g} samples per period at {r} Hz (< 10)"
                for w, s in sparse_frequencies(r, dm.freqs)]
    played = float(tab.playback().position[-1])
    if abs(played - distance) > 1e-9 * max(distance, 1.0):
        where = "short of" if played < distance else "past"
        warnings.append(f"the table ends at {played:.9g} m, {1e3 * abs(distance - played):.4g}"
                        f" mm {where} the distance {distance:g} m (--quantize {spec.quantize})")
    jerk_peak = table_jerk(tab)
    if spec.j_max is not None and jerk_peak > jerk_limit(tab):
        raise DesignError("j_max", spec.j_max, "a jerk limit the table keeps to its resolution",
                          f"the rounded table jumps by {jerk_peak:.10g} m/s^3 (internal)")
    record: dict[str, Any] = {
        "tau_a_continuous": ref.tau_a, "T_continuous": ref.T,
        "cost_ticks": tab.ticks_total - ref.T * r, "residual": [float(x) for x in res],
        "residual_alt": [float(x) for x in alt_res], "alt_name": alt.quantize}
    options = recorded_options(spec)
    if options:
        record["options"] = options
    notes = _notes(spec, tab, enc, count_res, jerk_peak)
    # the table as played, once, for the choice's figures (as_played, _choice_json)
    prof = None if spec.mode_choice is None else tab.playback().profile()
    mc = None if prof is None else as_played(spec, spec.mode_choice, prof)
    if mc is not None:
        notes = [*mode_choice_notes(mc), *notes]
        if not mc.met:
            why = (f"all that could be at {r} Hz" if not spec.mode_choice.met else
                   "chosen on the exact MSIC, which meets the rule; --plant-modes "
                   f"{mc.n_model} designs from all")
            warnings.append(f"--plant-modes auto: the table, designed from {mc.n_modes} of the "
                            f"crane model's {mc.n_model} modes ({why}), leaves "
                            f"{mc.wall_residual_m:.3g} m of wall and "
                            f"{mc.swing_residual_rad:.3g} rad of swing, over "
                            f"{100 * mc.fraction:g} % of the rigid-body move's")
    from msic_codegen.planner.stages import planner_summary

    if stage_set is not None and tab.stages is not None:
        pl = planner_summary(stage_set, tab.stages)
        notes += ["", "Planner (<prefix>_plan, <prefix>_move_next)",
                  f"  any |D| of {pl['dist_min_counts']}..{pl['dist_max_counts']} counts, either "
                  f"sign; {pl['stages']} stages of {min(tab.stages.ns)}..{max(tab.stages.ns)} "
                  "ticks per step",
                  f"  at most {pl['stage_loss_ticks']} ticks ({100 * pl['stage_loss']:.2g} %) over "
                  f"the best stage length; {pl['plan_divisions']} 64-bit divisions per plan",
                  *_rounding_lines(tab)]
    if notes:
        record["notes"] = notes
    lines = [*mode.preamble, *comment_block(tab, record)]
    text, source = (render_header(tab, lines), None) if spec.split is None else \
        render_library(tab, lines, *spec.split)
    sc = tab.schedule
    summary = TableSummary(
        rate=r, freqs=list(tab.freqs), zeta=list(tab.zetas), virtual_freqs=list(tab.virtual),
        robust=spec.robust, quantize=spec.quantize, units=units, dtype=spec.dtype,
        fmt=spec.fmt, prefix=spec.prefix, m=tab.m, step_ticks=tab.step_ticks,
        step_lengths=list(tab.step_lengths), accel=list(tab.accel),
        ticks_accel=tab.ticks_accel, ticks_cruise=tab.ticks_cruise,
        ticks_total=tab.ticks_total, tau_a=tab.tau_a, T=tab.T, v_cruise=tab.v_cruise,
        distance=tab.distance, distance_played=played, a_max=spec.a_max, v_max=spec.v_max,
        j_max=spec.j_max, jerk_peak=jerk_peak, eta_max=spec.eta_max, theta_max=spec.theta_max,
        limited_by=qd.limited_by, residual=[float(x) for x in res],
        residual_abs_m=[float(x) for x in amp], alt=mode.alt,
        residual_alt=[float(x) for x in alt_res],
        continuous=ContinuousSummary(ref.tau_a, ref.T, ref.v_cruise),
        cost_ticks=tab.ticks_total - ref.T * r,
        cost_bound_ticks=exact.cost_bound_ticks - ref.T * r, counts_per_m=c,
        crc32=f"0x{tab.crc32():08X}", warnings=warnings,
        counts=None if enc is None else CountsSummary(
            list(enc.accel_q), enc.q_scale, enc.target_counts, enc.resolution()),
        count_resolution=None if count_res is None else float(count_res),
        planner=planner_summary(stage_set, tab.stages)
        if stage_set is not None and tab.stages is not None else None,
        schedule=None if sc is None or tab.stages is None else ScheduleSummary(
            list(sc.h_axis), list(sc.l_axis), sc.points, sc.residual, spec.schedule_bound,
            sc.default, [len(tab.stages.stage_range(p)) for p in range(sc.points)]),
        mode_choice=None if mc is None or prof is None else _choice_json(spec, mc, prof))
    wall = wall_summary(spec, tab) if spec.eta_max is not None or spec.theta_max is not None \
        else None
    return Generated(text, summary, source, wall)

