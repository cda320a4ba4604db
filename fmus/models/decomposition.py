"""The paper's decomposition of the vertical model (eq. 29): four suspension subsystems coupled
through the body, in continuous time and SI units, from :func:`fmus.models.vertical.linear_model`
(one source of truth for the vertical equations); and the UEF folded in as a negative stiffness.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from .control import LinearPlant
from .vertical import LinearVerticalModel

__all__ = ["CoupledSystem", "coupled_system", "with_uef_stiffness"]


def _dimension(block: str, axis: int, doc: str) -> property:
    """A read-only ``int`` property: the size of the array field ``block`` along ``axis``."""
    return property(lambda self: getattr(self, block).shape[axis], doc=doc)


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

    M = _dimension("A_i", 0, "Number of corner subsystems")
    n = _dimension("A_i", 1, "States per corner")
    n5 = _dimension("A_5", 0, "Body states")
    nw = _dimension("B_wi", 2, "Disturbances per corner")
    p = _dimension("C_i", 1, "Outputs per corner")
    p5 = _dimension("C_5", 0, "Body outputs")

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
