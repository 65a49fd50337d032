"""``msic simulate``, ``msic sweep``, ``msic identify``: the plant of issue 3 on the command line.

- simulate: a command (the fastest MSIC designed from the plant's first modes,
  TORB, or a JSON file) on the modal plant of :mod:`msic.slosh_model`; prints
  the frequencies and the paper's figures of merit (section 4.2.1, Eq. 14);
  ``--table2`` recomputes the paper's Table 2 on this plant.
- sweep: the study of the paper's Figure 15: commands designed at the nominal
  h and l, simulated at other h (or l), Eq. 14 against the parameter.
- identify: modal frequencies and damping from a CSV record (section 4.2),
  as JSON that ``msic design --from`` reads.

Bad input prints ``error: <message>`` on stderr and exits with code 2.
"""

from __future__ import annotations

import io
import json
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import click
import numpy as np
from numpy.typing import NDArray

from msic.clitools import usage_errors
from msic.errors import DesignError
from msic.merit import Merit, merit_of, sweep_vib_amp
from msic.plant import CraneParams
from msic.profile import Profile, cruise_profile
from msic.simulate import Response, record_times, simulate, simulate_nonlinear
from msic.slosh_model import ModalModel, modal_model
from msic.spec import parse_floats

FloatArray = NDArray[np.float64]

PAPER_FREQS = (4.707, 6.275, 10.98)
"""The paper's FFT-identified frequencies at h/W = 0.1, l/H = 3 (section 4.2.1)."""
PAPER_FFT_HALF_BIN = 0.78
"""Half the FFT bin of the paper's 4 s record, 2 pi / 4 / 2 rad/s."""

PAPER_TABLE2: dict[float, tuple[tuple[float, float, float, float, float], ...]] = {
    # h/W: rows of (tau_a s, T s, increase %, eta_rms mm, reduction %), the paper's Table 2
    0.1: ((1.39, 5.14, 23.9, 0.4479, 89.6), (1.50, 5.25, 26.5, 0.2910, 93.2),
          (1.60, 5.35, 29.0, 0.2537, 94.1)),
    0.2: ((1.17, 4.92, 18.6, 0.4609, 86.5), (1.30, 5.05, 21.7, 0.3392, 90.1),
          (1.40, 5.15, 24.1, 0.2898, 91.5)),
    0.3: ((1.14, 4.89, 17.9, 0.4025, 85.3), (1.20, 4.95, 19.3, 0.3644, 86.7),
          (1.30, 5.05, 21.7, 0.3221, 88.2)),
    0.4: ((1.77, 5.12, 32.9, 0.2879, 94.2), (1.90, 5.65, 36.1, 0.2387, 95.2),
          (2.00, 5.75, 38.6, 0.2499, 95.0)),
}
PAPER_TORB_ETA_RMS = {0.1: 4.2886, 0.2: 3.4095, 0.3: 2.7341, 0.4: 4.9713}
"""TORB's eta_rms in mm at l/H = 3 (section 4.2.1)."""


# ---------------------------------------------------------------------------- commands


@dataclass(frozen=True)
class Command:
    """A rest-to-rest jib command: the whole profile, its length and where it came from."""

    label: str
    profile: Profile
    T: float
    tau_a: float | None = None
    m: int | None = None


def torb_command(a_max: float = 1.0, v_max: float = 0.4, distance: float = 1.5) -> Command:
    from msic.torb import torb

    tb = torb(a_max, v_max, distance)
    return Command("TORB", tb.profile, tb.T, tb.tau_a, 1)


def msic_command(model: ModalModel, design_modes: int = 3, a_max: float = 1.0,
                 v_max: float = 0.4, distance: float = 1.5, tau_a: float | None = None,
                 zvd_modes: Sequence[int] | None = None,
                 virtual: Sequence[float] | None = None, label: str | None = None) -> Command:
    """The fastest (or given-length) MSIC move designed from the plant's lowest modes."""
    from msic.move import plan_move

    sub = model.first(design_modes)
    mv = plan_move(sub.omegas, a_max, v_max, distance, zetas=sub.zetas, tau_a=tau_a,
                   zvd_modes=list(zvd_modes) if zvd_modes else None,
                   virtual=list(virtual) if virtual else None)
    kind = "ZVD" if zvd_modes else ("EI" if virtual else "ZV")
    return Command(label or f"MSIC-{kind}", mv.profile, mv.T, mv.tau_a, mv.stage.m)


def command_from_json(data: Any, source: str = "command") -> Command:
    """A command from ``msic design --json`` output, or a generic {"t": edges, "a": values}.

    A design: the acceleration steps ``steps`` (t, a), ``tau_a``, then a cruise
    to ``T - tau_a`` at ``v_cruise`` and the negated steps (section 2.2).
    """
    if not isinstance(data, dict):
        raise DesignError(source, type(data).__name__, "a JSON object")
    try:
        if "steps" in data:
            steps = data["steps"]
            times = np.array([float(s["t"]) for s in steps])
            amps = np.array([float(s["a"]) for s in steps])
            tau_a, T = float(data["tau_a"]), float(data["T"])
            if times.size == 0:
                raise DesignError(source, "no steps", "at least one step")
            stage = Profile(np.append(times, tau_a), amps)
            tau_c = T - 2 * tau_a
            if tau_c < -1e-9:
                raise DesignError(source, f"T={T:g} s, tau_a={tau_a:g} s", "T >= 2 tau_a")
            v = data.get("v_cruise")
            if v is not None and abs(stage.v_end - float(v)) > 1e-6 * max(abs(float(v)), 1e-9):
                raise DesignError(source, f"steps reach {stage.v_end:.6g} m/s",
                                  f"steps that reach v_cruise={float(v):.6g} m/s")
            down = Profile(np.append(times, tau_a), -amps)
            prof = stage.then(cruise_profile(max(tau_c, 0.0))).then(down)
            return Command(f"design ({len(amps)} steps)", prof, prof.duration, tau_a, len(amps))
        if "t" in data and "a" in data:
            prof = Profile(np.asarray(data["t"], dtype=float), np.asarray(data["a"], dtype=float))
            return Command("profile", prof, prof.duration)
    except (KeyError, TypeError, ValueError) as exc:
        if isinstance(exc, DesignError):
            raise
        raise DesignError(source, "malformed", "design JSON (tau_a, T, steps of {t, a}) or "
                          "{'t': [edges], 'a': [values]}", str(exc)) from None
    raise DesignError(source, "keys " + ",".join(sorted(map(str, data))),
                      "design JSON with 'steps', 'tau_a', 'T', or a profile with 't' and 'a'")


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


# ---------------------------------------------------------------------------- Table 2


@dataclass(frozen=True)
class Table2Row:
    """One row of the paper's Table 2 recomputed on the modal plant (SI, eta in m)."""

    h_over_w: float
    extra: float
    """tau_a minus the fastest's, s."""
    tau_a: float
    T: float
    increase: float
    """(T - T_TORB) / T_TORB."""
    eta_rms: float
    reduction: float
    """1 - eta_rms / eta_rms(TORB)."""
    eta_rms_torb: float
    T_torb: float
    omegas: tuple[float, ...]


def table2_rows(h_over_w: Sequence[float] = (0.1, 0.2, 0.3, 0.4), l_over_h: float = 3.0,
                extras: Sequence[float] = (0.0, 0.1, 0.2), design_modes: int = 3,
                n_slosh: int = 6, base: CraneParams | None = None) -> list[Table2Row]:
    """TORB vs the fastest MSIC (and longer ones) at each depth ratio, eta over the 8 s record."""
    base = CraneParams() if base is None else base
    times = record_times()
    tb = torb_command()
    rows: list[Table2Row] = []
    for r in h_over_w:
        prm = base.with_(h=r * base.W, l=l_over_h * base.H)
        mdl = modal_model(prm, n_slosh)
        eta_t = merit_of(mdl, tb.profile, simulate(mdl, tb.profile, times)).eta_rms
        fast = msic_command(mdl, design_modes)
        for ex in extras:
            cmd = fast if ex == 0 else msic_command(mdl, design_modes, tau_a=fast.tau_a + ex)
            eta = merit_of(mdl, cmd.profile, simulate(mdl, cmd.profile, times)).eta_rms
            rows.append(Table2Row(r, ex, float(cmd.tau_a or 0.0), cmd.T, cmd.T / tb.T - 1, eta,
                                  1 - eta / eta_t, eta_t, tb.T,
                                  tuple(float(w) for w in mdl.omegas[:design_modes])))
    return rows


def format_table2(rows: Sequence[Table2Row]) -> str:
    out = ["Table 2 on the modal plant (l/H = 3, eta(W/2) relative to the container, 801 "
           "samples at 0.01 s), beside the paper's FEM values",
           "  h/W  | this plant:  tau_a      T   incr%  eta_rms mm  red.%  | paper:  tau_a     "
           "T   incr%  eta_rms  red.%"]
    by_h: dict[float, list[Table2Row]] = {}
    for r in rows:
        by_h.setdefault(r.h_over_w, []).append(r)
    for h, rs in by_h.items():
        paper = PAPER_TABLE2.get(round(h, 6), ())
        out.append(f"  {h:.1f}  TORB: T = {rs[0].T_torb:.2f} s, eta_rms = "
                   f"{1e3 * rs[0].eta_rms_torb:.4f} mm (paper "
                   f"{PAPER_TORB_ETA_RMS.get(round(h, 6), float('nan')):.4f} mm); designed from "
                   + ", ".join(f"{w:.4g}" for w in rs[0].omegas) + " rad/s")
        for i, r in enumerate(rs):
            p = paper[i] if i < len(paper) else None
            ptxt = (f"{p[0]:5.2f}  {p[1]:5.2f}  {p[2]:5.1f}  {p[3]:7.4f}  {p[4]:5.1f}"
                    if p else "")
            out.append(f"       {'+' + format(r.extra, '.2f') + ' s' if r.extra else 'fastest':>8}"
                       f"  {r.tau_a:7.4f}  {r.T:5.2f}  {100 * r.increase:5.1f}  "
                       f"{1e3 * r.eta_rms:9.4f}  {100 * r.reduction:5.1f}  |  {ptxt}")
    return "\n".join(out)


# ---------------------------------------------------------------------------- helpers


def _floats(name: str, text: str | None) -> list[float] | None:
    return None if text is None else list(parse_floats(name, text))


def _plant(h: float, l_link: float, zeta: str | None, n_slosh: int) -> ModalModel:
    prm = CraneParams(h=h, l=l_link)
    z = _floats("zeta", zeta)
    return modal_model(prm, n_slosh, None if z is None else (z[0] if len(z) == 1 else z))


def _write_csv(path: str, cols: dict[str, FloatArray]) -> None:
    from msic.atomic import atomic_write_text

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
    from msic.atomic import atomic_write

    plt = _pyplot()
    try:
        atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=110), name="plot")
    finally:
        plt.close(fig)


def plot_response(path: str, resp: Response, title: str, nonlinear: Response | None = None) -> None:
    """The paper's four panels: jib acceleration, jib velocity, swing angle, wall elevation."""
    from msic.atomic import check_output_path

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
        ok = all(abs(a - b) <= PAPER_FFT_HALF_BIN for a, b in zip(w[:2], PAPER_FREQS[:2],
                                                                 strict=True))
        lines.append(f"  paper (FEM + FFT, +-{PAPER_FFT_HALF_BIN} rad/s): "
                     + ", ".join(f"{x:g}" for x in PAPER_FREQS)
                     + f"; swing and first sloshing {'within' if ok else 'OUTSIDE'} the "
                     f"FFT resolution ({w[0] - PAPER_FREQS[0]:+.3f}, {w[1] - PAPER_FREQS[1]:+.3f})")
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


def sweep_commands(nominal: ModalModel, param: str, spread: float, design_modes: int,
                   tau_extra: Sequence[float], zvd: bool, ei: bool, a_max: float,
                   v_max: float, distance: float) -> list[Command]:
    """The commands of Figure 15, all designed on the nominal plant."""
    fast = msic_command(nominal, design_modes, a_max, v_max, distance)
    cmds = []
    for ex in tau_extra:
        if ex == 0:
            cmds.append(Command(f"MSIC-ZV tau_a={fast.tau_a:.3f} s", fast.profile, fast.T,
                                fast.tau_a, fast.m))
        else:
            c = msic_command(nominal, design_modes, a_max, v_max, distance,
                             tau_a=float(fast.tau_a or 0) + ex)
            cmds.append(Command(f"MSIC-ZV tau_a={c.tau_a:.3f} s", c.profile, c.T, c.tau_a, c.m))
    if zvd:
        c = msic_command(nominal, design_modes, a_max, v_max, distance, zvd_modes=[1, 2])
        cmds.append(Command(f"MSIC-ZVD(1,2) tau_a={c.tau_a:.3f} s", c.profile, c.T, c.tau_a,
                            c.m))
    if ei:
        # virtual frequencies: the mode the parameter moves most, at the ends of the range
        prm = nominal.params
        mode = 1 if param == "h" else 0
        virt = [float(modal_model(prm.with_(**{param: getattr(prm, param) * f}),
                                  nominal.n_modes - 1).omegas[mode])
                for f in (1 - spread, 1 + spread)]
        c = msic_command(nominal, design_modes, a_max, v_max, distance, virtual=virt)
        cmds.append(Command(f"MSIC-EI tau_a={c.tau_a:.3f} s", c.profile, c.T, c.tau_a, c.m))
    return cmds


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
    from msic.atomic import check_output_path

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
              help="Highest frequency of interest, rad/s [0.8 x Nyquist].")
@click.option("--out", "out_path", type=click.Path(dir_okay=False), default=None,
              help="Write the JSON (for msic design --from).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@usage_errors
def identify_cmd(record: str, signals: tuple[str, ...], t_start: float | None,
                 n_modes: int | None, fmin: float | None, fmax: float | None,
                 out_path: str | None, as_json: bool) -> None:
    """Modal frequencies (rad/s) and damping ratios from a CSV record: time, then signals."""
    from msic.identify import identify, make_record, read_record

    rec = read_record(record)
    if signals:
        rec = rec.select(list(signals))
    if t_start is not None:
        keep = rec.t >= t_start
        rec = make_record(rec.t[keep], rec.signals[:, keep], rec.names)
    res = identify(rec, n_modes, fmin, fmax)
    data = res.to_json()
    if out_path:
        from msic.atomic import atomic_write_text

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
    if out_path:
        click.echo(f"wrote {out_path}")
