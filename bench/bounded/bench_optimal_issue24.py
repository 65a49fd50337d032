"""Issue 24's HiGHS cases end to end: each written, each table through ``validate``.

The optimal digital command with a bound on sloshing (and swing) at 1 and 2 kHz, on the
default crane (3 designed modes) and the nominal move, at the default time limit (60 s):

- ``--rate 1000 --eta-max 0.0008``;
- ``--rate 2000 --eta-max 0.0009 --theta-max 0.06`` (the issue: HiGHS Status 4);
- ``--rate 2000 --eta-max 0.0009`` (the issue: Status 15).

One tick below the half-rate answer the bound is all but tight and HiGHS left the
yes-or-no LP undecided (its interior point: status 4 / 15 after 15-30 s); the search now
asks every count for the bound's tightest fraction (``optimal_spill_search.tightest``).
Before: the 2 kHz cases ran out of the 60 s, the 1 kHz one took 59 s and its ``validate``
solved the LPs again (64 s, then failed on the time limit); after (2 cores shared, load
4-6): 22-25, 43-45 and 25-34 s of wall, 10-13, 19-26 and 17-24 s of CPU, the same table
(CRC) every run, each PASS in ``validate`` in 1-2 s.

Prints per case: exit code, wall and CPU seconds of ``msic-codegen``, its first line, then
``validate``'s verdict, its regenerated and eta/theta lines, wall and CPU seconds.  Cases
run one at a time (the machine's load stretches the wall time, not the CPU time).
Run: .venv/bin/python bench/bounded/bench_optimal_issue24.py [--keep DIR]
"""

from __future__ import annotations

import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CASES = (("1khz_eta", ["--rate", "1000", "--eta-max", "0.0008"]),
         ("2khz_eta_theta", ["--rate", "2000", "--eta-max", "0.0009", "--theta-max", "0.06"]),
         ("2khz_eta", ["--rate", "2000", "--eta-max", "0.0009"]))
TOOL = Path(sys.executable).with_name("msic-codegen")


def timed(args: list[str]) -> tuple[subprocess.CompletedProcess[str], float, float]:
    """The run, its wall and its CPU seconds (user + system of the child)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run([str(TOOL), *args], capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return r, wall, cpu


def main() -> None:
    keep = sys.argv[sys.argv.index("--keep") + 1] if "--keep" in sys.argv else None
    folder = Path(keep or tempfile.mkdtemp(prefix="msic-bench-"))
    folder.mkdir(parents=True, exist_ok=True)
    for name, opts in CASES:
        out = folder / f"{name}.h"
        r, wall, cpu = timed(["--quantize", "optimal", *opts, "-o", str(out)])
        first = (r.stdout or r.stderr).splitlines()[:1]
        print(f"{name}: {' '.join(opts)}\n  codegen exit {r.returncode}, {wall:.1f} s wall, "
              f"{cpu:.1f} s CPU: {first[0][:150] if first else ''}")
        if r.returncode != 0:
            continue
        v, wall, cpu = timed(["validate", str(out)])
        lines = [x.strip()[:150] for x in v.stdout.splitlines()
                 if x.startswith(str(out)) or "regenerated" in x or "eta_max" in x
                 or "theta_max" in x or "FAIL" in x]
        print(f"  validate exit {v.returncode}, {wall:.1f} s wall, {cpu:.1f} s CPU")
        for x in lines:
            print(f"    {x}")


if __name__ == "__main__":
    main()
