"""DAQP for the suspension MPC: the same soft-constrained QP as :class:`fmus.models.qp.SoftQp`,
on a dual active-set solver made for small dense problems (Arnström, Bemporad & Axehill 2022).

Why: a corner QP has 12 variables and 52 constraints and is solved 32 times per control period.
OSQP (ADMM) needs tens of iterations to reach 1e-4; DAQP solves it exactly (to its primal
tolerance 1e-6), warm-started from the previous active set in a few iterations, in about a
microsecond of C, so what remains is the call itself (``python -m benchmarks dmpc``).

The data layout is :class:`~fmus.models.qp.SoftQp`'s (:func:`~fmus.models.qp.soft_vectors`), so
the coordination fills both alike:
``x = [ũ (nu), s (n_slack)]``, simple bounds ``|ũ| ≤ ū`` on the first ``nu`` variables, then the
rows ``G ũ − E s ≤ 1 − c``, ``G ũ + E s ≥ −1 − c`` and ``s ≥ 0`` (DAQP's simple bounds cover a
leading block of the variables only, so the slack bounds are rows).

State (fmus/slaves/state.py): DAQP's workspace cannot be pickled, so each control period starts
(:meth:`DenseQp.resume`) from an active set kept as plain data, the one the last solve ended
with; a restored solver is set up anew and resumes from the same set, so it continues bit for bit.
"""

from __future__ import annotations

import daqp
import numpy as np

from .mpc import DmpcParams
from .qp import SoftRows, soft_vectors

__all__ = ["DenseQp", "DAQP_ITER_LIMIT", "DAQP_PRIMAL_TOL"]

DAQP_PRIMAL_TOL = 1e-6  # DAQP's default: constraint violation accepted, normalised units
DAQP_ITER_LIMIT = 1000  # active-set changes; a warm-started corner QP needs a handful
_ACTIVE, _LOWER = 1, 2  # DAQP's sense bits
_LIVE = ("model",)  # the DAQP workspace: never pickled


class DenseQp(SoftRows):
    """One DAQP problem over ``[ũ (nu), s (n_con)]``: cost ½ũᵀHũ + qᵀũ + ½ρ₂|s|² + ρ₁Σs,
    box ``|ũ| ≤ ū``, soft rows ``|G ũ + c| ≤ 1 + s_k`` (row blocks of N per slack), ``s ≥ 0``.
    The interface is :class:`~fmus.models.qp.SoftQp`'s."""

    def __init__(
        self, h: np.ndarray, g: np.ndarray, n_slack: int, n_steps: int, bound: float, params: DmpcParams
    ):
        nu = h.shape[0]
        self.nu, self.ns, self.nrow = nu, n_slack, g.shape[0]
        self.bound = bound
        e = np.kron(np.eye(n_slack), np.ones((n_steps, 1)))  # row -> its slack
        hh = np.zeros((nu + n_slack, nu + n_slack))
        hh[:nu, :nu] = h
        hh[nu:, nu:] = params.soft_quadratic * np.eye(n_slack)
        a = np.vstack(
            [np.hstack([g, -e]), np.hstack([g, e]), np.hstack([np.zeros((n_slack, nu)), np.eye(n_slack)])]
        )
        self.q, self.l, self.u = soft_vectors(nu, self.nrow, n_slack, bound, params)
        self._setup_data = (np.ascontiguousarray(hh), np.ascontiguousarray(a))
        self.run_time = 0.0  # s, DAQP's own solve time summed (benchmarks only; never an output)
        self._sense = np.zeros(len(self.u), dtype=np.int32)  # the active set the next period starts from
        self._lam: np.ndarray | None = None  # the last solve's multipliers (its active set)
        self._make_solver()

    def _make_solver(self) -> None:
        hh, a = self._setup_data
        self.model = daqp.Model()
        flag, _ = self.model.setup(hh, self.q, a, self.u, self.l, np.zeros(len(self.u), dtype=np.int32))
        if flag < 0:
            raise ValueError(
                f"DAQP could not set up the QP (exit flag {flag}): is its Hessian positive definite?"
            )
        settings = self.model.settings
        settings.update(primal_tol=DAQP_PRIMAL_TOL, iter_limit=DAQP_ITER_LIMIT)
        self.model.settings = settings

    # -- state ----------------------------------------------------------------------------------
    def _active_set(self) -> np.ndarray:
        """DAQP's sense flags of the last solution's active set (lower or upper bound)."""
        if self._lam is None:
            return self._sense
        lam = self._lam
        return np.where(lam != 0.0, _ACTIVE | np.where(lam < 0.0, _LOWER, 0), 0).astype(np.int32)

    def resume(self) -> None:
        """Start a control period from the last solution's active set (plain data, see above)."""
        self._sense = self._active_set()
        self._lam = None
        self.model.update(sense=self._sense)

    def __getstate__(self) -> dict:
        state = {k: v for k, v in self.__dict__.items() if k not in _LIVE}
        state["_sense"], state["_lam"] = self._active_set(), None
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._make_solver()

    def restart(self) -> None:
        """Forget the active set: the next solve starts from none active."""
        self._lam = None
        self._sense = np.zeros(len(self.u), dtype=np.int32)
        self.model.update(sense=self._sense)

    def solve_prepared(self) -> tuple[np.ndarray | None, int]:
        """Solve with the data vectors as they are; ``(x, iterations)``, x None (and the active
        set forgotten) if DAQP did not solve. The caller checks x[:nu] is finite (else
        :meth:`restart`) and clips it to the box."""
        model = self.model
        if model.update(f=self.q, bupper=self.u, blower=self.l) < 0:  # data DAQP refuses
            self.restart()
            return None, 0
        x, _, flag, info = model.solve()
        self.run_time += info["solve_time"]
        if flag <= 0:
            self.restart()
            return None, int(info["iterations"])
        self._lam = info["lam"]
        return x, int(info["iterations"])
