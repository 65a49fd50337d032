"""The design's figures as one plain dict: what ``msic design --json`` prints."""

from __future__ import annotations

from typing import Any

import numpy as np

from msic.baselines.torb import torb
from msic.core.move import Move
from msic.core.robust import insensitive_range

__all__ = ["design_summary"]


def design_summary(move: Move, robust: str, a_max: float, tol: float = 0.05) -> dict[str, Any]:
    """Keys ``tau_a``, ``T``, ``s_a``, ``v_cruise``, ``steps``, ``residual`` are a contract.

    ``residual`` is per physical mode at the end of the move, normalized by the
    residual of an unshaped velocity step (amplitude * w / v_cruise, see msic.core.modal).
    ``residual_q``/``residual_qdot`` and Eq. 11's ``amp_eq11`` are per unit
    participation factor (p_i = 1), in m and m/s.

    Parameters
    ----------
    move : Move
    robust : str
        The robust variant's name.
    a_max : float
        Acceleration limit, m/s^2.
    tol : float
        Tolerance of the insensitive ranges.

    Returns
    -------
    dict
    """
    st = move.stage
    dm = st.modes
    w, z = dm.freqs[: dm.n_modes], dm.zetas[: dm.n_modes]
    end = move.state_after(w, z, "move")
    acc = move.state_after(w, z, "accel")
    base = torb(a_max, move.v_max, move.distance)
    ranges = [insensitive_range(st.profile, float(wi), tol, float(zi))
              for wi, zi in zip(w, z, strict=True)]
    return {
        "tau_a": st.tau_a,
        "T": move.T,
        "s_a": st.s_a,
        "v_cruise": move.v_cruise,
        "steps": [{"t": float(t), "a": float(a)} for t, a in zip(st.step_times, st.amplitudes,
                                                                    strict=True)],
        "residual": (end.amplitude * w / move.v_cruise).tolist(),
        "residual_accel_stage": (acc.amplitude * w / move.v_cruise).tolist(),
        "residual_amplitude": end.amplitude.tolist(),
        "residual_q": end.q.tolist(),
        "residual_qdot": end.qdot.tolist(),
        "amp_eq11": float(np.sum(end.amplitude)),
        "amp_eq11_accel_stage": float(np.sum(acc.amplitude)),
        "freqs": w.tolist(),
        "zeta": z.tolist(),
        "virtual_freqs": dm.freqs[dm.n_modes:].tolist(),
        "zvd_freqs": dm.freqs[dm.zvd].tolist(),
        "robust": robust,
        "m": st.m,
        "dtau": st.dtau,
        "tau_c": move.tau_c,
        "s_d": move.s_d,
        "distance": move.distance,
        "a_max": a_max,
        "v_max": move.v_max,
        "a_peak": st.a_peak,
        "v_peak": float(np.max(np.abs(move.profile.v_edges))),
        "binding_step": st.binding_step,
        "limited_by": move.limited_by,
        "cond": st.cond,
        "T_torb": base.T,
        "time_penalty": move.T / base.T - 1.0,
        "insensitive_range": [{"tol": r.tol, "lo": r.lo, "hi": r.hi,
                               "lo_bounded": r.lo_bounded, "hi_bounded": r.hi_bounded}
                              for r in ranges],
        "end_position": move.profile.x_end,
        "end_velocity": float(np.float64(move.profile.v_end)),
    }
