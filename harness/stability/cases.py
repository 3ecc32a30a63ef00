"""The sweep of extremes behind ``harness stability``: every case, every backend, judged against the oracle.

Two kinds of case:

- *probe* cases (:class:`ProbeCase`): a plane z = 0 (normal +z) under chosen lights and materials, and
  surface points chosen to cover the extreme (a highlight n = 1e6 wide, a cone's edge, a grazing angle).
  The rasterizer's shading kernel runs at those points (float32 on their float32 rounding, float64 on
  them); Mitsuba's ``phong_integrator`` on camera rays aimed at them, and the oracle is evaluated at
  Mitsuba's own hit points and normals.
- *render* cases (:class:`RenderCase`): whole small images where the geometry is the extreme (degenerate
  and sliver triangles, a camera inside a sphere, the near plane through the floor, …), rendered by
  Mitsuba (float32) and the rasterizer (Phong shading, float32 and float64 arithmetic; float32 output);
  the oracle runs at each renderer's own AOVs (position, normal, object id).
- one *translation* case (:class:`TranslationCase`): the same scene moved far from the origin, whose
  image must stay the one rendered at the origin within the input-rounding law of that case.

:mod:`harness.stability.judge` states the tolerance, the bound and the threshold band.
"""

from __future__ import annotations

import math
import tempfile
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from harness.scene import loads
from harness.scene import model as m
from harness.shading import error_model as E
from harness.stability import judge as J
from harness.stability.backends import mitsuba_terms, raster_terms

#: (backend, arithmetic precision, output type) of every row.
BACKEND_PRECISIONS = (("mitsuba", "float32"), ("raster", "float32"), ("raster", "float64"))


#: The error model's precision of each row's backend, for values it computed at the points the oracle is given.
PRECISIONS = {("mitsuba", "float32"): E.MITSUBA, ("raster", "float32"): E.RASTER_FLOAT32,
              ("raster", "float64"): E.RASTER_FLOAT64}


@dataclass(frozen=True)
class Row:
    """One line of the sweep's table: a case on one backend in one precision (``verdict`` None: skipped)."""

    case: str
    what: str
    backend: str
    precision: str
    verdict: J.Verdict | None
    note: str = ""

    @property
    def skipped(self) -> bool:
        return self.verdict is None

    @property
    def passed(self) -> bool:
        """Ran and passed: a skipped row is not a passed one."""
        return self.verdict is not None and self.verdict.passed

    @property
    def status(self) -> str:
        """``accurate``, ``bounded only``, ``FAIL`` or ``skipped``."""
        return "skipped" if self.verdict is None else self.verdict.kind

    def to_dict(self) -> dict:
        v = self.verdict
        return {"case": self.case, "what": self.what, "backend": self.backend, "precision": self.precision,
                "status": self.status, "max_error": v and v.max_error, "tolerance": v and v.tolerance,
                "usage": v and v.usage, "finite": v and v.finite, "within": v and v.within,
                "points": v and v.points, "accurate": v and v.accurate, "at_threshold": v and v.at_threshold,
                "beyond_precision": v and v.beyond_precision,
                "passed": self.passed, "skipped": self.skipped, "note": self.note}


# -------------------------------------------------------------------------------------------------------------
# Scenes


def _toml(value) -> str:
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, int):
        return str(value)
    return repr(float(value))


def scene_text(body: str, *, origin=(0.0, 0.0, 3.0), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), width=16,
               height=12, near=1e-2, ambient=0.1, ka=1.0, kd=0.5, ks=0.5, n=10.0, model="phong") -> str:
    """TOML of a scene: camera, ambient, one material ``m``, then ``body`` (objects and lights)."""
    return (f"[camera]\norigin = {_toml(origin)}\ntarget = {_toml(target)}\nup = {_toml(up)}\nfov = 40.0\n"
            f"width = {width}\nheight = {height}\nnear = {_toml(near)}\n"
            f"[ambient]\nintensity = {_toml(ambient)}\n"
            f"[materials.m]\nka = {_toml(ka)}\nkd = {_toml(kd)}\nks = {_toml(ks)}\nn = {_toml(n)}\n"
            f"model = {_toml(model)}\n{body}")


def table(kind: str, **items) -> str:
    """A TOML array-of-tables entry ``[[kind]]`` with ``items``."""
    return f"[[{kind}]]\n" + "".join(f"{k} = {_toml(v)}\n" for k, v in items.items())


PLANE = table("objects", shape="rectangle", material="m", normal=(0.0, 0.0, 1.0), size=(40.0, 40.0))


def point(position, intensity=1.0, attenuation=(1.0, 0.0, 0.0)) -> str:
    return table("lights", type="point", position=position, intensity=intensity, attenuation=attenuation)


def spot(position, direction, cutoff, exponent=0.0, intensity=1.0, attenuation=(1.0, 0.0, 0.0)) -> str:
    return table("lights", type="spot", position=position, direction=direction, cutoff=cutoff, exponent=exponent,
                 intensity=intensity, attenuation=attenuation)


def directional(direction, intensity=1.0) -> str:
    return table("lights", type="directional", direction=direction, intensity=intensity)


def grid(center=(0.0, 0.0), half_width=1.0, count=21) -> np.ndarray:
    """count × count points of the plane z = 0 around ``center`` (the centre itself included)."""
    s = np.linspace(-half_width, half_width, count)
    x, y = np.meshgrid(center[0] + s, center[1] + s)
    return np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)


# -------------------------------------------------------------------------------------------------------------
# Probe cases


@dataclass(frozen=True)
class ProbeCase:
    """A plane z = 0 with normal +z, and surface points on it (module docstring)."""

    name: str
    what: str
    scene: str
    targets: np.ndarray

    def rows(self) -> list[Row]:
        scene = loads(self.scene, f"<{self.name}>")
        normal = np.tile([0.0, 0.0, 1.0], (len(self.targets), 1))
        obj = np.zeros(len(self.targets), np.int64)
        rows = []
        for backend, precision in BACKEND_PRECISIONS:
            if backend == "mitsuba":
                try:
                    mi = mitsuba_terms(scene, self.targets)
                except RuntimeError as exc:  # no JIT variant: the sweep still runs the rasterizer
                    rows.append(Row(self.name, self.what, backend, precision, None, f"skipped: {exc}"))
                    continue
                hit = mi["hit"]
                p, n, o, values = mi["position"][hit], mi["normal"][hit], mi["object_index"][hit], mi["terms"][hit]
                output, inf_allowed = "float32", J.arriving_overflows(scene, p)
            else:
                # float32: the kernel's inputs are float32; give the oracle the same rounded points.
                p = self.targets.astype(precision).astype(np.float64)
                n, o = normal, obj
                values = raster_terms(scene, p, n, o, precision)
                output, inf_allowed = precision, None
            bounds = E.term_bounds(scene, p, n, o, PRECISIONS[backend, precision])
            verdict = J.judge(values, bounds, J.upper_bound(scene, p, o), output=output, inf_allowed=inf_allowed)
            rows.append(Row(self.name, self.what, backend, precision, verdict))
        return rows


def _highlight_targets(n: float) -> np.ndarray:
    # Camera (0, 0, 3), light (0.5, 0, 1): the mirror point on z = 0 is x = 0.375. cosⁿα falls to e^-50 at
    # α ≈ 10/√n, roughly 15/√n units from it on the plane; at most 12 units (the plane is 40 wide).
    return grid((0.375, 0.0), min(12.0, 15.0 / math.sqrt(max(n, 1.0))))


def _exponent_case(n: float, label: str) -> ProbeCase:
    what = "specular exponent" if n < 1e12 else "beyond float32's aim: finite, <= 1"
    return ProbeCase(f"exponent n={label}", what, scene_text(PLANE + point((0.5, 0.0, 1.0)), n=n,
                                                                             kd=0.3, ks=0.7, ambient=0.05),
                     _highlight_targets(n))


def _blinn_exponent_case(n: float, label: str) -> ProbeCase:
    # The half vector is the normal where the mirror direction meets the viewer, so the highlight sits at
    # x = 0.375 too; β is about α/2 there, so the lobe is twice as wide as Phong's.
    what = "Blinn-Phong exponent" if n < 1e12 else "Blinn-Phong beyond float32's aim: finite, <= 1"
    return ProbeCase(f"blinn-phong n={label}", what, scene_text(PLANE + point((0.5, 0.0, 1.0)), n=n, kd=0.3,
                                                                  ks=0.7, ambient=0.05, model="blinn-phong"),
                     grid((0.375, 0.0), min(12.0, 30.0 / math.sqrt(max(n, 1.0)))))


def _grazing(c: float) -> str:
    # A directional light with N·L = c on the plane z = 0: L = (√(1 − c²), 0, c).
    return directional((-math.sqrt(1 - c * c), 0.0, -c))


def probe_cases() -> list[ProbeCase]:
    """Every probe case of the sweep."""
    wide = grid((0.0, 0.0), 1.5)
    f32_max = J.OUTPUT_MAX["float32"]
    cases = [_exponent_case(n, label) for n, label in
             ((0.0, "0"), (1.0, "1"), (1e3, "1e3"), (1e6, "1e6"), (1e9, "1e9"), (1e30, "1e30"))]
    # n = 1e30: a highlight ~1e-15 wide, which float32 cannot aim at; the tolerance is 1 (no accuracy claim),
    # finiteness and cosⁿα <= 1 are still checked.
    cases += [
        ProbeCase("grazing light +1e-4", "N·L → 0+", scene_text(PLANE + _grazing(1e-4), ambient=0.0), wide),
        ProbeCase("grazing light -1e-4", "N·L → 0-", scene_text(PLANE + _grazing(-1e-4), ambient=0.0), wide),
        ProbeCase("grazing light 1e-7", "N·L within rounding of 0", scene_text(PLANE + _grazing(1e-7)), wide),
        ProbeCase("grazing view", "N·V → 0", scene_text(PLANE + point((0.0, 0.0, 2.0)), origin=(0.0, -20.0, 0.01),
                                                        target=(0.0, 0.0, 0.0), up=(0.0, 0.0, 1.0)),
                  grid((0.0, 0.0), 2.0)),
        ProbeCase("back face", "camera behind the surface", scene_text(PLANE + point((0.5, 0.0, 1.0)),
                                                                       origin=(0.0, 0.0, -3.0)), wide),
        ProbeCase("light behind", "light behind the surface", scene_text(PLANE + point((0.5, 0.0, -1.0))), wide),
        ProbeCase("light on surface", "d → 0 (light in the plane)",
                  scene_text(PLANE + point((0.25, 0.25, 0.0), attenuation=(0.0, 0.0, 1.0))), grid((0.25, 0.25), 1.0)),
        ProbeCase("light 1e-6 above", "d → 0, 1/d² attenuation",
                  scene_text(PLANE + point((0.25, 0.25, 1e-6), intensity=1e-12, attenuation=(0.0, 0.0, 1.0))),
                  grid((0.25, 0.25), 1e-3)),
        ProbeCase("light 1e-20 above", "d → 0 where d² underflows float32",
                  scene_text(PLANE + point((0.0, 0.0, 1e-20))), grid((0.0, 0.0), 3e-20)),
        ProbeCase("far light 1e6", "1/d², d = 1e6", scene_text(PLANE + point((0.3, 0.2, 1e6), 1e12, (0, 0, 1))),
                  wide),
        ProbeCase("far light 1e18", "1/d², d = 1e18", scene_text(PLANE + point((0.3, 0.2, 1e18), 1e36, (0, 0, 1))),
                  wide),
        ProbeCase("far light 1e30", "no attenuation, d = 1e30", scene_text(PLANE + point((0.3, 0.2, 1e30))), wide),
        ProbeCase("attenuation c1 only", "att = 1/(c1·d)", scene_text(PLANE + point((0.0, 0.0, 1.0), 1.0, (0, 1, 0))),
                  wide),
        ProbeCase("attenuation 1e30", "huge c0, c2", scene_text(PLANE + point((0.0, 0.0, 1.0), 1e30, (1e30, 0, 0))
                                                                + point((0.5, 0.0, 1.0), 1e30, (0, 0, 1e30))), wide),
        ProbeCase("attenuation 1e-30", "tiny c0", scene_text(PLANE + point((0.0, 0.0, 1.0), 1e-30, (1e-30, 0, 0))),
                  wide),
        ProbeCase("spot cutoff 0", "cone of 0°: only its axis",
                  scene_text(PLANE + spot((0.0, 0.0, 1.0), (0.0, 0.0, -1.0), 0.0)), grid((0.0, 0.0), 0.2)),
        ProbeCase("spot cutoff 0.05", "narrow cone: float32 cos(cutoff) is 6 % off in 1 − cos",
                  scene_text(PLANE + spot((0.0, 0.0, 1.0), (0.0, 0.0, -1.0), 0.05)), grid((0.0, 0.0), 2e-3)),
        ProbeCase("spot cutoff 90", "cone edge through the light's plane",
                  scene_text(PLANE + spot((0.0, 0.0, 1.0), (1.0, 0.0, 0.0), 90.0, exponent=2.0)), wide),
        ProbeCase("spot cutoff 180", "every direction, behind the spot too",
                  scene_text(PLANE + spot((0.0, 0.0, 1.0), (0.0, 0.0, 1.0), 180.0)), wide),
        ProbeCase("spot edge 30", "points on the cone boundary",
                  scene_text(PLANE + spot((0.0, 0.0, 1.0), (0.0, 0.0, -1.0), 30.0)),
                  grid((0.0, 0.0), 0.6, 41)),
        ProbeCase("spot falloff 1e6", "falloff exponent 1e6",
                  scene_text(PLANE + spot((0.0, 0.0, 1.0), (0.0, 0.0, -1.0), 30.0, exponent=1e6), n=1.0),
                  grid((0.0, 0.0), 5e-3)),
        ProbeCase("intensity 1e-30", "float32 near underflow",
                  scene_text(PLANE + point((0.5, 0.0, 1.0), 1e-30), ambient=1e-30), wide),
        ProbeCase("intensity 1e30", "float32 large", scene_text(PLANE + point((0.5, 0.0, 1.0), 1e30), ambient=1e30),
                  wide),
        ProbeCase("overflow", "terms above 3.4e38 (float32 inf)",
                  scene_text(PLANE + point((0.5, 0.0, 1.0), 0.99 * f32_max), ambient=0.99 * f32_max, kd=4.0),
                  wide),
        ProbeCase("zero ambient, kd, ks", "every term exactly 0",
                  scene_text(PLANE + point((0.5, 0.0, 1.0), 0.99 * f32_max, (1e-10, 0, 0)), ambient=0.0, kd=0.0,
                             ks=0.0), wide),
        ProbeCase("zero kd, huge light", "kd = 0 with Ip·att = inf",
                  scene_text(PLANE + point((0.5, 0.0, 1.0), 0.99 * f32_max, (1e-10, 0, 0)), kd=0.0, n=1e3), wide),
    ]
    cases += [_blinn_exponent_case(n, label) for n, label in ((1e3, "1e3"), (1e6, "1e6"), (1e30, "1e30"))]
    cases += [
        ProbeCase("blinn-phong grazing light", "N·L → 0+ with the half vector",
                  scene_text(PLANE + _grazing(1e-4), ambient=0.0, model="blinn-phong"), wide),
        # Seen from below, lit from above on the line through the eye: L = −V at the origin, where L + V = 0 has
        # no direction (no half vector, no highlight) and around it H turns with rounding.
        ProbeCase("blinn-phong L = −V", "half vector undefined", scene_text(
            PLANE + point((0.0, 0.0, 1.0)), origin=(0.0, 0.0, -3.0), model="blinn-phong", n=0.0),
            grid((0.0, 0.0), 1e-6)),
    ]
    return cases


# -------------------------------------------------------------------------------------------------------------
# Render cases


def _terms_of(aovs: dict) -> np.ndarray:
    return np.stack([aovs["ambient"], aovs["diffuse"], aovs["specular"]], axis=-2).astype(np.float64)


def judge_render(scene: m.Scene, rgb_terms: np.ndarray, aovs: dict, precision: E.Precision) -> J.Verdict:
    """Judge a rendered image's terms (H, W, 3, 3) against the oracle at its own AOVs (float32 output).

    Background pixels must be exactly 0. Where the AOV normal is zero (degenerate geometry) the renderers
    shade ambient only, where the oracle has no normal to use (the error model says the same).
    """
    ids = np.rint(aovs["object_id"]).astype(np.int64).ravel()
    p = aovs["position"].astype(np.float64).reshape(-1, 3)
    n = aovs["normal"].astype(np.float64).reshape(-1, 3)
    covered = ids > 0
    values = rgb_terms.reshape(-1, 3, 3)
    zero = np.zeros((len(ids), 3, 3))
    bounds = E.TermBounds(zero, zero.copy(), zero.copy(), np.zeros(len(ids), dtype=bool))
    bound = zero.copy()
    if covered.any():
        inside = E.term_bounds(scene, p[covered], n[covered], ids[covered] - 1, precision)
        for name in ("value", "low", "high", "threshold"):
            getattr(bounds, name)[covered] = getattr(inside, name)
        bound[covered] = J.upper_bound(scene, p[covered], ids[covered] - 1)
    return J.judge(values, bounds, bound, output="float32")


@dataclass(frozen=True)
class RenderCase:
    """A whole image (module docstring). ``scene(folder)`` builds the scene, writing any mesh file there."""

    name: str
    what: str
    scene: Callable[[Path], m.Scene]
    geometry: str = "analytic"  # what Mitsuba renders: the exact shapes or the rasterizer's triangles

    def rows(self, folder: Path) -> list[Row]:
        from harness.raster import render

        scene = self.scene(folder)
        rows = []
        for backend, precision in BACKEND_PRECISIONS:
            if backend == "mitsuba":
                result = _mitsuba_render(scene, self.geometry)
                if result is None:
                    rows.append(Row(self.name, self.what, backend, precision, None, "skipped: no JIT variant"))
                    continue
            else:
                result = render(scene, shading="phong", dtype=precision)
            rows.append(Row(self.name, self.what, backend, precision,
                            judge_render(scene, _terms_of(result.aovs), result.aovs,
                                         E.render_precision(backend, precision))))
        return rows


def _mitsuba_render(scene: m.Scene, geometry: str):
    from harness.mitsuba.render import render_scene
    from harness.mitsuba.variant import select_variant

    if not select_variant("auto").startswith(("llvm", "cuda")):
        return None
    return render_scene(scene, geometry=geometry)


def _obj_file(folder: Path, name: str, vertices, faces, normals=None) -> Path:
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in vertices]
    if normals is not None:
        lines += [f"vn {x!r} {y!r} {z!r}" for x, y, z in normals]
        lines += ["f " + " ".join(f"{i + 1}//{i + 1}" for i in face) for face in faces]
    else:
        lines += ["f " + " ".join(str(i + 1) for i in face) for face in faces]
    path = folder / f"{name}.obj"
    path.write_text("\n".join(lines) + "\n")
    return path


def _mesh_scene(folder: Path, name: str, vertices, faces, normals=None, **kwargs) -> m.Scene:
    path = _obj_file(folder, name, vertices, faces, normals)
    body = table("objects", shape="mesh", material="m", file=str(path)) + point((0.3, 0.4, 2.0))
    return loads(scene_text(body, **kwargs), folder / f"{name}.toml")


def _bad_triangles(folder: Path) -> m.Scene:
    # A unit quad (two triangles), a zero-area triangle (collinear), one with a repeated vertex, a sliver
    # 1e-7 wide, and the quad's corners listed a second time (duplicate vertices).
    v = [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0), (-0.5, 0.5, 0), (0, 0.5, 0), (0.5, 0.5, 0),
         (-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0), (0.2, -0.9, 0.1), (0.2 + 1e-7, 0.9, 0.1)]
    f = [(0, 1, 2), (0, 2, 3), (4, 5, 6), (4, 4, 5), (11, 12, 12), (11, 8, 12), (7, 8, 9)]
    return _mesh_scene(folder, "bad_triangles", [tuple(map(float, p)) for p in v], f, n=20.0)


def _flipped_normals(folder: Path) -> m.Scene:
    v = [(-1.0, -1.0, 0.0), (1.0, -1.0, 0.0), (1.0, 1.0, 0.0), (-1.0, 1.0, 0.0)]
    return _mesh_scene(folder, "flipped", v, [(0, 1, 2), (0, 2, 3)], normals=[(0.0, 0.0, -1.0)] * 4)


def _sphere_scene(body: str, **kwargs) -> m.Scene:
    return loads(scene_text(body, **kwargs))


def render_cases() -> list[RenderCase]:
    """Every render case of the sweep."""
    sphere = table("objects", shape="sphere", material="m", radius=1.0, tessellation=48)
    return [
        RenderCase("terminator and silhouette", "N·L and N·V → 0 on a sphere",
                   lambda _: _sphere_scene(sphere + directional((-1.0, 0.0, -0.3)), origin=(0.0, 0.0, 4.0), n=30.0)),
        RenderCase("degenerate triangles", "zero-area, sliver, duplicate vertices", _bad_triangles, "mesh"),
        RenderCase("flipped normals", "vertex normals against the winding", _flipped_normals, "mesh"),
        RenderCase("sub-pixel triangles", "~60 triangles per pixel",
                   lambda _: _sphere_scene(table("objects", shape="sphere", material="m", radius=1.0,
                                                 tessellation=400) + point((2.0, 2.0, 3.0), 10.0, (0, 0, 1))),
                   "mesh"),
        RenderCase("camera inside", "camera inside a sphere, light inside",
                   lambda _: _sphere_scene(table("objects", shape="sphere", material="m", radius=2.0)
                                           + point((0.5, 0.5, 0.0)), origin=(0.0, 0.0, 0.5),
                                           target=(0.0, 0.0, -1.0))),
        RenderCase("near-plane crossing", "floor cut by the near plane",
                   lambda _: _sphere_scene(table("objects", shape="rectangle", material="m", size=(20.0, 20.0))
                                           + point((0.0, 1.0, -1.0), 1.0, (0, 0, 1)), origin=(0.0, 0.2, 0.0),
                                           target=(0.0, -0.3, -2.0), near=0.5)),
    ]


# -------------------------------------------------------------------------------------------------------------
# Far from the origin


#: How far, in units of u·|T|, a pixel's hit point in the moved scene (less T) may lie from the same pixel's hit
#: point at the origin: the camera origin, the ray's origin on the near plane and the hit point o + t·d are each
#: rounded at magnitude |T| (three roundings), and T's own subtraction one.
TRANSLATION_ULPS = 4.0


@dataclass(frozen=True)
class TranslationCase:
    """A sphere scene rendered at the origin and moved by ``offset`` along (1, 1, 1): the same image expected.

    Exactly, the moved scene's model at the moved hit point p₁ equals the origin scene's at p₁ − T. The two
    renders find each pixel's hit point to within δ = TRANSLATION_ULPS·u·|T| of each other (after removing T),
    where the normal of the unit sphere moves by δ as well. So every moved pixel must lie in the error model's
    interval of the *origin* scene at the origin render's AOVs with that extra uncertainty, widened by the moved
    render's own interval (its float32 AOVs at magnitude |T| and its arithmetic there): a float32 renderer far
    from the origin is allowed exactly what its precision at that magnitude costs, and a float64 one (float32
    output) little more than its output rounding. Pixels covered in only one of the two renders (a silhouette may
    move by δ) are not compared.
    """

    offset: float

    @property
    def name(self) -> str:
        return f"far from origin {self.offset:.0e}"

    what = "scene moved along (1, 1, 1)"

    def scene(self, offset: float) -> m.Scene:
        o = np.full(3, offset)
        body = (table("objects", shape="sphere", material="m", center=tuple(o), radius=1.0, tessellation=32)
                + point(tuple(o + [-2.0, 2.0, 4.0]), 20.0, (0, 0, 1)))
        return loads(scene_text(body, origin=tuple(o + [0.0, 0.0, 5.0]), target=tuple(o), width=32, height=24,
                                n=50.0))

    def rows(self) -> list[Row]:
        from harness.raster import render

        near, far = self.scene(0.0), self.scene(self.offset)
        shift = np.full(3, self.offset)
        rows = []
        for backend, precision in BACKEND_PRECISIONS:
            if backend == "mitsuba":
                images = [_mitsuba_render(s, "analytic") for s in (near, far)]
                if images[0] is None:
                    rows.append(Row(self.name, self.what, backend, precision, None, "skipped: no JIT variant"))
                    continue
            else:
                images = [render(s, shading="phong", dtype=precision) for s in (near, far)]
            origin, moved = images
            ids = np.rint(origin.aovs["object_id"]).astype(np.int64).ravel()
            same = (ids > 0) & (ids == np.rint(moved.aovs["object_id"]).astype(np.int64).ravel())
            model = E.render_precision(backend, precision)
            p_far = moved.aovs["position"].astype(np.float64).reshape(-1, 3)[same]
            n_far = moved.aovs["normal"].astype(np.float64).reshape(-1, 3)[same]
            own = E.term_bounds(far, p_far, n_far, ids[same] - 1, model)
            delta = TRANSLATION_ULPS * E.UNIT_ROUNDOFF[precision] * float(np.linalg.norm(shift))
            p_near = origin.aovs["position"].astype(np.float64).reshape(-1, 3)[same]
            n_near = origin.aovs["normal"].astype(np.float64).reshape(-1, 3)[same]
            # A ray moved sideways by delta hits a surface delta / |cos| further along it (|cos|: between the ray
            # and the normal), and the unit sphere's normal moves as its point does.
            to_eye = np.asarray(near.camera.origin) - p_near
            cos_view = np.abs(np.einsum("ij,ij->i", n_near, to_eye)) / np.linalg.norm(to_eye, axis=1)
            moved_by = delta / np.maximum(cos_view, delta)
            there = E.term_bounds(near, p_near, n_near, ids[same] - 1, model, position_error=moved_by,
                                  normal_error=moved_by)
            widened = E.TermBounds(there.value, there.low - own.width, there.high + own.width,
                                   there.threshold | own.threshold)
            verdict = J.judge(_terms_of(moved.aovs).reshape(-1, 3, 3)[same], widened,
                              J.upper_bound(far, p_far, ids[same] - 1), output="float32")
            rows.append(Row(self.name, self.what, backend, precision, verdict))
        return rows


TRANSLATIONS = (1e3, 1e5)


def summary(rows) -> dict:
    """Per backend and precision: rows accurate, bounded only, failed and skipped (:attr:`Row.status`)."""
    out: dict[str, Counter] = {}
    for row in rows:
        out.setdefault(f"{row.backend} {row.precision}", Counter())[row.status] += 1
    return {key: {s: counts[s] for s in ("accurate", "bounded only", "FAIL", "skipped")} for key, counts in out.items()}


def run_cases(progress: Callable[[str], None] | None = None) -> list[Row]:
    """Every case on every backend: the rows of ``harness stability``."""
    rows: list[Row] = []
    for case in probe_cases():
        rows += case.rows()
        if progress:
            progress(case.name)
    with tempfile.TemporaryDirectory(prefix="harness-stability-") as folder:
        for case in render_cases():
            rows += case.rows(Path(folder))
            if progress:
                progress(case.name)
    for offset in TRANSLATIONS:
        case = TranslationCase(offset)
        rows += case.rows()
        if progress:
            progress(case.name)
    return rows
