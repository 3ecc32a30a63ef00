"""Constants and helpers shared by the tests of export, validate and testing (imported by name)."""

from __future__ import annotations

import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
#: Resolution of every validated scene: small, so that the whole folder runs in well under a minute.
SIZE = (48, 36)
SIZE_ARG = f"{SIZE[0]}x{SIZE[1]}"
NUMPY_RENDERER = f"{{python}} {EXAMPLES / 'numpy_renderer.py'} {{scene}} {{out}} --shading {{shading}}"
HARNESS_RASTER = f"{{python}} {EXAMPLES / 'harness_raster.py'} {{scene}} {{out}} --shading {{shading}}"


def by_shading(result: dict) -> dict[str, dict]:
    """The cases of a ``harness validate --json`` result keyed by shading mode (one scene)."""
    return {case["shading"]: case for case in result["cases"]}


def run_validate(out: Path, cache: Path, cmd: str, *args: str, scenes=("specular_sphere",)):
    """``harness validate`` at the tests' size -> (exit status, the validate.json it wrote or None)."""
    from harness.cli import main

    status = main(["validate", "--cmd", cmd, "--scenes", *scenes, "--size", SIZE_ARG, "--cache", str(cache),
                   "--out", str(out), *args])
    results = out / "validate.json"
    return status, (json.loads(results.read_text()) if status in (0, 1) else None)
MODERNGL_RENDERER = f"{{python}} {EXAMPLES / 'moderngl_renderer.py'} {{scene}} {{out}} --shading {{shading}}"
