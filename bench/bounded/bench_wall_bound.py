"""Bench (issue 27): --eta-max on the wall, every mode of the default crane, two moves.

For bounds 0.3, 0.4, ..., 1.1 mm at 1 kHz, on the nominal move (v_max 0.4, d 1.5) and the
section 4.3 move (v_max 1.4, d 4): the bounded optimal command as ``msic-codegen
--quantize optimal --eta-max B`` makes it (``--bound-modes all``: the crane model's 7 modes
and, as a guard, the crane with two more sloshing modes; the stage through any cruise, or
with ``--whole`` the whole-move variant), its LP time, and its table played through the
crane model with all its modes (swing + 6 sloshing) and with two, three and four more
sloshing modes by :func:`msic.plant.model.wall.wall_figures` (the closed-form simulator on
each model's own frequencies, not the LP's rows); the designed modes' residual after the
move.  Run: ``.venv/bin/python bench/bounded/bench_wall_bound.py [--whole] [--rate HZ] [--move
nominal|fast|both] [--bare]`` (``--bare``: no guard, the model's modes alone).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from msic.grid.optimal import OptimalOptions, optimal_move
from msic.grid.optimal_spill import WallBound
from msic.plant.model.crane import CraneParams
from msic.plant.model.slosh_model import modal_model
from msic.plant.model.wall import wall_figures

__all__ = ["main"]


MOVES = {"nominal": (0.4, 1.5), "fast": (1.4, 4.0)}
"""(v_max m/s, distance m) of each move."""


def main() -> None:
    """Print the sweep's table."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--whole", action="store_true", help="the whole-move variant")
    ap.add_argument("--bare", action="store_true", help="no guard modes")
    ap.add_argument("--move", choices=[*MOVES, "both"], default="both")
    ap.add_argument("--bounds", default="0.3,0.4,0.5,0.6,0.7,0.8,0.9,1.0,1.1", help="mm")
    args = ap.parse_args()
    crane = CraneParams.from_ratios(0.1, 3.0)
    full = modal_model(crane, n_slosh=6)
    more = {k: modal_model(crane, n_slosh=6 + k) for k in (2, 3, 4)}
    w, z = full.freqs[:3], full.zetas[:3]
    worst = {"wall": 0.0, "+2": 0.0}
    times = []
    for move in (MOVES if args.move == "both" else [args.move]):
        v_max, d = MOVES[move]
        print(f"{move} move (v_max {v_max} m/s, d {d} m), {args.rate:g} Hz, "
              f"{'whole-move variant' if args.whole else 'stage variant'}, "
              f"{'no guard' if args.bare else 'guard: 2 more sloshing modes'}")
        print(f"{'bound mm':>8} {'T s':>7} {'LP s':>6} {'wall/bound':>11} {'+2 modes':>9} "
              f"{'+3':>7} {'+4':>7} {'designed res':>12} {'all res mm':>10}")
        for b in (float(x) * 1e-3 for x in args.bounds.split(",")):
            spill = WallBound.of_model(full, b, guard=None if args.bare else more[2])
            t0 = time.perf_counter()
            mv = optimal_move(w, 1.0, v_max, d, args.rate, z,
                              OptimalOptions(time_limit=600, spill=spill), whole=args.whole)
            dt = time.perf_counter() - t0
            times.append(dt)
            f = wall_figures(full, mv.profile, args.rate)
            g = [wall_figures(more[k], mv.profile, args.rate).wall_peak for k in (2, 3, 4)]
            dres = wall_figures(full.first(3), mv.profile, args.rate).wall_residual
            assert f.wall_peak is not None and all(x is not None for x in g)
            worst["wall"] = max(worst["wall"], f.wall_peak / b)
            worst["+2"] = max(worst["+2"], g[0] / b)
            print(f"{1e3 * b:8.2f} {mv.n / args.rate:7.3f} {dt:6.2f} {f.wall_peak / b:11.9f} "
                  f"{g[0] / b:9.5f} {g[1] / b:7.4f} {g[2] / b:7.4f} {dres:12.2e} "
                  f"{1e3 * f.wall_residual:10.4f}", flush=True)
    print(f"worst wall/bound {worst['wall']:.9f}, worst +2 modes/bound {worst['+2']:.5f}; "
          f"LP time median {np.median(times):.2f} s, max {max(times):.2f} s "
          f"(target under 10 s)")


if __name__ == "__main__":
    main()
