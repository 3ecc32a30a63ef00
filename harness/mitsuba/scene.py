"""Scene model -> Mitsuba 3 scene description, using our plugins.

Analytic shapes (sphere, rectangle, cylinder) become Mitsuba's exact analytic shapes with
``geometry="analytic"`` (the ground truth), or the rasterizer's own triangulation with
``geometry="mesh"``. Teapots and mesh files are always triangle meshes, with the same vertex normals the
rasterizer uses. Must be called after :func:`harness.mitsuba.variant.select_variant`.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from harness.scene import model as m
from harness.vocabulary import GEOMETRIES, MODES

if TYPE_CHECKING:
    from harness.plan import Plan



def _rgb(c) -> dict:
    return {"type": "rgb", "value": [float(x) for x in c]}


def sensor_dict(camera: m.Camera, *, spp: int = 1) -> dict:
    """A perspective sensor whose single sample per pixel lies exactly at the pixel centre.

    ``stratified`` with ``jitter = False`` and 1 spp puts the sample at (i + ½, j + ½); the ``box`` filter
    of radius ½ gives that sample the whole pixel. With ``spp > 1`` (path mode) the independent sampler
    spreads the samples over the pixel. Monochrome variants get a ``luminance`` film (the one pixel
    format they support).
    """
    import mitsuba as mi

    sampler = ({"type": "stratified", "sample_count": 1, "jitter": False} if spp == 1
               else {"type": "independent", "sample_count": spp})
    return {
        "type": "perspective",
        "fov": float(camera.fov),
        "fov_axis": "x",
        "near_clip": float(camera.near),
        "far_clip": float(camera.far),
        "to_world": mi.ScalarTransform4f().look_at(origin=list(camera.origin), target=list(camera.target),
                                                    up=list(camera.up)),
        "film": {"type": "hdrfilm", "width": camera.width, "height": camera.height, "rfilter": {"type": "box"},
                 "pixel_format": "luminance" if mi.is_monochromatic else "rgb",
                 "component_format": "float32"},
        "sampler": sampler,
    }


def bsdf_dict(material: m.Material, object_id: int, *, bsdf_mode: str = "classic") -> dict:
    return {"type": "phong", "ka": _rgb(material.ka), "kd": _rgb(material.kd), "ks": _rgb(material.ks),
            "n": float(material.n), "model": material.model, "mode": bsdf_mode, "object_id": object_id}


def mesh_object(name: str, tri, bsdf: dict):
    """A Mitsuba mesh with exactly these positions, faces and vertex normals."""
    import drjit as dr
    import mitsuba as mi

    from harness.plugins.loading import load_dict

    props = mi.Properties()
    props["bsdf"] = load_dict(bsdf)
    mesh = mi.Mesh(name, len(tri.p_world), len(tri.faces), props=props, has_vertex_normals=True)
    params = mi.traverse(mesh)
    params["vertex_positions"] = dr.ravel(mi.TensorXf(tri.p_world.astype(np.float32)).array)
    params["vertex_normals"] = dr.ravel(mi.TensorXf(tri.n_world.astype(np.float32)).array)
    params["faces"] = dr.ravel(mi.TensorXu(tri.faces.astype(np.uint32)).array)
    params.update()
    return mesh


def shape_dict(obj: m.Object, material: m.Material, *, geometry: str, bsdf_mode: str):
    import mitsuba as mi

    bsdf = bsdf_dict(material, obj.index, bsdf_mode=bsdf_mode)
    if geometry == "analytic" and obj.analytic:
        if isinstance(obj, m.Sphere):
            return {"type": "sphere", "center": list(obj.center), "radius": float(obj.radius), "bsdf": bsdf}
        if isinstance(obj, m.Cylinder):
            return {"type": "cylinder", "p0": list(obj.p0), "p1": list(obj.p1), "radius": float(obj.radius),
                    "bsdf": bsdf}
        if isinstance(obj, m.Rectangle):
            # Mitsuba's rectangle spans [-1, 1]² in local xy with normal +z.
            u, v, n = obj.frame()
            mat = np.eye(4)
            mat[:3, 0], mat[:3, 1], mat[:3, 2], mat[:3, 3] = u * obj.size[0] / 2, v * obj.size[1] / 2, n, obj.center
            return {"type": "rectangle", "to_world": mi.ScalarTransform4f(mat.tolist()), "bsdf": bsdf}
    return mesh_object(obj.name, obj.triangulate(), bsdf)


def light_dict(light: m.Light, bounding_sphere: tuple[np.ndarray, float]) -> dict:
    common = {"intensity": _rgb(light.intensity), "shadows": bool(light.shadows)}
    if isinstance(light, m.DirectionalLight):
        center, radius = bounding_sphere
        return {"type": "directional_light", "direction": list(light.direction), **common,
                "scene_center": [float(x) for x in center], "scene_radius": float(radius)}
    point = {"position": list(light.position), "attenuation": list(light.attenuation), **common}
    if isinstance(light, m.SpotLight):
        return {"type": "spot_light", **point, "direction": list(light.direction), "cutoff": float(light.cutoff),
                "exponent": float(light.exponent)}
    return {"type": "point_light", **point}


def scene_dict(scene: m.Scene, *, geometry: str = "analytic", mode: str = "direct", spp: int = 1,
               max_depth: int = 8, plan: Plan | None = None) -> dict:
    """The whole scene for ``mi.load_dict``. ``mode="path"`` uses normalized BSDFs and no ambient term.

    ``plan`` (:class:`harness.plan.Plan`) keeps only its lights, its shadow rays and its terms (the
    integrator's ``terms``); ``None`` models everything the scene describes.

    Lengths are in units of :meth:`harness.scene.model.Scene.length_unit` (1 for any scene of ordinary
    extent): Mitsuba's float32 intersection and ray offsets hold only for coordinates of about that size.
    """
    if geometry not in GEOMETRIES:
        raise ValueError(f"geometry: must be one of {GEOMETRIES}, got {geometry!r}")
    if mode not in MODES:
        raise ValueError(f"mode: must be one of {MODES}, got {mode!r}")
    scene = scene.scaled(1 / scene.length_unit())
    bsdf_mode = "classic" if mode == "direct" else "normalized"
    integrator = {"type": "phong_integrator", "ambient": _rgb(scene.ambient), "mode": mode}
    if mode == "path":
        integrator["max_depth"] = max_depth
    lights = dict(enumerate(scene.lights))
    if plan is not None:
        lights = {i: replace(scene.lights[i], shadows=i in plan.shadow_lights) for i in plan.lights}
        if len(plan.terms) < 3:  # the integrator's default is all three (and path mode takes only that)
            integrator["terms"] = ",".join(plan.terms)
    out = {"type": "scene", "integrator": integrator, "sensor": sensor_dict(scene.camera, spp=spp)}
    for obj in scene.objects:
        out[f"object_{obj.index}"] = shape_dict(obj, scene.material_of(obj), geometry=geometry,
                                                bsdf_mode=bsdf_mode)
    directional = any(isinstance(x, m.DirectionalLight) for x in lights.values())
    sphere = scene.bounding_sphere() if directional else None
    for i, light in lights.items():
        out[f"light_{i}"] = light_dict(light, sphere)
    return out
