"""Designer timing: one design (N = 3), the fastest-tau_a search, a 100 000-point curve.

Prints each figure, its target and the ratio target / measured (> 1 meets it).
Run: .venv/bin/python bench/bench_design.py
"""

from __future__ import annotations

import timeit

import numpy as np

from msic.core.design import design_modes, design_steps
from msic.core.fastest import fastest_tau_a
from msic.core.robust import sensitivity_curve

W3 = (4.707, 6.275, 10.98)


def best(fn, number: int, repeat: int = 5) -> float:
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number


def main() -> None:
    dm = design_modes(W3)
    rows = [
        ("design, N = 3 (validated modes given)", best(lambda: design_steps(dm, 1.39, 0.4), 2000),
         100e-6),
        ("design, N = 3 (from the frequency list)",
         best(lambda: design_steps(W3, 1.39, 0.4), 2000), 100e-6),
        ("fastest tau_a search, N = 3", best(lambda: fastest_tau_a(dm, 1.0, 0.4), 20), 50e-3),
        ("fastest tau_a search, N = 3, ZVD all (13 steps)",
         best(lambda: fastest_tau_a(W3, 1.0, 0.4, zvd_modes="all"), 10), 50e-3),
    ]
    cmd = fastest_tau_a(dm, 1.0, 0.4).command
    ratios = np.linspace(0.2, 3.0, 100_000)
    rows.append(("sensitivity curve, 100 000 points, 1 mode",
                 best(lambda: sensitivity_curve(cmd.profile, [W3[0]], ratios), 5), 100e-3))
    rows.append(("sensitivity curve, 100 000 points x 3 modes",
                 best(lambda: sensitivity_curve(cmd.profile, W3, ratios), 3), 300e-3))
    print(f"{'what':52s} {'measured':>12s} {'target':>10s} {'ratio':>7s}")
    for name, t, target in rows:
        print(f"{name:52s} {t * 1e6:10.1f}us {target * 1e6:8.0f}us {target / t:7.2f}")


if __name__ == "__main__":
    main()
