"""``msic-codegen``: write an MSIC drive table as a C header, and validate one.

    msic-codegen --rate 1000 -o drive_table.h      # generate (the group's own options)
    msic-codegen validate drive_table.h --compile  # check a header

Every bad input ends as ``error: <parameter>=<value>: <what is allowed>`` on
stderr with exit code 2, before anything is written.  ``validate`` exits 0
when every check passes, 1 when one fails (the reasons are printed).

Residuals everywhere are per mode, normalized as the project does:
amplitude * w_i / v_cruise, the fraction of what an unshaped, instant
velocity step to v_cruise would leave (0: at rest; 1: no shaping at all).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import click

from msic.core.nominal import NOMINAL_A_MAX, NOMINAL_DISTANCE, NOMINAL_FREQS, NOMINAL_V_MAX
from msic.core.robust import ROBUST_VARIANTS, robust_help
from msic.errors import InputError
from msic.grid.stages import DEFAULT_GAIN
from msic.grid.tick_timing import check_rate
from msic.io.commandline import Group, usage_errors
from msic.io.spec import load_modes_file, parse_floats, parse_ints
from msic.studies.options import plant_options
from msic.studies.still import STILL_FRACTION, STILL_RULE
from msic_codegen.spec.choices import (
    BOUND_MODES,
    DEFAULT_BOUND_MODES,
    DEFAULT_TYPE,
    QUANTIZE_MODES,
    TABLE_FORMATS,
    TABLE_TYPES,
    UNITS,
    choice_help,
)
from msic_codegen.spec.table_spec import DEFAULT_TIME_LIMIT, PlantModes
from msic_codegen.spec.version import __version__
from msic_codegen.verify.target import TARGETS

__all__ = ["CONTEXT", "format_summary", "main", "validate_cmd"]


def _warn(msg: str) -> None:
    click.echo(f"warning: {msg}", err=True)


def _grid_option(name: str, text: str | None) -> tuple[float, float, int] | None:
    """LO,HI,POINTS of a schedule axis (None: not given)."""
    if text is None:
        return None
    v = parse_floats(name, text)
    if len(v) != 3 or v[2] != int(v[2]):
        raise InputError(name, text, "LO,HI,POINTS, e.g. 0.1,0.4,10")
    return v[0], v[1], int(v[2])


def _modes_from_options(freqs: str | None, from_file: str | None, zeta: str | None,
                        plant: bool, h_over_w: float, l_over_h: float, plant_modes: int
                        ) -> tuple[tuple[float, ...] | None, tuple[float, ...] | None,
                                   PlantModes]:
    """--freqs, --from or --plant (the default) as the spec's freqs, zetas and plant."""
    chosen = [name for name, on in (("--freqs", freqs is not None), ("--from", from_file),
                                    ("--plant", plant)) if on]
    if len(chosen) > 1:
        raise InputError("freqs", " and ".join(chosen),
                         "one source of frequencies: --freqs, --from or --plant")
    f: tuple[float, ...] | None = None
    z: tuple[float, ...] | None = None
    if from_file:
        f, z = load_modes_file(from_file)
    elif freqs is not None:
        f = parse_floats("freqs", freqs)
    # the default source: the crane model at the nominal case
    pm = PlantModes(h_over_w, l_over_h, plant_modes) if f is None else PlantModes()
    if zeta is not None:
        z = parse_floats("zeta", zeta)
    return f, z, pm


CONTEXT = {"help_option_names": ["-h", "--help"], "max_content_width": 100}


def _given(ctx: click.Context, name: str) -> bool:
    """The option was given (command line or environment), not left at its default."""
    src = ctx.get_parameter_source(name)
    return src in (click.core.ParameterSource.COMMANDLINE,
                   click.core.ParameterSource.ENVIRONMENT)


def _refuse_idle_options(ctx: click.Context, robust: str, own_freqs: bool,
                         distance_range: str | None, schedule: bool) -> None:
    """An option given where it changes nothing is an error, not silently ignored."""
    needs = [("stage_gain", distance_range is not None, "with --distance-range (the "
              "planner's stages)"),
             ("schedule_bound", schedule, "with --schedule or --schedule-l"),
             ("band", robust == "ei", "with --robust ei (its virtual frequencies)"),
             ("ei_modes", robust == "ei", "with --robust ei")]
    # the crane model's ratios pick its modes; with --freqs / --from they only matter for a
    # bound or a schedule, which refuse bare frequencies themselves
    needs += [(n, not own_freqs, "with the crane model's modes (--plant, the default), not "
               "--freqs / --from") for n in RATIO_PLANT]
    for name, ok, allowed in needs:
        if _given(ctx, name) and not ok:
            raise InputError(name, ctx.params[name], f"only {allowed}: here it would change "
                             "nothing")


RATIO_PLANT = ("h_over_w", "l_over_h", "plant_modes")
"""The plant as the paper's ratios (:data:`msic.studies.options.PLANT_OPTIONS`)."""


@click.group(cls=Group, invoke_without_command=True, context_settings=CONTEXT)
@click.option("--rate", default="1000", show_default=True,
              help="Drive sample rate, Hz: a positive whole number.")
@click.option("-o", "--output", default="drive_table.h", show_default=True,
              type=click.Path(dir_okay=False), help="Header to write (atomically).")
@click.option("--freqs", default=None,
              help="Modal natural frequencies, rad/s, comma-separated (e.g. the paper's "
                   f"{','.join(map(str, NOMINAL_FREQS))}) [the crane model's, see --plant].")
@click.option("--from", "from_file", type=click.Path(dir_okay=False), default=None,
              help="JSON with 'freqs' (rad/s) and 'zeta', as `msic identify` writes.")
@click.option("--zeta", default=None, help="Damping ratio(s): one, or one per frequency [0].")
@click.option("--plant", is_flag=True,
              help="Take the frequencies from the crane model (msic.plant.model.slosh_model): the "
                   "default when neither --freqs nor --from is given, so the table fits the "
                   "crane the built-in virtual drive moves.")
@plant_options(names=RATIO_PLANT, wording={
    "h_over_w": "Plant: liquid depth ratio h/W (the paper's nominal 0.1).",
    "l_over_h": "Plant: link length ratio l/H (the paper's nominal 3).",
    "plant_modes": "Plant: how many of its lowest modes to design for; auto: "
                   + STILL_RULE.format(pct=100 * STILL_FRACTION) + " (the rigid-body move: "
                   "bang-coast-bang at --a-max, --v-max), judged on the model's swing and "
                   "all its sloshing modes as the drive plays the table."})
@click.option("--a-max", type=float, default=NOMINAL_A_MAX, show_default=True,
              help="Acceleration limit, m/s^2.")
@click.option("--v-max", type=float, default=NOMINAL_V_MAX, show_default=True,
              help="Velocity limit (cruise velocity), m/s.")
@click.option("--distance", type=float, default=NOMINAL_DISTANCE, show_default=True,
              help="Move distance, m.")
@click.option("--robust", type=click.Choice(list(ROBUST_VARIANTS)), default="zv",
              show_default=True, help=robust_help())
@click.option("--zvd-modes", default=None, help="With zvd: 1-based modes with derivative rows.")
@click.option("--band", default="-0.3,0.5", show_default=True,
              help="With ei: fractional frequency uncertainty lo,hi.")
@click.option("--ei-modes", default=None, help="With ei: 1-based modes to widen [all].")
@click.option("--format", "fmt", type=click.Choice(list(TABLE_FORMATS)),
              default="steps", show_default=True, help=choice_help(TABLE_FORMATS))
@click.option("--units", type=click.Choice(list(UNITS)), default="si", show_default=True,
              help=choice_help(UNITS))
@click.option("--counts-per-m", type=float, default=1e6, show_default=True,
              help="Drive counts per metre (with --units counts).")
@click.option("--type", "dtype", type=click.Choice(list(TABLE_TYPES)), default=None,
              help="Table type: " + " or ".join(f"{k} ({c.help})" for k, c in TABLE_TYPES.items())
                   + " [" + ", ".join(f"{t} for {u}" for u, t in DEFAULT_TYPE.items()) + "].")
@click.option("--prefix", default="msic", show_default=True,
              help="Name prefix of every macro, table and function.")
@click.option("--quantize", type=click.Choice(list(QUANTIZE_MODES)), default="exact",
              show_default=True, help=choice_help(QUANTIZE_MODES))
@click.option("--time-limit", type=float, default=DEFAULT_TIME_LIMIT, show_default=True,
              help="With --quantize optimal: seconds its LP bisection may take.")
@click.option("--j-max", type=float, default=None,
              help="With --quantize optimal: jerk limit, m/s^3 (|a_(j+1) - a_j| <= j_max / "
                   "rate at every tick, from rest to rest) [none].")
@click.option("--eta-max", type=float, default=None,
              help="With --quantize optimal on the crane model: |eta| (wall elevation, m) at "
                   "every tick of the move at most this [none].")
@click.option("--theta-max", type=float, default=None,
              help="With --quantize optimal on the crane model: |theta| (swing, rad) at every "
                   "tick of the move at most this [none].")
@click.option("--bound-modes", type=click.Choice(list(BOUND_MODES)),
              default=DEFAULT_BOUND_MODES, show_default=True,
              help="With --eta-max / --theta-max, the modes the bounds hold on: "
                   + choice_help(BOUND_MODES))
@click.option("--split", is_flag=True,
              help="A library instead of one header: the tables in a .c beside the .h (extern "
                   "const, defined once, however many files include the header).")
@click.option("--distance-range", default=None, metavar="MIN,MAX",
              help="Also a run-time planner for any |distance| MIN..MAX m, either sign "
                   "(int32 counts): stored stages, the move planned on the drive.")
@click.option("--stage-gain", type=float, default=DEFAULT_GAIN, show_default=True,
              help="With --distance-range: stages whose steps sum, in absolute value, to at "
                   "most this many times the velocity they reach (shorter, faster stages for "
                   "short moves are more sensitive to the frequencies).")
@click.option("--schedule", default=None, metavar="LO,HI,POINTS",
              help="With --distance-range: the planner's stages at POINTS fill levels h/W from "
                   "LO to HI (the crane model's modes at each), picked at run time by the "
                   "measured h/W (<prefix>_schedule_point); e.g. 0.1,0.4,10.")
@click.option("--schedule-l", default=None, metavar="LO,HI,POINTS",
              help="The same over link lengths l/H [the plant's --l-over-h only].")
@click.option("--schedule-bound", type=float, default=0.05, show_default=True,
              help="With --schedule: the largest residual any planned move may leave between "
                   "grid points, as a fraction of an unshaped move's.")
@click.option("--image", "image", default=None, type=click.Path(dir_okay=False),
              help="With --distance-range: also the planner's stages as a binary table image "
                   "(versioned, little-endian, CRC-32; docs/codegen.md), for a drive that "
                   "loads tables without reflashing; written with the header, all or nothing.")
@click.option("--json", "as_json", is_flag=True, help="Print the design written, as JSON.")
@click.version_option(__version__, prog_name="msic-codegen")
@click.pass_context
@usage_errors
def main(ctx: click.Context, rate: str, output: str, freqs: str | None, from_file: str | None,
         zeta: str | None, plant: bool, h_over_w: float, l_over_h: float, plant_modes: int,
         a_max: float, v_max: float, distance: float, robust: str, zvd_modes: str | None,
         band: str, ei_modes: str | None, fmt: str, units: str, counts_per_m: float,
         dtype: str | None, prefix: str, quantize: str, time_limit: float,
         j_max: float | None, eta_max: float | None, theta_max: float | None,
         bound_modes: str, split: bool,
         distance_range: str | None, stage_gain: float,
         schedule: str | None, schedule_l: str | None, schedule_bound: float,
         image: str | None, as_json: bool) -> None:
    """Write an MSIC drive table with sample-exact timing as a C header.

    The step length is a whole number of ticks (the smallest keeping |A_k| <=
    a_max, the amplitudes re-solved there by Eq. 6), the cruise too, so the
    table is zero-vibration on the drive's own grid and ends exactly at the
    distance. Defaults: the paper's nominal case. Subcommand `validate` checks a
    header. Residuals are per mode: amplitude * w / v_cruise, the fraction of an
    unshaped velocity step's residual (0: at rest, 1: unshaped).
    """
    if ctx.invoked_subcommand is not None:
        return
    from msic.io.atomic import atomic_write_contents, check_output_path
    from msic_codegen.design.service import generate
    from msic_codegen.spec.table_spec import TableSpec

    out = check_output_path(output, "output")
    source = check_output_path(str(Path(out).with_suffix(".c")), "output") if split else None
    image_path = None if image is None else check_output_path(image, "image")
    if image_path is not None and (distance_range is None or schedule is not None
                                   or schedule_l is not None):
        raise InputError("image", image, "with --distance-range and without --schedule (an "
                         "image holds one operating point's planner stages)")
    if split and Path(out).suffix != ".h":
        raise InputError("output", output, "a .h file with --split (the tables go to the .c "
                         "of the same name)")
    given = _given(ctx, "time_limit")
    _refuse_idle_options(ctx, robust, freqs is not None or from_file is not None,
                         distance_range, schedule is not None or schedule_l is not None)
    r = check_rate(rate)
    f, z, plant_modes_ = _modes_from_options(freqs, from_file, zeta, plant, h_over_w, l_over_h,
                                             plant_modes)
    b = parse_floats("band", band)
    if len(b) != 2:
        raise InputError("band", band, "two fractions lo,hi, e.g. -0.3,0.5")
    dr = parse_floats("distance_range", distance_range) if distance_range is not None else None
    if dr is not None and len(dr) != 2:
        raise InputError("distance_range", distance_range, "two distances MIN,MAX in m")
    axes = {name: _grid_option(name, text) for name, text in
            (("schedule", schedule), ("schedule_l", schedule_l))}
    spec = TableSpec(
        rate=r, freqs=f, zetas=z, plant=plant_modes_, a_max=a_max, v_max=v_max,
        distance=distance, robust=robust,
        # an empty value is refused, not read as "all modes" (None: the option not given)
        zvd_modes=parse_ints("zvd_modes", zvd_modes) if zvd_modes is not None else None,
        band=(b[0], b[1]),
        ei_modes=parse_ints("ei_modes", ei_modes) if ei_modes is not None else None, fmt=fmt,
        units=units,
        dtype=dtype, counts_per_m=counts_per_m, prefix=prefix, quantize=quantize,
        time_limit=time_limit if given else None, j_max=j_max, eta_max=eta_max,
        theta_max=theta_max, bound_modes=bound_modes,
        split=(Path(out).name, Path(source).name) if source is not None else None,
        distance_range=(dr[0], dr[1]) if dr else None, stage_gain=stage_gain,
        schedule=axes["schedule"], schedule_l=axes["schedule_l"],
        schedule_bound=schedule_bound)
    made = generate(spec, progress=lambda line: click.echo(line, err=True))
    summary = made.summary.to_json()
    summary.update(made.wall or {})
    for w in summary["warnings"]:
        _warn(w)
    files: list[tuple[Path, str | bytes]] = [(out, made.text)]
    if source is not None and made.source is not None:
        files.append((source, made.source))
        summary["source"] = str(source)
        summary["source_bytes"] = len(made.source.encode("utf-8"))
    if image_path is not None:
        from msic_codegen.header.reader import merge_source, parse_header
        from msic_codegen.planner.image import table_image

        # from the header's own values, as a drive reading the header would have them
        text = made.text if made.source is None else \
            merge_source(made.text, made.source, Path(source or "").name)
        tab = parse_header(text)[0]
        assert tab.stages is not None                   # --distance-range (checked above)
        data = table_image(tab.stages, tab.prefix, tab.rate, tab.counts_per_m, tab.a_max,
                           tab.v_max, (*tab.freqs, *tab.virtual),
                           (*tab.zetas, *tab.virtual_zetas))
        files.append((image_path, data))
        summary["image"] = str(image_path)
        summary["image_bytes"] = len(data)
    atomic_write_contents(files, "output")   # all or nothing, the old files kept
    summary["output"] = str(out)
    summary["bytes"] = len(made.text.encode("utf-8"))
    if as_json:
        click.echo(json.dumps(summary, indent=2))
    else:
        click.echo(format_summary(summary))


def format_summary(s: dict[str, Any]) -> str:
    """The lines ``msic-codegen`` prints without ``--json``.

    Parameters
    ----------
    s : dict
        The summary (:func:`msic_codegen.design.service.generate`) with ``output`` and ``bytes``.

    Returns
    -------
    str
        The text.
    """
    from msic_codegen.header.render import command_name
    from msic_codegen.spec.choices import quantize_mode

    lengths = s["step_lengths"]
    steps = (f"{s['m']} steps x {s['step_ticks']} ticks" if s["step_ticks"] else
             f"{s['m']} steps of " + ",".join(map(str, lengths[:12]))
             + (",..." if len(lengths) > 12 else "") + " ticks")
    lp = quantize_mode(s["quantize"]).lp
    against = "continuous MSIC" if lp else "continuous"
    alt = "residual_round" if "residual_round" in s else "residual_exact"
    lines = [
        f"wrote {s['output']} ({s['bytes']} bytes, CRC-32 {s['crc32']}"
        + (f"; tables in {s['source']}, {s['source_bytes']} bytes" if "source" in s else "")
        + "): "
        f"{command_name(s['quantize'], s['robust'])} {s['quantize']}, {steps} at "
        f"{s['rate']} Hz, "
        f"{s['type']} {s['units']} {s['format']}",
        f"  tau_a {s['tau_a']:.6g} s, cruise {s['ticks_cruise']} ticks, T {s['T']:.6g} s "
        f"({s['ticks_total']} ticks); {against} T {s['continuous']['T']:.9g} s: "
        f"{'' if lp else 'grid cost '}{s['cost_ticks']:+.3f} ticks",
        f"  v_cruise {s['v_cruise']:.12g} m/s, distance {s['distance']:.12g} m",
        "  residual per mode (amplitude*w/v_cruise):",
        f"    {'w rad/s':>10}  {'this table':>11}  {alt.split('_')[1] + ' version':>14}",
    ]
    for w, r, r2 in zip(s["freqs"], s["residual"], s[alt], strict=True):
        lines.append(f"    {w:10.6g}  {r:11.3e}  {r2:14.3e}")
    if "mode_choice" in s:
        mc = s["mode_choice"]
        lines.append(f"  modes: the lowest {mc['n_modes']} of the crane model's {mc['n_model']} "
                     f"(--plant-modes auto{'' if mc['met'] else ', rule not met'}); left on all "
                     f"of them: wall {mc['wall_residual_m']:.3g} m, swing "
                     f"{mc['swing_residual_rad']:.3g} rad (rigid-body move "
                     f"{mc['reference_wall_m']:.3g} m, {mc['reference_swing_rad']:.3g} rad)")
        for m in mc["left_out"]:
            lines.append(f"    not designed from: {m['freq']:.6g} rad/s, wall {m['wall_m']:.3g} m,"
                         f" swing {m['swing_rad']:.3g} rad")
    if "planner" in s:
        pl = s["planner"]
        lines.append(f"  planner: any |distance| {pl['dist_min_counts']}..{pl['dist_max_counts']} "
                     f"counts, either sign, from {pl['stages']} stored stages of "
                     f"{min(pl['stage_ticks'])}..{max(pl['stage_ticks'])} ticks per step; at "
                     f"most {pl['stage_loss_ticks']} ticks ({100 * pl['stage_loss']:.2g} %) over "
                     f"the best stage length, {pl['plan_divisions']} divisions per plan")
    return "\n".join(lines)


# --------------------------------------------------------------------------- validate


@main.command("validate", context_settings=CONTEXT)
@click.argument("header", type=click.Path(dir_okay=False))
@click.option("--freqs", default=None,
              help="Plant frequencies to check the table at, rad/s [the table's own].")
@click.option("--zeta", default=None, help="Their damping ratio(s) [0].")
@click.option("--band", default=None,
              help="Also the worst residual over this fractional band lo,hi around each "
                   "mode, e.g. -0.2,0.3 (checked against --tol).")
@click.option("--tol", type=float, default=0.05, show_default=True,
              help="Residual tolerance for --freqs, --band.")
@click.option("--plant", is_flag=True, help="Also run the crane simulator "
              "(msic.plant.model.simulate).")
@plant_options(names=RATIO_PLANT, defaults={"plant_modes": 7}, wording={
    "h_over_w": "With --plant: h/W.", "l_over_h": "With --plant: l/H.",
    "plant_modes": "With --plant: modes of the crane model to simulate."})
@click.option("--compile", "do_compile", is_flag=True,
              help="Build the header with the system C compiler into a harness and check the "
                   "C playback equals the Python playback, tick for tick.")
@click.option("--target", "targets", multiple=True, type=click.Choice(list(TARGETS)),
              help="Also cross-compile it for this Cortex-M, run it in qemu and compare every "
                   "setpoint (arm-none-eabi-gcc, qemu-system-arm); repeatable.")
@click.option("--json", "as_json", is_flag=True, help="Print every check as JSON.")
@usage_errors
def validate_cmd(header: str, freqs: str | None, zeta: str | None, band: str | None,
                 tol: float, plant: bool, h_over_w: float, l_over_h: float, plant_modes: int,
                 do_compile: bool, targets: tuple[str, ...], as_json: bool) -> None:
    """Check a generated header: CRC, whole ticks, limits, end state, residuals.

    Reads the header back without a compiler and plays it at its rate through
    the modal model; reports each mode's residual at the end of the move next
    to the continuous design's and the other quantization's. Exit 0: every
    check passes; 1: one fails (reasons printed); 2: bad usage. Residuals are
    per mode: amplitude * w / v_cruise, the fraction of an unshaped velocity
    step's residual (0: at rest, 1: unshaped).
    """
    from msic_codegen.verify.checking import ValidateSpec, validate_header
    from msic_codegen.verify.validate import check_band

    ctx = click.get_current_context()
    for name, ok, allowed in ([("tol", freqs is not None or band is not None,
                                "with --freqs or --band (their residual tolerance)")]
                              + [(n, plant, "with --plant (the crane model simulated)")
                                 for n in RATIO_PLANT]):
        if _given(ctx, name) and not ok:
            raise InputError(name, ctx.params[name], f"only {allowed}: here it would change "
                             "nothing")
    if not Path(header).is_file():
        raise InputError("header", header, "an existing header file written by msic-codegen")
    f = parse_floats("freqs", freqs) if freqs is not None else None
    z = parse_floats("zeta", zeta) if zeta is not None else None
    if z is not None and f is None:
        raise InputError("zeta", zeta, "only with --freqs (the table carries its own damping)")
    b = check_band(band) if band is not None else None
    if plant_modes is None:
        raise InputError("plant_modes", "auto", "a number of the crane model's modes to "
                         "simulate (1..7; all 7 by default)")
    spec = ValidateSpec(f, z, b, tol, PlantModes(h_over_w, l_over_h, plant_modes) if plant
                        else None, do_compile, tuple(targets))
    rep = validate_header(header, spec)
    _emit(rep, as_json)
    sys.exit(0 if rep.passed else 1)


def _fmt_value(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, list):
        return "[" + ", ".join(_fmt_value(x) for x in v) + "]"
    return str(v)


def _emit(rep: Any, as_json: bool) -> None:
    if as_json:
        click.echo(json.dumps(rep.to_json(), indent=2))
        return
    lines = [f"{rep.file}: {'PASS' if rep.passed else 'FAIL'}"]
    for c in rep.checks:
        lim = "" if c.limit is None else f" (limit {_fmt_value(c.limit)})"
        lines.append(f"  {c.verdict.upper():4} {c.name:<18} {_fmt_value(c.value)}{lim}"
                     + (f": {c.detail}" if c.detail else ""))
    if rep.residuals:
        alt = [k for k in rep.residuals[0] if k in ("round", "exact")][0]
        lines += ["", "  residual per mode at the end of the move (amplitude*w/v_cruise):",
                  f"    {'w rad/s':>10}  {'this table':>11}  {'continuous':>11}  {alt:>11}"]
        def cell(x: float | None) -> str:
            return f"{x:11.3e}" if x is not None else f"{'-':>11}"

        for row in rep.residuals:
            lines.append(f"    {row['w']:10.6g}  {cell(row['table'])}  "
                         f"{cell(row['continuous'])}  {cell(row[alt])}")
    if not rep.passed:
        lines += ["", "failed:"] + [
            f"  {c.name} = {_fmt_value(c.value)}"
            + ("" if c.limit is None else f" (limit {_fmt_value(c.limit)})")
            + (f": {c.detail}" if c.detail else "") for c in rep.failures]
    click.echo("\n".join(lines))


if __name__ == "__main__":
    main()
