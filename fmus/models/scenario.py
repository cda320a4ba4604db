"""Driving scenarios of the paper (section 3): speed and front-wheel steer references.

Kinds:

- ``'constant'``: ``v(t) = v_start`` for the whole run.
- ``'ramp'``: ``v_start`` for ``pre_time``, then a uniform ramp at ``accel`` (m/s², magnitude) to
  ``v_end`` (up or down), then ``v_end`` for ``hold_time``. Decelerations end at ``v_end ≥ 0``
  and never go below it.
- ``'fishhook'``: constant speed with a fishhook steer after the NHTSA NCAP fishhook (2003):
  ramp at ``steer_rate`` to ``+steer_amplitude``, dwell ``steer_dwell``, ramp at the same rate to
  ``−steer_amplitude``, hold ``steer_hold``, ramp back to zero. Front-wheel angle, positive left.

Profiles are piecewise linear (continuous, with steps in their rates), as in the paper ("uniform"
acceleration) and the NHTSA procedure. All functions of t are vectorised and return arrays of t's
shape (0-d for a scalar t).

The analysis window (:meth:`Scenario.analysis_window`) for RMS metrics:

- constant speed: ``[CONSTANT_SETTLE, duration]``: from 1 s, once both axles are past the road's
  2 m lead-in at every paper speed (≤ 0.75 s at 5 m/s), to the end;
- ramp: ``[pre_time, pre_time + ramp_time + hold_time]``: the ramp and the hold (the paper's
  0–5 m/s case is the whole 6 s run);
- fishhook: ``[steer_start, duration]``: from the first steer to the end of the run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from .jit import elementwise, kernel
from .params import NON_NEGATIVE, POSITIVE, Param, Rule, check_fields, table

__all__ = [
    "interp1",
    "CONSTANT_SETTLE",
    "DEFAULT_SCENARIO",
    "FISHHOOK_AMPLITUDE",
    "FISHHOOK_STEER_RATE",
    "KIND_CODES",
    "PAPER_SCENARIOS",
    "SCENARIO_PARAMETERS",
    "Scenario",
    "scenario_from_parameters",
    "scenario_to_parameters",
]

#: s, start of the RMS window of constant-speed runs.
CONSTANT_SETTLE = 1.0
#: Integer codes of the kinds in FMU parameters (``scenario_kind``).
KIND_CODES: dict[str, int] = {"constant": 0, "ramp": 1, "fishhook": 2}
#: rad/s front-wheel steer rate: NHTSA's 720 °/s handwheel rate over a steering ratio of 16.
FISHHOOK_STEER_RATE = math.radians(720.0) / 16.0
#: rad front-wheel amplitude: linear steady-state steer for 0.5 g at 20 m/s on the Table A3 car
#: with the default tyre, δ = L·a_y/v² + K_us·a_y/g (derivation in docs/model.md).
FISHHOOK_AMPLITUDE = 0.02444

_FLOAT_FIELDS = (
    "v_start",
    "v_end",
    "accel",
    "hold_time",
    "pre_time",
    "steer_amplitude",
    "steer_rate",
    "steer_start",
    "steer_dwell",
    "steer_hold",
    "duration",
)
# every float field is stored as a float; all but the signed steer amplitude are >= 0
_SCENARIO_RULES = {f: Rule(NON_NEGATIVE, convert=True) for f in _FLOAT_FIELDS} | {
    "steer_amplitude": Rule(convert=True),
    "duration": Rule(POSITIVE, convert=True),
}


@dataclass(frozen=True)
class Scenario:
    """A speed (and steer) reference. SI units: m/s, m/s², s, rad, rad/s.

    name: label. kind: 'constant' | 'ramp' | 'fishhook'. v_start, v_end: m/s (≥ 0).
    accel: m/s², magnitude of the ramp (ramp only). hold_time: s at v_end after the ramp.
    pre_time: s at v_start before the ramp. steer_amplitude: rad front-wheel angle (sign = first
    steer direction, positive left). steer_rate: rad/s. steer_start: s. steer_dwell: s at
    +amplitude. steer_hold: s at −amplitude. duration: s, length of the run.
    """

    name: str
    kind: str
    v_start: float
    v_end: float
    duration: float
    accel: float = 0.0
    hold_time: float = 0.0
    pre_time: float = 0.0
    steer_amplitude: float = 0.0
    steer_rate: float = 0.0
    steer_start: float = 0.0
    steer_dwell: float = 0.0
    steer_hold: float = 0.0

    def __post_init__(self):
        if not isinstance(self.name, str):
            raise ValueError(f"name must be a string, got {self.name!r}")
        if self.kind not in KIND_CODES:
            raise ValueError(f"kind must be one of {list(KIND_CODES)}, got {self.kind!r}")
        check_fields(self, _SCENARIO_RULES)
        if self.kind == "ramp":
            if self.accel <= 0.0:
                raise ValueError(f"accel must be > 0 for a ramp, got {self.accel!r}")
            if self.v_end == self.v_start:
                raise ValueError(f"a ramp needs v_end != v_start, got both {self.v_start!r}")
        else:
            if self.v_end != self.v_start:
                raise ValueError(
                    f"kind {self.kind!r} runs at constant speed: v_end={self.v_end!r} != v_start"
                )
            for f in ("accel", "hold_time", "pre_time"):
                if getattr(self, f) != 0.0:
                    raise ValueError(f"{f} must be 0 for kind {self.kind!r}, got {getattr(self, f)!r}")
        if self.kind == "fishhook":
            if self.steer_amplitude == 0.0 or self.steer_rate <= 0.0:
                raise ValueError(
                    f"a fishhook needs steer_amplitude != 0 and steer_rate > 0, got "
                    f"steer_amplitude={self.steer_amplitude!r}, steer_rate={self.steer_rate!r}"
                )
        else:
            for f in ("steer_amplitude", "steer_rate", "steer_start", "steer_dwell", "steer_hold"):
                if getattr(self, f) != 0.0:
                    raise ValueError(f"{f} must be 0 for kind {self.kind!r}, got {getattr(self, f)!r}")
        if self.manoeuvre_end > self.duration + 1e-12:
            raise ValueError(
                f"duration={self.duration!r} s is shorter than the manoeuvre ({self.manoeuvre_end!r} s)"
            )

    # -- derived times ----------------------------------------------------------------------
    @property
    def ramp_time(self) -> float:
        """s, length of the speed ramp (0 unless kind 'ramp')."""
        return abs(self.v_end - self.v_start) / self.accel if self.kind == "ramp" else 0.0

    @property
    def steer_end(self) -> float:
        """s, time the fishhook steer is back at zero (0 unless kind 'fishhook')."""
        if self.kind != "fishhook":
            return 0.0
        return self._steer_knots()[0][-1]

    @property
    def manoeuvre_end(self) -> float:
        """s, end of the speed ramp and hold, or of the steer, whichever is later."""
        return max(self.pre_time + self.ramp_time + self.hold_time, self.steer_end)

    @property
    def initial_speed(self) -> float:
        """m/s, reference speed at t = 0 (the vehicle starts in equilibrium at this speed)."""
        return self.v_start

    def _steer_knots(self) -> tuple[list[float], list[float]]:
        a, r = self.steer_amplitude, self.steer_rate
        t1 = self.steer_start + abs(a) / r
        t2 = t1 + self.steer_dwell
        t3 = t2 + 2.0 * abs(a) / r
        t4 = t3 + self.steer_hold
        t5 = t4 + abs(a) / r
        return [self.steer_start, t1, t2, t3, t4, t5], [0.0, a, a, -a, -a, 0.0]

    # -- references -------------------------------------------------------------------------
    @property
    def constant_speed(self) -> float | None:
        """m/s, the reference speed when it never changes (every kind but 'ramp'), else None: what
        :meth:`speed` returns at any t, without numpy (the vehicle asks at every output)."""
        return None if self.kind == "ramp" else float(self.v_start)

    def speed(self, t) -> np.ndarray:
        """Reference speed v_ref(t), m/s."""
        t = _times(t)
        if self.kind != "ramp":
            return np.full_like(t, self.v_start)
        t0 = self.pre_time
        return np.interp(t, [t0, t0 + self.ramp_time], [self.v_start, self.v_end])

    def speed_rate(self, t) -> np.ndarray:
        """dv_ref/dt, m/s² (±accel inside the ramp [pre_time, pre_time + ramp_time), else 0)."""
        t = _times(t)
        if self.kind != "ramp":
            return np.zeros_like(t)
        t0 = self.pre_time
        rate = math.copysign(self.accel, self.v_end - self.v_start)
        return np.where((t >= t0) & (t < t0 + self.ramp_time), rate, 0.0)

    def distance(self, t) -> np.ndarray:
        """Distance travelled at the reference speed, ∫₀ᵗ v_ref dt, m (t ≥ 0)."""
        t = _times(t)
        if self.kind != "ramp":
            return self.v_start * t
        t0, t1 = self.pre_time, self.pre_time + self.ramp_time
        tc = np.clip(t, t0, t1) - t0
        rate = math.copysign(self.accel, self.v_end - self.v_start)
        return (
            self.v_start * np.minimum(t, t0)
            + self.v_start * tc
            + 0.5 * rate * tc * tc
            + self.v_end * np.maximum(t - t1, 0.0)
        )

    @property
    def steer_table(self) -> np.ndarray:
        """(2, K) knots (s) and steer angles (rad) of the piecewise-linear δ(t) (:func:`interp1`);
        (2, 0) unless kind 'fishhook'."""
        if self.kind != "fishhook":
            return np.zeros((2, 0))
        return np.array(self._steer_knots(), dtype=float)

    def steer(self, t) -> np.ndarray:
        """Front-wheel steer angle δ(t), rad, positive left (0 unless kind 'fishhook')."""
        t = _times(t)
        if self.kind != "fishhook":
            return np.zeros_like(t)
        table = self.steer_table
        return elementwise(lambda x: interp1(x, table[0], table[1]), 1, t)

    def analysis_window(self) -> tuple[float, float]:
        """(t0, t1) in s of the RMS metrics window (rules in the module docstring)."""
        if self.kind == "constant":
            return (min(CONSTANT_SETTLE, self.duration), self.duration)
        if self.kind == "ramp":
            return (self.pre_time, self.pre_time + self.ramp_time + self.hold_time)
        return (self.steer_start, self.duration)


@kernel
def interp1(x, xp, fp):
    """Piecewise-linear interpolation of the knots ``(xp, fp)`` at ``x`` (the end values held
    outside), with numpy.interp's arithmetic: ``slope·(x − xp[j]) + fp[j]`` on ``[xp[j], xp[j+1])``,
    ``fp[j]`` at a knot. An empty table gives 0."""
    n = xp.shape[0]
    if n == 0:
        return 0.0
    if math.isnan(x):
        return x
    if x < xp[0]:
        return fp[0]
    if x >= xp[n - 1]:
        return fp[n - 1]
    j = 0
    while j + 1 < n and xp[j + 1] <= x:
        j += 1
    if xp[j] == x:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    y = slope * (x - xp[j]) + fp[j]
    if math.isnan(y):
        y = slope * (x - xp[j + 1]) + fp[j + 1]
        if math.isnan(y) and fp[j] == fp[j + 1]:
            y = fp[j]
    return y


def _times(t) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    if not np.all(np.isfinite(t)):
        raise ValueError("t must be finite")
    return t


# -- the paper's scenarios --------------------------------------------------------------------
def _paper_scenarios() -> dict[str, Scenario]:
    out: dict[str, Scenario] = {}
    for v in (5, 10, 15, 20):
        out[f"const_{v}"] = Scenario(f"const_{v}", "constant", v, v, duration=10.0)
    # Paper 3.2: 0→5 m/s at 1 m/s² in 0–5 s, then 1 s at 5 m/s. The other phases start from 1 s of
    # steady driving at v_start (the vehicle starts in equilibrium there), ramp 5 s, hold 1 s.
    for v0, v1 in ((0, 5), (5, 10), (10, 15), (15, 20)):
        pre = 0.0 if v0 == 0 else 1.0
        out[f"accel_{v0}_{v1}"] = Scenario(
            f"accel_{v0}_{v1}", "ramp", v0, v1, duration=pre + 6.0, accel=1.0, hold_time=1.0, pre_time=pre
        )
    # Paper 3.3, pure electric braking at 1 m/s²; the same structure, ending at standstill for 5→0.
    for v0, v1 in ((20, 15), (15, 10), (10, 5), (5, 0)):
        out[f"decel_{v0}_{v1}"] = Scenario(
            f"decel_{v0}_{v1}", "ramp", v0, v1, duration=7.0, accel=1.0, hold_time=1.0, pre_time=1.0
        )
    # Paper 3.4 at 20 m/s: 2 s straight, fishhook (NHTSA timing: 250 ms dwell, 3 s countersteer
    # hold), back to zero at 5.37 s, then 2.6 s straight.
    out["fishhook_20"] = Scenario(
        "fishhook_20",
        "fishhook",
        20,
        20,
        duration=8.0,
        steer_amplitude=FISHHOOK_AMPLITUDE,
        steer_rate=FISHHOOK_STEER_RATE,
        steer_start=2.0,
        steer_dwell=0.25,
        steer_hold=3.0,
    )
    return out


#: The 13 scenarios of the paper's section 3, by name.
PAPER_SCENARIOS: dict[str, Scenario] = _paper_scenarios()


# -- FMU-friendly flat parameters -------------------------------------------------------------
#: The scenario the VehicleRoad FMU runs unless its parameters say otherwise.
DEFAULT_SCENARIO = "const_20"


def _param(name: str, unit: str | None, text: str) -> Param:
    rule = _SCENARIO_RULES.get(name)
    kind = "Integer" if name == "scenario_kind" else "Real"
    field = "kind" if name == "scenario_kind" else name
    return Param(name, field, kind, unit, text, None, rule.bounds if rule else None)


# name, unit, description (the fields are the Scenario's, ``scenario_kind`` its ``kind``)
_SCENARIO_FIELDS = table(
    _param("scenario_kind", None, "Driving scenario: 0 constant speed, 1 speed ramp, 2 fishhook steer"),
    _param("v_start", "m/s", "Initial reference speed (the vehicle starts in steady state at it)"),
    _param("v_end", "m/s", "Final reference speed (= v_start unless ramp)"),
    _param("accel", "m/s2", "Magnitude of the speed ramp's acceleration (ramp only)"),
    _param("hold_time", "s", "Time at v_end after the ramp"),
    _param("pre_time", "s", "Time at v_start before the ramp"),
    _param("steer_amplitude", "rad", "Fishhook front-wheel steer amplitude (sign = first direction, + left)"),
    _param("steer_rate", "rad/s", "Fishhook front-wheel steer rate"),
    _param("steer_start", "s", "Time the fishhook steer starts"),
    _param("steer_dwell", "s", "Fishhook dwell at the first amplitude"),
    _param("steer_hold", "s", "Fishhook hold at the counter-steer amplitude"),
    _param("duration", "s", "Length of the scenario (references hold their last value after it)"),
)
_PARAM_KEYS = tuple(_SCENARIO_FIELDS)


def scenario_to_parameters(s: Scenario) -> dict[str, float | int]:
    """Flat FMU parameters: ``scenario_kind`` (0 constant, 1 ramp, 2 fishhook) and the SI floats
    ``v_start, v_end, accel, hold_time, pre_time, steer_amplitude, steer_rate, steer_start,
    steer_dwell, steer_hold, duration``. The name is not a parameter (see
    :func:`scenario_from_parameters`)."""
    if not isinstance(s, Scenario):
        raise TypeError(f"expected a Scenario, got {type(s).__name__}")
    out: dict[str, float | int] = {"scenario_kind": KIND_CODES[s.kind]}
    out.update({f: getattr(s, f) for f in _FLOAT_FIELDS})
    return out


def scenario_from_parameters(d: dict[str, float | int], *, name: str | None = None) -> Scenario:
    """Inverse of :func:`scenario_to_parameters`; all keys required, unknown keys raise.

    name: the scenario's name; by default the name of the paper scenario with exactly these
    parameters, else ``'custom'``.
    """
    unknown = sorted(set(d) - set(_PARAM_KEYS))
    missing = sorted(set(_PARAM_KEYS) - set(d))
    if unknown or missing:
        raise ValueError(f"scenario parameters: unknown {unknown}, missing {missing}")
    code = d["scenario_kind"]
    kinds = {c: k for k, c in KIND_CODES.items()}
    if (
        isinstance(code, bool)
        or not isinstance(code, int | float | np.integer | np.floating)
        or code not in kinds
    ):
        raise ValueError(f"scenario_kind must be one of {kinds}, got {code!r}")
    kw = {f: d[f] for f in _FLOAT_FIELDS}
    s = Scenario(name="custom", kind=kinds[int(code)], **kw)
    if name is None:
        for paper in PAPER_SCENARIOS.values():
            if _same_parameters(paper, s):
                return paper
        return s
    return Scenario(name=name, kind=s.kind, **kw)


def _same_parameters(a: Scenario, b: Scenario) -> bool:
    return all(getattr(a, f.name) == getattr(b, f.name) for f in fields(Scenario) if f.name != "name")


#: The scenario's FMU parameters (a part of VehicleRoad's table), starting at :data:`DEFAULT_SCENARIO`.
SCENARIO_PARAMETERS = table(
    *(
        replace(p, default=v)
        for p, v in zip(
            _SCENARIO_FIELDS.values(),
            scenario_to_parameters(PAPER_SCENARIOS[DEFAULT_SCENARIO]).values(),
            strict=True,
        )
    )
)
