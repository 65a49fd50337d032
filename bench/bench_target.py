"""Drive tables on the emulated Cortex-M4F and M0: instructions per tick, flash and RAM.

Run: ``.venv/bin/python bench/bench_target.py`` (needs arm-none-eabi-gcc with newlib and
qemu-system-arm; ``.ci/run`` installs them).  For the default table as int32 counts and
as double, each board (:data:`msic_codegen.verify.target.TARGETS`) runs the C player over the
whole move under ``qemu -icount shift=0`` (one virtual nanosecond per instruction) and
reads SysTick around the loop; a calibration loop of a known instruction count gives the
instructions per SysTick count, so the figure is instructions, not host time.  Flash and
RAM are the linked program's less an empty program's (table + player + what it pulls
from libgcc).  The run-time planner (``--distance-range``): instructions per tick of
``msic_move_next`` over the longest move, and per ``msic_plan`` (the longest and the
shortest move).  Target (issue 13): the int32 player under 150 instructions per tick on
the M4F.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from msic_codegen.header.render import template_text
from msic_codegen.verify.compile import C_FLAGS
from msic_codegen.verify.target import TARGET_FLAGS, TARGETS, TOOLS, linker_script

SYSTICK = """#include <stdint.h>
#include <stdio.h>
#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)
static uint32_t since(uint32_t t0) { return (t0 - SYST_CVR) & 0x00FFFFFFu; }
static void start(void) { SYST_RVR = 0x00FFFFFFu; SYST_CVR = 0u; SYST_CSR = 5u; }
"""
PLAY = """#include "{header}"
int main(void)
{{
    msic_player_t pl;
    msic_setpoint_t sp;
    uint32_t n = 0u, t0, loop, cal = 100000u, tc;
    volatile __typeof__(sp.pos) sink = 0;      /* a store of the setpoint, no conversion */
    start();
    tc = SYST_CVR;
    __asm volatile(".syntax unified\\n1: subs %0, %0, #1\\n\\tbne 1b" : "+l"(cal));
    tc = since(tc);
    t0 = SYST_CVR;
    msic_init(&pl);
    while (msic_next(&pl, &sp)) {{ sink = sp.pos; ++n; }}
    loop = since(t0);
    printf("%lu %lu %lu %d\\n", (unsigned long)n, (unsigned long)loop, (unsigned long)tc,
           (int)(sink != 0));
    return 0;
}}
"""
PLAN = """#include "{header}"
static uint32_t move(int32_t d, uint32_t *plan, uint32_t *n)
{{
    msic_move_t mv;
    msic_move_sp_t sp;
    uint32_t t0 = SYST_CVR, loop;
    volatile int32_t sink = 0;
    if (msic_plan(&mv, d) != MSIC_PLAN_OK) {{
        return 0u;
    }}
    *plan = since(t0);
    *n = 0u;
    t0 = SYST_CVR;
    while (msic_move_next(&mv, &sp) > 0) {{ sink = sp.pos; ++*n; }}
    loop = since(t0);
    return loop + (uint32_t)(sink != 0) * 0u;
}}
int main(void)
{{
    uint32_t cal = 100000u, tc, n1, n2, p1, p2, l1, l2;
    start();
    tc = SYST_CVR;
    __asm volatile(".syntax unified\\n1: subs %0, %0, #1\\n\\tbne 1b" : "+l"(cal));
    tc = since(tc);
    l1 = move(MSIC_DIST_MAX, &p1, &n1);
    l2 = move(-MSIC_DIST_MIN, &p2, &n2);
    printf("%lu %lu %lu %lu %lu %lu %lu\\n", (unsigned long)tc, (unsigned long)n1,
           (unsigned long)l1, (unsigned long)p1, (unsigned long)n2, (unsigned long)l2,
           (unsigned long)p2);
    return 0;
}}
"""
PLAN_RANGE = "0.005,1.5"
"""The planner's range in the bench, m: the nominal 1.5 m move down to 5 mm."""
EMPTY = SYSTICK + ("int main(void) { start(); printf(\"%lu\\n\", (unsigned long)since(0u)); "
                   "return 0; }\n")
FLAGS = [*C_FLAGS, *(f for f in TARGET_FLAGS if f not in ("-u", "_printf_float"))]
"""``validate --target``'s flags less float printf, which would put the soft-double library
in the empty baseline and hide what the double player pulls in."""


def build(d: Path, name: str, src: str, board: str) -> Path:
    tgt = TARGETS[board]
    (d / f"{name}.c").write_text(src)
    (d / "startup.c").write_text(template_text("target_startup.c"))
    (d / f"{board}.ld").write_text(linker_script(board))
    elf = d / f"{name}-{board}.elf"
    subprocess.run(["arm-none-eabi-gcc", *FLAGS, *tgt.cpu_flags, "-T", str(d / f"{board}.ld"),
                    str(d / "startup.c"), str(d / f"{name}.c"), "-o", str(elf)], check=True)
    return elf


def size(elf: Path) -> tuple[int, int]:
    text, data, bss = map(int, subprocess.run(["arm-none-eabi-size", str(elf)], check=True,
                                              capture_output=True, text=True
                                              ).stdout.splitlines()[1].split()[:3])
    return text + data, data + bss


def run(elf: Path, board: str) -> list[int]:
    out = subprocess.run(["qemu-system-arm", "-M", TARGETS[board].machine, "-icount",
                          "shift=0,align=off,sleep=off", "-nographic", "-monitor", "none",
                          "-semihosting-config", "enable=on,target=native", "-kernel", str(elf)],
                         check=True, capture_output=True, text=True, timeout=120).stdout
    return [int(x) for x in out.split()]


def main() -> None:
    missing = [t for t in TOOLS if shutil.which(t) is None]
    if missing:
        sys.exit("bench_target: missing " + ", ".join(missing))
    print(f"{'table':>12} {'board':>10} {'insn/tick':>10} {'flash B':>8} {'RAM B':>6}  note")
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        for label, args in (("int32 steps", ["--units", "counts"]), ("double steps", [])):
            header = d / f"{label.split()[0]}.h"
            subprocess.run([sys.executable, "-m", "msic_codegen", "--rate", "1000", *args, "-o",
                            str(header)], check=True, capture_output=True)
            for board in TARGETS:
                base = size(build(d, "empty", EMPTY, board))
                elf = build(d, header.stem, SYSTICK + PLAY.format(header=header), board)
                n, loop, cal = run(elf, board)[:3]
                per_count = 2 * 100000 / cal          # the calibration loop: 2 instructions
                ipt = loop * per_count / n
                flash, ram = (a - b for a, b in zip(size(elf), base, strict=True))
                note = ""
                if label.startswith("int32") and board == "cortex-m4":
                    note = f"target < 150: {ipt / 150:.2f}x of it"
                print(f"{label:>12} {board:>10} {ipt:>10.1f} {flash:>8d} {ram:>6d}  {note}")
        header = d / "planner.h"
        subprocess.run([sys.executable, "-m", "msic_codegen", "--rate", "1000", "--units",
                        "counts", "--distance-range", PLAN_RANGE, "-o", str(header)], check=True,
                       capture_output=True)
        for board in TARGETS:
            base = size(build(d, "empty", EMPTY, board))
            elf = build(d, "planner", SYSTICK + PLAN.format(header=header), board)
            cal, n1, l1, p1, n2, l2, p2 = run(elf, board)[:7]
            per_count = 2 * 100000 / cal
            flash, ram = (a - b for a, b in zip(size(elf), base, strict=True))
            note = (f"plan {p1 * per_count:.0f} insn (1.5 m), {p2 * per_count:.0f} (5 mm, "
                    f"{l2 * per_count / n2:.1f}/tick); range {PLAN_RANGE} m")
            if board == "cortex-m4":
                note += f"; target < 150: {l1 * per_count / n1 / 150:.2f}x of it"
            print(f"{'int32 planner':>12} {board:>10} {l1 * per_count / n1:>10.1f} {flash:>8d} "
                  f"{ram:>6d}  {note}")


if __name__ == "__main__":
    main()
