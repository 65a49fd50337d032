"""The planner's feed-forward in fixed point (issue 28 item 3): ``vel_q16``, ``acc_q32``.

Each setpoint carries the velocity as ``floor(v 2^16)`` (2^-16 count/tick) and the
acceleration as ``floor(a 2^32)`` (2^-32 count/tick^2), exact, with no division per tick:
the C follows ``floor(vf 2^16 / Q)`` by the held step's quotient and remainder, found by a
fixed 32-step shift-subtract when the step changes.  Checked: the Python twin against
exact rationals; the host C's every setpoint against the twin (the harness's hash covers
both words: every planned, min-ticks and stopped move; the boards run the same harness in
``test_codegen_target.py``); a C without the carry's correction fails the check.
"""

from __future__ import annotations

import math
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from msic.errors import InputError
from msic_codegen.header.reader import read_header
from msic_codegen.planner.stages import encode_stages, plan_counts, play_counts
from msic_codegen.planner.stop import play_stop, stop_counts
from msic_codegen.verify.compile import compile_check


def test_the_feed_forward_is_the_exact_floor_of_v_and_a(planner_header: Path) -> None:
    """vel_q16 = floor(v 2^16) and acc_q32 = floor(a 2^32) at every setpoint of a long, a short
    and a stopped move (exact rationals); summed over the move, the distance."""
    st = read_header(planner_header).stages
    for pb, q in [(play_counts(p), p.q) for p in (plan_counts(st, st.dist_max),
                                                   plan_counts(st, -7 * st.dist_min))] + \
            [(play_stop(stop_counts(plan_counts(st, st.dist_max // 3), 400)),
              plan_counts(st, st.dist_max // 3).q)]:
        k = np.linspace(0, pb.pos.size - 1, 97).astype(int)
        for i in k:
            v = Fraction(int(pb.vi[i])) + Fraction(int(pb.vf[i]), q)
            a = Fraction(int(pb.acc[i]), q)
            assert pb.vel_q16[i] == math.floor(v * 2**16)
            assert pb.acc_q32[i] == math.floor(a * 2**32)
        # the velocity is the position's rate: the sum of v over the move is the distance
        # (sum a = 0 from rest to rest), the setpoint its nearest count
        assert abs(sum(pb.vel_q16.tolist()) / 2**16 - int(pb.pos[-1])) <= \
            0.5 + pb.pos.size / 2**16


def test_host_c_writes_the_twins_feed_forward_and_a_wrong_carry_fails(
        planner_header: Path, tmp_path: Path) -> None:
    """The host build of the harness hashes vel_q16 and acc_q32 with every setpoint: identical
    to the twin over every move; the same C with the carry's 2^16 correction left out (a
    velocity that drifts up by 1.0 count/tick at each carry) is caught."""
    tab = read_header(planner_header)
    # (the good header's host build: test_codegen_planner.py, its hash over every setpoint)
    bad = tmp_path / "p.h"
    text = planner_header.read_text()
    needle = "            mv->u16 -= 65536;\n"
    assert text.count(needle) == 1
    bad.write_text(text.replace(needle, ""))
    res = compile_check(bad, tab)
    assert not res.ok and "D=" in res.reason      # (its bounds make the move invalid)


def test_a_scale_past_the_feed_forwards_range_is_refused() -> None:
    """a_max of 2^30 count/tick^2 or more would overflow a 2^32 in 64 bits: refused by name."""
    from msic.grid.stages import choose_stages
    from msic.io.spec import DesignSpec

    dm = DesignSpec((4.65, 6.47), (0.0, 0.0), "zv", None, (-0.3, 0.5)).modes()
    st = choose_stages(dm, 1000, 1.0, 0.4, 0.0001, 0.001)
    encode_stages(st, 2e12, 1.0, 0.4)                    # 2e6 count/tick^2: taken
    with pytest.raises(InputError) as e:
        encode_stages(st, 2e12, 1000.0, 0.4)             # 2e9 count/tick^2
    assert e.value.parameter == "counts_per_m" and "count/tick^2" in str(e.value)
