"""FMU ``PmsmUef``: analytical air-gap field and unbalanced electromagnetic force of one motor.

A thin mapping of FMI variables to :class:`fmus.models.uef.UefModel`; the physics and its
documentation live there (docs/model.md). Every output is an algebraic function of the inputs at
the communication point (direct feedthrough, declared per output); ``step`` holds no state.
"""

from __future__ import annotations

from ..models.uef import PMSM_UEF_PARAMETERS, uef_from_parameters
from .base import IwmSlave

__all__ = ["PmsmUef"]

OUTPUTS: dict[str, tuple[str, str, tuple[str, ...]]] = {
    "force": ("N", "Vertical UEF on the stator, positive up (along +ecc); opposite on the rotor", ()),
    "stiffness": ("N/m", "d force / d ecc at the current operating point (0 beyond the air gap)", ()),
    "dforce_de": (
        "N/m",
        "d force / d ecc of the characteristic at ecc_eval (= stiffness inside the air gap; "
        "one-sided at its edge)",
        (),
    ),
    "d2force_de2": ("N/m2", "d2 force / d ecc2 of the characteristic at ecc_eval", ()),
    "d3force_de3": ("N/m3", "d3 force / d ecc3 of the characteristic at ecc_eval", ()),
    "force_x": ("N", "Horizontal UEF on the stator, positive forward (+x)", ()),
    "eps": ("1", "Effective eccentricity ratio e/delta_ne of the clamped eccentricity", ("ecc",)),
    "clamped": ("1", "1 when |ecc| >= air_gap (force held at its value at the air gap), else 0", ("ecc",)),
    "ecc_eval": (
        "m",
        "Eccentricity at which force and its derivatives were evaluated (the ecc input clamped to "
        "the air gap): the point the vehicle re-expands the UEF from (its ecc_uef_<c>)",
        ("ecc",),
    ),
}
INPUTS = ("ecc", "i_a", "i_b", "i_c", "theta_e")
_OUTPUT_NAMES = tuple(OUTPUTS)


class PmsmUef(IwmSlave):
    """FMI 2.0 co-simulation slave of one motor's air-gap field and UEF."""

    model_name = "PmsmUef"
    model_description = (
        "Outer-rotor 51-slot/46-pole in-wheel PMSM: 2-D subdomain air-gap field of magnets and "
        "tooth-coil winding, Zarko slot permeance, static eccentricity, Maxwell-stress UEF and its "
        "derivatives in ecc up to the third (Meng et al. 2025, eqs. 1-10)"
    )
    default_stop = 1.0
    default_step = 1e-3

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.declare_parameters(PMSM_UEF_PARAMETERS)
        self.declare(
            "ecc",
            "input",
            "m",
            "Stator-rotor vertical eccentricity z_s - z_r about static equilibrium",
            start=0.0,
        )
        self.declare("i_a", "input", "A", "Phase a current", start=0.0)
        self.declare("i_b", "input", "A", "Phase b current", start=0.0)
        self.declare("i_c", "input", "A", "Phase c current", start=0.0)
        self.declare(
            "theta_e",
            "input",
            "rad",
            "Electrical rotor angle p*theta_m, d-axis from phase a's axis",
            start=0.0,
        )
        for name, (unit, text, depends) in OUTPUTS.items():
            self.declare(name, "output", unit, text, depends=list(depends or INPUTS))

    def build_model(self):
        return uef_from_parameters(self.parameter_values(PMSM_UEF_PARAMETERS))

    def update_outputs(self):
        model = self.model_for_outputs()
        if model is None:
            return
        out = model.evaluate(*self.real_view(INPUTS).tolist())
        self.real_view(_OUTPUT_NAMES)[:] = (
            out.force,
            out.stiffness,
            out.dforce_de,
            out.d2force_de2,
            out.d3force_de3,
            out.force_x,
            out.eps,
            float(out.clamped),
            out.ecc_eval,
        )

    def step(self, current_time, step_size):
        pass  # no state: the outputs are algebraic in the inputs
