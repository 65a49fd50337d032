"""The bounded LP's time at 1 kHz: the optimal digital command with --eta-max / --theta-max.

The default crane (the paper's Table 1; msic.plant.model.slosh_model), its three lowest
modes designed (4.651, 6.468, 16.65 rad/s), a_max = 1 m/s^2, at 1 kHz, on the
paper's nominal move (v_f = 0.4 m/s, d = 1.5 m) and on v_max = 1.4 m/s, d = 4 m.
The bounds are fractions of the unbounded optimum's own peaks during the move
(on the designed modes, by msic.plant.model.simulate), so every case needs more ticks.
Target (issue 16): the stage variant under 5 s.

Prints per case: the tick counts, T, the peaks against the bounds, the LPs, the
wall time, its ratio to the unbounded optimum's and to the 5 s target (< 1 meets
it); then the T-versus-bound curve of the nominal move (docs/compare.md).
Run: .venv/bin/python bench/bounded/bench_spill.py [--quick]
"""

from __future__ import annotations

import sys
import time

import numpy as np

from msic.grid.optimal import OptimalOptions, SpillBound, optimal_move
from msic.plant.model.crane import CraneParams
from msic.plant.model.slosh_model import modal_model
from msic.studies.spill import move_peaks, spill_curve

RATE, TARGET = 1000.0, 5.0
MOVES = ((0.4, 1.5), (1.4, 4.0))


def case(sub, v_max: float, d: float, eta_f: float | None, theta_f: float | None,
         whole: bool = False, rate: float = RATE) -> None:
    w, z = sub.freqs, sub.zetas
    t0 = time.perf_counter()
    free = optimal_move(w, 1.0, v_max, d, rate, z, whole=whole)
    t_free = time.perf_counter() - t0
    e0, th0 = move_peaks(sub, free.profile, rate)
    eta = None if eta_f is None else eta_f * e0
    theta = None if theta_f is None else theta_f * th0
    opts = OptimalOptions(time_limit=300.0, spill=SpillBound.of(sub, eta, theta))
    t0 = time.perf_counter()
    try:
        mv = optimal_move(w, 1.0, v_max, d, rate, z, opts, whole=whole)
    except Exception as exc:                      # a bench reports, it does not stop
        print(f"  {'whole' if whole else 'stage'} eta {eta_f} theta {theta_f}: {exc}")
        return
    dt = time.perf_counter() - t0
    e, th = move_peaks(sub, mv.profile, rate)
    what = ", ".join(x for x in (f"|eta| <= {eta_f:g} x {1e3 * e0:.4f} mm" if eta else "",
                                 f"|theta| <= {theta_f:g} x {np.degrees(th0):.3f} deg"
                                 if theta else "") if x)
    print(f"  {'whole move' if whole else 'stage     '} {what}")
    print(f"    T {free.T:.3f} -> {mv.T:.3f} s (+{100 * (mv.T / free.T - 1):.1f} %), "
          f"{free.n} -> {mv.n} ticks; peaks/bounds: eta "
          f"{e / eta if eta else float('nan'):.9f}, theta "
          f"{th / theta if theta else float('nan'):.9f}")
    print(f"    {mv.lp_solves} LPs, {dt:.2f} s (unbounded {t_free:.2f} s, x{dt / t_free:.0f})"
          + ("" if whole else f"; target {TARGET:g} s: ratio {dt / TARGET:.2f}"))


def main() -> None:
    quick = "--quick" in sys.argv
    sub = modal_model(CraneParams()).first(3)
    print(f"default crane, 3 designed modes {np.round(sub.freqs, 3).tolist()} rad/s, "
          f"{RATE:g} Hz")
    for v_max, d in MOVES:
        print(f"v_max {v_max:g} m/s, d {d:g} m")
        for eta_f, theta_f in ((0.8, None), (0.5, None), (0.8, 0.8)):
            case(sub, v_max, d, eta_f, theta_f)
        if not quick:
            case(sub, v_max, d, 0.8, None, whole=True, rate=250.0)
    print()
    c = spill_curve(sub, 1.0, 0.4, 1.5, RATE, points=10, time_limit=600.0)
    print(f"T against the |eta| bound, nominal move, stage variant at {RATE:g} Hz "
          f"({c.lp_solves} LPs, {c.seconds:.1f} s)")
    print("| stage ticks | bound on abs(eta) (mm) | T (s) |")
    print("|---|---|---|")
    for n, b, t in zip(c.ticks, c.eta_bound, c.T, strict=True):
        print(f"| {n} | {1e3 * b:.4f} | {t:.3f} |")
    for name, peak, t in c.others:
        print(f"| {name} (its peak) | {1e3 * peak:.4f} | {t:.3f} |")


if __name__ == "__main__":
    main()
