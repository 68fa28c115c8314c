"""Covisibility repair (paper, Section 3.2 and Algorithm 1, lines 8-10).

While the online covisibility graph (edges ``c_ij > 0.25``) is not connected, every view outside
its largest component is moved toward the repair target (the wide end of its model's FoV range, a
square aspect, no tilt, a centred principal point: ``camera_models.manifold.repair_step``) and
re-rendered, and the graph is re-tested. The steps are 0.5, 0.8 and 1.0 *of the remaining way*
(Algorithm 1), which is 0.5, 0.9 and 1.0 *of the whole way* (the appendix text): the
two descriptions agree. A tuple still disconnected after the last step is rejected.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from lenscope.camera_models.manifold import CameraDraw, ManifoldConfig, repair_step
from lenscope.train.engine.covis_online import EDGE, CheckView, components, covisibility_matrix

FRACTIONS = (0.5, 0.8, 1.0)


def cumulative_fractions(fractions: tuple[float, ...] = FRACTIONS) -> list[float]:
    """Share of the whole way covered after each step of ``fractions`` (each of the remaining way)."""
    out, done = [], 0.0
    for f in fractions:
        done += f * (1.0 - done)
        out.append(done)
    return out


def repair(checks: list[CheckView], draws: list[CameraDraw], rerender: Callable[[int, CameraDraw], CheckView],
           fractions: tuple[float, ...] = FRACTIONS, edge: float = EDGE,
           manifold: ManifoldConfig = ManifoldConfig()) -> tuple[bool, np.ndarray, list[int], list[CameraDraw], list[CheckView]]:
    """Repair a tuple in place of its lists; returns ``(connected, c, steps, draws, checks)``.

    ``rerender(i, draw)`` renders view ``i`` again for a new draw (96 px check view). ``steps[i]``
    counts the repair steps view ``i`` took.
    """
    draws, checks = list(draws), list(checks)
    steps = [0] * len(draws)
    c = covisibility_matrix(checks)
    for f in fractions:
        comps = components(c, edge)
        if len(comps) == 1:
            break
        for i in (i for comp in comps[1:] for i in comp):
            draws[i] = repair_step(draws[i], f, config=manifold)
            checks[i] = rerender(i, draws[i])
            steps[i] += 1
        c = covisibility_matrix(checks)
    return len(components(c, edge)) == 1, c, steps, draws, checks
