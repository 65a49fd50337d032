"""Identification stays bounded: long records, forced responses, extreme scales (issue 11)."""

import json
import re
import tracemalloc

import numpy as np
import pytest
from click.testing import CliRunner

from msic.cli.identify import identify_cmd
from msic.cli.sim import simulate_cmd
from msic.errors import DesignError, MsicError
from msic.plant.identification.identify import U90, free_response_record, identify, make_record
from msic.plant.identification.modal_fit import PENCIL_SAMPLES
from msic.plant.identification.record import FIT_SAMPLES, band_limit, decimate, filter_gain

W = np.array([4.7, 5.17])            # two modes 10 % apart, as swing and sloshing can be
Z = np.array([0.01, 0.02])


def two_modes(t):
    wd = W * np.sqrt(1 - Z**2)
    e = np.exp(-np.outer(t, Z * W))
    return np.array([e[:, 0] * np.cos(wd[0] * t) + 0.7 * e[:, 1] * np.sin(wd[1] * t),
                     0.5 * e[:, 0] * np.cos(wd[0] * t) + 0.2 * e[:, 1] * np.cos(wd[1] * t)])


def test_a_100k_sample_record_is_decimated_and_fitted_in_bounded_memory():
    t = 0.001 * np.arange(100_000)                  # 100 s at 1 kHz: the Hankel was 37 GiB
    rec = free_response_record(t, two_modes(t), noise=0.01, seed=3)
    tracemalloc.start()
    try:
        res = identify(rec)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert res.decimation == 7 and res.fit_samples <= FIT_SAMPLES
    assert peak < 250e6
    assert np.allclose(res.freqs, W, rtol=1e-4)
    assert np.allclose(res.zetas, Z, rtol=0.02)
    # the amplitudes are the record's, the decimating filter's gain undone
    assert res.amplitudes[0] == pytest.approx([1.0, 0.7], rel=2e-3)
    assert res.fmax == pytest.approx(band_limit(rec))
    assert res.to_json()["record"]["decimation"] == 7


def test_a_band_the_decimated_record_cannot_hold_is_refused_before_the_fit():
    t = 0.001 * np.arange(100_000)
    rec = make_record(t, two_modes(t)[:1])
    with pytest.raises(MsicError) as exc:
        identify(rec, fmax=1000.0)
    assert exc.value.parameter == "fmax" and "359" in str(exc.value)


def test_decimated_samples_are_the_records_modes_through_the_filter():
    # exactly in the model class: every kept sample is a full-overlap filter output
    t = 0.001 * np.arange(40_000)
    lam = -Z[0] * W[0] + 1j * W[0] * np.sqrt(1 - Z[0] ** 2)
    y = np.exp(lam * t).real
    dec = decimate(make_record(t, [y]))
    expect = (np.exp(lam * dec.record.t) * filter_gain(dec.taps, lam, 0.001)).real
    assert dec.factor == 3
    assert np.max(np.abs(dec.record.signals[0] - expect)) < 1e-12


def test_eight_seconds_at_1khz_with_noise_uses_a_bounded_pencil():
    t = 0.001 * np.arange(8000)
    rec = free_response_record(t, two_modes(t), noise=0.05, seed=1)
    res = identify(rec, fmax=50.0)
    assert rec.n > PENCIL_SAMPLES and res.decimation == 1
    assert np.allclose(res.freqs, W, rtol=5e-3)
    assert np.all(np.abs(res.freqs - W) <= 5 * res.freqs_std)


@pytest.mark.parametrize("scale", [1e-300, 1e-305, 1e300, 1e305])
def test_a_signal_of_any_finite_scale_gives_the_same_modes(scale):
    t = 0.01 * np.arange(400)
    y = two_modes(t)[0]
    base = identify(free_response_record(t, y, noise=0.01, seed=1))
    res = identify(free_response_record(t, y * scale, noise=0.01, seed=1))
    assert np.allclose(res.freqs, base.freqs, rtol=1e-6)
    assert np.allclose(res.amplitudes / scale, base.amplitudes, rtol=1e-6)
    assert np.allclose(res.residual_rms / scale, base.residual_rms, rtol=1e-6)


def test_a_forced_record_with_every_column_is_bounded_and_warned(tmp_path):
    # msic simulate --csv with its default columns: a ramp, steps, the move itself
    csv = tmp_path / "sim.csv"
    r = CliRunner().invoke(simulate_cmd, ["--csv", str(csv)])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(identify_cmd, [str(csv), "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert any("free response" in w for w in out["warnings"])
    assert "warning:" in CliRunner().invoke(identify_cmd, [str(csv)]).output


def test_a_long_csv_is_read_and_identified(tmp_path):
    t = 0.001 * np.arange(100_000)
    y = two_modes(t)[0] * 1e300
    path = tmp_path / "long.csv"
    np.savetxt(path, np.column_stack((t, y)), delimiter=",", header="t,eta", comments="")
    r = CliRunner().invoke(identify_cmd, [str(path), "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["record"]["n"] == 100_000 and out["record"]["decimation"] == 7
    assert np.allclose(out["freqs"], W, rtol=1e-6)


def _pair(duration, rate=100.0, seed=0):
    t = np.arange(round(duration * rate) + 1) / rate
    return free_response_record(t, two_modes(t)[0], noise=0.05, seed=seed)


def test_a_record_too_short_for_two_modes_names_the_length_they_need():
    # 4.7 / 5.17 rad/s (10 % apart) in one signal with 5 % noise: 2 s cannot separate them
    with pytest.raises(DesignError) as exc:
        identify(_pair(2.0), n_modes=2, fmax=20.0)
    assert exc.value.parameter == "record" and exc.value.value == "2 s"
    m = re.search(r"10% apart need about ([0-9.]+) s", str(exc.value))
    assert m, str(exc.value)
    need = float(m.group(1))
    assert 2.0 < need < 20.0
    # and a record of that length does resolve them, for every seed tried
    for seed in range(3):
        res = identify(_pair(need, seed=seed), n_modes=2, fmax=20.0)
        assert res.freqs.size == 2
        assert np.all(np.abs(res.freqs / W - 1) < 0.1)


def test_the_cli_says_the_record_is_too_short_and_exits_2(tmp_path):
    rec = _pair(2.0)
    path = tmp_path / "short.csv"
    np.savetxt(path, np.column_stack((rec.t, rec.signals[0])), delimiter=",", header="t,eta",
               comments="")
    r = CliRunner().invoke(identify_cmd, [str(path), "--modes", "2", "--fmax", "20"])
    assert r.exit_code == 2
    assert r.stderr.startswith("error: record=2 s:") and "need about" in r.stderr
    assert "Traceback" not in r.output


def test_the_json_has_the_90_percent_intervals_beside_the_standard_errors():
    res = identify(_pair(4.0, seed=2), n_modes=2, fmax=20.0)
    out = res.to_json()
    assert out["freqs_u90"] == pytest.approx(list(U90 * res.freqs_std))
    assert out["zeta_u90"] == pytest.approx(list(U90 * res.zetas_std))
    assert {"freqs", "zeta", "freqs_std", "zeta_std"} <= set(out)
