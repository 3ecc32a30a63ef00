"""Ctrl-C or SIGTERM in ``harness compare`` of a large pair, while HDR-FLIP runs: it exits 130 or 143 at once with
one line, writes no file and leaves no process behind (FLIP computes band by band, and the signal takes effect
between two bands).

The signals are real, sent to a real process group; the images are generated here, 2048x2048 like the
tester's, with a reference whose luminance spans many stops, so that HDR-FLIP evaluates many exposures and runs
for several seconds.
"""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import cli_processes
import numpy as np
import psutil
import pytest

from harness.imageio import write_exr_image

#: Side of the generated images: the size the interrupt was found to take minutes at.
SIDE = 2048
#: How long the CLI may take to start and read both images (imports, 2 x 50 MB of EXR) on a shared machine.
START_TIMEOUT_S = 120.0
#: Stops of luminance the reference spans: HDR-FLIP evaluates about half as many exposures (its range is from
#: the brightest to the median pixel), each one LDR-FLIP of the whole pair.
REFERENCE_STOPS = 12
#: After both images are read, how long until HDR-FLIP surely runs: before it come only the checks of the pair
#: and the exposure range, under a second here; HDR-FLIP itself then runs for about 8 s here (8 exposures).
INTO_THE_METRIC_S = 2.0
#: How long the CLI may take to exit after the signal: the issue asks for 1 s. What remains to do then is the
#: band of FLIP under way (at most harness.metrics._flip.PIXELS_PER_CALL pixels, some 50 ms) and the exit;
#: when FLIP ran as one native call it was the rest of that call, seconds to minutes. A responsiveness bound,
#: not a timing.
EXIT_BOUND_S = 1.0
#: How long to wait for the exit at all: long enough that a failure says how long the exit took.
EXIT_TIMEOUT_S = 60.0


@pytest.fixture(scope="module")
def large_pair(tmp_path_factory) -> tuple[Path, Path]:
    """A 2048x2048 reference of random colours and luminances spread over REFERENCE_STOPS stops, and a noisy copy
    of it, as float32 EXRs."""
    folder = tmp_path_factory.mktemp("large-pair")
    rng = np.random.default_rng(26)
    stops = rng.uniform(-REFERENCE_STOPS, 0.0, (SIDE, SIDE, 1)).astype(np.float32)
    reference = rng.random((SIDE, SIDE, 3), dtype=np.float32) * np.exp2(stops)
    test = reference + np.float32(0.05) * rng.random((SIDE, SIDE, 3), dtype=np.float32)
    paths = folder / "ref.exr", folder / "test.exr"
    for path, image in zip(paths, (reference, test), strict=True):
        write_exr_image(path, image)
    return paths


def _wait_until_read(process: psutil.Process, path: Path) -> None:
    """Return once ``process`` has had ``path`` open and closed it again (it reads the reference, then it)."""
    seen_open = False
    deadline = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < deadline:
        is_open = any(Path(f.path) == path for f in process.open_files())
        if seen_open and not is_open:
            return
        seen_open |= is_open
        time.sleep(0.02)
    pytest.fail(f"compare did not read {path} within {START_TIMEOUT_S} s")


@pytest.mark.parametrize(("signum", "status", "word"), [(signal.SIGINT, 130, "interrupted"),
                                                        (signal.SIGTERM, 143, "terminated")])
def test_signal_during_hdr_flip_of_a_large_pair_ends_compare_at_once_with_nothing_left(large_pair, tmp_path,
                                                                                      signum, status, word):
    ref, test = large_pair
    maps = tmp_path / "maps"
    run = cli_processes.start("compare", ref, test, "--metric", "flip_hdr", "--error-maps", maps)
    compare = psutil.Process(run.pid)
    _wait_until_read(compare, test.resolve())
    time.sleep(INTO_THE_METRIC_S)
    if signum == signal.SIGINT:
        os.killpg(run.pid, signum)  # Ctrl-C: to the terminal's whole foreground group
    else:
        run.send_signal(signum)  # kill PID: to the process alone
    sent = time.monotonic()
    # Until every holder of its stderr is gone.
    stdout, stderr = cli_processes.finish(run, EXIT_TIMEOUT_S, f"compare still ran {EXIT_TIMEOUT_S} s after the signal")
    took = time.monotonic() - sent
    assert (run.returncode, stdout, stderr) == (status, "", f"harness: {word}\n")
    assert took < EXIT_BOUND_S, f"exited {took:.2f} s after the signal"
    assert not maps.exists() or not any(maps.iterdir())
