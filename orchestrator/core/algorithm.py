"""Co-simulation algorithms over a fixed macro step ``H``: Gauss-Seidel, Jacobi and ordered
Jacobi, each with per-component step multiples, and the dependency order derived from the
connection graph and the FMUs' ``ModelStructure`` output dependencies.

The algorithms drive *units* (one per component, built by :mod:`orchestrator.core.execution`) with
three operations: ``push(t)`` reads the current outputs of the unit's producers, applies the
connections' linear transformations and overrides, checks the values are finite and sets the
unit's inputs in one batched ``fmi2SetReal``; ``step(t, h)`` is ``fmi2DoStep``; ``pull(t)`` reads
the unit's connected outputs in one batched ``fmi2GetReal`` into the shared output vector
(``t`` is then the end of the unit's step, for messages).

Macro step ``k`` goes from ``t_k = t0 + k·H`` to ``t_{k+1}``. A unit with multiple ``m`` takes
part only when ``k % m == 0``, then with a step of ``m·H`` (cut short at the stop time); in
between its inputs are not set and its outputs are held.

- **Gauss-Seidel**: units are pushed, stepped and pulled one after the other in :func:`order`;
  a unit sees the outputs its producers have at that moment: ``t_{k+1}`` for producers earlier in
  the order (already stepped), ``t_k`` for later ones.
- **Jacobi**: all due units are pushed (every input from the outputs at ``t_k``), then all are
  stepped, then all are pulled. What libcosim's fixed-step algorithm and our container FMU do.
- **Ordered Jacobi** (``jacobi-ordered``): all due units are stepped with the inputs set at the
  end of the last macro step and pulled; then, at ``t_{k+1}``, the units due next are pushed in
  dependency order (:func:`order`) and each is pulled again right after its push, so an output
  that depends directly on inputs is re-read after its new inputs are set. Every unit starts a
  step with inputs consistent at its start. What OMSimulator's weakly coupled master
  (``oms_solver_wc_ma``) does.
"""

from __future__ import annotations

import graphlib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from orchestrator.core.errors import UserError

__all__ = [
    "Link",
    "GaussSeidel",
    "Jacobi",
    "OrderedJacobi",
    "ALGORITHMS",
    "order",
    "find_algebraic_loop",
    "make",
]


@dataclass(frozen=True)
class Link:
    """One connection at variable level: ``producer.output -> consumer.input``."""

    producer: str
    output: str
    consumer: str
    input: str


def find_algebraic_loop(
    links: Iterable[Link], feedthrough: dict[str, dict[str, set[str]]]
) -> list[str] | None:
    """A cycle made only of connections and direct-feedthrough dependencies, as variable names
    (``comp.var``, first = last), or ``None``.

    ``feedthrough[comp][output]`` is the set of inputs of ``comp`` that ``output`` depends on.
    """
    graph: dict[str, list[str]] = {}
    for link in links:
        graph.setdefault(f"{link.producer}.{link.output}", []).append(f"{link.consumer}.{link.input}")
    for comp, outputs in feedthrough.items():
        for out, inputs in outputs.items():
            for inp in sorted(inputs):
                graph.setdefault(f"{comp}.{inp}", []).append(f"{comp}.{out}")
    sorter = graphlib.TopologicalSorter()
    for node, successors in graph.items():
        sorter.add(node)
        for nxt in successors:
            sorter.add(nxt, node)  # nxt comes after node
    try:
        sorter.prepare()
    except graphlib.CycleError as exc:
        return list(exc.args[1])  # each node feeds the next, first = last
    return None


def order(
    components: Sequence[str],
    links: Iterable[Link],
    feedthrough: dict[str, dict[str, set[str]]],
    given: Sequence[str] | None = None,
) -> list[str]:
    """The Gauss-Seidel order: ``given`` (the SSD's ExecutionOrder annotation) if any, checked
    against the binding links below (a violation is an error naming the link), else derived.

    A link whose producer output depends directly on a connected input of its producer is
    *binding*: the producer goes first, so the consumer sees the output for this communication
    point's inputs. Other links (from state outputs) only weigh: among the components whose
    binding producers are all placed, the next is the one with the fewest links from components
    not yet placed (the links whose values it will see one step late), ties in document order.
    Should binding links alone form a cycle that is not an algebraic loop (possible when
    feedthrough runs through different variables), the component with the fewest binding links
    from unplaced components goes next.

    The derived order is a heuristic; which way a non-binding cycle is cut is a modelling choice
    the SSD can make explicit. Our SSDs place a sampled controller before the vehicle: it then
    samples the vehicle's state at the sample instant and its forces act from that instant.
    """
    links = list(links)
    connected: dict[str, set[str]] = {}
    for link in links:
        connected.setdefault(link.consumer, set()).add(link.input)
    rank = {c: i for i, c in enumerate(components)}

    def binding(link: Link) -> bool:
        deps = feedthrough.get(link.producer, {}).get(link.output, set())
        return bool(deps & connected.get(link.producer, set())) and link.producer != link.consumer

    hard = {c: set() for c in components}  # consumer -> producers that must come first
    soft = {c: {} for c in components}  # consumer -> producer -> number of links
    for link in links:
        if link.producer == link.consumer:
            continue
        if binding(link):
            hard[link.consumer].add(link.producer)
        soft[link.consumer][link.producer] = soft[link.consumer].get(link.producer, 0) + 1
    if given is not None:
        if sorted(given) != sorted(components):
            raise UserError(f"execution order {list(given)} does not list each component once")
        position = {c: i for i, c in enumerate(given)}
        for link in links:
            if binding(link) and position[link.producer] > position[link.consumer]:
                raise UserError(
                    f"execution order puts {link.consumer} before {link.producer}, but "
                    f"{link.producer}.{link.output} -> {link.consumer}.{link.input} is direct feedthrough"
                )
        return list(given)
    placed: list[str] = []
    remaining = set(components)
    while remaining:
        ready = [c for c in remaining if not (hard[c] & remaining)]
        if not ready:  # binding links form a cycle: break it where it costs the fewest
            ready = [min(remaining, key=lambda c: (len(hard[c] & remaining), rank[c]))]

        def late(c: str) -> int:
            return sum(n for p, n in soft[c].items() if p in remaining and p != c)

        best = min(ready, key=lambda c: (late(c), rank[c]))
        placed.append(best)
        remaining.remove(best)
    return placed


class _Algorithm:
    name = ""
    ordered = False  # whether ``units`` must come in :func:`order`
    # whether a direct-feedthrough output a unit gets answers its producer's inputs at the start of
    # the unit's step (with every multiple 1): Gauss-Seidel and ordered Jacobi, not Jacobi
    fresh = False

    def __init__(self, units: Sequence):
        self.units = list(units)

    def macro_step(self, k: int, t: float, h: float, n_steps: int) -> None:
        raise NotImplementedError

    @staticmethod
    def _size(unit, k: int, h: float, n_steps: int) -> float:
        return min(unit.multiple, n_steps - k) * h


class GaussSeidel(_Algorithm):
    """Sequential: push, step and pull each due unit in turn (``units`` in Gauss-Seidel order)."""

    name = "gauss-seidel"
    ordered = True
    fresh = True

    def macro_step(self, k: int, t: float, h: float, n_steps: int) -> None:
        for u in self.units:
            if k % u.multiple == 0:
                size = self._size(u, k, h, n_steps)
                u.push(t)
                u.step(t, size)
                u.pull(t + size)


class Jacobi(_Algorithm):
    """Parallel: push all due units from the outputs at ``t_k``, step them all, pull them all."""

    name = "jacobi"

    def macro_step(self, k: int, t: float, h: float, n_steps: int) -> None:
        due = [u for u in self.units if k % u.multiple == 0]
        for u in due:
            u.push(t)
        sizes = [self._size(u, k, h, n_steps) for u in due]
        for u, size in zip(due, sizes, strict=True):
            u.step(t, size)
        for u, size in zip(due, sizes, strict=True):
            u.pull(t + size)


class OrderedJacobi(_Algorithm):
    """Step all due units with the inputs they hold, pull them all; then push and re-pull the
    units due next in dependency order (``units`` in :func:`order`)."""

    name = "jacobi-ordered"
    ordered = True
    fresh = True

    def macro_step(self, k: int, t: float, h: float, n_steps: int) -> None:
        due = [u for u in self.units if k % u.multiple == 0]
        sizes = [self._size(u, k, h, n_steps) for u in due]
        for u, size in zip(due, sizes, strict=True):
            u.step(t, size)
        for u, size in zip(due, sizes, strict=True):
            u.pull(t + size)
        after, t1 = k + 1, t + h
        for u in self.units:  # the inputs of the next step (and the outputs recorded at t1)
            if after % u.multiple == 0 or after == n_steps:
                u.push(t1)
                u.pull(t1)


ALGORITHMS = {"gauss-seidel": GaussSeidel, "jacobi": Jacobi, "jacobi-ordered": OrderedJacobi}


def make(name: str, units: Sequence) -> _Algorithm:
    """The algorithm called ``name`` (a key of :data:`ALGORITHMS`) over ``units``."""
    try:
        return ALGORITHMS[name](units)
    except KeyError:
        raise UserError(f"unknown algorithm {name!r}; choose one of {', '.join(ALGORITHMS)}") from None
