"""Load and validate TOML scene files into the typed model of :mod:`harness.scene.model`.

Every mistake is a :class:`harness.errors.SceneError` whose text names the file, the key path and what
is allowed, e.g. ``scenes/teapot.toml: materials.red.n: must be >= 0, got -3``.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from harness.errors import SceneError
from harness.registry import DEFAULT_SPECULAR_MODEL, specular_model, specular_models
from harness.scene import model as m

_MISSING = object()


class _Table:
    """One TOML table being read: tracks which keys were used so that the rest can be rejected."""

    def __init__(self, file: Path, path: str, data: Any):
        self.file, self.path = file, path
        if not isinstance(data, dict):
            raise SceneError(file, path, f"must be a table, got {_kind(data)}")
        self.data, self.used = data, set()

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def error(self, name: str, message: str) -> SceneError:
        return SceneError(self.file, self.key(name), message)

    def get(self, name: str, parse: Callable[[Any, str], Any], default=_MISSING):
        self.used.add(name)
        if name not in self.data:
            if default is _MISSING:
                raise SceneError(self.file, self.key(name), "missing required key")
            return default
        try:
            return parse(self.data[name], self.key(name))
        except _Invalid as exc:
            raise SceneError(self.file, self.key(name), str(exc)) from None

    def table(self, name: str, required: bool = True) -> _Table | None:
        self.used.add(name)
        if name not in self.data:
            if required:
                raise SceneError(self.file, self.key(name), "missing required table")
            return None
        return _Table(self.file, self.key(name), self.data[name])

    def finish(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            allowed = ", ".join(sorted(self.used))
            raise SceneError(self.file, self.key(unknown[0]), f"unknown key; allowed here: {allowed}")


class _Invalid(Exception):
    """A value error; the caller adds file and key."""


def _kind(value: Any) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string", list: "an array",
            dict: "a table"}.get(type(value), type(value).__name__)


#: The largest float32: Mitsuba computes in float32 and both renderers write float32 images, so a larger
#: number would reach them as inf (an intensity of 1e39 would shade every lit pixel NaN or inf).
FLOAT32_MAX = float(np.finfo(np.float32).max)


#: What a scene may ask of the renderers, capped at what they manage on the machines the harness runs on
#: (2 cores, 24 GB, shared), measured there:
#:
#: - MAX_SIDE: pixels along the width or the height (EXR and Mitsuba's film take far more; a cap keeps a
#:   typo such as 16384 * 10 from reaching them).
#: - MAX_PIXELS: width × height. Mitsuba keeps about 420 bytes per pixel while rendering (the RGB film and
#:   the 17 AOV channels in float32, and its wavefront): `harness render ambient_sphere` peaks at 1.85 GB
#:   RSS at 2048² and 7.1 GB at 4096² (`/usr/bin/time -v`); 16384² would need 110 GB, and Mitsuba stops
#:   with "Tensor(): invalid size".
#: - MAX_TRIANGLES: triangles of the scene's tessellated objects. Triangulating (welding, vertex normals)
#:   and rendering take about 650 bytes and 13 µs per triangle (10⁶: 0.7 GB, 13 s); a sphere of
#:   tessellation 4096 (1.7·10⁷ triangles) took 9.5 GB and two minutes, a teapot of tessellation 4096
#:   (1.1·10⁹) runs out of memory. 4·10⁶ stays under 3 GB and a minute, four times what `bench raster` asks.
MAX_SIDE = 16384
MAX_PIXELS = 4096 * 4096
MAX_TRIANGLES = 4_000_000
#: The reason of the caps, in the messages that enforce them.
CAP_REASON = "the most the renderers handle within a few GB of memory (harness.scene.load)"


def check_resolution(width: int, height: int) -> str | None:
    """Why ``width`` × ``height`` is beyond :data:`MAX_SIDE` / :data:`MAX_PIXELS`, or None if it is not."""
    for name, side in (("width", width), ("height", height)):
        if side > MAX_SIDE:
            return f"{name} must be <= {MAX_SIDE}, got {side}"
    if width * height > MAX_PIXELS:
        return (f"{width} x {height} = {width * height} pixels; at most {MAX_PIXELS} (4096 x 4096), "
                f"{CAP_REASON}")
    return None


#: float32's unit roundoff: a coordinate as the renderers hold it (Mitsuba's rays and shapes are float32) is off
#: by up to this much of its magnitude, and so is each component of a unit ray direction.
FLOAT32_ROUNDOFF = 2.0**-24
#: How far that rounding may move a camera ray at the scene, in pixels: an eighth keeps every pixel's sample
#: well inside the pixel, so that both renderers still see the scene at the pixel centres they are compared at.
MAX_RAY_ERROR_PX = 1 / 8


def fov_precision_problem(fov: float, width: int) -> str | None:
    """Why float32 cannot aim camera rays at pixels as narrow as ``fov`` over ``width`` gives, or None.

    A ray from the origin ``o`` to a point near the target ``p`` at distance D is off by up to √3·u·(|o| + D)
    (the rounded origin, and the rounded direction over D) and meets a surface rounded by √3·u·|p| (u =
    :data:`FLOAT32_ROUNDOFF`); a pixel is D·2·tan(fov/2)/width wide there. Even at best (|o|, |p| <= D) that
    is 3·√3·u·D: a narrower pixel than this bound allows is missed wherever the scene lies (Mitsuba rendered
    ``fov = 1e-6`` black). A scene far from the world's origin loses precision in the same way, but renders:
    ``harness stability`` measures what that costs.
    """
    pixel = 2 * math.tan(math.radians(fov) / 2) / width  # at unit depth
    error = 3 * math.sqrt(3) * FLOAT32_ROUNDOFF / pixel
    if error <= MAX_RAY_ERROR_PX:
        return None
    least = 2 * math.degrees(math.atan(3 * math.sqrt(3) * FLOAT32_ROUNDOFF / MAX_RAY_ERROR_PX * width / 2))
    return (f"must be >= {least:.3g} degrees at width {width}, got {fov:g}: narrower, float32 rounding of the "
            f"camera's rays (2^-24 of their length) moves them by {error:.3g} pixels, more than "
            f"{MAX_RAY_ERROR_PX:g}")


def _finite(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _Invalid(f"must be a number, got {_kind(value)} {value!r}")
    if not math.isfinite(value):
        raise _Invalid(f"must be finite, got {value}")
    if abs(value) > FLOAT32_MAX:
        raise _Invalid(f"must be within ±{FLOAT32_MAX:.7g} (the float32 range the renderers compute and "
                       f"store in), got {value:g}")
    return float(value)


def number(lo: float | None = None, hi: float | None = None, *, lo_open=False, hi_open=False):
    def parse(value, key):
        x = _finite(value)
        if lo is not None and (x <= lo if lo_open else x < lo):
            raise _Invalid(f"must be {'>' if lo_open else '>='} {lo:g}, got {x:g}")
        if hi is not None and (x >= hi if hi_open else x > hi):
            raise _Invalid(f"must be {'<' if hi_open else '<='} {hi:g}, got {x:g}")
        return x
    return parse


def integer(lo: int | None = None, hi: int | None = None):
    def parse(value, key):
        if isinstance(value, bool) or not isinstance(value, int):
            raise _Invalid(f"must be an integer, got {_kind(value)} {value!r}")
        if lo is not None and value < lo:
            raise _Invalid(f"must be >= {lo}, got {value}")
        if hi is not None and value > hi:
            raise _Invalid(f"must be <= {hi}, got {value}")
        return value
    return parse


def boolean(value, key):
    if not isinstance(value, bool):
        raise _Invalid(f"must be true or false, got {_kind(value)} {value!r}")
    return value


def string(value, key):
    if not isinstance(value, str) or not value:
        raise _Invalid(f"must be a non-empty string, got {_kind(value)} {value!r}")
    return value


def vector(length: int = 3, *, nonzero=False, lo: float | None = None):
    def parse(value, key):
        if not isinstance(value, list) or len(value) != length:
            raise _Invalid(f"must be an array of {length} numbers, got {_kind(value)} {value!r}")
        try:
            out = tuple(_finite(v) for v in value)
        except _Invalid as exc:
            raise _Invalid(f"{exc} (in {value!r})") from None
        if lo is not None and min(out) < lo:
            raise _Invalid(f"components must be >= {lo:g}, got {list(out)}")
        if nonzero and not any(out):
            raise _Invalid("must not be the zero vector (it has no direction)")
        return out
    return parse


def rgb(value, key):
    """An RGB triple or one number for grey; components >= 0."""
    if isinstance(value, list):
        return vector(3, lo=0.0)(value, key)
    x = number(0.0)(value, key)
    return (x, x, x)


def scale3(value, key):
    if isinstance(value, list):
        out = vector(3)(value, key)
    else:
        x = _finite(value)
        out = (x, x, x)
    if min(abs(v) for v in out) == 0:
        raise _Invalid(f"must not be zero in any axis (the object would collapse), got {value!r}")
    return out


def choice(*allowed: str):
    def parse(value, key):
        if value not in allowed:
            raise _Invalid(f"must be one of {', '.join(map(repr, allowed))}, got {value!r}")
        return value
    return parse


def _camera(t: _Table) -> m.Camera:
    cam = m.Camera(
        origin=t.get("origin", vector()),
        target=t.get("target", vector()),
        up=t.get("up", vector(nonzero=True), (0.0, 1.0, 0.0)),
        fov=t.get("fov", number(0.0, 180.0, lo_open=True, hi_open=True)),
        width=t.get("width", integer(1, MAX_SIDE)),
        height=t.get("height", integer(1, MAX_SIDE)),
        near=t.get("near", number(0.0, lo_open=True), 1e-2),
        far=t.get("far", number(0.0, lo_open=True), 1e4),
    )
    t.finish()
    forward = np.subtract(cam.target, cam.origin)
    if not np.any(forward):
        raise t.error("target", "must differ from camera.origin (the view direction is undefined)")
    if np.linalg.norm(np.cross(forward, cam.up)) <= 1e-9 * np.linalg.norm(forward) * np.linalg.norm(cam.up):
        raise t.error("up", "must not be parallel to target - origin (the image orientation is undefined)")
    too_large = check_resolution(cam.width, cam.height)
    if too_large:
        raise t.error("height", too_large)
    if cam.far <= cam.near:
        raise t.error("far", f"must be > camera.near = {cam.near:g}, got {cam.far:g}")
    imprecise = fov_precision_problem(cam.fov, cam.width)
    if imprecise:
        raise t.error("fov", imprecise)
    return cam


def _material(t: _Table, name: str) -> m.Material:
    ka = t.get("ka", rgb, (0.0, 0.0, 0.0))
    kd = t.get("kd", rgb, (0.5, 0.5, 0.5))
    ks = t.get("ks", rgb, (0.0, 0.0, 0.0))
    model = t.get("model", choice(*specular_models()), DEFAULT_SPECULAR_MODEL)
    exponent = specular_model(model).parameter("n")  # its default and range are the model's
    n = t.get("n", number(*(None if math.isinf(bound) else bound for bound in (exponent.low, exponent.high))),
              exponent.default)
    mat = m.Material(name=name, ka=ka, kd=kd, ks=ks, n=n, model=model)
    t.finish()
    return mat


def _transform(t: _Table) -> m.Transform:
    return m.Transform(
        translate=t.get("translate", vector(), (0.0, 0.0, 0.0)),
        rotate=t.get("rotate", vector(), (0.0, 0.0, 0.0)),
        scale=t.get("scale", scale3, (1.0, 1.0, 1.0)),
    )


def _material_name(t: _Table, materials: dict[str, m.Material], key: str = "material") -> str:
    material = t.get(key, string)
    if material not in materials:
        known = ", ".join(sorted(materials)) or "none defined"
        raise t.error(key, f"unknown material {material!r}; defined: {known}")
    return material


def _object(t: _Table, entry: int, index: int, materials: dict[str, m.Material], base_dir: Path) -> list[m.Object]:
    """The objects of ``objects[entry]`` from ``index`` on: one, or one per material of an OBJ mesh that
    takes its materials from the file (which adds them to ``materials``)."""
    shape = t.get("shape", choice(*m.OBJECT_TYPES))
    if shape == "mesh":
        return _mesh(t, entry, index, materials, base_dir)
    common = dict(
        name=t.get("name", string, f"{shape}{index}"),
        material=_material_name(t, materials),
        smooth=t.get("smooth", boolean, True),
        index=index,
    )
    tess = integer(1, 4096)
    if shape == "sphere":
        obj = m.Sphere(**common, center=t.get("center", vector(), (0.0, 0.0, 0.0)),
                       radius=t.get("radius", number(0.0, lo_open=True)),
                       tessellation=t.get("tessellation", integer(3, 4096), 32))
    elif shape == "rectangle":
        size = t.get("size", vector(2), (2.0, 2.0))
        if min(size) <= 0:
            raise t.error("size", f"both sides must be > 0, got {list(size)}")
        obj = m.Rectangle(**common, center=t.get("center", vector(), (0.0, 0.0, 0.0)),
                          normal=t.get("normal", vector(nonzero=True), (0.0, 1.0, 0.0)), size=size,
                          tangent=t.get("tangent", vector(nonzero=True), None),
                          tessellation=t.get("tessellation", tess, 1))
        if obj.tangent is not None:
            n = np.asarray(obj.normal) / np.linalg.norm(obj.normal)
            tang = np.asarray(obj.tangent) / np.linalg.norm(obj.tangent)
            if np.linalg.norm(tang - np.dot(tang, n) * n) < 1e-6:
                raise t.error("tangent", "must not be parallel to the normal")
    elif shape == "cylinder":
        obj = m.Cylinder(**common, p0=t.get("p0", vector(), (0.0, 0.0, 0.0)),
                         p1=t.get("p1", vector(), (0.0, 1.0, 0.0)),
                         radius=t.get("radius", number(0.0, lo_open=True)),
                         tessellation=t.get("tessellation", integer(3, 4096), 32))
        if obj.p0 == obj.p1:
            raise t.error("p1", "must differ from p0 (the cylinder has no axis)")
    else:
        # 2 is the least at which no Bezier patch degenerates into zero-area triangles (the spout tip).
        obj = m.Teapot(**common, transform=_transform(t), tessellation=t.get("tessellation", integer(2, 4096), 8))
    t.finish()
    return [obj]


#: Mesh files that bring their own materials (the MTL of an OBJ); the materials of every other format are
#: not the seed's model: glTF's are metallic-roughness, a microfacet model no Phong coefficients reproduce.
_MATERIAL_FORMATS = (".obj",)


def _mesh(t: _Table, entry: int, index: int, materials: dict[str, m.Material], base_dir: Path) -> list[m.Mesh]:
    rel = t.get("file", string)
    path = (base_dir / rel).resolve()
    if not path.is_file():
        raise t.error("file", f"mesh file not found: {path}")
    if "tessellation" in t.data:
        raise t.error("tessellation", "not used by shape 'mesh' (its triangles come from the file); remove it")
    own_materials = path.suffix.lower() in _MATERIAL_FORMATS
    if "material" not in t.data and not own_materials:
        raise t.error("material", f"missing required key: a {path.suffix or 'suffix-less'} file brings no Phong "
                      "materials (only an OBJ's MTL does; glTF's metallic-roughness has no Phong equivalent)")
    common = dict(smooth=t.get("smooth", boolean, True), file=path, transform=_transform(t), entry=entry)
    name = t.get("name", string, f"mesh{entry}")
    mapping = t.table("materials", required=False)
    if "material" in t.data:
        if mapping is not None:
            raise t.error("materials", "give either material (one for the whole mesh) or materials (per usemtl "
                          "name of the file), not both")
        material = _material_name(t, materials)
        t.finish()
        return [m.Mesh(name=name, material=material, index=index, **common)]
    from harness.scene.wavefront import obj_materials, read_obj

    obj = read_obj(path)
    mapped = {}
    if mapping is not None:
        for group in mapping.data:
            if group not in obj.groups:
                used = ", ".join(repr(g) for g in obj.groups if g is not None) or "none"
                raise mapping.error(group, f"{path.name} has no usemtl {group!r} (it uses {used})")
            mapped[group] = _material_name(mapping, materials, group)
        mapping.finish()
    t.finish()
    from_file = obj_materials(obj, [g for g in obj.groups if g not in mapped])
    objects = []
    for k, group in enumerate(obj.groups):
        if group in mapped:
            material = mapped[group]
        else:
            source = from_file[group]
            material = f"{source.file.name}:{group}"
            imported = m.Material(name=material, **source.coefficients)
            if materials.setdefault(material, imported) != imported:
                raise t.error("file", f"material {material!r} of {source.file} differs from another of that "
                              "name in this scene; rename one of them")
        objects.append(m.Mesh(name=name if len(obj.groups) == 1 else f"{name}/{group}", material=material,
                              index=index + k, group=group, **common))
    return objects


def _check_triangles(file: Path, objects: tuple[m.Object, ...]) -> None:
    """:data:`MAX_TRIANGLES` over the tessellated objects, before any is triangulated."""
    from harness.scene.geometry import triangle_count

    total = 0
    for obj in objects:
        count = triangle_count(obj)
        if count is None:
            continue
        total += count
        if total > MAX_TRIANGLES:
            so_far = "" if total == count else f", {total} in the scene up to it"
            raise SceneError(file, f"objects[{obj.index}].tessellation",
                             f"{obj.tessellation} makes {count} triangles of this {obj.shape}{so_far}; a scene "
                             f"may have at most {MAX_TRIANGLES}, {CAP_REASON}")


def _light(t: _Table) -> m.Light:
    kind = t.get("type", choice(*m.LIGHT_TYPES))
    common = dict(intensity=t.get("intensity", rgb), shadows=t.get("shadows", boolean, False))
    if kind == "directional":
        light = m.DirectionalLight(**common, direction=t.get("direction", vector(nonzero=True)))
    else:
        attenuation = t.get("attenuation", vector(lo=0.0), (1.0, 0.0, 0.0))
        if not any(attenuation):
            raise t.error("attenuation", "c0 + c1·d + c2·d² must not be identically 0; use e.g. [1, 0, 0]")
        point = dict(position=t.get("position", vector()), attenuation=attenuation)
        if kind == "point":
            light = m.PointLight(**common, **point)
        else:
            light = m.SpotLight(**common, **point, direction=t.get("direction", vector(nonzero=True)),
                                cutoff=t.get("cutoff", number(0.0, 180.0)),
                                exponent=t.get("exponent", number(0.0), 0.0))
    t.finish()
    return light


def loads(text: str, file: str | Path = "<string>", *, base_dir: Path | None = None) -> m.Scene:
    """Parse and validate a scene from TOML text; ``file`` is used in messages and to resolve mesh paths."""
    file = Path(file)
    # A UTF-8 byte-order mark, which some Windows editors write, is no content; tomllib rejects it.
    text = text.removeprefix("\ufeff")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(file, "", f"not valid TOML: {exc}") from None
    root = _Table(file, "", data)
    base_dir = base_dir if base_dir is not None else file.parent
    name = root.get("name", string, file.stem)
    root.used.add("description")  # free text for people, ignored
    camera = _camera(root.table("camera"))
    amb = root.table("ambient", required=False)
    ambient = (0.0, 0.0, 0.0)
    if amb is not None:
        ambient = amb.get("intensity", rgb)
        amb.finish()
    # Optional: an OBJ mesh may bring every material the scene needs in its MTL.
    mats = root.table("materials", required=False)
    materials = {}
    if mats is not None:
        for mat_name in mats.data:
            materials[mat_name] = _material(mats.table(mat_name), mat_name)
        mats.finish()

    def array_of_tables(key: str) -> list[_Table]:
        root.used.add(key)
        items = data.get(key, [])
        if not isinstance(items, list):
            raise SceneError(file, key, f"must be an array of tables ([[{key}]]), got {_kind(items)}")
        return [_Table(file, f"{key}[{i}]", item) for i, item in enumerate(items)]

    objects: list[m.Object] = []
    for entry, t in enumerate(array_of_tables("objects")):
        objects += _object(t, entry, len(objects), materials, base_dir)
    objects = tuple(objects)
    if not objects:
        raise SceneError(file, "objects", "the scene has no objects; add at least one [[objects]] table")
    _check_triangles(file, objects)
    names = [o.name for o in objects]
    for i, n in enumerate(names):
        if names.index(n) != i:
            raise SceneError(file, f"{objects[i].key}.name", f"duplicate object name {n!r}")
    lights = tuple(_light(t) for t in array_of_tables("lights"))
    root.finish()
    return m.Scene(name=name, file=file, camera=camera, ambient=ambient, materials=materials,
                   objects=objects, lights=lights)


def load_scene(path: str | Path) -> m.Scene:
    """Load and validate a scene file. Raises :class:`~harness.errors.SceneError` on any mistake."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(path, "", f"cannot read scene file: {exc.strerror if isinstance(exc, OSError) else exc}") \
            from None
    return loads(text, path)
