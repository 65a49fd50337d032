"""The seeded battery of issue 15: plant-model records, 5 % noise, errors against the CRB.

Records: the crane's modal model (``modal_model(CraneParams.from_ratios(h/W, l/H))``)
excited by a short push-pull of the jib (0.15 s each way), recorded for 4 s
from the end of the push (a free response), outputs theta and/or eta_rel, with
Gaussian noise of std ``NOISE`` x each signal's rms (as
:func:`msic.plant.record.free_response_record`), noise seed = trial seed.

The Cramer-Rao bound is computed here, independently of ``msic.plant.modal_fit``:
the Fisher information J^T diag(1/s^2) J of the exact model
y_s(t) = c_s + sum_k exp(-sigma_k t) (a_sk cos w_dk t + b_sk sin w_dk t) with its
analytic derivatives, at the true parameters, for the modes that carry at least
``CRB_SHARE`` of some signal's rms (weaker ones are nearly orthogonal to them
and would only make J^T J singular); the bound on w_n = |lambda| and
zeta = sigma / w_n by the delta method.

Run ``python tests/identify_battery.py`` for the table (cases, error / CRB, coverage).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np

from msic.core.profile import Profile
from msic.errors import DesignError
from msic.plant.crane import CraneParams
from msic.plant.identify import free_response_record, identify
from msic.plant.simulate import modal_response
from msic.plant.slosh_model import modal_model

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
               zetas: float | tuple[float, ...] = 0.02, n_slosh: int = 4) -> Case:
    m = modal_model(CraneParams.from_ratios(h_over_w, l_over_h), n_slosh, zetas=zetas)
    t = 0.3 + np.arange(round(DURATION * rate) + 1) / rate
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
