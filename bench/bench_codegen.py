"""msic-codegen timing (process start to file written) and header sizes.

Prints each figure, its target and the ratio target / measured (> 1 meets it);
sizes are printed for information (no target).
Run: .venv/bin/python bench/bench_codegen.py
"""

from __future__ import annotations

import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def command() -> list[str]:
    """The installed console script if there is one, else ``python -m msic_codegen``."""
    script = Path(sys.executable).with_name("msic-codegen")
    return [str(script)] if script.exists() else [sys.executable, "-m", "msic_codegen"]


def timed(args: list[str], repeat: int = 5, ok=(0,)) -> float:
    """Median wall time of a whole process, start to exit."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = subprocess.run([*command(), *args], capture_output=True, text=True, cwd=ROOT,
                             env=env)
        times.append(time.perf_counter() - t0)
        if res.returncode not in ok:
            raise SystemExit(f"{args}: exit {res.returncode}\n{res.stderr}")
    return statistics.median(times)


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "drive_table.h"
        rows = [
            ("msic-codegen --rate 1000 -o drive_table.h", timed(["--rate", "1000", "-o",
                                                                  str(out)]), 1.0),
            ("msic-codegen ... --units counts --format both",
             timed(["--rate", "1000", "--units", "counts", "--format", "both", "-o",
                    str(Path(tmp) / "both.h")]), 1.0),
            ("msic-codegen ... --quantize optimal (per-tick LP)",
             timed(["--rate", "1000", "--quantize", "optimal", "-o",
                    str(Path(tmp) / "optimal.h")], 3), float("nan")),
            ("msic-codegen validate drive_table.h", timed(["validate", str(out)]), 1.0),
            ("msic-codegen validate both.h (5137 setpoints)",
             timed(["validate", str(Path(tmp) / "both.h")]), 1.0),
        ]
        if shutil.which("cc") or shutil.which("gcc"):
            rows.append(("msic-codegen validate both.h --compile",
                         timed(["validate", str(Path(tmp) / "both.h"), "--compile"], 3),
                         float("nan")))
        print(f"{'what':52s} {'measured':>10s} {'target':>8s} {'ratio':>7s}")
        for name, t, target in rows:
            tgt = f"{target:7.2f}s" if target == target else "      -"
            ratio = f"{target / t:7.2f}" if target == target else "      -"
            print(f"{name:52s} {t:9.3f}s {tgt} {ratio}")

        print(f"\n{'header size (bytes)':52s} {'1 kHz':>10s} {'10 kHz':>10s}")
        for label, extra in (("steps, float", []), ("steps, int32 counts", ["--units", "counts"]),
                             ("samples, float", ["--format", "samples"]),
                             ("samples, int32 counts", ["--format", "samples", "--units",
                                                         "counts"]),
                             ("both, int32 counts", ["--format", "both", "--units", "counts"])):
            sizes = []
            for rate in ("1000", "10000"):
                p = Path(tmp) / f"s{rate}.h"
                timed(["--rate", rate, "-o", str(p), *extra], 1)
                sizes.append(p.stat().st_size)
            print(f"{label:52s} {sizes[0]:10d} {sizes[1]:10d}")


if __name__ == "__main__":
    main()
