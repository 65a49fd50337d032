"""Simulator figures: closed form vs solve_ivp, and the 50 x 50 (h, l) sweep.

Run: ``.venv/bin/python bench/bench_simulator.py``.  Prints timings (best and
median of repeats, so a busy machine shows as spread, not as a wrong number),
their ratio and the two methods' disagreement.  Targets (issue 3): closed form
< 5 ms for a 6 s move at 1 kHz with 4 modes, >= 100x faster than solve_ivp at
rtol 1e-9; the 50 x 50 sweep < 10 s.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import numpy as np

from msic.core.profile import Profile
from msic.plant.model.crane import CraneParams
from msic.plant.model.merit import sweep_vib_amp
from msic.plant.model.ode_reference import simulate_linear_ode, simulate_nonlinear
from msic.plant.model.simulate import record_times, simulate
from msic.plant.model.slosh_model import modal_model
from msic.studies.inputs import msic_command


def timed(fn: Callable[[], object], repeat: int) -> tuple[float, float, object]:
    out, ts = None, []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return min(ts), statistics.median(ts), out


def main() -> None:
    plant = modal_model(CraneParams(), n_slosh=3)          # 4 modes: swing + 3 sloshing
    cmd = msic_command(plant, 3)
    t = record_times(6.0, 1e-3)                            # 6 s at 1 kHz: 6001 samples
    # the drive's playback: one breakpoint per 1 ms tick for the whole 6 s (step edges kept)
    edges = np.unique(np.concatenate((np.arange(0.0, 6.0 + 5e-4, 1e-3), cmd.profile.t)))
    grid = Profile(edges, cmd.profile.accel(0.5 * (edges[:-1] + edges[1:])))
    print(f"plant: {plant.n_modes} modes, "
          + ", ".join(f"{w:.3f}" for w in plant.freqs) + " rad/s")
    print(f"command: {cmd.label}, {cmd.m} steps, tau_a = {cmd.tau_a:.4f} s, T = {cmd.T:.4f} s; "
          f"record {t.size} samples at 1 kHz; tick grid {grid.a.size} intervals")

    best_s, med_s, r_steps = timed(lambda: simulate(plant, cmd.profile, t), 50)
    best_g, med_g, r_grid = timed(lambda: simulate(plant, grid, t), 50)
    best_o, med_o, r_ode = timed(lambda: simulate_linear_ode(plant, cmd.profile, t, rtol=1e-9),
                                 3)
    best_r, _, r_raw = timed(lambda: simulate_linear_ode(plant, grid, t, rtol=1e-9,
                                                         merge=False), 1)
    best_n, _, _ = timed(lambda: simulate_nonlinear(plant, cmd.profile, t, rtol=1e-9), 1)
    dev = max(float(np.max(np.abs(getattr(r_grid, k) - getattr(ref, k)))
                    / np.max(np.abs(getattr(ref, k))))
              for k in ("theta", "eta_rel") for ref in (r_ode, r_raw))
    dev_g = float(np.max(np.abs(r_grid.theta - r_steps.theta)) / np.max(np.abs(r_steps.theta)))
    print(f"closed form, step profile : best {1e3 * best_s:7.3f} ms  median {1e3 * med_s:7.3f} ms")
    print(f"closed form, 1 kHz grid   : best {1e3 * best_g:7.3f} ms  median {1e3 * med_g:7.3f} ms"
          f"   (target < 5 ms)")
    print(f"solve_ivp DOP853 rtol 1e-9: best {1e3 * best_o:7.1f} ms  median {1e3 * med_o:7.1f} ms"
          f"   (linear, one solve per constant-acceleration interval)")
    print(f"solve_ivp, every 1 ms tick: {1e3 * best_r:7.1f} ms   (the grid taken as given: "
          f"{grid.a.size} restarts)")
    print(f"solve_ivp nonlinear       : {1e3 * best_n:7.1f} ms")
    print(f"ratio solve_ivp / closed form: {best_o / best_s:6.0f}x on the steps (best of each), "
          f"{med_o / med_s:6.0f}x (medians); {best_r / best_g:6.0f}x on the tick grid   "
          "(target >= 100x)")
    print(f"max relative disagreement closed form vs solve_ivp: {dev:.2e}; "
          f"grid vs steps: {dev_g:.2e}")

    # Figure 15 over both parameters at once: design at nominal, 50 x 50 plants
    nominal = modal_model(CraneParams(), 6)
    design = msic_command(nominal, 3)
    hs = 0.025 * np.linspace(0.5, 1.5, 50)
    ls = 0.375 * np.linspace(0.5, 1.5, 50)
    plants = [CraneParams(h=float(h), l=float(x)) for h in hs for x in ls]
    t0 = time.perf_counter()
    res = sweep_vib_amp(design.profile, plants, n_slosh=6)
    dt = time.perf_counter() - t0
    va = res.vib_amp.reshape(50, 50)
    i, j = np.unravel_index(np.argmin(va), va.shape)
    print(f"50 x 50 (h, l) sweep, 7 modes, 801 samples each: {dt:.2f} s "
          f"({1e3 * dt / len(plants):.2f} ms per plant; target < 10 s)")
    print(f"  Eq. 14 vib_amp: min {va.min():.4f} at h = {1e3 * hs[i]:.1f} mm, l = "
          f"{1e2 * ls[j]:.1f} cm; max {va.max():.4f}; nominal-adjacent "
          f"{va[24, 24]:.4f} (h = {1e3 * hs[24]:.2f} mm, l = {1e2 * ls[24]:.2f} cm)")


if __name__ == "__main__":
    main()
