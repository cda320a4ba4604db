"""The searches of the tuning drivers (:mod:`benchmarks.tune_dmpc`, :mod:`benchmarks.reach_mpc`):
a coordinate pattern search and the Pareto filter of their figures."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["coordinate_search", "pareto_mask", "scale_move", "unit_cube_move"]


def unit_cube_move(x: np.ndarray, i: int, sign: float, step: float) -> np.ndarray:
    """``x`` with coordinate ``i`` moved by ``sign·step``, clipped to the unit cube."""
    v = x.copy()
    v[i] = min(1.0, max(0.0, v[i] + sign * step))
    return v


def scale_move(x: np.ndarray, i: int, sign: float, factor: float) -> np.ndarray:
    """``x`` with coordinate ``i`` multiplied (``sign`` > 0) or divided by ``factor``."""
    v = x.copy()
    v[i] = x[i] * (factor if sign > 0 else 1.0 / factor)
    return v


def coordinate_search(
    evaluate: Callable[[list[np.ndarray], int], list[float]],
    u0,
    m0: float,
    rounds: int,
    step: float = 0.125,
    *,
    move: Callable[[np.ndarray, int, float, float], np.ndarray] = unit_cube_move,
    refine: Callable[[float], float] = lambda step: step / 2.0,
    minimise: bool = False,
):
    """Coordinate pattern search from ``u0`` (score ``m0``): each round, every coordinate moved
    up and down by ``step`` (``move(u, i, ±1, step)``; moves that change nothing or repeat one
    are dropped) and scored by ``evaluate(moves, round index)`` (a list of scores); the best move
    is taken if it improves on the current score, else the step is refined (``refine``).
    Maximises, or minimises with ``minimise``. Defaults: additive steps in the unit cube, halved.
    Returns (u, score, log): per round ``round``, ``step``, ``best_move`` (its score) and
    ``improved``."""
    u, m, log = np.asarray(u0, dtype=float), m0, []
    pick = np.argmin if minimise else np.argmax
    for r in range(rounds):
        moves = []
        for i in range(len(u)):
            for sign in (1.0, -1.0):
                v = move(u, i, sign, step)
                if not np.array_equal(v, u) and not any(np.array_equal(v, w) for w in moves):
                    moves.append(v)
        scores = evaluate(moves, r)
        i = int(pick(scores))
        improved = bool(scores[i] < m) if minimise else bool(scores[i] > m)
        log.append({"round": r + 1, "step": step, "best_move": scores[i], "improved": improved})
        if improved:
            u, m = moves[i], scores[i]
        else:
            step = refine(step)
    return u, m, log


def pareto_mask(points: np.ndarray) -> np.ndarray:
    """Rows of ``points`` (larger is better in every column) that no other row dominates."""
    keep = np.ones(len(points), dtype=bool)
    for i, p in enumerate(points):
        dominated = np.all(points >= p, axis=1) & np.any(points > p, axis=1)
        keep[i] = not dominated.any()
    return keep
