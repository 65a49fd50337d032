"""``msic compare``: every command side by side on one move (the paper's section 4.3, and more).

The commands are designed from the plant's lowest ``--design-modes`` modes
(:mod:`msic.plant.model.slosh_model`, plant options as for ``msic simulate``) or from
``--freqs``, and simulated on the plant as played back at ``--rate``.  See
:mod:`msic.studies.compare` for what each column means.  Bad input prints
``error: <message>`` on stderr and exits 2; a comparator that cannot be built
(no TOZV solution, an LP past its time limit) is reported in its row and on
stderr, and with ``--strict`` also exits 2.
"""

from __future__ import annotations

import json
import math
import sys
from typing import TYPE_CHECKING

import click
import numpy as np

from msic.errors import InputError
from msic.io.commandline import usage_errors
from msic.io.spec import parse_floats
from msic.studies.comparators import COMPARATORS, FIGURE10_ROWS, ROW_NAMES
from msic.studies.options import float_list, move_options, plant_from_options, plant_options
from msic.studies.still import STILL_FRACTION, STILL_RULE

if TYPE_CHECKING:
    from msic.studies.comparators import CompareSpec
    from msic.studies.compare import CompareRow, Comparison

__all__ = ["build_spec", "compare_cmd", "format_table", "plot_comparison", "shortest_at_rate",
           "wall_lines"]

COMPARE_PLANT_HELP = {
    "h": "Plant: liquid depth h, m (h/W = 0.1).",
    "l_link": "Plant: link length l, m (l/H = 3).",
    "n_slosh": "Plant: sloshing modes in the model.",
    "design_modes": "Lowest plant modes the commands are designed for, or auto: "
                    + STILL_RULE.format(pct=100 * STILL_FRACTION)
                    + " (the MSIC played at --rate; the paper's section 4.3 used 4).",
}
"""``msic compare`` words the plant options as the plant (beside ``--freqs``)."""


def build_spec(freqs: str | None, design_zeta: str | None, h: float, l_link: float,
               n_slosh: int, zeta: str | None, design_modes: int | None, a_max: float,
               v_max: float, distance: float, rate: float, rows: str | None, whole_move: bool,
               time_limit: float, tol: float, simulate: bool,
               optimal_zvd: bool = False, spill: bool = False, eta_max: float | None = None,
               theta_max: float | None = None) -> CompareSpec:
    """The comparison the options describe (the plant is built here, nothing is run).

    Parameters
    ----------
    freqs, design_zeta : str or None
        Design frequencies (rad/s) and their damping, instead of the plant's modes.
    h, l_link, n_slosh, zeta, design_modes
        The plant options (:func:`msic.cli.options.plant_options`); ``design_modes`` None
        (``auto``): chosen by :func:`msic.studies.still.choose_on_grid` on the plant,
        recorded as the spec's ``mode_choice``.
    a_max, v_max, distance : float
        The move: m/s^2, m/s (v_f), m.
    rate : float
        Drive rate, Hz.
    rows : str or None
        Comma-separated comparator names (None: the default ones).
    whole_move, optimal_zvd, spill : bool
        Add the optional rows (``spill`` also follows from a bound).
    eta_max, theta_max : float or None
        The optimal-spill row's bounds, m and rad (None: MSIC-ZV's peaks).
    time_limit, tol : float
        Seconds per optimal command's LP bisection; insensitive-range tolerance.
    simulate : bool
        Keep the plant for theta/eta columns.

    Returns
    -------
    CompareSpec

    Raises
    ------
    MsicError
        An option that does not parse or is out of range.
    """
    from msic.studies.comparators import CompareSpec

    model = choice = None
    if simulate or freqs is None:
        float_list("zeta", zeta)              # before the plant's checks, as ever
        model = plant_from_options(h, l_link, zeta, n_slosh)
    if design_zeta is not None and freqs is None:
        raise InputError("design-zeta", design_zeta, "only with --freqs (the plant's modes "
                         "bring their own damping)")
    if freqs is not None:
        w = parse_floats("freqs", freqs)
        zz = None if design_zeta is None else parse_floats("design_zeta", design_zeta)
    else:
        assert model is not None
        if design_modes is None:
            from msic.studies.still import choose_on_grid

            choice = choose_on_grid(model, a_max, v_max, distance, rate)
            design_modes = choice.n_modes
        if not (isinstance(design_modes, int) and 1 <= design_modes <= model.n_modes):
            raise InputError("design_modes", design_modes,
                             f"between 1 and the plant's {model.n_modes} modes")
        sub = model.first(design_modes)
        w, zz = list(sub.freqs), list(sub.zetas)
    spill = spill or eta_max is not None or theta_max is not None
    if spill and (freqs is not None or not simulate):
        raise InputError("eta_max" if eta_max is not None or theta_max is None else
                         "theta_max", eta_max if eta_max is not None else theta_max,
                         "a crane model's participation and eta/theta coefficients per "
                         "designed mode: bounds on sloshing need the plant's modes "
                         "(--design-modes, without --freqs or --no-sim)")
    names = None
    if rows is not None:
        names = tuple(r.strip() for r in rows.split(",") if r.strip())
        if not names:
            raise InputError("rows", rows, "one or more row names, comma-separated (omit "
                             "--rows for all)")
        flags = {"optimal_zvd": optimal_zvd, "whole_move": whole_move, "spill": spill}
        for name, c in COMPARATORS.items():
            if c.added_by is not None and flags[c.added_by] and name not in names:
                names = (*names, name)
    return CompareSpec(tuple(w), None if zz is None else tuple(zz), a_max, v_max, distance,
                       rate, model if simulate else None, tol=tol, time_limit=time_limit,
                       whole_move=whole_move, optimal_zvd=optimal_zvd, rows=names,
                       spill=spill, eta_max=eta_max, theta_max=theta_max, mode_choice=choice)


def _f(x: float | None, fmt: str, scale: float = 1.0) -> str:
    """``x * scale`` formatted, or a right-aligned '-' of the same width."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        width = int("".join(ch for ch in fmt.split(".")[0] if ch.isdigit()) or 1)
        return "-".rjust(width)
    return format(x * scale, fmt)


def format_table(cmp: Comparison) -> str:
    """The comparison as text: one line per command, then the residuals per mode.

    Parameters
    ----------
    cmp : Comparison

    Returns
    -------
    str
    """
    sp = cmp.spec
    head = (f"{len(sp.freqs)} modes (rad/s): " + ", ".join(f"{w:.4f}" for w in sp.freqs)
            + f"   a_max={sp.a_max:g} m/s^2  v_max={sp.v_max:g} m/s  d={sp.distance:g} m  "
            f"rate={sp.rate:g} Hz   T_TORB={cmp.T_torb:.4f} s")
    cols = (f"{'command':<14}{'ZV':>3}{'@r':>3}{'T (s)':>9}{'+T %':>7}{'tau_a':>8}{'a_pk':>6}"
            f"{'res':>9}{'res@rate':>9}{'th_rms':>8}{'eta_rms':>8}{'|eta|pk':>8}"
            f"{'res_eta':>8}{'eta_mv':>8}{'th_mv':>7}{'sw':>5}{'min gap':>9}{'design':>9}")
    units = (f"{'':<14}{'':>3}{'':>3}{'':>9}{'':>7}{'(s)':>8}{'':>6}{'max':>9}{'max':>9}"
             f"{'(deg)':>8}{'(mm)':>8}{'(mm)':>8}{'(mm)':>8}{'(mm)':>8}{'(deg)':>7}{'':>5}"
             f"{'(ms)':>9}{'(ms)':>9}")
    lines = [head, "", cols, units]
    for r in cmp.rows:
        if not r.ok:
            lines.append(f"{r.name:<14}{'y' if r.zero_vibration else 'n':>3}{'':>3}   "
                         f"not built: {r.error}")
            continue
        lines.append(
            f"{r.name:<14}{'y' if r.zero_vibration else 'n':>3}"
            f"{'y' if r.zero_vibration_sampled else 'n':>3}{_f(r.T, '9.4f')}"
            f"{_f(r.penalty, '7.1f', 100)}{_f(r.tau_a, '8.4f')}{_f(r.a_peak, '6.3f')}"
            f"{_f(max(r.residual or [np.nan]), '9.1e')}"
            f"{_f(max(r.residual_sampled or [np.nan]), '9.1e')}"
            f"{_f(r.theta_rms, '8.3f', 180 / np.pi)}{_f(r.eta_rms, '8.4f', 1e3)}"
            f"{_f(r.eta_peak, '8.3f', 1e3)}{_f(r.residual_eta, '8.4f', 1e3)}"
            f"{_f(r.eta_peak_move, '8.3f', 1e3)}{_f(r.theta_peak_move, '7.2f', 180 / np.pi)}"
            f"{r.n_switches:>5d} {_f(r.min_interval, '8.4g', 1e3)}"
            f"{_f(r.design_time_s, '9.1f', 1e3)}")
    lines += ["", "ZV: designed to leave the modes at rest; @r: at rest (<= 1e-9) as played at "
              "the rate; eta_mv, th_mv: peaks at the ticks during the move",
              *shortest_at_rate(cmp)]
    lines += wall_lines(cmp)
    lines += ["", "residual per mode (amplitude w / v_max; 1 = unshaped step): "
              "continuous | after playback at the rate"]
    for r in cmp.rows:
        if r.ok:
            cont = " ".join(f"{x:8.1e}" for x in r.residual or [])
            samp = " ".join(f"{x:8.1e}" for x in r.residual_sampled or [])
            lines.append(f"  {r.name:<14}{cont} | {samp}")
    lines += ["", f"insensitive range per mode at {100 * sp.tol:g} % (acceleration stage)"]
    for r in cmp.rows:
        if r.ok and r.insensitive is not None:
            lines.append(f"  {r.name:<14}" + "  ".join(
                f"{100 * lo:+6.1f}..{100 * hi:+6.1f} %" if hi > lo else f"{'none':>17}"
                for lo, hi in r.insensitive))
    notes = [f"  {r.name}: {r.note}" for r in cmp.rows if r.ok and r.note]
    if notes:
        lines += ["", "notes:", *notes]
    return "\n".join(lines)


def wall_lines(cmp: Comparison) -> list[str]:
    """The wall and swing on every mode of the crane model per row, and who beats the firmware.

    Parameters
    ----------
    cmp : Comparison

    Returns
    -------
    list of str
        Report lines (none without a crane model).
    """
    from msic.studies.comparators import FIRMWARE_ROWS
    from msic.studies.compare import beats_firmware

    rows = [r for r in cmp.rows if r.ok and r.wall_residual_all_modes_m is not None]
    if not rows:
        return []
    n = rows[0].all_modes
    lines = ["", f"the wall and the swing on all {n} modes of the crane model (designed for or "
             f"not), as played at {cmp.spec.rate:g} Hz: peak during the move, left after it",
             f"  {'command':<14}{'T (s)':>8}{'wall pk':>10}{'wall left':>11}{'swing pk':>10}"
             f"{'swing left':>12}{'tuned to':>10}",
             f"  {'':<14}{'':>8}{'(mm)':>10}{'(mm)':>11}{'(deg)':>10}{'(rad)':>12}"
             f"{'(rad/s)':>10}"]
    for r in rows:
        lines.append(f"  {r.name:<14}{_f(r.T, '8.3f')}{_f(r.wall_peak_all_modes_m, '10.3f', 1e3)}"
                     f"{_f(r.wall_residual_all_modes_m, '11.4f', 1e3)}"
                     f"{_f(r.swing_peak_all_modes_rad, '10.3f', 180 / np.pi)}"
                     f"{_f(r.swing_residual_all_modes_rad, '12.2e')}"
                     f"{_f(r.shaper_freq_rad_s, '10.4f')}")
    if any(r.name in FIRMWARE_ROWS for r in rows):
        won = beats_firmware(cmp)
        lines += ["  left after it: the largest |eta|, |theta| the free response reaches "
                  "(sum of the modes' envelopes); -fw: firmware shapers on TORB, each at the "
                  "frequency that leaves the least wall on these modes (a best case for them)",
                  "  shorter than every firmware shaper and stiller at the wall: "
                  + (", ".join(won) if won else "none")]
    return lines


def shortest_at_rate(cmp: Comparison) -> list[str]:
    """The shortest command at rest as played, and the continuous ones shorter than it.

    Parameters
    ----------
    cmp : Comparison

    Returns
    -------
    list of str
        Report lines (none if no row is at rest as played).
    """
    at_rate = [r for r in cmp.rows if r.ok and r.zero_vibration_sampled]
    if not at_rate:
        return []
    best = min(at_rate, key=lambda r: r.T or np.inf)
    tick = 1e3 / cmp.spec.rate
    lines = [f"shortest at rest at {cmp.spec.rate:g} Hz: {best.name}, T = {best.T:.4f} s"]
    for r in cmp.rows:
        if r.ok and r.zero_vibration and not r.zero_vibration_sampled and r.T < best.T:
            gap = 1e3 * (best.T - r.T)
            lines.append(f"  {r.name} (continuous) is {gap:.3g} ms ({gap / tick:.2g} tick) "
                         f"shorter but leaves {max(r.residual_sampled or [0]):.1e} "
                         f"as played: its switching instants fall between ticks")
    return lines


def plot_comparison(cmp: Comparison, path: str, names: tuple[str, ...] = FIGURE10_ROWS) -> None:
    """The paper's Figure 10: swing, wall elevation, jib acceleration, jib velocity.

    Parameters
    ----------
    cmp : Comparison
    path : str
        The PNG to write.
    names : tuple of str
        The rows drawn (default: the registry's Figure 10 rows).

    Raises
    ------
    InputError
        ``path`` cannot be written.
    """
    from msic.io.atomic import check_output_path
    from msic.io.plots import pyplot, save_png
    from msic.plant.model.simulate import record_times, simulate

    check_output_path(path, "plot")
    rows = [r for r in cmp.rows if r.ok and r.name in names]
    model = cmp.spec.model
    t_end = max([cmp.spec.record_t_end] + [r.T + 1.0 for r in rows if r.T])
    t = record_times(t_end, 0.002)
    n_panels = 4 if model is not None else 2
    fig, ax = pyplot().subplots(n_panels, 1, figsize=(8, 2.6 * n_panels), sharex=True,
                           constrained_layout=True)
    k = 0
    styles = dict(zip([r.name for r in rows], ["-", "--", "-.", ":", (0, (5, 1)),
                                                (0, (3, 1, 1, 1))] * 3, strict=False))
    if model is not None:
        for r in rows:
            resp = simulate(model, r.played, t)
            ax[0].plot(t, np.degrees(resp.theta), label=r.name, lw=1, ls=styles[r.name])
            ax[1].plot(t, 1e3 * resp.eta_rel, label=r.name, lw=1, ls=styles[r.name])
        ax[0].set_ylabel("(a) swing angle (deg)")
        ax[1].set_ylabel("(b) $\\eta(W/2)$ (mm)")
        ax[0].legend(fontsize=8, ncol=3)
        k = 2
    for r in rows:
        ax[k].plot(t, r.played.accel(t), drawstyle="steps-post", label=r.name, lw=1,
                   ls=styles[r.name])
        ax[k + 1].plot(t, r.played.velocity(t), label=r.name, lw=1, ls=styles[r.name])
    ax[k].set_ylabel("(c) jib acceleration (m/s$^2$)")
    ax[k + 1].set_ylabel("(d) jib velocity (m/s)")
    ax[k + 1].set_xlabel("t (s)")
    if model is None:
        ax[0].legend(fontsize=8, ncol=3)
    sp = cmp.spec
    ax[0].set_title(f"v_max={sp.v_max:g} m/s, d={sp.distance:g} m, a_max={sp.a_max:g} m/s$^2$, "
                    f"{len(sp.freqs)} modes, played back at {sp.rate:g} Hz")
    save_png(fig, path)


@click.command("compare")
@click.option("--freqs", default=None,
              help="Design from these frequencies (rad/s, comma-separated) instead of the "
                   "plant's lowest modes.")
@click.option("--design-zeta", default=None, help="With --freqs: their damping ratio(s) [0].")
@plant_options(COMPARE_PLANT_HELP, defaults={"design_modes": "auto"})
@move_options()
@click.option("--rate", type=float, default=1000.0, show_default=True,
              help="Drive rate for playback and for the optimal digital command, Hz.")
@click.option("--rows", default=None,
              help="Comma-separated subset of: " + ", ".join(ROW_NAMES) + ".")
@click.option("--optimal-zvd", is_flag=True,
              help="Add the optimal digital command with ZVD rows and MSIC-ZVD's insensitive "
                   "ranges as its robustness band (seconds to minutes).")
@click.option("--whole-move", is_flag=True,
              help="Add the optimal digital command's whole-move variant (seconds).")
@click.option("--spill", is_flag=True,
              help="Add optimal-spill: the optimal digital stage with |eta| and |theta| at "
                   "every tick of the move bounded (default bounds: MSIC-ZV's peaks).")
@click.option("--eta-max", type=float, default=None,
              help="optimal-spill's bound on the wall elevation eta, m (implies --spill).")
@click.option("--theta-max", type=float, default=None,
              help="optimal-spill's bound on the swing angle theta, rad (implies --spill).")
@click.option("--spill-curve", type=click.Path(dir_okay=False), default=None,
              help="Also the minimum T against the bound on |eta| during the move (stage "
                   "variant, with TORB, MSIC-ZV, MSIC-ZVD): print it and write this PNG.")
@click.option("--time-limit", type=float, default=60.0, show_default=True,
              help="Seconds each optimal command's LP bisection may take.")
@click.option("--tol", type=float, default=0.05, show_default=True,
              help="Tolerance of the insensitive ranges.")
@click.option("--no-sim", is_flag=True, help="Skip the plant simulation (no theta/eta columns).")
@click.option("--plot", type=click.Path(dir_okay=False), default=None,
              help="Write a PNG like the paper's Figure 10.")
@click.option("--json", "as_json", is_flag=True, help="Print a JSON list of rows.")
@click.option("--strict", is_flag=True, help="Exit 2 if any command could not be built.")
@usage_errors
def compare_cmd(freqs: str | None, design_zeta: str | None, h: float, l_link: float,
                n_slosh: int, zeta: str | None, design_modes: int, a_max: float, v_max: float,
                distance: float, rate: float, rows: str | None, optimal_zvd: bool,
                whole_move: bool, spill: bool, eta_max: float | None,
                theta_max: float | None, spill_curve: str | None, time_limit: float,
                tol: float, no_sim: bool,
                plot: str | None, as_json: bool, strict: bool) -> None:
    """Compare TORB, input shapers, MMZV, TOZV, an S-curve, MSIC and the optimal digital command.

    Residuals are per designed mode at the end of the move, as a fraction of an
    unshaped velocity step's; theta/eta come from the plant simulator, with
    every command played back at --rate.  The -fw rows are the shapers 3D-printer
    firmware ships (Klipper's MZV, EI, 2-hump and 3-hump EI), each at the single
    frequency that leaves the least wall elevation on every plant mode (a log-spaced
    scan refined by a bounded search); every row is judged on the wall and swing left
    on all the plant's modes.
    """
    from msic.studies.compare import compare

    spec = build_spec(freqs, design_zeta, h, l_link, n_slosh, zeta, design_modes, a_max,
                      v_max, distance, rate, rows, whole_move, time_limit, tol, not no_sim,
                      optimal_zvd, spill, eta_max, theta_max)
    from msic.io.atomic import check_output_path

    for path, name in ((plot, "plot"), (spill_curve, "spill_curve")):
        if path:
            check_output_path(path, name)
    curve = None
    if spill_curve:
        from msic.grid.optimal_options import WALL_GUARD_MODES
        from msic.studies.comparators import design_model
        from msic.studies.spill import spill_curve as make_curve

        wall = spec.model
        guard = None if wall is None else wall.with_more_slosh(WALL_GUARD_MODES)
        curve = make_curve(design_model(spec), a_max, v_max, distance, rate,
                           time_limit=time_limit, plant=wall, guard=guard)
    result = compare(spec)
    choice = spec.mode_choice
    failed: list[CompareRow] = [r for r in result.rows if not r.ok]
    for r in failed:
        click.echo(f"{'error' if strict else 'warning'}: {r.name}: {r.error}", err=True)
    if plot:
        plot_comparison(result, plot)
    if as_json:
        extra = {"design_modes": len(spec.freqs)}
        if choice is not None:
            extra["mode_choice"] = choice.to_json()
        click.echo(json.dumps([{**r.to_dict(), **extra} for r in result.rows], indent=2))
    else:
        if choice is not None:
            click.echo("--design-modes auto: " + "\n  ".join(choice.lines("the plant")) + "\n")
        click.echo(format_table(result))
        if plot:
            click.echo(f"\nplot: {plot}")
    if curve is not None and spill_curve:
        from msic.cli.spill_plot import format_curve, plot_spill_curve

        plot_spill_curve(curve, spill_curve, f"v_max={v_max:g} m/s, d={distance:g} m, "
                         f"a_max={a_max:g} m/s^2, {len(spec.freqs)} designed modes, "
                         f"{rate:g} Hz")
        if not as_json:
            click.echo("\n" + format_curve(curve) + f"\nspill curve: {spill_curve}")
    if strict and failed:
        sys.exit(2)
