"""The demo's first stage: the canonical reference set (analytic and mesh geometry), built or resumed."""

from __future__ import annotations

from pathlib import Path

from harness.demo.stages import Stages


def build_references(out: Path, scenes: list[str], stages: Stages, *, size: tuple[int, int] | None = None,
                     scale: float | None = None) -> tuple[Path, dict]:
    """Build (or resume) the reference set of ``scenes`` in ``out/reference`` and verify it; (folder, manifest)."""
    from harness import refs

    items = refs.reference_items(scenes, geometries=("analytic", "mesh"), size=size, scale=scale)
    advance = stages.stage("reference set (Mitsuba)", len(items))
    ref_dir = out / "reference"
    manifest = refs.build(items, ref_dir, progress=lambda *a: advance())
    _, problems = refs.verify(ref_dir)
    if problems:
        raise RuntimeError(f"reference set {ref_dir} does not verify: {problems[0]}")
    return ref_dir, manifest
