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

from ..models.vehicle import OUTPUT_NAMES, LinearUef, Vehicle, vehicle_from_parameters
from ..models.vehicle_params import LINEARISE_INPUT, LINEARISE_OWN, VEHICLE_ROAD_PARAMETERS
from ..models.vertical import CORNERS
from .base import IwmSlave

__all__ = ["VehicleRoad"]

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
        self.declare_parameters(VEHICLE_ROAD_PARAMETERS)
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
        return vehicle_from_parameters(self.parameter_values(VEHICLE_ROAD_PARAMETERS))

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
