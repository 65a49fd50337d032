"""``msic identify``: modal frequencies and damping from a CSV record (section 4.2).

The record is a time column, then signals (e.g. the swing angle ``theta`` and
the wall elevation ``eta``); :func:`msic.plant.identification.identify.identify` fits the
natural frequencies ``w`` (rad/s) and damping ratios ``zeta`` of the free
response, as JSON that ``msic design --from`` reads.  The fit's numerics
(scipy) are imported when the command runs.  Bad input prints
``error: <parameter>=<value>: <allowed>`` on stderr and exits 2.
"""

from __future__ import annotations

import json

import click
import numpy as np

from msic.io.commandline import usage_errors
from msic.plant.identification.record import FIT_SAMPLES

__all__ = ["identify_cmd"]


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
    from msic.plant.identification.identify import identify, make_record, read_record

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
