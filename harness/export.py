"""Export a scene for someone else's renderer: meshes (OBJ, PLY, JSON), materials, lights and the camera.

``harness export SCENE --format obj|ply|json|all --out DIR`` writes::

    DIR/scene.json          the scene file it comes from (``source.file``, relative to DIR; absolute in exports
                            before that: :func:`source_file` reads both) and its content hash,
                            camera (4×4 view and projection matrices, pixel-centre rule), ambient Ia,
                            materials (ka, kd, ks, n, specular model), lights (Ip, attenuation, spot cone, direction),
                            objects (material, object id, mesh files), the shading rules: the seed's terms
    DIR/meshes/<object>.obj v / vn / f a//a b//b c//c: one normal per vertex, 1-based indices
    DIR/meshes/<object>.ply ASCII PLY: double x y z nx ny nz per vertex, int triangles
    DIR/meshes/<object>.json {"positions": [[x, y, z]…], "normals": […], "triangles": [[a, b, c]…]} (0-based)

The meshes are exactly the rasterizer's triangulation (:meth:`harness.scene.model.Object.triangulate`), in
world space, with its vertex normals, written with 17 significant digits so that they read back bit for bit.

Camera conventions (OpenGL): column vectors, ``p_clip = projection @ view @ (x, y, z, 1)``; eye space is
right-handed, +x right, +y up, looking down −z; NDC z runs from −1 (near) to +1 (far). Pixel (i, j)
(column i from the left, row j from the top) has its centre at NDC ``x = 2(i + ½)/W − 1``,
``y = 1 − 2(j + ½)/H``; one sample per pixel, at that centre. The framing is Mitsuba's perspective sensor
(:mod:`harness.raster.camera`): ``fov`` is the full angle along the image width.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from harness.jsonio import dumps
from harness.paths import safe_name
from harness.registry import SHADING_METHODS, specular_model, specular_models
from harness.scene import model as m
from harness.vocabulary import MESH_FORMATS

SCENE_FILE = "scene.json"
MESH_DIR = "meshes"
#: Version of the layout of ``scene.json``; a reader can refuse versions it does not know.
EXPORT_VERSION = 1
#: Enough decimal digits to read a float64 back exactly.
_DIGITS = 17

def shading_rules() -> dict:
    """The shading rules as the harness's rasterizer applies them (written to ``scene.json``): the model, each
    registered specular model's formula and each shading method's rule, from :mod:`harness.registry`."""
    return {
        "model": "I = ka*Ia + sum over lights of Ip*att*(kd*cos_theta + ks*spec), per RGB channel; "
                 "cos_theta = N.L, V = unit(eye - p), L = unit(light - p) (directional: L = -direction); "
                 "spec depends on the material's 'model' (see 'specular'); a light with N.L <= 0 adds nothing "
                 "(no diffuse, no specular); lights with shadows = true add nothing where the segment "
                 "from p to the light (a directional light: the ray along L) hits any triangle",
        "specular": {name: specular_model(name).formula for name in specular_models()},
        "attenuation": "att = 1/(c0 + c1*d + c2*d^2) for point and spot lights (d: distance to the light), "
                       "1 for directional lights",
        "spot": "att is multiplied by cos_psi^exponent where psi <= cutoff_deg and by 0 outside; "
                "cos_psi = dot(unit(p - position), unit(direction))",
        **{name: method.rule for name, method in SHADING_METHODS.items()},
        "pixels": "one sample per pixel at its centre, no anti-aliasing; background (0, 0, 0); linear radiance, "
                  "no tone mapping, no clamping, no sRGB encoding (a PNG is read as sRGB-encoded)",
        "visibility": "nearest surface wins (depth test), no back-face culling; triangles are counter-clockwise "
                      "seen from the side their normals point to",
    }


# -- scenes by name or path, and resolution overrides --------------------------------------------------------


# -- camera --------------------------------------------------------------------------------------------------

def view_matrix(camera: m.Camera) -> np.ndarray:
    """World -> OpenGL eye space (4, 4): +x right, +y up, the camera looking down −z from the origin.

    It is Mitsuba's world-to-camera transform (camera +x left, +z forward) followed by diag(−1, 1, −1):
    the same right-handed frame turned half a turn about y.
    """
    flip = np.diag([-1.0, 1.0, -1.0, 1.0])
    return flip @ np.linalg.inv(camera.to_world())


def projection_matrix(camera: m.Camera) -> np.ndarray:
    """Eye -> clip space (4, 4), OpenGL's ``glFrustum`` form: NDC z = −1 at ``near`` and +1 at ``far``.

    ``fov`` is the full angle along the width, so ``P[0, 0] = cot(fov/2)`` and ``P[1, 1] = aspect·cot(fov/2)``
    (``aspect = width / height``); the vertical field of view is ``2·atan(tan(fov/2) / aspect)``.
    """
    cot = 1.0 / math.tan(math.radians(camera.fov) / 2.0)
    near, far = float(camera.near), float(camera.far)
    return np.array([
        [cot, 0.0, 0.0, 0.0],
        [0.0, camera.aspect * cot, 0.0, 0.0],
        [0.0, 0.0, (far + near) / (near - far), 2.0 * far * near / (near - far)],
        [0.0, 0.0, -1.0, 0.0],
    ])


def pixel_centre_ndc(i, j, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """NDC (x, y) of the centre of pixel column ``i``, row ``j`` (row 0 at the top)."""
    i, j = np.asarray(i, dtype=np.float64), np.asarray(j, dtype=np.float64)
    return 2.0 * (i + 0.5) / width - 1.0, 1.0 - 2.0 * (j + 0.5) / height


def camera_record(camera: m.Camera) -> dict:
    """The camera's part of ``scene.json``: matrices (row-major nested lists and column-major flat) and
    the parameters they come from."""
    view, proj = view_matrix(camera), projection_matrix(camera)
    tan_half_x = math.tan(math.radians(camera.fov) / 2.0)
    return {
        "eye": list(camera.origin), "target": list(camera.target), "up": list(camera.up),
        "fov_x_deg": camera.fov, "fov_y_deg": math.degrees(2.0 * math.atan(tan_half_x / camera.aspect)),
        "aspect": camera.aspect, "near": camera.near, "far": camera.far,
        "width": camera.width, "height": camera.height,
        "view": view.tolist(), "projection": proj.tolist(), "view_projection": (proj @ view).tolist(),
        "view_column_major": view.T.ravel().tolist(), "projection_column_major": proj.T.ravel().tolist(),
        "conventions": {
            "matrices": "p_clip = projection @ view @ [x, y, z, 1] (column vectors); 'view' and "
                        "'projection' are row-major nested lists [row][column]; *_column_major are the same "
                        "matrices flattened column by column (glUniformMatrix4fv with transpose = GL_FALSE, "
                        "WGSL mat4x4)",
            "eye_space": "right-handed: +x right, +y up, the camera at the origin looking down -z",
            "ndc": "x, y in [-1, 1] (+x right, +y up), z in [-1, 1] (-1 at near, +1 at far), OpenGL",
            "pixel_centre": "pixel (i, j), column i from the left, row j from the top: centre at "
                            "ndc_x = 2*(i + 0.5)/width - 1, ndc_y = 1 - 2*(j + 0.5)/height",
            "primary_ray": "through pixel (i, j): eye-space direction (ndc_x*tan(fov_x/2), "
                           "ndc_y*tan(fov_x/2)/aspect, -1), world direction = inverse(view)[:3, :3] @ it",
            "image_rows": "row 0 of the output image is the top row (OpenGL's glReadPixels returns the "
                          "bottom row first: flip it)",
        },
    }


# -- lights, materials ---------------------------------------------------------------------------------------

def light_record(light: m.Light) -> dict:
    """One light in the seed's terms: ``Ip`` (RGB), and per type position, attenuation, cone, direction."""
    record = {"type": light.type, "Ip": list(light.intensity), "shadows": bool(light.shadows)}
    if isinstance(light, m.DirectionalLight):
        unit = np.asarray(light.direction, dtype=np.float64)
        record["direction"] = (unit / np.linalg.norm(unit)).tolist()  # the way the light travels
        return record
    record["position"] = list(light.position)
    record["attenuation"] = list(light.attenuation)
    if isinstance(light, m.SpotLight):
        axis = np.asarray(light.direction, dtype=np.float64)
        record["direction"] = (axis / np.linalg.norm(axis)).tolist()
        record["cutoff_deg"] = light.cutoff
        record["exponent"] = light.exponent
    return record


def material_record(material: m.Material) -> dict:
    """A material in the seed's terms; ``model`` names its specular term (``shading.specular`` spells it out)."""
    return {"ka": list(material.ka), "kd": list(material.kd), "ks": list(material.ks), "n": material.n,
            "model": material.model}


# -- meshes --------------------------------------------------------------------------------------------------

def _number(x: float) -> str:
    return f"{x:.{_DIGITS}g}"


def obj_text(name: str, mesh) -> str:
    """Wavefront OBJ of a triangle mesh: ``v``, ``vn`` (one per vertex, same index), ``f a//a b//b c//c``."""
    lines = [f"# shading-harness export: {len(mesh.p_world)} vertices, {len(mesh.faces)} triangles, "
             "world space", f"o {name}"]
    lines += [f"v {_number(x)} {_number(y)} {_number(z)}" for x, y, z in mesh.p_world]
    lines += [f"vn {_number(x)} {_number(y)} {_number(z)}" for x, y, z in mesh.n_world]
    lines += [f"f {a}//{a} {b}//{b} {c}//{c}" for a, b, c in (mesh.faces + 1)]
    return "\n".join(lines) + "\n"


def ply_text(name: str, mesh) -> str:
    """ASCII PLY of a triangle mesh: double ``x y z nx ny nz`` per vertex, ``int`` vertex indices per face."""
    header = ["ply", "format ascii 1.0", f"comment shading-harness export of {name}, world space",
              f"element vertex {len(mesh.p_world)}",
              *(f"property double {c}" for c in ("x", "y", "z", "nx", "ny", "nz")),
              f"element face {len(mesh.faces)}", "property list uchar int vertex_indices", "end_header"]
    rows = [" ".join(map(_number, (*p, *n))) for p, n in zip(mesh.p_world, mesh.n_world, strict=True)]
    rows += [f"3 {a} {b} {c}" for a, b, c in mesh.faces]
    return "\n".join(header + rows) + "\n"


def json_mesh(mesh) -> dict:
    return {"positions": mesh.p_world.tolist(), "normals": mesh.n_world.tolist(),
            "triangles": mesh.faces.tolist()}


def export_scene(scene: m.Scene, out_dir: str | Path, *, formats=MESH_FORMATS) -> Path:
    """Write ``scene.json`` and the meshes of ``scene`` in ``formats`` into ``out_dir``; return the first.

    Parameters
    ----------
    scene
        The scene (its camera's width and height are the exported resolution).
    out_dir
        Folder to write into (created if needed; existing files of the same names are replaced).
    formats
        Mesh formats among :data:`MESH_FORMATS`; ``scene.json`` is always written.

    Raises
    ------
    ValueError
        For an unknown or empty ``formats``.
    """
    formats = tuple(dict.fromkeys(formats))
    unknown = [f for f in formats if f not in MESH_FORMATS]
    if unknown or not formats:
        raise ValueError(f"formats: choose one or more of {MESH_FORMATS}, got {formats!r}")
    from harness.jsonio import write_json

    out = Path(out_dir)
    (out / MESH_DIR).mkdir(parents=True, exist_ok=True)
    objects = []
    for obj in scene.objects:
        mesh = obj.triangulate()
        stem = f"{obj.index:02d}_{safe_name(obj.name)}"
        files = {}
        for fmt in formats:
            path = out / MESH_DIR / f"{stem}.{fmt}"
            if fmt == "obj":
                path.write_text(obj_text(obj.name, mesh))
            elif fmt == "ply":
                path.write_text(ply_text(obj.name, mesh))
            else:
                path.write_text(dumps(json_mesh(mesh), indent=None, sort_keys=False))
            files[fmt] = f"{MESH_DIR}/{path.name}"
        objects.append({"name": obj.name, "id": obj.index + 1, "shape": obj.shape, "material": obj.material,
                        "smooth": obj.smooth, "vertices": len(mesh.p_world), "triangles": len(mesh.faces),
                        "files": files})
    record = {
        "format": "shading-harness-scene", "version": EXPORT_VERSION, "name": scene.name,
        # Relative to the export's folder, so that the folder moves with the scenes (say, a clone of the repository).
        "source": {"file": os.path.relpath(Path(scene.file).resolve(), out.resolve()),
                   "content_hash": scene.content_hash()},
        "image": {"width": scene.camera.width, "height": scene.camera.height, "background": [0.0, 0.0, 0.0]},
        "camera": camera_record(scene.camera),
        "Ia": list(scene.ambient),
        "materials": {name: material_record(mat) for name, mat in scene.materials.items()},
        "lights": [light_record(light) for light in scene.lights],
        "objects": objects,
        "shading": shading_rules(),
    }
    path = out / SCENE_FILE
    write_json(path, record)
    return path


def source_file(scene_json: str | Path, record: dict | None = None) -> Path:
    """The scene file that ``scene_json`` (a ``scene.json`` written by :func:`export_scene`) was exported from:
    its ``source.file`` resolved against the folder of ``scene_json`` (an absolute one, as older exports wrote,
    is taken as it is). ``record`` is the parsed ``scene_json`` where the caller has read it already.

    Raises
    ------
    harness.errors.UserError
        If ``scene_json`` cannot be read or names no source file.
    """
    import json

    from harness.errors import UserError

    path = Path(scene_json)
    if record is None:
        try:
            record = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise UserError(f"{path}: cannot read the exported scene: {exc}") from None
    source = record.get("source") if isinstance(record, dict) else None
    file = source.get("file") if isinstance(source, dict) else None
    if not isinstance(file, str) or not file:
        raise UserError(f"{path}: source.file: missing (not a scene.json of `harness export`)")
    return Path(os.path.normpath(path.parent / file))
