"""Ctrl-C in a Mitsuba render: the CLI exits 130 with one line, promptly, and Mitsuba says nothing; a
library caller gets the ``KeyboardInterrupt`` itself, not the exception Dr.Jit or Mitsuba wraps it in."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import cli_processes
import pytest

from harness import plugins
from harness.mitsuba import render as mitsuba_render
from harness.scene import load_scene

ROOT = Path(__file__).resolve().parents[2]
#: A path-mode scene of the canonical set (its materials conserve energy, as path mode requires).
PATH_SCENE = ROOT / "scenes" / "directional_scene.toml"
#: Samples per pixel of the render that is interrupted: at 160x120, minutes of rendering on any machine, so
#: that the signal comes in the middle of it.
LONG_SPP = 16384
#: How long the CLI may take to exit after Ctrl-C in a render: it acts between two calls of
#: mitsuba_render.SAMPLES_PER_CALL samples, about half a second each here; ten times that for a slower,
#: shared machine.
INTERRUPT_TIMEOUT_S = 5.0
#: How long a short render may take from process start to exit (imports, LLVM, kernel compilation).
START_TIMEOUT_S = 120.0


def _render(out: Path, spp: int) -> subprocess.Popen:
    return cli_processes.start("render", PATH_SCENE, "--mode", "path", "--spp", spp, "--out", out)


def test_ctrl_c_in_a_path_render_exits_130_with_one_line_within_a_call(tmp_path):
    # The same command at 2 spp (the same sampler, so the same kernel) measures how long the process takes
    # to get into its render: start-up, imports, scene loading; writing its two small files is quick.
    start = time.monotonic()
    short = _render(tmp_path / "short.exr", 2)
    short.communicate(timeout=START_TIMEOUT_S)
    assert short.returncode == 0
    into_the_render = time.monotonic() - start + 1.0

    run = _render(tmp_path / "long.exr", LONG_SPP)
    time.sleep(into_the_render)
    os.killpg(run.pid, signal.SIGINT)  # Ctrl-C: to the whole foreground group
    interrupted = time.monotonic()
    stdout, stderr = cli_processes.finish(run, INTERRUPT_TIMEOUT_S,
                                          f"still rendering {INTERRUPT_TIMEOUT_S} s after Ctrl-C")
    assert (run.returncode, stdout, stderr) == (130, "", "harness: interrupted\n"), \
        f"after {time.monotonic() - interrupted:.2f} s"
    assert not (tmp_path / "long.exr").exists()


def test_interrupt_while_mitsuba_traces_our_integrator_is_raised_as_itself(monkeypatch):
    import mitsuba as mi

    def interrupted(*args):  # as Ctrl-C lands while Dr.Jit traces the BSDF
        raise KeyboardInterrupt

    scene = load_scene(ROOT / "scenes" / "specular_sphere.toml")
    mitsuba_render.render_scene(scene)  # selects the variant; Mitsuba's log level is its default
    level = mi.log_level()
    monkeypatch.setattr(plugins.phong, "specular_factor", interrupted)
    with pytest.raises(KeyboardInterrupt) as caught:
        mitsuba_render.render_scene(scene)
    assert caught.type is KeyboardInterrupt  # not dr.custom's RuntimeError
    assert mi.log_level() == level  # quiet only during the render


def test_interrupt_in_a_plugin_constructor_is_raised_as_itself(monkeypatch):
    scene = load_scene(ROOT / "scenes" / "specular_sphere.toml")
    mitsuba_render.render_scene(scene)
    bsdf = plugins.phong.plugin_class()

    def interrupted(self):  # as Ctrl-C lands while Mitsuba constructs the BSDF
        raise KeyboardInterrupt

    monkeypatch.setattr(bsdf, "_update", interrupted)
    with pytest.raises(KeyboardInterrupt) as caught:
        mitsuba_render.load(scene)
    assert caught.type is KeyboardInterrupt  # not the loader's RuntimeError holding the traceback text
