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

from msic_codegen.header.reader import read_header
from msic_codegen.header.render import template_text
from msic_codegen.planner.stages import plan_counts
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
AXIS = """#include "{header}"
/* the drive's state in RAM, as the tick interrupt holds it; each call through a function the
 * compiler may not inline into the measuring loop */
static msic_axis_t ax;
static msic_move_sp_t sp;
static msic_stop_t info;
static volatile int32_t sink;
static const unsigned char image_[] = {{ {image} }};   /* the header's own table image */
#define NOINLINE __attribute__((noinline))
NOINLINE static int c_none(void) {{ return 0; }}
NOINLINE static int c_plan(int32_t d) {{ return msic_plan_spare(&ax, d); }}
NOINLINE static int c_commit(void) {{ return msic_commit(&ax); }}
NOINLINE static int c_tick(void) {{ return msic_tick(&ax, &sp); }}
NOINLINE static int c_stop(void) {{ return msic_stop(&ax, &info); }}
NOINLINE static int c_load(void) {{ return msic_load_image(image_, sizeof image_); }}
#define TIME(dst, call) do {{ uint32_t t0_ = SYST_CVR; (void)(call); dst = since(t0_); }} while (0)
/* tick until the move ends (or `until` ticks): ticks, sum and most counts of one tick */
static void ticks(uint32_t until, uint32_t *n, uint32_t *sum, uint32_t *most)
{{
    uint32_t dt;
    int rc = 1;
    *n = *sum = *most = 0u;
    while (*n < until) {{
        uint32_t t0 = SYST_CVR;
        rc = c_tick();
        dt = since(t0);
        if (rc <= 0) {{
            break;
        }}
        sink = sp.pos;
        *sum += dt;
        *most = dt > *most ? dt : *most;
        ++*n;
    }}
}}
static void out(const char *tag, uint32_t a, uint32_t b, uint32_t c, uint32_t d)
{{
    printf("%s %lu %lu %lu %lu\\n", tag, (unsigned long)a, (unsigned long)b, (unsigned long)c,
           (unsigned long)d);
}}
#define REPS 64u
int main(void)
{{
    uint32_t cal = 100000u, tc, dt, o = 0u, p1 = 0u, p2 = 0u, c1 = 0u, sa = 0u, sc = 0u;
    uint32_t n, sum, most, i, n1, s1, m1;
    start();
    tc = SYST_CVR;
    __asm volatile(".syntax unified\\n1: subs %0, %0, #1\\n\\tbne 1b" : "+l"(cal));
    tc = since(tc);
    /* each call REPS times, summed: a SysTick count is tens of instructions on these boards */
    for (i = 0u; i < REPS; ++i) {{
        TIME(dt, c_none());
        o += dt;
        TIME(dt, c_plan(-MSIC_DIST_MIN));
        p2 += dt;
        TIME(dt, c_plan(MSIC_DIST_MAX));
        p1 += dt;
        TIME(dt, c_commit());
        c1 += dt;
        ax.taken_seq = ax.commit_seq;    /* as the tick takes it up (the old move had ended) */
    }}
    out("cal", tc, o, REPS, 0u);
    out("plan", p1, p2, c1, 0u);
    /* the whole longest move, tick by tick (the last commit above, not yet played) */
    ticks(0xFFFFFFFFu, &n1, &s1, &m1);
    out("long", n1, s1, m1, 0u);
    /* stops early in the acceleration (the longest search for a step boundary), then in the
     * cruise, each from a fresh move; then one stopped move's ticks */
    for (i = 0u; i < REPS; ++i) {{
        ticks(0xFFFFFFFFu, &n, &sum, &most);        /* the last move played out */
        (void)c_plan(MSIC_DIST_MAX);
        (void)c_commit();
        ticks(STOP_EARLY, &n, &sum, &most);
        TIME(dt, c_stop());
        sa += dt;
        ticks(0xFFFFFFFFu, &n, &sum, &most);
        (void)c_plan(MSIC_DIST_MAX);
        (void)c_commit();
        ticks(STOP_CRUISE, &n, &sum, &most);
        TIME(dt, c_stop());
        sc += dt;
    }}
    out("stop", sa, sc, 0u, 0u);
    ticks(0xFFFFFFFFu, &n, &sum, &most);
    (void)c_plan(MSIC_DIST_MAX);
    (void)c_commit();
    ticks(STOP_EARLY, &n, &sum, &most);
    (void)c_stop();
    ticks(0xFFFFFFFFu, &n, &sum, &most);
    out("stopped", n, sum, most, 0u);
    TIME(dt, c_load());
    out("load", dt, (uint32_t)c_load(), (uint32_t)sizeof image_, 0u);
    out("stopinfo", info.at, info.start, info.ticks, (uint32_t)info.end);
    return (int)(sink & 0);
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
                        "counts", "--distance-range", PLAN_RANGE, "-o", str(header), "--image",
                        str(d / "planner.bin")], check=True, capture_output=True)
        st = read_header(header).stages
        image = (d / "planner.bin").read_bytes()
        p = plan_counts(st, st.dist_max)
        early, cruise = 50, len(p.accel) * p.n + (p.N - len(p.accel) * p.n) // 2
        src = SYSTICK + f"#define STOP_EARLY {early}u\n#define STOP_CRUISE {cruise}u\n" + \
            AXIS.format(header=header, image=", ".join(str(b) for b in image))
        print(f"\nrun-time planner ({PLAN_RANGE} m, M = {st.m}, {len(st.ns)} stages): "
              "instructions per call, the axis static in RAM, each call not inlined, an empty "
              "call's cost taken off")
        print(f"{'board':>10} {'tick mean':>9} {'tick max':>8} {'plan':>11} {'commit':>6} "
              f"{'stop':>11} {'stopped tick':>12} {'load':>7} {'flash B':>8} {'RAM B':>6}")
        for board in TARGETS:
            base = size(build(d, "empty", EMPTY, board))
            elf = build(d, "planner", src, board)
            rows = {ln.split()[0]: [int(x) for x in ln.split()[1:]]
                    for ln in run_lines(elf, board)}
            tc, o_sum, reps = rows["cal"][:3]
            k = 2 * 100000 / tc                           # instructions per SysTick count
            o = o_sum / reps                              # an empty call, counts

            def per(c: float, times: float = 1.0) -> float:
                return (c / times - o) * k                # noqa: B023 (this board's)
            p1, p2, c1 = (per(x, reps) for x in rows["plan"][:3])
            n1, s1, m1 = rows["long"][:3]
            sa, sc = (per(x, reps) for x in rows["stop"][:2])
            ns, ss, _ = rows["stopped"][:3]
            at, start = rows["stopinfo"][:2]
            load, load_rc, image_bytes = rows["load"][:3]
            if load_rc != 0:
                sys.exit(f"bench_target: the image did not load on {board} ({load_rc})")
            flash, ram = (a - b for a, b in zip(size(elf), base, strict=True))
            print(f"{board:>10} {per(s1, n1):>9.1f} {per(m1):>8.0f} {p1:>5.0f}/{p2:<5.0f} "
                  f"{c1:>6.0f} {sa:>5.0f}/{sc:<5.0f} {per(ss, ns):>12.1f} {per(load):>7.0f} "
                  f"{flash:>8d} {ram:>6d}")
        print(f"(plan: {PLAN_RANGE.split(',')[1]} m / {PLAN_RANGE.split(',')[0]} m; stop: at "
              f"tick {early} of the acceleration (waits to tick {start}: the longest search) / "
              f"at tick {cruise}, in the cruise; stopped tick: the mean over the stopped move "
              f"from tick {at}; load: <p>_load_image of the header's own {len(image)}-byte "
              "image, once; flash and RAM: the program less an empty one, i.e. the library "
              "with the image loader, its tables, the image's RAM copy of the stages, the "
              "image itself and the measuring code)")


def run_lines(elf: Path, board: str) -> list[str]:
    out = subprocess.run(["qemu-system-arm", "-M", TARGETS[board].machine, "-icount",
                          "shift=0,align=off,sleep=off", "-nographic", "-monitor", "none",
                          "-semihosting-config", "enable=on,target=native", "-kernel", str(elf)],
                         check=True, capture_output=True, text=True, timeout=120).stdout
    return [ln for ln in out.splitlines() if ln.strip()]


if __name__ == "__main__":
    main()
