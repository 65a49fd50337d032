"""A run's plot: sensor frames (swing angle theta, wall elevation eta) against the offline
prediction, and the axis' targets."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from msic.io.atomic import atomic_write
from msic.io.plots import pyplot
from msic_hil.master.stream.bridge import Bridge
from msic_hil.sim.residual import predicted_outputs

__all__ = ["plot_run"]


def plot_run(bridge: Bridge, path: str | Path) -> None:
    """PNG of ``bridge``'s run at ``path`` (written atomically).

    Parameters
    ----------
    bridge : Bridge
        A bridge after :meth:`~msic_hil.master.stream.bridge.Bridge.run`.
    path : str or Path
        The PNG written.
    """
    plt = pyplot()

    fb, tab = bridge.fb, bridge.table
    c0 = bridge.stream_cycle0 or 0
    ticks = np.array(sorted(c for c in fb.swing if c in fb.slosh and c >= c0), dtype=np.int64)
    k = ticks - c0
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(8, 7))
    t = k / tab.rate
    if k.size:
        axes[0].plot(t, [fb.swing[c] for c in ticks], label="sensor frames")
        axes[1].plot(t, [fb.slosh[c] for c in ticks], label="sensor frames")
        if bridge.plant is not None:
            n = int(k.max()) + 1
            counts = tab.position_counts
            held = np.concatenate((counts, np.full(max(n - counts.size, 0), counts[-1])))[:n]
            th, et = predicted_outputs(bridge.plant, held, tab.counts_per_m, tab.rate,
                                       np.arange(n))
            axes[0].plot(np.arange(n) / tab.rate, th, "--", label="offline prediction")
            axes[1].plot(np.arange(n) / tab.rate, et, "--", label="offline prediction")
    axes[2].plot(np.arange(tab.position_counts.size) / tab.rate,
                 tab.position_counts / tab.counts_per_m, label="target")
    axes[0].set_ylabel("swing angle (rad)")
    axes[1].set_ylabel("wall elevation (m)")
    axes[2].set_ylabel("axis (m)")
    axes[2].set_xlabel("time (s)")
    end = tab.ticks_total / tab.rate
    for ax in axes:
        ax.axvline(end, color="grey", lw=0.5)
        ax.legend(loc="best", fontsize="small")
        ax.grid(True, lw=0.3)
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=110), name="plot")
    plt.close(fig)
