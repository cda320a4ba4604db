"""Magic Formula tyre: steady-state slip, pure and combined slip forces, transient slip.

Axes and signs (ISO 8855, wheel frame: x along the wheel heading, y to its left, z up):

- Longitudinal slip ``κ = (ω·R − v_x)/|v_x|``: positive when driving (tread faster than the hub),
  −1 for a locked wheel; ``F_x`` has the sign of κ.
- Slip angle α: the angle from the wheel's x axis to the velocity of the contact centre, positive
  anticlockwise seen from above, ``tan α = v_y/|v_x|``: α > 0 when the wheel moves to the *left* of
  its heading. The lateral force opposes that sliding: ``F_y`` has the sign of −α (α > 0 pushes
  the wheel to the right, F_y < 0). A left-steered front wheel of a car driving straight on sees
  ``v_y < 0``, α < 0 and a force to the left (F_y > 0).

Pure slip (Pacejka's Magic Formula, the paper's eq. 25):
``F = D·sin(C·atan(B·x − E·(B·x − atan(B·x))))`` with ``D = μ(F_z)·F_z``,
``μ(F_z) = μ0·(1 + p_μ·dfz)``, ``dfz = (F_z − F_z0)/F_z0`` and ``B = K/(C·D)``, where the slip
stiffnesses follow MF 5.2's load dependence: ``K_x = k_x·F_z`` and
``K_y = k_y1·F_z0·sin(2·atan(F_z/(k_y2·F_z0)))``.

Combined slip: friction-ellipse normalisation (after Bakker, Nyborg & Pacejka 1987). Each slip is
normalised by its peak-force slip, ``κn = κ/κ_peak``, ``αn = α/α_peak``, ``ρ = √(κn² + αn²)``, and
``F_x = F_x0(ρ·κ_peak)·κn/ρ``, ``F_y = F_y0(ρ·α_peak)·αn/ρ``. Pure slip is recovered exactly, each
force is reduced by the other slip, and ``(F_x/D_x)² + (F_y/D_y)² ≤ 1`` always.

Transient slip (first-order relaxation, for the vehicle's state vector)::

    σ_κ·dκ'/dt + V·κ' = ω·R − v_x          σ_α·dα'/dt + V·α' = v_y

with ``V = regularised_speed(v_x)``; feed κ', α' to :func:`tyre_forces` in place of κ, α. The
steady state is the regularised steady slip (α' → tan α, within 1.4 % of α below 0.2 rad). The time
constant σ/V is 7.5–17.5 ms at 20 m/s and stays finite at standstill, whereas steady slip makes the
wheel-spin equation stiff at low speed (dF_x/dω = K_x·R/V).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .jit import elementwise, kernel
from .params import NON_NEGATIVE, POSITIVE, Bounds, Rule, check_fields
from .roots import bisect_root

__all__ = [
    "MF_RULES",
    "MagicFormula",
    "cornering_stiffness",
    "longitudinal_stiffness",
    "peak_forces",
    "peak_slips",
    "regularised_speed",
    "rolling_resistance_moment",
    "slip",
    "transient_slip_rates",
    "tyre_forces",
    "mf_forces",
    "slip_rates",
    "rolling_moment",
    "regularised",
]

_SMALL = 8  # up to this many wheels slip's scalar (pure Python) kernel is faster than numpy

_SHAPE = Rule(Bounds(1.0, 2.0, lo_open=True, hi_open=True))  # 1 < C < 2: the force has a peak
MF_RULES = {
    "fz0": Rule(POSITIVE), "mu_x": Rule(POSITIVE), "mu_y": Rule(POSITIVE),
    "mu_load": Rule(Bounds(-1.0, 1.0, lo_open=True, hi_open=True)), "c_x": _SHAPE, "c_y": _SHAPE,
    "e_x": Rule(), "e_y": Rule(), "k_x": Rule(POSITIVE), "k_y1": Rule(POSITIVE), "k_y2": Rule(POSITIVE),
    "rolling_resistance": Rule(NON_NEGATIVE), "sigma_kappa": Rule(POSITIVE),
    "sigma_alpha": Rule(POSITIVE), "v_low": Rule(POSITIVE),
}  # fmt: skip


@dataclass(frozen=True)
class MagicFormula:
    """Passenger-car Magic Formula coefficients (values and sources: docs/parameters.md).

    fz0: nominal load, N (≈ mean static corner load of the Table A3 car).
    mu_x, mu_y: peak friction coefficients at fz0. mu_load: p_μ, relative change of μ per unit dfz.
    c_x, c_y: shape factors C (1 < C < 2). e_x, e_y: curvature factors E.
    k_x: longitudinal slip stiffness per unit load K_x/F_z (N per unit slip per N).
    k_y1: cornering-stiffness scale (MF 5.2 |pKy1|), 1/rad. k_y2: load at which the cornering
        stiffness peaks, in units of fz0 (MF 5.2 pKy2).
    rolling_resistance: rolling resistance coefficient f_r (moment f_r·F_z·R).
    sigma_kappa, sigma_alpha: longitudinal and lateral relaxation lengths, m.
    v_low: m/s, low-speed regularisation of the slip denominator (:func:`regularised_speed`).
    """

    fz0: float = 2150.0
    mu_x: float = 1.0
    mu_y: float = 1.0
    mu_load: float = -0.1
    c_x: float = 1.65
    c_y: float = 1.30
    e_x: float = 0.3
    e_y: float = -1.0
    k_x: float = 20.0
    k_y1: float = 18.0
    k_y2: float = 1.7
    rolling_resistance: float = 0.012
    sigma_kappa: float = 0.15
    sigma_alpha: float = 0.35
    v_low: float = 0.5

    def __post_init__(self):
        check_fields(self, MF_RULES)
        for c, e in (("c_x", "e_x"), ("c_y", "e_y")):
            cv, ev = getattr(self, c), getattr(self, e)
            # E < 1 keeps the curve single-valued; E > −(1 + C²/2) keeps it concave at zero slip,
            # which the combined-slip reduction relies on.
            if not -(1.0 + cv * cv / 2.0) < ev < 1.0:
                raise ValueError(
                    f"{e} must be in (-(1 + {c}²/2), 1) = ({-(1 + cv * cv / 2):.3g}, 1), got {ev!r}"
                )
        # Peak of sin(C·atan(φ)) where φ = (1 − E)u + E·atan(u) = tan(π/(2C)), u = B·x.
        object.__setattr__(self, "_u_peak_x", _peak_u(self.c_x, self.e_x))
        object.__setattr__(self, "_u_peak_y", _peak_u(self.c_y, self.e_y))
        # Constants of the kernels (:data:`MF_CONSTANTS` names them).
        k = np.array(
            (
                float(self.fz0),
                1.0 / self.fz0,
                float(self.mu_load),
                self.k_x / (self.c_x * self.mu_x * self._u_peak_x),
                1.0 / (self.c_y * self.mu_y * self._u_peak_y),
                1.0 / (self.k_y2 * self.fz0),
                2.0 * self.k_y1 / self.k_y2,
                self._u_peak_x,
                self._u_peak_y,
                float(self.c_x),
                float(self.c_y),
                float(self.e_x),
                float(self.e_y),
                float(self.k_x),
                float(self.sigma_kappa),
                float(self.sigma_alpha),
                float(self.v_low),
                float(self.rolling_resistance),
            )
        )
        k.setflags(write=False)
        object.__setattr__(self, "constants", k)


def _peak_u(c: float, e: float) -> float:
    target = math.tan(math.pi / (2.0 * c))
    return bisect_root(
        lambda u: (1.0 - e) * u + e * math.atan(u) - target, 0.0, 10.0 * target / min(1.0, 1.0 - e)
    )


def _mu_factor(fz: np.ndarray, mf: MagicFormula) -> np.ndarray:
    # Load sensitivity of μ, floored so that extreme loads never make it negative.
    return np.maximum(1.0 + mf.mu_load * (fz - mf.fz0) / mf.fz0, 0.1)


def _ky_per_load(fz: np.ndarray, mf: MagicFormula) -> np.ndarray:
    # K_y/F_z = k_y1·F_z0·sin(2 atan t)/F_z = 2·k_y1/(k_y2·(1 + t²)), t = F_z/(k_y2·F_z0): no 0/0.
    t = fz / (mf.k_y2 * mf.fz0)
    return 2.0 * mf.k_y1 / (mf.k_y2 * (1.0 + t * t))


def cornering_stiffness(fz, mf: MagicFormula) -> np.ndarray:
    """Cornering stiffness K_y = −dF_y/dα at α = 0, N/rad (positive; F_y = −K_y·α for small α)."""
    fzp = np.maximum(np.asarray(fz, dtype=float), 0.0)
    return fzp * _ky_per_load(fzp, mf)


def longitudinal_stiffness(fz, mf: MagicFormula) -> np.ndarray:
    """Longitudinal slip stiffness K_x = dF_x/dκ at κ = 0, N per unit slip."""
    return mf.k_x * np.maximum(np.asarray(fz, dtype=float), 0.0)


def peak_forces(fz, mf: MagicFormula) -> tuple[np.ndarray, np.ndarray]:
    """Peak pure-slip forces (D_x, D_y) = μ(F_z)·F_z, N (zero for F_z ≤ 0)."""
    fzp = np.maximum(np.asarray(fz, dtype=float), 0.0)
    m = _mu_factor(fzp, mf)
    return mf.mu_x * m * fzp, mf.mu_y * m * fzp


def peak_slips(fz, mf: MagicFormula) -> tuple[np.ndarray, np.ndarray]:
    """Slips (κ_peak, α_peak in rad) at which the pure-slip forces peak, for F_z > 0."""
    fzp = np.maximum(np.asarray(fz, dtype=float), 1e-9)
    m = _mu_factor(fzp, mf)
    bx = mf.k_x / (mf.c_x * mf.mu_x * m)
    by = _ky_per_load(fzp, mf) / (mf.c_y * mf.mu_y * m)
    return mf._u_peak_x / bx, mf._u_peak_y / by


#: Names of the entries of :attr:`MagicFormula.constants`, the kernels' view of the coefficients.
MF_CONSTANTS = (
    "fz0", "1/fz0", "mu_load", "k_x/(c_x mu_x u_peak_x)", "1/(c_y mu_y u_peak_y)", "1/(k_y2 fz0)",
    "2 k_y1/k_y2", "u_peak_x", "u_peak_y", "c_x", "c_y", "e_x", "e_y", "k_x", "sigma_kappa",
    "sigma_alpha", "v_low", "rolling_resistance",
)  # fmt: skip


@kernel
def mf_forces(kappa, alpha, fz, k):
    """Combined-slip forces (F_x, F_y) in N of one wheel and whether the inputs were finite.

    kappa (–), alpha (rad), fz (N); ``k`` the coefficients :attr:`MagicFormula.constants`.
    Non-finite inputs give ``(nan, nan, False)``; ``fz <= 0`` gives zero force.
    """
    if not (math.isfinite(kappa) and math.isfinite(alpha) and math.isfinite(fz)):
        return math.nan, math.nan, False
    if fz <= 0.0:
        return 0.0, 0.0, True
    fz0, inv_fz0, mu_load, ax, ay, inv_ky2fz0, ky_a = k[0], k[1], k[2], k[3], k[4], k[5], k[6]
    upx, upy, cx, cy, ex, ey, kx = k[7], k[8], k[9], k[10], k[11], k[12], k[13]
    m = 1.0 + mu_load * (fz - fz0) * inv_fz0
    if m < 0.1:
        m = 0.1
    t = fz * inv_ky2fz0
    kyu = ky_a / (1.0 + t * t)  # K_y/F_z
    kn = kappa * ax / m  # κ/κ_peak
    an = alpha * kyu * ay / m  # α/α_peak
    rho = math.sqrt(kn * kn + an * an)
    ux = rho * upx  # B_x·(ρ·κ_peak)
    if ux > 1e-9:
        gx = math.sin(cx * math.atan(ux - ex * (ux - math.atan(ux)))) / (cx * ux)
    else:
        gx = 1.0
    uy = rho * upy
    if uy > 1e-9:
        gy = math.sin(cy * math.atan(uy - ey * (uy - math.atan(uy)))) / (cy * uy)
    else:
        gy = 1.0
    return kappa * kx * fz * gx, -alpha * kyu * fz * gy, True


def tyre_forces(kappa, alpha, fz, mf: MagicFormula) -> tuple[np.ndarray, np.ndarray]:
    """Combined-slip tyre forces (F_x, F_y) in N, wheel frame (x along the heading, y left).

    kappa: longitudinal slip (–); alpha: slip angle (rad, ISO 8855: positive when the wheel moves
    to the left of its heading; F_y then points right, F_y < 0); fz: vertical load (N, ≤ 0 gives
    zero force). Arrays broadcast; each wheel goes through the kernel :func:`mf_forces`.
    Non-finite inputs raise ValueError.
    """
    if not isinstance(mf, MagicFormula):
        raise TypeError(f"mf must be a MagicFormula, got {type(mf).__name__}")
    k = mf.constants
    arrays = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (kappa, alpha, fz)))
    fx, fy = np.empty(arrays[0].shape), np.empty(arrays[0].shape)
    for j, (a, b, c) in enumerate(zip(*(v.ravel().tolist() for v in arrays), strict=True)):
        x, y, ok = mf_forces(a, b, c, k)
        if not ok:
            raise ValueError(f"tyre_forces: non-finite input kappa={a!r}, alpha={b!r}, fz={c!r}")
        fx.flat[j], fy.flat[j] = x, y
    return fx, fy


@kernel
def regularised(vx, v_low):
    """Slip denominator V(v_x) of one wheel, m/s (see :func:`regularised_speed`)."""
    a = abs(vx)
    if a >= v_low:
        return a
    return (vx * vx + v_low * v_low) / (2.0 * v_low)


@kernel
def slip_rates(kappa_t, alpha_t, vx, vy, omega, radius, k):
    """(dκ'/dt, dα'/dt) of one wheel, 1/s (see :func:`transient_slip_rates`); ``k`` as in
    :func:`mf_forces`."""
    d = regularised(vx, k[16])
    return (omega * radius - vx - d * kappa_t) / k[14], (vy - d * alpha_t) / k[15]


@kernel
def rolling_moment(fz, omega, radius, k):
    """Rolling resistance moment of one wheel, N·m (see :func:`rolling_resistance_moment`)."""
    fzp = 0.0 if fz < 0.0 else fz
    return k[17] * fzp * radius * math.tanh(omega * radius / k[16])


def regularised_speed(vx, v_low: float = 0.5) -> np.ndarray:
    """Slip denominator V(v_x), m/s: ``|v_x|`` for ``|v_x| ≥ v_low``, else ``(v_x² + v_low²)/(2·v_low)``.

    C¹ at ``|v_x| = v_low``, exact above it, and ≥ v_low/2 at standstill, so slips stay finite
    when starting from rest.
    """
    if not v_low > 0.0:
        raise ValueError(f"v_low must be > 0, got {v_low!r}")
    return elementwise(regularised, 1, vx, v_low)


def _slip_scalar(vx: float, vy: float, w: float, r: float, v_low: float) -> tuple[float, float]:
    if not (math.isfinite(vx) and math.isfinite(vy) and math.isfinite(w) and math.isfinite(r)):
        raise ValueError(
            f"slip: non-finite input vx_wheel={vx!r}, vy_wheel={vy!r}, omega={w!r}, radius={r!r}"
        )
    if not r > 0.0:
        raise ValueError(f"slip: radius must be > 0, got {r!r}")
    d = abs(vx)
    if d < v_low:
        d = (vx * vx + v_low * v_low) / (2.0 * v_low)
    return (w * r - vx) / d, math.atan(vy / d)


def slip(vx_wheel, vy_wheel, omega, radius, *, v_low: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Steady-state slips (κ, α) from the hub velocity in the wheel frame.

    vx_wheel, vy_wheel: velocity of the wheel centre along the wheel heading and to its left, m/s;
    omega: wheel spin rate, rad/s (positive rolling forward); radius: effective rolling radius, m.
    ``κ = (ω·R − v_x)/V``, ``α = atan(v_y/V)`` with ``V = regularised_speed(v_x, v_low)``
    (ISO 8855 sign; see the module docstring). Arrays broadcast. Non-finite inputs raise ValueError.
    """
    if not v_low > 0.0:
        raise ValueError(f"v_low must be > 0, got {v_low!r}")
    vx = np.asarray(vx_wheel, dtype=float)
    vy = np.asarray(vy_wheel, dtype=float)
    w = np.asarray(omega, dtype=float)
    r = np.asarray(radius, dtype=float)
    if vx.size <= _SMALL and vx.shape == vy.shape == w.shape and r.size in (1, vx.size):
        rl = r.ravel().tolist() * (vx.size if r.size == 1 else 1)
        out = [
            _slip_scalar(a, b, c, e, v_low)
            for a, b, c, e in zip(
                vx.ravel().tolist(), vy.ravel().tolist(), w.ravel().tolist(), rl, strict=True
            )
        ]
        return (
            np.array([o[0] for o in out]).reshape(vx.shape),
            np.array([o[1] for o in out]).reshape(vx.shape),
        )
    vx, vy, w, r = np.broadcast_arrays(vx, vy, w, r)
    for name, v in (("vx_wheel", vx), ("vy_wheel", vy), ("omega", w), ("radius", r)):
        if not np.all(np.isfinite(v)):
            raise ValueError(f"slip: {name} has non-finite values")
    if np.any(r <= 0.0):
        raise ValueError("slip: radius must be > 0")
    d = regularised_speed(vx, v_low)
    return (w * r - vx) / d, np.arctan(vy / d)


def transient_slip_rates(
    kappa_t, alpha_t, vx_wheel, vy_wheel, omega, radius, mf: MagicFormula
) -> tuple[np.ndarray, np.ndarray]:
    """Time derivatives (dκ'/dt, dα'/dt) of the relaxed slips κ', α' (1/s).

    ``σ_κ·dκ'/dt = ω·R − v_x − V·κ'`` and ``σ_α·dα'/dt = v_y − V·α'`` with
    ``V = regularised_speed(v_x, mf.v_low)``; the steady state is :func:`slip`'s κ and tan α.
    """
    k = mf.constants
    return elementwise(
        lambda a, b, c, d, e, f: slip_rates(a, b, c, d, e, f, k),
        2,
        kappa_t,
        alpha_t,
        vx_wheel,
        vy_wheel,
        omega,
        radius,
    )


def rolling_resistance_moment(fz, omega, radius, mf: MagicFormula) -> np.ndarray:
    """Rolling resistance moment on the wheel, N·m, opposing the spin: ``f_r·F_z·R·tanh(ω·R/v_low)``.

    Subtract it from the drive torque in the wheel's spin equation; tanh regularises the sign of
    ω at standstill.
    """
    k = mf.constants
    return elementwise(lambda a, b, c: rolling_moment(a, b, c, k), 1, fz, omega, radius)
