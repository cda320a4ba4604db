"""Analytical air-gap field and unbalanced electromagnetic force (UEF) of the outer-rotor IWM.

Paper section 2.1 (Meng et al. 2025, eqs. 1–10), as implemented (docs/model.md):

1. Slotless field (eq. 1–2): a 2-D subdomain solution per space harmonic for the outer-rotor
   geometry — air gap r_stator..r_magnet, radially magnetised magnets r_magnet..r_rotor,
   infinitely permeable iron at both ends — driven by the magnets (no-load field, rotating with
   the rotor) and by the stator current sheet of the real tooth-coil winding (armature field).
2. Slotting (eq. 3–4): Zarko's complex relative permeance λ = λa + jλb of one slot opening from
   the conformal map of the slotted to the slotless gap (Zarko et al., IEEE Trans. Magn. 42(7),
   2006), superposed for the two nearest slots: B_r + jB_θ = (B_r,k + jB_θ,k)·conj(λ), i.e.
   B_r = B_r,k·λa + B_θ,k·λb, B_θ = B_θ,k·λa − B_r,k·λb.
3. Static eccentricity (eq. 5–8): the field is multiplied by 1/(1 − ε·cos α), ε = e/δne.
4. Maxwell stress (eq. 9–10) on the circle ``radius`` in the air gap, integrated over α:
   force (vertical, on the stator, positive up = along +ecc) and force_x (horizontal, positive
   forward). In complex form F + j·F_x = (L·r/2μ0)·∮ B(α)²·e^{jα} dα with B = B_r + jB_θ.

Angles follow docs/conventions.md: α from the vertical towards forward; the rotor turns towards
+α; theta_e = p·θ_m with the rotor d-axis (north-pole centre) on phase a's axis at theta_e = 0.

The force is a quadratic form in the sources s = [1, i_a, i_b, i_c] whose rotor-position
dependence is a trigonometric polynomial in theta_e, and whose eccentricity dependence enters
only through the weight (1 − ε cos α)^−2. The fast path stores the low cosine harmonics of
B²·e^{jα} (exactly, as Fourier series in theta_e) and the closed-form integrals
(1/2π)∮ cos(mα)(1 − ε cos α)^−2 dα = ρ^m (m·s + 1)/s³, s = √(1 − ε²), ρ = ε/(1 + s).

Steps 1–3 (the field, the slotting, the eccentricity integrals) are :mod:`fmus.models.airgap`, the
compiled fast path :mod:`fmus.models.fastpath`; this module puts them together (:class:`UefModel`)
and holds the PmsmUef FMU's parameter table (:data:`PMSM_UEF_PARAMETERS`).
"""

from __future__ import annotations

import functools
import inspect
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .airgap import (
    SlotPermeance,
    armature_harmonics,
    carter_deficit,
    eccentricity_integrals,
    flux_linkage,
    no_load_harmonics,
    pm_flux_linkage,
    subdomain_coefficients,
    tooth_window,
    torque_constant,
)
from .fastpath import uef_fast
from .motor import GEOMETRY_RULES, MU0, MotorGeometry, winding
from .params import Bounds, Param, Rule, check_value, fields_from_parameters, table

# the field's (fmus/models/airgap.py) and the fast path's names stay importable from here
__all__ = [
    "PMSM_UEF_PARAMETERS",
    "SlotPermeance",
    "UefModel",
    "UefResult",
    "UefCharacteristic",
    "subdomain_coefficients",
    "no_load_harmonics",
    "armature_harmonics",
    "tooth_window",
    "pm_flux_linkage",
    "flux_linkage",
    "torque_constant",
    "carter_deficit",
    "eccentricity_integrals",
    "uef_characteristic",
    "cached_model",
    "uef_from_parameters",
    "uef_fast",
]


# ---------------------------------------------------------------------------------------------
# The model
# ---------------------------------------------------------------------------------------------


class UefResult(NamedTuple):
    """One evaluation: force (N, vertical on the stator, + along +ecc), force_x (N, horizontal,
    + forward), stiffness (N/m, d force/d ecc: 0 beyond the air gap, where the force is held),
    eps (1, effective eccentricity ratio of the clamped eccentricity), clamped (|ecc| ≥ air gap);
    ecc_eval (m), the clamped eccentricity, and dforce_de (N/m), d2force_de2 (N/m²), d3force_de3
    (N/m³), the derivatives of the characteristic inside the gap there (one-sided at its edge):
    the force's cubic Taylor expansion in ecc at these currents and angle."""

    force: float
    force_x: float
    stiffness: float
    eps: float
    clamped: bool
    ecc_eval: float = 0.0
    dforce_de: float = 0.0
    d2force_de2: float = 0.0
    d3force_de3: float = 0.0


class UefField(NamedTuple):
    """Air-gap field on the angular grid: alpha (rad), b_r, b_t (T)."""

    alpha: np.ndarray
    b_r: np.ndarray
    b_t: np.ndarray


_PAIRS = [(u, v) for u in range(4) for v in range(u, 4)]  # sources 0 = magnets, 1..3 = phases


class _Fields:
    """The slotless field sources and the slot permeance on the angular grid at one radius."""

    def __init__(self, model: UefModel, r: float):
        g, nn = model.geometry, model.n_angle
        n, b_r, b_t = no_load_harmonics(g, model.n_harmonics, r)
        _, c_r, c_t = armature_harmonics(g, model.k_max, r)
        # half-spectra for irfft: x = Re Σ c_k e^{jkα} has X_k = c_k·N/2 (k ≥ 1)
        arm_r = np.zeros((3, nn // 2 + 1), dtype=complex)
        arm_t = np.zeros((3, nn // 2 + 1), dtype=complex)
        arm_r[:, 1 : model.k_max + 1] = c_r * nn / 2
        arm_t[:, 1 : model.k_max + 1] = c_t * nn / 2
        self.arm = np.fft.irfft(arm_r, nn) + 1j * np.fft.irfft(arm_t, nn)  # (3, N) per ampere
        # PM: the coefficient of e^{j·n·p·α} is b·e^{−jn(theta_e + p·α_a)}; B_θ (a sine) carries −j
        self.index = (n * g.pole_pairs).astype(int)
        self.n = n
        rot = np.exp(-1j * n * g.pole_pairs * model.phase_axis) * nn / 2
        self.pm_r = b_r * rot
        self.pm_t = -1j * b_t * rot
        self.lam = model._grid_permeance(r)
        self.n_angle = nn

    def pm(self, theta_e) -> np.ndarray:
        """Slotless complex PM field B_r + jB_θ on the grid; theta_e scalar or (n,) → (…, N)."""
        th = np.asarray(theta_e, dtype=float)
        spec_r = np.zeros(th.shape + (self.n_angle // 2 + 1,), dtype=complex)
        spec_t = np.zeros_like(spec_r)
        ph = np.exp(-1j * np.multiply.outer(th, self.n))
        spec_r[..., self.index] = self.pm_r * ph
        spec_t[..., self.index] = self.pm_t * ph
        return np.fft.irfft(spec_r, self.n_angle) + 1j * np.fft.irfft(spec_t, self.n_angle)


class UefModel:
    """Analytical air-gap field and UEF of one motor (paper eqs. 1–10).

    geometry: the motor (Table A1 by default).
    n_angle: points of the uniform angular grid, a multiple of Qs above 4·k_max; the trapezoidal
        rule on it is spectrally accurate for these periodic analytic fields.
    n_harmonics: odd PM space harmonics kept (orders p, 3p, …, k_max = (2n − 1)·p); the armature
        field keeps every order up to k_max.
    radius: radius (m) of the Maxwell-stress circle, default mid air gap Rs + δ0/2.
    slotting: apply Zarko's permeance (False: slotless field, for checks).
    fast: evaluate through the precomputed quadratic form (False: the full field computation).
    n_ecc_harmonics: cosine harmonics M of B²·e^{jα} kept by the fast path; the truncation error
        is of order ρ^M, ρ = ε/(1 + √(1 − ε²)) ≤ 0.132 at the air-gap limit.
    """

    def __init__(
        self,
        geometry: MotorGeometry | None = None,
        *,
        n_angle: int = 4080,
        n_harmonics: int = 20,
        radius: float | None = None,
        slotting: bool = True,
        fast: bool = True,
        n_ecc_harmonics: int = 14,
    ):
        g = MotorGeometry() if geometry is None else geometry
        if not isinstance(g, MotorGeometry):
            raise TypeError(f"geometry must be a MotorGeometry, got {type(g).__name__}")
        if g.pole_pairs < 2:
            raise ValueError("the field model needs at least 2 pole pairs")
        self.geometry = g
        self.n_harmonics = int(n_harmonics)
        if self.n_harmonics < 1:
            raise ValueError(f"n_harmonics must be at least 1, got {n_harmonics!r}")
        self.k_max = g.pole_pairs * (2 * self.n_harmonics - 1)
        self.n_angle = int(n_angle)
        if self.n_angle % g.slots or self.n_angle <= 4 * self.k_max:
            raise ValueError(
                f"n_angle must be a multiple of slots={g.slots} above 4·k_max = {4 * self.k_max} "
                f"(k_max = p·(2·n_harmonics − 1)), got {n_angle!r}"
            )
        self.radius = g.r_stator + g.air_gap / 2 if radius is None else float(radius)
        self._check_radius(self.radius)
        self.slotting = bool(slotting)
        self.fast = bool(fast)
        self.n_ecc_harmonics = int(n_ecc_harmonics)
        if self.n_ecc_harmonics < 2:
            raise ValueError(f"n_ecc_harmonics must be at least 2, got {n_ecc_harmonics!r}")
        self.winding = winding(g)
        self.phase_axis = float(self.winding.phase_axis[0])
        self.alpha = 2 * np.pi * np.arange(self.n_angle) / self.n_angle
        self._e_ja = np.exp(1j * self.alpha)
        self._cos = np.cos(self.alpha)
        self._scale = g.axial_length * self.radius / (2 * MU0)  # L·r/(2μ0)
        self._fields = _Fields(self, self.radius)
        conj_lam = np.conj(self._fields.lam)
        self._conj_lam = conj_lam
        self._arm = self._fields.arm * conj_lam  # slotted armature field per ampere
        self._build_fast()

    def _check_radius(self, r: float):
        g = self.geometry
        if not g.r_stator < r < g.r_magnet:
            raise ValueError(f"radius must lie inside the air gap ({g.r_stator}, {g.r_magnet}) m, got {r!r}")

    def _grid_permeance(self, r: float) -> np.ndarray:
        g = self.geometry
        if not self.slotting:
            return np.ones(self.n_angle, dtype=complex)
        per = self.n_angle // g.slots
        pitch = g.slot_pitch
        # the first pitch's grid angles [0, pitch) relative to slot 0 (centre pitch/2); every
        # pitch repeats them (n_angle is a multiple of Qs)
        rel = self.alpha[:per] - pitch / 2
        lam = SlotPermeance.from_geometry(g).relative(rel, math.log(r / g.r_stator), pitch)
        return np.tile(lam, g.slots)

    def _build_fast(self):
        """Exact Fourier series in theta_e of the cosine harmonics of B²·e^{jα}, per source pair."""
        degree = 2 * (2 * self.n_harmonics - 1)  # PM×PM products: trigonometric degree in theta_e
        n_theta = 2 * degree + 2
        theta = 2 * np.pi * np.arange(n_theta) / n_theta
        m = np.arange(self.n_ecc_harmonics + 1)
        proj = np.cos(np.outer(self.alpha, m)) * np.where(m > 0, 2.0, 1.0) / self.n_angle  # (N, M+1)
        pm = self._fields.pm(theta) * self._conj_lam  # slotted PM field, (n_theta, N)
        kk = np.arange(1, degree + 1)
        coef = np.zeros((len(m), len(_PAIRS), 2 * degree + 1), dtype=complex)
        for j, (u, v) in enumerate(_PAIRS):
            factor = 1.0 if u == v else 2.0
            if u > 0:  # two phases: no rotor dependence
                coef[:, j, 0] = factor * ((self._arm[u - 1] * self._arm[v - 1] * self._e_ja) @ proj)
                continue
            other = pm if v == 0 else self._arm[v - 1]
            z = factor * ((pm * other * self._e_ja) @ proj)  # (n_theta, M+1)
            spec = np.fft.fft(z, axis=0) / n_theta
            coef[:, j, 0] = spec[0]
            coef[:, j, kk] = (spec[kk] + spec[-kk]).T  # cos kθ
            coef[:, j, degree + kk] = (1j * (spec[kk] - spec[-kk])).T  # sin kθ
        self._fast_dense = coef
        flat = coef.reshape(len(m), -1)
        keep = np.flatnonzero(np.max(np.abs(flat), axis=0) > 1e-14 * np.max(np.abs(flat)))
        self._fast_matrix = np.ascontiguousarray(flat[:, keep])
        self._fast_keep = keep
        self._fast_k = kk.astype(float)
        self._fast_m = m.astype(float)
        self._fast_scale = 2 * np.pi * self._scale
        n_basis = coef.shape[2]
        self._fast_args = (  # the kernel's view: kept terms as (source pair, basis function, coefficients)
            self._fast_k,
            np.ascontiguousarray(self._fast_matrix.real),
            np.ascontiguousarray(self._fast_matrix.imag),
            (keep // n_basis).astype(np.int64),
            (keep % n_basis).astype(np.int64),
            float(self._fast_scale),
        )

    # -- evaluation ------------------------------------------------------------------------------
    def _clamp(self, ecc: float):
        g = self.geometry
        if not math.isfinite(ecc):
            raise ValueError(f"ecc must be finite, got {ecc!r}")
        e = min(max(ecc, -g.air_gap), g.air_gap)
        return e, e / g.delta_ne, abs(ecc) >= g.air_gap, abs(ecc) > g.air_gap

    def evaluate(self, ecc: float, i_a: float, i_b: float, i_c: float, theta_e: float) -> UefResult:
        """UEF at eccentricity ``ecc`` (m), phase currents (A) and rotor angle ``theta_e`` (rad).

        |ecc| is clamped to the air gap δ0 (``clamped`` set at |ecc| ≥ δ0): beyond it the force is
        held at its value at ±δ0 and the stiffness is 0, the derivative of the clamped force; at
        exactly ±δ0 the stiffness is the one-sided derivative from inside the gap.
        """
        e, eps, clamped, beyond = self._clamp(float(ecc))
        for name, value in (("i_a", i_a), ("i_b", i_b), ("i_c", i_c), ("theta_e", theta_e)):
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value!r}")
        if self.fast:
            f, fx, df, d2f, d3f = self._evaluate_fast(eps, i_a, i_b, i_c, theta_e)
        else:
            f, fx, df, d2f, d3f = self._evaluate_full(eps, i_a, i_b, i_c, theta_e)
        d = self.geometry.delta_ne
        k1, k2, k3 = df / d, d2f / (d * d), d3f / (d * d * d)
        return UefResult(f, fx, 0.0 if beyond else k1, eps, clamped, e, k1, k2, k3)

    def _evaluate_fast(self, eps, i_a, i_b, i_c, theta_e):
        return uef_fast(float(eps), float(i_a), float(i_b), float(i_c), float(theta_e), *self._fast_args)

    def evaluate_many(self, ecc, i_a, i_b, i_c, theta_e) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vectorised fast path: (force, force_x, stiffness) arrays for broadcast array inputs.

        Same clamping as :meth:`evaluate`; always uses the precomputed quadratic form.
        """
        g = self.geometry
        ecc, i_a, i_b, i_c, theta_e = np.broadcast_arrays(
            *(np.asarray(v, dtype=float) for v in (ecc, i_a, i_b, i_c, theta_e))
        )
        if not all(np.all(np.isfinite(v)) for v in (ecc, i_a, i_b, i_c, theta_e)):
            raise ValueError("inputs must be finite")
        shape = ecc.shape
        ecc, i_a, i_b, i_c, theta_e = (v.ravel() for v in (ecc, i_a, i_b, i_c, theta_e))
        eps = np.clip(ecc, -g.air_gap, g.air_gap) / g.delta_ne
        angle = np.multiply.outer(theta_e, self._fast_k)
        basis = np.concatenate((np.ones((len(ecc), 1)), np.cos(angle), np.sin(angle)), axis=1)
        q = np.stack(
            (
                np.ones_like(i_a),
                i_a,
                i_b,
                i_c,
                i_a * i_a,
                i_a * i_b,
                i_a * i_c,
                i_b * i_b,
                i_b * i_c,
                i_c * i_c,
            ),
            1,
        )
        n_m, n_pairs, n_basis = self._fast_dense.shape
        z = np.zeros((len(ecc), n_m), dtype=complex)
        for lo in range(0, len(ecc), 4096):  # theta_e basis first, then the source pairs
            t = basis[lo : lo + 4096] @ self._fast_dense.reshape(-1, n_basis).T  # (n, (M+1)·pairs)
            z[lo : lo + 4096] = np.einsum("nmf,nf->nm", t.reshape(-1, n_m, n_pairs), q[lo : lo + 4096])
        value, deriv = eccentricity_integrals(eps, self._fast_m)
        total = (2 * np.pi * self._scale) * np.sum(z * value, axis=1)
        dfe = (2 * np.pi * self._scale) * np.sum(z * deriv, axis=1).real
        stiffness = np.where(np.abs(ecc) > g.air_gap, 0.0, dfe / g.delta_ne)
        return total.real.reshape(shape), total.imag.reshape(shape), stiffness.reshape(shape)

    def _evaluate_full(self, eps, i_a, i_b, i_c, theta_e):
        b = self._fields.pm(theta_e) * self._conj_lam + np.array((i_a, i_b, i_c)) @ self._arm
        z = b * b * self._e_ja
        den = 1.0 / (1.0 - eps * self._cos)
        g2 = den * den
        w = 2 * np.pi / self.n_angle * self._scale
        total = w * np.sum(z * g2)
        # d^n/dε^n (1 − ε cos α)^−2 = (n + 1)!·cos^n α·(1 − ε cos α)^−(n+2)
        zc = z.real * self._cos * g2 * den
        dfe = w * np.sum(2 * zc)
        d2f = w * np.sum(6 * zc * self._cos * den)
        d3f = w * np.sum(24 * zc * self._cos * self._cos * den * den)
        return float(total.real), float(total.imag), float(dfe), float(d2f), float(d3f)

    def field(
        self,
        ecc: float = 0.0,
        i_a: float = 0.0,
        i_b: float = 0.0,
        i_c: float = 0.0,
        theta_e: float = 0.0,
        *,
        radius: float | None = None,
        slotted: bool | None = None,
    ) -> UefField:
        """Air-gap field (T) on the model's angular grid at ``radius`` (default: the stress radius).

        Slotted as the model unless ``slotted`` says otherwise; eccentric by 1/(1 − ε cos α) with
        the clamped eccentricity.
        """
        r = self.radius if radius is None else float(radius)
        self._check_radius(r)
        slotted = self.slotting if slotted is None else bool(slotted)
        if slotted and not self.slotting:
            raise ValueError("this model was built without slotting")
        _, eps, _, _ = self._clamp(float(ecc))
        fields = self._fields if r == self.radius else _Fields(self, r)
        b = fields.pm(theta_e) + np.array((i_a, i_b, i_c)) @ fields.arm
        if slotted:
            b = b * np.conj(fields.lam)
        b = b / (1.0 - eps * self._cos)
        return UefField(self.alpha, b.real.copy(), b.imag.copy())


@functools.lru_cache(maxsize=8)
def cached_model(geometry: MotorGeometry, **settings) -> UefModel:
    """A :class:`UefModel` shared per (geometry, settings): built once per process (≈0.1 s).

    The model is read-only after construction, so instances (e.g. the four FMU instances of a
    car) can share it.
    """
    return UefModel(geometry, **settings)


# -- the PmsmUef FMU's parameters ----------------------------------------------------------------
_G = MotorGeometry()
_SETTINGS = inspect.signature(UefModel).parameters  # the model's own defaults
_RATIO = Rule(Bounds(0.0, 1.0, lo_open=True, hi_open=True))


def _geometry(name: str, kind: str, unit: str | None, text: str) -> Param:
    return Param(name, f"geometry.{name}", kind, unit, text, getattr(_G, name), GEOMETRY_RULES[name].bounds)


#: The one parameter table of the PmsmUef FMU: the geometry (Table A1), then the numerical settings.
PMSM_UEF_PARAMETERS = table(
    _geometry("slots", "Integer", None, "Number of stator slots Qs (= tooth coils), Table A1"),
    _geometry(
        "pole_pairs", "Integer", None, "Number of pole pairs p ('51-slot/23-pole': 23 pole pairs, 46 poles)"
    ),
    _geometry("r_stator", "Real", "m", "Radius Rs of the slotted stator surface (inner stator, outer rotor)"),
    _geometry(
        "r_rotor",
        "Real",
        "m",
        "Radius Rr of the rotor back-iron = magnet outer surface, Rs + air_gap + magnet_thickness",
    ),
    _geometry("mu_r", "Real", "1", "Relative recoil permeability of the magnets"),
    _geometry("remanence", "Real", "T", "Magnet remanence Br"),
    _geometry("parallel_branches", "Integer", None, "Number of parallel branches a per phase"),
    _geometry(
        "magnet_arc_ratio", "Real", "1", "Magnet arc to pole pitch ratio (radially magnetised magnets)"
    ),
    _geometry(
        "turns_per_coil", "Integer", None, "Turns Ns of each tooth coil (coil pitch one slot, 2*pi/Qs)"
    ),
    _geometry("slot_opening", "Real", "m", "Slot opening width b0 at the stator surface"),
    _geometry("magnet_thickness", "Real", "m", "Radial magnet thickness Tm"),
    _geometry("axial_length", "Real", "m", "Active axial length L"),
    _geometry("air_gap", "Real", "m", "Mechanical air gap delta0 (eccentricity is clamped to it)"),
    Param(
        "n_angle",
        "n_angle",
        "Integer",
        None,
        "Points of the angular grid (a multiple of slots, > 4*p*(2*n_harmonics-1))",
        _SETTINGS["n_angle"].default,
    ),
    Param(
        "n_harmonics",
        "n_harmonics",
        "Integer",
        None,
        "Odd PM space harmonics kept (orders p, 3p, ...)",
        _SETTINGS["n_harmonics"].default,
    ),
    Param(
        "n_ecc_harmonics",
        "n_ecc_harmonics",
        "Integer",
        None,
        "Cosine harmonics of B^2*exp(j*alpha) in the fast path",
        _SETTINGS["n_ecc_harmonics"].default,
    ),
    # sets the model's radius; 0.5 is its default, mid air gap
    Param(
        "stress_radius_ratio",
        None,
        "Real",
        "1",
        "Maxwell-stress circle in the air gap: 0 stator surface, 1 magnets",
        0.5,
        _RATIO.bounds,
    ),
    Param(
        "fast_path",
        "fast",
        "Boolean",
        None,
        "Evaluate through the precomputed quadratic form (false: full field)",
        _SETTINGS["fast"].default,
    ),
)


def uef_from_parameters(values) -> UefModel:
    """The (shared) :class:`UefModel` described by flat parameters, as the ``PmsmUef`` FMU names
    them (:data:`PMSM_UEF_PARAMETERS`): every :class:`MotorGeometry` field, ``n_angle``,
    ``n_harmonics``, ``n_ecc_harmonics``, ``stress_radius_ratio`` (the Maxwell-stress circle, 0 at
    the stator surface, 1 at the magnets) and ``fast_path``. The FMU and the monolithic reference
    both build their model here.
    """
    kw = fields_from_parameters(PMSM_UEF_PARAMETERS, values)
    geometry = MotorGeometry(**kw.pop("geometry"))
    ratio = check_value("stress_radius_ratio", float(values["stress_radius_ratio"]), _RATIO)
    return cached_model(
        geometry,
        n_angle=kw["n_angle"],
        n_harmonics=kw["n_harmonics"],
        n_ecc_harmonics=kw["n_ecc_harmonics"],
        radius=geometry.r_stator + ratio * geometry.air_gap,
        fast=kw["fast"],
    )


@dataclass(frozen=True, eq=False)
class UefCharacteristic:
    """UEF against eccentricity at several q-axis currents, over one electrical period.

    ecc: (n_e,) eccentricities (m); current: (n_i,) q-axis currents i_q (A, i_d = 0, phase
    currents by the inverse amplitude-invariant Park transform at each theta_e); force_mean,
    force_min, force_max, stiffness_mean: (n_i, n_e) over theta_e uniformly in [0, 2π) — all
    rotor-position dependence has period 2π in theta_e, so this is the mean over a revolution.
    """

    ecc: np.ndarray
    current: np.ndarray
    force_mean: np.ndarray
    force_min: np.ndarray
    force_max: np.ndarray
    stiffness_mean: np.ndarray

    def format(self) -> str:
        """A plain-text table: one row per eccentricity, mean force (min..max) per current."""
        head = "  ecc (mm) | " + " | ".join(f"F at i_q = {i:g} A (N): mean [min, max]" for i in self.current)
        rows = [head, "-" * len(head)]
        for j, e in enumerate(self.ecc):
            mean, low, high = self.force_mean[:, j], self.force_min[:, j], self.force_max[:, j]
            cells = [
                f"{_tidy(mean[i]):10.1f} [{low[i]:8.1f}, {high[i]:8.1f}]" for i in range(len(self.current))
            ]
            rows.append(f"  {e * 1e3:8.3f} | " + " | ".join(f"{c:>38}" for c in cells))
        return "\n".join(rows)


def _tidy(value: float) -> float:
    return 0.0 if abs(value) < 0.05 else float(value)  # no "-0.0" in one-decimal tables


def uef_characteristic(
    ecc_values, currents, *, model: UefModel | None = None, n_theta: int = 240
) -> UefCharacteristic:
    """Tabulate the UEF against eccentricity ``ecc_values`` (m) at q-axis currents ``currents`` (A).

    Each point is the mean (and the extremes) over ``n_theta`` rotor positions theta_e uniformly
    spread over one electrical period, the current applied as i_q (i_d = 0). The mean is exact for
    n_theta above twice the theta_e-degree of the model (4·(2·n_harmonics − 1)).
    """
    from .motor import phase_currents

    model = model or cached_model(MotorGeometry())
    ecc = np.asarray(ecc_values, dtype=float).ravel()
    cur = np.asarray(currents, dtype=float).ravel()
    theta = 2 * np.pi * np.arange(int(n_theta)) / int(n_theta)
    shape = (len(cur), len(ecc), len(theta))
    i_q = np.broadcast_to(cur[:, None, None], shape)
    th = np.broadcast_to(theta[None, None, :], shape)
    e = np.broadcast_to(ecc[None, :, None], shape)
    i_a, i_b, i_c = phase_currents(0.0, i_q, th)
    force, _, stiffness = model.evaluate_many(e, i_a, i_b, i_c, th)
    return UefCharacteristic(ecc, cur, force.mean(-1), force.min(-1), force.max(-1), stiffness.mean(-1))
