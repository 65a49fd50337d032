"""CANopen bridge timing on python-can's virtual bus, the virtual drive in the same process.

    .venv/bin/python bench/bench_hil.py [--seconds 10] [--rate 1000] [--json]

Streams ~10 s at 1 kHz (RPDO + SYNC per cycle, the drive's three TPDOs back) and
prints the SYNC period jitter (p50/p99/max of |t_k - t_{k-1} - T|), missed
deadlines (sent > T/2 late), the bridge thread's CPU (the drive thread
excluded) and the bus load, each against its target; the same with the SYNC
from a periodic task of the bus (``--sync kernel``: on the virtual bus
python-can's thread timer, on SocketCAN the kernel's broadcast manager, for
which see bench_sync_guest.py); then the highest rate the bridge sustains (2 s
runs) with p99 jitter < 10 % of the period, no missed deadline and no lost
frame.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import queue
import time

import numpy as np

from msic_hil.master.commission.options import BridgeOptions
from msic_hil.run.testing import move_table, run_embedded

TARGET_P99_S = 0.5e-3
TARGET_CPU = 0.5


def host_baseline(seconds: float = 3.0, period: float = 1e-3) -> dict[str, float]:
    """The same absolute-deadline wait with no CAN at all: what this host allows."""
    q: queue.Queue[None] = queue.Queue()
    t0, ts = time.perf_counter(), []
    for n in range(int(seconds / period)):
        d = t0 + n * period
        while (rem := d - time.perf_counter()) > 0:
            with contextlib.suppress(queue.Empty):
                q.get(timeout=rem)
        ts.append(time.perf_counter())
    j = np.abs(np.diff(ts) - period)
    return {"p50_s": float(np.percentile(j, 50)), "p99_s": float(np.percentile(j, 99)),
            "max_s": float(j.max())}


def distance_for(seconds: float) -> float:
    # an MSIC move at v_max = 0.4 m/s takes about d / 0.4 + 0.35 s; keep 0.5 s of settle
    return max(0.05, 0.4 * (seconds - 0.5 - 0.35))


def stream(seconds: float, rate: float, sync: str = "bridge") -> dict[str, float]:
    tab = move_table(distance_for(seconds), rate=rate)
    t0 = time.process_time()
    run = run_embedded(tab, options=BridgeOptions(settle_s=0.5, sync=sync))
    proc_cpu = time.process_time() - t0
    s = run.summary
    return {"rate_hz": rate, "cycles": s.ticks_streamed, "wall_s": s.wall_s,
            "jitter_p50_s": s.jitter_p50_s, "jitter_p99_s": s.jitter_p99_s,
            "jitter_max_s": s.jitter_max_s, "lateness_max_s": s.lateness_max_s,
            "missed_deadlines": s.missed_deadlines, "frames_lost": s.frames_lost,
            "frames_rejected": s.frames_rejected, "bridge_cpu": s.cpu_s / s.wall_s,
            "process_cpu": proc_cpu / s.wall_s, "bus_load": s.bus_load,
            "stopped": s.stop_reason}


def sustained(rates: list[float], seconds: float) -> tuple[float | None, list[dict]]:
    best, rows = None, []
    for r in rates:
        row = stream(seconds, r)
        rows.append(row)
        ok = (row["jitter_p99_s"] < 0.1 / r and row["frames_lost"] == 0
              and row["stopped"] is None)
        row["ok"] = ok
        if ok:
            best = r
        elif best is not None:
            break
    return best, rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    base = host_baseline()
    main_run = stream(a.seconds, a.rate)
    kernel = stream(min(a.seconds, 5.0), a.rate, "kernel")
    best, rows = sustained([100, 250, 500, 1000, 1500, 2000, 3000, 4000, 5000, 8000, 10000],
                           2.0)
    if a.json:
        print(json.dumps({"run": main_run, "kernel_sync": kernel, "highest_rate_hz": best,
                          "sweep": rows, "host_baseline": base}))
        return
    m = main_run
    print(f"{m['cycles']} cycles at {m['rate_hz']:g} Hz in {m['wall_s']:.2f} s (virtual bus)")
    print(f"  jitter p50 {m['jitter_p50_s'] * 1e6:7.1f} us   p99 {m['jitter_p99_s'] * 1e6:7.1f} us"
          f" (target < {TARGET_P99_S * 1e6:.0f} us: ratio {m['jitter_p99_s'] / TARGET_P99_S:.2f})"
          f"   max {m['jitter_max_s'] * 1e6:7.1f} us")
    print(f"  missed deadlines {m['missed_deadlines']}, lost frames {m['frames_lost']} "
          f"(target 0), rejected {m['frames_rejected']}")
    print(f"  bridge CPU {m['bridge_cpu'] * 100:.1f} % of one core (target < "
          f"{TARGET_CPU * 100:.0f} %: ratio {m['bridge_cpu'] / TARGET_CPU:.2f}); whole process "
          f"incl. the drive thread {m['process_cpu'] * 100:.1f} %")
    print(f"  bus load {m['bus_load'] * 100:.1f} % at 1 Mbit/s")
    k = kernel
    print(f"SYNC by a periodic task of the bus (python-can's thread timer here): p99 "
          f"{k['jitter_p99_s'] * 1e6:.1f} us, max {k['jitter_max_s'] * 1e6:.1f} us, missed "
          f"RPDO windows {k['missed_deadlines']}, lost {k['frames_lost']}, stopped: "
          f"{k['stopped'] or 'no'}")
    for r in rows:
        print(f"  rate {r['rate_hz']:6g} Hz: p99 {r['jitter_p99_s'] * 1e6:7.1f} us "
              f"({r['jitter_p99_s'] * r['rate_hz'] * 100:5.1f} % of T), missed "
              f"{r['missed_deadlines']}, lost {r['frames_lost']}, bridge CPU "
              f"{r['bridge_cpu'] * 100:.0f} %  {'ok' if r['ok'] else 'FAIL'}")
    print(f"highest rate with p99 < 10 % of the period: {best} Hz")
    print(f"host baseline (the same deadline wait, no CAN, no drive): p50 "
          f"{base['p50_s'] * 1e6:.1f} us, p99 {base['p99_s'] * 1e6:.1f} us, max "
          f"{base['max_s'] * 1e6:.1f} us")


if __name__ == "__main__":
    main()
