"""Parameters of the 18-DOF vehicle (:class:`VehicleParams`) and the VehicleRoad FMU's parameter table.

:data:`VEHICLE_ROAD_PARAMETERS` is the one table of the ``VehicleRoad`` FMU: the vertical model
(Table A3, :class:`~fmus.models.vertical.VerticalParams`; ``k_s_front`` etc. for the axle pairs),
the tyre (``tyre_<field>``, :class:`~fmus.models.tyre.MagicFormula`), the rest of
:class:`VehicleParams`, the road's (:data:`~fmus.models.road.ROAD_PARAMETERS`) and the scenario's
(:data:`~fmus.models.scenario.SCENARIO_PARAMETERS`), and the slave's ``uef_linearisation``. The
slave declares its FMI parameters from it; :func:`fmus.models.vehicle.vehicle_from_parameters`
builds the vehicle from it.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .params import NON_NEGATIVE, POSITIVE, Bounds, Param, Rule, check_fields, table
from .road import ROAD_PARAMETERS
from .scenario import SCENARIO_PARAMETERS
from .tyre import MF_RULES, MagicFormula
from .vertical import VERTICAL_RULES, VerticalParams

__all__ = [
    "H_MAX_MIN",
    "LINEARISE_INPUT",
    "LINEARISE_OWN",
    "TRACK_SPACING_OF_THE_VEHICLE",
    "VEHICLE_FIELDS",
    "VEHICLE_PARAMETERS",
    "VEHICLE_ROAD_PARAMETERS",
    "VERTICAL_PARAMETERS",
    "VehicleParams",
]

H_MAX_MIN = 1e-6  # s: the smallest internal step accepted (a 1 ms macro step is then 1000 sub-steps)

_VEHICLE_RULES = {
    "wheel_radius": Rule(POSITIVE), "rotor_inertia": Rule(NON_NEGATIVE), "wheel_inertia": Rule(POSITIVE),
    "air_density": Rule(POSITIVE), "drag_area": Rule(NON_NEGATIVE), "gap": Rule(POSITIVE),
    "contact_stiffness": Rule(POSITIVE), "contact_damping": Rule(NON_NEGATIVE), "h_max": Rule(POSITIVE),
}  # fmt: skip


@dataclass(frozen=True, eq=False)
class VehicleParams:
    """Parameters of :class:`Vehicle` (SI units; values and sources in
    docs/parameters.md).

    vertical: Table A3 (:class:`VerticalParams`). tyre: :class:`MagicFormula`.
    wheel_radius: m. rotor_inertia: kg m^2 (Table A2). wheel_inertia: kg m^2, rim and tyre spin
    inertia added to the rotor's. air_density: kg/m^3. drag_area: Cd*A, m^2.
    gap: m, stator-rotor air gap δ0 where the contact engages. contact_stiffness: N/m.
    contact_damping: N s/m. h_max: s, largest internal RK4 step.
    """

    vertical: VerticalParams = field(default_factory=VerticalParams)
    tyre: MagicFormula = field(default_factory=MagicFormula)
    wheel_radius: float = 0.3
    rotor_inertia: float = 0.02
    wheel_inertia: float = 0.8
    air_density: float = 1.206
    drag_area: float = 0.64
    gap: float = 0.8e-3
    contact_stiffness: float = 1.5e8
    contact_damping: float = 1.5e4
    h_max: float = 2.5e-4

    def __post_init__(self):
        if not isinstance(self.vertical, VerticalParams):
            raise TypeError(f"vertical must be a VerticalParams, got {type(self.vertical).__name__}")
        if not isinstance(self.tyre, MagicFormula):
            raise TypeError(f"tyre must be a MagicFormula, got {type(self.tyre).__name__}")
        check_fields(self, _VEHICLE_RULES)
        if not self.spin_inertia > 0:
            raise ValueError(f"rotor_inertia + wheel_inertia must be positive, got {self.spin_inertia!r}")
        if self.h_max > 1e-3:
            raise ValueError(
                f"h_max must be <= 1 ms to resolve the ~100 Hz stator-rotor mode, got {self.h_max!r}"
            )
        if self.h_max < H_MAX_MIN:  # 1000 sub-steps per 1 ms macro step already; 1e-9 never ends
            raise ValueError(f"h_max must be >= {H_MAX_MIN:g} s (RK4 sub-steps per step), got {self.h_max!r}")
        w = self.contact_frequency
        if w * self.h_max > 2.0:
            v = self.vertical
            m_eff = float(np.min(v.m_s * v.m_r / (v.m_s + v.m_r)))
            raise ValueError(
                f"the engaged stator-rotor contact is too fast for h_max={self.h_max!r} s: "
                f"sqrt((contact_stiffness + k_r)/m_eff) * h_max = {w * self.h_max:.3g} > 2 (RK4 is "
                f"stable to 2.8) with contact_stiffness={self.contact_stiffness:g} N/m, "
                f"k_r={float(np.max(v.k_r)):g} N/m, m_eff={m_eff:g} kg (stator and rotor masses m_s, m_r); "
                "lower the stiffnesses or h_max, or raise the masses"
            )

    @property
    def spin_inertia(self) -> float:
        """Wheel spin inertia I_w = rotor + wheel and tyre, kg m^2."""
        return self.rotor_inertia + self.wheel_inertia

    @property
    def contact_frequency(self) -> float:
        """rad/s, stator-rotor frequency with the contact engaged (stiffest corner)."""
        v = self.vertical
        m_eff = v.m_s * v.m_r / (v.m_s + v.m_r)
        return float(np.max(np.sqrt((self.contact_stiffness + v.k_r) / m_eff)))


# -- the VehicleRoad FMU's parameters ------------------------------------------------------------
_VP, _MF, _VEH = VerticalParams(), MagicFormula(), VehicleParams()


def _real(name: str, path: str, unit: str, text: str, default) -> Param:
    """A Real parameter setting ``path``, its range that of the field's rule."""
    group, _, rest = path.rpartition(".")
    rules = {"vertical": VERTICAL_RULES, "tyre": MF_RULES, "": _VEHICLE_RULES}[group]
    return Param(name, path, "Real", unit, text, float(default), rules[rest.partition("[")[0]].bounds)


_VERTICAL = (
    _real("m_c", "vertical.m_c", "kg", "Sprung mass (Table A3)", _VP.m_c),
    _real(
        "m_s",
        "vertical.m_s",
        "kg",
        "Motor stator mass per corner, carried by the suspension (Table A3)",
        _VP.m_s[0],
    ),
    _real(
        "m_r",
        "vertical.m_r",
        "kg",
        "Motor rotor mass per corner, with hub and wheel, on the tyre (Table A3)",
        _VP.m_r[0],
    ),
    _real(
        "I_x",
        "vertical.I_x",
        "kg.m2",
        "Body roll moment of inertia about the roll axis (Table A3)",
        _VP.I_x,
    ),
    _real(
        "I_y",
        "vertical.I_y",
        "kg.m2",
        "Body pitch moment of inertia about the pitch axis (Table A3)",
        _VP.I_y,
    ),
    _real("I_z", "vertical.I_z", "kg.m2", "Vehicle yaw moment of inertia (Table A3)", _VP.I_z),
    _real(
        "k_s_front",
        "vertical.k_s[fl,fr]",
        "N/m",
        "Front suspension spring stiffness k_s1 = k_s2 (Table A3)",
        _VP.k_s[0],
    ),
    _real(
        "k_s_rear",
        "vertical.k_s[rl,rr]",
        "N/m",
        "Rear suspension spring stiffness k_s3 = k_s4 (Table A3)",
        _VP.k_s[2],
    ),
    _real(
        "c_s_front",
        "vertical.c_s[fl,fr]",
        "N.s/m",
        "Front suspension damping c_1 = c_2 (Table A3)",
        _VP.c_s[0],
    ),
    _real(
        "c_s_rear",
        "vertical.c_s[rl,rr]",
        "N.s/m",
        "Rear suspension damping c_3 = c_4 (Table A3)",
        _VP.c_s[2],
    ),
    _real(
        "k_r",
        "vertical.k_r",
        "N/m",
        "Motor bearing stiffness between stator and rotor (Table A3)",
        _VP.k_r[0],
    ),
    _real("k_t", "vertical.k_t", "N/m", "Tyre vertical stiffness (Table A3)", _VP.k_t[0]),
    _real("T_f", "vertical.T_f", "m", "Front track width (Table A3)", _VP.T_f),
    _real("T_r", "vertical.T_r", "m", "Rear track width (Table A3)", _VP.T_r),
    _real(
        "a",
        "vertical.a",
        "m",
        "Distance from the centre of gravity to the front axle (Table A3)",
        _VP.a,
    ),
    _real(
        "b",
        "vertical.b",
        "m",
        "Distance from the centre of gravity to the rear axle (Table A3)",
        _VP.b,
    ),
    _real(
        "h_pc",
        "vertical.h_pc",
        "m",
        "Height of the centre of gravity above the pitch axis (Table A3)",
        _VP.h_pc,
    ),
    _real(
        "h_rc",
        "vertical.h_rc",
        "m",
        "Height of the centre of gravity above the roll axis (Table A3)",
        _VP.h_rc,
    ),
    _real(
        "h_c",
        "vertical.h_c",
        "m",
        "Height of the centre of gravity above the ground (Table A3)",
        _VP.h_c,
    ),
    _real("g", "vertical.g", "m/s2", "Gravitational acceleration", _VP.g),
)
_TYRE = tuple(
    _real(f"tyre_{name}", f"tyre.{name}", unit, f"Tyre: {text}", getattr(_MF, name))
    for name, unit, text in (
        ("fz0", "N", "Magic Formula nominal load"),
        ("mu_x", "1", "Longitudinal peak friction coefficient at the nominal load"),
        ("mu_y", "1", "Lateral peak friction coefficient at the nominal load"),
        ("mu_load", "1", "Relative change of friction per unit relative load change (p_mu)"),
        ("c_x", "1", "Longitudinal shape factor C"),
        ("c_y", "1", "Lateral shape factor C"),
        ("e_x", "1", "Longitudinal curvature factor E"),
        ("e_y", "1", "Lateral curvature factor E"),
        ("k_x", "1", "Longitudinal slip stiffness per unit load, K_x/F_z"),
        ("k_y1", "1/rad", "Cornering stiffness scale (MF 5.2 pKy1)"),
        ("k_y2", "1", "Load of the cornering-stiffness peak in units of fz0 (MF 5.2 pKy2)"),
        ("rolling_resistance", "1", "Rolling resistance coefficient f_r (moment f_r*F_z*R on the wheel)"),
        ("sigma_kappa", "m", "Longitudinal relaxation length"),
        ("sigma_alpha", "m", "Lateral relaxation length"),
        ("v_low", "m/s", "Low-speed regularisation of the slip denominator"),
    )
)
_VEHICLE = tuple(
    _real(name, name, unit, text, getattr(_VEH, name))
    for name, unit, text in (
        ("wheel_radius", "m", "Wheel (effective rolling) radius"),
        ("rotor_inertia", "kg.m2", "Motor rotor moment of inertia (Table A2)"),
        ("wheel_inertia", "kg.m2", "Rim and tyre spin inertia, added to the rotor's"),
        ("air_density", "kg/m3", "Air density for the aerodynamic drag"),
        ("drag_area", "m2", "Drag coefficient times frontal area, Cd*A"),
        ("gap", "m", "Stator-rotor air gap delta_0: the contact engages at |ecc| >= gap"),
        ("contact_stiffness", "N/m", "Stator-rotor contact stiffness (engaged beyond the gap)"),
        ("contact_damping", "N.s/m", "Stator-rotor contact damping (engaged beyond the gap; never pulls)"),
        ("h_max", "s", "Largest internal RK4 step; a macro step h uses ceil(h/h_max) equal sub-steps"),
    )
)
#: The fields of :class:`VehicleParams` the FMU sets (those of ``vertical`` and ``tyre`` apart).
VEHICLE_FIELDS = table(*_VERTICAL, *_TYRE, *_VEHICLE)

#: ``road_track_spacing`` value meaning "the wheel paths are the vehicle's: (T_f + T_r)/2".
TRACK_SPACING_OF_THE_VEHICLE = -1.0


def _road(p: Param) -> Param:
    """A road parameter in the vehicle's table: the track spacing defaults to the vehicle's."""
    p = replace(p, field=f"road.{p.field}")
    if p.name != "road_track_spacing":
        return p
    text = f"{p.description}; -1: the vehicle's (T_f + T_r)/2"
    return replace(p, description=text, default=TRACK_SPACING_OF_THE_VEHICLE, range=None)


#: uef_linearisation: what the UEF law is linearised about (read by the slave, not the model)
LINEARISE_OWN, LINEARISE_INPUT = 0, 1
_LINEARISATION = Param(
    "uef_linearisation",
    None,
    "Integer",
    None,
    "Where the UEF inputs were evaluated: 0 at the vehicle's eccentricity at the step's start (so "
    "exact only in a Gauss-Seidel master), 1 at the ecc_uef_<c> inputs, re-expanded from there to "
    "the step's start with k1_uef..k3_uef (any master; a corner whose ecc_uef_<c> the host never set "
    "is taken as with 0, with a warning; a k1_uef_<c> never set is taken as k_uef_<c>)",
    LINEARISE_OWN,
    Bounds(LINEARISE_OWN, LINEARISE_INPUT),
)

#: The one parameter table of the VehicleRoad FMU, in declaration order.
VEHICLE_ROAD_PARAMETERS = table(
    *VEHICLE_FIELDS.values(),
    *(_road(p) for p in ROAD_PARAMETERS.values()),
    *(replace(p, field=f"scenario.{p.field}") for p in SCENARIO_PARAMETERS.values()),
    _LINEARISATION,
)
# the flat names of the vertical model and of the rest of VehicleParams (as before the table)
VERTICAL_PARAMETERS = tuple(p.name for p in _VERTICAL)
VEHICLE_PARAMETERS = tuple(p.name for p in _VEHICLE)
