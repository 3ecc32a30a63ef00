"""Starting the command line imports nothing heavy: ``import harness``, building the parser and ``--help`` (of the
harness and of every verb) load none of the renderers' or the analyses' libraries, nor NumPy. Each verb imports
what it needs when it runs, so that ``harness --help`` answers at once and ``harness plan`` pays for NumPy only.
A raster render loads numba but not ``scipy.linalg``, which numba's BLAS probe would import.
The process's own command line ends without the interpreter collecting every object (``gc.freeze``);
a caller of ``main(argv)`` keeps its collector.

Asserted as the set of modules loaded (and the frozen objects), in a fresh interpreter, not as seconds (CI machines
are noisy).
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from harness.cli import build_parser

#: Top-level modules that none of these may load: Mitsuba and Dr.Jit (the references), numba (the rasterizer's
#: kernels), and the libraries of meshes, images, metrics and plots, and NumPy under them all.
HEAVY_MODULES = ("mitsuba", "drjit", "numba", "scipy", "matplotlib", "trimesh", "skimage", "colour",
                 "flip_evaluator", "dask", "numpy", "OpenEXR", "PIL")

_LOADED = """
import contextlib, io, json, sys
import harness
import harness.cli
parser = harness.cli.build_parser()
argv = json.loads(sys.argv[1])
if argv:
    with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):
        harness.cli.main(argv)
print(json.dumps(sorted({name.split(".")[0] for name in sys.modules})))
"""


def _heavy_modules_loaded(argv: list[str]) -> list[str]:
    result = subprocess.run([sys.executable, "-c", _LOADED, json.dumps(argv)], capture_output=True, text=True,
                            check=True)
    return sorted(set(json.loads(result.stdout)) & set(HEAVY_MODULES))


def _verbs() -> list[str]:
    subcommands = next(a for a in build_parser()._actions if a.dest == "verb")
    return sorted(subcommands.choices)


def test_import_and_building_the_parser_load_no_heavy_module():
    assert _heavy_modules_loaded([]) == []


def test_help_loads_no_heavy_module():
    assert _heavy_modules_loaded(["--help"]) == []


@pytest.mark.parametrize("verb", _verbs())
def test_each_verbs_help_loads_no_heavy_module(verb):
    assert _heavy_modules_loaded([verb, "--help"]) == []


def test_a_command_that_needs_numpy_loads_it():
    # The check sees a heavy module where one is loaded: `plan` loads the scene, with NumPy.
    assert "numpy" in _heavy_modules_loaded(["plan", "teapot", "--json"])


_MODULES_AFTER = """
import json, sys
import harness.cli
assert harness.cli.main(json.loads(sys.argv[1])) == 0
print(json.dumps(sorted(sys.modules)))
"""


def test_a_raster_render_loads_no_scipy_linalg(tmp_path):
    # numba's BLAS probe would import all of scipy.linalg (a third of a warm render's second); the rasterizer
    # needs none of it (harness.raster.render._load_numba_registries).
    argv = ["render", "teapot", "--backend", "raster", "--out", str(tmp_path / "teapot.exr")]
    result = subprocess.run([sys.executable, "-c", _MODULES_AFTER, json.dumps(argv)], capture_output=True, text=True,
                            check=True, cwd=tmp_path)
    loaded = json.loads(result.stdout.splitlines()[-1])
    assert "numba" in loaded
    assert [name for name in loaded if name == "scipy.linalg" or name.startswith("scipy.linalg.")] == []


_FROZEN_AFTER = """
import contextlib, gc, io, json, sys
import harness.cli
own_command_line = json.loads(sys.argv[1])
command = ["plan", "teapot", "--json"]
with contextlib.redirect_stdout(io.StringIO()):
    if own_command_line:
        sys.argv = ["harness", *command]
        harness.cli.main()
    else:
        harness.cli.main(command)
print(gc.get_freeze_count())
"""


@pytest.mark.parametrize("own_command_line", [True, False])
def test_only_the_processs_own_command_line_ends_without_collecting_its_objects(own_command_line):
    # The interpreter's exit would collect every object (numba's and NumPy's after a render); a caller that
    # passes its own argv keeps its collector for what it does next.
    result = subprocess.run([sys.executable, "-c", _FROZEN_AFTER, json.dumps(own_command_line)],
                            capture_output=True, text=True, check=True)
    assert (int(result.stdout) > 0) == own_command_line
