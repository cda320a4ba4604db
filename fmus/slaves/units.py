"""SI units used by the iwm-cosim FMUs, with their base-unit exponents (FMI ``BaseUnit``) and the
display units an FMI 3.0 FMU declares for them (``DisplayUnit``)."""

import math

__all__ = ["DISPLAY_UNITS", "UNITS", "base_unit_exponents"]

# name: (kg, m, s, A, K, mol, cd, rad)
UNITS: dict[str, tuple[int, ...]] = {
    "1": (0, 0, 0, 0, 0, 0, 0, 0),
    "s": (0, 0, 1, 0, 0, 0, 0, 0),
    "Hz": (0, 0, -1, 0, 0, 0, 0, 0),
    "m": (0, 1, 0, 0, 0, 0, 0, 0),
    "m2": (0, 2, 0, 0, 0, 0, 0, 0),
    "m3": (0, 3, 0, 0, 0, 0, 0, 0),
    "1/m": (0, -1, 0, 0, 0, 0, 0, 0),
    "m/s": (0, 1, -1, 0, 0, 0, 0, 0),
    "m/s2": (0, 1, -2, 0, 0, 0, 0, 0),
    "rad": (0, 0, 0, 0, 0, 0, 0, 1),
    "rad/s": (0, 0, -1, 0, 0, 0, 0, 1),
    "rad/s2": (0, 0, -2, 0, 0, 0, 0, 1),
    "kg": (1, 0, 0, 0, 0, 0, 0, 0),
    "kg.m2": (1, 2, 0, 0, 0, 0, 0, 0),
    "kg/m3": (1, -3, 0, 0, 0, 0, 0, 0),
    "N": (1, 1, -2, 0, 0, 0, 0, 0),
    "N/m": (1, 0, -2, 0, 0, 0, 0, 0),
    "N/m2": (1, -1, -2, 0, 0, 0, 0, 0),
    "N/m3": (1, -2, -2, 0, 0, 0, 0, 0),
    "N.s/m": (1, 0, -1, 0, 0, 0, 0, 0),
    "N.s2/m2": (1, -1, 0, 0, 0, 0, 0, 0),
    "N/rad": (1, 1, -2, 0, 0, 0, 0, -1),
    "N.m": (1, 2, -2, 0, 0, 0, 0, 0),
    "N.m.s/rad": (1, 2, -1, 0, 0, 0, 0, -1),
    "W": (1, 2, -3, 0, 0, 0, 0, 0),
    "A": (0, 0, 0, 1, 0, 0, 0, 0),
    "V": (1, 2, -3, -1, 0, 0, 0, 0),
    "V.s/A": (1, 2, -2, -2, 0, 0, 0, 0),
    "A/(V.s)": (-1, -2, 2, 2, 0, 0, 0, 0),
    "A/V": (-1, -2, 3, 2, 0, 0, 0, 0),
    "Ohm": (1, 2, -3, -2, 0, 0, 0, 0),
    "H": (1, 2, -2, -2, 0, 0, 0, 0),
    "Wb": (1, 2, -2, -1, 0, 0, 0, 0),
    "T": (1, 0, -2, -1, 0, 0, 0, 0),
    "H/m": (1, 1, -2, -2, 0, 0, 0, 0),
    "N/A": (1, 1, -2, -1, 0, 0, 0, 0),
    "N.m/A": (1, 2, -2, -1, 0, 0, 0, 0),
    "m/(s.rad)": (0, 1, -1, 0, 0, 0, 0, -1),
    "1/rad": (0, 0, 0, 0, 0, 0, 0, -1),
    "N.m/rad": (1, 2, -2, 0, 0, 0, 0, -1),
    "N/(m.s)": (1, 0, -3, 0, 0, 0, 0, 0),
    "N.m/(rad.s)": (1, 2, -3, 0, 0, 0, 0, -1),
}

# unit: ((display unit, factor, offset), ...), display value = factor * value + offset: what an
# engineer reads these quantities in (speeds in km/h, angles in degrees, eccentricity in mm)
DISPLAY_UNITS: dict[str, tuple[tuple[str, float, float], ...]] = {
    "m": (("mm", 1e3, 0.0), ("um", 1e6, 0.0)),
    "m/s": (("km/h", 3.6, 0.0),),
    "m/s2": (("g", 1 / 9.80665, 0.0),),
    "rad": (("deg", 180 / math.pi, 0.0),),
    "rad/s": (("rpm", 30 / math.pi, 0.0), ("deg/s", 180 / math.pi, 0.0)),
    "N": (("kN", 1e-3, 0.0),),
    "N/m": (("N/mm", 1e-3, 0.0),),
    "W": (("kW", 1e-3, 0.0),),
}

_NAMES = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def base_unit_exponents(unit: str) -> dict[str, int]:
    """Exponents of the SI base units of ``unit``, keyed by FMI ``BaseUnit`` attribute name."""
    return dict(zip(_NAMES, UNITS[unit], strict=True))
