"""The calibration's design step: a record in, the modes, the design and the table out.

Run in the design worker (:mod:`msic_hil.calibrate.worker`) so that the stream's
process never holds the interpreter for it: identify the free response
(:func:`msic.plant.identification.identify.identify`), find an external log's clock
(:func:`msic.plant.identification.clock_align.align_clock`), refine the modes with the axis'
history known (:func:`msic.plant.identification.modal_input_fit.refine_identification`), keep
those worth designing for, choose the robust variant that covers their
uncertainty (:func:`msic.studies.calibration.choose_design`) and generate the
table (``msic_codegen.design.service``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from msic.studies.calibration import design_for_modes
from msic.studies.excitation import excitation
from msic_hil.calibrate.result import CalibrateOptions

if TYPE_CHECKING:
    from msic.plant.identification.identify import Identification

__all__ = ["LOG_FIT_MAX", "MIN_CONTRAST", "design_from_record", "warm_up"]


def design_from_record(t: np.ndarray, y: np.ndarray, o: CalibrateOptions,
                       span: tuple[np.ndarray, np.ndarray, Any] | None = None,
                       delay_range: tuple[float, float] | None = None,
                       noise_gain: float = 1.0) -> tuple[Any, ...]:
    """Identify, choose and generate from a record (a worker process runs it).

    Parameters
    ----------
    t : ndarray
        Sample times of the free response, s.
    y : ndarray
        Its signals, (S, n), named ``o.signals``.
    o : CalibrateOptions
    span : (ndarray, ndarray, Profile) or None
        The whole record from rest (times on the axis' clock, signals) and the axis'
        history: the free-response modes are refined on it with the input known
        (:func:`msic.plant.identification.modal_input_fit.refine_identification`).
    delay_range : (float, float), optional
        The span's times are a log's own clock: its time of the history's t = 0 lies in
        these bounds, found first (:func:`msic.plant.identification.clock_align.align_clock`), then
        refined with the modes.
    noise_gain : float
        What putting the free response on a uniform grid did to white noise: the free fit's
        residual over it is the record's noise (the refined fit's, on the raw samples, is
        held to that).

    Returns
    -------
    (Identification, ndarray, DesignChoice, str, dict, bool, tuple or None, ndarray)
        The modes, the indices designed for, the choice, the header's text and summary,
        whether the output-error fit refined the modes, with ``delay_range`` the delay,
        its standard error (None if the refined fit was not taken), the alignment's
        contrast, the log clock's rate error and its standard error; and each signal's
        predicted reduction
        (:func:`msic.studies.calibration.design_for_modes`).

    Raises
    ------
    MsicError
        A record the identification refuses, modes no design serves, or a log whose
        clock the data do not pin down.
    """
    from msic.plant.identification.identify import U90, identify, make_record
    from msic_codegen.design.service import generate
    from msic_codegen.spec.table_spec import TableSpec

    record = make_record(t, y, o.signals)
    # fmax as asked (the command bounds it by the rate's Nyquist; a log slower than the
    # drive is refused by the identification, never clamped quietly)
    ident = identify(record, fmin=o.fmin, fmax=o.fmax)
    if noise_gain != 1.0:
        from dataclasses import replace

        ident = replace(ident, residual_rms=ident.residual_rms / noise_gain)
    refined, clock = False, None
    if span is not None:
        from msic.plant.identification.modal_input_fit import refine_identification

        delay = None
        if delay_range is not None:
            delay, contrast = _align(ident, span, delay_range)
        ident, refined, fit = refine_identification(ident, *span, delay=delay,
                                                    clock_rate=delay is not None)
        if delay is not None:
            # the clock from the joint fit even where its modes are not taken (a residual a
            # little over ACCEPT is the weak modes the move excites, not a wrong clock)
            _check_log_fit(ident, fit, span[1])
            clock = (fit.delay, fit.delay_std, contrast, fit.rate, fit.rate_std)
    z_all = np.clip(ident.zetas, 0.0, 0.99)        # an undamped mode fits zeta ~ +-1e-9
    u_all = U90 * ident.freqs_std / ident.freqs
    u_all = np.where(np.isfinite(u_all), u_all, 0.5)   # no estimate: assume it poorly known
    keep, choice, predicted = design_for_modes(
        ident.amplitudes, ident.freqs, z_all, u_all,
        excitation(o.excitation, o.a_max, o.v_max, o.distance, o.rate), o.a_max, o.v_max,
        o.distance, o.tol, o.robust, o.min_share, o.max_modes, ident.residual_rms)
    w, z = ident.freqs[keep], z_all[keep]
    gen = generate(TableSpec(rate=int(o.rate), freqs=tuple(w), zetas=tuple(z),
                             a_max=o.a_max, v_max=o.v_max, distance=o.distance,
                             robust=choice.robust, band=choice.band,
                             counts_per_m=o.counts_per_m))
    return ident, keep, choice, gen.text, gen.summary.to_json(), refined, clock, predicted


MIN_CONTRAST = 4.0
"""A log's alignment is refused where the residual's median over the delays tried is less
than this times its minimum: the data do not say where the move was."""


LOG_FIT_MAX = 2.0
"""A log whose residual at the delay found is more than this times its noise is not this
session's (a wrong log leaves the whole response; the weak modes a move excites, unmodelled,
leave 1.0-1.3x: seen)."""


def _check_log_fit(ident: Identification, fit: Any, y: np.ndarray) -> None:
    """A log the response to the session's moves does not explain (to :data:`LOG_FIT_MAX`
    times its noise, or 1 % of its rms for an exact one) is not this session's: refused."""
    from msic.errors import DesignError

    floor = 0.01 * np.sqrt(np.mean((y - y.mean(axis=1, keepdims=True)) ** 2, axis=1))
    worst = fit.residual_rms / np.maximum(ident.residual_rms, floor)
    if not np.all(worst <= LOG_FIT_MAX):
        raise DesignError("csv", f"residual {np.max(worst):.3g}x the noise at the best delay",
                          f"a log the response to this session's moves explains (within "
                          f"{LOG_FIT_MAX:g}x its noise)", "check that the log is of this load "
                          "and this session, and that the drive follows its targets")


def _align(ident: Identification, span: tuple[np.ndarray, np.ndarray, Any],
           delay_range: tuple[float, float]) -> tuple[float, float]:
    """The log's delay and the alignment's contrast; a log that does not pin it is refused."""
    from msic.errors import DesignError
    from msic.plant.identification.clock_align import align_clock

    al = align_clock(*span, ident.freqs, ident.zetas, *delay_range, ident.residual_rms)
    if al.contrast < MIN_CONTRAST:
        raise DesignError("csv", f"alignment contrast {al.contrast:.3g}",
                          f"a log whose response pins the move's start (contrast >= "
                          f"{MIN_CONTRAST:g} over delays {delay_range[0]:.3f}.."
                          f"{delay_range[1]:.3f} s after the log's first sample)",
                          "check that the log is of this load and this session")
    return al.delay, al.contrast


def warm_up() -> None:
    """One design from a synthetic record: every lazy import and first-call cost of the
    design step paid before a stream runs."""
    from msic.core.profile import Profile
    from msic.plant.model.simulate import modal_response

    kick = Profile(np.array([0.0, 0.15, 0.3]), np.array([1.0, -1.0]))
    ts = np.arange(1, 431) / 100.0
    q, _ = modal_response(kick, [4.0, 9.0], [0.02, 0.05], [1.0, 1.0], ts)
    y = (q[0] + 0.5 * q[1])[None, :]
    o = CalibrateOptions(rate=100.0, signals=("theta",), table="")
    design_from_record(ts[30:] - ts[30], y[:, 30:], o, (ts + 5.0, y, kick), (4.9, 5.1))
