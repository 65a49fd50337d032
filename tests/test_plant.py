"""The plant: parameters (Table 1), the liquid's mechanical model, the coupled modes (Eq. 1)."""

import math

import numpy as np
import pytest

from msic.errors import MsicError
from msic.plant.model.crane import CraneParams
from msic.plant.model.slosh_model import (
    effective_pitch_inertia,
    liquid_model,
    modal_model,
    tank_frequencies,
    wavenumbers,
)

G = 9.81


# ------------------------------------------------------------------ parameters


def test_defaults_are_table_1_and_section_3():
    p = CraneParams()
    assert (p.W, p.H, p.wall, p.depth) == (0.25, 0.125, 0.005, 0.25)
    assert (p.l, p.link_width, p.link_depth) == (0.375, 0.005, 0.25)
    assert (p.rho_steel, p.rho_liquid, p.g) == (7850.0, 998.2, 9.81)
    assert p.h / p.W == pytest.approx(0.1) and p.l / p.H == pytest.approx(3.0)


def test_masses_from_geometry():
    p = CraneParams()
    assert p.liquid_mass == pytest.approx(998.2 * 0.25 * 0.025 * 0.25)
    parts = {q.name: q for q in p.rigid_parts()}
    assert parts["link"].mass == pytest.approx(7850 * 0.375 * 0.005 * 0.25)
    # plate + two walls covering its edges: 2 t (H + t) + W t of cross-section
    steel = 7850 * 0.25 * (2 * 0.005 * 0.13 + 0.25 * 0.005)
    assert p.steel_mass - parts["link"].mass == pytest.approx(steel)
    # the link's centroid is halfway down; the container sits below it
    assert parts["link"].s == pytest.approx(0.1875)
    assert all(q.s > p.l for n, q in parts.items() if n != "link")


def test_from_ratios():
    p = CraneParams.from_ratios(0.3, 2.0)
    assert p.h == pytest.approx(0.075) and p.l == pytest.approx(0.25)


@pytest.mark.parametrize("change", [
    {"h": 0.125}, {"h": 0.2}, {"h": -0.01}, {"h": 0.0}, {"W": -0.25}, {"l": 0.0},
    {"rho_liquid": 0.0}, {"rho_steel": 0.0}, {"g": float("nan")}, {"depth": float("inf")},
    {"wall": -1e-3}, {"link_width": 1.0}, {"h": "deep"}, {"l": True},
])
def test_unphysical_parameters_raise(change):
    with pytest.raises(MsicError) as exc:
        CraneParams(**change)
    assert list(change)[0] in str(exc.value)


def test_with_rejects_unknown_field_and_validates():
    with pytest.raises(MsicError):
        CraneParams().with_(length=1.0)
    with pytest.raises(MsicError):
        CraneParams().with_(h=0.13)
    assert CraneParams().with_(h=0.05).h == 0.05


# ------------------------------------------------------------------ the liquid alone


def test_mechanical_model_keeps_mass_and_first_moment():
    for h in (0.005, 0.025, 0.075, 0.12):
        for n in (1, 3, 12):
            liq = liquid_model(0.25, h, 0.25, 998.2, G, n)
            assert liq.m0 + liq.masses.sum() == pytest.approx(liq.mass, rel=1e-12)
            first = liq.m0 * liq.z0 + liq.masses @ liq.heights
            assert first == pytest.approx(liq.mass * h / 2, rel=1e-12)
            # total pitching inertia is the liquid's effective one, whatever N
            tot = liq.i0 + liq.m0 * liq.z0**2 + liq.masses @ liq.heights**2
            assert tot == pytest.approx(liq.i_eff, rel=1e-12)


def test_sloshing_masses_sum_to_the_liquid_when_shallow():
    # shallow water: all of it sloshes (sum 8 / ((2n-1) pi)^2 = 1)
    liq = liquid_model(0.25, 1e-5, 0.25, 998.2, G, 200)
    assert liq.masses.sum() / liq.mass == pytest.approx(1.0, abs=2e-3)
    # deep water: only the top layer sloshes
    deep = liquid_model(0.25, 0.124, 0.25, 998.2, G, 200)
    assert deep.masses.sum() / deep.mass < 0.6


def _rotation_potential(W, h, n_terms=400):
    """Stokes-Joukowski potential of the rectangle, built here from its series."""
    k = wavenumbers(W, n_terms)
    c = 4 * (-1.0) ** np.arange(n_terms) / (W * k**2)      # x = sum c_n sin(k_n x)
    a = 2 * c / (k * np.cosh(k * h / 2))

    def grad(x, z):
        x, z = np.asarray(x)[..., None], np.asarray(z)[..., None]
        gx = -z[..., 0] + np.sum(a * k * np.cos(k * x) * np.sinh(k * (z - h / 2)), axis=-1)
        gz = -x[..., 0] + np.sum(a * k * np.sin(k * x) * np.cosh(k * (z - h / 2)), axis=-1)
        return gx, gz

    return grad


@pytest.mark.parametrize("h", [0.025, 0.1])
def test_effective_inertia_from_the_potential_flow(h):
    W, rho, b = 0.25, 998.2, 0.25
    grad = _rotation_potential(W, h)
    # the potential meets the rigid-rotation normal velocity on the whole boundary
    z = np.linspace(0.1 * h, 0.9 * h, 5)
    gx, _ = grad(np.full_like(z, W / 2), z)
    assert np.allclose(gx, -z, atol=2e-3 * h)
    x = np.linspace(-0.4 * W, 0.4 * W, 7)
    for zz in (0.0, h):
        _, gz = grad(x, np.full_like(x, zz))
        assert np.allclose(gz, x, atol=2e-3 * W)
    # kinetic energy integral by Gauss quadrature vs the closed form
    xg, wx = np.polynomial.legendre.leggauss(120)
    X = W / 2 * xg
    Z = h / 2 * (xg + 1)
    XX, ZZ = np.meshgrid(X, Z, indexing="ij")
    gx, gz = grad(XX, ZZ)
    energy = rho * b * np.sum(np.outer(wx, wx) * (gx**2 + gz**2)) * (W / 2) * (h / 2)
    i_eff = effective_pitch_inertia(W, h, rho, b)
    assert i_eff == pytest.approx(energy, rel=2e-3)
    # Kelvin: the irrotational flow carries less energy than the rigid rotation
    rigid = rho * b * (h * W**3 / 12 + W * h**3 / 3)
    assert i_eff < rigid


def test_tank_alone_frequencies_are_graham_rodriguez():
    p = CraneParams()
    locked = modal_model(p, 6, locked=True)
    n = np.arange(1, 7)
    k = (2 * n - 1) * np.pi / p.W
    assert np.allclose(locked.freqs, np.sqrt(G * k * np.tanh(k * p.h)), rtol=1e-14)
    assert np.allclose(tank_frequencies(p.W, p.h, G, 6), locked.freqs)
    # a translating tank: the surface ends tilted at -u''/g, eta(W/2) = -W/(2g) per m/s^2
    # (the series converges like 1/n^2 at the wall)
    many = modal_model(p, 200, locked=True)
    assert many.static_gain("eta_rel") == pytest.approx(-p.W / (2 * G), rel=3e-3)


def test_heavy_pendulum_leaves_the_sloshing_frequencies_alone():
    # steel 10^4 times denser: the liquid no longer moves the pendulum
    heavy = CraneParams(rho_steel=7850.0 * 1e4)
    w = modal_model(heavy, 4).freqs
    ws = tank_frequencies(heavy.W, heavy.h, G, 4)
    assert np.allclose(w[1:], ws, rtol=1e-4)
    parts = heavy.rigid_parts()
    pend = sum(q.mass * q.s for q in parts) * G / sum(q.inertia_a for q in parts)
    assert w[0] == pytest.approx(math.sqrt(pend), rel=1e-4)


# ------------------------------------------------------------------ the coupled plant


@pytest.mark.parametrize("h,l_link", [(0.025, 0.375), (0.075, 0.375), (0.025, 0.125),
                                      (0.1, 0.6)])
@pytest.mark.parametrize("n", [1, 3, 6])
def test_static_deflection_is_minus_one_over_g(h, l_link, n):
    m = modal_model(CraneParams(h=h, l=l_link), n)
    assert np.sum(m.p / m.freqs**2) == pytest.approx(-1 / G, rel=1e-12)
    assert np.all(m.theta == 1.0)
    # the free surface ends parallel to the tank bottom: no relative elevation
    assert abs(m.static_gain("eta_rel")) < 1e-12 * p_scale(m)
    # ... and in the fixed frame it is tilted with the tank: W/2 * theta
    assert m.static_gain("eta_abs") == pytest.approx(-0.125 / G, rel=1e-10)


def p_scale(m):
    return float(np.max(np.abs(m.eta_rel * m.p / m.freqs**2)))


def test_matrices_symmetric_positive_definite(crane_model):
    m = crane_model
    M, K, b = m.matrices()
    for A in (M, K):
        assert np.allclose(A, A.T)
        assert np.all(np.linalg.eigvalsh(A) > 0)
    # the modes diagonalize both
    phi = m.shapes
    for A in (M, K):
        D = phi.T @ A @ phi
        assert np.allclose(D - np.diag(np.diag(D)), 0, atol=1e-10 * np.abs(D).max())


def test_frequencies_converge_with_the_number_of_modes():
    for h in (0.025, 0.075):
        w3 = modal_model(CraneParams(h=h), 3).freqs
        w6 = modal_model(CraneParams(h=h), 6).freqs
        assert np.all(np.abs(w3[:2] / w6[:2] - 1) < 0.005)


def test_nominal_frequencies_within_the_papers_fft_resolution(crane_model):
    w = crane_model.freqs
    half_bin = 2 * np.pi / 4.0 / 2       # the paper's FFT on a 4 s record
    assert abs(w[0] - 4.707) <= half_bin
    assert abs(w[1] - 6.275) <= half_bin
    # the swing is below the tank-alone sloshing, the coupled sloshing above it
    assert w[0] < tank_frequencies(0.25, 0.025, G, 1)[0] < w[1]


def _swing_and_slosh(prm):
    """(swing, first sloshing) frequency: the swing is the mode carrying most of the
    static deflection (where the two veer, at h ~ 12.5 mm, it is not always the lowest)."""
    m = modal_model(prm, 4)
    share = -G * m.p / m.freqs**2
    i = int(np.argmax(share[:2]))
    return m.freqs[i], m.freqs[1 - i]


def test_depth_moves_the_sloshing_not_the_swing_and_length_the_reverse():
    # section 4.4.1: water depth changes the sloshing frequencies, not the swing
    (sw_lo, sl_lo), (sw_hi, sl_hi) = (_swing_and_slosh(CraneParams(h=h))
                                      for h in (0.0125, 0.0375))
    assert abs(sw_hi / sw_lo - 1) < 0.02 and sl_hi / sl_lo > 1.3
    (sw_s, sl_s), (sw_l, sl_l) = (_swing_and_slosh(CraneParams(l=x)) for x in (0.1875, 0.5625))
    assert sw_s / sw_l > 1.3 and abs(sl_s / sl_l - 1) < 0.1


def test_damping_and_truncation():
    m = modal_model(CraneParams(), 6, zetas=0.02)
    assert np.all(m.zetas == 0.02)
    sub = m.first(3)
    assert sub.n_modes == 3 and np.all(sub.freqs == m.freqs[:3])
    with pytest.raises(MsicError):
        m.first(0)
    with pytest.raises(MsicError):
        modal_model(CraneParams(), 6, zetas=1.5)
    with pytest.raises(MsicError):
        modal_model(CraneParams(), 0)
    with pytest.raises(MsicError):
        sub.matrices()
