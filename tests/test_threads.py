"""The rasterizer's thread runner: every item once, whatever the threads; frames identical on any count."""

import threading

import numpy as np
import pytest

from harness import threads
from harness.raster import render
from harness.scene import load_scene


def _recording_kernel():
    seen: list[int] = []
    callers: set[str] = set()
    lock = threading.Lock()

    def kernel(start, stop, out):
        with lock:
            seen.extend(range(start, stop))
            callers.add(threading.current_thread().name)
        out[start:stop] += 1

    return kernel, seen, callers


@pytest.mark.parametrize("count", [0, 1, 7, 100, 4097])
@pytest.mark.parametrize("grain", [1, 16, 5000])
@pytest.mark.parametrize("workers", ["1", "2", "5"])
def test_run_hands_every_item_to_exactly_one_chunk(monkeypatch, count, grain, workers):
    monkeypatch.setenv("NUMBA_NUM_THREADS", workers)
    kernel, seen, _ = _recording_kernel()
    out = np.zeros(count, np.int64)
    threads.run(kernel, count, out, grain=grain)
    assert sorted(seen) == list(range(count))
    assert (out == 1).all()


def test_run_uses_the_other_threads_only_when_there_is_enough_work(monkeypatch):
    monkeypatch.setenv("NUMBA_NUM_THREADS", "2")
    kernel, _, callers = _recording_kernel()
    threads.run(kernel, 10, np.zeros(10, np.int64), grain=16)  # one chunk: this thread alone
    assert callers == {threading.current_thread().name}


def test_a_failing_chunk_reaches_the_caller_and_no_thread_takes_another(monkeypatch):
    monkeypatch.setenv("NUMBA_NUM_THREADS", "2")
    started: list[int] = []

    def kernel(start, stop):
        started.append(start)
        raise ZeroDivisionError(f"chunk at {start}")

    with pytest.raises(ZeroDivisionError, match="^chunk at"):
        threads.run(kernel, 8, grain=1)
    assert len(started) <= 2  # each thread failed on its first chunk and took no other of the 8


def test_limited_caps_the_threads_inside_the_block_and_restores_them(monkeypatch):
    monkeypatch.setenv("NUMBA_NUM_THREADS", "4")
    assert threads.thread_count() == 4
    with threads.limited(1):
        assert threads.thread_count() == 1
        kernel, _, callers = _recording_kernel()
        threads.run(kernel, 1000, np.zeros(1000, np.int64))
        assert callers == {threading.current_thread().name}
    assert threads.thread_count() == 4
    with threads.limited(64):
        assert threads.thread_count() == 4


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_frames_are_the_same_bits_on_any_number_of_threads(monkeypatch, scenes_dir, shading):
    scene = load_scene(scenes_dir / "teapot.toml")
    frames = []
    for workers in ("1", "2", "5"):
        monkeypatch.setenv("NUMBA_NUM_THREADS", workers)
        result = render(scene, shading=shading, ssaa=2)
        frames.append((result.rgb, result.aovs))
    for rgb, aovs in frames[1:]:
        np.testing.assert_array_equal(rgb, frames[0][0])
        for name, image in aovs.items():
            np.testing.assert_array_equal(image, frames[0][1][name])


@pytest.mark.parametrize("workers", ["1", "3"])
def test_each_chunk_gets_scratch_of_its_own(monkeypatch, workers):
    monkeypatch.setenv("NUMBA_NUM_THREADS", workers)
    scratches = []

    def kernel(start, stop, out, scratch):
        (buffer,) = scratch
        assert not buffer.any()  # fresh: no other chunk wrote it
        buffer[:] = start
        scratches.append(buffer)
        out[start:stop] = stop - start

    out = np.zeros(64, np.int64)
    threads.run(kernel, 64, out, grain=4, scratch=lambda: (np.zeros(1),))
    assert len({id(buffer) for buffer in scratches}) == len(scratches) >= int(workers)
    assert out.all()
