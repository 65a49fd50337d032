"""Section 4.2.1 and 4.3 of the paper as checks on the designer (numbers are checks only)."""

import math

import numpy as np
import pytest

from msic.baselines.torb import torb
from msic.core.fastest import fastest_tau_a
from msic.core.move import plan_move
from msic.core.nominal import NOMINAL_FREQS
from msic.core.robust import sensitivity_curve

W3 = NOMINAL_FREQS


def ceil2(x: float) -> float:
    return math.ceil(x * 100 - 1e-9) / 100


def test_fastest_three_modes_matches_section_4_2_1():
    move = plan_move(W3, a_max=1.0, v_max=0.4, distance=1.5)
    assert ceil2(move.tau_a) == pytest.approx(1.39)
    assert ceil2(move.T) == pytest.approx(5.14)
    # with the paper's rounded tau_a the move time is the paper's exactly
    assert plan_move(W3, 1.0, 0.4, 1.5, tau_a=1.39).T == pytest.approx(5.14, abs=1e-12)
    # the fastest command uses the full acceleration on its binding step
    assert move.stage.a_peak == pytest.approx(1.0, abs=1e-9)
    assert abs(move.stage.amplitudes[move.stage.binding_step - 1]) == pytest.approx(1.0, abs=1e-9)


def test_torb_time():
    assert torb(1.0, 0.4, 1.5).T == pytest.approx(4.15, abs=1e-12)
    prof = torb(1.0, 0.4, 1.5).profile
    assert prof.x_end == pytest.approx(1.5, abs=1e-12) and abs(prof.v_end) < 1e-15


def test_two_modes_is_shorter():
    r2 = fastest_tau_a(W3[:2], 1.0, 0.4)
    assert ceil2(r2.tau_a) == pytest.approx(1.32)
    assert r2.tau_a < fastest_tau_a(W3, 1.0, 0.4).tau_a


def test_zvd_on_first_two_modes_is_longer_and_flat():
    zv = fastest_tau_a(W3, 1.0, 0.4).command
    zvd = fastest_tau_a(W3, 1.0, 0.4, zvd_modes=[1, 2]).command
    assert zvd.m == 2 * 3 + 1 + 2 * 2
    assert zvd.tau_a > zv.tau_a
    eps = 1e-4
    for w in W3[:2]:
        r = np.array([1 - eps, 1.0, 1 + eps])
        c_zvd = sensitivity_curve(zvd.profile, [w], r).residual[0]
        c_zv = sensitivity_curve(zv.profile, [w], r).residual[0]
        # ZV's curve has a V-shaped zero (slope ~ O(1)); ZVD's is flat (quadratic: slope ~ eps)
        assert max(c_zv[0], c_zv[2]) / eps > 0.05
        assert max(c_zvd[0], c_zvd[2]) / eps < 1e-2 * max(c_zv[0], c_zv[2]) / eps
    # mode 3 has no derivative rows: still zero, but not flat
    c3 = sensitivity_curve(zvd.profile, [W3[2]], [1 - eps, 1 + eps]).residual[0]
    assert c3.max() / eps > 1e-3
