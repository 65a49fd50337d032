"""SYNC jitter of the kernel broadcast manager (BCM) against a Python timer, in the vcan guest.

    .venv/bin/python bench/bench_sync_guest.py [--period 0.001] [--seconds 10] [--json]

The bridge produces the CANopen SYNC (0x80, no data) with python-can's ``send_periodic``, which
on socketcan hands the cycle to the kernel broadcast manager, so the SYNC period does not depend
on the Python process being scheduled on time. This script checks that claim on a real SocketCAN
``vcan0``: (a) a BCM periodic SYNC as seen by a raw socketcan receiver, from the frames' kernel
receive timestamps (``msg.timestamp``); (b) the guest's own timer baseline, a Python loop
sleeping to absolute deadlines ``t0 + n * period`` (``time.perf_counter``) and recording its
wake-up times. For both: p50/p99/max of ``|dt - period|``, the count of intervals longer than
1.5 periods and the mean interval, then the ratio of the p99 values. The BCM re-arms its timer
from the moment it fires (now + period), so its latency adds to every period: a late guest
shows as a mean interval above the period, where the absolute-deadline loop does not drift.

This machine's kernel has no SocketCAN, so run on the host the script re-invokes itself inside
the emulated guest through ``../shared/vcan-vm/run`` (relative to the repo root; the ``VCAN_VM``
environment variable overrides it) with ``--inner`` and relays its output and exit status.
The guest is emulated (no KVM): its figures show the BCM against Python on the same slow machine,
not what real hardware reaches.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import can
import numpy as np

SYNC_ID = 0x80


def stats(times: list[float], period: float) -> dict[str, float | int]:
    """p50/p99/max of |dt - period| over successive times, and the intervals > 1.5 periods."""
    dt = np.diff(np.asarray(times, dtype=float))
    j = np.abs(dt - period)
    return {
        "p50_s": float(np.percentile(j, 50)),
        "p99_s": float(np.percentile(j, 99)),
        "max_s": float(j.max()),
        "late": int(np.count_nonzero(dt > 1.5 * period)),
        "mean_s": float(dt.mean()),
    }


def measure_bcm(channel: str, period: float, n: int) -> list[float]:
    """Kernel receive timestamps of n + 1 SYNC frames sent by a BCM periodic task."""
    filters = [{"can_id": SYNC_ID, "can_mask": 0x7FF, "extended": False}]
    with (
        can.Bus(interface="socketcan", channel=channel) as tx,
        can.Bus(interface="socketcan", channel=channel, can_filters=filters) as rx,
    ):
        # a deep receive queue, so a slow Python reader does not drop frames it reads late
        for opt in (getattr(socket, "SO_RCVBUFFORCE", 33), socket.SO_RCVBUF):
            try:
                rx.socket.setsockopt(socket.SOL_SOCKET, opt, 8 << 20)
                break
            except OSError:
                continue
        sync = can.Message(arbitration_id=SYNC_ID, data=b"", is_extended_id=False)
        task = tx.send_periodic(sync, period)
        try:
            ts: list[float] = []
            while len(ts) < n + 1:
                msg = rx.recv(timeout=max(1.0, 100 * period))
                if msg is None:
                    raise RuntimeError(f"no SYNC received on {channel} after {len(ts)} frames")
                if msg.arbitration_id == SYNC_ID and msg.dlc == 0:
                    ts.append(msg.timestamp)
        finally:
            task.stop()
    return ts


def measure_timer(period: float, n: int) -> list[float]:
    """Wake-up times of a loop sleeping to the absolute deadlines t0 + k * period."""
    ts: list[float] = []
    t0 = time.perf_counter() + period
    for k in range(n + 1):
        rem = t0 + k * period - time.perf_counter()
        if rem > 0:
            time.sleep(rem)
        ts.append(time.perf_counter())
    return ts


def inner(args: argparse.Namespace) -> int:
    n = max(2, round(args.seconds / args.period))
    bcm = stats(measure_bcm(args.channel, args.period, n), args.period)
    timer = stats(measure_timer(args.period, n), args.period)
    if args.json:
        keys = ("p50_s", "p99_s", "max_s", "late")
        out: dict[str, float | int] = {f"bcm_{k}": bcm[k] for k in keys}
        out |= {f"timer_{k}": timer[k] for k in keys}
        out |= {"period_s": args.period, "samples": n}
        print(json.dumps(out))
        return 0
    print(f"period {args.period * 1e3:g} ms, {n} intervals each, |dt - T| in us")
    print(f"{'source':<22}{'p50':>10}{'p99':>10}{'max':>10}{'>1.5T':>8}{'mean dt':>10}")
    for name, s in (("BCM SYNC (raw rx ts)", bcm), ("timer loop (sleep)", timer)):
        us = [f"{s[k] * 1e6:>10.1f}" for k in ("p50_s", "p99_s", "max_s")]
        print(f"{name:<22}{''.join(us)}{s['late']:>8d}{s['mean_s'] * 1e6:>10.1f}")
    ratio = bcm["p99_s"] / timer["p99_s"] if timer["p99_s"] > 0 else float("inf")
    print(f"p99 ratio BCM / timer: {ratio:.3f}")
    return 0


def outer(argv: list[str], seconds: float) -> int:
    root = Path(__file__).resolve().parents[1]
    runner = os.environ.get("VCAN_VM") or str(root.parent / "shared" / "vcan-vm" / "run")
    env = dict(os.environ)
    env.setdefault("VCAN_VM_TIMEOUT", str(int(max(900, 4 * seconds + 300))))
    cmd = [runner, "--", sys.executable, str(Path(__file__).resolve()), *argv, "--inner"]
    try:
        return subprocess.run(cmd, cwd=root, env=env, check=False).returncode
    except OSError as e:
        print(f"cannot run the vcan guest {runner}: {e}", file=sys.stderr)
        return 125


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--period", type=float, default=1e-3, help="SYNC period in s (1 ms)")
    p.add_argument("--seconds", type=float, default=10.0, help="duration of each series (10 s)")
    p.add_argument("--channel", default="vcan0", help="SocketCAN channel in the guest")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--inner", action="store_true", help="measure here (inside the guest)")
    args = p.parse_args(argv)
    if args.period <= 0 or args.seconds <= 0:
        p.error("--period and --seconds must be positive")
    if args.inner:
        return inner(args)
    return outer([a for a in argv if a != "--inner"], args.seconds)


if __name__ == "__main__":
    sys.exit(main())
