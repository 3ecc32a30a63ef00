"""Fixtures for the rasterizer tests: small scenes from TOML fragments, hand-made meshes, Mitsuba."""

from __future__ import annotations

import numpy as np
import pytest
from environment_support import require_llvm

from harness.scene import TriangleMesh, loads


def scene_text(body: str, *, origin=(0.0, 0.0, 5.0), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov=40.0,
               width=48, height=32, near=1e-2, ambient=0.1) -> str:
    """TOML of a scene: the camera from the arguments, a material ``m`` (ka 1, kd 0.6, ks 0.4, n 20),
    then ``body`` (objects and lights)."""
    return f"""
[camera]
origin = {list(origin)}
target = {list(target)}
up = {list(up)}
fov = {fov}
width = {width}
height = {height}
near = {near}
[ambient]
intensity = {ambient}
[materials.m]
ka = [1.0, 0.8, 0.6]
kd = [0.6, 0.5, 0.4]
ks = 0.4
n = 20.0
{body}
"""


@pytest.fixture
def make_scene():
    """``make_scene(body, **camera)``: a Scene from :func:`scene_text`."""

    def make(body: str, **camera):
        return loads(scene_text(body, **camera))

    return make




@pytest.fixture
def triangle_mesh():
    """``triangle_mesh(p_world, n_world=None)``: a TriangleMesh of the given triangles (F, 3, 3).

    Normals (F, 3, 3) default to the face normals; vertices are not shared between faces.
    """

    def make(p_world, n_world=None) -> TriangleMesh:
        p = np.asarray(p_world, dtype=np.float64).reshape(-1, 3)
        if n_world is None:
            tri = p.reshape(-1, 3, 3)
            fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            fn /= np.linalg.norm(fn, axis=1, keepdims=True)
            n = np.repeat(fn, 3, axis=0)
        else:
            n = np.asarray(n_world, dtype=np.float64).reshape(-1, 3)
            n = n / np.linalg.norm(n, axis=1, keepdims=True)
        return TriangleMesh(p, np.arange(len(p)).reshape(-1, 3), n)

    return make


@pytest.fixture
def mitsuba():
    """Mitsuba in ``llvm_ad_rgb`` (Mitsuba's own plugins only); needs a usable libLLVM."""
    require_llvm()
    import mitsuba as mi

    mi.set_variant("llvm_ad_rgb")
    return mi
