"""Bench (issue 27): --eta-max on the wall, every mode of the default crane, nominal move.

For bounds 0.3, 0.4, ..., 1.1 mm at 1 kHz: the bounded optimal command (the stage,
through any cruise, and the whole move), its LP time, and its table played through the
crane model with all its modes (swing + 6 sloshing) and with two more sloshing modes by
:func:`msic.plant.model.wall.wall_figures` (the closed-form simulator, not the LP's rows); the
designed modes' residual after the move.  Run: ``.venv/bin/python bench/bench_wall_bound.py
[--whole] [--rate HZ]``.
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


def main() -> None:
    """Print the sweep's table."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--whole", action="store_true", help="the whole-move variant")
    ap.add_argument("--bounds", default="0.3,0.4,0.5,0.6,0.7,0.8,0.9,1.0,1.1", help="mm")
    args = ap.parse_args()
    crane = CraneParams.from_ratios(0.1, 3.0)
    full, more = modal_model(crane, n_slosh=6), modal_model(crane, n_slosh=8)
    w, z = full.freqs[:3], full.zetas[:3]
    print(f"{'bound mm':>8} {'T s':>7} {'LP s':>6} {'wall/bound':>11} {'+2 modes':>9} "
          f"{'designed res':>12} {'all res mm':>10}")
    for b in (float(x) * 1e-3 for x in args.bounds.split(",")):
        t0 = time.perf_counter()
        mv = optimal_move(w, 1.0, 0.4, 1.5, args.rate, z,
                          OptimalOptions(time_limit=120, spill=WallBound.of_model(full, b)),
                          whole=args.whole)
        dt = time.perf_counter() - t0
        f = wall_figures(full, mv.profile, args.rate)
        g = wall_figures(more, mv.profile, args.rate)
        d = wall_figures(full.first(3), mv.profile, args.rate)
        assert f.wall_peak is not None and g.wall_peak is not None
        print(f"{1e3 * b:8.2f} {mv.n / args.rate:7.3f} {dt:6.2f} {f.wall_peak / b:11.9f} "
              f"{g.wall_peak / b:9.4f} {d.wall_residual:12.2e} {1e3 * f.wall_residual:10.4f}",
              flush=True)
    np.seterr()


if __name__ == "__main__":
    main()
