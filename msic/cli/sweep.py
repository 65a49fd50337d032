"""``msic sweep``: the study of the paper's Figure 15 on the command line.

Commands designed at the nominal liquid depth ``h`` and link length ``l``
(:func:`msic.studies.sweep.sweep_commands`: the fastest MSIC-ZV and longer
``tau_a``, optionally MSIC-ZVD and MSIC-EI) are simulated on plants whose ``h``
(or ``l``) goes over nominal x (1 -+ range); Eq. 14's ``vib_amp`` against the
parameter is printed, and optionally written as CSV and PNG.  The plant's
numerics (scipy) are imported when the command runs.  Bad input prints
``error: <parameter>=<value>: <allowed>`` on stderr and exits 2.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import click
import numpy as np

from msic.errors import InputError
from msic.io.commandline import usage_errors
from msic.studies.options import float_list, move_options, plant_from_options, plant_options
from msic.types import FloatArray

if TYPE_CHECKING:
    from msic.studies.inputs import Command

__all__ = ["sweep_cmd"]


@click.command("sweep")
@click.option("--param", type=click.Choice(["h", "l"]), default="h", show_default=True,
              help="The parameter varied away from its design value.")
@click.option("--range", "spread", type=float, default=0.5, show_default=True,
              help="Fractional range: the parameter goes over nominal x (1 -+ range).")
@click.option("--n", "n_points", type=int, default=21, show_default=True,
              help="Number of parameter values.")
@plant_options()
@move_options()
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
        raise InputError("range", spread, "a fraction between 0 and 1 (0.5: -+50 %)")
    if not 2 <= n_points <= 10_000:
        raise InputError("n", n_points, "between 2 and 10000 parameter values")
    from msic.io.atomic import atomic_write_csv
    from msic.plant.model.merit import sweep_vib_amp
    from msic.studies.sweep import sweep_commands

    nominal = plant_from_options(h, l_link, zeta, n_slosh)
    extras = float_list("tau_extra", tau_extra) or [0.0]
    if any(not math.isfinite(e) or e < 0 for e in extras):
        raise InputError("tau_extra", tau_extra, "non-negative extra seconds")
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
        atomic_write_csv(csv_path, cols)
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
    from msic.io.plots import pyplot, save_png

    check_output_path(path, "plot")
    fig, ax = pyplot().subplots(figsize=(8, 5), constrained_layout=True)
    mul, unit = (1e3, "mm") if param == "h" else (1e2, "cm")
    for c, r in zip(cmds, results, strict=True):
        ax.plot(mul * values, r.vib_amp, marker=".", label=f"{c.label}, T = {c.T:.2f} s")
    ax.axvline(mul * nominal, color="grey", lw=0.8, ls="--")
    ax.set_xlabel(f"operating {param} ({unit})")
    ax.set_ylabel("vibration amplitude, Eq. 14")
    ax.set_title(f"sensitivity to {param} (designed at {mul * nominal:g} {unit})")
    ax.legend()
    save_png(fig, path)
