"""PNG plots (matplotlib, Agg), written atomically.

:func:`pyplot` is the one place matplotlib is set up; :func:`save_png` the one
place a figure becomes a file.  :func:`plot_design` draws an MSIC (the steps
``A_k`` of Eq. 2 over the stage ``tau_a``, the whole move) and the residual of
each mode against the actual / modelled frequency ratio.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from msic.core.move import Move
from msic.core.robust import sensitivity_curve
from msic.io.atomic import atomic_write

__all__ = ["plot_design", "pyplot", "save_png"]


def pyplot() -> Any:
    """matplotlib.pyplot on the Agg backend (files only, no display), imported on first use
    so that no command pays for matplotlib unless it plots.

    Returns
    -------
    module
        ``matplotlib.pyplot``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_png(fig: Any, path: str, name: str = "plot") -> None:
    """Write ``fig`` as a PNG (110 dpi) atomically, then close it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str
        The PNG to write.
    name : str
        The option that named ``path``, for the error message.

    Raises
    ------
    InputError
        ``path`` cannot be written (:func:`msic.io.atomic.check_output_path`).
    """
    try:
        atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=110), name=name)
    finally:
        pyplot().close(fig)


def plot_design(move: Move, path: str) -> None:
    """Jib acceleration and velocity of the whole move; sensitivity of each mode.

    Parameters
    ----------
    move : Move
        The designed move (:func:`msic.core.move.plan_move`).
    path : str
        The PNG to write.

    Raises
    ------
    InputError
        ``path`` cannot be written.
    """
    plt = pyplot()
    prof = move.profile
    t, a, v, _ = prof.sample(1000.0)
    dm = move.stage.modes
    ratios = np.linspace(0.3, 2.0, 1500)
    curve = sensitivity_curve(move.stage.profile, dm.freqs[: dm.n_modes], ratios,
                              dm.zetas[: dm.n_modes])
    fig, axes = plt.subplots(3, 1, figsize=(8, 9), constrained_layout=True)
    axes[0].step(np.append(prof.t[:-1], prof.t[-1]), np.append(prof.a, 0.0), where="post")
    axes[0].set_ylabel("jib acceleration (m/s$^2$)")
    axes[1].plot(t, v)
    axes[1].set_ylabel("jib velocity (m/s)")
    axes[1].set_xlabel("t (s)")
    for w, res in zip(curve.freqs, curve.residual, strict=True):
        axes[2].plot(ratios, 100 * res, label=f"w = {w:.4g} rad/s")
    axes[2].axhline(5.0, color="grey", lw=0.8, ls="--")
    axes[2].set_ylim(0, 60)
    axes[2].set_xlabel("actual / modelled frequency")
    axes[2].set_ylabel("residual (% of unshaped)")
    axes[2].legend()
    axes[0].set_title(f"MSIC: tau_a = {move.tau_a:.4f} s, T = {move.T:.4f} s, "
                      f"{move.stage.m} steps")
    save_png(fig, path)
