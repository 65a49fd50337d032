"""Identification cost and accuracy against the record's length and rate.

Run: ``.venv/bin/python bench/bench_identify.py``.  Free responses of two modes
10 % apart (4.7 / 5.17 rad/s, zeta 0.01 / 0.02, amplitudes 1 / 0.7 in one
signal, as swing and first sloshing mode can be) with 5 % Gaussian sensor
noise.  Per row: the time (best of 3, seed 1), the peak Python memory
(tracemalloc), the decimation, the rms frequency error over seeds 0-4 of each
mode against its Cramer-Rao bound (the Fisher information J^T J / s^2 of the
exact model, computed here), and the ratios to the targets of issue 15:
<= 0.5 % frequency error (feasible only where the CRB is well below it), an
8 s record at 1 kHz in under 5 s and 200 MB; memory bounded whatever the
length (issue 11: a 100 000-sample record once needed a 37 GiB Hankel matrix).

Then the crane's own record (the paper's crane, msic.plant.model.slosh_model, pushed and
pulled 0.15 s each way, 8 s of theta and eta at 1 kHz, 5 % noise): every mode the
fit finds (n_modes None), and the output-error refinement with the push known
(msic.plant.identification.modal_input_fit), its time and the 1-sigma errors before and after.

Last, an external log's clock (msic.plant.identification.clock_align, then the output-error fit with
the delay as a parameter): the crane's theta and eta logged on a clock of its own for
14 s around a trapezoid move (0.4 s ramps at 1 m/s^2), 5 % noise, at 173 Hz and 1 kHz,
the delay searched over 2.2 s (a 2 s logger latency): time (best of 3) and the delay's
error against its standard error.
"""

from __future__ import annotations

import time
import tracemalloc

import numpy as np

from msic.errors import DesignError
from msic.plant.identification.identify import free_response_record, identify

W = np.array([4.7, 5.17])
Z = np.array([0.01, 0.02])
AMP = np.array([1.0, 0.7])
NOISE = 0.05
SEEDS = range(5)


def clean(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The signal, and the modes' (cos, sin) bases."""
    wd = W * np.sqrt(1 - Z**2)
    e = np.exp(-np.outer(t, Z * W))
    c, s = e * np.cos(np.outer(t, wd)), e * np.sin(np.outer(t, wd))
    return AMP[0] * c[:, 0] + AMP[1] * s[:, 1], c, s


def record(duration: float, rate: float, seed: int):
    t = np.arange(round(duration * rate)) / rate
    return free_response_record(t, clean(t)[0], noise=NOISE, seed=seed)


def crb(duration: float, rate: float) -> np.ndarray:
    """1-sigma CRB of w_n (rad/s) of both modes, offset and amplitudes unknown too."""
    t = np.arange(round(duration * rate)) / rate
    y, c, s = clean(t)
    a, b = np.array([AMP[0], 0.0]), np.array([0.0, AMP[1]])
    J = np.column_stack((-t[:, None] * (c * a + s * b), t[:, None] * (b * c - a * s),
                         np.ones_like(t), c[:, 0], s[:, 0], c[:, 1], s[:, 1]))
    sd = NOISE * np.sqrt(np.mean(y**2))
    cov = np.linalg.inv(J.T @ J) * sd**2
    sig, wd = Z * W, W * np.sqrt(1 - Z**2)
    out = np.empty(2)
    for k in range(2):
        g = np.array([sig[k], wd[k]]) / W[k]
        out[k] = np.sqrt(g @ cov[np.ix_([k, 2 + k], [k, 2 + k])] @ g)
    return out


def main() -> None:
    print(f"{'record':>16} {'samples':>8} {'dec':>4} {'time s':>7} {'peak MB':>8} "
          f"{'rms err % (w1, w2)':>19} {'CRB %':>13} {'err/CRB':>11} {'err/0.5 %':>11}")
    for duration, rate, target in ((4, 100, None), (4, 1000, None), (8, 1000, (5.0, 200.0)),
                                   (100, 1000, None)):
        rec = record(duration, rate, seed=1)
        best = np.inf
        try:
            for _ in range(3):
                t0 = time.perf_counter()
                identify(rec, n_modes=2)
                best = min(best, time.perf_counter() - t0)
            tracemalloc.start()
            res = identify(rec, n_modes=2)
            peak = tracemalloc.get_traced_memory()[1] / 1e6
            tracemalloc.stop()
            err = np.array([identify(record(duration, rate, s), n_modes=2).freqs / W - 1
                            for s in SEEDS])
        except DesignError as exc:              # a row the method cannot resolve
            print(f"{duration:>5g} s @ {rate:>5g} Hz {rec.n:>8d}  not resolved: {exc}")
            continue
        rms = np.sqrt(np.mean(err**2, axis=0)) * 100
        bound = crb(duration, rate) / W * 100
        line = (f"{duration:>5g} s @ {rate:>5g} Hz {rec.n:>8d} {res.decimation:>4d} "
                f"{best:>7.3f} {peak:>8.1f} {rms[0]:>9.3f} {rms[1]:>9.3f} "
                f"{bound[0]:>6.3f} {bound[1]:>6.3f} {rms[0] / bound[0]:>5.2f} "
                f"{rms[1] / bound[1]:>5.2f} {rms[0] / 0.5:>5.2f} {rms[1] / 0.5:>5.2f}")
        if target:
            line += (f"   target < {target[0]:g} s, < {target[1]:g} MB: "
                     f"{best / target[0]:.2f}x, {peak / target[1]:.2f}x of it")
        print(line)


def crane_record() -> None:
    from msic.core.profile import Profile
    from msic.plant.identification.modal_input_fit import refine_identification
    from msic.plant.model.crane import CraneParams
    from msic.plant.model.simulate import modal_response
    from msic.plant.model.slosh_model import modal_model

    m = modal_model(CraneParams(), 4)
    kick = Profile(np.array([0.0, 0.15, 0.3]), np.array([1.0, -1.0]))
    t = 0.3 + np.arange(8001) / 1000.0
    q, _ = modal_response(kick, m.freqs, m.zetas, m.p, t)
    y = np.stack([m.coef(o) @ q for o in ("theta", "eta_rel")])
    rec = free_response_record(t, y, noise=NOISE, seed=1, names=("theta", "eta_rel"))
    best, best_oe = np.inf, np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        res = identify(rec)
        t1 = time.perf_counter()
        ref, ok, _ = refine_identification(res, rec.t, rec.signals, kick)
        best, best_oe = min(best, t1 - t0), min(best_oe, time.perf_counter() - t1)
    tracemalloc.start()
    identify(rec)
    peak = tracemalloc.get_traced_memory()[1] / 1e6
    tracemalloc.stop()
    print(f"\nthe crane's record, theta + eta, 8 s @ 1 kHz, 5 % noise: {res.freqs.size} modes "
          f"in {best:.2f} s, {peak:.1f} MB (target < 5 s, < 200 MB: {best / 5:.2f}x, "
          f"{peak / 200:.2f}x of it); output-error refinement {best_oe:.2f} s, "
          f"{'taken' if ok else 'not taken'}")
    print("  w (rad/s)      " + "  ".join(f"{w:8.4f}" for w in res.freqs))
    print("  1 sigma free %  " + "  ".join(f"{100 * s / w:7.4f}" for w, s in
                                          zip(res.freqs, res.freqs_std, strict=True)))
    print("  1 sigma refined " + "  ".join(f"{100 * s / w:7.4f}" for w, s in
                                          zip(ref.freqs, ref.freqs_std, strict=True)))


def clock_alignment() -> None:
    from msic.core.profile import Profile
    from msic.plant.identification.clock_align import align_clock
    from msic.plant.identification.modal_input_fit import fit_with_input
    from msic.plant.model.crane import CraneParams
    from msic.plant.model.simulate import modal_response
    from msic.plant.model.slosh_model import modal_model

    m = modal_model(CraneParams(), 4)
    move = Profile(np.array([0.0, 0.4, 3.75, 4.15]), np.array([1.0, 0.0, -1.0]))
    d = 12.345678
    print("\nan external log's clock: crane theta + eta, 14 s, 5 % noise, delay searched "
          "over 2.2 s")
    for rate in (173.0, 1000.0):
        tl = np.arange(int((d - 1) * rate), int((d + 13) * rate)) / rate
        q, _ = modal_response(move, m.freqs, m.zetas, m.p, tl - d)
        clean = np.stack([m.coef(o) @ q for o in ("theta", "eta_rel")])
        y = clean + NOISE * clean.std(axis=1, keepdims=True) * np.random.default_rng(
            1).standard_normal(clean.shape)
        free = tl >= d + 1.9 + 4.15
        ident = identify(free_response_record(tl[free] - tl[free][0], y[:, free],
                                              names=("theta", "eta_rel")))
        best_a, best_f = np.inf, np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            al = align_clock(tl, y, move, ident.freqs, ident.zetas, d - 0.3, d + 1.9,
                             ident.residual_rms)
            t1 = time.perf_counter()
            fit = fit_with_input(tl, y, move, ident.freqs, ident.zetas, delay=al.delay)
            best_a, best_f = min(best_a, t1 - t0), min(best_f, time.perf_counter() - t1)
        print(f"  {rate:6.0f} Hz, {tl.size} samples: align {best_a:.2f} s ({al.grid} delays, "
              f"contrast {al.contrast:.0f}), joint fit {best_f:.2f} s; delay error "
              f"{(fit.delay - d) * 1e3:+.3f} ms, its std {fit.delay_std * 1e3:.3f} ms "
              f"(ratio {abs(fit.delay - d) / fit.delay_std:.2f})")


if __name__ == "__main__":
    main()
    crane_record()
    clock_alignment()
