"""A stalled master under a SYNC it does not send: the kernel-SYNC lead, measured.

    .venv/bin/python bench/bench_stalled_master.py [--repeats 3] [--json]

The SYNC comes from a periodic task of the bus (python-can's timer thread on the
virtual bus, 20 ms; on SocketCAN the kernel's broadcast manager).  With 0x2007 the
bridge sends each target up to ``KERNEL_LEAD`` SYNCs ahead, so a stall of the master
(here 60 ms in the cruise) should cost nothing; without the lead (a drive that cannot
buffer) RPDO n goes after SYNC n-1 and a 45 ms stall skips one or two targets, which the
drive bridges by keeping its velocity (exact in the cruise).  Wall-clock behaviour, so a
bench and not a test: on a loaded host a stall longer than the lead shows here as missed
deadlines.  Prints, per case, skipped targets, missed deadlines, lost frames, the median
SYNC period and the final position error (counts), and whether each is what the design
promises.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from msic_hil.master.commission.options import BridgeOptions
from msic_hil.master.stream import cyclic
from msic_hil.run.testing import move_table, run_embedded


def case(lead: int, stall_s: float) -> dict[str, object]:
    """One 50 Hz stream of 0.8 m with the master stalled ``stall_s`` mid-cruise."""
    tab = move_table(0.8, rate=50.0)
    acc = np.abs(np.diff(tab.position_counts, 2))
    flat = np.flatnonzero(acc == 0)
    k0 = int(flat[len(flat) // 2])
    saved = cyclic.KERNEL_LEAD
    cyclic.KERNEL_LEAD = lead
    try:
        run = run_embedded(tab, options=BridgeOptions(settle_s=0.2, sync="kernel"),
                           on_cycle=lambda k: time.sleep(stall_s) if k == k0 else None)
    finally:
        cyclic.KERNEL_LEAD = saved
    s = run.summary
    out = {"lead": lead, "stall_s": stall_s, "skipped": len(run.bridge.skipped),
           "missed_deadlines": s.missed_deadlines, "frames_lost": s.frames_lost,
           "sync_period_median_s": float(np.median(np.diff(run.bridge.sync_times))),
           "final_position_error_counts": s.final_position_error_counts,
           "stop_reason": s.stop_reason}
    out["as_designed"] = bool(s.stop_reason is None and s.final_position_error_counts == 0
                              and ((lead and out["skipped"] == 0 and s.frames_lost == 0)
                                   or (not lead and 1 <= out["skipped"] <= 2)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    rows = [case(lead, stall) for _ in range(a.repeats)
            for lead, stall in ((cyclic.KERNEL_LEAD, 0.06), (0, 0.045))]
    if a.json:
        print(json.dumps(rows, indent=2))
        return
    for r in rows:
        print(f"lead {r['lead']}  stall {r['stall_s'] * 1e3:.0f} ms: skipped {r['skipped']}, "
              f"missed {r['missed_deadlines']}, lost {r['frames_lost']}, SYNC median "
              f"{r['sync_period_median_s'] * 1e3:.2f} ms, error "
              f"{r['final_position_error_counts']} counts  "
              f"{'as designed' if r['as_designed'] else 'NOT as designed'}")
    ok = sum(bool(r["as_designed"]) for r in rows)
    print(f"{ok}/{len(rows)} as designed")


if __name__ == "__main__":
    main()
