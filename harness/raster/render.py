"""The rasterizer's entry point: scene → pipeline → shader → pixels and AOVs."""

from __future__ import annotations

import functools
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from harness.plan import Plan, full_plan, planned_scene, resolve_plan
from harness.raster import pipeline, scan, shaders
from harness.raster.camera import projection
from harness.raster.inputs import shading_inputs
from harness.raster.shadows import BVH, build_bvh
from harness.scene import model as m
from harness.scene.geometry import TriangleMesh, unit_face_normals
from harness.vocabulary import INTERPOLATIONS, PRECISIONS, RASTER_AOVS, SHADINGS, TERMS

#: The precisions by name, as NumPy types.
DTYPES = {name: np.dtype(name).type for name in PRECISIONS}


@dataclass(frozen=True, eq=False)
class SceneGeometry:
    """Every object's triangles concatenated, in world space.

    ``face_normal`` (F, 3) is the unit geometric normal of each face, flipped where it disagrees with the
    mean of its vertex normals (zero for zero-area faces); ``centroid`` (F, 3) the mean of its vertices;
    ``face_object`` (F,) and ``vertex_object`` (V,) hold the object index (position in ``scene.objects``).
    """

    p_world: np.ndarray
    n_world: np.ndarray
    faces: np.ndarray
    face_object: np.ndarray
    vertex_object: np.ndarray
    face_normal: np.ndarray
    centroid: np.ndarray

    @staticmethod
    def from_meshes(meshes: Sequence[TriangleMesh]) -> SceneGeometry:
        """Concatenate ``meshes`` (mesh i belongs to object i); cached for the last few mesh tuples."""
        return _concatenate(tuple(meshes))

    @staticmethod
    def from_scene(scene: m.Scene, tessellation: int | None = None) -> SceneGeometry:
        return _concatenate(tuple(obj.triangulate(tessellation) for obj in scene.objects))


@lru_cache(maxsize=8)
def _concatenate(meshes: tuple[TriangleMesh, ...]) -> SceneGeometry:
    if not meshes:
        empty = np.zeros((0, 3))
        no_index = np.zeros(0, np.int64)
        return SceneGeometry(empty, empty, np.zeros((0, 3), np.int64), no_index, no_index, empty, empty)
    offsets = np.cumsum([0] + [len(mesh.p_world) for mesh in meshes])
    p = np.ascontiguousarray(np.concatenate([mesh.p_world for mesh in meshes]), dtype=np.float64)
    n = np.ascontiguousarray(np.concatenate([mesh.n_world for mesh in meshes]), dtype=np.float64)
    shifted = [mesh.faces + off for mesh, off in zip(meshes, offsets[:-1], strict=True)]
    faces = np.ascontiguousarray(np.concatenate(shifted), dtype=np.int64)
    face_object = np.concatenate([np.full(len(mesh.faces), i, np.int64) for i, mesh in enumerate(meshes)])
    vertex_object = np.concatenate([np.full(len(mesh.p_world), i, np.int64) for i, mesh in enumerate(meshes)])
    with np.errstate(over="ignore", invalid="ignore"):  # huge coordinates give NaN normals, shaded ambient only
        face_normal = unit_face_normals(p, faces)
        centroid = p[faces].mean(axis=1)
    disagree = np.einsum("ij,ij->i", face_normal, n[faces].sum(axis=1)) < 0
    face_normal[disagree] *= -1.0
    return SceneGeometry(p, n, faces, face_object, vertex_object, face_normal, centroid)


@lru_cache(maxsize=8)
def _bvh(geometry: SceneGeometry) -> BVH:
    return build_bvh(geometry.p_world, geometry.faces)


@dataclass
class RasterResult:
    """A rendered frame.

    Attributes
    ----------
    rgb : (H, W, 3) float32
        ambient + diffuse + specular, box-averaged over the K × K samples (background black).
    aovs : dict of float32 arrays
        Those asked for (all by default; :data:`harness.vocabulary.RASTER_AOVS`):
        ``ambient``, ``diffuse``, ``specular`` (H, W, 3): the terms of ``rgb``; ``coverage`` (H, W): the
        fraction of covered samples; from the pixel's representative sample (K = 1: the centre; else the
        object seen by most samples, background included, ties to the one seen nearest the centre, and
        its sample nearest the centre): ``object_id`` (H, W) (object index + 1, 0 background), ``depth``
        (H, W) camera-space z = dot(p_world − eye, forward), ``position`` (H, W, 3) world position,
        ``normal`` (H, W, 3) unit world shading normal (flat: the face normal; Gouraud and Phong: the
        interpolated vertex normals, renormalised); 0 where the representative is background.
    timings : dict
        Seconds per stage: ``triangulate``, ``transform``, ``clip``, ``raster`` (binning and scan
        conversion), ``shadow_bvh``, ``vertex_shading``, ``fragment_shading`` (deferred shading and the
        box filter), and ``total``.
    plan : harness.plan.Plan
        The render plan the frame was rendered with (derived when first asked for, under the full plan, so
        that a timed render does not pay for it).
    """

    rgb: np.ndarray
    aovs: dict[str, np.ndarray]
    timings: dict[str, float] = field(default_factory=dict)
    _plan: Plan | Callable[[], Plan] | None = field(default=None, repr=False)

    @property
    def plan(self) -> Plan | None:
        if callable(self._plan):
            self._plan = self._plan()
        return self._plan


def _check(shading: str, interp: str, ssaa: int, dtype) -> np.dtype:
    if shading not in SHADINGS:
        raise ValueError(f"shading: must be one of {SHADINGS}, got {shading!r}")
    if interp not in INTERPOLATIONS:
        raise ValueError(f"interp: must be one of {INTERPOLATIONS}, got {interp!r}")
    if isinstance(ssaa, bool) or not isinstance(ssaa, int | np.integer) or ssaa < 1:
        raise ValueError(f"ssaa: must be an integer >= 1 (samples per pixel side), got {ssaa!r}")
    try:
        resolved = np.dtype(DTYPES.get(dtype, dtype) if isinstance(dtype, str) else dtype)
    except TypeError:
        resolved = None
    if resolved not in (np.dtype(np.float32), np.dtype(np.float64)):
        raise ValueError(f"dtype: must be 'float32' or 'float64', got {dtype!r}")
    return resolved


class _Clock:
    def __init__(self):
        self.timings: dict[str, float] = {}
        self._start = self._last = time.perf_counter()

    def lap(self, stage: str) -> None:
        now = time.perf_counter()
        self.timings[stage] = self.timings.get(stage, 0.0) + now - self._last
        self._last = now

    def total(self) -> dict[str, float]:
        self.timings["total"] = time.perf_counter() - self._start
        return self.timings


#: The module numba's array-math registry imports, when it loads, to learn whether SciPy's BLAS is there for
#: ``np.correlate`` and ``np.convolve`` (the answer's only use); importing it imports all of ``scipy.linalg``.
_NUMBA_BLAS_PROBE = "scipy.linalg.cython_blas"
_numba_registries_lock = threading.Lock()


def _load_numba_registries() -> None:
    """Load numba's typing and lowering registries (what its first kernel call loads, even from the cache)
    without its BLAS probe importing ``scipy.linalg``, about 0.3 s of a warm ``harness render``.

    No kernel of the rasterizer calls ``np.correlate`` or ``np.convolve``, so the probe is answered "no SciPy"
    the import system's documented way (``None`` in ``sys.modules`` raises ModuleNotFoundError), which numba
    takes as it takes a SciPy not installed (in this process its ``np.correlate`` and ``np.convolve`` then use
    their plain loops instead of BLAS). Only during this call (another thread importing ``scipy.linalg``
    meanwhile would be refused): it imports as usual after it, and numba's ``np.dot`` and ``np.linalg`` still
    import it when a kernel using them compiles. Does nothing once the registries are loaded, or when SciPy's
    BLAS is already imported.
    """
    with _numba_registries_lock:
        if "numba.np.arraymath" in sys.modules or _NUMBA_BLAS_PROBE in sys.modules:
            return
        from numba.core.registry import cpu_target

        refresh = getattr(cpu_target.target_context, "refresh", None)
        if refresh is None:  # another numba: its first kernel call loads the registries its own way
            return
        sys.modules[_NUMBA_BLAS_PROBE] = None
        try:
            refresh()  # numba's own loading, in its own order
        finally:
            del sys.modules[_NUMBA_BLAS_PROBE]


def render(scene: m.Scene, *, shading: str = "phong", interp: str = "screen", ssaa: int = 1,
           dtype: str = "float32", tessellation: int | None = None,
           meshes: Sequence[TriangleMesh] | None = None, plan: str | Plan = "full",
           aovs: Sequence[str] = RASTER_AOVS) -> RasterResult:
    """Rasterize ``scene`` with flat, Gouraud or Phong shading.

    Parameters
    ----------
    scene
        The scene model (camera, objects, materials, lights, ambient).
    shading : {"phong", "gouraud", "flat"}
    interp : {"screen", "perspective"}
        How vertex attributes (Gouraud's intensities, Phong's normals) are interpolated: linearly in
        screen space (the seed's scanline formulas) or perspective-correctly. Positions are always
        perspective-correct.
    ssaa : int
        K: a K × K ordered grid of samples per pixel, box-averaged; K = 1 samples the pixel centre.
    dtype : {"float32", "float64"}
        Precision of attribute interpolation and of the illumination model (coverage, depth and
        barycentrics are always float64).
    tessellation : int, optional
        Overrides every object's own tessellation.
    meshes : sequence of TriangleMesh, optional
        The triangles of each object (``meshes[i]`` for ``scene.objects[i]``) instead of
        ``obj.triangulate(tessellation)``.
    plan : {"full", "minimal"} or harness.plan.Plan
        What to model (:mod:`harness.plan`): ``"full"`` (the default) everything the scene describes;
        ``"minimal"`` or a derived plan only its lights and shadow rays (the switches the rasterizer has).
    aovs : sequence of str
        The outputs besides ``rgb`` to compute (:data:`harness.vocabulary.RASTER_AOVS`, all by default); the
        fragment stage does no work for the others, and ``rgb`` is the same bits whichever are asked for.
        ``()`` renders the colour only, as a timed render should.
    """
    dtype = _check(shading, interp, ssaa, dtype)
    _load_numba_registries()
    unknown = sorted(set(aovs) - set(RASTER_AOVS))
    if isinstance(aovs, str) or unknown:
        raise ValueError(f"aovs: must be a sequence of {', '.join(RASTER_AOVS)}, got {aovs!r}")
    terms = bool(set(aovs) & set(TERMS))
    if isinstance(plan, str) and plan == "full":
        resolved = functools.partial(full_plan, scene, "raster", samples_per_pixel=ssaa * ssaa)
    else:
        resolved = resolve_plan(plan, scene, "raster", samples_per_pixel=ssaa * ssaa)
        scene = planned_scene(scene, resolved)
    clock = _Clock()
    camera = scene.camera
    if meshes is not None and len(meshes) != len(scene.objects):
        raise ValueError(f"meshes: need one per object ({len(scene.objects)}), got {len(meshes)}")
    geometry = (SceneGeometry.from_meshes(meshes) if meshes is not None
                else SceneGeometry.from_scene(scene, tessellation))
    clock.lap("triangulate")
    proj = projection(camera)
    raster, visibility = pipeline.scan_convert(geometry.p_world, geometry.faces, proj.world_to_clip, camera.width,
                                               camera.height, ssaa, clock.lap)
    bvh = _bvh(geometry) if any(light.shadows for light in scene.lights) else None
    clock.lap("shadow_bvh")
    inputs = shading_inputs(scene, dtype, bvh)
    if shading != "phong":  # a deferred renderer shades only what some sample sees
        face_seen, vertex_seen = scan.visible(visibility, raster, geometry.faces, len(geometry.p_world))
    if shading == "flat":
        program = shaders.flat_program(geometry.centroid, geometry.face_normal, geometry.face_object,
                                       len(geometry.p_world), inputs, terms=terms, normals="normal" in aovs,
                                       shade=face_seen)
    elif shading == "gouraud":
        program = shaders.gouraud_program(geometry.p_world, geometry.n_world, geometry.vertex_object,
                                          len(geometry.faces), inputs, terms=terms, normals="normal" in aovs,
                                          shade=vertex_seen)
    else:
        program = shaders.phong_program(geometry.n_world, geometry.face_normal, inputs)
    clock.lap("vertex_shading")
    out = pipeline.shade_pixels(visibility, raster, geometry.faces, geometry.p_world, geometry.face_object, program,
                                interp=interp, aovs=aovs)
    rgb = out.pop("rgb")
    clock.lap("fragment_shading")
    return RasterResult(rgb, out, clock.total(), resolved)


_WARM_UP_SCENE = """
[camera]
origin = [0.0, 0.5, 4.0]
target = [0.0, 0.0, 0.0]
fov = 40.0
width = 24
height = 16
near = 3.5
[ambient]
intensity = 0.1
[materials.m]
ka = 1.0
kd = 0.5
ks = 0.5
n = 20.0
[[objects]]
shape = "sphere"
material = "m"
radius = 1.0
tessellation = 8
[[objects]]
shape = "rectangle"
material = "m"
center = [0.0, -1.0, 0.0]
[[lights]]
type = "point"
position = [2.0, 3.0, 2.0]
intensity = 10.0
attenuation = [0.0, 0.0, 1.0]
shadows = true
[[lights]]
type = "spot"
position = [0.0, 3.0, 0.0]
direction = [0.0, -1.0, 0.0]
cutoff = 30.0
exponent = 2.0
intensity = 5.0
[[lights]]
type = "directional"
direction = [0.0, -1.0, -1.0]
intensity = 0.5
shadows = true
"""


def kernels_cached() -> bool:
    """Whether numba's on-disk cache holds a compiled version of every kernel of the rasterizer for this
    source (an index that names the source's current stamp). When it does not, the first render compiles
    them (15–18 s for the first shading on these 2 cores). Only the kernels called from Python count: one
    called by other kernels (or inlined, ``inline="always"``) is compiled into its callers and cached with
    them, never on its own."""
    import sys

    from numba.core.registry import CPUDispatcher

    kernels = [kernel for name, module in list(sys.modules.items()) if name.startswith("harness.raster.")
               for kernel in vars(module).values()
               if isinstance(kernel, CPUDispatcher) and kernel.__module__ == module.__name__]
    callees = {name for kernel in kernels for name in kernel.py_func.__code__.co_names}
    for kernel in kernels:
        if (kernel.__name__ not in callees and kernel.targetoptions.get("inline") != "always"
                and kernel._cache._enabled
                and not kernel._cache._cache_file._load_index()):  # empty: no index, or one for older source
            return False
    return True


def compile() -> float:
    """Compile (or load from numba's on-disk cache) every kernel; returns the seconds it took.

    Renders a tiny scene (cut by the near plane, with shadows) once per shading, interpolation, dtype and
    ssaa ∈ {1, 2}, with every AOV and with none, so that later renders measure run time only.
    """
    from harness.scene import loads

    start = time.perf_counter()
    scene = loads(_WARM_UP_SCENE)
    for shading in SHADINGS:
        for interp in INTERPOLATIONS:
            for dtype in DTYPES:
                for ssaa in (1, 2):
                    for aovs in (RASTER_AOVS, ()):
                        render(scene, shading=shading, interp=interp, ssaa=ssaa, dtype=dtype, aovs=aovs)
    return time.perf_counter() - start
