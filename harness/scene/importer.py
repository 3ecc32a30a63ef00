"""A scene that renders a model at once: the TOML ``harness import`` writes for an OBJ/MTL (or any mesh file).

The camera looks along ``view`` at the centre of the model's bounding sphere, from the distance at which the
sphere just fits the narrower of the two fields of view (with a margin), and clips at the sphere. A key
light sits above and to the left of the camera, an optional fill light below and to its right, and a dim
ambient light lets the MTL's ``Ka`` show. An OBJ's materials are copied into ``[materials]`` and mapped per
``usemtl`` name (``[objects.materials]``), so that editing the TOML changes them; the mesh is referenced by a
path relative to the scene file. Other formats, and an OBJ without ``usemtl``, get one grey material to edit:
their materials are not the seed's model (glTF's metallic-roughness is a microfacet model that no Phong
coefficients reproduce), or there are none.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from harness.errors import ParameterError
from harness.scene.load import FLOAT32_ROUNDOFF, check_resolution, fov_precision_problem
from harness.vocabulary import IMPORT_FOV, IMPORT_VIEW

DEFAULT_SIZE = (320, 240)
#: How much larger than the bounding sphere the framed field is (so the silhouette does not touch the border).
FRAME_MARGIN = 1.1
KEY_INTENSITY, FILL_INTENSITY, AMBIENT_INTENSITY = 0.9, 0.3, 0.15


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    v = v / np.abs(v).max()  # first to the order of 1: the norm of (1e-300, …) underflows to 0
    return v / np.linalg.norm(v)


def _quoted(text: str) -> str:
    """A TOML basic string (JSON's escapes are TOML's)."""
    return json.dumps(text, ensure_ascii=False)


#: Significant digits of the camera's position and target: 9 round-trip a float32, so that writing them adds no
#: error to what the renderers hold (a wide fov frames the model from just outside its bounding sphere).
CAMERA_DIGITS = 9
#: How much nearer than the model's bounding sphere the camera must stay, in float32 roundings of its
#: coordinates: 100, so that rounding moves the model's nearest points by at most 1% of their depth.
GAP_ROUNDINGS = 100


def _number(x: float, digits: int = 6) -> str:
    return f"{float(x):.{digits}g}"


def _vector(v, digits: int = 6) -> str:
    return "[" + ", ".join(_number(x, digits) for x in v) + "]"


def _check_gap(gap: float, magnitude: float, fov: float) -> None:
    """Refuse a ``fov`` so wide that the framing camera sits nearer to the bounding sphere than
    :data:`GAP_ROUNDINGS` float32 roundings of its coordinates (of ``magnitude``)."""
    least = GAP_ROUNDINGS * math.sqrt(3) * FLOAT32_ROUNDOFF * magnitude
    if gap < least:
        raise ParameterError("fov", f"{fov:g} degrees frames the model from {gap:.3g} off its bounding sphere, "
                                    f"less than {GAP_ROUNDINGS} float32 roundings of the camera's coordinates "
                                    f"({least:.3g}: rounding would decide what lies in front of the camera); "
                                    "give a narrower field of view")


def import_scene(model: str | os.PathLike, out: str | os.PathLike, *, view=IMPORT_VIEW, fov: float = IMPORT_FOV,
                 size: tuple[int, int] = DEFAULT_SIZE, fill: bool = False, progress=None) -> str:
    """The TOML text of a scene at ``out`` that renders the mesh file ``model``.

    Parameters
    ----------
    model : path
        An OBJ (with its MTL) or another mesh file trimesh reads.
    out : path
        Where the scene will be written: the mesh path in it is relative to its folder.
    view : 3 numbers
        The direction the camera looks along.
    fov : float
        The field of view along the width, degrees, 0 < fov < 180.
    size : (width, height)
    fill : bool
        Add a fill light.
    progress : callable(str), optional
        Told what a large OBJ's reading is doing, a line at a time.

    Raises
    ------
    harness.errors.SceneError
        For a model file that cannot be used (located at file and line for OBJ/MTL).
    harness.errors.ParameterError
        For a zero ``view``, a ``fov`` outside (0, 180) or too narrow or too wide for float32 to frame the
        model faithfully, or a ``size`` beyond the caps.
    """
    from harness.scene import model as m
    from harness.scene.geometry import load_mesh_file
    from harness.scene.wavefront import obj_materials, read_obj

    model, out = Path(model).resolve(), Path(os.path.abspath(out))
    view = np.asarray(view, dtype=np.float64)
    if view.shape != (3,) or not np.isfinite(view).all() or not view.any():
        raise ParameterError("view", f"must be three finite numbers, not all 0, got {view.tolist()}")
    if not (math.isfinite(fov) and 0 < fov < 180):
        raise ParameterError("fov", f"must be > 0 and < 180 degrees, got {fov:g}")
    too_large = check_resolution(*size)
    if too_large or min(size) < 1:
        raise ParameterError("size", too_large or f"width and height must be >= 1, got {size[0]}x{size[1]}")
    points, _, _ = load_mesh_file(model, "objects[0]", progress)
    groups, why = {}, "the file brings no Phong materials"
    if model.suffix.lower() == ".obj":
        obj = read_obj(model)
        if obj.groups == (None,):  # no usemtl at all (a plain mesh): one grey material, as other formats get
            import warnings

            from harness.errors import HarnessWarning

            why = "the OBJ has no usemtl"
            warnings.warn(f"{model.name}: no usemtl, so no materials: it gets one grey material to edit in the "
                          "scene", HarnessWarning, stacklevel=2)
        else:
            groups = obj_materials(obj, obj.groups)
    center, radius = m.enclosing_sphere(points)
    radius = radius or 1.0  # a single point: frame a unit sphere around it

    forward = _unit(view)
    up_hint = np.array([0.0, 1.0, 0.0]) if abs(forward[1]) < 0.99 else np.array([0.0, 0.0, -1.0])
    right = _unit(np.cross(forward, up_hint))
    up = np.cross(right, forward)
    width, height = size
    half_width = math.radians(fov) / 2
    half_narrow = min(half_width, math.atan(math.tan(half_width) * height / width))
    # The sphere's silhouette, seen from the distance d, has tan(half-angle) = r / sqrt(d² - r²); on the image
    # plane it spans 1 / FRAME_MARGIN of the narrower half-side: d = r·sqrt(1 + 1/t²). (The sphere's angle
    # would not do: at a wide fov the plane's edge is at tan → ∞, and the model shrank to a dot.)
    silhouette = math.tan(half_narrow) / FRAME_MARGIN
    distance = radius * math.sqrt(1 + 1 / silhouette**2)
    _check_gap(distance - radius, np.abs(center).max() + distance, fov)
    origin = center - distance * forward
    imprecise = fov_precision_problem(fov, width)
    if imprecise:
        raise ParameterError("fov", imprecise)
    to_camera = -forward
    key = center + 2 * distance * _unit(to_camera + 0.8 * up - 0.6 * right)
    fill_at = center + 2 * distance * _unit(to_camera - 0.3 * up + 0.9 * right)

    lines = [f"# Written by `harness import {model.name}`: edit freely (see scenes/example.toml for every key).",
             f"name = {_quoted(model.stem)}", "",
             "[camera]  # frames the model's bounding sphere "
             f"(centre {_vector(center)}, radius {_number(radius)})",
             f"origin = {_vector(origin, CAMERA_DIGITS)}", f"target = {_vector(center, CAMERA_DIGITS)}",
             f"up = {_vector(up_hint)}", f"fov = {_number(fov)}", f"width = {width}", f"height = {height}",
             f"near = {_number((distance - radius) / 2)}", f"far = {_number(2 * (distance + radius))}", "",
             "[ambient]", f"intensity = {_number(AMBIENT_INTENSITY)}", ""]
    mesh_path = Path(os.path.relpath(model, out.parent)).as_posix()
    if groups:
        for name, source in groups.items():
            material = m.Material(name=name, **source.coefficients)
            lines += [f"[materials.{_quoted(name)}]  # from {source.file.name}:{source.line} (newmtl {name})",
                      f"ka = {_vector(material.ka)}", f"kd = {_vector(material.kd)}",
                      f"ks = {_vector(material.ks)}", f"n = {_number(material.n)}", ""]
        lines += ["[[objects]]", 'shape = "mesh"', f"file = {_quoted(mesh_path)}", "",
                  "[objects.materials]  # usemtl name in the file -> material above"]
        lines += [f"{_quoted(name)} = {_quoted(name)}" for name in groups]
    else:
        if model.suffix.lower() in (".gltf", ".glb"):
            why = "its materials are metallic-roughness, which has no Phong equivalent"
        lines += [f"[materials.default]  # {model.suffix or 'this'} file: {why}; set ka, kd, ks, n here",
                  f"kd = {_vector(m.Material.kd)}", "",
                  "[[objects]]", 'shape = "mesh"', f"file = {_quoted(mesh_path)}", 'material = "default"']
    lines += ["", "[[lights]]  # key light, above and left of the camera", 'type = "point"',
              f"position = {_vector(key)}", f"intensity = {_number(KEY_INTENSITY)}"]
    if fill:
        lines += ["", "[[lights]]  # fill light, below and right of the camera", 'type = "point"',
                  f"position = {_vector(fill_at)}", f"intensity = {_number(FILL_INTENSITY)}"]
    return "\n".join(lines) + "\n"
