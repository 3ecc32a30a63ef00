"""The demo's first stage: the canonical reference set (analytic and mesh geometry), built or resumed."""

from __future__ import annotations

from pathlib import Path

from harness.demo.stages import Stages
from harness.errors import UserError


def build_references(out: Path, scenes: list[str], stages: Stages, *, size: tuple[int, int] | None = None,
                     scale: float | None = None) -> tuple[Path, dict]:
    """Build (or resume) the reference set of ``scenes`` in ``out/reference`` and verify it; (folder, manifest).

    Raises
    ------
    harness.errors.UserError
        Naming the folder and its first problem when the set still does not verify after the build (a file
        changed while it ran, say): the user removes it and runs again.
    """
    from harness import refs

    items = refs.reference_items(scenes, geometries=("analytic", "mesh"), size=size, scale=scale)
    advance = stages.stage("reference set (Mitsuba)", len(items))
    ref_dir = out / "reference"
    manifest = refs.build(items, ref_dir, progress=lambda *a: advance())
    _, problems = refs.verify(ref_dir)
    if problems:
        first = problems[0]
        raise UserError(f"{ref_dir}: the reference set does not verify after building it ({len(problems)} "
                        f"problem(s), the first: {first.file}: {first.kind}: {first.detail}); remove the folder "
                        "and run again")
    return ref_dir, manifest
