"""The air-gap field of the outer-rotor IWM: slotless subdomain solution, slotting, flux linkage.

Steps 1-3 of :mod:`fmus.models.uef` (paper eqs. 1-8; docs/model.md): the per-harmonic 2-D
subdomain solution of the slotless gap driven by the magnets and by the tooth-coil winding,
Zarko's complex relative permeance of the slot openings, the PM flux linkage it gives the
winding, and the closed-form eccentricity integrals of the Maxwell-stress weight. The force model
(:class:`fmus.models.uef.UefModel`) puts them together.
"""

from __future__ import annotations

import cmath
import functools
import math
from dataclasses import dataclass

import numpy as np

from .motor import MU0, MotorGeometry, winding

__all__ = [
    "SlotPermeance",
    "armature_harmonics",
    "carter_deficit",
    "eccentricity_integrals",
    "flux_linkage",
    "no_load_harmonics",
    "pm_flux_linkage",
    "subdomain_coefficients",
    "tooth_window",
    "torque_constant",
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
