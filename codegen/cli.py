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
import re
import sys
from pathlib import Path
from typing import Any

import click

from codegen.version import __version__
from msic.cli.tools import Group, usage_errors
from msic.core.nominal import NOMINAL_A_MAX, NOMINAL_DISTANCE, NOMINAL_FREQS, NOMINAL_V_MAX
from msic.core.robust import ROBUST_VARIANTS, robust_help
from msic.errors import DesignError
from msic.io.spec import (
    DesignSpec,
    load_modes_file,
    parse_floats,
    parse_ints,
)


def _warn(msg: str) -> None:
    click.echo(f"warning: {msg}", err=True)


PLANT_SLOSH_MODES = 6
"""The crane model kept in full (swing + 6 sloshing modes), as msic.plant.simulate uses it."""


INT32_MAX = 2**31 - 1


def _plant_model(h_over_w: float, l_over_h: float, n_modes: int) -> Any:
    """The crane model's ``n_modes`` lowest modes (what a designer models: ``.first(n)``)."""
    from msic.plant.crane import CraneParams
    from msic.plant.slosh_model import modal_model

    if not 1 <= n_modes <= PLANT_SLOSH_MODES + 1:
        raise DesignError("plant_modes", n_modes,
                          f"1 to {PLANT_SLOSH_MODES + 1} modes of the crane model")
    full = modal_model(CraneParams.from_ratios(h_over_w, l_over_h), n_slosh=PLANT_SLOSH_MODES)
    return full.first(n_modes)


def _modes_from_options(freqs: str | None, from_file: str | None, zeta: str | None,
                        plant: bool, h_over_w: float, l_over_h: float, plant_modes: int
                        ) -> tuple[tuple[float, ...], tuple[float, ...] | None]:
    chosen = [name for name, on in (("--freqs", freqs is not None), ("--from", from_file),
                                    ("--plant", plant)) if on]
    if len(chosen) > 1:
        raise DesignError("freqs", " and ".join(chosen),
                          "one source of frequencies: --freqs, --from or --plant")
    z: tuple[float, ...] | None = None
    plant = plant or not chosen     # the default source: the crane model at the nominal case
    if from_file:
        f, z = load_modes_file(from_file)
    elif plant:
        model = _plant_model(h_over_w, l_over_h, plant_modes)
        f = tuple(float(w) for w in model.omegas)
        z = tuple(float(x) for x in model.zetas)
    else:
        f = parse_floats("freqs", freqs) if freqs is not None else NOMINAL_FREQS
    if zeta is not None:
        z = parse_floats("zeta", zeta)
    return f, z


def _check_prefix(prefix: str) -> str:
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]{0,30}", prefix or ""):
        raise DesignError("prefix", prefix, "a C identifier (letters, digits, _; not starting "
                          "with a digit; at most 31 characters)")
    return prefix


CONTEXT = {"help_option_names": ["-h", "--help"], "max_content_width": 100}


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
              help="Take the frequencies from the crane model (msic.plant.slosh_model): the "
                   "default when neither --freqs nor --from is given, so the table fits the "
                   "crane the built-in virtual drive moves.")
@click.option("--h-over-w", type=float, default=0.1, show_default=True,
              help="Plant: liquid depth ratio h/W (the paper's nominal 0.1).")
@click.option("--l-over-h", type=float, default=3.0, show_default=True,
              help="Plant: link length ratio l/H (the paper's nominal 3).")
@click.option("--plant-modes", type=int, default=3, show_default=True,
              help="Plant: how many of its lowest modes to design for.")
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
@click.option("--format", "fmt", type=click.Choice(["steps", "samples", "both"]),
              default="steps", show_default=True,
              help="steps: m amplitudes + tick counts + integrating player; samples: one "
                   "setpoint per tick (position, velocity, acceleration); both.")
@click.option("--units", type=click.Choice(["si", "counts"]), default="si", show_default=True,
              help="si: m, m/s, m/s^2; counts: drive counts (--counts-per-m).")
@click.option("--counts-per-m", type=float, default=1e6, show_default=True,
              help="Drive counts per metre (with --units counts).")
@click.option("--type", "dtype", type=click.Choice(["float", "int32"]), default=None,
              help="Table type: float (IEEE double) or int32 (counts, integer playback) "
                   "[float for si, int32 for counts].")
@click.option("--prefix", default="msic", show_default=True,
              help="Name prefix of every macro, table and function.")
@click.option("--quantize", type=click.Choice(["exact", "round", "optimal"]), default="exact",
              show_default=True, help="exact: steps re-solved on whole ticks (zero vibration "
                                      "on the grid); round: continuous step times rounded "
                                      "(for comparison only); optimal: not an MSIC but the "
                                      "optimal digital command (per-tick LP, msic.grid.optimal), "
                                      "the shortest command at rest on the grid (zv or zvd "
                                      "on every mode; seconds for zvd).")
@click.option("--time-limit", type=float, default=60.0, show_default=True,
              help="With --quantize optimal: seconds its LP bisection may take.")
@click.option("--j-max", type=float, default=None,
              help="With --quantize optimal: jerk limit, m/s^3 (|a_(j+1) - a_j| <= j_max / "
                   "rate at every tick, from rest to rest) [none].")
@click.option("--json", "as_json", is_flag=True, help="Print the design written, as JSON.")
@click.version_option(__version__, prog_name="msic-codegen")
@click.pass_context
@usage_errors
def main(ctx: click.Context, rate: str, output: str, freqs: str | None, from_file: str | None,
         zeta: str | None, plant: bool, h_over_w: float, l_over_h: float, plant_modes: int,
         a_max: float, v_max: float, distance: float, robust: str, zvd_modes: str | None,
         band: str, ei_modes: str | None, fmt: str, units: str, counts_per_m: float,
         dtype: str | None, prefix: str, quantize: str, time_limit: float,
         j_max: float | None, as_json: bool) -> None:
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
    from msic.io.atomic import atomic_write_text, check_output_path

    out = check_output_path(output, "output")
    if quantize != "optimal" and ctx.get_parameter_source("time_limit") \
            is click.core.ParameterSource.COMMANDLINE:      # would be ignored: say so instead
        raise DesignError("time_limit", time_limit, "a time limit only with --quantize optimal")
    summary = generate(rate=rate, freqs=freqs, from_file=from_file, zeta=zeta, plant=plant,
                       h_over_w=h_over_w, l_over_h=l_over_h, plant_modes=plant_modes,
                       a_max=a_max, v_max=v_max, distance=distance, robust=robust,
                       zvd_modes=zvd_modes, band=band, ei_modes=ei_modes, fmt=fmt,
                       units=units, counts_per_m=counts_per_m, dtype=dtype, prefix=prefix,
                       quantize=quantize, time_limit=time_limit, j_max=j_max)
    text = summary.pop("_text")
    for w in summary["warnings"]:
        _warn(w)
    atomic_write_text(out, text, "output")
    summary["output"] = str(out)
    summary["bytes"] = len(text.encode("utf-8"))
    if as_json:
        click.echo(json.dumps(summary, indent=2))
    else:
        click.echo(format_summary(summary))


def generate(*, rate: str | int = 1000, freqs: str | None = None, from_file: str | None = None,
             zeta: str | None = None, plant: bool = False, h_over_w: float = 0.1,
             l_over_h: float = 3.0, plant_modes: int = 3, a_max: float = NOMINAL_A_MAX,
             v_max: float = NOMINAL_V_MAX, distance: float = NOMINAL_DISTANCE,
             robust: str = "zv", zvd_modes: str | None = None, band: str = "-0.3,0.5",
             ei_modes: str | None = None, fmt: str = "steps", units: str = "si",
             counts_per_m: float = 1e6, dtype: str | None = None, prefix: str = "msic",
             quantize: str = "exact", time_limit: float = 60.0,
             j_max: float | None = None) -> dict[str, Any]:
    """Design, quantize and render; returns the JSON summary plus the header text ('_text')."""
    import numpy as np

    from codegen.render import comment_block, render_header
    from codegen.table import build_table
    from msic.core.move import plan_move
    from msic.errors import check_positive
    from msic.grid.quantize import (
        check_nyquist,
        check_rate,
        check_resolution,
        encode_counts,
        quantize_exact,
        quantize_optimal,
        quantize_round,
        sparse_frequencies,
        target_counts,
    )

    r = check_rate(rate)
    _check_prefix(prefix)
    if j_max is not None:
        j_max = check_positive("j_max", j_max, "m/s^3")
        if quantize != "optimal":
            raise DesignError("j_max", j_max, "a jerk limit only with --quantize optimal (an "
                              "MSIC's acceleration jumps at every step)")
    dtype = dtype or ("int32" if units == "counts" else "float")
    if dtype == "int32" and units != "counts":
        raise DesignError("type", dtype, "float with --units si (int32 tables are drive "
                          "counts: add --units counts --counts-per-m N)")
    f, z = _modes_from_options(freqs, from_file, zeta, plant, h_over_w, l_over_h, plant_modes)
    b = parse_floats("band", band)
    if len(b) != 2:
        raise DesignError("band", band, "two fractions lo,hi, e.g. -0.3,0.5")
    spec = DesignSpec(f, z, robust, parse_ints("zvd_modes", zvd_modes) if zvd_modes else None,
                      (b[0], b[1]), parse_ints("ei_modes", ei_modes) if ei_modes else None)
    dm = spec.modes()
    check_nyquist(r, dm.omegas)
    a_max = check_positive("a_max", a_max, "m/s^2")
    v_max = check_positive("v_max", v_max, "m/s")
    distance = check_positive("distance", distance, "m")
    c = check_positive("counts_per_m", counts_per_m, "counts/m")
    if c * distance > INT32_MAX:       # the drive's position objects (0x607A, 0x6064) are int32
        raise DesignError("counts_per_m", c, f"at most {INT32_MAX / distance:.6g} counts/m, so "
                          f"the {distance:g} m target fits a drive's int32 position "
                          f"({INT32_MAX} counts)")
    d = target_counts(distance, c) / c if units == "counts" else distance
    ref = plan_move(dm, a_max, v_max, d)
    exact = quantize_exact(dm, r, a_max, v_max, d, reference=ref)
    if quantize == "optimal":
        qd = quantize_optimal(dm, r, a_max, v_max, d, reference=ref,
                              time_limit=check_positive("time_limit", time_limit, "s"),
                              j_max=j_max)
        alt = exact
    else:
        rounded = quantize_round(ref, r, a_max)
        qd, alt = (exact, rounded) if quantize == "exact" else (rounded, exact)
    modes_w = dm.omegas[:dm.n_modes]
    enc = None
    if units == "counts":
        check_resolution(c, modes_w, qd.v_cruise)
    if dtype == "int32":
        enc = encode_counts(qd, c)
    tab = build_table(qd, units=units, dtype=dtype, fmt=fmt, prefix=prefix, robust=robust,
                      counts_per_m=c, encoding=enc)
    res, amp = tab.residual()
    alt_res, _ = build_table(alt).residual()
    warnings = [f"{w:.6g} rad/s has only {s:.3g} samples per period at {r} Hz (< 10)"
                for w, s in sparse_frequencies(r, dm.omegas)]
    played = float(tab.playback().position[-1])
    if abs(played - distance) > 1e-9 * max(distance, 1.0):
        where = "short of" if played < distance else "past"
        warnings.append(f"the table ends at {played:.9g} m, {1e3 * abs(distance - played):.4g}"
                        f" mm {where} the distance {distance:g} m (--quantize {quantize})")
    record = {"tau_a_continuous": ref.tau_a, "T_continuous": ref.T,
              "cost_ticks": tab.ticks_total - ref.T * r, "residual": [float(x) for x in res],
              "residual_alt": [float(x) for x in alt_res], "alt_name": alt.quantize}
    from codegen.validate import jerk_limit, residual_limit, table_jerk

    jerk_peak = table_jerk(tab)
    if j_max is not None and jerk_peak > jerk_limit(tab):
        raise DesignError("j_max", j_max, "a jerk limit the table keeps to its resolution",
                          f"the rounded table jumps by {jerk_peak:.10g} m/s^3 (internal)")
    notes = []
    if units == "counts":
        frac = 0.5 / c / (qd.v_cruise / float(np.max(modes_w)))
        notes.append(f"  count rounding: half a count is {100 * frac:.3g} % of the smallest "
                     "unshaped residual v/w")
    if enc is not None:
        notes.append(f"  int32 steps: 1 unit = {enc.resolution():.2e} of the binding step; "
                     f"residual bound {residual_limit(tab):.2e}")
    if notes:
        record["notes"] = ["", "Resolution", *notes]
    if j_max is not None:
        record["notes"] = [*record.get("notes", []), "", "Jerk",
                           f"  j_max {j_max:.10g} m/s^3; largest |a_(j+1) - a_j| * rate "
                           f"{jerk_peak:.10g} m/s^3"]
    lines = comment_block(tab, record)
    if quantize == "round":
        lines = ["QUANTIZE=round: the continuous step times rounded to ticks, for comparison",
                 "only; this table is not zero-vibration and does not end exactly at the",
                 "distance.", "", *lines]
    elif quantize == "optimal":
        lines = ["QUANTIZE=optimal: the optimal digital command, not an MSIC: per-tick",
                 "accelerations from linear programs on this grid, the fewest ticks of any",
                 "command at this rate that leaves the modes at rest within a_max and v_max;",
                 "its runs of equal acceleration are the steps.", "", *lines]
    text = render_header(tab, lines)
    out: dict[str, Any] = {
        "rate": r, "freqs": list(tab.freqs), "zeta": list(tab.zetas),
        "virtual_freqs": list(tab.virtual), "robust": robust, "quantize": quantize,
        "units": units, "type": dtype, "format": fmt, "prefix": prefix, "m": tab.m,
        "step_ticks": tab.step_ticks, "step_lengths": list(tab.step_lengths),
        "accel": list(tab.accel), "ticks_accel": tab.ticks_accel,
        "ticks_cruise": tab.ticks_cruise, "ticks_total": tab.ticks_total,
        "tau_a": tab.tau_a, "T": tab.T, "v_cruise": tab.v_cruise, "distance": tab.distance,
        "distance_played": played,
        "a_max": a_max, "v_max": v_max, "j_max": j_max, "jerk_peak": jerk_peak,
        "limited_by": qd.limited_by,
        "residual": [float(x) for x in res],
        "residual_abs_m": [float(x) for x in amp],
        "residual_note": "per mode: amplitude * w / v_cruise (fraction of an unshaped velocity "
                         "step's); residual_abs_m: amplitude per unit participation, m",
        ("residual_round" if quantize == "exact" else "residual_exact"):
            [float(x) for x in alt_res],
        "continuous": {"tau_a": ref.tau_a, "T": ref.T, "v_cruise": ref.v_cruise},
        "cost_ticks": tab.ticks_total - ref.T * r,
        "cost_bound_ticks": exact.cost_bound_ticks - ref.T * r,
        "counts_per_m": c, "crc32": f"0x{tab.crc32():08X}", "warnings": warnings,
        "_text": text,
    }
    if dtype == "int32" and enc is not None:
        out.update({"accel_q": list(enc.accel_q), "q_scale": enc.q_scale,
                    "target_counts": enc.target_counts,
                    "accel_resolution": enc.resolution()})
    if units == "counts":
        out["count_resolution"] = float(0.5 / c / (qd.v_cruise / float(np.max(modes_w))))
    return out


def format_summary(s: dict[str, Any]) -> str:
    from codegen.render import command_name

    lengths = s["step_lengths"]
    steps = (f"{s['m']} steps x {s['step_ticks']} ticks" if s["step_ticks"] else
             f"{s['m']} steps of " + ",".join(map(str, lengths[:12]))
             + (",..." if len(lengths) > 12 else "") + " ticks")
    against = "continuous MSIC" if s["quantize"] == "optimal" else "continuous"
    alt = "residual_round" if "residual_round" in s else "residual_exact"
    lines = [
        f"wrote {s['output']} ({s['bytes']} bytes, CRC-32 {s['crc32']}): "
        f"{command_name(s['quantize'], s['robust'])} {s['quantize']}, {steps} at "
        f"{s['rate']} Hz, "
        f"{s['type']} {s['units']} {s['format']}",
        f"  tau_a {s['tau_a']:.6g} s, cruise {s['ticks_cruise']} ticks, T {s['T']:.6g} s "
        f"({s['ticks_total']} ticks); {against} T {s['continuous']['T']:.9g} s: "
        f"{'' if s['quantize'] == 'optimal' else 'grid cost '}{s['cost_ticks']:+.3f} ticks",
        f"  v_cruise {s['v_cruise']:.12g} m/s, distance {s['distance']:.12g} m",
        "  residual per mode (amplitude*w/v_cruise):",
        f"    {'w rad/s':>10}  {'this table':>11}  {alt.split('_')[1] + ' version':>14}",
    ]
    for w, r, r2 in zip(s["freqs"], s["residual"], s[alt], strict=True):
        lines.append(f"    {w:10.6g}  {r:11.3e}  {r2:14.3e}")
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
@click.option("--plant", is_flag=True, help="Also run the crane simulator (msic.plant.simulate).")
@click.option("--h-over-w", type=float, default=0.1, show_default=True,
              help="With --plant: h/W.")
@click.option("--l-over-h", type=float, default=3.0, show_default=True,
              help="With --plant: l/H.")
@click.option("--plant-modes", type=int, default=7, show_default=True,
              help="With --plant: modes of the crane model to simulate.")
@click.option("--compile", "do_compile", is_flag=True,
              help="Build the header with the system C compiler into a harness and check the "
                   "C playback equals the Python playback, tick for tick.")
@click.option("--json", "as_json", is_flag=True, help="Print every check as JSON.")
@usage_errors
def validate_cmd(header: str, freqs: str | None, zeta: str | None, band: str | None,
                 tol: float, plant: bool, h_over_w: float, l_over_h: float, plant_modes: int,
                 do_compile: bool, as_json: bool) -> None:
    """Check a generated header: CRC, whole ticks, limits, end state, residuals.

    Reads the header back without a compiler and plays it at its rate through
    the modal model; reports each mode's residual at the end of the move next
    to the continuous design's and the other quantization's. Exit 0: every
    check passes; 1: one fails (reasons printed); 2: bad usage. Residuals are
    per mode: amplitude * w / v_cruise, the fraction of an unshaped velocity
    step's residual (0: at rest, 1: unshaped).
    """
    from codegen.reader import TableError, parse_header
    from codegen.validate import ValidationReport, check_band, validate_table
    from msic.errors import check_positive

    path = Path(header)
    if not path.is_file():
        raise DesignError("header", header, "an existing header file written by msic-codegen")
    f = parse_floats("freqs", freqs) if freqs is not None else None
    z = parse_floats("zeta", zeta) if zeta is not None else None
    if z is not None and f is None:
        raise DesignError("zeta", zeta, "only with --freqs (the table carries its own damping)")
    b = check_band(band) if band is not None else None
    tol = check_positive("tol", tol)
    if do_compile:
        from codegen.compile import find_compiler

        find_compiler()
    model = None
    if plant:
        model = _plant_model(h_over_w, l_over_h, plant_modes)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise DesignError("header", header, f"a readable text file ({exc})") from None
    try:
        tab, declared, problems = parse_header(text)
    except TableError as exc:
        rep = ValidationReport(str(path))
        rep.add("parse", False, None, None, str(exc))
        _emit(rep, as_json)
        sys.exit(1)
    rep = validate_table(tab, declared, problems, file=str(path), freqs=f, zetas=z, band=b,
                         tol=tol, compile_header=path if do_compile else None, plant=model)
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
