"""OSQP for the suspension MPC: one soft-constrained QP per corner (or one centralised), set up
once, warm-started, updated with new vectors in place, deterministic settings.

A :class:`SoftQp` pickles (an FMU state, fmus/slaves/state.py): OSQP's workspace cannot be read,
so the solver is rebuilt from its setup data, its current step size rho set, and the warm start
made exact by construction: each control period starts (:meth:`SoftQp.resume`) from the last
solution's primal and dual (primal zero after a failure), which a state carries as plain arrays,
never from OSQP's internal iterate, so a restored solver continues bit for bit as the original.
"""

from __future__ import annotations

import math
import signal

import numpy as np
import osqp
import scipy.sparse as sp

from .mpc import DmpcParams

__all__ = ["SoftRows", "SoftQp", "osqp_settings", "soft_vectors", "CHECK_TERMINATION", "INF"]

_OK = (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE)
_OK_VALUES = frozenset(int(s) for s in _OK)  # int membership: no enum comparisons per solve
# OSQP takes SIGINT for itself while it solves (and ends the solve with this status): the user's
# Ctrl-C, which the host must still see
_INTERRUPTED = int(osqp.SolverStatus.OSQP_SIGINT)
CHECK_TERMINATION = 1
_LIVE = ("solver", "_core", "_info", "_sol")  # the OSQP workspace and views of it: never pickled
INF = 1e30  # OSQP's infinity (OSQP_INFTY), DAQP's too: a bound at or beyond it is none


def soft_vectors(nu: int, nrow: int, n_slack: int, bound: float, params: DmpcParams):
    """``(q, l, u)`` of a soft-constrained QP over ``[ũ (nu), s (n_slack)]`` before a period's
    data: rows ``ũ`` (box ``±bound``), ``G ũ − E s ≤ 1 − c``, ``G ũ + E s ≥ −1 − c``, ``s ≥ 0``."""
    q = np.concatenate([np.zeros(nu), np.full(n_slack, params.soft_linear)])
    l = np.concatenate([np.full(nu, -bound), np.full(nrow, -INF), np.zeros(nrow), np.zeros(n_slack)])
    u = np.concatenate([np.full(nu, bound), np.zeros(nrow), np.full(nrow, INF), np.full(n_slack, INF)])
    return q, l, u


class SoftRows:
    """What the OSQP and the DAQP QP share: the data vectors of :func:`soft_vectors` (``q``,
    ``l``, ``u``; ``nu``, ``nrow``, ``bound`` set by the subclass), filled per solve or kept in
    the coordination's arrays; the subclass solves (``solve_prepared``, ``restart``)."""

    def attach(self, q: np.ndarray, l: np.ndarray, u: np.ndarray) -> None:
        """Keep the data vectors in the given (contiguous) arrays from now on, e.g. rows of the
        coordination's stacked arrays, which :func:`_coord_inputs` fills for every corner at once."""
        for row, own in ((q, self.q), (l, self.l), (u, self.u)):
            row[:] = own
        self.q, self.l, self.u = q, l, u

    def solve(self, q: np.ndarray, c: np.ndarray) -> tuple[np.ndarray | None, int]:
        """Solve with linear term ``q`` and soft-row offsets ``c``; ``(ũ, iterations)``, ``ũ`` None
        if the solver did not solve (then it restarts)."""
        nu, nr = self.nu, self.nrow
        self.q[:nu] = q
        np.subtract(1.0, c, out=self.u[nu : nu + nr])
        np.subtract(-1.0, c, out=self.l[nu + nr : nu + 2 * nr])
        x, iters = self.solve_prepared()
        if x is not None and not math.isfinite(x[:nu].sum()):
            self.restart()
            x = None
        return (None if x is None else x[:nu].clip(-self.bound, self.bound)), iters


def osqp_settings(params: DmpcParams) -> dict:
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


class SoftQp(SoftRows):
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
        self.q, self.l, self.u = soft_vectors(nu, self.nrow, n_slack, bound, params)
        self._setup_data = (p, self.q.copy(), a, self.l.copy(), self.u.copy(), osqp_settings(params))
        self.run_time = 0.0  # s, OSQP's own solve time summed (benchmarks only; never an output)
        self._solved = False  # a solution exists to warm-start from
        self._restarted = False  # the primal was restarted from zero since
        self._start: tuple[np.ndarray, np.ndarray] | None = None  # restored warm start, not yet used
        self._make_solver()

    def _make_solver(self) -> None:
        p, q, a, l, u, settings = self._setup_data
        self.solver = osqp.OSQP()
        self.solver.setup(p, q, a, l, u, **settings)
        # The public update()/solve() of osqp 1.x add ~25 µs of Python per call (infinity look-ups,
        # an info namespace): call the extension object directly when it is there (osqp < 2), and
        # keep its info and solution objects, which are views of the workspace (the same object on
        # every access), not copies: 1.3 µs less per solve than looking them up each time.
        core = getattr(self.solver, "_solver", None)
        usable = all(hasattr(core, k) for k in ("update_data_vec", "solve", "info", "solution"))
        if usable and core.info is core.info and core.solution is core.solution:
            self._core, self._info, self._sol = core, core.info, core.solution
        else:
            self._core = self._info = self._sol = None

    # -- state: what a snapshot carries instead of OSQP's workspace --------------------------------
    def _rho(self) -> float:
        return float(self.solver._solver.get_settings().rho)

    def _warm_start(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The primal and dual the next period starts from (None: never solved, cold start)."""
        if self._start is not None:
            return self._start
        if not self._solved:
            return None
        sol = self.solver._solver.solution  # .x and .y are fresh float arrays on every access
        x = np.zeros(self.nu + self.ns) if self._restarted else np.asarray(sol.x, dtype=float)
        y = np.asarray(sol.y, dtype=float)
        if not math.isfinite(y.sum()):
            y = np.zeros_like(y)
        return x, y

    def resume(self) -> None:
        """Start a control period: warm-start OSQP from :meth:`_warm_start` (called once per
        period, before its first solve), so the period's result depends only on plain data."""
        start = self._warm_start()
        self._start = None
        if start is not None:
            self.solver._solver.warm_start(*start)

    def __getstate__(self) -> dict:
        state = {k: v for k, v in self.__dict__.items() if k not in _LIVE}
        state["_start"] = self._warm_start()
        state["_rho_now"] = self._rho()
        return state

    def __setstate__(self, state: dict) -> None:
        rho = state.pop("_rho_now")
        self.__dict__.update(state)
        self._make_solver()  # the same setup as the original's, then its current step size
        if rho != self._rho():
            self.solver._solver.update_rho(rho)

    def restart(self) -> None:
        """Restart the primal from zero, keep the duals (re-growing them is what ADMM is slow at)."""
        self.solver.warm_start(x=np.zeros(self.nu + self.ns))
        self._restarted = True

    def solve_prepared(self) -> tuple[np.ndarray | None, int]:
        """Solve with the data vectors as they are; ``(OSQP's x, iterations)``, x None (and the
        primal restarted) if OSQP did not solve. The caller checks x[:nu] is finite (else
        :meth:`restart`) and clips it to the box."""
        core = self._core
        if core is not None:  # the hot path: the extension's own methods, no result objects
            core.update_data_vec(self.q, self.l, self.u)  # positional: 0.6 µs less per call
            core.solve()
            info = self._info
            x = self._sol.x if info.status_val in _OK_VALUES else None  # a fresh array
        else:
            self.solver.update(q=self.q, l=self.l, u=self.u)
            res = self.solver.solve(raise_error=False)
            info = res.info
            x = res.x if info.status_val in _OK_VALUES else None
        self.run_time += info.run_time
        self._solved = True
        if info.status_val == _INTERRUPTED:
            signal.raise_signal(signal.SIGINT)  # passed on to the host's handler
        if x is None:
            self.restart()
            return None, int(info.iter)
        self._restarted = False
        return x, info.iter
