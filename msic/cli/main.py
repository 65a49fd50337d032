"""``msic``: design multi-step input commands (and, via subcommands, simulate and compare).

Every bad input ends as ``error: <parameter>=<value>: <what is allowed>`` on
stderr and exit code 2.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import click

from msic.cli.compare import compare_cmd
from msic.cli.identify import identify_cmd
from msic.cli.sim import simulate_cmd
from msic.cli.sweep import sweep_cmd
from msic.core.nominal import NOMINAL_FREQS
from msic.core.robust import robust_help
from msic.errors import InputError
from msic.io.commandline import Group, usage_errors
from msic.io.spec import (
    ROBUST,
    DesignSpec,
    load_modes_file,
    parse_floats,
    parse_ints,
)
from msic.studies.options import move_options

__all__ = ["design_cmd", "design_options", "format_design", "main", "spec_from_options"]

DESIGN_MOVE_HELP = {"a_max": "Acceleration limit a_max, m/s^2.",
                    "v_max": "Cruise velocity v_f (the velocity limit), m/s.",
                    "distance": "Travel distance d, m."}
"""``msic design`` words the move options in the paper's symbols."""


@click.group(cls=Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="msic")
def main() -> None:
    """Multi-step input commands: move a swinging, sloshing load fast and leave it still."""


def spec_from_options(freqs: str, from_file: str | None, zeta: str | None, robust: str,
                      zvd_modes: str | None, band: str, ei_modes: str | None) -> DesignSpec:
    """The design the options of :func:`design_options` describe.

    Parameters
    ----------
    freqs : str
        Natural frequencies, rad/s, comma-separated (ignored with ``from_file``).
    from_file : str or None
        JSON with ``freqs`` and ``zeta`` (:func:`msic.io.spec.load_modes_file`).
    zeta : str or None
        Damping ratio(s), overriding the file's.
    robust : str
        A :data:`msic.core.robust.ROBUST_VARIANTS` name.
    zvd_modes, ei_modes : str or None
        1-based mode indices, comma-separated.
    band : str
        EI's fractional frequency band ``lo,hi``.

    Returns
    -------
    DesignSpec

    Raises
    ------
    InputError
        An option that does not parse, or a band that is not two numbers.
    """
    if from_file:
        f, z = load_modes_file(from_file)
    else:
        f, z = parse_floats("freqs", freqs), None
    if zeta is not None:
        z = parse_floats("zeta", zeta)
    b = parse_floats("band", band)
    if len(b) != 2:
        raise InputError("band", band, "two fractions lo,hi, e.g. -0.3,0.5")
    # an empty list is an error (parse_ints), never "all modes": only a missing option is
    return DesignSpec(f, z, robust,
                      parse_ints("zvd_modes", zvd_modes) if zvd_modes is not None else None,
                      (b[0], b[1]),
                      parse_ints("ei_modes", ei_modes) if ei_modes is not None else None)


def design_options(fn: Callable[..., Any]) -> Callable[..., Any]:
    """The options every command that designs an MSIC shares (paper's nominal defaults).

    Parameters
    ----------
    fn : callable
        The click command.

    Returns
    -------
    callable
        ``fn`` with the options, in help order.
    """
    opts = [
        click.option("--freqs", default=",".join(map(str, NOMINAL_FREQS)), show_default=True,
                     help="Modal natural frequencies in rad/s, comma-separated."),
        click.option("--from", "from_file", type=click.Path(dir_okay=False),
                     help="JSON with 'freqs' (rad/s) and 'zeta', e.g. from `msic identify`."),
        click.option("--zeta", default=None,
                     help="Modal damping ratio(s): one value or one per frequency [0]."),
        move_options(DESIGN_MOVE_HELP),
        click.option("--robust", type=click.Choice(ROBUST), default="zv", show_default=True,
                     help=robust_help()),
        click.option("--zvd-modes", default=None,
                     help="With zvd (or ei): 1-based modes given derivative rows [all for zvd]."),
        click.option("--band", default="-0.3,0.5", show_default=True,
                     help="With ei: fractional frequency uncertainty lo,hi."),
        click.option("--ei-modes", default=None, help="With ei: 1-based modes to widen [all]."),
    ]
    for opt in reversed(opts):
        fn = opt(fn)
    return fn


@main.command("design")
@design_options
@click.option("--tau-a", type=float, default=None,
              help="Acceleration-stage length, s [the fastest with |A_k| <= a_max].")
@click.option("--tol", type=float, default=0.05, show_default=True,
              help="Residual tolerance for the insensitive range.")
@click.option("--plot", type=click.Path(dir_okay=False), default=None,
              help="Write a PNG: the command (acceleration, velocity) and sensitivity curves.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@usage_errors
def design_cmd(freqs: str, from_file: str | None, zeta: str | None, a_max: float, v_max: float,
               distance: float, robust: str, zvd_modes: str | None, band: str,
               ei_modes: str | None, tau_a: float | None, tol: float, plot: str | None,
               as_json: bool) -> None:
    """Design the MSIC for a rest-to-rest move and report its steps and residuals.

    Residuals are per mode, as a fraction of what an unshaped instant velocity
    step to v_cruise would leave (0: at rest; 1: no better than no shaping).
    """
    from msic.cli.summary import design_summary
    from msic.core.move import plan_move

    spec = spec_from_options(freqs, from_file, zeta, robust, zvd_modes, band, ei_modes)
    move = plan_move(spec.modes(), a_max, v_max, distance, tau_a=tau_a)
    summary = design_summary(move, robust, a_max, tol)
    if plot:
        from msic.io.plots import plot_design

        plot_design(move, plot)
        summary["plot"] = plot
    if as_json:
        click.echo(json.dumps(summary, indent=2))
        return
    click.echo(format_design(summary))


def format_design(s: dict[str, Any]) -> str:
    """The text ``msic design`` prints, from :func:`msic.cli.summary.design_summary`'s dict.

    Parameters
    ----------
    s : dict

    Returns
    -------
    str
    """
    lines = [
        f"MSIC-{s['robust'].upper()}: {s['m']} steps for modes "
        + ", ".join(f"{w:.4g}" for w in s["freqs"]) + " rad/s"
        + (f" (+ virtual {', '.join(f'{w:.4g}' for w in s['virtual_freqs'])})"
           if s["virtual_freqs"] else ""),
        f"  tau_a = {s['tau_a']:.6f} s   T = {s['T']:.4f} s   s_a = {s['s_a']:.6f} m   "
        f"v_cruise = {s['v_cruise']:.6g} m/s ({'limited by ' + s['limited_by']})",
        f"  TORB T = {s['T_torb']:.4f} s, time penalty {100 * s['time_penalty']:.1f} %; "
        f"step {s['binding_step']} binds at |A| = {s['a_peak']:.6f} m/s^2",
        "",
        "   k      t_k (s)      A_k (m/s^2)",
    ]
    lines += [f"  {k:2d}  {st['t']:11.6f}  {st['a']:+15.9f}" for k, st in enumerate(s["steps"], 1)]
    lines += ["", "  mode   w (rad/s)  zeta   residual(move)  insensitive range at "
              f"{100 * s['insensitive_range'][0]['tol']:.0f} %"]
    for i, (w, z, r, ir) in enumerate(zip(s["freqs"], s["zeta"], s["residual"],
                                          s["insensitive_range"], strict=True), 1):
        hi = f"{100 * ir['hi']:+.1f} %" + ("" if ir["hi_bounded"] else "+")
        lines.append(f"  {i:4d}  {w:9.4f}  {z:5.3f}   {r:13.3e}   "
                     f"{100 * ir['lo']:+.1f} % .. {hi}")
    return "\n".join(lines)


for _cmd in (simulate_cmd, sweep_cmd, identify_cmd, compare_cmd):
    main.add_command(_cmd)

if __name__ == "__main__":
    main()
