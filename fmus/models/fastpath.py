"""The compiled fast path of :meth:`fmus.models.uef.UefModel.evaluate`.

The UEF as a quadratic form in the sources whose cosine harmonics in the air-gap angle are
precomputed Fourier series in theta_e (:meth:`~fmus.models.uef.UefModel._build_fast`); at each
evaluation :func:`uef_fast` sums them and weighs them with the closed-form eccentricity integrals
(:func:`fmus.models.airgap.eccentricity_integrals`) by one Horner pass.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import kernel

__all__ = ["uef_fast"]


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
