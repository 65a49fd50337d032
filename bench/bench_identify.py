"""Identification cost and accuracy against the record's length and rate.

Run: ``.venv/bin/python bench/bench_identify.py``.  Free responses of the
crane model (swing and first sloshing mode, 10 % apart here as at h/W 0.1)
with 5 % Gaussian sensor noise, one seed per row; prints the time (best of
repeats), the peak Python memory (tracemalloc), the decimation, and the worst
frequency error of the two modes.  Targets: bounded memory whatever the
length (issue 11: a 100 000-sample record once needed a 37 GiB Hankel
matrix); an 8 s record at 1 kHz in under 5 s and 200 MB (issue 15).
"""

from __future__ import annotations

import time
import tracemalloc

import numpy as np

from msic.errors import DesignError
from msic.plant.identify import free_response_record, identify

W = np.array([4.7, 5.17])
Z = np.array([0.01, 0.02])


def record(duration: float, rate: float, seed: int):
    t = np.arange(round(duration * rate)) / rate
    wd = W * np.sqrt(1 - Z**2)
    e = np.exp(-np.outer(t, Z * W))
    y = e[:, 0] * np.cos(wd[0] * t) + 0.7 * e[:, 1] * np.sin(wd[1] * t)
    return free_response_record(t, y, noise=0.05, seed=seed)


def main() -> None:
    print(f"{'record':>16} {'samples':>8} {'dec':>4} {'time s':>8} {'peak MB':>8} "
          f"{'max |err| %':>11}")
    for duration, rate, target in ((4, 100, None), (4, 1000, None), (8, 1000, (5.0, 200.0)),
                                   (100, 1000, None)):
        rec = record(duration, rate, seed=1)
        best = np.inf
        try:
            for _ in range(3):
                t0 = time.perf_counter()
                res = identify(rec, n_modes=2)
                best = min(best, time.perf_counter() - t0)
        except DesignError as exc:              # a row the method cannot resolve yet
            print(f"{duration:>5g} s @ {rate:>5g} Hz {rec.n:>8d}  not resolved: {exc}")
            continue
        tracemalloc.start()
        identify(rec, n_modes=2)
        peak = tracemalloc.get_traced_memory()[1] / 1e6
        tracemalloc.stop()
        err = float(np.max(np.abs(res.freqs / W - 1))) * 100
        line = (f"{duration:>5g} s @ {rate:>5g} Hz {rec.n:>8d} {res.decimation:>4d} "
                f"{best:>8.3f} {peak:>8.1f} {err:>11.3f}")
        if target:
            line += (f"   target < {target[0]:g} s, < {target[1]:g} MB: "
                     f"{best / target[0]:.2f}x, {peak / target[1]:.2f}x of it")
        print(line)


if __name__ == "__main__":
    main()
