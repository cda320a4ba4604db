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
- one QP per corner (DAQP, or OSQP; set up once, warm-started, updated with new vectors); the corners
  coordinate by a relaxed Jacobi exchange of their plans (cooperative DMPC: each corner minimises
  the global cost over its own input sequence, the others' plans held), with a monotonicity
  safeguard; its fixed point is the centralised optimum;
- ``|F_a| ≤ u_max`` hard; suspension deflection and tyre dynamic load as soft constraints with one
  slack per corner and output (the worst violation over the horizon), so every QP is feasible;
- a failed QP keeps that corner's previous plan shifted by one period (zero beyond it) and is
  counted; the output is never NaN for finite inputs.

Units: SI at the interface (states m, m/s, rad, rad/s; forces N); the QPs work in normalised units.

The pieces, one module each: the decomposition (:mod:`fmus.models.decomposition`), the condensed
problem and its parameters (:mod:`fmus.models.mpc`), the QPs (:mod:`fmus.models.dense_qp` on DAQP,
:mod:`fmus.models.qp` on OSQP), the
fast-mode measurement filter (:mod:`fmus.models.fastmodes`); here, the coordination of the corners,
the controller and its construction from the FMU's flat parameters.
"""

from __future__ import annotations

import math
import re

import numpy as np

from .control import Measurement, SampledLaw, zoh
from .decomposition import CoupledSystem, coupled_system, with_uef_stiffness
from .dense_qp import DenseQp
from .fastmodes import FastModeFilter, fast_mode_filter
from .jit import kernel
from .mpc import MPC_RULES, QP_SOLVERS, DmpcParams, MpcProblem, MpcSolution, build_problem, dare
from .params import Param, as_tuple, fields_from_parameters, parameter_defaults, table
from .qp import SoftQp
from .vertical import VerticalParams, linear_model

__all__ = [
    "CoupledSystem",
    "DMPC_CONTROLLER_PARAMETERS",
    "DMPC_PARAMETERS",
    "DmpcController",
    "DmpcParams",
    "FastModeFilter",
    "MpcProblem",
    "MpcSolution",
    "build_problem",
    "controller_from_parameters",
    "coupled_system",
    "dare",
    "dmpc_parameter_defaults",
    "dmpc_params_from_parameters",
    "fast_mode_filter",
    "vehicle_controller",
    "with_uef_stiffness",
]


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
def _penalty(plan, zu, z0, n_rows, n_steps, soft_q, soft_l):
    """The soft-limit penalty ``ρ₂|s|² + 2ρ₁Σs`` of the worst violation ``s`` of each of the
    ``n_rows`` constrained outputs ``z = z0 + Zu ũ`` over its ``n_steps`` steps."""
    z = z0 + np.dot(zu, plan)
    if -1.0 <= z.min() and z.max() <= 1.0:  # no soft limit violated (the usual case): s = 0
        return 0.0
    s = np.empty(n_rows)
    for r in range(n_rows):
        worst = abs(z[r * n_steps])
        for k in range(1, n_steps):
            v = abs(z[r * n_steps + k])
            if v > worst or math.isnan(v):
                worst = v
        s[r] = max(0.0, worst - 1.0)
    return np.dot(soft_q * s, s) + 2.0 * soft_l * _np_sum(s)


@kernel
def _coord_cost(plan, h, g, zu, z0, free, n_rows, n_steps, soft_q, soft_l, row_first):
    """J of a normalised plan: ``ũᵀHũ + 2 gᵀũ + free`` plus the soft-limit penalty
    (:func:`_penalty`). ``row_first``: ``ũᵀH`` first, as :meth:`DmpcController.cost` sums it,
    else ``Hũ`` first, as the coordination does (the same up to round-off, H being symmetric)."""
    hu = np.dot(plan, h) if row_first else np.dot(h, plan)
    j = np.dot(plan, hu) + np.dot(2.0 * g, plan) + free
    return j + _penalty(plan, zu, z0, n_rows, n_steps, soft_q, soft_l)


@kernel
def _shift(plan, n_steps):
    """The plans one period on: each corner's sequence one step earlier, zero at its end."""
    out = np.zeros(plan.shape[0])
    for i in range(0, plan.shape[0], n_steps):
        for k in range(n_steps - 1):
            out[i + k] = plan[i + k + 1]
    return out


@kernel
def _forces(plan, n_steps, u_ref, u_max):
    """Forces (M, N) N of a normalised corner-major plan, clipped to ``±u_max``."""
    out = np.empty((plan.shape[0] // n_steps, n_steps))
    for j in range(plan.shape[0]):
        v = plan[j] * u_ref
        out[j // n_steps, j % n_steps] = -u_max if v < -u_max else (u_max if v > u_max else v)
    return out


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
                n_steps, soft_q, soft_l, best, cand, tol, more, h_off, z_off, qv, lv, uv):  # fmt: skip
    """The plans' move after the corners' QPs (OSQP's x in ``xv`` where ``okv``, else the current
    plan kept): ``cand = clip(ũ + α(ũ* − ũ) + β(ũ − ũ_prev))``, or the safe convex step
    ``ũ + a_safe (ũ* − ũ)`` if that raises J. Returns ``(J(cand), max |cand − ũ|, mask,
    converged)``: bit i of ``mask`` set where corner i's x was not finite (then treated as
    failed); converged when J fell by at most ``tol·|J(cand)|``. Unless converged, and if ``more``
    iterations follow, the corners' next QP data from ``cand`` (:func:`_coord_inputs`): one
    compiled call per iteration."""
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
    j_c = _coord_cost(cand, h, g, zu, z0, free, n_rows, n_steps, soft_q, soft_l, False)
    if j_c > j_u:
        for j in range(u.shape[0]):
            cand[j] = u[j] + a_safe * (best[j] - u[j])
        j_c = _coord_cost(cand, h, g, zu, z0, free, n_rows, n_steps, soft_q, soft_l, False)
    residual = 0.0
    for j in range(u.shape[0]):
        d = abs(cand[j] - u[j])
        if d > residual or math.isnan(d):
            residual = d
    converged = j_u - j_c <= tol * abs(j_c)  # the cost stopped falling
    if more and not converged:
        _coord_inputs(g, z0, h_off, z_off, cand, nu, n_rows // xv.shape[0] * nu, qv, lv, uv)
    return j_c, residual, not_finite, converged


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
        self._corner_qps: list[SoftQp] | None = None
        self._central_qp: SoftQp | None = None
        self._lookahead: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self.reset()
        # the configured mode's QPs now, not in the first control period (a real-time host's)
        (self._corners if params.mode == "distributed" else self._central)()

    # -- state ----------------------------------------------------------------------------------
    def reset(self):
        """Forget the plan, the held output and the counters (OSQP problems are kept)."""
        pb = self.problem
        self.plan = np.zeros(pb.M * pb.N)  # normalised, corner-major
        self.u_held = np.zeros(pb.M)
        self.qp_failures = 0
        self.last: MpcSolution | None = None

    def _corners(self) -> list[SoftQp]:
        if self._corner_qps is None:
            pb = self.problem
            qp_class = DenseQp if self.params.qp_solver == "daqp" else SoftQp
            self._corner_qps = qps = [
                qp_class(pb.H[b, b], pb.Zu[z, b], pb.n_con, pb.N, pb.u_bound, self.params)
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

    def _central(self) -> SoftQp:
        if self._central_qp is None:
            pb = self.problem
            self._central_qp = SoftQp(pb.H, pb.Zu, pb.M * pb.n_con, pb.N, pb.u_bound, self.params)
        return self._central_qp

    # -- cost -----------------------------------------------------------------------------------
    def cost(self, plan: np.ndarray, x0: np.ndarray, w: np.ndarray) -> float:
        """J of a normalised corner-major plan (eq. 32 normalised, with the soft penalties)."""
        return self._cost(np.ascontiguousarray(plan, dtype=float), *self.problem.period_data(x0, w))

    def _cost(self, plan: np.ndarray, g: np.ndarray, z0: np.ndarray, free: float) -> float:
        """:meth:`cost` from the period's gradient ``g``, constraint offset ``z0`` and free cost."""
        pb, prm = self.problem, self.params
        soft = (float(prm.soft_quadratic), float(prm.soft_linear))
        return float(_coord_cost(plan, pb.H, g, pb.Zu, z0, free, pb.M * pb.n_con, pb.N, *soft, True))

    # -- solving --------------------------------------------------------------------------------
    def _shifted(self) -> np.ndarray:
        return _shift(self.plan, self.problem.N)

    def solve(
        self, x0: np.ndarray, w: np.ndarray, *, mode: str | None = None, iterations: int | None = None
    ) -> MpcSolution:
        """One control period from state ``x0`` and held disturbance ``w`` (the ordering of
        :meth:`CoupledSystem.full`, ``F_u`` already shifted by the UEF linearisation).

        ``mode`` and ``iterations`` (coordination iterations) override the parameters for this
        call. Updates the stored plan (used to warm-start and as the safe action) and returns it."""
        mode = mode or self.params.mode
        if mode not in ("centralised", "distributed"):
            raise ValueError(f"mode must be 'distributed' or 'centralised', got {mode!r}")
        pb = self.problem
        g, z0, free = pb.period_data(x0, w)  # once: both solvers and the result's cost use them
        start = self._shifted()
        if not (np.isfinite(g).all() and np.isfinite(z0).all()):  # overflowed: no QP may see it
            sol, self._diag, self.qp_failures = start, (0, 0.0, 0, pb.M), self.qp_failures + pb.M
        elif mode == "centralised":
            sol = self._solve_centralised(g, z0, start)
        else:
            sol = self._solve_distributed(g, z0, free, start, iterations or int(self.params.coord_iterations))
        self.plan = sol
        self.last = self._solution(sol, g, z0, free)
        return self.last

    def _solution(self, plan: np.ndarray, g: np.ndarray, z0: np.ndarray, free: float) -> MpcSolution:
        it = self._diag
        forces = _forces(plan, self.problem.N, float(self.params.u_ref), float(self.params.u_max))
        return MpcSolution(
            u=forces[:, 0].copy(),
            plan=forces,
            cost=self._cost(plan, g, z0, free),
            iterations=it[0],
            residual=it[1],
            qp_iterations=it[2],
            failures=it[3],
        )

    def _solve_centralised(self, g, z0, start) -> np.ndarray:
        qp = self._central()
        qp.resume()
        u, iters = qp.solve(g, z0)
        failures = 0
        if u is None:
            u, failures = start, 1
            self.qp_failures += 1
        self._diag = (1, 0.0, iters, failures)
        return u

    def _solve_distributed(self, g, z0, free, start, iterations: int) -> np.ndarray:
        """Relaxed Jacobi exchange with heavy-ball momentum and a monotone fallback.

        Each iteration, every corner minimises the global cost over its own sequence with the
        others' plans held (its QP sees them through ``H_ij ũ_j`` and the soft-constraint
        offsets); the plans then move ``ũ ← ũ + α(ũ* − ũ) + β(ũ − ũ_prev)``, clipped to the box.
        If that raises the cost, the momentum is dropped and the step is the convex combination
        ``ũ + (ũ* − ũ)/M``, which never raises it (Jensen).
        """
        pb, qps = self.problem, self._corners()
        for qp in qps:
            qp.resume()
        u = start  # a fresh array (:meth:`_shifted`)
        u_prev = u.copy()
        cand = np.empty_like(u)
        best = np.empty_like(u)
        h, zu, bound, n_rows, n_steps = pb.H, pb.Zu, pb.u_bound, pb.M * pb.n_con, pb.N
        alpha, beta, a_safe = self.relaxation, self.momentum, 1.0 / pb.M
        soft = (float(self.params.soft_quadratic), float(self.params.soft_linear))
        tol = float(self.params.coord_tol)
        xv, okv, qv, lv, uv = self._xv, self._okv, self._qv, self._lv, self._uv
        h_off, z_off = self._h_off, self._z_off
        failures = qp_iter = 0
        residual, done = 0.0, 0
        j_u = _coord_cost(u, h, g, zu, z0, free, n_rows, n_steps, *soft, False)
        # the others' plans enter corner i through H_ij ũ_j = Γ_iᵀ W (Γ_j ũ_j), their predicted
        # trajectories, and through their effect on i's soft-constrained outputs
        _coord_inputs(g, z0, h_off, z_off, u, n_steps, pb.n_con * n_steps, qv, lv, uv)
        for it in range(1, iterations + 1):
            done = it
            for i, qp in enumerate(qps):
                x, n_it = qp.solve_prepared()
                qp_iter += n_it
                if x is None:  # safe action for this corner: keep its current plan
                    failures += 1
                    okv[i] = 0.0
                else:
                    xv[i] = x
                    okv[i] = 1.0
            j_c, residual, not_finite, converged = _coord_step(
                u, u_prev, xv, okv, alpha, beta, a_safe, bound, j_u, h, g, zu, z0, free, n_rows,
                n_steps, *soft, best, cand, tol, it < iterations, h_off, z_off, qv, lv, uv,
            )  # fmt: skip
            if not_finite:  # OSQP "solved" to a non-finite x: a failure, that corner keeps its plan
                for i, qp in enumerate(qps):
                    if not_finite >> i & 1:
                        qp.restart()
                        failures += 1
            u_prev, u, cand, j_u = u, cand, u_prev, j_c
            if converged:
                break
        self.qp_failures += failures
        self._diag = (done, residual, qp_iter, failures)
        return u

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
            self.u_held = _forces(
                self.plan, self.problem.N, float(self.params.u_ref), float(self.params.u_max)
            )[:, 0].copy()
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
_D = DmpcParams()
_MODE, _TERMINAL = ("distributed", "centralised"), ("none", "lqr")
_CHOICES = {"mode": _MODE, "terminal": _TERMINAL, "qp_solver": QP_SOLVERS}


def _param(name, field, kind, unit, text) -> Param:
    """A DmpcController parameter starting at :class:`DmpcParams`'s default of ``field``."""
    base, _, index = field.partition("[")
    default = getattr(_D, base)
    if index:
        default = default[int(index.rstrip("]"))]
    choices = _CHOICES.get(field)
    if choices is not None:  # an Integer selects by index, a Boolean between two
        default = choices.index(default) if kind == "Integer" else choices.index(default) == 1
    rule = MPC_RULES.get(base)
    return Param(name, field, kind, unit, text, default, rule.bounds if rule else None, choices)


#: The one parameter table of the DmpcController FMU (FMU parameter -> DmpcParams field).
DMPC_CONTROLLER_PARAMETERS = table(
    _param("period", "period", "Real", "s", "Control period (sample-and-hold inside doStep)"),
    _param("horizon", "horizon", "Integer", None, "Prediction horizon N (steps of one period)"),
    _param("q_acc", "q_body[0]", "Real", "1", "Weight Q5 on normalised body acceleration"),
    _param("q_pitch", "q_body[1]", "Real", "1", "Weight Q5 on normalised pitch angle"),
    _param("q_roll", "q_body[2]", "Real", "1", "Weight Q5 on normalised roll angle"),
    _param("q_sd", "q_corner[0]", "Real", "1", "Weight Qi on normalised suspension deflection"),
    _param("q_re", "q_corner[1]", "Real", "1", "Weight Qi on normalised relative eccentricity"),
    _param("q_td", "q_corner[2]", "Real", "1", "Weight Qi on normalised tyre deflection"),
    _param("r_force", "r_corner", "Real", "1", "Weight Ri on the normalised actuator force"),
    _param("omega_corner", "omega_corner", "Real", "1", "Subsystem weight of each suspension (omega_i)"),
    _param("omega_body", "omega_body", "Real", "1", "Subsystem weight of the body (omega_5)"),
    _param("ref_acc", "y_ref_body[0]", "Real", "m/s2", "Normalising scale of body acceleration"),
    _param("ref_pitch", "y_ref_body[1]", "Real", "rad", "Normalising scale of pitch"),
    _param("ref_roll", "y_ref_body[2]", "Real", "rad", "Normalising scale of roll"),
    _param("ref_sd", "y_ref_corner[0]", "Real", "m", "Normalising scale of suspension deflection"),
    _param("ref_re", "y_ref_corner[1]", "Real", "m", "Normalising scale of relative eccentricity"),
    _param("ref_td", "y_ref_corner[2]", "Real", "m", "Normalising scale of tyre deflection"),
    _param("ref_force", "u_ref", "Real", "N", "Normalising scale of the actuator force"),
    _param("u_max", "u_max", "Real", "N", "Actuator force limit |f_act| <= u_max (hard)"),
    _param("sd_max", "sd_max", "Real", "m", "Soft limit of |suspension deflection|"),
    _param("tdl_max", "tdl_max", "Real", "N", "Soft limit of |tyre dynamic load|"),
    _param("k_uef", "k_uef", "Real", "N/m", "UEF stiffness of the prediction model (negative stiffness)"),
    _param("uef_residual", "uef_residual", "Boolean", None,
           "Hold the measured f_uef - k_uef*ecc over the horizon (else 0: model UEF only)"),
    _param("coord_iterations", "coord_iterations", "Integer", None,
           "Maximum coordination iterations per period"),
    _param("coord_tol", "coord_tol", "Real", "1",
           "Coordination stops when one iteration lowers the cost by less than this fraction"),
    _param("relaxation", "relaxation", "Real", "1", "Jacobi relaxation factor; 0 = automatic"),
    _param("qp_solver", "qp_solver", "Integer", None,
           "Solver of the corner QPs: 0 = OSQP, 1 = DAQP (the centralised QP is always OSQP)"),
    _param("qp_max_iter", "osqp_max_iter", "Integer", None,
           "OSQP iteration limit per QP (qp_solver 0 and the centralised QP)"),
    _param("qp_eps", "osqp_eps_abs", "Real", "1",
           "OSQP absolute and relative tolerance (qp_solver 0 and the centralised QP)"),
    _param("centralised", "mode", "Boolean", None, "Solve one centralised QP instead of the four corner QPs"),
    _param("terminal_lqr", "terminal", "Boolean", None, "LQR terminal cost (else none, as in the paper)"),
    _param("delay_compensation", "delay_compensation", "Boolean", None,
           "Predict the state over the step until the forces apply"),
    _param("fast_filter", "fast_mode_filter", "Real", "1",
           "Fraction of the fast (stator-rotor) modes' ringing removed from the measured state (0 = off)"),
    _param("fast_cutoff", "fast_mode_cutoff", "Real", "Hz",
           "Modes of the prediction model above this frequency count as fast"),
)  # fmt: skip


def _legacy_field(field: str):
    base, _, index = field.partition("[")
    return (base, int(index.rstrip("]"))) if index else base


#: FMU parameter -> (DmpcParams field, or (field, index) into a tuple field; FMI type): the table's
#: view in the form scripts and tests have used.
DMPC_PARAMETERS: dict[str, tuple[object, str]] = {
    name: (_legacy_field(p.field), p.kind) for name, p in DMPC_CONTROLLER_PARAMETERS.items()
}


def dmpc_parameter_defaults() -> dict[str, object]:
    """The default of every flat parameter of :data:`DMPC_CONTROLLER_PARAMETERS`."""
    return parameter_defaults(DMPC_CONTROLLER_PARAMETERS)


def dmpc_params_from_parameters(values) -> DmpcParams:
    """:class:`DmpcParams` from flat parameters (``values[name]`` for every name of
    :data:`DMPC_CONTROLLER_PARAMETERS`; ``centralised`` and ``terminal_lqr`` are Booleans)."""
    kw = fields_from_parameters(DMPC_CONTROLLER_PARAMETERS, values)
    for key in ("q_body", "q_corner", "y_ref_body", "y_ref_corner"):
        kw[key] = as_tuple(kw[key], 3)
    kw["osqp_eps_rel"] = kw["osqp_eps_abs"]
    try:
        return DmpcParams(**kw)
    except ValueError as exc:  # name the FMU parameters, not only the model's fields
        msg = str(exc)
        fields = {n: p.field.partition("[")[0] for n, p in DMPC_CONTROLLER_PARAMETERS.items()}
        names = [n for n, f in fields.items() if re.search(rf"\b{f}\b", msg)]
        raise ValueError(f"{msg} (FMU parameter {', '.join(names)})" if names else msg) from None


def controller_from_parameters(values) -> SampledLaw:
    """The DMPC of the Table A3 car from flat parameters, with its sample period: what the
    ``DmpcController`` FMU and the monolithic reference both run."""
    params = dmpc_params_from_parameters(values)
    return SampledLaw(vehicle_controller(params), params.period)
