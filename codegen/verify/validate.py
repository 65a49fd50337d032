"""The validator: does a drive table do, at its own rate, what was designed?

:func:`validate_table` plays the table (:meth:`DriveTable.playback`, the same
arithmetic as the C routine) and checks, each with its figure and verdict:

- ``crc``: the header's CRC-32 against the table data; ``ticks``: every step
  boundary a whole tick, the tick counts consistent;
- ``nyquist``: every frequency below rate/2 (fewer than 10 samples per period warns);
- ``a_max``: max |a| of the playback; ``v_max``: the cruise velocity;
- ``end_velocity``/``end_position``: exactly 0 and the target count for int32
  tables, to 1e-12 v_max and 1e-9 d for float ones;
- ``residual``: per mode, through the modal model at the table's rate
  (Eq. 3-4 at the end of the move), normalized as amplitude * w / v_cruise
  (fraction of an unshaped velocity step's; 1e-9 allowed for a float table,
  plus the proven bound of the step rounding for an int32 one), next to the
  continuous design's and the other quantization's (``round`` for an exact
  table, ``exact`` for a round one);
- ``time_cost``: ticks over the continuous move (exact: at most ceil(T rate) + m);
- optional: ``freqs`` (other plant frequencies, against ``tol``), ``band``
  (worst residual over a frequency band, against ``tol``), ``plant`` (the crane
  simulator), ``samples`` (per-tick tables equal the playback), ``compile``.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from msic.core.modal import check_modes, modal_state, residual_amplitude
from msic.core.move import Move, plan_move
from msic.core.profile import Profile
from msic.errors import InputError, MsicError
from msic.grid.quantize import quantize_exact, quantize_round
from msic.grid.tick_timing import (
    REL_TOL,
    QuantizedDesign,
    check_nyquist,
    samples_per_period,
    tick_cost_bound,
)
from msic.types import FloatArray
from msic_codegen.spec.bounds import jerk_limit, residual_limit, table_jerk
from msic_codegen.spec.choices import quantize_mode
from msic_codegen.spec.table import DriveTable, build_table
from msic_codegen.verify.report import ValidationReport

__all__ = ["check_band", "validate_table"]


def _residual(profile: Profile, w: FloatArray, z: FloatArray, v: float) -> FloatArray:
    st = modal_state(profile, w, z)
    return st.amplitude * w / v


def _short(values: tuple[int, ...], n: int = 12) -> str:
    """A list for a message: all of it, or its first n and how many there are."""
    shown = ", ".join(map(str, values[:n]))
    return f"[{shown}]" if len(values) <= n else f"[{shown}, ... ({len(values)} in all)]"


def _num(x: float) -> float | None:
    """A float for JSON, None where there is no figure (NaN is not JSON)."""
    return float(x) if np.isfinite(x) else None


def _reference(tab: DriveTable) -> tuple[Move, QuantizedDesign]:
    """The continuous design and the other quantization, from the table's design inputs."""
    dm = tab.design_modes()
    ref = plan_move(dm, tab.a_max, tab.v_max, tab.distance)
    designs: dict[str, Callable[[], QuantizedDesign]] = {
        "round": lambda: quantize_round(ref, tab.rate, tab.a_max),
        "exact": lambda: quantize_exact(dm, tab.rate, tab.a_max, tab.v_max, tab.distance,
                                        reference=ref)}
    return ref, designs[quantize_mode(tab.quantize).alt]()


def validate_table(tab: DriveTable, declared_crc: int, problems: list[str], *,
                   file: str = "", freqs: Any = None, zetas: Any = None,
                   band: tuple[float, float] | None = None, tol: float = 0.05,
                   compile_header: str | Path | None = None,
                   plant: Any = None, bound_modes: str = "all") -> ValidationReport:
    """Every check of the module docstring.

    Parameters
    ----------
    tab : DriveTable
        The table (:func:`msic_codegen.header.reader.parse_header`).
    declared_crc : int
        The CRC the header declares.
    problems : list of str
        The reader's softer problems (CRC, tick counts).
    file : str
        Where the table came from, for the report.
    freqs, zetas : array_like, optional
        Plant frequencies (rad/s) and damping to check besides the design's.
    band : (float, float), optional
        Fractional frequency band lo, hi for the worst residual.
    tol : float
        Residual tolerance for ``freqs`` and ``band``.
    compile_header : str or Path, optional
        Build this header with the C compiler and compare its playback.
    plant : ModalModel, optional
        The crane model (:mod:`msic.plant.model.slosh_model`) to simulate.
    bound_modes : str
        The modes a bounded table's ``ETA_MAX`` / ``THETA_MAX`` hold on, as its header
        records them (:func:`msic_codegen.verify.spill_check.recorded_bound_modes`):
        ``all`` (the wall, every mode of the crane model) or ``designed``.

    Returns
    -------
    ValidationReport
        Every check with its verdict.

    Raises
    ------
    MsicError
        ``freqs`` not usable (InputError) or above Nyquist (DesignError).
    """
    rep = ValidationReport(file)
    crc_problems = [p for p in problems if p.startswith("CRC")]
    rep.add("crc", not crc_problems, f"0x{tab.crc32():08X}", f"0x{declared_crc:08X}",
            crc_problems[0] if crc_problems else "CRC-32 of the table data matches")
    tick_problems = [p for p in problems if not p.startswith("CRC")]
    mode = quantize_mode(tab.quantize)
    whole = all(isinstance(x, int) and x >= 0 for x in tab.step_lengths) and \
        (not mode.equal_steps or (tab.step_ticks > 0))
    rep.add("ticks", whole and not tick_problems,
            f"{tab.m} steps x {tab.step_ticks or _short(tab.step_lengths)} ticks, cruise "
            f"{tab.ticks_cruise}, total {tab.ticks_total}", "whole ticks, consistent",
            "; ".join(tick_problems) or "every step boundary and phase is a whole tick "
            f"at {tab.rate} Hz")

    # frequencies: the design's, and any the user says the plant really has
    w_design = np.asarray(tab.all_freqs, dtype=float)
    extra: FloatArray | None = None
    extra_z: FloatArray | None = None
    if freqs is not None:
        extra, extra_z = check_modes(freqs, zetas)
        check_nyquist(tab.rate, extra, "freqs")
    spp = samples_per_period(tab.rate, w_design)
    if np.any(spp <= 2):
        rep.add("nyquist", False, float(spp.min()), "> 2 samples per period",
                f"a design frequency is above the Nyquist frequency {tab.rate / 2:g} Hz")
    else:
        all_w = w_design if extra is None else np.concatenate((w_design, extra))
        s_all = samples_per_period(tab.rate, all_w)
        sparse = [f"{w:.6g} rad/s ({s:.3g} samples/period)"
                  for w, s in zip(all_w, s_all, strict=True) if s < 10]
        rep.add("nyquist", not sparse, float(s_all.min()), ">= 10 samples per period",
                ("few samples per period: " + ", ".join(sparse)) if sparse else
                f"every frequency below Nyquist ({tab.rate / 2:g} Hz)", warn=True)

    pb = tab.playback()
    a_peak = float(np.max(np.abs(pb.accel)))
    rep.add("a_max", a_peak <= tab.a_max * (1 + REL_TOL), a_peak, tab.a_max,
            "max |a| of the playback, m/s^2")
    rep.add("v_max", tab.v_cruise <= tab.v_max * (1 + REL_TOL), tab.v_cruise, tab.v_max,
            f"cruise velocity, m/s (peak during the move {float(np.max(np.abs(pb.velocity))):.9g})")
    is_int = tab.dtype == "int32"
    if is_int:
        v_end = int(pb.raw_velocity[-1])
        rep.add("end_velocity", v_end == 0, v_end, 0, "1/Q count/tick, exact integer")
        end = int(pb.position_counts[-1])
        rep.add("end_position", end == tab.target_counts, end, tab.target_counts,
                f"counts, exact integer (x2 = {int(pb.raw_position[-1])}, 2 Q P = "
                f"{2 * tab.q_scale * tab.target_counts})")
    else:
        v_end = float(pb.velocity[-1])
        rep.add("end_velocity", abs(v_end) <= 1e-12 * tab.v_max, v_end, 1e-12 * tab.v_max,
                "m/s")
        x_end = float(pb.position[-1])
        rep.add("end_position", abs(x_end - tab.distance) <= 1e-9 * tab.distance, x_end,
                tab.distance, f"m (off by {x_end - tab.distance:.3g} m)")

    # residual per design mode: this table, the continuous design, the other quantization
    prof = pb.profile()
    w = np.asarray(tab.freqs, dtype=float)
    z = np.asarray(tab.zetas, dtype=float)
    r_tab = _residual(prof, w, z, tab.v_cruise)
    alt_name = mode.alt
    try:
        ref, alt = _reference(tab)
    except MsicError as exc:
        # a table whose inputs no longer design (edited frequencies or limits): say so
        rep.add("reference", False, None, None, f"the table's design inputs do not give a "
                f"continuous design to compare with: {exc}")
        ref = alt = None
    if ref is not None and alt is not None:
        alt_tab = build_table(alt)
        r_cont = _residual(ref.profile, w, z, ref.v_cruise)
        r_alt = _residual(alt_tab.playback().profile(), w, z, alt_tab.v_cruise)
    else:
        r_cont = r_alt = np.full_like(w, np.nan)
    lim = residual_limit(tab)
    for i in range(w.size):
        row = {"w": float(w[i]), "zeta": float(z[i]), "table": float(r_tab[i]),
               "continuous": _num(r_cont[i]), alt_name: _num(r_alt[i]),
               "table_abs_m": float(r_tab[i] * tab.v_cruise / w[i]), "limit": lim,
               "verdict": "pass" if r_tab[i] <= lim else "fail"}
        rep.residuals.append(row)
        rep.add(f"residual[{w[i]:.6g}]", bool(r_tab[i] <= lim), float(r_tab[i]), lim,
                f"amplitude*w/v_cruise; continuous {r_cont[i]:.3e}, {alt_name} "
                f"{r_alt[i]:.3e}")
    if ref is None or alt is None:
        _optional_checks(rep, tab, prof, None, None, freqs_extra=(extra, extra_z), band=None,
                         tol=tol, plant=plant, compile_header=compile_header,
                         bound_modes=bound_modes)
        return rep
    cost = tab.ticks_total - ref.T * tab.rate
    bound = tick_cost_bound(ref.T, tab.rate, tab.m, ref.limited_by)
    # over the bound the table is still exact, only slower than the grid needs: warn
    rep.add("time_cost", tab.ticks_total <= bound if mode.cost_bound else None,
            cost, bound - ref.T * tab.rate,
            f"ticks over the continuous move (T = {ref.T:.9g} s, tau_a = {ref.tau_a:.9g} s, "
            f"limited by {ref.limited_by}); {tab.ticks_total} ticks, bound ceil(T rate) + "
            f"{'m' if ref.limited_by == 'v_max' else '2m'} = {bound}"
            + ("" if tab.ticks_total <= bound else
               " (over it: the |A_k| <= a_max window at the continuous tau_a is narrower than "
               "the tick grid allows; the table is still exact, only slower)"), warn=True)
    if mode.shortest and tab.j_max <= 0 and tab.eta_max + tab.theta_max <= 0:
        # the LP's optimum is over every command on this grid, the tick-exact MSIC included
        rep.add("optimal", tab.ticks_total <= alt.ticks_total, tab.ticks_total, alt.ticks_total,
                f"ticks; the tick-exact MSIC of the same inputs takes {alt.ticks_total}")
    if tab.j_max > 0:
        # from rest, through the cruise, back to rest: the jumps into and out of every phase
        jerk = table_jerk(tab)
        rep.add("j_max", jerk <= jerk_limit(tab), jerk, jerk_limit(tab),
                "largest |a_(j+1) - a_j| * rate of the playback, m/s^3 (an MSIC's steps jump, "
                f"so it is not compared with the tick-exact MSIC's {alt.ticks_total} ticks)")
    rep.design = {"rate": tab.rate, "quantize": tab.quantize, "type": tab.dtype,
                  "units": tab.units, "T": tab.T, "tau_a": tab.tau_a,
                  "T_continuous": ref.T, "tau_a_continuous": ref.tau_a,
                  "T_" + alt_name: alt.T, "cost_ticks": cost}

    _optional_checks(rep, tab, prof, ref, alt_tab, freqs_extra=(extra, extra_z), band=band,
                     tol=tol, plant=plant, compile_header=compile_header,
                         bound_modes=bound_modes)
    return rep


def _optional_checks(rep: ValidationReport, tab: DriveTable, prof: Profile, ref: Move | None,
                     alt_tab: DriveTable | None, *, freqs_extra: tuple[Any, Any],
                     band: tuple[float, float] | None, tol: float, plant: Any,
                     compile_header: str | Path | None, bound_modes: str = "all") -> None:
    extra, extra_z = freqs_extra
    is_int = tab.dtype == "int32"
    if extra is not None and extra_z is not None:
        rx = _residual(prof, extra, extra_z, tab.v_cruise)
        rc = (_residual(ref.profile, extra, extra_z, ref.v_cruise) if ref is not None
              else np.full_like(rx, np.nan))
        for i in range(extra.size):
            rep.add(f"freqs[{extra[i]:.6g}]", bool(rx[i] <= tol), float(rx[i]), tol,
                    f"residual at a plant frequency the table was not designed for; "
                    f"continuous {rc[i]:.3e}")
    if band is not None and ref is not None and alt_tab is not None:
        _band_checks(rep, tab, prof, ref, alt_tab, band, tol)
    if plant is not None:
        _plant_check(rep, tab, prof, plant)
    if tab.eta_max > 0 or tab.theta_max > 0:
        from msic_codegen.verify.spill_check import spill_checks
        spill_checks(rep, tab, prof, bound_modes)
    if tab.samples is not None:
        _samples_check(rep, tab)
    if tab.stages is not None:
        from msic_codegen.verify.planner_check import planner_checks

        planner_checks(rep, tab)
    if compile_header is not None:
        from msic_codegen.verify.compile import compile_check

        res = compile_check(compile_header, tab)
        what = ("int32: exact" if is_int else "float: bitwise" if res.steps_identical else
                f"float, largest difference {res.max_diff:.3g}")
        rep.add("compile", res.ok, res.ticks_compared, tab.ticks_total + 1,
                res.reason or "; ".join(res.notes) or f"C playback identical to the Python "
                f"playback tick for tick ({what}; {' '.join(res.command[:9])})")
        if res.planner is not None:
            rep.design.setdefault("planner", {})["compile"] = res.planner


def _band_checks(rep: ValidationReport, tab: DriveTable, prof: Profile, ref: Move,
                 alt_tab: DriveTable, band: tuple[float, float], tol: float) -> None:
    from msic.core.robust import sensitivity_curve

    lo, hi = band
    ratios = np.unique(np.concatenate((np.linspace(1 + lo, 1 + hi, 401), [1.0])))
    w = np.asarray(tab.freqs, dtype=float)
    z = np.asarray(tab.zetas, dtype=float)
    worst = sensitivity_curve(prof, w, ratios, z, tab.v_cruise).residual.max(axis=1)
    cont = sensitivity_curve(ref.profile, w, ratios, z, ref.v_cruise).residual.max(axis=1)
    alt = sensitivity_curve(alt_tab.playback().profile(), w, ratios, z,
                            alt_tab.v_cruise).residual.max(axis=1)
    for i in range(w.size):
        rep.add(f"band[{w[i]:.6g}]", bool(worst[i] <= tol), float(worst[i]), tol,
                f"worst residual for w in [{1 + lo:.3g}, {1 + hi:.3g}] x {w[i]:.6g} rad/s; "
                f"continuous {cont[i]:.3e}, {alt_tab.quantize} {alt[i]:.3e}")
        rep.residuals[i]["band_worst"] = float(worst[i])


def _plant_check(rep: ValidationReport, tab: DriveTable, prof: Profile, model: Any) -> None:
    """The crane simulator's modes (with their participation), after the move."""
    from msic.plant.model.simulate import modal_response

    w, z, p = model.freqs, model.zetas, model.p
    t_end = float(prof.t[-1])
    q, qd = modal_response(prof, w, z, p, [t_end])
    st_amp = residual_amplitude(q[:, 0], qd[:, 0], w, z)
    norm = st_amp * w / (np.abs(p) * tab.v_cruise)
    theta = float(np.sum(np.abs(model.theta) * st_amp))
    eta = float(np.sum(np.abs(model.eta_rel) * st_amp))
    rep.add("plant", None, [float(x) for x in norm], None,
            "crane simulator modes " + ", ".join(f"{x:.4g}" for x in w) + " rad/s: residual "
            "per mode (amplitude*w/(|p| v_cruise)); after the move swing <= "
            f"{np.degrees(theta):.3g} deg, wave <= {1e3 * eta:.3g} mm")


def _samples_check(rep: ValidationReport, tab: DriveTable) -> None:
    s = tab.samples
    assert s is not None
    pb = tab.playback()
    if tab.dtype == "int32":
        pos_ok = bool(np.array_equal(s.pos, pb.position_counts))
        vel = pb.raw_velocity.astype(float) * (tab.rate / tab.q_scale) * s.vel_div
        acc = pb.raw_accel.astype(float) * (tab.rate**2 / tab.q_scale) * s.acc_div
        ff = max(float(np.max(np.abs(s.vel - vel))), float(np.max(np.abs(s.acc - acc))))
        rep.add("samples", pos_ok and ff <= 0.5 + 1e-6, ff, 0.5,
                "per-tick POS equals the integer playback exactly; VEL/ACC within half an LSB "
                "of it" if pos_ok else "per-tick POS differs from the integer playback")
        return
    d = max(float(np.max(np.abs(s.pos - pb.raw_position))),
            float(np.max(np.abs(s.vel - pb.raw_velocity))),
            float(np.max(np.abs(s.acc - pb.raw_accel))))
    scale = max(float(np.max(np.abs(pb.raw_position))), 1.0)
    rep.add("samples", d <= 1e-12 * scale, d, 1e-12 * scale,
            "per-tick tables against the steps playback (largest difference, table units)")


def check_band(text: str) -> tuple[float, float]:
    """'-0.2,0.3' -> (-0.2, 0.3): fractional frequency variation lo <= 0 <= hi.

    Parameters
    ----------
    text : str
        ``lo,hi``.

    Returns
    -------
    (float, float)
        lo, hi.

    Raises
    ------
    InputError
        Not two numbers with -1 < lo <= 0 <= hi, lo != hi.
    """
    try:
        parts = [float(x) for x in text.replace(" ", "").split(",") if x]
    except ValueError:
        raise InputError("band", text, "two fractions lo,hi, e.g. -0.2,0.3") from None
    if len(parts) != 2 or not (-1 < parts[0] <= 0 <= parts[1]) or parts[0] == parts[1]:
        raise InputError("band", text, "two fractions lo,hi with -1 < lo <= 0 <= hi, "
                          "e.g. -0.2,0.3 for -20 %..+30 %")
    return parts[0], parts[1]
