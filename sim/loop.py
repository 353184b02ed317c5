"""One closed loop for every simulated robot: settle, then per control tick sense, act, the physics
sub-steps, log, stop and progress.

A robot's run is a :class:`Plant` (its world, robot, controller and log behind six small methods);
:func:`drive` runs it at the control rate, so the skeleton every closed loop shares is written once.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Generic, TypeVar

S = TypeVar("S")  # what the robot's sensors read at a tick
C = TypeVar("C")  # what its controller commands


class Plant(Generic[S, C]):
    """A simulated robot under control, as :func:`drive` runs it. Every method but :meth:`sense` and
    :meth:`act` has a default: nothing to record before the sub-steps, no stop before the tick limit."""

    def settle(self) -> None:
        """One physics step before the first tick (the robot settling on its springs or tracks)."""
        self.substep()

    def sense(self, t: float) -> S:
        """The state the controller sees at time ``t``."""
        raise NotImplementedError

    def act(self, t: float, state: S) -> C:
        """The controller's step on ``state``, applied to the robot; the command."""
        raise NotImplementedError

    def record(self, t: float, state: S, cmd: C) -> None:
        """What is logged before the physics moves on (what is seen at the tick: a rendered frame)."""

    def substep(self) -> None:
        """One physics step between two ticks (the robot's own forces, then the world's step)."""
        raise NotImplementedError

    def log(self, t: float, state: S, cmd: C) -> None:
        """What is logged once the period's physics has run (a force averaged over its sub-steps)."""

    def stop(self, t: float, state: S) -> bool:
        """Whether the run ends at this tick (it crossed, tipped or diverged)."""
        return False

    def progress(self, t: float, state: S) -> float:
        """How much of the run is done, 0 to 1 (reported every tenth)."""
        return 0.0


def drive(
    plant: Plant[S, C],
    *,
    settle_steps: int,
    ticks: int,
    substeps: int,
    tick_time: Callable[[int], float],
    progress: Callable[[str], None] | None = None,
    label: str = "",
    of: str = "the route",
) -> int:
    """Run ``plant``: ``settle_steps`` physics steps, then up to ``ticks`` control ticks at the times
    ``tick_time(k)``, each followed by ``substeps`` physics steps; returns the ticks run. ``progress``
    hears ``label: 40% of <of>, t = ...`` each time another tenth is done."""
    for _ in range(settle_steps):
        plant.settle()
    next_report = 0.1
    for k in range(ticks):
        t = tick_time(k)
        state = plant.sense(t)
        cmd = plant.act(t, state)
        plant.record(t, state, cmd)
        for _ in range(substeps):
            plant.substep()
        plant.log(t, state, cmd)
        if plant.stop(t, state):
            return k + 1
        if progress is not None and (done := plant.progress(t, state)) >= next_report:
            progress(f"{label}: {100 * done:3.0f}% of {of}, t = {t:5.1f} s")
            while next_report <= done:
                next_report += 0.1
    return ticks
