"""FMU ``VehicleRoad``: the 18-DOF vehicle on an ISO 8608 road, driven through a scenario.

A thin mapping of FMI variables to :class:`fmus.models.vehicle.Vehicle`; the physics and its
documentation live there (docs/model.md). The UEF enters with the interface-Jacobian coupling
of docs/design.md §5: over a macro step the stator force is ``f_k + k_k*(ecc(t) - ecc_k)``,
``ecc_k`` the vehicle's eccentricity at the step's start, ``f_k`` and ``k_k`` the UEF's force and
stiffness there. With ``uef_linearisation = 1`` they are re-expanded from the eccentricity the
UEF was evaluated at (``ecc_uef_<c>``) by its cubic Taylor series (``f_uef``, ``k1_uef``,
``k2_uef``, ``k3_uef``): right in any master. With 0 ``f_uef``/``k_uef`` are taken as they are,
right only when the master evaluated the UEF at ``ecc_k`` (Gauss-Seidel). A plain zero-order
hold: ``k_uef = 0`` with 0, ``k1_uef = k2_uef = k3_uef = 0`` with 1. Only ``az`` and ``rcf``
depend directly on inputs (``f_act_*``, through the body's acceleration); every other output is a
function of the state.
"""

from __future__ import annotations

import numpy as np

from ..models.road import RoadSpec, road_to_parameters
from ..models.scenario import PAPER_SCENARIOS, scenario_to_parameters
from ..models.tyre import MagicFormula
from ..models.vehicle import (
    OUTPUT_NAMES,
    TRACK_SPACING_OF_THE_VEHICLE,
    VEHICLE_PARAMETERS,
    VERTICAL_PARAMETERS,
    LinearUef,
    Vehicle,
    VehicleParams,
    vehicle_from_parameters,
)
from ..models.vertical import CORNERS, VerticalParams
from .base import IwmSlave

__all__ = ["VehicleRoad"]

DEFAULT_SCENARIO = "const_20"

_VP, _MF, _VEH = VerticalParams(), MagicFormula(), VehicleParams()

# parameter -> (unit, description, default)
VERTICAL: dict[str, tuple[str, str, float]] = {
    "m_c": ("kg", "Sprung mass (Table A3)", _VP.m_c),
    "m_s": ("kg", "Motor stator mass per corner, carried by the suspension (Table A3)", float(_VP.m_s[0])),
    "m_r": (
        "kg",
        "Motor rotor mass per corner, with hub and wheel, on the tyre (Table A3)",
        float(_VP.m_r[0]),
    ),
    "I_x": ("kg.m2", "Body roll moment of inertia about the roll axis (Table A3)", _VP.I_x),
    "I_y": ("kg.m2", "Body pitch moment of inertia about the pitch axis (Table A3)", _VP.I_y),
    "I_z": ("kg.m2", "Vehicle yaw moment of inertia (Table A3)", _VP.I_z),
    "k_s_front": ("N/m", "Front suspension spring stiffness k_s1 = k_s2 (Table A3)", float(_VP.k_s[0])),
    "k_s_rear": ("N/m", "Rear suspension spring stiffness k_s3 = k_s4 (Table A3)", float(_VP.k_s[2])),
    "c_s_front": ("N.s/m", "Front suspension damping c_1 = c_2 (Table A3)", float(_VP.c_s[0])),
    "c_s_rear": ("N.s/m", "Rear suspension damping c_3 = c_4 (Table A3)", float(_VP.c_s[2])),
    "k_r": ("N/m", "Motor bearing stiffness between stator and rotor (Table A3)", float(_VP.k_r[0])),
    "k_t": ("N/m", "Tyre vertical stiffness (Table A3)", float(_VP.k_t[0])),
    "T_f": ("m", "Front track width (Table A3)", _VP.T_f),
    "T_r": ("m", "Rear track width (Table A3)", _VP.T_r),
    "a": ("m", "Distance from the centre of gravity to the front axle (Table A3)", _VP.a),
    "b": ("m", "Distance from the centre of gravity to the rear axle (Table A3)", _VP.b),
    "h_pc": ("m", "Height of the centre of gravity above the pitch axis (Table A3)", _VP.h_pc),
    "h_rc": ("m", "Height of the centre of gravity above the roll axis (Table A3)", _VP.h_rc),
    "h_c": ("m", "Height of the centre of gravity above the ground (Table A3)", _VP.h_c),
    "g": ("m/s2", "Gravitational acceleration", _VP.g),
}
TYRE: dict[str, tuple[str, str]] = {
    "fz0": ("N", "Magic Formula nominal load"),
    "mu_x": ("1", "Longitudinal peak friction coefficient at the nominal load"),
    "mu_y": ("1", "Lateral peak friction coefficient at the nominal load"),
    "mu_load": ("1", "Relative change of friction per unit relative load change (p_mu)"),
    "c_x": ("1", "Longitudinal shape factor C"),
    "c_y": ("1", "Lateral shape factor C"),
    "e_x": ("1", "Longitudinal curvature factor E"),
    "e_y": ("1", "Lateral curvature factor E"),
    "k_x": ("1", "Longitudinal slip stiffness per unit load, K_x/F_z"),
    "k_y1": ("1/rad", "Cornering stiffness scale (MF 5.2 pKy1)"),
    "k_y2": ("1", "Load of the cornering-stiffness peak in units of fz0 (MF 5.2 pKy2)"),
    "rolling_resistance": ("1", "Rolling resistance coefficient f_r (moment f_r*F_z*R on the wheel)"),
    "sigma_kappa": ("m", "Longitudinal relaxation length"),
    "sigma_alpha": ("m", "Lateral relaxation length"),
    "v_low": ("m/s", "Low-speed regularisation of the slip denominator"),
}
VEHICLE: dict[str, tuple[str, str]] = {
    "wheel_radius": ("m", "Wheel (effective rolling) radius"),
    "rotor_inertia": ("kg.m2", "Motor rotor moment of inertia (Table A2)"),
    "wheel_inertia": ("kg.m2", "Rim and tyre spin inertia, added to the rotor's"),
    "air_density": ("kg/m3", "Air density for the aerodynamic drag"),
    "drag_area": ("m2", "Drag coefficient times frontal area, Cd*A"),
    "gap": ("m", "Stator-rotor air gap delta_0: the contact engages at |ecc| >= gap"),
    "contact_stiffness": ("N/m", "Stator-rotor contact stiffness (engaged beyond the gap)"),
    "contact_damping": ("N.s/m", "Stator-rotor contact damping (engaged beyond the gap; never pulls)"),
    "h_max": ("s", "Largest internal RK4 step; a macro step h uses ceil(h/h_max) equal sub-steps"),
}
ROAD: dict[str, tuple[str | None, str, str]] = {
    "road_class": (None, "ISO 8608 road class as index 0..7 = A..H (used when road_gd_n0 = -1)", "Integer"),
    "road_gd_n0": ("m3", "ISO 8608 displacement PSD Gd(n0); -1 takes the class value, 0 a flat road", "Real"),
    "road_n0": ("1/m", "Reference spatial frequency n0 of the PSD (cycles/m)", "Real"),
    "road_waviness": ("1", "Waviness w of the PSD Gd(n0)*(n/n0)^-w", "Real"),
    "road_n_min": ("1/m", "Lowest generated spatial frequency (cycles/m)", "Real"),
    "road_n_max": ("1/m", "Highest generated spatial frequency (cycles/m)", "Real"),
    "road_length": ("m", "Road length; driving beyond it fails the step", "Real"),
    "road_seed": (None, "Seed of the random phases (same seed: same road)", "Integer"),
    "road_coherence_model": (
        None,
        "Left/right track coherence model: 0 independent, 1 constant road_coherence, "
        "2 isotropic surface (coherence falling with n*road_track_spacing; Kamash & Robson)",
        "Integer",
    ),
    "road_coherence": (
        "1",
        "Left/right coherence of road_coherence_model 1: 0 independent .. 1 identical",
        "Real",
    ),
    "road_track_spacing": (
        "m",
        "Distance of the two wheel paths (model 2); -1: the vehicle's (T_f + T_r)/2",
        "Real",
    ),
    "road_lead_in": ("m", "Length of the smooth fade-in after the flat start at s = 0", "Real"),
    "road_grid_step": ("m", "Interpolation grid step of the profile", "Real"),
}
SCENARIO: dict[str, tuple[str | None, str, str]] = {
    "scenario_kind": (None, "Driving scenario: 0 constant speed, 1 speed ramp, 2 fishhook steer", "Integer"),
    "v_start": ("m/s", "Initial reference speed (the vehicle starts in steady state at it)", "Real"),
    "v_end": ("m/s", "Final reference speed (= v_start unless ramp)", "Real"),
    "accel": ("m/s2", "Magnitude of the speed ramp's acceleration (ramp only)", "Real"),
    "hold_time": ("s", "Time at v_end after the ramp", "Real"),
    "pre_time": ("s", "Time at v_start before the ramp", "Real"),
    "steer_amplitude": (
        "rad",
        "Fishhook front-wheel steer amplitude (sign = first direction, + left)",
        "Real",
    ),
    "steer_rate": ("rad/s", "Fishhook front-wheel steer rate", "Real"),
    "steer_start": ("s", "Time the fishhook steer starts", "Real"),
    "steer_dwell": ("s", "Fishhook dwell at the first amplitude", "Real"),
    "steer_hold": ("s", "Fishhook hold at the counter-steer amplitude", "Real"),
    "duration": ("s", "Length of the scenario (references hold their last value after it)", "Real"),
}
CORNER_OUTPUTS: dict[str, tuple[str, str]] = {
    "ecc": ("m", "Motor eccentricity z_s - z_r about the pre-centred static equilibrium"),
    "omega": ("rad/s", "Wheel (= rotor) spin rate"),
    "susp_defl": ("m", "Suspension deflection z_b - z_s (positive extended)"),
    "tire_load": ("N", "Dynamic tyre load F_z - F_z,static (positive more load)"),
    "contact": ("1", "1 if the stator touched the rotor (|ecc| >= gap) during the last step or now, else 0"),
    "zs": ("m", "Stator vertical displacement from static equilibrium"),
    "vzs": ("m/s", "Stator vertical velocity"),
    "zr": ("m", "Rotor (unsprung) vertical displacement from static equilibrium"),
    "vzr": ("m/s", "Rotor vertical velocity"),
    "zg": ("m", "Road height under the wheel"),
}
SCALAR_OUTPUTS: dict[str, tuple[str, str, bool]] = {  # name: (unit, description, depends on f_act)
    "v_ref": ("m/s", "Reference speed of the scenario, for the drives", False),
    "vx": ("m/s", "Longitudinal speed of the vehicle frame", False),
    "vy": ("m/s", "Lateral speed of the vehicle frame", False),
    "az": ("m/s2", "Body vertical acceleration at the centre of gravity (gravity excluded)", True),
    "ax": ("m/s2", "Longitudinal acceleration of the vehicle's mass centre (external forces / mass)", False),
    "ay": ("m/s2", "Lateral acceleration of the vehicle's mass centre (external forces / mass)", False),
    "roll": ("rad", "Body roll angle (positive lifts the left side)", False),
    "pitch": ("rad", "Body pitch angle (positive nose down)", False),
    "roll_rate": ("rad/s", "Body roll rate", False),
    "pitch_rate": ("rad/s", "Body pitch rate", False),
    "yaw_rate": ("rad/s", "Yaw rate (positive turning left)", False),
    "sideslip": ("rad", "Vehicle sideslip angle atan2(vy, |vx|)", False),
    "rcf": ("1", "Rollover critical factor (paper eqs. 26-27): 0 at rest, 1 at inner-wheel lift", True),
    "zc": ("m", "Body heave at the centre of gravity from static equilibrium", False),
    "vzc": ("m/s", "Body heave velocity", False),
    "steer": ("rad", "Front-wheel steer angle of the scenario (positive left)", False),
    "distance": (
        "m",
        "Distance travelled along the vehicle's x axis (road position of the front axle)",
        False,
    ),
}
INPUTS: dict[str, tuple[str, str]] = {
    "torque": ("N.m", "Drive torque on the wheel (positive drives forward)"),
    "f_uef": ("N", "UEF on the stator at the step start (positive up; opposite on the rotor)"),
    "k_uef": ("N/m", "UEF stiffness dF/d ecc applied over the step (0: zero-order hold)"),
    "k1_uef": ("N/m", "dF/d ecc of the UEF characteristic at ecc_uef (its dforce_de; mode 1)"),
    "k2_uef": ("N/m2", "d2F/d ecc2 of the UEF characteristic at ecc_uef (its d2force_de2; mode 1)"),
    "k3_uef": ("N/m3", "d3F/d ecc3 of the UEF characteristic at ecc_uef (its d3force_de3; mode 1)"),
    "ecc_uef": (
        "m",
        "Eccentricity at which f_uef and its derivatives were evaluated (the UEF's ecc_eval; used "
        "when uef_linearisation = 1)",
    ),
    "f_act": ("N", "Active suspension force (positive pushes the body up, the stator down)"),
}


#: uef_linearisation: what the UEF law is linearised about
LINEARISE_OWN, LINEARISE_INPUT = 0, 1
LINEARISATION_TEXT = (
    "Where the UEF inputs were evaluated: 0 at the vehicle's eccentricity at the step's start (so "
    "exact only in a Gauss-Seidel master), 1 at the ecc_uef_<c> inputs, re-expanded from there to "
    "the step's start with k1_uef..k3_uef (any master; a corner whose ecc_uef_<c> the host never set "
    "is taken as with 0, with a warning; a k1_uef_<c> never set is taken as k_uef_<c>)"
)


if (tuple(VERTICAL), tuple(VEHICLE)) != (VERTICAL_PARAMETERS, VEHICLE_PARAMETERS):
    raise ImportError("VehicleRoad's parameter tables disagree with fmus.models.vehicle's names")
_OUTPUTS = tuple(f"{b}_{c}" for b in CORNER_OUTPUTS for c in CORNERS) + tuple(SCALAR_OUTPUTS)
_CORNER_NAMES = {base: tuple(f"{base}_{c}" for c in CORNERS) for base in INPUTS}
if _OUTPUTS != OUTPUT_NAMES:
    raise ImportError("VehicleRoad's outputs disagree with fmus.models.vehicle.OUTPUT_NAMES")


class VehicleRoad(IwmSlave):
    """FMI 2.0 co-simulation slave of the vehicle, road and driving scenario."""

    model_name = "VehicleRoad"
    model_description = (
        "18-DOF in-wheel-motor vehicle (Meng et al. 2025, Table A3) with Magic Formula tyres, "
        "stator-rotor bearing, UEF input with interface-Jacobian coupling, ISO 8608 road and scenario"
    )
    default_stop = 10.0
    default_step = 1e-3

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, (unit, text, default) in VERTICAL.items():
            self.declare(name, "parameter", unit, text, start=float(default))
        for name, (unit, text) in TYRE.items():
            self.declare(f"tyre_{name}", "parameter", unit, f"Tyre: {text}", start=float(getattr(_MF, name)))
        for name, (unit, text) in VEHICLE.items():
            self.declare(name, "parameter", unit, text, start=float(getattr(_VEH, name)))
        scenario = PAPER_SCENARIOS[DEFAULT_SCENARIO]

        starts = road_to_parameters(RoadSpec()) | scenario_to_parameters(scenario)
        starts["road_track_spacing"] = TRACK_SPACING_OF_THE_VEHICLE
        for name, (unit, text, kind) in (ROAD | SCENARIO).items():
            start = int(starts[name]) if kind == "Integer" else float(starts[name])
            self.declare(name, "parameter", unit, text, start=start, kind=kind)
        self.declare(
            "uef_linearisation", "parameter", None, LINEARISATION_TEXT, start=LINEARISE_OWN, kind="Integer"
        )
        for base, (unit, text) in INPUTS.items():
            for c in CORNERS:
                self.declare(f"{base}_{c}", "input", unit, f"{text}, corner {c}", start=0.0)
        f_act = [f"f_act_{c}" for c in CORNERS]
        for base, (unit, text) in CORNER_OUTPUTS.items():
            for c in CORNERS:
                self.declare(f"{base}_{c}", "output", unit, f"{text}, corner {c}", depends=[])
        for name, (unit, text, feed) in SCALAR_OUTPUTS.items():
            self.declare(name, "output", unit, text, depends=f_act if feed else [])

    # -- model ------------------------------------------------------------------------------------
    def build_model(self) -> Vehicle:
        if self.uef_linearisation not in (LINEARISE_OWN, LINEARISE_INPUT):
            raise ValueError(f"uef_linearisation must be 0 or 1, got {self.uef_linearisation!r}")
        names = [*VERTICAL, *(f"tyre_{n}" for n in TYRE), *VEHICLE, *ROAD, *SCENARIO]
        return vehicle_from_parameters({n: getattr(self, n) for n in names})

    def _inputs(self, base: str) -> np.ndarray:
        return self.real_view(_CORNER_NAMES[base]).copy()

    def _uef_law(self) -> LinearUef:
        """The UEF law over this step (``uef_linearisation``, docs/design.md §5)."""
        model = self.model
        own = model.ecc()
        f, k = self._inputs("f_uef"), self._inputs("k_uef")
        if self.uef_linearisation == LINEARISE_OWN:
            return LinearUef(f, k, own)
        k1 = self._inputs("k1_uef")
        for i, name in enumerate(_CORNER_NAMES["k1_uef"]):
            if not self.input_was_set(name):
                k1[i] = k[i]  # the same inside the air gap
        law = LinearUef.reexpanded(
            own,
            f,
            k1,
            self._inputs("k2_uef"),
            self._inputs("k3_uef"),
            self._inputs("ecc_uef"),
            model.params.gap,
        )
        wired = np.array([self.input_was_set(n) for n in _CORNER_NAMES["ecc_uef"]])
        if wired.all():
            return law
        for name in np.array(_CORNER_NAMES["ecc_uef"])[~wired]:
            self.warn_once(
                name,
                f"{self.instance_name}: uef_linearisation = 1 but input {name} was never set: "
                "taking f_uef and k_uef there as evaluated at the vehicle's eccentricity at the "
                "step's start (exact only in a Gauss-Seidel master); connect it to the UEF's ecc_eval",
            )
        return LinearUef(np.where(wired, law.f0, f), np.where(wired, law.k, k), own)

    def update_outputs(self):
        model = self.model_for_outputs()
        if model is None:
            return
        model.outputs_into(self.real_view(OUTPUT_NAMES), self._inputs("f_act"))

    def step(self, current_time, step_size):
        law = self._uef_law()
        self.model.advance(current_time, step_size, self._inputs("torque"), self._inputs("f_act"), law)
