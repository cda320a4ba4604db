"""A skyhook active-suspension controller for iwm-cosim's ``controller`` slot: a worked example.

Written as a user would write it, with plain pythonfmu (no iwm-cosim code), and built with::

    pythonfmu build -f examples/skyhook/skyhook_controller.py -d build/examples

It has the inputs and outputs of the controller slot (docs/design.md, section 3). Each corner
pushes against the absolute vertical velocity of the body corner above it, as if a damper
``c_sky`` tied the body to the sky::

    v_b = vzc - x_i * pitch_rate + y_i * roll_rate      (x_i ahead of, y_i left of the CG)
    f_act = clip(-c_sky * v_b, -u_max, u_max)           (positive pushes the body up)

with pitch positive nose down and roll positive lifting the left side. The force is computed at
the start of each step from the inputs of that communication point and held over the step.
pythonfmu declares no units and every output dependent on every input; iwm-cosim runs such an
FMU in the shipped execution order (controller before vehicle).
"""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

CORNERS = ("fl", "fr", "rl", "rr")
BODY = ("zc", "vzc", "pitch", "pitch_rate", "roll", "roll_rate", "ax", "ay")
PER_CORNER = ("zs", "vzs", "zr", "vzr", "zg", "f_uef")


class SkyhookController(Fmi2Slave):
    author = "iwm-cosim example"
    description = "Skyhook active suspension: f_act = -c_sky * body-corner vertical velocity"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        params = {
            "c_sky": (1500.0, "Skyhook damping coefficient [N.s/m]"),
            "u_max": (2000.0, "Actuator force limit [N]"),
            "a": (0.795, "Distance from the centre of gravity to the front axle [m] (Table A3)"),
            "b": (0.975, "Distance from the centre of gravity to the rear axle [m] (Table A3)"),
            "track_front": (1.33, "Front track width [m] (Table A3)"),
            "track_rear": (1.33, "Rear track width [m] (Table A3)"),
        }
        for name, (value, text) in params.items():
            setattr(self, name, value)
            self.register_variable(
                Real(
                    name,
                    causality=Fmi2Causality.parameter,
                    variability=Fmi2Variability.fixed,
                    description=text,
                )
            )
        inputs = list(BODY) + [f"{n}_{c}" for c in CORNERS for n in PER_CORNER]
        for name in inputs:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input, description=f"input {name}"))
        for c in CORNERS:
            setattr(self, f"f_act_{c}", 0.0)
            self.register_variable(
                Real(
                    f"f_act_{c}",
                    causality=Fmi2Causality.output,
                    description=f"Active force at corner {c} [N], positive pushes the body up",
                )
            )

    def do_step(self, current_time, step_size):
        half_f, half_r = 0.5 * self.track_front, 0.5 * self.track_rear
        lever = {
            "fl": (self.a, half_f),
            "fr": (self.a, -half_f),
            "rl": (-self.b, half_r),
            "rr": (-self.b, -half_r),
        }
        for c, (x, y) in lever.items():
            v_body = self.vzc - x * self.pitch_rate + y * self.roll_rate
            force = -self.c_sky * v_body
            setattr(self, f"f_act_{c}", max(-self.u_max, min(self.u_max, force)))
        return True
