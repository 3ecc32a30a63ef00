"""The typed scene model: frozen dataclasses that both backends consume.

World space is right-handed; units are arbitrary but shared by positions, radii and light distances.
Colours are linear RGB triples (the seed's intensities and reflection coefficients per channel).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import ClassVar

import numpy as np

from harness.registry import DEFAULT_SPECULAR_MODEL

Vec3 = tuple[float, float, float]
RGB = tuple[float, float, float]


def enclosing_sphere(points: np.ndarray) -> tuple[np.ndarray, float]:
    """A sphere around ``points`` (N, 3): centred on their bounding box, through the farthest of them."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    center = (lo + hi) / 2
    return center, float(np.linalg.norm(points - center, axis=1).max())


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


@dataclass(frozen=True)
class Camera:
    """A pinhole camera, framed exactly as Mitsuba's ``perspective`` sensor.

    ``fov`` is the full opening angle in degrees along the image *width* (Mitsuba's ``fov_axis = "x"``).
    """

    origin: Vec3
    target: Vec3
    up: Vec3
    fov: float
    width: int
    height: int
    near: float = 1e-2
    far: float = 1e4

    def to_world(self) -> np.ndarray:
        """Camera-to-world 4x4 matrix, Mitsuba's ``look_at``: columns (left, up, forward, origin).

        Camera space: +z looks at the target, +y is up, +x points to the image's *left* (as in Mitsuba).
        """
        origin = np.asarray(self.origin, dtype=np.float64)
        forward = _unit(np.asarray(self.target) - origin)
        left = _unit(np.cross(self.up, forward))
        up = np.cross(forward, left)
        m = np.eye(4)
        m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = left, up, forward, origin
        return m

    @property
    def aspect(self) -> float:
        return self.width / self.height


@dataclass(frozen=True)
class Material:
    """The seed's reflection coefficients: ambient ``ka``, diffuse ``kd``, specular ``ks``, exponent ``n``.

    ``model`` names the specular term, one of :func:`harness.registry.specular_models` (the seed's ``"phong"``
    by default).
    """

    name: str
    ka: RGB = (0.0, 0.0, 0.0)
    kd: RGB = (0.5, 0.5, 0.5)
    ks: RGB = (0.0, 0.0, 0.0)
    n: float = 10.0
    model: str = DEFAULT_SPECULAR_MODEL

    def describe(self) -> dict:
        """The material's fields as the canonical description hashes them: ``model`` only where it is not the
        seed's default, so that scenes written before the key existed keep their hash (and references)."""
        d = asdict(self)
        if d["model"] == DEFAULT_SPECULAR_MODEL:
            del d["model"]
        return d


@dataclass(frozen=True)
class Light:
    """Base of the analytic lights. ``shadows`` asks for occlusion tests against this light."""

    intensity: RGB
    shadows: bool


@dataclass(frozen=True)
class PointLight(Light):
    """Omnidirectional light at ``position``; intensity × 1/(c0 + c1·d + c2·d²)."""

    position: Vec3 = (0.0, 0.0, 0.0)
    attenuation: Vec3 = (1.0, 0.0, 0.0)

    type = "point"


@dataclass(frozen=True)
class SpotLight(PointLight):
    """A point light restricted to a cone: × max(cos ψ, 0)^exponent for ψ <= cutoff, 0 outside.

    ψ is the angle between the unit axis ``direction`` and the ray from the light to the point (seed,
    Figure 9-7); ``cutoff`` is the cone's half-angle in degrees.
    """

    direction: Vec3 = (0.0, -1.0, 0.0)
    cutoff: float = 30.0
    exponent: float = 0.0

    type = "spot"


@dataclass(frozen=True)
class DirectionalLight(Light):
    """A parallel light travelling along the unit ``direction``; no attenuation (intensity = irradiance)."""

    direction: Vec3 = (0.0, -1.0, 0.0)

    type = "directional"


@dataclass(frozen=True)
class Transform:
    """Scale, then rotate about x, y, z (degrees, in that order), then translate."""

    translate: Vec3 = (0.0, 0.0, 0.0)
    rotate: Vec3 = (0.0, 0.0, 0.0)
    scale: Vec3 = (1.0, 1.0, 1.0)

    def matrix(self) -> np.ndarray:
        rx, ry, rz = (math.radians(a) for a in self.rotate)
        cx, sx, cy, sy, cz, sz = math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry), math.cos(rz), math.sin(rz)
        rot_x = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
        rot_y = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
        rot_z = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
        m = np.eye(4)
        m[:3, :3] = rot_z @ rot_y @ rot_x @ np.diag(self.scale)
        m[:3, 3] = self.translate
        return m

    @property
    def is_identity(self) -> bool:
        return self == Transform()


@dataclass(frozen=True)
class Object:
    """Base of the scene objects. ``index`` is the object's position in the scene (object id = index + 1)."""

    name: str
    material: str
    smooth: bool
    index: int

    analytic = False  # whether Mitsuba has an exact (non-triangulated) form of this shape
    #: "planar" or "convex" (part of the boundary of a convex solid, whose outward normal supports it),
    #: None where the shape is not known to be either. Render plans drop shadow rays on this.
    convexity: ClassVar[str | None] = None

    @property
    def key(self) -> str:
        """The object's table in the scene file, for messages: ``objects[2]``."""
        return f"objects[{self.index}]"

    def triangulate(self, tessellation: int | None = None):
        """The rasterizer's triangle mesh (:class:`harness.scene.geometry.TriangleMesh`) in world space."""
        from harness.scene import geometry

        return geometry.triangulate(self, tessellation)

    def hull_points(self) -> np.ndarray:
        """Points whose convex hull contains the object as rendered at any tessellation, exactly or as a
        mesh: here the triangles' own vertices."""
        return self.triangulate().p_world

    def self_shadowing(self, geometry: str) -> str | None:
        """Why the object may shadow itself where its shading normal faces the light, or ``None``.

        ``geometry`` is ``"analytic"`` or ``"mesh"``: how spheres and cylinders are rendered.
        """
        if self.convexity == "planar":
            return None
        if self.convexity is None:
            return "is not known to be convex: it can shadow itself"
        if geometry == "analytic" or not self.smooth:
            return None
        return ("is a mesh with interpolated normals: it can shadow itself where the shading normal faces "
                "the light but the facet does not (the shadow terminator)")

    def may_face(self, light: Light, *, distance: float, cosine: float) -> bool:
        """False only where ``light`` is certainly behind every point of the surface (N·L < 0 there).

        ``distance`` is the margin for a point light (along the normal), ``cosine`` the one for a
        directional light: a light in the plane or grazing it counts as facing. Only planar shapes are
        ever certainly behind.
        """
        return True


@dataclass(frozen=True)
class Sphere(Object):
    """Sphere; triangulated as a UV sphere of ``tessellation`` segments around and tessellation/2 rings."""

    center: Vec3 = (0.0, 0.0, 0.0)
    radius: float = 1.0
    tessellation: int = 32

    shape = "sphere"
    analytic = True
    convexity = "convex"

    def hull_points(self) -> np.ndarray:
        """The corners of the cube around the sphere."""
        cube = np.concatenate([np.column_stack([_SQUARE, np.full(4, z)]) for z in (-1.0, 1.0)])
        return np.asarray(self.center) + self.radius * cube


@dataclass(frozen=True)
class Rectangle(Object):
    """A finite plane: ``size`` = (width, height) around ``center``, facing ``normal``.

    The first side runs along ``tangent`` (projected onto the plane). Triangulated as a grid of
    ``tessellation`` × ``tessellation`` cells, two triangles each.
    """

    center: Vec3 = (0.0, 0.0, 0.0)
    normal: Vec3 = (0.0, 1.0, 0.0)
    size: tuple[float, float] = (2.0, 2.0)
    tangent: Vec3 | None = None
    tessellation: int = 1

    shape = "rectangle"
    analytic = True
    convexity = "planar"

    def frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Unit (u, v, normal) with u × v = normal; u along the first side."""
        n = _unit(self.normal)
        t = np.asarray(self.tangent if self.tangent is not None else _default_tangent(n), dtype=np.float64)
        u = _unit(t - np.dot(t, n) * n)
        return u, np.cross(n, u), n

    def hull_points(self) -> np.ndarray:
        """The four corners."""
        u, v, _ = self.frame()
        half_u, half_v = self.size[0] / 2 * u, self.size[1] / 2 * v
        return np.asarray(self.center) + _SQUARE[:, :1] * half_u + _SQUARE[:, 1:] * half_v

    def may_face(self, light: Light, *, distance: float, cosine: float) -> bool:
        _, _, normal = self.frame()
        if isinstance(light, DirectionalLight):
            to_light = -np.asarray(light.direction, dtype=np.float64)
            return float(normal @ to_light) > -cosine * float(np.linalg.norm(to_light))
        return float(normal @ (np.asarray(light.position) - np.asarray(self.center))) > -distance


# The corners of the square [-1, 1]², the cross-section of the boxes around spheres and cylinders.
_SQUARE = np.array([[-1.0, -1.0], [-1.0, 1.0], [1.0, -1.0], [1.0, 1.0]])


def _default_tangent(n: np.ndarray) -> np.ndarray:
    # Any vector not parallel to n; x unless n is close to x.
    return np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class Cylinder(Object):
    """An open tube (no caps, as Mitsuba's ``cylinder``) from ``p0`` to ``p1``.

    Triangulated with ``tessellation`` segments around and as many rows along the axis as keep the
    quads roughly square.
    """

    p0: Vec3 = (0.0, 0.0, 0.0)
    p1: Vec3 = (0.0, 1.0, 0.0)
    radius: float = 1.0
    tessellation: int = 32

    shape = "cylinder"
    analytic = True
    convexity = "convex"

    def hull_points(self) -> np.ndarray:
        """The corners of the box around the tube."""
        p0, p1 = np.asarray(self.p0, dtype=np.float64), np.asarray(self.p1, dtype=np.float64)
        w = (p1 - p0) / np.linalg.norm(p1 - p0)
        u = _unit(np.cross(w, _default_tangent(w)))
        v = np.cross(w, u)
        ends = np.stack([p0, p1])
        return (ends[:, None] + self.radius * (_SQUARE[:, :1] * u + _SQUARE[:, 1:] * v)[None]).reshape(-1, 3)


@dataclass(frozen=True)
class Teapot(Object):
    """The Utah teapot from Newell's 32 Bezier patches, ``tessellation`` segments per patch side.

    Model space: y up, base at y = 0, height about 3.15 (the original units), then ``transform``.
    """

    transform: Transform = field(default_factory=Transform)
    tessellation: int = 8

    shape = "teapot"

    def hull_points(self) -> np.ndarray:
        """The Bezier control points: a patch lies in their convex hull, and the transform is affine."""
        from harness.scene.teapot import teapot_patch_control_points

        mat = self.transform.matrix()
        return teapot_patch_control_points().reshape(-1, 3) @ mat[:3, :3].T + mat[:3, 3]


@dataclass(frozen=True)
class Mesh(Object):
    """A triangle mesh from ``file`` (OBJ read by :mod:`harness.scene.wavefront`, any other format trimesh
    loads; path resolved against the scene file).

    ``group`` selects the faces of one ``usemtl`` material of an OBJ (None: every face). A scene file's mesh
    whose OBJ uses several materials becomes one object per material; ``entry`` is then its position in the
    scene file's ``objects`` array (``index`` counts the objects after that split). Vertex normals are those
    of the whole file, so a material boundary is smooth where the surface is.
    """

    file: Path = Path()
    transform: Transform = field(default_factory=Transform)
    group: str | None = None
    entry: int | None = None

    shape = "mesh"

    @property
    def key(self) -> str:
        return f"objects[{self.index if self.entry is None else self.entry}]"


OBJECT_TYPES = {cls.shape: cls for cls in (Sphere, Rectangle, Cylinder, Teapot, Mesh)}
LIGHT_TYPES = {cls.type: cls for cls in (PointLight, SpotLight, DirectionalLight)}


#: The largest coordinate E of a scene (camera and objects) that the float32 backends take as written.
#:
#: - Below 1, a shadow ray's start, offset (1 + max|p|)·RAY_EPSILON off the surface (Mitsuba's
#:   ``spawn_ray``, and the rasterizer's), is no longer relative to the scene: at E = 1e-15 it starts 10¹¹
#:   scene sizes away.
#: - Above 2⁴⁰, Embree's watertight ray-triangle test (Mitsuba's meshes on the CPU) overflows: it takes
#:   T = Ng·v0, a product of three coordinates relative to the ray's origin (each at most 2E), summed over
#:   three terms of two-product sums, |T| <= 3·2·(2E)²·2E = 48 E³, which must stay below float32's largest
#:   2¹²⁸: E < 2^((128 − log2 48)/3) = 2^40.8. (The same product of three underflows to 0 below
#:   2^(−126/3) = 2⁻⁴²: every ray misses. Mitsuba rendered a model 10¹⁵ or 10⁻¹⁵ across black.)
#:
#: Outside, both backends render the scene with its lengths divided by :meth:`Scene.length_unit`, a power of
#: two (exact), and give positions and depths back in the scene's own units.
UNSCALED_EXTENT = (1.0, 2.0**40)


@dataclass(frozen=True)
class Scene:
    """A validated scene: the single source of truth for the Mitsuba and the raster backend."""

    name: str
    file: Path
    camera: Camera
    ambient: RGB
    materials: dict[str, Material]
    objects: tuple[Object, ...]
    lights: tuple[Light, ...]

    def material_of(self, obj: Object) -> Material:
        return self.materials[obj.material]

    def with_specular_model(self, model: str) -> Scene:
        """This scene with every material's specular term ``model`` (:func:`harness.registry.specular_models`)."""
        return replace(self, materials={k: replace(v, model=model) for k, v in self.materials.items()})

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        """Centre and radius of a sphere enclosing every object (and the camera)."""
        points = [np.asarray(self.camera.origin, dtype=np.float64)[None]]
        for obj in self.objects:
            points.append(obj.triangulate().p_world)
        center, radius = enclosing_sphere(np.concatenate(points))
        return center, radius * 1.01 + 1e-6

    def length_unit(self) -> float:
        """The power of two the float32 backends measure this scene's lengths in (see :data:`UNSCALED_EXTENT`).

        1 where the scene's largest coordinate (camera and objects) lies within :data:`UNSCALED_EXTENT`, so that
        such scenes render as written; else ``2^⌊log2 E⌋``, which brings that coordinate into [1, 2) exactly.
        """
        points = [np.asarray(self.camera.origin, dtype=np.float64)[None]]
        points += [obj.hull_points() for obj in self.objects]
        extent = float(np.abs(np.concatenate(points)).max())
        low, high = UNSCALED_EXTENT
        return 1.0 if low <= extent <= high else 2.0 ** math.floor(math.log2(extent))

    def scaled(self, factor: float) -> Scene:
        """This scene with every length multiplied by ``factor`` (a power of two keeps it exact): positions,
        sizes, clip distances, and the light attenuation's c1 and c2 divided by factor and factor², so that
        every pixel's colour stays the same."""
        if factor == 1:
            return self

        def times(v):
            return tuple(float(x) * factor for x in v)

        def transformed(t: Transform) -> Transform:
            # factor·(R S x + t) = R (factor S) x + factor t
            return replace(t, translate=times(t.translate), scale=times(t.scale))

        camera = replace(self.camera, origin=times(self.camera.origin), target=times(self.camera.target),
                         near=self.camera.near * factor, far=self.camera.far * factor)
        objects = []
        for obj in self.objects:
            if isinstance(obj, Sphere):
                obj = replace(obj, center=times(obj.center), radius=obj.radius * factor)
            elif isinstance(obj, Rectangle):
                obj = replace(obj, center=times(obj.center), size=times(obj.size))
            elif isinstance(obj, Cylinder):
                obj = replace(obj, p0=times(obj.p0), p1=times(obj.p1), radius=obj.radius * factor)
            else:  # Teapot, Mesh
                obj = replace(obj, transform=transformed(obj.transform))
            objects.append(obj)
        lights = []
        for light in self.lights:
            if isinstance(light, PointLight):  # and SpotLight
                c0, c1, c2 = light.attenuation
                light = replace(light, position=times(light.position),
                                attenuation=(c0, c1 / factor, c2 / factor / factor))
            lights.append(light)
        return replace(self, camera=camera, objects=tuple(objects), lights=tuple(lights))

    def to_dict(self) -> dict:
        """A JSON-serialisable description (types and every parameter), the input of :meth:`content_hash`."""
        def encode(obj):
            if isinstance(obj, Path):
                return str(obj)
            if isinstance(obj, (list, tuple)):
                return [encode(v) for v in obj]
            if isinstance(obj, dict):
                return {k: encode(v) for k, v in obj.items()}
            return obj

        def typed(item, kind):
            d = {f.name: getattr(item, f.name) for f in fields(item)}
            d = {k: asdict(v) if hasattr(v, "__dataclass_fields__") else v for k, v in d.items()}
            return encode({"type": getattr(type(item), kind), **d})

        return {
            "name": self.name,
            "camera": encode(asdict(self.camera)),
            "ambient": list(self.ambient),
            "materials": {k: encode(m.describe()) for k, m in self.materials.items()},
            "objects": [typed(o, "shape") for o in self.objects],
            "lights": [typed(light, "type") for light in self.lights],
        }

    def content_hash(self) -> str:
        """SHA-256 over the canonical description and the bytes of every mesh file it references."""
        h = hashlib.sha256()
        desc = self.to_dict()
        for obj in desc["objects"]:
            if obj["type"] == "mesh":
                obj["file"] = Path(obj["file"]).name  # location-independent; the content is hashed below
        h.update(json.dumps(desc, sort_keys=True).encode())
        for obj in self.objects:
            if isinstance(obj, Mesh):
                h.update(obj.file.read_bytes())
        return h.hexdigest()
