"""The seeded battery of issue 15: plant-model records, 5 % noise, errors against the CRB.

Records: the crane's modal model (``modal_model(CraneParams.from_ratios(h/W, l/H))``)
excited by a short push-pull of the jib (0.15 s each way), recorded for 4 s
from the end of the push (a free response), outputs theta and/or eta_rel, with
Gaussian noise of std ``NOISE`` x each signal's rms (as
:func:`msic.plant.identification.record.free_response_record`), noise seed = trial seed.

The Cramer-Rao bound is computed here, independently of ``msic.plant.identification.modal_fit``:
the Fisher information J^T diag(1/s^2) J of the exact model
y_s(t) = c_s + sum_k exp(-sigma_k t) (a_sk cos w_dk t + b_sk sin w_dk t) with its
analytic derivatives, at the true parameters, for the modes that carry at least
``CRB_SHARE`` of some signal's rms (weaker ones are nearly orthogonal to them
and would only make J^T J singular); the bound on w_n = |lambda| and
zeta = sigma / w_n by the delta method.

Run ``python tests/identify_battery.py`` for the table (cases, error / CRB, coverage).
"""

from __future__ import annotations

import re
import sys
from dataclasses import dataclass

import numpy as np
import pytest

from msic.core.profile import Profile
from msic.errors import DesignError
from msic.plant.identification import modal_fit
from msic.plant.identification.identify import free_response_record, identify
from msic.plant.identification.record import scaled_std
from msic.plant.model.crane import CraneParams
from msic.plant.model.simulate import modal_response
from msic.plant.model.slosh_model import modal_model

NOISE = 0.05
SHARE = 0.05
"""A mode must be found to the target when it carries this share of a signal's rms."""
CRB_SHARE = 0.002
KICK = Profile(np.array([0.0, 0.15, 0.3]), np.array([1.0, -1.0]))
DURATION = 4.0


@dataclass(frozen=True)
class Case:
    """A plant record: the true modes, the clean signals and each mode's part of them."""

    name: str
    t: np.ndarray
    clean: np.ndarray          # (S, n)
    parts: np.ndarray          # (S, K, n)
    freqs: np.ndarray
    zetas: np.ndarray
    outputs: tuple[str, ...]

    @property
    def share(self) -> np.ndarray:
        """(S, K): each mode's rms over the signal's rms."""
        return np.sqrt(np.mean(self.parts**2, axis=2)) / np.sqrt(
            np.mean(self.clean**2, axis=1))[:, None]

    @property
    def required(self) -> np.ndarray:
        """Modes held to the target: at least SHARE of some signal's rms."""
        return np.flatnonzero(np.max(self.share, axis=0) >= SHARE)

    def record(self, seed: int):
        return free_response_record(self.t, self.clean, noise=NOISE, seed=seed,
                                    names=self.outputs)


def plant_case(h_over_w: float, l_over_h: float, rate: float, outputs: tuple[str, ...],
               zetas: float | tuple[float, ...] = 0.02, n_slosh: int = 4,
               duration: float = DURATION) -> Case:
    m = modal_model(CraneParams.from_ratios(h_over_w, l_over_h), n_slosh, zetas=zetas)
    t = 0.3 + np.arange(round(duration * rate) + 1) / rate
    q, _ = modal_response(KICK, m.freqs, m.zetas, m.p, t)
    parts = np.stack([m.coef(o)[:, None] * q for o in outputs])
    name = f"h/W {h_over_w:g} l/H {l_over_h:g} {'+'.join(outputs)} {rate:g} Hz"
    return Case(name, t, parts.sum(axis=1), parts, m.freqs, m.zetas, outputs)


def crb(case: Case) -> tuple[np.ndarray, np.ndarray]:
    """1-sigma CRB of w_n and zeta of every mode (NaN for modes left out of the bound)."""
    keep = np.flatnonzero(np.max(case.share, axis=0) >= CRB_SHARE)
    keep = keep[case.freqs[keep] < np.pi / (case.t[1] - case.t[0])]
    w, z = case.freqs[keep], case.zetas[keep]
    sig, wd = z * w, w * np.sqrt(1 - z**2)
    s = case.t - case.t[0]
    e = np.exp(-np.outer(s, sig))
    c, sn = e * np.cos(np.outer(s, wd)), e * np.sin(np.outer(s, wd))
    S, K, n = case.clean.shape[0], keep.size, s.size
    noise = NOISE * np.sqrt(np.mean(case.clean**2, axis=1))
    # true amplitudes: each mode's part is exactly a (cos, sin) pair on its own pole
    ab = np.empty((S, K, 2))
    for k in range(K):
        B = np.column_stack((c[:, k], sn[:, k]))
        for si in range(S):
            ab[si, k] = np.linalg.lstsq(B, case.parts[si, keep[k]], rcond=None)[0]
    npar = 2 * K + S * (1 + 2 * K)
    J = np.zeros((S, n, npar))
    for si in range(S):
        a, b = ab[si, :, 0], ab[si, :, 1]
        J[si, :, :K] = -s[:, None] * (c * a + sn * b)
        J[si, :, K:2 * K] = s[:, None] * (b * c - a * sn)
        base = 2 * K + si * (1 + 2 * K)
        J[si, :, base] = 1.0
        J[si, :, base + 1:base + 1 + 2 * K:2] = c
        J[si, :, base + 2:base + 2 + 2 * K:2] = sn
        J[si] /= noise[si]
    J = J.reshape(S * n, npar)
    cov = np.linalg.inv(J.T @ J)
    fw, fz = np.full(case.freqs.size, np.nan), np.full(case.freqs.size, np.nan)
    for k in range(K):
        c2 = cov[np.ix_([k, K + k], [k, K + k])]
        gw = np.array([sig[k], wd[k]]) / w[k]
        gz = np.array([wd[k] ** 2, -sig[k] * wd[k]]) / w[k] ** 3
        fw[keep[k]] = np.sqrt(gw @ c2 @ gw)
        fz[keep[k]] = np.sqrt(gz @ c2 @ gz)
    return fw, fz


@dataclass(frozen=True)
class Trials:
    """Per seed and required mode: relative errors, reported std and u90 (NaN: not found)."""

    f_err: np.ndarray
    z_err: np.ndarray
    f_std: np.ndarray
    z_std: np.ndarray
    f_u90: np.ndarray
    z_u90: np.ndarray
    failed: int


def run(case: Case, seeds: range, fmax: float | None = None) -> Trials:
    req = case.required
    shape = (len(seeds), req.size)
    out = {k: np.full(shape, np.nan) for k in ("fe", "ze", "fs", "zs", "fu", "zu")}
    failed = 0
    for i, seed in enumerate(seeds):
        try:
            res = identify(case.record(seed), n_modes=None, fmax=fmax)
        except DesignError:
            failed += 1
            continue
        js = res.to_json()
        for j, k in enumerate(req):
            m = int(np.argmin(np.abs(res.freqs - case.freqs[k])))
            if abs(res.freqs[m] / case.freqs[k] - 1) > 0.2:
                continue
            out["fe"][i, j] = res.freqs[m] / case.freqs[k] - 1
            out["ze"][i, j] = res.zetas[m] / case.zetas[k] - 1
            out["fs"][i, j] = res.freqs_std[m] / case.freqs[k]
            out["zs"][i, j] = res.zetas_std[m] / case.zetas[k]
            out["fu"][i, j] = js["freqs_u90"][m] / case.freqs[k]
            out["zu"][i, j] = js["zeta_u90"][m] / case.zetas[k]
    return Trials(out["fe"], out["ze"], out["fs"], out["zs"], out["fu"], out["zu"], failed)


def table(cases: list[tuple[Case, range, float | None]]) -> None:
    print(f"{'case':<44} {'mode':>5} {'share':>6} {'rms f err %':>11} {'CRB f %':>8} "
          f"{'ratio':>6} {'max f %':>8} {'rms z err %':>11} {'CRB z %':>8} {'cov f':>6} "
          f"{'cov z':>6} {'fail':>4}")
    for case, seeds, fmax in cases:
        tr = run(case, seeds, fmax)
        fw, fz = crb(case)
        for j, k in enumerate(case.required):
            fe, ze = tr.f_err[:, j], tr.z_err[:, j]
            rf = np.sqrt(np.nanmean(fe**2)) * 100
            rz = np.sqrt(np.nanmean(ze**2)) * 100
            cf = np.mean(np.abs(fe) <= tr.f_u90[:, j])
            cz = np.mean(np.abs(ze) <= tr.z_u90[:, j])
            cw = fw[k] / case.freqs[k] * 100
            print(f"{case.name:<44} {case.freqs[k]:5.2f} {np.max(case.share[:, k]):6.2f} "
                  f"{rf:11.3f} {cw:8.3f} {rf / cw:6.2f} {np.nanmax(np.abs(fe)) * 100:8.3f} "
                  f"{rz:11.1f} {fz[k] / case.zetas[k] * 100:8.1f} {cf:6.2f} {cz:6.2f} "
                  f"{tr.failed:4d}")
        sys.stdout.flush()


# --- the battery ----------------------------------------------------------------------------

BOTH = ("theta", "eta_rel")
FREQ_TARGET, ZETA_TARGET = 0.005, 0.20
CRB_MARGIN = 3.0
"""A target is feasible (the CRB allows it) when it is at least 3 CRB standard deviations."""
RATIO = 2.5
"""Where it is not: the rms error over the seeds within 2.5 x the CRB (an efficient
estimator gives 1; the margin covers 8-seed rms scatter and the weak modes that the
record holds but the fit cannot afford, which the CRB counts as known-order)."""

ACCURACY = [
    # (h/W, l/H, rate Hz, outputs, seeds, fmax): noise 5 %, seeds = noise seeds
    (0.1, 3.0, 100.0, BOTH, range(8), None),           # the paper's crane: 4.65 / 6.47 / 16.7
    (0.1, 3.0, 100.0, ("eta_rel",), range(8), None),
    (0.4, 1.0, 100.0, BOTH, range(8), None),
    (0.25, 4.0, 100.0, ("theta",), range(8), None),
    (0.05, 3.0, 100.0, BOTH, range(8), None),          # a pair 7 % apart: 4.38 / 4.70
    (0.05, 3.0, 100.0, ("eta_rel",), range(8), None),  # ... in one signal: CRB 2-2.5 %
    (0.1, 3.0, 1000.0, BOTH, range(3), 50.0),
    (0.05, 3.0, 1000.0, BOTH, range(3), 50.0),
]


def _check(err: np.ndarray, bound: float, target: float) -> tuple[bool, str]:
    """Per record within the target if the CRB allows it, else rms within RATIO x CRB."""
    if CRB_MARGIN * bound <= target:
        return bool(np.max(np.abs(err)) <= target), f"max {np.max(np.abs(err)):.4f} > {target}"
    rms = float(np.sqrt(np.mean(err**2)))
    return rms <= RATIO * bound, f"rms {rms:.4f} > {RATIO} x CRB {bound:.4f}"


@pytest.mark.parametrize("hw,lh,rate,outputs,seeds,fmax", ACCURACY)
def test_errors_meet_the_target_where_the_crb_allows_it_and_near_the_crb_elsewhere(
        hw, lh, rate, outputs, seeds, fmax):
    case = plant_case(hw, lh, rate, outputs)
    tr = run(case, seeds, fmax)
    fw, fz = crb(case)
    assert tr.failed == 0
    for j, k in enumerate(case.required):
        fe, ze = tr.f_err[:, j], tr.z_err[:, j]
        assert not np.isnan(fe).any(), f"mode {case.freqs[k]:.3f} not found"
        ok, why = _check(fe, fw[k] / case.freqs[k], FREQ_TARGET)
        assert ok, f"{case.name}: w {case.freqs[k]:.3f}: {why}"
        if case.zetas[k] >= 0.01:
            ok, why = _check(ze, fz[k] / case.zetas[k], ZETA_TARGET)
            assert ok, f"{case.name}: zeta of {case.freqs[k]:.3f}: {why}"


def test_the_battery_holds_the_targets_where_they_are_feasible():
    # not vacuous: the CRB allows <= 0.5 % for the paper's crane's first three modes from
    # both signals at 100 Hz (not its fourth, 5 % of the rms: 0.26 %) and for the 7 % pair
    # at 1 kHz, so there the battery holds every record to 0.5 %
    for hw, rate, modes in ((0.1, 100.0, [0, 1, 2]), (0.05, 1000.0, [0, 1, 2, 3])):
        case = plant_case(hw, 3.0, rate, BOTH)
        fw, _ = crb(case)
        assert set(modes) <= set(case.required.tolist())
        assert np.all(CRB_MARGIN * fw[modes] / case.freqs[modes] <= FREQ_TARGET)
    # and one the CRB rules out: the 7 % pair in eta alone at 100 Hz
    case = plant_case(0.05, 3.0, 100.0, ("eta_rel",))
    fw, _ = crb(case)
    assert np.all(fw[:2] / case.freqs[:2] > 0.015)


def test_the_crb_here_is_the_one_measured_for_the_two_mode_record():
    # the lead's figures for 4.7 / 5.17 rad/s, zeta 0.01 / 0.02, amplitudes 1 / 0.7, 5 %
    W, Z = np.array([4.7, 5.17]), np.array([0.01, 0.02])
    for dur, rate, expect in ((4, 100, (2.39, 3.27)), (4, 1000, (0.76, 1.04)),
                              (8, 1000, (0.053, 0.085))):
        t = np.arange(round(dur * rate)) / rate
        e = np.exp(-np.outer(t, Z * W))
        wd = W * np.sqrt(1 - Z**2)
        parts = np.array([[e[:, 0] * np.cos(wd[0] * t), 0.7 * e[:, 1] * np.sin(wd[1] * t)]])
        fw, _ = crb(Case("pair", t, parts.sum(axis=1), parts, W, Z, ("y",)))
        assert fw / W * 100 == pytest.approx(expect, rel=0.02)


@pytest.mark.parametrize("hw,outputs", [(0.1, BOTH), (0.05, ("eta_rel",))])
def test_the_fit_ends_at_the_least_squares_minimum_not_a_local_one(hw, outputs):
    # started from the true poles, the same model order can do no better than identify did
    case = plant_case(hw, 3.0, 100.0, outputs)
    for seed in range(4):
        rec = case.record(seed)
        res = identify(rec)
        scale = scaled_std(rec.signals)
        rss = float(np.sum((res.residual_rms / scale) ** 2)) * rec.n
        sig, wd = res.zetas * res.freqs, res.freqs * np.sqrt(1 - res.zetas**2)
        match = [int(np.argmin(np.abs(res.freqs - case.freqs[k]))) for k in case.required]
        assert len(set(match)) == len(match), "two true modes merged into one"
        sig[match] = case.zetas[case.required] * case.freqs[case.required]
        wd[match] = case.freqs[case.required] * np.sqrt(1 - case.zetas[case.required] ** 2)
        y = rec.signals / scale[:, None]
        truth = modal_fit.fit(rec.t - rec.t[0], y, sig, wd)
        assert rss <= float(np.sum(truth.residual**2)) * (1 + 1e-6)


def test_a_pair_the_record_cannot_resolve_is_refused_with_the_length_that_resolves_it():
    # h/W 0.1, l/H 1: swing and first sloshing 2.7 % apart (5.99 / 6.16 rad/s); in theta alone
    # at 4 s, 100 Hz, 5 % noise their CRB is 13-17 %: one mode is all the data support
    case = plant_case(0.1, 1.0, 100.0, ("theta",))
    with pytest.raises(DesignError) as exc:
        identify(case.record(0), n_modes=2, fmax=10.0)
    assert exc.value.parameter == "record" and exc.value.value == "4 s"
    m = re.search(r"2% apart (?:need about )?([0-9.]+) s", str(exc.value))
    assert m, str(exc.value)
    need = float(m.group(1))
    assert 4.0 < need < 60.0
    # a record of the length named for a 2 % pair separates this 2.7 % one (seeds 0, 1)
    longer = plant_case(0.1, 1.0, 100.0, ("theta",), duration=need)
    for seed in (0, 1):
        res = identify(longer.record(seed), n_modes=2, fmax=10.0)
        assert np.all(np.abs(res.freqs / longer.freqs[:2] - 1) < 0.01)


COVERAGE = [(0.05, 3.0, BOTH)]
"""The close pair (4.38 / 4.70 rad/s, 7 % apart) and two sloshing modes: four intervals a seed."""


def test_the_reported_90_percent_interval_covers_the_truth_in_90_percent_of_50_seeds():
    # 50 noise seeds (0..49) x the modes carrying >= 5 % of the rms, 5 % noise, 4 s at 100 Hz
    # (the per-case figures over the whole range: python tests/test_identify_battery.py)
    hits_f, hits_z = [], []
    for hw, lh, outputs in COVERAGE:
        case = plant_case(hw, lh, 100.0, outputs)
        tr = run(case, range(50))
        assert tr.failed == 0 and not np.isnan(tr.f_err).any()
        cf = np.abs(tr.f_err) <= tr.f_u90
        cz = np.abs(tr.z_err) <= tr.z_u90
        # every mode on its own, not just the pool
        assert np.all(cf.mean(axis=0) >= 0.9), (case.name, cf.mean(axis=0))
        assert np.all(cz.mean(axis=0) >= 0.85), (case.name, cz.mean(axis=0))
        hits_f.append(cf.ravel())
        hits_z.append(cz.ravel())
    assert np.mean(np.concatenate(hits_f)) >= 0.9
    assert np.mean(np.concatenate(hits_z)) >= 0.9


if __name__ == "__main__":
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 20
    both = ("theta", "eta_rel")
    cases = []
    for hw, lh in ((0.1, 3.0), (0.05, 3.0), (0.1, 1.0), (0.4, 1.0), (0.25, 4.0), (0.4, 4.0)):
        for outs in (both, ("eta_rel",), ("theta",)):
            cases.append((plant_case(hw, lh, 100.0, outs), range(n), None))
    for hw, lh in ((0.1, 3.0), (0.05, 3.0)):
        cases.append((plant_case(hw, lh, 1000.0, both), range(max(n // 4, 3)), 50.0))
    table(cases)
