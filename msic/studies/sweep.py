"""The commands of the paper's Figure 15: every variant designed on the nominal plant.

The fastest MSIC-ZV and longer ones, optionally MSIC-ZVD (derivative rows on
modes 1 and 2) and MSIC-EI (virtual frequencies, section 4.4.2, at the ends of
the parameter's range); :func:`msic.plant.model.merit.sweep_vib_amp` then evaluates each on
the off-nominal plants (Eq. 14).
"""

from __future__ import annotations

from collections.abc import Sequence

from msic.plant.model.slosh_model import ModalModel, modal_model
from msic.studies.inputs import Command, msic_command

__all__ = ["sweep_commands"]


def sweep_commands(nominal: ModalModel, param: str, spread: float, design_modes: int,
                   tau_extra: Sequence[float], zvd: bool, ei: bool, a_max: float,
                   v_max: float, distance: float) -> list[Command]:
    """The commands of Figure 15, all designed on the nominal plant.

    Parameters
    ----------
    nominal : ModalModel
        The plant at the design values.
    param : str
        ``h`` or ``l``.
    spread : float
        Fractional range of the parameter.
    design_modes : int
    tau_extra : sequence of float
        Extra seconds of tau_a per MSIC-ZV command.
    zvd, ei : bool
        Add MSIC-ZVD, MSIC-EI.
    a_max, v_max, distance : float
        m/s^2, m/s, m.

    Returns
    -------
    list of Command

    Raises
    ------
    MsicError
        A command that cannot be designed.
    """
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
                                  nominal.n_modes - 1).freqs[mode])
                for f in (1 - spread, 1 + spread)]
        c = msic_command(nominal, design_modes, a_max, v_max, distance, virtual=virt)
        cmds.append(Command(f"MSIC-EI tau_a={c.tau_a:.3f} s", c.profile, c.T, c.tau_a, c.m))
    return cmds
