"""Bench (issue 27): a seeded sweep of bounded wall designs, no solver failure on a feasible case.

Each case draws (seeded, ``--seed``) a bound on the wall (0.15-1.2 mm, log-uniform), a drive
rate (100-2000 Hz, log-uniform), a move (v_max 0.3-1.5 m/s, d 1-5 m) and the variant (the
stage through its cruise, or one in four at up to 400 Hz the whole move), and designs the
bounded optimal command on the default crane as ``msic-codegen --quantize optimal --eta-max B`` does
(``--bound-modes all``: the crane model's 7 modes and the guard with two more sloshing
modes; the 3 lowest designed).  Every outcome is one of:

- ``ok``: a command, checked here by the closed-form simulator on each model's own modes: the
  wall within the bound at every tick (1e-9) on the model, within ``GUARD_TOL`` on the guard,
  every designed mode at rest (1e-9 of v/w);
- ``refused``: a ``DesignError`` that names the tightest bound found (``eta_max >= X m``);
  the case is then designed again at X (1 + 1e-3), which must succeed and hold X; or, for
  the stage variant on a distance no stage fits, the error naming the distance and the
  whole-move variant (then designed with it at up to 400 Hz, as ``msic compare`` does);
- ``FAILED``: anything else (a solver failure, a time limit, a wrong check).

Prints one line per case and the counts; exits 1 if any case FAILED.
Run: ``.venv/bin/python bench/bounded/bench_wall_sweep.py [--cases 60] [--seed 27]``.
"""

from __future__ import annotations

import argparse
import re
import sys
import time

import numpy as np

from msic.errors import DesignError, InfeasibleError, MsicError
from msic.grid.optimal import OptimalOptions, optimal_move
from msic.grid.optimal_options import WALL_GUARD_MODES
from msic.grid.optimal_spill import WallBound
from msic.plant.model.crane import CraneParams
from msic.plant.model.slosh_model import modal_model
from msic.plant.model.wall import wall_figures
from msic_codegen.spec.choices import GUARD_TOL

__all__ = ["main"]

_TIGHTEST = re.compile(r"eta_max >= (\S+) m")


def _check(full, guard, mv, bound: float, rate: float) -> str:
    """'' if the command holds the bound on the model and the guard with the designed modes
    at rest, else what fails."""
    f = wall_figures(full, mv.profile, rate)
    g = wall_figures(guard, mv.profile, rate)
    d = wall_figures(full.first(3), mv.profile, None)
    bad = []
    if f.wall_peak > bound * (1 + 1e-9):
        bad.append(f"wall {f.wall_peak / bound:.9f} x bound")
    if g.wall_peak > bound * (1 + GUARD_TOL):
        bad.append(f"guard {g.wall_peak / bound:.6f} x bound")
    if d.wall_residual > 1e-9 * bound:
        bad.append(f"designed residual {d.wall_residual:.2e} m")
    return ", ".join(bad)


def main() -> None:
    """Run the sweep and print its table."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", type=int, default=60)
    ap.add_argument("--seed", type=int, default=27)
    ap.add_argument("--time-limit", type=float, default=300.0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    crane = CraneParams.from_ratios(0.1, 3.0)
    full = modal_model(crane, n_slosh=6)
    guard = full.with_more_slosh(WALL_GUARD_MODES)
    w, z = full.freqs[:3], full.zetas[:3]
    counts = {"ok": 0, "refused": 0, "FAILED": 0}
    print(f"{'case':>4} {'bound mm':>8} {'rate Hz':>7} {'v_max':>5} {'d m':>5} {'variant':>7} "
          f"{'outcome':>8} {'T s':>7} {'s':>6}  detail", flush=True)
    for i in range(args.cases):
        bound = float(np.exp(rng.uniform(np.log(0.15e-3), np.log(1.2e-3))))
        rate = float(np.round(np.exp(rng.uniform(np.log(100.0), np.log(2000.0)))))
        v_max, d = float(rng.uniform(0.3, 1.5)), float(rng.uniform(1.0, 5.0))
        # the whole-move variant one in four at up to 400 Hz (msic-codegen writes the stage;
        # the whole move's LP at 1 kHz, ~5200 ticks x 9 modes, is past any time limit here)
        whole = bool(rng.uniform() < 0.25) and rate <= 400.0

        def design(b: float, v_max: float = v_max, d: float = d, rate: float = rate,
                   whole: bool = whole):
            return optimal_move(w, 1.0, v_max, d, rate, z, OptimalOptions(
                time_limit=args.time_limit,
                spill=WallBound.of_model(full, b, guard=guard)), whole=whole)

        t0 = time.perf_counter()
        outcome, T, detail = "FAILED", float("nan"), ""
        try:
            mv = design(bound)
            T = mv.T
            detail = _check(full, guard, mv, bound, rate)
            outcome = "FAILED" if detail else "ok"
        except InfeasibleError as exc:
            # the stage covers more than d (no cruise fits): the error says so and names the
            # whole-move variant, which is then designed (where its LP is in reach)
            if exc.parameter != "distance" or whole:
                detail = f"{type(exc).__name__}: {exc}"
            elif rate > 400.0:
                outcome, detail = "refused", f"no stage fits d (named): {exc}"
            else:
                whole = True
                try:
                    mv = design(bound, whole=True)
                    T = mv.T
                    detail = _check(full, guard, mv, bound, rate)
                    outcome = "FAILED" if detail else "ok"
                    detail = detail or "no stage fits d: the whole-move variant"
                except MsicError as again:
                    detail = f"whole-move variant: {again}"
        except DesignError as exc:
            found = _TIGHTEST.search(str(exc))
            if found is None or "tightest bound found" not in str(exc):
                detail = f"{type(exc).__name__}: {exc}"
            else:
                tight = float(found.group(1)) * (1 + 1e-3)
                try:
                    mv = design(tight)
                    T = mv.T
                    detail = _check(full, guard, mv, tight, rate)
                    outcome = "FAILED" if detail else "refused"
                    detail = detail or f"tightest {1e3 * tight:.4g} mm met at T {mv.T:.3f} s"
                except MsicError as again:
                    detail = f"the named tightest bound failed: {again}"
        except MsicError as exc:
            detail = f"{type(exc).__name__}: {exc}"
        counts[outcome] += 1
        print(f"{i:4d} {1e3 * bound:8.4f} {rate:7.0f} {v_max:5.2f} {d:5.2f} "
              f"{'whole' if whole else 'stage':>7} {outcome:>8} {T:7.3f} "
              f"{time.perf_counter() - t0:6.1f}  {detail[:150]}", flush=True)
    print(f"{args.cases} cases (seed {args.seed}): {counts['ok']} ok, {counts['refused']} "
          f"refused with a clear error (the tightest bound named and met there, or no stage "
          f"fits the distance, named), {counts['FAILED']} failed")
    sys.exit(1 if counts["FAILED"] else 0)


if __name__ == "__main__":
    main()
