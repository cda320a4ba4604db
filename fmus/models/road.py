"""ISO 8608 random road: two parallel wheel tracks (left, right) as spatial profiles.

Construction (see ``docs/model.md``):

- PSD convention: the ISO 8608 *one-sided* displacement PSD
  ``Gd(n) = Gd(n0)·(n/n0)^(−w)`` (m³, n in cycles/m), so that the profile variance is
  ``σ² = ∫ Gd(n) dn`` over the band ``[n_min, n_max]``. (A two-sided PSD of the same numbers
  would give profiles 1/√2 as high.)
- Harmonic superposition with random phases (Shinozuka & Jan 1972): on a profile of length L the
  components sit at ``n_k = k/L`` inside the band; component k carries the band's variance over its
  cell ``[(k − ½)/L, (k + ½)/L] ∩ [n_min, n_max]`` exactly, ``A_k = √(2·∫cell Gd dn)``. The profile
  on ``[0, L]`` is therefore one period of a sum of sinusoids, and its periodogram over that period
  equals the ISO PSD integrated cell by cell.
- Evaluation: the sum (and its exact derivative) is computed once on a fine grid by inverse FFT and
  interpolated with cubic Hermite polynomials on the exact nodal values and slopes: C¹ everywhere,
  value error ≈ (2π·n·h)⁴/384 of a component's amplitude (4·10⁻⁵ at n = 2.83 cycles/m, h = 0.02 m).
- Flat start and lead-in: ``z = 0`` for ``s ≤ 0``; over ``0 ≤ s ≤ lead_in`` the profile is faded
  in with the quintic smoothstep ``w(x) = x³(10 − 15x + 6x²)``, ``x = s/lead_in`` (``w, w', w''``
  vanish at 0 and w' and w'' at 1), so a vehicle standing with its front axle at ``s = 0`` (rear axle
  at ``s = −(a + b)``) is in static equilibrium on a flat road and then rolls smoothly onto the
  rough road. The periodic realisation is started at the grid node where both tracks are nearest
  their mean (a shift that leaves the periodogram unchanged), so the fade acts on heights ≈ 0.
- Domain: ``s ≤ length``; beyond the end a :class:`ValueError` names s and the length (no
  wrap-around).
- Left/right coherence (``coherence_model``): the right track has the left track's amplitudes (so
  exactly the same PSD) and phases ``φ_R,k = φ_L,k + β_k·u_k`` with ``u_k ~ U(−1, 1)`` and
  ``sin β_k / β_k = γ(n_k)``, so the expected normalised cross-spectrum of the two tracks is γ(n).
  ``"isotropic"`` (default): γ(n) of two parallel lines ``track_spacing`` apart on one homogeneous
  isotropic surface whose every line has the ISO PSD (Kamash & Robson 1978; Bogsjö 2007),
  :func:`isotropic_coherence`: near 1 for wavelengths much longer than the track, → 0 for shorter.
  ``"constant"``: γ = ``coherence`` at every n. ``"independent"``: γ = 0 (β = π).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from .jit import kernel
from .params import NON_NEGATIVE, POSITIVE, Bounds, Param, Rule, check_fields, table

__all__ = [
    "COHERENCE_MODELS",
    "ISO8608_GD_N0",
    "ROAD_CLASSES",
    "ROAD_PARAMETERS",
    "RoadProfile",
    "RoadSpec",
    "iso8608_psd",
    "isotropic_coherence",
    "track_coherence",
    "road_from_parameters",
    "road_to_parameters",
    "corner_road",
]

#: ISO 8608 class → geometric-mean Gd(n0) at n0 = 0.1 cycles/m (m³); ×4 per class.
ISO8608_GD_N0: dict[str, float] = {c: 16e-6 * 4.0**i for i, c in enumerate("ABCDEFGH")}
#: Road classes in order; ``road_to_parameters`` encodes a class as its index here.
ROAD_CLASSES: str = "ABCDEFGH"
#: Left/right coherence models; ``road_to_parameters`` encodes a model as its index here.
COHERENCE_MODELS: tuple[str, ...] = ("independent", "constant", "isotropic")


_ROAD_RULES = {
    "gd_n0": Rule(NON_NEGATIVE), "n0": Rule(POSITIVE), "waviness": Rule(POSITIVE),
    "n_min": Rule(POSITIVE), "n_max": Rule(POSITIVE), "length": Rule(POSITIVE),
    "seed": Rule(NON_NEGATIVE, integer=True), "coherence": Rule(Bounds(0.0, 1.0)),
    "track_spacing": Rule(POSITIVE), "lead_in": Rule(POSITIVE), "grid_step": Rule(POSITIVE),
}  # fmt: skip
_ROAD_RULES_BY_CLASS = {k: r for k, r in _ROAD_RULES.items() if k != "gd_n0"}  # gd_n0 None: the class's


@dataclass(frozen=True)
class RoadSpec:
    """Parameters of a two-track ISO 8608 road.

    road_class: ISO 8608 class ``'A'``…``'H'`` (Gd(n0) from :data:`ISO8608_GD_N0`).
    gd_n0: Gd(n0) in m³; overrides the class when not None; 0 gives a flat road.
    n0: reference spatial frequency, cycles/m. waviness: exponent w of the PSD (ISO: 2).
    n_min, n_max: band of generated spatial frequencies, cycles/m (0.011–2.83: ISO 8608's
        octave-band range; at 20 m/s it spans 0.22–57 Hz, above the wheel-hop modes).
    length: profile length in m (300 m covers 10 s at 20 m/s with margin).
    seed: seed of the numpy Generator; same seed → bit-identical profile.
    coherence_model: how the tracks cohere, one of :data:`COHERENCE_MODELS` (module docstring).
    coherence: the coherence γ of the ``"constant"`` model, 0 = independent .. 1 = identical.
    track_spacing: m, lateral distance of the two wheel paths (the ``"isotropic"`` model).
    lead_in: m, length of the smooth fade-in after the flat start at s = 0.
    grid_step: m, largest interpolation grid step (≤ 1/(8·n_max): ≥ 8 nodes per shortest wave).
    """

    road_class: str = "B"
    gd_n0: float | None = None
    n0: float = 0.1
    waviness: float = 2.0
    n_min: float = 0.011
    n_max: float = 2.83
    length: float = 300.0
    seed: int = 1
    coherence_model: str = "isotropic"
    coherence: float = 0.0
    track_spacing: float = 1.33
    lead_in: float = 2.0
    grid_step: float = 0.02

    def __post_init__(self):
        if not isinstance(self.road_class, str) or self.road_class not in ISO8608_GD_N0:
            raise ValueError(f"road_class must be one of {list(ISO8608_GD_N0)}, got {self.road_class!r}")
        if not isinstance(self.coherence_model, str) or self.coherence_model not in COHERENCE_MODELS:
            raise ValueError(
                f"coherence_model must be one of {list(COHERENCE_MODELS)}, got {self.coherence_model!r}"
            )
        check_fields(self, _ROAD_RULES if self.gd_n0 is not None else _ROAD_RULES_BY_CLASS)
        if not self.n_max > self.n_min:
            raise ValueError(f"n_max must exceed n_min, got n_min={self.n_min!r}, n_max={self.n_max!r}")
        if not self.lead_in < self.length:
            raise ValueError(f"lead_in must be shorter than length={self.length!r}, got {self.lead_in!r}")
        if self.grid_step > 1.0 / (8.0 * self.n_max):
            raise ValueError(
                f"grid_step must be <= 1/(8*n_max) = {1.0 / (8.0 * self.n_max):.4g} m, got {self.grid_step!r}"
            )
        if self.n_min * self.length < 1.0:
            raise ValueError(
                f"length={self.length!r} m is shorter than the longest wave 1/n_min = {1 / self.n_min:.4g} m"
            )

    @property
    def effective_gd_n0(self) -> float:
        """Gd(n0) in m³ actually used (gd_n0 if given, else the class value)."""
        return ISO8608_GD_N0[self.road_class] if self.gd_n0 is None else float(self.gd_n0)


def iso8608_psd(n, gd_n0: float, n0: float = 0.1, waviness: float = 2.0) -> np.ndarray:
    """One-sided ISO 8608 displacement PSD Gd(n) = Gd(n0)·(n/n0)^(−w), m³, for n > 0 in cycles/m."""
    n = np.asarray(n, dtype=float)
    return gd_n0 * (n / n0) ** (-waviness)


def _band_variance(gd_n0: float, n0: float, w: float, na: np.ndarray, nb: np.ndarray) -> np.ndarray:
    """∫ Gd dn over [na, nb] (closed form of the power law), m²."""
    if abs(w - 1.0) < 1e-12:
        return gd_n0 * n0 * np.log(nb / na)
    return gd_n0 * n0**w * (nb ** (1.0 - w) - na ** (1.0 - w)) / (1.0 - w)


def isotropic_coherence(n, track_spacing: float, waviness: float = 2.0) -> np.ndarray:
    """Coherence γ(n) of two parallel lines ``track_spacing`` (m) apart on an isotropic surface.

    The surface is the homogeneous isotropic random field whose every straight line has the 1-D
    PSD ``Gd ∝ n^(−w)``; its 2-D PSD is then ``∝ κ^(−(w+1))`` and the lines' normalised
    cross-spectrum (real, the tracks being mirror images in distribution) is
    ``γ(n) = 2^(1−ν) x^ν K_ν(x) / Γ(ν)``, ``ν = w/2``, ``x = 2π·n·track_spacing`` (Kamash &
    Robson 1978; Bogsjö 2007; for ISO's w = 2, ``γ = x·K₁(x)``). γ → 1 as n → 0, falls
    monotonically, ≈ 0.5 at a wavelength of ≈ 6 track widths. n in cycles/m.
    """
    n = np.asarray(n, dtype=float)
    nu = 0.5 * waviness
    x = 2.0 * math.pi * n * track_spacing
    gamma = np.ones_like(x)
    small = x < 1e-12
    big = x > 700.0  # exp(−x) underflows: γ = 0
    gamma[big] = 0.0
    mid = ~small & ~big
    if np.any(mid):
        # K_ν(x) = ∫₀^∞ exp(−x·cosh t)·cosh(ν t) dt; the trapezoid rule is spectrally accurate on this
        # smooth, doubly-exponentially decaying integrand (and needs no scipy.special at FMU start-up).
        xm = x[mid]
        t_max = np.arccosh(np.maximum(745.0 / xm, 1.0)) + 1.0
        u = np.linspace(0.0, 1.0, 257)
        t = t_max[:, None] * u[None, :]
        f = np.exp(-xm[:, None] * np.cosh(t)) * np.cosh(nu * t)
        k_nu = t_max * (u[1] - u[0]) * (f.sum(axis=1) - 0.5 * (f[:, 0] + f[:, -1]))
        gamma[mid] = np.minimum(2.0 ** (1.0 - nu) * xm**nu * k_nu / math.gamma(nu), 1.0)
    return gamma


def track_coherence(spec: RoadSpec, n) -> np.ndarray:
    """The coherence γ(n) between the left and right tracks of ``spec`` (cycles/m → 1)."""
    n = np.asarray(n, dtype=float)
    if spec.coherence_model == "isotropic":
        return isotropic_coherence(n, spec.track_spacing, spec.waviness)
    if spec.coherence_model == "constant":
        return np.full_like(n, float(spec.coherence))
    return np.zeros_like(n)


def _phase_spread(gamma: np.ndarray) -> np.ndarray:
    """β in [0, π] with sin(β)/β = γ, element-wise (so that E[cos(β·u)] = γ for u ~ U(−1, 1))."""
    gamma = np.asarray(gamma, dtype=float)
    lo = np.zeros_like(gamma)
    hi = np.full_like(gamma, math.pi)
    for _ in range(60):  # bisection on the monotone sinc over [0, π]: 60 halvings reach round-off
        mid = 0.5 * (lo + hi)
        too_coherent = np.sinc(mid / math.pi) > gamma
        lo = np.where(too_coherent, mid, lo)
        hi = np.where(too_coherent, hi, mid)
    beta = 0.5 * (lo + hi)
    beta[gamma >= 1.0] = 0.0
    beta[gamma <= 0.0] = math.pi
    return beta


class RoadProfile:
    """A realisation of :class:`RoadSpec`: heights and slopes of the left (0) and right (1) tracks.

    Attributes: ``spec``; ``length`` (m); ``frequencies`` (K,) cycles/m; ``amplitudes`` (K,) m;
    ``phases`` (2, K) rad (left, right): after the lead-in, track i is
    ``Σ_k amplitudes[k]·cos(2π·frequencies[k]·s + phases[i, k])``; ``grid_step`` (m, the actual
    interpolation step); ``start_offset`` (m, where in the drawn period the road starts).
    """

    def __init__(self, spec: RoadSpec | None = None, **kwargs):
        if kwargs:
            raise TypeError(f"RoadProfile takes a RoadSpec, not keyword arguments {sorted(kwargs)}")
        spec = RoadSpec() if spec is None else spec
        if not isinstance(spec, RoadSpec):
            raise TypeError(f"spec must be a RoadSpec, got {type(spec).__name__}")
        self.spec = spec
        length = float(spec.length)
        self.length = length
        n_int = int(math.ceil(length / spec.grid_step - 1e-9))
        n_int += n_int % 2  # even FFT size
        h = length / n_int
        self.grid_step = h
        self._n = n_int
        self._inv_h = 1.0 / h

        # Components k/L covering the band; each gets the exact band variance of its cell.
        k = np.arange(max(1, round(spec.n_min * length)), round(spec.n_max * length) + 1)
        na = np.maximum((k - 0.5) / length, spec.n_min)
        nb = np.minimum((k + 0.5) / length, spec.n_max)
        keep = nb > na
        k, na, nb = k[keep], na[keep], nb[keep]
        var = _band_variance(spec.effective_gd_n0, spec.n0, spec.waviness, na, nb)
        self.frequencies = k / length
        self.amplitudes = np.sqrt(2.0 * var)

        rng = np.random.default_rng(spec.seed)
        phi_left = rng.uniform(0.0, 2.0 * np.pi, k.size)
        u = rng.uniform(-1.0, 1.0, k.size)  # drawn after the left phases, which thus do not depend on ρ
        phi_right = phi_left + _phase_spread(track_coherence(spec, self.frequencies)) * u
        self.phases = np.vstack([phi_left, phi_right])

        # Nodal values and exact slopes of the periodic sum by inverse FFT (node n_int = node 0).
        s_nodes = np.arange(n_int + 1) * h
        x = np.clip(s_nodes / spec.lead_in, 0.0, 1.0)
        fade = x**3 * (10.0 - 15.0 * x + 6.0 * x**2)
        dfade = 30.0 * x**2 * (1.0 - x) ** 2 / spec.lead_in
        self._coef = []
        ddx = 2j * np.pi * np.arange(n_int // 2 + 1) / length  # d/ds of exp(2πi·n·s)
        raw = []
        for phi in self.phases:
            spec_c = np.zeros(n_int // 2 + 1, dtype=complex)
            spec_c[k] = 0.5 * n_int * self.amplitudes * np.exp(1j * phi)
            raw.append((np.fft.irfft(spec_c, n=n_int), np.fft.irfft(spec_c * ddx, n=n_int)))
        # Start the (periodic) realisation at the node where both tracks are nearest their mean, so
        # the fade-in acts on ~0 and leaks no power; the shift leaves the periodogram unchanged.
        j0 = int(np.argmin(raw[0][0] ** 2 + raw[1][0] ** 2))
        self.start_offset = j0 * h
        self.phases = self.phases + 2.0 * np.pi * self.frequencies * self.start_offset
        for r, dr in raw:
            r = np.roll(r, -j0)
            dr = np.roll(dr, -j0)
            r = np.append(r, r[0])
            dr = np.append(dr, dr[0])
            z = fade * r
            dz = dfade * r + fade * dr
            # Hermite cubic per interval: z = c0 + t(c1 + t(c2 + t c3)), t = (s − s_i)/h.
            dzh = dz * h
            dlt = z[1:] - z[:-1]
            c0 = z[:-1]
            c1 = dzh[:-1]
            c2 = 3.0 * dlt - 2.0 * dzh[:-1] - dzh[1:]
            c3 = -2.0 * dlt + dzh[:-1] + dzh[1:]
            e1, e2, e3 = c1 / h, 2.0 * c2 / h, 3.0 * c3 / h  # dz/ds = e1 + t(e2 + t e3)
            coef = np.stack([c0, c1, c2, c3, e1, e2, e3])
            self._coef.append(coef)
        # (track, interval, coefficient) for the corner kernel
        self.table = np.ascontiguousarray(np.stack([c.T for c in self._coef]))
        self.last_interval = self._n - 1

    # -- vectorised evaluation ---------------------------------------------------------------
    def _eval(self, track, s, deriv: bool) -> np.ndarray:
        if isinstance(track, bool) or track not in (0, 1):
            raise ValueError(f"track must be 0 (left) or 1 (right), got {track!r}")
        s = np.asarray(s, dtype=float)
        if not np.all(np.isfinite(s)):
            raise ValueError("s must be finite, got non-finite values")
        if s.size and s.max() > self.length:
            raise ValueError(f"s = {s.max()!r} m is beyond the road length {self.length!r} m")
        x = s * self._inv_h
        i = np.clip(np.floor(x).astype(np.intp), 0, self._n - 1)
        t = x - i
        c = self._coef[int(track)][:, i]
        if deriv:
            out = c[4] + t * (c[5] + t * c[6])
        else:
            out = c[0] + t * (c[1] + t * (c[2] + t * c[3]))
        return np.where(s <= 0.0, 0.0, out)

    def height(self, track: int, s) -> np.ndarray:
        """Road height z (m) of track 0 (left) or 1 (right) at distances s (m), array-valued."""
        return self._eval(track, s, deriv=False)

    def slope(self, track: int, s) -> np.ndarray:
        """Road slope dz/ds (m/m) of track 0 (left) or 1 (right) at distances s (m)."""
        return self._eval(track, s, deriv=True)

    # -- hot path ---------------------------------------------------------------------------
    def corner_heights(self, s_front: float, wheelbase: float) -> tuple[np.ndarray, np.ndarray]:
        """Heights (m) and slopes dz/ds of the road under the corners fl, fr, rl, rr.

        Front wheels at ``s_front`` (m) on the left/right tracks, rear wheels at
        ``s_front − wheelbase`` on the same tracks. The vertical road velocity of a wheel is
        ``v·dz/ds``. Evaluated by the kernel :func:`corner_road` (the vehicle calls it directly).
        """
        if not s_front <= self.length:
            if math.isnan(s_front):  # the caller's state went non-finite (an RK4 stage diverged)
                raise FloatingPointError("the travelled distance became non-finite (the state diverged)")
            raise ValueError(f"s_front = {s_front!r} m is beyond the road length {self.length!r} m")
        if not 0.0 <= wheelbase < math.inf:
            raise ValueError(f"wheelbase must be finite and >= 0, got {wheelbase!r}")
        z, dz = np.zeros(4), np.zeros(4)
        corner_road(self.table, self._inv_h, self.last_interval, float(s_front), float(wheelbase), z, dz)
        return z, dz


@kernel
def corner_road(table, inv_h, last, s_front, wheelbase, z, dz):
    """Road heights ``z`` (m) and slopes ``dz`` under fl, fr, rl, rr (written in place).

    table: (2, n, 7) Hermite coefficients (track, interval, c0..c3 and e1..e3 of
    :class:`RoadProfile`); inv_h: 1/grid step (1/m); last: index of the last interval;
    s_front: m, front-axle position (the caller checks it lies on the road); wheelbase: m.
    Heights are 0 where s ≤ 0 (the flat start).
    """
    for axle in range(2):
        s = s_front if axle == 0 else s_front - wheelbase
        for track in range(2):
            j = 2 * axle + track
            if s > 0.0:
                x = s * inv_h
                i = int(x)
                if i > last:
                    i = last
                t = x - i
                z[j] = table[track, i, 0] + t * (
                    table[track, i, 1] + t * (table[track, i, 2] + t * table[track, i, 3])
                )
                dz[j] = table[track, i, 4] + t * (table[track, i, 5] + t * table[track, i, 6])
            else:
                z[j] = 0.0
                dz[j] = 0.0


# -- FMU-friendly flat parameters -------------------------------------------------------------
def _param(name: str, field: str, kind: str, unit: str | None, text: str, bounds=None) -> Param:
    rule = _ROAD_RULES.get(field)
    return Param(name, field, kind, unit, text, None, bounds or (rule.bounds if rule else None))


# name, RoadSpec field, FMI type, unit, description; defaults below (road_to_parameters(RoadSpec()))
_ROAD_FIELDS = table(
    _param(
        "road_class",
        "road_class",
        "Integer",
        None,
        "ISO 8608 road class as index 0..7 = A..H (used when road_gd_n0 = -1)",
    ),
    _param(
        "road_gd_n0",
        "gd_n0",
        "Real",
        "m3",
        "ISO 8608 displacement PSD Gd(n0); -1 takes the class value, 0 a flat road",
        Bounds(-1.0),  # the -1 that stands for None (the class's value), then Gd(n0) >= 0
    ),
    _param("road_n0", "n0", "Real", "1/m", "Reference spatial frequency n0 of the PSD (cycles/m)"),
    _param("road_waviness", "waviness", "Real", "1", "Waviness w of the PSD Gd(n0)*(n/n0)^-w"),
    _param("road_n_min", "n_min", "Real", "1/m", "Lowest generated spatial frequency (cycles/m)"),
    _param("road_n_max", "n_max", "Real", "1/m", "Highest generated spatial frequency (cycles/m)"),
    _param("road_length", "length", "Real", "m", "Road length; driving beyond it fails the step"),
    _param("road_seed", "seed", "Integer", None, "Seed of the random phases (same seed: same road)"),
    _param(
        "road_coherence_model",
        "coherence_model",
        "Integer",
        None,
        "Left/right track coherence model: 0 independent, 1 constant road_coherence, "
        "2 isotropic surface (coherence falling with n*road_track_spacing; Kamash & Robson)",
    ),
    _param(
        "road_coherence",
        "coherence",
        "Real",
        "1",
        "Left/right coherence of road_coherence_model 1: 0 independent .. 1 identical",
    ),
    _param("road_track_spacing", "track_spacing", "Real", "m", "Distance of the two wheel paths (model 2)"),
    _param(
        "road_lead_in", "lead_in", "Real", "m", "Length of the smooth fade-in after the flat start at s = 0"
    ),
    _param("road_grid_step", "grid_step", "Real", "m", "Interpolation grid step of the profile"),
)
_ROAD_PARAMS = {name: p.field for name, p in _ROAD_FIELDS.items()}


def road_to_parameters(spec: RoadSpec) -> dict[str, float | int]:
    """Flat FMU parameters of a road: ``road_class`` as index 0..7 (A..H), ``road_coherence_model``
    as index into :data:`COHERENCE_MODELS`, ``road_gd_n0`` = −1 when the class decides,
    ``road_seed`` an integer, every other value a float in SI units."""
    out: dict[str, float | int] = {}
    for key, field_name in _ROAD_PARAMS.items():
        v = getattr(spec, field_name)
        if field_name == "road_class":
            out[key] = ROAD_CLASSES.index(v)
        elif field_name == "coherence_model":
            out[key] = COHERENCE_MODELS.index(v)
        elif field_name == "gd_n0":
            out[key] = -1.0 if v is None else float(v)
        elif field_name == "seed":
            out[key] = int(v)
        else:
            out[key] = float(v)
    return out


def _as_int(key: str, v) -> int:
    if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating) or v != int(v):
        raise ValueError(f"{key} must be an integer, got {v!r}")
    return int(v)


def road_from_parameters(d: dict[str, float | int]) -> RoadSpec:
    """Inverse of :func:`road_to_parameters` (all keys required, unknown keys raise)."""
    unknown = sorted(set(d) - set(_ROAD_PARAMS))
    missing = sorted(set(_ROAD_PARAMS) - set(d))
    if unknown or missing:
        raise ValueError(f"road parameters: unknown {unknown}, missing {missing}")
    kw = {}
    for key, field_name in _ROAD_PARAMS.items():
        v = d[key]
        if field_name == "road_class":
            i = _as_int(key, v)
            if not 0 <= i < len(ROAD_CLASSES):
                raise ValueError(f"{key} must be 0..{len(ROAD_CLASSES) - 1} (A..H), got {v!r}")
            kw[field_name] = ROAD_CLASSES[i]
        elif field_name == "coherence_model":
            i = _as_int(key, v)
            if not 0 <= i < len(COHERENCE_MODELS):
                names = ", ".join(f"{j} {m}" for j, m in enumerate(COHERENCE_MODELS))
                raise ValueError(f"{key} must be one of {names}; got {v!r}")
            kw[field_name] = COHERENCE_MODELS[i]
        elif field_name == "gd_n0":
            kw[field_name] = None if v == -1 else v
        elif field_name == "seed":
            kw[field_name] = _as_int(key, v)
        else:
            kw[field_name] = v
    assert {f.name for f in fields(RoadSpec)} == set(kw)
    return RoadSpec(**kw)


#: The road's FMU parameters (a part of VehicleRoad's table), starting at the default RoadSpec.
ROAD_PARAMETERS = table(
    *(
        replace(p, default=v)
        for p, v in zip(_ROAD_FIELDS.values(), road_to_parameters(RoadSpec()).values(), strict=True)
    )
)
