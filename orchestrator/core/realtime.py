"""Real-time pacing of a run: :class:`Pacer` holds each macro step back until the wall clock
reaches its simulated start time (scaled by a factor) and says how well the run kept up.

The schedule is anchored at the wall time ``w0`` taken just before the first macro step (after
initialization and the first recording sample): macro step ``k``, which starts at simulated time
``t_k``, starts no earlier than ``w0 + (t_k - t_start) / factor`` (factor 1: the wall clock; 2:
twice as fast as the wall clock; 0.5: half as fast).

**Late.** Step ``k``'s deadline is the wall time of its end, ``w0 + (t_{k+1} - t_start) / factor``.
It is late when it finishes after that deadline, its finish taken after the recording sample and
the stream datagram that follow it (everything the step's simulated interval has to deliver);
its lateness is ``finish - deadline``. A run that falls behind goes on (unless ``strict``): the
schedule stays anchored at ``w0``, so the steps after a late one start at once, without waiting,
until the run is back on schedule; there is no catching up beyond what the schedule implies.
With ``strict`` the first late step raises :class:`~orchestrator.core.errors.SimulationError`.

The wait sleeps (:func:`time.sleep`) until :data:`SPIN_S` before the step's start and spins on
:func:`time.perf_counter` for the rest; a long wait (a slow factor) sleeps in slices of at most
:data:`SLICE_S`, with :func:`orchestrator.core.interrupts.check` between them, so Ctrl-C and
SIGTERM are acted on while the run waits for the clock.
"""

from __future__ import annotations

import math
import time

import numpy as np

from orchestrator.core import interrupts
from orchestrator.core.errors import SimulationError, UserError

__all__ = ["Pacer", "SPIN_S", "SLICE_S", "MAX_SAMPLES"]

SPIN_S = 0.002  # s: a wait shorter than this spins on the clock (a sleep's wake-up stalls the next step)
SLICE_S = 0.1  # s: the longest single sleep (Ctrl-C is acted on between two)
MAX_SAMPLES = 2**22  # per-step compute times kept (32 MiB; 70 min at 1 ms); beyond, the latest


class Pacer:
    """Paces a run at ``factor`` times the wall clock (module docstring).

    Args:
        factor: simulated seconds per wall-clock second, a finite number > 0.
        strict: a late step raises :class:`SimulationError` instead of being counted.
        clock, sleep: the wall clock and the sleep (tests give fakes).

    :class:`~orchestrator.core.execution.Execution` calls :meth:`start` once before the first
    step, then :meth:`wait` before and :meth:`done` after each step; :meth:`stats` says how it
    went (also after a failure or an interrupt).
    """

    def __init__(self, factor: float, strict: bool = False, *, clock=time.perf_counter, sleep=time.sleep):
        check_factor(factor)
        if not isinstance(strict, bool):
            raise UserError(f"realtime_strict: expected true or false, got {strict!r}")
        self.factor = float(factor)
        self.strict = strict
        self._clock, self._sleep = clock, sleep
        self.t_start = 0.0
        self.step_size = 0.0
        self.w0: float | None = None
        self._period = 0.0  # wall seconds per macro step
        self._compute = np.zeros(0)
        self.steps = 0
        self.late_steps = 0
        self.max_lateness = 0.0
        self.max_compute = 0.0
        self._began = 0.0
        self._last = None  # wall time of the last finish

    def start(self, t_start: float, step_size: float, n_steps: int) -> None:
        """Anchor the schedule: now is simulated time ``t_start``; ``n_steps`` steps of
        ``step_size`` s follow."""
        self.t_start, self.step_size = float(t_start), float(step_size)
        self._period = self.step_size / self.factor
        self._compute = np.zeros(max(1, min(int(n_steps), MAX_SAMPLES)))
        self.steps = self.late_steps = 0
        self.max_lateness = self.max_compute = 0.0
        self.w0 = self._last = self._clock()

    def wait(self, k: int) -> None:
        """Return no earlier than step ``k``'s start on the schedule (at once if it is past)."""
        target = self.w0 + k * self._period
        clock = self._clock
        now = clock()
        while target - now > SPIN_S:
            self._sleep(min(target - now - SPIN_S, SLICE_S))
            interrupts.check()
            now = clock()
        while now < target:
            now = clock()
        self._began = now

    def done(self, k: int) -> None:
        """Step ``k`` has finished (its recording sample and datagram included): count it, and
        with ``strict`` raise if it is late."""
        now = self._clock()
        compute = now - self._began
        self._compute[k % len(self._compute)] = compute
        if compute > self.max_compute:
            self.max_compute = compute
        self.steps = k + 1
        self._last = now
        lateness = now - (self.w0 + (k + 1) * self._period)
        if lateness > 0.0:
            self.late_steps += 1
            if lateness > self.max_lateness:
                self.max_lateness = lateness
            if self.strict:
                t = self.t_start + k * self.step_size
                raise SimulationError(
                    f"real time: macro step {k + 1} (t={t:.9g} s to {t + self.step_size:.9g} s) ended "
                    f"{lateness * 1e3:.3g} ms after its deadline at ×{self.factor:g} (it took "
                    f"{compute * 1e3:.3g} ms for a step of {self._period * 1e3:.3g} ms of wall time); "
                    "--realtime-strict stops a run that falls behind",
                    time=t,
                )

    def stats(self) -> dict:
        """What the pacing did, JSON-ready: ``factor``, ``strict``, ``steps``, ``late_steps``,
        ``max_lateness_s``, ``compute_s`` (``median``, ``p99``, ``max`` of the steps' compute
        times, from a step's start to its finish, the wait excluded), ``compute_fraction_p99``
        (the p99 over the wall time of a step), ``achieved_factor`` (simulated time over wall
        time from ``w0`` to the last finish) and ``wall_s`` (that wall time)."""
        n = min(self.steps, len(self._compute))
        kept = self._compute[:n]
        median = float(np.median(kept)) if n else None
        p99 = float(np.percentile(kept, 99)) if n else None
        wall = (self._last - self.w0) if self.w0 is not None else 0.0
        simulated = self.steps * self.step_size
        return {
            "factor": self.factor,
            "strict": self.strict,
            "steps": self.steps,
            "late_steps": self.late_steps,
            "max_lateness_s": self.max_lateness,
            "compute_s": {"median": median, "p99": p99, "max": self.max_compute if n else None},
            "compute_fraction_p99": p99 / self._period if n and self._period > 0 else None,
            "achieved_factor": simulated / wall if self.steps and wall > 0 else None,
            "wall_s": wall,
        }


def check_factor(factor) -> float:
    """``factor`` as a float, or a :class:`UserError` naming ``realtime``."""
    if (
        isinstance(factor, bool)
        or not isinstance(factor, int | float)
        or not (math.isfinite(factor) and factor > 0)
    ):
        raise UserError(
            f"realtime: expected a finite number > 0 (simulated seconds per wall-clock second, "
            f"1 = the wall clock), got {factor!r}"
        )
    return float(factor)


def summary_line(stats: dict) -> str:
    """One line of what the pacing did, for a terminal."""

    def ms(x):
        return "-" if x is None else f"{x * 1e3:.3g} ms"

    c = stats["compute_s"]
    late = stats["late_steps"]
    fell = f"{late} step{'s' if late != 1 else ''} late: the run fell behind" if late else "0 late"
    frac = stats["compute_fraction_p99"]
    achieved = stats["achieved_factor"]
    return (
        f"real time ×{stats['factor']:g}: {stats['steps']} steps, {fell} (max lateness "
        f"{ms(stats['max_lateness_s'])}), compute per step median {ms(c['median'])}, p99 {ms(c['p99'])}, "
        f"max {ms(c['max'])} (p99 {'-' if frac is None else f'{frac * 100:.0f}'} % of the step), "
        f"achieved ×{'-' if achieved is None else f'{achieved:.2f}'}"
    )
