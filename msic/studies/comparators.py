"""The comparators of ``msic compare``: one registry, name -> how to build the command.

Every row of :func:`msic.studies.compare.compare` is one entry of
:data:`COMPARATORS`, and the ``--rows`` choices, the validation of
:class:`CompareSpec` (what to compare, here beside the builders that read it), the
report and the Figure 10 plot read it.  Each builder turns a spec (modelled modes w_i
in rad/s, damping zeta_i, ``a_max`` in m/s^2, ``v_max`` = the cruise velocity v_f in
m/s, distance ``d`` in m, the drive's ``rate`` in Hz) into a rest-to-rest command:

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
  where a stage would cover more than the distance (no cruise fits: v_max 1.4, d 4), these
  rows are built as one LP over the whole move instead, and say so in their note;
- ``optimal-ZVD`` (optional): the same with ZVD rows and a robustness band
  equal to MSIC-ZVD's insensitive ranges, capped at +100 % (so it is at least
  as robust over that band, see the docs);
- ``optimal-whole`` (optional): the whole-move LP;
- ``MZV-fw``, ``EI-fw``, ``2HUMP-EI-fw``, ``3HUMP-EI-fw``: the shapers 3D-printer firmware
  ships (Klipper's, :mod:`msic.baselines.firmware_shapers`) on TORB, each at its best
  single frequency for the load (:func:`firmware_frequency`: the one that leaves the least
  wall elevation on every mode of the crane model, a best case for them);
- ``optimal-spill`` (optional): the optimal digital stage with |eta| <= eta_max and
  |theta| <= theta_max at every tick of the move on the wall: every mode of the crane
  model and of the crane with two more sloshing modes (:mod:`msic.grid.optimal_spill`,
  as ``msic-codegen --bound-modes all``); bounds not given are MSIC-ZV's peaks over its
  move as played at ``rate``, on every plant mode (the fastest command as still as the
  MSIC during the move).

A new comparator is one builder and one :data:`COMPARATORS` entry.  Builders
import their method on first use, so reading the registry (the CLI's help)
costs no scipy.  Pure: no I/O.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from msic.baselines.torb import torb
from msic.core.modal import check_modes
from msic.core.profile import Profile
from msic.core.robust import insensitive_range
from msic.errors import InfeasibleError, MsicError, check_choice, check_positive
from msic.types import FloatArray

__all__ = ["BAND_CAP", "COMPARATORS", "FIGURE10_ROWS", "FIRMWARE_ROWS", "FW_GRID", "FW_REFINE",
           "FW_SPAN", "ROW_NAMES", "SWITCH_TOL", "Built", "CompareSpec", "Comparator", "Tuned",
           "design_model",
           "firmware_frequency", "spec_band", "spill_bounds"]

SWITCH_TOL = 1e-9
"""Relative size (of a_max) below which an acceleration change is not a switch."""


@dataclass(frozen=True)
class CompareSpec:
    """What to compare: modelled modes, limits, the drive's rate, options."""

    freqs: tuple[float, ...]
    zetas: tuple[float, ...] | None = None
    a_max: float = 1.0
    v_max: float = 0.4
    distance: float = 1.5
    rate: float = 1000.0
    model: Any = None
    """A :class:`msic.plant.model.slosh_model.ModalModel` to simulate on (None: no theta/eta
    columns)."""
    v_tol: float = 0.05
    tol: float = 0.05
    """Tolerance of the insensitive ranges."""
    time_limit: float = 60.0
    """Seconds for each optimal command's LP bisection."""
    tozv_starts: int = 48
    mmzv_starts: int = 64
    whole_move: bool = False
    optimal_zvd: bool = False
    spill: bool = False
    """Add the optimal-spill row (bounds on eta and theta during the move)."""
    eta_max: float | None = None
    """The optimal-spill row's bound on |eta|, m (both None: MSIC-ZV's peaks)."""
    theta_max: float | None = None
    """Its bound on |theta|, rad."""
    record_t_end: float = 8.0
    mode_choice: Any = None
    """How the designed modes were chosen (:class:`msic.studies.still.ModeChoice`), where
    they were (``--design-modes auto``); None: given."""
    rows: tuple[str, ...] | None = None
    """Which rows to build (default: all but optimal-ZVD and optimal-whole, which
    ``optimal_zvd`` and ``whole_move`` add: they take seconds to minutes)."""

    def __post_init__(self) -> None:
        w, z = check_modes(self.freqs, self.zetas)
        object.__setattr__(self, "freqs", tuple(float(x) for x in w))
        object.__setattr__(self, "zetas", tuple(float(x) for x in z))
        for name in ("a_max", "v_max", "distance", "rate", "time_limit", "record_t_end"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))
        for name in ("eta_max", "theta_max"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, check_positive(name, getattr(self, name)))
        if self.rows is not None:
            for r in self.rows:
                check_choice("rows", r, ROW_NAMES)

    @property
    def w(self) -> FloatArray:
        return np.array(self.freqs)

    @property
    def z(self) -> FloatArray:
        return np.array(self.zetas)

    def wanted(self) -> tuple[str, ...]:
        """The rows to build, in order: ``rows``, or every comparator built by default plus
        the optional ones whose flag (``optimal_zvd``, ``whole_move``) is set."""
        if self.rows is not None:
            return self.rows
        return tuple(r for r, c in COMPARATORS.items()
                     if c.added_by is None or getattr(self, c.added_by))


@dataclass(frozen=True)
class Built:
    """What a comparator hands back: the whole move and what only it knows."""

    profile: Profile
    T: float
    tau_a: float | None
    stage: Profile | None = None
    switch_times: FloatArray | None = None
    note: str = ""
    shaper_freq: float | None = None
    """The frequency a single-frequency shaper was tuned to, rad/s (the firmware rows)."""


@dataclass(frozen=True)
class Comparator:
    """One row kind: its builder and what is known of it before it is built."""

    build: Callable[[CompareSpec], Built]
    zero_vibration: bool
    """Designed to leave every modelled mode at rest (EI, TORB and the S-curve are not)."""
    added_by: str | None = None
    """The :class:`CompareSpec` flag (and ``msic compare`` option) that
    adds this optional row; None: built by default.  The optional ones take seconds to
    minutes."""
    figure10: bool = False
    """Drawn in the paper's Figure 10 (MSIC, MMZV and TOZV; TORB and ours added)."""
    firmware: bool = False
    """A shaper 3D-printer firmware ships, at its best single frequency for the load."""


def _torb(spec: CompareSpec) -> Built:
    tb = torb(spec.a_max, spec.v_max, spec.distance)
    return Built(tb.profile, tb.T, tb.tau_a,
                 Profile(np.array([0.0, tb.tau_a]), np.array([spec.a_max])))


def _shaper(kind: str) -> Callable[[CompareSpec], Built]:
    def build(spec: CompareSpec) -> Built:
        from msic.baselines.shapers import multimode, shaped_torb

        sh = multimode(kind, spec.w, spec.z, spec.v_tol)
        mv = shaped_torb(sh, spec.a_max, spec.v_max, spec.distance)
        note = f"{sh.n} impulses over {sh.duration:.4f} s"
        if mv.a_base < spec.a_max:
            note += f"; base TORB at {mv.a_base:.4g} m/s^2 (negative impulses)"
        return Built(mv.profile, mv.T, mv.tau_a, mv.stage, note=note)
    return build


FW_GRID = 48
"""The firmware rows' search: log-spaced frequencies over the modes' span (:data:`FW_SPAN`)."""
FW_SPAN = (0.8, 1.25)
"""The search's bracket: from 0.8 x the lowest mode to 1.25 x the highest (rad/s)."""
FW_REFINE = 3
"""The lowest local minima of the grid refined by a bounded Brent search."""


@dataclass(frozen=True)
class Tuned:
    """A firmware shaper's best single frequency for the load."""

    omega: float
    """rad/s."""
    zeta: float
    figure: float
    """The figure it minimizes at ``omega`` (m, or a normalized residual without a model)."""
    judged_on: str
    bracket: tuple[float, float]
    evaluations: int


def firmware_frequency(spec: CompareSpec, name: str) -> Tuned:
    """The frequency at which the firmware shaper ``name`` on TORB leaves the load stillest.

    The figure minimized is the one its row is judged on: the wall elevation left after the
    move on every mode of the crane model (``spec.model``;
    :func:`msic.plant.model.wall.wall_residual`),
    the command played at ``spec.rate``; without a model, the largest normalized residual of
    the designed modes.  It is evaluated on :data:`FW_GRID` frequencies log-spaced over
    ``[FW_SPAN[0] w_min, FW_SPAN[1] w_max]`` of the model's (else the designed) modes, and the
    :data:`FW_REFINE` lowest local minima are refined by a bounded Brent search in log
    frequency between their neighbours (the figure is a sum of moduli: V-shaped minima, many
    of them).  The damping is the lightest of the designed modes' (the load's own).

    Parameters
    ----------
    spec : CompareSpec
    name : str
        A key of :data:`msic.baselines.firmware_shapers.FIRMWARE_SHAPERS`.

    Returns
    -------
    Tuned

    Raises
    ------
    MsicError
        The damping is outside the shaper's formulas, or a shaped move cannot be built.
    """
    from scipy.optimize import minimize_scalar

    from msic.baselines.firmware_shapers import FIRMWARE_SHAPERS
    from msic.baselines.shapers import shaped_torb
    from msic.core.modal import normalized_residual
    from msic.grid.playback import sampled_profile
    from msic.plant.model.wall import wall_residual

    fs = FIRMWARE_SHAPERS[name]
    zeta = float(np.min(spec.z))
    fs.shaper(float(spec.w[0]), zeta)            # a damping the formulas refuse: say so first
    model = spec.model
    modes = spec.w if model is None else model.freqs
    count = [0]

    def figure(logw: float) -> float:
        count[0] += 1
        mv = shaped_torb(fs.shaper(float(np.exp(logw)), zeta), spec.a_max, spec.v_max,
                         spec.distance)
        played = sampled_profile(mv.profile, spec.rate)
        if model is None:
            return float(np.max(normalized_residual(played, spec.w, spec.z, spec.v_max)))
        return wall_residual(model, played)[0]

    lo, hi = FW_SPAN[0] * float(np.min(modes)), FW_SPAN[1] * float(np.max(modes))
    grid = np.linspace(np.log(lo), np.log(hi), FW_GRID)
    vals = np.array([figure(x) for x in grid])
    n = grid.size
    minima = [i for i in range(n) if (i == 0 or vals[i] <= vals[i - 1])
              and (i == n - 1 or vals[i] <= vals[i + 1])]
    best_val, best_x = float(vals.min()), float(grid[int(np.argmin(vals))])
    for i in sorted(minima, key=lambda j: vals[j])[:FW_REFINE]:
        r = minimize_scalar(figure, bounds=(grid[max(i - 1, 0)], grid[min(i + 1, n - 1)]),
                            method="bounded", options={"xatol": 1e-7})
        if float(r.fun) < best_val:
            best_val, best_x = float(r.fun), float(r.x)
    judged = ("largest normalized residual of the designed modes" if model is None else
              f"wall elevation left on all {model.n_modes} modes")
    return Tuned(float(np.exp(best_x)), zeta, best_val, judged, (lo, hi), count[0])


def _firmware(name: str) -> Callable[[CompareSpec], Built]:
    def build(spec: CompareSpec) -> Built:
        from msic.baselines.firmware_shapers import FIRMWARE_SHAPERS
        from msic.baselines.shapers import shaped_torb

        tu = firmware_frequency(spec, name)
        sh = FIRMWARE_SHAPERS[name].shaper(tu.omega, tu.zeta)
        mv = shaped_torb(sh, spec.a_max, spec.v_max, spec.distance)
        note = (f"at {tu.omega:.4f} rad/s ({tu.omega / (2 * np.pi):.4f} Hz), zeta {tu.zeta:g}: "
                f"the least {tu.judged_on} of {FW_GRID} log-spaced frequencies in "
                f"[{tu.bracket[0]:.3g}, {tu.bracket[1]:.3g}] rad/s, refined ({tu.evaluations} "
                f"evaluations); {sh.n} impulses over {sh.duration:.4f} s")
        return Built(mv.profile, mv.T, mv.tau_a, mv.stage, note=note, shaper_freq=tu.omega)
    return build


def _mmzv(spec: CompareSpec) -> Built:
    from msic.baselines.mmzv import mmzv
    from msic.baselines.shapers import shaped_torb

    res = mmzv(spec.w, spec.z, starts=spec.mmzv_starts, a_max=spec.a_max, v_max=spec.v_max,
               distance=spec.distance)
    mv = shaped_torb(res.shaper, spec.a_max, spec.v_max, spec.distance)
    return Built(mv.profile, mv.T, mv.tau_a, mv.stage,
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
    return Built(mv.profile, mv.T, mv.tau_a, st.profile, note=note)


def _scurve(spec: CompareSpec) -> Built:
    from msic.baselines.scurve import jerk_from_first_mode, scurve

    j = jerk_from_first_mode(spec.a_max, float(spec.w.min()))
    sc = scurve(spec.a_max, spec.v_max, spec.distance, j)
    return Built(sc.profile, sc.T, sc.T - spec.distance / sc.v_peak,
                 switch_times=sc.switch_times,
                 note=f"j_max = {j:.4g} m/s^3; ruckig, sampled at {sc.fine_rate:g} Hz")


def _msic(zvd: bool) -> Callable[[CompareSpec], Built]:
    def build(spec: CompareSpec) -> Built:
        from msic.core.move import plan_move

        mv = plan_move(spec.w, spec.a_max, spec.v_max, spec.distance, spec.z,
                       zvd_modes="all" if zvd else None)
        return Built(mv.profile, mv.T, mv.tau_a, mv.stage.profile,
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
        return Built(qd.profile, qd.T, qd.tau_a, stage, note=note)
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
        try:
            mv = optimal_move(spec.w, spec.a_max, spec.v_max, spec.distance, spec.rate,
                              spec.z, opts, whole=variant == "whole")
        except InfeasibleError as e:
            if e.parameter != "distance" or variant == "whole":
                raise
            # the stage covers more than the distance (no cruise fits): the same command
            # as one LP over the whole move, which serves any distance
            mv = optimal_move(spec.w, spec.a_max, spec.v_max, spec.distance, spec.rate,
                              spec.z, opts, whole=True)
            note += (f"whole-move variant (the optimal stage covers more than d = "
                     f"{spec.distance:g} m); ")
        stage = None if mv.stage is None else mv.stage.profile
        note += f"{mv.lp_solves} LPs, the last at {spec.rate:g} Hz"
        switches = None
        if variant == "jerk":
            # like the S-curve's: where the jerk (the per-tick change of a) changes
            jerk = np.diff(np.concatenate(([0.0], mv.a, [0.0])))
            ticks = np.flatnonzero(np.abs(np.diff(np.concatenate(([0.0], jerk))))
                                   > SWITCH_TOL * spec.a_max)
            switches = ticks / spec.rate
        return Built(mv.profile, mv.T, mv.tau_a, stage, switch_times=switches, note=note)
    return build


def spill_bounds(spec: CompareSpec) -> tuple[float | None, float | None]:
    """The optimal-spill row's bounds: those given, else MSIC-ZV's peaks over its move.

    Parameters
    ----------
    spec : CompareSpec
        With a crane model whose lowest modes are the designed ones.

    Returns
    -------
    (float or None, float or None)
        eta_max (m), theta_max (rad).

    Raises
    ------
    MsicError
        No crane model for the designed modes, or MSIC-ZV cannot be designed.
    """
    design_model(spec)
    model = spec.model                      # MSIC-ZV's peaks on the wall: every plant mode
    if spec.eta_max is not None or spec.theta_max is not None:
        return spec.eta_max, spec.theta_max
    from msic.core.move import plan_move
    from msic.grid.playback import sampled_profile
    from msic.plant.model.simulate import simulate

    mv = plan_move(spec.w, spec.a_max, spec.v_max, spec.distance, spec.z)
    played = sampled_profile(mv.profile, spec.rate)
    resp = simulate(model, played, np.arange(round(played.duration * spec.rate) + 1)
                    / spec.rate)
    return float(np.max(np.abs(resp.eta_rel))), float(np.max(np.abs(resp.theta)))


def design_model(spec: CompareSpec) -> Any:
    """The crane model cut to the designed modes (the bounded rows' participation).

    Parameters
    ----------
    spec : CompareSpec

    Returns
    -------
    ModalModel
        ``spec.model.first(len(spec.freqs))``.

    Raises
    ------
    DesignError
        No model, or the designed frequencies are not its lowest modes (``--freqs``).
    """
    from msic.errors import DesignError

    k = len(spec.freqs)
    m = spec.model
    if m is None or m.n_modes < k or not np.allclose(m.freqs[:k], spec.w, rtol=1e-12):
        raise DesignError("eta_max", spec.eta_max, "a crane model's participation and "
                          "eta/theta coefficients per designed mode: design from the "
                          "plant's modes (--design-modes, without --freqs or --no-sim)")
    return m.first(k)


def _spill(spec: CompareSpec) -> Built:
    from msic.grid.optimal import OptimalOptions, optimal_move
    from msic.grid.optimal_options import WALL_GUARD_MODES
    from msic.grid.optimal_spill import WallBound

    eta, theta = spill_bounds(spec)
    design_model(spec)                      # the designed modes are the plant's lowest
    plant = spec.model
    guard = plant.with_more_slosh(WALL_GUARD_MODES)
    opts = OptimalOptions(time_limit=spec.time_limit,
                          spill=WallBound.of_model(plant, eta, theta, guard=guard))
    mv = optimal_move(spec.w, spec.a_max, spec.v_max, spec.distance, spec.rate, spec.z, opts)
    assert mv.stage is not None
    given = "" if spec.eta_max is not None or spec.theta_max is not None else " (MSIC-ZV's)"
    bounds = ", ".join(x for x in (f"|eta| <= {1e3 * eta:.4g} mm" if eta else "",
                                   f"|theta| <= {np.degrees(theta):.4g} deg" if theta else "")
                       if x)
    return Built(mv.profile, mv.T, mv.tau_a, mv.stage.profile,
                 note=f"{bounds}{given} at every tick on the wall (all {plant.n_modes} "
                      f"plant modes and the {guard.n_modes} of the plant with "
                      f"{WALL_GUARD_MODES} more sloshing modes); {mv.lp_solves} LPs at "
                      f"{spec.rate:g} Hz")


BAND_CAP = 1.0
"""The optimal-ZVD row's band stops at +100 % (MSIC-ZVD's range can reach the scan's +400 %)."""


def spec_band(spec: CompareSpec) -> tuple[tuple[float, float], ...]:
    """MSIC-ZVD's insensitive range per mode, capped at +BAND_CAP: the optimal-ZVD row's band.

    Parameters
    ----------
    spec : CompareSpec
        Modes, limits and the tolerance ``tol`` of the ranges.

    Returns
    -------
    tuple of (lo, hi)
        Fractional frequency range per modelled mode.

    Raises
    ------
    MsicError
        MSIC-ZVD cannot be designed for this move.
    """
    from msic.core.move import plan_move

    mv = plan_move(spec.w, spec.a_max, spec.v_max, spec.distance, spec.z, zvd_modes="all")
    out = []
    for w, z in zip(spec.w, spec.z, strict=True):
        r = insensitive_range(mv.stage.profile, float(w), spec.tol, float(z))
        out.append((r.lo, min(r.hi, BAND_CAP)))
    return tuple(out)


COMPARATORS: dict[str, Comparator] = {
    "TORB": Comparator(_torb, False, figure10=True),
    "ZV": Comparator(_shaper("zv"), True),
    "ZVD": Comparator(_shaper("zvd"), True),
    "EI": Comparator(_shaper("ei"), False),
    "MMZV": Comparator(_mmzv, True, figure10=True),
    "TOZV": Comparator(_tozv, True, figure10=True),
    "S-curve": Comparator(_scurve, False),
    "MZV-fw": Comparator(_firmware("mzv"), False, firmware=True),
    "EI-fw": Comparator(_firmware("ei"), False, firmware=True),
    "2HUMP-EI-fw": Comparator(_firmware("2hump_ei"), False, firmware=True),
    "3HUMP-EI-fw": Comparator(_firmware("3hump_ei"), False, firmware=True),
    "MSIC-ZV": Comparator(_msic(False), True, figure10=True),
    "MSIC-ZVD": Comparator(_msic(True), True),
    "MSIC-ZV@rate": Comparator(_msic_at_rate(False), True),
    "MSIC-ZVD@rate": Comparator(_msic_at_rate(True), True),
    "optimal": Comparator(_optimal("zv"), True, figure10=True),
    "optimal-jerk": Comparator(_optimal("jerk"), True),
    "optimal-ZVD": Comparator(_optimal("zvd"), True, added_by="optimal_zvd"),
    "optimal-whole": Comparator(_optimal("whole"), True, added_by="whole_move",
                                figure10=True),
    "optimal-spill": Comparator(_spill, True, added_by="spill"),
}
"""Every comparator, in the order of the report's rows."""

ROW_NAMES = tuple(COMPARATORS)
FIGURE10_ROWS = tuple(name for name, c in COMPARATORS.items() if c.figure10)
FIRMWARE_ROWS = tuple(name for name, c in COMPARATORS.items() if c.firmware)
