"""``msic simulate``: a command on the plant of issue 3, and the paper's figures of merit.

The command is the fastest MSIC designed from the plant's first modes (rad/s),
TORB, or a JSON file; the plant is the modal model of
:mod:`msic.plant.model.slosh_model` (crane of :mod:`msic.plant.model.crane`: liquid depth
``h``, link length ``l``).  It prints the frequencies, the swing angle
``theta`` and the wall elevation ``eta`` (rms, peak, after the move) and
Eq. 14's ``vib_amp`` (section 4.2.1); ``--table2`` recomputes the paper's
Table 2 on this plant.

The pure pieces live in :mod:`msic.studies.inputs` (the commands and their JSON)
and :mod:`msic.studies.table2`; this module reads and writes files, plots and
prints.  The plant's numerics (scipy) are imported when the command runs.  Bad
input prints ``error: <parameter>=<value>: <allowed>`` on stderr and exits 2.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click
import numpy as np

from msic.core.nominal import NOMINAL_FREQS
from msic.errors import InputError
from msic.io.commandline import usage_errors
from msic.studies.options import move_options, plant_from_options, plant_options

if TYPE_CHECKING:
    from msic.plant.model.merit import Merit
    from msic.plant.model.simulate import Response
    from msic.plant.model.slosh_model import ModalModel
    from msic.studies.inputs import Command

__all__ = ["format_simulate", "load_command_file", "plot_response", "simulate_cmd",
           "simulate_summary"]


def load_command_file(path: str) -> Command:
    """The command in a JSON file (``msic design --json``, or ``{"t": [...], "a": [...]}``).

    Parameters
    ----------
    path : str

    Returns
    -------
    Command

    Raises
    ------
    InputError
        The file is unreadable or not JSON.
    MsicError
        Its contents are not a command (:func:`msic.studies.inputs.command_from_json`).
    """
    from msic.studies.inputs import command_from_json

    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError("command", path, f"msic, torb or a readable JSON file "
                         f"({exc.strerror})") from None
    except json.JSONDecodeError as exc:
        raise InputError("command", path, f"valid JSON ({exc.msg} at line {exc.lineno})"
                         ) from None
    return command_from_json(data, "command")


def plot_response(path: str, resp: Response, title: str, nonlinear: Response | None = None) -> None:
    """The paper's four panels: jib acceleration, jib velocity, swing angle, wall elevation.

    Parameters
    ----------
    path : str
        The PNG to write.
    resp : Response
        The linear (closed-form) response.
    title : str
    nonlinear : Response, optional
        The large-angle model's response, drawn dashed over the linear one.

    Raises
    ------
    InputError
        ``path`` cannot be written.
    """
    from msic.io.atomic import check_output_path
    from msic.io.plots import pyplot, save_png

    check_output_path(path, "plot")
    fig, ax = pyplot().subplots(4, 1, figsize=(8, 10), sharex=True, constrained_layout=True)
    ax[0].plot(resp.t, resp.accel, drawstyle="steps-post")
    ax[0].set_ylabel("jib acceleration (m/s$^2$)")
    ax[1].plot(resp.t, resp.velocity)
    ax[1].set_ylabel("jib velocity (m/s)")
    ax[2].plot(resp.t, np.degrees(resp.theta), label="linear (closed form)")
    ax[3].plot(resp.t, 1e3 * resp.eta_rel, label="linear (closed form)")
    if nonlinear is not None:
        ax[2].plot(nonlinear.t, np.degrees(nonlinear.theta), "--", label="nonlinear")
        ax[3].plot(nonlinear.t, 1e3 * nonlinear.eta_rel, "--", label="nonlinear")
        ax[2].legend()
    ax[2].set_ylabel("swing angle $\\theta$ (deg)")
    ax[3].set_ylabel("$\\eta(W/2)$ rel. container (mm)")
    ax[3].set_xlabel("t (s)")
    ax[0].set_title(title)
    save_png(fig, path)


def _build_command(command: str, model: ModalModel, design_modes: int, a_max: float,
                   v_max: float, distance: float, tau_a: float | None) -> Command:
    from msic.studies.inputs import msic_command, torb_command

    if command == "msic":
        return msic_command(model, design_modes, a_max, v_max, distance, tau_a)
    if command == "torb":
        return torb_command(a_max, v_max, distance)
    return load_command_file(command)


def simulate_summary(model: ModalModel, cmd: Command, merit: Merit, resp: Response,
                     nl: Response | None) -> dict[str, Any]:
    """What ``msic simulate --json`` prints (every key a contract).

    Parameters
    ----------
    model : ModalModel
        The plant simulated.
    cmd : Command
    merit : Merit
        The figures of merit of ``resp`` (:func:`msic.plant.model.merit.merit_of`).
    resp : Response
        The linear response.
    nl : Response or None
        The nonlinear response, if integrated.

    Returns
    -------
    dict
    """
    prm = model.params
    out: dict[str, Any] = {
        "command": cmd.label,
        "omegas": model.freqs.tolist(),
        "zetas": model.zetas.tolist(),
        "p": model.p.tolist(),
        "T": cmd.T,
        "tau_a": cmd.tau_a,
        "steps": cmd.m,
        **{k: v for k, v in merit.to_dict().items() if k != "T"},
        "params": prm.to_dict(),
        "h_over_W": prm.h / prm.W,
        "l_over_H": prm.l / prm.H,
        "masses": {"steel": prm.steel_mass, "liquid": prm.liquid_mass},
    }
    if nl is not None:
        out["nonlinear"] = {
            "theta_rms": float(np.sqrt(np.mean(nl.theta**2))),
            "eta_rms": float(np.sqrt(np.mean(nl.eta_rel**2))),
            "eta_peak": float(np.max(np.abs(nl.eta_rel))),
            "theta_max_dev": float(np.max(np.abs(nl.theta - resp.theta))),
            "eta_max_dev": float(np.max(np.abs(nl.eta_rel - resp.eta_rel))),
        }
    return out


def format_simulate(s: dict[str, Any]) -> str:
    """The text ``msic simulate`` prints, from :func:`simulate_summary`'s dict.

    Parameters
    ----------
    s : dict

    Returns
    -------
    str
    """
    from msic.studies.table2 import PAPER_FFT_HALF_BIN

    prm = s["params"]
    w = s["omegas"]
    lines = [
        f"plant: W = {prm['W']:g} m, H = {prm['H']:g} m, l = {prm['l']:g} m, h = {prm['h']:g} m "
        f"(h/W = {s['h_over_W']:.3g}, l/H = {s['l_over_H']:.3g}); steel "
        f"{s['masses']['steel']:.3f} kg, liquid {s['masses']['liquid']:.3f} kg",
        "modes (rad/s): " + ", ".join(f"{x:.4f}" for x in w[:6])
        + (" ..." if len(w) > 6 else "") + "  (1: swing, then sloshing)",
    ]
    if math.isclose(s["h_over_W"], 0.1) and math.isclose(s["l_over_H"], 3.0):
        ok = all(abs(a - b) <= PAPER_FFT_HALF_BIN for a, b in zip(w[:2], NOMINAL_FREQS[:2],
                                                                 strict=True))
        lines.append(f"  paper (FEM + FFT, +-{PAPER_FFT_HALF_BIN} rad/s): "
                     + ", ".join(f"{x:g}" for x in NOMINAL_FREQS)
                     + f"; swing and first sloshing {'within' if ok else 'OUTSIDE'} the "
                     f"FFT resolution ({w[0] - NOMINAL_FREQS[0]:+.3f}, "
                     f"{w[1] - NOMINAL_FREQS[1]:+.3f})")
    ta = f"tau_a = {s['tau_a']:.6f} s, " if s["tau_a"] is not None else ""
    lines += [
        f"command: {s['command']}: {ta}T = {s['T']:.4f} s",
        f"record: {s['n_samples']} samples to {s['record_end']:g} s",
        f"  theta_rms = {s['theta_rms']:.6f} rad ({math.degrees(s['theta_rms']):.4f} deg), "
        f"peak {math.degrees(s['theta_peak']):.3f} deg",
        f"  eta_rms = {1e3 * s['eta_rms']:.4f} mm, eta_peak = {1e3 * s['eta_peak']:.4f} mm "
        "(at the wall, relative to the container)",
        f"  vib_amp (Eq. 14) = {s['vib_amp']:.6f}",
        f"  after the move: |theta| <= {math.degrees(s['residual_theta']):.4g} deg, "
        f"|eta| <= {1e3 * s['residual_eta']:.4g} mm",
    ]
    if "nonlinear" in s:
        n = s["nonlinear"]
        lines.append(f"  nonlinear: theta_rms = {n['theta_rms']:.6f} rad, eta_rms = "
                     f"{1e3 * n['eta_rms']:.4f} mm; max |nonlinear - linear|: theta "
                     f"{math.degrees(n['theta_max_dev']):.4g} deg, eta "
                     f"{1e3 * n['eta_max_dev']:.4g} mm")
    for k in ("csv", "plot"):
        if k in s:
            lines.append(f"wrote {s[k]}")
    return "\n".join(lines)


def _table2(n_slosh: int, design_modes: int, as_json: bool) -> None:
    from msic.studies.table2 import PAPER_TABLE2, PAPER_TORB_ETA_RMS, format_table2, table2_rows

    rows = table2_rows(n_slosh=n_slosh, design_modes=design_modes)
    if as_json:
        click.echo(json.dumps({"table2": [r.__dict__ for r in rows],
                               "paper": {str(k): v for k, v in PAPER_TABLE2.items()},
                               "paper_torb_eta_rms_mm": PAPER_TORB_ETA_RMS}, indent=2))
    else:
        click.echo(format_table2(rows))


@click.command("simulate")
@click.option("--command", "command", default="msic", show_default=True,
              help="msic (designed from the plant), torb, or a JSON file "
                   "(msic design --json, or {\"t\": [...], \"a\": [...]}).")
@plant_options()
@move_options()
@click.option("--tau-a", type=float, default=None, help="MSIC stage length, s [fastest].")
@click.option("--t-end", type=float, default=8.0, show_default=True,
              help="Record length from t = 0, s (paper: 8).")
@click.option("--dt", type=float, default=0.01, show_default=True, help="Sample interval, s.")
@click.option("--csv", "csv_path", type=click.Path(dir_okay=False), default=None,
              help="Write the time series (t, jib motion, theta, eta).")
@click.option("--plot", type=click.Path(dir_okay=False), default=None,
              help="Write a PNG with the paper's four panels.")
@click.option("--nonlinear", is_flag=True, help="Also integrate the large-angle model.")
@click.option("--table2", is_flag=True, help="Recompute the paper's Table 2 on this plant.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@usage_errors
def simulate_cmd(command: str, h: float, l_link: float, n_slosh: int, zeta: str | None,
                 design_modes: int, a_max: float, v_max: float, distance: float,
                 tau_a: float | None, t_end: float, dt: float, csv_path: str | None,
                 plot: str | None, nonlinear: bool, table2: bool, as_json: bool) -> None:
    """Simulate a command on the swinging, sloshing container and print the figures of merit."""
    if table2:
        _table2(n_slosh, design_modes, as_json)
        return
    from msic.io.atomic import atomic_write_csv
    from msic.plant.model.merit import merit_of
    from msic.plant.model.ode_reference import simulate_nonlinear
    from msic.plant.model.simulate import record_times, simulate

    model = plant_from_options(h, l_link, zeta, n_slosh)
    cmd = _build_command(command, model, design_modes, a_max, v_max, distance, tau_a)
    times = record_times(t_end, dt)
    resp = simulate(model, cmd.profile, times)
    merit = merit_of(model, cmd.profile, resp)
    nl = simulate_nonlinear(model, cmd.profile, times) if nonlinear else None
    summary = simulate_summary(model, cmd, merit, resp, nl)
    if csv_path:
        cols = {"t": resp.t, "accel": resp.accel, "velocity": resp.velocity,
                "position": resp.position, "theta": resp.theta, "eta_rel": resp.eta_rel,
                "eta_abs": resp.eta_abs}
        if nl is not None:
            cols |= {"theta_nl": nl.theta, "eta_rel_nl": nl.eta_rel, "eta_abs_nl": nl.eta_abs}
        atomic_write_csv(csv_path, cols)
        summary["csv"] = csv_path
    if plot:
        plot_response(plot, resp, f"{cmd.label}: T = {cmd.T:.3f} s, h = {h:g} m, "
                      f"l = {l_link:g} m", nl)
        summary["plot"] = plot
    if as_json:
        click.echo(json.dumps(summary, indent=2))
    else:
        click.echo(format_simulate(summary))
