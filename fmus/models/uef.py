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
"""

from __future__ import annotations

import cmath
import functools
import math
from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np

from .jit import kernel
from .motor import MU0, MotorGeometry, winding

__all__ = [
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
# Slotless field: per-harmonic subdomain solution
# ---------------------------------------------------------------------------------------------


def subdomain_coefficients(geometry: MotorGeometry, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Air-gap scalar-potential coefficients of space harmonic orders ``k`` (≥ 1).

    In the air gap the magnetic scalar potential (H = −∇φ, unit A) of order k is
    φ = [A·(r/Rm)^k + B·(Rs/r)^k]·cos(kα'), with Rm = r_magnet, Rs = r_stator; normalised radii
    keep every power ≤ 1. Returns ``(magnet, surface)``, each of shape (len(k), 2) holding (A, B):

    - magnet: for a radial magnetisation M_r = 1 A/m·cos(kα') (stator potential 0);
    - surface: for a stator-surface potential φ(Rs) = 1 A·cos(kα') (unmagnetised magnets).

    Boundary conditions: φ = 0 on the rotor iron (r = Rr), φ given on the stator iron (r = Rs),
    φ and B_r continuous at r = Rm, with B = μ0μr·H + μ0·M in the magnets. The magnet response of
    order 1 (a two-pole magnetisation) needs another particular solution and is NaN.
    """
    k = np.asarray(k, dtype=float)
    rs, rm, rr, mur = geometry.r_stator, geometry.r_magnet, geometry.r_rotor, geometry.mu_r
    x1 = (rs / rm) ** k
    x3 = (rm / rr) ** k
    one, zero = np.ones_like(k), np.zeros_like(k)
    # unknowns (A, B, C, D); magnets: φ = C(r/Rr)^k + D(Rm/r)^k + P·r, P = M/(μr(1 − k²))
    mat = np.stack(
        [
            np.stack([x1, one, zero, zero], -1),  # φ_I(Rs) = φs
            np.stack([zero, zero, one, x3], -1),  # φ_II(Rr) = 0
            np.stack([one, x1, -x3, -one], -1),  # φ_I(Rm) = φ_II(Rm)
            np.stack([one, -x1, -mur * x3, mur * one], -1),  # φ_I'(Rm) = μr φ_II'(Rm) − M
        ],
        -2,
    )
    with np.errstate(divide="ignore", invalid="ignore"):  # k = 1: no magnet solution (NaN)
        p_m = np.where(k == 1, np.nan, 1.0 / (mur * (1 - k**2)))  # particular solution per unit M
        rhs_magnet = np.stack([zero, -p_m * rr, p_m * rm, rm * k * p_m * mur], -1)
    rhs_surface = np.stack([one, zero, zero, zero], -1)
    sol = np.linalg.solve(mat, np.stack([rhs_magnet, rhs_surface], -1))
    return sol[:, :2, 0], sol[:, :2, 1]


def _radial(geometry: MotorGeometry, k: np.ndarray, coef: np.ndarray, r: float):
    """(f(r), r·f'(r)) in the air gap for coefficients ``coef`` (…, 2) of orders ``k``."""
    u = (r / geometry.r_magnet) ** k
    v = (geometry.r_stator / r) ** k
    f = coef[..., 0] * u + coef[..., 1] * v
    rdf = k * (coef[..., 0] * u - coef[..., 1] * v)
    return f, rdf


def no_load_harmonics(geometry: MotorGeometry, n_harmonics: int, r: float):
    """Orders n (odd), and slotless no-load amplitudes (b_r, b_θ) (T) at radius r.

    B_r = Σ b_r,n cos(nφ), B_θ = Σ b_θ,n sin(nφ), φ = p(α − α_a) − theta_e, α_a = phase a's axis.
    A north pole (magnetised radially inward, towards the stator) is centred on φ = 0.
    """
    n = 2 * np.arange(n_harmonics) + 1.0
    k = n * geometry.pole_pairs
    m_n = -(geometry.remanence / MU0) * 4 / (n * np.pi) * np.sin(n * np.pi * geometry.magnet_arc_ratio / 2)
    magnet, _ = subdomain_coefficients(geometry, k)
    f, rdf = _radial(geometry, k, magnet, r)
    return n, -MU0 * m_n * rdf / r, MU0 * m_n * k * f / r


def armature_harmonics(geometry: MotorGeometry, k_max: int, r: float):
    """Orders k = 1..k_max and complex slotless armature amplitudes (3, k_max) per phase ampere.

    B_r = Re Σ c_r,k e^{jkα}, B_θ = Re Σ c_θ,k e^{jkα}: the field of the winding's slot currents
    spread uniformly over the slot openings as a current sheet on the stator surface (H_θ = K_z).
    """
    w = winding(geometry)
    k = np.arange(1, k_max + 1, dtype=float)
    rs = geometry.r_stator
    theta_s = geometry.slot_angle
    opening = np.sinc(k * theta_s / (2 * np.pi))  # sin(kθs/2)/(kθs/2)
    # K_z(α) = Re Σ K_k e^{jkα}, one slot of current I: K_k = I·(1/(π Rs))·sinc·e^{−jkα_s}
    sheet = (w.slot_turns @ np.exp(-1j * np.outer(w.slot_angle, k))) * opening / (np.pi * rs)
    phi_s = 1j * rs * sheet / k  # stator potential from H_θ(Rs) = −(1/Rs)∂φ/∂α = K_z
    _, surface = subdomain_coefficients(geometry, k)
    f, rdf = _radial(geometry, k, surface, r)
    c_r = -MU0 * phi_s * rdf / r
    c_t = -MU0 * 1j * k * phi_s * f / r
    return k, c_r, c_t


# ---------------------------------------------------------------------------------------------
# Slotting: Zarko's complex relative permeance
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SlotPermeance:
    """Complex relative permeance λ of one slot opening (Zarko et al. 2006), outer-rotor stator.

    Canonical log-plane picture: ζ = x + j·h with x = −(α − α_slot) (rad) and h = ln(r/Rs); the
    air gap is the strip 0 < h < g, g = ln(Rr/Rs) (stator iron to rotor iron, the magnets counted
    as air as in Zarko's map), and the slot the half-strip |x| < c, h < 0, c = α_b/2 = b0/(2Rs).
    With p = √((w − b)/(w − a)), a = 1/b, √b − 1/√b = 2c/g, the Schwarz–Christoffel map of the
    upper half w-plane onto the slotted gap is

        ζ(p) = c + (g/π)·[2 artanh p − 2 artanh(p/b) − 2(b − 1)/√b · arctan(p/√b)],

    the slotless gap is τ = (g/π)·ln w, and λ = dτ/dζ = (b + p²)/((b + 1)·p); the open first
    quadrant of p is the whole slotted domain (p → 1 far right, p → b far left).
    """

    gap: float  # g (1), log-plane gap
    half_opening: float  # c (rad)

    @classmethod
    def from_geometry(cls, geometry: MotorGeometry) -> SlotPermeance:
        return cls(math.log(geometry.r_rotor / geometry.r_stator), geometry.slot_angle / 2)

    @property
    def b(self) -> float:
        u = self.half_opening / self.gap
        return (u + math.sqrt(u * u + 1)) ** 2

    # -- the map and its inverse (scalar complex arithmetic: the inverse is a march) ---------------
    def zeta(self, q: complex) -> complex:
        """ζ at p = e^q; 1 − p and 1 − p/b come from expm1, exact near the far field (p → 1, b)."""
        g, c, b = self.gap, self.half_opening, self.b
        sb = math.sqrt(b)
        p = cmath.exp(q)
        # 2·artanh(z) = log(1 + z) − log(1 − z); both logs stay on their principal branches for z
        # in the open first quadrant, where (1 + z)/(1 − z) lies in the upper half-plane
        one = cmath.log(1 + p) - cmath.log(-_expm1(q))
        other = cmath.log(1 + p / b) - cmath.log(-_expm1(q - math.log(b)))
        return c + g / math.pi * (one - other - 2 * (b - 1) / sb * cmath.atan(p / sb))

    def dzeta(self, q: complex) -> complex:
        """dζ/dq = p·dζ/dp."""
        g, b = self.gap, self.b
        p = cmath.exp(q)
        one = -_expm1(q) * (1 + p)  # 1 − p²
        other = -_expm1(q - math.log(b)) * (1 + p / b) * b * b  # b² − p²
        return p * g / math.pi * (2 / one - 2 * b / other - 2 * (b - 1) / (b + p * p))

    def lam_minus_one(self, q: complex) -> complex:
        """λ − 1 = (1 − p)(b − p)/((b + 1)p) at p = e^q, free of cancellation far from the slot."""
        b = self.b
        p = cmath.exp(q)
        return -_expm1(q) * (b - p) / ((b + 1) * p)

    def _newton(self, target: complex, q: complex) -> complex:
        """Solve ζ(q) = target by Newton's method in q = ln p (Im q ∈ (0, π/2))."""
        tol = 1e-12 * (self.gap + abs(target))  # rounding of ζ is ≈ 1e-13·|ζ|
        previous = math.inf
        for _ in range(60):
            f = self.zeta(q) - target
            if abs(f) <= tol or (abs(f) > 0.5 * previous and abs(f) <= 1e-10 * self.gap):
                return q
            previous = abs(f)
            dq = -f / self.dzeta(q)
            if abs(dq) > 0.5:
                dq *= 0.5 / abs(dq)
            q_new = q + dq
            if not 0.0 < q_new.imag < math.pi / 2:  # stay on the sheet of the slotted domain
                q_new = complex(q_new.real, min(max(q_new.imag, 0.05 * q.imag), 0.5 * (q.imag + math.pi / 2)))
            q = q_new
        raise ArithmeticError(f"conformal map did not converge at ζ = {target!r}")

    def _start(self, h: float) -> tuple[complex, complex]:
        """A point far right of the slot at height h and its q (asymptotic inverse + Newton)."""
        g, b = self.gap, self.b
        sb = math.sqrt(b)
        target = complex(self.half_opening + 1.5 * g, h)
        # near p = 1: ζ ≈ c + (g/π)·[ln(2/(1 − p)) − shift]
        shift = 2 * math.atanh(1 / b) + 2 * (b - 1) / sb * math.atan(1 / sb)
        one_minus_p = 2 * cmath.exp(-(math.pi * (target - self.half_opening) / g + shift))
        return target, self._newton(target, cmath.log(1 - one_minus_p))

    def _march(self, path: np.ndarray, start: complex, q: complex) -> np.ndarray:
        """q at each point of ``path`` (ordered), continuing from (start, q) in small steps."""
        out = np.empty(len(path), dtype=complex)
        here = start
        c, g = self.half_opening, self.gap
        for i, target in enumerate(path):
            while here != target:
                corner = min(abs(here - c), abs(here + c))
                step = 0.15 * max(min(corner, g), 1e-6 * g)
                d = target - here
                here = target if abs(d) <= step else here + d * (step / abs(d))
                q = self._newton(here, q)
            out[i] = q
        return out

    def canonical(self, x: np.ndarray, h: float) -> np.ndarray:
        """λ at ζ = x + j·h for an array of x (any order), one height 0 < h < g.

        Solved for |x| only (p near 1, where expm1 keeps the far field exact) and mirrored:
        the slot is symmetric, so λ(−x + jh) = conj λ(x + jh).
        """
        if not 0 < h < self.gap:
            raise ValueError(f"height {h!r} must lie inside the log-plane gap (0, {self.gap!r})")
        x = np.asarray(x, dtype=float)
        ax = np.abs(x)
        order = np.argsort(-ax)
        start, q0 = self._start(h)
        q = self._march(ax[order] + 1j * h, start, q0)
        lam = np.empty(len(x), dtype=complex)
        lam[order] = [1.0 + self.lam_minus_one(v) for v in q]
        return np.where(x < 0, np.conj(lam), lam)

    def along(self, path: np.ndarray) -> np.ndarray:
        """λ at the points of an ordered path of ζ values in the domain (first point 0 < h < g)."""
        path = np.asarray(path, dtype=complex)
        h0 = path[0].imag
        start, q0 = self._start(h0)
        q = self._march(np.concatenate(([complex(path[0].real, h0)], path)), start, q0)[1:]
        return np.array([1.0 + self.lam_minus_one(v) for v in q])

    def relative(self, theta_rel: np.ndarray, h: float, pitch: float) -> np.ndarray:
        """Physical permeance at angles ``theta_rel`` (rad) from a slot centre, |θ| ≤ pitch/2.

        The nearest slot and the next one on the far side are superposed (λ − 1 added; at the slot
        centre both neighbours by halves), which keeps λ smooth and mirror-symmetric at mid-tooth.
        Physical and canonical coordinates differ by x = −θ (the outer-rotor slot opens inward).
        """
        theta_rel = np.asarray(theta_rel, dtype=float)
        n = len(theta_rel)
        lam = self.canonical(np.concatenate((-theta_rel, pitch - theta_rel, -pitch - theta_rel)), h) - 1.0
        right = np.where(theta_rel < 0, 1.0, np.where(theta_rel > 0, 0.0, 0.5))  # neighbour at +pitch
        return 1.0 + lam[:n] + (1 - right) * lam[n : 2 * n] + right * lam[2 * n :]


def _expm1(z: complex) -> complex:
    """e^z − 1 for complex z without cancellation at small |z|."""
    if abs(z) > 0.5:
        return cmath.exp(z) - 1
    # e^(x+jy) − 1 = expm1(x)·cos y − 2 sin²(y/2) + j·e^x·sin y
    x, y = z.real, z.imag
    return complex(math.expm1(x) * math.cos(y) - 2 * math.sin(y / 2) ** 2, math.exp(x) * math.sin(y))


def carter_deficit(gap: float, opening: float) -> float:
    """Flux lost to one infinitely deep slot as an equivalent length γ·g (units of ``gap``).

    Carter: γ = (4/π)[u·arctan u − ln √(1 + u²)], u = opening/(2·gap) (independent closed form).
    """
    u = opening / (2 * gap)
    return gap * 4 / math.pi * (u * math.atan(u) - math.log(math.sqrt(1 + u * u)))


def _gauss(a: complex, b: complex, n: int):
    x, w = np.polynomial.legendre.leggauss(n)
    return (a + b) / 2 + (b - a) / 2 * x, (b - a) / 2 * w


def tooth_window(
    perm: SlotPermeance, k: float, pitch: float, *, height: float | None = None, n: int = 64
) -> float:
    """J = ∫ over one tooth (slot centre to slot centre) of λa(θ)·cos(kθ) dθ at the stator surface.

    θ is measured from the tooth centre. By the tooth's mirror symmetry, J = sin(kT)·2/k +
    2·Re ∫_0^{2T} (λ(x) − 1)·cos(k(T − x)) dx with T = pitch/2 and x from the slot at +T. The
    integrand is analytic in ζ, so the line h = 0 (through the tooth-tip singularities) is moved
    to the contour 0 → jH → 2T + jH → 2T in the interior of the gap (``height`` H, default g/2;
    the result does not depend on it).
    """
    t = pitch / 2
    height = perm.gap / 2 if height is None else float(height)
    if not 0 < height < perm.gap:
        raise ValueError(f"height must lie in (0, {perm.gap!r}), got {height!r}")
    segments = [(0.0, 1j * height), (1j * height, 2 * t + 1j * height), (2 * t + 1j * height, 2 * t + 0j)]
    total = 0j
    for a, b in segments:
        z, wq = _gauss(a, b, n)
        if a == 0.0:  # march from the top of the first vertical downwards
            lam = perm.along(z[::-1])[::-1]
        else:
            lam = perm.along(z)
        total += np.sum(wq * (lam - 1.0) * np.cos(k * (t - z)))
    base = 2 * t if k == 0 else 2 * math.sin(k * t) / k
    return float(base + 2 * total.real)


def pm_flux_linkage(geometry: MotorGeometry, *, slotting: bool = True) -> float:
    """Fundamental PM flux-linkage amplitude per phase ψf (Wb), from field and winding.

    ψ_a = Σ_j turns[a, j]·Φ_j with Φ_j the inward flux through tooth j between the slot centres at
    the stator surface (where the no-load slotless field is purely radial): for the fundamental,
    ψf = L·Rs·|b_r,1(Rs)|·|S_a|·J, S_a the phase-a working-harmonic phasor of the winding and J the
    permeance-weighted tooth window (:func:`tooth_window`; 2 sin(pπ/Qs)/p without slotting).
    """
    w = winding(geometry)
    _, b_r, _ = no_load_harmonics(geometry, 1, geometry.r_stator)
    p = geometry.pole_pairs
    if slotting:
        window = tooth_window(SlotPermeance.from_geometry(geometry), p, geometry.slot_pitch)
    else:
        window = 2 * math.sin(p * geometry.slot_pitch / 2) / p
    return float(geometry.axial_length * geometry.r_stator * abs(b_r[0]) * abs(w.phasors[0]) * window)


@functools.lru_cache(maxsize=16)
def _flux_linkage(geometry: MotorGeometry, slotting: bool) -> float:
    return pm_flux_linkage(geometry, slotting=slotting)


def flux_linkage(geometry: MotorGeometry | None = None, *, slotting: bool = True) -> float:
    """Amplitude ψf (Wb) of the fundamental PM flux linkage per phase, ψ_a = ψf·cos(theta_e).

    Computed from the model's own no-load field at the stator surface (2-D subdomain solution with
    Zarko's slot permeance, see :func:`pm_flux_linkage`) and the winding: the
    inward flux through each tooth between the neighbouring slot centres, summed with the coil
    turns and signs. Cached per geometry (≈ 0.063 Wb for Table A1).
    """
    return _flux_linkage(geometry or MotorGeometry(), bool(slotting))


def torque_constant(geometry: MotorGeometry | None = None) -> float:
    """Torque per q-axis ampere 1.5·p·ψf (N·m/A), amplitude-invariant Park transform."""
    geometry = geometry or MotorGeometry()
    return 1.5 * geometry.pole_pairs * flux_linkage(geometry)


# ---------------------------------------------------------------------------------------------
# Eccentricity weights
# ---------------------------------------------------------------------------------------------


def eccentricity_integrals(eps, m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """I_m(ε) = (1/2π)∮ cos(mα)/(1 − ε cos α)² dα and dI_m/dε, closed form (|ε| < 1).

    I_m = ρ^m (m·s + 1)/s³ with s = √(1 − ε²), ρ = ε/(1 + s) (I_0 = s^−3, I_1 = ε·s^−3); from
    (1/2π)∮ cos(mα)/(c − ε cos α) dα = ρ_c^m/√(c² − ε²) differentiated with respect to c at c = 1.
    ``eps`` scalar or array (…,), ``m`` (M,) → (…, M).
    """
    eps = np.asarray(eps, dtype=float)[..., None]
    m = np.asarray(m, dtype=float)
    s = np.sqrt(1.0 - eps * eps)
    rho = eps / (1.0 + s)
    rho_m = rho**m
    rho_m1 = rho ** np.maximum(m - 1, 0)  # multiplied by m below, so m = 0 drops out
    ms1 = m * s + 1
    value = rho_m * ms1 / s**3
    # dρ/dε = 1/(s(1 + s)), ds/dε = −ε/s
    deriv = m * rho_m1 * ms1 / (s**4 * (1 + s)) + rho_m * (eps / s) * (3 * ms1 / s**4 - m / s**3)
    return value, deriv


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


@kernel
def _eps_series(z_re, z_im, eps, scale):
    """Σ z_m·I_m(ε)·scale and its ε-derivative for the cosine harmonics z_m = z_re + j z_im:
    (s·ρ·P′(ρ) + P(ρ))/s³ with P(ρ) = Σ z_m ρ^m, one Horner pass for P, P′, P″."""
    s = math.sqrt(1.0 - eps * eps)
    rho = eps / (1.0 + s)
    p = dp = ddp = 0j
    for j in range(z_re.shape[0] - 1, -1, -1):
        c = complex(z_re[j], z_im[j])
        ddp = ddp * rho + 2 * dp
        dp = dp * rho + p
        p = p * rho + c
    a = s * rho * dp + p
    ds, drho = -eps / s, 1.0 / (s * (1.0 + s))
    da = ds * rho * dp + drho * (dp * (1.0 + s) + s * rho * ddp)
    s3 = s * s * s
    return scale * a / s3, scale * (da / s3 - 3 * a * ds / (s3 * s))


# ε-step of the central differences of dF/dε (error ~ h²·F⁽⁵⁾/12 ≈ 1e-6 of the terms)
_EPS_STEP = 1e-3


@kernel
def uef_fast(eps, i_a, i_b, i_c, theta_e, k, m_re, m_im, pair, index, scale):
    """The fast path of :meth:`UefModel.evaluate`: (force, force_x, dF/dε, d²F/dε², d³F/dε³) in N
    at the effective eccentricity ``eps``, phase currents (A) and rotor angle ``theta_e`` (rad).

    The cosine harmonics z_m of B²·e^{jα} are ``(m_re + j m_im) @ w`` over the kept terms
    ``w = q[pair]·basis[index]`` of the source products q = [1, i_a, ..., i_c²] and the Fourier
    basis [1, cos(kθ), sin(kθ)] (k the orders ``k``); then Σ z_m·I_m(ε) with I_m = ρ^m (m·s + 1)/s³
    is (s·ρ·P′(ρ) + P(ρ))/s³ for P(ρ) = Σ z_m ρ^m: one Horner pass gives P, P′ and P″ (for the
    ε-derivative). The higher ε-derivatives are central differences of dF/dε at ε ± h, which
    reuse the z_m (the expensive part). ``scale`` = 2π·L·r/(2μ0).
    """
    n = k.shape[0]
    basis = np.empty(2 * n + 1)
    basis[0] = 1.0
    for j in range(n):
        angle = k[j] * theta_e
        basis[1 + j] = math.cos(angle)
        basis[1 + n + j] = math.sin(angle)
    q = np.array((1.0, i_a, i_b, i_c, i_a * i_a, i_a * i_b, i_a * i_c, i_b * i_b, i_b * i_c, i_c * i_c))
    w = q[pair] * basis[index]
    z_re = m_re @ w
    z_im = m_im @ w
    total, dfe = _eps_series(z_re, z_im, eps, scale)
    h = _EPS_STEP
    _, up = _eps_series(z_re, z_im, eps + h, scale)
    _, down = _eps_series(z_re, z_im, eps - h, scale)
    d2 = (up.real - down.real) / (2.0 * h)
    d3 = (up.real - 2.0 * dfe.real + down.real) / (h * h)
    return total.real, total.imag, dfe.real, d2, d3


@functools.lru_cache(maxsize=8)
def cached_model(geometry: MotorGeometry, **settings) -> UefModel:
    """A :class:`UefModel` shared per (geometry, settings): built once per process (≈0.1 s).

    The model is read-only after construction, so instances (e.g. the four FMU instances of a
    car) can share it.
    """
    return UefModel(geometry, **settings)


def uef_from_parameters(values) -> UefModel:
    """The (shared) :class:`UefModel` described by flat parameters, as the ``PmsmUef`` FMU names
    them: every :class:`MotorGeometry` field, ``n_angle``, ``n_harmonics``, ``n_ecc_harmonics``,
    ``stress_radius_ratio`` (the Maxwell-stress circle, 0 at the stator surface, 1 at the
    magnets) and ``fast_path``. The FMU and the monolithic reference both build their model here.
    """
    geometry = MotorGeometry(**{f.name: values[f.name] for f in fields(MotorGeometry)})
    ratio = float(values["stress_radius_ratio"])
    if not 0.0 < ratio < 1.0:
        raise ValueError(f"stress_radius_ratio must lie in (0, 1), got {ratio!r}")
    return cached_model(
        geometry,
        n_angle=int(values["n_angle"]),
        n_harmonics=int(values["n_harmonics"]),
        n_ecc_harmonics=int(values["n_ecc_harmonics"]),
        radius=geometry.r_stator + ratio * geometry.air_gap,
        fast=bool(values["fast_path"]),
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
