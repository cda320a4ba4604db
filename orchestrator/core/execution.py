"""The system at run time: components instantiated from an SSD, connections with their
``ssc:LinearTransformation``, parameters, initialization, the run loop and teardown.

Construction only reads and checks (FMUs, connectors, connections, algebraic loops, step sizes):
a bad SSP fails before any FMU is instantiated. :meth:`Execution.initialize` instantiates,
applies the parameters in initialization mode and makes the inputs consistent;
:meth:`Execution.run` steps to the stop time; :meth:`Execution.close` (or leaving the ``with``
block) terminates and frees every instance, whatever happened.

Parameters are applied in this order, later values overriding earlier ones: each component's
own ``ssd:ParameterBindings`` (document order), the system's bindings (system level takes
precedence, as SSP 1.0 specifies), then what :meth:`Execution.add_parameters` adds (the
scenario, then ``--set``). Unlike SSP 1.0, which ignores names that match nothing, an unknown
name is an error naming the file and the parameter.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from orchestrator.core import algorithm as algo
from orchestrator.core import interrupts
from orchestrator.core.errors import SimulationError, UserError, did_you_mean
from orchestrator.core.slave import RealBuffer, Slave
from orchestrator.core.slave3 import slave_for
from orchestrator.core.ssp.read import Parameter, ParameterBinding, System
from orchestrator.core.structure import SystemStructure
from orchestrator.core.values import ParameterValue, coerce

__all__ = ["Execution", "ExecutionState", "ParameterValue"]


class _Unit:
    """One component in the step loop (see :mod:`orchestrator.core.algorithm` for push/step/pull)."""

    def __init__(self, name: str, slave: Slave, multiple: int):
        self.name = name
        self.slave = slave
        self.multiple = multiple
        self.batched = True
        self.g: np.ndarray | None = None
        self.in_buf: RealBuffer | None = None
        self.out_buf: RealBuffer | None = None
        self.src_idx = np.zeros(0, dtype=np.intp)
        self.factor = self.offset = np.zeros(0)
        self.transform = False
        self.held_pos = np.zeros(0, dtype=np.intp)
        self.held_val = np.zeros(0)
        self.links: list = []  # the Connection feeding each input position
        self.raw = np.zeros(0)

    def push(self, t: float) -> None:
        buf = self.in_buf
        if buf is None:
            return
        vals = buf.values
        if self.transform or len(self.held_pos):
            raw = self.raw
            np.take(self.g, self.src_idx, out=raw)
            if not math.isfinite(raw.dot(raw)):  # one call; NaN/inf propagate (overflow: rechecked)
                self._check(raw, t)
            np.multiply(raw, self.factor, out=vals)
            vals += self.offset
            vals[self.held_pos] = self.held_val
            if not math.isfinite(vals.dot(vals)):  # a finite value the transformation overflowed
                self._check_transformed(raw, vals, t)
        else:
            np.take(self.g, self.src_idx, out=vals)
            if not math.isfinite(vals.dot(vals)):
                self._check(vals, t)
        if self.batched:
            self.slave.set(buf, t)
        else:
            self.slave.set_each(buf, t)

    def step(self, t: float, h: float) -> None:
        self.slave.do_step(t, h)

    def pull(self, t: float) -> None:
        if self.out_buf is not None:
            if self.batched:
                self.slave.get(self.out_buf, t)
            else:
                self.slave.get_each(self.out_buf, t)

    def _check_transformed(self, raw: np.ndarray, vals: np.ndarray, t: float) -> None:
        bad = np.flatnonzero(~np.isfinite(vals))
        if not len(bad):
            return
        i = int(bad[0])
        conn, producer = self.links[i]
        raise SimulationError(
            f"non-finite value {float(vals[i])!r} on connection {conn.label}, passed at t={t:.9g} s: "
            f"its LinearTransformation (factor {conn.factor!r}, offset {conn.offset!r}) overflowed "
            f"the output {float(raw[i])!r}",
            time=t,
            instance=producer.name,
        )

    def _check(self, raw: np.ndarray, t: float) -> None:
        bad = np.flatnonzero(~np.isfinite(raw))
        if not len(bad):
            return  # the dot product overflowed; every value is finite
        i = int(bad[0])
        conn, producer = self.links[i]
        value = float(raw[i])
        if producer.has_error():  # the producer failed and reads NaN: its reason is the news
            raise SimulationError(
                f"{producer.label} failed: {producer.reason()} (output {value!r} on connection "
                f"{conn.label}, passed at t={t:.9g} s)",
                time=t,
                instance=producer.name,
            )
        raise SimulationError(
            f"non-finite value {value!r} on connection {conn.label}, passed at t={t:.9g} s",
            time=t,
            instance=producer.name,
        )


class ExecutionState:
    """A snapshot of a running :class:`Execution` (:meth:`Execution.save_state`): every
    instance's FMU state and the master's own (time, step count, the connected outputs)."""

    def __init__(self, time: float, steps_done: int, g: np.ndarray, fmu_states: dict):
        self.time, self.steps_done, self.g, self.fmu_states = time, steps_done, g, fmu_states


class Execution:
    """A system ready to run.

    Args:
        system: the SSD variant (:func:`orchestrator.core.ssp.read.read_system`).
        algorithm: a key of :data:`orchestrator.core.algorithm.ALGORITHMS`: ``'gauss-seidel'``
            (default), ``'jacobi'`` or ``'jacobi-ordered'``.
        step_size: macro step ``H`` in s (default: the SSD's OSP ``baseStepSize``, else the
            smallest FMU ``DefaultExperiment`` step, else 1 ms).
        start_time: default the SSD's ``DefaultExperiment`` start, else 0.
        multiples: component -> step multiple (default: from ``osp:StepSizeHint``, else 1).
        batched: one get/set per FMU per step (``False``: per variable, for the benchmark).
        max_init_passes: bound on the initialization's propagation passes.
    """

    def __init__(
        self,
        system: System,
        *,
        algorithm: str = "gauss-seidel",
        step_size: float | None = None,
        start_time: float | None = None,
        multiples: dict[str, int] | None = None,
        batched: bool = True,
        max_init_passes: int = 50,
        check: bool = True,
    ):
        if algorithm not in algo.ALGORITHMS:
            raise UserError(f"unknown algorithm {algorithm!r}; choose one of {', '.join(algo.ALGORITHMS)}")
        self.system = system
        self.algorithm_name = algorithm
        self.batched = batched
        self.max_init_passes = max_init_passes
        self._tmp = tempfile.TemporaryDirectory(prefix="iwm_exec_")
        self.slaves: dict[str, Slave] = {}
        self.initialized = False
        self.closed = False
        self.time: float | None = None
        self.steps_done = 0
        self.structure = None
        try:
            self.structure = s = SystemStructure(
                system,
                Path(self._tmp.name),
                algorithm=algorithm,
                step_size=step_size,
                start_time=start_time,
                multiples=multiples,
                check=check,
            )
        except BaseException:
            self.close()
            raise
        self.fmus, self.connections, self.links = s.fmus, s.connections, s.links
        self.feedthrough, self.order = s.feedthrough, s.order
        self.start_time, self.step_size, self.multiples = s.start_time, s.step_size, s.multiples
        self._values: dict[tuple[str, str], ParameterValue] = {}
        for comp in system.components:
            for b in comp.bindings:
                self.add_parameters(b, comp.name)
        for b in system.bindings:
            self.add_parameters(b, None)
        self._held: dict[tuple[str, str], float] = {}

    # -- parameters and overrides -------------------------------------------------------------
    def variable(self, component: str, name: str, origin: str = ""):
        """The fmpy ModelVariable ``component.name`` (errors name ``origin``)."""
        where = f"{origin}: " if origin else ""
        if component not in self.fmus:
            raise UserError(
                f"{where}no component {component!r} (components: {', '.join(self.fmus)})"
                f"{did_you_mean(component, self.fmus)}"
            )
        variables = self.fmus[component].variables
        var = variables.get(name)
        if var is None:
            raise UserError(
                f"{where}unknown parameter {component}.{name}: "
                f"{self.fmus[component].model_name} has no variable {name!r}{did_you_mean(name, variables)}"
            )
        return var

    def add_parameters(self, binding: ParameterBinding, component: str | None) -> None:
        """Add a parameter set for ``component`` (names are its variables) or, with ``None``, for
        the system (names are ``component.variable``), after ``binding.prefix``."""
        for p in binding.parameters:
            full = binding.prefix + p.name
            if component is None:
                comp = next(
                    (c for c in sorted(self.fmus, key=len, reverse=True) if full.startswith(c + ".")), None
                )
                if comp is None:
                    raise UserError(
                        f"{binding.origin}: unknown parameter {full!r}: no component {full.split('.')[0]!r}"
                    )
                self.set_parameter(comp, full[len(comp) + 1 :], p, binding.origin)
            else:
                self.set_parameter(component, full, p, binding.origin)

    def set_parameter(self, component: str, name: str, value, origin: str) -> None:
        """Set ``component.name`` in initialization mode; ``value`` is a :class:`Parameter`, a
        Python value or a string (parsed by the variable's type)."""
        var = self.variable(component, name, origin)
        full = f"{component}.{name}"
        settable = var.variability != "constant" and (
            var.causality in ("parameter", "input") or var.initial in ("exact", "approx")
        )
        if not settable:
            raise UserError(f"{origin}: {full} is a {var.variability} {var.causality}, it cannot be set")
        unit = None
        if isinstance(value, Parameter):
            value, unit = value.value, value.unit
        if unit and var.unit and unit != var.unit:
            raise UserError(f"{origin}: {full} is given in {unit!r} but the FMU's unit is {var.unit!r}")
        self._values[(component, name)] = ParameterValue(
            component, name, coerce(var, value, full, origin), origin
        )

    def parameter_values(self, component: str) -> dict[str, object]:
        """Every parameter of ``component`` with the value it gets: start values overridden by
        the bindings, the scenario and overrides."""
        out = {}
        for v in self.fmus[component].md.modelVariables:
            if v.causality == "parameter" and v.start is not None:
                try:
                    out[v.name] = coerce(v, v.start, v.name, "modelDescription")
                except UserError:  # (a start value the FMU itself gives: its problem, kept as given)
                    out[v.name] = v.start
        out.update(self.bound_values(component))
        return out

    def bound_values(self, component: str) -> dict[str, object]:
        """The values the bindings, the scenario and overrides give ``component``'s variables (its
        FMU's own start values left out), in the order they were first set."""
        return {name: pv.value for name, pv in self.bound(component).items()}

    def bound(self, component: str) -> dict[str, ParameterValue]:
        """What :meth:`bound_values` gives, each with where its value came from: variable name ->
        :class:`ParameterValue` (``origin``: the SSV or SSD, the scenario's SSV, ``--set ...``)."""
        return {name: pv for (comp, name), pv in self._values.items() if comp == component}

    def inputs(self, component: str) -> list[str]:
        return [v.name for v in self.fmus[component].md.modelVariables if v.causality == "input"]

    def feed(self, component: str, name: str) -> str | None:
        """What sets input ``component.name`` in a run: ``'held'`` (a manipulator),
        ``'connected'``, or ``None`` (nothing: it keeps its start value)."""
        if (component, name) in self._held:
            return "held"
        if any(b == component and bc == name for _, _, _, b, bc in self.connections):
            return "connected"
        return None

    def hold(self, component: str, name: str, value: float, origin: str = "override") -> None:
        """Hold input ``component.name`` at ``value`` whatever is connected to it (a manipulator)."""
        var = self.variable(component, name, origin)
        if var.causality != "input" or var.type != "Real":
            raise UserError(f"{origin}: {component}.{name} is not a Real input")
        if self.initialized:
            raise UserError(f"{origin}: inputs can only be held before initialization")
        self._held[(component, name)] = float(value)

    # -- initialization ------------------------------------------------------------------------
    def initialize(self, stop_time: float | None = None) -> None:
        """Instantiate, set up, apply parameters in initialization mode, propagate outputs to
        inputs until consistent, exit initialization mode and propagate once more (our slaves
        build their models on leaving initialization mode, which may change their outputs)."""
        if self.initialized:
            return
        t0 = self.start_time
        for comp in self.system.components:
            interrupts.check()
            slave = slave_for(comp.name, self.fmus[comp.name])
            self.slaves[comp.name] = slave
            slave.instantiate()
        self._build_units()
        for slave in self.slaves.values():
            interrupts.check()
            slave.setup(t0, stop_time)
        for name, slave in self.slaves.items():
            values = [(pv.variable, pv.value) for (c, _), pv in self._values.items() if c == name]
            values += [(i, v) for (c, i), v in self._held.items() if c == name]
            if values:
                slave.set_values(values, t0)
        self._propagate(t0, "in initialization mode")
        for name in self.order:
            interrupts.check()
            slave = self.slaves[name]
            try:
                slave.exit_initialization(t0)
            except SimulationError:  # (an FMI 3.0 FMU of ours says so in the status too)
                if not slave.has_error() or slave.status >= 4:  # fatal: the FMU's failure, not the input's
                    raise
            if slave.has_error():  # our slaves build their models here: bad parameter values
                origins = sorted({pv.origin for (c, _), pv in self._values.items() if c == name} - {""})
                source = f" (parameters from {', '.join(origins)})" if origins else ""
                raise UserError(f"{slave.label}: rejected at initialization: {slave.reason()}{source}")
        self._propagate(t0, "after initialization mode")
        self.initialized = True
        self.time = t0

    def _build_units(self) -> None:
        units = {n: _Unit(n, self.slaves[n], self.multiples[n]) for n in self.order}
        outputs: dict[str, list[str]] = {n: [] for n in self.order}
        for _, a, ac, _, _ in self.connections:
            if ac not in outputs[a]:
                outputs[a].append(ac)
        offsets, total = {}, 0
        for n in self.order:
            offsets[n] = total
            total += len(outputs[n])
        self.g = np.zeros(total)
        self._out_index = {}
        for n in self.order:
            u = units[n]
            u.batched = self.batched
            u.g = self.g
            if outputs[n]:
                lo = offsets[n]
                u.out_buf = self.slaves[n].real_buffer(outputs[n], self.g[lo : lo + len(outputs[n])])
                for i, o in enumerate(outputs[n]):
                    self._out_index[(n, o)] = lo + i
        for n in self.order:
            u = units[n]
            mine = [c for c in self.connections if c[3] == n]
            if not mine:
                continue
            names = [c[4] for c in mine]
            u.in_buf = self.slaves[n].real_buffer(names)
            u.in_buf.values[:] = np.nan
            u.raw = np.zeros(len(mine))
            u.src_idx = np.array([self._out_index[(c[1], c[2])] for c in mine], dtype=np.intp)
            u.factor = np.array([c[0].factor for c in mine])
            u.offset = np.array([c[0].offset for c in mine])
            u.transform = bool(np.any(u.factor != 1.0) or np.any(u.offset != 0.0))
            held = [(i, self._held[(n, c[4])]) for i, c in enumerate(mine) if (n, c[4]) in self._held]
            u.held_pos = np.array([i for i, _ in held], dtype=np.intp)
            u.held_val = np.array([v for _, v in held], dtype=float)
            u.links = [(c[0], self.slaves[c[1]]) for c in mine]
        self.units = [units[n] for n in self.order]
        self._algorithm = algo.make(self.algorithm_name, self.units)

    def _propagate(self, t: float, phase: str) -> int:
        for u in self.units:
            u.pull(t)
        for u in self.units:
            if u.in_buf is not None:
                u.in_buf.values[:] = np.nan  # the first pass always sets every connected input
        for npass in range(1, self.max_init_passes + 1):
            changed = None
            for u in self.units:
                if u.in_buf is None:
                    continue
                old = u.in_buf.values.copy()
                u.push(t)
                new = u.in_buf.values
                diff = ~(np.abs(new - old) <= 1e-12 * np.maximum(1.0, np.abs(old)))
                if changed is None and diff.any():
                    i = int(np.flatnonzero(diff)[0])
                    changed = (u.links[i][0].label, old[i], new[i])
                u.pull(t)
            if changed is None:
                return npass
        label, old, new = changed
        raise SimulationError(
            f"initialization ({phase}) did not converge in {self.max_init_passes} passes: "
            f"{label} still changes ({old!r} -> {new!r})",
            time=t,
        )

    # -- running -------------------------------------------------------------------------------
    MAX_STEPS = 10**9  # 1e6 s at 1 ms: weeks of wall time; more is a mistyped stop time or step

    def output_index(self) -> dict[tuple[str, str], int]:
        """Where each connected output ``(component, output)`` sits in the master's output
        vector ``g`` (after initialization; empty before)."""
        return dict(getattr(self, "_out_index", {}))

    def steps_for(self, stop_time: float) -> int:
        """The number of macro steps from the start time to ``stop_time`` (a whole number, at most
        :attr:`MAX_STEPS`)."""
        stop_time = float(stop_time)
        what = f"run length (stop time {stop_time!r} s)"
        if not math.isfinite(stop_time) or stop_time <= self.start_time:
            raise UserError(f"{what} must be a finite time after the start time {self.start_time!r} s")
        if (stop_time - self.start_time) / self.step_size > self.MAX_STEPS:
            raise UserError(
                f"{what}: {(stop_time - self.start_time) / self.step_size:.3g} macro steps of "
                f"{self.step_size!r} s, more than {self.MAX_STEPS:.0e}"
            )
        return self.structure.whole_steps(stop_time - self.start_time, what)

    def run(
        self,
        stop_time: float,
        *,
        observer=None,
        progress: Callable[[int, int, float], None] | None = None,
        progress_every: int | None = None,
        pacer=None,
    ) -> int:
        """Initialize (if not yet) and step to ``stop_time``; returns the macro steps taken.

        ``observer`` (an :class:`orchestrator.core.observer.Observer`) samples at the start and every
        recording interval; ``progress(k, n, t)`` is called every ``progress_every`` steps
        (default: 1 % of the run); ``pacer`` (an :class:`orchestrator.core.realtime.Pacer`) holds
        each step back to the wall clock, its schedule anchored after the first sample. Raises
        :class:`SimulationError` on failure; what was recorded until then stays in the observer.
        """
        n_steps = self.steps_for(stop_time)
        if observer is not None:
            observer.attach(self)
        self.initialize(stop_time)
        if observer is not None:
            observer.sample(self.start_time)
        every = progress_every or max(1, n_steps // 100)
        rec = observer.every if observer is not None else 0
        if pacer is not None:
            pacer.start(self.start_time, self.step_size, n_steps)
        with interrupts.stepping():
            for k in range(n_steps):
                interrupts.check()
                if pacer is not None:
                    pacer.wait(k)
                self.macro_step(n_steps)
                if rec and (k + 1) % rec == 0:
                    observer.sample(self.time)
                if pacer is not None:
                    pacer.done(k)
                if progress is not None and ((k + 1) % every == 0 or k + 1 == n_steps):
                    progress(k + 1, n_steps, self.time)
        return n_steps

    def macro_step(self, n_steps: int) -> float:
        """Take macro step number :attr:`steps_done` of a run of ``n_steps`` (after
        :meth:`initialize`); returns the time reached (s)."""
        k, h = self.steps_done, self.step_size
        self._algorithm.macro_step(k, self.start_time + k * h, h, n_steps)
        self.steps_done = k + 1
        self.time = self.start_time + (k + 1) * h
        return self.time

    # -- rollback (every FMU must declare canGetAndSetFMUstate) ----------------------------------
    def save_state(self) -> ExecutionState:
        """Snapshot every instance and the master; free it with :meth:`free_state`."""
        states = {}
        try:
            for name, slave in self.slaves.items():
                states[name] = slave.get_state()
        except BaseException:
            self.free_state(ExecutionState(self.time, self.steps_done, self.g, states))
            raise
        return ExecutionState(self.time, self.steps_done, self.g.copy(), states)

    def restore_state(self, state: ExecutionState) -> None:
        """Return to ``state`` (the state stays valid: restore it again, or free it)."""
        for name, slave in self.slaves.items():
            slave.set_state(state.fmu_states[name])
        self.g[:] = state.g  # in place: the units' output buffers are views of it
        self.time, self.steps_done = state.time, state.steps_done

    def free_state(self, state: ExecutionState) -> None:
        for name, s in list(state.fmu_states.items()):
            self.slaves[name].free_state(s)
            del state.fmu_states[name]

    def get(self, component: str, name: str):
        """The current value of ``component.name`` (after initialization)."""
        self.variable(component, name)
        return self.slaves[component].get_values([name])[0]

    # -- teardown ------------------------------------------------------------------------------
    def close(self) -> None:
        """Terminate and free every instance and remove the extracted FMUs; never raises."""
        if self.closed:
            return
        with interrupts.holding():  # a Ctrl-C pressed again must not leave instances or folders
            try:
                for slave in self.slaves.values():
                    slave.free()
                if self.structure is not None:
                    self.structure.close()
            finally:
                self._tmp.cleanup()
                self.closed = True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
