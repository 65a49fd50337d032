"""Design time of every command of ``msic compare`` on the nominal case, against the targets.

Nominal: the paper's three modes (4.707, 6.275, 10.98 rad/s), a_max = 1 m/s^2,
v_f = 0.4 m/s, d = 1.5 m, drive at 1 kHz.  Each design is timed alone (best of
a few runs: the figure a quiet machine gives).  Targets (issue 6):

- MSIC's design (the fastest tau_a, Eq. 6-7) at least 100x faster than the
  numerical designs of MMZV (Eq. 9) and TOZV (Eq. 10);
- the optimal digital command at 1 kHz for three modes in under 2 s.

Prints each figure; for targets, the ratio (> 1 meets it).
Run: .venv/bin/python bench/bench_compare.py
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from msic.baselines.mmzv import mmzv
from msic.baselines.scurve import jerk_from_first_mode, scurve
from msic.baselines.shapers import multimode, shaped_torb
from msic.baselines.tozv import tozv_stage
from msic.core.design import design_modes
from msic.core.fastest import fastest_tau_a
from msic.core.move import plan_move
from msic.grid.optimal import OptimalOptions, optimal_move, optimal_stage
from msic.grid.quantize import quantize_exact

W3 = (4.707, 6.275, 10.98)
A, V, D, RATE = 1.0, 0.4, 1.5, 1000.0


def best(fn: Callable[[], Any], repeat: int) -> float:
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return min(out)


def main() -> None:
    times = {
        "TORB + ZV shaper (convolved, 8 impulses)":
            best(lambda: shaped_torb(multimode("zv", W3), A, V, D), 20),
        "TORB + ZVD shaper (27 impulses)":
            best(lambda: shaped_torb(multimode("zvd", W3), A, V, D), 20),
        "TORB + EI shaper (27 impulses, undamped)":
            best(lambda: shaped_torb(multimode("ei", W3), A, V, D), 20),
        "MMZV, Eq. 9 (64 starts)": best(lambda: mmzv(W3, a_max=A, v_max=V, distance=D), 3),
        "TOZV, Eq. 10 (48 random starts)": best(lambda: tozv_stage(W3, A, V), 3),
        "S-curve (ruckig, 10 kHz profile)":
            best(lambda: scurve(A, V, D, jerk_from_first_mode(A, W3[0])).profile, 5),
        "MSIC-ZV, fastest tau_a (Eq. 6-7)": best(lambda: fastest_tau_a(W3, A, V), 20),
        "MSIC-ZV move (plan_move)": best(lambda: plan_move(W3, A, V, D), 20),
        "MSIC-ZVD move (13 steps)": best(lambda: plan_move(W3, A, V, D, zvd_modes="all"), 10),
        "MSIC-ZV tick-exact move, 1 kHz (msic.grid.quantize)":
            best(lambda: quantize_exact(design_modes(W3), int(RATE), A, V, D), 10),
        "optimal digital stage, 1 kHz": best(lambda: optimal_stage(W3, A, V, RATE), 3),
        "optimal digital move, 1 kHz": best(lambda: optimal_move(W3, A, V, D, RATE), 3),
        "optimal digital ZVD stage, 1 kHz":
            best(lambda: optimal_stage(W3, A, V, RATE, options=OptimalOptions(zvd=True)), 1),
        "optimal digital whole move, 1 kHz":
            best(lambda: optimal_move(W3, A, V, D, RATE, whole=True), 1),
    }
    print(f"{'design':50s} {'time':>12s}")
    for name, t in times.items():
        print(f"{name:50s} {t * 1e3:10.2f}ms")
    msic = times["MSIC-ZV, fastest tau_a (Eq. 6-7)"]
    targets = [
        ("MMZV design / MSIC design", times["MMZV, Eq. 9 (64 starts)"] / msic, 100.0),
        ("TOZV design / MSIC design", times["TOZV, Eq. 10 (48 random starts)"] / msic, 100.0),
        ("optimal digital, 1 kHz, 3 modes (s)", times["optimal digital stage, 1 kHz"], 2.0),
    ]
    print()
    print(f"{'target':50s} {'measured':>10s} {'target':>8s} {'ratio':>7s}")
    for name, got, target in targets:
        ratio = got / target if "/" in name else target / got
        print(f"{name:50s} {got:10.3f} {target:8.1f} {ratio:7.2f}")


if __name__ == "__main__":
    main()
