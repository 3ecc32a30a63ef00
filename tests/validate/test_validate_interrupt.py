"""Ctrl-C or SIGTERM while ``harness validate`` waits for the renderer: it stops the renderer it started (its
whole process group) and exits 130 or 143 with one line, leaving no renderer behind and no result half-written.

The renderer is a script that writes its pid and sleeps; the signals are real, sent to a real process group.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import cli_processes
import psutil
import pytest
from validate_support import SIZE, SIZE_ARG

from harness.raster import render
from harness.scene.catalog import resolve_scene, with_size
from harness.validate import load_reference
from harness.validate.runner import STOP_GRACE_S
from harness.vocabulary import GEOMETRIES

SCENE = "specular_sphere"
#: How long validate may take to start the renderer: start-up, imports, our render of the small scene (its
#: kernels from numba's cache), the references from the cache.
START_TIMEOUT_S = 120.0
#: How long validate may take to exit after the signal: the renderer dies of SIGTERM at once, so well within
#: its grace; room for a slow, shared machine.
EXIT_TIMEOUT_S = STOP_GRACE_S + 10.0


@pytest.fixture
def cached_references(reference_cache) -> Path:
    """The reference cache, holding the scene's references at the tests' size (so that validate renders none),
    and the rasterizer's kernels in numba's cache after our render here (validate's process would otherwise
    compile them before it starts the renderer: minutes on a shared machine)."""
    scene = with_size(resolve_scene(SCENE), SIZE)
    for geometry in GEOMETRIES:
        load_reference(scene, geometry, cache_dir=reference_cache)
    render(scene, shading="phong")
    return reference_cache


def _sleeping_renderer(tmp_path: Path) -> tuple[str, Path]:
    """A renderer command that begins its image, writes its pid to a file, then sleeps for a minute; and that
    file."""
    pid_file = tmp_path / "renderer.pid"
    script = tmp_path / "sleeper.py"
    script.write_text("import os, sys, time\nopen(sys.argv[2], 'wb').write(b'v/1\\x01')\n"
                      f"open({str(pid_file)!r}, 'w').write(str(os.getpid()))\ntime.sleep(60)\n")
    return f"{{python}} {script} {{scene}} {{out}}", pid_file


@pytest.mark.parametrize(("signum", "status", "word"), [(signal.SIGINT, 130, "interrupted"),
                                                        (signal.SIGTERM, 143, "terminated")])
def test_signal_while_the_renderer_runs_stops_it_and_exits_with_one_line(cached_references, tmp_path, signum,
                                                                        status, word):
    command, pid_file = _sleeping_renderer(tmp_path)
    out = tmp_path / "validate"
    run = cli_processes.start("validate", "--cmd", command, "--scenes", SCENE, "--shading", "phong", "--size",
                              SIZE_ARG, "--cache", cached_references, "--out", out)
    deadline = time.monotonic() + START_TIMEOUT_S
    while not (pid_file.is_file() and pid_file.read_text()) and time.monotonic() < deadline and run.poll() is None:
        time.sleep(0.05)
    if not (pid_file.is_file() and pid_file.read_text()):
        os.killpg(run.pid, signal.SIGKILL)
        pytest.fail(f"validate did not start the renderer within {START_TIMEOUT_S} s: {run.communicate()[1]}")
    renderer = psutil.Process(int(pid_file.read_text()))
    if signum == signal.SIGINT:
        os.killpg(run.pid, signum)  # Ctrl-C: to the terminal's whole foreground group (the renderer has its own)
    else:
        run.send_signal(signum)  # kill PID: to validate alone
    try:
        stdout, stderr = run.communicate(timeout=EXIT_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        os.killpg(run.pid, signal.SIGKILL)
        stdout, stderr = run.communicate()
    left_running = renderer.is_running() and renderer.status() != psutil.STATUS_ZOMBIE
    if left_running:
        renderer.kill()
    assert (run.returncode, stdout, stderr) == (status, "", f"harness: {word}\n")
    assert not left_running
    assert not (out / "validate.json").exists()
    assert not list((out / "cases").glob("*/render.*"))  # the image it had begun
