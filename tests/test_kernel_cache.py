"""Cached kernels are dropped when a source they were compiled from changes, and only then."""

from __future__ import annotations

from pathlib import Path

from harness import kernel_cache

PACKAGE = Path(kernel_cache.__file__).resolve().parent


def _package(root: Path) -> list[Path]:
    """A package tree like ours with a kernel source and cached kernels in each kernel folder."""
    cached = []
    for folder in kernel_cache.KERNEL_SOURCES:
        (root / folder / "__pycache__").mkdir(parents=True)
        (root / folder / "kernels.py").write_text("# a kernel\n")
        for name in ("kernels.f-10.py311.nbi", "kernels.f-10.py311.1.nbc"):
            cached.append(root / folder / "__pycache__" / name)
            cached[-1].write_bytes(b"machine code")
    return cached


def test_cached_kernels_stay_while_their_sources_are_unchanged(tmp_path):
    cached = _package(tmp_path)
    kernel_cache.drop_stale(tmp_path)  # no stamp yet: whatever was cached is of unknown sources
    for path in cached:
        path.write_bytes(b"machine code")
    assert kernel_cache.drop_stale(tmp_path) == 0
    assert all(path.exists() for path in cached)


def test_an_edited_helper_in_another_file_drops_every_cached_kernel(tmp_path):
    # The fragment stage (raster) inlines the shaders' model: editing any kernel source invalidates all.
    cached = _package(tmp_path)
    kernel_cache.drop_stale(tmp_path)
    for path in cached:
        path.write_bytes(b"machine code")
    (tmp_path / "shading" / "kernels.py").write_text("# an edited helper\n")
    assert kernel_cache.drop_stale(tmp_path) == len(cached)
    assert not any(path.exists() for path in cached)
    assert kernel_cache.drop_stale(tmp_path) == 0


def test_every_module_with_kernels_checks_the_cache_before_defining_them():
    for path in sorted(PACKAGE.rglob("*.py")):
        text = path.read_text()
        if "nb.njit" not in text:
            continue
        relative = path.relative_to(PACKAGE)
        assert relative.parts[0] in kernel_cache.KERNEL_SOURCES, f"{relative}: kernels outside KERNEL_SOURCES"
        assert text.index("kernel_cache.ensure_fresh()") < text.index("nb.njit"), relative
