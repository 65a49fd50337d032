"""Identification from a record: the paper's 4 s, 0.01 s free response, better than an FFT."""

import json

import numpy as np
import pytest

from msic.core.profile import Profile
from msic.errors import MsicError
from msic.io.spec import load_modes_file
from msic.plant.identification.identify import (
    free_response_record,
    identify,
    make_record,
    read_record,
)
from msic.plant.model.crane import CraneParams
from msic.plant.model.simulate import simulate
from msic.plant.model.slosh_model import modal_model

KICK = Profile(np.array([0.0, 0.15, 0.3]), np.array([1.0, -1.0]))
"""The disturbance: a short push and pull of the jib; the record starts after it."""
T_REC = 0.3 + 0.01 * np.arange(401)          # 4 s at 0.01 s


def free_response(zetas):
    m = modal_model(CraneParams(), 6, zetas=zetas)
    return m, simulate(m, KICK, T_REC)


@pytest.mark.parametrize("zetas", [(0.01, 0.01), (0.05, 0.03), (0.02, 0.05)])
@pytest.mark.parametrize("seed", [0, 1])
def test_four_second_record_with_one_percent_noise(zetas, seed):
    z = list(zetas) + [0.03] * 5
    m, r = free_response(z)
    rec = free_response_record(T_REC, [r.eta_rel], noise=0.01, seed=seed, names=["eta"])
    res = identify(rec)
    assert res.freqs.size >= 2
    assert np.all(np.abs(res.freqs[:2] / m.freqs[:2] - 1) <= 0.005)
    assert np.all(np.abs(res.zetas[:2] / np.array(zetas) - 1) <= 0.30)
    # the stated uncertainty is honest: the error is within a few sigma
    assert np.all(np.abs(res.freqs[:2] - m.freqs[:2]) <= 5 * res.freqs_std[:2] + 1e-9)
    # and far finer than the record's FFT bin
    assert res.fft.bin_spacing == pytest.approx(2 * np.pi / 4.0)
    assert np.all(res.freqs_std[:2] < 0.01 * res.fft.bin_spacing)


def test_several_signals_share_the_poles():
    m, r = free_response(0.02)
    rec = free_response_record(T_REC, [r.theta, r.eta_rel], 0.01, 5, ["theta", "eta"])
    res = identify(rec, n_modes=2)
    assert res.freqs.size == 2
    assert np.allclose(res.freqs, m.freqs[:2], rtol=2e-3)
    assert res.amplitudes.shape == (2, 2)


def test_noiseless_record_is_recovered_to_high_precision():
    m, r = free_response(0.03)
    rec = make_record(T_REC, [r.eta_rel], ["eta"])
    res = identify(rec, fmax=20.0)
    assert np.allclose(res.freqs[:3], m.freqs[:3], rtol=1e-6)
    assert np.allclose(res.zetas[:3], 0.03, rtol=1e-4)


def test_the_plain_fft_cannot_separate_what_the_fit_does():
    m, r = free_response(0.02)
    rec = free_response_record(T_REC, [r.eta_rel], 0.01, 2)
    res = identify(rec, fmax=10.0)
    # swing and first sloshing are 1.2 FFT bins apart: the Hann spectrum merges them
    assert (m.freqs[1] - m.freqs[0]) / res.fft.bin_spacing < 1.3
    near = res.fft.freqs[(res.fft.freqs > 3.5) & (res.fft.freqs < 7.5)]
    assert near.size == 1
    assert np.sum((res.freqs > 3.5) & (res.freqs < 7.5)) == 2


def test_csv_round_trip_gives_what_design_from_reads(tmp_path):
    m, r = free_response(0.02)
    rec = free_response_record(T_REC, [r.eta_rel], 0.01, 3)
    path = tmp_path / "rec.csv"
    with open(path, "w") as fh:
        fh.write("# free response after a kick\ntime,eta\n")
        np.savetxt(fh, np.column_stack((rec.t, rec.signals[0])), delimiter=",")
    back = read_record(path)
    assert back.names == ("eta",) and back.n == 401
    out = identify(back).to_json()
    assert {"freqs", "zeta", "freqs_std", "zeta_std", "resolution"} <= set(out)
    assert len(out["freqs"]) == len(out["zeta"])
    js = tmp_path / "modes.json"
    js.write_text(json.dumps(out))
    freqs, zetas = load_modes_file(js)
    assert freqs[0] == pytest.approx(m.freqs[0], rel=5e-3)
    assert zetas is not None and len(zetas) == len(freqs)


def _csv(tmp_path, text):
    p = tmp_path / "r.csv"
    p.write_text(text)
    return p


@pytest.mark.parametrize("text,word", [
    ("", "empty"),
    ("t,y\n", "header"),
    ("0,1\n1,2\n0.5,3\n" + "".join(f"{2 + i},{i}\n" for i in range(20)), "increasing"),
    ("".join(f"{i * 0.01 + (0.003 if i == 7 else 0)},{np.sin(i)}\n" for i in range(40)),
     "uniform"),
    ("".join(f"{i * 0.01}\n" for i in range(40)), "signal"),
    ("t,y\n0,a\n", "numbers"),
    ("".join(f"{i * 0.01},{np.sin(i)}\n" for i in range(10)), "samples"),
    ("".join(f"{i * 0.01},1.0\n" for i in range(40)), "constant"),
    ("0,1\n0.01,2,3\n", "fields"),
])
def test_bad_records_raise_clearly(tmp_path, text, word):
    with pytest.raises(MsicError) as exc:
        read_record(_csv(tmp_path, text))
    assert word in str(exc.value)


def test_missing_file():
    with pytest.raises(MsicError):
        read_record("/nonexistent/record.csv")


def test_record_too_short_for_the_asked_range():
    _, r = free_response(0.02)
    rec = make_record(T_REC, [r.eta_rel])
    with pytest.raises(MsicError) as exc:
        identify(rec, fmin=1.0)         # one period of 1 rad/s is 6.3 s > 4 s
    assert "period" in str(exc.value)
    with pytest.raises(MsicError) as exc:
        identify(rec, fmax=400.0)       # Nyquist of 0.01 s is 314 rad/s
    assert "Nyquist" in str(exc.value)
    with pytest.raises(MsicError):
        identify(rec, fmin=8.0, fmax=5.0)
    with pytest.raises(MsicError):
        identify(rec, n_modes=0)


def test_noise_alone_has_no_mode():
    rng = np.random.default_rng(0)
    rec = make_record(T_REC, [rng.standard_normal(T_REC.size)])
    with pytest.raises(MsicError):
        identify(rec, n_modes=3)
