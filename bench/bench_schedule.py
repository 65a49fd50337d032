"""The planner's gain schedule over h/W 0.1-0.4 (the paper's Table 2 range): residual bound vs grid.

Run: ``.venv/bin/python bench/bench_schedule.py`` (about a minute).  First the stage
gain (``--stage-gain``): the move time of five distances and the worst stage's residual
(any move, amplitude * w / v) when every mode is 5 % above its design value.  Then, for
each robust variant and stage gain, the worst residual any planned move (5 mm to 1.5 m, the
nominal limits, 1 kHz) leaves between grid points of h/W 0.1-0.4 at l/H = 3, on the crane
model's three lowest modes (amplitude * w / v; 1: an unshaped move's), for uniform grids of
POINTS values, and the fewest points that keep it under 5 %.  The figures are
:func:`msic.studies.schedule.build_schedule`'s, the same the header states; ``docs/planner.md``
quotes this output.
"""

from __future__ import annotations

import time

from msic.io.spec import DesignSpec
from msic.plant.model.crane import RATIOS
from msic.studies.schedule import build_schedule, grid_axis
from msic_codegen.spec.table_spec import PlantModes

POINTS = (2, 4, 7, 10, 13, 16, 24, 32, 48, 64)
CASES = (("zv", 2.0, (-0.3, 0.5)), ("zv", 1.2, (-0.3, 0.5)), ("zvd", 2.0, (-0.3, 0.5)),
         ("zvd", 1.2, (-0.3, 0.5)), ("ei", 2.0, (-0.3, 0.5)), ("ei", 2.0, (-0.1, 0.1)))
BOUND = 0.05


def model_at(h: float, lv: float):
    m = PlantModes(h, lv, 3).model()
    return m.freqs, m.zetas


def gain_table() -> None:
    """Short-move time against the stage gain cap (MSIC-ZV, nominal crane), and robustness."""
    import numpy as np

    from msic.grid.stages import StageSet, choose_stages, stage_ticks
    from msic.studies.schedule import stage_bound

    w, z = model_at(0.1, 3.0)
    dm = DesignSpec(tuple(w), tuple(z), "zv", None, (-0.3, 0.5), None).modes()
    dists = (0.005, 0.02, 0.1, 0.4, 1.5)
    print("| stage gain | stages | " + " | ".join(f"T {d:g} m, ticks" for d in dists)
          + " | worst stage at +5 % w |")
    print("|---|---|" + "---|" * len(dists) + "---|")
    for gain in (1.2, 1.5, 2.0, 3.0, 5.0, 1e3):
        st = choose_stages(dm, 1000, 1.0, 0.4, 0.005, 1.5, gain_max=gain)
        T = stage_ticks(np.asarray(st.ns), st.m, st.v_lim, 1000, np.asarray(dists)).min(axis=1)
        one = [StageSet(1000, dm, (n,), st.shapes[j:j + 1], st.v_lim[j:j + 1], 0, 0, 0, 0)
               for j, n in enumerate(st.ns)]
        rob = max(float(np.max(stage_bound(o, w * 1.05, z))) for o in one)
        print(f"| {gain:g} | {len(st.ns)} | " + " | ".join(str(int(t)) for t in T)
              + f" | {rob:.3g} |")
    print()


def main() -> None:
    gain_table()
    print(f"| variant | stage gain | {' | '.join(str(k) for k in POINTS)} | fewest for "
          f"{BOUND:g} |")
    print("|---|---|" + "---|" * len(POINTS) + "---|")
    t0 = time.perf_counter()
    for robust, gain, band in CASES:
        def design(w, z, robust=robust, band=band):
            return DesignSpec(tuple(w), tuple(z), robust, None, band, None).modes()

        cells, fewest = [], "> 64"
        for k in POINTS:
            s = build_schedule(design, model_at, grid_axis("schedule", 0.1, 0.4, k,
                                                           RATIOS["h_over_w"]),
                               (3.0,), 1000, 1.0, 0.4, 0.005, 1.5, gain_max=gain)
            cells.append(f"{s.residual:.3g}")
            if fewest == "> 64" and s.residual <= BOUND:
                lo = POINTS[POINTS.index(k) - 1] if POINTS.index(k) else 1
                for j in range(lo + 1, k + 1):      # the exact fewest between two columns
                    sj = build_schedule(design, model_at, grid_axis(
                        "schedule", 0.1, 0.4, j, RATIOS["h_over_w"]), (3.0,), 1000, 1.0,
                        0.4, 0.005, 1.5, gain_max=gain)
                    if sj.residual <= BOUND:
                        fewest = f"{j} (h/W step {0.3 / (j - 1):.3g})"
                        break
        name = robust + ("" if band == (-0.3, 0.5) else f" band {band[0]:g},{band[1]:g}")
        print(f"| {name} | {gain:g} | {' | '.join(cells)} | {fewest} |", flush=True)
    print(f"\n{time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
