"""Geometry, winding and PM flux linkage of the 51-slot/46-pole outer-rotor in-wheel PMSM.

Table A1 of Meng et al. (2025) in SI units. "51-slot/23-pole" means 23 pole pairs (46 poles).
The motor is an outer-rotor machine: the slotted stator is inside (surface radius ``r_stator``),
the air gap and the magnets lie outside it, and ``r_rotor = r_stator + air_gap + magnet_thickness``
is the rotor back-iron (magnet outer) radius.

Winding: a double-layer tooth-coil (concentrated) winding, one coil of ``turns_per_coil`` turns
around every tooth (coil pitch one slot pitch 2π/Qs), assigned to the phases by the star of slots
with 60° phase belts. Tooth j is centred at α_j = 2π·j/Qs (tooth 0 on the vertical axis α = 0);
slot j lies between teeth j and j+1, centred at α_j + π/Qs.

Sign conventions (docs/conventions.md, "Motor angles and phases"):

- a positive coil current drives flux radially *inward* through its tooth (from the air gap into
  the stator), the direction of the flux of a rotor north pole facing that tooth; flux linkages
  count inward flux positive, so a phase's flux linkage is largest when a north pole faces its
  axis;
- the magnetic axis of a phase is where the working (p-th) harmonic of its winding function peaks;
  phase a's axis is the tooth-0 axis α = 0 for the Table A1 winding;
- phases a, b, c have their axes at +0, +2π/3 and −2π/3 electrical rad from phase a in the
  direction of rotation, so a positive sequence turns the armature field with the rotor.
"""

from __future__ import annotations

import cmath
import functools
import math
from dataclasses import dataclass

import numpy as np

from .jit import elementwise, kernel
from .params import POSITIVE, Bounds, Rule, check_fields

__all__ = [
    "GEOMETRY_RULES",
    "MU0",
    "MotorGeometry",
    "Winding",
    "winding",
    "armature_field_angle",
    "phase_currents",
    "phase_currents_1",
]

MU0 = 1.25663706212e-6  # H/m, vacuum permeability (CODATA 2018)

_COUNT = Rule(Bounds(1.0), integer=True, convert=True)  # slots, pole pairs, branches, turns
_LENGTH = Rule(POSITIVE, convert=True, text="a positive finite number")
GEOMETRY_RULES = {
    "slots": _COUNT, "pole_pairs": _COUNT, "r_stator": _LENGTH, "r_rotor": _LENGTH, "mu_r": _LENGTH,
    "remanence": _LENGTH, "parallel_branches": _COUNT, "magnet_arc_ratio": _LENGTH,
    "turns_per_coil": _COUNT, "slot_opening": _LENGTH, "magnet_thickness": _LENGTH,
    "axial_length": _LENGTH, "air_gap": _LENGTH,
}  # fmt: skip


@dataclass(frozen=True)
class MotorGeometry:
    """Structural parameters of the motor (Table A1), SI units.

    slots: Qs, number of stator slots (= teeth = tooth coils).
    pole_pairs: p (23 pole pairs = 46 poles).
    r_stator: Rs (m), radius of the slotted stator surface (outer surface of the inner stator).
    r_rotor: Rr (m), radius of the rotor back-iron = outer surface of the magnets, Rs + δ0 + Tm.
    mu_r: relative recoil permeability of the magnets (1).
    remanence: Br (T), magnet remanence.
    parallel_branches: a, parallel paths per phase (1).
    magnet_arc_ratio: αp, magnet arc to pole pitch (1).
    turns_per_coil: Ns, turns of each tooth coil.
    slot_opening: b0 (m), slot opening width at the stator surface.
    magnet_thickness: Tm (m), radial thickness of the magnets.
    axial_length: L (m), active axial length.
    air_gap: δ0 (m), mechanical air gap between stator surface and magnets.
    """

    slots: int = 51
    pole_pairs: int = 23
    r_stator: float = 0.1
    r_rotor: float = 0.1033
    mu_r: float = 1.1
    remanence: float = 1.044
    parallel_branches: int = 1
    magnet_arc_ratio: float = 1.0
    turns_per_coil: int = 8
    slot_opening: float = 0.00214
    magnet_thickness: float = 0.0025
    axial_length: float = 0.06
    air_gap: float = 0.0008

    def __post_init__(self):
        check_fields(self, GEOMETRY_RULES)
        if self.slots % 3:
            raise ValueError(f"slots must be a multiple of 3 for a three-phase winding, got {self.slots}")
        if 2 * self.pole_pairs == self.slots:
            raise ValueError("a tooth-coil winding needs 2·pole_pairs != slots (zero pitch factor)")
        if self.magnet_arc_ratio > 1:
            raise ValueError(f"magnet_arc_ratio must be in (0, 1], got {self.magnet_arc_ratio}")
        if self.mu_r < 1:
            raise ValueError(f"mu_r must be at least 1 (recoil permeability), got {self.mu_r}")
        if self.slot_opening >= self.r_stator * 2 * math.pi / self.slots:
            raise ValueError(
                f"slot_opening {self.slot_opening} m must be smaller than the slot pitch "
                f"{self.r_stator * 2 * math.pi / self.slots:.6g} m"
            )
        expected = self.r_stator + self.air_gap + self.magnet_thickness
        if not math.isclose(self.r_rotor, expected, rel_tol=1e-9, abs_tol=1e-12):
            raise ValueError(
                f"r_rotor must equal r_stator + air_gap + magnet_thickness = {expected!r} m "
                f"(outer-rotor motor, Rr is the magnet outer surface), got {self.r_rotor!r} m"
            )
        branches = math.gcd(self.slots, self.pole_pairs)
        if branches % self.parallel_branches:
            raise ValueError(
                f"parallel_branches={self.parallel_branches} needs a machine periodicity that it "
                f"divides; gcd(slots, pole_pairs) = {branches}"
            )

    @property
    def r_magnet(self) -> float:
        """Inner radius of the magnets Rs + δ0 (m): the air gap is r_stator..r_magnet."""
        return self.r_stator + self.air_gap

    @property
    def delta_ne(self) -> float:
        """Effective (magnetic) air gap δne = δ0 + Tm/μr (m), paper eq. 5."""
        return self.air_gap + self.magnet_thickness / self.mu_r

    @property
    def slot_pitch(self) -> float:
        """Slot pitch 2π/Qs (rad), also the tooth-coil pitch."""
        return 2 * math.pi / self.slots

    @property
    def slot_angle(self) -> float:
        """Slot-opening angle α_b = b0/Rs (rad), Table A1."""
        return self.slot_opening / self.r_stator


@dataclass(frozen=True, eq=False)
class Winding:
    """Tooth-coil winding layout from the star of slots.

    phase: (Qs,) phase index 0, 1, 2 (a, b, c) of the coil around tooth j.
    sign: (Qs,) +1/−1, coil orientation within its phase.
    tooth_angle: (Qs,) centre angle α_j of tooth j (rad).
    turns: (3, Qs) signed effective turns per tooth per phase: Ns·sign/a where the coil belongs to
        the phase, else 0 (flux linkage ψ_ph = Σ_j turns[ph, j]·Φ_j with Φ_j the inward flux of
        tooth j; the MMF of tooth j is Σ_ph turns[ph, j]·i_ph).
    """

    geometry: MotorGeometry
    phase: np.ndarray
    sign: np.ndarray
    tooth_angle: np.ndarray
    turns: np.ndarray

    @property
    def slot_angle(self) -> np.ndarray:
        """(Qs,) centre angle of slot j, between teeth j and j+1 (rad)."""
        return self.tooth_angle + self.geometry.slot_pitch / 2

    @property
    def slot_turns(self) -> np.ndarray:
        """(3, Qs) signed axial conductor turns per slot per unit phase current.

        A positive coil current enters the slot before its tooth (+) and returns in the slot after
        it (−); with the stator surface current sheet this drives inward flux through the tooth.
        """
        return np.roll(self.turns, -1, axis=1) - self.turns

    @property
    def phasors(self) -> np.ndarray:
        """(3,) complex working-harmonic phasors S_ph = Σ_j turns[ph, j]·exp(j·p·α_j) (turns)."""
        return self.turns @ np.exp(1j * self.geometry.pole_pairs * self.tooth_angle)

    @property
    def phase_axis(self) -> np.ndarray:
        """(3,) mechanical angle of each phase's magnetic axis nearest to α = 0 (rad)."""
        p = self.geometry.pole_pairs
        return np.angle(self.phasors) / p

    @property
    def series_turns(self) -> float:
        """Effective series turns per phase (Qs/3)·Ns/a."""
        g = self.geometry
        return g.slots / 3 * g.turns_per_coil / g.parallel_branches

    @property
    def distribution_factor(self) -> float:
        """Fundamental distribution factor |S_a| / series turns, from the layout."""
        return float(abs(self.phasors[0]) / self.series_turns)

    @property
    def pitch_factor(self) -> float:
        """Fundamental pitch factor of one tooth coil, |e^{jpτ/2} − e^{−jpτ/2}|/2 (τ = 2π/Qs)."""
        g = self.geometry
        half = g.pole_pairs * g.slot_pitch / 2
        return abs(cmath.exp(1j * half) - cmath.exp(-1j * half)) / 2

    @property
    def winding_factor(self) -> float:
        """Fundamental winding factor k_w = k_d·k_p (≈ 0.944 for 51 slots / 23 pole pairs)."""
        return self.distribution_factor * self.pitch_factor


@functools.lru_cache(maxsize=16)
def _winding(geometry: MotorGeometry) -> Winding:
    qs, p = geometry.slots, geometry.pole_pairs
    j = np.arange(qs)
    tooth_angle = j * geometry.slot_pitch
    # Coil phasor direction in units of π/Qs: tooth j sits at 2π·p·j/Qs electrical; reversing the
    # coil adds π. Work in exact integers (multiples of π/Qs) to keep belt edges unambiguous.
    twice = 2 * qs  # number of π/Qs steps in a full turn
    direction = (2 * p * j) % twice
    belt_half = twice / 12  # 30° in π/Qs steps
    centres = (0.0, twice / 3, -twice / 3)  # phase axes a, b, c: 0, +120°, −120° electrical
    phase = np.full(qs, -1)
    sign = np.zeros(qs, dtype=int)
    for jj in range(qs):
        for s, d in ((1, direction[jj]), (-1, (direction[jj] + qs) % twice)):
            for ph, centre in enumerate(centres):
                offset = (d - centre + twice / 2) % twice - twice / 2  # in [−half turn, +half turn)
                if -belt_half <= offset < belt_half and phase[jj] < 0:
                    phase[jj], sign[jj] = ph, s
    counts = np.bincount(phase[phase >= 0], minlength=3)
    if np.any(phase < 0) or np.any(counts != qs // 3):
        raise ValueError(
            f"{qs} slots / {p} pole pairs give no balanced three-phase tooth-coil winding "
            f"(coils per phase {counts.tolist()})"
        )
    turns = np.zeros((3, qs))
    turns[phase, j] = sign * geometry.turns_per_coil / geometry.parallel_branches
    for a in (phase, sign, tooth_angle, turns):
        a.setflags(write=False)
    return Winding(geometry, phase, sign, tooth_angle, turns)


def winding(geometry: MotorGeometry | None = None) -> Winding:
    """The tooth-coil winding of ``geometry`` (default: Table A1), from the star of slots."""
    return _winding(geometry or MotorGeometry())


def armature_field_angle(i_a: float, i_b: float, i_c: float, geometry: MotorGeometry | None = None) -> float:
    """Mechanical angle (rad) of the working-harmonic (p-th) armature field of the phase currents.

    The angle of a crest of inward flux (the direction of a phase's own flux), in (−π/p, π/p]
    around phase a's axis: i_a > 0 with i_b = i_c = −i_a/2 gives phase a's axis (0 for Table A1);
    p times the result is the electrical angle of the current space vector, so a positive
    sequence at theta_e gives theta_e/p and turns with the rotor. Computed from the winding's
    working-harmonic phasors, not from a Park transform. NaN for zero MMF.
    """
    w = winding(geometry)
    p = w.geometry.pole_pairs
    mmf = i_a * w.phasors[0] + i_b * w.phasors[1] + i_c * w.phasors[2]
    if abs(mmf) == 0.0:
        return math.nan
    electrical = cmath.phase(mmf / w.phasors[0])  # relative to phase a's axis, in (−π, π]
    return float(w.phase_axis[0] + electrical / p)


_SHIFT = 2 * math.pi / 3


@kernel
def phase_currents_1(i_d, i_q, theta_e):
    """Phase currents (i_a, i_b, i_c) (A) of dq currents (A) at theta_e (rad), scalars: the inverse
    of the amplitude-invariant Park transform of docs/conventions.md."""
    return (
        i_d * math.cos(theta_e - 0.0) - i_q * math.sin(theta_e - 0.0),
        i_d * math.cos(theta_e - _SHIFT) - i_q * math.sin(theta_e - _SHIFT),
        i_d * math.cos(theta_e - -_SHIFT) - i_q * math.sin(theta_e - -_SHIFT),
    )


def phase_currents(i_d, i_q, theta_e):
    """Phase currents (i_a, i_b, i_c) (A) of dq currents at theta_e (rad): :func:`phase_currents_1`,
    elementwise for numpy arrays (which broadcast)."""
    if isinstance(theta_e, float | int) and isinstance(i_d, float | int) and isinstance(i_q, float | int):
        return phase_currents_1(float(i_d), float(i_q), float(theta_e))
    return elementwise(phase_currents_1, 3, i_d, i_q, theta_e)
