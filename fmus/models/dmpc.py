"""Distributed model predictive control (DMPC) of the active suspension (paper section 5).

The vertical model is split as in the paper's eq. 29 into ``M = 4`` suspension subsystems
(``x_i = [ż_s, z_s, ż_r, z_r]``, input ``u_i = F_a``, disturbance ``w_i = [z_g, F_u]``, outputs
``y_i = [z_b − z_s, z_s − z_r, z_r − z_g]``) and the body (``x_5 = [ż_c, z_c, θ̇, θ, φ̇, φ]``,
disturbance ``w_5 = [a_x, a_y]``, outputs ``y_5 = [z̈_c, θ, φ]``), with the coupling terms
``A_i5, A_5i, B_5i`` (and ``C_i5, C_5i, D_5i`` in the outputs). The body is not controlled; it is
the predictor through which the four corners see each other.

What this module does with it (docs/model.md has the reasoning):

- exact zero-order-hold discretisation at the control period (the paper's ``I + τA`` is unstable);
- the paper's cost (eq. 32) on **normalised** outputs and input, ``ỹ = y / y_ref``, ``ũ = u / u_ref``,
  with the paper's weights, plus an optional LQR terminal cost;
- disturbances held over the horizon at their measured values; the UEF modelled as a negative
  stiffness ``k_e`` about the measured point (:func:`with_uef_stiffness`);
- one OSQP problem per corner (set up once, warm-started, updated with new vectors); the corners
  coordinate by a relaxed Jacobi exchange of their plans (cooperative DMPC: each corner minimises
  the global cost over its own input sequence, the others' plans held), with a monotonicity
  safeguard; its fixed point is the centralised optimum;
- ``|F_a| ≤ u_max`` hard; suspension deflection and tyre dynamic load as soft constraints with one
  slack per corner and output (the worst violation over the horizon), so every QP is feasible;
- a failed QP keeps that corner's previous plan shifted by one period (zero beyond it) and is
  counted; the output is never NaN for finite inputs.

Units: SI at the interface (states m, m/s, rad, rad/s; forces N); the QPs work in normalised units.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, fields, replace

import numpy as np
import osqp
import scipy.sparse as sp
from scipy.linalg import schur, solve_sylvester

from .control import LinearPlant, Measurement, SampledLaw, zoh
from .jit import kernel
from .vertical import LinearVerticalModel, VerticalParams, linear_model

__all__ = [
    "CoupledSystem",
    "DmpcController",
    "DmpcParams",
    "FastModeFilter",
    "MpcProblem",
    "MpcSolution",
    "build_problem",
    "coupled_system",
    "dare",
    "fast_mode_filter",
    "vehicle_controller",
    "with_uef_stiffness",
]

_OK = (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE)
_OK_VALUES = frozenset(int(s) for s in _OK)  # int membership: no enum comparisons per solve
CHECK_TERMINATION = 1


@dataclass(frozen=True)
class CoupledSystem:
    """Continuous-time decomposition of eq. 29: ``M`` corner subsystems coupled through the body.

    Corner ``i`` (arrays indexed by corner first)::

        ẋ_i = A_i x_i + A_i5 x_5 + B_i u_i + B_wi w_i
        y_i = C_i x_i + C_i5 x_5 + D_i u_i + E_wi w_i

    Body::

        ẋ_5 = A_5 x_5 + Σ A_5i x_i + Σ B_5i u_i + B_w5 w_5
        y_5 = C_5 x_5 + Σ C_5i x_i + Σ D_5i u_i + E_w5 w_5

    Shapes: ``A_i (M,n,n)``, ``A_i5 (M,n,n5)``, ``B_i (M,n)``, ``B_wi (M,n,nw)``, ``A_5 (n5,n5)``,
    ``A_5i (M,n5,n)``, ``B_5i (M,n5)``, ``B_w5 (n5,nw5)``, ``C_i (M,p,n)``, ``C_i5 (M,p,n5)``,
    ``D_i (M,p)``, ``E_wi (M,p,nw)``, ``C_5 (p5,n5)``, ``C_5i (M,p5,n)``, ``D_5i (M,p5)``,
    ``E_w5 (p5,nw5)``.
    """

    A_i: np.ndarray
    A_i5: np.ndarray
    B_i: np.ndarray
    B_wi: np.ndarray
    A_5: np.ndarray
    A_5i: np.ndarray
    B_5i: np.ndarray
    B_w5: np.ndarray
    C_i: np.ndarray
    C_i5: np.ndarray
    D_i: np.ndarray
    E_wi: np.ndarray
    C_5: np.ndarray
    C_5i: np.ndarray
    D_5i: np.ndarray
    E_w5: np.ndarray
    B_wi5: np.ndarray | None = None  # (M,n,nw5) corner response to w_5 (link load transfer); None = 0

    def __post_init__(self):
        if self.B_wi5 is None:
            object.__setattr__(
                self, "B_wi5", np.zeros((self.A_i.shape[0], self.A_i.shape[1], self.B_w5.shape[1]))
            )
        for f in fields(self):
            object.__setattr__(self, f.name, np.array(getattr(self, f.name), dtype=float))
        m, n, n5, nw = self.M, self.n, self.n5, self.nw
        p, p5, nw5 = self.C_i.shape[1], self.C_5.shape[0], self.B_w5.shape[1]
        expected = {
            "A_i": (m, n, n),
            "A_i5": (m, n, n5),
            "B_i": (m, n),
            "B_wi": (m, n, nw),
            "A_5": (n5, n5),
            "A_5i": (m, n5, n),
            "B_5i": (m, n5),
            "B_w5": (n5, nw5),
            "C_i": (m, p, n),
            "C_i5": (m, p, n5),
            "D_i": (m, p),
            "E_wi": (m, p, nw),
            "C_5": (p5, n5),
            "C_5i": (m, p5, n),
            "D_5i": (m, p5),
            "E_w5": (p5, nw5),
            "B_wi5": (m, n, nw5),
        }
        for name, shape in expected.items():
            if getattr(self, name).shape != shape:
                raise ValueError(f"{name} has shape {getattr(self, name).shape}, expected {shape}")
            if not np.all(np.isfinite(getattr(self, name))):
                raise ValueError(f"{name} is not finite")

    @property
    def M(self) -> int:
        return self.A_i.shape[0]

    @property
    def n(self) -> int:
        return self.A_i.shape[1]

    @property
    def n5(self) -> int:
        return self.A_5.shape[0]

    @property
    def nw(self) -> int:
        return self.B_wi.shape[2]

    @property
    def p(self) -> int:
        return self.C_i.shape[1]

    @property
    def p5(self) -> int:
        return self.C_5.shape[0]

    def full(self) -> LinearPlant:
        """The assembled system: ``x = [x_1..x_M, x_5]``, ``u = [u_1..u_M]``,
        ``w = [w_1..w_M, w_5]``, ``y = [y_1..y_M, y_5]``."""
        m, n, n5, nw, p, p5 = self.M, self.n, self.n5, self.nw, self.p, self.p5
        nw5 = self.B_w5.shape[1]
        nx, ny, nwt = m * n + n5, m * p + p5, m * nw + nw5
        a = np.zeros((nx, nx))
        b = np.zeros((nx, m))
        bw = np.zeros((nx, nwt))
        c = np.zeros((ny, nx))
        d = np.zeros((ny, m))
        ew = np.zeros((ny, nwt))
        s5, o5, v5 = slice(m * n, nx), slice(m * p, ny), slice(m * nw, nwt)
        for i in range(m):
            si, oi, vi = slice(i * n, (i + 1) * n), slice(i * p, (i + 1) * p), slice(i * nw, (i + 1) * nw)
            a[si, si] = self.A_i[i]
            a[si, s5] = self.A_i5[i]
            a[s5, si] = self.A_5i[i]
            b[si, i] = self.B_i[i]
            b[s5, i] = self.B_5i[i]
            bw[si, vi] = self.B_wi[i]
            bw[si, v5] = self.B_wi5[i]
            c[oi, si] = self.C_i[i]
            c[oi, s5] = self.C_i5[i]
            c[o5, si] = self.C_5i[i]
            d[oi, i] = self.D_i[i]
            d[o5, i] = self.D_5i[i]
            ew[oi, vi] = self.E_wi[i]
        a[s5, s5] = self.A_5
        bw[s5, v5] = self.B_w5
        c[o5, s5] = self.C_5
        ew[o5, v5] = self.E_w5
        return LinearPlant(a, b, bw, c, d, ew)


def coupled_system(model: LinearVerticalModel, *, link_forces: bool = False) -> CoupledSystem:
    """The decomposition of :func:`fmus.models.vertical.linear_model` (one source of truth).

    ``link_forces``: also predict the links' load transfer on the stators (``B_ground``, outside
    eq. 29) from the measured ``a_x, a_y``, with the ground forces of steady driving
    ``F_X = m a_x``, ``F_yf = m a_y b/(a+b)``, ``F_yr = m a_y a/(a+b)`` (m the whole car's mass).
    """
    p = model.params
    m_tot, wb = p.m_total, p.wheelbase
    ground = np.array([[m_tot, 0.0], [0.0, m_tot * p.b / wb], [0.0, m_tot * p.a / wb]])
    bg = np.asarray(model.B_ground) @ ground if link_forces else np.zeros((np.asarray(model.A).shape[0], 2))

    def corners(blocks, squeeze=False):
        arr = np.array([np.asarray(b, dtype=float) for b in blocks])
        return arr[..., 0] if squeeze else arr

    return CoupledSystem(
        A_i=corners(model.A_i),
        A_i5=corners(model.A_i5),
        B_i=corners(model.B_i, squeeze=True),
        B_wi=corners(model.B_wi),
        A_5=model.A_5,
        A_5i=corners(model.A_5i),
        B_5i=corners(model.B_5i, squeeze=True),
        B_w5=model.B_w5,
        C_i=corners(model.C_i),
        C_i5=corners(model.C_i5),
        D_i=corners(model.D_i, squeeze=True),
        E_wi=corners(model.E_wi),
        C_5=model.C_5,
        C_5i=corners(model.C_5i),
        D_5i=corners(model.D_5i, squeeze=True),
        E_w5=model.E_w5,
        B_wi5=np.array([bg[model.corner_states(i)] for i in range(len(model.A_i))]),
    )


def with_uef_stiffness(
    system: CoupledSystem, k_e: float, ecc_row: np.ndarray, fu_index: int
) -> CoupledSystem:
    """The system with the UEF modelled as ``F_u = F_u,0 + k_e·(ecc − ecc_0)`` about a measured point.

    ``ecc = ecc_row · x_i`` (e.g. ``[0, 1, 0, −1]`` for ``z_s − z_r``); ``fu_index`` is the column
    of ``F_u`` in ``w_i``. The linear part moves into ``A_i`` (and ``C_i``); the caller feeds
    ``F_u,0 − k_e·ecc_0`` as the disturbance, held over the horizon.
    """
    ecc_row = np.asarray(ecc_row, dtype=float)
    a_i = system.A_i + k_e * system.B_wi[:, :, fu_index][:, :, None] * ecc_row[None, None, :]
    c_i = system.C_i + k_e * system.E_wi[:, :, fu_index][:, :, None] * ecc_row[None, None, :]
    return replace(system, A_i=a_i, C_i=c_i)


@dataclass(frozen=True)
class DmpcParams:
    """Parameters of the suspension MPC (docs/parameters.md: values, reasons).

    Weights have the paper's structure (section 5.2); they act on outputs and input divided by the
    reference scales ``y_ref_*``, ``u_ref`` (same units as the signals).
    """

    period: float = 5e-3  # s, control period
    horizon: int = 10  # prediction steps
    q_body: tuple[float, float, float] = (200.0, 500.0, 500.0)  # Q5 on [z̈_c, θ, φ]
    q_corner: tuple[float, float, float] = (50.0, 1000.0, 100.0)  # Qi on [SD, RE, tyre defl.]
    r_corner: float = 0.1  # Ri on F_a
    omega_corner: float = 0.2  # ω_i
    omega_body: float = 0.2  # ω_5
    y_ref_body: tuple[float, float, float] = (0.84, 0.014, 0.008)  # m/s², rad, rad (tuned, see docs)
    y_ref_corner: tuple[float, float, float] = (0.016, 1.5e-3, 3.0e-3)  # m, m, m (tuned, see docs)
    u_ref: float = 100.0  # N
    u_max: float = 2000.0  # N, |F_a| ≤ u_max (hard)
    sd_max: float = 0.05  # m, soft limit on |z_b − z_s|
    tdl_max: float = 1500.0  # N, soft limit on |k_t (z_r − z_g)|
    soft_linear: float = 0.0  # linear slack penalty (exact penalty if large; slow for ADMM, see docs)
    soft_quadratic: float = 1.0e4  # quadratic slack penalty (normalised cost units)
    terminal: str = "lqr"  # 'lqr' (DARE cost-to-go) or 'none' (the paper)
    k_uef: float = 2.25e6  # N/m, UEF stiffness of the prediction model
    # Hold the measured UEF's deviation from k_uef·ecc over the horizon. Off by default: that
    # deviation is mostly the current-driven force rotating at 2·f_e (≈490 Hz at 20 m/s), which
    # a controller sampled every few ms sees aliased; acting on it only adds actuator noise.
    uef_residual: bool = False
    mode: str = "distributed"  # or 'centralised'
    coord_iterations: int = 8  # maximum Jacobi exchanges per period
    coord_tol: float = 1e-5  # stop when an iteration lowers J by less than this fraction
    relaxation: float = 0.0  # Jacobi step α; 0 = automatic (from the block-Jacobi spectrum)
    momentum: bool = True  # heavy-ball acceleration of the Jacobi exchange (restarted on cost increase)
    # Predict the state over the step until the output takes effect: right when the master adds a
    # step of delay (Jacobi). Off by default: with Gauss-Seidel the vehicle uses the forces over
    # the very step after the one whose end state they were computed from (no delay).
    delay_compensation: bool = False
    # Measurement pre-filter of the model's fast modes (the four stator-rotor modes, ≈69 Hz):
    # the part of the measured state in their invariant subspace is replaced by its quasi-static
    # value under the held force and disturbances, a fraction ``fast_mode_filter`` of it
    # (1 = the controller does not see those modes ring; 0 = off). Modes above
    # ``fast_mode_cutoff`` Hz are fast. See :meth:`DmpcController.filter_state`.
    fast_mode_filter: float = 0.9
    fast_mode_cutoff: float = 40.0  # Hz
    osqp_eps_abs: float = 1e-4
    osqp_eps_rel: float = 1e-4
    osqp_max_iter: int = 400

    def __post_init__(self):
        if not (self.period > 0 and math.isfinite(self.period)):
            raise ValueError(f"period must be positive, got {self.period}")
        if int(self.horizon) != self.horizon or self.horizon < 1:
            raise ValueError(f"horizon must be a positive integer, got {self.horizon}")
        for name in ("y_ref_body", "y_ref_corner"):
            if len(getattr(self, name)) != 3 or min(getattr(self, name)) <= 0:
                raise ValueError(f"{name} must be three positive scales, got {getattr(self, name)}")
        for name in ("u_ref", "u_max", "sd_max", "tdl_max", "r_corner", "omega_corner"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        for name in ("omega_body", "soft_linear", "soft_quadratic", "k_uef", "coord_tol", "relaxation"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be non-negative, got {getattr(self, name)}")
        if min(self.q_body) < 0 or min(self.q_corner) < 0:
            raise ValueError("weights must be non-negative")
        if self.terminal not in ("lqr", "none"):
            raise ValueError(f"terminal must be 'lqr' or 'none', got {self.terminal!r}")
        if self.mode not in ("distributed", "centralised"):
            raise ValueError(f"mode must be 'distributed' or 'centralised', got {self.mode!r}")
        if self.coord_iterations < 1 or self.osqp_max_iter < 1:
            raise ValueError("coord_iterations and osqp_max_iter must be at least 1")
        if self.relaxation > 2:
            raise ValueError(f"relaxation must be at most 2, got {self.relaxation}")
        if not 0.0 <= self.fast_mode_filter <= 1.0:
            raise ValueError(f"fast_mode_filter must lie in [0, 1], got {self.fast_mode_filter}")
        if not (self.fast_mode_cutoff > 0 and math.isfinite(self.fast_mode_cutoff)):
            raise ValueError(f"fast_mode_cutoff must be positive, got {self.fast_mode_cutoff}")


def dare(
    a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray, s: np.ndarray, tol: float = 1e-13
) -> np.ndarray:
    """Stabilising solution of the discrete Riccati equation of ``Σ xᵀQx + 2xᵀSu + uᵀRu``.

    Structure-preserving doubling (Chu et al. 2005) on the cross-term-free form: robust where the
    QZ-based solver fails on this model (a 1 Hz body next to a 100 Hz stator-rotor mode) and
    quadratically convergent; deterministic.
    """
    r_inv = np.linalg.inv(r)
    a_k = a - b @ r_inv @ s.T
    g_k = b @ r_inv @ b.T
    h_k = q - s @ r_inv @ s.T
    eye = np.eye(a.shape[0])
    for _ in range(100):
        w = eye + g_k @ h_k
        wa = np.linalg.solve(w, a_k)
        wg = np.linalg.solve(w, g_k)
        h_new = h_k + a_k.T @ h_k @ wa
        g_k = g_k + a_k @ wg @ a_k.T
        a_k = a_k @ wa
        h_new = 0.5 * (h_new + h_new.T)
        done = np.max(np.abs(h_new - h_k)) <= tol * max(1.0, np.max(np.abs(h_new)))
        h_k = h_new
        if done:
            return h_k
    raise ArithmeticError("the Riccati doubling iteration did not converge")


@dataclass(frozen=True)
class FastModeFilter:
    """The measurement pre-filter of the fast modes of ``ẋ = A x + B u + Bw w`` (see
    :func:`fast_mode_filter`): ``x_f = x − γ (P x + Ru u + Rw w)``.

    ``P`` is the spectral projector on the invariant subspace of the modes with ``|λ| > 2π f_c``
    (along the slow one; ``P A = A P``, ``P² = P``) and ``−(Ru u + Rw w)`` the quasi-static value of
    that component under held ``u``, ``w``. ``n_fast``: the subspace's dimension (0: no fast mode,
    the filter is the identity)."""

    P: np.ndarray
    Ru: np.ndarray
    Rw: np.ndarray
    n_fast: int

    def apply(self, x: np.ndarray, u: np.ndarray, w: np.ndarray, gamma: float) -> np.ndarray:
        if self.n_fast == 0 or gamma == 0.0:
            return x
        return x - gamma * (self.P @ x + self.Ru @ u + self.Rw @ w)


def fast_mode_filter(plant: LinearPlant, cutoff_hz: float) -> FastModeFilter:
    """:class:`FastModeFilter` of the plant's modes above ``cutoff_hz`` (Hz).

    Ordered real Schur form ``A = Q [[T11, T12], [0, T22]] Qᵀ`` with the fast eigenvalues in
    ``T11``; the Sylvester equation ``T11 X − X T22 = T12`` block-diagonalises it. The fast modal
    coordinates are ``ζ = L x`` with ``L = [I, X] Qᵀ`` (``L A = T11 L``), their contribution to the
    state ``Q_f ζ``; under held inputs ``ζ`` settles at ``ζ* = −T11⁻¹ L (B u + Bw w)``. So
    ``P = Q_f L``, ``Ru = Q_f T11⁻¹ L B``, ``Rw = Q_f T11⁻¹ L Bw``. A state at the equilibrium of
    the held inputs is left unchanged for any γ; deterministic (no eigenvector normalisation).
    """
    a = np.asarray(plant.A, dtype=float)
    n = a.shape[0]
    omega_c = 2.0 * math.pi * float(cutoff_hz)
    t, q, n_fast = schur(a, output="real", sort=lambda re, im: math.hypot(re, im) > omega_c)
    m, nw = plant.B.shape[1], plant.Bw.shape[1]
    if n_fast == 0:
        return FastModeFilter(np.zeros((n, n)), np.zeros((n, m)), np.zeros((n, nw)), 0)
    t11, t12, t22 = t[:n_fast, :n_fast], t[:n_fast, n_fast:], t[n_fast:, n_fast:]
    x = solve_sylvester(t11, -t22, t12) if n_fast < n else np.zeros((n_fast, 0))
    left = np.hstack([np.eye(n_fast), x]) @ q.T
    q_f = q[:, :n_fast]
    settle = np.linalg.solve(t11, left @ np.hstack([plant.B, plant.Bw]))
    r = q_f @ settle
    return FastModeFilter(q_f @ left, r[:, :m], r[:, m:], int(n_fast))


@dataclass(frozen=True)
class MpcProblem:
    """The condensed QP of the whole horizon, in normalised units, corners' inputs corner-major.

    Decision ``ũ`` (M·N,): ``ũ[i·N + j] = F_a,i(k + j) / u_ref``. Cost (eq. 32 normalised)::

        J(ũ) = ũᵀ H ũ + 2 (Fx x0 + Fw w)ᵀ ũ + r(x0, w)

    with ``r`` the cost of the free response. Soft-constrained outputs at steps 1..N, divided by
    their limits, rows ordered (corner, output, step): ``z = Zx x0 + Zw w + Zu ũ``, ``|z| ≤ 1``.
    """

    H: np.ndarray
    Fx: np.ndarray
    Fw: np.ndarray
    Zx: np.ndarray
    Zu: np.ndarray
    Zw: np.ndarray
    Yx: np.ndarray  # normalised weighted outputs of the free response (for r)
    Yw: np.ndarray
    Yu: np.ndarray
    y_weight: np.ndarray
    Tx: np.ndarray  # terminal deviation x_N − x_ss of the free response, and its sensitivity
    Tw: np.ndarray
    Tu: np.ndarray
    P: np.ndarray  # terminal weight on x_N
    M: int
    N: int
    n_con: int  # soft-constrained outputs per corner
    u_bound: float  # u_max / u_ref
    ad: np.ndarray  # discrete model at the control period (for diagnostics and tests)
    bd: np.ndarray
    bwd: np.ndarray

    def free_cost(self, x0: np.ndarray, w: np.ndarray) -> float:
        r = self.Yx @ x0 + self.Yw @ w
        t = self.Tx @ x0 + self.Tw @ w
        return float(r @ (self.y_weight * r) + t @ self.P @ t)

    def gradient(self, x0: np.ndarray, w: np.ndarray) -> np.ndarray:
        return self.Fx @ x0 + self.Fw @ w

    def constraint_offset(self, x0: np.ndarray, w: np.ndarray) -> np.ndarray:
        return self.Zx @ x0 + self.Zw @ w


def build_problem(
    system: CoupledSystem,
    params: DmpcParams,
    limits: np.ndarray,
    con_index: tuple[int, ...] = (0, 2),
    road_index: tuple[int, ...] = (0,),
) -> MpcProblem:
    """Condense the MPC of ``system`` (continuous, SI) over the horizon.

    ``con_index``: indices of the soft-constrained outputs in ``y_i``; ``limits``: their limits in
    output units (e.g. ``[sd_max, tdl_max / k_t]``); ``road_index``: the road columns of ``w_i``
    (the terminal cost's equilibrium follows them).
    """
    plant = system.full()
    m, n_h, tau = system.M, int(params.horizon), params.period
    nx, nwt = plant.A.shape[0], plant.Bw.shape[1]
    ad, bd_all = zoh(plant.A, np.hstack([plant.B, plant.Bw]), tau)
    bd, bwd = bd_all[:, :m], bd_all[:, m:]

    y_ref = np.concatenate([np.tile(params.y_ref_corner, m), params.y_ref_body])
    y_weight1 = np.concatenate(
        [
            np.tile(np.asarray(params.q_corner) * params.omega_corner, m),
            np.asarray(params.q_body) * params.omega_body,
        ]
    )
    u_weight1 = np.full(m, params.r_corner * params.omega_corner)
    cn = plant.C / y_ref[:, None]  # normalised outputs
    dn = plant.D * params.u_ref / y_ref[:, None]
    ewn = plant.Ew / y_ref[:, None]
    bn = bd * params.u_ref  # normalised input

    # state sequence x_0..x_N, time-major inputs ũ_t[j·M + i]
    sx = np.empty((n_h + 1, nx, nx))
    su = np.zeros((n_h + 1, nx, n_h * m))
    sw = np.zeros((n_h + 1, nx, nwt))
    sx[0] = np.eye(nx)
    for j in range(n_h):
        sx[j + 1] = ad @ sx[j]
        su[j + 1] = ad @ su[j]
        su[j + 1][:, j * m : (j + 1) * m] += bn
        sw[j + 1] = ad @ sw[j] + bwd
    ny = cn.shape[0]
    yx = np.concatenate([cn @ sx[j] for j in range(n_h)])
    yw = np.concatenate([cn @ sw[j] + ewn for j in range(n_h)])
    yu = np.concatenate([cn @ su[j] for j in range(n_h)])
    for j in range(n_h):
        yu[j * ny : (j + 1) * ny, j * m : (j + 1) * m] += dn
    y_weight = np.tile(y_weight1, n_h)
    u_weight = np.tile(u_weight1, n_h)

    if params.terminal == "lqr":
        q = cn.T @ (y_weight1[:, None] * cn)
        s = cn.T @ (y_weight1[:, None] * dn)
        r = dn.T @ (y_weight1[:, None] * dn) + np.diag(u_weight1)
        p_term = dare(ad, bn, q, r, s)
    else:
        p_term = np.zeros((nx, nx))

    # The terminal cost weighs x_N against the equilibrium on the held road, x_ss = (I − A_d)⁻¹
    # B_wd,road z_g (the car lifted and tilted with the road), not against zero: against zero it
    # would hold the body level against the road and inflate SD. The held a_x, a_y and F_u are left
    # out of x_ss: the pitch and roll they cause are to be corrected, not accepted.
    road = np.zeros(nwt, dtype=bool)
    for i in range(m):
        road[i * system.nw + np.asarray(road_index, dtype=int)] = True
    tw = sw[n_h] - np.linalg.solve(np.eye(nx) - ad, bwd * road)

    # corner-major permutation: corner-major k = i·N + j  <-  time-major j·M + i
    perm = np.array([j * m + i for i in range(m) for j in range(n_h)])
    yu, tu = yu[:, perm], su[n_h][:, perm]
    u_weight = u_weight[perm]
    h = yu.T @ (y_weight[:, None] * yu) + np.diag(u_weight) + tu.T @ p_term @ tu
    h = 0.5 * (h + h.T)
    fx = yu.T @ (y_weight[:, None] * yx) + tu.T @ p_term @ sx[n_h]
    fw = yu.T @ (y_weight[:, None] * yw) + tu.T @ p_term @ tw

    # soft-constrained outputs z at steps 1..N, rows (corner, output, step)
    limits = np.asarray(limits, dtype=float)
    if limits.shape != (len(con_index),) or np.any(limits <= 0):
        raise ValueError(f"limits must be {len(con_index)} positive values, got {limits}")
    rows = []
    for i in range(m):
        for k, idx in enumerate(con_index):
            out = i * system.p + idx
            if np.any(plant.D[out] != 0):
                raise ValueError(f"constrained output {idx} of corner {i} has direct feedthrough")
            rows.append((out, limits[k]))
    zx = np.concatenate([[plant.C[o] @ sx[j] / lim for j in range(1, n_h + 1)] for o, lim in rows])
    zw = np.concatenate(
        [[(plant.C[o] @ sw[j] + plant.Ew[o]) / lim for j in range(1, n_h + 1)] for o, lim in rows]
    )
    zu = np.concatenate([[plant.C[o] @ su[j] / lim for j in range(1, n_h + 1)] for o, lim in rows])[:, perm]

    return MpcProblem(
        H=h,
        Fx=fx,
        Fw=fw,
        Zx=zx,
        Zu=zu,
        Zw=zw,
        Yx=yx,
        Yw=yw,
        Yu=yu,
        y_weight=y_weight,
        Tx=sx[n_h],
        Tw=tw,
        Tu=tu,
        P=p_term,
        M=m,
        N=n_h,
        n_con=len(con_index),
        u_bound=params.u_max / params.u_ref,
        ad=ad,
        bd=bd,
        bwd=bwd,
    )


@dataclass
class MpcSolution:
    """Result of one control period. ``plan`` (M, N) in N; the others are diagnostics."""

    u: np.ndarray  # (M,) N, the forces applied now
    plan: np.ndarray  # (M, N) N
    cost: float  # J of the plan (eq. 32, normalised units, soft penalties included)
    iterations: int  # coordination iterations (1 for the centralised MPC)
    residual: float  # max |Δũ| of the last coordination iteration (normalised)
    qp_iterations: int  # OSQP iterations summed over every QP solved
    failures: int  # QPs that failed in this period


def _settings(params: DmpcParams) -> dict:
    # adaptive_rho_interval fixed: an interval of 0 would adapt on wall-clock time (not deterministic)
    return dict(
        verbose=False,
        warm_starting=True,
        polishing=False,
        eps_abs=params.osqp_eps_abs,
        eps_rel=params.osqp_eps_rel,
        max_iter=int(params.osqp_max_iter),
        adaptive_rho=True,
        adaptive_rho_interval=25,
        check_termination=CHECK_TERMINATION,
        scaling=10,
    )


# -- the coordination's vector algebra, compiled (the QP solves stay OSQP calls) ------------------
@kernel
def _np_sum(a):
    """Σ a in numpy's order (pairwise: eight partial sums from eight elements on, up to 128)."""
    n = a.shape[0]
    if n < 8:
        total = 0.0
        for i in range(n):
            total += a[i]
        return total
    r0, r1, r2, r3, r4, r5, r6, r7 = a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7]
    i = 8
    while i < n - n % 8:
        r0 += a[i]
        r1 += a[i + 1]
        r2 += a[i + 2]
        r3 += a[i + 3]
        r4 += a[i + 4]
        r5 += a[i + 5]
        r6 += a[i + 6]
        r7 += a[i + 7]
        i += 8
    total = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        total += a[i]
        i += 1
    return total


@kernel
def _coord_cost(plan, h, g, zu, z0, free, n_rows, n_steps, soft_q, soft_l):
    """J of a normalised plan: ``ũᵀHũ + 2 gᵀũ + free`` plus the soft-limit penalty of the worst
    violation of each of the ``n_rows`` constrained outputs over its ``n_steps`` steps (the
    arithmetic of :meth:`DmpcController.cost`)."""
    j = np.dot(plan, np.dot(h, plan)) + np.dot(2.0 * g, plan) + free
    z = z0 + np.dot(zu, plan)
    if -1.0 <= z.min() and z.max() <= 1.0:  # no soft limit violated (the usual case): s = 0
        return j + 0.0
    s = np.empty(n_rows)
    for r in range(n_rows):
        worst = abs(z[r * n_steps])
        for k in range(1, n_steps):
            v = abs(z[r * n_steps + k])
            if v > worst or math.isnan(v):
                worst = v
        s[r] = max(0.0, worst - 1.0)
    return j + (np.dot(soft_q * s, s) + 2.0 * soft_l * _np_sum(s))


@kernel
def _coord_inputs(g, z0, h_off, z_off, u, nu, nr, qv, lv, uv):
    """Every corner QP's data for one coordination iteration: linear term ``g_i + (H_off ũ)_i``
    into ``qv[i, :nu]``, soft-row bounds ``1 - c_i`` into ``uv[i, nu:nu+nr]`` and ``-1 - c_i`` into
    ``lv[i, nu+nr:nu+2nr]`` with ``c = z0 + Z_off ũ`` (the others' plans held)."""
    q_all = g + np.dot(h_off, u)
    c_all = z0 + np.dot(z_off, u)
    for i in range(qv.shape[0]):
        qv[i, :nu] = q_all[i * nu : (i + 1) * nu]
        uv[i, nu : nu + nr] = 1.0 - c_all[i * nr : (i + 1) * nr]
        lv[i, nu + nr : nu + 2 * nr] = -1.0 - c_all[i * nr : (i + 1) * nr]


@kernel
def _coord_step(u, u_prev, xv, okv, alpha, beta, a_safe, bound, j_u, h, g, zu, z0, free, n_rows,
                n_steps, soft_q, soft_l, best, cand):  # fmt: skip
    """The plans' move after the corners' QPs (OSQP's x in ``xv`` where ``okv``, else the current
    plan kept): ``cand = clip(ũ + α(ũ* − ũ) + β(ũ − ũ_prev))``, or the safe convex step
    ``ũ + a_safe (ũ* − ũ)`` if that raises J. Returns ``(J(cand), max |cand − ũ|, mask)``, bit i
    of ``mask`` set where corner i's x was not finite (then treated as failed)."""
    nu = n_steps
    not_finite = 0
    for i in range(xv.shape[0]):
        if okv[i] != 0.0:
            for k in range(nu):
                if not math.isfinite(xv[i, k]):
                    okv[i] = 0.0
                    not_finite |= 1 << i
                    break
        for k in range(nu):
            j = i * nu + k
            if okv[i] != 0.0:
                v = xv[i, k]
                best[j] = -bound if v < -bound else (bound if v > bound else v)
            else:
                best[j] = u[j]
    for j in range(u.shape[0]):
        v = u[j] + alpha * (best[j] - u[j]) + beta * (u[j] - u_prev[j])
        cand[j] = -bound if v < -bound else (bound if v > bound else v)
    j_c = _coord_cost(cand, h, g, zu, z0, free, n_rows, n_steps, soft_q, soft_l)
    if j_c > j_u:
        for j in range(u.shape[0]):
            cand[j] = u[j] + a_safe * (best[j] - u[j])
        j_c = _coord_cost(cand, h, g, zu, z0, free, n_rows, n_steps, soft_q, soft_l)
    residual = 0.0
    for j in range(u.shape[0]):
        d = abs(cand[j] - u[j])
        if d > residual or math.isnan(d):
            residual = d
    return j_c, residual, not_finite


class _SoftQp:
    """One OSQP problem over ``[ũ (nu), s (n_con)]``: cost ½ũᵀHũ + qᵀũ + ½ρ₂|s|² + ρ₁Σs,
    box ``|ũ| ≤ ū``, soft rows ``|G ũ + c| ≤ 1 + s_k`` (row blocks of N per slack), ``s ≥ 0``."""

    def __init__(
        self, h: np.ndarray, g: np.ndarray, n_slack: int, n_steps: int, bound: float, params: DmpcParams
    ):
        nu = h.shape[0]
        self.nu, self.ns, self.nrow = nu, n_slack, g.shape[0]
        self.bound = bound
        e = sp.kron(sp.eye(n_slack), np.ones((n_steps, 1)))  # row -> its slack
        a = sp.vstack(
            [
                sp.hstack([sp.eye(nu), sp.csc_matrix((nu, n_slack))]),
                sp.hstack([sp.csc_matrix(g), -e]),
                sp.hstack([sp.csc_matrix(g), e]),
                sp.hstack([sp.csc_matrix((n_slack, nu)), sp.eye(n_slack)]),
            ]
        ).tocsc()
        p = sp.block_diag([sp.csc_matrix(np.triu(h)), params.soft_quadratic * sp.eye(n_slack)]).tocsc()
        self.q = np.concatenate([np.zeros(nu), np.full(n_slack, params.soft_linear)])
        self.solver = osqp.OSQP()
        inf = self.solver.constant("OSQP_INFTY")  # OSQP's own infinity: no clipping needed later
        self.l = np.concatenate(
            [np.full(nu, -bound), np.full(self.nrow, -inf), np.zeros(self.nrow), np.zeros(n_slack)]
        )
        self.u = np.concatenate(
            [np.full(nu, bound), np.zeros(self.nrow), np.full(self.nrow, inf), np.full(n_slack, inf)]
        )
        self.solver.setup(p, self.q, a, self.l, self.u, **_settings(params))
        # The public update()/solve() of osqp 1.x add ~25 µs of Python per call (infinity look-ups,
        # an info namespace): call the extension object directly when it is there (osqp < 2).
        self.run_time = 0.0  # s, OSQP's own solve time summed (benchmarks only; never an output)
        self._core = getattr(self.solver, "_solver", None)
        if not all(hasattr(self._core, k) for k in ("update_data_vec", "solve", "info", "solution")):
            self._core = None

    def attach(self, q: np.ndarray, l: np.ndarray, u: np.ndarray) -> None:
        """Keep the data vectors in the given (contiguous) arrays from now on, e.g. rows of the
        coordination's stacked arrays, which :func:`_coord_inputs` fills for every corner at once."""
        for row, own in ((q, self.q), (l, self.l), (u, self.u)):
            row[:] = own
        self.q, self.l, self.u = q, l, u

    def solve(self, q: np.ndarray, c: np.ndarray) -> tuple[np.ndarray | None, int]:
        """Solve with linear term ``q`` and soft-row offsets ``c``; ``(ũ, iterations)``, ``ũ`` None
        if OSQP did not solve (then its primal restarts from zero, its duals are kept)."""
        nu, nr = self.nu, self.nrow
        self.q[:nu] = q
        np.subtract(1.0, c, out=self.u[nu : nu + nr])
        np.subtract(-1.0, c, out=self.l[nu + nr : nu + 2 * nr])
        x, iters = self.solve_prepared()
        if x is not None and not math.isfinite(x[:nu].sum()):
            self.restart()
            x = None
        return (None if x is None else x[:nu].clip(-self.bound, self.bound)), iters

    def restart(self) -> None:
        """Restart the primal from zero, keep the duals (re-growing them is what ADMM is slow at)."""
        self.solver.warm_start(x=np.zeros(self.nu + self.ns))

    def solve_prepared(self) -> tuple[np.ndarray | None, int]:
        """Solve with the data vectors as they are; ``(OSQP's x, iterations)``, x None (and the
        primal restarted) if OSQP did not solve. The caller checks x[:nu] is finite (else
        :meth:`restart`) and clips it to the box."""
        if self._core is not None:
            self._core.update_data_vec(self.q, self.l, self.u)  # positional: 0.6 µs less per call
            self._core.solve()
            info, x = self._core.info, self._core.solution.x
        else:
            self.solver.update(q=self.q, l=self.l, u=self.u)
            res = self.solver.solve(raise_error=False)
            info, x = res.info, res.x
        self.run_time += info.run_time
        if info.status_val not in _OK_VALUES or x is None:
            self.restart()
            return None, int(info.iter)
        return x, int(info.iter)


class DmpcController:
    """The suspension MPC: four corner QPs coordinated by relaxed Jacobi, or one centralised QP.

    ``system``: the continuous decomposition without the UEF stiffness (the measured UEF is a
    disturbance); ``tyre_stiffness`` (N/m) converts ``tdl_max`` to a tyre-deflection limit;
    ``ecc_row`` and ``fu_index`` locate ``ecc`` in ``x_i`` and ``F_u`` in ``w_i``.
    """

    def __init__(
        self,
        system: CoupledSystem,
        params: DmpcParams,
        *,
        tyre_stiffness: float,
        ecc_row: tuple[float, ...] = (0.0, 1.0, 0.0, -1.0),
        fu_index: int = 1,
    ):
        if not tyre_stiffness > 0:
            raise ValueError(f"tyre_stiffness must be positive, got {tyre_stiffness}")
        self.params = params
        self.base_system = system
        self.ecc_row = np.asarray(ecc_row, dtype=float)
        self.fu_index = int(fu_index)
        self.system = with_uef_stiffness(system, params.k_uef, self.ecc_row, self.fu_index)
        self.plant = self.system.full()
        self.fast_filter = fast_mode_filter(self.plant, params.fast_mode_cutoff)
        self.problem = build_problem(
            self.system, params, np.array([params.sd_max, params.tdl_max / tyre_stiffness])
        )
        pb = self.problem
        m, nh = pb.M, pb.N
        self._blocks = [slice(i * nh, (i + 1) * nh) for i in range(m)]
        self._zrows = [slice(i * pb.n_con * nh, (i + 1) * pb.n_con * nh) for i in range(m)]
        # couplings between corners only (own blocks zeroed): one mat-vec per iteration
        self._h_off = pb.H.copy()
        self._z_off = pb.Zu.copy()
        for b, z in zip(self._blocks, self._zrows, strict=True):
            self._h_off[b, b] = 0.0
            self._z_off[z, b] = 0.0
        # block-Jacobi spectrum of the unconstrained problem: eigenvalues of D⁻¹H, D = blkdiag(H_ii)
        d_inv_sqrt = np.zeros_like(pb.H)
        for b in self._blocks:
            w_, v_ = np.linalg.eigh(pb.H[b, b])
            d_inv_sqrt[b, b] = v_ @ np.diag(w_**-0.5) @ v_.T
        lam = np.linalg.eigvalsh(d_inv_sqrt @ pb.H @ d_inv_sqrt)
        lo, hi = float(lam[0]), float(lam[-1])
        self.jacobi_spectrum = (lo, hi)
        if params.momentum:  # optimal heavy ball for the preconditioned quadratic (Polyak)
            alpha = params.relaxation or 4.0 / (math.sqrt(hi) + math.sqrt(lo)) ** 2
            root = math.sqrt(hi / lo)
            self.momentum = ((root - 1.0) / (root + 1.0)) ** 2
            self.contraction = (root - 1.0) / (root + 1.0)
        else:
            alpha = params.relaxation or 2.0 / (lo + hi)
            self.momentum = 0.0
            self.contraction = float(max(abs(1 - alpha * lo), abs(1 - alpha * hi)))
        self.relaxation = float(alpha)
        self._corner_qps: list[_SoftQp] | None = None
        self._central_qp: _SoftQp | None = None
        self._lookahead: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self.reset()

    # -- state ----------------------------------------------------------------------------------
    def reset(self):
        """Forget the plan, the held output and the counters (OSQP problems are kept)."""
        pb = self.problem
        self.plan = np.zeros(pb.M * pb.N)  # normalised, corner-major
        self.u_held = np.zeros(pb.M)
        self.qp_failures = 0
        self.last: MpcSolution | None = None

    def _corners(self) -> list[_SoftQp]:
        if self._corner_qps is None:
            pb = self.problem
            self._corner_qps = qps = [
                _SoftQp(pb.H[b, b], pb.Zu[z, b], pb.n_con, pb.N, pb.u_bound, self.params)
                for b, z in zip(self._blocks, self._zrows, strict=True)
            ]
            # every corner's data vectors as rows of three arrays, filled by one kernel call
            self._qv = np.zeros((len(qps), len(qps[0].q)))
            self._lv = np.zeros((len(qps), len(qps[0].l)))
            self._uv = np.zeros((len(qps), len(qps[0].u)))
            for i, qp in enumerate(qps):
                qp.attach(self._qv[i], self._lv[i], self._uv[i])
            self._xv = np.zeros((len(qps), qps[0].nu + qps[0].ns))
            self._okv = np.zeros(len(qps))
        return self._corner_qps

    def _central(self) -> _SoftQp:
        if self._central_qp is None:
            pb = self.problem
            self._central_qp = _SoftQp(pb.H, pb.Zu, pb.M * pb.n_con, pb.N, pb.u_bound, self.params)
        return self._central_qp

    # -- cost -----------------------------------------------------------------------------------
    def cost(self, plan: np.ndarray, x0: np.ndarray, w: np.ndarray) -> float:
        """J of a normalised corner-major plan (eq. 32 normalised, with the soft penalties)."""
        pb = self.problem
        g = pb.gradient(x0, w)
        return float(
            plan @ pb.H @ plan
            + 2 * g @ plan
            + pb.free_cost(x0, w)
            + self._penalty(plan, pb.constraint_offset(x0, w))
        )

    def _penalty(self, plan: np.ndarray, z0: np.ndarray) -> float:
        pb = self.problem
        z = z0 + pb.Zu @ plan
        if -1.0 <= z.min() and z.max() <= 1.0:  # no soft limit violated (the usual case): s = 0
            return 0.0
        z = z.reshape(pb.M * pb.n_con, pb.N)
        s = np.maximum(0.0, np.max(np.abs(z), axis=1) - 1.0)
        return float(self.params.soft_quadratic * s @ s + 2 * self.params.soft_linear * s.sum())

    # -- solving --------------------------------------------------------------------------------
    def _shifted(self) -> np.ndarray:
        pb = self.problem
        p = self.plan.reshape(pb.M, pb.N)
        out = np.zeros_like(p)
        out[:, :-1] = p[:, 1:]
        return out.reshape(-1)

    def solve(
        self, x0: np.ndarray, w: np.ndarray, *, mode: str | None = None, iterations: int | None = None
    ) -> MpcSolution:
        """One control period from state ``x0`` and held disturbance ``w`` (the ordering of
        :meth:`CoupledSystem.full`, ``F_u`` already shifted by the UEF linearisation).

        ``mode`` and ``iterations`` (coordination iterations) override the parameters for this
        call. Updates the stored plan (used to warm-start and as the safe action) and returns it.
        """
        mode = mode or self.params.mode
        start = self._shifted()
        if mode == "centralised":
            sol = self._solve_centralised(x0, w, start)
        elif mode == "distributed":
            sol = self._solve_distributed(x0, w, start, iterations or int(self.params.coord_iterations))
        else:
            raise ValueError(f"mode must be 'distributed' or 'centralised', got {mode!r}")
        self.plan = sol
        self.last = self._solution(sol, x0, w)
        return self.last

    def _solution(self, plan: np.ndarray, x0, w) -> MpcSolution:
        pb, it = self.problem, self._diag
        forces = np.clip(plan.reshape(pb.M, pb.N) * self.params.u_ref, -self.params.u_max, self.params.u_max)
        return MpcSolution(
            u=forces[:, 0].copy(),
            plan=forces,
            cost=self.cost(plan, x0, w),
            iterations=it[0],
            residual=it[1],
            qp_iterations=it[2],
            failures=it[3],
        )

    def _solve_centralised(self, x0, w, start) -> np.ndarray:
        pb = self.problem
        u, iters = self._central().solve(pb.gradient(x0, w), pb.constraint_offset(x0, w))
        failures = 0
        if u is None:
            u, failures = start, 1
            self.qp_failures += 1
        self._diag = (1, 0.0, iters, failures)
        return u

    def _solve_distributed(self, x0, w, start, iterations: int) -> np.ndarray:
        """Relaxed Jacobi exchange with heavy-ball momentum and a monotone fallback.

        Each iteration, every corner minimises the global cost over its own sequence with the
        others' plans held (its QP sees them through ``H_ij ũ_j`` and the soft-constraint
        offsets); the plans then move ``ũ ← ũ + α(ũ* − ũ) + β(ũ − ũ_prev)``, clipped to the box.
        If that raises the cost, the momentum is dropped and the step is the convex combination
        ``ũ + (ũ* − ũ)/M``, which never raises it (Jensen).
        """
        pb, qps = self.problem, self._corners()
        g = pb.gradient(x0, w)
        z0 = pb.constraint_offset(x0, w)
        free = pb.free_cost(x0, w)
        u = start.copy()
        u_prev = u.copy()
        cand = np.empty_like(u)
        best = np.empty_like(u)
        alpha, beta, a_safe = self.relaxation, self.momentum, 1.0 / pb.M
        soft = (float(self.params.soft_quadratic), float(self.params.soft_linear))
        xv, okv, nu, nr = self._xv, self._okv, pb.N, pb.n_con * pb.N
        failures = qp_iter = 0
        residual, done = 0.0, 0
        j_u = _coord_cost(u, pb.H, g, pb.Zu, z0, free, pb.M * pb.n_con, pb.N, *soft)
        for it in range(1, iterations + 1):
            done = it
            # the others' plans enter corner i through H_ij ũ_j = Γ_iᵀ W (Γ_j ũ_j), their predicted
            # trajectories, and through their effect on i's soft-constrained outputs
            _coord_inputs(g, z0, self._h_off, self._z_off, u, nu, nr, self._qv, self._lv, self._uv)
            for i, qp in enumerate(qps):
                x, n_it = qp.solve_prepared()
                qp_iter += n_it
                if x is None:  # safe action for this corner: keep its current plan
                    failures += 1
                    okv[i] = 0.0
                else:
                    xv[i] = x
                    okv[i] = 1.0
            j_c, residual, not_finite = _coord_step(
                u, u_prev, xv, okv, alpha, beta, a_safe, pb.u_bound, j_u, pb.H, g, pb.Zu, z0, free,
                pb.M * pb.n_con, pb.N, *soft, best, cand,
            )  # fmt: skip
            if not_finite:  # OSQP "solved" to a non-finite x: a failure, that corner keeps its plan
                for i, qp in enumerate(qps):
                    if not_finite >> i & 1:
                        qp.restart()
                        failures += 1
            decrease = j_u - j_c
            u_prev, u, cand, j_u = u, cand, u_prev, j_c
            if decrease <= self.params.coord_tol * abs(j_c):  # converged: the cost stopped falling
                break
        self.qp_failures += failures
        self._diag = (done, residual, qp_iter, failures)
        return u

    def _cost_fast(self, plan, g, z0, free) -> float:
        return float(plan @ (self.problem.H @ plan) + 2 * g @ plan + free + self._penalty(plan, z0))

    def unconstrained_gains(self) -> tuple[np.ndarray, np.ndarray]:
        """First move of the unconstrained MPC as a linear law, ``u = −Kx x0 − Kw w`` (N), from
        ``ũ* = −H⁻¹(Fx x0 + Fw w)`` (the solution the QPs reach when no bound is active)."""
        pb = self.problem
        first = [b.start for b in self._blocks]
        sol = np.linalg.solve(pb.H, np.hstack([pb.Fx, pb.Fw]))[first] * self.params.u_ref
        return sol[:, : pb.Fx.shape[1]], sol[:, pb.Fx.shape[1] :]

    # -- measurement interface ------------------------------------------------------------------
    def vectors(self, meas: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """State and held disturbance of the prediction model from a measurement: the model carries
        the UEF as the negative stiffness k_e; the held ``F_u`` is the measured ``f_uef − k_e·ecc``
        with ``uef_residual``, else 0."""
        ecc = meas.corners @ self.ecc_row
        wi = meas.corner_disturbances().copy()
        if self.params.uef_residual:
            wi[:, self.fu_index] -= self.params.k_uef * ecc
        else:
            wi[:, self.fu_index] = 0.0
        return meas.state(), np.concatenate([wi.reshape(-1), meas.body_disturbance()])

    def filter_state(self, x0: np.ndarray, w: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        """The measured state with the fast modes' ringing removed (a fraction ``fast_mode_filter``):
        their component is replaced by its quasi-static value under the held force ``u`` (N,
        default the force applied now) and disturbance ``w``. The slow modes are untouched, with
        no lag. Why: a controller sampled every 5 ms cannot act usefully on the ≈69 Hz
        stator-rotor modes (≈90° of sample-and-hold and step delay at 69 Hz), and reacting to them
        shakes the body (docs/model.md)."""
        u = self.u_held if u is None else np.asarray(u, dtype=float)
        return self.fast_filter.apply(x0, u, w, self.params.fast_mode_filter)

    def predict(self, x0: np.ndarray, u: np.ndarray, w: np.ndarray, h: float) -> np.ndarray:
        """State after ``h`` (s) with ``u`` and ``w`` held (exact, cached per ``h``)."""
        key = float(h)
        if key not in self._lookahead:
            if len(self._lookahead) > 8:
                self._lookahead.clear()
            ad, bd = zoh(self.plant.A, np.hstack([self.plant.B, self.plant.Bw]), key)
            m = self.plant.B.shape[1]
            self._lookahead[key] = (ad, bd[:, :m], bd[:, m:])
        ad, bu, bw = self._lookahead[key]
        return ad @ x0 + bu @ u + bw @ w

    def control(self, meas: Measurement, lookahead: float = 0.0) -> np.ndarray:
        """Forces ``F_a`` (4,) N for one sample; ``lookahead`` (s) is the time until they take
        effect (the state is predicted over it with the held forces when delay compensation is on).
        A non-finite measurement gives the safe action (the shifted plan) and counts a failure."""
        if not meas.is_finite():
            self.qp_failures += 1
            self.plan = self._shifted()
            self.u_held = np.clip(
                self.plan.reshape(self.problem.M, -1)[:, 0] * self.params.u_ref,
                -self.params.u_max,
                self.params.u_max,
            )
            return self.u_held.copy()
        x0, w = self.vectors(meas)
        x0 = self.filter_state(x0, w)
        if self.params.delay_compensation and lookahead > 0:
            x0 = self.predict(x0, self.u_held, w, lookahead)
        sol = self.solve(x0, w)
        self.u_held = sol.u
        return sol.u.copy()


def vehicle_controller(
    params: DmpcParams | None = None, vehicle: VerticalParams | None = None
) -> DmpcController:
    """The DMPC of the full car: the decomposition of the shared vertical model (Table A3 unless
    ``vehicle`` is given), tyre-load limit converted with the front-left tyre stiffness."""
    params = DmpcParams() if params is None else params
    model = linear_model(vehicle)
    return DmpcController(coupled_system(model), params, tyre_stiffness=float(np.min(model.params.k_t)))


# -- construction from flat parameters (the DmpcController FMU's names) -------------------------
# FMU parameter -> (DmpcParams field, or (field, index) into a tuple field; FMI type)
DMPC_PARAMETERS: dict[str, tuple[object, str]] = {
    "period": ("period", "Real"),
    "horizon": ("horizon", "Integer"),
    "q_acc": (("q_body", 0), "Real"),
    "q_pitch": (("q_body", 1), "Real"),
    "q_roll": (("q_body", 2), "Real"),
    "q_sd": (("q_corner", 0), "Real"),
    "q_re": (("q_corner", 1), "Real"),
    "q_td": (("q_corner", 2), "Real"),
    "r_force": ("r_corner", "Real"),
    "omega_corner": ("omega_corner", "Real"),
    "omega_body": ("omega_body", "Real"),
    "ref_acc": (("y_ref_body", 0), "Real"),
    "ref_pitch": (("y_ref_body", 1), "Real"),
    "ref_roll": (("y_ref_body", 2), "Real"),
    "ref_sd": (("y_ref_corner", 0), "Real"),
    "ref_re": (("y_ref_corner", 1), "Real"),
    "ref_td": (("y_ref_corner", 2), "Real"),
    "ref_force": ("u_ref", "Real"),
    "u_max": ("u_max", "Real"),
    "sd_max": ("sd_max", "Real"),
    "tdl_max": ("tdl_max", "Real"),
    "k_uef": ("k_uef", "Real"),
    "uef_residual": ("uef_residual", "Boolean"),
    "coord_iterations": ("coord_iterations", "Integer"),
    "coord_tol": ("coord_tol", "Real"),
    "relaxation": ("relaxation", "Real"),
    "qp_max_iter": ("osqp_max_iter", "Integer"),
    "qp_eps": ("osqp_eps_abs", "Real"),
    "centralised": ("mode", "Boolean"),
    "terminal_lqr": ("terminal", "Boolean"),
    "delay_compensation": ("delay_compensation", "Boolean"),
    "fast_filter": ("fast_mode_filter", "Real"),
    "fast_cutoff": ("fast_mode_cutoff", "Real"),
}


def _flat_default(field):
    d = DmpcParams()
    if isinstance(field, tuple):
        return getattr(d, field[0])[field[1]]
    if field == "mode":
        return d.mode == "centralised"
    if field == "terminal":
        return d.terminal == "lqr"
    return getattr(d, field)


def dmpc_parameter_defaults() -> dict[str, object]:
    """The default of every flat parameter of :data:`DMPC_PARAMETERS`."""
    return {name: _flat_default(field) for name, (field, _kind) in DMPC_PARAMETERS.items()}


def dmpc_params_from_parameters(values) -> DmpcParams:
    """:class:`DmpcParams` from flat parameters (``values[name]`` for every name of
    :data:`DMPC_PARAMETERS`; ``centralised`` and ``terminal_lqr`` are Booleans)."""
    d = DmpcParams()
    kw: dict = {}
    for name, (field, kind) in DMPC_PARAMETERS.items():
        value = values[name]
        if isinstance(field, tuple):
            kw.setdefault(field[0], list(getattr(d, field[0])))[field[1]] = float(value)
        elif field == "mode":
            kw["mode"] = "centralised" if value else "distributed"
        elif field == "terminal":
            kw["terminal"] = "lqr" if value else "none"
        elif kind == "Integer":
            kw[field] = int(value)
        elif kind == "Boolean":
            kw[field] = bool(value)
        else:
            kw[field] = float(value)
    kw["osqp_eps_rel"] = kw["osqp_eps_abs"]
    for key in ("q_body", "q_corner", "y_ref_body", "y_ref_corner"):
        kw[key] = tuple(kw[key])
    try:
        return DmpcParams(**kw)
    except ValueError as exc:  # name the FMU parameters, not only the model's fields
        msg = str(exc)
        fields = {n: f[0] if isinstance(f, tuple) else f for n, (f, _) in DMPC_PARAMETERS.items()}
        names = [n for n, f in fields.items() if re.search(rf"\b{f}\b", msg)]
        raise ValueError(f"{msg} (FMU parameter {', '.join(names)})" if names else msg) from None


def controller_from_parameters(values) -> SampledLaw:
    """The DMPC of the Table A3 car from flat parameters, with its sample period: what the
    ``DmpcController`` FMU and the monolithic reference both run."""
    params = dmpc_params_from_parameters(values)
    return SampledLaw(vehicle_controller(params), params.period)
