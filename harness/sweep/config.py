"""The sweep's configuration space: one :class:`Config` per way of rendering a scene, and the presets.

Raster knobs: shading (flat / Gouraud / Phong), tessellation (``None``: the scene's own), resolution
``scale`` (relative to the scene's camera), SSAA factor, interpolation (screen / perspective) and ``dtype``.
Mitsuba knobs (``backend="path"``): samples per pixel and variant, at a resolution ``scale``.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import asdict, dataclass, fields

from harness.sweep import PRESETS
from harness.vocabulary import INTERPOLATED_SHADINGS, INTERPOLATIONS, PRECISIONS, SHADINGS

#: What a config renders with: our rasterizer, or Mitsuba in path mode.
CONFIG_BACKENDS = ("raster", "path")
#: Variants the path configs may use; scalar_rgb is about 70x slower (measured by the full preset), so
#: presets give it tiny images only.
PATH_VARIANTS = ("llvm_ad_rgb", "scalar_rgb")


@dataclass(frozen=True)
class Config:
    """One way to render a scene; every field has the default of the baseline (Phong, scene tessellation).

    Parameters
    ----------
    backend : {"raster", "path"}
        Our rasterizer (error against the analytic truth) or Mitsuba's path mode (error against a converged
        path-traced reference, since the physically based image differs from the local model).
    shading, interp, dtype, ssaa, tessellation
        Raster only; see :func:`harness.raster.render`. ``tessellation=None`` keeps each object's own.
    scale : float
        Resolution relative to the scene's camera (width and height rounded to whole pixels).
    spp, variant
        Path only: samples per pixel and the Mitsuba variant.
    """

    backend: str = "raster"
    shading: str = "phong"
    tessellation: int | None = None
    scale: float = 1.0
    ssaa: int = 1
    interp: str = "screen"
    dtype: str = "float32"
    spp: int = 1
    variant: str = "llvm_ad_rgb"

    def __post_init__(self):
        _choice("backend", self.backend, CONFIG_BACKENDS)
        _choice("shading", self.shading, SHADINGS)
        _choice("interp", self.interp, INTERPOLATIONS)
        _choice("dtype", self.dtype, PRECISIONS)
        _choice("variant", self.variant, PATH_VARIANTS)
        if self.tessellation is not None and not (_is_int(self.tessellation) and self.tessellation >= 1):
            raise ValueError(f"tessellation: must be None (the scene's own) or an integer >= 1, "
                             f"got {self.tessellation!r}")
        for name in ("ssaa", "spp"):
            value = getattr(self, name)
            if not (_is_int(value) and value >= 1):
                raise ValueError(f"{name}: must be an integer >= 1, got {value!r}")
        if self.backend == "path" and self.spp == 1:
            raise ValueError("spp: path configs need spp >= 2: at 1 spp the sampler puts its sample at the "
                             "pixel centre, another estimator than the jittered samples of spp >= 2")
        number = isinstance(self.scale, int | float) and not isinstance(self.scale, bool)
        if not (number and math.isfinite(self.scale) and self.scale > 0):
            raise ValueError(f"scale: must be a finite number > 0 (1 = the scene's resolution), "
                             f"got {self.scale!r}")
        if self.backend == "path":
            raster_defaults = {f.name: f.default for f in fields(Config) if f.name in _RASTER_FIELDS}
            changed = [name for name, default in raster_defaults.items() if getattr(self, name) != default]
            if changed:
                raise ValueError(f"{changed[0]}: a raster knob; leave it at its default for backend='path'")
        elif (self.spp, self.variant) != (1, "llvm_ad_rgb"):
            raise ValueError("spp, variant: path knobs; leave them at their defaults for backend='raster'")

    @property
    def key(self) -> str:
        """A stable identifier of the knobs that matter for this backend (the resume key)."""
        if self.backend == "path":
            return f"path:{self.variant}:x{self.scale:g}:spp{self.spp}"
        tess = "scene" if self.tessellation is None else self.tessellation
        return f"raster:{self.shading}:t{tess}:x{self.scale:g}:ss{self.ssaa}:{self.interp}:{self.dtype}"

    def label(self, scene_tessellation: int | None = None) -> str:
        """Readable name: the shading (or path) and every knob that differs from the baseline's.

        ``scene_tessellation`` names the scene's own tessellation where ``tessellation`` is ``None``.
        """
        if self.backend == "path":
            parts = [f"path {self.spp} spp"]
            if self.variant != "llvm_ad_rgb":
                parts.append(self.variant)
        else:
            tess = self.tessellation if self.tessellation is not None else scene_tessellation
            parts = [self.shading.capitalize() + (f" at tessellation {tess}" if tess is not None
                                                  else " at the scene's tessellation")]
            if self.ssaa != 1:
                parts.append(f"SSAA {self.ssaa}x{self.ssaa}")
            if self.interp != "screen":
                parts.append(f"{self.interp} interpolation")
            if self.dtype != "float32":
                parts.append(self.dtype)
        if self.scale != 1:
            parts.append(f"resolution x{self.scale:g}")
        return ", ".join(parts)

    def to_dict(self) -> dict:
        return asdict(self)

    @staticmethod
    def from_dict(data: dict) -> Config:
        return Config(**data)


_RASTER_FIELDS = ("shading", "tessellation", "ssaa", "interp", "dtype")


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _choice(name: str, value, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ValueError(f"{name}: must be one of {allowed}, got {value!r}")


#: The config every time ratio is taken against.
BASELINE = Config()


@dataclass(frozen=True)
class Preset:
    """A sweep: its configs, timed ``repeats`` times each, and the samples per pixel of the path reference."""

    name: str
    configs: tuple[Config, ...]
    repeats: int
    path_reference_spp: int


def _raster_grid(tessellations, ssaas=(1,), interps=("screen",), dtypes=("float32",), scales=(1.0,)):
    """Every combination of the knobs and the shadings, less flat shading with perspective interpolation:
    flat shading interpolates nothing, so it would only repeat the screen-space config."""
    grid = itertools.product(SHADINGS, tessellations, ssaas, interps, dtypes, scales)
    return [Config(shading=shading, tessellation=tess, ssaa=ssaa, interp=interp, dtype=dtype, scale=scale)
            for shading, tess, ssaa, interp, dtype, scale in grid
            if not (shading == "flat" and interp != "screen")]


def _unique(configs) -> tuple[Config, ...]:
    """Baseline first (so every run measures it before anything else), then ``configs`` without repeats."""
    return tuple(dict.fromkeys([BASELINE, *configs]))


def _quick() -> Preset:
    configs = _raster_grid((None, 8, 16, 32, 64, 128, 256))
    configs += [Config(shading=s, ssaa=k) for s in INTERPOLATED_SHADINGS for k in (2, 3)]
    configs += [Config(shading=s, interp="perspective") for s in INTERPOLATED_SHADINGS]
    configs += [Config(shading=s, dtype="float64") for s in INTERPOLATED_SHADINGS]
    configs += [Config(scale=k) for k in (0.5, 2.0)]
    configs += [Config(backend="path", spp=n) for n in (2, 4, 16, 64)]
    return Preset("quick", _unique(configs), repeats=7, path_reference_spp=1024)


def _full() -> Preset:
    configs = _raster_grid((None, 4, 6, 8, 12, 16, 24, 32, 48, 64, 96, 128, 192, 256), ssaas=(1, 2, 4),
                           interps=INTERPOLATIONS)
    configs += _raster_grid((None, 8, 32, 128), dtypes=("float64",))
    configs += _raster_grid((None, 64), scales=(0.5, 2.0))
    configs += [Config(backend="path", spp=n) for n in (2, 4, 8, 16, 32, 64, 128, 256)]
    # scalar_rgb takes ~1 s for 48 x 36 pixels at 16 spp: tiny images only, with llvm at the same size.
    configs += [Config(backend="path", spp=n, variant=v, scale=0.25) for v in PATH_VARIANTS for n in (2, 8)]
    return Preset("full", _unique(configs), repeats=9, path_reference_spp=4096)


def preset(name: str) -> Preset:
    """The ``quick`` preset (35 configs, the demo's: under half a minute per scene on 2 cores) or the
    ``full`` one (246 configs, about two minutes per scene)."""
    if name == "quick":
        return _quick()
    if name == "full":
        return _full()
    raise ValueError(f"preset: must be one of {PRESETS}, got {name!r}")
