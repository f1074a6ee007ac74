"""The communication time grid ``t_k = t0 + k h``.

Times are always computed from the integer step index, never accumulated (``t += h``
drifts: after 10**6 steps of 1e-3 s from 0.1 s the sum is off by about 1e-10 s, and the
error grows with the number of steps). A requested end time within
:attr:`TimeGrid.snap` of a grid point *is* that grid point, so ``step_to(1.0)`` with
``h = 0.1`` ends on ``t_10`` and not with a 1e-16 s sliver step.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["TimeGrid"]


@dataclass(frozen=True)
class TimeGrid:
    """Fixed communication grid.

    Parameters
    ----------
    t0 : float
        Start time [s].
    h : float
        Communication step [s], > 0.
    snap_fraction : float
        Times closer than ``snap_fraction * h`` to a grid point are taken as that point.
    """

    t0: float
    h: float
    snap_fraction: float = 1e-6

    @property
    def snap(self) -> float:
        return self.snap_fraction * self.h

    def time(self, k: int) -> float:
        """``t0 + k h`` (exact IEEE evaluation of that expression, no accumulation)."""
        return self.t0 + k * self.h

    def index(self, t: float) -> tuple[int, bool]:
        """``(k, on_grid)``: the last grid index with ``t_k <= t`` (within the snap
        tolerance) and whether `t` is (within the tolerance) the grid point ``t_k``."""
        k = math.floor((t - self.t0) / self.h)
        # the floor of a rounded quotient can be one off either way: fix it against t_k
        while self.time(k + 1) <= t + self.snap:
            k += 1
        while self.time(k) > t + self.snap:
            k -= 1
        return k, abs(t - self.time(k)) <= self.snap

    def steps(self, t_start: float, t_end: float) -> int:
        """Number of grid steps from grid point `t_start` to `t_end` (rounded)."""
        return int(round((t_end - t_start) / self.h))
