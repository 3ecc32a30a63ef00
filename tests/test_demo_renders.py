"""The demo's raster stage without rendering: the summary's frame time is a frame time, not a first call."""

from __future__ import annotations

from types import SimpleNamespace

import pytest


def test_the_frame_time_is_the_median_of_the_timed_colour_only_frames_after_a_warm_up(monkeypatch):
    from harness import raster
    from harness.bench import timing
    from harness.demo import renders

    clock = [0.0]
    # Seconds each render takes: the warm-up (a first call: compilation, cache loading), then the timed frames.
    durations = iter([9.0, 0.004, 0.001, 0.003, 0.005, 0.002])
    calls = []

    def render(scene, *, shading, aovs):
        calls.append((scene, shading, tuple(aovs)))
        clock[0] += next(durations)

    monkeypatch.setattr(timing, "time", SimpleNamespace(perf_counter=lambda: clock[0]))
    monkeypatch.setattr(raster, "render", render)
    monkeypatch.setattr(renders, "FRAME_REPEATS", 5)
    assert renders.frame_ms("scene", "gouraud") == pytest.approx(3.0)  # median of 4, 1, 3, 5, 2 ms
    assert calls == [("scene", "gouraud", ())] * 6  # colour only: the warm-up and five timed frames
