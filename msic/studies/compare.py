"""Every command side by side: the comparison of the paper's section 4.3, and more.

Rows: one per comparator of :data:`msic.studies.comparators.COMPARATORS` (TORB,
the shapers, MMZV, TOZV, the S-curve, MSIC and the optimal digital command),
all rest-to-rest over ``distance`` (d, m) at the same ``a_max`` (m/s^2) and
``v_max`` (the cruise velocity v_f, m/s), for the modelled modes ``freqs``
(w_i, rad/s) and ``zetas``, built as :class:`~msic.core.profile.Profile` so
residuals and the simulator are shared.

Vocabulary of a row:

- ``T``: move time; ``T_sampled``: its length played back at ``rate`` (whole
  ticks); ``penalty``: ``T / T_TORB - 1``; ``tau_a``: the acceleration stage's
  length (``T - d / v_max`` for a command without one);
- ``zero_vibration``: the command is designed to leave every modelled mode at
  rest (EI, TORB and the S-curve are not);
- ``zero_vibration_sampled``: it does so as the drive plays it, at ``rate``:
  every ``residual_sampled`` is at most ``RESIDUAL_LIMIT`` (1e-9).  A
  continuous design whose switching instants fall between ticks does not (its
  playback moves them by up to a tick: residuals of ~1e-6 at 1 kHz); the
  commands designed on the grid (``@rate``, ``optimal*``) do.  The optimal
  digital command is the shortest of these by construction (:mod:`msic.grid.optimal`);
- ``residual``: per modelled mode at the end of the move, normalized
  (amplitude w / v_max, :mod:`msic.core.modal`; 1 = an unshaped velocity step);
  ``residual_sampled``: the same after playback at ``rate``
  (:func:`msic.grid.playback.sampled_profile`);
- ``theta_rms``, ``eta_rms``, ``eta_peak``, ``residual_eta``: on the simulator
  (:mod:`msic.plant.model.merit`, the played-back command, every plant mode including
  those not designed for), when a plant is given; ``eta_peak_move``,
  ``theta_peak_move``: the largest |eta| and |theta| at the drive's ticks during the
  move (what spills and what swings into things; the optimal-spill row bounds them);
- ``wall_residual_all_modes_m``, ``swing_residual_all_modes_rad``: the largest |eta| and
  |theta| the free response after the move reaches on *every* mode of the crane model
  (``all_modes`` of them: swing and all its sloshing modes, designed for or not;
  :mod:`msic.plant.model.wall`), the command as played at ``rate``: the figures every row is
  judged on, against the firmware shapers' rows (:func:`beats_firmware`);
  ``wall_peak_all_modes_m``, ``swing_peak_all_modes_rad``: the peaks during the move on
  the same modes (the same ticks as ``eta_peak_move``, ``theta_peak_move``);
- ``shaper_freq_rad_s``: the frequency a firmware shaper row was tuned to (its best
  single frequency for the load, :func:`msic.studies.comparators.firmware_frequency`);
- ``n_switches``, ``min_interval``: instants where the acceleration jumps (for
  the S-curve and optimal-jerk, where the jerk changes) and the shortest gap between them;
- ``insensitive``: per modelled mode, the 5 % insensitive range (lo, hi) of
  the acceleration stage, relative to an unshaped step to the stage's end
  velocity (section 4.4; None without a separate stage);
- ``design_time_s``: wall time of the design alone.

A comparator that fails (no TOZV solution, an LP past its time limit, a
distance too short to cruise) gives a row with ``error`` set and no numbers:
it is reported, never replaced by a wrong command.  Pure: no I/O.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from msic.baselines.shapers import merge_events
from msic.baselines.torb import torb
from msic.core.fastest import check_limits
from msic.core.modal import RESIDUAL_LIMIT, normalized_residual
from msic.core.profile import Profile
from msic.core.robust import insensitive_range
from msic.errors import MsicError
from msic.grid.playback import sampled_profile
from msic.studies.comparators import COMPARATORS, FIRMWARE_ROWS, SWITCH_TOL, Built, CompareSpec
from msic.studies.comparators import spec_band as spec_band
from msic.types import FloatArray

__all__ = ["CompareRow", "Comparison", "beats_firmware", "compact", "compare", "measure",
           "spec_band", "switching"]


@dataclass(frozen=True)
class CompareRow:
    """One command's figures (module docstring); ``error`` set if it could not be built."""

    name: str
    zero_vibration: bool
    zero_vibration_sampled: bool | None = None
    T: float | None = None
    T_sampled: float | None = None
    penalty: float | None = None
    tau_a: float | None = None
    a_peak: float | None = None
    t_at_a_max: float | None = None
    """Seconds of the move spent at |a| >= 0.999 a_max."""
    v_peak: float | None = None
    residual: list[float] | None = None
    residual_sampled: list[float] | None = None
    theta_rms: float | None = None
    eta_rms: float | None = None
    eta_peak: float | None = None
    residual_eta: float | None = None
    eta_peak_move: float | None = None
    """Largest |eta| at the ticks of the move (0..T at ``rate``), every plant mode, m."""
    theta_peak_move: float | None = None
    """Largest |theta| at the ticks of the move, every plant mode, rad."""
    wall_residual_all_modes_m: float | None = None
    """Largest |eta| after the move, every mode of the crane model (module docstring), m."""
    swing_residual_all_modes_rad: float | None = None
    wall_peak_all_modes_m: float | None = None
    swing_peak_all_modes_rad: float | None = None
    all_modes: int | None = None
    """How many modes the ``*_all_modes`` figures are on."""
    shaper_freq_rad_s: float | None = None
    n_switches: int | None = None
    min_interval: float | None = None
    insensitive: list[tuple[float, float]] | None = None
    design_time_s: float | None = None
    note: str = ""
    error: str | None = None
    profile: Profile | None = field(default=None, repr=False, compare=False)
    played: Profile | None = field(default=None, repr=False, compare=False)

    @property
    def ok(self) -> bool:
        return self.error is None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: every field but the profiles."""
        d = asdict(self)
        d.pop("profile")
        d.pop("played")
        if d["insensitive"] is not None:
            d["insensitive"] = [list(p) for p in d["insensitive"]]
        return d


@dataclass(frozen=True)
class Comparison:
    spec: CompareSpec
    rows: tuple[CompareRow, ...]
    T_torb: float

    def row(self, name: str) -> CompareRow:
        for r in self.rows:
            if r.name == name:
                return r
        raise KeyError(name)


# ------------------------------------------------------------------ measuring a row

def compact(profile: Profile) -> Profile:
    """The same acceleration with equal neighbouring intervals merged (fewer jumps).

    Parameters
    ----------
    profile : Profile

    Returns
    -------
    Profile
    """
    a = profile.a
    keep = np.concatenate(([True], np.abs(np.diff(a)) > 0))
    idx = np.flatnonzero(keep)
    return Profile(np.append(profile.t[idx], profile.t[-1]), a[idx], profile.v0, profile.x0)


def switching(profile: Profile, a_max: float) -> FloatArray:
    """Instants where the acceleration jumps by more than SWITCH_TOL a_max.

    Jumps closer together than 1e-9 s (e.g. an empty cruise) count as one instant.

    Parameters
    ----------
    profile : Profile
    a_max : float
        Acceleration limit, m/s^2.

    Returns
    -------
    ndarray
        Instants, s.
    """
    t, c = profile.jumps()
    t, c = merge_events(t, c, 1e-9)
    return t[np.abs(c) > SWITCH_TOL * a_max]


def measure(name: str, b: Built, spec: CompareSpec, T_torb: float, design_time: float,
            record_t_end: float) -> CompareRow:
    """All figures of one built command (module docstring).

    Parameters
    ----------
    name : str
        The comparator's name.
    b : Built
    spec : CompareSpec
    T_torb : float
        TORB's move time, s.
    design_time : float
        Wall time of the build, s.
    record_t_end : float
        Simulated record, s.

    Returns
    -------
    CompareRow
    """
    w, z = spec.w, spec.z
    prof = b.profile
    played = sampled_profile(prof, spec.rate)
    sw = np.unique(switching(prof, spec.a_max) if b.switch_times is None else b.switch_times)
    gaps = np.diff(sw)
    at_max = np.abs(prof.a) >= (1 - 1e-3) * spec.a_max
    ins = None
    if b.stage is not None:
        st = compact(b.stage)
        # relative to an unshaped step to the stage's own end velocity (section 4.4)
        ins = [(r.lo, r.hi) for r in (insensitive_range(st, float(wi), spec.tol, float(zi))
                                      for wi, zi in zip(w, z, strict=True))]
    kw: dict[str, Any] = {}
    if spec.model is not None:
        from msic.plant.model.merit import merit_of
        from msic.plant.model.simulate import record_times, simulate
        from msic.plant.model.wall import wall_figures

        resp = simulate(spec.model, played, record_times(record_t_end))
        m = merit_of(spec.model, played, resp)
        wf = wall_figures(spec.model, played, spec.rate)
        kw = {"theta_rms": m.theta_rms, "eta_rms": m.eta_rms, "eta_peak": m.eta_peak,
              "residual_eta": m.residual_eta, "eta_peak_move": wf.wall_peak,
              "theta_peak_move": wf.swing_peak, "wall_residual_all_modes_m": wf.wall_residual,
              "swing_residual_all_modes_rad": wf.swing_residual,
              "wall_peak_all_modes_m": wf.wall_peak, "swing_peak_all_modes_rad": wf.swing_peak,
              "all_modes": wf.n_modes}
    v_peak = float(np.max(np.abs(prof.velocity(prof.t))))
    note = b.note
    if v_peak > spec.v_max * (1 + 1e-9):
        note += f"{'; ' if note else ''}passes v_max: peak {v_peak:.6g} m/s"
    res_sampled = normalized_residual(played, w, z, spec.v_max)
    return CompareRow(
        name=name, zero_vibration=COMPARATORS[name].zero_vibration,
        zero_vibration_sampled=bool(np.max(res_sampled) <= RESIDUAL_LIMIT), T=float(b.T),
        T_sampled=played.duration, penalty=float(b.T / T_torb - 1.0),
        tau_a=None if b.tau_a is None else float(b.tau_a), a_peak=prof.a_peak,
        t_at_a_max=float(np.sum(np.diff(prof.t)[at_max])), v_peak=v_peak,
        residual=normalized_residual(prof, w, z, spec.v_max).tolist(),
        residual_sampled=res_sampled.tolist(),
        n_switches=int(sw.size),
        min_interval=float(gaps.min()) if gaps.size else None,
        insensitive=ins, design_time_s=design_time, note=note, shaper_freq_rad_s=b.shaper_freq,
        profile=prof, played=played, **kw)


def beats_firmware(cmp: Comparison) -> tuple[str, ...]:
    """The rows shorter than every firmware shaper row and stiller at the wall than each.

    Judged on T and ``wall_residual_all_modes_m`` (every mode of the crane model); a row
    must beat every built firmware row on both.

    Parameters
    ----------
    cmp : Comparison

    Returns
    -------
    tuple of str
        Row names in report order (empty without firmware rows or a crane model).
    """
    fw = [r for r in cmp.rows if r.name in FIRMWARE_ROWS and r.ok]
    if not fw or any(r.wall_residual_all_modes_m is None for r in fw):
        return ()
    t_min = min(r.T for r in fw if r.T is not None)
    wall_min = min(r.wall_residual_all_modes_m for r in fw if r.wall_residual_all_modes_m
                   is not None)
    return tuple(r.name for r in cmp.rows
                 if r.ok and r.name not in FIRMWARE_ROWS and r.T is not None and r.T < t_min
                 and r.wall_residual_all_modes_m is not None
                 and r.wall_residual_all_modes_m < wall_min)


def compare(spec: CompareSpec, progress: Callable[[str], None] | None = None) -> Comparison:
    """Build and measure every wanted row (failures become rows with ``error``).

    Parameters
    ----------
    spec : CompareSpec
    progress : callable, optional
        Called with each row's name before it is built.

    Returns
    -------
    Comparison

    Raises
    ------
    MsicError
        Limits out of range (a comparator's own failure is its row's ``error``).
    """
    check_limits(spec.a_max, spec.v_max)
    T_torb = torb(spec.a_max, spec.v_max, spec.distance).T
    built: list[tuple[str, Built | None, float, str | None]] = []
    for name in spec.wanted():
        if progress is not None:
            progress(name)
        t0 = time.perf_counter()
        try:
            b: Built | None = COMPARATORS[name].build(spec)
            err = None
        except MsicError as exc:
            b, err = None, str(exc)
        built.append((name, b, time.perf_counter() - t0, err))
    longest = max([b.T for _, b, _, _ in built if b is not None] + [0.0])
    t_end = max(spec.record_t_end, longest + 2.0)
    rows = []
    for name, b, dt, err in built:
        if b is None:
            # a row not built claims nothing, zero vibration included
            rows.append(CompareRow(name, False, design_time_s=dt, error=err))
        else:
            rows.append(measure(name, b, spec, T_torb, dt, t_end))
    return Comparison(spec, tuple(rows), T_torb)
