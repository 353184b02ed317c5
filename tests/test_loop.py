"""The one closed-loop driver every simulated robot plugs into (sim/loop.py): its order per tick,
its stop, its progress."""

from __future__ import annotations

from sim.loop import Plant, drive


class Recorder(Plant[int, str]):
    """A plant that writes down every call; it stops at the tick ``stop_at``."""

    def __init__(self, stop_at: int | None = None) -> None:
        self.calls: list[str] = []
        self.steps = 0
        self.stop_at = stop_at

    def substep(self) -> None:
        self.steps += 1
        self.calls.append("substep")

    def sense(self, t: float) -> int:
        self.calls.append(f"sense {t:g}")
        return self.steps

    def act(self, t: float, state: int) -> str:
        self.calls.append(f"act {state}")
        return f"cmd{state}"

    def record(self, t: float, state: int, cmd: str) -> None:
        self.calls.append(f"record {cmd}")

    def log(self, t: float, state: int, cmd: str) -> None:
        self.calls.append(f"log {cmd} after {self.steps}")

    def stop(self, t: float, state: int) -> bool:
        return self.stop_at is not None and t >= self.stop_at

    def progress(self, t: float, state: int) -> float:
        return t / 4


def test_a_tick_senses_acts_records_steps_the_physics_then_logs():
    p = Recorder()
    assert drive(p, settle_steps=2, ticks=2, substeps=3, tick_time=float) == 2
    assert p.calls == [
        "substep",
        "substep",  # settling: the default settle is one physics step
        "sense 0",
        "act 2",
        "record cmd2",
        "substep",
        "substep",
        "substep",
        "log cmd2 after 5",  # the period's physics is in the log
        "sense 1",
        "act 5",
        "record cmd5",
        "substep",
        "substep",
        "substep",
        "log cmd5 after 8",
    ]


def test_a_stop_ends_the_run_at_its_tick_and_progress_is_told_each_tenth():
    said: list[str] = []
    p = Recorder(stop_at=3)
    assert drive(p, settle_steps=0, ticks=10, substeps=1, tick_time=float, progress=said.append, label="x") == 4
    assert p.calls[-1] == "log cmd3 after 4"
    assert said == ["x:  25% of the route, t =   1.0 s", "x:  50% of the route, t =   2.0 s"]
