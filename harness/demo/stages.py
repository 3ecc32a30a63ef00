"""The demo's stages: what each tells ``progress`` as it goes, and how long each took."""

from __future__ import annotations

import time
from collections.abc import Callable

#: ``progress(stage, done, total)``: told when a stage starts (done = 0), at each step, and when a stage
#: learns its true size.
Progress = Callable[[str, int, int], None]


class Stages:
    """The demo's stages: how long each took (``times``), and what to tell ``progress`` as they go."""

    def __init__(self, progress: Progress | None = None):
        self.report = progress or (lambda stage, done, total: None)
        self.times: dict[str, float] = {}

    def stage(self, name: str, total: int) -> Stage:
        """Start stage ``name`` of ``total`` steps; call the result as each step is done."""
        return Stage(self, name, total)


class Stage:
    """One stage of :class:`Stages`: ``stage()`` marks a step done, ``resize()`` corrects the step count."""

    def __init__(self, stages: Stages, name: str, total: int):
        self.stages, self.name, self.total, self.done = stages, name, total, 0
        self.start = time.perf_counter()
        stages.report(name, 0, total)

    def __call__(self) -> None:
        self.done += 1
        self.total = max(self.total, self.done)
        self.stages.report(self.name, self.done, self.total)
        self.stages.times[self.name] = time.perf_counter() - self.start

    def resize(self, total: int) -> None:
        self.total = total
        self.stages.report(self.name, self.done, total)
