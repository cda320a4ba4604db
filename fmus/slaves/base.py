"""Common base of every iwm-cosim slave: declaring variables and the FMI get/set/step path.

:class:`IwmSlave` declares every variable with its unit, description and input dependencies
(:class:`~fmus.slaves.variables.Var`) and writes the whole ``modelDescription.xml`` itself
(:mod:`fmus.slaves.description`); its FMU state is :mod:`fmus.slaves.state`'s.

Direct feedthrough: setting an input marks the slave stale; reading an output refreshes it first
(:meth:`IwmSlave.update_outputs`), so outputs always reflect the inputs set at the current
communication point, whatever the master does between ``fmi2SetReal`` and ``fmi2GetReal``.

Real inputs, outputs and locals live in one float64 buffer indexed by value reference
(:attr:`IwmSlave.reals`; the attribute of the same name is a property onto it), so
``fmi2GetReal``/``fmi2SetReal`` over them are one numpy gather/scatter instead of pythonfmu's
per-variable ``getattr`` loop, and a model can write its outputs straight into the buffer.

Errors never leave this layer as Python exceptions: pythonfmu 0.7.0 releases its references to
the slave twice when a call raises (once when reporting, again in ``fmi2FreeInstance``), which
crashes the host later. A refused value (non-finite input or parameter, a parameter set after
initialization), invalid parameters or a failing step are logged with status error, naming the
instance and variable, and mark the instance failed: every later ``fmi2DoStep`` returns
``fmi2Discard`` with the reason, and outputs read as NaN.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from xml.etree.ElementTree import Element

import numpy as np

from ..models import jit
from ..models.params import Param
from .description import model_description
from .fmi import FMI_VERSION, PREFIX, TYPES, VARIABLE, Causality, Slave, Status, Variability, call
from .state import FmuState, dump_state, load_state
from .units import UNITS
from .variables import Var, buffer_property, zero_of

__all__ = ["IwmSlave"]

# Instance attributes that are the declaration structure (fixed at instantiation, or caches of it),
# not state: an FMU state carries every other attribute.
_STRUCTURE = frozenset(
    (
        "vars", "instance_name", "resources", "visible", "log_queue", "guid", "author", "license",
        "version", "copyright", "modelName", "description", "default_experiment", "declared",
        "_reals", "_buffered", "_outputs", "_fast_get", "_fast_set", "_views", "_inputs_set",
        "_warned", "_real_inputs", "event_indicators", "type_definitions", "units",
    )
)  # fmt: skip


def parameter_limits(p: Param) -> tuple[float | None, float | None]:
    """The FMI ``min``/``max`` of a table's parameter: its range's ends (FMI's are inclusive, so an
    open end is declared as the end itself, and the model refuses the end), or the values of its
    choices; none for a Boolean."""
    if p.kind == "Boolean":
        return None, None
    if p.range is not None:
        lo, hi = p.range.lo, p.range.hi
        if p.kind == "Integer":  # the integers the range holds
            lo = None if lo is None else math.floor(lo) + 1 if p.range.lo_open else math.ceil(lo)
            hi = None if hi is None else math.ceil(hi) - 1 if p.range.hi_open else math.floor(hi)
        return lo, hi
    if p.choices:
        return 0, len(p.choices) - 1
    return None, None


class IwmSlave(Slave):
    """Base slave. Subclasses declare variables in ``__init__`` and implement ``build_model``
    (the model from the parameters), ``update_outputs`` (feedthrough; from
    :meth:`model_for_outputs`) and ``step``.

    Class attributes a subclass sets: ``model_name``, ``model_description``, ``author``,
    ``default_start``, ``default_stop``, ``default_step``.
    """

    model_name: str = ""
    model_description: str = ""
    author = "iwm-cosim developers"
    license = "MIT"
    version = "0.1.0"
    default_start: float = 0.0
    default_stop: float = 1.0
    default_step: float = 1e-3
    warm_up: bool = True  # one throw-away step in exit_initialization (:meth:`_warm_up`)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        cls = type(self)  # the runtime's __init__ shadows these class attributes with None
        self.author, self.license, self.version = cls.author, cls.license, cls.version
        if self.model_name:
            self.modelName = self.model_name
        self.description = self.model_description
        self.declared: dict[str, Var] = {}
        self._stale = True
        self._initialized = False
        self.failure: str | None = None
        self._reals: list | np.ndarray = []  # by value reference; an array once declaring is done
        self._buffered: set[int] = set()  # value references of the buffer's Real inputs/outputs/locals
        self._outputs: set[int] = set()
        self._real_inputs: set[int] = set()  # what a batched fmi2SetReal may set
        self._fast_get: tuple | None = None  # last batched get: (vrs, indices, any output)
        self._fast_set: tuple | None = None
        self._inputs_set: set[int] = set()  # value references the host has set (its wiring)
        self._warned: set[str] = set()  # keys of warn_once messages logged by this instance
        self._views: dict[tuple, np.ndarray] = {}
        self.model = None
        self._provisional: tuple | None = None  # (parameter values, model) in initialization mode
        if FMI_VERSION == "3.0":  # FMI 3.0 asks for the independent variable (value reference 0)
            self.declare("time", "independent", "s", "Simulation time (the end of the last step)")

    @property
    def reals(self) -> np.ndarray:
        """The Real inputs, outputs and locals by value reference (other entries unused)."""
        r = self._reals
        if type(r) is list:
            r = self._reals = np.array(r, dtype=float)
        return r

    def real_index(self, names) -> np.ndarray:
        """Value references (indices into :attr:`reals`) of the named variables."""
        return np.array([self.declared[n].vr for n in names], dtype=np.intp)

    def real_view(self, names) -> np.ndarray:
        """A view of :attr:`reals` over the named variables (a sequence, remembered per tuple of
        names), which must have consecutive value references in that order (their declaration
        order)."""
        key = tuple(names)
        found = self._views.get(key)
        if found is None:
            idx = self.real_index(key)
            if len(idx) and not np.array_equal(idx, np.arange(idx[0], idx[0] + len(idx))):
                raise ValueError(f"variables {list(key)[:3]}... are not declared consecutively")
            found = self._views[key] = self.reals[idx[0] : idx[0] + len(idx)] if len(idx) else self.reals[:0]
        return found

    # -- declaration -------------------------------------------------------------------------
    def declare(
        self,
        name: str,
        causality: str,
        unit: str | None,
        description: str,
        *,
        start=None,
        kind: str = "Real",
        variability: str | None = None,
        depends: tuple[str, ...] | list[str] | None = None,
        minimum: float | None = None,
        maximum: float | None = None,
    ) -> Var:
        """Declare variable ``name`` backed by the attribute of the same name.

        ``causality`` is 'parameter', 'input', 'output' or 'local'. ``depends`` lists the inputs an
        output depends on directly (feedthrough); ``()`` means none, ``None`` means all inputs.
        Parameters and inputs take ``start`` as their initial attribute value.
        """
        if name in self.declared:
            raise ValueError(f"variable {name!r} declared twice")
        if kind == "Real" and unit is not None and unit not in UNITS:
            raise ValueError(f"variable {name!r}: unit {unit!r} is not in fmus/slaves/units.py")
        if not description:
            raise ValueError(f"variable {name!r} needs a description")
        if variability is None:
            if causality == "parameter":
                variability = "fixed"
            elif kind == "Real":
                variability = "continuous"
            else:
                variability = "discrete"
        if causality in ("parameter", "input") and start is None:
            raise ValueError(f"{causality} {name!r} needs a start value")
        if type(self._reals) is not list:
            raise RuntimeError(f"variable {name!r} declared after the buffer was in use")
        vr = len(self._reals)
        buffered = kind == "Real" and causality != "parameter"
        if buffered:
            buffer_property(type(self), name, vr)
            self._reals.append(float(start) if start is not None else 0.0)
            self._buffered.add(vr)
            if causality == "output":
                self._outputs.add(vr)
            elif causality == "input":
                self._real_inputs.add(vr)
        else:
            self._reals.append(0.0)
            if causality in ("parameter", "input"):
                setattr(self, name, start)
            elif not hasattr(self, name):
                setattr(self, name, start if start is not None else zero_of(kind))
        var = Var(
            name,
            kind,
            causality,
            variability,
            unit if kind == "Real" else None,
            description,
            start,
            tuple(depends) if depends is not None else None,
            minimum,
            maximum,
        )
        setter = self._make_setter(name, kind, causality)
        fmi_var = VARIABLE[kind](
            name,
            causality=Causality[causality],
            variability=Variability[variability],
            description=description,
            getter=self._make_getter(name, causality),
            setter=setter,
        )
        self.register_variable(fmi_var)
        if setter is None:  # the runtime would make it settable (an attribute setter): refuse
            fmi_var.setter = self._make_refusal(name, causality)
        var.vr = fmi_var.value_reference
        if var.vr != vr:
            raise RuntimeError(f"variable {name!r}: value reference {var.vr} is not the buffer's {vr}")
        var.fmi = fmi_var
        self.declared[name] = var
        return var

    def _make_getter(self, name: str, causality: str):
        if causality == "output":

            def get():
                if self.failure is not None:
                    return math.nan
                if self._stale:
                    self._refresh()
                    if self.failure is not None:
                        return math.nan
                return getattr(self, name)

        else:

            def get():
                return getattr(self, name)

        return get

    def _make_setter(self, name: str, kind: str, causality: str):
        if causality not in ("parameter", "input"):
            return None

        def put(value):
            if kind == "Real" and not math.isfinite(value):
                self.fail(f"{causality} '{name}' set to {value!r}, not a finite number")
            elif causality == "parameter" and self._initialized:
                self.fail(f"parameter '{name}' is fixed after initialization (set to {value!r})")
            else:
                setattr(self, name, value)
                self._stale = True
                if causality == "input":
                    self._inputs_set.add(self.declared[name].vr)

        return put

    def _make_refusal(self, name: str, causality: str):
        def refuse(value):
            self.fail(f"{causality} '{name}' cannot be set (set to {value!r}): only inputs and parameters")

        return refuse

    def declare_parameters(self, params: Mapping[str, Param]) -> None:
        """Declare the FMI parameters of a model's table (:mod:`fmus.models.params`), in its order."""
        for p in params.values():
            lo, hi = parameter_limits(p)
            self.declare(
                p.name,
                "parameter",
                p.unit,
                p.description,
                start=p.default,
                kind=p.kind,
                minimum=lo,
                maximum=hi,
            )

    def parameter_values(self, params: Mapping[str, Param]) -> dict:
        """The current values of a table's parameters, by name (what ``*_from_parameters`` takes)."""
        return {name: getattr(self, name) for name in params}

    def input_was_set(self, name: str) -> bool:
        """Whether the host has set input ``name`` since instantiation, or in the run an FMU state
        set here came from (whether it is wired)."""
        return self.declared[name].vr in self._inputs_set

    def warn_once(self, key: str, message: str) -> None:
        """Log ``message`` as a warning the first time this instance is given ``key`` (an FMU
        state set later does not bring it back)."""
        if key not in self._warned:
            self._warned.add(key)
            self.log(message, Status.warning)

    def fail(self, reason: str):
        """Log ``reason`` as an error and mark this instance failed (the first reason is kept)."""
        message = f"{self.instance_name} ({self.modelName}): {reason}"
        self.log(message, Status.error)
        if self.failure is None:
            self.failure = message

    def _refresh(self):
        self._stale = False
        try:
            self.update_outputs()
        except Exception as exc:  # noqa: BLE001 - reported through the FMI logger
            self.fail(f"computing outputs failed: {type(exc).__name__}: {exc}")

    # -- hooks for subclasses --------------------------------------------------------------------
    def build_model(self):
        """The model object described by the parameter attributes (raises ValueError or TypeError
        for invalid values); ``None`` for a slave without one."""
        return None

    def setup_model(self):
        """Build ``self.model`` from the parameters (called on leaving initialization mode)."""
        self.model = self.build_model()
        self._provisional = None

    def model_for_outputs(self):
        """The model outputs are computed from: ``self.model`` once built; in initialization mode
        one built from the parameters set so far (rebuilt only when they change), so outputs are
        meaningful before the model exists; ``None`` while those parameters are not valid (that
        is reported when leaving initialization mode)."""
        if self.model is not None:
            return self.model
        key = tuple(getattr(self, v.name) for v in self.declared.values() if v.causality == "parameter")
        if self._provisional is None or self._provisional[0] != key:
            try:
                self._provisional = (key, self.build_model())
            except (TypeError, ValueError):
                return None
        return self._provisional[1]

    def update_outputs(self):
        """Compute the outputs from the current state and inputs (feedthrough lives here)."""

    def step(self, current_time: float, step_size: float):
        """Advance the model over ``[current_time, current_time + step_size]``."""
        raise NotImplementedError

    def enter_initialization_mode(self):
        self._stale = True

    def exit_initialization_mode(self):
        if not jit.COMPILED and not jit.pure_requested() and not getattr(jit._LOG, "iwm_fmi_warned", False):
            jit._LOG.iwm_fmi_warned = True  # once per process, through the FMI logger too
            self.log(f"compiled physics unavailable: {jit.REASON}", Status.warning)
        try:
            self.setup_model()
        except Exception as exc:  # noqa: BLE001 - reported through the FMI logger
            self.fail(f"invalid parameters: {type(exc).__name__}: {exc}")
        self._initialized = True
        self._stale = True
        self._warm_up()

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        # (pythonfmu3 passes only the start time, and only if a host calls it: FMI 3.0 has none)
        self._start_time = float(start_time)
        if FMI_VERSION == "3.0":
            self.time = self._start_time

    def _warm_up(self) -> None:
        """Take one step and undo it through the FMU state, so that the first step's one-time
        work (loading the compiled kernels, the solvers' set-up: 10-70 ms here) is done in
        initialization, not in the first fmi2DoStep, which a real-time host has a deadline for.
        Its log messages are dropped and a failure in it is forgotten: the real step reports."""
        if self.failure is not None or not self.warm_up:
            return
        logged, warned = len(self.log_queue), set(self._warned)
        state = self._get_fmu_state()
        if state.error is not None:  # cannot be undone: no warm-up, and no failure nor message
            self.failure = None
            del self.log_queue[logged:]
            return
        try:
            self.step(getattr(self, "_start_time", self.default_start), self.default_step)
        except Exception:  # noqa: BLE001, S110 - the real first step reports it
            pass
        finally:
            del self.log_queue[logged:]
            self._warned = warned
            self._set_fmu_state(state)

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self.failure is None:
            try:
                self.step(current_time, step_size)
            except Exception as exc:  # noqa: BLE001 - reported through the FMI logger
                self.fail(f"step at t={current_time!r} s failed: {type(exc).__name__}: {exc}")
            else:
                if FMI_VERSION == "3.0":
                    self.time = current_time + step_size
        self._stale = True
        if self.failure is not None:
            self.log(f"{self.instance_name}: cannot step: {self.failure}", Status.error)
            return False
        return True

    # pythonfmu raises on unknown value references or wrong types; keep that inside this layer.
    def _indices(self, vrs, cached, inputs_only: bool):
        """``(vrs, buffer indices, whether any is an output)`` if every value reference is a
        buffered Real (inputs only for a set), reusing the last call's entry when the list is the
        same (a master passes the same list every step); else None (the per-variable path)."""
        if cached is not None and cached[0] == vrs:
            return cached
        wanted = self._real_inputs if inputs_only else self._buffered
        if not all(type(v) is int and v in wanted for v in vrs):
            return None
        if inputs_only:
            self._inputs_set.update(vrs)
        return (list(vrs), np.array(vrs, dtype=np.intp), not self._outputs.isdisjoint(vrs))

    def get_real(self, vrs):
        entry = self._indices(vrs, self._fast_get, False)
        if entry is not None:
            self._fast_get = entry
            if self._stale and entry[2] and self.failure is None:
                self._refresh()
            if self.failure is not None:
                return [math.nan if v in self._outputs else float(self.reals[v]) for v in vrs]
            return self.reals.take(entry[1]).tolist()
        return self._guarded("Get", "Real", vrs, failed=[math.nan] * len(vrs))

    def set_real(self, vrs, values):
        entry = self._indices(vrs, self._fast_set, True)
        if entry is not None:
            self._fast_set = entry
            vals = np.array(values, dtype=float)
            # (an overflowing sum takes the per-variable path: same result; so does a length that
            # differs, which it refuses)
            if vals.shape == (len(entry[0]),) and math.isfinite(vals.sum()):
                self.reals[entry[1]] = vals
                self._stale = True
                return
        # a non-finite value or a parameter: one variable at a time, with the messages
        self._guarded("Set", "Real", vrs, values)

    def _guarded(self, verb: str, kind: str, vrs, *args, failed=None):
        """The runtime's get/set of ``kind`` over ``vrs``; an exception in it fails the instance
        with a message naming the FMI function (``fmi2GetReal``, ``fmi3GetFloat64``) and the value
        references, and ``failed`` is returned instead."""
        try:
            return getattr(Slave, f"{verb.lower()}_{TYPES[kind].lower()}")(self, vrs, *args)
        except Exception as exc:  # noqa: BLE001
            self.fail(f"{PREFIX}{verb}{TYPES[kind]}{list(vrs)}: {type(exc).__name__}: {exc}")
            return failed

    def get_integer(self, vrs):
        return self._guarded("Get", "Integer", vrs, failed=[0] * len(vrs))

    def set_integer(self, vrs, values):
        self._guarded("Set", "Integer", vrs, values)

    def get_boolean(self, vrs):
        return self._guarded("Get", "Boolean", vrs, failed=[False] * len(vrs))

    def set_boolean(self, vrs, values):
        self._guarded("Set", "Boolean", vrs, values)

    if FMI_VERSION == "3.0":  # what pythonfmu3 calls: the same methods
        get_float64, set_float64 = get_real, set_real
        get_int32, set_int32 = get_integer, set_integer

    # -- FMU state (pythonfmu calls these; none may raise, see the module docstring) ----------------
    def state_signature(self) -> str:
        """What a state must match to be set here: the bundle package and the variables."""
        return f"{type(self).__module__}|{self._signature()}"

    def _get_fmu_state(self) -> FmuState:
        attrs = {k: v for k, v in self.__dict__.items() if k not in _STRUCTURE}
        attrs["_inputs_set"] = set(self._inputs_set)  # input values are state in FMI 2.0
        try:
            data = dump_state((attrs, self.reals.copy()))
        except Exception as exc:  # noqa: BLE001 - reported through the FMI logger
            self.fail(f"{call('GetFMUstate')}: the state cannot be captured: {type(exc).__name__}: {exc}")
            return FmuState(self.state_signature(), b"", f"capturing failed: {type(exc).__name__}: {exc}")
        return FmuState(self.state_signature(), data)

    def _set_fmu_state(self, state) -> None:
        if not isinstance(state, FmuState):
            self.fail(f"{call('SetFMUstate')}: {type(state).__name__} is not a state of this FMU")
            return
        if state.error is not None:
            self.fail(f"{call('SetFMUstate')}: {state.error}")
            return
        if state.signature != self.state_signature():
            other = state.signature.split("|")[0]
            self.fail(f"{call('SetFMUstate')}: the state is one of another FMU ({other})")
            return
        try:
            attrs, reals = load_state(state.data)
        except Exception as exc:  # noqa: BLE001 - reported through the FMI logger
            self.fail(f"{call('SetFMUstate')}: the state cannot be restored: {type(exc).__name__}: {exc}")
            return
        self.reals[:] = reals  # in place: the views onto the buffer stay valid
        # the inputs set in the state's run, with those set here (a cached batched set adds none)
        self._inputs_set |= attrs.pop("_inputs_set", set())
        for name in [k for k in self.__dict__ if k not in _STRUCTURE and k not in attrs]:
            del self.__dict__[name]  # set after the state was taken
        self.__dict__.update(attrs)

    @staticmethod
    def _fmu_state_to_bytes(state) -> bytes:
        return state.to_bytes() if isinstance(state, FmuState) else b""

    @staticmethod
    def _fmu_state_from_bytes(raw: bytes) -> FmuState:
        return FmuState.from_bytes(raw)

    # -- model description --------------------------------------------------------------------
    def to_xml(self, model_options: dict | None = None) -> Element:
        """The complete FMI 2.0 co-simulation modelDescription of this slave."""
        return model_description(self)

    def _signature(self) -> str:
        """The variables as the guid and FMU states identify them."""
        parts = [self.modelName, self.version]
        for v in sorted(self.declared.values(), key=lambda v: v.vr):
            parts.append(f"{v.vr}:{v.name}:{v.kind}:{v.causality}:{v.unit}")
        return "|".join(parts)
