"""The swinging container with sloshing liquid as a linear multimode system (Eq. 1).

Liquid: the equivalent mechanical model of a rectangular tank (Graham &
Rodriguez 1952; Abramson ed., NASA SP-106, 1966, ch. 6; Ibrahim, "Liquid
Sloshing Dynamics", 2005, ch. 7; Dodge, SwRI 2000, section 3.3).  Linear
potential flow in a tank of width W and depth h has antisymmetric modes
n = 1..N, ``k_n = (2n-1) pi / W``, ``w_n^2 = g k_n tanh(k_n h)``.  Each is a
mass ``m_n`` on a spring ``m_n w_n^2`` sliding along the tank floor direction at
height ``z_n`` above the inner bottom; the rest of the liquid is a fixed mass
``m_0`` at ``z_0`` with its own moment of inertia ``I_0``::

    m_n = 8 rho b tanh(k_n h) / (W k_n^3)          (sum over all n -> rho b W h)
    z_n = h - (2 / k_n) tanh(k_n h / 2)            (wall and bottom pressure)
    m_0 = m_F - sum m_n,  m_0 z_0 = m_F h / 2 - sum m_n z_n
    I_0 = I_eff - m_0 z_0^2 - sum m_n z_n^2

so the model keeps the liquid's mass and first moment exactly for any N, and
its pitching inertia about O is the liquid's effective (irrotational) one,
``I_eff = rho b [W h^3 / 3 - h W^3 / 4 + (64 / W) sum_n tanh(k_n h / 2) / k_n^5]``,
from the Stokes-Joukowski potential of the rectangle (its series is summed to
double precision, with a Hurwitz-zeta tail).  These are exactly the kinetic and
potential energies of linear potential flow in the moving tank: z_n comes from
projecting the rotation potential on the free surface, which is also why the
wall elevation per unit mass displacement is ``eta(W/2) = sum 4 tanh(k_n h) /
(W k_n) y_n``.

Coupling (Lagrange's equations; u the jib position, the input; theta the
swing angle, counter-clockwise, so the container lags: theta -> -u''/g; y_n the
sloshing masses' displacements along the tank's x axis; s = depth below the
hinge A along the link)::

    J theta'' + sum m_n s_n y_n'' + g S theta + g sum m_n y_n = -S u''
    m_n s_n theta'' + m_n y_n'' + m_n g theta + m_n w_n^2 y_n = -m_n u''

i.e. ``M x'' + K x = -b u''`` with x = (theta, y_1..y_N); J and S the whole
pendulum's inertia and first moment about A (link, walls, bottom, m_0 with
I_0, the m_n).  The generalized eigenproblem ``K phi = w^2 M phi``
(``scipy.linalg.eigh``) decouples it into Eq. 1,
``q_i'' + 2 zeta_i w_i q_i' + w_i^2 q_i = p_i u''``, with the modal
coordinates scaled so that ``theta = sum_i q_i``: then the static deflection
``sum p_i / w_i^2 = -1 / g`` (theta = -u''/g and y = 0 solve K x = -b u'', so
the free surface ends parallel to the tank bottom).

Outputs, per modal coordinate: theta; eta(W/2) relative to the container (the
paper's eta); and in the fixed frame, ``eta + (W/2) theta`` (the wall point's
vertical displacement).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg import eigh
from scipy.special import zeta as hurwitz_zeta

from msic.core.modal import check_modes
from msic.errors import DesignError
from msic.plant.model.crane import CraneParams
from msic.types import FloatArray

__all__ = [
    "LiquidModel", "MAX_SLOSH_MODES", "ModalModel", "Pendulum", "effective_pitch_inertia",
    "liquid_model", "modal_model", "pendulum", "tank_frequencies", "wavenumbers",
]

MAX_SLOSH_MODES = 200


def wavenumbers(W: float, n_modes: int) -> FloatArray:
    """k_n = (2n - 1) pi / W, n = 1..N (the antisymmetric modes a lateral motion excites).

    Parameters
    ----------
    W : float
        Tank width, m.
    n_modes : int

    Returns
    -------
    ndarray
        1/m.
    """
    return (2 * np.arange(1, n_modes + 1) - 1) * np.pi / W


def tank_frequencies(W: float, h: float, g: float, n_modes: int) -> FloatArray:
    """w_n of the tank alone (Graham & Rodriguez 1952): w_n^2 = g k_n tanh(k_n h).

    Parameters
    ----------
    W, h : float
        Tank width and liquid depth, m.
    g : float
        Gravity, m/s^2.
    n_modes : int

    Returns
    -------
    ndarray
        rad/s.
    """
    k = wavenumbers(W, n_modes)
    return np.sqrt(g * k * np.tanh(k * h))


def effective_pitch_inertia(W: float, h: float, rho: float, depth: float) -> float:
    """The liquid's pitching inertia about the inner bottom's centre (module docstring).

    Terms up to k_n h / 2 = 20 are summed; beyond, tanh = 1 to double precision
    and sum 1/(2n-1)^5 for n > n0 is hurwitz_zeta(5, n0 + 1/2) / 32.

    Parameters
    ----------
    W, h : float
        Tank width and liquid depth, m.
    rho : float
        Liquid density, kg/m^3.
    depth : float
        Out-of-plane depth, m.

    Returns
    -------
    float
        kg m^2.
    """
    n0 = int(np.ceil(20.0 * W / (np.pi * h))) + 8
    k = wavenumbers(W, n0)
    head = float(np.sum(np.tanh(k * h / 2) / k**5))
    tail = (W / np.pi) ** 5 * float(hurwitz_zeta(5.0, n0 + 0.5)) / 32.0
    return rho * depth * (W * h**3 / 3 - h * W**3 / 4 + 64.0 / W * (head + tail))


@dataclass(frozen=True)
class LiquidModel:
    """Equivalent mechanical model of the liquid; heights above the inner bottom O."""

    W: float
    h: float
    g: float
    mass: float
    k: FloatArray
    freqs: FloatArray
    masses: FloatArray
    heights: FloatArray
    m0: float
    z0: float
    i0: float
    i_eff: float
    wall_gain: FloatArray
    """eta(W/2) relative to the tank per unit displacement of each sloshing mass."""

    @property
    def n_modes(self) -> int:
        return int(self.k.size)

    @property
    def stiffness(self) -> FloatArray:
        return self.masses * self.freqs**2


def liquid_model(W: float, h: float, depth: float, rho: float, g: float,
                 n_modes: int) -> LiquidModel:
    """m_n, z_n, m_0, z_0, I_0 of the module docstring for the first ``n_modes`` modes.

    Parameters
    ----------
    W, h, depth : float
        Tank width, liquid depth, out-of-plane depth, m.
    rho : float
        Liquid density, kg/m^3.
    g : float
        Gravity, m/s^2.
    n_modes : int

    Returns
    -------
    LiquidModel
    """
    k = wavenumbers(W, n_modes)
    th = np.tanh(k * h)
    mass = rho * W * h * depth
    m_n = 8.0 * rho * depth * th / (W * k**3)
    z_n = h - 2.0 / k * np.tanh(k * h / 2)
    m0 = mass - float(m_n.sum())
    z0 = (mass * h / 2 - float(m_n @ z_n)) / m0
    i_eff = effective_pitch_inertia(W, h, rho, depth)
    i0 = i_eff - m0 * z0**2 - float(m_n @ z_n**2)
    return LiquidModel(W, h, g, mass, k, np.sqrt(g * k * th), m_n, z_n, m0, z0, i0, i_eff,
                       4.0 * th / (W * k))


@dataclass(frozen=True)
class Pendulum:
    """The compound pendulum and its liquid: what the linear and nonlinear equations need.

    ``j_body``, ``s_body``: inertia and first moment about A of everything rigid
    (steel, and the fixed liquid m_0 with I_0); the sloshing masses ride at
    depths ``s_n`` below A.
    """

    params: CraneParams
    liquid: LiquidModel
    m_body: float
    s_body: float
    j_body: float
    s_n: FloatArray

    @property
    def first_moment(self) -> float:
        """S = sum m s about A, sloshing masses at rest included."""
        return self.s_body + float(self.liquid.masses @ self.s_n)

    @property
    def inertia(self) -> float:
        """J about A at rest, sloshing masses included."""
        return self.j_body + float(self.liquid.masses @ self.s_n**2)

    @cached_property
    def matrices(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(M, K, b) of ``M x'' + K x = -b u''`` for x = (theta, y_1..y_N)."""
        liq, g = self.liquid, self.params.g
        n = liq.n_modes
        M = np.zeros((n + 1, n + 1))
        K = np.zeros((n + 1, n + 1))
        M[0, 0] = self.inertia
        M[0, 1:] = M[1:, 0] = liq.masses * self.s_n
        M[1:, 1:] = np.diag(liq.masses)
        K[0, 0] = g * self.first_moment
        K[0, 1:] = K[1:, 0] = g * liq.masses   # gravity along the tilted floor
        K[1:, 1:] = np.diag(liq.stiffness)
        b = np.concatenate(([self.first_moment], liq.masses))
        return M, K, b


def pendulum(params: CraneParams, n_slosh: int = 6) -> Pendulum:
    """Assemble the pendulum of ``params`` with ``n_slosh`` sloshing modes.

    Parameters
    ----------
    params : CraneParams
    n_slosh : int

    Returns
    -------
    Pendulum

    Raises
    ------
    DesignError
        ``n_slosh`` outside 1..``MAX_SLOSH_MODES``.
    """
    n = _check_n(n_slosh)
    liq = liquid_model(params.W, params.h, params.depth, params.rho_liquid, params.g, n)
    d_o = params.hinge_to_bottom
    parts = params.rigid_parts()
    s0 = d_o - liq.z0
    m_body = sum(p.mass for p in parts) + liq.m0
    s_body = sum(p.moment for p in parts) + liq.m0 * s0
    j_body = sum(p.inertia_a for p in parts) + liq.i0 + liq.m0 * s0**2
    return Pendulum(params, liq, m_body, s_body, j_body, d_o - liq.heights)


def _check_n(n_slosh: int) -> int:
    if isinstance(n_slosh, bool) or not isinstance(n_slosh, (int, np.integer)) \
            or not 1 <= n_slosh <= MAX_SLOSH_MODES:
        raise DesignError("n_slosh", n_slosh,
                          f"an integer number of sloshing modes from 1 to {MAX_SLOSH_MODES}")
    return int(n_slosh)


@dataclass(frozen=True)
class ModalModel:
    """Eq. 1 for the plant: per mode w_i, zeta_i, p_i and the output coefficients.

    An output is ``coef @ q``: ``theta`` (rad), ``eta_rel`` (eta(W/2) relative
    to the container, m: the paper's eta), ``eta_abs`` (the same point's
    vertical displacement in the fixed frame).  ``shapes`` maps q to the
    physical coordinates (theta, y_1..y_N) (locked: y only).
    """

    freqs: FloatArray
    zetas: FloatArray
    p: FloatArray
    theta: FloatArray
    eta_rel: FloatArray
    eta_abs: FloatArray
    shapes: FloatArray
    params: CraneParams
    locked: bool = False
    pendulum: Pendulum | None = field(default=None, repr=False, compare=False)

    @property
    def n_modes(self) -> int:
        return int(self.freqs.size)

    def coef(self, output: str) -> FloatArray:
        """The output coefficients by name: 'theta', 'eta_rel' (alias 'eta') or 'eta_abs'."""
        names = {"theta": self.theta, "eta_rel": self.eta_rel, "eta": self.eta_rel,
                 "eta_abs": self.eta_abs}
        if output not in names:
            raise DesignError("output", output, "one of theta, eta_rel, eta_abs")
        return names[output]

    def static_gain(self, output: str = "theta") -> float:
        """Steady output per unit constant u'': sum coef_i p_i / w_i^2."""
        return float(self.coef(output) @ (self.p / self.freqs**2))

    def first(self, n: int) -> ModalModel:
        """The ``n`` lowest modes (what a designer models; the rest are 'unmodelled')."""
        if n is None:          # --design-modes auto reaches only the commands that choose
            raise DesignError("design_modes", "auto", "a whole number of modes here (auto: "
                              "msic compare and msic-codegen choose the modes)")
        if not 1 <= n <= self.n_modes:
            raise DesignError("modes", n, f"between 1 and {self.n_modes}")
        sl = slice(0, n)
        return replace(self, freqs=self.freqs[sl], zetas=self.zetas[sl], p=self.p[sl],
                       theta=self.theta[sl], eta_rel=self.eta_rel[sl],
                       eta_abs=self.eta_abs[sl], shapes=self.shapes[:, sl])

    def with_more_slosh(self, k: int) -> ModalModel:
        """The same crane with ``k`` more sloshing modes than this model has (a guard).

        Every mode is solved again (the coupled modes move by ~1e-6 with the truncation);
        the new modes take the damping of the highest one here.

        Parameters
        ----------
        k : int
            Extra sloshing modes, >= 1.

        Returns
        -------
        ModalModel

        Raises
        ------
        DesignError
            ``k`` below 1, or the model with them out of range.
        """
        if not isinstance(k, int) or k < 1:
            raise DesignError("k", k, "a whole number of extra sloshing modes >= 1")
        n_slosh = self.n_modes - (0 if self.locked else 1)
        z = np.concatenate((self.zetas, np.full(k, self.zetas[-1])))
        return modal_model(self.params, n_slosh + k, z, self.locked)

    def with_damping(self, zetas: ArrayLike) -> ModalModel:
        _, z = check_modes(self.freqs, zetas)
        return replace(self, zetas=z)

    def damping_matrix(self) -> FloatArray:
        """Physical C with the modal damping: M Phi diag(2 zeta w) Phi^T M, Phi mass-normalized.

        Only for the full model (all modes kept), which the ODE references integrate.
        """
        M, _, _ = self.matrices()
        phi = self.shapes / np.sqrt(np.einsum("ji,jk,ki->i", self.shapes, M, self.shapes))
        return M @ phi @ np.diag(2 * self.zetas * self.freqs) @ phi.T @ M

    def matrices(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(M, K, b) in physical coordinates (see the module docstring)."""
        if self.locked:
            liq = liquid_model(self.params.W, self.params.h, self.params.depth,
                               self.params.rho_liquid, self.params.g, self.n_modes)
            return np.diag(liq.masses), np.diag(liq.stiffness), liq.masses.copy()
        if self.pendulum is None or self.shapes.shape[0] != self.shapes.shape[1]:
            raise DesignError("model", "truncated", "the full modal model (not .first(n))")
        return self.pendulum.matrices


def modal_model(params: CraneParams | None = None, n_slosh: int = 6,
                zetas: ArrayLike | None = None, locked: bool = False) -> ModalModel:
    """The plant's Eq. 1: N + 1 coupled modes (swing + N sloshing), ascending in w.

    ``locked=True``: the container translates with the jib without swinging
    (a tank on a cart): the N tank-alone sloshing modes, q_n = y_n, p_n = -1.
    ``zetas``: one modal damping ratio for all modes or one per mode [0].

    Parameters
    ----------
    params : CraneParams, optional
        The plant [Table 1].
    n_slosh : int
        Sloshing modes N.
    zetas : array_like, optional
        Modal damping.
    locked : bool

    Returns
    -------
    ModalModel
        Frequencies ``freqs`` (rad/s), damping, participation factors ``p`` and
        the outputs theta, eta per mode.

    Raises
    ------
    DesignError
        ``n_slosh`` out of range, bad damping, or an unstable pendulum.
    """
    prm = CraneParams() if params is None else params
    n = _check_n(n_slosh)
    if locked:
        liq = liquid_model(prm.W, prm.h, prm.depth, prm.rho_liquid, prm.g, n)
        w, z = check_modes(liq.freqs, zetas)
        return ModalModel(w, z, -np.ones(n), np.zeros(n), liq.wall_gain.copy(),
                          liq.wall_gain.copy(), np.eye(n), prm, True, None)
    pend = pendulum(prm, n)
    M, K, b = pend.matrices
    lam, phi = eigh(K, M)
    if lam[0] <= 0:
        raise DesignError("params", "unstable", "a stable pendulum (the free-surface effect "
                          "exceeds the pendulum's restoring moment)")
    w, z = check_modes(np.sqrt(lam), zetas)
    swing = phi[0].copy()
    # scale each mode so that theta = sum q_i; a mode without swing keeps mass scaling
    tiny = np.abs(swing) < 1e-12 * np.max(np.abs(phi), axis=0)
    scale = np.where(tiny, 1.0, swing)
    shapes = phi / scale
    p = -scale * (phi.T @ b)
    eta_rel = pend.liquid.wall_gain @ shapes[1:]
    theta = shapes[0].copy()
    return ModalModel(w, z, p, theta, eta_rel, eta_rel + prm.W / 2 * theta, shapes, prm,
                      False, pend)
