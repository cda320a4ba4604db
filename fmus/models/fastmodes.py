"""The DMPC's measurement filter of the fast (stator-rotor) modes: the spectral projector on the
modes above a cutoff and their quasi-static value under held inputs, from an ordered real Schur
form and a Sylvester equation (docs/model.md, "Active-suspension controllers")."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import schur, solve_sylvester

from .control import LinearPlant

__all__ = ["FastModeFilter", "fast_mode_filter"]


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
