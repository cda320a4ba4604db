"""The suspension MPC's problem: its parameters (:class:`DmpcParams`), the condensed QP of the
whole horizon on normalised outputs (:func:`build_problem`, exact zero-order-hold discretisation,
the paper's eq. 32 weights, an LQR terminal cost from :func:`dare`), and a period's result
(:class:`MpcSolution`). Solved by :mod:`fmus.models.qp`, coordinated by :mod:`fmus.models.dmpc`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .control import zoh
from .decomposition import CoupledSystem
from .jit import kernel
from .params import NON_NEGATIVE, POSITIVE, Bounds, Rule, check_fields

__all__ = ["MPC_RULES", "QP_SOLVERS", "DmpcParams", "MpcProblem", "MpcSolution", "build_problem", "dare"]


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
    y_ref_body: tuple[float, float, float] = (0.84, 0.014, 0.004)  # m/s², rad, rad (tuned, see docs)
    y_ref_corner: tuple[float, float, float] = (0.008, 1.5e-3, 3.0e-3)  # m, m, m (tuned, see docs)
    u_ref: float = 200.0  # N (tuned with the output scales)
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
    # The corner QPs' solver: 'daqp' (dual active set, exact, fast on these small dense QPs) or
    # 'osqp' (ADMM, to osqp_eps_*); the centralised QP is always OSQP's, the reference.
    qp_solver: str = "daqp"
    osqp_eps_abs: float = 1e-4
    osqp_eps_rel: float = 1e-4
    osqp_max_iter: int = 400

    def __post_init__(self):
        check_fields(self, MPC_RULES)
        if self.terminal not in ("lqr", "none"):
            raise ValueError(f"terminal must be 'lqr' or 'none', got {self.terminal!r}")
        if self.mode not in ("distributed", "centralised"):
            raise ValueError(f"mode must be 'distributed' or 'centralised', got {self.mode!r}")
        if self.qp_solver not in QP_SOLVERS:
            raise ValueError(f"qp_solver must be one of {', '.join(QP_SOLVERS)}, got {self.qp_solver!r}")


#: The corner QPs' solvers (the FMU's ``qp_solver`` Integer: 0 osqp, 1 daqp).
QP_SOLVERS = ("osqp", "daqp")
_POS, _NONNEG, _COUNT = Rule(POSITIVE), Rule(NON_NEGATIVE), Rule(Bounds(1.0), integer=True)
#: The checks of the numeric :class:`DmpcParams` fields (its flags and names are checked apart).
MPC_RULES = {
    "period": _POS, "horizon": Rule(Bounds(1.0), integer=True, whole=True),
    "q_body": Rule(NON_NEGATIVE, count=3), "q_corner": Rule(NON_NEGATIVE, count=3), "r_corner": _POS,
    "omega_corner": _POS, "omega_body": _NONNEG, "y_ref_body": Rule(POSITIVE, count=3),
    "y_ref_corner": Rule(POSITIVE, count=3), "u_ref": _POS, "u_max": _POS, "sd_max": _POS,
    "tdl_max": _POS, "soft_linear": _NONNEG, "soft_quadratic": _NONNEG, "k_uef": _NONNEG,
    "coord_iterations": _COUNT, "coord_tol": _NONNEG, "relaxation": Rule(Bounds(0.0, 2.0)),
    "fast_mode_filter": Rule(Bounds(0.0, 1.0)), "fast_mode_cutoff": _POS, "osqp_eps_abs": _NONNEG,
    "osqp_eps_rel": _NONNEG, "osqp_max_iter": _COUNT,
}  # fmt: skip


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


@kernel
def _affine(a, x, b, w):
    """``a x + b w``."""
    return np.dot(a, x) + np.dot(b, w)


@kernel
def _free_cost(x0, w, yx, yw, y_weight, tx, tw, p):
    """r(x0, w) of :class:`MpcProblem`: the weighted free outputs plus the terminal cost."""
    r = _affine(yx, x0, yw, w)
    t = _affine(tx, x0, tw, w)
    return np.dot(r, y_weight * r) + np.dot(np.dot(t, p), t)


@kernel
def _period_data(x0, w, fx, fw, zx, zw, yx, yw, y_weight, tx, tw, p):
    """A period's gradient, constraint offset and free cost in one compiled call."""
    return _affine(fx, x0, fw, w), _affine(zx, x0, zw, w), _free_cost(x0, w, yx, yw, y_weight, tx, tw, p)


def _vec(x) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=float)  # the one array type the kernels are compiled for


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
        return float(_free_cost(_vec(x0), _vec(w), self.Yx, self.Yw, self.y_weight, self.Tx, self.Tw, self.P))

    def gradient(self, x0: np.ndarray, w: np.ndarray) -> np.ndarray:
        return _affine(self.Fx, _vec(x0), self.Fw, _vec(w))

    def constraint_offset(self, x0: np.ndarray, w: np.ndarray) -> np.ndarray:
        return _affine(self.Zx, _vec(x0), self.Zw, _vec(w))

    def period_data(self, x0: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """``(gradient, constraint_offset, free_cost)`` of a period, in one compiled call."""
        g, z0, free = _period_data(
            _vec(x0), _vec(w), self.Fx, self.Fw, self.Zx, self.Zw, self.Yx, self.Yw, self.y_weight,
            self.Tx, self.Tw, self.P,
        )  # fmt: skip
        return g, z0, float(free)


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
