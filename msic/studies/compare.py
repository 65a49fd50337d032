"""Every command side by side: the comparison of the paper's section 4.3, and more.

Rows (one per command, all rest-to-rest over ``distance`` at the same ``a_max``
and ``v_max``, built as :class:`~msic.core.profile.Profile` so residuals and the
simulator are shared):

- ``TORB``: the unshaped bang-coast-bang (section 4.1);
- ``ZV``, ``ZVD``, ``EI`` shapers (Singer & Seering 1990; Singhose et al. 1994),
  one per modelled mode, convolved (Hyde 1990), applied to TORB
  (:mod:`msic.baselines.shapers`);
- ``MMZV``: the N + 1 impulse shaper of Eq. 9 (:mod:`msic.baselines.mmzv`) on TORB;
- ``TOZV``: the bang-bang stage of Eq. 10 (:mod:`msic.baselines.tozv`);
- ``S-curve``: ruckig, jerk from the first mode (:mod:`msic.baselines.scurve`);
- ``MSIC-ZV``, ``MSIC-ZVD``: the paper's command (Eq. 6-7, 12-13), fastest;
- ``MSIC-ZV@rate``, ``MSIC-ZVD@rate``: the same solved again at a whole number
  of ticks per step (:mod:`msic.grid.quantize`): what ``msic-codegen`` emits;
- ``optimal``: the optimal digital command at ``rate`` (:mod:`msic.grid.optimal`);
- ``optimal-jerk``: the same with the S-curve's jerk limit, ``|a_(j+1) - a_j| <=
  j_max T_s`` (the smooth command that is also at rest, against "smooth it and hope");
- ``optimal-ZVD`` (optional): the same with ZVD rows and a robustness band
  equal to MSIC-ZVD's insensitive ranges, capped at +100 % (so it is at least
  as robust over that band, see the docs);
- ``optimal-whole`` (optional): the whole-move LP.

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
  (:mod:`msic.plant.merit`, the played-back command, every plant mode including
  those not designed for), when a plant is given;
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
from numpy.typing import NDArray

from msic.baselines.shapers import merge_events
from msic.baselines.torb import torb
from msic.core.fastest import check_limits
from msic.core.modal import RESIDUAL_LIMIT, check_modes, normalized_residual
from msic.core.profile import Profile
from msic.core.robust import insensitive_range
from msic.errors import DesignError, MsicError, check_positive
from msic.grid.playback import sampled_profile

FloatArray = NDArray[np.float64]

ROW_NAMES = ("TORB", "ZV", "ZVD", "EI", "MMZV", "TOZV", "S-curve", "MSIC-ZV", "MSIC-ZVD",
             "MSIC-ZV@rate", "MSIC-ZVD@rate", "optimal", "optimal-jerk", "optimal-ZVD",
             "optimal-whole")
SWITCH_TOL = 1e-9
"""Relative size (of a_max) below which an acceleration change is not a switch."""


@dataclass(frozen=True)
class CompareSpec:
    """What to compare: modelled modes, limits, the drive's rate, options."""

    omegas: tuple[float, ...]
    zetas: tuple[float, ...] | None = None
    a_max: float = 1.0
    v_max: float = 0.4
    distance: float = 1.5
    rate: float = 1000.0
    model: Any = None
    """A :class:`msic.plant.slosh_model.ModalModel` to simulate on (None: no theta/eta columns)."""
    v_tol: float = 0.05
    tol: float = 0.05
    """Tolerance of the insensitive ranges."""
    time_limit: float = 60.0
    """Seconds for each optimal command's LP bisection."""
    tozv_starts: int = 48
    mmzv_starts: int = 64
    whole_move: bool = False
    optimal_zvd: bool = False
    record_t_end: float = 8.0
    rows: tuple[str, ...] | None = None
    """Which rows to build (default: all but optimal-ZVD and optimal-whole, which
    ``optimal_zvd`` and ``whole_move`` add: they take seconds to minutes)."""

    def __post_init__(self) -> None:
        w, z = check_modes(self.omegas, self.zetas)
        object.__setattr__(self, "omegas", tuple(float(x) for x in w))
        object.__setattr__(self, "zetas", tuple(float(x) for x in z))
        for name in ("a_max", "v_max", "distance", "rate", "time_limit", "record_t_end"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))
        if self.rows is not None:
            bad = [r for r in self.rows if r not in ROW_NAMES]
            if bad:
                raise DesignError("rows", bad[0], "one of " + ", ".join(ROW_NAMES))

    @property
    def w(self) -> FloatArray:
        return np.array(self.omegas)

    @property
    def z(self) -> FloatArray:
        return np.array(self.zetas)

    def wanted(self) -> tuple[str, ...]:
        if self.rows is not None:
            return self.rows
        extra = {"optimal-ZVD": self.optimal_zvd, "optimal-whole": self.whole_move}
        return tuple(r for r in ROW_NAMES if extra.get(r, True))


@dataclass(frozen=True)
class Built:
    """What a comparator hands back: the whole move and what only it knows."""

    profile: Profile
    T: float
    tau_a: float | None
    zero_vibration: bool
    stage: Profile | None = None
    switch_times: FloatArray | None = None
    note: str = ""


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


# ------------------------------------------------------------------ the comparators

def _torb(spec: CompareSpec) -> Built:
    tb = torb(spec.a_max, spec.v_max, spec.distance)
    return Built(tb.profile, tb.T, tb.tau_a, False,
                 Profile(np.array([0.0, tb.tau_a]), np.array([spec.a_max])))


def _shaper(kind: str) -> Callable[[CompareSpec], Built]:
    def build(spec: CompareSpec) -> Built:
        from msic.baselines.shapers import multimode, shaped_torb

        sh = multimode(kind, spec.w, spec.z, spec.v_tol)
        mv = shaped_torb(sh, spec.a_max, spec.v_max, spec.distance)
        note = f"{sh.n} impulses over {sh.duration:.4f} s"
        if mv.a_base < spec.a_max:
            note += f"; base TORB at {mv.a_base:.4g} m/s^2 (negative impulses)"
        return Built(mv.profile, mv.T, mv.tau_a, kind != "ei", mv.stage, note=note)
    return build


def _mmzv(spec: CompareSpec) -> Built:
    from msic.baselines.mmzv import mmzv
    from msic.baselines.shapers import shaped_torb

    res = mmzv(spec.w, spec.z, starts=spec.mmzv_starts, a_max=spec.a_max, v_max=spec.v_max,
               distance=spec.distance)
    mv = shaped_torb(res.shaper, spec.a_max, spec.v_max, spec.distance)
    return Built(mv.profile, mv.T, mv.tau_a, True, mv.stage,
                 note=f"{res.shaper.n} impulses over {res.shaper.duration:.4f} s; "
                      f"{res.solutions}/{res.starts} starts converged")


def _tozv(spec: CompareSpec) -> Built:
    from msic.baselines.tozv import tozv_move
    from msic.grid.optimal import OptimalOptions, optimal_stage

    seed = None
    try:                     # the optimal digital stage's sign pattern as one more start
        seed = optimal_stage(spec.w, spec.a_max, spec.v_max, spec.rate, spec.z,
                             OptimalOptions(time_limit=spec.time_limit)).profile
    except MsicError:
        pass
    mv = tozv_move(spec.w, spec.a_max, spec.v_max, spec.distance, spec.z,
                   starts=spec.tozv_starts, seed_profile=seed)
    st = mv.stage
    note = (f"{st.m} intervals; {st.solutions}/{st.starts} starts solved Eq. 10"
            + ("; shortest from the start seeded by the optimal stage" if st.seeded else ""))
    return Built(mv.profile, mv.T, mv.tau_a, True, st.profile, note=note)


def _scurve(spec: CompareSpec) -> Built:
    from msic.baselines.scurve import jerk_from_first_mode, scurve

    j = jerk_from_first_mode(spec.a_max, float(spec.w.min()))
    sc = scurve(spec.a_max, spec.v_max, spec.distance, j)
    return Built(sc.profile, sc.T, sc.T - spec.distance / sc.v_peak, False,
                 switch_times=sc.switch_times,
                 note=f"j_max = {j:.4g} m/s^3; ruckig, sampled at {sc.fine_rate:g} Hz")


def _msic(zvd: bool) -> Callable[[CompareSpec], Built]:
    def build(spec: CompareSpec) -> Built:
        from msic.core.move import plan_move

        mv = plan_move(spec.w, spec.a_max, spec.v_max, spec.distance, spec.z,
                       zvd_modes="all" if zvd else None)
        return Built(mv.profile, mv.T, mv.tau_a, True, mv.stage.profile,
                     note=f"{mv.stage.m} steps" + (f"; cruise limited by {mv.limited_by}"
                                                   if mv.limited_by != "v_max" else ""))
    return build


def _msic_at_rate(zvd: bool) -> Callable[[CompareSpec], Built]:
    def build(spec: CompareSpec) -> Built:
        from msic.core.design import design_modes
        from msic.grid.quantize import quantize_exact

        dm = design_modes(spec.w, spec.z, zvd_modes="all" if zvd else None)
        qd = quantize_exact(dm, spec.rate, spec.a_max, spec.v_max, spec.distance)
        stage = Profile(qd.profile.t[:qd.m + 1], qd.amplitudes)
        note = (f"{qd.m} steps of {qd.step_ticks} ticks; {qd.cost_ticks:+.1f} ticks on the "
                f"continuous MSIC" + (f"; cruise limited by {qd.limited_by}"
                                      if qd.limited_by != "v_max" else ""))
        return Built(qd.profile, qd.T, qd.tau_a, True, stage, note=note)
    return build


def _optimal(variant: str) -> Callable[[CompareSpec], Built]:
    def build(spec: CompareSpec) -> Built:
        from msic.grid.optimal import OptimalOptions, optimal_move

        opts = OptimalOptions(time_limit=spec.time_limit)
        note = ""
        if variant == "jerk":
            from msic.baselines.scurve import jerk_from_first_mode

            j = jerk_from_first_mode(spec.a_max, float(spec.w.min()))
            opts = OptimalOptions(j_max=j, time_limit=spec.time_limit)
            note = f"j_max = {j:.4g} m/s^3 (the S-curve's); "
        if variant == "zvd":
            band = spec_band(spec)
            opts = OptimalOptions(zvd=True, band=band, band_tol=spec.tol,
                                  time_limit=spec.time_limit)
            capped = any(hi >= BAND_CAP for _, hi in band)
            note = ("ZVD rows + band = MSIC-ZVD's insensitive ranges"
                    + (f" (capped at +{100 * BAND_CAP:g} %)" if capped else "") + "; ")
        mv = optimal_move(spec.w, spec.a_max, spec.v_max, spec.distance, spec.rate, spec.z,
                          opts, whole=variant == "whole")
        stage = None if mv.stage is None else mv.stage.profile
        note += f"{mv.lp_solves} LPs, the last at {spec.rate:g} Hz"
        switches = None
        if variant == "jerk":
            # like the S-curve's: where the jerk (the per-tick change of a) changes
            jerk = np.diff(np.concatenate(([0.0], mv.a, [0.0])))
            ticks = np.flatnonzero(np.abs(np.diff(np.concatenate(([0.0], jerk))))
                                   > SWITCH_TOL * spec.a_max)
            switches = ticks / spec.rate
        return Built(mv.profile, mv.T, mv.tau_a, True, stage, switch_times=switches, note=note)
    return build


BAND_CAP = 1.0
"""The optimal-ZVD row's band stops at +100 % (MSIC-ZVD's range can reach the scan's +400 %)."""


def spec_band(spec: CompareSpec) -> tuple[tuple[float, float], ...]:
    """MSIC-ZVD's insensitive range per mode, capped at +BAND_CAP: the optimal-ZVD row's band."""
    from msic.core.move import plan_move

    mv = plan_move(spec.w, spec.a_max, spec.v_max, spec.distance, spec.z, zvd_modes="all")
    out = []
    for w, z in zip(spec.w, spec.z, strict=True):
        r = insensitive_range(mv.stage.profile, float(w), spec.tol, float(z))
        out.append((r.lo, min(r.hi, BAND_CAP)))
    return tuple(out)


BUILDERS: dict[str, Callable[[CompareSpec], Built]] = {
    "TORB": _torb, "ZV": _shaper("zv"), "ZVD": _shaper("zvd"), "EI": _shaper("ei"),
    "MMZV": _mmzv, "TOZV": _tozv, "S-curve": _scurve, "MSIC-ZV": _msic(False),
    "MSIC-ZVD": _msic(True), "MSIC-ZV@rate": _msic_at_rate(False),
    "MSIC-ZVD@rate": _msic_at_rate(True), "optimal": _optimal("zv"), "optimal-ZVD": _optimal("zvd"),
    "optimal-jerk": _optimal("jerk"), "optimal-whole": _optimal("whole"),
}


# ------------------------------------------------------------------ measuring a row

def compact(profile: Profile) -> Profile:
    """The same acceleration with equal neighbouring intervals merged (fewer jumps)."""
    a = profile.a
    keep = np.concatenate(([True], np.abs(np.diff(a)) > 0))
    idx = np.flatnonzero(keep)
    return Profile(np.append(profile.t[idx], profile.t[-1]), a[idx], profile.v0, profile.x0)


def switching(profile: Profile, a_max: float) -> FloatArray:
    """Instants where the acceleration jumps by more than SWITCH_TOL a_max.

    Jumps closer together than 1e-9 s (e.g. an empty cruise) count as one instant.
    """
    t, c = profile.jumps()
    t, c = merge_events(t, c, 1e-9)
    return t[np.abs(c) > SWITCH_TOL * a_max]


def measure(name: str, b: Built, spec: CompareSpec, T_torb: float, design_time: float,
            record_t_end: float) -> CompareRow:
    """All figures of one built command (module docstring)."""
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
        from msic.plant.merit import merit_of
        from msic.plant.simulate import record_times, simulate

        resp = simulate(spec.model, played, record_times(record_t_end))
        m = merit_of(spec.model, played, resp)
        kw = {"theta_rms": m.theta_rms, "eta_rms": m.eta_rms, "eta_peak": m.eta_peak,
              "residual_eta": m.residual_eta}
    v_peak = float(np.max(np.abs(prof.velocity(prof.t))))
    note = b.note
    if v_peak > spec.v_max * (1 + 1e-9):
        note += f"{'; ' if note else ''}passes v_max: peak {v_peak:.6g} m/s"
    res_sampled = normalized_residual(played, w, z, spec.v_max)
    return CompareRow(
        name=name, zero_vibration=b.zero_vibration,
        zero_vibration_sampled=bool(np.max(res_sampled) <= RESIDUAL_LIMIT), T=float(b.T),
        T_sampled=played.duration, penalty=float(b.T / T_torb - 1.0),
        tau_a=None if b.tau_a is None else float(b.tau_a), a_peak=prof.a_peak,
        t_at_a_max=float(np.sum(np.diff(prof.t)[at_max])), v_peak=v_peak,
        residual=normalized_residual(prof, w, z, spec.v_max).tolist(),
        residual_sampled=res_sampled.tolist(),
        n_switches=int(sw.size),
        min_interval=float(gaps.min()) if gaps.size else None,
        insensitive=ins, design_time_s=design_time, note=note, profile=prof,
        played=played, **kw)


def compare(spec: CompareSpec, progress: Callable[[str], None] | None = None) -> Comparison:
    """Build and measure every wanted row (failures become rows with ``error``)."""
    check_limits(spec.a_max, spec.v_max)
    T_torb = torb(spec.a_max, spec.v_max, spec.distance).T
    built: list[tuple[str, Built | None, float, str | None]] = []
    for name in spec.wanted():
        if progress is not None:
            progress(name)
        t0 = time.perf_counter()
        try:
            b: Built | None = BUILDERS[name](spec)
            err = None
        except MsicError as exc:
            b, err = None, str(exc)
        built.append((name, b, time.perf_counter() - t0, err))
    longest = max([b.T for _, b, _, _ in built if b is not None] + [0.0])
    t_end = max(spec.record_t_end, longest + 2.0)
    rows = []
    for name, b, dt, err in built:
        if b is None:
            rows.append(CompareRow(name, name not in ("TORB", "EI", "S-curve"),
                                   design_time_s=dt, error=err))
        else:
            rows.append(measure(name, b, spec, T_torb, dt, t_end))
    return Comparison(spec, tuple(rows), T_torb)
