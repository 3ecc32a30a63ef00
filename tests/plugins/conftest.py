"""Fixtures for the plugin tests: Mitsuba variants and small pixel-centre scenes.

``variant`` runs a test in ``llvm_ad_rgb`` and in ``scalar_rgb`` (scalar calls Python once per ray, so
its images are tiny); ``jit_variant`` only in ``llvm_ad_rgb`` (statistical tests need millions of
vectorized samples). Without a usable libLLVM the LLVM cases are skipped (a failure in CI:
:mod:`environment_support`).
"""

from __future__ import annotations

import numpy as np
import pytest
from environment_support import require_llvm

from harness.mitsuba.variant import configure_llvm

LLVM = configure_llvm()

import mitsuba as mi  # noqa: E402  (configure_llvm must run before the import)

from harness import plugins  # noqa: E402

#: image side per variant: scalar variants run the Python integrator once per pixel
RESOLUTION = {"llvm_ad_rgb": 48, "scalar_rgb": 12, "llvm_ad_mono": 48}


def _set_variant(name: str) -> str:
    if name.startswith("llvm"):
        require_llvm()
    mi.set_variant(name)
    plugins.register()
    return name


@pytest.fixture(params=["llvm_ad_rgb", "scalar_rgb"])
def variant(request) -> str:
    """Every test using this runs in a JIT and in the scalar variant."""
    return _set_variant(request.param)


@pytest.fixture
def jit_variant() -> str:
    """``llvm_ad_rgb`` only, for tests that need many vectorized samples."""
    return _set_variant("llvm_ad_rgb")


@pytest.fixture
def scalar_variant() -> str:
    """``scalar_rgb`` only."""
    return _set_variant("scalar_rgb")


@pytest.fixture
def mono_variant() -> str:
    """``llvm_ad_mono``."""
    return _set_variant("llvm_ad_mono")


class PixelCentreCamera:
    """A perspective camera whose rays pass through pixel centres, and its float64 ray directions.

    Mitsuba's ``look_at`` frame: forward ``f``, ``left = up x f``, ``up' = f x left``; pixel ``(i, j)``
    maps to ``f + (1 - 2 (j + 0.5)/W) tan(fov/2) left + (1 - 2 (i + 0.5)/H) tan(fov/2) H/W up'``
    (``fov`` along x). Rays start on the near plane: at ``near_clip / (d.f)`` along ``d``.
    """

    near_clip = 0.01  # Mitsuba's default, passed explicitly

    def __init__(self, origin, target, up=(0.0, 0.0, 1.0), fov: float = 40.0):
        self.origin = np.asarray(origin, dtype=np.float64)
        self.target = np.asarray(target, dtype=np.float64)
        self.up = np.asarray(up, dtype=np.float64)
        self.fov = fov

    @property
    def width(self) -> int:
        """Square images, sized for the variant active when the scene is built."""
        return RESOLUTION[mi.variant()]

    height = width

    def sensor(self) -> dict:
        """The Mitsuba sensor: stratified sampler without jitter, 1 spp, box filter."""
        return {
            "type": "perspective",
            "fov": self.fov,
            "near_clip": self.near_clip,
            "to_world": mi.ScalarTransform4f().look_at(self.origin, self.target, self.up),
            "film": {"type": "hdrfilm", "width": self.width, "height": self.height, "rfilter": {"type": "box"}},
            "sampler": {"type": "stratified", "sample_count": 1, "jitter": False},
        }

    @property
    def forward(self) -> np.ndarray:
        return (self.target - self.origin) / np.linalg.norm(self.target - self.origin)

    def ray_directions(self) -> np.ndarray:
        """Unit directions ``(H, W, 3)`` of the rays through the pixel centres, in float64."""
        forward = self.forward
        left = np.cross(self.up, forward)
        left /= np.linalg.norm(left)
        up = np.cross(forward, left)
        tan_x = np.tan(np.radians(self.fov) / 2)
        cols, rows = np.meshgrid(np.arange(self.width) + 0.5, np.arange(self.height) + 0.5)
        x = (1 - 2 * cols / self.width) * tan_x
        y = (1 - 2 * rows / self.height) * tan_x * self.height / self.width
        d = forward + x[..., None] * left + y[..., None] * up
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    def ray_distances(self, points: np.ndarray) -> np.ndarray:
        """The ray parameter ``t`` of ``points`` (H, W, 3) seen through their pixels: from the near plane."""
        return np.linalg.norm(points - self.origin, axis=-1) - self.near_clip / (self.ray_directions() @ self.forward)


@pytest.fixture
def camera() -> PixelCentreCamera:
    """Camera on the -y side looking at the origin."""
    return PixelCentreCamera(origin=(0.0, -4.0, 1.0), target=(0.0, 0.0, 0.0))


@pytest.fixture
def render_phong():
    """``render_phong(scene_dict, **integrator_params)``: render with ``phong_integrator``.

    Returns the channels by name (``channel_names`` order checked against the tensor) as float64.
    """
    from harness.plugins.phong_integrator import channel_names

    def render(scene_dict: dict, **params) -> dict[str, np.ndarray]:
        scene_dict = dict(scene_dict, integrator=dict({"type": "phong_integrator"}, **params))
        image = np.asarray(mi.render(mi.load_dict(scene_dict)), dtype=np.float64)
        names = channel_names(params.get("mode", "direct"), aovs=params.get("aovs", True))
        assert image.shape[-1] == len(names)
        return {name: image[..., k] for k, name in enumerate(names)}

    return render


@pytest.fixture
def render_image():
    """``render_image(scene_dict)``: render a scene with its own integrator to a float64 array."""

    def render(scene_dict: dict) -> np.ndarray:
        return np.asarray(mi.render(mi.load_dict(scene_dict)), dtype=np.float64)

    return render
