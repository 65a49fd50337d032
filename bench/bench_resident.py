"""CSP stream against drive-resident move, under the same injected host stalls and frame faults.

Run: ``.venv/bin/python bench/bench_resident.py`` (about a minute).  The default crane, the
nominal 1.5 m move at 1 kHz from a header with a planner (``--distance-range 0.005,1.5``),
bridge and virtual drive in this process on python-can's virtual bus, both in real time.
Faults, the same for both runs, counted from the stream's first tick: the host stalls for
0-8 ms (seeded) every 97 ticks, and for 40 ms (several periods) once; RPDO1 and SYNC
delayed behind 3 frames every 50; 10 % of the drive's TPDO1-3 (monitoring) dropped.
Printed per mode: the stop reason, the final position error, the residual swing and
sloshing against the offline prediction, and the frames lost.
"""

from __future__ import annotations

import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from msic_hil.master.commission.options import BridgeOptions
from msic_hil.master.commission.table import load_table
from msic_hil.protocol.faultbus import Fault
from msic_hil.run.testing import run_embedded


def faults() -> tuple[list[Fault], list[Fault]]:
    down = [Fault("delay", cob, k, lag=3) for cob in (0x201, 0x80) for k in range(25, 8000, 50)]
    up = [Fault("drop", cob, k) for cob in (0x181, 0x281, 0x381) for k in range(3, 8000, 10)]
    return down, up


def stalls() -> object:
    rng = random.Random(14)

    def on_cycle(k: int) -> None:
        if k == 1500:
            time.sleep(0.040)
        elif k % 97 == 0:
            time.sleep(rng.uniform(0.0, 0.008))
    return on_cycle


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        header = Path(tmp) / "drive_table.h"
        subprocess.run([sys.executable, "-m", "msic_codegen", "--rate", "1000", "--units",
                        "counts", "--distance-range", "0.005,1.5", "-o", str(header)],
                       check=True, capture_output=True)
        image = header.read_bytes()
        table = load_table(header)
        print(f"{'mode':>9} {'stopped':>30} {'final err':>9} {'swing rad':>11} {'predicted':>11} "
              f"{'slosh m':>11} {'predicted':>11} {'lost':>5}")
        for mode in ("csp", "resident"):
            down, up = faults()
            run = run_embedded(table, downlink=down, uplink=up, on_cycle=stalls(),
                               options=BridgeOptions(settle_s=1.35),
                               image=image if mode == "resident" else None)
            s = run.summary

            def f(x: float | None) -> str:
                return f"{x:11.6g}" if x is not None else f"{'-':>11}"
            print(f"{mode:>9} {str(s.stop_reason or 'ran to the end')[:30]:>30} "
                  f"{s.final_position_error_counts!s:>9} {f(s.residual_theta)} "
                  f"{f(s.predicted_residual_theta)} {f(s.residual_eta)} "
                  f"{f(s.predicted_residual_eta)} {s.frames_lost:>5}")
            if s.residual_theta is not None and s.predicted_residual_theta:
                print(f"{'':>9} residual / prediction: swing "
                      f"{s.residual_theta / s.predicted_residual_theta:.12f}, sloshing "
                      f"{s.residual_eta / s.predicted_residual_eta:.12f}")


if __name__ == "__main__":
    main()
