"""Tiny reference sets: canonical scenes shrunk to 24×16 pixels, so that a build takes under a second."""

from __future__ import annotations

from pathlib import Path

import pytest

from harness import refs

SCENES = Path(__file__).resolve().parents[2] / "scenes"
TINY_SCENES = ("diffuse_sphere", "specular_sphere")


def shrink(text: str, width: int = 24, height: int = 16) -> str:
    """A canonical scene's text (160×120) with the camera resolution replaced."""
    small = text.replace("width = 160", f"width = {width}").replace("height = 120", f"height = {height}")
    assert small != text, "the canonical scene no longer has width = 160 / height = 120"
    return small


@pytest.fixture
def tiny_scenes(tmp_path) -> list[Path]:
    """Shrunk copies of two canonical scenes in ``tmp_path/scenes``."""
    folder = tmp_path / "scenes"
    folder.mkdir()
    paths = []
    for name in TINY_SCENES:
        path = folder / f"{name}.toml"
        path.write_text(shrink((SCENES / f"{name}.toml").read_text()))
        paths.append(path)
    return paths


@pytest.fixture
def tiny_items(tiny_scenes) -> list[refs.Item]:
    """Four items: each tiny scene with analytic and mesh geometry."""
    return refs.reference_items(tiny_scenes, geometries=("analytic", "mesh"))


@pytest.fixture
def record_times():
    """``record_times(out)``: modification time (ns) of every item record of the set ``out``, by file name."""

    def times(out: Path) -> dict[str, int]:
        return {p.name: p.stat().st_mtime_ns for p in (out / refs.ITEMS_DIR).glob("*.json")}

    return times
