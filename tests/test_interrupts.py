"""Ctrl-C and SIGTERM (harness.interrupts): deferred to the end of a block, a second one ends the process at
once, a worker told to stop ends at once; none of them leaves the temporary of an atomic write behind. And
the CLI reports an interrupt that an extension wrapped as what it is."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from harness import cli, interrupts
from harness.cli import render as render_verbs

ROOT = Path(__file__).resolve().parent.parent
#: How long a Python process without Mitsuba may take to start, signal itself and exit.
PROCESS_TIMEOUT_S = 30.0


def _signal_self(signum: int) -> None:
    """Send ``signum`` to this process, and give Python the bytecodes it needs to run the handler."""
    os.kill(os.getpid(), signum)
    for _ in range(10_000):
        pass


@pytest.mark.parametrize(("signum", "status", "word"), [(signal.SIGINT, 130, "interrupted"),
                                                        (signal.SIGTERM, 143, "terminated")])
def test_signal_inside_a_deferred_block_is_raised_when_the_block_ends(signum, status, word):
    finished = False
    with interrupts.handled(), pytest.raises(KeyboardInterrupt):
        with interrupts.deferred():
            _signal_self(signum)
            finished = True
    assert finished
    assert (interrupts.exit_status(), interrupts.describe()) == (status, word)


def test_signal_outside_a_deferred_block_is_raised_at_once():
    reached = False
    with interrupts.handled(), pytest.raises(KeyboardInterrupt):
        _signal_self(signal.SIGINT)
        reached = True
    assert not reached


def test_handlers_are_restored_after_the_block():
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    with interrupts.handled():
        pass
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before


def test_worker_ignores_ctrl_c_between_tasks_and_is_interrupted_inside_one():
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    try:
        interrupts.install_worker()
        _signal_self(signal.SIGINT)  # idle: stopping the pool is the driver's business
        with pytest.raises(KeyboardInterrupt), interrupts.worker_task():
            _signal_self(signal.SIGINT)
    finally:
        signal.signal(signal.SIGINT, before[0])
        signal.signal(signal.SIGTERM, before[1])


def _run_python(code: str, tmp_path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code), str(tmp_path)], cwd=ROOT,
                          env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True, text=True,
                          timeout=PROCESS_TIMEOUT_S)


# In the child: an atomic write of tmp_path/image.exr in progress when the signals come.
_WRITE_IN_PROGRESS = """
    import os, signal, sys
    from pathlib import Path
    from harness import interrupts
    from harness.atomic import atomic_path

    def signal_self(signum):
        os.kill(os.getpid(), signum)
        for _ in range(10_000):
            pass
"""


def test_second_ctrl_c_while_the_first_is_deferred_ends_the_process_without_its_temporaries(tmp_path):
    result = _run_python(_WRITE_IN_PROGRESS + """
    with interrupts.handled(), interrupts.deferred(), atomic_path(Path(sys.argv[1], "image.exr")) as tmp:
        tmp.write_bytes(b"half an image")
        signal_self(signal.SIGINT)
        signal_self(signal.SIGINT)
        print("not reached")
    """, tmp_path)
    assert (result.returncode, result.stdout, result.stderr) == (130, "", "harness: interrupted\n")
    assert list(tmp_path.iterdir()) == []


def test_sigterm_ends_a_worker_at_once_without_its_temporaries(tmp_path):
    result = _run_python(_WRITE_IN_PROGRESS + """
    interrupts.install_worker()
    with interrupts.deferred(), atomic_path(Path(sys.argv[1], "image.exr")) as tmp:
        tmp.write_bytes(b"half an image")
        signal_self(signal.SIGTERM)
        print("not reached")
    """, tmp_path)
    assert (result.returncode, result.stdout, result.stderr) == (143, "", "")
    assert list(tmp_path.iterdir()) == []


def test_cli_reports_an_interrupt_an_extension_wrapped_as_interrupted(monkeypatch, capsys):
    def wrapped(args):  # as dr.custom or an extension's import re-raises a KeyboardInterrupt
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as interrupt:
            raise RuntimeError("drjit.custom(): error while performing a custom operation") from interrupt

    monkeypatch.setattr(render_verbs, "cmd_doctor", wrapped)
    assert cli.main(["doctor"]) == 130
    assert capsys.readouterr().err == "harness: interrupted\n"


def test_a_second_ctrl_c_during_the_clis_shutdown_lets_it_exit_with_130(tmp_path):
    """After the first Ctrl-C has unwound ``main``, the process may still be joining worker processes at exit
    (multiprocessing's exit handler): a second Ctrl-C then must not kill it by SIGINT (with a traceback from
    the exit handler): the handlers finish and the status is 130."""
    result = _run_python("""
    import atexit, os, signal, sys, time
    from harness import cli
    from harness.cli import render as verbs

    def joining_workers():  # an exit handler that takes its time, and the user presses Ctrl-C again
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.5)

    def doctor(args):
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(10_000):
            pass

    atexit.register(joining_workers)
    verbs.cmd_doctor = doctor
    sys.exit(cli.main(["doctor"]))
    """, tmp_path)
    assert (result.returncode, result.stderr) == (130, "harness: interrupted\n")


def test_python_m_exits_with_mains_status_after_a_keyboard_interrupt_an_extension_saw(tmp_path):
    """CPython ends a ``-m`` run by SIGINT when a KeyboardInterrupt was raised in code run through PyRun_*,
    however handled since; ``harness.cli.__main__`` clears that, so the status is the one main returned."""
    (tmp_path / "sitecustomize.py").write_text(textwrap.dedent("""\
        import ctypes
        import harness.cli

        def main(run=harness.cli.main):  # main, then such a KeyboardInterrupt
            status = run()
            ctypes.pythonapi.PyRun_SimpleString(b"raise KeyboardInterrupt")
            return status

        harness.cli.main = main
        """))
    environment = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT)])}
    done = subprocess.run([sys.executable, "-m", "harness.cli", "plan", "ambient_sphere", "--json"], env=environment,
                          capture_output=True, text=True)
    assert "KeyboardInterrupt" in done.stderr  # the interrupt happened
    assert done.returncode == 0
