"""Simulated robot time: a lockstep clock whose advance steps the simulated robots."""

from __future__ import annotations

import math
import numbers
from typing import Callable


class SimClock:
    """A :class:`robot.interface.Clock` whose time passes only when advanced (simulated).

    Advancing by ``dt`` first steps every subscriber (the simulated robots) by ``dt``, in
    subscription order, then moves the time on; nothing happens in wall time.
    """

    def __init__(self, start: float = 0.0) -> None:
        if not math.isfinite(start):
            raise ValueError(f"clock start must be a finite number of seconds, got {start!r}")
        self._time = float(start)
        self._subscribers: list[Callable[[float], None]] = []

    @property
    def simulated(self) -> bool:
        return True

    def now(self) -> float:
        """Seconds of simulated robot time."""
        return self._time

    def subscribe(self, step: Callable[[float], None]) -> None:
        """Have ``step(dt)`` called on every advance (a simulated robot's physics step)."""
        self._subscribers.append(step)

    def advance(self, dt: float) -> None:
        """Let ``dt`` seconds of robot time pass, stepping every subscriber by ``dt``."""
        if not (isinstance(dt, numbers.Real) and math.isfinite(dt) and dt >= 0.0):
            raise ValueError(f"dt must be a finite number of seconds >= 0, got {dt!r}")
        for step in self._subscribers:
            step(float(dt))
        self._time += float(dt)
