"""``msic simulate``, ``msic sweep``, ``msic identify``: the plant of issue 3 on the command line.

- simulate: a command (the fastest MSIC designed from the plant's first modes,
  TORB, or a JSON file) on the modal plant of :mod:`msic.plant.slosh_model`; prints
  the frequencies and the paper's figures of merit (section 4.2.1, Eq. 14);
  ``--table2`` recomputes the paper's Table 2 on this plant.
- sweep: the study of the paper's Figure 15: commands designed at the nominal
  h and l, simulated at other h (or l), Eq. 14 against the parameter.
- identify: modal frequencies and damping from a CSV record (section 4.2),
  as JSON that ``msic design --from`` reads.

The pure pieces live in :mod:`msic.studies.inputs` (the commands and their JSON),
:mod:`msic.studies.table2` and :mod:`msic.studies.sweep`; this module reads and writes files,
plots and prints.  Bad input prints ``error: <message>`` on stderr and exits
with code 2.
"""

from __future__ import annotations

import io
import json
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import click
import numpy as np
from numpy.typing import NDArray

from msic.cli.tools import usage_errors
from msic.core.nominal import NOMINAL_FREQS
from msic.errors import DesignError
from msic.io.spec import parse_floats
from msic.plant.crane import CraneParams
from msic.plant.merit import Merit, merit_of, sweep_vib_amp
from msic.plant.record import FIT_SAMPLES
from msic.plant.simulate import Response, record_times, simulate, simulate_nonlinear
from msic.plant.slosh_model import ModalModel, modal_model
from msic.studies.inputs import Command, command_from_json, msic_command, torb_command
from msic.studies.sweep import sweep_commands
from msic.studies.table2 import (
    PAPER_FFT_HALF_BIN,
    PAPER_TABLE2,
    PAPER_TORB_ETA_RMS,
    format_table2,
    table2_rows,
)

FloatArray = NDArray[np.float64]


# ---------------------------------------------------------------------------- commands


def load_command_file(path: str) -> Command:
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise DesignError("command", path, f"msic, torb or a readable JSON file "
                          f"({exc.strerror})") from None
    except json.JSONDecodeError as exc:
        raise DesignError("command", path, f"valid JSON ({exc.msg} at line {exc.lineno})"
                          ) from None
    return command_from_json(data, "command")


# ---------------------------------------------------------------------------- helpers


def _floats(name: str, text: str | None) -> list[float] | None:
    return None if text is None else list(parse_floats(name, text))


def _plant(h: float, l_link: float, zeta: str | None, n_slosh: int) -> ModalModel:
    prm = CraneParams(h=h, l=l_link)
    z = _floats("zeta", zeta)
    return modal_model(prm, n_slosh, None if z is None else (z[0] if len(z) == 1 else z))


def _write_csv(path: str, cols: dict[str, FloatArray]) -> None:
    from msic.io.atomic import atomic_write_text

    buf = io.StringIO()
    buf.write(",".join(cols) + "\n")
    np.savetxt(buf, np.column_stack(list(cols.values())), delimiter=",", fmt="%.10g")
    atomic_write_text(path, buf.getvalue(), name="csv")


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: str) -> None:
    from msic.io.atomic import atomic_write

    plt = _pyplot()
    try:
        atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=110), name="plot")
    finally:
        plt.close(fig)


def plot_response(path: str, resp: Response, title: str, nonlinear: Response | None = None) -> None:
    """The paper's four panels: jib acceleration, jib velocity, swing angle, wall elevation."""
    from msic.io.atomic import check_output_path

    check_output_path(path, "plot")
    plt = _pyplot()
    fig, ax = plt.subplots(4, 1, figsize=(8, 10), sharex=True, constrained_layout=True)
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
    _save(fig, path)


# ---------------------------------------------------------------------------- simulate


def _build_command(command: str, model: ModalModel, design_modes: int, a_max: float,
                   v_max: float, distance: float, tau_a: float | None) -> Command:
    if command == "msic":
        return msic_command(model, design_modes, a_max, v_max, distance, tau_a)
    if command == "torb":
        return torb_command(a_max, v_max, distance)
    return load_command_file(command)


def simulate_summary(model: ModalModel, cmd: Command, merit: Merit, resp: Response,
                     nl: Response | None) -> dict[str, Any]:
    prm = model.params
    out: dict[str, Any] = {
        "command": cmd.label,
        "omegas": model.omegas.tolist(),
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


def plant_options(fn: Callable[..., Any]) -> Callable[..., Any]:
    opts = [
        click.option("--h", "h", type=float, default=0.025, show_default=True,
                     help="Liquid depth h, m."),
        click.option("--l", "l_link", type=float, default=0.375, show_default=True,
                     help="Link length l (hinge to the container's rim), m."),
        click.option("--n-slosh", type=int, default=6, show_default=True,
                     help="Sloshing modes in the plant model."),
        click.option("--zeta", default=None,
                     help="Plant modal damping: one ratio or one per mode [0]."),
        click.option("--design-modes", type=int, default=3, show_default=True,
                     help="Lowest plant modes the MSIC is designed from."),
        click.option("--a-max", type=float, default=1.0, show_default=True, help="m/s^2."),
        click.option("--v-max", type=float, default=0.4, show_default=True, help="m/s."),
        click.option("--distance", type=float, default=1.5, show_default=True, help="m."),
    ]
    for opt in reversed(opts):
        fn = opt(fn)
    return fn


@click.command("simulate")
@click.option("--command", "command", default="msic", show_default=True,
              help="msic (designed from the plant), torb, or a JSON file "
                   "(msic design --json, or {\"t\": [...], \"a\": [...]}).")
@plant_options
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
        rows = table2_rows(n_slosh=n_slosh, design_modes=design_modes)
        if as_json:
            click.echo(json.dumps({"table2": [r.__dict__ for r in rows],
                                   "paper": {str(k): v for k, v in PAPER_TABLE2.items()},
                                   "paper_torb_eta_rms_mm": PAPER_TORB_ETA_RMS}, indent=2))
        else:
            click.echo(format_table2(rows))
        return
    model = _plant(h, l_link, zeta, n_slosh)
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
        _write_csv(csv_path, cols)
        summary["csv"] = csv_path
    if plot:
        plot_response(plot, resp, f"{cmd.label}: T = {cmd.T:.3f} s, h = {h:g} m, "
                      f"l = {l_link:g} m", nl)
        summary["plot"] = plot
    if as_json:
        click.echo(json.dumps(summary, indent=2))
    else:
        click.echo(format_simulate(summary))


# ---------------------------------------------------------------------------- sweep




@click.command("sweep")
@click.option("--param", type=click.Choice(["h", "l"]), default="h", show_default=True,
              help="The parameter varied away from its design value.")
@click.option("--range", "spread", type=float, default=0.5, show_default=True,
              help="Fractional range: the parameter goes over nominal x (1 -+ range).")
@click.option("--n", "n_points", type=int, default=21, show_default=True,
              help="Number of parameter values.")
@plant_options
@click.option("--tau-extra", default="0,0.2", show_default=True,
              help="MSIC-ZV commands: the fastest plus these extra seconds of tau_a.")
@click.option("--zvd", is_flag=True, help="Add MSIC-ZVD (derivative rows on modes 1, 2).")
@click.option("--ei", is_flag=True,
              help="Add MSIC-EI (virtual frequencies at the ends of the range).")
@click.option("--plot", type=click.Path(dir_okay=False), default=None,
              help="Write a PNG of Eq. 14 against the parameter.")
@click.option("--csv", "csv_path", type=click.Path(dir_okay=False), default=None)
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@usage_errors
def sweep_cmd(param: str, spread: float, n_points: int, h: float, l_link: float, n_slosh: int,
              zeta: str | None, design_modes: int, a_max: float, v_max: float, distance: float,
              tau_extra: str, zvd: bool, ei: bool, plot: str | None, csv_path: str | None,
              as_json: bool) -> None:
    """Figure 15: design at the nominal h and l, simulate at other values, print Eq. 14."""
    if not (math.isfinite(spread) and 0 < spread < 1):
        raise DesignError("range", spread, "a fraction between 0 and 1 (0.5: -+50 %)")
    if not 2 <= n_points <= 10_000:
        raise DesignError("n", n_points, "between 2 and 10000 parameter values")
    nominal = _plant(h, l_link, zeta, n_slosh)
    extras = _floats("tau_extra", tau_extra) or [0.0]
    if any(not math.isfinite(e) or e < 0 for e in extras):
        raise DesignError("tau_extra", tau_extra, "non-negative extra seconds")
    cmds = sweep_commands(nominal, param, spread, design_modes, extras, zvd, ei, a_max, v_max,
                          distance)
    nom_val = h if param == "h" else l_link
    values = nom_val * np.linspace(1 - spread, 1 + spread, n_points)
    plants = [nominal.params.with_(**{param: float(v)}) for v in values]
    z = nominal.zetas if np.any(nominal.zetas) else None
    results = []
    with click.progressbar(length=len(cmds) * len(plants), label="sweep",
                           file=sys.stderr) as bar:
        for c in cmds:
            results.append(sweep_vib_amp(c.profile, plants, n_slosh, z, progress=bar.update))
    out = {"param": param, "nominal": nom_val, "values": values.tolist(),
           "variants": [{"label": c.label, "tau_a": c.tau_a, "T": c.T, "steps": c.m,
                         "vib_amp": r.vib_amp.tolist(), "theta_rms": r.theta_rms.tolist(),
                         "eta_rms": r.eta_rms.tolist()}
                        for c, r in zip(cmds, results, strict=True)]}
    if csv_path:
        cols = {param: values}
        for i, r in enumerate(results):
            cols[f"vib_amp_{i + 1}"] = r.vib_amp
        _write_csv(csv_path, cols)
        out["csv"] = csv_path
    if plot:
        _plot_sweep(plot, param, values, nom_val, cmds, results)
        out["plot"] = plot
    if as_json:
        click.echo(json.dumps(out, indent=2))
        return
    unit = "mm" if param == "h" else "cm"
    mul = 1e3 if param == "h" else 1e2
    click.echo(f"Eq. 14 vib_amp, commands designed at h = {h:g} m, l = {l_link:g} m "
               f"(plant modes 1..{design_modes}):")
    for i, c in enumerate(cmds, 1):
        click.echo(f"  [{i}] {c.label}, T = {c.T:.3f} s, {c.m} steps")
    click.echo(f"  {param} ({unit})  " + "  ".join(f"[{i}]".rjust(9) for i in range(1,
                                                                            len(cmds) + 1)))
    for j, v in enumerate(values):
        click.echo(f"  {mul * v:8.3f}  " + "  ".join(f"{r.vib_amp[j]:9.5f}" for r in results))
    for k in ("csv", "plot"):
        if k in out:
            click.echo(f"wrote {out[k]}")


def _plot_sweep(path: str, param: str, values: FloatArray, nominal: float,
                cmds: Sequence[Command], results: Sequence[Any]) -> None:
    from msic.io.atomic import check_output_path

    check_output_path(path, "plot")
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 5), constrained_layout=True)
    mul, unit = (1e3, "mm") if param == "h" else (1e2, "cm")
    for c, r in zip(cmds, results, strict=True):
        ax.plot(mul * values, r.vib_amp, marker=".", label=f"{c.label}, T = {c.T:.2f} s")
    ax.axvline(mul * nominal, color="grey", lw=0.8, ls="--")
    ax.set_xlabel(f"operating {param} ({unit})")
    ax.set_ylabel("vibration amplitude, Eq. 14")
    ax.set_title(f"sensitivity to {param} (designed at {mul * nominal:g} {unit})")
    ax.legend()
    _save(fig, path)


# ---------------------------------------------------------------------------- identify


@click.command("identify")
@click.argument("record", type=click.Path(dir_okay=False))
@click.option("--signal", "signals", multiple=True,
              help="Signal column(s) to fit together [all but the time column].")
@click.option("--t-start", type=float, default=None,
              help="Use only samples from this time on (the free response), s.")
@click.option("--modes", "n_modes", type=int, default=None,
              help="Report this many modes (the strongest) [every significant one].")
@click.option("--fmin", type=float, default=None,
              help="Lowest frequency of interest, rad/s [one period in the record].")
@click.option("--fmax", type=float, default=None,
              help="Highest frequency of interest, rad/s [0.8 x Nyquist; a record longer "
                   f"than {FIT_SAMPLES} samples is decimated to that and its Nyquist is lowered].")
@click.option("--out", "out_path", type=click.Path(dir_okay=False), default=None,
              help="Write the JSON (for msic design --from).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@usage_errors
def identify_cmd(record: str, signals: tuple[str, ...], t_start: float | None,
                 n_modes: int | None, fmin: float | None, fmax: float | None,
                 out_path: str | None, as_json: bool) -> None:
    """Modal frequencies (rad/s) and damping ratios from a CSV record: time, then signals."""
    from msic.plant.identify import identify, make_record, read_record

    rec = read_record(record)
    if signals:
        rec = rec.select(list(signals))
    if t_start is not None:
        keep = rec.t >= t_start
        rec = make_record(rec.t[keep], rec.signals[:, keep], rec.names)
    res = identify(rec, n_modes, fmin, fmax)
    data = res.to_json()
    if out_path:
        from msic.io.atomic import atomic_write_text

        atomic_write_text(out_path, json.dumps(data, indent=2) + "\n", name="out")
        data["out"] = out_path
    if as_json:
        click.echo(json.dumps(data, indent=2))
        return
    click.echo(f"record: {res.n} samples at {res.dt:.6g} s ({res.duration:.4g} s), signals: "
               + ", ".join(res.signals) + f"; range {res.fmin:.4g}..{res.fmax:.4g} rad/s")
    click.echo("  mode   w (rad/s)   +-1 sigma     zeta    +-1 sigma    f (Hz)")
    for i, (w, ws, z, zs) in enumerate(zip(res.freqs, res.freqs_std, res.zetas, res.zetas_std,
                                           strict=True), 1):
        click.echo(f"  {i:4d}  {w:10.5f}  {ws:10.2e}  {z:8.5f}  {zs:10.2e}  "
                   f"{w / (2 * np.pi):8.5f}")
    click.echo(f"  plain FFT bin: {res.fft.bin_spacing:.4g} rad/s; Hann-FFT peaks: "
               + (", ".join(f"{f:.4g}" for f in res.fft.freqs) or "none") + " rad/s")
    if res.decimation > 1:
        click.echo(f"  decimated by {res.decimation} to {res.fit_samples} samples per signal "
                   "for the fit")
    for w in res.warnings:
        click.echo(f"warning: {w}", err=True)
    if out_path:
        click.echo(f"wrote {out_path}")
