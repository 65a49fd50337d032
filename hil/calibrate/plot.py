"""The calibration's PNG: the record's spectrum with the identified modes, and the load after
the excitation against after the shaped move (same window length, same scale)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from msic.io.atomic import atomic_write
from msic.io.plots import pyplot
from msic_hil.calibrate.result import Calibration
from msic_hil.calibrate.signals import SIGNALS

__all__ = ["plot_calibration"]


def plot_calibration(result: Calibration, path: str | Path) -> None:
    """PNG of ``result`` at ``path`` (written atomically).

    Parameters
    ----------
    result : Calibration
        A finished session (its record, identification and windows).
    path : str or Path
        The PNG written.
    """
    plt = pyplot()
    o = result.options
    names = o.signals
    fig, axes = plt.subplots(1 + len(names), 1, figsize=(8, 3 + 2.4 * len(names)))
    ax = axes[0]
    if result.record is not None:
        t, y = result.record
        n = t.size
        w = 2 * np.pi * np.fft.rfftfreq(16 * n, (t[-1] - t[0]) / max(n - 1, 1))
        for row, name in zip(y, names, strict=True):
            spec = np.abs(np.fft.rfft((row - row.mean()) * np.hanning(n), 16 * n))
            ax.semilogy(w, spec / spec.max(), label=f"{name} record")
        top = o.fmax
        ident = result.identification
        if ident is not None:
            used = set(() if result.designed is None else result.designed.tolist())
            for i, f in enumerate(ident.freqs):
                ax.axvline(f, color="k" if i in used else "0.6", lw=0.8,
                           ls="-" if i in used else ":")
            top = min(top, 1.3 * float(ident.freqs.max()))
        ax.set_xlim(0, top)
        ax.set_ylim(1e-5, 1.5)
        ax.set_xlabel("rad/s")
        ax.set_title("free response after the excitation: spectrum, identified modes "
                     "(solid: designed for)")
        ax.legend(loc="upper right", fontsize=8)
    for j, name in enumerate(names):
        ax = axes[1 + j]
        for what, style in (("before", "C3"), ("after", "C2")):
            tr = result.traces.get(what)
            if tr is None:
                continue
            ax.plot(tr[0], tr[1][j], style, lw=1,
                    label=f"after the {'excitation' if what == 'before' else 'shaped move'}")
        what = SIGNALS.get(name, (0, f"object {name}, its units"))[1]
        ax.set_ylabel(what.split(" 0x")[0] + " (" + what.split(", ")[-1] + ")")
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("s after the move's last tick")
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=110))
    plt.close(fig)
